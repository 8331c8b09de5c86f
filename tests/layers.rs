//! The module graph's one rule for the CLI: a command module (`src/commands/<name>.rs`)
//! imports the library (`app`, `pages`, `tuning`, `verify_output`, `constants`, …) and the
//! shared helpers of `commands/mod.rs`, never another command module. The Python front end
//! (`python/`) depends on the same library, so whatever a second command needs from a first
//! belongs one level down.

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
