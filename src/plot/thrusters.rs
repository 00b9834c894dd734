//! The picture of `thrust_allocator plot thrusters`: the thruster layout seen from above
//! (x–y) and from the side (x–z), with positions, directions as arrows, names and the body
//! axes, on equal scales.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::figure::{render, Figure, PlotError, FONT};

/// One thruster as drawn: position (m) and unit direction in the body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ThrusterMark {
    pub name: String,
    pub position: [f64; 3],
    pub direction: [f64; 3],
    pub enabled: bool,
}

/// Draws the layout into `path` (SVG or PNG by extension): `title` on top, `frame_note` (the
/// frame convention) at the bottom, a top view (x right, y up: seen from +z) and a side view
/// (x right, z up: seen from −y). A direction mostly out of a view's plane is drawn as a ring
/// with a dot (towards the viewer) or a cross (away from the viewer).
pub fn thrusters(
    path: &Path,
    title: &str,
    frame_note: &str,
    marks: &[ThrusterMark],
) -> Result<(), PlotError> {
    if marks.is_empty() {
        return Err(PlotError::Empty {
            path: path.to_path_buf(),
            reason: "no thruster".into(),
        });
    }
    render(
        path,
        &Layout {
            title,
            frame_note,
            marks,
        },
    )
}

struct Layout<'a> {
    title: &'a str,
    frame_note: &'a str,
    marks: &'a [ThrusterMark],
}

/// A view: which body axes go right and up, and the sign of the third axis towards the viewer.
struct View {
    caption: &'static str,
    right: usize,
    up: usize,
    /// The body axis pointing out of the page and its sign (+z for the top view, −y for the
    /// side view).
    out: (usize, f64),
}

const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];
/// A direction whose in-plane part is shorter than this is drawn as out of / into the page.
const OUT_OF_PLANE: f64 = 0.3;

impl Figure for Layout<'_> {
    fn size(&self) -> (u32, u32) {
        (1400, 760)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let body = root.titled(self.title, (FONT, 22))?;
        let (views_area, note_area) = body.split_vertically(body.dim_in_pixel().1 - 30);
        note_area.draw(&Text::new(
            self.frame_note.to_string(),
            (12, 6),
            (FONT, 14).into_font().color(&BLACK),
        ))?;
        let views = [
            View {
                caption: "top view (x-y), seen from +z",
                right: 0,
                up: 1,
                out: (2, 1.0),
            },
            View {
                caption: "side view (x-z), seen from -y",
                right: 0,
                up: 2,
                out: (1, -1.0),
            },
        ];
        // One scale for every axis of both views: the largest coordinate plus an arrow.
        let extent = self
            .marks
            .iter()
            .flat_map(|m| m.position)
            .fold(0.0_f64, |a, v| a.max(v.abs()));
        let extent = if extent > 0.0 { extent } else { 0.5 };
        let arrow = 0.35 * extent;
        let half = extent + arrow * 1.3;
        for (view, area) in views.iter().zip(body_split(&views_area)) {
            let area = area.titled(view.caption, (FONT, 16))?;
            // Equal scales: the plotting box is square, the ranges are equal.
            let (w, h) = area.dim_in_pixel();
            let side = (w.min(h) as i32 - 70).max(50) as u32;
            let (dx, dy) = ((w - side - 60) / 2, h.saturating_sub(side + 40));
            let area = area.margin(0, dy, dx, dx);
            let mut chart = ChartBuilder::on(&area)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(-half..half, -half..half)?;
            chart
                .configure_mesh()
                .x_desc(format!("{} [m]", AXIS_NAMES[view.right]))
                .y_desc(format!("{} [m]", AXIS_NAMES[view.up]))
                .label_style((FONT, 12))
                .light_line_style(WHITE.mix(0.0))
                .draw()?;
            // Body axes at the origin.
            let axis_len = 0.6 * extent;
            for (axis, c) in [(view.right, RED), (view.up, GREEN)] {
                let tip = if axis == view.right {
                    (axis_len, 0.0)
                } else {
                    (0.0, axis_len)
                };
                arrow_to(&mut chart, (0.0, 0.0), tip, c, 2, half)?;
                chart.draw_series(std::iter::once(Text::new(
                    AXIS_NAMES[axis].to_string(),
                    (tip.0 * 1.08 + half * 0.01, tip.1 * 1.08 + half * 0.01),
                    (FONT, 16).into_font().color(&c),
                )))?;
            }
            let (out_axis, out_sign) = view.out;
            let origin_mark = format!(
                "{} {}",
                if out_sign > 0.0 { "+" } else { "-" },
                AXIS_NAMES[out_axis]
            );
            chart.draw_series([
                Circle::new((0.0, 0.0), 7, BLUE.stroke_width(2)).into_dyn(),
                Circle::new((0.0, 0.0), 2, BLUE.filled()).into_dyn(),
            ])?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{origin_mark} (towards you)"),
                (half * 0.04, -half * 0.08),
                (FONT, 12).into_font().color(&BLUE),
            )))?;
            // Names of thrusters close together in this view are stacked, not overprinted.
            let mut placed: Vec<(f64, f64)> = Vec::new();
            for m in self.marks {
                let c = if m.enabled {
                    BLACK
                } else {
                    RGBColor(150, 150, 150)
                };
                let p = (m.position[view.right], m.position[view.up]);
                let d = (m.direction[view.right], m.direction[view.up]);
                let out = m.direction[out_axis] * out_sign;
                chart.draw_series(std::iter::once(Circle::new(p, 4, c.filled())))?;
                if d.0.hypot(d.1) >= OUT_OF_PLANE {
                    let tip = (p.0 + arrow * d.0, p.1 + arrow * d.1);
                    arrow_to(&mut chart, p, tip, c, 2, half)?;
                } else if out > 0.0 {
                    chart.draw_series([
                        Circle::new(p, 9, c.stroke_width(2)).into_dyn(),
                        Circle::new(p, 3, c.filled()).into_dyn(),
                    ])?;
                } else {
                    chart.draw_series([
                        Circle::new(p, 9, c.stroke_width(2)).into_dyn(),
                        Cross::new(p, 6, c.stroke_width(2)).into_dyn(),
                    ])?;
                }
                let name = if m.enabled {
                    m.name.clone()
                } else {
                    format!("{} (disabled)", m.name)
                };
                let mut at = (p.0 + half * 0.03, p.1 - half * 0.05);
                while placed
                    .iter()
                    .any(|q| (q.0 - at.0).abs() < 0.35 * half && (q.1 - at.1).abs() < 0.05 * half)
                {
                    at.1 -= 0.055 * half;
                }
                placed.push(at);
                chart.draw_series(std::iter::once(Text::new(
                    name,
                    at,
                    (FONT, 13).into_font().color(&c),
                )))?;
            }
        }
        Ok(())
    }
}

fn body_split<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> Vec<DrawingArea<DB, Shift>> {
    area.split_evenly((1, 2))
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A line from `from` to `to` with a two-stroke head, in data coordinates (`half`: the half
/// width of the range, for the head's size).
fn arrow_to<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    from: (f64, f64),
    to: (f64, f64),
    c: RGBColor,
    width: u32,
    half: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let len = dx.hypot(dy);
    if len == 0.0 {
        return Ok(());
    }
    let (ux, uy) = (dx / len, dy / len);
    let head = (0.04 * half).min(0.5 * len);
    let back = (to.0 - head * ux, to.1 - head * uy);
    let side = (-uy * head * 0.5, ux * head * 0.5);
    chart.draw_series([
        PathElement::new(vec![from, to], c.stroke_width(width)),
        PathElement::new(
            vec![
                (back.0 + side.0, back.1 + side.1),
                to,
                (back.0 - side.0, back.1 - side.1),
            ],
            c.stroke_width(width),
        ),
    ])?;
    Ok(())
}
