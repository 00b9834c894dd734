//! Shared helpers of the integration tests.
#![allow(
    dead_code,
    reason = "each test crate that includes this module uses only some of its helpers"
)]

use std::path::PathBuf;

use rov_thrust_allocator::config::{Config, Method};
use rov_thrust_allocator::params::{ParamMap, ParamValue};

pub fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// Loads a shipped params file as the node would (node name `thrust_allocator`, root ns).
pub fn load(path: &str) -> Config {
    Config::from_files(&[repo(path)], "thrust_allocator", "/")
        .unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The same file's parameters, to edit before validating.
pub fn params(path: &str) -> ParamMap {
    rov_thrust_allocator::params::load_param_files(&[repo(path)], "thrust_allocator", "/")
        .unwrap_or_else(|e| panic!("{path}: {e}"))
}

pub fn with_method(config: &Config, method: Method) -> Config {
    let mut c = config.clone();
    c.method = method;
    c
}

pub fn set(map: &mut ParamMap, key: &str, value: ParamValue) {
    map.insert(key.to_string(), value);
}

pub const ALL_METHODS: [Method; 5] = [
    Method::Qp,
    Method::Wls,
    Method::Pseudoinverse,
    Method::Svd,
    Method::Walsh,
];
