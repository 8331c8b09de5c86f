//! `rled-reports`: figures (PNG and SVG, drawn with plotters) and the single-file HTML
//! report. Everything is drawn from data handed in — traces, summaries, report JSON —
//! never by running a simulation.
//!
//! Text renders without system fonts: DejaVu Sans (the `dejavu` crate) is embedded and
//! registered with plotters' `ab_glyph` backend as `sans-serif` before anything is drawn.

pub mod figure;
pub mod html;

pub use figure::{Figure, FigureError, Histogram, LinePlot, Series};
