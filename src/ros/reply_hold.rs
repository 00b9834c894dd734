//! Replies held until the node's reply writer has matched the client's reply reader, at most
//! [`REPLY_HOLD`]; the node's loop never waits for it.
//!
//! A fresh client creates its reply reader and request writer together, and sends its request
//! as soon as *it* sees the service (`wait_for_service`). The node may take the request and
//! write the reply before its reply writer has matched the client's reply reader: the reply is
//! then written to no one, and a Cyclone DDS reader (volatile) never gets it. Measured with
//! `tests/ros2/first_replies.py` (25 rounds of fresh list, get and describe clients, loopback):
//! 1 of 75 Cyclone first replies was lost before the hold, none after; and the Cyclone tier
//! (`tests/ros2/test_cyclone.py`) lost a first reply in each of two runs before it.
//! rmw_cyclonedds_cpp's own services wait the same way (`rmw_send_response`,
//! `check_for_response_reader`), as rmw_fastrtps's do (`rmw_response.cpp`, up to 100 ms).
//!
//! A Fast DDS client's first *request* could reach the node 3 s late, for another reason:
//! RustDDS drops a DATA from a writer it has not matched yet, and Fast DDS did not take
//! RustDDS's preemptive ACKNACK as one. [`super::late_writers`] repairs it at once.
//!
//! Here the reply is held, not waited for: [`HeldReplies::offer`] sends it at once when the
//! client's reply reader is matched (and, unless it is Fast DDS's, has been for
//! [`MATCH_SETTLE`]), and otherwise keeps it; each
//! status event of the participant (a match is
//! [`DomainParticipantStatusEvent::RemoteReaderMatched`], sent by RustDDS's writer right after
//! it adds the reader) and a timer every [`HOLD_POLL`] while something is held send what
//! became ready, and a reply held [`REPLY_HOLD`] is sent anyway, so none is dropped here.
//!
//! Which reader is the client's: rmw_fastrtps's request carries its reply reader's GUID as
//! the request's identity ([`ClientReader::Reader`]); an rmw_cyclonedds_cpp client's reply
//! reader announces the same `clientid=` as its request writer ([`ClientReader::ClientId`]);
//! for any other client, a reader of the reply topic in the client's participant.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::{DomainParticipant, DomainParticipantStatusEvent, GUID};
use ros2_client::RmwRequestId;

use super::log::{LogLevel, Logger};
use super::reply_limit::Replies;
use super::services::client_id_pair;

/// The longest a reply waits for the client's reply reader to be matched; then it is sent.
pub const REPLY_HOLD: Duration = Duration::from_millis(500);

/// How long after its match a reader that is not rmw_fastrtps's is given replies. When
/// RustDDS's writer matches a reader it announces it
/// ([`DomainParticipantStatusEvent::RemoteReaderMatched`]) and then sends the reader a first
/// HEARTBEAT of what it holds. A reply written in between can be counted in that HEARTBEAT,
/// and a volatile Cyclone DDS reader skips everything a writer's first HEARTBEAT covers: the
/// reply is lost (seen under CPU load: the reply sent 0.4 ms after the match never arrived).
/// The HEARTBEAT follows the announcement at once, in the same handler of RustDDS's event
/// loop (`Writer::update_reader_proxy`), so the window is microseconds unless that thread is
/// preempted there; 2 ms cover a preemption on a busy machine. Measured with
/// `tests/ros2/first_replies.py` and two or three busy loops on the machine's two cores: no
/// Cyclone first reply lost in 900 at 2 ms (p50 4-6 ms); at 10 ms the p50 was 12 ms.
///
/// A Fast DDS reader (a client whose request names its reply reader,
/// [`ClientReader::Reader`]) skips nothing: its first HEARTBEAT marks as lost only what lies
/// below the HEARTBEAT's first sequence number, and asks for the rest (Fast DDS,
/// `WriterProxy::process_heartbeat`: `lost_changes_update(first_seq)`,
/// `missing_changes_update(last_seq)`). So its replies go as soon as it is matched: waiting
/// the settle made every fresh rclpy client's first reply 5 to 10 ms later
/// (`tests/ros2/first_replies.py`, loopback: p50 12-15 ms for get and describe).
pub const MATCH_SETTLE: Duration = Duration::from_millis(2);

/// While replies are held, the node's loop looks at them this often.
pub const HOLD_POLL: Duration = Duration::from_millis(2);

/// The reader a client takes its replies with, as far as the request tells.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ClientReader {
    /// The reader of this GUID (rmw_fastrtps: the identity of its request).
    Reader(GUID),
    /// The reply-topic reader whose user data has this `clientid=<id>` (rmw_cyclonedds_cpp).
    ClientId(Vec<u8>),
    /// A reply-topic reader of the participant of this writer (any other client).
    Participant(GUID),
}

impl ClientReader {
    /// From a request's identity and, for a Cyclone client, its request writer's `clientid=`.
    pub fn of(id: &RmwRequestId, client_id: Option<&[u8]>) -> Self {
        let guid = GUID::from(id.writer_gid);
        match client_id {
            Some(c) => ClientReader::ClientId(c.to_vec()),
            None if guid.entity_id.entity_kind.is_reader() => ClientReader::Reader(guid),
            None => ClientReader::Participant(guid),
        }
    }

    /// Whether a discovered reader of the reply topic is this client's.
    fn is(&self, reader: GUID, user_data: &[u8]) -> bool {
        match self {
            ClientReader::Reader(g) => reader == *g,
            ClientReader::ClientId(c) => client_id_pair(user_data) == Some(c.as_slice()),
            ClientReader::Participant(w) => reader.prefix == w.prefix,
        }
    }
}

impl std::fmt::Display for ClientReader {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            ClientReader::Reader(g) => write!(f, "reader {g:?}"),
            ClientReader::ClientId(c) => {
                write!(f, "the reader with {}", String::from_utf8_lossy(c))
            }
            ClientReader::Participant(w) => write!(f, "a reader of the participant of {w:?}"),
        }
    }
}

/// Remote readers the participant's writers have matched, and since when, from its status
/// events.
#[derive(Default)]
pub struct Matched {
    readers: HashMap<GUID, Instant>,
}

impl Matched {
    /// Takes one status event of the participant, at `now`.
    pub fn on_event(&mut self, event: &DomainParticipantStatusEvent, now: Instant) {
        match event {
            DomainParticipantStatusEvent::RemoteReaderMatched { remote_reader, .. } => {
                self.readers.entry(*remote_reader).or_insert(now);
            }
            DomainParticipantStatusEvent::ReaderLost { guid, .. } => {
                self.readers.remove(guid);
            }
            _ => {}
        }
    }

    /// Whether the reader was matched at least [`MATCH_SETTLE`] before `now`.
    pub fn settled(&self, reader: &GUID, now: Instant) -> bool {
        self.readers
            .get(reader)
            .is_some_and(|&at| now.saturating_duration_since(at) >= MATCH_SETTLE)
    }

    /// Whether the reader is matched.
    pub fn is_matched(&self, reader: &GUID) -> bool {
        self.readers.contains_key(reader)
    }

    /// Whether the client's reply reader is matched and, unless it is rmw_fastrtps's (named
    /// by the request, [`ClientReader::Reader`]), settled. `discovered` lists the
    /// discovered readers of the reply topic with their user data (called unless the
    /// reader's GUID is known).
    pub fn has<I>(
        &self,
        client: &ClientReader,
        now: Instant,
        discovered: impl FnOnce() -> I,
    ) -> bool
    where
        I: IntoIterator<Item = (GUID, Vec<u8>)>,
    {
        if let ClientReader::Reader(g) = client {
            return self.is_matched(g);
        }
        discovered()
            .into_iter()
            .any(|(g, data)| client.is(g, &data) && self.settled(&g, now))
    }
}

struct Held<'a> {
    client: ClientReader,
    reply_topic: String,
    since: Instant,
    deadline: Instant,
    send: Box<dyn FnOnce(&mut Replies, &mut Logger) + 'a>,
}

/// The replies waiting for their client's reader, in the order they were made.
pub struct HeldReplies<'a> {
    participant: DomainParticipant,
    matched: Matched,
    held: Vec<Held<'a>>,
}

impl<'a> HeldReplies<'a> {
    pub fn new(participant: DomainParticipant) -> Self {
        HeldReplies {
            participant,
            matched: Matched::default(),
            held: Vec::new(),
        }
    }

    fn discovered(&self, reply_topic: &str) -> Vec<(GUID, Vec<u8>)> {
        self.participant
            .discovered_readers()
            .into_iter()
            .filter(|r| r.subscription_topic_data.topic_name == reply_topic)
            .map(|r| (r.reader_proxy.remote_reader_guid, r.user_data))
            .collect()
    }

    fn ready(&self, client: &ClientReader, reply_topic: &str, now: Instant) -> bool {
        self.matched
            .has(client, now, || self.discovered(reply_topic))
    }

    /// Sends a reply now if its client's reader is matched and nothing is held before it;
    /// holds it otherwise.
    pub fn offer(
        &mut self,
        now: Instant,
        client: ClientReader,
        reply_topic: String,
        send: impl FnOnce(&mut Replies, &mut Logger) + 'a,
        replies: &mut Replies,
        log: &mut Logger,
    ) {
        if self.held.is_empty() && self.ready(&client, &reply_topic, now) {
            send(replies, log);
            return;
        }
        log.log(
            LogLevel::Debug,
            &format!("{reply_topic}: reply held until {client} is matched"),
        );
        self.held.push(Held {
            client,
            reply_topic,
            since: now,
            deadline: now + REPLY_HOLD,
            send: Box::new(send),
        });
        self.flush(now, replies, log);
    }

    /// Takes a status event, then sends what became ready.
    pub fn on_event(
        &mut self,
        event: &DomainParticipantStatusEvent,
        now: Instant,
        replies: &mut Replies,
        log: &mut Logger,
    ) {
        self.matched.on_event(event, now);
        self.flush(now, replies, log);
    }

    /// Sends, in order, every held reply whose reader is matched or whose hold is over.
    pub fn flush(&mut self, now: Instant, replies: &mut Replies, log: &mut Logger) {
        if self.held.is_empty() {
            return;
        }
        let held = std::mem::take(&mut self.held);
        for h in held {
            let ready = self.ready(&h.client, &h.reply_topic, now);
            if ready || now >= h.deadline {
                log.log(
                    LogLevel::Debug,
                    &format!(
                        "{}: held reply sent after {:.1} ms ({})",
                        h.reply_topic,
                        now.duration_since(h.since).as_secs_f64() * 1e3,
                        if ready {
                            "reader matched"
                        } else {
                            "hold over, reader not seen matched"
                        }
                    ),
                );
                (h.send)(replies, log);
            } else {
                self.held.push(h);
            }
        }
    }

    pub fn is_empty(&self) -> bool {
        self.held.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::dds::rustdds::LostReason;
    use ros2_client::Gid;

    /// A GUID of this participant prefix byte and entity id.
    fn guid(prefix: u8, entity: [u8; 4]) -> GUID {
        let mut b = [prefix; 16];
        b[12..].copy_from_slice(&entity);
        GUID::from_bytes(b)
    }

    /// Readers matched at `t0`.
    fn matched_at(readers: &[GUID], t0: Instant) -> Matched {
        let mut m = Matched::default();
        for r in readers {
            m.on_event(
                &DomainParticipantStatusEvent::RemoteReaderMatched {
                    local_writer: guid(9, [0, 0, 1, 3]),
                    remote_reader: *r,
                },
                t0,
            );
        }
        m
    }

    fn later() -> Instant {
        Instant::now() + MATCH_SETTLE
    }

    fn matched(readers: &[GUID]) -> Matched {
        matched_at(readers, Instant::now())
    }

    #[test]
    fn a_fast_dds_identity_names_the_reader_itself() {
        let reader = guid(1, [0, 0, 0x12, 0x04]);
        let id = RmwRequestId {
            writer_gid: Gid::from(reader),
            sequence_number: 1,
        };
        let client = ClientReader::of(&id, None);
        assert_eq!(client, ClientReader::Reader(reader));
        assert!(!Matched::default().has(&client, later(), Vec::new));
        let t0 = Instant::now();
        assert!(
            matched_at(&[reader], t0).has(&client, t0, || -> Vec<(GUID, Vec<u8>)> {
                panic!("no look-up for a known GUID")
            }),
            "a Fast DDS reader is given replies as soon as it is matched"
        );
    }

    #[test]
    fn other_clients_wait_for_the_settle() {
        let writer = guid(7, [0, 0, 0x10, 0x03]);
        let id = RmwRequestId {
            writer_gid: Gid::from(writer),
            sequence_number: 1,
        };
        let client = ClientReader::of(&id, Some(b"clientid=1.10.2.9"));
        let mine = guid(7, [0, 0, 0x11, 0x04]);
        let discovered = || vec![(mine, b"clientid=1.10.2.9;".to_vec())];
        let t0 = Instant::now();
        let m = matched_at(&[mine], t0);
        assert!(!m.has(&client, t0, discovered));
        assert!(m.has(&client, t0 + MATCH_SETTLE, discovered));
    }

    #[test]
    fn a_cyclone_client_is_the_reader_with_its_clientid() {
        let writer = guid(2, [0, 0, 0x10, 0x03]);
        let id = RmwRequestId {
            writer_gid: Gid::from(writer),
            sequence_number: 1,
        };
        let client = ClientReader::of(&id, Some(b"clientid=1.10.2.7"));
        let mine = guid(2, [0, 0, 0x11, 0x04]);
        let other = guid(2, [0, 0, 0x21, 0x04]);
        let discovered = || {
            vec![
                (other, b"clientid=1.10.2.8;".to_vec()),
                (mine, b"clientid=1.10.2.7;typehash=x;".to_vec()),
            ]
        };
        assert!(
            !matched(&[other]).has(&client, later(), discovered),
            "another client's reader"
        );
        assert!(matched(&[mine]).has(&client, later(), discovered));
    }

    #[test]
    fn another_client_is_a_reader_of_its_participant() {
        let writer = guid(3, [0, 0, 0x10, 0x03]);
        let id = RmwRequestId {
            writer_gid: Gid::from(writer),
            sequence_number: 1,
        };
        let client = ClientReader::of(&id, None);
        let theirs = guid(3, [0, 0, 0x11, 0x04]);
        let stranger = guid(4, [0, 0, 0x11, 0x04]);
        let discovered = || vec![(stranger, vec![]), (theirs, vec![])];
        assert!(!matched(&[stranger]).has(&client, later(), discovered));
        assert!(matched(&[theirs]).has(&client, later(), discovered));
    }

    #[test]
    fn a_lost_reader_is_no_longer_matched() {
        let reader = guid(5, [0, 0, 0x12, 0x04]);
        let mut m = matched(&[reader]);
        m.on_event(
            &DomainParticipantStatusEvent::ReaderLost {
                guid: reader,
                reason: LostReason::Disposed,
            },
            Instant::now(),
        );
        assert!(!m.settled(&reader, later()));
    }

    #[test]
    fn a_reader_matched_just_now_is_not_given_replies_yet() {
        let reader = guid(6, [0, 0, 0x12, 0x04]);
        let t0 = Instant::now();
        let m = matched_at(&[reader], t0);
        assert!(
            !m.settled(&reader, t0),
            "its first HEARTBEAT may still be on its way"
        );
        assert!(!m.settled(&reader, t0 + MATCH_SETTLE / 2));
        assert!(m.settled(&reader, t0 + MATCH_SETTLE));
        // A second match event (another writer) does not restart the clock.
        let mut m = m;
        m.on_event(
            &DomainParticipantStatusEvent::RemoteReaderMatched {
                local_writer: guid(9, [0, 0, 2, 3]),
                remote_reader: reader,
            },
            t0 + MATCH_SETTLE,
        );
        assert!(m.settled(&reader, t0 + MATCH_SETTLE));
    }
}
