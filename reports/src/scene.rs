//! A figure as a list of primitives in pixel coordinates, each tagged with its role
//! (data, legend, tick label, …), written as SVG (one `<g class="role">` per run of
//! primitives) and rasterised to PNG with plotters' bitmap backend. The layout is
//! computed once (`figure.rs`), so the SVG and the PNG show the same picture.

use plotters::prelude::*;
use plotters::style::{FontDesc, FontStyle, FontTransform};
use std::fmt::Write as _;
use std::sync::Once;

/// A colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
    fn plotters(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

/// What a primitive is, written as the SVG group's class (the figure checker reads it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The white canvas.
    Background,
    /// The title.
    Title,
    /// Grid lines.
    Grid,
    /// The plot area's frame.
    Frame,
    /// Tick marks.
    Tick,
    /// Labels of the x axis ticks.
    XTickLabel,
    /// Labels of the y axis ticks.
    YTickLabel,
    /// Axis descriptions.
    AxisLabel,
    /// Plotted data: curves, markers, bars.
    Data,
    /// Reference lines (γ, the real value, …).
    Reference,
    /// Notes on the data (where a run diverged).
    Annotation,
    /// The legend: its box, swatches and text.
    Legend,
}

impl Role {
    /// The SVG class.
    pub fn class(self) -> &'static str {
        match self {
            Role::Background => "background",
            Role::Title => "title",
            Role::Grid => "grid",
            Role::Frame => "frame",
            Role::Tick => "tick",
            Role::XTickLabel => "xtick-label",
            Role::YTickLabel => "ytick-label",
            Role::AxisLabel => "axis-label",
            Role::Data => "data",
            Role::Reference => "reference",
            Role::Annotation => "annotation",
            Role::Legend => "legend",
        }
    }
}

/// Horizontal text anchor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    /// Text starts at x.
    Start,
    /// Text is centred on x.
    Middle,
    /// Text ends at x.
    End,
}

/// One primitive.
#[derive(Debug, Clone, PartialEq)]
pub enum Prim {
    /// An open polyline.
    Path {
        /// Vertices, px.
        pts: Vec<(f64, f64)>,
        /// Colour.
        color: Rgb,
        /// Stroke width, px.
        width: f64,
        /// Dash length (dash and gap), px; `None`: solid.
        dash: Option<f64>,
    },
    /// An axis-aligned rectangle.
    Rect {
        /// Corners, px.
        x0: f64,
        /// Corners, px.
        y0: f64,
        /// Corners, px.
        x1: f64,
        /// Corners, px.
        y1: f64,
        /// Fill colour and opacity.
        fill: Option<(Rgb, f64)>,
        /// Border colour.
        stroke: Option<Rgb>,
    },
    /// A filled circle.
    Circle {
        /// Centre, px.
        cx: f64,
        /// Centre, px.
        cy: f64,
        /// Radius, px.
        r: f64,
        /// Colour.
        color: Rgb,
    },
    /// A line of text; `y` is the baseline (or, rotated, `x` is).
    Text {
        /// Anchor point, px.
        x: f64,
        /// Anchor point, px.
        y: f64,
        /// The text.
        text: String,
        /// Font size (em), px.
        size: f64,
        /// Horizontal anchor (along the text).
        anchor: Anchor,
        /// Rotated by −90° (reads upwards).
        vertical: bool,
        /// Bold.
        bold: bool,
        /// Colour.
        color: Rgb,
    },
}

/// A figure's primitives.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// Canvas size, px.
    pub size: (u32, u32),
    /// The primitives in drawing order.
    pub items: Vec<(Role, Prim)>,
}

/// DejaVu Sans: ascender and descender per em (2048 units: 1901 and 483). plotters'
/// `ab_glyph` backend scales a font by its full height (ascender + descender), CSS by
/// its em, so a font of `size` em px is drawn in the PNG at `size · EM_HEIGHT`.
pub const ASCENT: f64 = 0.93;
/// See [`ASCENT`].
pub const DESCENT: f64 = 0.24;
const EM_HEIGHT: f64 = (1901.0 + 483.0) / 2048.0;

pub(crate) fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded DejaVu fonts are valid OpenType files; registration cannot fail
        // for them, and if it ever did, drawing would report the missing font.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn font(size: f64, bold: bool) -> FontDesc<'static> {
    let f: FontDesc<'static> = ("sans-serif", size * EM_HEIGHT).into_font();
    if bold { f.style(FontStyle::Bold) } else { f }
}

/// The advance width of `text` in DejaVu Sans at `size` em px (bold is about 10 %
/// wider). Deterministic: the font is embedded.
pub fn text_width(text: &str, size: f64, bold: bool) -> f64 {
    register_fonts();
    match font(size, bold).box_size(text) {
        Ok((w, _)) => f64::from(w) + 1.0,
        // No font: a generous estimate.
        Err(_) => 0.65 * size * text.chars().count() as f64,
    }
}

/// The box `[x0, x1] × [y0, y1]` a text occupies.
pub fn text_box(
    x: f64,
    y: f64,
    w: f64,
    size: f64,
    anchor: Anchor,
    vertical: bool,
) -> (f64, f64, f64, f64) {
    let (a, b) = match anchor {
        Anchor::Start => (0.0, w),
        Anchor::Middle => (-w / 2.0, w / 2.0),
        Anchor::End => (-w, 0.0),
    };
    if vertical {
        // Reads upwards: "start" is at the bottom.
        (x - ASCENT * size, x + DESCENT * size, y - b, y - a)
    } else {
        (x + a, x + b, y - ASCENT * size, y + DESCENT * size)
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn n(v: f64) -> String {
    let s = format!("{v:.1}");
    match s.strip_suffix(".0") {
        Some(i) if i != "-0" => i.to_string(),
        Some(_) => "0".to_string(),
        None => s,
    }
}

impl Scene {
    /// Add a primitive.
    pub fn push(&mut self, role: Role, p: Prim) {
        self.items.push((role, p));
    }

    /// The SVG document.
    pub fn to_svg(&self) -> String {
        let (w, h) = self.size;
        let mut o = String::new();
        let _ = writeln!(
            o,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"DejaVu Sans, Verdana, sans-serif\">"
        );
        let mut open: Option<Role> = None;
        for (role, p) in &self.items {
            if open != Some(*role) {
                if open.is_some() {
                    o.push_str("</g>\n");
                }
                let _ = writeln!(o, "<g class=\"{}\">", role.class());
                open = Some(*role);
            }
            match p {
                Prim::Path {
                    pts,
                    color,
                    width,
                    dash,
                } => {
                    let mut s = String::with_capacity(pts.len() * 12);
                    for (i, (x, y)) in pts.iter().enumerate() {
                        if i > 0 {
                            s.push(' ');
                        }
                        let _ = write!(s, "{},{}", n(*x), n(*y));
                    }
                    let d = dash.map_or(String::new(), |d| {
                        format!(" stroke-dasharray=\"{} {}\"", n(d), n(d * 0.75))
                    });
                    let _ = writeln!(
                        o,
                        "<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"{}\"{d} stroke-linejoin=\"round\" points=\"{s}\"/>",
                        color.hex(),
                        n(*width)
                    );
                }
                Prim::Rect {
                    x0,
                    y0,
                    x1,
                    y1,
                    fill,
                    stroke,
                } => {
                    let f = fill.map_or("fill=\"none\"".to_string(), |(c, a)| {
                        if a < 1.0 {
                            format!("fill=\"{}\" fill-opacity=\"{a:.2}\"", c.hex())
                        } else {
                            format!("fill=\"{}\"", c.hex())
                        }
                    });
                    let s = stroke.map_or(String::new(), |c| format!(" stroke=\"{}\"", c.hex()));
                    let _ = writeln!(
                        o,
                        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" {f}{s}/>",
                        n(*x0),
                        n(*y0),
                        n(x1 - x0),
                        n(y1 - y0)
                    );
                }
                Prim::Circle { cx, cy, r, color } => {
                    let _ = writeln!(
                        o,
                        "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"{}\"/>",
                        n(*cx),
                        n(*cy),
                        n(*r),
                        color.hex()
                    );
                }
                Prim::Text {
                    x,
                    y,
                    text,
                    size,
                    anchor,
                    vertical,
                    bold,
                    color,
                } => {
                    let a = match anchor {
                        Anchor::Start => "start",
                        Anchor::Middle => "middle",
                        Anchor::End => "end",
                    };
                    let rot = if *vertical {
                        format!(" transform=\"rotate(-90,{},{})\"", n(*x), n(*y))
                    } else {
                        String::new()
                    };
                    let b = if *bold { " font-weight=\"bold\"" } else { "" };
                    let _ = writeln!(
                        o,
                        "<text x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"{a}\"{b}{rot} fill=\"{}\">{}</text>",
                        n(*x),
                        n(*y),
                        n(*size),
                        color.hex(),
                        escape(text)
                    );
                }
            }
        }
        if open.is_some() {
            o.push_str("</g>\n");
        }
        o.push_str("</svg>\n");
        o
    }

    /// Draw on a plotters drawing area (the PNG).
    pub fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), String> {
        register_fonts();
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let ip = |(x, y): (f64, f64)| (x.round() as i32, y.round() as i32);
        for (_, p) in &self.items {
            match p {
                Prim::Path {
                    pts,
                    color,
                    width,
                    dash,
                } => {
                    let style = ShapeStyle {
                        color: color.plotters().to_rgba(),
                        filled: false,
                        stroke_width: width.round().max(1.0) as u32,
                    };
                    match dash {
                        // plotters joins wide polylines with unlimited miters: at the
                        // sharp turns of an envelope they spike across the canvas.
                        // Segments drawn one by one have no joins.
                        None if style.stroke_width > 1 => {
                            for w in pts.windows(2) {
                                root.draw(&PathElement::new(vec![ip(w[0]), ip(w[1])], style))
                                    .map_err(e)?;
                            }
                        }
                        None => root
                            .draw(&PathElement::new(
                                pts.iter().copied().map(ip).collect::<Vec<_>>(),
                                style,
                            ))
                            .map_err(e)?,
                        Some(d) => {
                            for seg in dash_segments(pts, *d, d * 0.75) {
                                root.draw(&PathElement::new(
                                    seg.into_iter().map(ip).collect::<Vec<_>>(),
                                    style,
                                ))
                                .map_err(e)?;
                            }
                        }
                    }
                }
                Prim::Rect {
                    x0,
                    y0,
                    x1,
                    y1,
                    fill,
                    stroke,
                } => {
                    if let Some((c, a)) = fill {
                        root.draw(&Rectangle::new(
                            [ip((*x0, *y0)), ip((*x1, *y1))],
                            c.plotters().mix(*a).filled(),
                        ))
                        .map_err(e)?;
                    }
                    if let Some(c) = stroke {
                        root.draw(&Rectangle::new(
                            [ip((*x0, *y0)), ip((*x1, *y1))],
                            c.plotters().stroke_width(1),
                        ))
                        .map_err(e)?;
                    }
                }
                Prim::Circle { cx, cy, r, color } => {
                    root.draw(&Circle::new(
                        ip((*cx, *cy)),
                        r.round() as i32,
                        color.plotters().filled(),
                    ))
                    .map_err(e)?;
                }
                Prim::Text {
                    x,
                    y,
                    text,
                    size,
                    anchor,
                    vertical,
                    bold,
                    color,
                } => {
                    let w = text_width(text, *size, *bold);
                    let along = match anchor {
                        Anchor::Start => 0.0,
                        Anchor::Middle => w / 2.0,
                        Anchor::End => w,
                    };
                    // plotters puts the baseline half the scaled height below the
                    // position it is given (top-left anchor).
                    let half = size * EM_HEIGHT / 2.0;
                    let f = font(*size, *bold);
                    let (f, pos) = if *vertical {
                        (f.transform(FontTransform::Rotate270), (x - half, y + along))
                    } else {
                        (f, (x - along, y - half))
                    };
                    let c = color.plotters();
                    let style = TextStyle::from(f).color(&c);
                    root.draw(&plotters::element::Text::new(text.clone(), ip(pos), style))
                        .map_err(e)?;
                }
            }
        }
        Ok(())
    }
}

/// Split a polyline into dashes of `on` px separated by `off` px.
fn dash_segments(pts: &[(f64, f64)], on: f64, off: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let mut drawing = true;
    let mut left = on;
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let mut s = 0.0;
        if drawing && cur.is_empty() {
            cur.push(a);
        }
        while len - s > left {
            s += left;
            let p = (a.0 + (b.0 - a.0) * s / len, a.1 + (b.1 - a.1) * s / len);
            if drawing {
                cur.push(p);
                out.push(std::mem::take(&mut cur));
                left = off;
            } else {
                cur = vec![p];
                left = on;
            }
            drawing = !drawing;
        }
        left -= len - s;
        if drawing {
            cur.push(b);
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
}
