//! `rled._rled`: the Python extension module. A thin front end over the same library API
//! the command line uses (`rled::app`, `rled::constants`, `rled::verification`, `rled::tuning`,
//! `rled::reproduction`, `rled::pages`):
//! each function checks its input and estimates its work as the matching command does,
//! runs with the GIL released on a worker thread while the calling thread shows progress
//! and watches for Ctrl-C, and returns what the command's JSON files hold, as text.
//! `python/rled/__init__.py` turns that into Python objects and numpy arrays.

use pyo3::exceptions::{PyBaseException, PyKeyboardInterrupt, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use rled::Error;
use rled::Scenario as Sc;
use rled::budget::Budget;
use rled::output::json_bytes;
use rled_verify::{Progress, RunOptions};
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A scenario (`rled init`'s TOML, validated). Immutable: changes make a new one.
#[pyclass(frozen, module = "rled._rled")]
#[derive(Debug, Clone)]
struct Scenario {
    inner: Sc,
}

pyo3::create_exception!(
    _rled,
    InputError,
    PyValueError,
    "A setting, argument or environment variable that cannot be used: `field` (e.g. \
     `gains.gamma`), `value` as written (None if the error names no one value) and `reason`."
);
pyo3::create_exception!(
    _rled,
    FileError,
    PyOSError,
    "A file or directory that cannot be read, written or created, or that is not what it \
     should be: `path` (also `filename`), `reason`, and `errno`/`strerror` when the \
     operating system gave the cause."
);

/// An error of the library as Python raises it, with the message the command line prints
/// after `error: `: input errors as `InputError` (a `ValueError`), file errors as
/// `FileError` (an `OSError`), anything else as `ValueError`. Under a context
/// (`reports[0]: …`) the kind and the evidence are the inner error's.
fn py_err(e: Error) -> PyErr {
    let msg = format!("{e:#}");
    Python::attach(|py| {
        // The exception with its attributes set, or the error of setting one.
        let with = |err: PyErr, set: &dyn Fn(&Bound<'_, PyBaseException>) -> PyResult<()>| match set(
            err.value(py),
        ) {
            Ok(()) => err,
            Err(e) => e,
        };
        match e.innermost() {
            Error::Input(s) | Error::Argument(s) => with(InputError::new_err(msg), &|v| {
                v.setattr("field", &s.field)?;
                v.setattr("value", (!s.value.is_empty()).then_some(&s.value))?;
                v.setattr("reason", &s.reason)
            }),
            Error::File {
                path,
                reason,
                source,
                ..
            } => {
                let path = path.display().to_string();
                let errno = source.as_ref().and_then(std::io::Error::raw_os_error);
                with(FileError::new_err(msg), &|v| {
                    v.setattr("path", &path)?;
                    v.setattr("filename", &path)?;
                    v.setattr("reason", reason)?;
                    v.setattr("errno", errno)?;
                    v.setattr("strerror", errno.map(|_| reason))
                })
            }
            _ => PyValueError::new_err(msg),
        }
    })
}

#[pymethods]
impl Scenario {
    /// The built-in scenario: the paper's §5.
    #[staticmethod]
    fn default() -> Self {
        Self {
            inner: Sc::default(),
        }
    }

    /// A scenario file, read as `rled --config FILE` reads it (paths relative to the file).
    #[staticmethod]
    fn from_file(path: &str) -> PyResult<Self> {
        let s = Sc::from_file(std::path::Path::new(path)).map_err(py_err)?;
        s.validate().map_err(py_err)?;
        Ok(Self { inner: s })
    }

    /// A scenario from TOML text (relative paths in it are taken from the working
    /// directory).
    #[staticmethod]
    fn from_toml_text(text: &str) -> PyResult<Self> {
        let s = Sc::from_toml_resolved(text).map_err(py_err)?;
        s.validate().map_err(py_err)?;
        Ok(Self { inner: s })
    }

    /// The scenario as TOML (`rled verify --config` reads it back).
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.inner).map_err(|e| py_err(e.into()))
    }

    /// The scenario as JSON (what reports embed).
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner).map_err(|e| py_err(e.into()))
    }

    /// A copy with fields changed: `changes` is a JSON object from dotted TOML paths
    /// (`"gains.gamma"`) to values (`null` removes an optional key). The result is
    /// parsed and validated exactly as a scenario file is.
    fn with_changes(&self, changes: &str) -> PyResult<Self> {
        let changes: serde_json::Map<String, serde_json::Value> =
            serde_json::from_str(changes).map_err(|e| py_err(e.into()))?;
        let base = toml::Table::try_from(&self.inner).map_err(|e| py_err(e.into()))?;
        let mut table = base.clone();
        for (path, value) in &changes {
            set_path(&mut table, path, value).map_err(py_err)?;
        }
        let text = toml::to_string(&table).map_err(|e| py_err(e.into()))?;
        let s = match Sc::from_toml_resolved(&text) {
            Ok(s) => s,
            Err(e) => {
                // Name the change that fails on its own, by its path, rather than a line
                // of the generated text.
                for (path, value) in &changes {
                    let mut one = base.clone();
                    set_path(&mut one, path, value).map_err(py_err)?;
                    let parsed = toml::to_string(&one)
                        .map_err(|e| e.to_string())
                        .and_then(|t| {
                            toml::from_str::<Sc>(&t).map_err(|d| d.message().trim().to_string())
                        });
                    if let Err(reason) = parsed {
                        return Err(py_err(Error::input(path.as_str(), value, reason)));
                    }
                }
                return Err(py_err(e));
            }
        };
        s.validate().map_err(py_err)?;
        Ok(Self { inner: s })
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(controller={:?}, gamma={}, ts={}, arm={:?})",
            self.inner.controller.kind.name(),
            self.inner.gains.gamma,
            self.inner.simulation.ts,
            self.inner.arm.model
        )
    }
}

/// Set `a.b.c` in a TOML table to a JSON value (`null`: remove it).
fn set_path(t: &mut toml::Table, path: &str, value: &serde_json::Value) -> rled::Result<()> {
    let keys: Vec<&str> = path.split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(Error::setting(
            path,
            "not a dotted key path such as gains.gamma",
        ));
    }
    let (last, parents) = keys.split_last().expect("non-empty");
    let mut cur = t;
    for k in parents {
        let entry = cur
            .entry((*k).to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match entry {
            toml::Value::Table(t) => t,
            _ => return Err(Error::setting(path, format!("{k} is a value, not a table"))),
        };
    }
    if value.is_null() {
        cur.remove(*last);
    } else {
        let v = toml::Value::try_from(value)
            .map_err(|e| Error::input(path, value, format!("cannot be written as TOML: {e}")))?;
        cur.insert((*last).to_string(), v);
    }
    Ok(())
}

/// What the worker thread reports and the calling thread reads.
#[derive(Debug, Default)]
struct Watch {
    phase: Mutex<String>,
    /// Lines for `sys.stderr` (a long job's estimate), written by the calling thread.
    notes: Mutex<Vec<String>>,
    total: AtomicU64,
    done: AtomicU64,
    cancel: AtomicBool,
}

/// The payload a cancelled run unwinds with (no panic message: `resume_unwind`).
struct Cancelled;

impl Watch {
    /// Check a budget's totals; its announcement of a long job goes to `sys.stderr`.
    fn budget(&self, budget: &Budget, field: &str) -> rled::Result<()> {
        if let Some(line) = budget.check(field)? {
            self.note(&line);
        }
        Ok(())
    }

    /// A line for `sys.stderr`.
    fn note(&self, line: &str) {
        self.notes
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(line.to_string());
    }

    fn stop_if_cancelled(&self) {
        if self.cancel.load(Ordering::Relaxed) {
            resume_unwind(Box::new(Cancelled));
        }
    }
}

impl Progress for Watch {
    fn phase(&self, name: &str, total: u64) {
        self.stop_if_cancelled();
        *self.phase.lock().unwrap_or_else(|p| p.into_inner()) = name.to_string();
        self.done.store(0, Ordering::Relaxed);
        self.total.store(total, Ordering::Relaxed);
    }
    fn inc(&self, n: u64) {
        self.stop_if_cancelled();
        self.done.fetch_add(n, Ordering::Relaxed);
    }
    fn checkpoint(&self) {
        self.stop_if_cancelled();
    }
}

/// Run `f` on a worker thread with the GIL released. The calling thread checks for
/// signals every 50 ms (Ctrl-C: the worker stops at its next sample and
/// `KeyboardInterrupt` is raised) and, with `show`, writes a progress line to
/// `sys.stderr` once a second.
fn run<T: Send>(
    py: Python<'_>,
    show: bool,
    threads: Option<usize>,
    f: impl FnOnce(&Watch) -> rled::Result<T> + Send,
) -> PyResult<T> {
    if threads == Some(0) {
        return Err(py_err(Error::input(
            "threads",
            0,
            "must be a whole number >= 1 (worker threads)",
        )));
    }
    let watch = Watch::default();
    let (joined, interrupt) = py.detach(|| {
        std::thread::scope(|scope| {
            let worker = scope.spawn(|| {
                catch_unwind(AssertUnwindSafe(|| {
                    rled::app::with_threads(threads, || f(&watch))
                }))
            });
            let mut interrupt: Option<PyErr> = None;
            let mut shown = false;
            let mut last = Instant::now();
            while !worker.is_finished() {
                std::thread::sleep(Duration::from_millis(50));
                let step = Python::attach(|py| -> PyResult<()> {
                    py.check_signals()?;
                    let notes =
                        std::mem::take(&mut *watch.notes.lock().unwrap_or_else(|p| p.into_inner()));
                    if show && !notes.is_empty() {
                        let err = py.import("sys")?.getattr("stderr")?;
                        for line in notes {
                            err.call_method1("write", (format!("{line}\n"),))?;
                        }
                    }
                    if show && last.elapsed() >= Duration::from_secs(1) {
                        last = Instant::now();
                        let phase = watch
                            .phase
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .clone();
                        let (d, t) = (
                            watch.done.load(Ordering::Relaxed),
                            watch.total.load(Ordering::Relaxed),
                        );
                        let line = if t > 0 {
                            format!(
                                "\rrled: {phase}: {d}/{t} ({:.0} %)   ",
                                100.0 * d as f64 / t as f64
                            )
                        } else {
                            format!("\rrled: {phase}   ")
                        };
                        // Nothing to show before the first phase (or for a job without any).
                        if !phase.is_empty() {
                            let err = py.import("sys")?.getattr("stderr")?;
                            err.call_method1("write", (line,))?;
                            err.call_method0("flush")?;
                            shown = true;
                        }
                    }
                    Ok(())
                });
                if let Err(e) = step {
                    if interrupt.is_none() {
                        watch.cancel.store(true, Ordering::Relaxed);
                        interrupt = Some(e);
                    }
                }
            }
            if shown {
                let _ = Python::attach(|py| -> PyResult<()> {
                    py.import("sys")?
                        .getattr("stderr")?
                        .call_method1("write", ("\n",))?;
                    Ok(())
                });
            }
            (worker.join(), interrupt)
        })
    });
    // The worker's own result; a panic inside it is caught by `catch_unwind`, so `join`
    // only fails if the thread could not be joined at all.
    let result = joined.map_err(|_| PyValueError::new_err("rled: the worker thread failed"))?;
    match (result, interrupt) {
        (_, Some(e)) if e.is_instance_of::<PyKeyboardInterrupt>(py) => Err(e),
        (Err(payload), _) if payload.is::<Cancelled>() => {
            Err(PyKeyboardInterrupt::new_err("rled: interrupted"))
        }
        (Err(payload), _) => resume_unwind(payload),
        (Ok(r), Some(e)) => {
            // Another exception from a signal handler: raise it, the result is complete.
            drop(r);
            Err(e)
        }
        (Ok(r), None) => r.map_err(py_err),
    }
}

/// One closed-loop run (`rled simulate`): `(summary.json text, trace columns, trace rows
/// as little-endian f64 bytes, row-major)`; without a trace, no columns and no bytes.
#[pyfunction]
#[pyo3(signature = (scenario, trace = true, dissipation = false, force_large = false))]
fn simulate<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    trace: bool,
    dissipation: bool,
    force_large: bool,
) -> PyResult<(String, Vec<String>, Bound<'py, PyBytes>)> {
    let mut s = scenario.inner.clone();
    let (summary, columns, data) = run(py, false, None, |watch| {
        if let Some(path) = s.controller.bounds.clone() {
            rled::constants::apply_bounds_file_for(&path, s.controller.kind, &mut s.gains)?;
        }
        s.validate()?;
        let mut budget = Budget::new("simulate", force_large);
        rled::budget::simulation(&mut budget, &s, trace)?;
        watch.budget(&budget, "simulation")?;
        if let Some(r) = rled::app::run_system(&s)? {
            // A `[system]` scenario: its summary only, as `rled simulate` gives it.
            return Ok((String::from_utf8(json_bytes(&r)?)?, Vec::new(), Vec::new()));
        }
        let (summary, t) = rled::app::run_scenario(&s, RunOptions { trace, dissipation })?;
        let (columns, data) = match t {
            Some(t) => {
                let mut data = Vec::with_capacity(8 * t.rows.len() * t.columns.len());
                for row in &t.rows {
                    for x in row {
                        data.extend_from_slice(&x.to_le_bytes());
                    }
                }
                (t.columns, data)
            }
            None => (Vec::new(), Vec::new()),
        };
        Ok((String::from_utf8(json_bytes(&summary)?)?, columns, data))
    })?;
    Ok((summary, columns, PyBytes::new(py, &data)))
}

/// ζ, ξ and λmax from the model (`rled bounds`): `bounds.json` as text.
#[pyfunction]
#[pyo3(signature = (scenario, threads = None, progress = true, force_large = false))]
fn bounds(
    py: Python<'_>,
    scenario: &Scenario,
    threads: Option<usize>,
    progress: bool,
    force_large: bool,
) -> PyResult<String> {
    let s = scenario.inner.clone();
    run(py, progress, threads, |watch| {
        s.validate()?;
        let mut budget = Budget::new("bounds", force_large);
        budget.threads(threads)?;
        rled::budget::bounds(&mut budget, &s)?;
        watch.budget(&budget, "bounds")?;
        Ok(String::from_utf8(json_bytes(&rled::constants::compute(
            &s,
        )?)?)?)
    })
}

/// Monte-Carlo and worst-case tests (`rled verify`): the report (`verify.json`) as text;
/// with `shard = "K/N"`, the shard's report for `merge`.
#[pyfunction]
#[pyo3(signature = (scenario, shard = None, lanes = None, threads = None, progress = true, force_large = false))]
fn verify(
    py: Python<'_>,
    scenario: &Scenario,
    shard: Option<String>,
    lanes: Option<usize>,
    threads: Option<usize>,
    progress: bool,
    force_large: bool,
) -> PyResult<String> {
    let s = scenario.inner.clone();
    run(py, progress, threads, |watch| {
        if let Some(n) = lanes {
            if !rled_verify::lanes::WIDTHS.contains(&n) {
                return Err(Error::input(
                    "lanes",
                    n,
                    "must be 1, 2, 4, 8, 16 or 32 (samples per SIMD pass)",
                ));
            }
        }
        let plan = rled::verification::VerifyPlan::new(s, shard.as_deref(), "shard")?;
        let mut budget = Budget::new("verify", force_large);
        budget.threads(threads)?;
        rled::budget::verification(
            &mut budget,
            &plan.scenario,
            Some(plan.samples()),
            plan.finishes(),
        )?;
        watch.budget(&budget, "verify")?;
        let report = plan.run(lanes, watch)?;
        Ok(String::from_utf8(json_bytes(&report)?)?)
    })
}

/// Merge the shard reports of `verify(shard = "K/N")`, given as JSON texts, into the
/// report one whole run makes (`rled merge`).
#[pyfunction]
#[pyo3(signature = (reports, threads = None, progress = true, force_large = false))]
fn merge(
    py: Python<'_>,
    reports: Vec<String>,
    threads: Option<usize>,
    progress: bool,
    force_large: bool,
) -> PyResult<String> {
    run(py, progress, threads, |watch| {
        let mut shards = Vec::new();
        for (i, text) in reports.iter().enumerate() {
            let label = format!("reports[{i}]");
            let r: rled_verify::report::Report = serde_json::from_str(text).map_err(|e| {
                Error::Parse(format!("not an rled verify report: {e}")).context(&label)
            })?;
            shards.push((label, r));
        }
        let plan = rled::verification::MergePlan::new(shards)?;
        let mut budget = Budget::new("merge", force_large);
        budget.threads(threads)?;
        rled::budget::verification(&mut budget, &plan.scenario, None, true)?;
        watch.budget(&budget, "merge")?;
        Ok(String::from_utf8(json_bytes(&plan.run(watch)?)?)?)
    })
}

/// Files by name, as Python bytes.
type Files<'py> = Vec<(String, Bound<'py, PyBytes>)>;

fn py_files(py: Python<'_>, files: Vec<(String, Vec<u8>)>) -> Files<'_> {
    files
        .into_iter()
        .map(|(n, b)| (n, PyBytes::new(py, &b)))
        .collect()
}

/// Write `(relative path, bytes)` files into `dir`, together or not at all.
fn write_into(dir: &str, files: &[(String, Vec<u8>)]) -> rled::Result<()> {
    let refs: Vec<(&str, Vec<u8>)> = files.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
    rled::output::write_all_atomic(std::path::Path::new(dir), &refs)
}

/// The paper's §5 regenerated (`rled reproduce`): `(summary text, [(relative path, bytes)])`
/// with every file `rled reproduce --out` writes; with `out_dir`, they are also written
/// there. `source` names the scenario on the page (`None`: the built-in scenario's words).
#[pyfunction]
#[pyo3(signature = (scenario, quick = false, source = None, out_dir = None, threads = None, progress = true, force_large = false))]
#[allow(clippy::too_many_arguments)]
fn reproduce<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    quick: bool,
    source: Option<String>,
    out_dir: Option<String>,
    threads: Option<usize>,
    progress: bool,
    force_large: bool,
) -> PyResult<(String, Files<'py>)> {
    let s = scenario.inner.clone();
    let (text, files) = run(py, progress, threads, |watch| {
        if let Some(dir) = &out_dir {
            rled::output::check_dir("out_dir", std::path::Path::new(dir))?;
        }
        let plan = rled::reproduction::ReproducePlan::new(s, quick, source)?;
        let mut budget = Budget::new("reproduce", force_large);
        budget.threads(threads)?;
        plan.estimate(&mut budget)?;
        watch.budget(&budget, "reproduce")?;
        let r = rled::reproduction::run(&plan, watch)?;
        if let Some(dir) = &out_dir {
            write_into(dir, &r.files)?;
        }
        Ok((r.text().to_string(), r.files))
    })?;
    Ok((text, py_files(py, files)))
}

/// Tune the free gains (`rled tune`): `(tune.json text, [(file name, bytes)])` with every
/// file `rled tune --out` writes; with `out_dir`, they are also written there.
#[pyfunction]
#[pyo3(signature = (scenario, controllers = None, gammas = None, quick = false, out_dir = None, threads = None, progress = true, force_large = false))]
#[allow(clippy::too_many_arguments)]
fn tune<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    controllers: Option<Vec<String>>,
    gammas: Option<Vec<f64>>,
    quick: bool,
    out_dir: Option<String>,
    threads: Option<usize>,
    progress: bool,
    force_large: bool,
) -> PyResult<(String, Files<'py>)> {
    let mut s = scenario.inner.clone();
    let (text, files) = run(py, progress, threads, |watch| {
        let controllers = controllers
            .map(|c| {
                c.iter()
                    .enumerate()
                    .map(|(i, name)| match name.as_str() {
                        "rb" => Ok(rled_synth::ControllerKind::Rb),
                        "rbl" => Ok(rled_synth::ControllerKind::Rbl),
                        "ral" => Ok(rled_synth::ControllerKind::Ral),
                        other => Err(Error::input(
                            format!("controllers[{i}]"),
                            format!("{other:?}"),
                            "not rb, rbl or ral",
                        )),
                    })
                    .collect::<rled::Result<Vec<_>>>()
            })
            .transpose()?;
        if quick {
            rled::tuning::quick(&mut s);
        }
        let plan = rled::tuning::TunePlan::new(s, controllers, gammas, false, None, "")?;
        if let Some(dir) = &out_dir {
            rled::output::check_dir("out_dir", std::path::Path::new(dir))?;
        }
        let mut budget = Budget::new("tune", force_large);
        budget.threads(threads)?;
        rled::budget::tuning(&mut budget, &plan.designs(), &plan.scenario.tune)?;
        watch.budget(&budget, "tune.rounds")?;
        let r = rled::tuning::run(&plan, watch, &|_| {})?;
        if let Some(dir) = &out_dir {
            write_into(dir, &r.files)?;
        }
        Ok((String::from_utf8(json_bytes(&r.report)?)?, r.files))
    })?;
    Ok((text, py_files(py, files)))
}

/// The HTML report of a verify report or a `tune.json` given as JSON text (`rled report`):
/// writes `index.html`, the report, `figures/` and `traces/` into `out_dir` together and
/// returns the path of `index.html`.
#[pyfunction]
#[pyo3(signature = (report_json, out_dir, threads = None))]
fn report(
    py: Python<'_>,
    report_json: &str,
    out_dir: &str,
    threads: Option<usize>,
) -> PyResult<String> {
    run(py, true, threads, |watch| {
        let out = std::path::Path::new(out_dir);
        rled::output::check_dir("out_dir", out)?;
        let page = rled::pages::report_page("result", report_json, &|l| watch.note(l)).map_err(
            |e| match e.innermost() {
                // `result` is the text given, not a file: what is wrong with it is a
                // ValueError, as for any other text.
                Error::File { source: None, .. } => Error::Parse(e.to_string()),
                _ => e,
            },
        )?;
        let files: Vec<(String, Vec<u8>)> = page
            .files
            .into_iter()
            .map(|(n, b)| (n.display().to_string(), b))
            .collect();
        write_into(out_dir, &files)?;
        Ok(out.join("index.html").display().to_string())
    })
}

/// The `rled` version this module was built from.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _rled(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scenario>()?;
    let py = m.py();
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("FileError", py.get_type::<FileError>())?;
    // The message as the command line prints it, not OSError's `[Errno n] …: 'path'`
    // (which it would show once `filename` is set).
    py.get_type::<FileError>().setattr(
        "__str__",
        py.get_type::<PyBaseException>().getattr("__str__")?,
    )?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(bounds, m)?)?;
    m.add_function(wrap_pyfunction!(verify, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce, m)?)?;
    m.add_function(wrap_pyfunction!(report, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
