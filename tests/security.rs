//! SROS2 / DDS-Security between ros2-client participants, over real DDS on loopback
//! (run it in `tests/ros2/netns.sh`).
//!
//! With `--features security`: the test makes a keystore with `scripts/make_keystore.sh`
//! (namespace `/sec`: enclaves `/sec/thrust_allocator`, `/topside`, `/observer`) and a second,
//! foreign one (another CA). The node is the built binary, started with ROS's security
//! variables, and the peers are ros2-client participants in this process:
//!
//! * a permitted participant (`/topside`) commands the node: wrench in, thrust_command out;
//! * a participant without security, and one whose identity comes from a foreign CA, are
//!   never matched with the node (neither discovers the node's `wrench` reader), and their
//!   wrenches never reach the allocator: no thrust_command or allocation_status carries their
//!   stamps, while the permitted participant, listening all along, is answered before and
//!   after;
//! * a participant whose permissions lack publish on `wrench` (`/observer`) cannot make a
//!   wrench writer at all (RustDDS's access control refuses it locally), while its
//!   permitted subscription to thrust_command works;
//! * the start-up refusals: Enforce with a missing file, a tampered governance, a key that
//!   is not the certificate's, a certificate of another CA, permissions of another enclave,
//!   an unknown strategy; and Permissive with a missing file runs unsecured with a warning.
//!
//! Without the feature only the refusal to run Enforce unsecured is tested (the binary is then
//! built without DDS-Security). Each test has its own DDS domain, so they run in parallel.

#![cfg(feature = "node")]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_thrust_allocator")
}

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// A domain of this run for test number `k`: 10 domains per run, from the process id.
fn domain(k: u16) -> u16 {
    assert!(k < 10);
    100 + (std::process::id() % 12) as u16 * 10 + k
}

/// The node's command line (namespace `/sec`, the Ukwial vehicle) plus `extra`.
fn node_args(extra: &[&str]) -> Vec<String> {
    let ukwial = repo("params/ukwial.yaml").display().to_string();
    let mut v: Vec<String> = [
        "--ros-args",
        "--params-file",
        &ukwial,
        "-r",
        "__ns:=/sec",
        "--log-level",
        "info",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

/// The binary on loopback in `domain`, with `security` as its ROS_SECURITY_* variables.
fn node_command(domain: u16, security: &[(&str, &str)], extra: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.args(node_args(extra))
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env_remove("ROS_LOCALHOST_ONLY");
    for k in [
        "ROS_SECURITY_ENABLE",
        "ROS_SECURITY_STRATEGY",
        "ROS_SECURITY_KEYSTORE",
        "ROS_SECURITY_ENCLAVE_OVERRIDE",
    ] {
        c.env_remove(k);
    }
    for (k, v) in security {
        c.env(k, v);
    }
    c
}

/// Runs the binary to its end, expecting it to refuse to start within 20 s.
fn refused(domain: u16, security: &[(&str, &str)], extra: &[&str]) -> (Option<i32>, String) {
    let mut child = node_command(domain, security, extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the binary");
    let deadline = Instant::now() + Duration::from_secs(20);
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().expect("collect output");
            panic!(
                "the node did not refuse to start within 20 s; its log:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let Output { status, stderr, .. } = child.wait_with_output().expect("collect output");
    (status.code(), String::from_utf8_lossy(&stderr).into_owned())
}

/// The binary running, its stderr in a file; SIGTERM and wait on drop.
struct RunningNode {
    child: Child,
    log: PathBuf,
}

impl RunningNode {
    fn start(name: &str, domain: u16, security: &[(&str, &str)], extra: &[&str]) -> RunningNode {
        let log = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("security-{}-{name}.log", std::process::id()));
        let file = std::fs::File::create(&log).expect("create the node's log");
        let child = node_command(domain, security, extra)
            .stdout(Stdio::null())
            .stderr(file)
            .spawn()
            .expect("start the binary");
        RunningNode { child, log }
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Panics with the log if the node has exited.
    fn assert_running(&mut self) {
        if let Ok(Some(status)) = self.child.try_wait() {
            panic!("the node exited ({status}); its log:\n{}", self.log());
        }
    }

    /// Waits until the log contains `text`.
    fn wait_for_log(&mut self, text: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let log = self.log();
            if log.contains(text) {
                return log;
            }
            self.assert_running();
            assert!(
                Instant::now() < deadline,
                "no '{text}' in the node's log within {timeout:?}:\n{log}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// SIGTERM, then the exit code.
    fn stop(mut self) -> Option<i32> {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Ok(Some(status)) = self.child.try_wait() {
                return status.code();
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for RunningNode {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A fresh directory under the test's tmp dir.
fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("security-{}", std::process::id()))
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("make a scratch directory");
    d
}

/// A keystore made by scripts/make_keystore.sh for namespace /sec.
fn make_keystore(name: &str) -> PathBuf {
    let ks = scratch(name);
    let out = Command::new(repo("scripts/make_keystore.sh"))
        .arg(&ks)
        .args(["--namespace", "/sec"])
        .output()
        .expect("run scripts/make_keystore.sh");
    assert!(
        out.status.success(),
        "make_keystore.sh failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    ks
}

// ------------------------------------------------------------------------------ the keystore

fn openssl(args: &[&str]) -> (bool, String) {
    let out = Command::new("openssl")
        .args(args)
        .output()
        .expect("run openssl");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

/// The element children's names of `n`.
fn names<'a>(n: roxmltree::Node<'a, 'a>) -> Vec<&'a str> {
    n.children()
        .filter(|c| c.is_element())
        .map(|c| c.tag_name().name())
        .collect()
}

fn child<'a>(n: roxmltree::Node<'a, 'a>, name: &str) -> roxmltree::Node<'a, 'a> {
    n.children()
        .find(|c| c.has_tag_name(name))
        .unwrap_or_else(|| panic!("<{}> has no <{name}>", n.tag_name().name()))
}

fn text<'a>(n: roxmltree::Node<'a, 'a>) -> &'a str {
    n.text().unwrap_or("").trim()
}

/// `<domains>` of the DDS-Security schemas: `id` or `id_range` (min, max), ids 0..=232.
fn check_domains(n: roxmltree::Node) {
    assert!(!names(n).is_empty());
    for d in n.children().filter(|c| c.is_element()) {
        match d.tag_name().name() {
            "id" => assert!(text(d).parse::<u8>().is_ok_and(|v| v <= 232)),
            "id_range" => {
                assert_eq!(names(d), ["min", "max"]);
                for m in d.children().filter(|c| c.is_element()) {
                    assert!(text(m).parse::<u8>().is_ok_and(|v| v <= 232), "{}", text(m));
                }
            }
            other => panic!("<domains> holds <{other}>"),
        }
    }
}

/// The governance as the OMG DDS-Security 1.1 schema (sros2's copy, governance.xsd) orders it.
fn check_governance(xml: &str) {
    let doc = roxmltree::Document::parse(xml).expect("governance.xml is XML");
    let dds = doc.root_element();
    assert_eq!(dds.tag_name().name(), "dds");
    assert_eq!(names(dds), ["domain_access_rules"]);
    let rules = child(dds, "domain_access_rules");
    assert!(names(rules).iter().all(|n| *n == "domain_rule") && !names(rules).is_empty());
    let protection = [
        "ENCRYPT_WITH_ORIGIN_AUTHENTICATION",
        "SIGN_WITH_ORIGIN_AUTHENTICATION",
        "ENCRYPT",
        "SIGN",
        "NONE",
    ];
    let boolean = ["true", "false", "1", "0"];
    for rule in rules.children().filter(|c| c.is_element()) {
        assert_eq!(
            names(rule),
            [
                "domains",
                "allow_unauthenticated_participants",
                "enable_join_access_control",
                "discovery_protection_kind",
                "liveliness_protection_kind",
                "rtps_protection_kind",
                "topic_access_rules"
            ]
        );
        check_domains(child(rule, "domains"));
        assert_eq!(
            text(child(rule, "allow_unauthenticated_participants")),
            "false"
        );
        assert_eq!(text(child(rule, "enable_join_access_control")), "true");
        for k in [
            "discovery_protection_kind",
            "liveliness_protection_kind",
            "rtps_protection_kind",
        ] {
            assert!(protection.contains(&text(child(rule, k))), "{k}");
        }
        let topics = child(rule, "topic_access_rules");
        for t in topics.children().filter(|c| c.is_element()) {
            assert_eq!(
                names(t),
                [
                    "topic_expression",
                    "enable_discovery_protection",
                    "enable_liveliness_protection",
                    "enable_read_access_control",
                    "enable_write_access_control",
                    "metadata_protection_kind",
                    "data_protection_kind"
                ]
            );
            for k in [
                "enable_discovery_protection",
                "enable_liveliness_protection",
                "enable_read_access_control",
                "enable_write_access_control",
            ] {
                assert!(boolean.contains(&text(child(t, k))), "{k}");
            }
            assert!(protection.contains(&text(child(t, "metadata_protection_kind"))));
            assert!(["ENCRYPT", "SIGN", "NONE"].contains(&text(child(t, "data_protection_kind"))));
        }
    }
}

/// The permissions as the schema (permissions.xsd) orders them, with one grant for
/// `enclave`; returns its (publish, subscribe) topics.
fn check_permissions(xml: &str, enclave: &str) -> (Vec<String>, Vec<String>) {
    let doc = roxmltree::Document::parse(xml).expect("permissions.xml is XML");
    let dds = doc.root_element();
    assert_eq!(names(dds), ["permissions"]);
    let grants = child(dds, "permissions");
    assert_eq!(names(grants), ["grant"]);
    let grant = child(grants, "grant");
    assert_eq!(grant.attribute("name"), Some(enclave));
    let n = names(grant);
    assert_eq!(n[..2], ["subject_name", "validity"]);
    assert_eq!(n.last(), Some(&"default"));
    assert!(
        n[2..n.len() - 1]
            .iter()
            .all(|r| *r == "allow_rule" || *r == "deny_rule")
            && n.len() > 3
    );
    assert_eq!(text(child(grant, "subject_name")), format!("CN={enclave}"));
    let validity = child(grant, "validity");
    assert_eq!(names(validity), ["not_before", "not_after"]);
    for v in ["not_before", "not_after"] {
        let t = text(child(validity, v));
        // xs:dateTime, as sros2 writes it: YYYY-MM-DDTHH:MM:SS
        assert!(t.len() == 19 && t.as_bytes()[10] == b'T', "{v} {t}");
        assert!(
            t[..4].parse::<u16>().is_ok() && t[11..13].parse::<u8>().is_ok(),
            "{v} {t}"
        );
    }
    assert!(text(child(validity, "not_before")) < text(child(validity, "not_after")));
    assert_eq!(text(child(grant, "default")), "DENY");
    let (mut publish, mut subscribe) = (Vec::new(), Vec::new());
    for rule in grant.children().filter(|c| c.has_tag_name("allow_rule")) {
        let n = names(rule);
        assert_eq!(n[0], "domains");
        // domains, then publish*, subscribe*, relay* in that order
        let rank = |s: &&str| {
            ["publish", "subscribe", "relay"]
                .iter()
                .position(|x| x == s)
                .expect("a criteria element")
        };
        assert!(
            n[1..].windows(2).all(|w| rank(&w[0]) <= rank(&w[1])),
            "{n:?}"
        );
        check_domains(child(rule, "domains"));
        for c in rule.children().filter(|c| c.is_element()).skip(1) {
            assert_eq!(names(c), ["topics"]);
            let topics: Vec<String> = child(c, "topics")
                .children()
                .filter(|t| t.is_element())
                .map(|t| {
                    assert_eq!(t.tag_name().name(), "topic");
                    text(t).to_string()
                })
                .collect();
            assert!(!topics.is_empty());
            match c.tag_name().name() {
                "publish" => publish.extend(topics),
                _ => subscribe.extend(topics),
            }
        }
    }
    (publish, subscribe)
}

#[test]
fn the_keystore_has_sros2s_layout_signatures_and_schema_and_the_nodes_policy() {
    let ks = make_keystore("layout");
    let ca = ks
        .join("public/permissions_ca.cert.pem")
        .display()
        .to_string();
    for f in [
        "public/ca.cert.pem",
        "public/identity_ca.cert.pem",
        "public/permissions_ca.cert.pem",
        "private/ca.key.pem",
        "private/identity_ca.key.pem",
        "private/permissions_ca.key.pem",
        "enclaves/governance.xml",
        "enclaves/governance.p7s",
    ] {
        assert!(ks.join(f).is_file(), "{f}");
    }
    let governance = std::fs::read_to_string(ks.join("enclaves/governance.xml")).unwrap();
    check_governance(&governance);
    let verified = |p7s: &Path| {
        let (ok, out) = openssl(&[
            "smime",
            "-verify",
            "-text",
            "-in",
            &p7s.display().to_string(),
            "-CAfile",
            &ca,
        ]);
        assert!(ok, "{}: {out}", p7s.display());
        out
    };
    // The signed text is the document (S/MIME text mode: CRLF line ends).
    let signed_text = |p7s: &Path| verified(p7s).replace("\r\n", "\n").trim_end().to_string();
    let signed = |xml: &str| xml.trim_end().to_string() + "\nVerification successful";
    assert_eq!(
        signed_text(&ks.join("enclaves/governance.p7s")),
        signed(&governance)
    );
    let mut policy = std::collections::BTreeMap::new();
    for enclave in ["/sec/thrust_allocator", "/topside", "/observer"] {
        let dir = ks.join("enclaves").join(&enclave[1..]);
        for f in [
            "cert.pem",
            "key.pem",
            "governance.p7s",
            "permissions.p7s",
            "identity_ca.cert.pem",
            "permissions_ca.cert.pem",
        ] {
            assert!(dir.join(f).is_file(), "{enclave}: {f}");
        }
        let key = std::fs::read_to_string(dir.join("key.pem")).unwrap();
        assert!(
            key.starts_with("-----BEGIN PRIVATE KEY-----"),
            "{enclave}: key.pem is not PKCS#8"
        );
        let cert = dir.join("cert.pem").display().to_string();
        let (ok, out) = openssl(&[
            "verify",
            "-CAfile",
            &dir.join("identity_ca.cert.pem").display().to_string(),
            &cert,
        ]);
        assert!(ok, "{enclave}: {out}");
        let (_, subject) = openssl(&[
            "x509", "-in", &cert, "-noout", "-subject", "-nameopt", "RFC2253",
        ]);
        assert_eq!(subject.trim(), format!("subject=CN={enclave}"));
        let (_, algo) = openssl(&["x509", "-in", &cert, "-noout", "-text"]);
        assert!(
            algo.contains("prime256v1") && algo.contains("ecdsa-with-SHA256"),
            "{enclave}: not EC P-256 / SHA-256"
        );
        let xml = std::fs::read_to_string(dir.join("permissions.xml")).unwrap();
        assert_eq!(signed_text(&dir.join("permissions.p7s")), signed(&xml));
        assert_eq!(
            std::fs::read(dir.join("governance.p7s")).unwrap(),
            std::fs::read(ks.join("enclaves/governance.p7s")).unwrap()
        );
        policy.insert(enclave, check_permissions(&xml, enclave));
    }
    let (node_pub, node_sub) = &policy["/sec/thrust_allocator"];
    let (top_pub, top_sub) = &policy["/topside"];
    let (obs_pub, obs_sub) = &policy["/observer"];
    let has = |v: &[String], t: &str| v.iter().any(|x| x == t);
    assert!(has(node_sub, "rt/sec/wrench") && !has(node_pub, "rt/sec/wrench"));
    // The supply voltage (sensor_msgs/BatteryState), from the vehicle's battery monitor.
    assert!(has(node_sub, "rt/sec/battery_state") && !has(top_pub, "rt/sec/battery_state"));
    for out in [
        "rt/sec/thrust_command",
        "rt/sec/allocation_status",
        "rt/sec/achieved_wrench",
        "rt/diagnostics",
        "rt/sec/thrusters/*/cmd_thrust",
    ] {
        assert!(
            has(node_pub, out) && has(top_sub, out) && has(obs_sub, out),
            "{out}"
        );
    }
    assert!(has(top_pub, "rt/sec/wrench"));
    assert!(!has(obs_pub, "rt/sec/wrench") && !obs_pub.iter().any(|t| t.contains("wrench")));
    for svc in [
        "get_parameters",
        "get_parameter_types",
        "set_parameters",
        "set_parameters_atomically",
        "list_parameters",
        "describe_parameters",
    ] {
        let (rq, rr) = (
            format!("rq/sec/thrust_allocator/{svc}Request"),
            format!("rr/sec/thrust_allocator/{svc}Reply"),
        );
        assert!(
            has(node_sub, &rq) && has(node_pub, &rr) && has(top_pub, &rq) && has(top_sub, &rr),
            "{svc}"
        );
        assert_eq!(has(obs_pub, &rq), !svc.starts_with("set_"), "{svc}");
    }
}

#[cfg(not(feature = "security"))]
#[test]
fn without_the_feature_enforce_refuses_and_says_to_rebuild() {
    let (code, log) = refused(
        domain(0),
        &[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", "/nonexistent"),
        ],
        &["--enclave", "/sec/thrust_allocator"],
    );
    assert_eq!(code, Some(2), "{log}");
    assert!(
        log.starts_with("error: security: ")
            && log.contains("built without DDS-Security")
            && log.contains("--features security"),
        "{log}"
    );
}

#[cfg(not(feature = "security"))]
#[test]
fn without_the_feature_permissive_warns_and_runs_unsecured() {
    let mut node = RunningNode::start(
        "nofeature-permissive",
        domain(1),
        &[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Permissive"),
        ],
        &[],
    );
    let log = node.wait_for_log("UNSECURED", Duration::from_secs(20));
    assert!(
        log.contains("[WARN]") && log.contains("built without DDS-Security"),
        "{log}"
    );
    node.wait_for_log(" up (domain", Duration::from_secs(20));
    assert_eq!(node.stop(), Some(0));
}

#[cfg(feature = "security")]
mod secured {
    use super::*;

    use ros2_client::dds::rustdds::{
        DomainParticipantBuilder, DomainParticipantSecurityConfigFiles,
    };
    use ros2_client::qos::{History, QosProfile};
    use ros2_client::{
        Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, Subscription,
    };
    use rov_thrust_allocator::ros::msgs::*;
    use std::net::{IpAddr, Ipv4Addr};

    /// The run's keystore (made once) and a foreign one with another CA.
    fn keystores() -> &'static (PathBuf, PathBuf) {
        static KS: std::sync::OnceLock<(PathBuf, PathBuf)> = std::sync::OnceLock::new();
        KS.get_or_init(|| (make_keystore("keystore"), make_keystore("foreign")))
    }

    fn enforce(ks: &Path) -> Vec<(&'static str, String)> {
        vec![
            ("ROS_SECURITY_ENABLE", "true".into()),
            ("ROS_SECURITY_STRATEGY", "Enforce".into()),
            ("ROS_SECURITY_KEYSTORE", ks.display().to_string()),
        ]
    }

    fn pairs<'a>(v: &'a [(&'static str, String)]) -> Vec<(&'static str, &'a str)> {
        v.iter().map(|(k, s)| (*k, s.as_str())).collect()
    }

    /// Longest wait for the secured discovery (authentication handshake included) plus the
    /// first answer.
    const DISCOVERY_TIMEOUT: Duration = Duration::from_secs(30);

    const FRAME: &str = "base_link_frd";
    const NODE_ENCLAVE: &str = "/sec/thrust_allocator";

    fn qos() -> QosProfile {
        QosProfile::publisher_default().history(History::KeepLast { depth: 50 })
    }

    /// A peer participant: secured with the enclave directory, or not at all.
    fn participant(domain: u16, enclave_dir: Option<&Path>) -> Result<Context, String> {
        let mut b = DomainParticipantBuilder::new(domain)
            .with_only_networks([IpAddr::from(Ipv4Addr::LOCALHOST)]);
        if let Some(dir) = enclave_dir {
            b = b.builtin_security(
                DomainParticipantSecurityConfigFiles::with_ros_default_names(dir, String::new()),
            );
        }
        let p = rov_thrust_allocator::ros::dds_threads::with_signals_blocked(|| b.build())
            .map_err(|e| e.to_string())?;
        Context::from_domain_participant(p).map_err(|e| e.to_string())
    }

    fn wrench(sec: i32) -> WrenchStamped {
        WrenchStamped {
            header: Header {
                stamp: Time { sec, nanosec: 0 },
                frame_id: FRAME.into(),
            },
            wrench: Wrench::from_array(&[300.0, -50.0, 0.0, 0.0, 0.0, 10.0]),
        }
    }

    /// A ros2-client node on `context` in /sec with a wrench writer (if its permissions
    /// let it make one) and thrust_command / allocation_status readers.
    struct Peer {
        context: Context,
        /// Kept alive: the readers and writers belong to it.
        _node: Node,
        wrench: Result<Publisher<WrenchStamped>, String>,
        commands: Subscription<ThrustCommand>,
        statuses: Subscription<AllocationStatus>,
        /// (arrival, stamp seconds) of every thrust_command / allocation_status.
        got_commands: Vec<(Instant, ThrustCommand)>,
        got_statuses: Vec<(Instant, AllocationStatus)>,
    }

    impl Peer {
        fn new(context: Context, name: &str) -> Peer {
            let mut node = context
                .new_node(
                    NodeName::new("/sec", name).expect("node name"),
                    NodeOptions::new()
                        .enable_rosout(false)
                        .start_parameter_services(false),
                )
                .expect("peer node");
            let topic = |node: &Node, n: &str, pkg: &str, ty: &str| {
                node.create_topic(
                    &Name::parse(n).expect("topic name"),
                    MessageTypeName::new(pkg, ty),
                    &qos(),
                )
            };
            let wrench = topic(&node, "/sec/wrench", "geometry_msgs", "WrenchStamped")
                .map_err(|e| format!("topic: {e}"))
                .and_then(|t| {
                    node.create_publisher(&t, Some(qos()))
                        .map_err(|e| format!("publisher: {e}"))
                });
            let t = topic(&node, "/sec/thrust_command", MSGS_PACKAGE, "ThrustCommand")
                .expect("thrust_command topic");
            let commands = node
                .create_subscription(&t, Some(qos()))
                .expect("thrust_command subscription");
            let t = topic(
                &node,
                "/sec/allocation_status",
                MSGS_PACKAGE,
                "AllocationStatus",
            )
            .expect("allocation_status topic");
            let statuses = node
                .create_subscription(&t, Some(qos()))
                .expect("allocation_status subscription");
            Peer {
                context,
                _node: node,
                wrench,
                commands,
                statuses,
                got_commands: Vec::new(),
                got_statuses: Vec::new(),
            }
        }

        fn pump(&mut self) {
            while let Ok(Some((m, _))) = self.commands.take() {
                self.got_commands.push((Instant::now(), m));
            }
            while let Ok(Some((m, _))) = self.statuses.take() {
                self.got_statuses.push((Instant::now(), m));
            }
        }

        fn publish(&self, sec: i32) {
            if let Ok(w) = &self.wrench {
                let _ = w.publish(wrench(sec));
            }
        }

        fn command_for(&self, sec: i32) -> Option<&ThrustCommand> {
            self.got_commands
                .iter()
                .map(|(_, c)| c)
                .find(|c| c.header.stamp.sec == sec)
        }

        fn any_output_for(&self, sec: i32) -> bool {
            self.command_for(sec).is_some()
                || self
                    .got_statuses
                    .iter()
                    .any(|(_, s)| s.header.stamp.sec == sec)
        }

        /// Whether this participant has discovered the node's reader of /sec/wrench.
        fn sees_the_wrench_reader(&self) -> bool {
            self.context
                .domain_participant()
                .discovered_readers()
                .iter()
                .any(|r| r.subscription_topic_data.topic_name == "rt/sec/wrench")
        }
    }

    /// Publishes wrench `sec` from `from` every 50 ms, pumping every peer, until `listener`
    /// has its thrust_command, or panics after `timeout` with `node`'s log.
    fn command(
        peers: &mut [&mut Peer],
        from: usize,
        listener: usize,
        sec: i32,
        node: &mut RunningNode,
    ) -> ThrustCommand {
        let deadline = Instant::now() + DISCOVERY_TIMEOUT;
        loop {
            peers[from].publish(sec);
            for p in peers.iter_mut() {
                p.pump();
            }
            if let Some(c) = peers[listener].command_for(sec) {
                return c.clone();
            }
            node.assert_running();
            assert!(
                Instant::now() < deadline,
                "no thrust_command for the wrench of stamp {sec} within {DISCOVERY_TIMEOUT:?}; the node's log:\n{}",
                node.log()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn start_secured(name: &str, domain: u16) -> RunningNode {
        let (ks, _) = keystores();
        let env = enforce(ks);
        RunningNode::start(name, domain, &pairs(&env), &["--enclave", NODE_ENCLAVE])
    }

    fn enclave(ks: &Path, name: &str) -> PathBuf {
        ks.join("enclaves").join(name)
    }

    #[test]
    fn a_permitted_participant_commands_the_secured_node() {
        let d = domain(0);
        let mut node = start_secured("permitted", d);
        let (ks, _) = keystores();
        let mut topside = Peer::new(
            participant(d, Some(&enclave(ks, "topside"))).expect("topside participant"),
            "topside",
        );
        assert!(
            topside.wrench.is_ok(),
            "topside may publish wrench: {:?}",
            topside.wrench.as_ref().err()
        );
        let cmd = command(&mut [&mut topside], 0, 0, 1000, &mut node);
        assert_eq!(cmd.name, ["hfl", "hfr", "hrl", "hrr", "vert"]);
        assert!(
            cmd.thrust.iter().all(|f| f.is_finite()) && cmd.thrust.iter().any(|f| *f != 0.0),
            "{cmd:?}"
        );
        assert!(topside.sees_the_wrench_reader());
        let log = node.log();
        assert!(!log.contains("UNSECURED"), "{log}");
        assert_eq!(node.stop(), Some(0));
    }

    #[test]
    fn unauthenticated_participants_are_not_matched_and_their_wrenches_never_reach_the_allocator() {
        let d = domain(1);
        let mut node = start_secured("unauthenticated", d);
        let (ks, foreign) = keystores();
        let mut topside = Peer::new(
            participant(d, Some(&enclave(ks, "topside"))).expect("topside participant"),
            "topside",
        );
        let mut plain = Peer::new(
            participant(d, None).expect("unsecured participant"),
            "plain",
        );
        // Authenticated, but by another CA: its own checks pass, the node's do not.
        let mut stranger = Peer::new(
            participant(d, Some(&enclave(foreign, "topside"))).expect("foreign participant"),
            "stranger",
        );
        assert!(plain.wrench.is_ok() && stranger.wrench.is_ok());
        // The node is up and answers the permitted participant.
        command(&mut [&mut topside], 0, 0, 1000, &mut node);
        // Both strangers publish for 5 s (stamps 2000 and 2100), the permitted one listens.
        let until = Instant::now() + Duration::from_secs(5);
        let mut sent = 0;
        while Instant::now() < until {
            plain.publish(2000);
            stranger.publish(2100);
            sent += 1;
            for p in [&mut topside, &mut plain, &mut stranger] {
                p.pump();
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        node.assert_running();
        assert!(sent > 50);
        // The permitted participant is answered after them too, so it was listening.
        command(&mut [&mut topside], 0, 0, 3000, &mut node);
        for (who, p, sec) in [("unsecured", &plain, 2000), ("foreign-CA", &stranger, 2100)] {
            assert!(
                !topside.any_output_for(sec),
                "a wrench of the {who} participant reached the allocator"
            );
            assert!(
                !p.sees_the_wrench_reader(),
                "the {who} participant discovered the node's wrench reader"
            );
            assert!(
                p.got_commands.is_empty(),
                "the {who} participant received {} thrust_command",
                p.got_commands.len()
            );
        }
        assert_eq!(node.stop(), Some(0));
    }

    #[test]
    fn a_participant_without_publish_on_wrench_cannot_command() {
        let d = domain(2);
        let mut node = start_secured("observer", d);
        let (ks, _) = keystores();
        let mut topside = Peer::new(
            participant(d, Some(&enclave(ks, "topside"))).expect("topside participant"),
            "topside",
        );
        let mut observer = Peer::new(
            participant(d, Some(&enclave(ks, "observer"))).expect("observer participant"),
            "observer",
        );
        let refusal = observer.wrench.as_ref().err().cloned();
        assert!(
            refusal.as_deref().is_some_and(|e| e.contains("security")),
            "the observer enclave made a wrench writer ({refusal:?})"
        );
        // Its subscription is permitted: it hears the answer to the topside's wrench.
        let cmd = command(&mut [&mut topside, &mut observer], 0, 1, 1000, &mut node);
        assert!(cmd.thrust.iter().all(|f| f.is_finite()));
        assert_eq!(node.stop(), Some(0));
    }

    /// A keystore holding only the node's enclave, copied from the run's, to break.
    fn node_enclave_copy(name: &str) -> (PathBuf, PathBuf) {
        let (ks, _) = keystores();
        let root = scratch(name);
        let dir = root.join("enclaves/sec/thrust_allocator");
        std::fs::create_dir_all(&dir).unwrap();
        for f in std::fs::read_dir(enclave(ks, "sec/thrust_allocator")).unwrap() {
            let f = f.unwrap();
            std::fs::copy(f.path(), dir.join(f.file_name())).unwrap();
        }
        (root, dir)
    }

    /// The node's refusal to start on keystore `root`: exit 2 and the whole log.
    fn refused_by_dds(root: &Path, d: u16) -> String {
        let env = enforce(root);
        let (code, log) = refused(d, &pairs(&env), &["--enclave", NODE_ENCLAVE]);
        assert_eq!(code, Some(2), "{log}");
        assert!(log.starts_with("error: "), "{log}");
        log
    }

    /// The node's own refusal (before DDS), `error: security: ...`.
    fn refused_with(root: &Path, d: u16) -> String {
        let log = refused_by_dds(root, d);
        assert!(log.starts_with("error: security: "), "{log}");
        log
    }

    #[test]
    fn enforce_refuses_a_missing_file_naming_it() {
        let (root, dir) = node_enclave_copy("missing");
        std::fs::remove_file(dir.join("cert.pem")).unwrap();
        let log = refused_with(&root, domain(3));
        assert!(
            log.contains(&format!("{}: No such file", dir.join("cert.pem").display())),
            "{log}"
        );
    }

    #[test]
    fn enforce_refuses_a_missing_keystore_and_enclave() {
        let log = refused_with(Path::new("/nonexistent-keystore"), domain(3));
        assert!(
            log.contains("the enclave /sec/thrust_allocator has no directory"),
            "{log}"
        );
        let (root, _) = node_enclave_copy("other-enclave");
        let env = enforce(&root);
        let mut env = pairs(&env);
        env.push(("ROS_SECURITY_ENCLAVE_OVERRIDE", "/elsewhere"));
        let (code, log) = refused(domain(3), &env, &["--enclave", NODE_ENCLAVE]);
        assert_eq!(code, Some(2), "{log}");
        assert!(
            log.contains("the enclave /elsewhere has no directory"),
            "{log}"
        );
    }

    #[test]
    fn enforce_refuses_invalid_files_naming_the_file_and_the_reason() {
        let (ks, foreign) = keystores();
        // A governance whose signed text was changed.
        let (root, dir) = node_enclave_copy("tampered");
        let gov = std::fs::read_to_string(dir.join("governance.p7s")).unwrap();
        assert!(gov.contains("<allow_unauthenticated_participants>false"));
        let gov = gov.replace(
            "<allow_unauthenticated_participants>false",
            "<allow_unauthenticated_participants>true ",
        );
        std::fs::write(dir.join("governance.p7s"), gov).unwrap();
        let log = refused_with(&root, domain(4));
        assert!(
            log.contains(
                "governance.p7s: its signature does not verify against permissions_ca.cert.pem"
            ),
            "{log}"
        );
        // Another enclave's key.
        let (root, dir) = node_enclave_copy("wrong-key");
        std::fs::copy(enclave(ks, "topside/key.pem"), dir.join("key.pem")).unwrap();
        let log = refused_with(&root, domain(4));
        assert!(
            log.contains("key.pem: is not the private key of cert.pem"),
            "{log}"
        );
        // The right key, in SEC1 form ("EC PRIVATE KEY"), which RustDDS cannot read.
        let (root, dir) = node_enclave_copy("sec1-key");
        let key = dir.join("key.pem").display().to_string();
        let (ok, out) = openssl(&["ec", "-in", &key, "-out", &key]);
        assert!(ok, "{out}");
        let log = refused_with(&root, domain(4));
        assert!(
            log.contains("key.pem: is not an unencrypted PKCS#8 key"),
            "{log}"
        );
        // An identity of another CA.
        let (root, dir) = node_enclave_copy("foreign-cert");
        for f in ["cert.pem", "key.pem"] {
            std::fs::copy(
                enclave(foreign, &format!("sec/thrust_allocator/{f}")),
                dir.join(f),
            )
            .unwrap();
        }
        let log = refused_with(&root, domain(4));
        assert!(
            log.contains("cert.pem: not valid as issued by identity_ca.cert.pem"),
            "{log}"
        );
        // Not PEM at all.
        let (root, dir) = node_enclave_copy("garbage");
        std::fs::write(dir.join("permissions_ca.cert.pem"), "not a certificate\n").unwrap();
        let log = refused_with(&root, domain(4));
        assert!(
            log.contains("permissions_ca.cert.pem: not a PEM X.509 certificate"),
            "{log}"
        );
        // Validly signed permissions, but another enclave's grant: RustDDS refuses them.
        let (root, dir) = node_enclave_copy("other-grant");
        std::fs::copy(
            enclave(ks, "topside/permissions.p7s"),
            dir.join("permissions.p7s"),
        )
        .unwrap();
        let log = refused_by_dds(&root, domain(4));
        assert!(
            log.contains("cannot create a secured DDS participant")
                && log.contains("subject name 'CN=/sec/thrust_allocator' from the ID certificate not found in the permissions document"),
            "{log}"
        );
    }

    #[test]
    fn an_unknown_strategy_is_refused() {
        let (ks, _) = keystores();
        let mut env = enforce(ks);
        env[1].1 = "enforce".into();
        let (code, log) = refused(domain(5), &pairs(&env), &["--enclave", NODE_ENCLAVE]);
        assert_eq!(code, Some(2), "{log}");
        assert!(
            log.contains("ROS_SECURITY_STRATEGY 'enforce' is neither Enforce nor Permissive"),
            "{log}"
        );
    }

    #[test]
    fn permissive_with_a_missing_file_warns_and_runs_unsecured() {
        let (root, dir) = node_enclave_copy("permissive");
        std::fs::remove_file(dir.join("permissions.p7s")).unwrap();
        let mut env = enforce(&root);
        env[1].1 = "Permissive".into();
        let d = domain(6);
        let mut node =
            RunningNode::start("permissive", d, &pairs(&env), &["--enclave", NODE_ENCLAVE]);
        let log = node.wait_for_log("UNSECURED", Duration::from_secs(20));
        assert!(
            log.contains("[WARN]") && log.contains("permissions.p7s"),
            "{log}"
        );
        // Unsecured indeed: a participant without security commands it.
        let mut plain = Peer::new(
            participant(d, None).expect("unsecured participant"),
            "plain",
        );
        command(&mut [&mut plain], 0, 0, 1000, &mut node);
        assert_eq!(node.stop(), Some(0));
    }
}
