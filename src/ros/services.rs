//! The node's service servers, for both of ROS 2's service mappings at once, on the same
//! service names: every request is answered in its client's own form.
//!
//! * **Enhanced** (rmw_fastrtps_cpp, rmw_connextdds): the payload is the bare request; the
//!   client's identity travels in the inline QoS (`PID_RELATED_SAMPLE_IDENTITY`, which
//!   rmw_fastrtps fills with its reply reader's GUID), and the reply carries it back there.
//! * **Cyclone** (rmw_cyclonedds_cpp): the payload starts with a 16-byte header
//!   `{uint64 guid; int64 seq}` (`cdds_request_header_t`, rmw_cyclonedds_cpp
//!   `src/serdata.hpp`), then the request. The client reads the same header before the reply
//!   and takes only a reply whose `guid` is its own (`rmw_take_response_request`, `src/rmw_node.cpp`).
//!   rmw_cyclonedds_cpp never sends an inline identity, and every client endpoint announces
//!   `clientid=<id>;` in its DDS user data (`rmw_node.cpp`, where client and service
//!   endpoints are created).
//!
//! Each server is a ros2-client [`Server`](ros2_client::Server) in the Enhanced mapping whose request type,
//! [`Incoming`], keeps the payload undecoded; [`Clients::accept`] then decides the form and
//! decodes it, and [`Reply`] puts the header back before a Cyclone client's reply. One reader
//! and one writer per service serve both kinds of client, so the graph shows one server.
//!
//! # Why not ros2-client's `ServiceMapping::Cyclone`
//!
//! ros2-client 0.12.1's Cyclone mapping is fixed per server: a server in it reads every
//! request as header-first, so it cannot answer a Fast DDS client on the same service, and two
//! servers on the same topics (one per mapping) would each take every request and read the
//! other's form as their own. Its wrapper also reads the header's `int64 seq` as an `i32`
//! high half then a `u32` low half, which on little-endian CDR swaps the halves (seq 1 becomes
//! 2^32): the bytes it echoes are right, but the identity it reports is not. So the node keeps
//! the header's 16 bytes as they came and echoes them, and decides the form itself.
//!
//! # How the form is decided, and why it cannot misread the other
//!
//! ros2-client's Enhanced mapping gives as the request's identity the inline
//! `related_sample_identity` when there is one, and otherwise the request writer's own GUID
//! with the sample's sequence number. A request is in the Cyclone form exactly when that GUID
//! is a writer in the node's discovery that announced `clientid=` in its user data:
//!
//! * a Cyclone client's request has no inline identity, so its identity is its request
//!   writer's GUID, and that writer announced `clientid=`. It is in discovery by the time its
//!   request is taken: RustDDS stores a writer before it matches it, and a reader drops DATA
//!   from a writer it has not matched (see [`super::writers`]).
//! * a Fast DDS (or Connext) client's request has an inline identity: rmw_fastrtps puts its
//!   reply *reader*'s GUID there, which is no writer at all, and no Fast DDS or Connext endpoint
//!   announces `clientid=` (only rmw_cyclonedds_cpp does). So the header-less form is never read
//!   as a header, nor the header as a request.
//!
//! Only the Cyclone verdicts are kept (per writer, [`CAPACITY`] entries); a request that is
//! not a known Cyclone client's looks discovery up again, so a verdict is never stale. That
//! look-up clones RustDDS's list of discovered writers: a parameter call is not the hot path.
//!
//! A request that does not decode in its form gets no reply (there is no request to answer).
//! It is counted ([`Clients::undecodable`]) and logged once per client, with the reason.
//!
//! # Limits
//!
//! Requests are decoded as little-endian CDR, which every ROS 2 middleware writes on the
//! little-endian hosts ROS 2 supports (x86-64, arm64): [`Incoming`] keeps the payload's bytes,
//! not its encapsulation. The 16-byte header is echoed byte for byte, so a reply matches the
//! client's header whatever its byte order.

use std::fmt;
use std::marker::PhantomData;

use ros2_client::dds::rustdds::serialization::deserialize_from_cdr_with_rep_id;
use ros2_client::dds::rustdds::{DomainParticipant, RepresentationIdentifier, GUID};
use ros2_client::{Gid, Message, RmwRequestId};
use serde::de::{DeserializeOwned, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::log::{LogLevel, Logger};

/// Bytes of rmw_cyclonedds_cpp's request header (`cdds_request_header_t`: `uint64 guid`,
/// `int64 seq`), before a request and before a reply.
pub const CYCLONE_HEADER_LEN: usize = 16;

/// The user-data key with which rmw_cyclonedds_cpp marks each client endpoint.
pub const CLIENT_ID_KEY: &[u8] = b"clientid=";

/// Cyclone clients whose verdict is kept, and clients whose undecodable request was logged;
/// a further one replaces the oldest entry.
pub const CAPACITY: usize = 32;

/// A request as it arrived: its CDR payload (after the encapsulation header), not decoded
/// yet. Decoding it as a tuple of bytes as long as the payload takes every byte, whatever the
/// form; [`Clients::accept`] decodes it.
pub struct Incoming<R> {
    bytes: Vec<u8>,
    request: PhantomData<fn() -> R>,
}

impl<R> Incoming<R> {
    pub fn from_bytes(bytes: Vec<u8>) -> Self {
        Incoming {
            bytes,
            request: PhantomData,
        }
    }
}

impl<R> Clone for Incoming<R> {
    fn clone(&self) -> Self {
        Incoming::from_bytes(self.bytes.clone())
    }
}

impl<'de, R> Deserialize<'de> for Incoming<R> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct AllBytes;
        impl<'de> Visitor<'de> for AllBytes {
            type Value = Vec<u8>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("the bytes of a service request")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<u8>, A::Error> {
                let mut bytes = Vec::with_capacity(64);
                // A CDR `u8` is one byte, unaligned: the only way to fail is the end of the
                // payload, which is where this stops.
                while let Ok(Some(b)) = seq.next_element::<u8>() {
                    bytes.push(b);
                }
                Ok(bytes)
            }
        }
        deserializer
            .deserialize_tuple(usize::MAX, AllBytes)
            .map(Incoming::from_bytes)
    }
}

impl<R> Serialize for Incoming<R> {
    /// The payload again, byte for byte (ros2-client's `Message` wants both ways).
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut t = serializer.serialize_tuple(self.bytes.len())?;
        for b in &self.bytes {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

impl<R> Message for Incoming<R> {}

/// The service mapping of one request, and what its reply must carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// Identity in the inline QoS (ros2-client's server sends it back there).
    Enhanced,
    /// Identity in the payload header, echoed byte for byte before the reply.
    Cyclone([u8; CYCLONE_HEADER_LEN]),
}

impl Form {
    fn name(&self) -> &'static str {
        match self {
            Form::Enhanced => "the Enhanced mapping (no header)",
            Form::Cyclone(_) => "rmw_cyclonedds_cpp's mapping (16-byte header)",
        }
    }
}

/// A reply in its client's form: the header first for a Cyclone client. The header is 16
/// bytes, a multiple of CDR's largest alignment (8), so the reply after it is laid out as
/// rmw_cyclonedds_cpp's own serializer lays it out after the header.
pub struct Reply<R> {
    header: Option<[u8; CYCLONE_HEADER_LEN]>,
    body: R,
}

impl<R> Reply<R> {
    pub fn new(form: Form, body: R) -> Self {
        let header = match form {
            Form::Enhanced => None,
            Form::Cyclone(h) => Some(h),
        };
        Reply { header, body }
    }
}

impl<R: Serialize> Serialize for Reply<R> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut t = serializer.serialize_tuple(2)?;
        if let Some(header) = &self.header {
            t.serialize_element(header)?;
        }
        t.serialize_element(&self.body)?;
        t.end()
    }
}

impl<'de, R: Deserialize<'de>> Deserialize<'de> for Reply<R> {
    /// A header-less reply (ros2-client's `Message` wants both ways; the node only sends).
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        R::deserialize(deserializer).map(|body| Reply { header: None, body })
    }
}

impl<R: Message> Message for Reply<R> {}

/// A decoded request: its identity for ros2-client's `send_response`, its form, and itself.
pub struct Request<R> {
    pub id: RmwRequestId,
    pub form: Form,
    /// A Cyclone client's `clientid=<id>` (its reply reader announces the same).
    pub client_id: Option<Vec<u8>>,
    pub body: R,
}

/// Decodes a payload in the form its client uses (`cyclone`: rmw_cyclonedds_cpp's).
pub fn decode<R: DeserializeOwned>(bytes: &[u8], cyclone: bool) -> Result<(Form, R), String> {
    let (form, body) = if cyclone {
        let Some((header, body)) = bytes.split_first_chunk::<CYCLONE_HEADER_LEN>() else {
            return Err(format!(
                "{} bytes, shorter than the {CYCLONE_HEADER_LEN}-byte header",
                bytes.len()
            ));
        };
        (Form::Cyclone(*header), body)
    } else {
        (Form::Enhanced, bytes)
    };
    deserialize_from_cdr_with_rep_id::<R>(body, RepresentationIdentifier::CDR_LE)
        .map(|(r, _)| (form, r))
        .map_err(|e| {
            format!(
                "{} bytes, not a request in {}: {e}",
                bytes.len(),
                form.name()
            )
        })
}

/// Whether a writer's DDS user data marks it as an rmw_cyclonedds_cpp client
/// (`clientid=<id>;`, among other `key=value;` pairs such as `typehash=`). `user_data` is the
/// parameter as RustDDS keeps it (`DiscoveredWriterData::user_data`): the `PID_USER_DATA`
/// value, a CDR `sequence<octet>` (its length, then the bytes and padding).
pub fn is_cyclone_client(user_data: &[u8]) -> bool {
    client_id_pair(user_data).is_some()
}

/// The `clientid=<id>` pair of an endpoint's user data (as [`is_cyclone_client`] reads it):
/// the request writer and the reply reader of one rmw_cyclonedds_cpp client announce the same.
pub fn client_id_pair(user_data: &[u8]) -> Option<&[u8]> {
    user_data_octets(user_data)
        .split(|&b| b == b';')
        .find(|pair| pair.starts_with(CLIENT_ID_KEY))
}

/// The octets of a `PID_USER_DATA` value: after its 4-byte length (in either byte order, as
/// the parameter list may be), up to that length. A value too short for its length is taken
/// as it is.
fn user_data_octets(value: &[u8]) -> &[u8] {
    let Some((len, rest)) = value.split_first_chunk::<4>() else {
        return value;
    };
    [u32::from_le_bytes(*len), u32::from_be_bytes(*len)]
        .into_iter()
        .filter_map(|n| rest.get(..usize::try_from(n).ok()?))
        .next()
        .unwrap_or(value)
}

/// A bounded table by GID, the oldest entry replaced first.
struct GidRing<T> {
    entries: Vec<(Gid, T)>,
    next: usize,
}

impl<T> GidRing<T> {
    fn new() -> Self {
        GidRing {
            entries: Vec::with_capacity(CAPACITY),
            next: 0,
        }
    }
    fn get(&self, gid: &Gid) -> Option<&T> {
        self.entries.iter().find(|(g, _)| g == gid).map(|(_, t)| t)
    }
    fn insert(&mut self, gid: Gid, value: T) {
        if self.entries.len() < CAPACITY {
            self.entries.push((gid, value));
        } else {
            self.entries[self.next] = (gid, value);
            self.next = (self.next + 1) % CAPACITY;
        }
    }
}

/// The form of each client, decided from discovery, and the count of requests that did not
/// decode. The look-up is passed in, so that all but [`ClientForms::accept_with`]'s caller is
/// pure.
pub struct ClientForms {
    /// Cyclone clients' request writers, with their `clientid=` pair.
    cyclone: GidRing<Vec<u8>>,
    logged: GidRing<()>,
    undecodable: u64,
}

impl Default for ClientForms {
    fn default() -> Self {
        ClientForms {
            cyclone: GidRing::new(),
            logged: GidRing::new(),
            undecodable: 0,
        }
    }
}

impl ClientForms {
    /// Decodes a request taken from a server. `user_data` gives the user data of the writer
    /// discovery knows by a GID, if it knows one (called unless the GID is a known Cyclone
    /// client). `Err` is the warning to log, once per client; `Ok(None)` means the request was
    /// counted and already logged for that client.
    pub fn accept_with<R: DeserializeOwned, E: fmt::Display>(
        &mut self,
        service: &str,
        taken: Result<(RmwRequestId, Incoming<R>), E>,
        user_data: impl FnOnce(Gid) -> Option<Vec<u8>>,
    ) -> Result<Option<Request<R>>, String> {
        let (id, incoming) = match taken {
            Ok(t) => t,
            Err(e) => {
                self.undecodable += 1;
                return Err(format!(
                    "{service}: a request could not be read: {e}; no reply ({} such requests so far)",
                    self.undecodable
                ));
            }
        };
        let client = id.writer_gid;
        if self.cyclone.get(&client).is_none() {
            if let Some(pair) = user_data(client).as_deref().and_then(client_id_pair) {
                self.cyclone.insert(client, pair.to_vec());
            }
        }
        let client_id = self.cyclone.get(&client).cloned();
        match decode::<R>(&incoming.bytes, client_id.is_some()) {
            Ok((form, body)) => Ok(Some(Request {
                id,
                form,
                client_id,
                body,
            })),
            Err(why) => {
                self.undecodable += 1;
                if self.logged.get(&client).is_some() {
                    return Ok(None);
                }
                self.logged.insert(client, ());
                Err(format!(
                    "{service}: request from client {} not decodable ({why}); no reply; \
                     {} undecodable requests so far, further ones from this client are not logged",
                    gid_text(client),
                    self.undecodable
                ))
            }
        }
    }

    /// Requests taken that decoded in neither form, since the node started.
    pub fn undecodable(&self) -> u64 {
        self.undecodable
    }
}

/// A GID as 32 hex digits (the GUID's prefix and entity id).
fn gid_text(gid: Gid) -> String {
    GUID::from(gid)
        .to_bytes()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// [`ClientForms`] and the participant whose discovery tells the forms.
pub struct Clients {
    forms: ClientForms,
    participant: DomainParticipant,
}

impl Clients {
    pub fn new(participant: DomainParticipant) -> Self {
        Clients {
            forms: ClientForms::default(),
            participant,
        }
    }

    /// [`ClientForms::accept_with`] with the participant's discovered writers as the look-up;
    /// logs what did not decode.
    pub fn accept<R: DeserializeOwned, E: fmt::Display>(
        &mut self,
        service: &str,
        taken: Result<(RmwRequestId, Incoming<R>), E>,
        log: &mut Logger,
    ) -> Option<Request<R>> {
        let participant = &self.participant;
        let verdict = self.forms.accept_with(service, taken, |gid| {
            participant
                .discovered_writers()
                .into_iter()
                .find(|w| Gid::from(w.writer_proxy.remote_writer_guid) == gid)
                .map(|w| w.user_data)
        });
        match verdict {
            Ok(request) => {
                if let Some(r) = &request {
                    log.log(
                        LogLevel::Debug,
                        &format!(
                            "{service}: request from {} in {}",
                            gid_text(r.id.writer_gid),
                            r.form.name()
                        ),
                    );
                }
                request
            }
            Err(warning) => {
                log.log(LogLevel::Warn, &warning);
                None
            }
        }
    }

    pub fn undecodable(&self) -> u64 {
        self.forms.undecodable()
    }
}

#[cfg(test)]
mod tests;
