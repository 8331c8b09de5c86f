//! Files in and out. Inputs are read whole up to a size limit ([`read_input`]). Writing
//! results: every output path is checked before any work ([`check_file`],
//! [`check_dir`]); at the end, all files of one command are written to temporary names
//! beside their targets and renamed into place only when all have been written
//! ([`write_set`]), so a failed or interrupted run leaves no file, and never half of a
//! command's outputs.

use crate::error::Error;
use std::path::{Path, PathBuf};

fn parent_of(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// Whether a file can be created in the existing directory `dir` (by creating and removing
/// an empty probe file: permission bits do not tell for root, ACLs or read-only mounts).
fn writable(dir: &Path) -> bool {
    let probe = dir.join(format!(".rled-probe-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            true
        }
        Err(e) => e.kind() == std::io::ErrorKind::AlreadyExists,
    }
}

/// Check, before the work, that `flag` (e.g. `--out`) can be written as a file at `path`:
/// not a directory, in an existing directory that accepts new files.
pub fn check_file(flag: &str, path: &Path) -> crate::Result<()> {
    if path.file_name().is_none() {
        return Err(Error::output(flag, path, "not a file path"));
    }
    if path.is_dir() {
        return Err(Error::output(
            flag,
            path,
            "is a directory; a file name is wanted here",
        ));
    }
    // The file is replaced by a rename: refuse to replace a device, FIFO or socket
    // (`--out /dev/null` would otherwise become a regular file).
    if let Ok(m) = std::fs::symlink_metadata(path) {
        if !m.is_file() && !m.file_type().is_symlink() {
            return Err(Error::output(
                flag,
                path,
                "exists and is not a regular file (outputs replace the file)",
            ));
        }
    }
    let dir = parent_of(path);
    if !dir.exists() {
        let why = format!("directory {} does not exist", dir.display());
        return Err(Error::output(flag, path, why));
    }
    if !dir.is_dir() {
        return Err(Error::output(
            flag,
            path,
            format!("{} is not a directory", dir.display()),
        ));
    }
    if !writable(dir) {
        let why = format!(
            "cannot create files in {} (permission denied or read-only)",
            dir.display()
        );
        return Err(Error::output(flag, path, why));
    }
    Ok(())
}

/// Check, before the work, that `flag` (e.g. `--witness-dir`) can be used as a directory:
/// an existing writable directory, or a path whose nearest existing ancestor is one (it is
/// created when the outputs are written).
pub fn check_dir(flag: &str, dir: &Path) -> crate::Result<()> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(Error::output(flag, dir, "exists and is not a directory"));
        }
        if !writable(dir) {
            return Err(Error::output(
                flag,
                dir,
                "cannot create files in it (permission denied or read-only)",
            ));
        }
        return Ok(());
    }
    let mut up = parent_of(dir);
    loop {
        if up.exists() {
            if !up.is_dir() {
                return Err(Error::output(
                    flag,
                    dir,
                    format!("{} is not a directory", up.display()),
                ));
            }
            if !writable(up) {
                let why = format!(
                    "cannot create it in {} (permission denied or read-only)",
                    up.display()
                );
                return Err(Error::output(flag, dir, why));
            }
            return Ok(());
        }
        match up.parent().filter(|p| !p.as_os_str().is_empty()) {
            Some(p) => up = p,
            None => return Ok(()),
        }
    }
}

/// Refuse two output flags naming the same path.
pub fn check_distinct(paths: &[(&str, Option<&Path>)]) -> crate::Result<()> {
    for (i, (fa, a)) in paths.iter().enumerate() {
        for (fb, b) in &paths[..i] {
            if let (Some(a), Some(b)) = (a, b) {
                if a == b {
                    return Err(Error::argument(
                        *fa,
                        a.display(),
                        format!("the same path as {fb}"),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Check the output flags of `verify` and `merge` before the work.
pub fn check_outputs(
    out: Option<&Path>,
    junit: Option<&Path>,
    witness_dir: Option<&Path>,
) -> crate::Result<()> {
    check_distinct(&[
        ("--out", out),
        ("--junit", junit),
        ("--witness-dir", witness_dir),
    ])?;
    if let Some(p) = out {
        check_file("--out", p)?;
    }
    if let Some(p) = junit {
        check_file("--junit", p)?;
    }
    if let Some(p) = witness_dir {
        check_dir("--witness-dir", p)?;
    }
    Ok(())
}

/// Write every `(path, contents)` atomically and together: missing directories are
/// created, every file is written under a temporary name beside its target, and only when
/// all have been written are they renamed into place. On failure, the temporary files and
/// the directories created here are removed, and the error names the target, never the
/// temporary name.
pub fn write_set(files: &[(PathBuf, Vec<u8>)]) -> crate::Result<()> {
    // Two contents for one path would leave whichever staged last: a bug of the caller.
    let mut paths: Vec<&PathBuf> = files.iter().map(|(p, _)| p).collect();
    paths.sort();
    if let Some(w) = paths.windows(2).find(|w| w[0] == w[1]) {
        return Err(crate::Error::Internal(format!(
            "two files of one output are named {}",
            w[0].display()
        )));
    }
    let pid = std::process::id();
    let mut created: Vec<PathBuf> = Vec::new();
    let mut staged: Vec<(PathBuf, &Path)> = Vec::with_capacity(files.len());
    let undo = |staged: &[(PathBuf, &Path)], created: &[PathBuf]| {
        for (t, _) in staged {
            let _ = std::fs::remove_file(t);
        }
        for d in created.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
    };
    for (path, contents) in files {
        let dir = parent_of(path);
        if !dir.exists() {
            let mut missing = vec![dir.to_path_buf()];
            let mut up = dir;
            while let Some(p) = up.parent().filter(|p| !p.as_os_str().is_empty()) {
                if p.exists() {
                    break;
                }
                missing.push(p.to_path_buf());
                up = p;
            }
            if let Err(e) = std::fs::create_dir_all(dir) {
                undo(&staged, &created);
                return Err(Error::io("cannot create directory", dir, e));
            }
            created.extend(missing.into_iter().rev());
        }
        let Some(name) = path.file_name() else {
            undo(&staged, &created);
            let message = format!("{} is not a file path", path.display());
            return Err(Error::file(path, "not a file path", None, message));
        };
        let tmp = dir.join(format!(".{}.tmp-{pid}", name.to_string_lossy()));
        if let Err(e) = std::fs::write(&tmp, contents) {
            let _ = std::fs::remove_file(&tmp);
            undo(&staged, &created);
            return Err(Error::io("cannot write", path, e));
        }
        staged.push((tmp, path));
    }
    for (i, (tmp, target)) in staged.iter().enumerate() {
        if let Err(e) = std::fs::rename(tmp, target) {
            // Files already renamed stay (a rename of a fully written file cannot be
            // undone safely); the rest are removed.
            undo(&staged[i..], &[]);
            let message = format!("cannot move {} into place: {e}", target.display());
            return Err(Error::file(target, e.to_string(), Some(e), message));
        }
    }
    Ok(())
}

/// Write `contents` to `path` atomically (temporary file + rename).
pub fn write_atomic(path: &Path, contents: &[u8]) -> crate::Result<()> {
    write_set(&[(path.to_path_buf(), contents.to_vec())])
}

/// Write several files into `dir` (created if missing), together (see [`write_set`]).
pub fn write_all_atomic(dir: &Path, files: &[(&str, Vec<u8>)]) -> crate::Result<()> {
    let set: Vec<(PathBuf, Vec<u8>)> = files
        .iter()
        .map(|(n, b)| (dir.join(n), b.clone()))
        .collect();
    write_set(&set)
}

/// Pretty JSON with a trailing newline.
pub fn json_bytes<T: serde::Serialize>(value: &T) -> crate::Result<Vec<u8>> {
    let mut v = serde_json::to_vec_pretty(value)?;
    v.push(b'\n');
    Ok(v)
}

/// Largest input file read (scenario, URDF, bounds.json, verify reports): 1 GiB. Reading
/// stops there, so `--config /dev/zero` is refused instead of filling the memory.
pub const MAX_INPUT_BYTES: u64 = 1 << 30;

/// Read a whole input file as text, at most [`MAX_INPUT_BYTES`]; the errors name the file.
pub fn read_input(path: &std::path::Path) -> std::io::Result<String> {
    use std::io::Read;
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(MAX_INPUT_BYTES + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > MAX_INPUT_BYTES {
        return Err(std::io::Error::other(format!(
            "larger than {} GiB (the limit for an input file)",
            MAX_INPUT_BYTES >> 30
        )));
    }
    Ok(text)
}
