//! One interface over both learners, from the settings users type to a batch being trained:
//! [`Settings`] (one run's settings, for either learner), [`Run`] (settings, seed and stream of one
//! agent), [`LearnerSettings`] (what every learner's settings struct answers) and [`Learner`]
//! (build a batch from runs, possibly restoring saved agents; advance it to a boundary; read each
//! agent's [`Outcome`]; save every agent; continue). `train`, `sweep` and the Python package drive
//! both learners through these, so a third learner implements two traits and touches no caller.

use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};

use super::{from_table, keys, DqnSettings, QSettings};
use crate::dqn::DqnBatch;
use crate::error::{Error, Result};
use crate::kernels::{Device, MazeSet};
use crate::learn::{Advanced, Algorithm, CurveLayout, CurvePoint, Outcome, Saved, Snapshot, TrainResult};
use crate::maze::Maze;
use crate::qlearn::QBatch;

impl Algorithm {
    /// The settings a spec of this algorithm may name, in record order.
    pub fn keys(self) -> &'static [&'static str] {
        match self {
            Algorithm::Q => keys::<QSettings>(),
            Algorithm::Dqn => keys::<DqnSettings>(),
        }
    }

    /// The settings `table` gives, the rest at their defaults; errors name the key.
    pub fn settings(self, table: &toml::Table) -> Result<Settings> {
        Ok(match self {
            Algorithm::Q => Settings::Q(from_table(table, self.title())?),
            Algorithm::Dqn => Settings::Dqn(from_table(table, self.title())?),
        })
    }
}

/// One run's settings, for either learner. In JSON it is the learner's settings object as is (the
/// manifest names the algorithm; the two key sets differ, so a line reads back unambiguously).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
// One value per configuration, made once and read many times: the size of the DQN variant (its
// pool keys) costs nothing worth a box at every match.
#[allow(clippy::large_enum_variant)]
pub enum Settings {
    /// A Q-learning run.
    Q(QSettings),
    /// A DQN run.
    Dqn(DqnSettings),
}

impl Settings {
    /// The learner.
    pub fn algorithm(&self) -> Algorithm {
        match self {
            Settings::Q(_) => Algorithm::Q,
            Settings::Dqn(_) => Algorithm::Dqn,
        }
    }

    fn common(&self) -> &dyn LearnerSettings {
        match self {
            Settings::Q(s) => s,
            Settings::Dqn(s) => s,
        }
    }

    /// The `maze` setting.
    pub fn maze(&self) -> &str {
        self.common().maze()
    }

    /// The key of the mazes its batch trains and is evaluated on (the maze, or a DQN's pools).
    pub fn maze_key(&self) -> String {
        match self {
            Settings::Q(s) => s.maze.clone(),
            Settings::Dqn(s) => s.maze_key(),
        }
    }

    /// Whether episodes start on random open cells.
    pub fn random_start(&self) -> bool {
        self.common().random_start()
    }

    /// Checks the settings as training would.
    pub fn validate(&self) -> Result<()> {
        self.common().check()
    }

    /// Runs with equal keys share a batch.
    pub fn batch_key(&self) -> String {
        self.common().batch_key()
    }

    /// Episodes (DQN: iterations) of each run's budget.
    pub fn budget(&self) -> u32 {
        self.common().budget()
    }

    /// The greedy-path check interval (`check_every`).
    pub fn check_every(&self) -> u32 {
        self.common().check_every()
    }

    /// These settings with `key` set to `value` (a spec's TOML value); an error names the key.
    pub fn with(&self, key: &str, value: &toml::Value) -> Result<Settings> {
        let mut json = serde_json::to_value(self).map_err(|e| Error::invalid(key, e.to_string()))?;
        json[key] = serde_json::to_value(value).map_err(|e| Error::setting(key, e.to_string()))?;
        Ok(match self {
            Settings::Q(_) => {
                Settings::Q(serde_json::from_value(json).map_err(|e| Error::setting(key, e.to_string()))?)
            }
            Settings::Dqn(_) => {
                Settings::Dqn(serde_json::from_value(json).map_err(|e| Error::setting(key, e.to_string()))?)
            }
        })
    }

    /// Runs with equal keys can restore each other's saved state: their batch key and the
    /// layout of an agent's state (DQN: width, replay and optimiser).
    pub fn layout_key(&self) -> String {
        match self {
            Settings::Q(s) => s.batch_key(),
            Settings::Dqn(s) => {
                format!("{}|{}|{}|{}|{}", s.batch_key(), s.hidden, s.buffer, s.holdout, s.optimizer)
            }
        }
    }

    /// Host bytes one run of these settings needs on a maze of `cells` cells.
    pub fn bytes_per_agent(&self, cells: u32) -> u64 {
        self.common().bytes_per_agent(cells)
    }

    /// The Q-learning settings; `None` for a DQN run.
    pub fn as_q(&self) -> Option<&QSettings> {
        match self {
            Settings::Q(s) => Some(s),
            Settings::Dqn(_) => None,
        }
    }

    /// The DQN settings; `None` for a Q-learning run.
    pub fn as_dqn(&self) -> Option<&DqnSettings> {
        match self {
            Settings::Dqn(s) => Some(s),
            Settings::Q(_) => None,
        }
    }
}

/// One agent of a batch: its settings, seed and RNG stream.
#[derive(Debug)]
pub struct Run<'a, S> {
    /// The run's settings.
    pub settings: &'a S,
    /// Its seed.
    pub seed: u32,
    /// Its RNG stream (its id in its sweep, or its index in its batch).
    pub stream: u32,
}

impl<S> Clone for Run<'_, S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S> Copy for Run<'_, S> {}

/// What every learner's settings struct answers.
pub trait LearnerSettings: std::fmt::Debug {
    /// The `maze` setting.
    fn maze(&self) -> &str;
    /// Whether episodes start on random open cells.
    fn random_start(&self) -> bool;
    /// Checks the settings as training would (one maze a network).
    fn check(&self) -> Result<()>;
    /// Runs with equal keys can share a batch.
    fn batch_key(&self) -> String;
    /// Episodes (DQN: iterations) of the budget.
    fn budget(&self) -> u32;
    /// The greedy-path check interval.
    fn check_every(&self) -> u32;
    /// Host bytes one agent of these settings needs on a maze of `cells` cells (tables or
    /// networks, optimiser, replay, curve, results).
    fn bytes_per_agent(&self, cells: u32) -> u64;
}

impl LearnerSettings for QSettings {
    fn maze(&self) -> &str {
        &self.maze
    }
    fn random_start(&self) -> bool {
        self.random_start
    }
    fn check(&self) -> Result<()> {
        self.validate()
    }
    fn batch_key(&self) -> String {
        QSettings::batch_key(self)
    }
    fn budget(&self) -> u32 {
        self.episodes
    }
    fn check_every(&self) -> u32 {
        self.check_every
    }
    fn bytes_per_agent(&self, cells: u32) -> u64 {
        crate::qlearn::bytes_per_agent(cells as usize, CurveLayout::DEFAULT_LEN) + 256
    }
}

impl LearnerSettings for DqnSettings {
    fn maze(&self) -> &str {
        &self.maze
    }
    fn random_start(&self) -> bool {
        !self.fixed_start
    }
    fn check(&self) -> Result<()> {
        self.validate(self.pool.unwrap_or(1).max(1))
    }
    fn batch_key(&self) -> String {
        DqnSettings::batch_key(self)
    }
    fn budget(&self) -> u32 {
        self.iterations
    }
    fn check_every(&self) -> u32 {
        self.check_every
    }
    fn bytes_per_agent(&self, cells: u32) -> u64 {
        let in_dim = self.encoding().map_or(cells, |e| e.in_dim(cells));
        crate::dqn::bytes_per_agent(in_dim, &self.agent_params(0, 0, 0, 1), CurveLayout::DEFAULT_LEN) + 512
    }
}

/// The mazes of a batch: those it trains on (every network on all of them, one per iteration in
/// turn; a Q-learning batch on the first), their device tables, and mazes to evaluate on.
#[derive(Clone, Copy, Debug)]
pub struct Mazes<'a> {
    /// Training mazes.
    pub train: &'a [Maze],
    /// `MazeSet::new(train)`.
    pub set: &'a MazeSet,
    /// Mazes the agents never saw (DQN reports its success rate on them; may be empty).
    pub eval: &'a [Maze],
}

/// A batch of one learner's agents on one device, driven through boundaries.
pub trait Learner: Sized {
    /// The learner's settings.
    type Settings: LearnerSettings;
    /// Which learner it is.
    const ALGORITHM: Algorithm;

    /// The settings of `s` when they are this learner's.
    fn settings_of(s: &Settings) -> Option<&Self::Settings>;

    /// A batch of `runs` on `mazes`; agent `i` starts from `saved[i]` when there is one (a state
    /// [`Self::save`] wrote from a batch of the same settings and mazes), fresh otherwise.
    fn build(
        device: &Device,
        mazes: &Mazes<'_>,
        runs: &[Run<'_, Self::Settings>],
        saved: &[Option<&Saved>],
    ) -> Result<Self>;

    /// The device it runs on.
    fn device(&self) -> &Device;

    /// Trains every agent until it has completed `until` episodes (its own budget at most) or
    /// `stop` is set; dispatches are sized to take about 0.2 s.
    fn advance(
        &mut self,
        until: u32,
        stop: &AtomicBool,
        progress: &mut dyn FnMut(&Snapshot),
    ) -> Result<Advanced>;

    /// Each agent's outcome now, over the window since the last advance began.
    fn outcomes(&self, mazes: &Mazes<'_>) -> Result<Vec<Outcome>>;

    /// The recorded points of every agent's learning curve.
    fn curve_points(&self) -> Result<Vec<Vec<CurvePoint>>>;

    /// Every agent's whole state.
    fn save(&self) -> Result<Vec<Saved>>;

    /// The result of training so far, as `train` reports it.
    fn result(&self, mazes: &Mazes<'_>, advanced: &Advanced) -> Result<TrainResult>;

    /// Population-based training's exploit step: agent `dst` becomes a copy of agent `src` (its
    /// table or networks, on the device, and its settings) for every `(src, dst)` of `pairs`.
    fn copy_agents(&mut self, pairs: &[(usize, usize)]) -> Result<()>;

    /// Population-based training's explore step: each `(agent, run)` trains on from here with
    /// `run`'s settings (its seed and stream unchanged).
    fn set_settings(&mut self, changes: &[(usize, Run<'_, Self::Settings>)]) -> Result<()>;
}

/// The [`Learner`] methods a batch type implements by its own method of the same name.
macro_rules! same_as_batch {
    ($batch:ident) => {
        fn device(&self) -> &Device {
            $batch::device(self)
        }

        fn advance(
            &mut self,
            until: u32,
            stop: &AtomicBool,
            progress: &mut dyn FnMut(&Snapshot),
        ) -> Result<Advanced> {
            $batch::advance(self, until, 0, stop, progress)
        }

        fn curve_points(&self) -> Result<Vec<Vec<CurvePoint>>> {
            $batch::curve_points(self)
        }

        fn save(&self) -> Result<Vec<Saved>> {
            $batch::save(self)
        }

        fn copy_agents(&mut self, pairs: &[(usize, usize)]) -> Result<()> {
            $batch::copy_agents(self, pairs)
        }
    };
}

impl Learner for QBatch {
    type Settings = QSettings;
    const ALGORITHM: Algorithm = Algorithm::Q;

    fn settings_of(s: &Settings) -> Option<&QSettings> {
        s.as_q()
    }

    fn build(
        device: &Device,
        mazes: &Mazes<'_>,
        runs: &[Run<'_, QSettings>],
        saved: &[Option<&Saved>],
    ) -> Result<Self> {
        let data = crate::qlearn::restore(super::q::batch_data(mazes.set.clone(), runs)?, saved)?;
        QBatch::new(device, data)
    }

    same_as_batch!(QBatch);

    fn outcomes(&self, _mazes: &Mazes<'_>) -> Result<Vec<Outcome>> {
        QBatch::outcomes(self)
    }

    fn result(&self, _mazes: &Mazes<'_>, advanced: &Advanced) -> Result<TrainResult> {
        QBatch::result(self, advanced)
    }

    fn set_settings(&mut self, changes: &[(usize, Run<'_, QSettings>)]) -> Result<()> {
        let params: Vec<_> =
            changes.iter().map(|(i, r)| (*i, r.settings.agent_params(r.seed, r.stream, 0))).collect();
        QBatch::set_agents(self, &params)
    }
}

impl Learner for DqnBatch {
    type Settings = DqnSettings;
    const ALGORITHM: Algorithm = Algorithm::Dqn;

    fn settings_of(s: &Settings) -> Option<&DqnSettings> {
        s.as_dqn()
    }

    fn build(
        device: &Device,
        mazes: &Mazes<'_>,
        runs: &[Run<'_, DqnSettings>],
        saved: &[Option<&Saved>],
    ) -> Result<Self> {
        let data = crate::dqn::restore(super::dqn::batch_data(mazes.train, runs)?, saved)?;
        let mut batch = DqnBatch::new(device, data)?;
        // Runs of a batch share it (it is part of the batch key).
        batch.set_eval_epsilon(runs.first().map_or(0.0, |r| r.settings.eval_epsilon));
        Ok(batch)
    }

    same_as_batch!(DqnBatch);

    fn outcomes(&self, mazes: &Mazes<'_>) -> Result<Vec<Outcome>> {
        DqnBatch::outcomes(self, mazes.train, mazes.eval)
    }

    fn result(&self, mazes: &Mazes<'_>, advanced: &Advanced) -> Result<TrainResult> {
        DqnBatch::result(self, mazes.train, mazes.eval, advanced)
    }

    fn set_settings(&mut self, changes: &[(usize, Run<'_, DqnSettings>)]) -> Result<()> {
        let agents = &self.layout().agents;
        let params: Vec<_> = changes
            .iter()
            .map(|(i, r)| {
                (*i, r.settings.agent_params(r.seed, r.stream, agents[*i].maze, agents[*i].maze_count))
            })
            .collect();
        DqnBatch::set_agents(self, &params)
    }
}

/// The typed settings of every run of a batch, all of learner `L` (a sweep of one algorithm).
pub fn typed<'a, L: Learner>(settings: impl Iterator<Item = &'a Settings>) -> Result<Vec<&'a L::Settings>> {
    settings
        .map(|s| {
            L::settings_of(s).ok_or_else(|| {
                Error::invalid(
                    "algorithm",
                    format!("a {} run in a {} batch", s.algorithm().title(), L::ALGORITHM.title()),
                )
            })
        })
        .collect()
}
