//! Stacked panels over one shared x axis (time): one line per series, a legend per panel.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::figure::{color, padded, render, Figure, PlotError, FONT};

/// One line: a label for the legend and its (x, y) points, in x order. Points with a
/// non-finite coordinate are left out of the line (the line joins its neighbours).
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Drawn as dots (measured points) instead of a line.
    pub dots: bool,
    /// Colour index (the palette of `plot::figure::color`); `None`: the series' place in its panel.
    pub color: Option<usize>,
}

/// One panel: its title, the y axis' label (quantity and unit) and its lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

/// Width of a time-series picture, pixels.
const WIDTH: u32 = 1000;
/// Height of one panel, pixels.
const PANEL_HEIGHT: u32 = 260;
/// Height of the picture's title band, pixels.
const TITLE_HEIGHT: u32 = 40;

/// Stacked panels sharing the x axis (time), one line per series, legend per panel; SVG or PNG
/// by `path`'s extension.
///
/// Every panel gets the same x range (that of all finite points); each its own y range. Errors
/// name `path`: an extension other than `.svg` / `.png`, no panel, no finite point at all, or a
/// file that cannot be written.
pub fn time_series(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
) -> Result<(), PlotError> {
    super::figure::Format::of(path)?;
    if panels.is_empty() {
        return Err(PlotError::Empty {
            path: path.to_path_buf(),
            reason: "no panel".into(),
        });
    }
    let xs = finite_range(panels.iter().flat_map(|p| &p.series), |&(x, _)| x);
    let Some(x_range) = xs else {
        return Err(PlotError::Empty {
            path: path.to_path_buf(),
            reason: "no series has a finite point".into(),
        });
    };
    render(
        path,
        &TimeSeries {
            title,
            x_label,
            panels,
            x_range,
        },
    )
}

/// Smallest and largest finite `coord` over the finite points of `series`.
fn finite_range<'a>(
    series: impl Iterator<Item = &'a Series>,
    coord: impl Fn(&(f64, f64)) -> f64,
) -> Option<(f64, f64)> {
    series
        .flat_map(|s| &s.points)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(coord)
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

struct TimeSeries<'a> {
    title: &'a str,
    x_label: &'a str,
    panels: &'a [Panel],
    x_range: (f64, f64),
}

impl Figure for TimeSeries<'_> {
    fn size(&self) -> (u32, u32) {
        (
            WIDTH,
            TITLE_HEIGHT + PANEL_HEIGHT * self.panels.len() as u32,
        )
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let body = root.titled(self.title, (FONT, 22))?;
        let areas = body.split_evenly((self.panels.len(), 1));
        let (x0, x1) = if self.x_range.1 > self.x_range.0 {
            self.x_range
        } else {
            padded(self.x_range.0, self.x_range.1, 0.0)
        };
        for (panel, area) in self.panels.iter().zip(&areas) {
            let (y0, y1) = finite_range(panel.series.iter(), |&(_, y)| y)
                .map_or((-1.0, 1.0), |(lo, hi)| padded(lo, hi, 0.05));
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, (FONT, 16))
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc(self.x_label)
                .y_desc(&panel.y_label)
                .label_style((FONT, 12))
                .light_line_style(WHITE.mix(0.0))
                .draw()?;
            for (i, series) in panel.series.iter().enumerate() {
                let c = color(series.color.unwrap_or(i));
                let points = series
                    .points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite());
                if series.dots {
                    chart
                        .draw_series(points.map(|p| Circle::new(p, 2, c.mix(0.6).filled())))?
                        .label(&series.label)
                        .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
                } else {
                    chart
                        .draw_series(LineSeries::new(points, c.stroke_width(2)))?
                        .label(&series.label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                        });
                }
            }
            if !panel.series.is_empty() {
                chart
                    .configure_series_labels()
                    .label_font((FONT, 12))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()?;
            }
        }
        Ok(())
    }
}
