//! The supply voltage from a battery: which voltage the thrust curves are evaluated at, from
//! `supply_voltage` and the battery's readings (`sensor_msgs/BatteryState` in the node). Pure:
//! the caller passes the time.
//!
//! * A reading is refused, counted, and changes nothing when it is NaN, infinite, zero or
//!   negative, or outside [`Battery::plausible`] (half the lowest measured voltage to 1.5×
//!   the highest: beyond that it is a wrong unit or a broken sensor, not a battery).
//! * Good readings pass a first-order low-pass filter (time constant `voltage_filter`), so
//!   that the sag under a thrust burst does not feed back into the thrust limits.
//! * Before the first good reading the voltage is `supply_voltage`. When the readings stop
//!   (none good for `battery_timeout`), the last filtered voltage stays in use (a battery does
//!   not recover by itself) and [`Battery::source`] says it is stale.

use std::time::{Duration, Instant};

/// Filtered-voltage changes smaller than this (V) leave the curves as they are: a change
/// re-evaluates every curve and rebuilds `qp`'s budgeted solver.
pub const VOLTAGE_STEP: f64 = 0.02;

/// Where the voltage in use comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VoltageSource {
    /// `supply_voltage`: no good battery reading yet.
    Parameter,
    /// The filtered battery readings.
    Battery,
    /// The battery readings stopped `since` this long ago; the last filtered value is used.
    Stale { since: Duration },
}

/// Why a reading was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Refusal {
    NotFinite,
    NotPositive,
    Implausible { low: f64, high: f64 },
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::NotFinite => f.write_str("is not a finite number"),
            Refusal::NotPositive => f.write_str("is not above 0 V (unknown or no battery)"),
            Refusal::Implausible { low, high } => {
                write!(f, "is outside the plausible {low}-{high} V")
            }
        }
    }
}

/// The voltage state of one node.
#[derive(Clone, Debug)]
pub struct Battery {
    supply_voltage: f64,
    /// s; 0 = unfiltered.
    filter: f64,
    timeout: Duration,
    low: f64,
    high: f64,
    filtered: Option<(f64, Instant)>,
    pub refused: u64,
    pub last_refusal: Option<(f64, Refusal)>,
}

impl Battery {
    /// `measured`: the lowest and highest voltage of the vehicle's measured curves, if any.
    pub fn new(
        supply_voltage: f64,
        filter_s: f64,
        timeout_s: f64,
        measured: Option<(f64, f64)>,
    ) -> Battery {
        let (low, high) = Battery::plausible(measured);
        Battery {
            supply_voltage,
            filter: filter_s,
            timeout: Duration::try_from_secs_f64(timeout_s).unwrap_or(Duration::MAX),
            low,
            high,
            filtered: None,
            refused: 0,
            last_refusal: None,
        }
    }

    /// The range of plausible readings, V: half the lowest measured voltage to 1.5× the
    /// highest; without measured curves, (0, 1000].
    pub fn plausible(measured: Option<(f64, f64)>) -> (f64, f64) {
        match measured {
            Some((lo, hi)) => (0.5 * lo, 1.5 * hi),
            None => (0.0, 1000.0),
        }
    }

    /// Takes new settings (a parameter change), keeping the filtered voltage and the counts.
    pub fn reconfigure(
        &mut self,
        supply_voltage: f64,
        filter_s: f64,
        timeout_s: f64,
        measured: Option<(f64, f64)>,
    ) {
        let kept = (self.filtered, self.refused, self.last_refusal);
        *self = Battery::new(supply_voltage, filter_s, timeout_s, measured);
        (self.filtered, self.refused, self.last_refusal) = kept;
    }

    /// One reading at `now`: `Ok(voltage in use)` or the refusal (counted; nothing changes).
    pub fn reading(&mut self, volts: f64, now: Instant) -> Result<f64, Refusal> {
        let refusal = if !volts.is_finite() {
            Some(Refusal::NotFinite)
        } else if volts <= 0.0 {
            Some(Refusal::NotPositive)
        } else if volts < self.low || volts > self.high {
            Some(Refusal::Implausible {
                low: self.low,
                high: self.high,
            })
        } else {
            None
        };
        if let Some(r) = refusal {
            self.refused += 1;
            self.last_refusal = Some((volts, r));
            return Err(r);
        }
        let v = match self.filtered {
            Some((v, at)) if self.filter > 0.0 => {
                let dt = now.saturating_duration_since(at).as_secs_f64();
                let a = 1.0 - (-dt / self.filter).exp();
                v + a * (volts - v)
            }
            _ => volts,
        };
        self.filtered = Some((v, now));
        Ok(v)
    }

    /// V: the voltage in use.
    pub fn voltage(&self) -> f64 {
        self.filtered.map_or(self.supply_voltage, |(v, _)| v)
    }

    /// Where [`Battery::voltage`] comes from, at `now`.
    pub fn source(&self, now: Instant) -> VoltageSource {
        match self.filtered {
            None => VoltageSource::Parameter,
            Some((_, at)) => {
                let since = now.saturating_duration_since(at);
                if since > self.timeout {
                    VoltageSource::Stale { since }
                } else {
                    VoltageSource::Battery
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_readings_are_refused_counted_and_change_nothing() {
        let t0 = Instant::now();
        let mut b = Battery::new(16.0, 0.0, 5.0, Some((10.0, 20.0)));
        for v in [f64::NAN, f64::INFINITY, 0.0, -3.0, 4.0, 31.0] {
            assert!(b.reading(v, t0).is_err(), "{v}");
        }
        assert_eq!(b.refused, 6);
        assert_eq!(b.voltage(), 16.0);
        assert_eq!(b.source(t0), VoltageSource::Parameter);
        assert_eq!(b.reading(14.0, t0), Ok(14.0));
        assert!(b.reading(f64::NAN, t0).is_err());
        assert_eq!(b.voltage(), 14.0);
    }

    #[test]
    fn the_filter_follows_a_step_with_its_time_constant() {
        // tau = 2 s: after one reading 2 s on, 1 - e^-1 = 63.2 % of a 16 -> 13 V step.
        let t0 = Instant::now();
        let mut b = Battery::new(16.0, 2.0, 5.0, Some((10.0, 20.0)));
        assert_eq!(b.reading(16.0, t0), Ok(16.0));
        let v = b.reading(13.0, t0 + Duration::from_secs(2)).unwrap();
        assert!(
            (v - (16.0 - 3.0 * (1.0 - (-1.0f64).exp()))).abs() < 1e-12,
            "{v}"
        );
    }

    #[test]
    fn a_battery_that_stops_reporting_keeps_its_last_voltage_and_says_stale() {
        let t0 = Instant::now();
        let mut b = Battery::new(16.0, 0.0, 5.0, Some((10.0, 20.0)));
        b.reading(13.5, t0).unwrap();
        assert_eq!(
            b.source(t0 + Duration::from_secs(4)),
            VoltageSource::Battery
        );
        let later = t0 + Duration::from_secs(6);
        assert!(matches!(b.source(later), VoltageSource::Stale { .. }));
        assert_eq!(b.voltage(), 13.5);
    }
}
