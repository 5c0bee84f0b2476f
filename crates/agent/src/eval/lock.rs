//! The results folder's lock: one evaluation at a time writes into a folder.
//!
//! `DIR/.lock` is locked with the operating system's exclusive file lock (`flock` on Unix,
//! `LockFileEx` on Windows) for as long as the evaluation runs, and holds the holder's pid,
//! host and start time for the message a second evaluation prints. The OS releases the lock
//! when the holder exits, however it exits (`kill -9` included), so a lock left behind by a dead
//! process never blocks: the file may stay, its lock does not. The file is never deleted (a
//! process that opened it just before the deletion would lock a file nobody else sees).

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside the results folder.
pub const LOCK_FILE: &str = ".lock";

/// Why the results folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error(
        "results folder {dir} is in use by another evaluation ({holder}); two evaluations \
         writing into one folder duplicate records and corrupt logs. Wait for it to finish \
         (or stop it), or give another --out folder. The lock is {lock} and goes away when \
         that process exits, even if it is killed"
    )]
    Busy {
        dir: PathBuf,
        lock: PathBuf,
        holder: String,
    },
    #[error("cannot lock the results folder {dir}")]
    Io {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Who holds a lock, as written into the lock file.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LockHolder {
    pub pid: u32,
    pub host: String,
    /// When the holder took the lock: UTC, RFC 3339.
    pub started: String,
    /// The same as seconds since the Unix epoch.
    pub started_unix: u64,
}

impl LockHolder {
    fn this_process() -> Self {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        Self {
            pid: std::process::id(),
            host: host_name(),
            started: utc_rfc3339(now),
            started_unix: now,
        }
    }
}

impl std::fmt::Display for LockHolder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "pid {} on {}, running since {}",
            self.pid, self.host, self.started
        )
    }
}

/// An exclusive lock on a results folder, released on drop (or when the process ends).
#[derive(Debug)]
pub struct ResultsLock {
    dir: PathBuf,
    _file: File,
}

impl ResultsLock {
    /// Locks `dir` (created if missing) or fails at once, naming the holder, when another
    /// process (or another lock in this process) holds it.
    pub fn acquire(dir: &Path) -> Result<Self, LockError> {
        let io = |source: std::io::Error| LockError::Io {
            dir: dir.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        let path = dir.join(LOCK_FILE);
        // not truncated on open: the holder's details must survive a failed attempt
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                let holder = match serde_json::from_str::<LockHolder>(text.trim()) {
                    Ok(h) => h.to_string(),
                    Err(_) => "a process that has not written its details yet".into(),
                };
                return Err(LockError::Busy {
                    dir: dir.to_path_buf(),
                    lock: path,
                    holder,
                });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        // ours: replace whatever a previous (finished or killed) holder left
        let holder = serde_json::to_string(&LockHolder::this_process())
            .map_err(|e| io(std::io::Error::other(e)))?;
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        writeln!(file, "{holder}").map_err(io)?;
        file.flush().map_err(io)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            _file: file,
        })
    }

    /// The locked folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Whether this lock covers `dir` (the same folder, however it is spelled).
    pub fn covers(&self, dir: &Path) -> bool {
        match (self.dir.canonicalize(), dir.canonicalize()) {
            (Ok(a), Ok(b)) => a == b,
            _ => self.dir == dir,
        }
    }
}

fn host_name() -> String {
    let from_file = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty());
    from_file
        .or_else(|| std::env::var("HOSTNAME").ok())
        .or_else(|| std::env::var("COMPUTERNAME").ok())
        .unwrap_or_else(|| "unknown host".into())
}

/// Seconds since the Unix epoch as `YYYY-MM-DDTHH:MM:SSZ`.
fn utc_rfc3339(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // civil from days (Howard Hinnant's algorithm)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates() {
        assert_eq!(utc_rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_rfc3339(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_rfc3339(1_781_485_384), "2026-06-15T01:03:04Z");
    }

    #[test]
    fn a_second_lock_on_a_folder_fails_naming_the_holder_and_a_released_one_is_free() {
        let dir = tempfile::tempdir().unwrap();
        let first = ResultsLock::acquire(dir.path()).unwrap();
        let e = ResultsLock::acquire(dir.path()).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, LockError::Busy { .. }), "{msg}");
        assert!(
            msg.contains(&format!("pid {}", std::process::id()))
                && msg.contains("running since")
                && msg.contains("another --out"),
            "{msg}"
        );
        drop(first);
        let again = ResultsLock::acquire(dir.path()).unwrap();
        assert!(again.covers(dir.path()));
    }
}
