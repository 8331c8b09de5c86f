//! The figure checker: reads a figure's SVG back and reports what a reviewer would reject
//! — a legend box over a plotted point or line segment, tick labels that overlap, repeat
//! on one axis or read "-0", text cut off by the canvas. It parses the SVG text (the
//! `class` of each group says what its elements are) and measures text with the embedded
//! font; it does not look at the figure's data structures.

use crate::figure::segment_hits_box;
use crate::scene::{Anchor, text_box, text_width};

#[derive(Debug, Clone)]
struct Text {
    class: String,
    content: String,
    bbox: (f64, f64, f64, f64),
}

#[derive(Debug, Default)]
struct Parsed {
    width: f64,
    height: f64,
    texts: Vec<Text>,
    /// Segments of data and reference lines.
    segs: Vec<((f64, f64), (f64, f64))>,
    /// Boxes of markers and bars.
    boxes: Vec<(f64, f64, f64, f64)>,
    /// Bounding box of each legend group.
    legends: Vec<(f64, f64, f64, f64)>,
}

fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    let j = tag[i..].find('"')? + i;
    Some(tag[i..j].to_string())
}

fn num(tag: &str, name: &str) -> Option<f64> {
    attr(tag, name)?.parse().ok()
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&amp;", "&")
}

fn union(a: Option<(f64, f64, f64, f64)>, b: (f64, f64, f64, f64)) -> (f64, f64, f64, f64) {
    match a {
        None => b,
        Some(a) => (a.0.min(b.0), a.1.max(b.1), a.2.min(b.2), a.3.max(b.3)),
    }
}

fn parse(svg: &str) -> Result<Parsed, String> {
    let mut p = Parsed::default();
    let mut class: Vec<String> = Vec::new();
    let mut legend: Option<(f64, f64, f64, f64)> = None;
    let mut rest = svg;
    while let Some(i) = rest.find('<') {
        rest = &rest[i..];
        let end = rest.find('>').ok_or("unterminated tag")?;
        let tag = &rest[..end + 1];
        rest = &rest[end + 1..];
        let name: String = tag[1..]
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '/')
            .collect();
        let cur = class.last().cloned().unwrap_or_default();
        match name.as_str() {
            "svg" => {
                p.width = num(tag, "width").ok_or("svg without width")?;
                p.height = num(tag, "height").ok_or("svg without height")?;
            }
            "g" => class.push(attr(tag, "class").unwrap_or_default()),
            "/g" => {
                let closed = class.pop();
                if let (Some("legend"), Some(b)) = (closed.as_deref(), legend.take()) {
                    p.legends.push(b);
                }
            }
            "polyline" => {
                let pts: Vec<(f64, f64)> = attr(tag, "points")
                    .unwrap_or_default()
                    .split_whitespace()
                    .filter_map(|xy| {
                        let (x, y) = xy.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect();
                if cur == "legend" {
                    for q in &pts {
                        legend = Some(union(legend, (q.0, q.0, q.1, q.1)));
                    }
                } else if cur == "data" || cur == "reference" {
                    for w in pts.windows(2) {
                        p.segs.push((w[0], w[1]));
                    }
                }
            }
            "circle" => {
                let (x, y, r) = (
                    num(tag, "cx").unwrap_or(0.0),
                    num(tag, "cy").unwrap_or(0.0),
                    num(tag, "r").unwrap_or(0.0),
                );
                let b = (x - r, x + r, y - r, y + r);
                if cur == "legend" {
                    legend = Some(union(legend, b));
                } else if cur == "data" || cur == "reference" {
                    p.boxes.push(b);
                }
            }
            "rect" => {
                let (x, y, w, h) = (
                    num(tag, "x").unwrap_or(0.0),
                    num(tag, "y").unwrap_or(0.0),
                    num(tag, "width").unwrap_or(0.0),
                    num(tag, "height").unwrap_or(0.0),
                );
                let b = (x, x + w, y, y + h);
                if cur == "legend" {
                    legend = Some(union(legend, b));
                } else if cur == "data" {
                    p.boxes.push(b);
                }
            }
            "text" => {
                let close = rest.find("</text>").ok_or("unclosed text")?;
                let content = unescape(&rest[..close]);
                rest = &rest[close + "</text>".len()..];
                let (x, y) = (num(tag, "x").unwrap_or(0.0), num(tag, "y").unwrap_or(0.0));
                let size = num(tag, "font-size").ok_or("text without font-size")?;
                let anchor = match attr(tag, "text-anchor").as_deref() {
                    Some("middle") => Anchor::Middle,
                    Some("end") => Anchor::End,
                    _ => Anchor::Start,
                };
                let vertical = attr(tag, "transform").is_some_and(|t| t.starts_with("rotate(-90"));
                let bold = attr(tag, "font-weight").as_deref() == Some("bold");
                let w = text_width(&content, size, bold);
                let bbox = text_box(x, y, w, size, anchor, vertical);
                if cur == "legend" {
                    legend = Some(union(legend, bbox));
                }
                p.texts.push(Text {
                    class: cur,
                    content,
                    bbox,
                });
            }
            _ => {}
        }
    }
    Ok(p)
}

fn overlap(a: (f64, f64, f64, f64), b: (f64, f64, f64, f64)) -> bool {
    a.0 < b.1 && b.0 < a.1 && a.2 < b.3 && b.2 < a.3
}

/// Every problem found in one figure's SVG (empty: the figure passes).
pub fn check_svg(svg: &str) -> Vec<String> {
    let p = match parse(svg) {
        Ok(p) => p,
        Err(e) => return vec![format!("not a figure SVG: {e}")],
    };
    let mut out = Vec::new();
    // 1. No legend over the data.
    for (k, b) in p.legends.iter().enumerate() {
        let hits = p
            .segs
            .iter()
            .filter(|(a, c)| segment_hits_box(*a, *c, *b))
            .count()
            + p.boxes.iter().filter(|o| overlap(**o, *b)).count();
        if hits > 0 {
            out.push(format!(
                "legend {k} at ({:.0}, {:.0})–({:.0}, {:.0}) covers {hits} plotted segments or markers",
                b.0, b.2, b.1, b.3
            ));
        }
    }
    // 2. Tick labels: no overlaps (x and y together), no repeats per axis, no "-0".
    let ticks: Vec<&Text> = p
        .texts
        .iter()
        .filter(|t| t.class.ends_with("tick-label"))
        .collect();
    for i in 0..ticks.len() {
        for j in i + 1..ticks.len() {
            if overlap(ticks[i].bbox, ticks[j].bbox) {
                out.push(format!(
                    "tick labels {:?} and {:?} overlap",
                    ticks[i].content, ticks[j].content
                ));
            }
            if ticks[i].class == ticks[j].class && ticks[i].content == ticks[j].content {
                out.push(format!(
                    "tick label {:?} repeats on one axis",
                    ticks[i].content
                ));
            }
        }
        let c = &ticks[i].content;
        if c.starts_with("-0") && c.chars().skip(1).all(|ch| ch == '0' || ch == '.') {
            out.push(format!("tick label {c:?}"));
        }
    }
    // 3. No text clipped by the canvas.
    for t in &p.texts {
        let b = t.bbox;
        if b.0 < 0.0 || b.2 < 0.0 || b.1 > p.width || b.3 > p.height {
            out.push(format!(
                "text {:?} ({}) leaves the {}×{} canvas: ({:.0}, {:.0})–({:.0}, {:.0})",
                t.content, t.class, p.width, p.height, b.0, b.2, b.1, b.3
            ));
        }
    }
    if ticks.is_empty() {
        out.push("no tick labels".into());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"400\" height=\"300\">\n";

    fn ok_ticks() -> &'static str {
        "<g class=\"xtick-label\">\n<text x=\"100\" y=\"280\" font-size=\"13\" text-anchor=\"middle\">0</text>\n<text x=\"200\" y=\"280\" font-size=\"13\" text-anchor=\"middle\">1</text>\n</g>\n"
    }

    #[test]
    fn a_clean_figure_passes() {
        let svg = format!(
            "{HEAD}{}<g class=\"data\">\n<polyline points=\"50,250 350,250\"/>\n</g>\n<g class=\"legend\">\n<rect x=\"250\" y=\"20\" width=\"100\" height=\"40\" fill=\"#ffffff\"/>\n</g>\n</svg>\n",
            ok_ticks()
        );
        assert_eq!(check_svg(&svg), Vec::<String>::new());
    }

    #[test]
    fn a_legend_crossed_by_a_segment_fails() {
        // Neither end of the segment is inside the box: only a segment test sees it.
        let svg = format!(
            "{HEAD}{}<g class=\"data\">\n<polyline points=\"50,40 350,40\"/>\n</g>\n<g class=\"legend\">\n<rect x=\"250\" y=\"20\" width=\"60\" height=\"40\" fill=\"#ffffff\"/>\n</g>\n</svg>\n",
            ok_ticks()
        );
        let p = check_svg(&svg);
        assert!(p.len() == 1 && p[0].contains("legend"), "{p:?}");
    }

    #[test]
    fn overlapping_repeated_and_clipped_labels_fail() {
        let svg = format!(
            "{HEAD}<g class=\"ytick-label\">\n<text x=\"40\" y=\"100\" font-size=\"13\" text-anchor=\"end\">0.001</text>\n<text x=\"40\" y=\"105\" font-size=\"13\" text-anchor=\"end\">0.001</text>\n<text x=\"40\" y=\"200\" font-size=\"13\" text-anchor=\"end\">-0.0</text>\n</g>\n<g class=\"title\">\n<text x=\"395\" y=\"20\" font-size=\"19\" text-anchor=\"start\">cut off</text>\n</g>\n</svg>\n"
        );
        let p = check_svg(&svg);
        assert!(p.iter().any(|m| m.contains("overlap")), "{p:?}");
        assert!(p.iter().any(|m| m.contains("repeats")), "{p:?}");
        assert!(p.iter().any(|m| m.contains("\"-0.0\"")), "{p:?}");
        assert!(p.iter().any(|m| m.contains("cut off")), "{p:?}");
    }
}
