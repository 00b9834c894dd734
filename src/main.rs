//! `thrust_allocator`: the ROS 2 node (no subcommand, or `--ros-args`), the offline
//! `allocate` / `inspect` / `plot` / `replay` / `docs` commands, or `monitor`, the live view of a
//! running node. Errors are printed once, as `error: …`, with exit code 2; a command that
//! could read only part of its input (a truncated bag) says so the same way, with exit code 1.

use std::fmt::Display;
use std::process::ExitCode;

use clap::Parser;
use rov_thrust_allocator::cli::{self, Cli, Command, Done, MonitorArgs};
use rov_thrust_allocator::params;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let offline = matches!(
        args.first().map(String::as_str),
        Some(
            "allocate"
                | "inspect"
                | "plot"
                | "replay"
                | "docs"
                | "monitor"
                | "help"
                | "--help"
                | "-h"
                | "--version"
                | "-V"
        )
    );
    if offline {
        match Cli::try_parse_from(std::iter::once("thrust_allocator".to_string()).chain(args)) {
            Ok(Cli {
                command: Command::Monitor(m),
            }) => exit(run_monitor(m)),
            Ok(parsed) => match cli::run(parsed) {
                Ok(Done::Partial(why)) => {
                    eprintln!("error: {why}");
                    ExitCode::from(1)
                }
                other => exit(other.map(|_| ())),
            },
            // clap prints usage errors as `error: …` (exit 2) and help/version (exit 0) itself.
            Err(e) => e.exit(),
        }
    } else {
        exit(run_node(args))
    }
}

/// Prints the error once, as one `error: …` line, and turns it into exit code 2.
fn exit(result: Result<(), impl Display>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line, whatever the message echoes from the input.
            eprintln!("error: {}", params::one_line(&e.to_string()));
            ExitCode::from(2)
        }
    }
}

#[cfg(feature = "node")]
fn run_node(args: Vec<String>) -> Result<(), rov_thrust_allocator::ros::NodeError> {
    rov_thrust_allocator::ros::run(args)
}

#[cfg(not(feature = "node"))]
fn run_node(args: Vec<String>) -> Result<(), &'static str> {
    let _ = args;
    Err("this build has no ROS 2 node (built without the `node` feature); use `allocate` or `inspect`, or rebuild with default features")
}

#[cfg(feature = "node")]
fn run_monitor(args: MonitorArgs) -> Result<(), rov_thrust_allocator::ros::monitor::MonitorError> {
    use rov_thrust_allocator::ros::monitor;
    monitor::run(monitor::Options {
        namespace: args.namespace,
        node_name: args.node_name,
        once: args.once,
        json: args.json,
        timeout_s: args.timeout,
    })
}

#[cfg(not(feature = "node"))]
fn run_monitor(args: MonitorArgs) -> Result<(), &'static str> {
    let _ = args;
    Err("this build has no ROS 2 monitor (built without the `node` feature); rebuild with default features")
}
