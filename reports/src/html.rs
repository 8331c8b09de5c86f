//! The HTML report: inline CSS, no scripts and no external references; figures are SVG
//! files beside the page (small ones inlined).

use std::fmt::Write as _;

/// Escape text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// A block of the report.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// A heading of level 2.
    Heading(String),
    /// A paragraph of plain text.
    Paragraph(String),
    /// A table: header and rows of plain-text cells. `class` marks rows (e.g. `pass`/`fail`).
    Table {
        /// The `id` of the table element.
        id: String,
        /// Column headers.
        header: Vec<String>,
        /// Rows: the cells and a CSS class for the row.
        rows: Vec<(Vec<String>, String)>,
    },
    /// A table whose cells each carry a CSS class (e.g. `pass`/`fail` on a verdict cell):
    /// rows of `(text, class)`.
    Cells {
        /// The `id` of the table element.
        id: String,
        /// Column headers.
        header: Vec<String>,
        /// Rows of `(text, class)` cells; an empty class is left out.
        rows: Vec<Vec<(String, String)>>,
    },
    /// An inline SVG figure with a caption.
    Svg {
        /// The SVG document (as rendered by [`crate::Figure::to_svg`]).
        svg: String,
        /// Caption.
        caption: String,
    },
    /// A figure in its own file beside the page, shown by an `<img>` that links to it, or
    /// inlined when `inline` holds the SVG (small figures).
    Figure {
        /// The SVG file, relative to the page.
        src: String,
        /// The SVG document to inline instead of the `<img>`.
        inline: Option<String>,
        /// Alternative text (the title).
        alt: String,
        /// Caption.
        caption: String,
    },
    /// A collapsed section: `<details>` with a summary line.
    Details {
        /// The summary line.
        summary: String,
        /// What it holds.
        body: Vec<Block>,
    },
    /// A warning paragraph (highlighted).
    Warning(String),
    /// Relative links to files beside the report: `(href, text)`.
    Links(Vec<(String, String)>),
    /// Preformatted text.
    Pre(String),
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;text-align:left;font-size:14px}\
th{background:#eee}tr.pass td:last-child{color:#17692a;font-weight:bold}tr.fail td:last-child{color:#a11;font-weight:bold}\
td.pass{color:#17692a;font-weight:bold}td.fail{color:#a11;font-weight:bold}figure{margin:1em 0}figure svg,figure img{max-width:100%;height:auto}p.warning{background:#fff3cd;border-left:4px solid #c90;padding:6px 10px}summary{cursor:pointer;font-weight:bold}pre{background:#f6f6f6;padding:1em;overflow:auto;font-size:12px}";

/// Render a complete HTML document.
pub fn document(title: &str, blocks: &[Block]) -> String {
    let mut o = String::new();
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        escape(title),
        escape(title)
    );
    write_blocks(&mut o, blocks);
    o.push_str("</body>\n</html>\n");
    o
}

fn write_blocks(o: &mut String, blocks: &[Block]) {
    for b in blocks {
        match b {
            Block::Heading(h) => {
                let _ = writeln!(o, "<h2>{}</h2>", escape(h));
            }
            Block::Paragraph(p) => {
                let _ = writeln!(o, "<p>{}</p>", escape(p));
            }
            Block::Table { id, header, rows } => {
                let _ = write!(o, "<table id=\"{}\">\n<tr>", escape(id));
                for h in header {
                    let _ = write!(o, "<th>{}</th>", escape(h));
                }
                o.push_str("</tr>\n");
                for (cells, class) in rows {
                    let _ = write!(o, "<tr class=\"{}\">", escape(class));
                    for c in cells {
                        let _ = write!(o, "<td>{}</td>", escape(c));
                    }
                    o.push_str("</tr>\n");
                }
                o.push_str("</table>\n");
            }
            Block::Cells { id, header, rows } => {
                let _ = write!(o, "<table id=\"{}\">\n<tr>", escape(id));
                for h in header {
                    let _ = write!(o, "<th>{}</th>", escape(h));
                }
                o.push_str("</tr>\n");
                for cells in rows {
                    o.push_str("<tr>");
                    for (text, class) in cells {
                        if class.is_empty() {
                            let _ = write!(o, "<td>{}</td>", escape(text));
                        } else {
                            let _ =
                                write!(o, "<td class=\"{}\">{}</td>", escape(class), escape(text));
                        }
                    }
                    o.push_str("</tr>\n");
                }
                o.push_str("</table>\n");
            }
            Block::Svg { svg, caption } => {
                // plotters writes an XML declaration-free <svg> element; inline it as is.
                let body = svg.trim_start_matches(|c: char| c != '<');
                let _ = writeln!(
                    o,
                    "<figure>\n{body}\n<figcaption>{}</figcaption>\n</figure>",
                    escape(caption)
                );
            }
            Block::Links(links) => {
                o.push_str("<ul>\n");
                for (href, text) in links {
                    let _ = writeln!(
                        o,
                        "<li><a href=\"{}\">{}</a></li>",
                        escape(href),
                        escape(text)
                    );
                }
                o.push_str("</ul>\n");
            }
            Block::Pre(t) => {
                let _ = writeln!(o, "<pre>{}</pre>", escape(t));
            }
            Block::Figure {
                src,
                inline,
                alt,
                caption,
            } => {
                match inline {
                    Some(svg) => {
                        let body = svg.trim_start_matches(|c: char| c != '<');
                        let _ = writeln!(o, "<figure>\n{}", body.trim_end());
                    }
                    None => {
                        let _ = writeln!(
                            o,
                            "<figure>\n<a href=\"{0}\"><img src=\"{0}\" width=\"960\" height=\"540\" loading=\"lazy\" alt=\"{1}\"></a>",
                            escape(src),
                            escape(alt)
                        );
                    }
                }
                let _ = writeln!(o, "<figcaption>{}</figcaption>\n</figure>", escape(caption));
            }
            Block::Details { summary, body } => {
                let _ = writeln!(o, "<details>\n<summary>{}</summary>", escape(summary));
                write_blocks(o, body);
                o.push_str("</details>\n");
            }
            Block::Warning(t) => {
                let _ = writeln!(o, "<p class=\"warning\">{}</p>", escape(t));
            }
        }
    }
}
