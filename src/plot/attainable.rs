//! The picture of `thrust_allocator plot attainable`: a 2-D slice of the attainable wrench
//! set (computed in [`crate::alloc::attainable::attainable_slice`]), the desired wrench and
//! each method's achieved wrench, joined by a line.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::figure::{color, padded, render, Figure, PlotError, FONT};

/// What to draw: the slice's vertices (counter-clockwise, as `attainable_slice` gives them)
/// and, optionally, a request with each method's result, all in the plot's (x, y) DOFs.
#[derive(Debug, Clone, PartialEq)]
pub struct AttainablePlot {
    pub title: String,
    /// Axis labels, with units (e.g. `surge [N]`).
    pub x_label: String,
    pub y_label: String,
    pub vertices: Vec<[f64; 2]>,
    /// The slice's name in the legend ("attainable slice" when empty).
    pub label: String,
    /// More slices drawn as outlines over the first (e.g. at other supply voltages): (legend
    /// name, vertices).
    pub more: Vec<(String, Vec<[f64; 2]>)>,
    pub desired: Option<[f64; 2]>,
    /// (method, achieved point).
    pub achieved: Vec<(String, [f64; 2])>,
}

/// Draws `plot` into `path` (SVG or PNG by extension). The slice is one filled `<polygon>`
/// with one point per vertex.
pub fn attainable(path: &Path, plot: &AttainablePlot) -> Result<(), PlotError> {
    if plot.vertices.is_empty() {
        return Err(PlotError::Empty {
            path: path.to_path_buf(),
            reason: "the slice has no vertex".into(),
        });
    }
    render(path, plot)
}

/// Extra height above the data, as a fraction of its span, kept free for the legend.
const LEGEND_ROOM: f64 = 0.3;

impl Figure for AttainablePlot {
    fn size(&self) -> (u32, u32) {
        (900, 760)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let all = self
            .vertices
            .iter()
            .chain(self.more.iter().flat_map(|(_, v)| v))
            .chain(&self.desired)
            .chain(self.achieved.iter().map(|(_, p)| p))
            .chain(std::iter::once(&[0.0, 0.0]));
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in all {
            x0 = x0.min(p[0]);
            x1 = x1.max(p[0]);
            y0 = y0.min(p[1]);
            y1 = y1.max(p[1]);
        }
        let (x0, x1) = padded(x0, x1, 0.08);
        let (y0, y1) = padded(y0, y1, 0.08);
        // Room above the data for the legend (upper right), so it hides no point.
        let y1 = y1 + LEGEND_ROOM * (y1 - y0);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 18))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(75)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style((FONT, 13))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        // The axes through the origin.
        let grey = RGBColor(120, 120, 120);
        chart.draw_series([
            PathElement::new(vec![(x0, 0.0), (x1, 0.0)], grey.stroke_width(1)),
            PathElement::new(vec![(0.0, y0), (0.0, y1)], grey.stroke_width(1)),
        ])?;
        let fill = RGBColor(70, 130, 200);
        let n = self.vertices.len();
        let corners: Vec<(f64, f64)> = self.vertices.iter().map(|p| (p[0], p[1])).collect();
        let mut outline = corners.clone();
        outline.push(corners[0]);
        let label = format!(
            "{} ({n} vert{})",
            if self.label.is_empty() {
                "attainable slice"
            } else {
                &self.label
            },
            if n == 1 { "ex" } else { "ices" }
        );
        chart
            .draw_series(std::iter::once(Polygon::new(
                corners.clone(),
                fill.mix(0.25),
            )))?
            .label(label)
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 6), (x + 20, y + 6)], fill.mix(0.4).filled())
            });
        chart.draw_series(std::iter::once(PathElement::new(
            outline,
            fill.stroke_width(2),
        )))?;
        chart.draw_series(corners.iter().map(|&p| Circle::new(p, 3, fill.filled())))?;
        for (i, (name, vertices)) in self.more.iter().enumerate() {
            // Colours after the methods' (which start at 1).
            let c = color(self.achieved.len() + 1 + i);
            let mut outline: Vec<(f64, f64)> = vertices.iter().map(|p| (p[0], p[1])).collect();
            if let Some(&first) = outline.first() {
                outline.push(first);
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    outline,
                    c.stroke_width(3),
                )))?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                });
        }
        if let Some(d) = self.desired {
            let d = (d[0], d[1]);
            for (i, (method, a)) in self.achieved.iter().enumerate() {
                let c = color(i + 1);
                let a = (a[0], a[1]);
                chart
                    .draw_series([
                        PathElement::new(vec![d, a], c.stroke_width(2)).into_dyn(),
                        // Later methods get smaller dots, so equal points stay visible.
                        Circle::new(a, 9_u32.saturating_sub(2 * i as u32).max(3), c.filled())
                            .into_dyn(),
                    ])?
                    .label(format!("{method}: achieved"))
                    .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
            }
            chart
                .draw_series(std::iter::once(Cross::new(d, 8, BLACK.stroke_width(3))))?
                .label("desired")
                .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(3)));
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
        Ok(())
    }
}
