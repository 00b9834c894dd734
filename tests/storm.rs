//! A parameter storm: `set_parameters` at 200 requests/s, valid and invalid mixed, while
//! wrenches arrive at 1 kHz. Every published command must come from exactly one
//! configuration, the one its status names (`config_generation`), which is checked by
//! recomputing it offline with the library's allocator; no request may go unanswered (no
//! deadlock), and no wrench may go unanswered beyond the node's own `skipped_count`.
//!
//! It runs 10 s in the test suite; `ROV_STORM_SECS=30` runs the 30 s. Both tiers:
//! in-process node on loopback, or the binary on the vehicle across the two-host link.

#![cfg(feature = "node")]

#[allow(dead_code)] // the shared harness: this file uses part of it
mod support;

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use ros2_client::rcl_interfaces::{SetParametersRequest, SetParametersResponse};
use ros2_client::{Client, Parameter, ParameterValue};
use rov_thrust_allocator::params::{parse_params_yaml, ParamValue};
use rov_thrust_allocator::ros::msgs::*;
use rov_thrust_allocator::{Allocator, Config};
use support::{qos, start, unique_ns, Probe, DISCOVERY_TIMEOUT};

const FRAME: &str = "base_link_frd";
const SETS_PER_S: f64 = 200.0;
const WRENCHES_PER_S: f64 = 1000.0;
/// Requests in flight at once: fewer than the service reader's history (10), so none is
/// overwritten before the node reads it.
const WINDOW: usize = 4;
/// The parameter the valid sets toggle, and its two values: the two configurations.
const TOGGLED: &str = "thrusters.hfl.weight";
const WEIGHTS: [f64; 2] = [1.0, 4.0];
/// Offline and online runs of the same allocator on the same input agree to rounding.
const TOL_N: f64 = 1e-6;

fn stamp_now() -> Time {
    let d = SystemTime::now().duration_since(UNIX_EPOCH).expect("clock");
    Time {
        sec: d.as_secs() as i32,
        nanosec: d.subsec_nanos(),
    }
}

fn key(t: Time) -> (i32, u32) {
    (t.sec, t.nanosec)
}

fn demand(i: usize, stamp: Time) -> WrenchStamped {
    let a = i as f64 / 100.0;
    WrenchStamped {
        header: Header {
            stamp,
            frame_id: FRAME.into(),
        },
        wrench: Wrench::from_array(&[
            250.0 * a.sin(),
            100.0 * (1.3 * a).cos(),
            40.0,
            0.0,
            0.0,
            25.0 * (0.7 * a).sin(),
        ]),
    }
}

/// The allocator of params/ukwial.yaml with `TOGGLED` = `weight`.
fn allocator(weight: f64) -> Allocator {
    let text = std::fs::read_to_string(support::ukwial()).expect("read params/ukwial.yaml");
    let mut map = parse_params_yaml(&text, "thrust_allocator", "/").expect("ukwial params");
    map.insert(TOGGLED.into(), ParamValue::Double(weight));
    Allocator::new(&Config::from_params(&map).expect("config")).expect("allocator")
}

/// The request number `i` of the storm: odd ones are invalid, in four ways; even ones set
/// the other weight. `Some(weight)` when it is valid.
fn request(i: usize, valid_sent: usize) -> (Parameter, Option<f64>) {
    let p = |name: &str, value| Parameter {
        name: name.into(),
        value,
    };
    if i.is_multiple_of(2) {
        let w = WEIGHTS[(valid_sent + 1) % 2];
        return (p(TOGGLED, ParameterValue::Double(w)), Some(w));
    }
    let bad = match (i / 2) % 4 {
        0 => p(TOGGLED, ParameterValue::Double(-1.0)),
        1 => p("wrench_timeout", ParameterValue::String("fast".into())),
        2 => p("method", ParameterValue::String("bogus".into())),
        _ => p("thrusters.hfl.max_thrust", ParameterValue::Double(-500.0)),
    };
    (bad, None)
}

/// A request of the storm: the weight it sets when valid, and its answer (success, reason).
type Sent = (Option<f64>, Option<(bool, String)>);

fn set_request(param: Parameter) -> SetParametersRequest {
    SetParametersRequest {
        parameter: vec![param.into()],
    }
}

#[test]
fn a_parameter_storm_under_1_khz_wrenches_yields_only_whole_configurations() {
    let secs: f64 = std::env::var("ROV_STORM_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let ns = unique_ns("storm");
    let node = start(&ns, &["-p", "wrench_timeout:=0.5"]);
    let mut p = Probe::new(&ns, qos());
    p.command_for(
        &demand(0, stamp_now()),
        "no thrust_command before the storm",
    );
    let client: Client<SetParametersRequest, SetParametersResponse> =
        p.client("set_parameters", "SetParameters");
    let matched = smol::block_on(smol::future::or(
        async {
            client.wait_for_service(&p.node).await;
            true
        },
        async {
            smol::Timer::after(DISCOVERY_TIMEOUT).await;
            false
        },
    ));
    assert!(matched, "set_parameters never appeared");
    // Until the node has matched this client, replies are lost: ask (invalidly, so that
    // nothing changes) until one comes back.
    let warm = Instant::now();
    'warm: loop {
        assert!(
            warm.elapsed() < DISCOVERY_TIMEOUT,
            "set_parameters never answered"
        );
        let id = client
            .send_request(set_request(request(1, 0).0))
            .expect("send");
        let until = Instant::now() + Duration::from_millis(300);
        while Instant::now() < until {
            if let Ok(Some((rid, _))) = client.receive_response() {
                if rid == id {
                    break 'warm;
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    while client.receive_response().ok().flatten().is_some() {}
    let first = demand(1, stamp_now());
    let base = p.command_for(&first, "no thrust_command after the warm-up");
    let _ = base;
    let base_status = p.status_for(first.header.stamp, "no status after the warm-up");
    let g0 = base_status.config_generation;
    let skipped0 = base_status.skipped_count;

    // The storm.
    let from = Instant::now();
    let set_period = Duration::from_secs_f64(1.0 / SETS_PER_S);
    let wrench_period = Duration::from_secs_f64(1.0 / WRENCHES_PER_S);
    let (mut next_set, mut next_wrench) = (from, from);
    let mut sent: Vec<Time> = Vec::new();
    // Request number -> (valid weight, answer).
    let mut requests: Vec<Sent> = Vec::new();
    let mut in_flight: BTreeMap<ros2_client::RmwRequestId, usize> = BTreeMap::new();
    let mut valid_sent = 0;
    let mut window_full = 0u64;
    let pump_answers = |in_flight: &mut BTreeMap<_, usize>, requests: &mut Vec<Sent>| {
        while let Ok(Some((rid, resp))) = client.receive_response() {
            if let Some(i) = in_flight.remove(&rid) {
                let r = &resp.results[0];
                requests[i].1 = Some((r.successful, r.reason.clone()));
            }
        }
    };
    while from.elapsed().as_secs_f64() < secs {
        let now = Instant::now();
        if now >= next_wrench {
            let stamp = stamp_now();
            let _ = p.wrench.publish(demand(sent.len() + 2, stamp));
            sent.push(stamp);
            next_wrench += wrench_period;
        }
        if now >= next_set {
            if in_flight.len() < WINDOW {
                let (param, valid) = request(requests.len(), valid_sent);
                let id = client.send_request(set_request(param)).expect("send");
                in_flight.insert(id, requests.len());
                requests.push((valid, None));
                valid_sent += valid.is_some() as usize;
            } else {
                window_full += 1;
            }
            next_set += set_period;
        }
        pump_answers(&mut in_flight, &mut requests);
        p.pump();
        std::thread::sleep(Duration::from_micros(200));
    }
    let elapsed = from.elapsed().as_secs_f64();
    // Every request answered (no deadlock), and everything the node published received.
    let settle = Instant::now();
    while settle.elapsed() < Duration::from_secs(2) || !in_flight.is_empty() {
        assert!(
            settle.elapsed() < Duration::from_secs(10),
            "{} set_parameters requests unanswered 10 s after the storm: the node is stuck",
            in_flight.len()
        );
        pump_answers(&mut in_flight, &mut requests);
        p.pump();
        std::thread::sleep(Duration::from_millis(5));
    }

    // The answers: valid sets succeed, invalid ones are refused with a reason.
    let mut weights_by_generation: BTreeMap<u64, f64> = BTreeMap::new();
    weights_by_generation.insert(g0, WEIGHTS[0]);
    let mut generation = g0;
    for (i, (valid, answer)) in requests.iter().enumerate() {
        let (ok, reason) = answer.as_ref().expect("answered");
        match valid {
            Some(w) => {
                assert!(ok, "valid set #{i} ({TOGGLED} = {w}) refused: {reason}");
                generation += 1;
                weights_by_generation.insert(generation, *w);
            }
            None => assert!(
                !ok && !reason.is_empty(),
                "invalid set #{i} accepted or refused without a reason"
            ),
        }
    }

    // Every command since the storm began, paired with its status (same stamp, same order).
    let commands: Vec<ThrustCommand> = p.commands.since(from).cloned().collect();
    let statuses: Vec<AllocationStatus> = p
        .statuses
        .since(from)
        .filter(|s| s.status != AllocationStatus::STATUS_REJECTED_INPUT)
        .cloned()
        .collect();
    let mut by_stamp: BTreeMap<(i32, u32), Vec<&AllocationStatus>> = BTreeMap::new();
    for s in &statuses {
        by_stamp.entry(key(s.header.stamp)).or_default().push(s);
    }
    let mut used: BTreeMap<(i32, u32), usize> = BTreeMap::new();
    let mut offline = [allocator(WEIGHTS[0]), allocator(WEIGHTS[1])];
    let (mut checked, mut discriminating) = (0usize, 0usize);
    for c in &commands {
        let k = key(c.header.stamp);
        let n = used.entry(k).or_default();
        let status = by_stamp
            .get(&k)
            .and_then(|v| v.get(*n))
            .unwrap_or_else(|| panic!("no status for the command stamped {k:?} (#{n} of it)"));
        *n += 1;
        let w = *weights_by_generation.get(&status.config_generation).unwrap_or_else(|| {
            panic!(
                "status reports configuration generation {}, which no accepted set made ({g0}..={generation})",
                status.config_generation
            )
        });
        if status.status == AllocationStatus::STATUS_IDLE {
            continue;
        }
        let desired = status.desired.to_array();
        let mine = usize::from(w != WEIGHTS[0]);
        let expect = offline[mine]
            .allocate_wrench(&desired, None)
            .expect("offline allocation")
            .thrust
            .clone();
        let other = offline[1 - mine]
            .allocate_wrench(&desired, None)
            .expect("offline allocation")
            .thrust
            .clone();
        let matches = |t: &[f64]| t.iter().zip(&c.thrust).all(|(a, b)| (a - b).abs() <= TOL_N);
        assert!(
            matches(&expect),
            "command stamped {k:?} (generation {}, {TOGGLED} = {w}) is not that configuration's output: {:?} vs offline {expect:?} (the other configuration: {other:?})",
            status.config_generation,
            c.thrust
        );
        checked += 1;
        discriminating += usize::from(!matches(&other));
    }
    // Nothing lost beyond what the node counted as skipped.
    let answered: BTreeSet<(i32, u32)> = p
        .statuses
        .since(from)
        .map(|s| key(s.header.stamp))
        .collect();
    let unanswered = sent
        .iter()
        .filter(|t| !answered.contains(&key(**t)))
        .count() as u64;
    let last = p
        .statuses
        .got
        .last()
        .map(|(_, s)| s.clone())
        .expect("a status");
    let skipped = last.skipped_count - skipped0;
    // Statuses the node published that this probe's reader never got are not wrenches the
    // node lost: they are told apart by the gaps in the status writer's sequence numbers.
    let missed = p.statuses.missed;
    let accepted = generation - g0;
    eprintln!(
        "storm: {elapsed:.1} s: {} set_parameters sent ({:.0}/s; {window_full} slots skipped with {WINDOW} in flight), {accepted} accepted, {} refused; {} wrenches sent ({:.0}/s), {unanswered} unanswered, {skipped} counted skipped by the node, {missed} statuses missed by the probe (writer sequence gaps); {checked} commands recomputed offline, {discriminating} of them told the two configurations apart; final generation {}",
        requests.len(),
        requests.len() as f64 / elapsed,
        requests.len() as u64 - accepted,
        sent.len(),
        sent.len() as f64 / elapsed,
        last.config_generation
    );
    assert_eq!(
        last.config_generation, generation,
        "the node's generation does not count the accepted sets"
    );
    assert!(
        unanswered <= skipped + missed,
        "{unanswered} wrenches got no status, but the node counted only {skipped} skipped (and the probe missed {missed} statuses)"
    );
    // A node that falls behind acts on the newest wrench and counts the rest skipped (by
    // design); enough must still be allocated for the check to mean something.
    assert!(
        checked * 10 >= sent.len(),
        "only {checked} commands checked for {} wrenches",
        sent.len()
    );
    assert!(
        discriminating * 2 > checked,
        "the two configurations agree on most wrenches: the check would not see a mix"
    );
    assert!(
        accepted as f64 >= 0.25 * SETS_PER_S * elapsed,
        "only {accepted} sets accepted in {elapsed:.1} s"
    );
    node.shutdown().expect("clean shutdown");
}
