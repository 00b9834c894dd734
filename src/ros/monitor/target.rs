//! The node the monitor watches (its names, validated) and what the monitor fails with.

use thiserror::Error;

use crate::ros::names::{normalize_namespace, validate_node_name};
use crate::ros::NodeError;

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
