//! `thrust_allocator monitor`: a live terminal view of a running node, over DDS.
//!
//! It subscribes to the node's `allocation_status` and `thrust_command` and to
//! `/diagnostics` (reliable, volatile, keep last 10: the QoS the node publishes them with),
//! reads the thruster limits and `dofs` with `get_parameters`, and changes `method` and
//! `thrusters.<name>.enabled` with `set_parameters`, exactly as `ros2 param` would, so it
//! works against any node it did not start.
//!
//! * [`model`]: what it knows and shows (pure, time passed in);
//! * [`view`]: one frame with ratatui;
//! * [`target`]: the node watched, its topics, and [`MonitorError`];
//! * [`link`]: its DDS node, subscriptions and parameter-service calls, fed into the model;
//! * [`tui`]: the full-screen loop and keys (crossterm), and restoring the terminal.

pub mod link;
pub mod model;
pub mod target;
pub mod tui;
pub mod view;

use std::time::{Duration, Instant};

use super::Network;
use link::Link;
use model::Model;
pub use target::{MonitorError, Target};

/// How the monitor was asked to run (`thrust_allocator monitor`'s flags, as plain data).
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// The node's namespace, `/` or `/rov1`.
    pub namespace: String,
    /// The node's name.
    pub node_name: String,
    /// One snapshot, then exit.
    pub once: bool,
    /// With `once`: as JSON.
    pub json: bool,
    /// With `once`: how long to wait for the node's messages, s.
    pub timeout_s: f64,
}

/// Waits this long after the first status for `/diagnostics` (published at 1 Hz) and the
/// limits, within the timeout.
const ONCE_SETTLE: Duration = Duration::from_millis(1500);

/// Width at which `--once` (without `--json`) wraps a long notice.
const ONCE_WIDTH: usize = 100;

/// Polling period of `--once`.
const ONCE_POLL: Duration = Duration::from_millis(10);

/// `--once`: the first complete snapshot (status, command, limits and diagnostics), or what
/// there is after [`ONCE_SETTLE`]; an error when no status and command came at all.
fn once(
    mut link: Link,
    mut model: Model,
    opts: &Options,
    target: &Target,
) -> Result<(), MonitorError> {
    let start = Instant::now();
    let deadline = start + Duration::from_secs_f64(opts.timeout_s);
    let mut first = None;
    loop {
        let now = Instant::now();
        link.feed(&mut model, now);
        let have = model.status.is_some() && model.command.is_some();
        if have && first.is_none() {
            first = Some(now);
        }
        let complete = have && model.limits_known() && model.diagnostics.is_some();
        let settled = first.is_some_and(|t| now.saturating_duration_since(t) >= ONCE_SETTLE);
        if complete || (have && (settled || now >= deadline)) {
            break;
        }
        if now >= deadline {
            return Err(MonitorError::NoData {
                node: target.fqn.clone(),
                timeout_s: opts.timeout_s,
                topics: format!("{} and {}", target.allocation_status, target.thrust_command),
            });
        }
        std::thread::sleep(ONCE_POLL);
    }
    let now = Instant::now();
    if opts.json {
        println!("{}", model.snapshot(now));
    } else {
        for line in view::lines(&model, now, ONCE_WIDTH) {
            println!("{line}");
        }
    }
    Ok(())
}

/// Runs the monitor: the live view, or one snapshot with `once`.
pub fn run(opts: Options) -> Result<(), MonitorError> {
    if !(opts.timeout_s.is_finite() && opts.timeout_s > 0.0) {
        return Err(MonitorError::Flag(format!(
            "--timeout: {} s must be a positive number of seconds",
            opts.timeout_s
        )));
    }
    let target = Target::new(&opts.namespace, &opts.node_name)?;
    let network = Network::from_env()?;
    let link = Link::open(&target, network)?;
    let model = Model::new(&target.fqn, &target.name);
    if opts.once {
        once(link, model, &opts, &target)
    } else {
        tui::run(link, model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_names_follow_the_namespace() {
        let t = Target::new("/rov1", "thrust_allocator").unwrap();
        assert_eq!(t.fqn, "/rov1/thrust_allocator");
        assert_eq!(t.allocation_status, "/rov1/allocation_status");
        assert_eq!(t.thrust_command, "/rov1/thrust_command");
        assert_eq!(t.diagnostics, "/diagnostics");
        let root = Target::new("/", "alloc").unwrap();
        assert_eq!(root.fqn, "/alloc");
        assert_eq!(root.thrust_command, "/thrust_command");
    }

    #[test]
    fn bad_names_are_refused_naming_the_flag() {
        let e = Target::new("/rov1", "a/b").unwrap_err().to_string();
        assert!(e.starts_with("--node-name: `a/b`: "), "{e}");
        let e = Target::new("/1rov", "n").unwrap_err().to_string();
        assert!(e.starts_with("--namespace: `/1rov`: "), "{e}");
    }
}
