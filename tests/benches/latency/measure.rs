//! Sending wrenches on a schedule and turning the replies into latency rows.

use std::thread;
use std::time::{Duration, Instant};

use crate::msgs::Time;
use crate::probe::{Collector, Probe, Subject};
use crate::procs::{thread_sched, Proc, ThreadSched};
use crate::{DROP_AFTER, MEASURE, WARM_UP};

pub struct Row {
    pub scenario: String,
    pub subject: Subject,
    pub sent: usize,
    pub answered: usize,
    pub p50: Option<Duration>,
    pub p99: Option<Duration>,
    pub max: Option<Duration>,
    pub drops: usize,
    /// Node only: skipped_count and rejected_count increase over the scenario.
    pub skipped: Option<u64>,
    pub rejected: Option<u64>,
    /// The slowest replies (over [`SLOW`]): (s after the scenario's first send, latency).
    pub slow: Vec<(f64, Duration)>,
    /// Where the time of a reply goes, from its wall-clock legs ([`legs`]).
    pub legs: Option<LegStats>,
    /// The subject's busy threads over the scenario, per wrench sent ([`per_wrench`]).
    pub threads: Vec<ThreadUse>,
}

/// A thread's scheduling over a scenario, per wrench sent: µs on a CPU, µs waiting on a run
/// queue for one (woken, not yet running), and times put on a CPU (wake-ups).
#[derive(Clone, Debug)]
pub struct ThreadUse {
    pub name: String,
    pub on_cpu_us: f64,
    pub waiting_us: f64,
    pub runs: f64,
}

/// The threads of `after` that ran during the scenario, per wrench of `sent`, busiest first;
/// threads of the same name are summed.
pub fn per_wrench(before: &[ThreadSched], after: &[ThreadSched], sent: usize) -> Vec<ThreadUse> {
    let mut by_name: Vec<ThreadUse> = Vec::new();
    for a in after {
        let b = before.iter().find(|b| b.tid == a.tid);
        let d = |f: fn(&ThreadSched) -> u64| (f(a) - b.map_or(0, f)) as f64 / sent.max(1) as f64;
        let (cpu, wait, runs) = (
            d(|t| t.on_cpu_ns) / 1e3,
            d(|t| t.waiting_ns) / 1e3,
            d(|t| t.runs),
        );
        if runs < 0.01 {
            continue;
        }
        match by_name.iter_mut().find(|u| u.name == a.name) {
            Some(u) => {
                u.on_cpu_us += cpu;
                u.waiting_us += wait;
                u.runs += runs;
            }
            None => by_name.push(ThreadUse {
                name: a.name.clone(),
                on_cpu_us: cpu,
                waiting_us: wait,
                runs,
            }),
        }
    }
    by_name.sort_by(|x, y| y.on_cpu_us.total_cmp(&x.on_cpu_us));
    by_name
}

/// (p50, p99) of each leg of the replies, in µs: `to_write`, from the probe's publish call to
/// the subject's publish call (the DDS source timestamp of its reply: the probe's send path,
/// the wire, the subject's receive path and its work); `to_receive`, from there to the probe's
/// RustDDS event loop receiving the reply (the subject's send path and the wire); `to_take`,
/// from there to the probe's receiver thread taking it (the probe's own hand-off).
#[derive(Clone, Copy, Debug)]
pub struct LegStats {
    pub to_write: (f64, f64),
    pub to_receive: (f64, f64),
    pub to_take: (f64, f64),
}

/// The legs of the replies on `reply` to wrenches `0..n` of phase `tag` sent to `sent_to`.
pub fn legs(p: &Probe, sent_to: Subject, reply: Subject, tag: i32, n: usize) -> Option<LegStats> {
    let (mut w, mut r, mut t) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let stamp = Time {
            sec: tag,
            nanosec: i as u32,
        };
        let (Some(sent), Some(l)) = (
            p.sent_wall[sent_to.index()].get(&stamp),
            p.col.legs[reply.index()].get(&stamp),
        ) else {
            continue;
        };
        let (Some(written), Some(received)) = (l.written, l.received) else {
            continue;
        };
        w.push((written - sent) as f64 / 1e3);
        r.push((received - written) as f64 / 1e3);
        t.push((l.taken - received) as f64 / 1e3);
    }
    let pcts = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        (at(0.5), at(0.99))
    };
    (!w.is_empty()).then(|| LegStats {
        to_write: pcts(w),
        to_receive: pcts(r),
        to_take: pcts(t),
    })
}

/// A reply slower than this is listed in [`Row::slow`] (for tracing the tail).
pub const SLOW: Duration = Duration::from_millis(1);

/// Latency stats of the wrenches `sends` (sequence = index) of phase `tag`.
pub fn evaluate(col: &Collector, s: Subject, tag: i32, sends: &[Instant], scenario: &str) -> Row {
    let replies = &col.replies[s.index()];
    let mut lat: Vec<Duration> = Vec::with_capacity(sends.len());
    let mut drops = 0;
    let mut slow = Vec::new();
    for (i, sent) in sends.iter().enumerate() {
        match replies.get(&Time {
            sec: tag,
            nanosec: i as u32,
        }) {
            Some(at) => {
                let l = at.saturating_duration_since(*sent);
                if l > DROP_AFTER {
                    drops += 1;
                }
                if l > SLOW {
                    slow.push((sent.saturating_duration_since(sends[0]).as_secs_f64(), l));
                }
                lat.push(l);
            }
            None => drops += 1,
        }
    }
    lat.sort_unstable();
    let pct =
        |q: f64| (!lat.is_empty()).then(|| lat[((lat.len() - 1) as f64 * q).round() as usize]);
    Row {
        scenario: scenario.into(),
        subject: s,
        sent: sends.len(),
        answered: lat.len(),
        p50: pct(0.50),
        p99: pct(0.99),
        max: lat.last().copied(),
        drops,
        skipped: None,
        rejected: None,
        slow,
        legs: None,
        threads: Vec::new(),
    }
}

/// Publishes to `s` at `rate` for `dur` as wrenches `0..` of phase `tag`, on a fixed
/// schedule. After a late wake-up the probe catches up, but never sends two wrenches closer
/// than `min_gap` periods (0 for the flood; ½ otherwise, so a stall of the probe cannot hand
/// the subject two wrenches at once, which the node would rightly coalesce).
pub fn run_rate(
    p: &mut Probe,
    s: Subject,
    tag: i32,
    rate: f64,
    dur: Duration,
    min_gap: f64,
) -> Vec<Instant> {
    let n = (rate * dur.as_secs_f64()).round() as u32;
    let period = Duration::from_secs_f64(1.0 / rate);
    let gap = period.mul_f64(min_gap);
    let mut due = Instant::now() + Duration::from_millis(1);
    let mut sends: Vec<Instant> = Vec::with_capacity(n as usize);
    for i in 0..n {
        if let Some(last) = sends.last() {
            due = (due + period).max(*last + gap);
        }
        let now = Instant::now();
        if due > now {
            thread::sleep(due - now);
        }
        sends.push(p.publish(s, tag, i));
        if i % 256 == 0 {
            p.col.pump();
        }
    }
    sends
}

/// Sends a wrench every 50 ms until one comes back (discovery done, both ways).
pub fn handshake(
    p: &mut Probe,
    s: Subject,
    tag: i32,
    timeout: Duration,
    mut proc: Option<&mut Proc>,
) -> Result<Duration, String> {
    let t0 = Instant::now();
    let deadline = t0 + timeout;
    let mut seq = 0u32;
    while Instant::now() < deadline {
        if let Some(proc) = proc.as_mut() {
            proc.check_alive()?;
        }
        p.publish(s, tag, seq);
        let replies_to = seq;
        seq += 1;
        let wait = (Instant::now() + Duration::from_millis(50)).min(deadline);
        let got = p.col.until(wait, |c| {
            (0..=replies_to).any(|i| {
                c.replies[s.index()].contains_key(&Time {
                    sec: tag,
                    nanosec: i,
                })
            })
        });
        if got.is_ok() {
            return Ok(t0.elapsed());
        }
    }
    Err(format!(
        "the {} never answered any of {seq} wrenches on {} with a thrust_command carrying its stamp within {timeout:?} \
         (messages seen from it: {}; {})\n{}",
        s.label(),
        s.wrench_topic(),
        p.col.commands[s.index()],
        p.discovery_of(s),
        proc.map_or(String::new(), |p| p.log_tail())
    ))
}

/// Tags (`header.stamp.sec`) of the phases; all distinct, so replies never mix.
pub struct Tags(pub i32);
impl Tags {
    pub fn next(&mut self) -> i32 {
        self.0 += 1;
        self.0
    }
}

/// 400 Hz and 1 kHz, each after a warm-up, against `s`; with `pid`, the scheduling of that
/// process's threads over each ([`Row::threads`]).
pub fn rate_scenarios(
    p: &mut Probe,
    s: Subject,
    pid: Option<u32>,
    tags: &mut Tags,
    rows: &mut Vec<Row>,
) {
    for (label, rate) in [("400 Hz", 400.0), ("1 kHz", 1000.0)] {
        let warm = tags.next();
        let sends = run_rate(p, s, warm, rate, WARM_UP, 0.5);
        p.col.settle(*sends.last().unwrap() + DROP_AFTER);
        let before = p.col.status;
        let tag = tags.next();
        let sched_before = pid.map(thread_sched).unwrap_or_default();
        let sends = run_rate(p, s, tag, rate, MEASURE, 0.5);
        // The counters after the replies, before the settle's idle time.
        let last = *sends.last().unwrap();
        p.col.settle(last + Duration::from_millis(20));
        let sched_after = pid.map(thread_sched).unwrap_or_default();
        p.col.settle(last + DROP_AFTER + Duration::from_millis(100));
        let mut row = evaluate(
            &p.col,
            s,
            tag,
            &sends,
            &format!("{label} x {} s", MEASURE.as_secs()),
        );
        row.legs = legs(p, s, s, tag, sends.len());
        row.threads = per_wrench(&sched_before, &sched_after, sends.len());
        if s == Subject::Node {
            if let (Some(b), Some(a)) = (before, p.col.status) {
                row.skipped = Some(a.0 - b.0);
                row.rejected = Some(a.1 - b.1);
            }
        }
        let scenario = row.scenario.clone();
        rows.push(row);
        if s == Subject::Node {
            // The same wrenches, timed at the node's achieved_wrench: the C++ peer's output.
            let mut achieved = evaluate(&p.col, Subject::NodeAchieved, tag, &sends, &scenario);
            achieved.legs = legs(p, s, Subject::NodeAchieved, tag, sends.len());
            rows.push(achieved);
        }
    }
}

/// Absorbs what arrives for `d`.
pub fn p_settle(p: &mut Probe, d: Duration) {
    p.col.settle(Instant::now() + d);
}
