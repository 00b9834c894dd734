//! Why the node could not start or run: one error type for everything in `ros/` that fails
//! before or around the event loop. `main` prints it once, as `error: {e}`, and exits 2.

use std::fmt;
use std::path::PathBuf;

use thiserror::Error;

use crate::config::ConfigError;
use crate::params::{ParamValue, ParamsError};

use super::args::{ArgError, RosArgs};

/// An error of the node, with its user-facing message as `Display`.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum NodeError {
    /// The command line is not valid ROS 2 argument syntax.
    #[error(transparent)]
    Args(#[from] ArgError),
    /// A ROS environment variable (`ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE`, …).
    #[error("{0}")]
    Environment(String),
    /// A params file cannot be read or holds no parameters for this node.
    #[error(transparent)]
    Params(#[from] ParamsError),
    /// The start-up configuration is invalid; `origin` says where the offending value came
    /// from, when that is known.
    #[error("{}{error}", Prefix(.origin))]
    Config {
        origin: Option<Origin>,
        /// Boxed: the largest error by far, and `Result<_, NodeError>` is returned everywhere.
        error: Box<ConfigError>,
    },
    /// SROS2: the node cannot be secured as ROS's security variables ask (`security`).
    #[error("security: {0}")]
    Security(String),
    /// A node, namespace, topic or service name that ROS does not accept.
    #[error("{0}")]
    Name(String),
    /// DDS refused to create an entity.
    #[error("cannot create {what}: {reason}")]
    Dds { what: String, reason: String },
    /// The operating system refused a thread or the signal handlers.
    #[error("cannot {what}: {reason}")]
    System { what: &'static str, reason: String },
    /// RustDDS's threads ended while the node ran ([`super::dds_threads`]): it can neither
    /// receive nor publish any more.
    #[error(
        "DDS stopped: RustDDS's {} ended, so the node can neither receive wrenches nor publish \
         commands (RustDDS 0.15.1 ends them when their wait is interrupted, for example when \
         the process is stopped and continued: Ctrl-Z and fg, a debugger or strace attaching, \
         a paused container); the node exits for its supervisor to restart it (respawn, \
         systemd Restart=)",
        .0.join(" and ")
    )]
    DdsStopped(Vec<String>),
    /// The node's thread ended abnormally (an embedded node, [`super::spawn`]).
    #[error("{0}")]
    Thread(&'static str),
}

/// Where a start-up configuration value came from.
#[derive(Clone, Debug, PartialEq)]
pub enum Origin {
    /// A `-p name:=value` override on the command line.
    Override { name: String, value: ParamValue },
    /// The params file (when exactly one was given).
    File(PathBuf),
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::Override { name, value } => write!(f, "-p {name}:={value}"),
            Origin::File(path) => write!(f, "{}", path.display()),
        }
    }
}

/// `origin: ` or nothing.
struct Prefix<'a>(&'a Option<Origin>);

impl fmt::Display for Prefix<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(origin) => write!(f, "{origin}: "),
            None => Ok(()),
        }
    }
}

impl Origin {
    /// Where the value behind `e` came from: the last `-p` override of its parameter, or the
    /// params file when there is exactly one.
    pub fn of(e: &ConfigError, args: &RosArgs) -> Option<Origin> {
        if let Some(p) = e
            .key()
            .and_then(|k| args.params.iter().rev().find(|p| p.name == k))
        {
            return Some(Origin::Override {
                name: p.name.clone(),
                value: p.value.clone(),
            });
        }
        match args.params_files.as_slice() {
            [one] => Some(Origin::File(one.clone())),
            _ => None,
        }
    }
}

impl NodeError {
    /// A start-up configuration error, attributed to its origin in `args`.
    pub fn config(error: ConfigError, args: &RosArgs) -> NodeError {
        NodeError::Config {
            origin: Origin::of(&error, args),
            error: Box::new(error),
        }
    }

    /// A configuration error with no origin to name (e.g. the allocator's own refusal).
    pub fn unattributed(error: ConfigError) -> NodeError {
        NodeError::Config {
            origin: None,
            error: Box::new(error),
        }
    }

    pub fn dds(what: impl Into<String>, reason: impl fmt::Display) -> NodeError {
        NodeError::Dds {
            what: what.into(),
            reason: reason.to_string(),
        }
    }

    pub fn system(what: &'static str, reason: impl fmt::Display) -> NodeError {
        NodeError::System {
            what,
            reason: reason.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(argv: &[&str]) -> RosArgs {
        let argv: Vec<String> = argv.iter().map(|s| s.to_string()).collect();
        super::super::args::parse(&argv).unwrap()
    }

    fn invalid_timeout() -> ConfigError {
        ConfigError::Invalid {
            key: "wrench_timeout".into(),
            value: "-1".into(),
            reason: "must be > 0 s".into(),
        }
    }

    #[test]
    fn a_config_error_names_the_override_that_set_the_value() {
        let a = args(&[
            "--ros-args",
            "--params-file",
            "params/x.yaml",
            "-p",
            "wrench_timeout:=-1",
        ]);
        let e = NodeError::config(invalid_timeout(), &a);
        assert_eq!(
            e.to_string(),
            "-p wrench_timeout:=-1: wrench_timeout (-1) must be > 0 s"
        );
    }

    #[test]
    fn a_config_error_names_the_only_params_file() {
        let a = args(&["--ros-args", "--params-file", "params/x.yaml"]);
        let e = NodeError::config(invalid_timeout(), &a);
        assert_eq!(
            e.to_string(),
            "params/x.yaml: wrench_timeout (-1) must be > 0 s"
        );
    }

    #[test]
    fn a_config_error_with_two_params_files_names_neither() {
        let a = args(&[
            "--ros-args",
            "--params-file",
            "a.yaml",
            "--params-file",
            "b.yaml",
        ]);
        let e = NodeError::config(invalid_timeout(), &a);
        assert_eq!(e.to_string(), "wrench_timeout (-1) must be > 0 s");
    }

    #[test]
    fn dds_and_system_errors_say_what_could_not_be_made() {
        assert_eq!(
            NodeError::dds("a DDS participant in domain 7", "no interface").to_string(),
            "cannot create a DDS participant in domain 7: no interface"
        );
        assert_eq!(
            NodeError::system("start the node thread", "EAGAIN").to_string(),
            "cannot start the node thread: EAGAIN"
        );
    }
}
