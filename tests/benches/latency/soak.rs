//! The soak: the node at 400 Hz for `LATENCY_SOAK_MINUTES` (default 30) with a parameter
//! change every [`PARAM_EVERY`], one table row per minute: VmRSS, p50/p99/max latency, drops,
//! and the parameter changes accepted. Not in CI (`cargo bench --bench latency -- --soak`).
//!
//! The change alternates `thrusters.hfl.weight` between 1.0 and 1.5 (a new weighting matrix:
//! the node rebuilds its allocator while wrenches keep coming). It is sent from a thread with
//! a participant of its own, so the 400 Hz schedule never waits for a service reply.

use std::fmt::Write as _;
use std::net::{IpAddr, Ipv4Addr};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{History, QosProfile};
use ros2_client::rcl_interfaces::{SetParametersRequest, SetParametersResponse};
use ros2_client::{
    Client, Context, Name, NodeName, NodeOptions, Parameter, ParameterValue, ServiceMapping,
    ServiceTypeName,
};

use crate::measure::{evaluate, run_rate, Tags};
use crate::phases::{self, Setup};
use crate::probe::Subject;
use crate::procs::rss_kb;
use crate::report::{fmt_us, mb};
use crate::DROP_AFTER;

/// Rate of the soak.
const RATE: f64 = 400.0;
/// One row per this.
const ROW: Duration = Duration::from_secs(60);
/// Interval between two parameter changes.
const PARAM_EVERY: Duration = Duration::from_secs(10);
/// The parameter changed, and the two values it alternates between.
const PARAM: &str = "thrusters.hfl.weight";
const VALUES: [f64; 2] = [1.5, 1.0];
/// Longest wait for a `set_parameters` reply (the request is not repeated: a lost one counts).
const REPLY_TIMEOUT: Duration = Duration::from_secs(5);

/// Parameter changes so far: sent, accepted (`successful`), and without a reply.
#[derive(Default)]
struct ParamCounts {
    sent: AtomicU64,
    accepted: AtomicU64,
    unanswered: AtomicU64,
}

/// Runs the soak and prints its table (rows as they come, so a long run shows progress).
pub fn run() -> Result<(), String> {
    phases::check_network()?;
    let minutes: u32 = match std::env::var("LATENCY_SOAK_MINUTES") {
        Ok(v) => v.parse().ok().filter(|&m| m > 0).ok_or(format!(
            "LATENCY_SOAK_MINUTES={v}: expected a whole number of minutes > 0"
        ))?,
        Err(_) => 30,
    };
    let setup = Setup::new()?;
    setup.counting_skips()?;
    let mut probe = setup.probe()?;
    let mut tags = Tags(1000);
    let (mut node, rss_start) = phases::start_node(&setup, &mut probe, &mut tags)?;
    println!(
        "soak: {minutes} min at {RATE} Hz, {PARAM} alternating {VALUES:?} every {} s; VmRSS at start {}",
        PARAM_EVERY.as_secs(),
        mb(rss_start)
    );

    let counts = Arc::new(ParamCounts::default());
    let stop = Arc::new(AtomicBool::new(false));
    let changer = {
        let (counts, stop, domain) = (counts.clone(), stop.clone(), setup.domain);
        thread::Builder::new()
            .name("soak-params".into())
            .spawn(move || change_parameters(domain, &counts, &stop))
            .map_err(|e| format!("soak: cannot start the parameter thread: {e}"))?
    };

    let mut table = String::new();
    let _ = writeln!(
        table,
        "| minute | sent | answered | p50 (µs) | p99 (µs) | max (µs) | drops | skipped | VmRSS | parameter changes accepted / sent | machine load (1 min) |"
    );
    let _ = writeln!(table, "|---|---|---|---|---|---|---|---|---|---|---|");
    print!("{table}");
    let mut total_drops = 0usize;
    let mut rss_rows = Vec::new();
    let t0 = Instant::now();
    for minute in 1..=minutes {
        let tag = tags.next();
        let before = probe.col.status;
        let (sent_before, accepted_before) = (
            counts.sent.load(Ordering::Relaxed),
            counts.accepted.load(Ordering::Relaxed),
        );
        let sends = run_rate(&mut probe, Subject::Node, tag, RATE, ROW, 0.5);
        probe.col.settle(*sends.last().unwrap() + DROP_AFTER);
        node.check_alive()?;
        let row = evaluate(&probe.col, Subject::Node, tag, &sends, "");
        probe.col.replies[Subject::Node.index()].clear();
        let skipped = match (before, probe.col.status) {
            (Some(b), Some(a)) => (a.0 - b.0).to_string(),
            _ => "-".into(),
        };
        let (rss, _) = rss_kb(node.pid())?;
        rss_rows.push(rss);
        total_drops += row.drops;
        let line = format!(
            "| {minute} | {} | {} | {} | {} | {} | {} | {skipped} | {} | {} / {} | {} |",
            row.sent,
            row.answered,
            fmt_us(row.p50),
            fmt_us(row.p99),
            fmt_us(row.max),
            row.drops,
            mb(rss),
            counts.accepted.load(Ordering::Relaxed) - accepted_before,
            counts.sent.load(Ordering::Relaxed) - sent_before,
            load_average(),
        );
        println!("{line}");
        let _ = writeln!(table, "{line}");
    }
    stop.store(true, Ordering::Relaxed);
    let _ = changer.join();
    let (_, hwm) = rss_kb(node.pid())?;
    phases::stop_node(node, &mut Vec::new());
    println!(
        "\nsoak done after {:.1} min: {total_drops} drops; VmRSS start {}, minute 1 {}, last minute {}, VmHWM {}; \
         parameter changes: {} sent, {} accepted, {} without a reply within {REPLY_TIMEOUT:?}; probe publish errors: {}",
        t0.elapsed().as_secs_f64() / 60.0,
        mb(rss_start),
        mb(rss_rows[0]),
        mb(*rss_rows.last().unwrap()),
        mb(hwm),
        counts.sent.load(Ordering::Relaxed),
        counts.accepted.load(Ordering::Relaxed),
        counts.unanswered.load(Ordering::Relaxed),
        probe.publish_errors,
    );
    println!("\nthe whole table again:\n{table}");
    Ok(())
}

/// The machine's 1-minute load average (`/proc/loadavg`), shared by everyone building on it.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "-".into())
}

fn qos() -> QosProfile {
    QosProfile::publisher_default().history(History::KeepLast { depth: 10 })
}

/// The parameter thread: its own participant and client; a change every `PARAM_EVERY`.
fn change_parameters(domain: u16, counts: &ParamCounts, stop: &AtomicBool) {
    let client = match param_client(domain) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("soak: {e}: no parameter changes");
            return;
        }
    };
    let (_context, _node, client) = client;
    let mut next = Instant::now() + PARAM_EVERY;
    let mut i = 0usize;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if now < next {
            thread::sleep((next - now).min(Duration::from_millis(200)));
            continue;
        }
        next += PARAM_EVERY;
        let req = SetParametersRequest {
            parameter: vec![Parameter {
                name: PARAM.into(),
                value: ParameterValue::Double(VALUES[i % 2]),
            }
            .into()],
        };
        i += 1;
        counts.sent.fetch_add(1, Ordering::Relaxed);
        let Ok(id) = client.send_request(req) else {
            counts.unanswered.fetch_add(1, Ordering::Relaxed);
            continue;
        };
        let deadline = Instant::now() + REPLY_TIMEOUT;
        let answer = loop {
            match client.receive_response() {
                Ok(Some((rid, resp))) if rid == id => break Some(resp),
                _ if Instant::now() >= deadline => break None,
                _ => thread::sleep(Duration::from_millis(5)),
            }
        };
        match answer {
            Some(SetParametersResponse { results }) => {
                if results.len() == 1 && results[0].successful {
                    counts.accepted.fetch_add(1, Ordering::Relaxed);
                } else {
                    eprintln!("soak: {PARAM} refused: {results:?}");
                }
            }
            None => {
                counts.unanswered.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

type ParamClient = (
    Context,
    ros2_client::Node,
    Client<SetParametersRequest, SetParametersResponse>,
);

fn param_client(domain: u16) -> Result<ParamClient, String> {
    let builder = DomainParticipantBuilder::new(domain)
        .with_only_networks([IpAddr::from(Ipv4Addr::LOCALHOST)]);
    let participant =
        rov_thrust_allocator::ros::dds_threads::with_signals_blocked(|| builder.build())
            .map_err(|e| format!("cannot create a DDS participant: {e}"))?;
    let context = Context::from_domain_participant(participant)
        .map_err(|e| format!("cannot create a ros2-client context: {e}"))?;
    let mut node = context
        .new_node(
            NodeName::new("/", &format!("soak_params_{}", std::process::id()))
                .map_err(|e| e.to_string())?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| format!("cannot create the parameter node: {e}"))?;
    let client = node
        .create_client(
            ServiceMapping::Enhanced,
            &Name::new("/thrust_allocator", "set_parameters").map_err(|e| e.to_string())?,
            &ServiceTypeName::new("rcl_interfaces", "SetParameters"),
            qos(),
            qos(),
        )
        .map_err(|e| format!("cannot create the set_parameters client: {e}"))?;
    Ok((context, node, client))
}
