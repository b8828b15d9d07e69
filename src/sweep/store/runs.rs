//! `runs.jsonl` one line at a time: [`RunLines`] reads lines with the torn-line rule (a last line
//! cut short by a crash is reported, not an error), [`Runs`] checks each against the folder's spec
//! and shard, [`IdSet`] keeps one bit per run of a folder, and [`RunsWriter`] appends a batch in
//! one write. Nothing here holds more than one line, so reading a folder takes the same memory at
//! a thousand runs and at ten million.

use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};

use super::record::{config_hash, parse_line, Checker, Line, RawRun, RunRecord};
use super::{json_err, Manifest, RUNS_FILE};
use crate::error::{Error, Result};
use crate::sweep::spec::Spec;

/// Longest line [`RunLines`] reads (a run's line is a few hundred bytes, a DQN one with its loss
/// curve a few KiB): a longer one is not a run record, and is refused before it fills memory.
pub const MAX_LINE: u64 = 1 << 20;

/// Ids per page of an [`IdSet`].
const PAGE_BITS: u32 = 1 << 16;

/// A set of the run ids of one folder (its shard of the sweep), one bit per id, in pages of 8 KiB
/// made when first touched.
#[derive(Clone, Debug)]
pub struct IdSet {
    pages: Vec<Option<Box<[u64]>>>,
    /// The folder's shard: ids `index, index + count, ...`.
    index: u32,
    count: u32,
    len: usize,
}

impl IdSet {
    /// An empty set for the ids `manifest`'s folder is meant to hold.
    pub fn for_folder(manifest: &Manifest) -> Self {
        let (index, count) = manifest.shard.map_or((0, 1), |s| (s.index, s.count));
        let slots = manifest.expected_count().div_ceil(PAGE_BITS) as usize;
        Self { pages: vec![None; slots], index, count, len: 0 }
    }

    /// The bit of `id`, `None` for an id outside the folder.
    fn slot(&self, id: u32) -> Option<(usize, usize, u64)> {
        if id < self.index || (id - self.index) % self.count != 0 {
            return None;
        }
        let i = (id - self.index) / self.count;
        let page = (i / PAGE_BITS) as usize;
        let bit = i % PAGE_BITS;
        (page < self.pages.len()).then_some((page, (bit / 64) as usize, 1u64 << (bit % 64)))
    }

    /// Adds `id` (one of the folder's); false when it was there already.
    pub fn insert(&mut self, id: u32) -> bool {
        // Callers add checked ids ([`Runs`] refuses one outside the folder).
        let Some((page, word, mask)) = self.slot(id) else {
            debug_assert!(false, "run {id} is not one of this folder's");
            return false;
        };
        let words = self.pages[page].get_or_insert_with(|| vec![0u64; (PAGE_BITS / 64) as usize].into());
        let fresh = words[word] & mask == 0;
        words[word] |= mask;
        self.len += fresh as usize;
        fresh
    }

    /// True when `id` is in the set.
    pub fn contains(&self, id: &u32) -> bool {
        self.slot(*id)
            .is_some_and(|(page, word, mask)| self.pages[page].as_ref().is_some_and(|w| w[word] & mask != 0))
    }

    /// Ids in the set.
    pub fn len(&self) -> usize {
        self.len
    }

    /// The ids in the set, ascending.
    pub fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        self.pages.iter().enumerate().filter_map(|(p, w)| w.as_ref().map(|w| (p, w))).flat_map(
            move |(p, words)| {
                words.iter().enumerate().flat_map(move |(wi, &word)| {
                    (0..64u32).filter(move |b| word >> b & 1 == 1).map(move |b| {
                        let i = p as u32 * PAGE_BITS + wi as u32 * 64 + b;
                        self.index + i * self.count
                    })
                })
            },
        )
    }

    /// True when the set holds no id.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The lines of a folder's `runs.jsonl`, parsed one at a time. A last line that is cut short (no
/// final newline, or not a whole record) is a crash mid-write: [`Self::read`] ends there and
/// [`Self::torn`] says so. A bad line before the last is damage, and an error naming its number.
#[derive(Debug)]
pub struct RunLines {
    path: PathBuf,
    reader: BufReader<File>,
    buf: Vec<u8>,
    compact: bool,
    line_no: u64,
    good_end: u64,
    torn: bool,
}

impl RunLines {
    /// `dir`'s runs.jsonl, of the current format when `compact` (else [`super::FORMAT_V1`]);
    /// `None` when the folder has none.
    pub fn open(dir: &Path, compact: bool) -> Result<Option<Self>> {
        let path = dir.join(RUNS_FILE);
        let file = match File::open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::io(&path, e)),
        };
        let reader = BufReader::with_capacity(1 << 20, file);
        Ok(Some(Self { path, reader, buf: Vec::new(), compact, line_no: 0, good_end: 0, torn: false }))
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The next whole line, parsed; `None` at the end (or at a torn last line).
    pub fn read(&mut self) -> Result<Option<RawRun>> {
        if self.torn {
            return Ok(None);
        }
        self.buf.clear();
        let io = |e| Error::io(&self.path, e);
        let n = (&mut self.reader).take(MAX_LINE + 1).read_until(b'\n', &mut self.buf).map_err(io)?;
        if n == 0 {
            return Ok(None);
        }
        self.line_no += 1;
        let whole = self.buf.last() == Some(&b'\n');
        if !whole && self.buf.len() as u64 > MAX_LINE {
            return Err(
                self.damaged(format!("is longer than {}: not a run record", crate::io::show_bytes(MAX_LINE)))
            );
        }
        if !whole {
            self.torn = true;
            return Ok(None);
        }
        match parse_line(&self.buf[..self.buf.len() - 1], self.compact) {
            Ok(raw) => {
                self.good_end += n as u64;
                Ok(Some(raw))
            }
            Err(e) => {
                let last = self.reader.fill_buf().map_err(|e| Error::io(&self.path, e))?.is_empty();
                if last {
                    self.torn = true;
                    return Ok(None);
                }
                Err(self
                    .damaged(format!("is not a run record ({e}); the file is damaged before its last line")))
            }
        }
    }

    fn damaged(&self, message: String) -> Error {
        Error::invalid(format!("{}:{}", self.path.display(), self.line_no), message)
    }

    /// The last line [`Self::read`] returned, without its newline.
    pub fn line(&self) -> &[u8] {
        self.buf.strip_suffix(b"\n").unwrap_or(&self.buf)
    }

    /// True when the file ended in a torn line (seen once [`Self::read`] returned `None`).
    pub fn torn(&self) -> bool {
        self.torn
    }

    /// Bytes of the whole lines before the torn one: where a repair cuts the file.
    pub fn good_end(&self) -> u64 {
        self.good_end
    }
}

/// The runs of one folder, each line checked against the spec ([`Checker`]) and the folder's shard.
#[derive(Debug)]
pub struct Runs<'a> {
    lines: Option<RunLines>,
    checker: Checker<'a>,
    manifest: &'a Manifest,
    file: PathBuf,
}

impl<'a> Runs<'a> {
    /// The runs of `dir`, whose manifest is `manifest` and spec `spec`.
    pub fn open(dir: &Path, manifest: &'a Manifest, spec: &'a Spec) -> Result<Self> {
        Ok(Self {
            lines: RunLines::open(dir, manifest.compact())?,
            checker: Checker::new(spec, manifest),
            manifest,
            file: dir.join(RUNS_FILE),
        })
    }

    /// The next run, checked; `None` at the end.
    pub fn read(&mut self) -> Result<Option<RunRecord>> {
        let Some(lines) = self.lines.as_mut() else { return Ok(None) };
        let Some(raw) = lines.read()? else { return Ok(None) };
        let r = self.checker.check(raw, &self.file)?;
        if !self.manifest.expected(r.id) {
            return Err(Error::invalid(
                self.file.display().to_string(),
                format!(
                    "run {} does not belong to this folder's {}",
                    r.id,
                    self.manifest.shard.map_or("sweep".to_string(), |s| format!("shard {s}"))
                ),
            ));
        }
        Ok(Some(r))
    }

    /// The last line read, as written.
    pub fn line(&self) -> &[u8] {
        self.lines.as_ref().map_or(&[], |l| l.line())
    }

    /// The line reader (its torn state and good end), `None` when the folder has no runs.jsonl.
    pub fn lines(&self) -> Option<&RunLines> {
        self.lines.as_ref()
    }

    /// The checker, for the configuration hashes it computed.
    pub fn checker(&mut self) -> &mut Checker<'a> {
        &mut self.checker
    }
}

/// Cuts `dir`'s runs.jsonl to its first `len` bytes (the whole lines before a torn one).
pub fn cut_torn(dir: &Path, len: u64) -> Result<()> {
    let path = dir.join(RUNS_FILE);
    let f = OpenOptions::new().write(true).open(&path).map_err(|e| Error::io(&path, e))?;
    f.set_len(len).and_then(|_| f.sync_all()).map_err(|e| Error::io(&path, e))
}

/// Whole lines in `dir`'s runs.jsonl (counted, not parsed), 0 when it has none.
pub fn count_lines(dir: &Path) -> Result<u64> {
    let path = dir.join(RUNS_FILE);
    let mut file = match File::open(&path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(Error::io(&path, e)),
    };
    let mut buf = vec![0u8; 1 << 20];
    let mut lines = 0u64;
    loop {
        let n = file.read(&mut buf).map_err(|e| Error::io(&path, e))?;
        if n == 0 {
            return Ok(lines);
        }
        lines += buf[..n].iter().filter(|&&b| b == b'\n').count() as u64;
    }
}

/// Every run of the sweep folder `dir`, checked against its spec, in file order. `repair`: a torn
/// last line (a crash mid-write) is cut off the file; otherwise it is skipped. Returns the records
/// and whether a torn line was found. This holds every run in memory: for the small folders of
/// `mazerl paper` and tests; `summary`, `merge`, `export` and resume stream instead.
pub fn read_runs(dir: &Path, repair: bool) -> Result<(Vec<RunRecord>, bool)> {
    let (manifest, spec) = super::open_folder(dir)?;
    let mut runs = Runs::open(dir, &manifest, &spec)?;
    let mut records = Vec::new();
    while let Some(r) = runs.read()? {
        records.push(r);
    }
    let (torn, end) = runs.lines().map_or((false, 0), |l| (l.torn(), l.good_end()));
    if torn && repair {
        cut_torn(dir, end)?;
    }
    Ok((records, torn))
}

/// runs.jsonl opened for appending lines of the current format.
#[derive(Debug)]
pub struct RunsWriter {
    file: File,
    path: PathBuf,
    spec_hash: String,
    /// [`config_hash`] by configuration, from the first record of each.
    hashes: HashMap<u32, String>,
}

impl RunsWriter {
    /// Opens (creating it when missing) `dir`'s runs.jsonl for appending; `dir` holds a manifest
    /// of the current format.
    pub fn open(dir: &Path) -> Result<Self> {
        let manifest = super::require_manifest(dir)?;
        if !manifest.compact() {
            return Err(super::old_format(dir, &manifest, "append to it"));
        }
        let path = dir.join(RUNS_FILE);
        let file =
            OpenOptions::new().create(true).append(true).open(&path).map_err(|e| Error::io(&path, e))?;
        crate::io::sync_dir(&path);
        Ok(Self { file, path, spec_hash: manifest.spec_hash, hashes: HashMap::new() })
    }

    /// Appends `records`, one line each, in one write, then waits until they are on disk.
    pub fn append(&mut self, records: &[RunRecord]) -> Result<()> {
        let mut text = Vec::new();
        for r in records {
            let hash = self.hashes.entry(r.config).or_insert_with(|| config_hash(&r.settings));
            let line = Line { record: r, spec: &self.spec_hash, config_hash: hash };
            serde_json::to_writer(&mut text, &line).map_err(json_err(&self.path, "run record"))?;
            text.push(b'\n');
        }
        self.file
            .write_all(&text)
            .and_then(|_| self.file.flush())
            .and_then(|_| self.file.sync_all())
            .map_err(|e| Error::io(&self.path, e))
    }
}

/// What a resume found in its folder ([`read_done`]).
#[derive(Debug)]
pub struct Done {
    /// The runs already in runs.jsonl.
    pub done: IdSet,
    /// runs.jsonl ended in a torn line, now cut off.
    pub torn: bool,
    /// `configs.jsonl` was missing and has been written again from the spec.
    pub configs_rewritten: bool,
}

/// For `sweep run --resume` on `dir` (whose manifest `manifest` has `spec`'s hash): which runs are
/// done, one bit per run of the folder. Every line is checked against the spec and the shard; a
/// run found twice is an error; a torn last line is cut off. A folder of the first format is
/// refused, saying how to convert it; a deleted `configs.jsonl` is written again (an edited one is
/// refused).
pub fn read_done(dir: &Path, spec: &Spec, manifest: &Manifest) -> Result<Done> {
    if !manifest.compact() {
        return Err(super::old_format(dir, manifest, "resume"));
    }
    let configs_rewritten = !super::check_configs(dir, spec)?;
    if configs_rewritten {
        super::write_configs(dir, spec)?;
    }
    let mut done = IdSet::for_folder(manifest);
    let mut runs = Runs::open(dir, manifest, spec)?;
    while let Some(r) = runs.read()? {
        if !done.insert(r.id) {
            return Err(Error::invalid(
                dir.join(RUNS_FILE).display().to_string(),
                format!("run {} appears twice; remove one of its lines", r.id),
            ));
        }
    }
    let (torn, end) = runs.lines().map_or((false, 0), |l| (l.torn(), l.good_end()));
    if torn {
        cut_torn(dir, end)?;
    }
    Ok(Done { done, torn, configs_rewritten })
}
