//! Which waiting wrenches are allocated: what a wrench is worth to control is its age, not its
//! place in the queue.
//!
//! When the node's loop wakes it takes every wrench waiting in its reader, oldest first. Each is
//! allocated in order, so that a scheduling stall costs no command, except a wrench that was
//! received more than `wrench_max_age` ago (RustDDS's receive time, `MessageInfo::
//! received_timestamp`): that one is skipped and counted in `skipped_count`. The newest wrench
//! is always allocated, however old, so the last command is always for the newest wrench.
//!
//! This replaces a rule by count (more than 3 waiting: only the newest), which skipped wrenches
//! after any stall of more than three input periods, 7.5 ms at 400 Hz: 1.2-1.5 % of them on a
//! quiet machine (the rclcpp comparison of docs/benchmarks.md). A flood is bounded elsewhere
//! (`super::pacer`).

use std::time::Duration;

/// How many of the waiting wrenches, oldest first, to skip: those received more than
/// `max_age` before `now_ns`, save the newest. `received_ns` holds each wrench's receive time
/// in ns since the epoch, oldest first; `None` (unknown) counts as young. The skipped wrenches
/// are always a prefix: a later wrench was received no earlier.
pub fn stale_prefix(received_ns: &[Option<i64>], now_ns: i64, max_age: Duration) -> usize {
    let Some((_newest, older)) = received_ns.split_last() else {
        return 0;
    };
    let max_ns = i64::try_from(max_age.as_nanos()).unwrap_or(i64::MAX);
    older
        .iter()
        .take_while(|r| r.is_some_and(|t| now_ns.saturating_sub(t) > max_ns))
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    #[test]
    fn young_wrenches_are_all_allocated_however_many() {
        let now = 1_000 * MS;
        let waiting: Vec<Option<i64>> =
            (0..50).map(|k| Some(now - 10 * MS + k * MS / 10)).collect();
        assert_eq!(stale_prefix(&waiting, now, Duration::from_millis(20)), 0);
    }

    #[test]
    fn old_wrenches_are_skipped_but_never_the_newest() {
        let now = 1_000 * MS;
        let waiting = [
            Some(now - 40 * MS),
            Some(now - 30 * MS),
            Some(now - 5 * MS),
            Some(now - MS),
        ];
        assert_eq!(stale_prefix(&waiting, now, Duration::from_millis(20)), 2);
        let all_old = [
            Some(now - 90 * MS),
            Some(now - 80 * MS),
            Some(now - 70 * MS),
        ];
        assert_eq!(
            stale_prefix(&all_old, now, Duration::from_millis(20)),
            2,
            "the newest is kept"
        );
        assert_eq!(
            stale_prefix(&[Some(now - 900 * MS)], now, Duration::from_millis(20)),
            0
        );
        assert_eq!(stale_prefix(&[], now, Duration::from_millis(20)), 0);
    }

    #[test]
    fn the_bound_itself_is_young_and_unknown_times_are_young() {
        let now = 1_000 * MS;
        let at_bound = [Some(now - 20 * MS), Some(now)];
        assert_eq!(stale_prefix(&at_bound, now, Duration::from_millis(20)), 0);
        let unknown = [None, Some(now - 90 * MS), Some(now)];
        assert_eq!(
            stale_prefix(&unknown, now, Duration::from_millis(20)),
            0,
            "a prefix only"
        );
        // A receive time after now (another clock's step) is young.
        assert_eq!(
            stale_prefix(&[Some(now + MS), Some(now)], now, Duration::from_millis(20)),
            0
        );
    }
}
