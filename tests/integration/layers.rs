//! The module graph's rules (and, last, the build's: one feature set). In every crate the
//! modules form no import cycle (tests aside). For the CLI: a
//! command module (`src/commands/<name>.rs`) imports the library (`app`, `pages`,
//! `tuning`, `verify_output`, `constants`, …) and the shared helpers of
//! `commands/mod.rs`, never another command module. The Python front end (`python/`)
//! depends on the same library, so whatever a second command needs from a first belongs
//! one level down. For the library: its modules (`src/*.rs` but the front end's
//! `main.rs`, `lib.rs`, `cli.rs`) import each other without a cycle, and never a command.

use std::path::Path;

fn command_modules() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/commands");
    let mut out = Vec::new();
    for e in std::fs::read_dir(&dir).expect("src/commands") {
        let p = e.expect("entry").path();
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        if p.extension().is_some_and(|x| x == "rs") && name != "mod" {
            out.push((name, std::fs::read_to_string(&p).expect("read")));
        }
    }
    out.sort();
    out
}

/// Every way Rust can name module `m` of `commands` from a sibling or from the crate root.
fn references(text: &str, m: &str) -> Vec<String> {
    let pats = [
        format!("super::{m}::"),
        format!("super::{m};"),
        format!("super::{m}}}"),
        format!("super::{m},"),
        format!("super::{{{m}"),
        format!("commands::{m}::"),
        format!("commands::{m};"),
        format!("commands::{{{m}"),
    ];
    text.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .filter(|l| pats.iter().any(|p| l.contains(p.as_str())))
        .map(str::to_string)
        .collect()
}

#[test]
fn no_command_module_imports_another() {
    let mods = command_modules();
    assert!(
        mods.len() >= 8,
        "expected the command modules, found {:?}",
        mods.iter().map(|m| &m.0).collect::<Vec<_>>()
    );
    let mut bad = Vec::new();
    for (name, text) in &mods {
        for (other, _) in &mods {
            if other != name {
                for l in references(text, other) {
                    bad.push(format!("{name}.rs → {other}: {}", l.trim()));
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "command modules import each other:\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_check_sees_an_import() {
    // The detector itself: each spelling of a sibling import is found.
    for l in [
        "use super::report::{links, page_size};",
        "let r = super::verify::run(a);",
        "use crate::commands::merge::run;",
        "use super::{report, verify};",
    ] {
        let m = if l.contains("merge") {
            "merge"
        } else if l.contains("{report") || l.contains("report::") {
            "report"
        } else {
            "verify"
        };
        assert!(!references(l, m).is_empty(), "missed: {l}");
    }
    assert!(references("use crate::pages::links;", "report").is_empty());
}

/// The library modules of `src/` that module `text` names as `crate::<m>` outside comments
/// (`use crate::app;`, `crate::budget::cores()`, `use crate::{app, pages}`).
fn crate_references(text: &str, modules: &[String]) -> Vec<String> {
    let code: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .map(|l| format!("{l}\n"))
        .collect();
    modules
        .iter()
        .filter(|m| {
            let direct = [
                format!("crate::{m}::"),
                format!("crate::{m};"),
                format!("crate::{m},"),
                format!("crate::{m}}}"),
            ];
            let grouped = code.match_indices("crate::{").any(|(i, _)| {
                let rest = &code[i + "crate::{".len()..];
                let group = &rest[..rest.find('}').unwrap_or(rest.len())];
                group
                    .split(',')
                    .any(|item| item.trim().split("::").next() == Some(m.as_str()))
            });
            grouped || direct.iter().any(|p| code.contains(p.as_str()))
        })
        .cloned()
        .collect()
}

/// Each module of `mods` (name, text) with the other modules of the list it imports.
fn module_graph(mods: &[(String, String)]) -> Vec<(String, Vec<String>)> {
    let names: Vec<String> = mods.iter().map(|m| m.0.clone()).collect();
    mods.iter()
        .map(|(n, t)| {
            let deps = crate_references(t, &names)
                .into_iter()
                .filter(|d| d != n)
                .collect();
            (n.clone(), deps)
        })
        .collect()
}

/// The one module a cycle of `graph` passes through first, with the cycle, if any.
fn find_cycle(graph: &[(String, Vec<String>)]) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &[(String, Vec<String>)],
        path: &mut Vec<String>,
        done: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == n) {
            let mut c = path[i..].to_vec();
            c.push(n.to_string());
            return Some(c);
        }
        if done.iter().any(|d| d == n) {
            return None;
        }
        path.push(n.to_string());
        let edges = graph.iter().find(|(m, _)| m == n).map(|(_, e)| e.clone());
        for e in edges.unwrap_or_default() {
            if let Some(c) = visit(&e, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.push(n.to_string());
        None
    }
    let (mut path, mut done) = (Vec::new(), Vec::new());
    graph
        .iter()
        .find_map(|(n, _)| visit(n, graph, &mut path, &mut done))
}

/// The library modules of `src/` (everything but `main.rs`, `lib.rs`, `cli.rs` and
/// `commands/`, the front end) import each other without a cycle: whatever two modules
/// share lives in a third one below both.
#[test]
fn the_library_modules_form_no_cycle() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    for e in std::fs::read_dir(&dir).expect("src") {
        let p = e.expect("entry").path();
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        if p.extension().is_some_and(|x| x == "rs")
            && !["main", "lib", "cli"].contains(&name.as_str())
        {
            files.push((name, std::fs::read_to_string(&p).expect("read")));
        }
    }
    files.sort();
    let names: Vec<String> = files.iter().map(|f| f.0.clone()).collect();
    assert!(names.len() >= 10, "expected the library modules: {names:?}");
    let graph = module_graph(&files);
    assert!(
        graph
            .iter()
            .all(|(_, d)| !d.iter().any(|m| m == "commands")),
        "a library module imports the commands: {graph:?}"
    );
    if let Some(c) = find_cycle(&graph) {
        panic!(
            "the library modules import each other in a cycle: {}",
            c.join(" → ")
        );
    }
}

/// `text` without its `#[cfg(test)] mod … { … }` blocks (rustfmt closes such a module
/// with a `}` alone at the start of a line): a test may import any module of its crate.
fn without_test_modules(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines().peekable();
    while let Some(l) = lines.next() {
        let opens_test_module = l.trim() == "#[cfg(test)]"
            && lines.peek().is_some_and(|n| {
                let n = n.trim_start();
                (n.starts_with("mod ") || n.starts_with("pub mod ")) && n.ends_with('{')
            });
        if opens_test_module {
            for inner in lines.by_ref() {
                if inner == "}" {
                    break;
                }
            }
            continue;
        }
        out.push_str(l);
        out.push('\n');
    }
    out
}

/// The top-level modules of the crate whose sources are in `src` (a file `m.rs`, or a
/// folder `m/` with its files, is module `m`), with the text of their non-test code.
fn crate_modules(src: &Path) -> Vec<(String, String)> {
    fn read_all(p: &Path, out: &mut String) {
        if p.is_dir() {
            let mut entries: Vec<_> = std::fs::read_dir(p)
                .expect("dir")
                .map(|e| e.expect("entry").path())
                .collect();
            entries.sort();
            for e in entries {
                read_all(&e, out);
            }
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push_str(&without_test_modules(
                &std::fs::read_to_string(p).expect("read"),
            ));
        }
    }
    let mut mods = std::collections::BTreeMap::<String, String>::new();
    for e in std::fs::read_dir(src).expect("src") {
        let p = e.expect("entry").path();
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        if p.is_dir() || p.extension().is_some_and(|x| x == "rs") {
            read_all(&p, mods.entry(name).or_default());
        }
    }
    mods.into_iter().collect()
}

/// Inside every crate of the workspace the modules import each other without a cycle
/// (tests excepted): whatever two modules share lives in a third one below both. The
/// crate roots (`lib.rs`, `main.rs`) only declare and re-export.
#[test]
fn no_crate_has_an_import_cycle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut checked = 0;
    for krate in [
        "src",
        "synth/src",
        "bounds/src",
        "verify/src",
        "reports/src",
        "blas/src",
    ] {
        let mods: Vec<(String, String)> = crate_modules(&root.join(krate))
            .into_iter()
            .filter(|(n, _)| n != "lib" && n != "main")
            .collect();
        let names: Vec<&String> = mods.iter().map(|m| &m.0).collect();
        assert!(
            names.len() >= 2,
            "{krate}: expected modules, found {names:?}"
        );
        let graph = module_graph(&mods);
        if let Some(c) = find_cycle(&graph) {
            panic!(
                "{krate}: modules import each other in a cycle: {}",
                c.join(" → ")
            );
        }
        checked += 1;
    }
    assert_eq!(checked, 6);
}

#[test]
fn test_modules_are_left_out_of_the_graph() {
    let text = "use crate::a;\n#[cfg(test)]\nmod tests {\n    use crate::b;\n    fn f() {\n    }\n}\nuse crate::c;\n";
    let names: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
    assert_eq!(
        crate_references(&without_test_modules(text), &names),
        vec!["a".to_string(), "c".to_string()]
    );
}

#[test]
fn the_cycle_check_sees_a_cycle() {
    let names: Vec<String> = ["app", "budget", "pages"].map(String::from).to_vec();
    assert_eq!(
        crate_references(
            "use crate::{app, pages::links};\nlet n = crate::budget::cores();",
            &names
        ),
        names
    );
    assert!(crate_references("// crate::app::x\nuse rled_verify::app;", &names).is_empty());
    let g = |e: &[(&str, &[&str])]| -> Vec<(String, Vec<String>)> {
        e.iter()
            .map(|(n, d)| (n.to_string(), d.iter().map(|s| s.to_string()).collect()))
            .collect()
    };
    assert_eq!(
        find_cycle(&g(&[("a", &["b"]), ("b", &["c"]), ("c", &["a"])])),
        Some(vec!["a".into(), "b".into(), "c".into(), "a".into()])
    );
    assert_eq!(
        find_cycle(&g(&[("a", &["b", "c"]), ("b", &["c"]), ("c", &[])])),
        None
    );
}

/// `cargo tree`'s packages and their features, for the dependency kinds `edges`: one
/// `name version` key per package (a package built twice with different features would
/// show as two lines with one key; such a key keeps both feature lists, joined by " / ").
fn resolved_features(edges: &str) -> std::collections::BTreeMap<String, String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args(["tree", "--workspace", "--offline", "-e", edges])
        .args(["--prefix", "none", "-f", "{p}|{f}"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut map = std::collections::BTreeMap::<String, String>::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let line = line.trim_end().trim_end_matches(" (*)");
        let Some((package, features)) = line.split_once('|') else {
            continue;
        };
        // `name vX.Y.Z` without a path or `(proc-macro)` suffix.
        let key: Vec<&str> = package.split_whitespace().take(2).collect();
        let entry = map.entry(key.join(" ")).or_default();
        if entry.is_empty() {
            *entry = features.to_string();
        } else if !entry.split(" / ").any(|f| f == features) {
            *entry = format!("{entry} / {features}");
        }
    }
    map
}

/// Every package the normal build and the test build share is resolved with the same
/// features, so that `cargo build`, maturin's build of `python/` and `cargo test` share
/// their artifacts and CI compiles each once (a dev-dependency that switches on a feature
/// of a shared package rebuilt nearly all of them). The features such a dev-dependency
/// asks for are named for the normal build in the workspace's Cargo.toml.
#[test]
fn the_normal_and_the_test_build_resolve_the_same_features() {
    let normal = resolved_features("normal,build");
    let with_dev = resolved_features("normal,build,dev");
    assert!(
        normal.keys().any(|k| k.starts_with("serde v")),
        "cargo tree lists the dependencies: {normal:?}"
    );
    let differ: Vec<String> = normal
        .iter()
        .filter(|(k, f)| with_dev.get(*k) != Some(*f))
        .map(|(k, f)| {
            let dev = with_dev.get(k).map_or("absent", String::as_str);
            format!("{k}: [{f}] normally, [{dev}] in tests")
        })
        .collect();
    assert!(differ.is_empty(), "{differ:#?}");
}
