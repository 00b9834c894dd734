//! Thrust → command mappings, applied after the allocator (paper Fig. 1).
//!
//! A [`Curve`] is what a `curves.<name>` block configures: a propeller model, a table, or a
//! [`measured`] curve (tables at several supply voltages, with currents). The allocator and
//! the node use a curve evaluated at the supply voltage, [`CurveAt`]: the command for a
//! thrust, the thrust the thruster really gives (its dead band), the current it draws and its
//! thrust limits at that voltage. [`csv`] reads a measured table from a file.

pub mod csv;
pub mod measured;

use std::sync::Arc;

use crate::params::ParamValue;
pub use measured::{AtVoltage, Measured, Rows, Table, TableError};

/// A configuration error in a curve, before it is given its parameter path.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveError {
    /// Field under `curves.<name>.`.
    pub field: &'static str,
    pub value: String,
    pub reason: String,
}

fn curve_err(field: &'static str, value: impl ToString, reason: impl Into<String>) -> CurveError {
    CurveError {
        field,
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// A thrust → command mapping.
#[derive(Clone, Debug, PartialEq)]
pub enum Curve {
    /// Propeller model f = K·n|n|, with K = `k_forward` for f ≥ 0 and `k_reverse` for f < 0;
    /// the command is n in rev/s: n = sign(f)·√(|f|/K).
    Quadratic {
        k_forward: f64,
        k_reverse: f64,
        deadband: f64,
        unit: String,
    },
    /// Monotone table thrust → command (e.g. PWM µs), linear interpolation, clamped at the ends.
    Table {
        thrust: Vec<f64>,
        command: Vec<f64>,
        deadband: f64,
        unit: String,
        neutral: f64,
    },
    /// Measured tables (command, force, current) at one or more supply voltages; the command
    /// and the current depend on the voltage ([`Curve::at`]).
    Measured {
        curve: Arc<Measured>,
        unit: String,
        /// The params-file form of each table, in the order of `curve.tables`, for
        /// [`crate::config::Config::to_params`]: `(label, file)`, `None` for inline rows.
        files: Vec<(String, Option<String>)>,
    },
}

/// A curve at one supply voltage: what each tick uses.
#[derive(Clone, Debug, PartialEq)]
pub enum CurveAt {
    /// A propeller model or table: the same at every voltage.
    Fixed(Curve),
    Measured(AtVoltage),
}

impl CurveAt {
    /// The command for thrust `f` N.
    #[inline]
    pub fn command(&self, f: f64) -> f64 {
        match self {
            CurveAt::Fixed(c) => c.command(f),
            CurveAt::Measured(m) => m.command(f),
        }
    }

    /// The thrust the thruster gives when asked for `f` N (within its limits): 0 inside its
    /// dead band.
    #[inline]
    pub fn produced(&self, f: f64) -> f64 {
        match self {
            CurveAt::Fixed(Curve::Quadratic { deadband, .. })
            | CurveAt::Fixed(Curve::Table { deadband, .. }) => {
                if f.abs() <= *deadband {
                    0.0
                } else {
                    f
                }
            }
            CurveAt::Fixed(Curve::Measured { .. }) => f,
            CurveAt::Measured(m) => m.produced(f),
        }
    }

    /// N: `(below, above)`, the thrusts strictly between which (0 apart) are not produced.
    pub fn deadband(&self) -> (f64, f64) {
        match self {
            CurveAt::Fixed(Curve::Quadratic { deadband, .. })
            | CurveAt::Fixed(Curve::Table { deadband, .. }) => {
                // |f| <= deadband is not produced: the open interval just past it.
                let d = if *deadband > 0.0 {
                    deadband.next_up()
                } else {
                    0.0
                };
                (-d, d)
            }
            CurveAt::Fixed(Curve::Measured { .. }) => (0.0, 0.0),
            CurveAt::Measured(m) => m.deadband,
        }
    }

    /// A drawn at thrust `f` N, where the curve has current data.
    #[inline]
    pub fn current(&self, f: f64) -> Option<f64> {
        match self {
            CurveAt::Fixed(_) => None,
            CurveAt::Measured(m) => Some(m.current(f)),
        }
    }

    /// N: the thrust limits at this voltage, where the curve has them.
    pub fn limits(&self) -> Option<(f64, f64)> {
        match self {
            CurveAt::Fixed(_) => None,
            CurveAt::Measured(m) => Some((m.min_thrust(), m.max_thrust())),
        }
    }
}

impl Curve {
    pub fn quadratic(
        k_forward: f64,
        k_reverse: f64,
        deadband: f64,
        unit: Option<String>,
    ) -> Result<Curve, CurveError> {
        if !(k_forward > 0.0 && k_forward.is_finite()) {
            return Err(curve_err(
                "k_forward",
                k_forward,
                "must be greater than 0 N/(rev/s)^2",
            ));
        }
        if !(k_reverse > 0.0 && k_reverse.is_finite()) {
            return Err(curve_err(
                "k_reverse",
                k_reverse,
                "must be greater than 0 N/(rev/s)^2",
            ));
        }
        check_deadband(deadband)?;
        Ok(Curve::Quadratic {
            k_forward,
            k_reverse,
            deadband,
            unit: unit.unwrap_or_else(|| "rev/s".into()),
        })
    }

    pub fn table(
        thrust: Vec<f64>,
        command: Vec<f64>,
        deadband: f64,
        unit: Option<String>,
    ) -> Result<Curve, CurveError> {
        if thrust.len() < 2 {
            return Err(curve_err(
                "thrust",
                format!("{} points", thrust.len()),
                "needs at least 2 points",
            ));
        }
        if command.len() != thrust.len() {
            return Err(curve_err(
                "command",
                format!("{} points", command.len()),
                format!("must have as many points as thrust ({})", thrust.len()),
            ));
        }
        if let Some(w) = thrust.windows(2).position(|w| w[1] <= w[0]) {
            return Err(curve_err(
                "thrust",
                format!(
                    "{} N then {} N at index {}",
                    thrust[w],
                    thrust[w + 1],
                    w + 1
                ),
                "must be strictly increasing",
            ));
        }
        let increasing = command.windows(2).all(|w| w[1] >= w[0]);
        let decreasing = command.windows(2).all(|w| w[1] <= w[0]);
        if !(increasing || decreasing) || command.first() == command.last() {
            return Err(curve_err(
                "command",
                ParamValue::DoubleArray(command.clone()),
                "must be monotone (all non-decreasing or all non-increasing) and not constant",
            ));
        }
        if thrust[0] > 0.0 || thrust[thrust.len() - 1] < 0.0 {
            return Err(curve_err(
                "thrust",
                format!("[{}, {}] N", thrust[0], thrust[thrust.len() - 1]),
                "must span 0 N, so zero thrust has a command",
            ));
        }
        check_deadband(deadband)?;
        let neutral = interpolate(&thrust, &command, 0.0);
        Ok(Curve::Table {
            thrust,
            command,
            deadband,
            unit: unit.unwrap_or_else(|| "us".into()),
            neutral,
        })
    }

    /// A measured curve. `files` gives each table's label and file (see [`Curve::Measured`]).
    pub fn measured(
        curve: Measured,
        unit: Option<String>,
        files: Vec<(String, Option<String>)>,
    ) -> Curve {
        Curve::Measured {
            curve: Arc::new(curve),
            unit: unit.unwrap_or_else(|| "us".into()),
            files,
        }
    }

    /// The curve at supply voltage `voltage` (V).
    pub fn at(&self, voltage: f64) -> CurveAt {
        match self {
            Curve::Measured { curve, .. } => CurveAt::Measured(curve.at(voltage)),
            c => CurveAt::Fixed(c.clone()),
        }
    }

    /// The command for a thrust in N. Always finite for a finite thrust. A measured curve
    /// answers at its highest measured voltage; use [`Curve::at`] for a given voltage.
    pub fn command(&self, f: f64) -> f64 {
        match self {
            Curve::Quadratic {
                k_forward,
                k_reverse,
                deadband,
                ..
            } => {
                if f.abs() <= *deadband {
                    0.0
                } else if f >= 0.0 {
                    (f / k_forward).sqrt()
                } else {
                    -(-f / k_reverse).sqrt()
                }
            }
            Curve::Table {
                thrust,
                command,
                deadband,
                neutral,
                ..
            } => {
                if f.abs() <= *deadband {
                    *neutral
                } else {
                    interpolate(thrust, command, f)
                }
            }
            Curve::Measured { curve, .. } => curve.at(curve.voltage_range().1).command(f),
        }
    }

    pub fn unit(&self) -> &str {
        match self {
            Curve::Quadratic { unit, .. }
            | Curve::Table { unit, .. }
            | Curve::Measured { unit, .. } => unit,
        }
    }
}

fn check_deadband(deadband: f64) -> Result<(), CurveError> {
    if deadband >= 0.0 && deadband.is_finite() {
        Ok(())
    } else {
        Err(curve_err(
            "deadband",
            format!("{deadband} N"),
            "must be >= 0 N",
        ))
    }
}

/// Linear interpolation in a strictly increasing table, clamped to its ends.
use measured::lerp_table as interpolate;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_inverts_k_n_abs_n() {
        // f = K n|n| with K = 0.5 forward: f = 8 N → n = √(8/0.5) = 4 rev/s.
        // Reverse K = 0.25: f = −4 N → n = −√(4/0.25) = −4 rev/s.
        let c = Curve::quadratic(0.5, 0.25, 0.0, None).unwrap();
        assert!((c.command(8.0) - 4.0).abs() < 1e-12);
        assert!((c.command(-4.0) + 4.0).abs() < 1e-12);
        assert_eq!(c.command(0.0), 0.0);
        assert_eq!(c.unit(), "rev/s");
    }

    #[test]
    fn table_interpolates_clamps_and_has_a_deadband() {
        // Points (−10 N, 1100), (0, 1500), (10 N, 1900): 5 N → 1700, 20 N clamps to 1900.
        let c = Curve::table(
            vec![-10.0, 0.0, 10.0],
            vec![1100.0, 1500.0, 1900.0],
            0.5,
            None,
        )
        .unwrap();
        assert!((c.command(5.0) - 1700.0).abs() < 1e-12);
        assert!((c.command(-5.0) - 1300.0).abs() < 1e-12);
        assert_eq!(c.command(20.0), 1900.0);
        assert_eq!(c.command(0.4), 1500.0);
        assert_eq!(c.unit(), "us");
    }

    #[test]
    fn table_rejects_non_monotone_commands() {
        let e = Curve::table(vec![-1.0, 0.0, 1.0], vec![1.0, 3.0, 2.0], 0.0, None).unwrap_err();
        assert_eq!(e.field, "command");
        assert!(e.reason.contains("monotone"));
    }

    #[test]
    fn table_rejects_unsorted_thrust() {
        let e = Curve::table(vec![-1.0, 1.0, 0.5], vec![1.0, 2.0, 3.0], 0.0, None).unwrap_err();
        assert_eq!(e.field, "thrust");
        assert!(e.reason.contains("strictly increasing"));
    }

    #[test]
    fn quadratic_rejects_zero_coefficient() {
        let e = Curve::quadratic(0.0, 1.0, 0.0, None).unwrap_err();
        assert_eq!(e.field, "k_forward");
    }
}
