//! Agents saved between the boundaries of a halving or PBT sweep, in the sweep folder's `state/`,
//! so a sweep killed at any moment resumes to exactly the uninterrupted result. Each file is
//! written whole or not at all (the one atomic writer, [`crate::io::write_file`]) and holds a set
//! of runs: for each its id, its outcome and thinned curve at the boundary, and (when it may go on)
//! its whole learner state ([`Saved`]). The folder is removed when the sweep ends.
//!
//! A file is a line `mazerl-state/2` (2: a DQN replay record keeps its maze slot where version 1
//! kept the next cell), one line of JSON (the [`Header`]), then the runs' words,
//! little-endian, one run after another.

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::store::{Curve, Timing};
use crate::error::{Error, Result};
use crate::learn::{Outcome, Saved};

/// The state folder inside a sweep folder.
pub const STATE_DIR: &str = "state";
/// A state file's first line.
const MAGIC: &str = "mazerl-state/2";

/// One run as a state file keeps it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// The run's id.
    pub id: u32,
    /// Its outcome at the boundary (every field; the record is written from it).
    pub outcome: Outcome,
    /// Its thinned learning curve at the boundary.
    pub curve: Curve,
    /// Its batch's device and wall time.
    pub timing: Timing,
    /// Words of its saved state in the file (0: not saved, it does not go on).
    pub words: u64,
}

/// A state file's header line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// The spec hash of the sweep the file belongs to.
    pub spec_hash: String,
    /// The boundary (episodes) the runs stand at.
    pub boundary: u32,
    /// The runs, in the order of their words.
    pub entries: Vec<Entry>,
    /// What the schedule keeps beside the runs (PBT: the members' settings and lineage).
    #[serde(default)]
    pub extra: serde_json::Value,
}

/// Writes `header` and the runs' `saved` states (one per entry, `None` for one not saved) to
/// `path`, whole or not at all; the header's `words` are filled in here.
pub fn write(path: &Path, mut header: Header, saved: &[Option<Saved>]) -> Result<()> {
    let mut bytes = Vec::new();
    let mut body: Vec<u8> = Vec::new();
    for (e, s) in header.entries.iter_mut().zip(saved) {
        let words = s.as_ref().map_or(&[][..], |s| &s.words[..]);
        e.words = words.len() as u64;
        body.extend_from_slice(bytemuck::cast_slice(words));
    }
    bytes.extend_from_slice(MAGIC.as_bytes());
    bytes.push(b'\n');
    let json = serde_json::to_string(&header).map_err(|e| Error::invalid("state", e.to_string()))?;
    bytes.extend_from_slice(json.as_bytes());
    bytes.push(b'\n');
    bytes.extend_from_slice(&body);
    if let Some(dir) = path.parent() {
        crate::io::make_dir(dir)?;
    }
    crate::io::write_file(path, &bytes)
}

/// The header of the state file at `path` and where its words start; the file must belong to the
/// sweep of `spec_hash` and hold all the words its header lists.
pub fn read_header(path: &Path, spec_hash: &str) -> Result<(Header, u64)> {
    let f = File::open(path).map_err(|e| Error::io(path, e))?;
    let len = f.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut r = BufReader::new(f);
    let bad = |why: &str| {
        Error::invalid(
            path.display().to_string(),
            format!(
                "{why}; the state folder was damaged: remove {} and resume (its runs train again)",
                STATE_DIR
            ),
        )
    };
    let mut magic = String::new();
    r.read_line(&mut magic).map_err(|e| Error::io(path, e))?;
    if magic.trim_end() != MAGIC {
        if let Some(v) = magic.trim_end().strip_prefix("mazerl-state/") {
            return Err(bad(&format!(
                "was written by another mazerl (state format {v}; this one reads {MAGIC})"
            )));
        }
        return Err(bad("is not a mazerl state file"));
    }
    let mut line = Vec::new();
    (&mut r).take(len).read_until(b'\n', &mut line).map_err(|e| Error::io(path, e))?;
    let header: Header =
        serde_json::from_slice(&line).map_err(|e| bad(&format!("has a bad header ({e})")))?;
    if header.spec_hash != spec_hash {
        return Err(bad(&format!("belongs to the sweep with hash {}, not {spec_hash}", header.spec_hash)));
    }
    let start = (magic.len() + line.len()) as u64;
    let words: u64 = header.entries.iter().map(|e| e.words).sum();
    if start + words * 4 != len {
        return Err(bad(&format!(
            "holds {} bytes of states, its header lists {}",
            len - start.min(len),
            words * 4
        )));
    }
    Ok((header, start))
}

/// Where every saved run of a state folder is: read from the files' headers once, so a batch
/// reads exactly its runs' words.
#[derive(Debug, Default)]
pub struct Index {
    files: Vec<PathBuf>,
    /// id -> (file, byte offset, words).
    at: std::collections::HashMap<u32, (usize, u64, u64)>,
}

impl Index {
    /// The index of the state files in `dir` of the sweep of `spec_hash`, with every header.
    pub fn build(dir: &Path, spec_hash: &str) -> Result<(Self, Vec<Header>)> {
        Self::build_files(&files(dir)?, spec_hash)
    }

    /// The index of the state files `paths`, with their headers.
    pub fn build_files(paths: &[PathBuf], spec_hash: &str) -> Result<(Self, Vec<Header>)> {
        let mut index = Index::default();
        let mut headers = Vec::new();
        for path in paths.iter().cloned() {
            let (header, mut offset) = read_header(&path, spec_hash)?;
            for e in &header.entries {
                index.at.insert(e.id, (index.files.len(), offset, e.words));
                offset += e.words * 4;
            }
            index.files.push(path);
            headers.push(header);
        }
        Ok((index, headers))
    }

    /// Run `id`'s saved state, `None` when the folder holds none for it.
    pub fn saved(&self, id: u32) -> Result<Option<Saved>> {
        let Some(&(file, offset, words)) = self.at.get(&id) else { return Ok(None) };
        if words == 0 {
            return Ok(None);
        }
        let path = &self.files[file];
        let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
        f.seek(SeekFrom::Start(offset)).map_err(|e| Error::io(path, e))?;
        let mut bytes = vec![0u8; words as usize * 4];
        f.read_exact(&mut bytes).map_err(|e| Error::io(path, e))?;
        Ok(Some(Saved { words: bytemuck::pod_collect_to_vec(&bytes) }))
    }
}

/// The state files in `dir` (none when it does not exist), in name order; leftover temporary
/// files of an interrupted write are skipped.
pub fn files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(vec![]),
        Err(e) => return Err(Error::io(dir, e)),
    };
    let mut out = Vec::new();
    for e in entries {
        let e = e.map_err(|er| Error::io(dir, er))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with(".st") && !name.starts_with('.') {
            out.push(e.path());
        }
    }
    out.sort();
    Ok(out)
}

/// Removes `dir` and everything in it (a missing folder is fine).
pub fn remove(dir: &Path) -> Result<()> {
    match std::fs::remove_dir_all(dir) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(Error::io(dir, e)),
    }
}

/// Removes the file at `path` (a missing file is fine).
pub fn remove_file(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(Error::io(path, e)),
    }
}

/// Bytes on disk of the state files under `dir` (for the progress notes and docs).
pub fn bytes(dir: &Path) -> u64 {
    fn walk(d: &Path) -> u64 {
        std::fs::read_dir(d).map_or(0, |es| {
            es.filter_map(|e| e.ok())
                .map(|e| {
                    let p = e.path();
                    if p.is_dir() {
                        walk(&p)
                    } else {
                        e.metadata().map_or(0, |m| m.len())
                    }
                })
                .sum()
        })
    }
    walk(dir)
}
