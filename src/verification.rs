//! `verify` with shards, and `merge`, as library operations: a plan checked before any work
//! (so a front end can estimate the budget between checking and running), then the run.
//! The CLI's `verify` and `merge` commands and the Python module both go through here.

use crate::app::{complete, header, validate, with_systems};
use crate::error::{Context, Error};
use crate::scenario::Scenario;
use rled_synth::error::SynthError;
use rled_verify::report::{DesignReport, Report, Row, SCHEMA_VERSION};
use rled_verify::{Progress, TestSystem};

/// Parse `K/N` (1 ≤ K ≤ N); `field` names the option in the error (`--shard`, `shard`).
pub fn parse_shard(field: &str, text: &str) -> Result<(u64, u64), SynthError> {
    let bad = |why: &str| SynthError::new(field, text, why.to_string());
    let (k, n) = text
        .split_once('/')
        .ok_or_else(|| bad("must be K/N, e.g. 2/4"))?;
    let k: u64 = k
        .trim()
        .parse()
        .map_err(|_| bad("K must be a whole number"))?;
    let n: u64 = n
        .trim()
        .parse()
        .map_err(|_| bad("N must be a whole number"))?;
    if n == 0 || k == 0 || k > n {
        return Err(bad("K must lie between 1 and N"));
    }
    Ok((k, n))
}

/// A checked verify run: the scenario and, for a shard `K/N`, which samples it runs (the
/// indices `i ≡ K − 1 (mod N)`).
#[derive(Debug, Clone)]
pub struct VerifyPlan {
    /// The scenario, validated for `verify`.
    pub scenario: Scenario,
    /// `(K, N)` of a shard, or `None` for the whole run.
    pub shard: Option<(u64, u64)>,
}

impl VerifyPlan {
    /// Check the scenario and the shard (`K/N`, named `field` in errors).
    pub fn new(s: Scenario, shard: Option<&str>, field: &str) -> crate::Result<Self> {
        validate(&s)?;
        let shard = shard.map(|t| parse_shard(field, t)).transpose()?;
        Ok(Self { scenario: s, shard })
    }

    /// How many Monte-Carlo samples this run simulates (for the budget, before any work).
    pub fn samples(&self) -> u64 {
        let n = self.scenario.verify.sample_count();
        match self.shard {
            Some((k, m)) => n / m + u64::from(n % m >= k),
            None => n,
        }
    }

    /// The sample indices this run simulates.
    pub fn indices(&self) -> Vec<u64> {
        let n = self.scenario.verify.sample_count();
        match self.shard {
            Some((k, m)) => (0..n).filter(|i| i % m == k - 1).collect(),
            None => (0..n).collect(),
        }
    }

    /// Whether the finishing phase (search, validation, sensitivity, verdicts) runs here;
    /// a shard runs only the Monte-Carlo samples, the rest is `merge`'s.
    pub fn finishes(&self) -> bool {
        self.shard.is_none()
    }

    /// Run the plan: the samples (`lanes` per SIMD pass, default the widest), then, for the
    /// whole run, the finishing phase. A shard's report carries its rows and no verdicts.
    pub fn run(&self, lanes: Option<usize>, progress: &dyn Progress) -> crate::Result<Report> {
        let s = &self.scenario;
        let exec = rled_verify::Exec::detect().with_lanes(lanes);
        if s.verify.stop_at_first && self.shard.is_none() {
            return crate::app::verify_until_first(s, progress, &exec);
        }
        let indices = self.indices();
        progress.phase("monte carlo", indices.len() as u64);
        let rows = with_systems(s, |sys| {
            Ok(rled_verify::run_samples_with(
                sys, &s.verify, &indices, progress, &exec,
            ))
        })?;
        match self.shard {
            Some((k, m)) => {
                let designs = with_systems(s, |sys| {
                    Ok(sys
                        .iter()
                        .zip(rows)
                        .map(|(d, rows)| shard_design(*d, rows))
                        .collect())
                })?;
                header(s, Some(format!("{k}/{m}")), designs)
            }
            None => crate::app::complete_with(s, rows, progress, &exec),
        }
    }
}

fn shard_design(d: &dyn TestSystem, rows: Vec<Row>) -> DesignReport {
    let (ts, substeps) = d.sampling();
    DesignReport {
        controller: d.controller(),
        gamma: d.gamma(),
        eps0: d.eps0(),
        ts,
        substeps,
        rows,
        monte_carlo: None,
        dissipation: None,
        search: None,
        candidates: Vec::new(),
        gain_lower_bound: None,
        sensitivity: None,
        margins: None,
        verdict: None,
    }
}

/// Shard reports checked to be the N parts of one run: the scenario they share and every
/// design's rows, in sample order.
#[derive(Debug, Clone)]
pub struct MergePlan {
    /// The shards' scenario, validated.
    pub scenario: Scenario,
    /// Per design, the rows of every sample, by index.
    pub rows: Vec<Vec<Row>>,
}

impl MergePlan {
    /// Check `(label, report)` pairs (a label is the file name, or `reports[i]`): same
    /// tool, samples and scenario, shards `1..N` each exactly once, and rows covering every
    /// sample index once.
    pub fn new(shards: Vec<(String, Report)>) -> crate::Result<Self> {
        if shards.is_empty() {
            return Err(Error::setting("", "no shard reports given"));
        }
        let mut parts: Vec<(String, Report, u64, u64)> = Vec::new();
        for (label, r) in shards {
            if r.schema_version != SCHEMA_VERSION {
                return Err(Error::input(
                    "schema_version",
                    r.schema_version,
                    format!("this rled reads schema_version {SCHEMA_VERSION}"),
                )
                .context(label));
            }
            let Some(tag) = &r.shard else {
                return Err(Error::input(
                    "shard",
                    "null",
                    "a full report, not a shard report (made with --shard K/N)",
                )
                .context(label));
            };
            let (k, n) = parse_shard("shard", tag).context(&label)?;
            parts.push((label, r, k, n));
        }
        let (first_label, first, _, n) = &parts[0];
        for (label, r, k, m) in &parts {
            let differs =
                first_difference("tool", &first.tool.as_str().into(), &r.tool.as_str().into())
                    .or_else(|| {
                        first_difference("samples", &first.samples.into(), &r.samples.into())
                    })
                    .or_else(|| first_difference("scenario", &first.scenario, &r.scenario));
            if let Some((key, a, b)) = differs {
                return Err(Error::input(
                    &key,
                    b,
                    format!("but {first_label} has {key} = {a} (shards of different scenarios, settings or rled versions cannot be merged)"),
                )
                .context(label));
            }
            if m != n {
                return Err(Error::input(
                    "shard",
                    format!("{k}/{m}"),
                    format!("{first_label} is a shard of {n}"),
                )
                .context(label));
            }
        }
        for k in 1..=*n {
            let c = parts.iter().filter(|s| s.2 == k).count();
            if c != 1 {
                return Err(Error::input(
                    "shard",
                    format!("{k}/{n}"),
                    format!("given {c} times; every shard 1..{n} must be given exactly once"),
                ));
            }
        }
        let s = Scenario::from_json(first.scenario.clone())
            .context(format!("{first_label}: scenario"))?;
        validate(&s)?;
        let designs = first.designs.len();
        let mut rows: Vec<Vec<Row>> = vec![Vec::new(); designs];
        for (label, r, _, _) in &parts {
            if r.designs.len() != designs {
                return Err(Error::setting(
                    "designs",
                    format!("{} entries, expected {designs}", r.designs.len()),
                )
                .context(label));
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
                return Err(Error::setting(
                    format!("designs[{d}].rows"),
                    format!(
                        "{} rows do not cover the sample indices 0..{} exactly once",
                        rs.len(),
                        first.samples
                    ),
                ));
            }
        }
        Ok(Self { scenario: s, rows })
    }

    /// The finishing phase on the merged rows: the report one whole run makes, byte for
    /// byte (it depends only on the rows).
    pub fn run(self, progress: &dyn Progress) -> crate::Result<Report> {
        complete(&self.scenario, self.rows, progress)
    }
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

/// Every key (dotted, in key order) at which two JSON objects differ, with both
/// values as compact JSON; lists and other values compare whole.
pub fn differences(
    path: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
) -> Vec<(String, String, String)> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut out = Vec::new();
            for (k, va) in x {
                let p = format!("{path}.{k}");
                match y.get(k) {
                    Some(vb) => out.extend(differences(&p, va, vb)),
                    None => out.push((p, va.to_string(), "<absent>".into())),
                }
            }
            for (k, vb) in y.iter().filter(|(k, _)| !x.contains_key(*k)) {
                out.push((format!("{path}.{k}"), "<absent>".into(), vb.to_string()));
            }
            out
        }
        _ if a == b => Vec::new(),
        _ => vec![(path.to_string(), a.to_string(), b.to_string())],
    }
}
