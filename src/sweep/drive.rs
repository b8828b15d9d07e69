//! What every schedule's driver shares: [`Drive`] (the folder, device, batch size, Ctrl-C, the
//! records writer and the progress bar), training a batch of runs to a boundary
//! ([`Drive::train`], [`build`], [`measure`]) and making their records ([`records`]).

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use super::schedule::RunSchedule;
use super::spec::{run_seed, Spec};
use super::store::{Curve, RunRecord, RunsWriter, Timing};
use crate::dqn::DqnBatch;
use crate::error::Result;
use crate::kernels::Device;
use crate::learn::{Algorithm, Outcome, Saved, Snapshot};
use crate::progress::{rate, Bar};
use crate::qlearn::QBatch;
use crate::settings::learner::typed;
use crate::settings::{Learner, Mazes, Run, Settings};

/// What a `sweep run` did.
#[derive(Clone, Debug)]
pub struct RunReport {
    /// Runs this folder is meant to hold (its shard of the sweep).
    pub expected: u32,
    /// Found already done in the folder.
    pub done_before: u32,
    /// Trained and written now.
    pub trained: u32,
    /// Batches trained and written now.
    pub batches: usize,
    /// Stopped by `stop` before the end (a batch cut short was not written; finished ones were).
    pub interrupted: bool,
    /// Wall seconds of the whole call, checks and folder setup included.
    pub seconds: f64,
    /// The device kind trained on (`cpu` or `gpu`); empty when nothing was left to train.
    pub backend: String,
}

/// What every schedule's driver shares while it trains a folder's runs.
pub struct Drive<'a> {
    /// The sweep.
    pub spec: &'a Spec,
    /// The device batches train on.
    pub device: &'a Device,
    /// The sweep folder.
    pub dir: &'a Path,
    /// Most runs per batch.
    pub size: usize,
    /// Ctrl-C.
    pub stop: &'a AtomicBool,
    /// Appends to runs.jsonl.
    pub writer: RunsWriter,
    /// The progress bar.
    pub bar: Bar,
    /// When training began.
    pub t_runs: Instant,
    /// What the run reports.
    pub report: &'a mut RunReport,
    /// One-line notes.
    pub log: &'a mut dyn FnMut(&str),
}

impl Drive<'_> {
    /// True once Ctrl-C asked to stop: the driver stops before its next batch, and the sweep
    /// reports itself interrupted.
    pub fn stopped(&mut self) -> bool {
        let s = self.stop.load(Ordering::Relaxed);
        self.report.interrupted |= s;
        s
    }

    /// Marks the sweep interrupted (a batch cut short is not written).
    pub fn interrupted(&mut self) {
        self.report.interrupted = true;
    }

    /// Trains runs `ids` (one batch: they share a batch key) to `until` episodes, each from its
    /// `saved` state when it has one (fresh otherwise), drawing the bar as they go; `keep`: also
    /// save every run's state. `None` when Ctrl-C cut it short.
    pub fn train(
        &self,
        ids: &[u32],
        saved: &[Option<Saved>],
        until: u32,
        keep: bool,
    ) -> Result<Option<Trained>> {
        match self.spec.algorithm {
            Algorithm::Q => self.train_as::<QBatch>(ids, saved, until, keep),
            Algorithm::Dqn => self.train_as::<DqnBatch>(ids, saved, until, keep),
        }
    }

    fn train_as<L: Learner>(
        &self,
        ids: &[u32],
        saved: &[Option<Saved>],
        until: u32,
        keep: bool,
    ) -> Result<Option<Trained>> {
        let spec = self.spec;
        let restored: Vec<Option<&Saved>> = saved.iter().map(Option::as_ref).collect();
        let settings: Vec<&Settings> = ids.iter().map(|&id| spec.settings(id)).collect();
        let mut batch = build::<L>(spec, self.device, ids, &settings, &restored)?;
        let share = |p: &Snapshot| p.episodes_done as f64 / p.episodes_total.max(1) as f64;
        let advanced = batch.advance(until, self.stop, &mut |p| self.draw(ids.len(), share(p)))?;
        if advanced.interrupted {
            return Ok(None);
        }
        let (outcomes, curves, timing) = measure(spec, &batch, ids, advanced.wall_seconds)?;
        let saved = if keep { batch.save()? } else { Vec::new() };
        Ok(Some(Trained { outcomes, curves, timing, saved }))
    }

    /// Draws the bar with `runs` more runs under way (`share` of them done).
    pub fn draw(&self, runs: usize, share: f64) {
        let before = self.report.done_before as f64 + self.report.trained as f64;
        let now = before + share * runs as f64;
        let rate_text =
            rate(now - self.report.done_before as f64, self.t_runs.elapsed().as_secs_f64(), "runs");
        self.bar.set(now as u64, &rate_text);
    }

    /// Appends finished runs' records (one write, on disk before it returns).
    pub fn append(&mut self, records: &[RunRecord]) -> Result<()> {
        self.writer.append(records)?;
        self.report.trained += records.len() as u32;
        Ok(())
    }

    /// Counts a batch trained.
    pub fn batch_done(&mut self) {
        self.report.batches += 1;
    }
}

/// What training a batch to a boundary gave.
pub struct Trained {
    /// Every run's outcome at the boundary.
    pub outcomes: Vec<Outcome>,
    /// Every run's thinned learning curve.
    pub curves: Vec<Curve>,
    /// The batch's device and wall time.
    pub timing: Timing,
    /// Every run's whole state (when asked for).
    pub saved: Vec<Saved>,
}

/// The runs of `ids` as a batch of learner `L` with `settings` (one each), restored from `saved`
/// where given.
pub fn build<L: Learner>(
    spec: &Spec,
    device: &Device,
    ids: &[u32],
    settings: &[&Settings],
    saved: &[Option<&Saved>],
) -> Result<L> {
    let settings = typed::<L>(settings.iter().copied())?;
    let runs: Vec<Run<'_, L::Settings>> = ids
        .iter()
        .zip(&settings)
        .map(|(&id, s)| Run { settings: *s, seed: run_seed(spec.seed, id), stream: id })
        .collect();
    L::build(device, &spec_mazes(spec, ids[0]), &runs, saved)
}

/// The mazes of run `id`'s batch.
pub fn spec_mazes(spec: &Spec, id: u32) -> Mazes<'_> {
    let maze = &spec.mazes[&spec.settings(id).maze_key()];
    Mazes { train: maze.train(), set: &maze.set, eval: &maze.eval }
}

/// Outcomes, thinned curves and timing of a batch that just advanced.
pub fn measure<L: Learner>(
    spec: &Spec,
    batch: &L,
    ids: &[u32],
    wall_seconds: f64,
) -> Result<(Vec<Outcome>, Vec<Curve>, Timing)> {
    let outcomes = batch.outcomes(&spec_mazes(spec, ids[0]))?;
    let with_loss = L::ALGORITHM == Algorithm::Dqn;
    let curves = batch
        .curve_points()?
        .iter()
        .zip(&outcomes)
        .map(|(c, o)| Curve::thin(o.episodes, c.iter().map(|p| (p.episode, p.steps, p.loss)), with_loss))
        .collect();
    let d = batch.device();
    let timing = Timing {
        backend: d.kind().into(),
        adapter: d.name(),
        software_adapter: d.is_software(),
        batch_runs: ids.len() as u32,
        batch_seconds: wall_seconds,
    };
    Ok((outcomes, curves, timing))
}

/// The records of runs `ids` from what their batch gave, with each run's schedule part.
pub fn records(
    spec: &Spec,
    ids: &[u32],
    t: Trained,
    schedule: impl Fn(u32) -> Option<RunSchedule>,
) -> Vec<RunRecord> {
    ids.iter()
        .zip(t.outcomes)
        .zip(t.curves)
        .map(|((&id, outcome), curve)| record(spec, id, outcome, curve, t.timing.clone(), schedule(id)))
        .collect()
}

/// Run `id`'s record: the fields that come from the spec alone, with what it did.
pub fn record(
    spec: &Spec,
    id: u32,
    outcome: Outcome,
    curve: Curve,
    timing: Timing,
    schedule: Option<RunSchedule>,
) -> RunRecord {
    let run = spec.run(id);
    RunRecord {
        id,
        config: run.config,
        case: spec.configs[run.config as usize].case,
        repeat: run.repeat,
        seed: run.seed,
        settings: spec.settings(id).clone(),
        outcome,
        curve,
        timing,
        schedule,
    }
}
