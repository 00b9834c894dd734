//! Configuration errors: each names the parameter, the value and the reason.

use std::fmt;
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::params::ParamsError;

/// A configuration that cannot be used, with the parameter, the value and the reason.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum ConfigError {
    #[error("{file}: cannot read: {reason}", file = file.display())]
    Io { file: PathBuf, reason: String },
    #[error("invalid YAML: {reason}")]
    Yaml { reason: String },
    #[error("no parameters for node {node}: expected a top-level `{tried}` section with `ros__parameters`")]
    NoSection { node: String, tried: String },
    #[error("missing parameter `{key}`: {hint}")]
    Missing { key: String, hint: String },
    #[error("unknown parameter `{key}`; valid parameters here are: {valid}")]
    Unknown { key: String, valid: String },
    #[error("{key} ({value}) must be {expected}, not {got}")]
    WrongType {
        key: String,
        value: String,
        expected: &'static str,
        got: &'static str,
    },
    #[error("{key} ({value}) {reason}")]
    Invalid {
        key: String,
        value: String,
        reason: String,
    },
    #[error("the enabled thrusters cannot control {dofs}: the configuration matrix has rank {rank} for {m} DOFs ({hint})")]
    Uncontrollable {
        dofs: String,
        rank: usize,
        m: usize,
        hint: String,
    },
    /// `use_robot_description` is true and no description has arrived (the node waits for it).
    #[error("waiting for robot_description")]
    NoDescription,
    #[error("{file}: {inner}", file = file.display())]
    InFile {
        file: PathBuf,
        inner: Box<ConfigError>,
    },
}

impl From<ParamsError> for ConfigError {
    fn from(e: ParamsError) -> ConfigError {
        match e {
            ParamsError::Io { file, reason } => ConfigError::Io { file, reason },
            ParamsError::Yaml { reason } => ConfigError::Yaml { reason },
            ParamsError::NoSection { node, tried } => ConfigError::NoSection { node, tried },
            ParamsError::Invalid { key, value, reason } => {
                ConfigError::Invalid { key, value, reason }
            }
            ParamsError::InFile { file, inner } => ConfigError::InFile {
                file,
                inner: Box::new((*inner).into()),
            },
        }
    }
}

impl ConfigError {
    pub(crate) fn in_file(path: &Path, e: ConfigError) -> ConfigError {
        ConfigError::InFile {
            file: path.to_path_buf(),
            inner: Box::new(e),
        }
    }

    pub(crate) fn invalid(
        key: impl Into<String>,
        value: impl fmt::Display,
        reason: impl Into<String>,
    ) -> ConfigError {
        ConfigError::Invalid {
            key: key.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// The parameter the error is about, if it is about one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Missing { key, .. }
            | ConfigError::Unknown { key, .. }
            | ConfigError::WrongType { key, .. }
            | ConfigError::Invalid { key, .. } => Some(key),
            ConfigError::InFile { inner, .. } => inner.key(),
            _ => None,
        }
    }

    /// The error without the file it came from.
    pub fn root(&self) -> &ConfigError {
        match self {
            ConfigError::InFile { inner, .. } => inner.root(),
            other => other,
        }
    }
}
