//! One module per subcommand. Each returns the process exit code or an error (exit 2).

pub mod bounds;
pub mod init;
pub mod merge;
pub mod report;
pub mod reproduce;
pub mod simulate;
pub mod tune;
pub mod verify;

use crate::scenario::Scenario;
use std::path::Path;

/// `--threads N`: a whole number ≥ 1.
pub fn parse_threads(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err("must be a whole number >= 1 (worker threads)".into()),
    }
}

/// Run `f` on a local rayon pool of `threads` workers (`--threads N`), or, without the
/// option, on rayon's global pool (all cores, or `RAYON_NUM_THREADS` if set). Results do
/// not depend on the thread count; only the wall time does.
pub fn with_threads<R: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> anyhow::Result<R> + Send,
) -> anyhow::Result<R> {
    match threads {
        None => f(),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| anyhow::anyhow!("--threads = {n}: cannot start the thread pool: {e}"))?
            .install(f),
    }
}

/// The scenario from `--config`, or the built-in paper scenario.
pub fn load_scenario(config: Option<&Path>) -> anyhow::Result<Scenario> {
    match config {
        Some(p) => Scenario::from_file(p),
        None => Ok(Scenario::default()),
    }
}
