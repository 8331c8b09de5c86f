//! Figures are valid PNG/SVG of the stated size, are not blank, and carry their text.

use rled_reports::figure::SIZE;
use rled_reports::html::{Block, document};
use rled_reports::{Figure, Histogram, LinePlot, Series};

fn sample_line() -> Figure {
    let t: Vec<f64> = (0..500).map(|i| i as f64 * 0.02).collect();
    Figure::Line(LinePlot {
        title: "Position errors: RBL (γ = 0.15)".into(),
        x_label: "time t [s]".into(),
        y_label: "e [rad]".into(),
        series: vec![
            Series::line(
                "e1",
                t.clone(),
                t.iter().map(|x| 0.01 * (3.0 * x).sin()).collect(),
            ),
            Series::line(
                "e2",
                t.clone(),
                t.iter().map(|x| 0.004 * (2.0 * x).cos()).collect(),
            ),
        ],
        hlines: vec![(0.0, String::new())],
        vlines: vec![],
        log_x: false,
    })
}

/// Decode a PNG and return (width, height, number of non-white pixels).
fn png_stats(path: &std::path::Path) -> (u32, u32, usize) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let bytes = &buf[..info.buffer_size()];
    let ch = info.color_type.samples();
    let non_white = bytes
        .chunks(ch)
        .filter(|p| p.iter().take(3).any(|&c| c != 255))
        .count();
    (info.width, info.height, non_white)
}

#[test]
fn line_plot_png_and_svg() {
    let dir = std::env::temp_dir().join(format!("rled-fig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = sample_line();
    let png = dir.join("line.png");
    f.write_png(&png).unwrap();
    let (w, h, ink) = png_stats(&png);
    assert_eq!((w, h), SIZE);
    // Axes, two curves, a legend and text: far more than a few stray pixels.
    assert!(ink > 5_000, "only {ink} non-white pixels");
    let svg = f.to_svg().unwrap();
    assert!(svg.starts_with("<svg") || svg.contains("<svg"));
    assert!(
        svg.contains(&format!("width=\"{}\"", SIZE.0))
            && svg.contains(&format!("height=\"{}\"", SIZE.1))
    );
    for text in [
        "Position errors: RBL (γ = 0.15)",
        "time t [s]",
        "e [rad]",
        "e1",
        "e2",
    ] {
        assert!(svg.contains(text), "SVG lacks {text:?}");
    }
}

#[test]
fn histogram_marks_gamma() {
    let values: Vec<f64> = (0..200)
        .map(|i| 0.05 + 0.001 * ((i * 37) % 100) as f64)
        .collect();
    let f = Figure::Histogram(Histogram {
        title: "γ_eff of RBL (γ = 0.3)".into(),
        x_label: "γ_eff".into(),
        values,
        bins: 20,
        marker: Some((0.3, "γ = 0.3".into())),
    });
    let svg = f.to_svg().unwrap();
    assert!(svg.contains("γ = 0.3") && svg.contains("samples"));
    let dir = std::env::temp_dir().join(format!("rled-hist-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    f.write_png(&dir.join("h.png")).unwrap();
    assert!(png_stats(&dir.join("h.png")).2 > 5_000);
}

#[test]
fn empty_figure_is_an_error_not_a_panic() {
    let f = Figure::Line(LinePlot {
        title: "nothing".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        series: vec![Series::line("nan", vec![f64::NAN], vec![f64::NAN])],
        hlines: vec![],
        vlines: vec![],
        log_x: false,
    });
    assert!(f.to_svg().is_err());
}

#[test]
fn html_is_self_contained_and_escaped() {
    let svg = sample_line().to_svg().unwrap();
    let doc = document(
        "Report <test>",
        &[
            Block::Heading("Claims".into()),
            Block::Table {
                id: "claims".into(),
                header: vec!["claim".into(), "verdict".into()],
                rows: vec![(vec!["a < b & c".into(), "pass".into()], "pass".into())],
            },
            Block::Svg {
                svg,
                caption: "fig".into(),
            },
            Block::Links(vec![("report.json".into(), "report.json".into())]),
        ],
    );
    assert!(doc.contains("Report &lt;test&gt;") && doc.contains("a &lt; b &amp; c"));
    assert!(doc.contains("<table id=\"claims\">"));
    for external in [
        "<script",
        "<link",
        "src=\"http",
        "href=\"http",
        "@import",
        "url(",
    ] {
        assert!(!doc.contains(external), "external reference {external:?}");
    }
}

#[test]
fn png_bytes_match_the_file_renderer() {
    let f = sample_line();
    let bytes = f.to_png().unwrap();
    let dir = std::env::temp_dir().join(format!("rled-pngb-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("b.png");
    std::fs::write(&p, &bytes).unwrap();
    let (w, h, ink) = png_stats(&p);
    assert_eq!((w, h), SIZE);
    assert!(ink > 5_000);
    // Compressed: a flat-colour plot is far below the raw 1.5 MB.
    assert!(bytes.len() < 300_000, "{} bytes", bytes.len());
}

#[test]
fn cell_tables_mark_each_verdict_cell() {
    let doc = document(
        "t",
        &[Block::Cells {
            id: "claims".into(),
            header: vec!["claim".into(), "1 ms".into(), "0.1 ms".into()],
            rows: vec![vec![
                ("a < b".into(), String::new()),
                ("FAILS".into(), "fail".into()),
                ("holds".into(), "pass".into()),
            ]],
        }],
    );
    assert!(
        doc.contains("<td>a &lt; b</td><td class=\"fail\">FAILS</td><td class=\"pass\">holds</td>")
    );
}

#[test]
fn a_legend_with_many_entries_goes_below_and_keeps_the_plot() {
    // A 3-joint chain's RAL has 33 parameters: 33 curves, 33 legend entries.
    let t: Vec<f64> = (0..500).map(|i| i as f64 * 0.02).collect();
    let series: Vec<Series> = (1..=33)
        .map(|i| {
            Series::line(
                format!("â{i} / a{i}(250 g)"),
                t.clone(),
                t.iter()
                    .map(|x| 1.0 + 0.02 * i as f64 * (x + i as f64).sin())
                    .collect(),
            )
        })
        .collect();
    let f = Figure::Line(LinePlot::new(
        "33 estimates",
        "time t [s]",
        "â_i / a_i [-]",
        series,
    ));
    let svg = f.to_svg().unwrap();
    assert_eq!(check_svg(&svg), Vec::<String>::new());
    assert_eq!(texts(&svg, "legend").len(), 33);
    // The plot keeps at least half the canvas height.
    let g = svg.split("<g class=\"frame\">").nth(1).unwrap();
    let h: f64 = {
        let v = g.split("height=\"").nth(1).unwrap();
        v[..v.find('"').unwrap()].parse().unwrap()
    };
    assert!(h > 270.0, "plot height {h}");
}
