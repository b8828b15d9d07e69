//! `sweep run`: the runs a folder still lacks, packed into `qlearn` or `dqn` batches, trained, and
//! appended to runs.jsonl batch by batch.
//!
//! Runs that share a [batch key](crate::settings::Settings::batch_key) (maze, rewards, start mode, check interval,
//! episode budget; for DQN also the encoding) can train side by side; a batch holds at most
//! `--batch` of them, fewer when host memory is short.
//! Results never depend on how runs are packed: every agent's draws are keyed by its own seed and
//! stream, and a batch's shared settings are the same for all its runs.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use super::drive::{records, Drive, RunReport};
use super::schedule::Schedule;
use super::shard::Shard;
use super::spec::Spec;
use super::store::{self, IdSet, Manifest, RunsWriter};
use crate::dqn::DqnBatch;
use crate::error::{Error, Result};
use crate::io::lock::FolderLock;
use crate::kernels::{self, DeviceRequest};
use crate::learn::Algorithm;
use crate::progress::Bar;
use crate::qlearn::QBatch;

/// Runs per batch when `--batch` is not given, on the CPU path (rayon spreads them over the cores;
/// a smaller batch loses less to a crash and waits less for its slowest run).
pub const DEFAULT_BATCH_CPU: usize = 256;
/// Runs per batch when `--batch` is not given, on a GPU (it wants many agents per dispatch).
pub const DEFAULT_BATCH_GPU: usize = 65_536;
/// DQN runs per batch on the CPU (each is far more work than a Q-table).
pub const DEFAULT_BATCH_DQN_CPU: usize = 64;
/// DQN runs per batch on a GPU: one workgroup each.
pub const DEFAULT_BATCH_DQN_GPU: usize = 4096;

/// How to run a sweep.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The output folder (`--out`): created when missing, locked while the sweep runs.
    pub out: PathBuf,
    /// Which device to train on (`--backend`).
    pub backend: DeviceRequest,
    /// Continue the sweep already in `out` (a folder without one starts fresh).
    pub resume: bool,
    /// The shard of the runs to train (`--shard`); [`Shard::ALL`] for the whole sweep.
    pub shard: Shard,
    /// Most runs per batch (`None`: [`DEFAULT_BATCH_CPU`] or [`DEFAULT_BATCH_GPU`]).
    pub batch: Option<usize>,
    /// Show a progress bar on stderr (drawn only when stderr is a terminal).
    pub progress: bool,
}

/// Names a fresh sweep may find in its folder: the lock, temporary files of an interrupted write
/// and the spec copy of a start that crashed before its manifest (when it is this spec's).
fn leftover_of_a_start(dir: &std::path::Path, name: &str, spec: &Spec) -> bool {
    name == crate::io::lock::LOCK_FILE
        || (name.starts_with('.') && name.ends_with(".tmp"))
        || (name == store::SPEC_FILE
            && crate::io::read_at_most(&dir.join(name), super::spec::MAX_SPEC_BYTES)
                .is_ok_and(|t| t.is_some_and(|t| t == spec.text.as_bytes())))
}

/// Opens or creates the output folder, locked for this process, returning which of its runs are
/// done, one bit per run ([`store::read_done`]: every record checked against the spec).
fn prepare(
    spec: &Spec,
    opts: &RunOptions,
    log: &mut dyn FnMut(&str),
) -> Result<(Manifest, IdSet, FolderLock)> {
    let shard = (opts.shard != Shard::ALL).then_some(opts.shard);
    let manifest = Manifest::new(spec, shard);
    let dir = &opts.out;
    crate::io::make_dir(dir)?;
    let lock = crate::io::lock::lock_dir(dir, "--out")?;
    let mut done = IdSet::for_folder(&manifest);
    match store::read_manifest(dir)? {
        Some(old) => {
            if !opts.resume {
                return Err(Error::invalid(
                    "--out",
                    format!(
                        "{} already holds a sweep ({} of {} runs done); pass --resume to continue it, or \
                         choose another --out",
                        dir.display(),
                        store::count_lines(dir)?,
                        old.expected_count()
                    ),
                ));
            }
            if old.spec_hash != manifest.spec_hash {
                if let Some(mazes) = store::changed_mazes(spec, &old) {
                    return Err(Error::invalid(
                        "--resume",
                        format!(
                            "{} holds results on other maze cells: {mazes}. Resume from the folder the \
                             sweep was started in, restore the maze, or choose another --out",
                            dir.display()
                        ),
                    ));
                }
                return Err(Error::invalid(
                    "--resume",
                    format!(
                        "{} holds results of another spec ({} with hash {}, this one is {} with hash {}); \
                         resume with the spec it was started with, or choose another --out",
                        dir.display(),
                        old.name,
                        old.spec_hash,
                        manifest.name,
                        manifest.spec_hash
                    ),
                ));
            }
            if old.shard != manifest.shard {
                let name =
                    |s: Option<Shard>| s.map_or("the whole sweep".to_string(), |s| format!("shard {s}"));
                return Err(Error::invalid(
                    "--shard",
                    format!("{} holds {}, not {}", dir.display(), name(old.shard), name(manifest.shard)),
                ));
            }
            if store::restore_spec_copy(dir, spec, &old)? {
                log(&format!("{}/{} was missing: rewrote it from the spec", dir.display(), store::SPEC_FILE));
            }
            let resumed = store::read_done(dir, spec, &old)?;
            if resumed.configs_rewritten {
                log(&format!(
                    "{}/{} was missing: rewrote it from the spec",
                    dir.display(),
                    store::CONFIGS_FILE
                ));
            }
            if resumed.torn {
                log("runs.jsonl ended in a torn line (a crash mid-write): cut it off; its run trains again");
            }
            done = resumed.done;
        }
        None => {
            if let Some(e) = store::missing_manifest(dir) {
                return Err(e);
            }
            let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
            for entry in entries {
                let entry = entry.map_err(|e| Error::io(dir, e))?;
                let name = entry.file_name().to_string_lossy().into_owned();
                if !leftover_of_a_start(dir, &name, spec) {
                    return Err(Error::invalid(
                        "--out",
                        format!(
                            "{} is not empty ({name}) and holds no sweep; choose a new or empty folder",
                            dir.display()
                        ),
                    ));
                }
            }
            store::write_header(dir, &manifest, spec)?;
        }
    }
    Ok((manifest, done, lock))
}

/// The ids still to train, batch by batch, without ever listing them all: configurations are
/// grouped by batch key in order of first appearance, each group's ids (ascending) cut into batches
/// of at most `size`. Memory depends on the number of configurations, not of runs.
struct Batches<'a> {
    spec: &'a Spec,
    manifest: &'a Manifest,
    done: &'a IdSet,
    /// Configurations per group.
    groups: Vec<Vec<u32>>,
    size: usize,
    /// Position: group, configuration within it, repeat.
    at: (usize, usize, u32),
}

impl<'a> Batches<'a> {
    fn new(spec: &'a Spec, manifest: &'a Manifest, done: &'a IdSet, size: usize) -> Self {
        let mut groups: Vec<Vec<u32>> = Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        for (c, config) in spec.configs.iter().enumerate() {
            let g = *index.entry(config.settings.batch_key()).or_insert_with(|| {
                groups.push(Vec::new());
                groups.len() - 1
            });
            groups[g].push(c as u32);
        }
        Self { spec, manifest, done, groups, size: size.max(1), at: (0, 0, 0) }
    }
}

impl Iterator for Batches<'_> {
    type Item = Vec<u32>;

    fn next(&mut self) -> Option<Vec<u32>> {
        let mut batch = Vec::new();
        let (mut g, mut c, mut r) = self.at;
        while g < self.groups.len() {
            if c == self.groups[g].len() {
                // A batch never spans two groups.
                (g, c, r) = (g + 1, 0, 0);
                if !batch.is_empty() {
                    break;
                }
                continue;
            }
            let id = self.groups[g][c] * self.spec.repeats + r;
            r += 1;
            if r == self.spec.repeats {
                (c, r) = (c + 1, 0);
            }
            if self.manifest.expected(id) && !self.done.contains(&id) {
                batch.push(id);
                if batch.len() == self.size {
                    break;
                }
            }
        }
        self.at = (g, c, r);
        (!batch.is_empty()).then_some(batch)
    }
}

/// Runs the sweep `spec` into `opts.out`. `stop` ends it after the dispatch in flight (that batch
/// is dropped, to be trained again on resume) or, set between two batches, before the next one;
/// `log` receives one-line notes.
///
/// Every option is checked, and the device found, before the folder is made or touched; the folder
/// is then locked until the sweep ends, so a second process on it is refused.
pub fn run_sweep(
    spec: &Spec,
    opts: &RunOptions,
    stop: &AtomicBool,
    log: &mut dyn FnMut(&str),
) -> Result<RunReport> {
    let t0 = Instant::now();
    if opts.batch == Some(0) {
        return Err(Error::setting("batch", "must be at least 1"));
    }
    crate::io::check_dir(&opts.out)?;
    check_shard(spec, opts.shard)?;
    let selected = kernels::select(opts.backend)?;
    let (manifest, done, _lock) = prepare(spec, opts, log)?;
    let expected = manifest.expected_count();
    let done_before = done.len() as u32;
    let mut report = RunReport {
        expected,
        done_before,
        trained: 0,
        batches: 0,
        interrupted: false,
        seconds: 0.0,
        backend: String::new(),
    };
    if done_before == expected {
        if spec.schedule != Schedule::Full {
            // A halving or PBT sweep killed after its last records, before its state was removed.
            super::state::remove(&opts.out.join(super::state::STATE_DIR))?;
        }
        return Ok(report);
    }
    log(&selected.reason);
    let device = selected.device;
    report.backend = device.kind().into();
    let gpu = device.gpu_context().is_some();
    let cap = opts.batch.unwrap_or(match (spec.algorithm, gpu) {
        (Algorithm::Q, false) => DEFAULT_BATCH_CPU,
        (Algorithm::Q, true) => DEFAULT_BATCH_GPU,
        (Algorithm::Dqn, false) => DEFAULT_BATCH_DQN_CPU,
        (Algorithm::Dqn, true) => DEFAULT_BATCH_DQN_GPU,
    });
    let cells = spec.mazes.values().flat_map(|m| m.train().iter().map(|x| x.len())).max().unwrap_or(1) as u32;
    let per_run = spec.configs.iter().map(|c| c.settings.bytes_per_agent(cells)).max().unwrap_or(1);
    // The rule the learners' host-memory check applies, so no batch of this size is refused.
    let fit = kernels::mem::items_that_fit(per_run, 0).map_or(usize::MAX, |n| n.max(1) as usize);
    let bar = if opts.progress { Bar::new(expected as u64, "runs") } else { Bar::hidden() };
    let mut drive = Drive {
        spec,
        device: &device,
        dir: &opts.out,
        size: cap.min(fit),
        stop,
        writer: RunsWriter::open(&opts.out)?,
        bar,
        t_runs: Instant::now(),
        report: &mut report,
        log,
    };
    match &spec.schedule {
        Schedule::Full => full(&mut drive, &manifest, &done)?,
        Schedule::Halving(h) => super::halving::run(&mut drive, &manifest, &done, h)?,
        Schedule::Pbt(p) => match spec.algorithm {
            Algorithm::Q => super::pbt::run::<QBatch>(&mut drive, &manifest, &done, p)?,
            Algorithm::Dqn => super::pbt::run::<DqnBatch>(&mut drive, &manifest, &done, p)?,
        },
    }
    drive.bar.clear();
    report.seconds = t0.elapsed().as_secs_f64();
    Ok(report)
}

/// A halving sweep ranks all its configurations together, so it is one shard; a PBT sweep's
/// shards hold whole populations (repeats), so their count divides `repeats`.
fn check_shard(spec: &Spec, shard: Shard) -> Result<()> {
    match &spec.schedule {
        Schedule::Halving(_) if shard != Shard::ALL => Err(Error::invalid(
            "--shard",
            "a halving sweep ranks all its configurations together, so it runs as one shard; drop --shard",
        )),
        Schedule::Pbt(_) if spec.repeats % shard.count != 0 => Err(Error::invalid(
            "--shard",
            format!(
                "a pbt sweep's shards hold whole populations (repeats), so the shard count must divide repeats \
                 ({}); {} does not",
                spec.repeats, shard.count
            ),
        )),
        _ => Ok(()),
    }
}

/// The full schedule: every run still missing, in batches, to the end of its budget.
fn full(drive: &mut Drive<'_>, manifest: &Manifest, done: &IdSet) -> Result<()> {
    let spec = drive.spec;
    for ids in Batches::new(spec, manifest, done, drive.size) {
        // Ctrl-C between batches (a short batch may end before the flag is read inside it): every
        // finished batch is on disk; the next is not started.
        if drive.stopped() {
            break;
        }
        let trained = drive.train(&ids, &[], u32::MAX, false)?;
        let Some(t) = trained else {
            drive.interrupted();
            break;
        };
        drive.append(&records(spec, &ids, t, |_| None))?;
        drive.batch_done();
    }
    Ok(())
}
