//! The processes measured: started with their output in a log, stopped with SIGINT, killed
//! if still running when dropped; their memory from /proc.

use std::fs::File;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use crate::STOP_TIMEOUT;

/// A child process that is killed if still running when dropped.
pub struct Proc {
    what: String,
    child: Child,
    log: PathBuf,
}

impl Proc {
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    pub fn log_tail(&self) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(15)..].join("\n    ");
        format!(
            "{} log {} (last lines):\n    {}",
            self.what,
            self.log.display(),
            tail
        )
    }

    /// `Err` with the exit status and log tail if the process has ended.
    pub fn check_alive(&mut self) -> Result<(), String> {
        match self.child.try_wait() {
            Ok(Some(st)) => Err(format!(
                "{} exited early ({st})\n{}",
                self.what,
                self.log_tail()
            )),
            _ => Ok(()),
        }
    }

    /// SIGINT, then up to `STOP_TIMEOUT` for it to end (then SIGKILL).
    pub fn stop(mut self) -> Result<ExitStatus, String> {
        let _ = Command::new("kill")
            .arg("-INT")
            .arg(self.pid().to_string())
            .status();
        let deadline = Instant::now() + STOP_TIMEOUT;
        while Instant::now() < deadline {
            if let Ok(Some(st)) = self.child.try_wait() {
                return Ok(st);
            }
            thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        Err(format!(
            "{} did not end within {STOP_TIMEOUT:?} of SIGINT (killed)",
            self.what
        ))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

pub fn spawn(what: &str, mut cmd: Command, log: PathBuf) -> Result<Proc, String> {
    let out = File::create(&log).map_err(|e| format!("cannot create {}: {e}", log.display()))?;
    let err = out.try_clone().map_err(|e| e.to_string())?;
    let child = cmd
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .spawn()
        .map_err(|e| format!("cannot start {what}: {e}"))?;
    Ok(Proc {
        what: what.into(),
        child,
        log,
    })
}

/// (VmRSS, VmHWM) of `pid` in kB.
pub fn rss_kb(pid: u32) -> Result<(u64, u64), String> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status"))
        .map_err(|e| format!("/proc/{pid}/status: {e}"))?;
    let field = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse::<u64>().ok())
            .ok_or_else(|| format!("no {key} in /proc/{pid}/status"))
    };
    Ok((field("VmRSS:")?, field("VmHWM:")?))
}

/// One thread's scheduler counters (`/proc/<pid>/task/<tid>/schedstat`): ns on a CPU, ns
/// waiting on a run queue to get one, and how many times it was put on a CPU.
#[derive(Clone, Debug)]
pub struct ThreadSched {
    pub tid: u32,
    pub name: String,
    pub on_cpu_ns: u64,
    pub waiting_ns: u64,
    pub runs: u64,
}

/// The counters of every thread of `pid` now (none if it is gone).
pub fn thread_sched(pid: u32) -> Vec<ThreadSched> {
    let Ok(dir) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for entry in dir.flatten() {
        let path = entry.path();
        let Some(tid) = entry.file_name().to_str().and_then(|t| t.parse().ok()) else {
            continue;
        };
        let (Ok(stat), Ok(name)) = (
            std::fs::read_to_string(path.join("schedstat")),
            std::fs::read_to_string(path.join("comm")),
        ) else {
            continue;
        };
        let v: Vec<u64> = stat
            .split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect();
        if let [on_cpu_ns, waiting_ns, runs] = v[..] {
            out.push(ThreadSched {
                tid,
                name: name.trim().to_string(),
                on_cpu_ns,
                waiting_ns,
                runs,
            });
        }
    }
    out
}
