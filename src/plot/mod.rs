//! Pictures, as SVG or PNG (chosen by the output file's extension), drawn with `plotters`.
//!
//! * [`time_series`]: stacked panels over one time axis (the replay report).
//!
//! Text in PNGs is drawn with ab_glyph from DejaVu Sans as embedded by the `dejavu` crate, so a
//! picture has its labels on any machine, with or without system fonts; SVGs name the
//! `sans-serif` family and leave the font to the viewer.

mod figure;
mod time_series;

pub use figure::PlotError;
pub use time_series::{time_series, Panel, Series};
