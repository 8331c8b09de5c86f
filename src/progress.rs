//! Progress on stderr for long runs: an indicatif bar on a terminal; when stderr is not a
//! terminal (CI logs), a plain line at most every few seconds,
//! `rled verify: monte carlo 120/1000 (12%), 35 s`. `RLED_PROGRESS_SECONDS` sets the
//! interval of the plain lines (default 5).

use rled_verify::Progress;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// A progress bar on stderr on a terminal; plain lines every few seconds otherwise.
#[derive(Debug)]
pub struct Bar(Option<indicatif::ProgressBar>, Option<Plain>);

impl Bar {
    /// A bar (plain lines when stderr is not a terminal); nothing when `quiet`.
    pub fn new(quiet: bool) -> Self {
        let tty = std::io::stderr().is_terminal();
        // The subcommand names the lines (`rled verify: …`, `rled tune: …`).
        let command = std::env::args().nth(1).unwrap_or_else(|| "rled".into());
        let plain = (!quiet && !tty).then(|| Plain::new(&command));
        Bar(
            (!quiet && tty).then(|| {
                let b = indicatif::ProgressBar::new(0);
                b.set_style(
                    indicatif::ProgressStyle::with_template(
                        "{msg:>20} [{bar:40}] {pos}/{len} ({eta})",
                    )
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                b
            }),
            plain,
        )
    }
    /// A line on stderr above the bar (nothing when quiet).
    pub fn note(&self, line: &str) {
        if let Some(b) = &self.0 {
            b.println(line);
        }
        if self.1.is_some() {
            eprintln!("{line}");
        }
    }
    /// Remove the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.0 {
            b.finish_and_clear();
        }
    }
}

impl Progress for Bar {
    fn phase(&self, name: &str, total: u64) {
        if let Some(b) = &self.0 {
            b.set_message(name.to_string());
            b.set_length(total);
            b.set_position(0);
        }
        if let Some(p) = &self.1 {
            p.phase(name, total);
        }
    }
    fn inc(&self, n: u64) {
        if let Some(b) = &self.0 {
            b.inc(n);
        }
        if let Some(p) = &self.1 {
            p.inc(n);
        }
    }
}

#[derive(Debug)]
struct State {
    phase: String,
    total: u64,
    done: u64,
    last: Instant,
}

/// Plain progress lines for a non-terminal stderr.
#[derive(Debug)]
pub struct Plain {
    command: String,
    start: Instant,
    every: Duration,
    state: Mutex<State>,
}

impl Plain {
    /// Progress of `command` (e.g. `"verify"`).
    pub fn new(command: &str) -> Self {
        let every = std::env::var("RLED_PROGRESS_SECONDS")
            .ok()
            .and_then(|v| v.trim().parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0)
            .unwrap_or(5.0);
        let now = Instant::now();
        Plain {
            command: command.to_string(),
            start: now,
            every: Duration::from_secs_f64(every),
            state: Mutex::new(State {
                phase: String::new(),
                total: 0,
                done: 0,
                last: now,
            }),
        }
    }

    /// A new phase of `total` units.
    pub fn phase(&self, name: &str, total: u64) {
        if let Ok(mut s) = self.state.lock() {
            s.phase = name.to_string();
            s.total = total;
            s.done = 0;
        }
    }

    /// `n` more units done; prints a line if the interval has passed.
    pub fn inc(&self, n: u64) {
        let Ok(mut s) = self.state.lock() else {
            return;
        };
        s.done += n;
        let now = Instant::now();
        if now.duration_since(s.last) >= self.every {
            s.last = now;
            let pct = if s.total > 0 {
                format!(" ({:.0}%)", 100.0 * s.done as f64 / s.total as f64)
            } else {
                String::new()
            };
            eprintln!(
                "rled {}: {} {}/{}{pct}, {:.0} s",
                self.command,
                s.phase,
                s.done,
                s.total,
                now.duration_since(self.start).as_secs_f64()
            );
        }
    }
}

/// Progress whose phases carry a prefix (`rbl γ = 0.3 (2/6): tune`), for a command that
/// runs several jobs one after another.
pub struct Prefixed<'a> {
    /// Where the progress goes.
    pub inner: &'a dyn Progress,
    /// Put before every phase name.
    pub prefix: String,
}

impl std::fmt::Debug for Prefixed<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Prefixed")
            .field("prefix", &self.prefix)
            .finish_non_exhaustive()
    }
}

impl Progress for Prefixed<'_> {
    fn phase(&self, name: &str, total: u64) {
        self.inner.phase(&format!("{}: {name}", self.prefix), total);
    }
    fn inc(&self, n: u64) {
        self.inner.inc(n);
    }
    fn checkpoint(&self) {
        self.inner.checkpoint();
    }
}
