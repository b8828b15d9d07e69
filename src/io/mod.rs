//! Every file mazerl writes goes through here: [`write_file`] writes a temporary file beside the
//! target (a name no other writer uses), fsyncs it, renames it over the target and fsyncs the
//! folder, so a crash or a full disk leaves the old file or the new one, never half of one. A path
//! that is not a regular file (a device such as `/dev/stdout`, a FIFO) is written in place, opened
//! once, and a symlink is followed to its target. [`check_output`] refuses paths that cannot be
//! written before any work starts, so a long run is never lost to a typo in its output path; it
//! never opens a FIFO (a reader would see the end of its input and go, and the real write would
//! then block or go nowhere).
//!
//! Inputs are read with a size limit ([`read_at_most`], [`read_text`]), so an endless one
//! (`/dev/zero`, a runaway FIFO) is refused instead of filling memory.
//!
//! Also here: [`npy`] arrays, CSV tables from serde rows ([`write_csv`]), and [`staged::Staged`]
//! for a large file written piece by piece that appears whole or not at all.

pub mod lock;
pub mod npy;
pub mod staged;

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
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

/// Whether `path` exists and is something other than a regular file or a folder: a device, a FIFO
/// or a socket, which are written in place. The OS follows symlinks, `/proc` ones too: `/dev/stdout`
/// is whatever file descriptor 1 is (a pipe, a terminal), though its link does not name a path.
fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// Whether this process may write the existing file `path`, asked without opening it (`access`).
#[cfg(unix)]
fn may_write(path: &Path) -> std::io::Result<()> {
    rustix::fs::access(path, rustix::fs::Access::WRITE_OK).map_err(std::io::Error::from)
}

#[cfg(not(unix))]
fn may_write(_path: &Path) -> std::io::Result<()> {
    Ok(())
}

/// The error for a temporary file that cannot be made beside `path` (in `dir`): the real cause,
/// since the target itself may well exist.
fn cannot_create(path: &Path, dir: &Path, e: std::io::Error) -> Error {
    Error::invalid(
        path.display().to_string(),
        format!(
            "cannot create a file in {} ({e}); mazerl writes a new file beside the target and renames it \
             over it, so the folder must take new files; choose another path",
            dir.display()
        ),
    )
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
/// exists, and a file can be created there. A device or FIFO must be writable by this process; it
/// is not opened (see the module docs).
pub fn check_output(path: &Path) -> Result<()> {
    if is_special(path) {
        return may_write(path).map_err(|e| Error::io(path, e));
    }
    let target = resolve(path)?;
    let shown = path.display().to_string();
    if target.is_dir() {
        return Err(Error::invalid(shown, "is a folder; give a file name"));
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
        Err(e) => Err(cannot_create(path, dir, e)),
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
    if is_special(path) {
        let mut f = OpenOptions::new().write(true).open(path).map_err(|e| Error::io(path, e))?;
        return f.write_all(bytes).and_then(|_| f.flush()).map_err(|e| Error::io(path, e));
    }
    let target = resolve(path)?;
    let tmp = temp_beside(&target);
    let mut f = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| cannot_create(path, parent_of(&target), e))?;
    let written = (|| {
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

/// Reads `path` whole when it holds at most `limit` bytes; `Ok(None)` when it holds more, found by
/// reading one byte past the limit (so an endless input such as `/dev/zero` ends there).
pub fn read_at_most(path: &Path, limit: u64) -> std::io::Result<Option<Vec<u8>>> {
    let mut bytes = Vec::new();
    File::open(path)?.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    Ok((bytes.len() as u64 <= limit).then_some(bytes))
}

/// `limit` bytes as a message shows them: `16 MiB`.
pub fn show_bytes(limit: u64) -> String {
    match limit {
        l if l >= 1 << 20 && l % (1 << 20) == 0 => format!("{} MiB", l >> 20),
        l if l >= 1 << 10 && l % (1 << 10) == 0 => format!("{} KiB", l >> 10),
        l => format!("{l} bytes"),
    }
}

/// The UTF-8 text of `path`, at most `limit` bytes of it; `what` names the file's kind in the
/// error for a larger one (`a sweep spec`).
pub fn read_text(path: &Path, limit: u64, what: &str) -> Result<String> {
    let bytes = read_at_most(path, limit).map_err(|e| Error::io(path, e))?.ok_or_else(|| {
        Error::invalid(
            path.display().to_string(),
            format!("is larger than {}, the most {what} may hold; is it the right file?", show_bytes(limit)),
        )
    })?;
    String::from_utf8(bytes).map_err(|e| {
        let valid = e.utf8_error().valid_up_to();
        Error::invalid(
            path.display().to_string(),
            format!("is not UTF-8 text (byte {} is not); {what} is text", valid + 1),
        )
    })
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
    fn inputs_are_read_up_to_their_limit() {
        assert!(read_at_most(Path::new("/dev/zero"), 1000).unwrap().is_none());
        let d = dir("limit");
        let f = d.join("spec.toml");
        std::fs::write(&f, b"12345").unwrap();
        assert_eq!(read_at_most(&f, 5).unwrap().as_deref(), Some(&b"12345"[..]));
        assert!(read_at_most(&f, 4).unwrap().is_none());
        let e = read_text(Path::new("/dev/zero"), 16 << 20, "a sweep spec").unwrap_err().to_string();
        assert!(e.contains("/dev/zero") && e.contains("16 MiB"), "{e}");
        std::fs::write(&f, b"ok\xff").unwrap();
        assert!(read_text(&f, 100, "a sweep spec").unwrap_err().to_string().contains("byte 3"));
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
