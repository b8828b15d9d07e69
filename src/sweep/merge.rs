//! `sweep merge OUT DIR...`: joins the folders of a sweep's shards (or of any runs of one spec)
//! into one folder holding runs.jsonl sorted by id, refusing folders of different specs.
//!
//! Every line is checked against the spec and its folder's shard as it is read, then sorted by id
//! outside memory: lines are gathered into chunks of at most [`CHUNK_BYTES`], each sorted and
//! written to a scratch file in `OUT`, and the chunks are merged ([`FAN_IN`] at a time), so memory
//! stays the same at any number of runs. Equal ids meet in the merged order: a run found in
//! several folders is kept once when its results agree (timing aside), and is an error when they
//! differ (that would be a bug, or results of another mazerl). Runs no folder has are counted; the
//! merged folder is a whole-sweep folder, so `sweep run SPEC --out OUT --resume` trains exactly
//! those. Folders of the first format are written out in the current one.
//!
//! `OUT` holds [`store::MERGE_MARK`] from before the first file is written until after the last is
//! on disk, so a merge killed at any point leaves a folder every command refuses as unfinished,
//! never one that looks whole and is short. A merge that fails removes what it wrote.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use super::store::{self, Line, Manifest, Runs};
use crate::error::{Error, Result};
use crate::io::staged::Staged;

/// Bytes of lines sorted in memory at a time.
pub const CHUNK_BYTES: usize = 16 << 20;

/// Sorted chunks merged at once (more are merged in rounds), each read through a 64 KiB buffer.
pub const FAN_IN: usize = 256;

/// How a merge sorts: [`CHUNK_BYTES`] and [`FAN_IN`] by default; tests make both small to sort
/// a small sweep through many chunks and rounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sorting {
    /// Bytes of lines sorted in memory at a time.
    pub chunk_bytes: usize,
    /// Chunks merged at once (at least 2).
    pub fan_in: usize,
}

impl Default for Sorting {
    fn default() -> Self {
        Self { chunk_bytes: CHUNK_BYTES, fan_in: FAN_IN }
    }
}

/// Missing run ids a report lists (it counts them all).
pub const MISSING_SHOWN: usize = 10;

/// The scratch folder of the sorted chunks inside `OUT`.
const CHUNKS: &str = ".merge-chunks";

/// What a merge found.
#[derive(Clone, Debug)]
pub struct MergeReport {
    /// Folders given to merge.
    pub folders: usize,
    /// Runs of the whole sweep (the manifests' `total_runs`).
    pub total_runs: u32,
    /// Distinct runs written to the merged runs.jsonl.
    pub merged: u32,
    /// Lines dropped because another folder (or the same one) already had that run.
    pub duplicates: u32,
    /// Runs no folder holds.
    pub missing: u32,
    /// The first [`MISSING_SHOWN`] of them, ascending.
    pub missing_ids: Vec<u32>,
    /// Folders whose runs.jsonl ended in a torn line (skipped).
    pub torn: Vec<PathBuf>,
}

fn holds_a_sweep(out: &Path) -> Result<()> {
    if store::read_manifest(out)?.is_some() || out.join(store::RUNS_FILE).exists() {
        return Err(Error::invalid(
            "OUT",
            format!("{} already holds a sweep; merge into a new folder", out.display()),
        ));
    }
    Ok(())
}

/// Merges `dirs` into the new folder `out`.
pub fn merge(out: &Path, dirs: &[PathBuf]) -> Result<MergeReport> {
    merge_with(out, dirs, Sorting::default())
}

/// [`merge`], sorting as `sorting` says.
pub fn merge_with(out: &Path, dirs: &[PathBuf], sorting: Sorting) -> Result<MergeReport> {
    let Some(first_dir) = dirs.first() else {
        return Err(Error::invalid("DIR", "give one or more sweep folders to merge"));
    };
    holds_a_sweep(out)?;
    crate::io::check_dir(out)?;
    let first = store::require_manifest(first_dir)?;
    let spec = store::folder_spec(first_dir, &first)?;
    let mut manifests = Vec::with_capacity(dirs.len());
    for dir in dirs {
        let m = store::require_manifest(dir)?;
        if m.spec_hash != first.spec_hash {
            return Err(Error::invalid(
                dir.display().to_string(),
                format!(
                    "holds results of another spec ({} with hash {}) than {} ({} with hash {}); merge only \
                     shards of one sweep",
                    m.name,
                    m.spec_hash,
                    first_dir.display(),
                    first.name,
                    first.spec_hash
                ),
            ));
        }
        if m.compact() {
            store::check_configs(dir, &spec)?;
        }
        manifests.push(m);
    }
    let existed = out.exists();
    crate::io::make_dir(out)?;
    let _lock = crate::io::lock::lock_dir(out, "OUT")?;
    holds_a_sweep(out)?;
    let mark = out.join(store::MERGE_MARK);
    crate::io::write_file(
        &mark,
        format!(
            "mazerl sweep merge (pid {}) is writing this folder. If that process is gone, the merge was \
             interrupted: remove the folder and merge again.\n",
            std::process::id()
        )
        .as_bytes(),
    )?;
    let merged = (|| {
        let mut report = MergeReport {
            folders: dirs.len(),
            total_runs: first.total_runs,
            merged: 0,
            duplicates: 0,
            missing: 0,
            missing_ids: vec![],
            torn: vec![],
        };
        let mut sorter = Sorter::new(out.join(CHUNKS), sorting);
        for (k, (dir, m)) in dirs.iter().zip(&manifests).enumerate() {
            let mut runs = Runs::open(dir, m, &spec)?;
            let mut line = Vec::new();
            while let Some(r) = runs.read()? {
                if m.compact() {
                    sorter.push(r.id, k as u32, runs.line())?;
                } else {
                    line.clear();
                    let hash = runs.checker().config_hash(r.config).to_string();
                    let l = Line { record: &r, spec: &first.spec_hash, config_hash: &hash };
                    serde_json::to_writer(&mut line, &l).map_err(store::json_err(dir, "run record"))?;
                    sorter.push(r.id, k as u32, &line)?;
                }
            }
            if runs.lines().is_some_and(|l| l.torn()) {
                report.torn.push(dir.clone());
            }
        }
        let mut sorted = sorter.finish()?;
        let mut output = Staged::create(&out.join(store::RUNS_FILE))?;
        let io = |e| Error::io(out.join(store::RUNS_FILE), e);
        let mut kept: Option<(u32, u32, Vec<u8>)> = None;
        let mut next_id = 0u32;
        while let Some((id, folder, line)) = sorted.next()? {
            if let Some((kid, kfolder, kline)) = &kept {
                if *kid == id {
                    if !same_run(kline, line, &spec, &first, dirs, *kfolder, folder)? {
                        return Err(Error::invalid(
                            "DIR",
                            format!(
                                "run {id} differs between {} and {}: the same run of one spec must give the same \
                                 result",
                                dirs[*kfolder as usize].display(),
                                dirs[folder as usize].display()
                            ),
                        ));
                    }
                    report.duplicates += 1;
                    continue;
                }
            }
            for gap in next_id..id {
                report.missing += 1;
                if report.missing_ids.len() < MISSING_SHOWN {
                    report.missing_ids.push(gap);
                }
            }
            next_id = id + 1;
            output.write_all(line).and_then(|_| output.write_all(b"\n")).map_err(io)?;
            report.merged += 1;
            let k = kept.get_or_insert_with(|| (id, folder, Vec::new()));
            (k.0, k.1) = (id, folder);
            k.2.clear();
            k.2.extend_from_slice(line);
        }
        for gap in next_id..first.total_runs {
            report.missing += 1;
            if report.missing_ids.len() < MISSING_SHOWN {
                report.missing_ids.push(gap);
            }
        }
        output.commit()?;
        drop(sorted);
        let manifest = Manifest {
            format: store::FORMAT.into(),
            shard: None,
            mazerl_version: env!("CARGO_PKG_VERSION").into(),
            ..first.clone()
        };
        store::write_header(out, &manifest, &spec)?;
        let _ = std::fs::remove_dir_all(out.join(CHUNKS));
        Ok(report)
    })();
    match merged {
        Ok(report) => {
            std::fs::remove_file(&mark).map_err(|e| Error::io(&mark, e))?;
            crate::io::sync_dir(&mark);
            Ok(report)
        }
        Err(e) => {
            // Nothing of a failed merge stays (the lock file does: see io::lock).
            let _ = std::fs::remove_dir_all(out.join(CHUNKS));
            for f in [store::RUNS_FILE, store::SPEC_FILE, store::MANIFEST_FILE, store::CONFIGS_FILE] {
                let _ = std::fs::remove_file(out.join(f));
            }
            let _ = std::fs::remove_file(&mark);
            if !existed {
                crate::io::sync_dir(&mark);
            }
            Err(e)
        }
    }
}

/// True when two lines of one run (from folders `a` and `b`) hold the same result, timing aside.
fn same_run(
    a: &[u8],
    b: &[u8],
    spec: &super::Spec,
    manifest: &Manifest,
    dirs: &[PathBuf],
    fa: u32,
    fb: u32,
) -> Result<bool> {
    let mut checker = store::Checker::new(spec, manifest);
    let mut read = |line: &[u8], folder: u32| {
        let file = dirs[folder as usize].join(store::RUNS_FILE);
        let raw = store::parse_line(line, true).map_err(store::json_err(&file, "run record"))?;
        checker.check(raw, &file)
    };
    let (ra, rb) = (read(a, fa)?, read(b, fb)?);
    Ok(ra.same_result(&rb))
}

/// Lines sorted by run id outside memory (see the module docs); equal ids keep the order they
/// were pushed in.
struct Sorter {
    dir: PathBuf,
    bytes: Vec<u8>,
    /// `(id, folder, start, len)` into `bytes`.
    items: Vec<(u32, u32, usize, usize)>,
    chunks: Vec<PathBuf>,
    made: usize,
    sorting: Sorting,
}

impl Sorter {
    fn new(dir: PathBuf, sorting: Sorting) -> Self {
        let sorting = Sorting { fan_in: sorting.fan_in.max(2), ..sorting };
        Self { dir, bytes: Vec::new(), items: Vec::new(), chunks: Vec::new(), made: 0, sorting }
    }

    fn push(&mut self, id: u32, folder: u32, line: &[u8]) -> Result<()> {
        if !self.items.is_empty() && self.bytes.len() + line.len() > self.sorting.chunk_bytes {
            self.spill()?;
        }
        self.items.push((id, folder, self.bytes.len(), line.len()));
        self.bytes.extend_from_slice(line);
        Ok(())
    }

    fn chunk_path(&mut self) -> Result<PathBuf> {
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
        self.made += 1;
        Ok(self.dir.join(format!("chunk-{:06}", self.made)))
    }

    /// Writes the lines held so far, sorted, as the next chunk.
    fn spill(&mut self) -> Result<()> {
        self.items.sort_by_key(|i| i.0);
        let path = self.chunk_path()?;
        let file = File::create(&path).map_err(|e| Error::io(&path, e))?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        for &(id, folder, start, len) in &self.items {
            write_item(&mut w, id, folder, &self.bytes[start..start + len])
                .map_err(|e| Error::io(&path, e))?;
        }
        w.flush().map_err(|e| Error::io(&path, e))?;
        self.chunks.push(path);
        self.items.clear();
        self.bytes.clear();
        Ok(())
    }

    /// The lines in id order.
    fn finish(mut self) -> Result<Sorted> {
        if self.chunks.is_empty() {
            self.items.sort_by_key(|i| i.0);
            return Ok(Sorted::Memory { bytes: self.bytes, items: self.items, at: 0 });
        }
        if !self.items.is_empty() {
            self.spill()?;
        }
        self.bytes = Vec::new();
        // Rounds of FAN_IN chunks into one, the first ones first (ties keep their order).
        let fan_in = self.sorting.fan_in;
        while self.chunks.len() > fan_in {
            let group: Vec<PathBuf> = self.chunks.drain(..fan_in).collect();
            let path = self.chunk_path()?;
            let mut merged = Sorted::files(&group)?;
            let file = File::create(&path).map_err(|e| Error::io(&path, e))?;
            let mut w = BufWriter::with_capacity(1 << 20, file);
            while let Some((id, folder, line)) = merged.next()? {
                write_item(&mut w, id, folder, line).map_err(|e| Error::io(&path, e))?;
            }
            w.flush().map_err(|e| Error::io(&path, e))?;
            drop(merged);
            for g in &group {
                let _ = std::fs::remove_file(g);
            }
            self.chunks.insert(0, path);
        }
        Sorted::files(&self.chunks)
    }
}

fn write_item(w: &mut impl Write, id: u32, folder: u32, line: &[u8]) -> std::io::Result<()> {
    w.write_all(&id.to_le_bytes())?;
    w.write_all(&folder.to_le_bytes())?;
    w.write_all(&(line.len() as u32).to_le_bytes())?;
    w.write_all(line)
}

/// One sorted chunk being read.
struct Chunk {
    input: BufReader<File>,
    path: PathBuf,
    head: Option<(u32, u32)>,
    line: Vec<u8>,
}

impl Chunk {
    fn advance(&mut self) -> Result<()> {
        let mut head = [0u8; 12];
        match self.input.read_exact(&mut head) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                self.head = None;
                return Ok(());
            }
            Err(e) => return Err(Error::io(&self.path, e)),
        }
        let word = |i: usize| u32::from_le_bytes(head[i..i + 4].try_into().expect("4 bytes"));
        self.line.resize(word(8) as usize, 0);
        self.input.read_exact(&mut self.line).map_err(|e| Error::io(&self.path, e))?;
        self.head = Some((word(0), word(4)));
        Ok(())
    }
}

/// Lines in id order: from memory, or merged from sorted chunks.
enum Sorted {
    Memory { bytes: Vec<u8>, items: Vec<(u32, u32, usize, usize)>, at: usize },
    Files { chunks: Vec<Chunk>, heap: BinaryHeap<Reverse<(u32, usize)>>, last: Option<usize> },
}

impl Sorted {
    fn files(paths: &[PathBuf]) -> Result<Self> {
        let mut chunks = Vec::with_capacity(paths.len());
        let mut heap = BinaryHeap::with_capacity(paths.len());
        for (k, p) in paths.iter().enumerate() {
            let f = File::open(p).map_err(|e| Error::io(p, e))?;
            let mut c = Chunk {
                input: BufReader::with_capacity(64 << 10, f),
                path: p.clone(),
                head: None,
                line: vec![],
            };
            c.advance()?;
            if let Some((id, _)) = c.head {
                heap.push(Reverse((id, k)));
            }
            chunks.push(c);
        }
        Ok(Sorted::Files { chunks, heap, last: None })
    }

    /// The next `(id, folder, line)`.
    fn next(&mut self) -> Result<Option<(u32, u32, &[u8])>> {
        match self {
            Sorted::Memory { bytes, items, at } => {
                let Some(&(id, folder, start, len)) = items.get(*at) else { return Ok(None) };
                *at += 1;
                Ok(Some((id, folder, &bytes[start..start + len])))
            }
            Sorted::Files { chunks, heap, last } => {
                // The chunk returned last time moves on now that its line is no longer borrowed.
                if let Some(k) = last.take() {
                    chunks[k].advance()?;
                    if let Some((id, _)) = chunks[k].head {
                        heap.push(Reverse((id, k)));
                    }
                }
                let Some(Reverse((_, k))) = heap.pop() else { return Ok(None) };
                *last = Some(k);
                let c = &chunks[k];
                let (id, folder) = c.head.expect("a chunk in the heap has a line");
                Ok(Some((id, folder, &c.line)))
            }
        }
    }
}
