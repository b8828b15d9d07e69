//! Every file mazerl writes goes through here: [`write_file`] writes a temporary file beside the
//! target (a name no other writer uses), fsyncs it, renames it over the target and fsyncs the
//! folder, so a crash or a full disk leaves the old file or the new one, never half of one. A path
//! that is not a regular file (a device such as `/dev/stdout`, a FIFO) is written in place, and a
//! symlink is followed to its target. [`check_output`] refuses paths that cannot be written before
//! any work starts, so a long run is never lost to a typo in its output path.
//!
//! Also here: [`npy`] arrays, CSV tables from serde rows ([`write_csv`]).

pub mod lock;
pub mod npy;

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::Serialize;

use crate::error::{Error, Result};

/// The file a path names once symlinks are followed (the target of a dangling symlink too), at
/// most 32 links deep.
pub fn resolve(path: &Path) -> Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..32 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = std::fs::read_link(&p).map_err(|e| Error::io(&p, e))?;
                p = match p.parent() {
                    Some(dir) if target.is_relative() => dir.join(target),
                    _ => target,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(Error::invalid(path.display().to_string(), "is a chain of more than 32 symlinks"))
}

/// Whether `path` (resolved) is something other than a regular file that exists: a device, a
/// FIFO or a socket, which are written in place.
fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// The folder a file at `path` lands in.
fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// A temporary name beside `path` that no other process or thread of this one uses.
fn temp_beside(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path.file_name().map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    parent_of(path).join(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

/// Checks, before any work, that a file can be written at `path`: not a folder, its folder
/// exists, and a file can be created there (a device or FIFO must open for writing).
pub fn check_output(path: &Path) -> Result<()> {
    let target = resolve(path)?;
    let shown = path.display().to_string();
    if target.is_dir() {
        return Err(Error::invalid(shown, "is a folder; give a file name"));
    }
    if is_special(&target) {
        return OpenOptions::new().write(true).open(&target).map(|_| ()).map_err(|e| Error::io(path, e));
    }
    let dir = parent_of(&target);
    if !dir.is_dir() {
        return Err(Error::invalid(
            shown,
            format!("its folder {} does not exist; create it first or choose another path", dir.display()),
        ));
    }
    let probe = temp_beside(&target);
    match OpenOptions::new().write(true).create_new(true).open(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(Error::io(path, e)),
    }
}

/// Checks, before any work, that `dir` is a folder or can be made one: not a file, not a dangling
/// symlink, not under a file.
pub fn check_dir(dir: &Path) -> Result<()> {
    let shown = dir.display().to_string();
    match std::fs::symlink_metadata(dir) {
        Ok(_) if dir.is_dir() => Ok(()),
        Ok(m) if m.file_type().is_symlink() && !dir.exists() => {
            Err(Error::invalid(shown, "is a symlink to nothing; remove it or choose another folder"))
        }
        Ok(_) => Err(Error::invalid(shown, "is a file, not a folder; choose another folder")),
        // It will be made with its missing parents: the nearest one that exists must be a folder.
        Err(_) => match dir.ancestors().skip(1).find(|a| !a.as_os_str().is_empty() && a.exists()) {
            Some(a) if !a.is_dir() => Err(Error::invalid(
                shown,
                format!("{} is a file, so no folder can be made under it", a.display()),
            )),
            _ => Ok(()),
        },
    }
}

/// Makes folder `dir` (and its parents) if it does not exist; see [`check_dir`].
pub fn make_dir(dir: &Path) -> Result<()> {
    check_dir(dir)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Writes `bytes` to `path` whole or not at all (see the module docs); errors name `path`, never
/// the temporary file, which is removed.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let target = resolve(path)?;
    if is_special(&target) {
        let mut f = OpenOptions::new().write(true).open(&target).map_err(|e| Error::io(path, e))?;
        return f.write_all(bytes).and_then(|_| f.flush()).map_err(|e| Error::io(path, e));
    }
    let tmp = temp_beside(&target);
    let written = (|| {
        let mut f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, &target)
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    sync_dir(&target);
    Ok(())
}

/// Makes a rename or a new file in `path`'s folder durable (not every platform can open a folder).
pub fn sync_dir(path: &Path) {
    if let Ok(d) = File::open(parent_of(path)) {
        let _ = d.sync_all();
    }
}

/// The CSV text of `rows` (a header row from the first row's field names; `None` fields empty).
pub fn csv_text<T: Serialize>(rows: impl IntoIterator<Item = T>) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| Error::invalid("csv", e.to_string()))?;
    }
    w.into_inner().map_err(|e| Error::invalid("csv", e.to_string()))
}

/// Writes `rows` as CSV to `path` ([`write_file`]).
pub fn write_csv<T: Serialize>(path: &Path, rows: impl IntoIterator<Item = T>) -> Result<()> {
    write_file(path, &csv_text(rows)?)
}

/// Writes `value` as pretty JSON to `path` ([`write_file`]).
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::invalid("json", e.to_string()))? + "\n";
    write_file(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("mazerl-io-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn writes_replace_whole_files_and_leave_no_temp() {
        let d = dir("replace");
        let f = d.join("a.txt");
        write_file(&f, b"one").unwrap();
        write_file(&f, b"two").unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "a temporary file was left");
    }

    #[test]
    fn symlinks_are_followed_and_kept() {
        let d = dir("link");
        let target = d.join("target.txt");
        std::fs::write(&target, b"old").unwrap();
        let link = d.join("link.txt");
        std::os::unix::fs::symlink("target.txt", &link).unwrap();
        write_file(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        // A dangling link creates its target.
        let dangling = d.join("dangling.txt");
        std::os::unix::fs::symlink("made.txt", &dangling).unwrap();
        write_file(&dangling, b"x").unwrap();
        assert_eq!(std::fs::read(d.join("made.txt")).unwrap(), b"x");
    }

    #[test]
    fn special_files_are_written_in_place() {
        assert!(write_file(Path::new("/dev/null"), b"x").is_ok());
        use std::os::unix::fs::FileTypeExt;
        assert!(std::fs::metadata("/dev/null").unwrap().file_type().is_char_device());
        let e = write_file(Path::new("/dev/full"), b"x").unwrap_err().to_string();
        assert!(e.starts_with("/dev/full:"), "{e}");
        assert!(!std::fs::metadata("/dev/full").unwrap().is_file(), "/dev/full was replaced");
    }

    #[test]
    fn outputs_are_checked_before_work() {
        let d = dir("check");
        assert!(check_output(&d.join("ok.npy")).is_ok());
        let e = check_output(&d.join("missing/w.safetensors")).unwrap_err().to_string();
        assert!(e.contains("does not exist"), "{e}");
        assert!(check_output(&d).unwrap_err().to_string().contains("is a folder"));
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0, "the probe was left");
    }
}
