//! `rled-reports`: figures (PNG and SVG, drawn with plotters) and the single-file HTML
//! report. Everything is drawn from data handed in — traces, summaries, report JSON —
//! never by running a simulation.
//!
//! Text renders without system fonts: DejaVu Sans (the `dejavu` crate) is embedded and
//! registered with plotters' `ab_glyph` backend as `sans-serif` before anything is drawn.
//!
//! * [`figure`]: line plots and histograms, and the layout rules every figure follows.
//! * [`scene`]: a laid-out figure as primitives; SVG and PNG output.
//! * [`ticks`]: axis scales and the one tick-label formatter.
//! * [`check`]: the figure checker (reads an SVG back: legend over data, overlapping or
//!   clipped text).
//! * [`html`]: the self-contained page.
//! * [`paper`]: the §5 figure set (Figures 2–14), the γ sweep and the claims of §5.
//! * [`verification`]: figures and tables of a `rled verify` report.
//! * [`tuning`]: figures of a `rled tune` result.
//! * [`page`]: rendering figure sets and the tables shared by `rled report` and `rled reproduce`.

pub mod check;
pub mod figure;
pub mod html;
pub mod page;
pub mod paper;
pub mod scene;
pub mod ticks;
pub mod tuning;
pub mod verification;

pub use figure::{Figure, FigureError, Histogram, LinePlot, Mark, Note, Series, YScale};
pub use paper::NamedFigure;
