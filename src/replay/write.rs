//! `--write`: a new MCAP bag with each method's `thrust_command`, `allocation_status` and
//! `achieved_wrench` (the node's message types, stamped as the node stamps them) beside the
//! input wrench, under `/<method>/…`. Schemas are `ros2msg`, the profile `ros2`, so rosbag2,
//! `rosbags`, Foxglove and PlotJuggler open it.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde_json::json;

use crate::alloc::{Allocator, Status};
use crate::config::Config;

use super::bag::Raw;
use super::cdr::{self, Writer, ALLOCATION_STATUS, THRUST_COMMAND, WRENCH_STAMPED};
use super::report::status_text;
use super::run::{Sample, Step};

/// `AllocationStatus.STATUS_*` (msgs/msg/AllocationStatus.msg).
const STATUS_OK: u8 = 0;
const STATUS_SATURATED: u8 = 1;
const STATUS_FALLBACK: u8 = 2;
const STATUS_REJECTED_INPUT: u8 = 3;
const STATUS_FAILED: u8 = 6;
const STATUS_CURRENT_LIMITED: u8 = 7;
const STATUS_DEAD_BAND: u8 = 8;

/// Messages of the bag being written, kept until [`BagOut::finish`] writes them in time order.
pub struct BagOut {
    /// (topic, type) of each channel, in order of creation.
    channels: Vec<(String, &'static str)>,
    messages: Vec<(u64, usize, Vec<u8>)>,
}

/// One method's writer state: the channels and the standing output the node would repeat.
pub struct MethodOut {
    command: usize,
    status: usize,
    achieved: usize,
    desired: [f64; 6],
    achieved6: [f64; 6],
    thrust: Vec<f64>,
    saturated: Vec<bool>,
    method_used: &'static str,
    /// What only the configuration sets (the node's `Messages::configure`).
    names: Vec<String>,
    enabled: Vec<bool>,
    units: Vec<String>,
    uncontrollable: Vec<&'static str>,
    /// V, and A per thruster and in total, of the standing output.
    voltage: f64,
    current: Vec<f64>,
    total_current: f64,
    max_current: f64,
    /// N: the limits in force of each thruster (at the voltage).
    min_thrust: Vec<f64>,
    max_thrust: Vec<f64>,
}

impl BagOut {
    /// Starts with the input topic's messages as they were recorded.
    pub fn new(input_topic: &str, input: &[Raw]) -> BagOut {
        let mut b = BagOut {
            channels: vec![(input_topic.to_string(), WRENCH_STAMPED)],
            messages: Vec::with_capacity(input.len() * 4),
        };
        for m in input {
            b.messages.push((m.receive_ns, 0, m.data.clone()));
        }
        b
    }

    /// The channels of one method's run.
    pub fn method(&mut self, config: &Config) -> MethodOut {
        let mut add = |name: &str, ty: &'static str| {
            self.channels
                .push((format!("/{}/{name}", config.method.as_str()), ty));
            self.channels.len() - 1
        };
        let n = config.thrusters.len();
        MethodOut {
            command: add("thrust_command", THRUST_COMMAND),
            status: add("allocation_status", ALLOCATION_STATUS),
            achieved: add("achieved_wrench", WRENCH_STAMPED),
            desired: [0.0; 6],
            achieved6: [0.0; 6],
            thrust: vec![0.0; n],
            saturated: vec![false; n],
            method_used: config.method.as_str(),
            names: config.thrusters.iter().map(|t| t.name.clone()).collect(),
            enabled: config.thrusters.iter().map(|t| t.enabled).collect(),
            units: (0..n)
                .map(|i| {
                    config
                        .curve_of(i)
                        .map_or("N".into(), |c| c.unit().to_string())
                })
                .collect(),
            uncontrollable: uncontrollable(config),
            voltage: config.supply_voltage,
            current: vec![0.0; n],
            total_current: 0.0,
            max_current: config.max_current,
            min_thrust: (0..n)
                .map(|i| config.limits_at(i, config.supply_voltage).0)
                .collect(),
            max_thrust: (0..n)
                .map(|i| config.limits_at(i, config.supply_voltage).1)
                .collect(),
        }
    }

    /// Writes what the node would publish for one step of a run.
    pub fn step(
        &mut self,
        m: &mut MethodOut,
        config: &Config,
        raws: &[Raw],
        step: Step<'_>,
        rejected_so_far: u64,
    ) {
        let sample = match &step {
            Step::Allocated { sample, .. }
            | Step::Failed { sample, .. }
            | Step::Rejected { sample, .. } => *sample,
        };
        // Everything goes out at the input's receive time, stamped with the input's stamp.
        let t = raws[sample.index].receive_ns;
        let frame = config.node.body_frame.as_str();
        let (sample, code, text, solve_us, iterations): (&Sample, u8, String, f64, u32) = match step
        {
            Step::Allocated {
                sample,
                allocator,
                solve_us,
            } => {
                let text = status_text(allocator);
                let a = allocator.last();
                let code = match a.status {
                    Status::Ok => STATUS_OK,
                    Status::Saturated => STATUS_SATURATED,
                    Status::CurrentLimited => STATUS_CURRENT_LIMITED,
                    Status::DeadBand => STATUS_DEAD_BAND,
                    Status::Fallback { .. } => STATUS_FALLBACK,
                };
                m.desired = sample.wrench;
                m.achieved6 = a.achieved6;
                m.thrust.copy_from_slice(&a.thrust);
                m.saturated.copy_from_slice(&a.saturated);
                m.method_used = a.method_used.as_str();
                let iterations = a.iterations;
                // The limits in force change with the voltage only.
                if allocator.voltage() != m.voltage {
                    m.voltage = allocator.voltage();
                    for i in 0..m.min_thrust.len() {
                        (m.min_thrust[i], m.max_thrust[i]) = config.limits_at(i, m.voltage);
                    }
                }
                let a = allocator.currents();
                m.current.copy_from_slice(&a.current);
                m.total_current = a.total_current;
                self.command(m, config, allocator, (t, sample));
                (sample, code, text, solve_us, iterations)
            }
            Step::Failed { sample, reason } => {
                m.desired = sample.wrench;
                m.achieved6 = [0.0; 6];
                m.thrust.fill(0.0);
                m.saturated.fill(false);
                m.current.fill(0.0);
                m.total_current = 0.0;
                let zero = zero_commands(config);
                self.command_from(m, config, &zero, (t, sample));
                (sample, STATUS_FAILED, reason, 0.0, 0)
            }
            Step::Rejected { sample, reason, .. } => (
                sample,
                STATUS_REJECTED_INPUT,
                format!("rejected wrench: {reason}; previous command stands"),
                0.0,
                0,
            ),
        };
        let (sec, ns) = sample.stamp;
        let mut w = Writer::new();
        w.header(sec, ns, frame);
        w.string(config.method.as_str());
        w.string(m.method_used);
        w.wrench(&m.desired);
        w.wrench(&m.achieved6);
        let mut u = [0.0; 6];
        for (u, (d, a)) in u.iter_mut().zip(m.desired.iter().zip(&m.achieved6)) {
            *u = d - a;
        }
        w.wrench(&u);
        w.strings(&m.names);
        w.bools(&m.saturated);
        w.bools(&m.enabled);
        w.u8(code);
        w.string(&text);
        w.f64(solve_us);
        w.u32(iterations);
        w.u64(rejected_so_far);
        // skipped_count and stale_count: a replay allocates every wrench, in bag order.
        w.u64(0);
        w.u64(0);
        w.strings(&m.uncontrollable);
        // config_generation: one configuration per method, as a node that was never changed.
        w.u64(0);
        w.f64(m.voltage);
        w.f64s(&m.current);
        w.f64(m.total_current);
        w.f64(m.max_current);
        w.f64s(&m.min_thrust);
        w.f64s(&m.max_thrust);
        self.messages.push((t, m.status, w.finish()));
        if code != STATUS_REJECTED_INPUT {
            let mut w = Writer::new();
            w.header(sec, ns, frame);
            w.wrench(&m.achieved6);
            self.messages.push((t, m.achieved, w.finish()));
        }
    }

    fn command(
        &mut self,
        m: &MethodOut,
        config: &Config,
        allocator: &mut Allocator,
        at: (u64, &Sample),
    ) {
        let commands = allocator.commands().to_vec();
        self.command_from(m, config, &commands, at);
    }

    fn command_from(
        &mut self,
        m: &MethodOut,
        config: &Config,
        commands: &[f64],
        (t, sample): (u64, &Sample),
    ) {
        let mut w = Writer::new();
        w.header(sample.stamp.0, sample.stamp.1, &config.node.body_frame);
        w.strings(&m.names);
        w.f64s(&m.thrust);
        w.f64s(commands);
        w.strings(&m.units);
        w.bools(&m.saturated);
        self.messages.push((t, m.command, w.finish()));
    }

    /// Writes the bag: `out` ending in `.mcap` is one file, anything else a rosbag2 directory
    /// (`metadata.yaml` and `<name>_0.mcap`), which must not exist yet.
    pub fn finish(mut self, out: &Path) -> Result<PathBuf, String> {
        let shown = out.display();
        let single = out.extension().is_some_and(|e| e == "mcap");
        let file = if single {
            out.to_path_buf()
        } else {
            check_target(out)?;
            std::fs::create_dir_all(out).map_err(|e| format!("--write: {shown}: {e}"))?;
            let stem = out
                .file_name()
                .map_or("replay".into(), |n| n.to_string_lossy().into_owned());
            out.join(format!("{stem}_0.mcap"))
        };
        self.messages.sort_by_key(|m| (m.0, m.1));
        let f = std::fs::File::create(&file)
            .map_err(|e| format!("--write: {}: {e}", file.display()))?;
        let err = |e: mcap::McapError| format!("--write: {}: {e}", file.display());
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .library("rov_thrust_allocator replay")
            .create(BufWriter::new(f))
            .map_err(err)?;
        let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
        let mut ids = Vec::new();
        let meta: BTreeMap<String, String> =
            [("offered_qos_profiles".to_string(), String::new())].into();
        for (topic, ty) in &self.channels {
            let schema = match schemas.get(ty) {
                Some(&id) => id,
                None => {
                    let id = w
                        .add_schema(ty, "ros2msg", cdr::schema_text(ty).as_bytes())
                        .map_err(err)?;
                    schemas.insert(ty, id);
                    id
                }
            };
            ids.push(w.add_channel(schema, topic, "cdr", &meta).map_err(err)?);
        }
        let mut counts = vec![0u64; self.channels.len()];
        for (t, ch, data) in &self.messages {
            counts[*ch] += 1;
            let header = mcap::records::MessageHeader {
                channel_id: ids[*ch],
                sequence: counts[*ch] as u32,
                log_time: *t,
                publish_time: *t,
            };
            w.write_to_known_channel(&header, data).map_err(err)?;
        }
        w.finish().map_err(err)?;
        if !single {
            self.metadata(out, &file, &counts)?;
        }
        Ok(file)
    }

    fn metadata(&self, dir: &Path, file: &Path, counts: &[u64]) -> Result<(), String> {
        let start = self.messages.first().map_or(0, |m| m.0);
        let end = self.messages.last().map_or(0, |m| m.0);
        let name = file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let topics: Vec<_> = self
            .channels
            .iter()
            .zip(counts)
            .map(|((topic, ty), n)| {
                json!({
                    "topic_metadata": {
                        "name": topic, "type": ty, "serialization_format": "cdr",
                        "offered_qos_profiles": "", "type_description_hash": ""
                    },
                    "message_count": n,
                })
            })
            .collect();
        let total: u64 = counts.iter().sum();
        let v = json!({"rosbag2_bagfile_information": {
            "version": 5,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": end - start},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [name],
            "files": [{
                "path": name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": end - start},
                "message_count": total,
            }],
        }});
        let text = serde_yaml::to_string(&v).map_err(|e| e.to_string())?;
        std::fs::write(dir.join("metadata.yaml"), text)
            .map_err(|e| format!("--write: {}: {e}", dir.display()))
    }
}

/// Refuses a `--write` directory that exists (a `.mcap` file is overwritten).
pub fn check_target(out: &Path) -> Result<(), String> {
    if out.extension().is_some_and(|e| e == "mcap") || !out.exists() {
        Ok(())
    } else {
        Err(format!(
            "--write: {} already exists; give a new directory (or a .mcap file)",
            out.display()
        ))
    }
}

fn zero_commands(config: &Config) -> Vec<f64> {
    (0..config.thrusters.len())
        .map(|i| {
            config
                .curve_of(i)
                .map_or(0.0, |c| c.at(config.supply_voltage).command(0.0))
        })
        .collect()
}

fn uncontrollable(config: &Config) -> Vec<&'static str> {
    config
        .controllability()
        .uncontrollable
        .iter()
        .map(|d| d.name())
        .collect()
}
