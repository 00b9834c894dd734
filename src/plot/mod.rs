//! Pictures, as SVG or PNG (chosen by the output file's extension), drawn with `plotters`.
//!
//! * [`time_series`]: stacked panels over one time axis (the replay report);
//! * [`attainable()`]: a 2-D slice of the attainable wrench set, with a request and what each
//!   method achieved (`thrust_allocator plot attainable`);
//! * [`thrusters()`]: the thruster layout seen from above and from the side
//!   (`thrust_allocator plot thrusters`).
//!
//! Text in PNGs is drawn with ab_glyph from DejaVu Sans as embedded by the `dejavu` crate, so a
//! picture has its labels on any machine, with or without system fonts; SVGs name the
//! `sans-serif` family and leave the font to the viewer.

pub mod attainable;
mod figure;
pub mod thrusters;
mod time_series;

pub use attainable::{attainable, AttainablePlot};
pub use figure::PlotError;
pub use thrusters::{thrusters, ThrusterMark};
pub use time_series::{time_series, Panel, Series};
