//! Rendering a set of figures to files and HTML blocks, and the tables `rled reproduce`
//! puts on its page (claims, bounds beside the paper's values).

use crate::figure::FigureError;
use crate::html::Block;
use crate::paper::{Claim, NamedFigure, fmt_g, ts_label};
use rled_bounds::BoundsReport;

/// A figure rendered both ways.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// File stem.
    pub stem: String,
    /// Caption.
    pub caption: String,
    /// The SVG document.
    pub svg: String,
    /// The PNG file's bytes.
    pub png: Vec<u8>,
    /// What is drawn (line styles, colours, markers), from the figure itself.
    pub key: String,
    /// The title.
    pub title: String,
}

/// Figures up to this many bytes of SVG are inlined in the page; larger ones are linked.
pub const INLINE_MAX: usize = 12_000;

impl Rendered {
    /// The page block that shows it: an image of `figures/<stem>.svg` (inline SVG when
    /// small), captioned by what it shows and by what is drawn.
    pub fn block(&self) -> Block {
        Block::Figure {
            src: format!("figures/{}.svg", self.stem),
            inline: (self.svg.len() <= INLINE_MAX).then(|| self.svg.clone()),
            alt: self.title.clone(),
            caption: format!(
                "{} {} ({}.png, {}.svg)",
                self.caption, self.key, self.stem, self.stem
            ),
        }
    }
}

/// Render one figure to SVG and PNG.
pub fn render(f: &NamedFigure) -> Result<Rendered, FigureError> {
    let scene = f.figure.scene()?;
    Ok(Rendered {
        stem: f.stem.clone(),
        caption: f.caption.clone(),
        svg: scene.to_svg(),
        png: f.figure.png_of(&scene)?,
        key: f.figure.key()?,
        title: f.figure.title().to_string(),
    })
}

/// The claims table: one row per claim, one pair of columns (numbers, verdict) per
/// sampling period. `sets[k]` are the claims at `ts[k]`, in the same order.
pub fn claims_table(ts: &[f64], sets: &[Vec<Claim>]) -> Block {
    let mut header = vec![
        "claim of §5".to_string(),
        "inequality".to_string(),
        "decided by run".to_string(),
    ];
    for &t in ts {
        header.push(format!("numbers at ts = {}", ts_label(t)));
        header.push(format!("ts = {}", ts_label(t)));
    }
    let n = sets.first().map_or(0, Vec::len);
    let rows = (0..n)
        .map(|i| {
            let c = &sets[0][i];
            let mut row = vec![
                (c.paper.clone(), String::new()),
                (c.inequality.clone(), String::new()),
                (c.decided_by.clone(), String::new()),
            ];
            for set in sets {
                let c = &set[i];
                row.push((c.numbers.clone(), String::new()));
                row.push(verdict_cell(c.holds));
            }
            row
        })
        .collect();
    Block::Cells {
        id: "claims".into(),
        header,
        rows,
    }
}

fn verdict_cell(holds: bool) -> (String, String) {
    if holds {
        ("holds".into(), "pass".into())
    } else {
        ("FAILS".into(), "fail".into())
    }
}

/// The claims as plain text (for the terminal and docs/results.md).
pub fn claims_text(ts: &[f64], sets: &[Vec<Claim>]) -> String {
    let mut o = String::new();
    let n = sets.first().map_or(0, Vec::len);
    let w = sets.first().map_or(0, |s| {
        s.iter().map(|c| c.id.chars().count()).max().unwrap_or(0)
    });
    o.push_str(&format!("{:<w$}", "claim"));
    for &t in ts {
        o.push_str(&format!("  {:>9}", ts_label(t)));
    }
    o.push_str("  inequality\n");
    for i in 0..n {
        let c = &sets[0][i];
        o.push_str(&format!("{:<w$}", c.id));
        for set in sets {
            o.push_str(&format!(
                "  {:>9}",
                if set[i].holds { "holds" } else { "FAILS" }
            ));
        }
        o.push_str(&format!("  {}\n", c.inequality));
    }
    o
}

/// The claims as a Markdown table (docs/results.md's).
pub fn claims_markdown(ts: &[f64], sets: &[Vec<Claim>]) -> String {
    let mut o = String::from("| claim | inequality |");
    for &t in ts {
        o.push_str(&format!(" ts = {} |", ts_label(t)));
    }
    o.push_str("\n|---|---|");
    for _ in ts {
        o.push_str("---|");
    }
    o.push('\n');
    let n = sets.first().map_or(0, Vec::len);
    for i in 0..n {
        let c = &sets[0][i];
        o.push_str(&format!(
            "| {} | {} |",
            c.id,
            c.inequality.replace('|', "\\|")
        ));
        for set in sets {
            let c = &set[i];
            o.push_str(&format!(
                " {} ({}) |",
                if c.holds { "holds" } else { "**fails**" },
                c.numbers.replace('|', "\\|")
            ));
        }
        o.push('\n');
    }
    o
}

/// ζ, ξ and λmax computed by `rled bounds` beside the paper's values.
pub fn bounds_table(
    b: &BoundsReport,
    paper_zeta: &[f64],
    paper_xi: &[f64],
    paper_lambda: f64,
) -> Block {
    let header = vec![
        "constant".to_string(),
        "fitted (full: ζ0, ξ0 free)".to_string(),
        "fitted (paper mode: ζ0 = ξ0 = 0)".to_string(),
        "paper".to_string(),
    ];
    let mut rows = Vec::new();
    let law = |k: rled_synth::ControllerKind| b.laws.iter().find(|l| l.controller == k);
    let fmt = |x: Option<f64>| x.map_or("-".into(), |v| format!("{v:.4}"));
    for kind in [
        rled_synth::ControllerKind::Rbl,
        rled_synth::ControllerKind::Ral,
    ] {
        let Some(l) = law(kind) else { continue };
        let name = kind.name().to_uppercase();
        if let Some(z) = &l.zeta {
            for i in (0..3).rev() {
                rows.push(vec![
                    (format!("{name} ζ{i}"), String::new()),
                    (fmt(z[0].applied.get(i).copied()), String::new()),
                    (fmt(z[1].applied.get(i).copied()), String::new()),
                    (fmt_g(paper_zeta[i]), String::new()),
                ]);
            }
        }
        for i in (0..5).rev() {
            rows.push(vec![
                (format!("{name} ξ{i}"), String::new()),
                (fmt(l.xi[0].applied.get(i).copied()), String::new()),
                (fmt(l.xi[1].applied.get(i).copied()), String::new()),
                (fmt_g(paper_xi[i]), String::new()),
            ]);
        }
        let pc = &l.paper_constants;
        let mut check = Vec::new();
        if let Some(z) = &pc.zeta {
            check.push(format!(
                "paper's ζ {} ({:.1} % of validation samples violated)",
                z.status,
                100.0 * z.fraction_violated
            ));
        }
        check.push(format!(
            "paper's ξ {} ({:.1} % violated)",
            pc.xi.status,
            100.0 * pc.xi.fraction_violated
        ));
        rows.push(vec![
            (
                format!("{name}: the paper's constants on the validation set"),
                String::new(),
            ),
            (check.join("; "), String::new()),
            (String::new(), String::new()),
            (String::new(), String::new()),
        ]);
    }
    for l in &b.lambda {
        rows.push(vec![
            (format!("λmin of M, {}", l.set), String::new()),
            (
                format!("{:.4}", l.min.best()),
                if l.min.best() <= 0.0 {
                    "fail".to_string()
                } else {
                    String::new()
                },
            ),
            (String::new(), String::new()),
            (String::new(), String::new()),
        ]);
        rows.push(vec![
            (format!("λmax of M, {}", l.set), String::new()),
            (format!("{:.4}", l.max.best()), String::new()),
            (String::new(), String::new()),
            (
                if l.set == "loaded" {
                    fmt_g(paper_lambda)
                } else {
                    "-".into()
                },
                String::new(),
            ),
        ]);
    }
    Block::Cells {
        id: "bounds".into(),
        header,
        rows,
    }
}

/// Warnings a bounds report deserves: `M` indefinite somewhere on a parameter set
/// (λmin ≤ 0), which a "pass" elsewhere would hide.
pub fn bounds_warnings(b: &BoundsReport) -> Vec<Block> {
    b.lambda
        .iter()
        .filter(|l| l.min.best() <= 0.0)
        .map(|l| {
            Block::Warning(format!(
                "λmin of M over {} ({}) is {:.4} ≤ 0: M is indefinite there, so parameter estimates in that set describe no physical arm, and the proof's premise λmin(M) > 0 fails on it.",
                l.set,
                l.description,
                l.min.best()
            ))
        })
        .collect()
}
