//! One method's run over a bag's wrenches: screening as the node does, dt from the stamps,
//! the watchdog's reset after a gap, and the statistics of [`Stats`].

use std::time::Instant;

use crate::alloc::screen::screen_wrench;
use crate::alloc::{Allocation, Allocator, Status};
use crate::config::Config;

use super::bag::Raw;
use super::cdr::decode_wrench_stamped;

/// One wrench of the bag, decoded and screened once for every method.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Position in the topic's messages, from 0.
    pub index: usize,
    /// `header.stamp` (s, ns), `(0, 0)` when the publisher left it unset.
    pub stamp: (i32, u32),
    /// The time the run uses, ns: the stamp, or the receive time where the stamp is zero.
    pub time_ns: i128,
    /// `[Fx, Fy, Fz, Mx, My, Mz]`; zero where the message was rejected.
    pub wrench: [f64; 6],
    /// Why the node would not allocate it (undecodable, non-finite, wrong frame).
    pub rejected: Option<String>,
}

impl Sample {
    /// The stamp (or the receive time) in seconds.
    pub fn seconds(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }
}

/// Decodes and screens one message for a vehicle whose `body_frame` is `body`.
pub fn decode(index: usize, raw: &Raw, body: &str) -> Sample {
    let (stamp, wrench, rejected) = match decode_wrench_stamped(&raw.data) {
        Ok(m) => (
            (m.sec, m.nanosec),
            m.wrench,
            screen_wrench(&m.wrench, m.frame_id, body).err(),
        ),
        Err(e) => (
            (0, 0),
            [0.0; 6],
            Some(format!("undecodable message ({})", e.0)),
        ),
    };
    let time_ns = if stamp == (0, 0) {
        i128::from(raw.receive_ns)
    } else {
        i128::from(stamp.0) * 1_000_000_000 + i128::from(stamp.1)
    };
    let wrench = if rejected.is_some() { [0.0; 6] } else { wrench };
    Sample {
        index,
        stamp,
        time_ns,
        wrench,
        rejected,
    }
}

/// One `sensor_msgs/BatteryState` of the bag: its time (as a wrench's: the stamp, or the
/// receive time where the stamp is zero) and voltage (`None`: undecodable).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoltageReading {
    pub time_ns: i128,
    pub volts: Option<f64>,
}

impl VoltageReading {
    pub fn decode(raw: &Raw) -> VoltageReading {
        match super::cdr::decode_battery_voltage(&raw.data) {
            Ok((sec, ns, v)) => VoltageReading {
                time_ns: if (sec, ns) == (0, 0) {
                    i128::from(raw.receive_ns)
                } else {
                    i128::from(sec) * 1_000_000_000 + i128::from(ns)
                },
                volts: Some(f64::from(v)),
            },
            Err(_) => VoltageReading {
                time_ns: i128::from(raw.receive_ns),
                volts: None,
            },
        }
    }
}

/// What one method did over the whole bag.
#[derive(Clone, Debug, PartialEq)]
pub struct Stats {
    pub method: &'static str,
    pub allocated: u64,
    pub rejected: u64,
    /// Allocator errors (zero thrust commanded instead).
    pub failed: u64,
    /// Gaps longer than `wrench_timeout`, after which the node would have commanded zero.
    pub watchdog: u64,
    /// Wrenches whose status was `saturated` (the desired wrench not met).
    pub saturated: u64,
    /// Wrenches whose status was `current_limited` (the thrust bounded by `max_current`),
    /// and the largest total current, A.
    pub current_limited: u64,
    pub current_peak: f64,
    /// s during which the standing output was saturated, and s of output in all: each
    /// output stands until the next valid wrench, at most `wrench_timeout`.
    pub saturated_time: f64,
    pub output_time: f64,
    /// Per configured DOF: max |unallocated| and Σ unallocated² (N, N·m).
    pub unallocated_max: Vec<f64>,
    unallocated_sq: Vec<f64>,
    /// Per thruster: max |f| and Σ f² (N).
    pub thrust_peak: Vec<f64>,
    thrust_sq: Vec<f64>,
    /// Σ |f|·dt over thrusters and outputs, N·s.
    pub impulse: f64,
    /// µs of each allocator call.
    solve_us: Vec<f64>,
}

impl Stats {
    fn new(config: &Config) -> Stats {
        let (d, n) = (config.dofs.len(), config.thrusters.len());
        Stats {
            method: config.method.as_str(),
            allocated: 0,
            rejected: 0,
            failed: 0,
            watchdog: 0,
            saturated: 0,
            current_limited: 0,
            current_peak: 0.0,
            saturated_time: 0.0,
            output_time: 0.0,
            unallocated_max: vec![0.0; d],
            unallocated_sq: vec![0.0; d],
            thrust_peak: vec![0.0; n],
            thrust_sq: vec![0.0; n],
            impulse: 0.0,
            solve_us: Vec::new(),
        }
    }

    /// Fraction of output time saturated (of wrenches, if the outputs spanned no time).
    pub fn saturated_fraction(&self) -> f64 {
        if self.output_time > 0.0 {
            self.saturated_time / self.output_time
        } else if self.allocated > 0 {
            self.saturated as f64 / self.allocated as f64
        } else {
            0.0
        }
    }

    fn rms(sq: &[f64], n: u64) -> Vec<f64> {
        sq.iter()
            .map(|s| if n > 0 { (s / n as f64).sqrt() } else { 0.0 })
            .collect()
    }

    pub fn unallocated_rms(&self) -> Vec<f64> {
        Self::rms(&self.unallocated_sq, self.allocated)
    }

    pub fn thrust_rms(&self) -> Vec<f64> {
        Self::rms(&self.thrust_sq, self.allocated)
    }

    /// The q-quantile (0..1) of the solve times, µs (nearest rank).
    pub fn solve_quantile(&self, q: f64) -> f64 {
        let mut v = self.solve_us.clone();
        v.sort_by(f64::total_cmp);
        match v.len() {
            0 => 0.0,
            n => v[((q * n as f64).ceil() as usize).clamp(1, n) - 1],
        }
    }

    /// The standing output `(saturated, Σ|f|)` held for `seconds`.
    fn hold(&mut self, standing: Option<(bool, f64)>, seconds: f64) {
        let Some((saturated, sum_abs)) = standing else {
            return;
        };
        self.output_time += seconds;
        if saturated {
            self.saturated_time += seconds;
        }
        self.impulse += sum_abs * seconds;
    }

    /// Counts one allocation and returns its Σ|f| (N).
    fn add(&mut self, a: &Allocation) -> f64 {
        self.allocated += 1;
        if a.status == Status::Saturated {
            self.saturated += 1;
        }
        if a.status == Status::CurrentLimited {
            self.current_limited += 1;
        }
        for ((m, s), u) in self
            .unallocated_max
            .iter_mut()
            .zip(&mut self.unallocated_sq)
            .zip(&a.unallocated)
        {
            *m = m.max(u.abs());
            *s += u * u;
        }
        let mut sum_abs = 0.0;
        for ((p, s), f) in self
            .thrust_peak
            .iter_mut()
            .zip(&mut self.thrust_sq)
            .zip(&a.thrust)
        {
            *p = p.max(f.abs());
            *s += f * f;
            sum_abs += f.abs();
        }
        sum_abs
    }
}

/// What the run passes to its observer for each wrench.
pub enum Step<'a> {
    /// The allocation is `allocator.last()`.
    Allocated {
        sample: &'a Sample,
        allocator: &'a mut Allocator,
        solve_us: f64,
    },
    Rejected {
        sample: &'a Sample,
        reason: &'a str,
        rejected_so_far: u64,
    },
    Failed {
        sample: &'a Sample,
        reason: String,
    },
}

/// `ns as f64`, through i64 when it fits (the same value; the i128 conversion is a library
/// call, kept out of line so that it is not made speculatively for every wrench).
#[inline]
fn ns_to_f64(ns: i128) -> f64 {
    #[cold]
    #[inline(never)]
    fn wide(ns: i128) -> f64 {
        ns as f64
    }
    match i64::try_from(ns) {
        Ok(n) => n as f64,
        Err(_) => wide(ns),
    }
}

/// Runs `config`'s method over `samples` in order, calling `observe` for each wrench.
pub fn run(
    config: &Config,
    samples: &[Sample],
    readings: &[VoltageReading],
    mut observe: impl FnMut(Step<'_>),
) -> Result<Stats, String> {
    let mut allocator = Allocator::new(config).map_err(|e| e.to_string())?;
    // The supply voltage, as the node follows battery_state: readings up to each wrench's
    // time are applied before it (bag time, from the first message).
    let measured = config.measured_voltages();
    let mut battery = crate::battery::Battery::new(
        config.supply_voltage,
        config.node.voltage_filter,
        config.node.battery_timeout,
        measured,
    );
    let origin = Instant::now();
    let t0 = samples
        .iter()
        .map(|s| s.time_ns)
        .chain(readings.iter().map(|r| r.time_ns))
        .min()
        .unwrap_or(0);
    let at = |t: i128| origin + std::time::Duration::from_nanos((t - t0).max(0) as u64);
    let mut next_reading = 0;
    let mut stats = Stats::new(config);
    stats.solve_us.reserve(samples.len());
    let timeout = config.node.wrench_timeout;
    // The standing output (saturated, Σ|f|) and the time of the valid wrench it answered.
    let mut standing: Option<(bool, f64)> = None;
    let mut last: Option<i128> = None;
    for s in samples {
        while let Some(r) = readings
            .get(next_reading)
            .filter(|r| r.time_ns <= s.time_ns)
        {
            next_reading += 1;
            if let Some(Ok(v)) = r.volts.map(|v| battery.reading(v, at(r.time_ns))) {
                if (v - allocator.voltage()).abs() >= crate::battery::VOLTAGE_STEP {
                    allocator.set_voltage(v);
                }
            }
        }
        if let Some(reason) = &s.rejected {
            stats.rejected += 1;
            observe(Step::Rejected {
                sample: s,
                reason,
                rejected_so_far: stats.rejected,
            });
            continue;
        }
        // dt as the node sees it: since the previous allocation, or, after a gap longer than
        // wrench_timeout (the watchdog commanded zero, again every wrench_timeout), since the
        // last zero command, from zero thrust.
        let gap = last.map(|t| (ns_to_f64(s.time_ns - t) * 1e-9).max(0.0));
        let dt = match gap {
            Some(g) if timeout > 0.0 && g > timeout => {
                stats.watchdog += 1;
                stats.hold(standing, timeout);
                allocator.reset();
                Some(g - (g / timeout).floor() * timeout)
            }
            Some(g) => {
                stats.hold(standing, g);
                Some(g)
            }
            None => None,
        };
        last = Some(s.time_ns);
        let started = Instant::now();
        let result = allocator.allocate_wrench(&s.wrench, dt);
        let solve_us = started.elapsed().as_secs_f64() * 1e6;
        stats.solve_us.push(solve_us);
        match result {
            Ok(_) => {
                let a = allocator.currents();
                stats.current_peak = stats.current_peak.max(a.total_current);
                let sum_abs = stats.add(a);
                standing = Some((a.status == Status::Saturated, sum_abs));
                observe(Step::Allocated {
                    sample: s,
                    allocator: &mut allocator,
                    solve_us,
                });
            }
            Err(e) => {
                stats.failed += 1;
                allocator.reset();
                standing = None;
                observe(Step::Failed {
                    sample: s,
                    reason: e.to_string(),
                });
            }
        }
    }
    Ok(stats)
}
