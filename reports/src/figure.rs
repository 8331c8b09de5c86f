//! Line plots and histograms, laid out here and rendered to SVG and PNG.
//!
//! The layout rules live in this module and apply to every figure:
//! * the legend goes into the corner of the plot area no drawn point, segment, bar or
//!   note comes near; when every corner is taken it goes outside, right of the plot (or
//!   below it when it is wide), never over the data;
//! * tick labels come from one formatter ([`crate::ticks`]): no repeats, no "-0", thinned
//!   until they do not overlap at the drawn size, none clipped by the canvas;
//! * log axes carry decade labels and short minor ticks only; count axes integers;
//! * a y axis is logarithmic when the values span more than two decades ([`YScale::Auto`]);
//! * histograms bin from the data's minimum (never below 0 for non-negative data), in log
//!   space when the positive values span more than two decades;
//! * a line with more points than pixel columns is drawn as its per-column min/max
//!   envelope, so an oscillation at the sampling rate stays visible;
//! * [`Figure::key`] describes what is drawn (line style, colour, marker) for the caption.

use crate::scene::{Anchor, Prim, Rgb, Role, Scene, text_box, text_width};
use crate::ticks::{self, Fits, Labels, Scale, Ticks};
use std::path::Path;

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// The figure has no finite data to draw.
    #[error("figure {title:?}: no finite data to draw")]
    Empty {
        /// The figure's title.
        title: String,
    },
    /// plotters failed (for a PNG, usually the file could not be written).
    #[error("figure {title:?}: {message}")]
    Draw {
        /// The figure's title.
        title: String,
        /// plotters' message.
        message: String,
    },
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A solid line.
    Line,
    /// A dashed line.
    Dashed,
    /// Markers only.
    Points,
    /// A solid line with a marker at every point.
    LinePoints,
    /// A × at every point; a point with `y = +∞` is drawn at the top edge of the plot
    /// area (a value off the scale, e.g. a run that diverged and has none).
    Crosses,
}

/// One curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates.
    pub y: Vec<f64>,
    /// How it is drawn.
    pub mark: Mark,
    /// The palette slot of its colour; `None`: its index among the series.
    pub colour: Option<usize>,
}

impl Series {
    /// A line.
    pub fn line(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            label: label.into(),
            x,
            y,
            mark: Mark::Line,
            colour: None,
        }
    }

    /// A set of markers.
    pub fn points(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            mark: Mark::Points,
            ..Self::line(label, x, y)
        }
    }

    /// A line with a marker at every point.
    pub fn line_points(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            mark: Mark::LinePoints,
            ..Self::line(label, x, y)
        }
    }

    /// A dashed line.
    pub fn dashed(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            mark: Mark::Dashed,
            ..Self::line(label, x, y)
        }
    }

    /// A × at every point (`y = +∞`: at the top edge of the plot area).
    pub fn crosses(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            mark: Mark::Crosses,
            ..Self::line(label, x, y)
        }
    }

    /// Drawn in the colour of another series (its index among the series).
    pub fn coloured_as(self, series: usize) -> Self {
        Self {
            colour: Some(series),
            ..self
        }
    }
}

/// The y axis of a line plot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum YScale {
    /// Logarithmic when every value is positive and they span more than two decades.
    #[default]
    Auto,
    /// Linear.
    Linear,
    /// Logarithmic (non-positive values are not drawn).
    Log,
}

/// A marked point with a short text, e.g. where a run diverged.
#[derive(Debug, Clone, PartialEq)]
pub struct Note {
    /// Abscissa.
    pub x: f64,
    /// Ordinate.
    pub y: f64,
    /// Text beside the marker (may be empty: marker only).
    pub text: String,
}

/// A 2-D line plot with optional reference lines and notes.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePlot {
    /// Title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
    /// Horizontal reference lines `(y, label)`, dashed.
    pub hlines: Vec<(f64, String)>,
    /// Vertical reference lines `(x, label)`, dashed.
    pub vlines: Vec<(f64, String)>,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// The y axis.
    pub y_scale: YScale,
    /// Notes (a × and a text).
    pub notes: Vec<Note>,
}

impl LinePlot {
    /// A plot with linear x, automatic y, no reference lines and no notes.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        series: Vec<Series>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series,
            hlines: vec![],
            vlines: vec![],
            log_x: false,
            y_scale: YScale::Auto,
            notes: vec![],
        }
    }
}

/// A histogram with an optional marked value (e.g. γ).
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// Title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// The sampled values.
    pub values: Vec<f64>,
    /// Number of bins.
    pub bins: usize,
    /// A value to mark with a vertical line `(x, label)`.
    pub marker: Option<(f64, String)>,
}

/// A figure of either kind.
#[derive(Debug, Clone, PartialEq)]
pub enum Figure {
    /// A line plot.
    Line(LinePlot),
    /// A histogram.
    Histogram(Histogram),
}

/// Figure size in pixels (PNG) or user units (SVG).
pub const SIZE: (u32, u32) = (960, 540);

const PALETTE: [(Rgb, &str); 6] = [
    (Rgb(31, 119, 180), "blue"),
    (Rgb(214, 39, 40), "red"),
    (Rgb(44, 160, 44), "green"),
    (Rgb(148, 103, 189), "purple"),
    (Rgb(255, 127, 14), "orange"),
    (Rgb(23, 190, 207), "cyan"),
];
const REF: (Rgb, &str) = (Rgb(90, 90, 90), "grey");
const VREF: (Rgb, &str) = (Rgb(120, 120, 120), "grey");
const MARK: (Rgb, &str) = (Rgb(214, 39, 40), "red");
const INK: Rgb = Rgb(34, 34, 34);
const FRAME: Rgb = Rgb(68, 68, 68);
const GRID: Rgb = Rgb(230, 230, 230);
const NOTE: Rgb = Rgb(0, 0, 0);

const TITLE_SIZE: f64 = 19.0;
const LABEL_SIZE: f64 = 15.0;
const TICK_SIZE: f64 = 13.0;
const LEGEND_SIZE: f64 = 13.0;
const NOTE_SIZE: f64 = 13.0;
const MARKER_R: f64 = 4.0;

/// What the legend shows for an entry.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Swatch {
    Line(Rgb, bool, f64),
    Points(Rgb),
    LinePoints(Rgb),
    Cross(Rgb),
    Bar(Rgb),
}

/// A drawable in data coordinates.
#[derive(Debug, Clone)]
enum Item {
    Path {
        pts: Vec<(f64, f64)>,
        color: Rgb,
        width: f64,
        dash: bool,
        role: Role,
        envelope: bool,
    },
    Points {
        pts: Vec<(f64, f64)>,
        color: Rgb,
    },
    /// × marks; `y = +∞` at the top edge, row `row` (one row per series of crosses).
    Crosses {
        pts: Vec<(f64, f64)>,
        color: Rgb,
        row: usize,
    },
    Bar {
        x0: f64,
        x1: f64,
        y: f64,
        color: Rgb,
    },
    Note(Note),
    /// A vertical reference line across the whole plot height.
    VLine {
        x: f64,
        color: Rgb,
    },
    /// A horizontal reference line across the whole plot width.
    HLine {
        y: f64,
        color: Rgb,
    },
}

/// A rectangle `[x0, x1] × [y0, y1]`, px.
type Boxf = (f64, f64, f64, f64);

/// A segment, px.
type Seg = ((f64, f64), (f64, f64));

fn overlaps(a: Boxf, b: Boxf) -> bool {
    a.0 < b.1 && b.0 < a.1 && a.2 < b.3 && b.2 < a.3
}

/// Whether the segment `p–q` meets the box (Liang–Barsky clipping).
pub fn segment_hits_box(p: (f64, f64), q: (f64, f64), b: Boxf) -> bool {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (pp, qq) in [
        (-dx, p.0 - b.0),
        (dx, b.1 - p.0),
        (-dy, p.1 - b.2),
        (dy, b.3 - p.1),
    ] {
        if pp == 0.0 {
            if qq < 0.0 {
                return false;
            }
        } else {
            let r = qq / pp;
            if pp < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// Per pixel column, keep the first, lowest, highest and last point (in their order):
/// the drawn line is the same envelope as the full one.
fn envelope(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < pts.len() {
        let col = pts[i].0.floor();
        let (mut lo, mut hi) = (i, i);
        let mut j = i;
        while j < pts.len() && pts[j].0.floor() == col {
            if pts[j].1 < pts[lo].1 {
                lo = j;
            }
            if pts[j].1 > pts[hi].1 {
                hi = j;
            }
            j += 1;
        }
        let mut idx = [i, lo, hi, j - 1];
        idx.sort_unstable();
        let mut last = usize::MAX;
        for k in idx {
            if k != last {
                out.push(pts[k]);
                last = k;
            }
        }
        i = j;
    }
    out
}

/// Legend entries and how they are described in the caption.
struct Entry {
    label: String,
    swatch: Swatch,
    describe: String,
}

struct Layout {
    w: f64,
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
    xs: Scale,
    ys: Scale,
}

impl Layout {
    fn px(&self, x: f64) -> f64 {
        self.left + self.xs.frac(x) * (self.right - self.left)
    }
    fn py(&self, y: f64) -> f64 {
        self.bottom - self.ys.frac(y) * (self.bottom - self.top)
    }
    /// Where a × goes: at its point, or for `y = +∞` at the top edge, in row `row`.
    fn cross_at(&self, x: f64, y: f64, row: usize) -> Option<(f64, f64)> {
        if !self.xs.accepts(x) {
            return None;
        }
        if y == f64::INFINITY {
            Some((self.px(x), self.top + CROSS_TOP + CROSS_ROW * row as f64))
        } else {
            self.ys.accepts(y).then(|| (self.px(x), self.py(y)))
        }
    }
}

/// The first row of top-edge × marks, px below the plot's top, and the rows' spacing.
const CROSS_TOP: f64 = 11.0;
const CROSS_ROW: f64 = 15.0;
/// Half the size of a × mark, px.
const CROSS_R: f64 = 5.0;

/// Everything a figure is made of, before layout.
struct Plan {
    title: String,
    x_label: String,
    y_label: String,
    xs: Scale,
    ys: Scale,
    /// The top of the data when the y axis has head-room above it (for marks off the
    /// scale): ticks and grid stop there, so nothing reads a value off the head-room.
    y_data_top: Option<f64>,
    items: Vec<Item>,
    entries: Vec<Entry>,
}

fn fits_x(size: f64, w: f64) -> impl Fn(&Labels, &dyn Fn(f64) -> f64) -> bool {
    move |t: &Labels, px: &dyn Fn(f64) -> f64| {
        let mut prev = f64::NEG_INFINITY;
        for (v, l) in t {
            let x = px(*v);
            let tw = text_width(l, size, false);
            if x - tw / 2.0 < 2.0 || x + tw / 2.0 > w - 2.0 {
                return false;
            }
            if x - tw / 2.0 < prev + 10.0 {
                return false;
            }
            prev = x + tw / 2.0;
        }
        true
    }
}

fn axis_ticks(s: &Scale, len: f64, horizontal: bool, fits: Fits<'_>) -> Ticks {
    if s.log {
        ticks::log(s.lo, s.hi, fits)
    } else {
        let max = if horizontal { len / 60.0 } else { len / 36.0 };
        ticks::linear(s.lo, s.hi, s.integer, (max as usize).max(3), fits)
    }
}

fn y_ticks(l: &Layout) -> Ticks {
    let (top, bottom) = (l.top, l.bottom);
    let ys = l.ys;
    let py = |v: f64| bottom - ys.frac(v) * (bottom - top);
    let fits = |t: &[(f64, String)]| {
        let mut prev = f64::INFINITY;
        for (v, _) in t {
            let y = py(*v);
            // Label boxes centred on the tick, 1.2 em high, 3 px apart.
            if y + 0.6 * TICK_SIZE > prev - 3.0 {
                return false;
            }
            if y - 0.6 * TICK_SIZE < 0.0 {
                return false;
            }
            prev = y - 0.6 * TICK_SIZE;
        }
        true
    };
    axis_ticks(&ys, bottom - top, false, &fits)
}

fn x_ticks(l: &Layout) -> Ticks {
    let (left, right) = (l.left, l.right);
    let xs = l.xs;
    let px = move |v: f64| left + xs.frac(v) * (right - left);
    let f = fits_x(TICK_SIZE, l.w);
    let fits = |t: &[(f64, String)]| f(t, &px);
    axis_ticks(&xs, right - left, true, &fits)
}

const ROW: f64 = 20.0;
const SWATCH_W: f64 = 28.0;
const PAD: f64 = 8.0;

impl Plan {
    /// Pixel obstacles: segments and boxes the legend must not touch.
    fn obstacles(&self, l: &Layout) -> (Vec<Seg>, Vec<Boxf>) {
        let mut segs = Vec::new();
        let mut boxes = Vec::new();
        for it in &self.items {
            match it {
                Item::Path {
                    pts, envelope: e, ..
                } => {
                    let p = self.pixel_path(l, pts, *e);
                    for run in p {
                        if run.len() == 1 {
                            boxes.push((
                                run[0].0 - 1.0,
                                run[0].0 + 1.0,
                                run[0].1 - 1.0,
                                run[0].1 + 1.0,
                            ));
                        }
                        for w in run.windows(2) {
                            segs.push((w[0], w[1]));
                        }
                    }
                }
                Item::Points { pts, .. } => {
                    for &(x, y) in pts {
                        if l.xs.accepts(x) && l.ys.accepts(y) {
                            let (a, b) = (l.px(x), l.py(y));
                            boxes.push((a - MARKER_R, a + MARKER_R, b - MARKER_R, b + MARKER_R));
                        }
                    }
                }
                Item::Crosses { pts, row, .. } => {
                    for &(x, y) in pts {
                        if let Some((a, b)) = l.cross_at(x, y, *row) {
                            boxes.push((a - CROSS_R, a + CROSS_R, b - CROSS_R, b + CROSS_R));
                        }
                    }
                }
                Item::Bar { x0, x1, y, .. } => {
                    boxes.push((l.px(*x0), l.px(*x1), l.py(*y), l.py(l.ys.lo)));
                }
                Item::Note(n) => {
                    boxes.extend(self.note_boxes(l, n));
                }
                Item::VLine { x, .. } => {
                    let a = l.px(*x);
                    segs.push(((a, l.top), (a, l.bottom)));
                }
                Item::HLine { y, .. } => {
                    let b = l.py(*y);
                    segs.push(((l.left, b), (l.right, b)));
                }
            }
        }
        (segs, boxes)
    }

    /// A path in pixels, split at values the axes cannot show, decimated to its envelope.
    fn pixel_path(&self, l: &Layout, pts: &[(f64, f64)], env: bool) -> Vec<Vec<(f64, f64)>> {
        let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut cur = Vec::new();
        for &(x, y) in pts {
            if l.xs.accepts(x) && l.ys.accepts(y) {
                cur.push((l.px(x), l.py(y)));
            } else if !cur.is_empty() {
                runs.push(std::mem::take(&mut cur));
            }
        }
        if !cur.is_empty() {
            runs.push(cur);
        }
        if env {
            let width = l.right - l.left;
            for r in &mut runs {
                let sorted = r.windows(2).all(|w| w[0].0 <= w[1].0);
                if sorted && r.len() as f64 > 2.0 * width {
                    *r = envelope(r);
                }
            }
        }
        runs
    }

    /// The marker and the text box of a note.
    fn note_boxes(&self, l: &Layout, n: &Note) -> Vec<Boxf> {
        let (x, y) = (l.px(n.x), l.py(n.y));
        let mut v = vec![(x - 6.0, x + 6.0, y - 6.0, y + 6.0)];
        if !n.text.is_empty() {
            let (tx, ty, a) = self.note_text_at(l, n);
            let w = text_width(&n.text, NOTE_SIZE, false);
            v.push(text_box(tx, ty, w, NOTE_SIZE, a, false));
        }
        v
    }

    /// Where a note's text goes: beside the marker, towards the plot's middle, inside.
    fn note_text_at(&self, l: &Layout, n: &Note) -> (f64, f64, Anchor) {
        let (x, y) = (l.px(n.x), l.py(n.y));
        let w = text_width(&n.text, NOTE_SIZE, false);
        let right_side = x < (l.left + l.right) / 2.0;
        let tx = if right_side {
            (x + 9.0).min(l.right - 4.0 - w)
        } else {
            (x - 9.0).max(l.left + 4.0 + w)
        };
        let ty = if y - 10.0 - ASC < l.top {
            y + 10.0 + ASC
        } else {
            y - 10.0
        };
        (
            tx,
            ty.clamp(l.top + ASC + 2.0, l.bottom - 4.0),
            if right_side {
                Anchor::Start
            } else {
                Anchor::End
            },
        )
    }

    fn legend_size(&self) -> (f64, f64) {
        let tw = self
            .entries
            .iter()
            .map(|e| text_width(&e.label, LEGEND_SIZE, false))
            .fold(0.0, f64::max);
        (
            2.0 * PAD + SWATCH_W + 6.0 + tw,
            2.0 * PAD + ROW * self.entries.len() as f64 - (ROW - LEGEND_SIZE * 1.2),
        )
    }

    /// Lay out and draw.
    fn scene(&self) -> Scene {
        let (w, h) = (f64::from(SIZE.0), f64::from(SIZE.1));
        let mut title_size = TITLE_SIZE;
        while title_size > 9.0 && text_width(&self.title, title_size, true) > w - 24.0 {
            title_size -= 1.0;
        }
        let x_area = TICK_SIZE * 1.2 + 8.0 + LABEL_SIZE * 1.3 + 13.0;
        let mut l = Layout {
            w,
            left: 60.0,
            right: w - 24.0,
            top: 44.0,
            bottom: h - x_area,
            xs: self.xs,
            ys: self.ys,
        };
        let set_left = |l: &mut Layout| {
            let yt = y_ticks(l);
            let maxw = yt
                .major
                .iter()
                .map(|(_, s)| text_width(s, TICK_SIZE, false))
                .fold(0.0, f64::max);
            l.left = 12.0 + LABEL_SIZE * 1.3 + 8.0 + maxw + 8.0;
        };
        set_left(&mut l);
        // The legend: the first free corner, else outside.
        let mut legend_at: Option<(f64, f64)> = None;
        let mut below = false;
        let (lw, lh) = self.legend_size();
        if !self.entries.is_empty() {
            let (segs, boxes) = self.obstacles(&l);
            let inset = 8.0;
            let corners = [
                (l.right - inset - lw, l.top + inset),
                (l.left + inset, l.top + inset),
                (l.right - inset - lw, l.bottom - inset - lh),
                (l.left + inset, l.bottom - inset - lh),
            ];
            for (x, y) in corners {
                // A margin of 6 px around the box: near the data is not good enough.
                let b = (x - 6.0, x + lw + 6.0, y - 6.0, y + lh + 6.0);
                if b.0 < l.left || b.1 > l.right || b.2 < l.top || b.3 > l.bottom {
                    continue;
                }
                let hit = segs.iter().any(|(p, q)| segment_hits_box(*p, *q, b))
                    || boxes.iter().any(|o| overlaps(*o, b));
                if !hit {
                    legend_at = Some((x, y));
                    break;
                }
            }
            if legend_at.is_none() {
                if lw <= 300.0 && lh <= l.bottom - l.top {
                    l.right = w - 14.0 - lw - 14.0;
                    legend_at = Some((w - 14.0 - lw, l.top));
                } else {
                    below = true;
                }
            }
        }
        let mut rows_below: Vec<Vec<usize>> = Vec::new();
        if below {
            // Entries in rows across the width, under the x-axis label.
            let mut cur: Vec<usize> = Vec::new();
            let mut used = 0.0;
            for (i, e) in self.entries.iter().enumerate() {
                let ew = SWATCH_W + 6.0 + text_width(&e.label, LEGEND_SIZE, false) + 18.0;
                if !cur.is_empty() && used + ew > w - 40.0 - 2.0 * PAD {
                    rows_below.push(std::mem::take(&mut cur));
                    used = 0.0;
                }
                cur.push(i);
                used += ew;
            }
            rows_below.push(cur);
            let height = 2.0 * PAD + ROW * rows_below.len() as f64;
            l.bottom -= height + 6.0;
            set_left(&mut l);
        }
        let mut yt = y_ticks(&l);
        if let Some(top) = self.y_data_top {
            let below = |v: f64| v <= top + 1e-9 * top.abs();
            if yt.major.iter().filter(|(v, _)| below(*v)).count() >= 2 {
                yt.major.retain(|(v, _)| below(*v));
                yt.minor.retain(|v| below(*v));
            }
        }
        let xt = x_ticks(&l);

        let mut s = Scene {
            size: SIZE,
            items: vec![],
        };
        s.push(
            Role::Background,
            Prim::Rect {
                x0: 0.0,
                y0: 0.0,
                x1: w,
                y1: h,
                fill: Some((Rgb(255, 255, 255), 1.0)),
                stroke: None,
            },
        );
        // Grid at the labelled ticks.
        for (v, _) in &yt.major {
            let y = l.py(*v);
            s.push(
                Role::Grid,
                path(vec![(l.left, y), (l.right, y)], GRID, 1.0, None),
            );
        }
        for (v, _) in &xt.major {
            let x = l.px(*v);
            s.push(
                Role::Grid,
                path(vec![(x, l.top), (x, l.bottom)], GRID, 1.0, None),
            );
        }
        s.push(
            Role::Frame,
            Prim::Rect {
                x0: l.left,
                y0: l.top,
                x1: l.right,
                y1: l.bottom,
                fill: None,
                stroke: Some(FRAME),
            },
        );
        for (v, _) in &yt.major {
            let y = l.py(*v);
            s.push(
                Role::Tick,
                path(vec![(l.left - 5.0, y), (l.left, y)], FRAME, 1.0, None),
            );
        }
        for v in &yt.minor {
            let y = l.py(*v);
            s.push(
                Role::Tick,
                path(vec![(l.left - 3.0, y), (l.left, y)], FRAME, 1.0, None),
            );
        }
        for (v, _) in &xt.major {
            let x = l.px(*v);
            s.push(
                Role::Tick,
                path(vec![(x, l.bottom), (x, l.bottom + 5.0)], FRAME, 1.0, None),
            );
        }
        for v in &xt.minor {
            let x = l.px(*v);
            s.push(
                Role::Tick,
                path(vec![(x, l.bottom), (x, l.bottom + 3.0)], FRAME, 1.0, None),
            );
        }
        for (v, t) in &yt.major {
            s.push(
                Role::YTickLabel,
                text(
                    l.left - 8.0,
                    l.py(*v) + 0.35 * TICK_SIZE,
                    t,
                    TICK_SIZE,
                    Anchor::End,
                ),
            );
        }
        for (v, t) in &xt.major {
            s.push(
                Role::XTickLabel,
                text(
                    l.px(*v),
                    l.bottom + 10.0 + ASCENT_PX,
                    t,
                    TICK_SIZE,
                    Anchor::Middle,
                ),
            );
        }
        // Axis labels: shrink until they fit along their axis.
        let mut xsz = LABEL_SIZE;
        while xsz > 8.0 && text_width(&self.x_label, xsz, false) > w - 20.0 {
            xsz -= 1.0;
        }
        s.push(
            Role::AxisLabel,
            text(
                (l.left + l.right) / 2.0,
                l.bottom + 10.0 + TICK_SIZE * 1.2 + 6.0 + xsz,
                &self.x_label,
                xsz,
                Anchor::Middle,
            ),
        );
        let mut ysz = LABEL_SIZE;
        while ysz > 8.0 && text_width(&self.y_label, ysz, false) > h - 20.0 {
            ysz -= 1.0;
        }
        let ymid = ((l.top + l.bottom) / 2.0)
            .max(10.0 + text_width(&self.y_label, ysz, false) / 2.0)
            .min(h - 10.0 - text_width(&self.y_label, ysz, false) / 2.0);
        s.push(
            Role::AxisLabel,
            Prim::Text {
                x: 12.0 + ysz,
                y: ymid,
                text: self.y_label.clone(),
                size: ysz,
                anchor: Anchor::Middle,
                vertical: true,
                bold: false,
                color: INK,
            },
        );
        // Data, references, notes.
        for it in &self.items {
            match it {
                Item::Path {
                    pts,
                    color,
                    width,
                    dash,
                    role,
                    envelope,
                } => {
                    for run in self.pixel_path(&l, pts, *envelope) {
                        if run.len() == 1 {
                            s.push(
                                *role,
                                Prim::Circle {
                                    cx: run[0].0,
                                    cy: run[0].1,
                                    r: width / 2.0 + 0.5,
                                    color: *color,
                                },
                            );
                        } else {
                            s.push(*role, path(run, *color, *width, dash.then_some(8.0)));
                        }
                    }
                }
                Item::Points { pts, color } => {
                    for &(x, y) in pts {
                        if l.xs.accepts(x) && l.ys.accepts(y) {
                            s.push(
                                Role::Data,
                                Prim::Circle {
                                    cx: l.px(x),
                                    cy: l.py(y),
                                    r: MARKER_R,
                                    color: *color,
                                },
                            );
                        }
                    }
                }
                Item::Crosses { pts, color, row } => {
                    for &(x, y) in pts {
                        if let Some((a, b)) = l.cross_at(x, y, *row) {
                            cross(&mut s, Role::Data, a, b, *color);
                        }
                    }
                }
                Item::Bar { x0, x1, y, color } => {
                    s.push(
                        Role::Data,
                        Prim::Rect {
                            x0: l.px(*x0),
                            y0: l.py(*y),
                            x1: l.px(*x1),
                            y1: l.py(l.ys.lo),
                            fill: Some((*color, 0.75)),
                            stroke: Some(Rgb(255, 255, 255)),
                        },
                    );
                }
                Item::VLine { x, color } => {
                    let a = l.px(*x);
                    s.push(
                        Role::Reference,
                        path(vec![(a, l.top), (a, l.bottom)], *color, 2.0, Some(8.0)),
                    );
                }
                Item::HLine { y, color } => {
                    let b = l.py(*y);
                    s.push(
                        Role::Reference,
                        path(vec![(l.left, b), (l.right, b)], *color, 2.0, Some(8.0)),
                    );
                }
                Item::Note(_) => {}
            }
        }
        for it in &self.items {
            if let Item::Note(n) = it {
                if !(l.xs.accepts(n.x) && l.ys.accepts(n.y)) {
                    continue;
                }
                let (x, y) = (l.px(n.x), l.py(n.y));
                s.push(
                    Role::Annotation,
                    path(
                        vec![(x - 5.0, y - 5.0), (x + 5.0, y + 5.0)],
                        NOTE,
                        2.0,
                        None,
                    ),
                );
                s.push(
                    Role::Annotation,
                    path(
                        vec![(x - 5.0, y + 5.0), (x + 5.0, y - 5.0)],
                        NOTE,
                        2.0,
                        None,
                    ),
                );
                if !n.text.is_empty() {
                    let (tx, ty, a) = self.note_text_at(&l, n);
                    let tw = text_width(&n.text, NOTE_SIZE, false);
                    let b = text_box(tx, ty, tw, NOTE_SIZE, a, false);
                    s.push(
                        Role::Annotation,
                        Prim::Rect {
                            x0: b.0 - 3.0,
                            y0: b.2 - 2.0,
                            x1: b.1 + 3.0,
                            y1: b.3 + 2.0,
                            fill: Some((Rgb(255, 255, 255), 0.85)),
                            stroke: None,
                        },
                    );
                    s.push(Role::Annotation, text(tx, ty, &n.text, NOTE_SIZE, a));
                }
            }
        }
        // Legend.
        if let Some((x, y)) = legend_at {
            s.push(
                Role::Legend,
                Prim::Rect {
                    x0: x,
                    y0: y,
                    x1: x + lw,
                    y1: y + lh,
                    fill: Some((Rgb(255, 255, 255), 1.0)),
                    stroke: Some(Rgb(150, 150, 150)),
                },
            );
            for (i, e) in self.entries.iter().enumerate() {
                let cy = y + PAD + LEGEND_SIZE * 0.6 + ROW * i as f64;
                legend_entry(&mut s, x + PAD, cy, e);
            }
        } else if below {
            let height = 2.0 * PAD + ROW * rows_below.len() as f64 - (ROW - LEGEND_SIZE * 1.2);
            let y = h - 6.0 - height;
            s.push(
                Role::Legend,
                Prim::Rect {
                    x0: 20.0,
                    y0: y,
                    x1: w - 20.0,
                    y1: y + height,
                    fill: Some((Rgb(255, 255, 255), 1.0)),
                    stroke: Some(Rgb(150, 150, 150)),
                },
            );
            for (r, row) in rows_below.iter().enumerate() {
                let mut x = 20.0 + PAD;
                let cy = y + PAD + LEGEND_SIZE * 0.6 + ROW * r as f64;
                for &i in row {
                    let e = &self.entries[i];
                    legend_entry(&mut s, x, cy, e);
                    x += SWATCH_W + 6.0 + text_width(&e.label, LEGEND_SIZE, false) + 18.0;
                }
            }
        }
        s.push(
            Role::Title,
            Prim::Text {
                x: w / 2.0,
                y: 28.0,
                text: self.title.clone(),
                size: title_size,
                anchor: Anchor::Middle,
                vertical: false,
                bold: true,
                color: INK,
            },
        );
        s
    }
}

const ASC: f64 = NOTE_SIZE * crate::scene::ASCENT;
const ASCENT_PX: f64 = TICK_SIZE * crate::scene::ASCENT;

fn path(pts: Vec<(f64, f64)>, color: Rgb, width: f64, dash: Option<f64>) -> Prim {
    Prim::Path {
        pts,
        color,
        width,
        dash,
    }
}

fn text(x: f64, y: f64, t: &str, size: f64, anchor: Anchor) -> Prim {
    Prim::Text {
        x,
        y,
        text: t.to_string(),
        size,
        anchor,
        vertical: false,
        bold: false,
        color: INK,
    }
}

/// A × of half-size [`CROSS_R`] centred at `(x, y)`.
fn cross(s: &mut Scene, role: Role, x: f64, y: f64, color: Rgb) {
    let r = CROSS_R;
    s.push(
        role,
        path(vec![(x - r, y - r), (x + r, y + r)], color, 2.5, None),
    );
    s.push(
        role,
        path(vec![(x - r, y + r), (x + r, y - r)], color, 2.5, None),
    );
}

fn legend_entry(s: &mut Scene, x: f64, cy: f64, e: &Entry) {
    let (a, b) = (x, x + SWATCH_W);
    match e.swatch {
        Swatch::Line(c, dash, wd) => {
            s.push(
                Role::Legend,
                path(vec![(a, cy), (b, cy)], c, wd, dash.then_some(6.0)),
            );
        }
        Swatch::Points(c) => s.push(
            Role::Legend,
            Prim::Circle {
                cx: (a + b) / 2.0,
                cy,
                r: MARKER_R,
                color: c,
            },
        ),
        Swatch::LinePoints(c) => {
            s.push(Role::Legend, path(vec![(a, cy), (b, cy)], c, 2.0, None));
            s.push(
                Role::Legend,
                Prim::Circle {
                    cx: (a + b) / 2.0,
                    cy,
                    r: MARKER_R,
                    color: c,
                },
            );
        }
        Swatch::Cross(c) => cross(s, Role::Legend, (a + b) / 2.0, cy, c),
        Swatch::Bar(c) => s.push(
            Role::Legend,
            Prim::Rect {
                x0: a + 4.0,
                y0: cy - 6.0,
                x1: b - 4.0,
                y1: cy + 6.0,
                fill: Some((c, 0.75)),
                stroke: None,
            },
        ),
    }
    s.push(
        Role::Legend,
        text(
            b + 6.0,
            cy + 0.35 * LEGEND_SIZE,
            &e.label,
            LEGEND_SIZE,
            Anchor::Start,
        ),
    );
}

fn spans_two_decades(v: impl Iterator<Item = f64>) -> bool {
    let mut lo = f64::INFINITY;
    let mut hi = 0.0f64;
    for x in v.filter(|x| x.is_finite()) {
        if x <= 0.0 {
            return false;
        }
        lo = lo.min(x);
        hi = hi.max(x);
    }
    hi > 0.0 && hi / lo > 100.0
}

impl LinePlot {
    fn plan(&self) -> Option<Plan> {
        let log_y = match self.y_scale {
            YScale::Linear => false,
            YScale::Log => true,
            YScale::Auto => spans_two_decades(
                self.series
                    .iter()
                    .flat_map(|s| s.y.iter().copied())
                    .chain(self.hlines.iter().map(|h| h.0)),
            ),
        };
        // Only points both axes can show decide the ranges.
        let ok = |x: f64, y: f64| {
            x.is_finite() && y.is_finite() && (!self.log_x || x > 0.0) && (!log_y || y > 0.0)
        };
        let mut xv: Vec<f64> = Vec::new();
        let mut yv: Vec<f64> = Vec::new();
        // Abscissae of × marks at the top edge (their y is off the scale).
        let mut x_top: Vec<f64> = Vec::new();
        let mut top_rows = 0;
        for s in &self.series {
            let mut on_top = false;
            for (&x, &y) in s.x.iter().zip(&s.y) {
                if ok(x, y) {
                    xv.push(x);
                    yv.push(y);
                } else if s.mark == Mark::Crosses && y == f64::INFINITY && ok(x, 1.0) {
                    x_top.push(x);
                    on_top = true;
                }
            }
            top_rows += usize::from(on_top);
        }
        if xv.is_empty() && x_top.is_empty() {
            return None;
        }
        xv.extend(self.vlines.iter().map(|v| v.0));
        yv.extend(self.hlines.iter().map(|h| h.0));
        for n in &self.notes {
            if ok(n.x, n.y) {
                xv.push(n.x);
                yv.push(n.y);
            }
        }
        xv.extend(&x_top);
        let mut log_y = log_y;
        if yv.is_empty() {
            // Only marks off the scale: a bare linear unit axis under them.
            yv = vec![0.0, 1.0];
            log_y = false;
        }
        let xs = Scale::from_values(&xv, self.log_x, if self.log_x { 0.04 } else { 0.0 })?;
        let mut ys = Scale::from_values(&yv, log_y, 0.06)?;
        let y_data_top = (top_rows > 0).then_some(ys.hi);
        if top_rows > 0 {
            // Head-room for the rows of top-edge marks: the data keep the lower part of
            // the plot height (about 420 px at the figure's size).
            let f = ((CROSS_TOP + CROSS_ROW * top_rows as f64) / 420.0).min(0.5);
            ys.hi = if ys.log {
                ys.lo * libm::pow(ys.hi / ys.lo, 1.0 / (1.0 - f))
            } else {
                ys.lo + (ys.hi - ys.lo) / (1.0 - f)
            };
        }
        let mut items = Vec::new();
        let mut entries = Vec::new();
        let mut cross_row = 0;
        for (i, s) in self.series.iter().enumerate() {
            let (color, cname) = PALETTE[s.colour.unwrap_or(i) % PALETTE.len()];
            let pts: Vec<(f64, f64)> = s.x.iter().copied().zip(s.y.iter().copied()).collect();
            let (swatch, describe) = match s.mark {
                Mark::Line => (
                    Swatch::Line(color, false, 2.0),
                    format!("solid {cname} line"),
                ),
                Mark::Dashed => (
                    Swatch::Line(color, true, 2.0),
                    format!("dashed {cname} line"),
                ),
                Mark::Points => (Swatch::Points(color), format!("{cname} dots")),
                Mark::LinePoints => (
                    Swatch::LinePoints(color),
                    format!("solid {cname} line with a dot per point"),
                ),
                Mark::Crosses => (
                    Swatch::Cross(color),
                    if s.y.contains(&f64::INFINITY) {
                        format!("{cname} × at the top edge (no value to draw)")
                    } else {
                        format!("{cname} ×")
                    },
                ),
            };
            if s.mark == Mark::Crosses {
                items.push(Item::Crosses {
                    pts: pts.clone(),
                    color,
                    row: cross_row,
                });
                cross_row += usize::from(s.y.contains(&f64::INFINITY));
            }
            if matches!(s.mark, Mark::Line | Mark::Dashed | Mark::LinePoints) {
                items.push(Item::Path {
                    pts: pts.clone(),
                    color,
                    width: if s.mark == Mark::LinePoints { 2.0 } else { 1.6 },
                    dash: s.mark == Mark::Dashed,
                    role: Role::Data,
                    envelope: s.mark != Mark::LinePoints,
                });
            }
            if matches!(s.mark, Mark::Points | Mark::LinePoints) {
                items.push(Item::Points { pts, color });
            }
            if !s.label.is_empty() {
                entries.push(Entry {
                    label: s.label.clone(),
                    swatch,
                    describe,
                });
            }
        }
        for (y, label) in &self.hlines {
            items.push(Item::HLine {
                y: *y,
                color: REF.0,
            });
            if !label.is_empty() {
                entries.push(Entry {
                    label: label.clone(),
                    swatch: Swatch::Line(REF.0, true, 2.0),
                    describe: format!("dashed {} horizontal line", REF.1),
                });
            }
        }
        for (x, label) in &self.vlines {
            items.push(Item::VLine {
                x: *x,
                color: VREF.0,
            });
            if !label.is_empty() {
                entries.push(Entry {
                    label: label.clone(),
                    swatch: Swatch::Line(VREF.0, true, 2.0),
                    describe: format!("dashed {} vertical line", VREF.1),
                });
            }
        }
        items.extend(self.notes.iter().cloned().map(Item::Note));
        Some(Plan {
            title: self.title.clone(),
            x_label: self.x_label.clone(),
            y_label: self.y_label.clone(),
            xs,
            ys,
            y_data_top,
            items,
            entries,
        })
    }
}

/// The bins of a histogram: edges and counts, and whether they are log-spaced.
#[derive(Debug, Clone, PartialEq)]
pub struct Bins {
    /// `bins + 1` edges, increasing.
    pub edges: Vec<f64>,
    /// Samples per bin.
    pub counts: Vec<usize>,
    /// Log-spaced (the positive values span more than two decades).
    pub log: bool,
    /// Values not binned: non-positive ones on log bins.
    pub left_out: usize,
}

/// Bin finite values from their minimum to their maximum: `n` equal bins, or equal in
/// log space when every binned value is positive and they span more than two decades
/// (zeros are then counted in `left_out`).
pub fn bins(values: &[f64], n: usize) -> Option<Bins> {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    let n = n.max(1);
    let pos: Vec<f64> = v.iter().copied().filter(|x| *x > 0.0).collect();
    let log = pos.len() >= 2 && spans_two_decades(pos.iter().copied());
    let (data, left_out) = if log {
        (pos, v.len() - v.iter().filter(|x| **x > 0.0).count())
    } else {
        (v, 0)
    };
    let lo = data.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = data.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi, n) = if hi > lo {
        (lo, hi, n)
    } else {
        // One value: one bin around it, not below 0 for a non-negative one.
        let d = if lo == 0.0 { 0.5 } else { lo.abs() * 0.05 };
        let a = if lo >= 0.0 { (lo - d).max(0.0) } else { lo - d };
        (a, hi + d, 1)
    };
    let edge = |i: usize| {
        let f = i as f64 / n as f64;
        if i == n {
            hi
        } else if log {
            lo * libm::pow(hi / lo, f)
        } else {
            lo + (hi - lo) * f
        }
    };
    let edges: Vec<f64> = (0..=n).map(edge).collect();
    let mut counts = vec![0usize; n];
    for x in &data {
        let f = if log {
            libm::log(x / lo) / libm::log(hi / lo)
        } else {
            (x - lo) / (hi - lo)
        };
        let b = ((f * n as f64) as usize).min(n - 1);
        counts[b] += 1;
    }
    Some(Bins {
        edges,
        counts,
        log,
        left_out,
    })
}

impl Histogram {
    fn plan(&self) -> Option<Plan> {
        let b = bins(&self.values, self.bins)?;
        let n_drawn: usize = b.counts.iter().sum();
        let mut xv = vec![b.edges[0], *b.edges.last()?];
        if let Some((m, _)) = &self.marker {
            if m.is_finite() && (!b.log || *m > 0.0) {
                xv.push(*m);
            }
        }
        let mut xs = Scale::from_values(&xv, b.log, 0.03)?;
        // The axis starts at the first bin when that is the smallest thing drawn.
        if b.edges[0] <= xv.iter().copied().fold(f64::INFINITY, f64::min) && !b.log {
            xs.lo = b.edges[0];
        }
        let top = b.counts.iter().copied().max().unwrap_or(0).max(1) as f64;
        let ys = Scale {
            lo: 0.0,
            hi: top * 1.08,
            log: false,
            integer: true,
        };
        let (color, cname) = PALETTE[0];
        let mut items: Vec<Item> = b
            .counts
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > 0)
            .map(|(i, &c)| Item::Bar {
                x0: b.edges[i],
                x1: b.edges[i + 1],
                y: c as f64,
                color,
            })
            .collect();
        let label = if b.left_out > 0 {
            format!(
                "{n_drawn} samples ({} at 0 not on the log axis)",
                b.left_out
            )
        } else {
            format!("{n_drawn} samples")
        };
        let mut entries = vec![Entry {
            label,
            swatch: Swatch::Bar(color),
            describe: format!(
                "{cname} bars: samples per bin, {} bins {} from the smallest to the largest value",
                b.counts.len(),
                if b.log {
                    "equal in log space"
                } else {
                    "of equal width"
                }
            ),
        }];
        if let Some((m, label)) = &self.marker {
            items.push(Item::VLine {
                x: *m,
                color: MARK.0,
            });
            entries.push(Entry {
                label: label.clone(),
                swatch: Swatch::Line(MARK.0, true, 2.0),
                describe: format!("dashed {} vertical line", MARK.1),
            });
        }
        Some(Plan {
            title: self.title.clone(),
            x_label: self.x_label.clone(),
            y_label: "samples per bin".into(),
            xs,
            ys,
            y_data_top: None,
            items,
            entries,
        })
    }
}

impl Figure {
    /// The title.
    pub fn title(&self) -> &str {
        match self {
            Figure::Line(p) => &p.title,
            Figure::Histogram(h) => &h.title,
        }
    }

    fn plan(&self) -> Result<Plan, FigureError> {
        match self {
            Figure::Line(p) => p.plan(),
            Figure::Histogram(h) => h.plan(),
        }
        .ok_or_else(|| FigureError::Empty {
            title: self.title().to_string(),
        })
    }

    /// The laid-out figure.
    pub fn scene(&self) -> Result<Scene, FigureError> {
        Ok(self.plan()?.scene())
    }

    /// What is drawn, for the caption: each legend entry with its line style, colour or
    /// marker, the axes' scales, and the notes.
    pub fn key(&self) -> Result<String, FigureError> {
        let p = self.plan()?;
        let mut parts: Vec<String> = p
            .entries
            .iter()
            .map(|e| format!("{}: {}", e.describe, e.label))
            .collect();
        let notes = p
            .items
            .iter()
            .filter(|i| matches!(i, Item::Note(_)))
            .count();
        if notes > 0 {
            parts.push("black ×: where a curve stops (the run diverged)".into());
        }
        let mut axes = Vec::new();
        if p.xs.log {
            axes.push("x");
        }
        if p.ys.log {
            axes.push("y");
        }
        let scale = match axes.len() {
            0 => String::new(),
            1 => format!(" Logarithmic {} axis.", axes[0]),
            _ => " Logarithmic axes.".into(),
        };
        Ok(format!("Drawn: {}.{scale}", parts.join("; ")))
    }

    /// Render to an SVG document.
    pub fn to_svg(&self) -> Result<String, FigureError> {
        Ok(self.scene()?.to_svg())
    }

    /// Render to PNG bytes (RGB, [`SIZE`]), so that the caller can write the file
    /// atomically.
    pub fn to_png(&self) -> Result<Vec<u8>, FigureError> {
        self.png_of(&self.scene()?)
    }

    /// Rasterise this figure's laid-out scene to PNG bytes.
    pub fn png_of(&self, scene: &Scene) -> Result<Vec<u8>, FigureError> {
        use plotters::prelude::*;
        let (w, h) = SIZE;
        let mut buf = vec![0u8; (w as usize) * (h as usize) * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
            scene.draw(&root).map_err(|e| self.err(e))?;
            root.present().map_err(|e| self.err(e))?;
        }
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, w, h);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            // Flat-colour plots compress an order of magnitude better than with the
            // encoder's fast defaults.
            enc.set_compression(png::Compression::Best);
            enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
            let mut wr = enc.write_header().map_err(|e| self.err(e))?;
            wr.write_image_data(&buf).map_err(|e| self.err(e))?;
        }
        Ok(out)
    }

    /// Render to a PNG file.
    pub fn write_png(&self, path: &Path) -> Result<(), FigureError> {
        let bytes = self.to_png()?;
        std::fs::write(path, bytes).map_err(|e| self.err(e))
    }

    fn err(&self, e: impl std::fmt::Display) -> FigureError {
        FigureError::Draw {
            title: self.title().to_string(),
            message: e.to_string(),
        }
    }
}
