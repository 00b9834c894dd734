//! The supervisor's input order and identity rules with synthetic time: stale (reordered)
//! wrenches, zero stamps, several publishers, configuration generations.

use super::tests::{ms, start, vehicle, wrench};
use super::*;
use crate::ros::msgs::DiagnosticStatus;

#[test]
fn a_wrench_stamped_before_the_last_allocated_one_is_counted_stale_and_not_allocated() {
    let (mut s, _, t0) = start();
    let first = s.on_wrench(&wrench(5, 300.0, 0.0, 0.0, "base_link"), 0, ms(t0, 1));
    let thrust = first.command.unwrap().thrust.clone();
    // Stamp 4.000000007 s < 5.000000007 s: reordered on the link.
    let out = s.on_wrench(&wrench(4, -300.0, 0.0, 0.0, "base_link"), 0, ms(t0, 2));
    assert!(
        out.command.is_none(),
        "a stale wrench must not be allocated"
    );
    let status = out.status.unwrap();
    assert_eq!(status.status, AllocationStatus::STATUS_REJECTED_INPUT);
    assert_eq!(status.stale_count, 1);
    assert_eq!(status.rejected_count, 0, "stale has its own counter");
    assert!(
        status.status_text.starts_with(
            "stale wrench: stamp 4.000000007 s is older than the last allocated 5.000000007 s"
        ),
        "{}",
        status.status_text
    );
    assert!(
        (status.desired.force.x - 300.0).abs() < 1e-12,
        "the standing output is described"
    );
    assert_eq!(s.stale_count(), 1);
    // The same stamp again (a republished wrench) and a later one are allocated.
    let again = s.on_wrench(&wrench(5, 300.0, 0.0, 0.0, "base_link"), 0, ms(t0, 3));
    assert_eq!(again.command.unwrap().thrust, thrust);
    let later = s.on_wrench(&wrench(6, -300.0, 0.0, 0.0, "base_link"), 0, ms(t0, 4));
    assert!(later.command.unwrap().thrust[0] < 0.0);
    let d = s.diagnostics(ms(t0, 1000), Time::default());
    let st = &d.status[0];
    assert_eq!(st.level, DiagnosticStatus::WARN, "{}", st.message);
    assert!(st.message.contains("1 stale wrench(es)"), "{}", st.message);
    let kv = |k: &str| st.values.iter().find(|v| v.key == k).unwrap().value.clone();
    assert_eq!(kv("stale_count"), "1");
}

#[test]
fn zero_stamps_are_never_stale_and_the_order_restarts_after_the_watchdog() {
    let (mut s, _, t0) = start();
    let mut zero = wrench(0, 100.0, 0.0, 0.0, "base_link");
    zero.header.stamp = Time::default();
    s.on_wrench(&wrench(5, 300.0, 0.0, 0.0, "base_link"), 0, ms(t0, 1));
    assert!(s.on_wrench(&zero, 0, ms(t0, 2)).command.is_some());
    // After a zero stamp, the reference is still 5 s.
    assert!(s
        .on_wrench(&wrench(4, 1.0, 0.0, 0.0, "base_link"), 0, ms(t0, 3))
        .command
        .is_none());
    // The watchdog trips (wrench_timeout 0.5 s): an earlier stamp starts a new stream.
    let tripped = s.on_tick(ms(t0, 600), Time::default());
    assert_eq!(
        tripped.status.unwrap().status,
        AllocationStatus::STATUS_WATCHDOG
    );
    assert!(s
        .on_wrench(&wrench(1, 1.0, 0.0, 0.0, "base_link"), 0, ms(t0, 700))
        .command
        .is_some());
    assert_eq!(s.stale_count(), 1);
}

#[test]
fn two_publishers_on_wrench_make_the_diagnostic_warn_with_their_count() {
    let (mut s, _, t0) = start();
    s.on_wrench(&wrench(1, 1.0, 0.0, 0.0, "base_link"), 0, ms(t0, 500));
    s.set_publishers(1);
    let d = s.diagnostics(ms(t0, 1000), Time::default());
    assert_eq!(
        d.status[0].level,
        DiagnosticStatus::OK,
        "{}",
        d.status[0].message
    );
    s.on_wrench(&wrench(2, 1.0, 0.0, 0.0, "base_link"), 0, ms(t0, 1500));
    s.set_publishers(2);
    let d = s.diagnostics(ms(t0, 2000), Time::default());
    let st = &d.status[0];
    assert_eq!(st.level, DiagnosticStatus::WARN);
    assert!(
        st.message
            .starts_with("2 publishers on the wrench topic (expected 1)"),
        "{}",
        st.message
    );
    assert!(st
        .values
        .iter()
        .any(|v| v.key == "wrench_publishers" && v.value == "2"));
}

#[test]
fn every_accepted_configuration_gets_the_next_generation() {
    let (mut s, first, t0) = start();
    assert_eq!(first.status.unwrap().config_generation, 0);
    s.on_wrench(&wrench(5, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 1));
    let out = s.reconfigure(vehicle(&[]), ms(t0, 2), Time::default());
    assert_eq!(out.status.unwrap().config_generation, 1);
    let out = s.on_wrench(&wrench(6, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 3));
    assert_eq!(out.status.unwrap().config_generation, 1);
}
