//! The one table at the end, the comparisons and the targets.

use std::fmt::Write as _;
use std::time::{Duration, Instant};

use crate::measure::Row;
use crate::phases::{Flood, RssPhase};
use crate::probe::{ReaderQos, Subject};
use crate::{DROP_AFTER, FLAT_KB, RSS_AT, TARGET_P50, TARGET_P99, TARGET_RATIO, TARGET_RSS_KB};

/// Everything the phases measured.
pub struct Results {
    pub rows: Vec<Row>,
    pub notes: Vec<String>,
    /// (Wrenches sent to the node so far, its VmRSS in kB) after 400 Hz and 1 kHz.
    pub rss_after_rates: (u64, u64),
    pub flood: Flood,
    pub rss: RssPhase,
    /// The node's latest (skipped_count, rejected_count) before it was stopped.
    pub node_status: Option<(u64, u64)>,
    pub peer_ran: bool,
    pub publish_errors: u64,
}

impl Results {
    fn find(&self, scenario: &str, s: Subject) -> Option<&Row> {
        self.rows
            .iter()
            .find(|r| r.scenario.starts_with(scenario) && r.subject == s)
    }

    /// The flood's row.
    fn flood_row(&self) -> &Row {
        self.find("10 kHz", Subject::Node).unwrap()
    }
}

pub fn fmt_us(d: Option<Duration>) -> String {
    match d {
        Some(d) => format!("{:.0}", d.as_secs_f64() * 1e6),
        None => "-".into(),
    }
}

pub fn mb(kb: u64) -> String {
    format!("{:.1} MB", kb as f64 / 1024.0)
}

/// The whole report, as printed.
pub fn render(r: &Results, reader_qos: ReaderQos, t_all: Instant) -> String {
    let mut out = String::new();
    table(&mut out, r, reader_qos);
    let ratios = comparisons(&mut out, r);
    flood(&mut out, r);
    memory(&mut out, r);
    targets(&mut out, r, &ratios);
    let _ = writeln!(out, "total {:.1} s", t_all.elapsed().as_secs_f64());
    out
}

/// One row per scenario and subject.
fn table(out: &mut String, r: &Results, reader_qos: ReaderQos) {
    let _ = writeln!(
        out,
        "\nend-to-end latency, wrench publish -> thrust_command receipt (µs); drop = no command within {} ms; probe readers {}",
        DROP_AFTER.as_millis(),
        reader_qos.label()
    );
    let _ = writeln!(
        out,
        "{:<18} {:<11} {:>6} {:>8} {:>8} {:>8} {:>8} {:>6} {:>8} {:>8}",
        "scenario",
        "subject",
        "sent",
        "answered",
        "p50",
        "p99",
        "max",
        "drops",
        "skipped",
        "rejected"
    );
    for row in &r.rows {
        let opt = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
        let _ = writeln!(
            out,
            "{:<18} {:<11} {:>6} {:>8} {:>8} {:>8} {:>8} {:>6} {:>8} {:>8}",
            row.scenario,
            row.subject.label(),
            row.sent,
            row.answered,
            fmt_us(row.p50),
            fmt_us(row.p99),
            fmt_us(row.max),
            row.drops,
            opt(row.skipped),
            opt(row.rejected)
        );
    }
}

/// Node p50 against the peer's and against the one-hop floor; the ratios at 400 Hz, 1 kHz.
fn comparisons(out: &mut String, r: &Results) -> Vec<Option<f64>> {
    let mut ratios = Vec::new();
    for sc in ["400 Hz", "1 kHz"] {
        let ratio = match (
            r.find(sc, Subject::Node).and_then(|r| r.p50),
            r.find(sc, Subject::Peer).and_then(|r| r.p50),
        ) {
            (Some(n), Some(p)) => Some(n.as_secs_f64() / p.as_secs_f64()),
            _ => None,
        };
        let _ = writeln!(
            out,
            "ratio node p50 / peer p50 at {sc:<6}: {}",
            ratio.map_or("n/a".to_string(), |r| format!("{r:.3}"))
        );
        ratios.push(ratio);
    }
    for sc in ["400 Hz", "1 kHz"] {
        if let (Some(n), Some(h)) = (
            r.find(sc, Subject::Node).and_then(|r| r.p50),
            r.find(sc, Subject::Hop).and_then(|r| r.p50),
        ) {
            let _ = writeln!(
                out,
                "floor at {sc:<6}: a round trip is 2 DDS hops = 2 x {} µs; node p50 minus that: {:.0} µs",
                fmt_us(Some(h)),
                (n.as_secs_f64() - 2.0 * h.as_secs_f64()) * 1e6
            );
        }
    }
    ratios
}

/// Where the flood's wrenches went.
fn flood(out: &mut String, r: &Results) {
    let flood = r.flood_row();
    let skipped = flood.skipped.unwrap_or(0);
    let lost = (flood.sent as u64)
        .saturating_sub(flood.answered as u64 + skipped + flood.rejected.unwrap_or(0));
    let _ = writeln!(
        out,
        "flood: sent {} at {:.0} Hz; the node answered {}, skipped_count +{} (superseded by a newer wrench), rejected +{}, \
         neither (lost before the node) {}; {} allocation_status messages",
        flood.sent,
        r.flood.achieved_rate,
        flood.answered,
        skipped,
        flood.rejected.unwrap_or(0),
        lost,
        r.flood.statuses
    );
}

/// The node's memory over the run, then the probe's failures and the notes.
fn memory(out: &mut String, r: &Results) {
    let _ = writeln!(
        out,
        "node VmRSS at start {}; after 400 Hz + 1 kHz ({} wrenches) {}; after the 2 s flood ({}) {}",
        mb(r.rss.start),
        r.rss_after_rates.0,
        mb(r.rss_after_rates.1),
        r.flood.rss_after.0,
        mb(r.flood.rss_after.1)
    );
    let _ = writeln!(
        out,
        "RSS phase: flood at {:.0} Hz for {:.1} s; per 10^5 wrenches (all phases): wrenches so far, VmRSS, answered / sent, skipped",
        r.rss.achieved_rate,
        r.rss.duration.as_secs_f64()
    );
    for c in &r.rss.chunks {
        let _ = writeln!(
            out,
            "  {:>8} {:>9}  {:>6} / {:<6} {}",
            c.sent_total,
            mb(c.rss_kb),
            c.answered,
            c.sent,
            c.skipped.map_or("-".to_string(), |s| s.to_string())
        );
    }
    let _ = writeln!(
        out,
        "node VmHWM (peak RSS) {}; node skipped_count total {}",
        mb(r.rss.hwm),
        r.node_status.map_or("-".to_string(), |s| s.0.to_string())
    );
    if r.publish_errors > 0 {
        let _ = writeln!(out, "probe: {} publish calls failed", r.publish_errors);
    }
    for n in &r.notes {
        let _ = writeln!(out, "note: {n}");
    }
}

/// Each target: met, NOT MET, or n/a (the peer did not run).
fn targets(out: &mut String, r: &Results, ratios: &[Option<f64>]) {
    let mut verdicts: Vec<(String, Option<bool>)> = Vec::new();
    let node_rows: Vec<&Row> = ["400 Hz", "1 kHz"]
        .iter()
        .filter_map(|s| r.find(s, Subject::Node))
        .collect();
    verdicts.push((
        format!("node p50 <= {} µs (400 Hz, 1 kHz)", TARGET_P50.as_micros()),
        Some(
            node_rows
                .iter()
                .all(|r| r.p50.is_some_and(|d| d <= TARGET_P50)),
        ),
    ));
    verdicts.push((
        format!("node p99 <= {} ms (400 Hz, 1 kHz)", TARGET_P99.as_millis()),
        Some(
            node_rows
                .iter()
                .all(|r| r.p99.is_some_and(|d| d <= TARGET_P99)),
        ),
    ));
    verdicts.push((
        "node: no drop at 400 Hz (before and after the 10^6 flood)".into(),
        Some(
            r.rows
                .iter()
                .filter(|row| row.subject == Subject::Node && row.scenario.starts_with("400 Hz"))
                .all(|row| row.drops == 0),
        ),
    ));
    verdicts.push((
        format!("node p50 <= {TARGET_RATIO} x peer p50 (400 Hz, 1 kHz)"),
        if r.peer_ran {
            Some(ratios.iter().all(|r| r.is_some_and(|r| r <= TARGET_RATIO)))
        } else {
            None
        },
    ));
    let flood = r.flood_row();
    let skipped = flood.skipped.unwrap_or(0);
    verdicts.push((
        format!(
            "flood: bounded latency (p99 <= {} ms, max <= {} ms) and skipping counted",
            TARGET_P99.as_millis(),
            DROP_AFTER.as_millis()
        ),
        Some(
            flood.p99.is_some_and(|d| d <= TARGET_P99)
                && flood.max.is_some_and(|d| d <= DROP_AFTER)
                && skipped > 0,
        ),
    ));
    let rss_max = r
        .rss
        .chunks
        .iter()
        .map(|c| c.rss_kb)
        .max()
        .unwrap_or(0)
        .max(r.rss.hwm);
    let flat = match (r.rss.at(RSS_AT[0]), r.rss.at(RSS_AT[1])) {
        (Some(a), Some(b)) => b <= a + FLAT_KB,
        _ => false,
    };
    verdicts.push((
        format!(
            "node RSS <= {} (peak) and flat (10^6 <= 10^5 + {})",
            mb(TARGET_RSS_KB),
            mb(FLAT_KB)
        ),
        Some(rss_max <= TARGET_RSS_KB && flat),
    ));
    let _ = writeln!(out, "targets:");
    for (what, ok) in &verdicts {
        let v = match ok {
            Some(true) => "met",
            Some(false) => "NOT MET",
            None => "n/a",
        };
        let _ = writeln!(out, "  {v:<8} {what}");
    }
}
