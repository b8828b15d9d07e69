//! An exclusive lock on an output folder for the whole run: a file `.mazerl.lock` inside it, held
//! with an OS file lock (`flock`, through `fs4`) and holding the owner's pid. The OS drops the lock
//! when the process ends, however it ends (`kill -9` too), so a stale lock file never blocks a
//! retry; the file itself stays (removing it would let a third process lock a new file while a
//! second still holds the old one).

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The lock file's name inside a locked folder.
pub const LOCK_FILE: &str = ".mazerl.lock";

/// A held folder lock; dropping it (or the process ending) releases it.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    path: PathBuf,
}

impl FolderLock {
    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Locks folder `dir` (which must exist) for this process. `flag` names the option that chose the
/// folder (`--out`) in the refusal: when another process holds it, the error names that process's
/// pid and the fix.
pub fn lock_dir(dir: &Path, flag: &str) -> Result<FolderLock> {
    let path = dir.join(LOCK_FILE);
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| Error::io(&path, e))?;
    match fs4::FileExt::try_lock(&file) {
        Ok(()) => {}
        Err(fs4::TryLockError::WouldBlock) => {
            let mut text = String::new();
            let _ = file.read_to_string(&mut text);
            let holder = match text.trim().parse::<u32>() {
                Ok(pid) => format!("another mazerl process (pid {pid})"),
                Err(_) => "another mazerl process".to_string(),
            };
            return Err(Error::invalid(
                flag,
                format!(
                    "{} is in use by {holder}; wait for it to finish, or choose another {flag}",
                    dir.display()
                ),
            ));
        }
        Err(fs4::TryLockError::Error(e)) => return Err(Error::io(&path, e)),
    }
    let pid = format!("{}\n", std::process::id());
    file.set_len(0)
        .and_then(|_| file.rewind())
        .and_then(|_| file.write_all(pid.as_bytes()))
        .and_then(|_| file.sync_all())
        .map_err(|e| Error::io(&path, e))?;
    Ok(FolderLock { _file: file, path })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_with_the_holders_pid_and_freed_on_drop() {
        let d = std::env::temp_dir().join(format!("mazerl-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let held = lock_dir(&d, "--out").unwrap();
        // flock locks belong to the open file description: a second open in this process conflicts.
        let e = lock_dir(&d, "--out").unwrap_err().to_string();
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        assert!(e.contains("--out"), "{e}");
        drop(held);
        assert!(lock_dir(&d, "--out").is_ok());
    }
}
