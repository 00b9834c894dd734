//! The screen: one frame drawn from the [`Model`] with ratatui. Plain fixed-width text
//! lines, so that every number also reads in a terminal without colour (and in
//! `tmux capture-pane`); colour only adds emphasis. Marks: `SAT` on a saturated DOF or
//! thruster, `OFF` on a disabled thruster, `!` on a refused change.

use std::time::Instant;

use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph};
use ratatui::Frame;

use super::model::{next_method, status_name, DofRow, Model, ThrusterRow, THRUSTER_KEYS};

/// Width of the bars, in cells.
pub const BAR_WIDTH: usize = 25;

/// Below this (N or N·m) a DOF's desired and achieved values are both rounding, not a wrench:
/// the bar stays empty rather than filling to a full scale of, say, 1e-15.
pub const BAR_ZERO: f64 = 1e-6;

/// A bar centred on zero for one DOF: `█` from the centre to the achieved value, `|` at the
/// desired value, scaled to the larger of the two (an empty bar when both are below
/// [`BAR_ZERO`]). A saturated DOF shows a gap between the end of the fill and the `|`.
pub fn dof_bar(desired: f64, achieved: f64, width: usize) -> String {
    let mut cells = vec!['·'; width];
    let centre = width / 2;
    let scale = desired.abs().max(achieved.abs());
    let half = (width - 1 - centre) as f64;
    let at = |x: f64| -> usize {
        if scale.is_nan() || scale <= BAR_ZERO || !x.is_finite() {
            return centre;
        }
        let offset = (x / scale * half).round() as isize;
        (centre as isize + offset).clamp(0, width as isize - 1) as usize
    };
    let a = at(achieved);
    let (lo, hi) = if a < centre { (a, centre) } else { (centre, a) };
    for c in &mut cells[lo..=hi] {
        *c = '█';
    }
    cells[centre] = if a == centre { '┼' } else { cells[centre] };
    cells[at(desired)] = '|';
    cells.into_iter().collect()
}

/// A bar of one thruster inside `[min, max]`: `┼` at zero, `█` from zero to the thrust.
pub fn thrust_bar(thrust: f64, min: f64, max: f64, width: usize) -> String {
    let mut cells = vec!['·'; width];
    if max.partial_cmp(&min) != Some(std::cmp::Ordering::Greater) || !thrust.is_finite() {
        return cells.into_iter().collect();
    }
    let at = |x: f64| -> usize {
        let f = (x.clamp(min, max) - min) / (max - min);
        ((f * (width - 1) as f64).round() as usize).min(width - 1)
    };
    let (z, t) = (at(0.0), at(thrust));
    let (lo, hi) = if t < z { (t, z) } else { (z, t) };
    if t != z {
        for c in &mut cells[lo..=hi] {
            *c = '█';
        }
    }
    if t == z {
        cells[z] = '┼';
    }
    cells.into_iter().collect()
}

fn number(x: Option<f64>, width: usize) -> String {
    match x {
        Some(v) => format!("{v:>width$.3}"),
        None => format!("{:>width$}", "-"),
    }
}

fn dof_line(r: &DofRow) -> Line<'static> {
    let text = format!(
        " {:<6} {:>10.3} {:>10.3} {:>11.3}  {:<4} {}  {}",
        r.dof.name(),
        r.desired,
        r.achieved,
        r.unallocated,
        r.dof.unit(),
        dof_bar(r.desired, r.achieved, BAR_WIDTH),
        if r.saturated { "SAT" } else { "" }
    );
    let style = if r.saturated {
        Style::new().fg(Color::Red).add_modifier(Modifier::BOLD)
    } else {
        Style::new()
    };
    Line::styled(text, style)
}

fn thruster_line(r: &ThrusterRow, name_width: usize) -> Line<'static> {
    let bar = match (r.thrust, r.limits) {
        (Some(f), Some((min, max))) => thrust_bar(f, min, max, BAR_WIDTH),
        _ => format!("{:^BAR_WIDTH$}", "(limits not read yet)"),
    };
    let marks = [(r.saturated, "SAT"), (!r.enabled, "OFF")]
        .iter()
        .filter(|(on, _)| *on)
        .map(|(_, m)| *m)
        .collect::<Vec<_>>()
        .join(" ");
    let text = format!(
        " {}  {:<name_width$} {} {} [{}] {} {} {:<6} {}",
        r.key.unwrap_or(' '),
        r.name,
        number(r.thrust, 9),
        number(r.limits.map(|l| l.0), 8),
        bar,
        number(r.limits.map(|l| l.1), 7),
        number(r.command, 10),
        r.unit,
        marks
    );
    let style = if !r.enabled {
        Style::new().fg(Color::DarkGray)
    } else if r.saturated {
        Style::new().fg(Color::Red).add_modifier(Modifier::BOLD)
    } else {
        Style::new()
    };
    Line::styled(text, style)
}

/// The node's state: method, status, rates and counts.
fn node_lines(m: &Model) -> Vec<Line<'static>> {
    let Some((_, s)) = &m.status else {
        return vec![];
    };
    let diag = |k: &str| m.diagnostic(k).unwrap_or("-").to_string();
    let rate = m
        .diagnostic("input_rate_hz")
        .and_then(|v| v.parse::<f64>().ok())
        .map_or("-".to_string(), |r| format!("{r:.1}"));
    vec![
        Line::raw(format!(
            " method {}  (used: {})    status {} | {}",
            s.method,
            s.method_used,
            status_name(s.status),
            s.status_text
        )),
        Line::raw(format!(
            " input {rate} Hz    solve {:.1} µs    iterations {}    rejected {}    skipped {}    watchdog {}",
            s.solve_time_us,
            s.iterations,
            s.rejected_count,
            s.skipped_count,
            diag("watchdog"),
        )),
        Line::raw(if s.current.iter().any(|&c| c > 0.0)
            || s.max_current > 0.0
            || m.diagnostic("voltage_source").is_some_and(|v| v.starts_with("battery_state"))
        {
            let budget = if s.max_current > 0.0 {
                format!(" of max_current {:.1} A ({:.0} %)", s.max_current, 100.0 * s.total_current / s.max_current)
            } else {
                "  (no max_current)".to_string()
            };
            format!(
                " supply {:.2} V ({})    current {:.2} A{budget}",
                s.supply_voltage,
                diag("voltage_source"),
                s.total_current
            )
        } else {
            String::new()
        }),
        Line::raw(match s.uncontrollable_dofs.is_empty() {
            true => String::new(),
            false => format!(" uncontrollable: {}", s.uncontrollable_dofs.join(", ")),
        }),
    ]
}

/// `text` cut into pieces of `width` characters (a refusal's reason can be long).
fn wrapped(text: &str, width: usize) -> Vec<String> {
    let chars: Vec<char> = text.chars().collect();
    chars
        .chunks(width.max(1))
        .map(|c| c.iter().collect())
        .collect()
}

/// Every line of the screen, the notice wrapped at `width` characters.
pub fn lines(m: &Model, now: Instant, width: usize) -> Vec<Line<'static>> {
    let mut out = Vec::new();
    if !m.live(now) {
        out.push(Line::styled(
            format!(" {}", m.no_data_text(now)),
            Style::new().fg(Color::Yellow).add_modifier(Modifier::BOLD),
        ));
        out.push(Line::raw(""));
    } else {
        out.extend(node_lines(m));
        out.push(Line::styled(
            format!(
                " {:<6} {:>10} {:>10} {:>11}  {:<4} {:^BAR_WIDTH$}",
                "dof", "desired", "achieved", "unallocated", "unit", "achieved █  desired |"
            ),
            Style::new().add_modifier(Modifier::BOLD),
        ));
        out.extend(m.dof_rows().iter().map(dof_line));
        out.push(Line::raw(""));
        let rows = m.thruster_rows();
        let w = rows.iter().map(|r| r.name.len()).max().unwrap_or(8).max(8);
        out.push(Line::styled(
            format!(
                " {}  {:<w$} {:>9} {:>8} [{:^BAR_WIDTH$}] {:>7} {:>10} {:<6} {}",
                "k",
                "thruster",
                "thrust N",
                "min N",
                "thrust in [min, max]",
                "max N",
                "command",
                "unit",
                "marks"
            ),
            Style::new().add_modifier(Modifier::BOLD),
        ));
        out.extend(rows.iter().map(|r| thruster_line(r, w)));
        out.push(Line::raw(""));
    }
    let n = m.status.as_ref().map_or(0, |(_, s)| s.name.len());
    let next = m.status.as_ref().map_or(String::new(), |(_, s)| {
        format!(" (next: {})", next_method(&s.method))
    });
    let keys = match n {
        0 => String::new(),
        _ => format!(
            "   {}-{} toggle a thruster",
            THRUSTER_KEYS.chars().next().unwrap_or('1'),
            THRUSTER_KEYS.chars().nth(n - 1).unwrap_or('1')
        ),
    };
    out.push(Line::raw(format!(" keys: q quit   m method{next}{keys}")));
    if let Some(notice) = &m.notice {
        let style = if notice.refused {
            Style::new().fg(Color::Red).add_modifier(Modifier::BOLD)
        } else {
            Style::new().fg(Color::Green)
        };
        for piece in wrapped(&notice.text, width.saturating_sub(1)) {
            out.push(Line::styled(format!(" {piece}"), style));
        }
    }
    out
}

/// Draws one frame.
pub fn draw(frame: &mut Frame, m: &Model, now: Instant) {
    let state = if m.live(now) { "live" } else { "NO DATA" };
    let block = Block::bordered().title(Span::styled(
        format!(" thrust_allocator monitor: {} [{state}] ", m.node),
        Style::new().add_modifier(Modifier::BOLD),
    ));
    let area: Rect = frame.area();
    let inner = usize::from(area.width.saturating_sub(2));
    frame.render_widget(Paragraph::new(lines(m, now, inner)).block(block), area);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{AllocationStatus, ThrustCommand, Wrench};
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;
    use ros2_client::ParameterValue;

    #[test]
    fn dof_bar_shows_the_gap_between_achieved_and_desired() {
        // desired 10, achieved 5 on 11 cells: centre 5, half 5; achieved at 5 + 2.5 → 8
        // (rounded away), desired at 10.
        assert_eq!(dof_bar(10.0, 5.0, 11), "·····████·|");
        assert_eq!(dof_bar(-10.0, -10.0, 11), "|█████·····");
        assert_eq!(dof_bar(0.0, 0.0, 11), "·····|·····");
        // Rounding is no wrench: no bar full to a scale of 1e-14 (the roll and pitch of a
        // saturated BlueROV2 Heavy showed one).
        assert_eq!(dof_bar(0.0, -1e-14, 11), "·····|·····");
        assert_eq!(dof_bar(2e-7, 3e-7, 11), "·····|·····");
        assert_eq!(dof_bar(0.0, 1e-3, 11), "·····|█████");
    }

    #[test]
    fn thrust_bar_fills_from_zero_within_the_limits() {
        // [-40, 60] on 11 cells: zero at 4, 60 at 10, -40 at 0.
        assert_eq!(thrust_bar(60.0, -40.0, 60.0, 11), "····███████");
        assert_eq!(thrust_bar(-40.0, -40.0, 60.0, 11), "█████······");
        assert_eq!(thrust_bar(0.0, -40.0, 60.0, 11), "····┼······");
        assert_eq!(thrust_bar(1e9, -40.0, 60.0, 11), "····███████");
    }

    #[test]
    fn the_screen_shows_numbers_marks_and_the_no_data_line() {
        let t0 = Instant::now();
        let mut m = Model::new("/rov1/thrust_allocator", "thrust_allocator");
        m.on_status(
            AllocationStatus {
                method: "qp".into(),
                method_used: "qp".into(),
                desired: Wrench::from_array(&[150.0, 0.0, 0.0, 0.0, 0.0, 5.0]),
                achieved: Wrench::from_array(&[129.401, 0.0, 0.0, 0.0, 0.0, 0.0]),
                unallocated: Wrench::from_array(&[20.599, 0.0, 0.0, 0.0, 0.0, 5.0]),
                name: vec!["front".into(), "rear".into()],
                saturated: vec![true, false],
                enabled: vec![true, false],
                status: AllocationStatus::STATUS_SATURATED,
                status_text: "limits".into(),
                ..Default::default()
            },
            t0,
        );
        m.on_command(
            ThrustCommand {
                name: vec!["front".into(), "rear".into()],
                thrust: vec![51.5, 0.0],
                command: vec![1900.0, 1500.0],
                command_unit: vec!["us".into(), "us".into()],
                ..Default::default()
            },
            t0,
        );
        m.on_params(
            vec![
                "dofs".into(),
                "thruster_defaults.min_thrust".into(),
                "thruster_defaults.max_thrust".into(),
            ],
            vec![
                ParameterValue::StringArray(vec!["surge".into(), "yaw".into()]),
                ParameterValue::Double(-40.0),
                ParameterValue::Double(51.5),
            ],
        );
        let screen = |m: &Model, now: Instant| {
            let mut t = Terminal::new(TestBackend::new(120, 20)).unwrap();
            t.draw(|f| draw(f, m, now)).unwrap();
            let buf = t.backend().buffer().clone();
            (0..buf.area.height)
                .map(|y| {
                    (0..buf.area.width)
                        .map(|x| buf[(x, y)].symbol().to_string())
                        .collect::<String>()
                })
                .collect::<Vec<_>>()
        };
        let live = screen(&m, t0);
        let find = |s: &[String], what: &str| {
            s.iter()
                .find(|l| l.contains(what))
                .cloned()
                .unwrap_or_default()
        };
        assert!(find(&live, "method qp").contains("status saturated | limits"));
        let surge = find(&live, " surge ");
        assert!(
            surge.contains("150.000")
                && surge.contains("129.401")
                && surge.contains("20.599")
                && surge.trim_end_matches([' ', '│']).ends_with("SAT"),
            "{surge}"
        );
        let front = find(&live, " front ");
        assert!(
            front.contains("51.500")
                && front.contains("1900.000")
                && front.contains("us")
                && front.contains("SAT"),
            "{front}"
        );
        let rear = find(&live, " rear ");
        assert!(rear.contains("OFF") && !rear.contains("SAT"), "{rear}");
        assert!(find(&live, "keys:").contains("m method (next: wls)   1-2 toggle a thruster"));
        m.notice = Some(crate::ros::monitor::model::Notice {
            text: format!("! method = walsh refused by the node: {}", "x".repeat(150)),
            refused: true,
        });
        let live = screen(&m, t0);
        let at = live
            .iter()
            .position(|l| l.contains("refused by the node"))
            .unwrap();
        let shown: String = live[at..at + 2]
            .iter()
            .map(|l| l.trim_matches(['│', ' ']))
            .collect();
        assert!(
            shown.ends_with(&"x".repeat(150)),
            "the reason is wrapped, not cut: {shown}"
        );
        let stale = screen(&m, t0 + std::time::Duration::from_secs(2));
        assert!(find(&stale, "no data from /rov1/thrust_allocator").contains("2.0 s ago"));
        assert!(
            find(&stale, " surge ").is_empty(),
            "stale numbers are not shown as live"
        );
    }
}
