//! The phases of the measurement, one function each, in the order `run` calls them.

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::measure::{evaluate, handshake, p_settle, rate_scenarios, run_rate, Row, Tags};
use crate::probe::{NodeReaders, Probe, ReaderQos, Subject};
use crate::procs::{rss_kb, spawn, Proc};
use crate::report::mb;
use crate::{
    repo, DROP_AFTER, FLOOD_FOR, FLOOD_RATE, MEASURE, NODE_UP_TIMEOUT, PEER_UP_TIMEOUT, RSS_AT,
    RSS_CHUNK, RSS_PHASE_LIMIT, WARM_UP,
};

/// Refuses to measure outside a loopback-only network namespace, unless told to.
pub fn check_network() -> Result<(), String> {
    if std::env::var("ROV_NETNS").as_deref() != Ok("1")
        && std::env::var("ROV_ALLOW_HOST_NETWORK").as_deref() != Ok("1")
    {
        return Err("not in a loopback-only network namespace: run `tests/ros2/netns.sh cargo bench --bench latency` \
                    (or set ROV_ALLOW_HOST_NETWORK=1 to measure on the host network, loopback interface only)"
            .into());
    }
    Ok(())
}

/// What every phase shares: the domain, the node's binary and params file, where logs go.
pub struct Setup {
    pub domain: u16,
    pub logs: PathBuf,
    pub bin: &'static str,
    pub params: PathBuf,
    pub reader_qos: ReaderQos,
    /// `LATENCY_NODE_READERS`: which of the node's outputs the probe reads.
    pub node_readers: NodeReaders,
    /// `LATENCY_RT`: every subject under SCHED_FIFO at this priority (the node by its
    /// `realtime_priority`, the peers by `chrt -f`); the probe stays ordinary.
    pub rt: Option<u8>,
    /// `LATENCY_CPUS`: every subject on these CPUs (the node by its `cpu_affinity`, the
    /// peers by `taskset -c`), e.g. `1`; the probe anywhere.
    pub cpus: Option<Vec<usize>>,
}

impl Setup {
    /// Picks the domain, reads `LATENCY_READER_QOS` and says what will be measured.
    pub fn new() -> Result<Setup, String> {
        let domain = 150 + (std::process::id() % 80) as u16;
        let logs = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
        let bin = env!("CARGO_BIN_EXE_thrust_allocator");
        let params = repo("params/ukwial.yaml");
        println!(
            "latency: domain {domain}, node {bin}, params {}, logs in {}",
            params.display(),
            logs.display()
        );
        let reader_qos = ReaderQos::from_env()?;
        let node_readers = NodeReaders::from_env()?;
        let rt = match std::env::var("LATENCY_RT") {
            Err(_) => None,
            Ok(v) => Some(
                v.parse::<u8>()
                    .ok()
                    .filter(|p| (1..=99).contains(p))
                    .ok_or_else(|| {
                        format!("LATENCY_RT={v}: expected a SCHED_FIFO priority, 1 to 99")
                    })?,
            ),
        };
        let cpus = match std::env::var("LATENCY_CPUS") {
            Err(_) => None,
            Ok(v) => Some(
                v.split(',')
                    .map(|c| c.trim().parse::<usize>())
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|_| {
                        format!("LATENCY_CPUS={v}: expected CPU numbers, e.g. 1 or 0,1")
                    })?,
            ),
        };
        if let Some(c) = &cpus {
            println!("subjects on CPUs {c:?} (LATENCY_CPUS; the node by cpu_affinity, the peers by taskset -c); the probe anywhere");
        }
        match rt {
            Some(p) => println!("subjects under SCHED_FIFO {p} (LATENCY_RT; the node by realtime_priority, the peers by chrt -f); the probe ordinary"),
            None => println!("subjects ordinarily scheduled (LATENCY_RT=<priority> for SCHED_FIFO)"),
        }
        println!(
            "probe: wrench writers reliable keep-last 10; readers {} keep-last 1000 (LATENCY_READER_QOS)",
            reader_qos.label()
        );
        println!(
            "probe reads the node's {} (LATENCY_NODE_READERS)",
            node_readers.label()
        );
        Ok(Setup {
            domain,
            logs,
            bin,
            params,
            reader_qos,
            node_readers,
            rt,
            cpus,
        })
    }

    /// The probe for this setup.
    pub fn probe(&self) -> Result<Probe, String> {
        Probe::new(self.domain, self.reader_qos, self.node_readers)
    }

    /// Refuses a probe that leaves the node's skips uncounted, for the phases that count them.
    pub fn counting_skips(&self) -> Result<(), String> {
        match self.node_readers {
            NodeReaders::All => Ok(()),
            r => Err(format!(
                "LATENCY_NODE_READERS: the probe would read the node's {} and miss allocation_status, which counts its skips; only `-- --cpp` takes that",
                r.label()
            )),
        }
    }

    /// `ROS_DOMAIN_ID` for a subject, and loopback discovery outside a namespace.
    pub fn ros_env(&self, cmd: &mut Command) {
        cmd.env("ROS_DOMAIN_ID", self.domain.to_string());
        if std::env::var("ROV_NETNS").as_deref() != Ok("1") {
            cmd.env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
        }
    }

    /// What a peer's `exec` is prefixed with: `chrt -f <priority>` under `LATENCY_RT`,
    /// and `taskset -c <cpus>` under `LATENCY_CPUS`.
    pub fn peer_exec(&self) -> String {
        let mut prefix = self.rt.map_or(String::new(), |p| format!("chrt -f {p} "));
        if let Some(c) = &self.cpus {
            let list: Vec<String> = c.iter().map(usize::to_string).collect();
            prefix = format!("taskset -c {} {prefix}", list.join(","));
        }
        prefix
    }

    /// The node's `-p` arguments for `LATENCY_RT` and `LATENCY_CPUS`.
    pub fn node_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if let Some(p) = self.rt {
            args.extend(["-p".to_string(), format!("realtime_priority:={p}")]);
        }
        if let Some(c) = &self.cpus {
            let list: Vec<String> = c.iter().map(usize::to_string).collect();
            args.extend([
                "-p".to_string(),
                format!("cpu_affinity:=[{}]", list.join(",")),
            ]);
        }
        args
    }

    pub fn log(&self, who: &str) -> PathBuf {
        self.logs
            .join(format!("latency-{}-{who}.log", std::process::id()))
    }
}

/// The probe's floor: one hop between two participants of this process.
pub fn hop_floor(p: &mut Probe, tags: &mut Tags, rows: &mut Vec<Row>) -> Result<(), String> {
    handshake(p, Subject::Hop, tags.next(), NODE_UP_TIMEOUT, None)?;
    rate_scenarios(p, Subject::Hop, None, tags, rows);
    Ok(())
}

/// Starts the node, waits for its start-up zero thrust and for it to answer wrenches;
/// the node and its VmRSS (kB) at start.
pub fn start_node(setup: &Setup, p: &mut Probe, tags: &mut Tags) -> Result<(Proc, u64), String> {
    let mut cmd = Command::new(setup.bin);
    cmd.args(["--ros-args", "--params-file"]).arg(&setup.params);
    cmd.args(setup.node_args());
    setup.ros_env(&mut cmd);
    let seen = p.col.commands[0];
    let mut node = spawn("node (thrust_allocator)", cmd, setup.log("node"))?;
    let t0 = Instant::now();
    // A thrust_command of this node: after the commands of any node before it.
    let up = p.col.until(t0 + NODE_UP_TIMEOUT, |c| c.commands[0] > seen);
    node.check_alive()?;
    up.map_err(|()| {
        format!(
            "the node never published a thrust_command (its start-up zero thrust) on /thrust_command within {NODE_UP_TIMEOUT:?}\n{}",
            node.log_tail()
        )
    })?;
    let (rss_start, _) = rss_kb(node.pid())?;
    println!(
        "node up: first thrust_command after {:.2} s; VmRSS {}",
        t0.elapsed().as_secs_f64(),
        mb(rss_start)
    );
    let h = handshake(
        p,
        Subject::Node,
        tags.next(),
        NODE_UP_TIMEOUT,
        Some(&mut node),
    )?;
    println!("node answers wrenches (handshake {:.2} s)", h.as_secs_f64());
    Ok((node, rss_start))
}

/// 400 Hz and 1 kHz against the node; (wrenches sent to it so far, its VmRSS in kB) after.
pub fn node_rates(
    p: &mut Probe,
    node: &mut Proc,
    tags: &mut Tags,
    rows: &mut Vec<Row>,
) -> Result<(u64, u64), String> {
    rate_scenarios(p, Subject::Node, Some(node.pid()), tags, rows);
    node.check_alive()?;
    Ok((p.sent[0], rss_kb(node.pid())?.0))
}

/// What the flood measured besides its row.
pub struct Flood {
    /// allocation_status messages that arrived during the flood.
    pub statuses: u64,
    /// The rate the probe achieved (Hz).
    pub achieved_rate: f64,
    /// (Wrenches sent to the node so far, its VmRSS in kB) after the flood.
    pub rss_after: (u64, u64),
}

/// A 10 kHz flood: latency of the commands that came back, and the node's skipped_count.
pub fn flood(
    p: &mut Probe,
    node: &mut Proc,
    tags: &mut Tags,
    rows: &mut Vec<Row>,
) -> Result<Flood, String> {
    let tag = tags.next();
    p_settle(p, Duration::from_millis(200));
    let before = p
        .col
        .status
        .ok_or("no allocation_status received from the node before the flood")?;
    let statuses_before = p.col.statuses;
    let sends = run_rate(p, Subject::Node, tag, FLOOD_RATE, FLOOD_FOR, 0.0);
    p.col
        .settle(*sends.last().unwrap() + Duration::from_millis(300));
    let after = p.col.status.unwrap_or(before);
    let mut row = evaluate(
        &p.col,
        Subject::Node,
        tag,
        &sends,
        &format!("10 kHz flood {} s", FLOOD_FOR.as_secs()),
    );
    row.skipped = Some(after.0 - before.0);
    row.rejected = Some(after.1 - before.1);
    let statuses = p.col.statuses - statuses_before;
    let achieved_rate = sends.len() as f64 / (*sends.last().unwrap() - sends[0]).as_secs_f64();
    rows.push(row);
    node.check_alive()?;
    let rss_after = (p.sent[0], rss_kb(node.pid())?.0);
    Ok(Flood {
        statuses,
        achieved_rate,
        rss_after,
    })
}

/// One chunk of the RSS phase: wrenches sent to the node so far (all phases), its VmRSS (kB)
/// after the chunk, and the chunk's wrenches that got a command and that the node skipped.
pub struct RssChunk {
    pub sent_total: u64,
    pub rss_kb: u64,
    pub sent: u64,
    pub answered: u64,
    pub skipped: Option<u64>,
}

/// What the RSS phase measured.
pub struct RssPhase {
    /// VmRSS (kB) at start, before the phase.
    pub start: u64,
    /// One entry per [`RSS_CHUNK`] wrenches, ending at each of `RSS_AT`.
    pub chunks: Vec<RssChunk>,
    pub duration: Duration,
    /// The rate the probe achieved over the phase (Hz).
    pub achieved_rate: f64,
    /// VmHWM (kB) of the node at the end.
    pub hwm: u64,
}

impl RssPhase {
    /// VmRSS (kB) once `n` wrenches (all phases) had been sent.
    pub fn at(&self, n: u64) -> Option<u64> {
        self.chunks
            .iter()
            .find(|c| c.sent_total == n)
            .map(|c| c.rss_kb)
    }
}

/// VmRSS of the node under the flood ([`FLOOD_RATE`], as the flood phase) until 10^6 wrenches
/// in all (cumulative, all phases), read every [`RSS_CHUNK`] wrenches and at each of `RSS_AT`.
pub fn rss(
    p: &mut Probe,
    node: &mut Proc,
    tags: &mut Tags,
    rss_start: u64,
) -> Result<RssPhase, String> {
    let t_rss = Instant::now();
    let sent_before = p.sent[0];
    let mut chunks = Vec::new();
    while p.sent[0] < RSS_AT[1] {
        if t_rss.elapsed() > RSS_PHASE_LIMIT {
            return Err(format!(
                "RSS phase: only {} of {} wrenches sent within {RSS_PHASE_LIMIT:?}",
                p.sent[0], RSS_AT[1]
            ));
        }
        // Chunks end on multiples of RSS_CHUNK (so on each of RSS_AT).
        let n = RSS_CHUNK - p.sent[0] % RSS_CHUNK;
        let tag = tags.next();
        let before = p.col.status;
        let sends = run_rate(
            p,
            Subject::Node,
            tag,
            FLOOD_RATE,
            Duration::from_secs_f64(n as f64 / FLOOD_RATE),
            0.0,
        );
        p.col
            .settle(*sends.last().unwrap() + Duration::from_millis(300));
        node.check_alive()?;
        let answered = p.col.replies[0].keys().filter(|t| t.sec == tag).count() as u64;
        p.col.replies[0].clear();
        let skipped = match (before, p.col.status) {
            (Some(b), Some(a)) => Some(a.0 - b.0),
            _ => None,
        };
        let (kb, _) = rss_kb(node.pid())?;
        chunks.push(RssChunk {
            sent_total: p.sent[0],
            rss_kb: kb,
            sent: sends.len() as u64,
            answered,
            skipped,
        });
        if RSS_AT.contains(&p.sent[0]) {
            println!("node VmRSS after {} wrenches: {}", p.sent[0], mb(kb));
        }
    }
    let duration = t_rss.elapsed();
    let (_, hwm) = rss_kb(node.pid())?;
    Ok(RssPhase {
        start: rss_start,
        chunks,
        duration,
        achieved_rate: (p.sent[0] - sent_before) as f64 / duration.as_secs_f64(),
        hwm,
    })
}

/// 400 Hz after the RSS phase: nothing may be lost with the memory bound in place.
pub fn after_flood(
    p: &mut Probe,
    node: &mut Proc,
    tags: &mut Tags,
    rows: &mut Vec<Row>,
) -> Result<(), String> {
    let warm = tags.next();
    let sends = run_rate(p, Subject::Node, warm, 400.0, WARM_UP, 0.5);
    p.col.settle(*sends.last().unwrap() + DROP_AFTER);
    let before = p.col.status;
    let tag = tags.next();
    let sends = run_rate(p, Subject::Node, tag, 400.0, MEASURE, 0.5);
    p.col
        .settle(*sends.last().unwrap() + DROP_AFTER + Duration::from_millis(100));
    let mut row = evaluate(
        &p.col,
        Subject::Node,
        tag,
        &sends,
        &format!("400 Hz x {} s after 10^6 flood", MEASURE.as_secs()),
    );
    if let (Some(b), Some(a)) = (before, p.col.status) {
        row.skipped = Some(a.0 - b.0);
        row.rejected = Some(a.1 - b.1);
    }
    rows.push(row);
    node.check_alive()
}

/// Stops the node with SIGINT; a note unless it exits cleanly.
pub fn stop_node(node: Proc, notes: &mut Vec<String>) {
    match node.stop() {
        Ok(st) if st.success() => {}
        Ok(st) => notes.push(format!("node exited with {st} on SIGINT")),
        Err(e) => notes.push(e),
    }
}

/// The rclpy peer at 400 Hz and 1 kHz, as the node; `false` (and a note) without the venv.
pub fn peer(
    setup: &Setup,
    p: &mut Probe,
    tags: &mut Tags,
    rows: &mut Vec<Row>,
    notes: &mut Vec<String>,
) -> Result<bool, String> {
    let python = repo("target/ros2-venv/bin/python");
    if !python.is_file() {
        notes.push(format!(
            "rclpy peer skipped: no venv at {} (run tests/ros2/setup_env.sh)",
            python.display()
        ));
        return Ok(false);
    }
    let mut cmd = Command::new("bash");
    cmd.current_dir(repo(""))
        .arg("-c")
        .arg(format!(". tests/ros2/env.sh && exec {}\"$ROS2_VENV/bin/python\" tests/ros2/peer_node.py --params \"$1\" --ros-args -r __ns:=/bench", setup.peer_exec()))
        .arg("peer")
        .arg(&setup.params)
        .env("PYTHONDONTWRITEBYTECODE", "1");
    setup.ros_env(&mut cmd);
    let mut peer = spawn(
        "rclpy peer (tests/ros2/peer_node.py)",
        cmd,
        setup.log("peer"),
    )?;
    let h = handshake(
        p,
        Subject::Peer,
        tags.next(),
        PEER_UP_TIMEOUT,
        Some(&mut peer),
    )?;
    println!(
        "rclpy peer answers wrenches (after {:.2} s)",
        h.as_secs_f64()
    );
    rate_scenarios(p, Subject::Peer, Some(peer.pid()), tags, rows);
    peer.check_alive()?;
    if let Err(e) = peer.stop() {
        notes.push(e);
    }
    Ok(true)
}
