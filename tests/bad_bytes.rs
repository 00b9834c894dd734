//! Malformed DDS input on the node's `wrench` topic and its RTPS ports, over real DDS.
//!
//! A raw RustDDS writer on `rt/<ns>/wrench` (type `geometry_msgs::msg::dds_::WrenchStamped_`)
//! sends bytes of our choosing under an encapsulation id of our choosing: truncated CDR, a
//! wrong encapsulation, a huge `frame_id` length, invalid UTF-8. Raw writers of other types
//! (`std_msgs/String`, and `PoseStamped` and `TwistStamped`, whose bytes decode as a
//! WrenchStamped) send on the same topic name. A raw UDP socket sends random and structured RTPS
//! datagrams to every participant's unicast and multicast ports, including DATA submessages
//! in the name of the matched raw writer (so they reach the node's wrench reader). After
//! each, a valid wrench must still be allocated (the paper's example, to 1e-3 N): no panic,
//! no stall. Samples the node can see are counted: `allocation_status` reports
//! `STATUS_REJECTED_INPUT`, "undecodable message (...)" or, for a writer of another type,
//! "not a wrench: from a writer of type ...", and `rejected_count` grows.
//!
//! Loopback tier only (`tests/ros2/netns.sh`): the node runs in this process. The tests take
//! one lock, so that the datagrams of one test never reach another's node.

#![cfg(feature = "node")]

#[allow(
    dead_code,
    reason = "the harness serves several test crates; this one uses part of it"
)]
mod support;

use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config as ProptestConfig, RngAlgorithm, TestRng, TestRunner};
use ros2_client::dds::rustdds::{
    self, bytes::Bytes, no_key, policy, DomainParticipant, DomainParticipantBuilder,
    QosPolicyBuilder, RTPSEntity, RepresentationIdentifier, TopicKind,
};
use rov_thrust_allocator::ros::msgs::*;
use support::{close, domain_id, qos, start, unique_ns, wrench, Probe, DISCOVERY_TIMEOUT};

/// Paper example 1 (Garus): τ = [X 300 N, Y −50 N, N 10 N·m] on params/ukwial.yaml.
const PAPER_THRUST: [f64; 5] = [67.471, 103.957, -119.018, -52.411, 0.0];
const PAPER_TOL_N: f64 = 1e-3;
const UKWIAL_FRAME: &str = "base_link_frd";

/// Interval at which a malformed sample is sent again until the node reports it.
const RESEND: Duration = Duration::from_millis(50);

/// One test at a time (see the module doc).
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

// ------------------------------------------------------------------------- the raw writer

/// Bytes that are sent as they are: the serialized payload after the encapsulation header.
#[derive(Debug)]
struct Raw(Vec<u8>);

/// Writes [`Raw`] bytes under the encapsulation id `[B0, B1]` (CDR_LE is `[0, 1]`).
struct RawAdapter<const B0: u8, const B1: u8>;

impl<const B0: u8, const B1: u8> no_key::SerializerAdapter<Raw> for RawAdapter<B0, B1> {
    type Error = std::io::Error;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::from_bytes(&[B0, B1]).expect("two bytes")
    }
    fn to_bytes(value: &Raw) -> Result<Bytes, std::io::Error> {
        Ok(Bytes::from(value.0.clone()))
    }
}

type CdrLe = RawAdapter<0x00, 0x01>;
type CdrBe = RawAdapter<0x00, 0x00>;
type PlCdrLe = RawAdapter<0x00, 0x03>;
type Unknown = RawAdapter<0x12, 0x34>;

/// A participant of our own, on loopback, in the run's domain.
fn raw_participant() -> DomainParticipant {
    let builder = DomainParticipantBuilder::new(domain_id())
        .with_only_networks([IpAddr::from(Ipv4Addr::LOCALHOST)]);
    rov_thrust_allocator::ros::dds_threads::with_signals_blocked(|| builder.build())
        .expect("raw DDS participant")
}

fn raw_qos() -> rustdds::QosPolicies {
    QosPolicyBuilder::new()
        .reliability(policy::Reliability::Reliable {
            max_blocking_time: rustdds::Duration::ZERO,
        })
        .durability(policy::Durability::Volatile)
        .history(policy::History::KeepLast { depth: 10 })
        .build()
}

/// A writer of raw bytes under `SA`'s encapsulation on `topic` (a DDS name, `rt/...`).
fn raw_writer<SA: no_key::SerializerAdapter<Raw>>(
    dp: &DomainParticipant,
    topic: &str,
    type_name: &str,
) -> no_key::DataWriter<Raw, SA> {
    let t = dp
        .create_topic(
            topic.to_string(),
            type_name.to_string(),
            &raw_qos(),
            TopicKind::NoKey,
        )
        .expect("raw topic");
    dp.create_publisher(&raw_qos())
        .expect("raw publisher")
        .create_datawriter_no_key::<Raw, SA>(&t, Some(raw_qos()))
        .expect("raw writer")
}

const WRENCH_TYPE: &str = "geometry_msgs::msg::dds_::WrenchStamped_";

fn wrench_topic(ns: &str) -> String {
    format!("rt/{ns}/wrench")
}

/// `geometry_msgs/WrenchStamped` as little-endian CDR (after the encapsulation header), by
/// hand: stamp (i32, u32), frame_id (u32 length with the NUL, bytes, NUL), padding to 8,
/// six f64.
fn wrench_cdr(sec: i32, frame: &[u8], frame_len: u32, w: [f64; 6]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(sec.to_le_bytes());
    b.extend(123_456_789u32.to_le_bytes());
    b.extend(frame_len.to_le_bytes());
    b.extend(frame);
    b.push(0);
    while b.len() % 8 != 0 {
        b.push(0);
    }
    for x in w {
        b.extend(x.to_le_bytes());
    }
    b
}

fn paper_cdr(sec: i32) -> Vec<u8> {
    let frame = UKWIAL_FRAME.as_bytes();
    wrench_cdr(
        sec,
        frame,
        frame.len() as u32 + 1,
        [300.0, -50.0, 0.0, 0.0, 0.0, 10.0],
    )
}

// ------------------------------------------------------------------------------- the probe

/// The latest `rejected_count` the node reported (0 before any status).
fn rejected_so_far(p: &Probe) -> u64 {
    p.statuses.got.last().map_or(0, |(_, s)| s.rejected_count)
}

/// Sends with `send` every [`RESEND`] until the node reports an undecodable sample (a
/// rejected status whose text says so, with `rejected_count` above `before`).
fn until_counted(p: &mut Probe, what: &str, send: impl FnMut()) -> AllocationStatus {
    until_rejected(p, what, "undecodable message (", send)
}

/// Sends with `send` every [`RESEND`] until the node reports a rejected sample whose status
/// text contains `text`, with `rejected_count` above what it was before.
fn until_rejected(
    p: &mut Probe,
    what: &str,
    text: &str,
    mut send: impl FnMut(),
) -> AllocationStatus {
    let before = rejected_so_far(p);
    let t0 = Instant::now();
    let deadline = t0 + DISCOVERY_TIMEOUT;
    let mut next = t0;
    loop {
        if Instant::now() >= next {
            send();
            next = Instant::now() + RESEND;
        }
        p.pump();
        if let Some(s) = p.statuses.since(t0).find(|s| {
            s.status == AllocationStatus::STATUS_REJECTED_INPUT
                && s.status_text.contains(text)
                && s.rejected_count > before
        }) {
            return s.clone();
        }
        assert!(
            Instant::now() < deadline,
            "{what}: no rejected allocation_status saying `{text}` within {DISCOVERY_TIMEOUT:?} (last status: {:?})",
            p.statuses.got.last().map(|(_, s)| (s.status, s.status_text.clone(), s.rejected_count))
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A valid wrench after the bad input is still allocated: the paper's example.
fn still_allocates(p: &mut Probe, sec: i32, after: &str) {
    let msg = wrench(sec, [300.0, -50.0, 0.0, 0.0, 0.0, 10.0], UKWIAL_FRAME);
    let cmd = p.command_for(
        &msg,
        &format!("after {after}: no thrust_command for a valid wrench"),
    );
    assert!(
        close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N),
        "after {after}: thrust {:?}, paper {PAPER_THRUST:?}",
        cmd.thrust
    );
}

/// A node in its own namespace, a probe, and one valid wrench allocated (so discovery is
/// done).
fn node_and_probe(test: &str) -> (String, support::NodeUnderTest, Probe) {
    let ns = unique_ns(test);
    let node = start(&ns, &[]);
    let mut p = Probe::new(&ns, qos());
    still_allocates(&mut p, 1, "start-up");
    (ns, node, p)
}

// ----------------------------------------------------------------------- malformed samples

#[test]
fn truncated_cdr_is_counted_and_later_wrenches_are_allocated() {
    let _one = one_at_a_time();
    let (ns, node, mut p) = node_and_probe("truncated");
    let dp = raw_participant();
    let w = raw_writer::<CdrLe>(&dp, &wrench_topic(&ns), WRENCH_TYPE);
    let full = paper_cdr(10);
    // Inside the stamp, inside the frame_id length, inside the frame_id, inside the first
    // f64, one f64 short (4 bytes: a payload is padded to a multiple of 4 on the wire, so a
    // sample cut by 1 to 3 bytes arrives zero-filled and decodes).
    for (i, len) in [0, 3, 7, 11, 20, 35, full.len() - 4, full.len() - 5]
        .into_iter()
        .enumerate()
    {
        let s = until_counted(&mut p, &format!("CDR cut to {len} bytes"), || {
            w.write(Raw(full[..len].to_vec()), None).expect("write");
        });
        assert!(s.status_text.contains("deserialize"), "{}", s.status_text);
        still_allocates(&mut p, 100 + i as i32, &format!("CDR cut to {len} bytes"));
    }
    node.shutdown().expect("clean shutdown");
}

#[test]
fn a_wrong_encapsulation_is_counted_and_later_wrenches_are_allocated() {
    let _one = one_at_a_time();
    let (ns, node, mut p) = node_and_probe("encapsulation");
    let dp = raw_participant();
    let topic = wrench_topic(&ns);
    // A valid little-endian wrench under an id no CDR reader knows, under PL_CDR_LE (a
    // parameter list, which a plain message is not), and under CDR_BE (read big-endian,
    // the frame_id length is 14 << 24: past the end).
    let unknown = raw_writer::<Unknown>(&dp, &topic, WRENCH_TYPE);
    let s = until_counted(&mut p, "encapsulation 0x1234", || {
        unknown.write(Raw(paper_cdr(20)), None).expect("write");
    });
    assert!(
        s.status_text.contains("Unknown representation id"),
        "{}",
        s.status_text
    );
    still_allocates(&mut p, 200, "encapsulation 0x1234");

    // PL_CDR_LE: RustDDS's CDR reader accepts it and reads the bytes as plain CDR, so a
    // valid wrench under it is allocated (observed, and asserted, here).
    let pl = raw_writer::<PlCdrLe>(&dp, &topic, WRENCH_TYPE);
    let stamp = Time {
        sec: 21,
        nanosec: 123_456_789,
    };
    let t0 = Instant::now();
    let cmd = loop {
        pl.write(Raw(paper_cdr(21)), None).expect("write");
        p.pump();
        if let Some(c) = p.commands.latest(stamp) {
            break c;
        }
        assert!(
            t0.elapsed() < DISCOVERY_TIMEOUT,
            "a valid wrench under PL_CDR_LE was neither allocated nor counted"
        );
        std::thread::sleep(RESEND);
    };
    assert!(
        close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N),
        "{:?}",
        cmd.thrust
    );

    let be = raw_writer::<CdrBe>(&dp, &topic, WRENCH_TYPE);
    until_counted(&mut p, "little-endian bytes as CDR_BE", || {
        be.write(Raw(paper_cdr(22)), None).expect("write");
    });
    still_allocates(&mut p, 202, "little-endian bytes as CDR_BE");
    node.shutdown().expect("clean shutdown");
}

#[test]
fn a_huge_frame_id_length_or_bad_utf8_is_counted_and_later_wrenches_are_allocated() {
    let _one = one_at_a_time();
    let (ns, node, mut p) = node_and_probe("frame_id");
    let dp = raw_participant();
    let w = raw_writer::<CdrLe>(&dp, &wrench_topic(&ns), WRENCH_TYPE);
    let frame = UKWIAL_FRAME.as_bytes();
    let wr = [300.0, -50.0, 0.0, 0.0, 0.0, 10.0];
    let cases: Vec<(String, Vec<u8>)> = vec![
        (
            "frame_id length u32::MAX".into(),
            wrench_cdr(30, frame, u32::MAX, wr),
        ),
        (
            "frame_id length 2^31".into(),
            wrench_cdr(31, frame, 1 << 31, wr),
        ),
        (
            "frame_id length 1 MiB".into(),
            wrench_cdr(32, frame, 1 << 20, wr),
        ),
        (
            "frame_id of invalid UTF-8".into(),
            wrench_cdr(33, &[0xff, 0xfe, 0xc0, 0x80], 5, wr),
        ),
    ];
    for (i, (what, bytes)) in cases.into_iter().enumerate() {
        until_counted(&mut p, &what, || {
            w.write(Raw(bytes.clone()), None).expect("write");
        });
        still_allocates(&mut p, 300 + i as i32, &what);
    }
    node.shutdown().expect("clean shutdown");
}

/// Another type on the wrench topic's name: RustDDS 0.15.1 matches writers and readers by
/// topic name (the type name is compared only for topic "inconsistency"), so the node's
/// reader takes the samples. A `std_msgs/String` does not decode as a WrenchStamped: it is
/// counted (a type whose CDR decodes as a WrenchStamped is refused by its writer's type: see
/// the tests below).
#[test]
fn another_type_on_the_topic_name_is_counted_and_later_wrenches_are_allocated() {
    let _one = one_at_a_time();
    let (ns, node, mut p) = node_and_probe("wrong_type");
    let dp = raw_participant();
    let w = raw_writer::<CdrLe>(&dp, &wrench_topic(&ns), "std_msgs::msg::dds_::String_");
    let mut hello = 6u32.to_le_bytes().to_vec();
    hello.extend(b"hello\0");
    until_counted(&mut p, "a std_msgs/String on the wrench topic", || {
        w.write(Raw(hello.clone()), None).expect("write");
    });
    still_allocates(&mut p, 400, "a std_msgs/String on the wrench topic");
    node.shutdown().expect("clean shutdown");
}

/// Samples from a writer of `type_name` whose bytes decode as the paper's wrench (stamp
/// `sec`) are refused by the writer's type, never allocated, and counted as rejected with a
/// status naming the type; a wrench writer of the same participant, and the probe's, are
/// still allocated afterwards.
fn a_writer_of_another_type_is_refused(test: &str, type_name: &str, bytes: Vec<u8>, sec: i32) {
    let (ns, node, mut p) = node_and_probe(test);
    let dp = raw_participant();
    let w = raw_writer::<CdrLe>(&dp, &wrench_topic(&ns), type_name);
    let before = rejected_so_far(&p);
    let mut sent = 0u64;
    let s = until_rejected(&mut p, type_name, type_name, || {
        w.write(Raw(bytes.clone()), None).expect("write");
        sent += 1;
    });
    assert_eq!(
        s.status_text,
        format!(
            "rejected wrench: not a wrench: from a writer of type {type_name}, not {WRENCH_TYPE}; previous command stands"
        )
    );
    // Keep sending, matched now: the samples are counted one by one (at most once each:
    // never more rejections than samples sent), none allocated.
    let t0 = Instant::now();
    while rejected_so_far(&p) - before < 21 {
        assert!(
            t0.elapsed() < DISCOVERY_TIMEOUT,
            "{} rejected for the {sent} samples of the {type_name} writer within {DISCOVERY_TIMEOUT:?}",
            rejected_so_far(&p) - before
        );
        w.write(Raw(bytes.clone()), None).expect("write");
        sent += 1;
        std::thread::sleep(Duration::from_millis(10));
        p.pump();
    }
    // The same bytes (a later stamp) from a WrenchStamped writer of the same participant are
    // allocated: the verdict is per writer.
    let wrench_w = raw_writer::<CdrLe>(&dp, &wrench_topic(&ns), WRENCH_TYPE);
    let stamp = Time {
        sec: sec + 1,
        nanosec: 123_456_789,
    };
    let mut as_wrench = bytes.clone();
    as_wrench[..4].copy_from_slice(&(sec + 1).to_le_bytes());
    let t0 = Instant::now();
    let cmd = loop {
        wrench_w.write(Raw(as_wrench.clone()), None).expect("write");
        p.pump();
        if let Some(c) = p.commands.latest(stamp) {
            break c;
        }
        assert!(
            t0.elapsed() < DISCOVERY_TIMEOUT,
            "the same bytes from a {WRENCH_TYPE} writer were not allocated"
        );
        std::thread::sleep(RESEND);
    };
    assert!(
        close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N),
        "{:?}",
        cmd.thrust
    );
    let refused_stamp = Time {
        sec,
        nanosec: 123_456_789,
    };
    assert!(
        p.commands.latest(refused_stamp).is_none(),
        "a sample of a {type_name} writer was allocated"
    );
    let rejected = rejected_so_far(&p) - before;
    assert!(
        rejected <= sent,
        "{rejected} rejected for {sent} samples sent by the {type_name} writer"
    );
    // Both writers were known to discovery from their first sample on (RustDDS stores a
    // writer before it matches it): no sample was refused as from an unknown writer.
    assert!(
        !p.statuses
            .got
            .iter()
            .any(|(_, s)| s.status_text.contains("discovery does not know")),
        "a sample was refused as from a writer discovery does not know"
    );
    still_allocates(&mut p, sec + 2, &format!("a {type_name} writer"));
    node.shutdown().expect("clean shutdown");
}

/// A `geometry_msgs/PoseStamped` (a header and 7 f64) on the wrench topic's name: RustDDS
/// matches it, and its bytes decode as a WrenchStamped (the header and the first 6 f64; CDR
/// ignores the trailing bytes); the node refuses it by the type its writer announced.
#[test]
fn a_pose_stamped_writer_on_the_topic_name_is_refused_and_later_wrenches_are_allocated() {
    let _one = one_at_a_time();
    // position (300, -50, 0), orientation (0, 0, 10, 1): as a wrench, the paper's example.
    let mut pose = paper_cdr(450);
    pose.extend(1.0f64.to_le_bytes());
    a_writer_of_another_type_is_refused(
        "pose_type",
        "geometry_msgs::msg::dds_::PoseStamped_",
        pose,
        450,
    );
}

/// A `geometry_msgs/TwistStamped` (a header and 6 f64) has the very layout of a
/// WrenchStamped: refused by its writer's type.
#[test]
fn a_twist_stamped_writer_on_the_topic_name_is_refused_and_later_wrenches_are_allocated() {
    let _one = one_at_a_time();
    a_writer_of_another_type_is_refused(
        "twist_type",
        "geometry_msgs::msg::dds_::TwistStamped_",
        paper_cdr(460),
        460,
    );
}

/// Random payloads under CDR_LE from a matched writer: each one is allocated (if it decodes
/// to a finite wrench in the body frame), rejected or counted; never a panic or a stall.
#[test]
fn random_payloads_never_stop_the_node() {
    let _one = one_at_a_time();
    let (ns, node, mut p) = node_and_probe("random_payload");
    let dp = raw_participant();
    let w = raw_writer::<CdrLe>(&dp, &wrench_topic(&ns), WRENCH_TYPE);
    let mut runner = TestRunner::new_with_rng(
        ProptestConfig::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    );
    let payload = prop_oneof![
        prop::collection::vec(any::<u8>(), 0..200),
        // A valid wrench with a few bytes flipped.
        (prop::collection::vec((0..72usize, any::<u8>()), 1..6)).prop_map(|flips| {
            let mut b = paper_cdr(50);
            for (i, x) in flips {
                let n = b.len();
                b[i % n] ^= x;
            }
            b
        }),
    ];
    // Match the raw writer first: a sample from it is counted.
    until_counted(&mut p, "a truncated sample from the raw writer", || {
        w.write(Raw(vec![1, 2, 3]), None).expect("write");
    });
    let before = rejected_so_far(&p);
    for _ in 0..2000 {
        let bytes = payload.new_tree(&mut runner).expect("a payload").current();
        w.write(Raw(bytes), None).expect("write");
        p.pump();
    }
    still_allocates(&mut p, 500, "2000 random payloads");
    assert!(
        rejected_so_far(&p) > before,
        "none of 2000 random payloads was counted as rejected"
    );
    node.shutdown().expect("clean shutdown");
}

// ------------------------------------------------------------------------- raw datagrams

/// RTPS ports of domain `d` (RTPS 2.3 §9.6.1.1, PB 7400, DG 250, PG 2, d0 0, d1 10, d2 1,
/// d3 11) for participant ids 0..10: (discovery multicast, user multicast, [discovery and
/// user unicast ...]).
fn rtps_ports(d: u16) -> (u16, u16, Vec<u16>) {
    let base = 7400 + 250 * d;
    let unicast = (0..10u16)
        .flat_map(|pid| [base + 10 + 2 * pid, base + 11 + 2 * pid])
        .collect();
    (base, base + 1, unicast)
}

/// An RTPS message header: "RTPS", version 2.3, a vendor id, the GUID prefix.
fn rtps_header(prefix: &[u8; 12]) -> Vec<u8> {
    let mut b = b"RTPS".to_vec();
    b.extend([2, 3, 0x01, 0x12]);
    b.extend(prefix);
    b
}

/// One submessage: id, flags (bit 0 = little endian), length, body.
fn submessage(id: u8, flags: u8, body: &[u8]) -> Vec<u8> {
    let mut b = vec![id, flags];
    b.extend((body.len() as u16).to_le_bytes());
    b.extend(body);
    b
}

/// A DATA submessage (0x15) from `writer` (entity id) to any reader, sequence number `sn`,
/// with `payload` (encapsulation header included).
fn data_submessage(writer: [u8; 4], sn: u64, payload: &[u8]) -> Vec<u8> {
    let mut body = Vec::new();
    body.extend(0u16.to_le_bytes()); // extra flags
    body.extend(16u16.to_le_bytes()); // octets to inline QoS
    body.extend([0, 0, 0, 0]); // reader: ENTITYID_UNKNOWN
    body.extend(writer);
    body.extend(((sn >> 32) as i32).to_le_bytes());
    body.extend((sn as u32).to_le_bytes());
    body.extend(payload);
    // Flags: little endian (0x01), data present (0x04).
    submessage(0x15, 0x05, &body)
}

/// Datagrams: random bytes; an RTPS header and random submessages (valid ids, random
/// flags and lengths); DATA in the name of the matched writer `guid` with a random payload
/// or a flipped valid one.
fn datagram(
    guid: [u8; 16],
    next_sn: std::rc::Rc<std::cell::Cell<u64>>,
) -> impl Strategy<Value = Vec<u8>> {
    let prefix: [u8; 12] = guid[..12].try_into().expect("12 bytes");
    let writer: [u8; 4] = guid[12..].try_into().expect("4 bytes");
    let ids = prop::sample::select(vec![
        0x01u8, 0x06, 0x07, 0x08, 0x09, 0x0c, 0x0e, 0x0f, 0x12, 0x13, 0x15, 0x16, 0x30, 0x31, 0x80,
        0xff,
    ]);
    let random_sub = (
        ids,
        any::<u8>(),
        prop::collection::vec(any::<u8>(), 0..64),
        any::<Option<u16>>(),
    )
        .prop_map(|(id, flags, body, len)| {
            let mut s = submessage(id, flags, &body);
            if let Some(l) = len {
                // A length that disagrees with the body.
                s[2..4].copy_from_slice(&l.to_le_bytes());
            }
            s
        });
    let sn = next_sn.clone();
    prop_oneof![
        2 => prop::collection::vec(any::<u8>(), 0..1500),
        3 => (any::<[u8; 12]>(), prop::collection::vec(random_sub, 0..6)).prop_map(|(p, subs)| {
            let mut b = rtps_header(&p);
            for s in subs {
                b.extend(s);
            }
            b
        }),
        3 => (prop::collection::vec(any::<u8>(), 0..120), prop::collection::vec((0..200usize, any::<u8>()), 0..4))
            .prop_map(move |(payload, flips)| {
                let n = sn.get();
                sn.set(n + 1);
                let mut b = rtps_header(&prefix);
                b.extend(data_submessage(writer, n, &payload));
                let len = b.len();
                for (i, x) in flips {
                    b[i % len] ^= x;
                }
                b
            }),
        2 => prop::collection::vec((0..100usize, any::<u8>()), 1..5).prop_map(move |flips| {
            let n = next_sn.get();
            next_sn.set(n + 1);
            let mut payload = vec![0x00, 0x01, 0x00, 0x00];
            payload.extend(paper_cdr(60));
            let mut b = rtps_header(&prefix);
            b.extend(data_submessage(writer, n, &payload));
            let len = b.len();
            for (i, x) in flips {
                // Past the 20-byte header: the submessages.
                let at = 20 + i % (len - 20);
                b[at] ^= x;
            }
            b
        }),
    ]
}

#[test]
fn random_datagrams_to_the_rtps_ports_never_stop_the_node() {
    let _one = one_at_a_time();
    let (ns, node, mut p) = node_and_probe("datagrams");
    let dp = raw_participant();
    let w = raw_writer::<CdrLe>(&dp, &wrench_topic(&ns), WRENCH_TYPE);
    // Match the raw writer first: a sample from it is counted.
    until_counted(&mut p, "a truncated sample from the raw writer", || {
        w.write(Raw(vec![1, 2, 3]), None).expect("write");
    });
    let guid = w.guid().to_bytes();
    let socket = UdpSocket::bind("127.0.0.1:0").expect("a UDP socket");
    socket.set_multicast_loop_v4(true).expect("multicast loop");
    let (disc_mc, user_mc, unicast) = rtps_ports(domain_id());
    let mut targets: Vec<SocketAddr> = unicast
        .iter()
        .map(|&port| SocketAddr::from((Ipv4Addr::LOCALHOST, port)))
        .collect();
    targets.extend(
        [disc_mc, user_mc].map(|port| SocketAddr::from((Ipv4Addr::new(239, 255, 0, 1), port))),
    );

    // A DATA datagram in the raw writer's name with a valid wrench is allocated: the raw
    // socket reaches the node's wrench reader, so the mutated ones below do too.
    let sn = std::rc::Rc::new(std::cell::Cell::new(1_000_000u64));
    let valid = {
        let mut payload = vec![0x00, 0x01, 0x00, 0x00];
        payload.extend(paper_cdr(70));
        let mut b = rtps_header(&guid[..12].try_into().unwrap());
        b.extend(data_submessage(
            guid[12..].try_into().unwrap(),
            999_999,
            &payload,
        ));
        b
    };
    let stamp = Time {
        sec: 70,
        nanosec: 123_456_789,
    };
    let t0 = Instant::now();
    let cmd = loop {
        for t in &unicast {
            let _ = socket.send_to(&valid, (Ipv4Addr::LOCALHOST, *t));
        }
        p.pump();
        if let Some(c) = p.commands.latest(stamp) {
            break c;
        }
        assert!(
            t0.elapsed() < DISCOVERY_TIMEOUT,
            "a valid DATA datagram in the raw writer's name was never allocated"
        );
        std::thread::sleep(RESEND);
    };
    assert!(
        close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N),
        "{:?}",
        cmd.thrust
    );

    let mut runner = TestRunner::new_with_rng(
        ProptestConfig::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &[11; 32]),
    );
    let strategy = datagram(guid, sn);
    let datagrams = 3000;
    for i in 0..datagrams {
        let d = strategy
            .new_tree(&mut runner)
            .expect("a datagram")
            .current();
        let _ = socket.send_to(&d, targets[i % targets.len()]);
        if i % 100 == 0 {
            p.pump();
        }
    }
    still_allocates(&mut p, 700, &format!("{datagrams} random datagrams"));
    node.shutdown().expect("clean shutdown");
}
