//! End-to-end tests of `rled reproduce` and `rled report`: every file listed is written,
//! every figure is a valid PNG/SVG of the stated size, not blank, with its title and axis
//! labels as text, and passes the figure checker (no legend over the data, no overlapping
//! or clipped text); index.html is well-formed, has no external references, links its
//! figures, is under 1 MB and has one claims row per claim; bad input exits 2 and writes
//! nothing.

use super::common::{self, rled, stderr};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A scratch path that does not exist yet (`rled reproduce --out` creates it).
fn tmpdir(name: &str) -> PathBuf {
    let d = common::tmpdir(&format!("reproduce-{name}"));
    std::fs::remove_dir(&d).unwrap();
    d
}

/// One `rled reproduce --quick` shared by the tests (it takes a few seconds in release).
fn quick() -> &'static (PathBuf, String) {
    static DIR: OnceLock<(PathBuf, String)> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tmpdir("quick");
        let o = rled(&["reproduce", "--quick", "--out", dir.to_str().unwrap()]);
        assert!(o.status.success(), "reproduce failed: {}", stderr(&o));
        (dir, String::from_utf8_lossy(&o.stdout).into_owned())
    })
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Decode a PNG: (width, height, pixels that are not the white background).
fn png_stats(path: &Path) -> (u32, u32, usize) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let ink = buf[..info.buffer_size()]
        .chunks(ch)
        .filter(|p| p.iter().take(3).any(|&c| c != 255))
        .count();
    (info.width, info.height, ink)
}

/// Un-escape the few entities plotters writes in SVG text.
fn svg_text(svg: &str) -> String {
    svg.replace("&amp;", "&")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
}

#[test]
fn reproduce_writes_every_file_it_lists() {
    let (dir, stdout) = quick();
    let report = json(&dir.join("report.json"));
    let files = report["files"].as_array().unwrap();
    assert!(files.len() > 100, "only {} files listed", files.len());
    for f in files {
        let p = dir.join(f.as_str().unwrap());
        let meta = std::fs::metadata(&p).unwrap_or_else(|_| panic!("{} missing", p.display()));
        assert!(meta.len() > 0, "{} is empty", p.display());
    }
    // No temporary files left behind.
    for sub in [dir.clone(), dir.join("figures"), dir.join("traces")] {
        for e in std::fs::read_dir(&sub).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.contains(".tmp-"), "leftover {name}");
        }
    }
    // The counterparts of Figures 2–14 at both periods, the sweep, the verify figures.
    for ts in ["1ms", "0.1ms"] {
        for run in [
            "w0-rbl-0.15",
            "rb",
            "rbl-1",
            "rbl-0.3",
            "rbl-0.15",
            "ral-1",
            "ral-0.3",
            "ral-0.15",
        ] {
            for what in ["position", "velocity", "voltage"] {
                let stem = format!("figures/{ts}-{run}-{what}.png");
                assert!(files.iter().any(|f| f == &stem), "{stem} not listed");
            }
            assert!(files.iter().any(|f| f == &format!("traces/{ts}-{run}.csv")));
        }
        for stem in [
            format!("figures/{ts}-ral-0.15-estimates.svg"),
            format!("figures/sweep-{ts}-ratio.svg"),
            format!("figures/sweep-{ts}-voltage.svg"),
        ] {
            assert!(files.iter().any(|f| f == &stem), "{stem} not listed");
        }
    }
    for stem in [
        "hist-rbl-0.15",
        "hist-rb",
        "sensitivity-ral-1",
        "witness-rbl-0.15-w",
        "witness-rbl-0.15-l2",
    ] {
        assert!(
            files.iter().any(|f| f == &format!("figures/{stem}.png")),
            "{stem} not listed"
        );
    }
    // The verify report beside it is a verify report `rled report` can read back.
    let v = json(&dir.join("verify.json"));
    assert_eq!(v["designs"].as_array().unwrap().len(), 7);
    // Stdout carries the claims table.
    assert!(
        stdout.contains("w0-near-zero") && stdout.contains("0.1 ms"),
        "{stdout}"
    );
}

#[test]
fn figures_are_valid_sized_inked_and_labelled() {
    let (dir, _) = quick();
    let figdir = dir.join("figures");
    let mut pngs = 0;
    for e in std::fs::read_dir(&figdir).unwrap() {
        let p = e.unwrap().path();
        match p.extension().and_then(|x| x.to_str()) {
            Some("png") => {
                let (w, h, ink) = png_stats(&p);
                assert_eq!((w, h), rled_reports::figure::SIZE, "{}", p.display());
                assert!(ink > 5_000, "{} nearly blank ({ink} pixels)", p.display());
                assert!(
                    p.with_extension("svg").exists(),
                    "{} has no SVG",
                    p.display()
                );
                pngs += 1;
            }
            Some("svg") => {
                let svg = std::fs::read_to_string(&p).unwrap();
                assert!(svg.trim_start().starts_with("<svg"), "{}", p.display());
                assert!(svg.contains("width=\"960\"") && svg.contains("height=\"540\""));
                assert!(svg.trim_end().ends_with("</svg>"));
                let text = svg_text(&svg);
                assert!(
                    text.contains("time t [s]") || text.contains("[-]") || text.contains("[s]"),
                    "{}: no axis label with a unit",
                    p.display()
                );
                assert!(
                    text.matches("<text").count() >= 6,
                    "{}: too little text",
                    p.display()
                );
            }
            _ => {}
        }
    }
    assert!(pngs > 50, "only {pngs} PNG figures");
    // Titles and axis labels of a few figures, exactly.
    for (file, texts) in [
        (
            "1ms-rbl-0.15-position.svg",
            &[
                "Position errors: RBL controller (γ = 0.15) (ts = 1 ms)",
                "time t [s]",
                "position error e [rad]",
                "e of link 1",
                "e of link 2",
            ][..],
        ),
        (
            "0.1ms-rb-voltage.svg",
            &[
                "Input voltages: RB controller (γ = ∞) (ts = 0.1 ms)",
                "voltage v [V]",
                "v1 (motor 1)",
            ][..],
        ),
        (
            "1ms-ral-0.15-estimates.svg",
            &[
                "Estimated parameters: RAL controller (γ = 0.15) (ts = 1 ms)",
                "â_i / a_i(250 g) [-]",
                "real value a(250 g)",
            ][..],
        ),
        (
            "sweep-1ms-ratio.svg",
            &["design γ [-]", "‖z‖_T / ‖w‖_T [-]", "ratio = γ"][..],
        ),
        ("hist-rbl-0.3.svg", &["γ_eff [-]", "samples", "γ = 0.3"][..]),
        (
            "sensitivity-rbl-0.15.svg",
            &["sampling period ts [s]", "max γ_eff [-]", "γ = 0.15"][..],
        ),
        (
            "witness-ral-0.15-w.svg",
            &["torque disturbance w [N·m]", "time t [s]"][..],
        ),
    ] {
        let svg = svg_text(&std::fs::read_to_string(figdir.join(file)).unwrap());
        for t in texts {
            assert!(svg.contains(t), "{file} lacks {t:?}");
        }
    }
}

/// Run the figure checker over every SVG in `dir` (at least `min` of them).
fn assert_checked(dir: &Path, min: usize) {
    let mut n = 0;
    let mut bad = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "svg") {
            n += 1;
            let problems = rled_reports::check::check_svg(&std::fs::read_to_string(&p).unwrap());
            if !problems.is_empty() {
                bad.push(format!("{}: {}", p.display(), problems.join("; ")));
            }
        }
    }
    assert!(n >= min, "only {n} figures in {}", dir.display());
    assert!(
        bad.is_empty(),
        "{} of {n} figures fail:\n{}",
        bad.len(),
        bad.join("\n")
    );
}

/// Every `href` and `src` of a page names a file beside it.
fn assert_links_resolve(dir: &Path, html: &str) -> usize {
    let mut n = 0;
    for attr in ["href=\"", "src=\""] {
        for part in html.split(attr).skip(1) {
            let target = &part[..part.find('"').unwrap()];
            assert!(dir.join(target).exists(), "link to missing {target}");
            n += 1;
        }
    }
    n
}

/// A copy of `examples/{example}` in a fresh directory beside a copy of its URDF, with
/// each `(from, to)` of `replace` applied and `extra` TOML appended.
fn example_variant(
    name: &str,
    example: &str,
    urdf: &str,
    replace: &[(&str, &str)],
    extra: &str,
) -> PathBuf {
    let dir = tmpdir(name);
    std::fs::create_dir_all(&dir).unwrap();
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    std::fs::copy(examples.join(urdf), dir.join(urdf)).unwrap();
    let mut text = std::fs::read_to_string(examples.join(example)).unwrap();
    for (from, to) in replace {
        assert!(text.contains(from), "{example} lacks {from:?}");
        text = text.replacen(from, to, 1);
    }
    text.push_str(extra);
    let path = dir.join(example);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn every_reproduce_figure_passes_the_checker() {
    let (dir, stdout) = quick();
    assert_checked(&dir.join("figures"), 80);
    // The page size is reported.
    assert!(stdout.contains("kB, figures linked"), "{stdout}");
}

/// A light well-formedness check: every element opened is closed in order (void elements
/// and self-closing tags aside), attributes are quoted.
fn check_well_formed(html: &str) -> Result<usize, String> {
    const VOID: [&str; 6] = ["meta", "br", "hr", "img", "input", "link"];
    let mut stack: Vec<String> = Vec::new();
    let mut rest = html;
    let mut elements = 0;
    while let Some(i) = rest.find('<') {
        rest = &rest[i..];
        let end = rest.find('>').ok_or("unterminated tag")?;
        let tag = &rest[1..end];
        rest = &rest[end + 1..];
        if tag.starts_with('!') || tag.starts_with('?') {
            continue;
        }
        if let Some(name) = tag.strip_prefix('/') {
            let name = name.trim().to_ascii_lowercase();
            match stack.pop() {
                Some(open) if open == name => {}
                other => return Err(format!("</{name}> closes {other:?}")),
            }
            continue;
        }
        let name: String = tag
            .chars()
            .take_while(|c| !c.is_whitespace() && *c != '/')
            .collect::<String>()
            .to_ascii_lowercase();
        if name.is_empty() {
            return Err(format!("bad tag <{tag}>"));
        }
        if tag.matches('"').count() % 2 != 0 {
            return Err(format!("unbalanced quotes in <{tag}>"));
        }
        elements += 1;
        if tag.ends_with('/') || VOID.contains(&name.as_str()) {
            continue;
        }
        if name == "style" {
            let close = rest.find("</style>").ok_or("unclosed style")?;
            rest = &rest[close + "</style>".len()..];
            continue;
        }
        stack.push(name);
    }
    if stack.is_empty() {
        Ok(elements)
    } else {
        Err(format!("unclosed: {stack:?}"))
    }
}

#[test]
fn index_html_is_self_contained_with_one_row_per_claim() {
    let (dir, _) = quick();
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    let n = check_well_formed(&html).unwrap_or_else(|e| panic!("index.html: {e}"));
    assert!(n > 1000, "only {n} elements");
    for external in [
        "<script",
        "<link",
        "src=\"http",
        "href=\"http",
        "@import",
        "url(",
        "<iframe",
    ] {
        assert!(!html.contains(external), "external reference {external:?}");
    }
    // Every figure on the page, as a linked file (or inline when small); the page stays
    // small (the issue's target: under 1 MB without losing a figure).
    let figures = std::fs::read_dir(dir.join("figures"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "svg")
        })
        .count();
    assert_eq!(html.matches("<figure>").count(), figures);
    assert!(html.len() < 1_000_000, "index.html is {} bytes", html.len());
    for part in html.split("src=\"").skip(1) {
        let src = &part[..part.find('"').unwrap()];
        assert!(dir.join(src).exists(), "image of missing {src}");
    }
    // Claims first, the scenario collapsed at the end.
    let claims_at = html.find("<table id=\"claims\">").unwrap();
    let details_at = html.find("<details>").expect("scenario in <details>");
    assert!(claims_at < details_at);
    assert!(html[details_at..].contains("Scenario"));
    // The claims table: one row per claim of report.json, both periods.
    let report = json(&dir.join("report.json"));
    let periods = report["periods"].as_array().unwrap();
    assert_eq!(periods.len(), 2);
    let claims = periods[0]["claims"].as_array().unwrap();
    assert_eq!(claims.len(), periods[1]["claims"].as_array().unwrap().len());
    assert!(claims.len() >= 13, "{} claims", claims.len());
    let start = html.find("<table id=\"claims\">").expect("claims table");
    let table = &html[start..start + html[start..].find("</table>").unwrap()];
    let rows = table.matches("<tr>").count() - 1; // header row
    assert_eq!(rows, claims.len());
    // Rows in the order of report.json, each with its decided-by run.
    let mut at = 0;
    for c in claims {
        let by = c["decided_by"].as_str().unwrap().replace('&', "&amp;");
        let pos = table[at..]
            .find(&format!("<td>{by}</td>"))
            .unwrap_or_else(|| panic!("row for {} missing", c["id"]));
        at += pos + 1;
    }
    // Each row has a verdict cell per period.
    assert_eq!(
        table.matches("<td class=\"pass\">").count() + table.matches("<td class=\"fail\">").count(),
        2 * claims.len()
    );
    // The links point at files that exist beside the page.
    for part in html.split("href=\"").skip(1) {
        let href = &part[..part.find('"').unwrap()];
        assert!(dir.join(href).exists(), "link to missing {href}");
    }
    for section in [
        "Bounds beside the paper",
        "Verification",
        "Scenario",
        "bounds.json",
        "verify.json",
    ] {
        assert!(html.contains(section), "index.html lacks {section:?}");
    }
}

#[test]
fn claims_are_computed_from_the_runs_not_asserted() {
    let (dir, _) = quick();
    let report = json(&dir.join("report.json"));
    for p in report["periods"].as_array().unwrap() {
        let runs = p["runs"].as_array().unwrap();
        let ss = |id: &str| -> f64 {
            let r = runs.iter().find(|r| r["id"] == id).unwrap();
            r["summary"]["steady_state"]["max_abs_e"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .fold(0.0, f64::max)
        };
        let claim = |id: &str| -> bool {
            p["claims"]
                .as_array()
                .unwrap()
                .iter()
                .find(|c| c["id"] == id)
                .unwrap()["holds"]
                .as_bool()
                .unwrap()
        };
        // Recompute two claims from the stored summaries.
        assert_eq!(
            claim("rbl-monotone"),
            ss("rbl-1") > ss("rbl-0.3") && ss("rbl-0.3") > ss("rbl-0.15")
        );
        assert_eq!(claim("ral-beats-rbl"), ss("ral-1") <= 0.8 * ss("rbl-1"));
        for id in [
            "rbl-1", "rbl-0.3", "rbl-0.15", "ral-1", "ral-0.3", "ral-0.15",
        ] {
            let r = runs.iter().find(|r| r["id"] == id).unwrap();
            assert_eq!(
                claim(&format!("l2-{id}")),
                r["summary"]["spec_holds"].as_bool().unwrap()
            );
        }
    }
}

#[test]
fn report_draws_a_verify_report() {
    let (dir, _) = quick();
    let out = tmpdir("report");
    let o = rled(&[
        "report",
        dir.join("verify.json").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    check_well_formed(&html).unwrap();
    assert!(html.contains("<table id=\"verdicts\">"));
    // Verdicts first, the scenario collapsed after them.
    assert!(html.find("<table id=\"verdicts\">").unwrap() < html.find("<details>").unwrap());
    assert!(html.contains("diverged samples"));
    // Every figure `report` draws passes the checker.
    assert_checked(&out.join("figures"), 10);
    assert!(out.join("report.json").exists());
    for stem in [
        "hist-ral-0.15",
        "sensitivity-rbl-1",
        "witness-ral-1-response",
    ] {
        let (w, h, ink) = png_stats(&out.join(format!("figures/{stem}.png")));
        assert_eq!((w, h), (960, 540));
        assert!(ink > 5_000);
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    // --out is a file.
    let d = tmpdir("bad");
    std::fs::create_dir_all(&d).unwrap();
    let file = d.join("not-a-dir");
    std::fs::write(&file, "x").unwrap();
    let o = rled(&["reproduce", "--quick", "--out", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--out") && stderr(&o).lines().count() == 1,
        "{}",
        stderr(&o)
    );
    // report: a missing file, a non-report, a reproduce summary.
    let out = d.join("out");
    let junk = d.join("junk.json");
    std::fs::write(&junk, "{\"a\": 1}").unwrap();
    for (args, needle) in [
        (
            vec!["report", "/nonexistent/r.json", "--out"],
            "cannot read",
        ),
        (
            vec!["report", junk.to_str().unwrap(), "--out"],
            "not a verify report",
        ),
    ] {
        let mut a = args.clone();
        a.push(out.to_str().unwrap());
        let o = rled(&a);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{a:?}: {}", stderr(&o));
        assert!(!out.exists(), "{a:?} wrote {}", out.display());
    }
    let (qdir, _) = quick();
    let o = rled(&[
        "report",
        qdir.join("report.json").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("verify.json"), "{}", stderr(&o));
    assert!(!out.exists());
    // A scenario file that does not exist.
    let out2 = d.join("out2");
    let o = rled(&[
        "reproduce",
        "--quick",
        "--config",
        "/nonexistent/s.toml",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("/nonexistent/s.toml"), "{}", stderr(&o));
    assert!(!out2.exists());
    // A run past the limits: refused before any work, naming the field, nothing written.
    let huge = d.join("huge.toml");
    std::fs::write(&huge, "[simulation]\nhorizon = 1e7\n").unwrap();
    let out3 = d.join("out3");
    let o = rled(&[
        "reproduce",
        "--quick",
        "--config",
        huge.to_str().unwrap(),
        "--out",
        out3.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // 10⁷ s / 1 ms (the first §5 period) × 10 substeps × 4 stages.
    assert!(
        stderr(&o)
            .starts_with("error: simulation.horizon = 10000000: one run needs 4.00e11 RK4 stages")
            && stderr(&o).lines().count() == 1,
        "{}",
        stderr(&o)
    );
    assert!(!out3.exists());
    // Unknown flag.
    let o = rled(&["reproduce", "--budget", "3"]);
    assert_eq!(o.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn reproduce_on_a_chain_arm_passes_the_checker_and_states_its_budget() {
    // examples/arm3.toml (3 joints, ts = 0.1 ms) with the §5 runs shortened to 2.5 s (one
    // period of the reference) and the verify distribution to 2 s of w and a 0.5 s tail, so
    // that CI can afford it (the file's 10 s runs took this test over 3 minutes).
    let cfg = example_variant(
        "arm3",
        "arm3.toml",
        "arm3.urdf",
        &[(
            "[simulation]\nts = 0.0001",
            "[simulation]\nts = 0.0001\nhorizon = 2.5",
        )],
        "\n[verify.distribution]\nhorizon = 2.0\ntail = 0.5\n",
    );
    let out = cfg.parent().unwrap().join("out");
    let o = rled(&[
        "reproduce",
        "--quick",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "reproduce failed: {}", stderr(&o));
    // A job this long announces its estimate first.
    assert!(
        stderr(&o).starts_with("rled reproduce: estimated run time about "),
        "{}",
        stderr(&o)
    );
    assert_checked(&out.join("figures"), 60);
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    check_well_formed(&html).unwrap_or_else(|e| panic!("index.html: {e}"));
    assert!(assert_links_resolve(&out, &html) > 100);
    let figures = std::fs::read_dir(out.join("figures"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "svg")
        })
        .count();
    assert_eq!(html.matches("<figure>").count(), figures);
    // What the verify pass ran is what the page and report.json say it ran.
    let report = json(&out.join("report.json"));
    let verify = json(&out.join("verify.json"));
    let samples = verify["samples"].as_u64().unwrap();
    assert!(html.contains(&format!("N = {samples} Monte-Carlo samples per design")));
    match report.get("verify_scaled") {
        Some(sc) => {
            let changed = sc["changed"].as_array().unwrap();
            assert!(!changed.is_empty());
            for c in changed {
                assert!(html.contains(c.as_str().unwrap()), "page lacks {c}");
            }
            if let Some(c) = changed
                .iter()
                .filter_map(|c| c.as_str()?.strip_prefix("verify.samples "))
                .next()
            {
                assert!(c.ends_with(&format!("→ {samples}")), "{c} vs N = {samples}");
            }
        }
        None => assert!(!html.contains("verify budget is scaled")),
    }
    // The γ sweeps mark each diverged design on the figure.
    let sweep = &report["periods"][0]["sweep"];
    let diverged = sweep
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["outcome"] != "completed")
        .count();
    let svg = svg_text(&std::fs::read_to_string(out.join("figures/sweep-1ms-ratio.svg")).unwrap());
    assert_eq!(
        svg.contains(" diverged</text>"),
        diverged > 0,
        "{diverged} diverged"
    );
    let _ = std::fs::remove_dir_all(cfg.parent().unwrap());
}

#[test]
fn report_of_the_six_joint_example_passes_the_checker() {
    // examples/arm6.toml with a 2.5 s run (one period of the reference) and a verify of
    // three designs, 3 samples of 2 s + 0.5 s each, a search of one CMA-ES generation and
    // one sensitivity period, so that CI can afford it.
    let cfg = example_variant(
        "arm6",
        "arm6.toml",
        "arm6.urdf",
        &[(
            "[simulation]\nts = 0.0001",
            "[simulation]\nts = 0.0001\nhorizon = 2.5",
        )],
        r#"
[verify]
controllers = ["rb", "rbl", "ral"]
gammas = [0.3]
samples = 3
validate = 1
dissipation = false

[verify.distribution]
horizon = 2.0
tail = 0.5

[verify.search]
energy_levels = [1.0]
segments = [4]
evaluations_per_stage = 4
population = 4
starts = 1

[verify.sensitivity]
ts = [1e-3]
ts_min = 5e-4
ts_max = 2e-3
bisection_steps = 0
probes = 1
samples = 0
"#,
    );
    let dir = cfg.parent().unwrap();
    let v = dir.join("verify.json");
    let o = rled(&[
        "verify",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        v.to_str().unwrap(),
    ]);
    // 0: nothing falsified, 1: something falsified; either way a report.
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
    let out = dir.join("report");
    let o = rled(&[
        "report",
        v.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A histogram per design, a sensitivity figure per γ design, the witnesses' figures.
    assert_checked(&out.join("figures"), 5);
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    check_well_formed(&html).unwrap_or_else(|e| panic!("index.html: {e}"));
    assert_links_resolve(&out, &html);
    for stem in [
        "hist-rb",
        "hist-rbl-0.3",
        "hist-ral-0.3",
        "sensitivity-rbl-0.3",
    ] {
        assert!(out.join(format!("figures/{stem}.svg")).exists(), "{stem}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// `rled simulate --json` of `args`.
fn simulated(args: &[&str]) -> serde_json::Value {
    let mut a = vec!["simulate", "--json"];
    a.extend(args);
    let o = rled(&a);
    assert!(o.status.success(), "{a:?}: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// The bench section's runs are what `rled simulate` runs: the paper's gains on the built-in
/// bench profile (`--config examples/bench.toml`) and on the ideal loop (the built-in
/// scenario), the same L2 figures and peak voltages; its verify reports ran on the bench
/// with margins.
#[test]
fn the_bench_section_runs_what_simulate_runs() {
    let (dir, stdout) = quick();
    assert!(stdout.contains("on the bench"), "{stdout}");
    let report = json(&dir.join("report.json"));
    let designs = report["bench"]["designs"].as_array().unwrap();
    assert_eq!(designs.len(), 6, "RBL and RAL at the paper's three γ");
    let bench = common::repo("examples/bench.toml");
    for d in designs {
        let id = d["id"].as_str().unwrap();
        let (c, g) = id.split_once('-').unwrap();
        let on_bench = simulated(&[
            "--config",
            bench.to_str().unwrap(),
            "--controller",
            c,
            "--gamma",
            g,
        ]);
        let ideal = simulated(&["--controller", c, "--gamma", g]);
        for (row, sim) in [(&d["bench"], &on_bench), (&d["ideal"], &ideal)] {
            assert_eq!(
                row["l2"]["eps0_required"], sim["l2"]["eps0_required"],
                "{id}"
            );
            assert_eq!(row["l2"]["ratio"], sim["l2"]["ratio"], "{id}");
            assert_eq!(row["peak_voltage"], sim["peak_voltage"], "{id}");
        }
        // The bench limits the voltage to 48 V; the ideal loop does not.
        for v in d["bench"]["peak_voltage"].as_array().unwrap() {
            assert!(v.as_f64().unwrap() <= 48.0, "{id}: {v}");
        }
        let v = json(&dir.join(d["verify"].as_str().unwrap()));
        assert_eq!(v["scenario"]["simulation"]["measurement"]["delay"], 0.001);
        assert_eq!(
            v["designs"][0]["margins"]["axes"].as_array().unwrap().len(),
            3
        );
        assert_eq!(d["margins"].as_array().unwrap().len(), 3);
    }
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert!(html.contains("On the bench"));
}

/// `--tuned DIR` adds each tuned scenario's design to the bench section, run as its own file
/// runs on the bench; a tuned file for another arm is refused before any work.
#[test]
fn tuned_designs_join_the_bench_section() {
    let d = common::tmpdir("reproduce-tuned");
    let tuned = d.join("tuned");
    std::fs::create_dir_all(&tuned).unwrap();
    // A tuned design is a scenario file: the bench profile with other gains.
    let profile = std::fs::read_to_string(common::repo("examples/bench.toml")).unwrap();
    let file = tuned.join("tuned-rbl-1.toml");
    std::fs::write(
        &file,
        format!("{profile}\n[controller]\nkind = \"rbl\"\n[gains]\ngamma = 1.0\nalpha1 = 5.0\nalpha3 = 100.0\n"),
    )
    .unwrap();
    let out = d.join("out");
    let o = rled(&[
        "reproduce",
        "--quick",
        "--tuned",
        tuned.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report = json(&out.join("report.json"));
    let designs = report["bench"]["designs"].as_array().unwrap();
    assert_eq!(designs.len(), 7);
    let last = &designs[6];
    assert_eq!(last["id"], "tuned-rbl-1");
    let sim = simulated(&["--config", file.to_str().unwrap()]);
    assert_eq!(
        last["bench"]["l2"]["eps0_required"],
        sim["l2"]["eps0_required"]
    );
    assert_eq!(last["bench"]["peak_voltage"], sim["peak_voltage"]);

    // Another arm's tuned file: exit 2 naming --tuned, nothing written.
    let other = d.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(
        other.join("tuned.toml"),
        "[motors]\nresistance = [6.0, 8.9]\n",
    )
    .unwrap();
    let out2 = d.join("out2");
    let o = rled(&[
        "reproduce",
        "--quick",
        "--tuned",
        other.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--tuned") && stderr(&o).lines().count() == 1,
        "{}",
        stderr(&o)
    );
    assert!(!out2.exists());
    let _ = std::fs::remove_dir_all(&d);
}
