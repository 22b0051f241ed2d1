//! One copy of a study task at a time: `tasks/<name>/task.lock`, held while the task runs.
//!
//! Slurm may start a task twice (a job requeued after its node was declared lost while the first
//! copy still runs, or an index submitted again by hand while it runs); two copies would rename
//! each other's recording to `run.partial-N.mcap` and write the same `run.mcap`. The lock is a
//! small JSON file naming its holder: pid, host, the process's start (so that a recycled pid is
//! not mistaken for the holder) and the Slurm job, if any. It is created atomically — written
//! under a unique name, then hard-linked to `task.lock`, which fails if the lock exists, on local
//! and network file systems alike — and removed when the task ends, by error or not.
//!
//! A lock outlives its holder only when the holder was killed (SIGKILL, a lost node). On the
//! same host a lock whose process is gone — no such pid, or a pid that started at another time or
//! in another boot — is stale and taken over with a warning. A lock held on another host cannot
//! be checked from here: the second copy is refused, with a message saying how to clear it.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use super::StudyError;

/// The lock file's name in a task's directory.
pub const LOCK_FILE: &str = "task.lock";

/// Who holds a task's lock.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Holder {
    pub pid: u32,
    pub host: String,
    /// When the lock was taken, seconds since the Unix epoch.
    pub started_unix: u64,
    /// The process's start in clock ticks since boot (Linux /proc/PID/stat field 22) and the
    /// boot's id, when known: with the pid they identify the process even after pid reuse.
    pub process_start: Option<u64>,
    pub boot_id: Option<String>,
    /// SLURM_JOB_ID (and the array task) of the holder, when it ran under Slurm.
    pub slurm_job: Option<String>,
}

impl Holder {
    /// This process.
    pub fn this_process() -> Holder {
        let pid = std::process::id();
        Holder {
            pid,
            host: hostname(),
            started_unix: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            process_start: process_start(pid),
            boot_id: boot_id(),
            slurm_job: slurm_job(),
        }
    }

    /// Whether the holder's process is certainly gone: it held the lock on this host, and no
    /// process with its pid runs, or the one that does started at another moment or in another
    /// boot. False when that cannot be known (another host, no /proc).
    pub fn is_stale(&self) -> bool {
        if self.host != hostname() {
            return false;
        }
        if let (Some(a), Some(b)) = (&self.boot_id, boot_id())
            && *a != b
        {
            return true;
        }
        if !Path::new("/proc/self").exists() {
            return false;
        }
        match process_start(self.pid) {
            None => true,
            Some(now) => self.process_start.is_some_and(|then| then != now),
        }
    }

    fn describe(&self) -> String {
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let mut s = format!(
            "pid {} on host {}, since {} (Unix time, {} s ago)",
            self.pid,
            self.host,
            self.started_unix,
            now.saturating_sub(self.started_unix)
        );
        if let Some(job) = &self.slurm_job {
            s.push_str(&format!(", Slurm job {job}"));
        }
        s
    }
}

/// A held lock; dropping it removes the lock file.
#[derive(Debug)]
pub struct TaskLock {
    path: PathBuf,
    holder: Holder,
    /// Set when a stale lock was taken over: what it said.
    pub took_over: Option<String>,
}

impl TaskLock {
    /// Takes the lock of task `name` in its directory `task_dir` (which must exist): refuses
    /// when a live process holds it, takes over a stale one.
    pub fn acquire(task_dir: &Path, name: &str) -> Result<TaskLock, StudyError> {
        let path = task_dir.join(LOCK_FILE);
        let holder = Holder::this_process();
        let text = serde_json::to_string(&holder).map_err(|e| super::io(&path, e))?;
        let mut took_over = None;
        // Two rounds: the second after removing a stale lock.
        for _ in 0..2 {
            if create_exclusive(&path, &text, holder.pid)? {
                return Ok(TaskLock {
                    path,
                    holder,
                    took_over,
                });
            }
            let existing = std::fs::read_to_string(&path).unwrap_or_default();
            let Ok(other) = serde_json::from_str::<Holder>(&existing) else {
                return Err(StudyError::Locked {
                    name: name.to_string(),
                    lock: path.clone(),
                    holder: format!("an unreadable lock ({:?})", truncate(&existing, 120)),
                });
            };
            if !other.is_stale() {
                return Err(StudyError::Locked {
                    name: name.to_string(),
                    lock: path.clone(),
                    holder: other.describe(),
                });
            }
            // Move the stale lock aside (atomically), and check it is still the one judged
            // stale: a copy that took it over in between must keep its own.
            let aside = task_dir.join(format!("{LOCK_FILE}.stale-{}", holder.pid));
            std::fs::rename(&path, &aside).map_err(|e| super::io(&path, e))?;
            let moved = std::fs::read_to_string(&aside).unwrap_or_default();
            if moved != existing {
                let _ = std::fs::hard_link(&aside, &path);
                let _ = std::fs::remove_file(&aside);
                continue;
            }
            let _ = std::fs::remove_file(&aside);
            let note = format!(
                "task {name}: took over the stale lock {} of {} (that process is gone: killed, or \
                 its node rebooted)",
                path.display(),
                other.describe()
            );
            eprintln!("warning: {note}");
            took_over = Some(note);
        }
        Err(StudyError::Locked {
            name: name.to_string(),
            lock: path.clone(),
            holder: "another copy that took over the same stale lock".into(),
        })
    }

    /// Who holds it (this process).
    pub fn holder(&self) -> &Holder {
        &self.holder
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for TaskLock {
    fn drop(&mut self) {
        // Only our own lock: never one a takeover put in its place.
        let ours = std::fs::read_to_string(&self.path)
            .ok()
            .and_then(|t| serde_json::from_str::<Holder>(&t).ok())
            .is_some_and(|h| h == self.holder);
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Creates `path` with `text` unless it exists: written under a unique name first, then
/// hard-linked into place (atomic, fails if `path` exists). Ok(false) when it exists.
fn create_exclusive(path: &Path, text: &str, pid: u32) -> Result<bool, StudyError> {
    let tmp = path.with_extension(format!("lock.new-{pid}"));
    std::fs::write(&tmp, text).map_err(|e| super::io(&tmp, e))?;
    let linked = std::fs::hard_link(&tmp, path);
    let _ = std::fs::remove_file(&tmp);
    match linked {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(false),
        Err(e) => Err(super::io(path, e)),
    }
}

fn truncate(s: &str, n: usize) -> String {
    s.chars().take(n).collect()
}

/// This machine's name (Linux: the kernel's; else $HOSTNAME), or "unknown-host".
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok().filter(|s| !s.is_empty()))
        .unwrap_or_else(|| "unknown-host".into())
}

/// Start time of process `pid` in clock ticks since boot (field 22 of /proc/PID/stat), None
/// when there is no such process (or no /proc).
fn process_start(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: count after its end.
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(19)?.parse().ok()
}

fn boot_id() -> Option<String> {
    std::fs::read_to_string("/proc/sys/kernel/random/boot_id")
        .ok()
        .map(|s| s.trim().to_string())
}

fn slurm_job() -> Option<String> {
    let job = std::env::var("SLURM_JOB_ID").ok()?;
    Some(match std::env::var("SLURM_ARRAY_TASK_ID") {
        Ok(t) => format!("{job} (array task {t})"),
        Err(_) => job,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_is_live_and_a_gone_pid_on_this_host_is_stale() {
        let me = Holder::this_process();
        assert!(!me.is_stale(), "{me:?}");
        if !Path::new("/proc/self/stat").exists() {
            return;
        }
        assert!(me.process_start.is_some());
        // A pid above the kernel's maximum (4194304) never runs.
        let gone = Holder {
            pid: 4_194_305,
            ..me.clone()
        };
        assert!(gone.is_stale());
        // A live pid that started at another moment is a recycled pid.
        let recycled = Holder {
            process_start: me.process_start.map(|t| t + 1),
            ..me.clone()
        };
        assert!(recycled.is_stale());
        // Another host cannot be checked.
        let elsewhere = Holder {
            host: format!("{}-elsewhere", me.host),
            ..gone
        };
        assert!(!elsewhere.is_stale());
    }

    #[test]
    fn a_second_lock_is_refused_naming_the_holder_and_dropping_frees_it() {
        let tmp = tempfile::tempdir().expect("temp dir");
        let first = TaskLock::acquire(tmp.path(), "0001-probe").expect("free");
        let err = TaskLock::acquire(tmp.path(), "0001-probe").expect_err("held");
        let msg = err.to_string();
        for part in [
            "0001-probe",
            LOCK_FILE,
            &format!("pid {}", std::process::id()),
            &hostname(),
            "remove",
        ] {
            assert!(msg.contains(part), "{part:?} missing from {msg}");
        }
        drop(first);
        assert!(!tmp.path().join(LOCK_FILE).exists());
        let again = TaskLock::acquire(tmp.path(), "0001-probe").expect("free again");
        assert!(again.took_over.is_none());
    }
}
