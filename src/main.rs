//! `thrust_allocator`: the ROS 2 node (no subcommand, or `--ros-args`), or the offline
//! `allocate` / `inspect` commands. Errors are printed once, as `error: …`, with exit code 2.

use std::process::ExitCode;

use clap::Parser;
use rov_thrust_allocator::cli::{self, Cli};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let offline = matches!(
        args.first().map(String::as_str),
        Some("allocate" | "inspect" | "help" | "--help" | "-h" | "--version" | "-V")
    );
    let result = if offline {
        match Cli::try_parse_from(std::iter::once("thrust_allocator".to_string()).chain(args)) {
            Ok(parsed) => cli::run(parsed),
            // clap prints usage errors as `error: …` (exit 2) and help/version (exit 0) itself.
            Err(e) => e.exit(),
        }
    } else {
        run_node(args)
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}

#[cfg(feature = "node")]
fn run_node(args: Vec<String>) -> Result<(), String> {
    rov_thrust_allocator::ros::run(args)
}

#[cfg(not(feature = "node"))]
fn run_node(args: Vec<String>) -> Result<(), String> {
    let _ = args;
    Err("this build has no ROS 2 node (built without the `node` feature); use `allocate` or `inspect`, or rebuild with default features".into())
}
