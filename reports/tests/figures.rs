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
        y_scale: YScale::Auto,
        notes: vec![],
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
        y_scale: YScale::Auto,
        notes: vec![],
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

// ---- Layout rules, read back from the SVG by the figure checker ----

use rled_reports::check::check_svg;
use rled_reports::figure::bins;
use rled_reports::{Mark, Note, YScale};

/// The `(x, y)` vertices of every polyline in the SVG group of `class`.
fn polylines(svg: &str, class: &str) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let open = format!("<g class=\"{class}\">");
    for part in svg.split(&open).skip(1) {
        let group = &part[..part.find("</g>").unwrap()];
        for line in group.lines().filter(|l| l.starts_with("<polyline")) {
            let pts = line.split("points=\"").nth(1).unwrap();
            let pts = &pts[..pts.find('"').unwrap()];
            out.push(
                pts.split_whitespace()
                    .map(|xy| {
                        let (x, y) = xy.split_once(',').unwrap();
                        (x.parse().unwrap(), y.parse().unwrap())
                    })
                    .collect(),
            );
        }
    }
    out
}

/// The texts of the SVG group of `class`.
fn texts(svg: &str, class: &str) -> Vec<String> {
    let open = format!("<g class=\"{class}\">");
    svg.split(&open)
        .skip(1)
        .flat_map(|part| {
            let group = &part[..part.find("</g>").unwrap()];
            group
                .lines()
                .filter_map(|l| {
                    let i = l.find('>')? + 1;
                    let j = l.rfind("</text>")?;
                    Some(l[i..j].to_string())
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn legend_leaves_the_plot_when_every_corner_holds_data() {
    // Four markers in the four corners and a line through the middle: no inside corner
    // is free, so the legend must go outside.
    let corners = Series::points(
        "corners",
        vec![0.3, 0.3, 9.7, 9.7],
        vec![-1.0, 1.0, -1.0, 1.0],
    );
    let t: Vec<f64> = (0..=1000).map(|i| i as f64 * 0.01).collect();
    let mid = Series::line("sine", t.clone(), t.iter().map(|x| x.sin()).collect());
    let f = Figure::Line(LinePlot::new(
        "corners",
        "t [s]",
        "y [-]",
        vec![corners, mid],
    ));
    let svg = f.to_svg().unwrap();
    assert_eq!(check_svg(&svg), Vec::<String>::new());
    // The legend's box starts right of the plot frame.
    let frame_right = {
        let g = svg.split("<g class=\"frame\">").nth(1).unwrap();
        let r = g.split("<rect ").nth(1).unwrap();
        let num = |k: &str| -> f64 {
            let v = r
                .split(&format!(" {k}=\""))
                .nth(1)
                .or_else(|| r.split(&format!("{k}=\"")).nth(1))
                .unwrap();
            v[..v.find('"').unwrap()].parse().unwrap()
        };
        num("x") + num("width")
    };
    let legend = svg.split("<g class=\"legend\">").nth(1).unwrap();
    let lx: f64 = {
        let v = legend.split("x=\"").nth(1).unwrap();
        v[..v.find('"').unwrap()].parse().unwrap()
    };
    assert!(
        lx > frame_right,
        "legend at x = {lx}, plot ends at {frame_right}"
    );
}

#[test]
fn legend_takes_a_free_corner_inside() {
    // Data only in the lower half: the upper right corner is free.
    let t: Vec<f64> = (0..=200).map(|i| i as f64 * 0.05).collect();
    let f = Figure::Line(LinePlot::new(
        "low",
        "t [s]",
        "y [-]",
        vec![
            Series::line(
                "a",
                t.clone(),
                t.iter().map(|x| -1.0 + 0.1 * x.sin()).collect(),
            ),
            Series::line("b", vec![0.0, 10.0], vec![1.0, 1.0]),
        ],
    ));
    let svg = f.to_svg().unwrap();
    assert_eq!(check_svg(&svg), Vec::<String>::new());
    assert_eq!(texts(&svg, "legend"), ["a", "b"]);
}

#[test]
fn chattering_at_the_sampling_rate_is_drawn() {
    // 10 s at 1 ms: a slow sine plus ±0.2 alternating at every sample. Plain decimation
    // to 10 ms keeps every 10th sample, all of one sign; the envelope keeps both.
    let t: Vec<f64> = (0..10_000).map(|k| k as f64 * 1e-3).collect();
    let y: Vec<f64> = t
        .iter()
        .enumerate()
        .map(|(k, x)| 0.5 * (0.5 * x).sin() + if k % 2 == 0 { 0.2 } else { -0.2 })
        .collect();
    let f = Figure::Line(LinePlot::new(
        "chatter",
        "t [s]",
        "y [-]",
        vec![Series::line("y", t, y)],
    ));
    let svg = f.to_svg().unwrap();
    let lines = polylines(&svg, "data");
    assert_eq!(lines.len(), 1);
    let pts = &lines[0];
    // Fewer points than samples, at most four per pixel column.
    assert!(pts.len() < 4 * 960, "{} points", pts.len());
    // In every pixel column of the first second (sine ≈ 0..0.24), the drawn band is
    // as wide as the ±0.2 chatter: at least 0.35 of the 1.0 + 0.4 y span in px.
    let ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
    let span = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - ys.iter().copied().fold(f64::INFINITY, f64::min);
    // Windows of 3 px (the SVG rounds x to 0.1 px, so pixel columns are not exact).
    let x0 = pts[0].0;
    let mut narrow = 0;
    for k in 0..25 {
        let (a, b) = (x0 + 3.0 * k as f64, x0 + 3.0 * (k + 1) as f64);
        let w: Vec<f64> = pts
            .iter()
            .filter(|p| p.0 >= a && p.0 < b)
            .map(|p| p.1)
            .collect();
        let lo = w.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if hi - lo < 0.2 * span {
            narrow += 1;
        }
    }
    assert_eq!(narrow, 0, "{narrow} columns lost the chatter");
}

#[test]
fn wide_ranges_get_a_log_axis_with_decade_labels() {
    let x = vec![0.05, 0.1, 0.3, 1.0, 3.0];
    let y = vec![4000.0, 300.0, 60.0, 20.0, 8.0];
    let mut p = LinePlot::new(
        "sweep",
        "design γ [-]",
        "peak |v| [V]",
        vec![Series::line_points("RBL", x, y)],
    );
    p.log_x = true;
    let f = Figure::Line(p);
    let svg = f.to_svg().unwrap();
    assert_eq!(check_svg(&svg), Vec::<String>::new());
    assert_eq!(texts(&svg, "ytick-label"), ["10", "100", "1000"]);
    assert_eq!(texts(&svg, "xtick-label"), ["0.1", "1"]);
    assert!(f.key().unwrap().contains("Logarithmic axes"));
    // Forced linear: no log, and tick labels never repeat or read -0.
    let mut p2 = match f {
        Figure::Line(p) => p,
        _ => unreachable!(),
    };
    p2.y_scale = YScale::Linear;
    let svg = Figure::Line(p2).to_svg().unwrap();
    let labels = texts(&svg, "ytick-label");
    assert!(
        labels.contains(&"0".to_string()) || labels.iter().all(|l| !l.starts_with('-')),
        "{labels:?}"
    );
}

#[test]
fn tick_labels_of_tiny_and_signed_ranges_are_distinct() {
    for (lo, hi) in [
        (-1e-3, 1e-3),
        (0.001, 0.00104),
        (-0.04, 0.0),
        (1e5, 1.0004e5),
        (-3e-6, 7e-6),
    ] {
        let f = Figure::Line(LinePlot::new(
            "range",
            "x",
            "y",
            vec![Series::line("y", vec![0.0, 1.0], vec![lo, hi])],
        ));
        let svg = f.to_svg().unwrap();
        assert_eq!(check_svg(&svg), Vec::<String>::new(), "{lo}..{hi}");
        let labels = texts(&svg, "ytick-label");
        assert!(labels.len() >= 2, "{lo}..{hi}: {labels:?}");
        for l in &labels {
            assert!(
                l != "-0" && !l.starts_with("-0.0")
                    || l.trim_start_matches("-0.").chars().any(|c| c != '0'),
                "{l}"
            );
        }
    }
}

#[test]
fn heavy_tailed_histograms_bin_in_log_space_from_the_minimum() {
    // 190 of 200 samples near 0.05, ten up to 40: linear bins would put 190 in one bin.
    let mut v: Vec<f64> = (0..190).map(|i| 0.04 + 0.0001 * i as f64).collect();
    v.extend((0..10).map(|i| 2.0 + 4.0 * i as f64));
    let b = bins(&v, 30).unwrap();
    assert!(b.log);
    assert_eq!(b.edges[0], 0.04);
    assert_eq!(*b.edges.last().unwrap(), 38.0);
    assert_eq!(b.counts.iter().sum::<usize>(), 200);
    assert!(*b.counts.iter().max().unwrap() < 190);
    // Non-negative, narrow: linear bins starting at the minimum, not below 0.
    let b = bins(&[0.0, 0.1, 0.2, 0.2, 0.3], 3).unwrap();
    assert!(!b.log);
    assert_eq!(b.edges[0], 0.0);
    let f = Figure::Histogram(Histogram {
        title: "γ_eff".into(),
        x_label: "γ_eff [-]".into(),
        values: v,
        bins: 30,
        marker: Some((0.3, "γ = 0.3".into())),
    });
    let svg = f.to_svg().unwrap();
    assert_eq!(check_svg(&svg), Vec::<String>::new());
    // Count axis: integers only.
    for l in texts(&svg, "ytick-label") {
        assert!(l.parse::<u64>().is_ok(), "count label {l:?}");
    }
    assert!(f.key().unwrap().contains("equal in log space"));
}

#[test]
fn captions_describe_what_is_drawn() {
    let x = vec![0.15, 0.3, 1.0];
    let f = Figure::Line(LinePlot::new(
        "sweep",
        "γ [-]",
        "ratio [-]",
        vec![
            Series::line_points("RBL", x.clone(), vec![1.0, 0.2, 0.1]),
            Series::dashed("ratio = γ", x.clone(), x.clone()),
        ],
    ));
    let key = f.key().unwrap();
    assert!(
        key.contains("solid blue line with a dot per point: RBL"),
        "{key}"
    );
    assert!(key.contains("dashed red line: ratio = γ"), "{key}");
    // The dashed series is dashed in the SVG, the other is not.
    let svg = f.to_svg().unwrap();
    let group = svg.split("<g class=\"data\">").nth(1).unwrap();
    let data: Vec<&str> = group[..group.find("</g>").unwrap()]
        .lines()
        .filter(|l| l.starts_with("<polyline"))
        .collect();
    assert_eq!(data.len(), 2);
    assert!(!data[0].contains("dasharray") && data[1].contains("dasharray"));
    assert_eq!(Series::dashed("a", vec![], vec![]).mark, Mark::Dashed);
}

#[test]
fn a_diverged_run_is_labelled_where_it_stops() {
    let t: Vec<f64> = (0..400).map(|i| i as f64 * 1e-3).collect();
    let y: Vec<f64> = t.iter().map(|x| (x * 30.0).exp() * 1e-3).collect();
    let mut p = LinePlot::new(
        "diverged",
        "time t [s]",
        "e [rad]",
        vec![Series::line("e1", t, y)],
    );
    p.y_scale = YScale::Linear;
    p.notes = vec![Note {
        x: 0.399,
        y: (0.399f64 * 30.0).exp() * 1e-3,
        text: "diverged at t = 0.400 s".into(),
    }];
    let f = Figure::Line(p);
    let svg = f.to_svg().unwrap();
    assert_eq!(check_svg(&svg), Vec::<String>::new());
    assert_eq!(texts(&svg, "annotation"), ["diverged at t = 0.400 s"]);
    assert!(f.key().unwrap().contains("diverged"));
}

#[test]
fn svg_and_png_come_from_one_layout_and_are_deterministic() {
    let f = sample_line();
    assert_eq!(f.to_svg().unwrap(), f.to_svg().unwrap());
    assert_eq!(f.to_png().unwrap(), f.to_png().unwrap());
    assert_eq!(check_svg(&f.to_svg().unwrap()), Vec::<String>::new());
}

/// A small deterministic generator for the sweep below.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn every_figure_of_a_sweep_over_scales_passes_the_checker() {
    // Line plots and histograms over magnitudes from 1e-6 to 1e6, signed and not, log
    // and linear, 1 to 6 series, with reference lines: the layout rules hold for all.
    let mut r = Lcg(7);
    let mut failures = Vec::new();
    for case in 0..120 {
        let mag = 10f64.powf(-6.0 + 12.0 * r.next());
        let signed = r.next() < 0.5;
        let fig = if case % 3 == 0 {
            let n = 5 + (r.next() * 300.0) as usize;
            let heavy = r.next() < 0.5;
            let values: Vec<f64> = (0..n)
                .map(|_| {
                    let u = r.next();
                    mag * if heavy { (8.0 * u).exp() } else { 1.0 + u }
                })
                .collect();
            Figure::Histogram(Histogram {
                title: format!("case {case}"),
                x_label: "γ_eff [-]".into(),
                values,
                bins: 30,
                marker: Some((mag * 1.5, "γ".into())),
            })
        } else {
            let k = 1 + (r.next() * 6.0) as usize;
            let m = 2 + (r.next() * 3000.0) as usize;
            let log_x = r.next() < 0.3;
            let series: Vec<Series> = (0..k)
                .map(|j| {
                    let x: Vec<f64> = (0..m)
                        .map(|i| {
                            if log_x {
                                1e-4 * 1.01f64.powi(i as i32)
                            } else {
                                i as f64 * 0.01
                            }
                        })
                        .collect();
                    let y: Vec<f64> = (0..m)
                        .map(|i| {
                            let v = mag * ((i as f64 * 0.07 + j as f64).sin() + 1.2 * r.next());
                            if signed { v - mag } else { v.abs() }
                        })
                        .collect();
                    Series::line(format!("series number {j}"), x, y)
                })
                .collect();
            let mut p = LinePlot::new(
                format!("case {case}: a title of some length"),
                "time t [s]",
                "y [-]",
                series,
            );
            p.log_x = log_x;
            if r.next() < 0.5 {
                p.hlines = vec![(mag * 0.5, "reference".into())];
            }
            Figure::Line(p)
        };
        let problems = check_svg(&fig.to_svg().unwrap());
        if !problems.is_empty() {
            failures.push(format!("case {case}: {problems:?}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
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

#[test]
fn diverged_designs_of_a_sweep_are_crosses_at_the_top_edge() {
    // Two controllers over γ; RBL has no value at γ = 0.05 and 0.1, RAL none at 0.05.
    let g = vec![0.05, 0.1, 0.3, 1.0, 3.0];
    let rbl = Series::line_points("RBL", g[2..].to_vec(), vec![0.2, 0.1, 0.08]);
    let ral = Series::line_points("RAL", g[1..].to_vec(), vec![0.5, 0.15, 0.06, 0.05]);
    let inf = f64::INFINITY;
    let mut p = LinePlot::new(
        "sweep",
        "design γ [-]",
        "ratio [-]",
        vec![
            rbl,
            ral,
            Series::dashed("ratio = γ", g.clone(), g.clone()),
            Series::crosses("RBL diverged", vec![0.05, 0.1], vec![inf, inf]).coloured_as(0),
            Series::crosses("RAL diverged", vec![0.05], vec![inf]).coloured_as(1),
        ],
    );
    p.log_x = true;
    let f = Figure::Line(p);
    let svg = f.to_svg().unwrap();
    assert_eq!(check_svg(&svg), Vec::<String>::new());
    let legend = texts(&svg, "legend");
    assert!(legend.contains(&"RBL diverged".to_string()), "{legend:?}");
    assert!(legend.contains(&"RAL diverged".to_string()), "{legend:?}");
    // A × is two 2-point strokes of equal |dx| = |dy|; three marks, six strokes.
    let data = polylines(&svg, "data");
    let is_stroke = |l: &Vec<(f64, f64)>| {
        l.len() == 2 && {
            let (dx, dy) = (l[1].0 - l[0].0, l[1].1 - l[0].1);
            dx.abs() > 5.0 && (dx.abs() - dy.abs()).abs() < 1e-6
        }
    };
    let strokes: Vec<&Vec<(f64, f64)>> = data.iter().filter(|l| is_stroke(l)).collect();
    assert_eq!(strokes.len(), 6, "{data:?}");
    // Above every vertex of the lines: the marks sit in head-room of their own.
    let lowest_mark = strokes
        .iter()
        .flat_map(|l| l.iter().map(|p| p.1))
        .fold(f64::NEG_INFINITY, f64::max);
    let highest_data = data
        .iter()
        .filter(|l| !is_stroke(l))
        .flat_map(|l| l.iter().map(|p| p.1))
        .fold(f64::INFINITY, f64::min);
    assert!(
        lowest_mark < highest_data,
        "{lowest_mark} vs {highest_data}"
    );
    // Two rows: RBL's and RAL's marks at γ = 0.05 do not coincide.
    let ys: std::collections::BTreeSet<i64> = strokes
        .iter()
        .map(|l| ((l[0].1 + l[1].1) / 2.0).round() as i64)
        .collect();
    assert_eq!(ys.len(), 2, "{ys:?}");
    // No tick label in the head-room: none reads a value off the marks' rows.
    let tick_ys: Vec<f64> = svg
        .split("<g class=\"ytick-label\">")
        .nth(1)
        .unwrap()
        .split("</g>")
        .next()
        .unwrap()
        .split(" y=\"")
        .skip(1)
        .map(|p| p[..p.find('"').unwrap()].parse().unwrap())
        .collect();
    assert!(tick_ys.len() >= 2, "{tick_ys:?}");
    assert!(
        tick_ys.iter().all(|&y| y - 13.0 > lowest_mark),
        "{tick_ys:?} vs {lowest_mark}"
    );
    assert!(
        f.key().unwrap().contains("× at the top edge"),
        "{}",
        f.key().unwrap()
    );
    // Every design diverged: only the marks, still a figure.
    let mut q = LinePlot::new(
        "all diverged",
        "design γ [-]",
        "ratio [-]",
        vec![Series::crosses(
            "RBL diverged",
            vec![0.1, 1.0],
            vec![inf, inf],
        )],
    );
    q.log_x = true;
    let svg = Figure::Line(q).to_svg().unwrap();
    assert_eq!(check_svg(&svg), Vec::<String>::new());
}
