//! Tests of the writer-type table: a wrench writer accepted and asked about once, writers of
//! other types refused by name, undiscovered writers asked again, a full table, no heap memory
//! for a known writer.

use std::cell::Cell;

use ros2_client::dds::rustdds::GUID;

use super::*;
use crate::ros::msgs::{Header, Time, Vector3, Wrench};
use crate::ros::supervisor::tests::counting;

fn gid(n: u8) -> Gid {
    let mut b = [7u8; 16];
    b[15] = n;
    Gid::from(GUID::from_bytes(b))
}

fn taken(n: u8) -> Result<(WrenchStamped, MessageInfo), String> {
    let msg = WrenchStamped {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "base_link".into(),
        },
        wrench: Wrench {
            force: Vector3 {
                x: 300.0,
                y: -50.0,
                z: 0.0,
            },
            torque: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 10.0,
            },
        },
    };
    Ok((msg, MessageInfo::new(None, None, 1, gid(n), None)))
}

fn is_wrench(s: &Sample) -> bool {
    matches!(s, Sample::Wrench(_))
}

#[test]
fn a_wrench_writer_is_accepted_and_asked_about_once() {
    let mut t = WriterTypes::default();
    let asked = Cell::new(0);
    let lookup = |_| {
        asked.set(asked.get() + 1);
        Some(WRENCH_TYPE.to_string())
    };
    assert!(is_wrench(&t.sort(taken(1), lookup)));
    assert!(is_wrench(&t.sort(taken(1), lookup)));
    assert_eq!(asked.get(), 1, "the verdict is cached");
}

#[test]
fn writers_of_other_types_are_refused_naming_their_type() {
    let mut t = WriterTypes::default();
    for (n, ty) in [
        (1, "geometry_msgs::msg::dds_::PoseStamped_"),
        (2, "geometry_msgs::msg::dds_::TwistStamped_"),
    ] {
        for _ in 0..2 {
            let s = t.sort(taken(n), |_| Some(ty.to_string()));
            assert_eq!(
                s,
                Sample::Refused(format!("from a writer of type {ty}, not {WRENCH_TYPE}"))
            );
        }
    }
    // A wrench writer beside them is still accepted.
    assert!(is_wrench(&t.sort(taken(3), |_| Some(WRENCH_TYPE.into()))));
}

#[test]
fn an_undiscovered_writer_is_refused_and_asked_about_again() {
    let mut t = WriterTypes::default();
    let s = t.sort(taken(1), |_| None);
    assert!(
        matches!(&s, Sample::Refused(r) if r.contains("discovery does not know")),
        "{s:?}"
    );
    // Discovered later: accepted.
    assert!(is_wrench(&t.sort(taken(1), |_| Some(WRENCH_TYPE.into()))));
}

#[test]
fn an_undecodable_sample_stays_undecodable() {
    let mut t = WriterTypes::default();
    let s = t.sort(Err::<(WrenchStamped, MessageInfo), _>("short"), |_| {
        panic!("no writer to look up")
    });
    assert_eq!(s, Sample::Undecodable("short".into()));
}

#[test]
fn a_full_table_replaces_its_oldest_entry_and_keeps_deciding_right() {
    let mut t = WriterTypes::default();
    let n = CAPACITY as u8 + 5;
    for i in 0..n {
        let ty = if i % 2 == 0 { WRENCH_TYPE } else { "x::Other_" };
        assert_eq!(
            is_wrench(&t.sort(taken(i), |_| Some(ty.into()))),
            i % 2 == 0
        );
    }
    assert_eq!(t.entries.len(), CAPACITY);
    // The newest are cached (the newest wrench writer and the newest other one); the evicted
    // first ones are asked about again.
    let newest_wrench = (0..n).rev().find(|i| i % 2 == 0).unwrap();
    assert!(is_wrench(
        &t.sort(taken(newest_wrench), |_| panic!("cached"))
    ));
    assert!(!is_wrench(
        &t.sort(taken(newest_wrench - 1), |_| panic!("cached"))
    ));
    let asked = Cell::new(false);
    t.sort(taken(0), |_| {
        asked.set(true);
        Some(WRENCH_TYPE.into())
    });
    assert!(asked.get(), "writer 0 was evicted");
}

#[test]
fn a_wrench_from_a_known_writer_allocates_no_heap_memory() {
    let mut t = WriterTypes::default();
    for i in 0..CAPACITY as u8 {
        let _ = t.sort(taken(i), |_| Some(WRENCH_TYPE.into()));
    }
    let samples: Vec<_> = (0..100).map(|i| taken(i % CAPACITY as u8)).collect();
    let mut out = Vec::with_capacity(samples.len());
    let n = counting::allocations_in(|| {
        for s in samples {
            out.push(t.sort(s, |_| panic!("cached")));
        }
    });
    assert_eq!(n, 0, "{n} allocations for 100 wrenches from known writers");
    assert!(out.iter().all(is_wrench));
}
