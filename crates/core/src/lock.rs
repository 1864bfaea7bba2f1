//! A lock on a run directory, so that one process at a time trains it.
//!
//! The lock is the file [`LOCK_FILE`] in the directory, created exclusively
//! (`create_new`: of two processes that try at once, one wins) and holding
//! the owner's pid. [`RunLock`] removes it when dropped. A lock whose pid is
//! not a live process (Linux: `/proc/<pid>/stat` missing or a zombie) was
//! left by a process that died without dropping it, and is taken over.
//!
//! **Hand-off.** The grid runner takes a run's lock itself, so that two grid
//! runners never prepare the same run, then starts `rpsa train`/`rpsa resume`
//! on it with [`HANDOFF_ENV`] set to its own pid. The child's
//! [`RunLock::acquire_handed`] accepts a lock held by that pid and rewrites it
//! with its own; the parent [`RunLock::hand_off`]s its lock (keeps the file),
//! and after the child exits removes the lock with [`release_handed`] if it
//! still names the parent or the child. At every moment the file names a live
//! process that owns the run, so nobody else starts it: no double run, and
//! since the child never waits for the lock, no deadlock.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::fsio::atomic_write;

/// The lock file in a run directory.
pub const LOCK_FILE: &str = "run.lock";

/// Environment variable through which a parent that holds a run's lock hands
/// it to the child it starts on that run (the parent's pid).
pub const HANDOFF_ENV: &str = "RPSA_RUN_LOCK_HANDOFF";

/// A lock file without a readable pid this young is another process's lock
/// being written, not a stale one.
const GRACE: Duration = Duration::from_secs(10);

/// Why a run directory could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error(
        "{} is in use by process {pid} (lock file {}); wait for it to finish, or stop that process",
        dir.display(), lock.display()
    )]
    Held {
        dir: PathBuf,
        pid: u32,
        lock: PathBuf,
    },
    #[error(
        "{} is being locked by another process right now (lock file {} has no pid yet); try again",
        dir.display(), lock.display()
    )]
    Busy { dir: PathBuf, lock: PathBuf },
    #[error(transparent)]
    Fs(#[from] crate::FsError),
    #[error("cannot lock {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Is process `pid` alive? (Linux: `/proc/<pid>`, a zombie counts as dead;
/// elsewhere assume it is.)
pub fn pid_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
            Ok(s) => !s
                .rsplit(')')
                .next()
                .is_some_and(|rest| rest.trim_start().starts_with('Z')),
            Err(_) => false,
        }
    } else {
        true
    }
}

/// The pid a lock file names, if it exists and names one.
fn read_pid(lock: &Path) -> Option<u32> {
    read_lock(lock).0
}

/// The pid and the start time a lock file names (either may be missing:
/// garbage, or a lock written before the start time was recorded).
fn read_lock(lock: &Path) -> (Option<u32>, Option<u64>) {
    let Ok(text) = std::fs::read_to_string(lock) else {
        return (None, None);
    };
    let mut w = text.split_whitespace();
    let pid = w.next().and_then(|t| t.parse().ok());
    (pid, pid.and(w.next().and_then(|t| t.parse().ok())))
}

/// When process `pid` started (field 22 of `/proc/<pid>/stat`, clock ticks
/// since boot): with the pid, what tells a holder from a later process
/// that got its pid.
fn start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat.rsplit(')')
        .next()?
        .split_whitespace()
        .nth(19)?
        .parse()
        .ok()
}

/// Whether process `pid` runs this program (the `rpsa` binary, or a Python
/// with the `rpsa` extension loaded): its memory maps name an `rpsa` file.
/// Where the maps cannot be read, it is assumed to.
fn runs_rpsa(pid: u32) -> bool {
    pid == std::process::id()
        || std::fs::read_to_string(format!("/proc/{pid}/maps")).map_or(true, |m| m.contains("rpsa"))
}

/// Whether the lock's `pid` (started at `start`, when recorded) still holds
/// it: the process is alive and is the one that wrote it (the same start
/// time, or, for a lock without one, a process of this program).
fn holds(pid: u32, start: Option<u64>) -> bool {
    if !pid_alive(pid) {
        return false;
    }
    match (start, start_time(pid)) {
        (Some(a), Some(b)) => a == b,
        _ => runs_rpsa(pid),
    }
}

/// What this process writes into a lock: its pid and start time.
fn lock_text() -> String {
    let me = std::process::id();
    match start_time(me) {
        Some(t) => format!("{me} {t}\n"),
        None => format!("{me}\n"),
    }
}

/// The live process holding `dir`'s lock, if any.
pub fn holder(dir: &Path) -> Option<u32> {
    match read_lock(&dir.join(LOCK_FILE)) {
        (Some(pid), start) if holds(pid, start) => Some(pid),
        _ => None,
    }
}

/// The pid in [`HANDOFF_ENV`], if set.
pub fn handed_by_env() -> Option<u32> {
    std::env::var(HANDOFF_ENV).ok()?.trim().parse().ok()
}

/// This process's lock on a run directory; removed on drop.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
    /// Remove the file on drop (false once handed off).
    owned: bool,
    /// What a stale lock this one replaced held, for the caller to say.
    took_over: Option<String>,
}

impl RunLock {
    /// Locks `dir` (created if missing) for this process. A live holder is a
    /// [`LockError::Held`] naming its pid and the directory; a dead one's
    /// lock is taken over.
    pub fn acquire(dir: &Path) -> Result<Self, LockError> {
        Self::acquire_handed(dir, None)
    }

    /// [`acquire`](Self::acquire), also taking over a lock held by the live
    /// process `handed_by` (the parent that took it for this process; see
    /// the module docs).
    pub fn acquire_handed(dir: &Path, handed_by: Option<u32>) -> Result<Self, LockError> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| LockError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let lock = dir.join(LOCK_FILE);
        let me = std::process::id();
        let mut took_over = None;
        for _ in 0..3 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&lock)
            {
                Ok(mut f) => {
                    write!(f, "{}", lock_text()).map_err(io(&lock))?;
                    return Ok(Self {
                        path: lock,
                        owned: true,
                        took_over,
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(io(&lock)(e)),
            }
            match read_lock(&lock) {
                (Some(pid), _) if Some(pid) == handed_by && pid != me => {
                    // Handed to us by a live holder that no longer writes it;
                    // nobody else touches a live process's lock.
                    atomic_write(&lock, lock_text().as_bytes())?;
                    return Ok(Self {
                        path: lock,
                        owned: true,
                        took_over: None,
                    });
                }
                (Some(pid), start) if holds(pid, start) => {
                    return Err(LockError::Held {
                        dir: dir.to_path_buf(),
                        pid,
                        lock,
                    });
                }
                (Some(pid), _) => {
                    let why = if pid_alive(pid) {
                        "alive but not the rpsa process that wrote it"
                    } else {
                        "not running"
                    };
                    took_over = Some(format!(
                        "took over {}: it named process {pid}, which is {why}",
                        lock.display()
                    ));
                    remove_stale(&lock, |p| p == Some(pid))?
                }
                (None, _) => {
                    let young = std::fs::metadata(&lock)
                        .and_then(|m| m.modified())
                        .ok()
                        .and_then(|t| t.elapsed().ok())
                        .is_some_and(|age| age < GRACE);
                    if young {
                        return Err(LockError::Busy {
                            dir: dir.to_path_buf(),
                            lock,
                        });
                    }
                    took_over = Some(format!(
                        "took over {}: it named no process (an old, unreadable lock)",
                        lock.display()
                    ));
                    remove_stale(&lock, |p| p.is_none())?;
                }
            }
        }
        // Lost every race for a stale lock: someone else took it meanwhile.
        match read_pid(&lock) {
            Some(pid) => Err(LockError::Held {
                dir: dir.to_path_buf(),
                pid,
                lock,
            }),
            None => Err(LockError::Busy {
                dir: dir.to_path_buf(),
                lock,
            }),
        }
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// When this lock replaced a stale one (its holder gone, its pid now
    /// another program's, or garbage): what it held, to tell the user.
    pub fn took_over(&self) -> Option<&str> {
        self.took_over.as_deref()
    }

    /// Keeps the lock file for a child started with [`HANDOFF_ENV`] set to
    /// this process's pid (see the module docs); clean up with
    /// [`release_handed`] once the child has exited.
    pub fn hand_off(mut self) {
        self.owned = false;
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Only our own lock: a dead holder's may have been taken over since.
        if self.owned && read_pid(&self.path) == Some(std::process::id()) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// After a child that was handed `dir`'s lock has exited: removes the lock
/// if it still names this process (the child never took it) or the child
/// (it died without dropping it). A lock anyone else has taken since stays.
pub fn release_handed(dir: &Path, child: u32) -> Result<(), LockError> {
    let me = std::process::id();
    remove_stale(&dir.join(LOCK_FILE), |p| p == Some(me) || p == Some(child))
}

/// Removes `lock` if its pid still satisfies `stale`, under a short-lived
/// guard file so that of two processes taking over one stale lock, the
/// second cannot remove the lock the first has just created.
fn remove_stale(lock: &Path, stale: impl Fn(Option<u32>) -> bool) -> Result<(), LockError> {
    let guard = lock.with_extension("lock.takeover");
    let io = |source| LockError::Io {
        path: guard.clone(),
        source,
    };
    let created = match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&guard)
    {
        Ok(_) => true,
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            // Held for microseconds by a live process; an old one is a
            // leftover of a process killed inside this function.
            let old = std::fs::metadata(&guard)
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age >= GRACE);
            if old {
                let _ = std::fs::remove_file(&guard);
            }
            false
        }
        Err(e) => return Err(io(e)),
    };
    if created {
        let result = match std::fs::read_to_string(lock) {
            Ok(t) if stale(t.split_whitespace().next().and_then(|w| w.parse().ok())) => {
                std::fs::remove_file(lock).or_else(|e| match e.kind() {
                    std::io::ErrorKind::NotFound => Ok(()),
                    _ => Err(e),
                })
            }
            _ => Ok(()),
        };
        let _ = std::fs::remove_file(&guard);
        result.map_err(|source| LockError::Io {
            path: lock.to_path_buf(),
            source,
        })?;
    } else {
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// pid_max on Linux is at most 2^22: this pid does not exist.
    const DEAD: u32 = 4_194_305;

    #[test]
    fn a_second_lock_fails_naming_the_holder_and_the_dir() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let first = RunLock::acquire(&dir).unwrap();
        let me = std::process::id();
        assert_eq!(holder(&dir), Some(me));
        assert!(first.took_over().is_none());
        let e = RunLock::acquire(&dir).unwrap_err();
        assert!(
            matches!(e, LockError::Held { pid, .. } if pid == me),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("process {me}")) && msg.contains(&dir.display().to_string()),
            "{msg}"
        );
        // Another process took it over meanwhile: dropping ours leaves its file alone.
        std::fs::write(first.path(), format!("{}\n", DEAD)).unwrap();
        drop(first);
        assert_eq!(read_pid(&dir.join(LOCK_FILE)), Some(DEAD));
    }

    /// A lock naming a live process that is not the one that wrote it (a pid
    /// reused by another program: a `sleep` here, or this process with
    /// another start time) is taken over, and says so.
    #[test]
    fn a_live_unrelated_process_lock_is_taken_over_and_says_so() {
        let tmp = tempfile::tempdir().unwrap();
        let lock = tmp.path().join(LOCK_FILE);
        let me = std::process::id();
        let mut other = std::process::Command::new("sleep")
            .arg("30")
            .spawn()
            .unwrap();
        let texts = [format!("{}\n", other.id()), format!("{me} 1\n")];
        for text in texts {
            std::fs::write(&lock, &text).unwrap();
            assert_eq!(holder(tmp.path()), None, "{text}");
            let l = RunLock::acquire(tmp.path()).unwrap();
            let note = l.took_over().unwrap_or_default().to_string();
            assert!(
                note.contains("took over") && note.contains("alive but not"),
                "{note}"
            );
            assert_eq!(read_pid(l.path()), Some(me));
        }
        let _ = other.kill();
        let _ = other.wait();
    }

    #[test]
    fn drop_releases() {
        let tmp = tempfile::tempdir().unwrap();
        let l = RunLock::acquire(tmp.path()).unwrap();
        assert!(tmp.path().join(LOCK_FILE).exists());
        drop(l);
        assert!(!tmp.path().join(LOCK_FILE).exists());
        assert_eq!(holder(tmp.path()), None);
        RunLock::acquire(tmp.path()).unwrap();
    }

    #[test]
    fn a_dead_process_lock_is_taken_over() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join(LOCK_FILE), format!("{DEAD}\n")).unwrap();
        assert_eq!(holder(tmp.path()), None);
        let l = RunLock::acquire(tmp.path()).unwrap();
        assert_eq!(read_pid(l.path()), Some(std::process::id()));
        assert!(!tmp.path().join("run.lock.takeover").exists());
    }

    #[test]
    fn a_young_lock_without_pid_is_busy_an_old_one_stale() {
        let tmp = tempfile::tempdir().unwrap();
        let lock = tmp.path().join(LOCK_FILE);
        std::fs::write(&lock, "").unwrap();
        let e = RunLock::acquire(tmp.path()).unwrap_err();
        assert!(matches!(e, LockError::Busy { .. }), "{e:?}");
        let old = std::time::SystemTime::now() - 2 * GRACE;
        std::fs::File::options()
            .write(true)
            .open(&lock)
            .unwrap()
            .set_modified(old)
            .unwrap();
        RunLock::acquire(tmp.path()).unwrap();
    }

    #[test]
    fn hand_off_to_a_child_and_release() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        // A parent (pid 1 stands for it: alive, not us) holds the lock for us.
        std::fs::write(dir.join(LOCK_FILE), "1\n").unwrap();
        assert!(matches!(
            RunLock::acquire(dir),
            Err(LockError::Held { pid: 1, .. })
        ));
        let child = RunLock::acquire_handed(dir, Some(1)).unwrap();
        assert_eq!(holder(dir), Some(std::process::id()));
        drop(child);
        assert!(!dir.join(LOCK_FILE).exists());

        // The parent's side: a handed-off lock stays; release_handed removes
        // it while it names the parent or the (dead) child, never a third.
        RunLock::acquire(dir).unwrap().hand_off();
        assert_eq!(holder(dir), Some(std::process::id()));
        release_handed(dir, DEAD).unwrap();
        assert!(!dir.join(LOCK_FILE).exists());
        std::fs::write(dir.join(LOCK_FILE), format!("{DEAD}\n")).unwrap();
        release_handed(dir, DEAD).unwrap();
        assert!(!dir.join(LOCK_FILE).exists());
        std::fs::write(dir.join(LOCK_FILE), "1\n").unwrap();
        release_handed(dir, DEAD).unwrap();
        assert_eq!(read_pid(&dir.join(LOCK_FILE)), Some(1));
    }
}
