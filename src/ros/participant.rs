//! The node's DDS participant: the network it talks on and, with SROS2, its security.

use std::net::{IpAddr, Ipv4Addr};

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::Context;

use super::dds_threads;
use super::error::NodeError;
use super::security::Security;
use super::Network;

/// The DDS participant; `localhost_only` advertises and multicasts on loopback only.
///
/// Known limitation (RustDDS 0.15.1): a fragmented sample that carries inline QoS is
/// written malformed, and every service reply carries the request identity in inline
/// QoS. So a reply larger than one datagram (~1.3 KB towards a peer reached over a
/// 1500-byte-MTU interface: `ros2 param list`/`dump` of this node) never arrives. Peers
/// that advertise only loopback locators get 64 KB datagrams and are not affected
/// (a loopback-only network namespace, or RustDDS peers with `localhost_only`).
///
/// With an SROS2 enclave the participant uses RustDDS's built-in DDS-Security plugins with
/// the enclave's files (sros2's names); RustDDS's refusal of them is a start-up error.
///
/// RustDDS's threads are started with every asynchronous signal blocked, and watched
/// ([`dds_threads`]: RustDDS ends them when a signal interrupts their wait).
pub fn create_context(
    network: Network,
    security: &Security,
) -> Result<(Context, dds_threads::Watch), NodeError> {
    let Network {
        domain_id,
        localhost_only,
    } = network;
    let what = || match security {
        Security::Off => format!("a DDS participant in domain {domain_id}"),
        Security::Enclave { enclave, dir } => format!(
            "a secured DDS participant in domain {domain_id} (enclave {enclave}, {})",
            dir.display()
        ),
    };
    let mut builder = DomainParticipantBuilder::new(domain_id);
    if localhost_only {
        builder = builder.with_only_networks([IpAddr::from(Ipv4Addr::LOCALHOST)]);
    }
    #[cfg(feature = "security")]
    if let Security::Enclave { dir, .. } = security {
        use ros2_client::dds::rustdds::DomainParticipantSecurityConfigFiles;
        // sros2 writes key.pem unencrypted (RustDDS 0.15.1 cannot decrypt one anyway).
        builder = builder.builtin_security(
            DomainParticipantSecurityConfigFiles::with_ros_default_names(dir, String::new()),
        );
    }
    let (participant, threads) = dds_threads::create(|| builder.build());
    let participant = participant.map_err(|e| NodeError::dds(what(), e))?;
    let context =
        Context::from_domain_participant(participant).map_err(|e| NodeError::dds(what(), e))?;
    Ok((context, threads))
}
