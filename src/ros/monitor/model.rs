//! What the monitor knows about the node, and what it shows (pure: time is passed in).
//!
//! The latest `allocation_status`, `thrust_command` and the node's own entry of `/diagnostics`,
//! each with its arrival time; the parameters read from the node (the thruster limits and
//! `dofs`); and the answer to the last parameter change asked for. [`Model::dof_rows`],
//! [`Model::thruster_rows`] and [`Model::snapshot`] turn them into what the screen and `--once --json` show.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use ros2_client::ParameterValue;
use serde_json::{json, Map, Value};

use crate::config::Method;
use crate::dof::Dof;
use crate::ros::msgs::{AllocationStatus, DiagnosticArray, DiagnosticStatus, ThrustCommand};

/// With no message from the node for this long, the monitor says so instead of showing the
/// last numbers as live. The node repeats its zero command at least every `wrench_timeout`
/// (0.5 s by default) while idle, so a live node is never this quiet.
pub const STALE_AFTER: Duration = Duration::from_secs(1);

/// How often the thruster limits and `dofs` are read again (a `ros2 param set` elsewhere).
pub const PARAMS_REFRESH: Duration = Duration::from_secs(5);

/// A DOF counts as saturated when its unallocated part exceeds this fraction of
/// `1 + |desired|` (N or N·m): far above the solvers' rounding, far below anything a
/// pilot would notice.
pub const UNALLOCATED_TOLERANCE: f64 = 1e-6;

/// The keys that toggle thrusters, in thruster order (`m` and `q` are taken).
pub const THRUSTER_KEYS: &str = "1234567890abcdefghijklnoprstuvwxyz";

/// A key the monitor acts on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    Quit,
    CycleMethod,
    /// Toggle `thrusters.<name>.enabled` of the thruster at this index (status order).
    ToggleThruster(usize),
}

/// The action of a key, if any.
pub fn action_for(key: char, thrusters: usize) -> Option<Action> {
    match key {
        'q' => Some(Action::Quit),
        'm' => Some(Action::CycleMethod),
        _ => THRUSTER_KEYS
            .chars()
            .position(|k| k == key)
            .filter(|&i| i < thrusters)
            .map(Action::ToggleThruster),
    }
}

/// The key that toggles thruster `index`.
pub fn thruster_key(index: usize) -> Option<char> {
    THRUSTER_KEYS.chars().nth(index)
}

/// The method after `current` in [`Method::ALL`] (the first if `current` is unknown).
pub fn next_method(current: &str) -> Method {
    let all = Method::ALL;
    match all.iter().position(|m| m.as_str() == current) {
        Some(i) => all[(i + 1) % all.len()],
        None => all[0],
    }
}

/// `allocation_status.status` as a word.
pub fn status_name(code: u8) -> &'static str {
    match code {
        AllocationStatus::STATUS_OK => "ok",
        AllocationStatus::STATUS_SATURATED => "saturated",
        AllocationStatus::STATUS_FALLBACK => "fallback",
        AllocationStatus::STATUS_REJECTED_INPUT => "rejected_input",
        AllocationStatus::STATUS_WATCHDOG => "watchdog",
        AllocationStatus::STATUS_IDLE => "idle",
        AllocationStatus::STATUS_FAILED => "failed",
        AllocationStatus::STATUS_CURRENT_LIMITED => "current_limited",
        AllocationStatus::STATUS_DEAD_BAND => "dead_band",
        _ => "unknown",
    }
}

/// The parameter names of one thruster's limits.
pub fn limit_params(thruster: &str) -> [String; 2] {
    [
        format!("thrusters.{thruster}.min_thrust"),
        format!("thrusters.{thruster}.max_thrust"),
    ]
}

/// Read in the first request: the controlled DOFs and the limits every thruster without its
/// own inherits.
pub const SHARED_PARAMS: [&str; 3] = [
    "dofs",
    "thruster_defaults.min_thrust",
    "thruster_defaults.max_thrust",
];

/// The answer to the last parameter change asked for (or that it is under way).
#[derive(Clone, Debug, PartialEq)]
pub struct Notice {
    pub text: String,
    /// The node refused it, or never answered.
    pub refused: bool,
}

/// One DOF row.
#[derive(Clone, Debug, PartialEq)]
pub struct DofRow {
    pub dof: Dof,
    pub desired: f64,
    pub achieved: f64,
    pub unallocated: f64,
    pub saturated: bool,
}

/// One thruster row.
#[derive(Clone, Debug, PartialEq)]
pub struct ThrusterRow {
    pub key: Option<char>,
    pub name: String,
    pub thrust: Option<f64>,
    /// [min, max] in N, once read from the node.
    pub limits: Option<(f64, f64)>,
    pub command: Option<f64>,
    pub unit: String,
    pub saturated: bool,
    pub enabled: bool,
}

/// Everything the monitor has heard from one node.
pub struct Model {
    /// `/ns/name` of the node.
    pub node: String,
    node_name: String,
    pub status: Option<(Instant, AllocationStatus)>,
    pub command: Option<(Instant, ThrustCommand)>,
    pub diagnostics: Option<(Instant, DiagnosticStatus)>,
    params: BTreeMap<String, ParameterValue>,
    /// The thrusters whose parameters were last asked for, and when.
    asked: Option<(Vec<String>, Instant)>,
    pub notice: Option<Notice>,
}

impl Model {
    pub fn new(node: &str, node_name: &str) -> Model {
        Model {
            node: node.to_string(),
            node_name: node_name.to_string(),
            status: None,
            command: None,
            diagnostics: None,
            params: BTreeMap::new(),
            asked: None,
            notice: None,
        }
    }

    pub fn on_status(&mut self, msg: AllocationStatus, now: Instant) {
        self.status = Some((now, msg));
    }

    pub fn on_command(&mut self, msg: ThrustCommand, now: Instant) {
        self.command = Some((now, msg));
    }

    /// Keeps this node's entry (`<node name>: allocation`); other nodes' are ignored.
    pub fn on_diagnostics(&mut self, msg: DiagnosticArray, now: Instant) {
        let ours = format!("{}: allocation", self.node_name);
        if let Some(s) = msg.status.into_iter().find(|s| s.name == ours) {
            self.diagnostics = Some((now, s));
        }
    }

    /// Values read with `get_parameters` (NOT_SET: the node has no such parameter).
    pub fn on_params(&mut self, names: Vec<String>, values: Vec<ParameterValue>) {
        for (name, value) in names.into_iter().zip(values) {
            self.params.insert(name, value);
        }
    }

    /// The parameter reads due now, each a small request (a reply that does not fit one
    /// datagram is lost over a real network, see docs/ros2.md): the shared ones, then one per
    /// thruster. Due when the thrusters change, and every [`PARAMS_REFRESH`].
    pub fn params_due(&mut self, now: Instant) -> Vec<Vec<String>> {
        let Some((_, status)) = &self.status else {
            return Vec::new();
        };
        let due = match &self.asked {
            None => true,
            Some((names, at)) => {
                *names != status.name || now.saturating_duration_since(*at) >= PARAMS_REFRESH
            }
        };
        if !due {
            return Vec::new();
        }
        let names = status.name.clone();
        let mut requests = vec![SHARED_PARAMS.iter().map(|s| s.to_string()).collect()];
        requests.extend(names.iter().map(|n| limit_params(n).to_vec()));
        self.asked = Some((names, now));
        requests
    }

    fn double(&self, name: &str) -> Option<f64> {
        match self.params.get(name) {
            Some(ParameterValue::Double(d)) => Some(*d),
            Some(ParameterValue::Integer(i)) => Some(*i as f64),
            _ => None,
        }
    }

    /// [min, max] of a thruster: its own values, else `thruster_defaults`.
    pub fn limits(&self, thruster: &str) -> Option<(f64, f64)> {
        let [min, max] = limit_params(thruster);
        let min = self
            .double(&min)
            .or_else(|| self.double("thruster_defaults.min_thrust"))?;
        let max = self
            .double(&max)
            .or_else(|| self.double("thruster_defaults.max_thrust"))?;
        Some((min, max))
    }

    /// Whether every thruster of the status has its limits.
    pub fn limits_known(&self) -> bool {
        self.status
            .as_ref()
            .is_some_and(|(_, s)| s.name.iter().all(|n| self.limits(n).is_some()))
    }

    /// The DOFs the node controls (its `dofs`), or all six until they are read.
    pub fn dofs(&self) -> Vec<Dof> {
        match self.params.get("dofs") {
            Some(ParameterValue::StringArray(names)) => {
                names.iter().filter_map(|n| Dof::parse(n)).collect()
            }
            _ => Dof::ALL.to_vec(),
        }
    }

    /// The time since the node's last message, `None` if none ever came.
    pub fn silent_for(&self, now: Instant) -> Option<Duration> {
        let last = [
            self.status.as_ref().map(|(t, _)| *t),
            self.command.as_ref().map(|(t, _)| *t),
            self.diagnostics.as_ref().map(|(t, _)| *t),
        ]
        .into_iter()
        .flatten()
        .max()?;
        Some(now.saturating_duration_since(last))
    }

    /// Whether the numbers are live: something came within [`STALE_AFTER`].
    pub fn live(&self, now: Instant) -> bool {
        self.silent_for(now).is_some_and(|d| d < STALE_AFTER)
    }

    /// What the screen says instead of numbers when the node is silent.
    pub fn no_data_text(&self, now: Instant) -> String {
        match self.silent_for(now) {
            None => format!("no data from {}", self.node),
            Some(d) => format!(
                "no data from {} (last message {:.1} s ago)",
                self.node,
                d.as_secs_f64()
            ),
        }
    }

    /// A value of the node's diagnostic entry (`input_rate_hz`, `watchdog`, ...).
    pub fn diagnostic(&self, key: &str) -> Option<&str> {
        let (_, d) = self.diagnostics.as_ref()?;
        d.values
            .iter()
            .find(|kv| kv.key == key)
            .map(|kv| kv.value.as_str())
    }

    pub fn dof_rows(&self) -> Vec<DofRow> {
        let Some((_, s)) = &self.status else {
            return Vec::new();
        };
        let (d, a, u) = (
            s.desired.to_array(),
            s.achieved.to_array(),
            s.unallocated.to_array(),
        );
        self.dofs()
            .into_iter()
            .map(|dof| {
                let i = dof.index();
                DofRow {
                    dof,
                    desired: d[i],
                    achieved: a[i],
                    unallocated: u[i],
                    saturated: u[i].abs() > UNALLOCATED_TOLERANCE * (1.0 + d[i].abs()),
                }
            })
            .collect()
    }

    /// The thrusters in the status's order, with the latest command's values by name.
    pub fn thruster_rows(&self) -> Vec<ThrusterRow> {
        let Some((_, s)) = &self.status else {
            return Vec::new();
        };
        let cmd = self.command.as_ref().map(|(_, c)| c);
        s.name
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let at = cmd.and_then(|c| c.name.iter().position(|n| n == name));
                let pick = |v: Option<&Vec<f64>>| at.and_then(|j| v?.get(j).copied());
                ThrusterRow {
                    key: thruster_key(i),
                    name: name.clone(),
                    thrust: pick(cmd.map(|c| &c.thrust)),
                    // The limits in force the status carries (at the voltage), else the
                    // parameters'.
                    limits: match (s.min_thrust.get(i), s.max_thrust.get(i)) {
                        (Some(&lo), Some(&hi)) => Some((lo, hi)),
                        _ => self.limits(name),
                    },
                    command: pick(cmd.map(|c| &c.command)),
                    unit: at
                        .and_then(|j| cmd?.command_unit.get(j).cloned())
                        .unwrap_or_default(),
                    saturated: s.saturated.get(i).copied().unwrap_or(false),
                    enabled: s.enabled.get(i).copied().unwrap_or(true),
                }
            })
            .collect()
    }

    /// One snapshot, for `--once --json`: the node, whether it is live, the status fields,
    /// the diagnostics, and the DOF and thruster rows.
    pub fn snapshot(&self, now: Instant) -> Value {
        let status = self.status.as_ref().map(|(_, s)| s);
        let age = |t: Option<Instant>| t.map(|t| now.saturating_duration_since(t).as_secs_f64());
        let mut dofs = Map::new();
        for r in self.dof_rows() {
            dofs.insert(
                r.dof.name().into(),
                json!({
                    "desired": r.desired,
                    "achieved": r.achieved,
                    "unallocated": r.unallocated,
                    "unit": r.dof.unit(),
                    "saturated": r.saturated,
                }),
            );
        }
        let thrusters: Vec<Value> = self
            .thruster_rows()
            .into_iter()
            .map(|r| {
                json!({
                    "name": r.name,
                    "thrust": r.thrust,
                    "min_thrust": r.limits.map(|l| l.0),
                    "max_thrust": r.limits.map(|l| l.1),
                    "command": r.command,
                    "command_unit": r.unit,
                    "saturated": r.saturated,
                    "enabled": r.enabled,
                })
            })
            .collect();
        let diag_number = |k: &str| self.diagnostic(k).and_then(|v| v.parse::<f64>().ok());
        json!({
            "node": self.node,
            "live": self.live(now),
            "status_age_s": age(self.status.as_ref().map(|(t, _)| *t)),
            "command_age_s": age(self.command.as_ref().map(|(t, _)| *t)),
            "diagnostics_age_s": age(self.diagnostics.as_ref().map(|(t, _)| *t)),
            "method": status.map(|s| s.method.clone()),
            "method_used": status.map(|s| s.method_used.clone()),
            "status": status.map(|s| status_name(s.status)),
            "status_code": status.map(|s| s.status),
            "status_text": status.map(|s| s.status_text.clone()),
            "solve_time_us": status.map(|s| s.solve_time_us),
            "iterations": status.map(|s| s.iterations),
            "rejected_count": status.map(|s| s.rejected_count),
            "skipped_count": status.map(|s| s.skipped_count),
            "uncontrollable_dofs": status.map(|s| s.uncontrollable_dofs.clone()),
            "supply_voltage": status.map(|s| s.supply_voltage),
            "voltage_source": self.diagnostic("voltage_source"),
            "total_current": status.map(|s| s.total_current),
            "max_current": status.map(|s| s.max_current),
            "input_rate_hz": diag_number("input_rate_hz"),
            "watchdog": self.diagnostic("watchdog"),
            "diagnostics_level": self.diagnostics.as_ref().map(|(_, d)| d.level),
            "diagnostics_message": self.diagnostics.as_ref().map(|(_, d)| d.message.clone()),
            "dofs": dofs,
            "thrusters": thrusters,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{KeyValue, Wrench};

    fn status() -> AllocationStatus {
        AllocationStatus {
            method: "qp".into(),
            method_used: "qp".into(),
            desired: Wrench::from_array(&[150.0, 0.0, 50.0, 0.0, 0.0, 5.0]),
            achieved: Wrench::from_array(&[129.401, 0.0, 50.0, 0.0, 0.0, 0.0]),
            unallocated: Wrench::from_array(&[20.599, 0.0, 0.0, 0.0, 0.0, 5.0]),
            name: vec!["a".into(), "b".into()],
            saturated: vec![true, false],
            enabled: vec![true, false],
            status: AllocationStatus::STATUS_SATURATED,
            ..Default::default()
        }
    }

    #[test]
    fn keys_map_to_actions_within_the_thruster_count() {
        assert_eq!(action_for('q', 2), Some(Action::Quit));
        assert_eq!(action_for('m', 2), Some(Action::CycleMethod));
        assert_eq!(action_for('1', 2), Some(Action::ToggleThruster(0)));
        assert_eq!(action_for('2', 2), Some(Action::ToggleThruster(1)));
        assert_eq!(action_for('3', 2), None);
        assert_eq!(action_for('a', 11), Some(Action::ToggleThruster(10)));
        assert!(!THRUSTER_KEYS.contains('m') && !THRUSTER_KEYS.contains('q'));
    }

    #[test]
    fn methods_cycle_in_declaration_order_and_wrap() {
        assert_eq!(next_method("qp"), Method::Wls);
        assert_eq!(next_method("wls"), Method::Pseudoinverse);
        assert_eq!(next_method("walsh"), Method::Qp);
        assert_eq!(next_method(""), Method::Qp);
    }

    #[test]
    fn rows_follow_status_order_and_match_commands_by_name() {
        let t0 = Instant::now();
        let mut m = Model::new("/rov1/thrust_allocator", "thrust_allocator");
        m.on_status(status(), t0);
        m.on_command(
            ThrustCommand {
                name: vec!["b".into(), "a".into()],
                thrust: vec![0.0, 51.5],
                command: vec![1500.0, 1900.0],
                command_unit: vec!["us".into(), "us".into()],
                ..Default::default()
            },
            t0,
        );
        m.on_params(
            vec![
                "dofs".into(),
                "thruster_defaults.min_thrust".into(),
                "thrusters.a.max_thrust".into(),
                "thruster_defaults.max_thrust".into(),
            ],
            vec![
                ParameterValue::StringArray(vec!["surge".into(), "heave".into(), "yaw".into()]),
                ParameterValue::Double(-40.0),
                ParameterValue::Double(51.5),
                ParameterValue::Double(30.0),
            ],
        );
        let rows = m.thruster_rows();
        assert_eq!(rows[0].name, "a");
        assert_eq!(rows[0].thrust, Some(51.5));
        assert_eq!(rows[0].command, Some(1900.0));
        assert_eq!(rows[0].limits, Some((-40.0, 51.5)));
        assert_eq!(rows[1].limits, Some((-40.0, 30.0)));
        assert!(rows[0].saturated && rows[0].enabled);
        assert!(!rows[1].enabled);
        assert_eq!(rows[1].key, Some('2'));
        let dofs: Vec<(Dof, bool)> = m.dof_rows().iter().map(|r| (r.dof, r.saturated)).collect();
        assert_eq!(
            dofs,
            vec![(Dof::Surge, true), (Dof::Heave, false), (Dof::Yaw, true)]
        );
        assert!(m.limits_known());
    }

    #[test]
    fn silence_of_a_second_is_no_data() {
        let t0 = Instant::now();
        let mut m = Model::new("/rov1/thrust_allocator", "thrust_allocator");
        assert!(!m.live(t0));
        assert_eq!(m.no_data_text(t0), "no data from /rov1/thrust_allocator");
        m.on_status(status(), t0);
        assert!(m.live(t0 + Duration::from_millis(999)));
        assert!(!m.live(t0 + STALE_AFTER));
        assert!(m
            .no_data_text(t0 + Duration::from_millis(2500))
            .ends_with("(last message 2.5 s ago)"));
    }

    #[test]
    fn only_this_nodes_diagnostics_are_kept() {
        let t0 = Instant::now();
        let mut m = Model::new("/rov1/thrust_allocator", "thrust_allocator");
        let entry = |name: &str, rate: &str| DiagnosticStatus {
            name: name.into(),
            values: vec![KeyValue {
                key: "input_rate_hz".into(),
                value: rate.into(),
            }],
            ..Default::default()
        };
        m.on_diagnostics(
            DiagnosticArray {
                status: vec![
                    entry("other: allocation", "1.0"),
                    entry("thrust_allocator: allocation", "50.000"),
                ],
                ..Default::default()
            },
            t0,
        );
        assert_eq!(m.diagnostic("input_rate_hz"), Some("50.000"));
        assert_eq!(m.snapshot(t0)["input_rate_hz"], json!(50.0));
    }

    #[test]
    fn parameters_are_read_again_when_thrusters_change_or_after_the_refresh() {
        let t0 = Instant::now();
        let mut m = Model::new("/n", "n");
        assert!(
            m.params_due(t0).is_empty(),
            "nothing to ask before a status"
        );
        m.on_status(status(), t0);
        let first = m.params_due(t0);
        assert_eq!(first.len(), 3);
        assert_eq!(
            first[1],
            vec!["thrusters.a.min_thrust", "thrusters.a.max_thrust"]
        );
        assert!(m.params_due(t0 + Duration::from_secs(1)).is_empty());
        assert_eq!(m.params_due(t0 + PARAMS_REFRESH).len(), 3);
        let mut fewer = status();
        fewer.name.pop();
        m.on_status(fewer, t0);
        assert_eq!(m.params_due(t0 + PARAMS_REFRESH).len(), 2);
    }
}
