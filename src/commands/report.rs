//! `rled report REPORT.json --out DIR`: the figures and the single-file HTML page of a
//! verify report — histograms of `gamma_eff` with γ marked, the worst-case witness `w(t)`
//! with the response it causes (replayed here, since a report stores the signal, not the
//! trace), the gain against the sampling period, and the verdicts with their statistics.

use crate::pages::{PageKind, page_size, report_page};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// `rled report` arguments.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A report written by `rled verify --out` (or `rled merge`, or `verify.json` of
    /// `rled reproduce`).
    #[arg(value_name = "REPORT.json")]
    pub report: PathBuf,
    /// Directory for index.html, figures/ and traces/ (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Worker threads (default: all cores, or RAYON_NUM_THREADS); the result does not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = super::parse_threads, allow_hyphen_values = true)]
    pub threads: Option<usize>,
}

/// `rled report`.
pub fn run(args: &ReportArgs) -> crate::Result<ExitCode> {
    crate::budget::Budget::new("report", false).threads(args.threads)?;
    super::with_threads(args.threads, || run_on_pool(args))
}

fn run_on_pool(args: &ReportArgs) -> crate::Result<ExitCode> {
    crate::output::check_dir("--out", &args.out)?;
    let text = crate::output::read_input(&args.report)
        .map_err(|e| crate::Error::io("cannot read report", &args.report, e))?;
    let page = report_page(&args.report.display().to_string(), &text, &|l| {
        eprintln!("{l}")
    })?;
    // All files are written together, or none.
    let files: Vec<(PathBuf, Vec<u8>)> = page
        .files
        .into_iter()
        .map(|(n, b)| (args.out.join(n), b))
        .collect();
    crate::output::write_set(&files)?;
    match page.kind {
        PageKind::Verify => println!(
            "wrote {}/index.html ({}), {} figures (PNG and SVG) in {}/figures, {} witness traces",
            args.out.display(),
            page_size(page.html_len),
            page.figures,
            args.out.display(),
            page.traces
        ),
        PageKind::Tune => println!(
            "wrote {}/index.html and {} figures (PNG and SVG) in {}/figures",
            args.out.display(),
            page.figures,
            args.out.display()
        ),
    }
    Ok(ExitCode::SUCCESS)
}
