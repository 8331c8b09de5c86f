//! What the integration tests share: the `rled` binary, scratch directories, the
//! repository's files and the small scenario (`tests/data/small.toml`, which
//! `python/tests` reads too).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The small scenario: 3 s runs, six samples of one design (RBL, γ = 0.15), a short search.
pub const SMALL: &str = include_str!("../data/small.toml");

/// `rled ARGS` with the test process's environment.
pub fn rled(args: &[&str]) -> Output {
    rled_with(args, &[])
}

/// `rled ARGS` with `env` added to the environment.
pub fn rled_with(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rled"))
        .args(args)
        .envs(env.iter().copied())
        .output()
        .expect("the rled binary runs")
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A file of the repository.
pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// A path as `&str` (test paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A new, empty scratch directory, unique to this call (all tests run in one process, in
/// parallel: a counter keeps two calls with the same name apart).
pub fn tmpdir(name: &str) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("rled-test-{}-{n}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// [`SMALL`] with the tables of each of `overrides` (TOML) merged in, key by key, in turn.
pub fn small_with(overrides: &[&str]) -> String {
    fn merge(base: &mut toml::Table, over: toml::Table) {
        for (k, v) in over {
            match (base.get_mut(&k), v) {
                (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
                (_, v) => {
                    base.insert(k, v);
                }
            }
        }
    }
    let mut base: toml::Table = SMALL.parse().expect("tests/data/small.toml parses");
    for o in overrides {
        merge(&mut base, o.parse().expect("the overrides parse"));
    }
    toml::to_string(&base).expect("a table serialises")
}

/// [`SMALL`] followed by `extra` (more tables or keys of the last one), written to
/// `dir/small.toml`.
pub fn small(dir: &Path, extra: &str) -> PathBuf {
    let p = dir.join("small.toml");
    std::fs::write(&p, format!("{SMALL}{extra}")).unwrap();
    p
}

#[test]
fn scratch_directories_are_new_and_distinct() {
    let (a, b) = (tmpdir("same"), tmpdir("same"));
    assert_ne!(a, b);
    assert!(a.is_dir() && std::fs::read_dir(&a).unwrap().next().is_none());
}

#[test]
fn small_with_overrides_key_by_key() {
    let t: toml::Table = small_with(&[
        "[verify]\nsamples = 8\n[tune]\nrounds = 2\n",
        "[tune]\nrounds = 3",
    ])
    .parse()
    .unwrap();
    assert_eq!(t["verify"]["samples"].as_integer(), Some(8));
    assert_eq!(t["verify"]["worst_rows"].as_integer(), Some(3));
    assert_eq!(t["tune"]["rounds"].as_integer(), Some(3));
    assert_eq!(t["simulation"]["horizon"].as_float(), Some(3.0));
}
