//! `thrust_allocator replay`: a recorded dive's wrenches through every method.
//!
//! The bag ([`bag`]: rosbag2 directory, `.mcap` or `.db3`) is read once and its
//! `WrenchStamped` messages decoded ([`cdr`]) and screened as the node screens them
//! ([`crate::alloc::screen`]). Each method then runs over them independently, in bag order,
//! with dt from the header stamps ([`run`]), so rate limits act as they would live. The
//! summary is printed as tables or JSON ([`report`]); `--jsonl` writes every wrench's
//! allocation, `--write` a new MCAP bag of the node's outputs ([`mod@write`]), `--plot` a picture
//! of desired vs achieved and thrust over time ([`plot`]).

pub mod bag;
pub mod cdr;
pub mod plot;
pub mod report;
pub mod run;
pub mod write;

use std::collections::BTreeMap;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use crate::config::Config;

use report::Header;
use run::{Sample, Stats, Step};

/// What to replay and what to produce.
pub struct Options<'a> {
    pub bag: &'a Path,
    pub topic: &'a str,
    /// The optional `sensor_msgs/BatteryState` topic.
    pub battery_topic: &'a str,
    /// One validated configuration per method, in the order given.
    pub configs: Vec<Config>,
    pub json: bool,
    pub jsonl: Option<PathBuf>,
    pub write: Option<PathBuf>,
}

/// The report, the runs, and where the bag stopped early if it did.
pub struct Replayed {
    pub report: String,
    pub samples: Vec<Sample>,
    pub runs: Vec<(Config, Stats)>,
    /// Per method, per allocated wrench: (time s, desired, achieved, thrust) for plots.
    pub series: Vec<Vec<Point>>,
    /// The truncation, with the count of wrenches replayed before it.
    pub truncated: Option<String>,
}

/// One allocated wrench of one method, for plots: configured DOFs and thrusters in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub time_s: f64,
    pub desired: Vec<f64>,
    pub achieved: Vec<f64>,
    pub thrust: Vec<f64>,
    /// V in use, and the total current, A (0 without measured curves).
    pub voltage: f64,
    pub total_current: f64,
}

/// Decodes and screens every message (the first stage of every run).
pub fn decode_all(messages: &[bag::Raw], body_frame: &str) -> Vec<Sample> {
    messages
        .iter()
        .enumerate()
        .map(|(i, m)| run::decode(i, m, body_frame))
        .collect()
}

/// Replays the bag through every configuration. The error is the user-facing message.
pub fn replay(opts: &Options<'_>) -> Result<Replayed, String> {
    let first = opts
        .configs
        .first()
        .ok_or_else(|| "--method: no method to replay".to_string())?;
    if let Some(out) = opts.write.as_deref() {
        write::check_target(out)?;
    }
    let bag = bag::read(opts.bag, opts.topic)?;
    let samples = decode_all(&bag.messages, &first.node.body_frame);
    let battery = bag::read_typed(
        opts.bag,
        opts.battery_topic,
        cdr::BATTERY_STATE,
        "--battery-topic",
    )?;
    let mut readings: Vec<run::VoltageReading> = battery
        .as_ref()
        .map_or(&[][..], |b| &b.messages[..])
        .iter()
        .map(run::VoltageReading::decode)
        .collect();
    readings.sort_by_key(|r| r.time_ns);
    let mut reasons: BTreeMap<String, u64> = BTreeMap::new();
    for s in &samples {
        if let Some(r) = &s.rejected {
            *reasons.entry(r.clone()).or_default() += 1;
        }
    }
    let rejected: Vec<(String, u64)> = reasons.into_iter().collect();
    let mut jsonl = match &opts.jsonl {
        Some(p) => Some(BufWriter::new(
            std::fs::File::create(p).map_err(|e| format!("--jsonl: {}: {e}", p.display()))?,
        )),
        None => None,
    };
    let mut out_bag = opts
        .write
        .as_ref()
        .map(|_| write::BagOut::new(&bag.topic, &bag.messages));
    let mut runs = Vec::new();
    let mut series = Vec::new();
    let mut io_error = None;
    for config in &opts.configs {
        let method = config.method.as_str();
        let mut method_out = out_bag.as_mut().map(|b| b.method(config));
        let mut points = Vec::new();
        let stats = run::run(config, &samples, &readings, |mut step| {
            if let Some(w) = jsonl.as_mut() {
                let line = step_json(config, &mut step);
                if let Err(e) = writeln!(w, "{line}") {
                    io_error.get_or_insert(e.to_string());
                }
            }
            let rejected_so_far = match &step {
                Step::Rejected {
                    rejected_so_far, ..
                } => *rejected_so_far,
                _ => 0,
            };
            if let Step::Allocated {
                sample, allocator, ..
            } = &step
            {
                let a = allocator.last();
                points.push(Point {
                    time_s: sample.seconds(),
                    desired: a.desired.clone(),
                    achieved: a.achieved.clone(),
                    thrust: a.thrust.clone(),
                    voltage: allocator.voltage(),
                    total_current: a.total_current,
                });
            }
            if let (Some(b), Some(m)) = (out_bag.as_mut(), method_out.as_mut()) {
                b.step(m, config, &bag.messages, step, rejected_so_far);
            }
        })
        .map_err(|e| format!("--method {method}: {e}"))?;
        runs.push((config.clone(), stats));
        series.push(points);
    }
    if let Some(mut w) = jsonl {
        if let Err(e) = w.flush() {
            io_error.get_or_insert(e.to_string());
        }
    }
    if let Some(e) = io_error {
        let p = opts.jsonl.as_deref().unwrap_or(Path::new(""));
        return Err(format!("--jsonl: {}: {e}", p.display()));
    }
    if let (Some(b), Some(p)) = (out_bag, &opts.write) {
        b.finish(p)?;
    }
    let duration_s = match (samples.first(), samples.last()) {
        (Some(a), Some(b)) => (b.time_ns - a.time_ns) as f64 * 1e-9,
        _ => 0.0,
    };
    let bag_name = opts.bag.display().to_string();
    let truncated = bag.truncated.as_ref().map(|t| {
        format!(
            "{t}; replayed the {} wrenches before it",
            bag.messages.len()
        )
    });
    let voltage = match &battery {
        Some(b) => {
            let good: Vec<f64> = readings
                .iter()
                .filter_map(|r| r.volts)
                .filter(|v| v.is_finite() && *v > 0.0)
                .collect();
            let (lo, hi) = good
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            let range = if good.is_empty() {
                "none decodable".to_string()
            } else {
                format!("{lo:.2}-{hi:.2} V")
            };
            format!(
                "{} ({} readings, {range}; {} not a voltage; filtered and screened as the node does, from supply_voltage {} V until the first)",
                b.topic,
                readings.len(),
                readings.len() - good.len(),
                first.supply_voltage
            )
        }
        None => format!(
            "supply_voltage {} V (the bag has no {} topic)",
            first.supply_voltage, opts.battery_topic
        ),
    };
    let header = Header {
        voltage: &voltage,
        bag: &bag_name,
        storage: bag.storage,
        topic: &bag.topic,
        messages: samples.len(),
        rejected: &rejected,
        truncated: truncated.as_deref(),
        duration_s,
    };
    let report = if opts.json {
        let v = report::summary_json(&header, &runs);
        format!(
            "{}\n",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        )
    } else {
        report::summary_table(&header, &runs)
    };
    Ok(Replayed {
        report,
        samples,
        runs,
        series,
        truncated,
    })
}

/// One `--jsonl` line: `allocate --json`'s keys plus `index`, `stamp` and `method`; a
/// rejected or failed wrench has `status` and `status_text` only.
fn step_json(config: &Config, step: &mut Step<'_>) -> Value {
    let method = config.method.as_str();
    let (sample, mut v) = match step {
        Step::Allocated {
            sample, allocator, ..
        } => (*sample, report::allocation_json(config, allocator)),
        Step::Rejected { sample, reason, .. } => (
            *sample,
            json!({"status": "rejected_input", "status_text": reason}),
        ),
        Step::Failed { sample, reason } => {
            (*sample, json!({"status": "failed", "status_text": reason}))
        }
    };
    if let Some(m) = v.as_object_mut() {
        m.insert("index".into(), json!(sample.index));
        m.insert("stamp".into(), json!(sample.seconds()));
        m.insert("method".into(), json!(method));
    }
    v
}
