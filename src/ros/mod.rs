//! The ROS 2 node (cargo feature `node`): message mirrors, ROS argument parsing and the
//! DDS wiring around the numerical core. Nothing outside this module imports
//! ros2-client.
//!
//! Layers, one way:
//!
//! * [`args`], [`names`]: the command line as rcl reads it, name expansion and remaps (pure);
//! * [`vehicle`]: the validated configuration with its allocator, and the node's check of
//!   every output (the node's way into the numerical core);
//! * [`params`]: the parameter services' store, validated through [`vehicle`] (pure);
//! * [`supervisor`]: screening, watchdog, status and diagnostics with time passed in (pure);
//! * [`description`]: `use_robot_description`, the geometry from the `robot_description`
//!   topic (the waiting state, accepting and refusing a description);
//! * [`reply_limit`]: when a parameter-service reply will be fragmented, and so lost
//!   (RustDDS 0.15.1);
//! * [`reply_hold`]: a reply waits (bounded, the loop never blocks) until the client's reply
//!   reader is matched, so a fresh client's first reply is neither lost nor late;
//! * [`security`]: SROS2, which enclave secures the participant (`ROS_SECURITY_*`,
//!   `--enclave`) and the check of its files (DDS-Security itself needs the `security` feature);
//! * [`writers`]: the type each writer of the wrench topic announced in discovery; only a
//!   `WrenchStamped` writer's samples are allocated (RustDDS matches by topic name only);
//! * [`clock`]: the node's ROS time (wall clock, or `/clock` with `use_sim_time`);
//! * [`pacer`]: the allocation budget that bounds the node's memory under a wrench flood;
//! * [`entities`]: the node's publishers and parameter servers (reliable, keep last 10);
//! * [`services`]: both service mappings on each server: a Fast DDS or Connext client's
//!   request (identity in inline QoS) and an rmw_cyclonedds_cpp client's (identity in a
//!   payload header) are each answered in their own form;
//! * [`participant`]: the DDS participant, on the network and with the security asked for;
//! * [`node`]: DDS entities and the event loop;
//! * [`error`]: [`NodeError`], everything above that can fail, as `main` prints it.
//! * [`monitor`]: `thrust_allocator monitor`, a live terminal view of a running node (its
//!   own DDS node: it subscribes to the node's outputs and calls its parameter services).
//!
//! # Interface
//!
//! | direction | topic (relative, so namespace and remaps apply) | type |
//! |---|---|---|
//! | in | `wrench` | `geometry_msgs/msg/WrenchStamped` (best-effort reader: matches reliable and best-effort writers) |
//! | in | `robot_description` | `std_msgs/msg/String` (reliable, transient_local, depth 1), if `use_robot_description` |
//! | out | `thrust_command` | `rov_thrust_allocator_msgs/msg/ThrustCommand` |
//! | out | `allocation_status` | `rov_thrust_allocator_msgs/msg/AllocationStatus` |
//! | out | `achieved_wrench` | `geometry_msgs/msg/WrenchStamped` |
//! | out | `/diagnostics` | `diagnostic_msgs/msg/DiagnosticArray`, 1 Hz |
//! | out | `thrusters/<name>/cmd_thrust` | `std_msgs/msg/Float64` (N), if `publish_thruster_topics` |
//!
//! Parameter services: `get_parameters`, `get_parameter_types`, `set_parameters`,
//! `set_parameters_atomically`, `list_parameters`, `describe_parameters` under the
//! node's name, so `ros2 param list/get/set/describe/dump` work.

pub mod args;
pub mod backlog;
pub mod clock;
pub mod dds_threads;
pub mod description;
pub mod entities;
pub mod error;
pub mod late_writers;
pub mod log;
pub mod monitor;
pub mod msgs;
pub mod names;
pub mod node;
pub mod pacer;
pub mod params;
pub mod participant;
pub mod reply_hold;
pub mod reply_limit;
pub mod sched;
pub mod security;
pub mod services;
pub mod supervisor;
pub mod vehicle;
pub mod writers;

use std::thread::JoinHandle;

pub use error::NodeError;

/// Where the node's DDS participant talks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Network {
    /// DDS domain (`ROS_DOMAIN_ID`).
    pub domain_id: u16,
    /// Advertise and use only the loopback interface
    /// (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`, or `ROS_LOCALHOST_ONLY=1`).
    pub localhost_only: bool,
}

impl Network {
    /// From `ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE` and `ROS_LOCALHOST_ONLY`.
    pub fn from_env() -> Result<Network, NodeError> {
        let var = |k: &str| std::env::var(k).ok();
        Ok(Network {
            domain_id: args::domain_id_from_env(var("ROS_DOMAIN_ID").as_deref())
                .map_err(NodeError::Environment)?,
            localhost_only: args::localhost_only_from_env(
                var("ROS_AUTOMATIC_DISCOVERY_RANGE").as_deref(),
                var("ROS_LOCALHOST_ONLY").as_deref(),
            )
            .map_err(NodeError::Environment)?,
        })
    }
}

/// Runs the node with the command line `args` (everything after the program name) until
/// SIGINT or SIGTERM, then commands zero thrust and returns `Ok`. The network comes from
/// the environment ([`Network::from_env`]), and so does SROS2 ([`security::resolve`]).
/// `Err` is a bad argument, parameter, file or name, a refusal to run as ROS's security
/// variables ask, or what DDS or the system refused; `main` prints it as `error: {e}` and
/// exits 2.
pub fn run(args: Vec<String>) -> Result<(), NodeError> {
    let network = Network::from_env()?;
    // Check the command line and files before installing handlers or touching DDS.
    let mut plan = node::plan(&args)?;
    plan.security = security::resolve(
        &security::SecurityEnv::from_env(),
        plan.args.enclave.as_deref(),
    )?;
    let (stop_tx, stop_rx) = smol::channel::bounded::<()>(1);
    let mut signals = signal_hook::iterator::Signals::new([
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGTERM,
    ])
    .map_err(|e| NodeError::system("install SIGINT/SIGTERM handlers", e))?;
    let signal_thread = std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            let mut pending = signals.forever();
            if pending.next().is_some() {
                let _ = stop_tx.send_blocking(());
            }
            // Further signals change nothing: the shutdown under way commands zero thrust and
            // exits 0. (Under `ros2 launch`, Ctrl-C delivers SIGINT twice: from the terminal's
            // process group and from launch.)
            pending.for_each(drop);
        })
        .map_err(|e| NodeError::system("start the signal thread", e))?;
    drop(signal_thread);
    node::run(plan, network, stop_rx, |_| {})
}

/// A node running in a thread of this process (for tests and embedding). Dropping the
/// handle stops the node as a signal would.
pub struct NodeHandle {
    stop: Option<smol::channel::Sender<()>>,
    thread: Option<JoinHandle<Result<(), NodeError>>>,
}

/// Starts the node in a thread on `network` (the environment is not read) and returns
/// once it is up, or with its start-up error (which `main` would print).
pub fn spawn(args: Vec<String>, network: Network) -> Result<NodeHandle, NodeError> {
    let plan = node::plan(&args)?;
    let (stop_tx, stop_rx) = smol::channel::bounded::<()>(1);
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let thread = std::thread::Builder::new()
        .name("thrust_allocator".into())
        .spawn(move || {
            node::run(plan, network, stop_rx, move |r| {
                let _ = ready_tx.send(r);
            })
        })
        .map_err(|e| NodeError::system("start the node thread", e))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(NodeHandle {
            stop: Some(stop_tx),
            thread: Some(thread),
        }),
        Ok(Err(e)) => {
            let _ = thread.join();
            Err(e)
        }
        Err(_) => Err(match thread.join() {
            Ok(Err(e)) => e,
            _ => NodeError::Thread("the node thread ended before it was up"),
        }),
    }
}

impl NodeHandle {
    /// Stops the node (zero thrust is published first) and waits for it.
    pub fn shutdown(mut self) -> Result<(), NodeError> {
        self.stop_and_join()
    }

    fn stop_and_join(&mut self) -> Result<(), NodeError> {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send_blocking(());
        }
        match self.thread.take() {
            Some(t) => t
                .join()
                .unwrap_or(Err(NodeError::Thread("the node thread panicked"))),
            None => Ok(()),
        }
    }
}

impl Drop for NodeHandle {
    fn drop(&mut self) {
        let _ = self.stop_and_join();
    }
}
