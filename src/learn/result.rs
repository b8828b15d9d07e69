//! A trained batch as `train` reports it, for every learner: one [`AgentRow`] per agent (who it
//! is, its [`Outcome`], its learning curve) and the batch's totals ([`TrainResult`]), written as
//! `agents.csv`, `curves.csv` and `summary.json`.

use std::path::Path;

use serde::ser::{SerializeMap, SerializeTuple};
use serde::{Serialize, Serializer};

use super::outcome::{Algorithm, Outcome};
use crate::error::{Error, Result};
use crate::stats::mean;

/// A setting shown beside an agent's outcome (Q-learning: alpha, gamma, epsilon; DQN: hidden,
/// gamma, lr, batch_size).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shown {
    /// A whole number.
    U32(u32),
    /// A real number.
    F32(f32),
}

impl Serialize for Shown {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Shown::U32(v) => s.serialize_u32(*v),
            Shown::F32(v) => s.serialize_f32(*v),
        }
    }
}

/// One point of a learning curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CurvePoint {
    /// 0-based episode (DQN: iteration).
    pub episode: u32,
    /// Steps the episode took.
    pub steps: u32,
    /// The episode's return (undiscounted sum of rewards); `return` in `curves.csv`.
    #[serde(rename = "return")]
    pub ret: f32,
    /// DQN: mean minibatch loss over the episode's gradient steps (`None`: no step yet).
    pub loss: Option<f32>,
}

/// One agent of a trained batch.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentRow {
    /// The learner (it decides which outcome fields the row shows).
    pub learner: Algorithm,
    /// Index of the agent in its batch (row order of `agents.csv`).
    pub agent: usize,
    /// RNG seed the agent trained with.
    pub seed: u32,
    /// RNG stream (the agent's id in its run or sweep).
    pub stream: u32,
    /// Settings shown beside the outcome, by name.
    pub shown: Vec<(&'static str, Shown)>,
    /// What it did.
    pub outcome: Outcome,
    /// The recorded episodes of its learning curve (all up to the curve's `full` count, then
    /// every `stride`-th); written to `curves.csv`, not to `agents.csv`.
    pub curve: Vec<CurvePoint>,
}

impl AgentRow {
    /// One row per agent of a batch, in agent order: `outcomes[i]` and `curves[i]` with agent
    /// `i`'s seed, stream and shown settings from `who(i)`.
    pub fn rows(
        learner: Algorithm,
        outcomes: Vec<Outcome>,
        curves: Vec<Vec<CurvePoint>>,
        who: impl Fn(usize) -> (u32, u32, Vec<(&'static str, Shown)>),
    ) -> Vec<AgentRow> {
        outcomes
            .into_iter()
            .zip(curves)
            .enumerate()
            .map(|(agent, (outcome, curve))| {
                let (seed, stream, shown) = who(agent);
                AgentRow { learner, agent, seed, stream, shown, outcome, curve }
            })
            .collect()
    }
}

/// A row as `summary.json` shows it: who the agent is, then its learner's outcome fields.
impl Serialize for AgentRow {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let (r, a) = (self, self.learner);
        let mut map = s.serialize_map(None)?;
        map.serialize_entry("agent", &r.agent)?;
        map.serialize_entry("seed", &r.seed)?;
        map.serialize_entry("stream", &r.stream)?;
        for (k, v) in &r.shown {
            map.serialize_entry(k, v)?;
        }
        r.outcome.write_row_entries(a, &mut map)?;
        map.end()
    }
}

/// An [`AgentRow`] as one CSV record (the header comes from [`header`]).
struct CsvRow<'a>(&'a AgentRow);

impl Serialize for CsvRow<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let (r, a) = (self.0, self.0.learner);
        let mut t = s.serialize_tuple(3 + r.shown.len() + Outcome::row_keys(a).count())?;
        t.serialize_element(&r.agent)?;
        t.serialize_element(&r.seed)?;
        t.serialize_element(&r.stream)?;
        for (_, v) in &r.shown {
            t.serialize_element(v)?;
        }
        r.outcome.write_row_elements(a, &mut t)?;
        t.end()
    }
}

/// What a DQN batch adds to the totals.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DqnTotals {
    /// State encoding of the inputs: `onehot`, `coords` or `sensors`.
    pub encoding: String,
    /// Gradient steps over all networks.
    pub total_updates: u64,
    /// Wall time over the largest iteration budget.
    pub seconds_per_iteration: f64,
    /// Minibatch samples x gradient steps per second, over all agents.
    pub sample_gradients_per_second: f64,
    /// Fraction whose final greedy path reaches a goal.
    pub success_fraction: f64,
    /// Fraction whose final greedy path is a shortest path.
    pub optimal_fraction: f64,
    /// Mean over networks of `r2_targets` (`None`: no network has one).
    pub r2_targets_mean: Option<f64>,
    /// Mean over networks of `r_targets`.
    pub r_targets_mean: Option<f64>,
    /// Mean over networks of `r2_vstar`.
    pub r2_vstar_mean: Option<f64>,
    /// Mean over networks of `eval_success` (`None`: no evaluation mazes).
    pub eval_success_mean: Option<f64>,
    /// Mean over networks of `eval_path_ratio` (`None`: none reached a goal there).
    pub eval_path_ratio_mean: Option<f64>,
    /// A uniformly random policy on the evaluation mazes, to read the networks' scores against
    /// (`None`: no evaluation mazes).
    pub eval_random: Option<RandomScore>,
}

/// A uniformly random policy's score on the evaluation mazes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RandomScore {
    /// Random walks from each maze's start.
    pub walks: u32,
    /// Steps a walk may take (the training episodes' cap).
    pub max_steps: u32,
    /// Fraction of the walks that reached a goal.
    pub success: f64,
    /// Mean over those walks of their length over the maze's shortest path.
    pub path_ratio: Option<f64>,
}

/// A trained batch: its device, totals and rows.
#[derive(Clone, Debug, Serialize)]
pub struct TrainResult {
    /// The learner.
    #[serde(skip)]
    pub algorithm: Algorithm,
    /// Agents trained.
    pub agents: usize,
    /// Where it ran: `cpu` or `gpu`.
    pub backend: String,
    /// The GPU adapter's name, or the CPU path's (`cpu (N threads)`).
    pub adapter: String,
    /// True when the adapter is a software one (llvmpipe/lavapipe): its timings are not a GPU's.
    pub software_adapter: bool,
    /// Environment steps over all agents.
    pub total_steps: u64,
    /// Seconds from the first dispatch to the end of training (measuring not included).
    pub wall_seconds: f64,
    /// Environment steps over all agents per wall second.
    pub agent_steps_per_second: f64,
    /// Fraction of agents whose greedy path was a shortest path at a check.
    pub converged_fraction: f64,
    /// Mean final greedy path length over the agents that reach a goal (`None`: none do).
    pub mean_final_path_len: Option<f64>,
    /// DQN's totals (`None` for Q-learning).
    #[serde(flatten)]
    pub dqn: Option<DqnTotals>,
    /// True when the stop flag (Ctrl-C) ended training before every budget was spent.
    pub interrupted: bool,
    /// One row per agent, in batch order.
    pub rows: Vec<AgentRow>,
}

/// A row of `curves.csv`.
#[derive(Serialize)]
struct CurveRow {
    agent: usize,
    episode: u32,
    steps: u32,
    #[serde(rename = "return")]
    ret: f32,
}

/// A row of a DQN batch's `curves.csv`.
#[derive(Serialize)]
struct LossCurveRow {
    agent: usize,
    episode: u32,
    steps: u32,
    #[serde(rename = "return")]
    ret: f32,
    loss: Option<f32>,
}

impl TrainResult {
    /// The totals of `rows`, trained by `algorithm` on `device` in `wall_seconds`; `dqn` adds
    /// DQN's (see [`DqnTotals`]).
    pub fn new(
        algorithm: Algorithm,
        device: &crate::kernels::Device,
        rows: Vec<AgentRow>,
        wall_seconds: f64,
        interrupted: bool,
        dqn: Option<DqnTotals>,
    ) -> Self {
        let n = rows.len().max(1);
        let total_steps: u64 = rows.iter().map(|r| r.outcome.steps as u64).sum();
        Self {
            algorithm,
            agents: rows.len(),
            backend: device.kind().to_string(),
            adapter: device.name(),
            software_adapter: device.is_software(),
            total_steps,
            wall_seconds,
            agent_steps_per_second: total_steps as f64 / wall_seconds.max(1e-9),
            converged_fraction: rows.iter().filter(|r| r.outcome.converged).count() as f64 / n as f64,
            mean_final_path_len: mean(rows.iter().filter_map(|r| r.outcome.final_path_len.map(f64::from))),
            dqn,
            interrupted,
            rows,
        }
    }

    /// The header of `agents.csv`.
    pub fn header(&self) -> Vec<&'static str> {
        let mut h = vec!["agent", "seed", "stream"];
        if let Some(r) = self.rows.first() {
            h.extend(r.shown.iter().map(|(k, _)| *k));
        }
        h.extend(Outcome::row_keys(self.algorithm));
        h
    }

    /// The text of `agents.csv`: one row per agent.
    pub fn agents_csv(&self) -> Result<Vec<u8>> {
        let err = |e: csv::Error| Error::invalid("csv", e.to_string());
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(self.header()).map_err(err)?;
        for r in &self.rows {
            w.serialize(CsvRow(r)).map_err(err)?;
        }
        w.into_inner().map_err(|e| Error::invalid("csv", e.to_string()))
    }

    /// Writes `agents.csv` (one row per agent), `curves.csv` (agent, episode, steps, return; DQN
    /// also loss) and `summary.json` (this result with its rows) into `dir`, making it if needed.
    pub fn write_outputs(&self, dir: &Path) -> Result<()> {
        crate::io::make_dir(dir)?;
        crate::io::write_file(&dir.join("agents.csv"), &self.agents_csv()?)?;
        let points = self.rows.iter().flat_map(|r| r.curve.iter().map(move |p| (r.agent, p)));
        let curves = match self.algorithm {
            Algorithm::Q => crate::io::csv_text(points.map(|(agent, p)| CurveRow {
                agent,
                episode: p.episode,
                steps: p.steps,
                ret: p.ret,
            }))?,
            Algorithm::Dqn => crate::io::csv_text(points.map(|(agent, p)| LossCurveRow {
                agent,
                episode: p.episode,
                steps: p.steps,
                ret: p.ret,
                loss: p.loss,
            }))?,
        };
        crate::io::write_file(&dir.join("curves.csv"), &curves)?;
        crate::io::write_json(&dir.join("summary.json"), self)
    }
}
