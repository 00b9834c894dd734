//! RustDDS's threads: kept out of the way of signals, and watched.
//!
//! RustDDS 0.15.1 ends its event loop and its discovery thread when their `epoll_wait` returns
//! EINTR (`rtps/dp_event_loop.rs`: "dp_event_loop poll failed", `discovery/discovery.rs`:
//! "Failed in waiting of poll in discovery"). The participant then neither receives nor sends,
//! and nothing else says so: the node would go on running, deaf and mute. Two things interrupt
//! that wait:
//! - a signal handled on one of those threads. A process-directed signal goes to any thread
//!   that does not block it, so the node's own SIGINT and SIGTERM handlers may run there: for
//!   example the second SIGINT of a Ctrl-C under `ros2 launch`, when the main thread is busy
//!   with the first. (The latency bench's probe lost its event loop to a SIGCHLD.)
//! - the process being stopped and continued: Ctrl-Z and `fg`, a debugger or `strace -p`
//!   attaching, a paused container. Linux interrupts `epoll_wait` then whatever the mask.
//!
//! So [`create`] builds the participant with every asynchronous signal blocked on the calling
//! thread: RustDDS's threads, created meanwhile, inherit that mask, so no asynchronous signal
//! is ever delivered to them. The calling thread's own mask is restored afterwards. And the
//! returned [`Watch`] tells when those threads have ended anyway (a stop and continue), so
//! that the node stops with an error that says why, for its supervisor (`respawn`, systemd) to
//! restart it.

use std::collections::BTreeSet;

/// Signals that are never blocked: those the kernel raises for a fault of the thread itself.
const SYNCHRONOUS: [libc::c_int; 6] = [
    libc::SIGSEGV,
    libc::SIGBUS,
    libc::SIGFPE,
    libc::SIGILL,
    libc::SIGTRAP,
    libc::SIGSYS,
];

/// The threads a participant started in [`create`].
#[derive(Debug, Default)]
pub struct Watch {
    /// (thread id, its name as read when the participant was built) of each.
    threads: Vec<(u32, String)>,
}

impl Watch {
    /// What the watched threads that have ended did (`event loop`, `discovery thread`), if
    /// any has ended. A thread whose state cannot be read (other than by its absence) counts
    /// as running.
    pub fn ended(&self) -> Option<Vec<String>> {
        let mut gone: Vec<String> = self
            .threads
            .iter()
            .filter(|(tid, name)| match thread_name(*tid) {
                Ok(now) => now != *name, // another thread since, under the same id
                Err(e) => e.kind() == std::io::ErrorKind::NotFound,
            })
            .map(|(_, name)| role(name))
            .collect();
        gone.sort();
        gone.dedup();
        (!gone.is_empty()).then_some(gone)
    }

    /// How many threads are watched (none where `/proc` is not available).
    pub fn len(&self) -> usize {
        self.threads.len()
    }

    pub fn is_empty(&self) -> bool {
        self.threads.is_empty()
    }
}

/// What a RustDDS thread does, from its name (which Linux cuts to 15 bytes).
fn role(name: &str) -> String {
    if name.starts_with("RustDDS Partici") {
        "event loop".into()
    } else if name.starts_with("RustDDS discove") {
        "discovery thread".into()
    } else {
        format!("thread '{name}'")
    }
}

/// One participant built with signals blocked at a time in the process: the threads [`create`]
/// watches are those that appeared meanwhile with the whole blocked mask, which only its
/// calling thread passes on then (other tests' probes in the same process build theirs
/// through [`with_signals_blocked`], which takes this lock too).
static CREATING: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn creating() -> std::sync::MutexGuard<'static, ()> {
    CREATING.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `build` (which creates a DDS participant) with every asynchronous signal blocked on
/// this thread, so that the threads it starts inherit the mask; then restores this thread's
/// mask and returns what `build` returned with a [`Watch`] of the threads it started.
///
/// RustDDS 0.15.1's `build` returns once its threads have started and named themselves (it
/// waits for each), so their names are known here.
pub fn create<T>(build: impl FnOnce() -> T) -> (T, Watch) {
    let _one = creating();
    let before = task_ids();
    let (built, mask) = blocked(|| (build(), blocked_mask(gettid())));
    let threads = task_ids()
        .difference(&before)
        .filter(|&&tid| mask.is_some() && blocked_mask(tid) == mask)
        .filter_map(|&tid| Some((tid, thread_name(tid).ok()?)))
        .collect();
    (built, Watch { threads })
}

/// Runs `f` with every asynchronous signal blocked on this thread, then restores the mask
/// (also if `f` panics). For participants whose threads are not watched (tests, the bench).
pub fn with_signals_blocked<T>(f: impl FnOnce() -> T) -> T {
    let _one = creating();
    blocked(f)
}

fn blocked<T>(f: impl FnOnce() -> T) -> T {
    /// Puts the saved mask back when dropped.
    struct Restore(libc::sigset_t);
    impl Drop for Restore {
        fn drop(&mut self) {
            // SAFETY: `self.0` is the mask pthread_sigmask returned; this only sets this
            // thread's mask.
            unsafe {
                libc::pthread_sigmask(libc::SIG_SETMASK, &self.0, std::ptr::null_mut());
            }
        }
    }
    // SAFETY: sigset_t is plain data, initialised by sigfillset/sigdelset before use; the
    // calls only read and write the sets passed and this thread's mask.
    let _restore = unsafe {
        let mut all: libc::sigset_t = std::mem::zeroed();
        libc::sigfillset(&mut all);
        for s in SYNCHRONOUS {
            libc::sigdelset(&mut all, s);
        }
        let mut old: libc::sigset_t = std::mem::zeroed();
        // Cannot fail with a valid `how` and valid pointers.
        libc::pthread_sigmask(libc::SIG_BLOCK, &all, &mut old);
        Restore(old)
    };
    f()
}

fn gettid() -> u32 {
    // SAFETY: gettid has no preconditions.
    unsafe { libc::gettid() as u32 }
}

/// The blocked signals of thread `tid` of this process (`SigBlk` in its status).
fn blocked_mask(tid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/self/task/{tid}/status")).ok()?;
    let hex = status.lines().find_map(|l| l.strip_prefix("SigBlk:"))?;
    u64::from_str_radix(hex.trim(), 16).ok()
}

/// The ids of this process's threads (empty without `/proc`).
fn task_ids() -> BTreeSet<u32> {
    std::fs::read_dir("/proc/self/task")
        .map(|d| {
            d.flatten()
                .filter_map(|e| e.file_name().to_str()?.parse().ok())
                .collect()
        })
        .unwrap_or_default()
}

/// The name of thread `tid` of this process; `NotFound` once it has ended.
fn thread_name(tid: u32) -> std::io::Result<String> {
    std::fs::read_to_string(format!("/proc/self/task/{tid}/comm")).map(|s| s.trim_end().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blocked(tid: u32) -> u64 {
        blocked_mask(tid).expect("SigBlk of a thread")
    }

    fn bit(sig: libc::c_int) -> u64 {
        1 << (sig - 1)
    }

    fn this_tid() -> u32 {
        gettid()
    }

    #[test]
    fn threads_started_inside_block_every_asynchronous_signal_and_the_caller_gets_its_mask_back() {
        let caller = this_tid();
        let before = blocked(caller);
        let (tx, rx) = std::sync::mpsc::channel();
        let (stop_tx, stop_rx) = std::sync::mpsc::channel::<()>();
        let (handle, _) = create(|| {
            std::thread::Builder::new()
                .name("RustDDS test".into())
                .spawn(move || {
                    tx.send(this_tid()).unwrap();
                    let _ = stop_rx.recv();
                })
                .unwrap()
        });
        let child = rx.recv().unwrap();
        let mask = blocked(child);
        for sig in [
            libc::SIGINT,
            libc::SIGTERM,
            libc::SIGCHLD,
            libc::SIGHUP,
            libc::SIGUSR1,
            libc::SIGPIPE,
            libc::SIGALRM,
            libc::SIGWINCH,
        ] {
            assert_ne!(mask & bit(sig), 0, "signal {sig} not blocked: {mask:x}");
        }
        for sig in SYNCHRONOUS {
            assert_eq!(mask & bit(sig), 0, "fault signal {sig} blocked: {mask:x}");
        }
        assert_eq!(
            blocked(caller),
            before,
            "the caller's mask was not restored"
        );
        stop_tx.send(()).unwrap();
        handle.join().unwrap();
    }

    #[test]
    fn the_watch_names_a_thread_of_the_participant_that_has_ended_and_ignores_the_others() {
        use std::sync::mpsc::channel;
        // Another thread, with an ordinary mask, starts a thread while `create` runs.
        let (go_tx, go_rx) = channel::<()>();
        let (other_up_tx, other_up_rx) = channel::<()>();
        let (other_stop_tx, other_stop_rx) = channel::<()>();
        let starter = std::thread::spawn(move || {
            go_rx.recv().unwrap();
            std::thread::Builder::new()
                .name("not dds".into())
                .spawn(move || {
                    other_up_tx.send(()).unwrap();
                    let _ = other_stop_rx.recv();
                })
                .unwrap()
        });
        let (stop_tx, stop_rx) = channel::<()>();
        let (up_tx, up_rx) = channel::<()>();
        let (dds, watch) = create(|| {
            let dds = std::thread::Builder::new()
                .name("RustDDS ending".into())
                .spawn(move || {
                    up_tx.send(()).unwrap();
                    let _ = stop_rx.recv();
                })
                .unwrap();
            go_tx.send(()).unwrap();
            up_rx.recv().unwrap();
            other_up_rx.recv().unwrap();
            dds
        });
        let other = starter.join().unwrap();
        assert_eq!(watch.len(), 1, "{watch:?}");
        assert_eq!(watch.ended(), None);
        stop_tx.send(()).unwrap();
        dds.join().unwrap();
        assert_eq!(
            watch.ended(),
            Some(vec!["thread 'RustDDS ending'".to_string()])
        );
        other_stop_tx.send(()).unwrap();
        other.join().unwrap();
    }
}
