//! The node's allocation budget: at most [`ALLOCATION_RATE`] allocations a second on average,
//! in bursts of up to [`ALLOCATION_BURST`]. It bounds the node's memory under a wrench flood.
//!
//! Why: every allocation publishes three reliable samples (`thrust_command`,
//! `allocation_status`, `achieved_wrench`), and a RustDDS 0.15.1 writer keeps every sample,
//! acknowledged or not, until its cache-cleaning timer runs (every 6 s, `rtps/writer.rs`;
//! `ResourceLimits` does not change that, see docs/reliability.md, "Memory"). With reliable readers the
//! node's memory is therefore about 6 s × its publishing rate × ~1.4 kB, which is ~75 MB at the
//! ~9 kHz it reaches when flooded. At this budget it stays under 30 MB.
//!
//! Policy: a wrench that arrives while the budget is spent is held, not dropped; a newer one
//! supersedes it (counted in `skipped_count`, as a backlog is), and the held wrench is
//! allocated as soon as the budget allows (within `1 / ALLOCATION_RATE`). So the last wrench
//! of any burst is always allocated, and inputs at up to the rate are never skipped.

use std::time::{Duration, Instant};

/// Average allocations per second the node performs at most (1.25 × a 1 kHz control loop).
pub const ALLOCATION_RATE: f64 = 1250.0;
/// Allocations the node may perform back to back once it has been idle (0.1 s at the rate).
pub const ALLOCATION_BURST: f64 = 125.0;

/// A token bucket: `burst` tokens, refilled at `rate` a second.
#[derive(Clone, Debug)]
pub struct Budget {
    rate: f64,
    burst: f64,
    tokens: f64,
    at: Instant,
}

impl Budget {
    /// A full bucket.
    pub fn new(rate: f64, burst: f64, now: Instant) -> Budget {
        Budget {
            rate,
            burst: burst.max(1.0),
            tokens: burst.max(1.0),
            at: now,
        }
    }

    fn refill(&mut self, now: Instant) {
        let dt = now.saturating_duration_since(self.at).as_secs_f64();
        self.tokens = (self.tokens + dt * self.rate).min(self.burst);
        self.at = self.at.max(now);
    }

    /// Spends one token if there is one.
    pub fn try_take(&mut self, now: Instant) -> bool {
        self.refill(now);
        // (The tolerance keeps a timer set to `ready_at` from waking a hair too early.)
        if self.tokens >= 1.0 - 1e-9 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }

    /// When the next token will be there (`now` if it is).
    pub fn ready_at(&self, now: Instant) -> Instant {
        let dt = now.saturating_duration_since(self.at).as_secs_f64();
        let missing = 1.0 - (self.tokens + dt * self.rate).min(self.burst);
        if missing <= 0.0 {
            now
        } else {
            now + Duration::from_secs_f64(missing / self.rate)
        }
    }
}

/// Items (wrenches) paced by a [`Budget`]: each goes out at once while the budget lasts;
/// otherwise the newest is held until it does, the older held one counted as superseded.
/// Every item goes out with the count of items superseded before it.
#[derive(Debug)]
pub struct Pacer<T> {
    budget: Budget,
    held: Option<(T, u64)>,
}

impl<T> Pacer<T> {
    pub fn new(budget: Budget) -> Pacer<T> {
        Pacer { budget, held: None }
    }

    /// The node's budget ([`ALLOCATION_RATE`], [`ALLOCATION_BURST`]).
    pub fn for_node(now: Instant) -> Pacer<T> {
        Pacer::new(Budget::new(ALLOCATION_RATE, ALLOCATION_BURST, now))
    }

    /// `item` arrived, after `superseded` items dropped in its favour: it, to process now,
    /// or `None` (held). A held older item is superseded by it either way.
    pub fn offer(&mut self, now: Instant, item: T, superseded: u64) -> Option<(T, u64)> {
        let superseded = superseded + self.held.take().map_or(0, |(_, s)| s + 1);
        if self.budget.try_take(now) {
            Some((item, superseded))
        } else {
            self.held = Some((item, superseded));
            None
        }
    }

    /// When the held item may go ([`Pacer::release`]); `None` if nothing is held.
    pub fn due(&self, now: Instant) -> Option<Instant> {
        self.held.as_ref().map(|_| self.budget.ready_at(now))
    }

    /// The held item, if the budget now allows it.
    pub fn release(&mut self, now: Instant) -> Option<(T, u64)> {
        if self.held.is_some() && self.budget.try_take(now) {
            self.held.take()
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(t0: Instant, ms: f64) -> Instant {
        t0 + Duration::from_secs_f64(ms / 1000.0)
    }

    #[test]
    fn inputs_at_the_rate_are_never_held() {
        // 1 kHz for 10 s against a 1.25 kHz budget with a 2-token burst: every item goes out.
        let t0 = Instant::now();
        let mut p = Pacer::new(Budget::new(1250.0, 2.0, t0));
        for i in 0..10_000u32 {
            assert_eq!(
                p.offer(ms(t0, f64::from(i)), i, 0),
                Some((i, 0)),
                "item {i}"
            );
        }
    }

    #[test]
    fn a_burst_beyond_the_budget_is_held_and_its_newest_goes_out_when_due() {
        // Burst of 3 tokens, 1 kHz: 10 items at the same instant. The first 3 go out, items
        // 3..=8 are each superseded by the next, and 9 is held with 6 superseded before it.
        let t0 = Instant::now();
        let mut p = Pacer::new(Budget::new(1000.0, 3.0, t0));
        let out: Vec<_> = (0..10).filter_map(|i| p.offer(t0, i, 0)).collect();
        assert_eq!(out, vec![(0, 0), (1, 0), (2, 0)]);
        // Next token after 1 ms: not before.
        let due = p.due(t0).expect("item 9 is held");
        assert_eq!(due, ms(t0, 1.0));
        assert_eq!(p.release(ms(t0, 0.5)), None);
        assert_eq!(p.release(due), Some((9, 6)));
        assert_eq!(p.due(due), None, "nothing held any more");
    }

    #[test]
    fn counts_superseded_before_an_item_carry_over_when_it_is_superseded() {
        // A backlog's 4 skipped items arrive with item 1, which is held and then superseded by
        // item 2: item 2 goes out with 4 + 1 superseded.
        let t0 = Instant::now();
        let mut p = Pacer::new(Budget::new(1000.0, 1.0, t0));
        assert_eq!(p.offer(t0, 0, 0), Some((0, 0)));
        assert_eq!(p.offer(t0, 1, 4), None);
        assert_eq!(p.offer(ms(t0, 1.0), 2, 0), Some((2, 5)));
    }

    #[test]
    fn a_flood_is_paced_to_the_rate() {
        // 10 kHz for 2 s against 1 kHz with a 100-token burst: 100 + 2000 go out (± 1), and
        // every other item is superseded, so out + superseded = in.
        let t0 = Instant::now();
        let mut p = Pacer::new(Budget::new(1000.0, 100.0, t0));
        let (mut out, mut superseded) = (0u64, 0u64);
        for i in 0..20_000u32 {
            let now = ms(t0, f64::from(i) * 0.1);
            if let Some((_, s)) = p.release(now) {
                out += 1;
                superseded += s;
            }
            if let Some((_, s)) = p.offer(now, i, 0) {
                out += 1;
                superseded += s;
            }
        }
        let end = ms(t0, 2000.0);
        if let Some((_, s)) = p.release(p.due(end).unwrap_or(end)) {
            out += 1;
            superseded += s;
        }
        assert!((2099..=2101).contains(&out), "{out} went out");
        assert_eq!(out + superseded, 20_000);
    }

    #[test]
    fn the_budget_refills_only_up_to_the_burst() {
        let t0 = Instant::now();
        let mut b = Budget::new(1000.0, 5.0, t0);
        let later = t0 + Duration::from_secs(60);
        let taken = (0..10).filter(|_| b.try_take(later)).count();
        assert_eq!(taken, 5);
        assert_eq!(b.ready_at(later), ms(later, 1.0));
    }
}
