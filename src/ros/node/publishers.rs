//! The node's publishers, and how one allocation's outputs go out: in the order a controller
//! needs them.

use ros2_client::Publisher;

use super::super::entities::Shared;
use super::super::log::{LogLevel, Logger};
use super::super::msgs::{
    AllocationStatus, DiagnosticArray, Float64, ThrustCommand, WrenchStamped,
};
use super::super::supervisor::{Outputs, LOG_THROTTLE};

pub(super) struct Publishers {
    pub command: Publisher<Shared<ThrustCommand>>,
    pub status: Publisher<Shared<AllocationStatus>>,
    pub achieved: Publisher<Shared<WrenchStamped>>,
    pub diagnostics: Publisher<DiagnosticArray>,
    pub thrusters: Vec<Publisher<Float64>>,
}

impl Publishers {
    pub fn publish(&self, out: Outputs, log: &mut Logger) {
        for event in out.logs.iter() {
            let text = out.log_text(event);
            match event.throttle {
                Some(period) => log.throttled(event.key, period, event.level, text),
                None => log.log(event.level, text),
            }
        }
        if let Some(cmd) = out.command {
            for (p, f) in self.thrusters.iter().zip(&cmd.thrust) {
                report(
                    p.publish(Float64 { data: *f }),
                    "thrusters/<name>/cmd_thrust",
                    log,
                );
            }
            report(self.command.publish(Shared(cmd)), "thrust_command", log);
        }
        // Then what a controller watches (achieved_wrench), then the diagnostics (status):
        // RustDDS sends in this order, so each waits only behind the more urgent ones.
        if let Some(achieved) = out.achieved {
            report(
                self.achieved.publish(Shared(achieved)),
                "achieved_wrench",
                log,
            );
        }
        if let Some(status) = out.status {
            report(
                self.status.publish(Shared(status)),
                "allocation_status",
                log,
            );
        }
    }
}

pub(super) fn report<T, E: std::fmt::Display>(
    result: Result<T, E>,
    topic: &'static str,
    log: &mut Logger,
) {
    if let Err(e) = result {
        log.throttled(
            topic,
            LOG_THROTTLE,
            LogLevel::Warn,
            &format!("cannot publish {topic}: {e}"),
        );
    }
}
