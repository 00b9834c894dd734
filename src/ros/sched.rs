//! `realtime_priority` and `cpu_affinity`: how the node's threads are scheduled.
//!
//! Applied to the thread that runs the node before it creates its DDS participant, so that
//! every thread created after it (RustDDS's event loop and discovery, the timers) inherits the
//! policy, the priority and the CPUs (Linux threads inherit them from their creator; Rust's
//! threads keep glibc's `PTHREAD_INHERIT_SCHED`). The process's other threads (the signal
//! thread, a test harness that embeds the node) are left as they are.
//!
//! A setting the system refuses is a warning, not a failure: the node runs, ordinarily
//! scheduled, and `/diagnostics` (`scheduling`) says what it got.

use crate::config::Scheduling;

/// What the node's threads got, for the log and `/diagnostics`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Applied {
    /// As `/diagnostics` shows it: `SCHED_FIFO 50, CPUs [1]`, `SCHED_OTHER, any CPU`.
    pub summary: String,
    /// Why a setting was not applied, if one was not.
    pub warning: Option<String>,
}

/// Applies `wanted` to the calling thread (and so to the threads it creates after).
pub fn apply(wanted: &Scheduling) -> Applied {
    let mut problems = Vec::new();
    if !wanted.cpu_affinity.is_empty() {
        // What this process may use (a cpuset or `taskset` can narrow it below what is online).
        let allowed = get_affinity().unwrap_or_default();
        match set_affinity(&wanted.cpu_affinity) {
            Err(e) => problems.push(format!(
                "cpu_affinity {:?} not applied ({e}): this process may use CPUs {allowed:?}, and the \
                 node's threads keep them",
                wanted.cpu_affinity
            )),
            Ok(()) => {
                // The kernel takes any set that overlaps the allowed CPUs and drops the rest.
                let got = get_affinity().unwrap_or_default();
                let dropped: Vec<usize> = wanted
                    .cpu_affinity
                    .iter()
                    .copied()
                    .filter(|c| !got.contains(c))
                    .collect();
                if !dropped.is_empty() {
                    problems.push(format!(
                        "cpu_affinity {:?}: CPUs {dropped:?} are not available to this process \
                         (it may use {allowed:?}); the node's threads run on {got:?}",
                        wanted.cpu_affinity
                    ));
                }
            }
        }
    }
    if wanted.realtime_priority > 0 {
        if let Err(e) = set_fifo(wanted.realtime_priority) {
            let p = wanted.realtime_priority;
            problems.push(format!(
                "realtime_priority {p} not applied: SCHED_FIFO refused ({e}); it needs CAP_SYS_NICE \
                 (root, or `setcap cap_sys_nice+ep` on the binary) or an rtprio limit of at least {p} \
                 (`ulimit -r`, or `@group - rtprio {p}` in /etc/security/limits.conf); \
                 the node runs with ordinary scheduling"
            ));
        }
    }
    Applied {
        summary: current(),
        warning: (!problems.is_empty()).then(|| problems.join("; ")),
    }
}

/// The calling thread's policy, priority and CPUs.
fn current() -> String {
    // SAFETY: plain syscalls on the calling thread; `param` and `set` are valid for writing.
    let (policy, priority) = unsafe {
        let mut policy = 0;
        let mut param: libc::sched_param = std::mem::zeroed();
        if libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) != 0 {
            return "unknown".into();
        }
        (policy, param.sched_priority)
    };
    let policy = match policy {
        libc::SCHED_FIFO => format!("SCHED_FIFO {priority}"),
        libc::SCHED_RR => format!("SCHED_RR {priority}"),
        libc::SCHED_OTHER => "SCHED_OTHER".into(),
        libc::SCHED_BATCH => "SCHED_BATCH".into(),
        libc::SCHED_IDLE => "SCHED_IDLE".into(),
        p => format!("policy {p}"),
    };
    let cpus = match get_affinity() {
        Some(cpus) if Some(cpus.len()) == online_cpus() => "any CPU".to_string(),
        Some(cpus) => format!("CPUs {cpus:?}"),
        None => "CPUs unknown".into(),
    };
    format!("{policy}, {cpus}")
}

fn set_fifo(priority: u8) -> Result<(), std::io::Error> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: `param` is a valid sched_param; the thread is the calling one.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::from_raw_os_error(r))
    }
}

fn set_affinity(cpus: &[usize]) -> Result<(), std::io::Error> {
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET is given indices below
    // CPU_SETSIZE (the config refuses others); 0 is the calling thread.
    let r = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

fn get_affinity() -> Option<Vec<usize>> {
    // SAFETY: `set` is valid for writing; 0 is the calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return None;
        }
        Some(
            (0..libc::CPU_SETSIZE as usize)
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect(),
        )
    }
}

fn online_cpus() -> Option<usize> {
    // SAFETY: sysconf has no memory effects.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).ok().filter(|&n| n > 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In a thread of its own: the test harness's threads keep their scheduling.
    fn in_thread(wanted: Scheduling) -> (Applied, String) {
        std::thread::spawn(move || {
            let applied = apply(&wanted);
            // A thread created after inherits what was applied.
            let child = std::thread::spawn(current).join().expect("child");
            (applied, child)
        })
        .join()
        .expect("thread")
    }

    #[test]
    fn nothing_asked_changes_nothing() {
        let (applied, child) = in_thread(Scheduling::default());
        assert_eq!(applied.warning, None);
        assert!(
            applied.summary.starts_with("SCHED_OTHER"),
            "{}",
            applied.summary
        );
        assert_eq!(child, applied.summary);
    }

    #[test]
    fn affinity_is_applied_and_inherited() {
        let first = get_affinity().expect("affinity")[0];
        let (applied, child) = in_thread(Scheduling {
            realtime_priority: 0,
            cpu_affinity: vec![first],
        });
        assert_eq!(applied.warning, None);
        let expect = if online_cpus() == Some(1) {
            "any CPU".to_string()
        } else {
            format!("CPUs [{first}]")
        };
        assert!(applied.summary.ends_with(&expect), "{}", applied.summary);
        assert_eq!(child, applied.summary);
    }

    #[test]
    fn an_offline_cpu_is_a_warning_and_no_affinity() {
        let allowed = get_affinity().expect("affinity");
        let (applied, _) = in_thread(Scheduling {
            realtime_priority: 0,
            cpu_affinity: vec![1023],
        });
        let warning = applied.warning.expect("a warning");
        assert!(
            warning.contains("cpu_affinity [1023] not applied"),
            "{warning}"
        );
        assert!(
            warning.contains(&format!("may use CPUs {allowed:?}")),
            "{warning}"
        );
        assert!(
            applied.summary.starts_with("SCHED_OTHER"),
            "{}",
            applied.summary
        );
    }

    /// Of a list that is partly available, the kernel keeps the part: said, not silent.
    #[test]
    fn cpus_not_available_are_named_and_the_rest_applied() {
        let first = get_affinity().expect("affinity")[0];
        let (applied, child) = in_thread(Scheduling {
            realtime_priority: 0,
            cpu_affinity: vec![first, 1023],
        });
        let warning = applied.warning.expect("a warning");
        assert!(
            warning.contains("CPUs [1023] are not available"),
            "{warning}"
        );
        assert!(warning.contains(&format!("run on [{first}]")), "{warning}");
        assert_eq!(child, applied.summary);
    }

    /// SCHED_FIFO is granted (root, CAP_SYS_NICE, an rtprio limit) or refused with the
    /// reason; either way the summary says what the thread has, and a child inherits it.
    #[test]
    fn fifo_is_applied_or_refused_with_the_reason() {
        let (applied, child) = in_thread(Scheduling {
            realtime_priority: 10,
            cpu_affinity: Vec::new(),
        });
        match &applied.warning {
            None => assert!(
                applied.summary.starts_with("SCHED_FIFO 10"),
                "{}",
                applied.summary
            ),
            Some(w) => {
                assert!(w.contains("realtime_priority 10 not applied"), "{w}");
                assert!(w.contains("CAP_SYS_NICE"), "{w}");
                assert!(
                    applied.summary.starts_with("SCHED_OTHER"),
                    "{}",
                    applied.summary
                );
            }
        }
        assert_eq!(child, applied.summary);
    }
}
