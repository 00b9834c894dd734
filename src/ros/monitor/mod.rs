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
//! * [`link`]: its DDS node, subscriptions and parameter-service calls;
//! * [`tui`]: the full-screen loop and keys (crossterm), and restoring the terminal.

pub mod link;
pub mod model;
pub mod tui;
pub mod view;

use std::time::{Duration, Instant};

use thiserror::Error;

use super::names::{normalize_namespace, validate_node_name};
use super::{Network, NodeError};
use link::{Event, Link};
use model::{Model, Notice};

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

/// Everything the monitor can fail with; `main` prints it as `error: {e}` (exit 2).
#[derive(Debug, Error)]
pub enum MonitorError {
    /// A flag with a value the monitor cannot use.
    #[error("{0}")]
    Flag(String),
    /// The environment or DDS refused (the same errors as the node's).
    #[error(transparent)]
    Node(#[from] NodeError),
    /// `--once`: nothing came from the node in time.
    #[error("no data from {node} within {timeout_s} s (no allocation_status and thrust_command on {topics}); is the node running, on this ROS_DOMAIN_ID?")]
    NoData {
        node: String,
        timeout_s: f64,
        topics: String,
    },
    /// The terminal refused raw mode, the alternate screen or a write.
    #[error("terminal: {0}")]
    Terminal(String),
}

/// The node watched, and its topics' names.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    pub namespace: String,
    pub name: String,
    /// `/ns/name`.
    pub fqn: String,
    pub allocation_status: String,
    pub thrust_command: String,
    pub diagnostics: String,
}

impl Target {
    /// Validates the names as ROS does (the same rules as the node's `__ns`, `__node`).
    pub fn new(namespace: &str, name: &str) -> Result<Target, MonitorError> {
        let namespace = normalize_namespace(namespace)
            .map_err(|e| MonitorError::Flag(format!("--namespace: `{namespace}`: {e}")))?;
        validate_node_name(name)
            .map_err(|e| MonitorError::Flag(format!("--node-name: `{name}`: {e}")))?;
        let fqn = crate::params::fully_qualified_name(name, &namespace);
        let in_ns = |t: &str| match namespace.as_str() {
            "/" => format!("/{t}"),
            ns => format!("{ns}/{t}"),
        };
        Ok(Target {
            allocation_status: in_ns("allocation_status"),
            thrust_command: in_ns("thrust_command"),
            diagnostics: "/diagnostics".to_string(),
            namespace,
            name: name.to_string(),
            fqn,
        })
    }
}

/// Feeds what the link heard into the model, and asks for the parameters that are due.
pub fn apply(link: &mut Link, model: &mut Model, now: Instant) {
    for event in link.poll(now) {
        match event {
            Event::Status(m) => model.on_status(m, now),
            Event::Command(m) => model.on_command(m, now),
            Event::Diagnostics(m) => model.on_diagnostics(m, now),
            Event::Params(names, values) => model.on_params(names, values),
            Event::SetResult {
                name,
                value,
                result,
            } => {
                model.notice = Some(match result {
                    Ok(()) => Notice {
                        text: format!("{name} = {value}: accepted by the node"),
                        refused: false,
                    },
                    Err(reason) => Notice {
                        text: format!("! {name} = {value} refused by the node: {reason}"),
                        refused: true,
                    },
                })
            }
            // A read is asked again at the next refresh; a change the user asked for says so.
            Event::NoAnswer { service, what } => {
                if service == "set_parameters" {
                    model.notice = Some(Notice {
                        text: format!(
                            "! {what}: no answer from {} set_parameters within {} s",
                            model.node,
                            link::SERVICE_TIMEOUT.as_secs()
                        ),
                        refused: true,
                    });
                }
            }
        }
    }
    for names in model.params_due(now) {
        link.get(names, now);
    }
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
        apply(&mut link, &mut model, now);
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
