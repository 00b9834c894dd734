//! Measured thruster curves: tables of (command, force, current) rows, each measured at one
//! supply voltage, as Blue Robotics publishes for the T200 (`data/t200/`).
//!
//! * **The monotone fix.** Measured force is not always monotone in the command (a row a few
//!   grams below its neighbour). Each table's force is replaced by its isotonic (least-squares,
//!   non-decreasing) fit, computed by pool-adjacent-violators ([`monotone_fit`]): the smallest
//!   change, in the sum of squares, that makes the rows invertible. Rows already in order are
//!   kept exactly. Currents are kept as measured.
//! * **The voltage.** At a voltage between two tables, the force and the current at a command
//!   are interpolated linearly in voltage between the two tables' values at that command
//!   (each table interpolated linearly in the command). Outside the measured voltages the
//!   nearest table is used, and [`AtVoltage::clamped`] says so.
//! * **The inverse.** The command for a thrust is the command whose interpolated force is that
//!   thrust: the first (closest to neutral) where the force is flat.
//! * **The dead band.** The rows that give exactly zero force are the ESC's dead band; neutral
//!   is their middle. The thruster gives no thrust smaller than the smallest it gives outside
//!   them (the first rows past the band, each side): a thrust strictly between those two
//!   forces, other than zero, is not produced ([`AtVoltage::produced`] is then 0).
//!
//! A curve is evaluated once per voltage change ([`Measured::at`]); the per-tick calls
//! ([`AtVoltage::command`], [`AtVoltage::produced`], [`AtVoltage::current`]) only search it.

/// One table: rows sorted by command, measured at one supply voltage.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// V.
    pub voltage: f64,
    /// The command of each row (e.g. ESC pulse width, µs), strictly increasing.
    pub command: Vec<f64>,
    /// N, after the monotone fix: non-decreasing.
    pub force: Vec<f64>,
    /// N, as measured (for plots).
    pub raw_force: Vec<f64>,
    /// A drawn by one thruster, as measured.
    pub current: Vec<f64>,
    /// Where the rows came from: a file path, or "inline".
    pub source: String,
}

/// A table's rows as given, before validation.
#[derive(Clone, Debug, PartialEq)]
pub struct Rows {
    pub command: Vec<f64>,
    /// N.
    pub force: Vec<f64>,
    /// A.
    pub current: Vec<f64>,
}

/// Why a table or a set of tables is refused: the field and the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct TableError {
    pub field: &'static str,
    pub value: String,
    pub reason: String,
}

fn table_err(field: &'static str, value: impl ToString, reason: impl Into<String>) -> TableError {
    TableError {
        field,
        value: value.to_string(),
        reason: reason.into(),
    }
}

impl Table {
    /// Validates one table and applies the monotone fix. Rows may come in any order of command.
    pub fn new(voltage: f64, rows: Rows, source: String) -> Result<Table, TableError> {
        if !(voltage.is_finite() && voltage > 0.0) {
            return Err(table_err(
                "voltage",
                format!("{voltage} V"),
                "must be > 0 V",
            ));
        }
        let n = rows.command.len();
        if n < 3 {
            return Err(table_err(
                "command",
                format!("{n} rows"),
                "needs at least 3 rows (reverse, neutral, forward)",
            ));
        }
        for (field, len) in [("force", rows.force.len()), ("current", rows.current.len())] {
            if len != n {
                return Err(table_err(
                    field,
                    format!("{len} rows"),
                    format!("must have as many rows as command ({n})"),
                ));
            }
        }
        for (field, v) in [
            ("command", &rows.command),
            ("force", &rows.force),
            ("current", &rows.current),
        ] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(table_err(
                    field,
                    v[i],
                    format!("row {} is not a finite number", i + 1),
                ));
            }
        }
        if let Some(i) = rows.current.iter().position(|&c| c < 0.0) {
            return Err(table_err(
                "current",
                format!("{} A", rows.current[i]),
                format!(
                    "row {} is negative: a thruster draws current, it does not give it",
                    i + 1
                ),
            ));
        }
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| rows.command[a].total_cmp(&rows.command[b]));
        let command: Vec<f64> = order.iter().map(|&i| rows.command[i]).collect();
        if let Some(w) = command.windows(2).position(|w| w[1] == w[0]) {
            return Err(table_err(
                "command",
                command[w],
                "appears in two rows: each command must be measured once",
            ));
        }
        let raw_force: Vec<f64> = order.iter().map(|&i| rows.force[i]).collect();
        let current: Vec<f64> = order.iter().map(|&i| rows.current[i]).collect();
        let force = monotone_fit(&raw_force);
        if !(force[0] < 0.0 && force[n - 1] > 0.0) {
            return Err(table_err(
                "force",
                format!("[{}, {}] N", force[0], force[n - 1]),
                "must run from a reverse (negative) force to a forward (positive) one",
            ));
        }
        Ok(Table {
            voltage,
            command,
            force,
            raw_force,
            current,
            source,
        })
    }
}

/// The least-squares non-decreasing fit of `y` (pool-adjacent-violators, equal weights): each
/// run of rows that breaks the order is replaced by its mean, merged leftwards until the
/// sequence is non-decreasing. Deterministic; a sequence already in order is returned as is.
pub fn monotone_fit(y: &[f64]) -> Vec<f64> {
    // Blocks of (sum, count), each the mean of a run of rows.
    let mut blocks: Vec<(f64, usize)> = Vec::with_capacity(y.len());
    for &v in y {
        blocks.push((v, 1));
        while blocks.len() > 1 {
            let (s1, n1) = blocks[blocks.len() - 1];
            let (s0, n0) = blocks[blocks.len() - 2];
            if s0 / n0 as f64 <= s1 / n1 as f64 {
                break;
            }
            blocks.pop();
            *blocks.last_mut().expect("two blocks") = (s0 + s1, n0 + n1);
        }
    }
    let mut out = Vec::with_capacity(y.len());
    for (s, n) in blocks {
        let mean = if n == 1 { s } else { s / n as f64 };
        out.extend(std::iter::repeat_n(mean, n));
    }
    out
}

/// A measured curve: its tables sorted by voltage.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    pub tables: Vec<Table>,
}

impl Measured {
    /// At least one table; no two at the same voltage.
    pub fn new(mut tables: Vec<Table>) -> Result<Measured, TableError> {
        if tables.is_empty() {
            return Err(table_err("tables", "none", "needs at least one table"));
        }
        tables.sort_by(|a, b| a.voltage.total_cmp(&b.voltage));
        if let Some(w) = tables.windows(2).find(|w| w[0].voltage == w[1].voltage) {
            return Err(table_err(
                "voltage",
                format!("{} V", w[0].voltage),
                "is the voltage of two tables",
            ));
        }
        Ok(Measured { tables })
    }

    /// The measured voltages, V: `(lowest, highest)`.
    pub fn voltage_range(&self) -> (f64, f64) {
        (
            self.tables[0].voltage,
            self.tables[self.tables.len() - 1].voltage,
        )
    }

    /// The widest thrust limits over every table, N: `(min, max)`.
    pub fn envelope(&self) -> (f64, f64) {
        self.tables.iter().fold((0.0, 0.0), |(lo, hi), t| {
            (lo.min(t.force[0]), hi.max(t.force[t.force.len() - 1]))
        })
    }

    /// The curve at `voltage` (V, finite): the tables interpolated in voltage on the union of
    /// their commands, clamped to the nearest table outside the measured range.
    pub fn at(&self, voltage: f64) -> AtVoltage {
        let (lo, hi) = self.voltage_range();
        // A non-finite voltage (callers refuse it before) is taken as the highest table.
        let used = if voltage.is_finite() {
            voltage.clamp(lo, hi)
        } else {
            hi
        };
        let j = self.tables.partition_point(|t| t.voltage <= used).max(1) - 1;
        let (a, b, w) = if j + 1 < self.tables.len() {
            let (a, b) = (&self.tables[j], &self.tables[j + 1]);
            (a, b, (used - a.voltage) / (b.voltage - a.voltage))
        } else {
            let a = &self.tables[j];
            (a, a, 0.0)
        };
        let mut command: Vec<f64> = a.command.iter().chain(&b.command).copied().collect();
        command.sort_by(f64::total_cmp);
        command.dedup();
        let mix = |ya: &[f64], yb: &[f64], x: f64| {
            let (va, vb) = (lerp_table(&a.command, ya, x), lerp_table(&b.command, yb, x));
            if w == 0.0 {
                va
            } else {
                (1.0 - w) * va + w * vb
            }
        };
        let force: Vec<f64> = command
            .iter()
            .map(|&x| mix(&a.force, &b.force, x))
            .collect();
        let current: Vec<f64> = command
            .iter()
            .map(|&x| mix(&a.current, &b.current, x))
            .collect();
        AtVoltage::new(voltage, used, command, force, current)
    }
}

/// A measured curve evaluated at one voltage.
#[derive(Clone, Debug, PartialEq)]
pub struct AtVoltage {
    /// V, as asked.
    pub requested: f64,
    /// V, the voltage the curve is evaluated at (`requested` clamped to the tables).
    pub voltage: f64,
    command: Vec<f64>,
    force: Vec<f64>,
    current: Vec<f64>,
    /// First and last row of the zero-force band (`first > last` when the force crosses zero
    /// between two rows: then `first - 1` and `first` bracket the crossing).
    zero_first: usize,
    zero_last: usize,
    /// The command for zero thrust.
    pub neutral: f64,
    /// A drawn at the neutral command.
    idle: f64,
    /// N: the thrusts the thruster does not give, `(below, above)`: any thrust strictly
    /// between them other than 0 (both 0 without a zero-force band).
    pub deadband: (f64, f64),
    /// Where [`AtVoltage::locate`] starts its search: for thrust in bucket b of
    /// [0, max] (of [min, 0]), `BUCKETS` equal buckets each side, a row at or before the answer.
    pos_start: Vec<usize>,
    neg_start: Vec<usize>,
    /// BUCKETS / max, BUCKETS / −min.
    pos_scale: f64,
    neg_scale: f64,
    /// Per row i ≥ 1, the current on the segment from row i − 1 to row i as `c + (f − f₀) a`:
    /// (f₀, c, a), precomputed so that a current costs no division.
    current_segment: Vec<(f64, f64, f64)>,
}

/// Buckets per side of the thrust index: about one row of a 201-row sheet each.
const BUCKETS: usize = 128;

impl AtVoltage {
    fn new(
        requested: f64,
        voltage: f64,
        command: Vec<f64>,
        force: Vec<f64>,
        current: Vec<f64>,
    ) -> AtVoltage {
        let n = force.len();
        let zero_first = force.partition_point(|&f| f < 0.0);
        let zero_last = force.partition_point(|&f| f <= 0.0);
        // Rows [zero_first, zero_last) give exactly 0 N; Table::new ensures both ends exist.
        let (neutral, deadband, zf, zl) = if zero_last > zero_first {
            let neutral = 0.5 * (command[zero_first] + command[zero_last - 1]);
            let below = if zero_first > 0 {
                force[zero_first - 1]
            } else {
                0.0
            };
            let above = if zero_last < n { force[zero_last] } else { 0.0 };
            (neutral, (below, above), zero_first, zero_last - 1)
        } else {
            // The force crosses zero between rows zero_first - 1 and zero_first.
            let i = zero_first;
            let t = -force[i - 1] / (force[i] - force[i - 1]);
            let neutral = command[i - 1] + t * (command[i] - command[i - 1]);
            (neutral, (0.0, 0.0), i, i - 1)
        };
        // The thrust index: bucket b of the forward side holds thrusts in [b, b + 1) × max / B;
        // its search starts at the first row whose force reaches b × max / B. The reverse side
        // mirrors it: thrusts in (−(b + 1), −b] × −min / B start at the first row whose force
        // exceeds −(b + 1) × −min / B.
        let (max, min) = (force[n - 1], force[0]);
        let from = zl + 1;
        let pos_start = (0..BUCKETS)
            .map(|b| {
                let edge = max * b as f64 / BUCKETS as f64;
                from + force[from..].partition_point(|&x| x < edge)
            })
            .collect();
        let neg_start = (0..BUCKETS)
            .map(|b| {
                let edge = min * (b + 1) as f64 / BUCKETS as f64;
                force[..zf].partition_point(|&x| x <= edge)
            })
            .collect();
        let idle = lerp_table(&command, &current, neutral);
        // Row 0 has no segment below it; its entry is never read (locate returns i ≥ 1).
        let current_segment = (0..n)
            .map(|i| {
                if i == 0 {
                    (force[0], current[0], 0.0)
                } else if force[i] > force[i - 1] {
                    let a = (current[i] - current[i - 1]) / (force[i] - force[i - 1]);
                    (force[i - 1], current[i - 1], a)
                } else {
                    // A zero-width segment: locate's t is 1 there, the row's own current.
                    (force[i], current[i], 0.0)
                }
            })
            .collect();
        AtVoltage {
            idle,
            requested,
            voltage,
            command,
            force,
            current,
            zero_first: zf,
            zero_last: zl,
            neutral,
            deadband,
            pos_start,
            neg_start,
            current_segment,
            pos_scale: BUCKETS as f64 / max,
            neg_scale: BUCKETS as f64 / -min,
        }
    }

    /// Whether the voltage asked lay outside the measured voltages.
    pub fn clamped(&self) -> bool {
        self.requested != self.voltage
    }

    /// N: the most negative thrust.
    pub fn min_thrust(&self) -> f64 {
        self.force[0]
    }

    /// N: the largest thrust.
    pub fn max_thrust(&self) -> f64 {
        self.force[self.force.len() - 1]
    }

    /// A: the largest current over the rows.
    pub fn max_current(&self) -> f64 {
        self.current.iter().fold(0.0, |m, &c| m.max(c))
    }

    /// The rows at this voltage: (command, force N, current A).
    pub fn rows(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        (0..self.command.len()).map(|i| (self.command[i], self.force[i], self.current[i]))
    }

    /// The thrust the thruster gives when asked for `f` N: 0 inside the dead band, else `f`
    /// within the limits.
    #[inline]
    pub fn produced(&self, f: f64) -> f64 {
        let (below, above) = self.deadband;
        if f > below && f < above {
            0.0
        } else {
            f.clamp(self.min_thrust(), self.max_thrust())
        }
    }

    /// The segment where the force is `f` (already produced, not 0): rows `i - 1` and `i`.
    #[inline]
    fn segment(&self, f: f64) -> usize {
        let n = self.force.len();
        if f > 0.0 {
            // First row past the band whose force reaches f: from the bucket's first row on.
            let b = ((f * self.pos_scale) as usize).min(BUCKETS - 1);
            let mut i = self.pos_start[b];
            while i < n && self.force[i] < f {
                i += 1;
            }
            i.min(n - 1)
        } else {
            // The first row whose force exceeds f, at most the first zero row.
            let b = ((-f * self.neg_scale) as usize).min(BUCKETS - 1);
            let mut i = self.neg_start[b];
            while i < self.zero_first && self.force[i] <= f {
                i += 1;
            }
            i.max(1)
        }
    }

    /// The segment and the fraction along it where the force is `f` (already produced, not
    /// 0): rows `i - 1` and `i`, and `t` in [0, 1].
    #[inline]
    fn locate(&self, f: f64) -> (usize, f64) {
        let i = self.segment(f);
        let (f0, f1) = (self.force[i - 1], self.force[i]);
        let t = if f1 > f0 {
            ((f - f0) / (f1 - f0)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        (i, t)
    }

    /// The command for thrust `f` N: neutral for a thrust not produced, else the command
    /// whose force is the produced thrust.
    #[inline]
    pub fn command(&self, f: f64) -> f64 {
        let f = self.produced(f);
        if f == 0.0 {
            return self.neutral;
        }
        let (i, t) = self.locate(f);
        self.command[i - 1] + t * (self.command[i] - self.command[i - 1])
    }

    /// A drawn at thrust `f` N (the produced thrust's command, interpolated in the rows).
    #[inline]
    pub fn current(&self, f: f64) -> f64 {
        let f = self.produced(f);
        if f == 0.0 {
            return self.idle;
        }
        let (f0, c, a) = self.current_segment[self.segment(f)];
        c + (f - f0) * a
    }

    /// A convex, piecewise-linear bound on the current as a function of thrust that is never
    /// below the data: lines `(a, b)` with `current(f) <= max_j (a_j f + b_j)` for every `f`
    /// within the limits: about `segments` of them (at most `segments` + 2: the knots also
    /// take the lowest vertex).
    ///
    /// The construction: the lower convex hull `L` of the rows (force, current), lifted by the
    /// largest amount a row lies above it (`L + d >= every row`, and so between rows, where
    /// both are linear), then interpolated at a subset of its vertices (the ends, the lowest
    /// vertex, the rest spread evenly): an interpolant of a convex function at some of its
    /// points is above it between them, and convex.
    pub fn current_bound(&self, segments: usize) -> Vec<(f64, f64)> {
        // Rows by force; rows of equal force keep their largest current.
        let mut pts: Vec<(f64, f64)> = Vec::with_capacity(self.force.len());
        for (&f, &c) in self.force.iter().zip(&self.current) {
            match pts.last_mut() {
                Some(last) if last.0 == f => last.1 = last.1.max(c),
                _ => pts.push((f, c)),
            }
        }
        // Lower hull, monotone chain.
        let mut hull: Vec<(f64, f64)> = Vec::with_capacity(pts.len());
        for &p in &pts {
            while hull.len() >= 2 {
                let (o, a) = (hull[hull.len() - 2], hull[hull.len() - 1]);
                let cross = (a.0 - o.0) * (p.1 - o.1) - (a.1 - o.1) * (p.0 - o.0);
                if cross <= 0.0 {
                    hull.pop();
                } else {
                    break;
                }
            }
            hull.push(p);
        }
        let lift = pts
            .iter()
            .map(|&(f, c)| c - lerp_points(&hull, f))
            .fold(0.0, f64::max);
        // Knots: the ends, the lowest vertex, and the rest spread evenly by index.
        let n = hull.len();
        let lowest = (0..n)
            .min_by(|&a, &b| hull[a].1.total_cmp(&hull[b].1))
            .unwrap_or(0);
        let mut knots: Vec<usize> = vec![0, lowest, n - 1];
        let want = segments.max(2) + 1;
        if n > want {
            for i in 1..want - 1 {
                knots.push(i * (n - 1) / (want - 1));
            }
        } else {
            knots.extend(0..n);
        }
        knots.sort_unstable();
        knots.dedup();
        knots
            .windows(2)
            .map(|w| {
                let ((f0, c0), (f1, c1)) = (hull[w[0]], hull[w[1]]);
                let a = (c1 - c0) / (f1 - f0);
                (a, c0 + lift - a * f0)
            })
            .collect()
    }

    /// The force at a command (interpolated in the rows, clamped to the ends).
    pub fn force_at(&self, command: f64) -> f64 {
        lerp_table(&self.command, &self.force, command)
    }

    /// The current at a command (interpolated in the rows, clamped to the ends).
    pub fn current_at(&self, command: f64) -> f64 {
        lerp_table(&self.command, &self.current, command)
    }
}

/// Linear interpolation through points sorted by strictly increasing x, clamped to the ends.
fn lerp_points(p: &[(f64, f64)], x: f64) -> f64 {
    let i = p.partition_point(|q| q.0 <= x);
    if i == 0 {
        return p[0].1;
    }
    if i == p.len() {
        return p[p.len() - 1].1;
    }
    let ((x0, y0), (x1, y1)) = (p[i - 1], p[i]);
    y0 + (y1 - y0) * (x - x0) / (x1 - x0)
}

/// Linear interpolation in a table with strictly increasing `xs`, clamped to its ends.
pub(crate) fn lerp_table(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let n = xs.len();
    if x <= xs[0] {
        return ys[0];
    }
    if x >= xs[n - 1] {
        return ys[n - 1];
    }
    let i = xs.partition_point(|&v| v <= x);
    let (x0, x1, y0, y1) = (xs[i - 1], xs[i], ys[i - 1], ys[i]);
    y0 + (y1 - y0) * (x - x0) / (x1 - x0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(command: &[f64], force: &[f64], current: &[f64]) -> Rows {
        Rows {
            command: command.to_vec(),
            force: force.to_vec(),
            current: current.to_vec(),
        }
    }

    #[test]
    fn monotone_fit_pools_a_violating_pair_into_its_mean() {
        // 1, 3, 2, 4: the pair (3, 2) breaks the order; both become 2.5.
        assert_eq!(monotone_fit(&[1.0, 3.0, 2.0, 4.0]), [1.0, 2.5, 2.5, 4.0]);
        // A run pooled twice: 5, 1, 0 → (5+1)/2 = 3 > 0 → (5+1+0)/3 = 2 for all three.
        assert_eq!(monotone_fit(&[5.0, 1.0, 0.0]), [2.0, 2.0, 2.0]);
        // In order: unchanged.
        assert_eq!(monotone_fit(&[-1.0, 0.0, 0.0, 2.0]), [-1.0, 0.0, 0.0, 2.0]);
    }

    /// Rows −10 N at 1100, 0 N over 1450–1550, 10 N at 1900; current 10 A at both ends.
    fn simple(voltage: f64, scale: f64) -> Table {
        Table::new(
            voltage,
            rows(
                &[1100.0, 1450.0, 1500.0, 1550.0, 1600.0, 1900.0],
                &[-10.0 * scale, 0.0, 0.0, 0.0, 1.0 * scale, 10.0 * scale],
                &[10.0, 0.0, 0.0, 0.0, 0.5, 10.0],
            ),
            "inline".into(),
        )
        .unwrap()
    }

    #[test]
    fn a_thrust_maps_to_the_command_whose_force_it_is() {
        let c = Measured::new(vec![simple(16.0, 1.0)]).unwrap().at(16.0);
        assert_eq!(c.neutral, 1500.0);
        // Dead band: nothing between −10 N (the row below the band) and 1 N (above it).
        assert_eq!(c.deadband, (-10.0, 1.0));
        assert_eq!(c.produced(0.5), 0.0);
        assert_eq!(c.command(0.5), 1500.0);
        // 5.5 N: halfway from 1 N (1600) to 10 N (1900) → 1750.
        assert!((c.command(5.5) - 1750.0).abs() < 1e-12);
        assert!((c.current(5.5) - 5.25).abs() < 1e-12);
        // At the band's edge exactly: the edge row.
        assert_eq!(c.command(1.0), 1600.0);
        // −10 N is the lowest row; beyond it, clamped.
        assert_eq!(c.command(-10.0), 1100.0);
        assert_eq!(c.command(-20.0), 1100.0);
        assert_eq!(c.command(20.0), 1900.0);
    }

    #[test]
    fn between_two_tables_force_and_current_interpolate_in_voltage() {
        // 12 V: forces ×0.5; 16 V: ×1. At 14 V each row's force is the mean: ×0.75.
        let m = Measured::new(vec![simple(16.0, 1.0), simple(12.0, 0.5)]).unwrap();
        let c = m.at(14.0);
        assert!(!c.clamped());
        assert!((c.max_thrust() - 7.5).abs() < 1e-12);
        assert!((c.force_at(1600.0) - 0.75).abs() < 1e-12);
        // Outside: the nearest table, flagged.
        let hi = m.at(30.0);
        assert!(hi.clamped());
        assert_eq!(hi.voltage, 16.0);
        assert_eq!(hi.max_thrust(), 10.0);
        assert_eq!(m.envelope(), (-10.0, 10.0));
    }

    #[test]
    fn a_force_that_crosses_zero_between_rows_has_no_dead_band() {
        let t = Table::new(
            16.0,
            rows(&[1100.0, 1900.0], &[-10.0, 10.0], &[1.0, 1.0]),
            "inline".into(),
        );
        assert!(t.is_err(), "two rows are too few");
        let t = Table::new(
            16.0,
            rows(
                &[1100.0, 1400.0, 1900.0],
                &[-10.0, -2.0, 10.0],
                &[1.0, 0.2, 1.0],
            ),
            "inline".into(),
        )
        .unwrap();
        let c = Measured::new(vec![t]).unwrap().at(16.0);
        assert_eq!(c.deadband, (0.0, 0.0));
        // −2 N at 1400, 10 N at 1900: zero at 1400 + 500·2/12.
        assert!((c.neutral - (1400.0 + 500.0 * 2.0 / 12.0)).abs() < 1e-9);
        assert!((c.command(4.0) - (1400.0 + 500.0 * 6.0 / 12.0)).abs() < 1e-9);
        assert!((c.command(-6.0) - 1250.0).abs() < 1e-9);
    }

    #[test]
    fn tables_refuse_what_cannot_be_inverted() {
        let e = Table::new(
            16.0,
            rows(&[1100.0, 1500.0, 1900.0], &[0.0, 0.0, 1.0], &[0.0; 3]),
            "inline".into(),
        )
        .unwrap_err();
        assert_eq!(e.field, "force");
        let e = Table::new(
            16.0,
            rows(&[1100.0, 1100.0, 1900.0], &[-1.0, 0.0, 1.0], &[0.0; 3]),
            "inline".into(),
        )
        .unwrap_err();
        assert_eq!(e.field, "command");
        let e = Table::new(
            16.0,
            rows(
                &[1100.0, 1500.0, 1900.0],
                &[-1.0, 0.0, 1.0],
                &[1.0, -0.1, 1.0],
            ),
            "inline".into(),
        )
        .unwrap_err();
        assert_eq!(e.field, "current");
        let e = Measured::new(vec![simple(16.0, 1.0), simple(16.0, 0.5)]).unwrap_err();
        assert_eq!(e.field, "voltage");
    }
}
