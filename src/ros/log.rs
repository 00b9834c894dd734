//! Logging to the console (stderr, rcutils' format) and to `/rosout`, filtered by
//! `--log-level` and throttled per kind of message.

use std::collections::HashMap;
use std::io::Write;
use std::time::{Duration, Instant};

use ros2_client::builtin_interfaces::Time;
use ros2_client::ros2::LogLevel as RosLevel;
use ros2_client::rosout::RosoutRaw;
use ros2_client::NodeLoggingHandle;

/// Severity of a log message, ordered from least to most severe.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    Debug,
    Info,
    Warn,
    Error,
    Fatal,
}

impl LogLevel {
    /// The level names rcutils accepts, in the order they are documented.
    pub const NAMES: &'static str = "debug, info, warn, error, fatal";

    /// Parses a level name as rcutils does: case-insensitive; `unset` means the default (info).
    pub fn parse(text: &str) -> Option<LogLevel> {
        match text.to_ascii_lowercase().as_str() {
            "debug" => Some(LogLevel::Debug),
            "info" | "unset" => Some(LogLevel::Info),
            "warn" => Some(LogLevel::Warn),
            "error" => Some(LogLevel::Error),
            "fatal" => Some(LogLevel::Fatal),
            _ => None,
        }
    }

    /// Upper-case name as printed on the console (`[WARN]`).
    pub fn as_str(self) -> &'static str {
        match self {
            LogLevel::Debug => "DEBUG",
            LogLevel::Info => "INFO",
            LogLevel::Warn => "WARN",
            LogLevel::Error => "ERROR",
            LogLevel::Fatal => "FATAL",
        }
    }
}

/// `--log-level`, either for all loggers or for one named logger.
#[derive(Clone, Debug, PartialEq)]
pub struct LogLevelRule {
    pub logger: Option<String>,
    pub level: LogLevel,
}

pub struct Logger {
    name: String,
    level: LogLevel,
    console: bool,
    rosout: Option<NodeLoggingHandle>,
    last: HashMap<&'static str, Instant>,
}

impl Logger {
    /// The logger for `logger_name`, with the level from `--log-level` rules as rcl
    /// applies them: a rule naming our logger beats the default rule; among equals the
    /// last one wins.
    pub fn new(logger_name: &str, rules: &[LogLevelRule], console: bool) -> Logger {
        let named = rules
            .iter()
            .rev()
            .find(|r| r.logger.as_deref() == Some(logger_name));
        let default = rules.iter().rev().find(|r| r.logger.is_none());
        let level = named.or(default).map_or(LogLevel::Info, |r| r.level);
        Logger {
            name: logger_name.to_string(),
            level,
            console,
            rosout: None,
            last: HashMap::new(),
        }
    }

    /// Starts copying log lines to `/rosout` through `handle`.
    pub fn attach_rosout(&mut self, handle: NodeLoggingHandle) {
        self.rosout = Some(handle);
    }

    pub fn enabled(&self, level: LogLevel) -> bool {
        level >= self.level
    }

    pub fn log(&self, level: LogLevel, message: &str) {
        if !self.enabled(level) {
            return;
        }
        if self.console {
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap_or_default();
            let line = format!(
                "[{}] [{}.{:09}] [{}]: {message}\n",
                level.as_str(),
                now.as_secs(),
                now.subsec_nanos(),
                self.name
            );
            // A closed stderr must not stop the node.
            let _ = std::io::stderr().write_all(line.as_bytes());
        }
        if let Some(handle) = &self.rosout {
            let ros_level = match level {
                LogLevel::Debug => RosLevel::Debug,
                LogLevel::Info => RosLevel::Info,
                LogLevel::Warn => RosLevel::Warn,
                LogLevel::Error => RosLevel::Error,
                LogLevel::Fatal => RosLevel::Fatal,
            };
            handle.rosout_raw(
                Time::now(),
                ros_level,
                &self.name,
                message,
                file!(),
                "thrust_allocator",
                line!(),
            );
        }
    }

    /// Logs `message` unless a line with the same `key` was logged less than `period` ago.
    pub fn throttled(
        &mut self,
        key: &'static str,
        period: Duration,
        level: LogLevel,
        message: &str,
    ) {
        if !self.enabled(level) {
            return;
        }
        let now = Instant::now();
        if let Some(last) = self.last.get(key) {
            if now.saturating_duration_since(*last) < period {
                return;
            }
        }
        self.last.insert(key, now);
        self.log(level, message);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::args::parse;

    fn level(argv: &[&str]) -> LogLevel {
        let argv: Vec<String> = argv.iter().map(|s| s.to_string()).collect();
        let args = match parse(&argv) {
            Ok(a) => a,
            Err(e) => panic!("{e}"),
        };
        Logger::new("rov1.thrust_allocator", &args.log_levels, args.stdout_logs).level
    }

    #[test]
    fn log_level_defaults_to_info_and_named_rule_beats_default() {
        assert_eq!(level(&[]), LogLevel::Info);
        assert_eq!(
            level(&["--ros-args", "--log-level", "warn", "--log-level", "debug"]),
            LogLevel::Debug
        );
        assert_eq!(
            level(&[
                "--ros-args",
                "--log-level",
                "rov1.thrust_allocator:=error",
                "--log-level",
                "debug"
            ]),
            LogLevel::Error
        );
        assert_eq!(
            level(&["--ros-args", "--log-level", "other:=error"]),
            LogLevel::Info
        );
    }
}
