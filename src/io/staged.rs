//! A file written piece by piece that appears whole or not at all: [`Staged`] writes a temporary
//! file beside the target (as [`super::write_file`] does), and [`Staged::commit`] fsyncs it,
//! renames it over the target and fsyncs the folder. Dropped without a commit (an error, a panic)
//! it removes the temporary file; a process killed mid-write leaves only the temporary file, whose
//! name starts with `.` and ends in `.tmp`. For outputs too large to hold in memory (a merged
//! `runs.jsonl`, a Parquet export).

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{cannot_create, parent_of, resolve, sync_dir, temp_beside};
use crate::error::{Error, Result};

/// A new file being written to a temporary name beside its target.
#[derive(Debug)]
pub struct Staged {
    out: Option<BufWriter<File>>,
    tmp: PathBuf,
    target: PathBuf,
    shown: PathBuf,
}

impl Staged {
    /// Starts the file that will replace `path` (a symlink is followed to its target). Errors name
    /// `path`.
    pub fn create(path: &Path) -> Result<Self> {
        let target = resolve(path)?;
        let tmp = temp_beside(&target);
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| cannot_create(path, parent_of(&target), e))?;
        Ok(Self {
            out: Some(BufWriter::with_capacity(1 << 20, file)),
            tmp,
            target,
            shown: path.to_path_buf(),
        })
    }

    /// The path the file will have (as given to [`Self::create`]), for messages.
    pub fn path(&self) -> &Path {
        &self.shown
    }

    /// Flushes, fsyncs and renames the file over its target, then fsyncs the folder.
    pub fn commit(mut self) -> Result<()> {
        let out = self.out.take().expect("a staged file is committed once");
        let done = (|| {
            let file = out.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
            std::fs::rename(&self.tmp, &self.target)
        })();
        match done {
            Ok(()) => {
                sync_dir(&self.target);
                Ok(())
            }
            Err(e) => {
                let _ = std::fs::remove_file(&self.tmp);
                Err(Error::io(&self.shown, e))
            }
        }
    }
}

impl Write for Staged {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.out.as_mut().expect("not yet committed").write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.out.as_mut().expect("not yet committed").write_all(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.out.as_mut().expect("not yet committed").flush()
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_staged_file_appears_on_commit_only_and_a_dropped_one_leaves_nothing() {
        let d = std::env::temp_dir().join(format!("mazerl-staged-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join("big.txt");
        std::fs::write(&f, "old").unwrap();
        let mut s = Staged::create(&f).unwrap();
        s.write_all(b"new ").unwrap();
        s.write_all(b"text").unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"old");
        s.commit().unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"new text");
        let mut s = Staged::create(&f).unwrap();
        s.write_all(b"lost").unwrap();
        drop(s);
        assert_eq!(std::fs::read(&f).unwrap(), b"new text");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "a temporary file was left");
        let _ = std::fs::remove_dir_all(&d);
    }
}
