//! Which type each writer of the wrench topic publishes. RustDDS 0.15.1 matches a reader to every writer of the topic's name
//! whatever its type, and a `geometry_msgs/TwistStamped` has the very CDR layout of a
//! `WrenchStamped` (a `PoseStamped` decodes as one too: CDR ignores its trailing f64). So the
//! node checks, for every sample it takes, the type name its writer announced in discovery
//! (`DomainParticipant::discovered_writers`), and only a `WrenchStamped_` writer's samples
//! are allocated.
//!
//! The verdict is cached per writer GID in a table of [`CAPACITY`] entries allocated once, so
//! a wrench from a known writer costs a short linear search and no heap memory; a miss asks
//! discovery (that clones RustDDS's list of discovered writers: it allocates, once per
//! writer). The GID of a sample ([`MessageInfo::publisher_gid`]) is its writer's GUID (the
//! RTPS source GUID prefix and writer entity id), the very key of the writer in RustDDS's
//! discovery (`writer_proxy.remote_writer_guid`, its announced `PID_ENDPOINT_GUID`).
//!
//! The first sample of a writer is checked, not lost: RustDDS's discovery thread stores a
//! writer (`DiscoveryDB::update_publication`) before it notifies the event loop, which only
//! then matches it to the node's reader, and a stateful reader drops DATA from a user-defined
//! writer it has not matched. So any ROS 2 writer (ros2-client, rclpy over Fast DDS or Cyclone
//! DDS) is in discovery by the time its first sample is taken, and a `WrenchStamped_` writer's
//! first wrench is allocated. A writer that discovery does not know is refused and not
//! cached. That happens to DATA forged in the name of a built-in entity (which the reader
//! accepts unmatched), and to a writer removed from discovery (its SEDP dispose, or its
//! participant's lease lost) between the arrival of its first sample and the node's take of
//! it: a writer that publishes once and exits at once may have that sample refused. Once a
//! writer's verdict is cached, its samples are decided by it even after the writer is lost.
//!
//! Everything but [`WrenchWriters::sort`]'s discovery lookup is pure and unit-tested.

use std::fmt::Display;

use ros2_client::dds::rustdds::DomainParticipant;
use ros2_client::{Gid, MessageInfo};

use super::msgs::WrenchStamped;

/// Writers whose verdict is kept; a further one replaces the oldest entry.
pub const CAPACITY: usize = 32;

/// The DDS type name of the wrench topic, as ROS 2 writers announce it.
pub const WRENCH_TYPE: &str = "geometry_msgs::msg::dds_::WrenchStamped_";

/// What a taken sample is to the node.
#[derive(Debug, PartialEq)]
pub enum Sample {
    /// A wrench from a `WrenchStamped_` writer: screened and allocated.
    Wrench(WrenchStamped),
    /// Not decodable as a WrenchStamped (the reason).
    Undecodable(String),
    /// From a writer of another type, or one discovery does not know (the reason).
    Refused(String),
}

/// A writer's type, as far as the node is concerned.
#[derive(Clone, Debug, PartialEq)]
enum Kind {
    Wrench,
    Other(String),
}

/// The verdicts, by writer.
pub struct WriterTypes {
    entries: Vec<(Gid, Kind)>,
    /// The entry replaced next when the table is full.
    next: usize,
}

impl Default for WriterTypes {
    fn default() -> Self {
        WriterTypes {
            entries: Vec::with_capacity(CAPACITY),
            next: 0,
        }
    }
}

impl WriterTypes {
    /// Sorts a taken sample; `lookup` gives the type name discovery holds for a writer (called
    /// only when the writer is not in the table).
    pub fn sort<E: Display>(
        &mut self,
        taken: Result<(WrenchStamped, MessageInfo), E>,
        lookup: impl FnOnce(Gid) -> Option<String>,
    ) -> Sample {
        let (msg, info) = match taken {
            Ok(t) => t,
            Err(e) => return Sample::Undecodable(e.to_string()),
        };
        let gid = info.publisher_gid();
        let kind = match self.entries.iter().find(|(g, _)| *g == gid) {
            Some((_, kind)) => kind,
            None => match lookup(gid) {
                Some(type_name) => self.insert(gid, type_name),
                None => {
                    return Sample::Refused(format!(
                        "from writer {gid:?}, which discovery does not know: its type is unchecked"
                    ))
                }
            },
        };
        match kind {
            Kind::Wrench => Sample::Wrench(msg),
            Kind::Other(type_name) => Sample::Refused(format!(
                "from a writer of type {type_name}, not {WRENCH_TYPE}"
            )),
        }
    }

    fn insert(&mut self, gid: Gid, type_name: String) -> &Kind {
        let kind = if type_name == WRENCH_TYPE {
            Kind::Wrench
        } else {
            Kind::Other(type_name)
        };
        let i = if self.entries.len() < CAPACITY {
            self.entries.push((gid, kind));
            self.entries.len() - 1
        } else {
            let i = self.next;
            self.next = (self.next + 1) % CAPACITY;
            self.entries[i] = (gid, kind);
            i
        };
        &self.entries[i].1
    }
}

/// The table and the participant whose discovery fills it.
pub struct WrenchWriters {
    table: WriterTypes,
    participant: DomainParticipant,
}

impl WrenchWriters {
    pub fn new(participant: DomainParticipant) -> Self {
        WrenchWriters {
            table: WriterTypes::default(),
            participant,
        }
    }

    /// [`WriterTypes::sort`] with the participant's discovered writers as the lookup.
    pub fn sort<E: Display>(&mut self, taken: Result<(WrenchStamped, MessageInfo), E>) -> Sample {
        let participant = &self.participant;
        self.table.sort(taken, |gid| {
            participant
                .discovered_writers()
                .into_iter()
                .find(|w| Gid::from(w.writer_proxy.remote_writer_guid) == gid)
                .map(|w| w.publication_topic_data.type_name)
        })
    }
}

#[cfg(test)]
mod tests;
