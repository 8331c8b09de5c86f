//! `rled merge`: combine the shard reports of `rled verify --shard K/N` into the report a
//! single run makes (byte-identical): the rows are concatenated, then the same finishing
//! phase runs (search, validation, sensitivity, verdicts), which depends only on the rows.

use crate::app::{complete, validate};
use crate::progress::Bar;
use crate::scenario::Scenario;
use crate::verify_output::{emit, parse_shard};
use anyhow::{Context, bail};
use clap::Args;
use rled_verify::report::{Report, Row, SCHEMA_VERSION};
use std::path::PathBuf;
use std::process::ExitCode;

/// `rled merge` arguments.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard reports (`rled verify --shard K/N --out FILE`), all N of them.
    #[arg(value_name = "FILE", required = true)]
    pub files: Vec<PathBuf>,
    /// Write the merged report here.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Write JUnit XML here.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// Write validated witnesses as scenario files into this directory.
    #[arg(long, value_name = "DIR")]
    pub witness_dir: Option<PathBuf>,
    /// Print the merged report as JSON on standard output.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores, or RAYON_NUM_THREADS); the result does not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = super::parse_threads, allow_hyphen_values = true)]
    pub threads: Option<usize>,
    /// Run even if the resource estimate exceeds the documented limits (README, "Limits").
    #[arg(long)]
    pub force_large: bool,
}

/// `rled merge`.
pub fn run(args: &MergeArgs) -> anyhow::Result<ExitCode> {
    let mut budget = crate::budget::Budget::new("merge", args.force_large);
    budget.threads(args.threads)?;
    super::with_threads(args.threads, || run_on_pool(args, budget))
}

fn run_on_pool(args: &MergeArgs, mut budget: crate::budget::Budget) -> anyhow::Result<ExitCode> {
    crate::output::check_outputs(
        Some(&args.out),
        args.junit.as_deref(),
        args.witness_dir.as_deref(),
    )?;
    let mut shards: Vec<(PathBuf, Report, u64, u64)> = Vec::new();
    for f in &args.files {
        let text =
            crate::budget::read_input(f).with_context(|| format!("cannot read {}", f.display()))?;
        let r: Report = serde_json::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: not an rled verify report: {e}", f.display()))?;
        if r.schema_version != SCHEMA_VERSION {
            bail!(
                "{}: schema_version = {}: this rled reads schema_version {SCHEMA_VERSION}",
                f.display(),
                r.schema_version
            );
        }
        let Some(tag) = &r.shard else {
            bail!(
                "{}: shard = null: a full report, not a shard report (made with --shard K/N)",
                f.display()
            );
        };
        let (k, n) = parse_shard(tag).map_err(|e| anyhow::anyhow!("{}: {e}", f.display()))?;
        shards.push((f.clone(), r, k, n));
    }
    let (first_path, first, _, n) = &shards[0];
    for (p, r, k, m) in &shards {
        let differs =
            first_difference("tool", &first.tool.as_str().into(), &r.tool.as_str().into())
                .or_else(|| first_difference("samples", &first.samples.into(), &r.samples.into()))
                .or_else(|| first_difference("scenario", &first.scenario, &r.scenario));
        if let Some((key, a, b)) = differs {
            bail!(
                "{}: {key} = {b}, but {} has {key} = {a} (shards of different scenarios, settings or rled versions cannot be merged)",
                p.display(),
                first_path.display()
            );
        }
        if m != n {
            bail!(
                "{}: shard = {k}/{m}: {} is a shard of {n}",
                p.display(),
                first_path.display()
            );
        }
    }
    for k in 1..=*n {
        let c = shards.iter().filter(|s| s.2 == k).count();
        if c != 1 {
            bail!(
                "shard = {k}/{n}: given {c} times; every shard 1..{n} must be given exactly once"
            );
        }
    }
    let s = Scenario::from_json(first.scenario.clone())
        .map_err(|e| anyhow::anyhow!("{}: scenario: {e:#}", first_path.display()))?;
    validate(&s)?;
    crate::budget::verification(&mut budget, &s, None, true)?;
    budget.finish("merge")?;
    let designs = first.designs.len();
    let mut rows: Vec<Vec<Row>> = vec![Vec::new(); designs];
    for (p, r, _, _) in &shards {
        if r.designs.len() != designs {
            bail!(
                "{}: designs: {} entries, expected {designs}",
                p.display(),
                r.designs.len()
            );
        }
        for (d, dr) in r.designs.iter().enumerate() {
            rows[d].extend(dr.rows.iter().cloned());
        }
    }
    for (d, rs) in rows.iter_mut().enumerate() {
        rs.sort_by_key(|r| r.index);
        let complete_set = rs.len() as u64 == first.samples
            && rs.iter().enumerate().all(|(i, r)| r.index == i as u64);
        if !complete_set {
            bail!(
                "designs[{d}].rows: {} rows do not cover the sample indices 0..{} exactly once",
                rs.len(),
                first.samples
            );
        }
    }
    let bar = Bar::new(args.json);
    let report = complete(&s, rows, &bar)?;
    bar.finish();
    emit(
        &s,
        &report,
        Some(&args.out),
        args.junit.as_deref(),
        args.witness_dir.as_deref(),
        args.json,
    )
}

/// The first key (in document order, dotted, `[i]` for list entries) at which two JSON
/// values differ, with both values as compact JSON.
pub fn first_difference(
    path: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    let show = |v: Option<&Value>| v.map_or("<absent>".to_string(), |v| v.to_string());
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                let p = format!("{path}.{k}");
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = first_difference(&p, va, vb) {
                            return Some(d);
                        }
                    }
                    None => return Some((p, show(Some(va)), show(None))),
                }
            }
            y.iter()
                .find(|(k, _)| !x.contains_key(*k))
                .map(|(k, vb)| (format!("{path}.{k}"), show(None), show(Some(vb))))
        }
        (Value::Array(x), Value::Array(y)) => {
            for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                if let Some(d) = first_difference(&format!("{path}[{i}]"), va, vb) {
                    return Some(d);
                }
            }
            (x.len() != y.len()).then(|| {
                (
                    path.to_string(),
                    format!("<{} entries>", x.len()),
                    format!("<{} entries>", y.len()),
                )
            })
        }
        _ => (a != b).then(|| (path.to_string(), show(Some(a)), show(Some(b)))),
    }
}
