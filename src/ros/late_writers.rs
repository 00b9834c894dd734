//! A fresh Fast DDS client's first request, repaired at once instead of 3 s later.
//!
//! **The cause.** rclpy's client sees a service as soon as *its* request writer has matched
//! the node's request reader, and sends. RustDDS (0.15.1) matches that new writer only when
//! its discovery thread has processed the writer's SEDP announcement; a DATA that arrives
//! before is dropped (`Reader::process_received_data`: "has no writer proxy"). When RustDDS
//! then matches the writer, it sends a preemptive ACKNACK (`Reader::matched_writer_add` →
//! `send_preemptive_acknack_to`) with `readerSNState.base = 1`, an empty set, the final flag
//! clear and count 0. Fast DDS recognises a preemptive ACKNACK by `base == 0` only
//! (`StatefulWriter::process_acknack`, Fast DDS 2.14 and 3.x: `sn_set.base() >
//! SequenceNumber_t(0, 0)` takes the other branch, which finds nothing requested and, as
//! the final flag is clear, *restarts* the periodic heartbeat timer). So the writer sends its
//! next HEARTBEAT a whole heartbeat period (3 s, rmw_fastrtps's default) later; RustDDS's
//! reader then asks for sequence number 1, and the request is answered 3.0 s after it was
//! sent. Measured by `tests/ros2/first_replies.py` (docs/ros2.md): 25 of 25 rounds had a
//! first reply over 250 ms, each about 3.0 s.
//!
//! **The workaround**, ours and outside RustDDS: when RustDDS reports that one of the node's
//! reliable readers has matched a new Fast DDS writer
//! ([`DomainParticipantStatusEvent::RemoteWriterMatched`], sent just before its own
//! preemptive ACKNACK), the node sends that writer, from a socket of its own, ACKNACKs in the
//! reader's name: negative acknowledgements of sequence number 1, the first sample of a
//! fresh writer, with the final flag set, [`NACK_AFTER`] the match (count 1) and again later
//! (count 2). Fast DDS then resends sample 1 after its NACK response delay (5 ms) if it has
//! it and the reader has not acknowledged it; if the writer has written nothing yet, it does
//! nothing (`ReaderProxy::requested_changes_set` sends a GAP only where the history holds
//! samples), and the sample arrives normally, as the reader is matched by then. It cannot
//! misinform the writer: it acknowledges nothing (base 1) and asks only for what a fresh
//! writer's first sample is.
//!
//! Why not at once: Fast DDS marks a sample it has just sent `UNDERWAY`, and a NACK that
//! arrives before its event thread has made it `UNACKNOWLEDGED` requests nothing. Sent at once,
//! 10 of 200 first get and describe requests went unanswered for over 5 s in one run of
//! `tests/ros2/first_replies.py --rounds 100`; in the capture of one, the node's ACKNACK came
//! 0.25 ms after the DATA, nothing was resent, and RustDDS's own ACKNACK at the writer's next
//! HEARTBEAT, count 1 as well, was ignored. The dropped DATA always precedes the match, so a
//! few milliseconds after the match it is `UNACKNOWLEDGED`. The second ACKNACK covers a first
//! one that was lost or early.
//!
//! **What it costs.** Fast DDS takes an ACKNACK only with a count at or above the one after
//! the last it took (`ReaderProxy::check_and_set_acknack_count`), so RustDDS's own next
//! ACKNACKs to that writer, which carry counts 1 and 2 too, are ignored: that
//! acknowledgement waits for a later one, at the writer's next HEARTBEATs. Nothing is lost
//! where the node's ACKNACKs did their work; where both failed, the sample is repaired two
//! heartbeat periods later instead of one.
//!
//! **Where it does not act:** writers of other vendors (Cyclone DDS, RustDDS, Connext
//! answer RustDDS's preemptive ACKNACK as it is meant), best-effort writers and readers, and
//! a secured participant (SROS2), whose peers refuse an unprotected submessage.

use std::collections::HashSet;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::policy::Reliability;
use ros2_client::dds::rustdds::{
    DomainParticipant, DomainParticipantStatusEvent, RTPSEntity, GUID,
};

use super::log::{LogLevel, Logger};

/// The vendor id eProsima's Fast DDS puts in the first two octets of its GUID prefixes.
pub const EPROSIMA_PREFIX: [u8; 2] = [0x01, 0x0f];
/// RustDDS's vendor id, which the RTPS header of the node's messages carries.
const RUSTDDS_VENDOR: [u8; 2] = [0x01, 0x12];
/// When the node's ACKNACKs go after the match, and their counts: above RustDDS's
/// preemptive one (count 0).
pub const NACK_AFTER: [(Duration, u32); 2] = [
    (Duration::from_millis(4), 1),
    (Duration::from_millis(40), 2),
];
/// The length of [`nack_first_sample`]'s message: header 20, INFO_DST 16, ACKNACK 32.
pub const MESSAGE_LEN: usize = 68;

/// The RTPS message, from the participant `own_prefix`, in which `reader` negatively
/// acknowledges sequence number 1 of `writer`: the header, an INFO_DST to the writer's
/// participant, and an ACKNACK (little endian, final, base 1, one bit set, `count`).
/// Layout: DDSI-RTPS 2.5, 8.3.3 (header), 9.4.5.3 (INFO_DST), 9.4.5.2 (ACKNACK), 9.4.2.6
/// (SequenceNumberSet: the bitmap's first bit is the most significant).
pub fn nack_first_sample(
    own_prefix: [u8; 12],
    reader: GUID,
    writer: GUID,
    count: u32,
) -> [u8; MESSAGE_LEN] {
    let reader = reader.to_bytes();
    let writer = writer.to_bytes();
    let mut m = [0u8; MESSAGE_LEN];
    m[0..4].copy_from_slice(b"RTPS");
    m[4..6].copy_from_slice(&[2, 4]);
    m[6..8].copy_from_slice(&RUSTDDS_VENDOR);
    m[8..20].copy_from_slice(&own_prefix);
    // INFO_DST: id 0x0e, flags E (little endian), 12 octets: the writer's prefix.
    m[20..24].copy_from_slice(&[0x0e, 0x01, 12, 0]);
    m[24..36].copy_from_slice(&writer[..12]);
    // ACKNACK: id 0x06, flags E | F (final), 28 octets.
    m[36..40].copy_from_slice(&[0x06, 0x03, 28, 0]);
    m[40..44].copy_from_slice(&reader[12..]);
    m[44..48].copy_from_slice(&writer[12..]);
    m[48..52].copy_from_slice(&0i32.to_le_bytes()); // bitmapBase.high
    m[52..56].copy_from_slice(&1u32.to_le_bytes()); // bitmapBase.low
    m[56..60].copy_from_slice(&1u32.to_le_bytes()); // numBits
    m[60..64].copy_from_slice(&0x8000_0000u32.to_le_bytes()); // sequence number 1
    m[64..68].copy_from_slice(&count.to_le_bytes());
    m
}

/// Whether a writer's GUID prefix is Fast DDS's.
pub fn is_fast_dds(writer: GUID) -> bool {
    writer.to_bytes()[..2] == EPROSIMA_PREFIX
}

/// The node's side of the workaround: which of its readers are reliable, and the socket the
/// extra ACKNACKs leave from.
pub struct LateWriters {
    participant: DomainParticipant,
    socket: Option<UdpSocket>,
    own_prefix: [u8; 12],
    /// The node's reliable readers of topics; every reader of a request topic (`rq/…`) is a
    /// server's, and reliable, too.
    reliable: HashSet<GUID>,
    /// ACKNACKs to send: when, the message, where.
    due: Vec<(Instant, [u8; MESSAGE_LEN], Vec<SocketAddr>)>,
}

impl LateWriters {
    /// Off (`enabled` false) for a secured participant.
    pub fn new(
        participant: DomainParticipant,
        reliable: impl IntoIterator<Item = GUID>,
        enabled: bool,
    ) -> Self {
        let mut own_prefix = [0u8; 12];
        own_prefix.copy_from_slice(&participant.guid().to_bytes()[..12]);
        LateWriters {
            participant,
            socket: if enabled {
                UdpSocket::bind("0.0.0.0:0").ok()
            } else {
                None
            },
            own_prefix,
            reliable: reliable.into_iter().collect(),
            due: Vec::new(),
        }
    }

    /// Whether ACKNACKs wait to be sent (then call [`Self::flush`] within a few ms).
    pub fn is_empty(&self) -> bool {
        self.due.is_empty()
    }

    /// Sends the ACKNACKs that are due.
    pub fn flush(&mut self, now: Instant, log: &mut Logger) {
        let Some(socket) = &self.socket else { return };
        let mut k = 0;
        while k < self.due.len() {
            if self.due[k].0 > now {
                k += 1;
                continue;
            }
            let (_, message, to) = self.due.swap_remove(k);
            for to in to {
                if let Err(e) = socket.send_to(&message, to) {
                    log.throttled(
                        "late_writer_send",
                        Duration::from_secs(10),
                        LogLevel::Debug,
                        &format!("a repair request to a new writer at {to} was not sent: {e}"),
                    );
                }
            }
        }
    }

    /// On a participant status event: a new Fast DDS writer matched by a reliable reader of
    /// the node gets the ACKNACKs, at each of its unicast locators, at [`NACK_AFTER`].
    pub fn on_event(&mut self, event: &DomainParticipantStatusEvent, now: Instant) {
        let DomainParticipantStatusEvent::RemoteWriterMatched {
            local_reader,
            remote_writer,
        } = event
        else {
            return;
        };
        if self.socket.is_none() || !is_fast_dds(*remote_writer) {
            return;
        }
        let Some(writer) = self
            .participant
            .discovered_writers()
            .into_iter()
            .find(|w| w.writer_proxy.remote_writer_guid == *remote_writer)
        else {
            return;
        };
        let topic = &writer.publication_topic_data.topic_name;
        let ours_reliable = self.reliable.contains(local_reader) || topic.starts_with("rq/");
        let writer_reliable = matches!(
            writer.publication_topic_data.reliability,
            Some(Reliability::Reliable { .. })
        );
        if !ours_reliable || !writer_reliable {
            return;
        }
        let to: Vec<SocketAddr> = writer
            .writer_proxy
            .unicast_locator_list
            .iter()
            .filter(|l| l.is_udp())
            .map(|l| SocketAddr::from(*l))
            .collect();
        for (after, count) in NACK_AFTER {
            let message = nack_first_sample(self.own_prefix, *local_reader, *remote_writer, count);
            self.due.push((now + after, message, to.clone()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::dds::rustdds::GUID;

    fn guid(bytes: [u8; 16]) -> GUID {
        GUID::from_bytes(bytes)
    }

    #[test]
    fn the_message_is_an_rtps_nack_of_sequence_number_one() {
        let own = [0xaa; 12];
        let reader = guid([
            0xaa, 0xaa, 0xaa, 0xaa, 0xaa, 0xaa, 0xaa, 0xaa, 0xaa, 0xaa, 0xaa, 0xaa, 0, 0, 0x12,
            0x04,
        ]);
        let writer = guid([0x01, 0x0f, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 0, 0, 0x13, 0x03]);
        let m = nack_first_sample(own, reader, writer, 2);
        assert_eq!(&m[..8], b"RTPS\x02\x04\x01\x12");
        assert_eq!(m[8..20], own);
        // INFO_DST to the writer's participant.
        assert_eq!(m[20], 0x0e);
        assert_eq!(u16::from_le_bytes([m[22], m[23]]), 12);
        assert_eq!(m[24..36], writer.to_bytes()[..12]);
        // ACKNACK: final and little endian, its length what follows its header.
        assert_eq!(m[36], 0x06);
        assert_eq!(m[37], 0x03);
        assert_eq!(
            usize::from(u16::from_le_bytes([m[38], m[39]])),
            MESSAGE_LEN - 40
        );
        assert_eq!(m[40..44], [0, 0, 0x12, 0x04]);
        assert_eq!(m[44..48], [0, 0, 0x13, 0x03]);
        let base = (i64::from(i32::from_le_bytes(m[48..52].try_into().unwrap())) << 32)
            | i64::from(u32::from_le_bytes(m[52..56].try_into().unwrap()));
        assert_eq!(base, 1);
        assert_eq!(u32::from_le_bytes(m[56..60].try_into().unwrap()), 1);
        // Only the first bit (the most significant): sequence number base + 0.
        assert_eq!(u32::from_le_bytes(m[60..64].try_into().unwrap()), 1 << 31);
        assert_eq!(u32::from_le_bytes(m[64..68].try_into().unwrap()), 2);
    }

    #[test]
    fn only_fast_dds_prefixes_are_fast_dds() {
        let mut b = [0u8; 16];
        b[0] = 0x01;
        b[1] = 0x0f;
        assert!(is_fast_dds(guid(b)));
        b[1] = 0x10; // Cyclone DDS's vendor id
        assert!(!is_fast_dds(guid(b)));
        b[1] = 0x12; // RustDDS's
        assert!(!is_fast_dds(guid(b)));
    }
}
