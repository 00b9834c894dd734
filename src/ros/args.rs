//! ROS 2 command-line arguments, parsed as rcl parses them.
//!
//! This is the "low" layer: it mirrors the command line literally and checks only
//! its syntax. Names are resolved in [`super::names`], parameter values are
//! validated by the core when the whole parameter map is built.
//!
//! Supported (all inside a `--ros-args` scope, which ends at `--` or at the end of
//! the command line; a later `--ros-args` opens a new scope):
//!
//! | argument | meaning |
//! |---|---|
//! | `-r`, `--remap` `[node:]from:=to` | topic remap; `__node:=name` renames the node, `__ns:=/ns` sets its namespace |
//! | `-p`, `--param` `[node:]name:=value` | parameter override; `value` is a YAML scalar or flow sequence, parsed by [`ParamValue::parse_cli`] |
//! | `--params-file FILE` | parameters file (repeatable; later files override earlier ones) |
//! | `--log-level LEVEL` or `--log-level logger:=LEVEL` | `debug`, `info`, `warn`, `error`, `fatal` (case-insensitive) |
//! | `--enable-rosout-logs`, `--disable-rosout-logs` | log to `/rosout` (default on) |
//! | `--enable-stdout-logs`, `--disable-stdout-logs` | log to the console, which is stderr (default on) |
//! | `-e`, `--enclave` ENCLAVE | the SROS2 enclave (`ROS_SECURITY_ENCLAVE_OVERRIDE` wins), see `security` |
//! | `--log-config-file`, `--log-file-name` VALUE | accepted and ignored |
//! | `--enable-external-lib-logs`, `--disable-external-lib-logs` | accepted and ignored |
//!
//! Anything outside a `--ros-args` scope is an error, because the node takes no
//! arguments of its own.

use std::path::PathBuf;

use thiserror::Error;

use super::log::{LogLevel, LogLevelRule};
use crate::params::ParamValue;

/// One `-r [node:]from:=to` rule.
#[derive(Clone, Debug, PartialEq)]
pub struct Remap {
    /// Node-name prefix: the rule applies only to the node of that name.
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// One `-p [node:]name:=value` override.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamOverride {
    /// Node-name prefix: the override applies only to the node of that name.
    pub node: Option<String>,
    pub name: String,
    pub value: ParamValue,
}

/// The ROS arguments of one command line, literally.
#[derive(Clone, Debug, PartialEq)]
pub struct RosArgs {
    /// Topic remaps, in command-line order (the first matching rule wins).
    pub remaps: Vec<Remap>,
    /// `__node:=` rules, in command-line order.
    pub node_name_rules: Vec<(Option<String>, String)>,
    /// `__ns:=` rules, in command-line order.
    pub namespace_rules: Vec<(Option<String>, String)>,
    pub params_files: Vec<PathBuf>,
    pub params: Vec<ParamOverride>,
    pub log_levels: Vec<LogLevelRule>,
    pub rosout_logs: bool,
    pub stdout_logs: bool,
    /// `--enclave` (the last one given): the SROS2 enclave, read by `security`.
    pub enclave: Option<String>,
}

impl Default for RosArgs {
    fn default() -> Self {
        RosArgs {
            remaps: Vec::new(),
            node_name_rules: Vec::new(),
            namespace_rules: Vec::new(),
            params_files: Vec::new(),
            params: Vec::new(),
            log_levels: Vec::new(),
            rosout_logs: true,
            stdout_logs: true,
            enclave: None,
        }
    }
}

/// A command line that is not valid ROS 2 argument syntax.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ArgError {
    #[error(
        "unexpected argument '{0}' (the node takes only ROS arguments; put them after --ros-args)"
    )]
    NotInRosScope(String),
    #[error("unknown ROS argument '{0}' (known: -r/--remap, -p/--param, --params-file, --log-level, --enable/--disable-rosout-logs, --enable/--disable-stdout-logs)")]
    Unknown(String),
    #[error("{0} needs a value: {1}")]
    MissingValue(String, &'static str),
    #[error("{flag} '{value}' is not of the form {form}")]
    BadRule {
        flag: String,
        value: String,
        form: &'static str,
    },
    #[error("-p '{rule}': {reason}")]
    BadParamValue { rule: String, reason: String },
    #[error("--log-level '{0}' is not a log level (use one of {names}, optionally as logger:=level)", names = LogLevel::NAMES)]
    BadLogLevel(String),
}

/// Parses the node's command line (everything after the program name).
pub fn parse(args: &[String]) -> Result<RosArgs, ArgError> {
    let mut out = RosArgs::default();
    let mut in_scope = false;
    let mut iter = args.iter();
    while let Some(arg) = iter.next() {
        let arg = arg.as_str();
        if arg == "--ros-args" {
            in_scope = true;
            continue;
        }
        if !in_scope {
            return Err(ArgError::NotInRosScope(arg.to_string()));
        }
        let mut value = |form: &'static str| {
            iter.next()
                .map(String::as_str)
                .ok_or_else(|| ArgError::MissingValue(arg.to_string(), form))
        };
        match arg {
            "--" => in_scope = false,
            "-r" | "--remap" => {
                let rule = value("[node:]from:=to")?;
                parse_remap(arg, rule, &mut out)?;
            }
            "-p" | "--param" => {
                let rule = value("[node:]name:=value")?;
                out.params.push(parse_param(arg, rule)?);
            }
            "--params-file" => {
                let file = value("a YAML parameters file")?;
                out.params_files.push(PathBuf::from(file));
            }
            "--log-level" => {
                let rule = value("a level (debug, info, warn, error, fatal) or logger:=level")?;
                out.log_levels.push(parse_log_level(rule)?);
            }
            "--enable-rosout-logs" => out.rosout_logs = true,
            "--disable-rosout-logs" => out.rosout_logs = false,
            "--enable-stdout-logs" => out.stdout_logs = true,
            "--disable-stdout-logs" => out.stdout_logs = false,
            "--enable-external-lib-logs" | "--disable-external-lib-logs" => {}
            "-e" | "--enclave" => {
                out.enclave = Some(value("an enclave name")?.to_string());
            }
            "--log-config-file" | "--log-file-name" => {
                value("a file name")?;
            }
            other => return Err(ArgError::Unknown(other.to_string())),
        }
    }
    Ok(out)
}

/// Splits `[node:]lhs:=rhs` into (node, lhs, rhs).
fn split_rule(rule: &str) -> Option<(Option<&str>, &str, &str)> {
    let (lhs, rhs) = rule.split_once(":=")?;
    let (node, lhs) = match lhs.split_once(':') {
        Some((node, lhs)) => (Some(node), lhs),
        None => (None, lhs),
    };
    if lhs.is_empty() || node == Some("") {
        return None;
    }
    Some((node, lhs, rhs))
}

fn parse_remap(flag: &str, rule: &str, out: &mut RosArgs) -> Result<(), ArgError> {
    let bad = || ArgError::BadRule {
        flag: flag.to_string(),
        value: rule.to_string(),
        form: "[node:]from:=to (or __node:=name, __ns:=/namespace)",
    };
    let (node, from, to) = split_rule(rule).ok_or_else(bad)?;
    if to.is_empty() {
        return Err(bad());
    }
    let node = node.map(str::to_string);
    match from {
        "__node" | "__name" => out.node_name_rules.push((node, to.to_string())),
        "__ns" => out.namespace_rules.push((node, to.to_string())),
        _ => out.remaps.push(Remap {
            node,
            from: from.to_string(),
            to: to.to_string(),
        }),
    }
    Ok(())
}

fn parse_param(flag: &str, rule: &str) -> Result<ParamOverride, ArgError> {
    let (node, name, text) = split_rule(rule).ok_or_else(|| ArgError::BadRule {
        flag: flag.to_string(),
        value: rule.to_string(),
        form: "[node:]name:=value",
    })?;
    // The core parses values exactly as it parses params-file YAML.
    let value = ParamValue::parse_cli(text).map_err(|reason| ArgError::BadParamValue {
        rule: rule.to_string(),
        reason,
    })?;
    Ok(ParamOverride {
        node: node.map(str::to_string),
        name: name.to_string(),
        value,
    })
}

fn parse_log_level(rule: &str) -> Result<LogLevelRule, ArgError> {
    let (logger, level) = match rule.split_once(":=") {
        Some((logger, level)) if !logger.is_empty() => (Some(logger.to_string()), level),
        Some(_) => return Err(ArgError::BadLogLevel(rule.to_string())),
        None => (None, rule),
    };
    let level = LogLevel::parse(level).ok_or_else(|| ArgError::BadLogLevel(rule.to_string()))?;
    Ok(LogLevelRule { logger, level })
}

/// `ROS_DOMAIN_ID` as rmw reads it: unset or empty means 0.
pub fn domain_id_from_env(value: Option<&str>) -> Result<u16, String> {
    /// Largest domain id whose RTPS ports fit in 16 bits (rmw's limit).
    const MAX_DOMAIN_ID: u16 = 232;
    let Some(text) = value.map(str::trim).filter(|t| !t.is_empty()) else {
        return Ok(0);
    };
    match text.parse::<u16>() {
        Ok(id) if id <= MAX_DOMAIN_ID => Ok(id),
        _ => Err(format!(
            "ROS_DOMAIN_ID '{text}' is not a domain id (an integer 0..={MAX_DOMAIN_ID})"
        )),
    }
}

/// Whether discovery stays on this host, from `ROS_AUTOMATIC_DISCOVERY_RANGE` (Jazzy and
/// later: `SUBNET` (default), `LOCALHOST`, `SYSTEM_DEFAULT`; `OFF` is not supported) or,
/// when that is unset, the older `ROS_LOCALHOST_ONLY=1`.
pub fn localhost_only_from_env(
    range: Option<&str>,
    localhost_only: Option<&str>,
) -> Result<bool, String> {
    match range.map(str::trim).filter(|r| !r.is_empty()) {
        Some(r) => match r.to_ascii_uppercase().as_str() {
            "LOCALHOST" => Ok(true),
            "SUBNET" | "SYSTEM_DEFAULT" => Ok(false),
            "OFF" => {
                Err("ROS_AUTOMATIC_DISCOVERY_RANGE=OFF is not supported by this node; use LOCALHOST or SUBNET".into())
            }
            _ => Err(format!(
                "ROS_AUTOMATIC_DISCOVERY_RANGE '{r}' is not one of SUBNET, LOCALHOST, SYSTEM_DEFAULT"
            )),
        },
        None => Ok(localhost_only.map(str::trim) == Some("1")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    fn ok(list: &[&str]) -> RosArgs {
        match parse(&args(list)) {
            Ok(a) => a,
            Err(e) => panic!("{list:?} should parse: {e}"),
        }
    }

    fn err(list: &[&str]) -> ArgError {
        match parse(&args(list)) {
            Ok(a) => panic!("{list:?} should fail, got {a:?}"),
            Err(e) => e,
        }
    }

    #[test]
    fn empty_command_line_gives_defaults() {
        assert_eq!(ok(&[]), RosArgs::default());
        assert_eq!(ok(&["--ros-args"]), RosArgs::default());
    }

    #[test]
    fn remaps_and_node_and_namespace_rules_are_separated() {
        let a = ok(&[
            "--ros-args",
            "-r",
            "wrench:=/cmd/wrench",
            "--remap",
            "thrust_allocator:thrust_command:=out",
            "-r",
            "__node:=alloc",
            "-r",
            "__ns:=/rov1",
        ]);
        assert_eq!(
            a.remaps,
            vec![
                Remap {
                    node: None,
                    from: "wrench".into(),
                    to: "/cmd/wrench".into()
                },
                Remap {
                    node: Some("thrust_allocator".into()),
                    from: "thrust_command".into(),
                    to: "out".into()
                },
            ]
        );
        assert_eq!(a.node_name_rules, vec![(None, "alloc".to_string())]);
        assert_eq!(a.namespace_rules, vec![(None, "/rov1".to_string())]);
    }

    #[test]
    fn params_are_parsed_as_yaml() {
        let a = ok(&[
            "--ros-args",
            "-p",
            "method:=qp",
            "-p",
            "wrench_timeout:=0.25",
            "-p",
            "n:=3",
            "-p",
            "flag:=true",
            "-p",
            "weights:=[1, 2.5]",
            "-p",
            "ints:=[1,2]",
            "-p",
            "names:=[a, b]",
            "-p",
            "quoted:='1'",
            "-p",
            "alloc:thrusters.hrr.enabled:=false",
            "-p",
            "empty:=[]",
        ]);
        let values: Vec<(Option<&str>, &str, &ParamValue)> = a
            .params
            .iter()
            .map(|p| (p.node.as_deref(), p.name.as_str(), &p.value))
            .collect();
        assert_eq!(
            values,
            vec![
                (None, "method", &ParamValue::String("qp".into())),
                (None, "wrench_timeout", &ParamValue::Double(0.25)),
                (None, "n", &ParamValue::Integer(3)),
                (None, "flag", &ParamValue::Bool(true)),
                (None, "weights", &ParamValue::DoubleArray(vec![1.0, 2.5])),
                (None, "ints", &ParamValue::IntegerArray(vec![1, 2])),
                (
                    None,
                    "names",
                    &ParamValue::StringArray(vec!["a".into(), "b".into()])
                ),
                (None, "quoted", &ParamValue::String("1".into())),
                (
                    Some("alloc"),
                    "thrusters.hrr.enabled",
                    &ParamValue::Bool(false)
                ),
                (None, "empty", &ParamValue::StringArray(vec![])),
            ]
        );
    }

    #[test]
    fn params_files_repeat_in_order() {
        let a = ok(&[
            "--ros-args",
            "--params-file",
            "a.yaml",
            "--params-file",
            "b.yaml",
        ]);
        assert_eq!(
            a.params_files,
            vec![PathBuf::from("a.yaml"), PathBuf::from("b.yaml")]
        );
    }

    #[test]
    fn log_levels_and_switches() {
        let a = ok(&[
            "--ros-args",
            "--log-level",
            "DEBUG",
            "--log-level",
            "rcl:=warn",
            "--disable-rosout-logs",
            "--disable-stdout-logs",
            "-e",
            "/enclave",
            "--enable-external-lib-logs",
        ]);
        assert_eq!(
            a.log_levels,
            vec![
                LogLevelRule {
                    logger: None,
                    level: LogLevel::Debug
                },
                LogLevelRule {
                    logger: Some("rcl".into()),
                    level: LogLevel::Warn
                },
            ]
        );
        assert!(!a.rosout_logs);
        assert!(!a.stdout_logs);
        assert_eq!(a.enclave.as_deref(), Some("/enclave"));
    }

    #[test]
    fn double_dash_ends_the_scope_and_ros_args_reopens_it() {
        let a = ok(&["--ros-args", "-p", "a:=1", "--", "--ros-args", "-p", "b:=2"]);
        assert_eq!(a.params.len(), 2);
        assert_eq!(
            err(&["--ros-args", "--", "-p", "b:=2"]),
            ArgError::NotInRosScope("-p".into())
        );
    }

    #[test]
    fn args_reject_arguments_outside_ros_scope() {
        assert_eq!(err(&["foo"]), ArgError::NotInRosScope("foo".into()));
    }

    #[test]
    fn args_reject_unknown_ros_flag() {
        assert_eq!(
            err(&["--ros-args", "--frobnicate"]),
            ArgError::Unknown("--frobnicate".into())
        );
    }

    #[test]
    fn args_reject_flag_without_value() {
        for flag in ["-p", "-r", "--params-file", "--log-level"] {
            let e = err(&["--ros-args", flag]);
            assert!(
                matches!(e, ArgError::MissingValue(ref f, _) if f == flag),
                "{flag}: {e}"
            );
        }
    }

    #[test]
    fn args_reject_param_without_assignment() {
        let e = err(&["--ros-args", "-p", "method=qp"]);
        assert!(matches!(e, ArgError::BadRule { .. }), "{e}");
        assert!(e.to_string().contains("method=qp"), "{e}");
    }

    #[test]
    fn args_reject_remap_without_target() {
        assert!(matches!(
            err(&["--ros-args", "-r", "wrench:="]),
            ArgError::BadRule { .. }
        ));
        assert!(matches!(
            err(&["--ros-args", "-r", ":=x"]),
            ArgError::BadRule { .. }
        ));
    }

    #[test]
    fn args_reject_mixed_type_sequence() {
        let e = err(&["--ros-args", "-p", "x:=[1, true]"]);
        assert!(matches!(e, ArgError::BadParamValue { .. }), "{e}");
        assert!(e.to_string().contains("x:=[1, true]"), "{e}");
    }

    #[test]
    fn args_reject_null_param_value() {
        let e = err(&["--ros-args", "-p", "x:="]);
        assert!(matches!(e, ArgError::BadParamValue { .. }), "{e}");
    }

    #[test]
    fn args_reject_unknown_log_level() {
        let e = err(&["--ros-args", "--log-level", "loud"]);
        assert_eq!(e, ArgError::BadLogLevel("loud".into()));
        assert!(e.to_string().contains("debug, info"), "{e}");
    }

    #[test]
    fn discovery_range_follows_ros_environment() {
        assert_eq!(localhost_only_from_env(None, None), Ok(false));
        assert_eq!(localhost_only_from_env(None, Some("1")), Ok(true));
        assert_eq!(localhost_only_from_env(Some("localhost"), None), Ok(true));
        assert_eq!(
            localhost_only_from_env(Some("SUBNET"), Some("1")),
            Ok(false),
            "the newer variable wins"
        );
        assert!(localhost_only_from_env(Some("OFF"), None)
            .unwrap_err()
            .contains("not supported"));
        assert!(localhost_only_from_env(Some("LAN"), None)
            .unwrap_err()
            .contains("'LAN'"));
    }

    #[test]
    fn domain_id_defaults_to_zero_and_rejects_garbage() {
        assert_eq!(domain_id_from_env(None), Ok(0));
        assert_eq!(domain_id_from_env(Some("")), Ok(0));
        assert_eq!(domain_id_from_env(Some("42")), Ok(42));
        assert!(domain_id_from_env(Some("233")).is_err());
        let e = domain_id_from_env(Some("abc")).unwrap_err();
        assert!(e.contains("ROS_DOMAIN_ID 'abc'"), "{e}");
    }
}
