//! Spotting a parameter-service reply that will be lost: RustDDS 0.15.1 writes every
//! fragmented sample that carries inline QoS malformed, and every service reply carries its
//! request's identity in inline QoS (docs/rustdds-datafrag-inline-qos.md). So a reply larger
//! than what RustDDS sends unfragmented to the requesting client never arrives.
//!
//! The limit is derived exactly as RustDDS 0.15.1 derives it for a matched reader:
//!
//! * the reader's datagram budget (`RtpsReaderProxy::resolve_path_mtu`) is the minimum, over
//!   its UDP unicast locators, of `path_mtu_payload_for_peer` (`src/network/util.rs`): the
//!   MTU of the local IPv4 interface whose subnet holds the locator's address, less 48
//!   (`payload_budget_for_mtu`, IPv4 + UDP + RTPS header), else 1452
//!   (`FALLBACK_MAX_AGGREGATED_DATAGRAM_SIZE`, also used when the reader has no locators);
//! * the largest unfragmented serialized payload (`Writer::max_unfragmented_serialized_payload`)
//!   is that budget less a HEARTBEAT (32, reliable writers, as the reply writers are) and the
//!   DATA submessage overhead (48).
//!
//! The reader is the requesting client's own reply reader, found among the participant's
//! discovered readers (`DomainParticipant::discovered_readers`, whose locators RustDDS has
//! already filled in from the client participant's defaults when the reader advertised none):
//! the readers of the reply topic in the participant of the request's writer. Interfaces come
//! from `netdev`, the same enumeration RustDDS uses.
//!
//! Everything but [`local_interfaces`] and [`client_reply_budget`] is pure.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use ros2_client::dds::rustdds::{DomainParticipant, GUID};
use ros2_client::RmwRequestId;
use serde::Serialize;

/// IPv4 (20) + UDP (8) + RTPS message header (20): RustDDS's `DATAGRAM_HEADER_OVERHEAD`.
pub const DATAGRAM_OVERHEAD: usize = 48;
/// RustDDS's datagram budget towards a peer whose path MTU is unknown.
pub const FALLBACK_BUDGET: usize = 1452;
/// A HEARTBEAT submessage, reserved by reliable writers.
pub const HEARTBEAT: usize = 32;
/// A DATA submessage's header and fixed fields.
pub const DATA_OVERHEAD: usize = 48;

/// Where the user documents explain the limit and what works.
pub const README_SECTION: &str = "docs/ros2.md, \"Parameter services across a network\"";

/// One local IPv4 address with its subnet and its interface's MTU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Iface {
    pub ip: Ipv4Addr,
    pub netmask: Ipv4Addr,
    pub mtu: Option<u32>,
}

/// The local IPv4 interfaces, as RustDDS enumerates them (`netdev`).
pub fn local_interfaces() -> Vec<Iface> {
    netdev::get_interfaces()
        .into_iter()
        .flat_map(|i| {
            let mtu = i.mtu;
            i.ipv4.into_iter().map(move |net| Iface {
                ip: net.addr(),
                netmask: net.netmask(),
                mtu,
            })
        })
        .collect()
}

/// `payload_budget_for_mtu` of RustDDS: the datagram budget on an interface of this MTU.
pub fn budget_for_mtu(mtu: u32) -> usize {
    let mtu = mtu as usize;
    if mtu <= DATAGRAM_OVERHEAD {
        64
    } else {
        mtu - DATAGRAM_OVERHEAD
    }
}

/// `path_mtu_payload_for_peer` of RustDDS: the budget towards `peer`.
pub fn budget_for_peer(ifaces: &[Iface], peer: IpAddr) -> usize {
    if let IpAddr::V4(peer) = peer {
        for i in ifaces {
            let m = u32::from(i.netmask);
            if u32::from(i.ip) & m == u32::from(peer) & m {
                if let Some(mtu) = i.mtu {
                    return budget_for_mtu(mtu);
                }
            }
        }
    }
    FALLBACK_BUDGET
}

/// `resolve_path_mtu` of RustDDS: the smallest budget over a reader's UDP unicast locators,
/// or the fallback when it has none.
pub fn budget_for_reader(ifaces: &[Iface], locators: &[SocketAddr]) -> usize {
    locators
        .iter()
        .map(|a| budget_for_peer(ifaces, a.ip()))
        .min()
        .unwrap_or(FALLBACK_BUDGET)
}

/// The largest serialized reply a reliable RustDDS writer sends unfragmented on `budget`.
pub fn largest_unfragmented(budget: usize) -> usize {
    budget
        .saturating_sub(HEARTBEAT)
        .saturating_sub(DATA_OVERHEAD)
}

/// The serialized payload size of `value` as the reply writer sends it: the 4-byte
/// encapsulation header and the little-endian CDR body.
pub fn serialized_size<T: Serialize>(value: &T) -> usize {
    let mut body = Vec::new();
    match ros2_client::dds::rustdds::serialization::to_writer_with_rep_id(
        &mut body,
        value,
        ros2_client::dds::rustdds::RepresentationIdentifier::CDR_LE,
    ) {
        Ok(()) => 4 + body.len(),
        Err(_) => 0,
    }
}

/// The datagram budget RustDDS uses towards the client that sent `request` to the service
/// whose reply topic (DDS name) is `reply_topic`, and whether its reader was found. With
/// several matching readers (clients of one participant) the smallest budget counts.
pub fn client_reply_budget(
    participant: &DomainParticipant,
    request: &RmwRequestId,
    reply_topic: &str,
    ifaces: &[Iface],
) -> (usize, bool) {
    let client = GUID::from(request.writer_gid).prefix;
    participant
        .discovered_readers()
        .iter()
        .filter(|r| {
            r.reader_proxy.remote_reader_guid.prefix == client
                && r.subscription_topic_data.topic_name == reply_topic
        })
        .map(|r| {
            let locators: Vec<SocketAddr> = r
                .reader_proxy
                .unicast_locator_list
                .iter()
                .filter(|l| l.is_udp())
                .map(|l| SocketAddr::from(*l))
                .collect();
            budget_for_reader(ifaces, &locators)
        })
        .min()
        .map_or((FALLBACK_BUDGET, false), |b| (b, true))
}

/// The DDS topic of a service's replies (`rr/<node fqn>/<service>Reply`).
pub fn reply_topic(fqn: &str, service: &str) -> String {
    format!("rr{fqn}/{service}Reply")
}

/// The node's check of its parameter-service replies: the participant whose discovered
/// readers say where each reply goes, and the once-per-process warning.
pub struct Replies {
    participant: DomainParticipant,
    fqn: String,
    watch: ReplyWatch,
}

impl Replies {
    pub fn new(participant: DomainParticipant, fqn: &str) -> Replies {
        Replies {
            participant,
            fqn: fqn.to_string(),
            watch: ReplyWatch::new(),
        }
    }

    /// The warning to log, once, when `reply` to `request` on `service` will be fragmented.
    /// Nothing after the first warning; before it, one serialization, the interface table
    /// and, only for a reply larger than the smallest budget any client can have, a look-up
    /// of the discovered readers.
    pub fn check<T: Serialize>(
        &mut self,
        service: &str,
        request: &RmwRequestId,
        reply: &T,
    ) -> Option<String> {
        if self.watch.warned {
            return None;
        }
        let size = serialized_size(reply);
        let ifaces = local_interfaces();
        // No client's budget is below the smallest of the default and the local MTUs'.
        let smallest = ifaces
            .iter()
            .filter_map(|i| i.mtu.map(budget_for_mtu))
            .fold(FALLBACK_BUDGET, usize::min);
        if size <= largest_unfragmented(smallest) {
            return None;
        }
        let (budget, found) = client_reply_budget(
            &self.participant,
            request,
            &reply_topic(&self.fqn, service),
            &ifaces,
        );
        self.watch
            .check(service, size, largest_unfragmented(budget), found)
    }
}

/// Warns once per process: the first reply that will be lost.
#[derive(Debug, Default)]
pub struct ReplyWatch {
    warned: bool,
}

impl ReplyWatch {
    pub fn new() -> ReplyWatch {
        ReplyWatch::default()
    }

    /// The warning for a reply of `size` bytes on `service` when it exceeds `limit` (found:
    /// the limit is the client's reader's, else RustDDS's default), the first time only.
    pub fn check(
        &mut self,
        service: &str,
        size: usize,
        limit: usize,
        found: bool,
    ) -> Option<String> {
        if size <= limit || self.warned {
            return None;
        }
        self.warned = true;
        let whose = if found {
            "the largest RustDDS 0.15.1 sends unfragmented to this client's reader"
        } else {
            "RustDDS 0.15.1's default, as this client's reader is not known yet"
        };
        Some(format!(
            "{service}: this {size}-byte reply exceeds {limit} bytes ({whose}), so it is sent \
             fragmented and the client will never receive it (RustDDS 0.15.1 writes fragmented \
             replies malformed; ros2 param list/dump across a network hang). Ask for fewer \
             parameters at once, or see {README_SECTION} for the same-host Fast DDS profile. \
             Logged once."
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ifaces() -> Vec<Iface> {
        vec![
            Iface {
                ip: Ipv4Addr::LOCALHOST,
                netmask: Ipv4Addr::new(255, 0, 0, 0),
                mtu: Some(65536),
            },
            Iface {
                ip: Ipv4Addr::new(10, 213, 0, 1),
                netmask: Ipv4Addr::new(255, 255, 255, 252),
                mtu: Some(1500),
            },
        ]
    }

    fn addr(s: &str) -> SocketAddr {
        s.parse().unwrap()
    }

    #[test]
    fn budgets_follow_rustdds() {
        let i = ifaces();
        // The values tests/ros2/ros_harness.py and docs/rustdds-datafrag-inline-qos.md use.
        assert_eq!(largest_unfragmented(budget_for_mtu(1500)), 1372);
        assert_eq!(budget_for_peer(&i, "10.213.0.2".parse().unwrap()), 1452);
        assert_eq!(budget_for_peer(&i, "127.0.0.1".parse().unwrap()), 65488);
        // Behind a router, or no locators: the default.
        assert_eq!(
            budget_for_peer(&i, "192.168.1.5".parse().unwrap()),
            FALLBACK_BUDGET
        );
        assert_eq!(budget_for_reader(&i, &[]), FALLBACK_BUDGET);
        // The smallest over the locators.
        assert_eq!(
            budget_for_reader(&i, &[addr("127.0.0.1:7411"), addr("10.213.0.2:7411")]),
            1452
        );
        assert_eq!(budget_for_reader(&i, &[addr("127.0.0.1:7411")]), 65488);
        assert_eq!(budget_for_mtu(20), 64);
    }

    #[test]
    fn warns_once_above_the_limit_only() {
        let mut w = ReplyWatch::new();
        assert_eq!(w.check("list_parameters", 1372, 1372, true), None);
        let text = w
            .check("list_parameters", 1707, 1372, true)
            .expect("warned");
        assert!(text.contains("list_parameters") && text.contains("1707") && text.contains("1372"));
        assert!(
            text.contains("Parameter services across a network"),
            "{text}"
        );
        assert_eq!(w.check("describe_parameters", 9488, 1372, false), None);
    }

    #[test]
    fn sizes_are_the_serialized_payload() {
        // A sequence of two strings: header 4, length 4, then each string with its length,
        // terminator and padding.
        let v = vec!["ab".to_string(), "c".to_string()];
        assert_eq!(serialized_size(&v), 4 + 4 + (4 + 3) + 1 + (4 + 2));
        assert_eq!(
            reply_topic("/ns/n", "list_parameters"),
            "rr/ns/n/list_parametersReply"
        );
    }
}
