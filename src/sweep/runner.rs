//! `sweep run`: the runs a folder still lacks, packed into `qlearn` batches, trained, and appended
//! to runs.jsonl batch by batch.
//!
//! Runs that share a [`BatchKey`] (maze, rewards, start mode, check interval, episode budget) can
//! train side by side; a batch holds at most `--batch` of them, fewer when host memory is short.
//! Results never depend on how runs are packed: every agent's draws are keyed by its own seed and
//! stream, and a batch's shared settings are the same for all its runs.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use super::settings::BatchKey;
use super::shard::Shard;
use super::spec::{run_seed, Spec};
use super::store::{self, Manifest, QMetrics, RunRecord, RunsWriter, Timing};
use crate::backend::{self, BackendRequest};
use crate::error::{Error, Result};
use crate::qlearn::{self, AgentConfig, QBatchData};

/// Runs per batch when `--batch` is not given, on the CPU path (rayon spreads them over the cores;
/// a smaller batch loses less to a crash and waits less for its slowest run).
pub const DEFAULT_BATCH_CPU: usize = 256;
/// Runs per batch when `--batch` is not given, on a GPU (it wants many agents per dispatch).
pub const DEFAULT_BATCH_GPU: usize = 65_536;

/// How to run a sweep.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    pub backend: BackendRequest,
    /// Continue the sweep already in `out` (a folder without one starts fresh).
    pub resume: bool,
    pub shard: Shard,
    /// Most runs per batch (`None`: [`DEFAULT_BATCH_CPU`] or [`DEFAULT_BATCH_GPU`]).
    pub batch: Option<usize>,
    /// Redraw a progress line on stderr (for a terminal).
    pub progress: bool,
}

/// What a `sweep run` did.
#[derive(Clone, Debug)]
pub struct RunReport {
    /// Runs this folder is meant to hold (its shard of the sweep).
    pub expected: u32,
    /// Found already done in the folder.
    pub done_before: u32,
    /// Trained and written now.
    pub trained: u32,
    pub batches: usize,
    /// Stopped by `stop` before the end (the batch in flight was not written).
    pub interrupted: bool,
    pub seconds: f64,
    pub backend: String,
}

/// Opens or creates the output folder, returning which of its runs are done.
fn prepare(spec: &Spec, opts: &RunOptions, log: &mut dyn FnMut(&str)) -> Result<(Manifest, Vec<bool>)> {
    let shard = (opts.shard != Shard::ALL).then_some(opts.shard);
    let manifest = Manifest::new(spec, shard);
    let dir = &opts.out;
    let mut done = vec![false; spec.total_runs() as usize];
    match store::read_manifest(dir)? {
        Some(old) => {
            let (records, _) = store::read_runs(dir, false)?;
            if !opts.resume {
                return Err(Error::setting(
                    "--out",
                    format!(
                        "{} already holds a sweep ({} of {} runs done); pass --resume to continue it, or \
                         choose another --out",
                        dir.display(),
                        records.len(),
                        old.expected_count()
                    ),
                ));
            }
            if old.spec_hash != manifest.spec_hash {
                return Err(Error::setting(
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
                return Err(Error::setting(
                    "--shard",
                    format!("{} holds {}, not {}", dir.display(), name(old.shard), name(manifest.shard)),
                ));
            }
            let (records, torn) = store::read_runs(dir, true)?;
            if torn {
                log("runs.jsonl ended in a torn line (a crash mid-write): cut it off; its run trains again");
            }
            for r in records {
                if !manifest.expected(r.id) || r.seed != run_seed(spec.seed, r.id) {
                    return Err(Error::setting(
                        store::RUNS_FILE,
                        format!("run {} with seed {} does not belong to this sweep or shard", r.id, r.seed),
                    ));
                }
                if std::mem::replace(&mut done[r.id as usize], true) {
                    return Err(Error::setting(
                        store::RUNS_FILE,
                        format!("run {} appears twice; remove one of its lines", r.id),
                    ));
                }
            }
        }
        None => {
            if dir.join(store::RUNS_FILE).exists() {
                return Err(Error::setting(
                    "--out",
                    format!("{} has a runs.jsonl but no manifest.json; choose another --out", dir.display()),
                ));
            }
            store::write_header(dir, &manifest, &spec.text)?;
        }
    }
    Ok((manifest, done))
}

/// Groups `todo` (ascending ids) by batch key in order of first appearance, then cuts each group
/// into batches of at most `size`.
fn pack(spec: &Spec, todo: &[u32], size: usize) -> Vec<Vec<u32>> {
    let mut groups: Vec<Vec<u32>> = Vec::new();
    let mut index: HashMap<BatchKey, usize> = HashMap::new();
    for &id in todo {
        let g = *index.entry(spec.settings(id).batch_key()).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[g].push(id);
    }
    groups.iter().flat_map(|g| g.chunks(size.max(1)).map(<[u32]>::to_vec)).collect()
}

/// Runs the sweep `spec` into `opts.out`. `stop` ends it after the dispatch in flight (that batch
/// is dropped, to be trained again on resume); `log` receives one-line notes.
pub fn run_sweep(
    spec: &Spec,
    opts: &RunOptions,
    stop: &AtomicBool,
    log: &mut dyn FnMut(&str),
) -> Result<RunReport> {
    let t0 = Instant::now();
    let (manifest, done) = prepare(spec, opts, log)?;
    let expected = manifest.expected_count();
    let todo: Vec<u32> =
        (0..spec.total_runs()).filter(|&id| manifest.expected(id) && !done[id as usize]).collect();
    let done_before = expected - todo.len() as u32;
    let mut report = RunReport {
        expected,
        done_before,
        trained: 0,
        batches: 0,
        interrupted: false,
        seconds: 0.0,
        backend: String::new(),
    };
    if todo.is_empty() {
        return Ok(report);
    }
    let selected = backend::select(opts.backend)?;
    log(&selected.reason);
    report.backend = selected.name().into();
    let cap =
        opts.batch.unwrap_or(if selected.gpu.is_some() { DEFAULT_BATCH_GPU } else { DEFAULT_BATCH_CPU });
    if cap == 0 {
        return Err(Error::setting("--batch", "must be at least 1"));
    }
    let curve_len = qlearn::BatchConfig::default().curve_len;
    let cells = spec.mazes.values().map(|m| m.maze.len()).max().unwrap_or(1);
    let per_run = qlearn::bytes_per_agent(cells, curve_len) + 256;
    // Half the available memory at most, so the host keeps room for everything else.
    let fit = crate::mem::available_memory().map_or(usize::MAX, |a| (a / 2 / per_run).max(1) as usize);
    let batches = pack(spec, &todo, cap.min(fit));
    let mut writer = RunsWriter::open(&opts.out)?;
    let mut progress = Progress::new(opts.progress, done_before, expected);
    for ids in &batches {
        let records =
            match train_batch(spec, &selected, ids, stop, &mut |frac| progress.draw(ids.len(), frac))? {
                Some(r) => r,
                None => {
                    report.interrupted = true;
                    break;
                }
            };
        writer.append(&records)?;
        report.trained += ids.len() as u32;
        report.batches += 1;
        progress.finish_batch(ids.len());
    }
    progress.end();
    report.seconds = t0.elapsed().as_secs_f64();
    Ok(report)
}

/// Trains one batch; `None` when `stop` cut it short.
fn train_batch(
    spec: &Spec,
    selected: &backend::Selected,
    ids: &[u32],
    stop: &AtomicBool,
    progress: &mut dyn FnMut(f64),
) -> Result<Option<Vec<RunRecord>>> {
    let first = spec.settings(ids[0]);
    let maze = &spec.mazes[&first.maze];
    let configs: Vec<AgentConfig> = ids
        .iter()
        .map(|&id| spec.settings(id).agent_config(run_seed(spec.seed, id), id))
        .collect::<Result<_>>()?;
    let data = QBatchData::new(maze.set.clone(), &configs, &first.batch_config())?;
    let params = data.params;
    let mut batch = qlearn::new_q_batch(selected.gpu.as_ref(), data)?;
    let result =
        qlearn::train(batch.as_mut(), &maze.set, &configs, &params, 0, selected.is_software(), stop, |p| {
            progress(p.episodes_done as f64 / p.episodes_total.max(1) as f64)
        })?;
    if result.interrupted {
        return Ok(None);
    }
    let shortest = maze.maze.metrics().shortest_path;
    let records = ids
        .iter()
        .zip(&result.rows)
        .map(|(&id, row)| {
            let run = spec.run(id);
            RunRecord {
                id,
                config: run.config,
                case: spec.configs[run.config as usize].case,
                repeat: run.repeat,
                seed: run.seed,
                settings: spec.settings(id).clone(),
                metrics: QMetrics {
                    episodes: row.episodes,
                    goals: row.goals,
                    steps: row.steps,
                    steps_to_first_goal: row.steps_to_first_goal,
                    converged: row.converged,
                    converged_episode: row.converged_episode,
                    converged_steps: row.converged_steps,
                    final_path_len: row.final_path_len,
                    shortest_path: shortest,
                    final_alpha: row.final_alpha,
                    final_gamma: row.final_gamma,
                    final_epsilon: row.final_epsilon,
                },
                timing: Timing {
                    backend: result.backend.clone(),
                    adapter: result.adapter.clone(),
                    software_adapter: result.software_adapter,
                    batch_runs: ids.len() as u32,
                    batch_seconds: result.wall_seconds,
                    converged_seconds: row.converged_seconds,
                },
            }
        })
        .collect();
    Ok(Some(records))
}

/// The progress line: runs done of the folder's total, runs/s over this invocation, time left.
struct Progress {
    show: bool,
    t0: Instant,
    done: u32,
    at_start: u32,
    total: u32,
}

impl Progress {
    fn new(show: bool, done: u32, total: u32) -> Self {
        Self { show, t0: Instant::now(), done, at_start: done, total }
    }

    /// Redraws with the batch in flight `frac` done.
    fn draw(&self, batch: usize, frac: f64) {
        if !self.show {
            return;
        }
        let now = (self.done - self.at_start) as f64 + frac * batch as f64;
        let secs = self.t0.elapsed().as_secs_f64();
        let rate = now / secs.max(1e-9);
        let left = (self.total - self.done) as f64 - frac * batch as f64;
        let eta = if rate > 0.0 { format!("{:.0} s", left / rate) } else { "?".into() };
        let shown = self.done as f64 + frac * batch as f64;
        eprint!("\r  runs {shown:.0}/{}  {rate:.1} runs/s  ETA {eta}      ", self.total);
    }

    fn finish_batch(&mut self, n: usize) {
        self.done += n as u32;
        self.draw(0, 0.0);
    }

    fn end(&self) {
        if self.show {
            eprintln!();
        }
    }
}
