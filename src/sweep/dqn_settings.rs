//! The settings of one DQN run, as a sweep spec names them: every `mazerl train dqn` option that
//! shapes a network's training, its flag spelled with underscores (`--batch-size` is
//! `batch_size`). Values come in as TOML and leave as the library's [`DqnConfig`] and
//! [`DqnBatchConfig`]. `mazerl train dqn` builds its networks through this type too, so a spec and
//! the command line mean the same thing by every name.

use serde::{Deserialize, Serialize};

use super::settings::{
    at_most_one_schedule, boolean, float, int, optional, spec_names, type_error, BatchKey, PAPER_MAZE_PATH,
};
use crate::dqn::{DqnBatchConfig, DqnConfig, Encoding, Loss, LrDecay, Optimizer, TargetUpdate};
use crate::env::{Rewards, StartMode};
use crate::error::{Error, Result};
use crate::qlearn::EpsilonSchedule;

/// Every setting a DQN spec may name, in the order runs.jsonl lists them.
pub const DQN_KEYS: &[&str] = &[
    "maze",
    "hidden",
    "iterations",
    "max_steps",
    "encoding",
    "gamma",
    "epsilon",
    "no_epsilon",
    "epsilon_fixed",
    "epsilon_decay",
    "epsilon_linear",
    "adaptive_epsilon",
    "epsilon_min",
    "lr",
    "lr_min",
    "lr_decay_steps",
    "optimizer",
    "beta1",
    "beta2",
    "adam_eps",
    "huber",
    "mse",
    "grad_clip",
    "weight_decay",
    "batch_size",
    "buffer",
    "holdout",
    "learn_start",
    "train_every",
    "updates_per_step",
    "target_update",
    "tau",
    "no_double",
    "stop_at_converged",
    "n_step",
    "q_init",
    "fixed_tail",
    "reward_goal",
    "reward_step",
    "reward_wall",
    "fixed_start",
    "alternate_starts",
    "check_every",
];

/// The settings of one DQN run. Options that can be off (`epsilon_decay`, `tau`, `grad_clip`, ...)
/// are `false` in TOML and `null` in JSON when off. `epsilon_decay` unset means the default
/// schedule (decay by [`DqnConfig::default`]'s rate) unless another schedule is chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DqnSettings {
    pub maze: String,
    pub hidden: u32,
    pub iterations: u32,
    pub max_steps: u32,
    /// `onehot`, `coords` or `sensors`.
    pub encoding: String,
    pub gamma: f32,
    pub epsilon: f32,
    pub no_epsilon: bool,
    pub epsilon_fixed: bool,
    pub epsilon_decay: Option<f32>,
    pub epsilon_linear: Option<u32>,
    pub adaptive_epsilon: Option<f32>,
    pub epsilon_min: f32,
    pub lr: f32,
    pub lr_min: f32,
    /// 0: a constant rate.
    pub lr_decay_steps: u32,
    /// `adam` or `sgd`.
    pub optimizer: String,
    pub beta1: f32,
    pub beta2: f32,
    pub adam_eps: f32,
    pub huber: f32,
    pub mse: bool,
    pub grad_clip: Option<f32>,
    pub weight_decay: f32,
    pub batch_size: u32,
    pub buffer: u32,
    pub holdout: u32,
    pub learn_start: u32,
    pub train_every: u32,
    pub updates_per_step: u32,
    pub target_update: u32,
    pub tau: Option<f32>,
    pub no_double: bool,
    /// End training at the first check that finds the shortest path (early stopping).
    #[serde(default)]
    pub stop_at_converged: bool,
    pub n_step: u32,
    pub q_init: f32,
    /// The last fraction of the iterations starts on the start cell (0 in records written before
    /// it existed, which is how those runs trained).
    #[serde(default)]
    pub fixed_tail: f32,
    pub reward_goal: f32,
    pub reward_step: f32,
    pub reward_wall: f32,
    pub fixed_start: bool,
    pub alternate_starts: bool,
    pub check_every: u32,
}

/// The `train dqn` defaults: [`DqnConfig::default`] and [`DqnBatchConfig::default`].
impl Default for DqnSettings {
    fn default() -> Self {
        let c = DqnConfig::default();
        let b = DqnBatchConfig::default();
        let (beta1, beta2, adam_eps) = match c.optimizer {
            Optimizer::Adam { beta1, beta2, eps } => (beta1, beta2, eps),
            Optimizer::Sgd => (0.9, 0.999, 1e-8),
        };
        Self {
            maze: PAPER_MAZE_PATH.into(),
            hidden: c.hidden,
            iterations: c.episodes,
            max_steps: c.max_steps,
            encoding: encoding_name(b.encoding).into(),
            gamma: c.gamma,
            epsilon: c.epsilon,
            no_epsilon: false,
            epsilon_fixed: false,
            epsilon_decay: None,
            epsilon_linear: None,
            adaptive_epsilon: None,
            epsilon_min: schedule_min(c.epsilon_schedule),
            lr: c.lr,
            lr_min: c.lr_decay.map_or(c.lr, |d| d.min),
            lr_decay_steps: c.lr_decay.map_or(0, |d| d.steps),
            optimizer: match c.optimizer {
                Optimizer::Adam { .. } => "adam",
                Optimizer::Sgd => "sgd",
            }
            .into(),
            beta1,
            beta2,
            adam_eps,
            huber: match c.loss {
                Loss::Huber { delta } => delta,
                Loss::Mse => 1.0,
            },
            mse: matches!(c.loss, Loss::Mse),
            grad_clip: c.grad_clip,
            weight_decay: c.weight_decay,
            batch_size: c.batch_size,
            buffer: c.buffer,
            holdout: c.holdout,
            learn_start: c.learn_start,
            train_every: c.train_every,
            updates_per_step: c.updates_per_step,
            target_update: match c.target {
                TargetUpdate::Hard { every } => every,
                TargetUpdate::Soft { .. } => 250,
            },
            tau: match c.target {
                TargetUpdate::Soft { tau } => Some(tau),
                TargetUpdate::Hard { .. } => None,
            },
            no_double: !c.double_q,
            stop_at_converged: c.stop_at_converged,
            n_step: c.n_step,
            q_init: c.q_init,
            fixed_tail: c.fixed_tail,
            reward_goal: b.rewards.goal,
            reward_step: b.rewards.step,
            reward_wall: b.rewards.wall,
            fixed_start: matches!(b.start, StartMode::Fixed),
            alternate_starts: b.alternate_starts,
            check_every: b.check_every,
        }
    }
}

/// The name of an encoding, as `--encoding` spells it.
pub fn encoding_name(e: Encoding) -> &'static str {
    match e {
        Encoding::OneHot => "onehot",
        Encoding::Coords => "coords",
        Encoding::Sensors => "sensors",
    }
}

fn schedule_min(s: EpsilonSchedule) -> f32 {
    match s {
        EpsilonSchedule::Decay { min, .. }
        | EpsilonSchedule::Linear { min, .. }
        | EpsilonSchedule::Adaptive { min, .. } => min,
        EpsilonSchedule::None | EpsilonSchedule::Fixed => 0.1,
    }
}

fn text(key: &str, v: &toml::Value) -> Result<String> {
    Ok(v.as_str().ok_or_else(|| type_error(key, "a string in quotes", v))?.into())
}

impl DqnSettings {
    /// Sets `key` from a TOML value; errors name the key and what it expects.
    pub fn set(&mut self, key: &str, v: &toml::Value) -> Result<()> {
        match key {
            "maze" => self.maze = text(key, v)?,
            "hidden" => self.hidden = int(key, v)?,
            "iterations" => self.iterations = int(key, v)?,
            "max_steps" => self.max_steps = int(key, v)?,
            "encoding" => self.encoding = text(key, v)?,
            "gamma" => self.gamma = float(key, v)?,
            "epsilon" => self.epsilon = float(key, v)?,
            "no_epsilon" => self.no_epsilon = boolean(key, v)?,
            "epsilon_fixed" => self.epsilon_fixed = boolean(key, v)?,
            "epsilon_decay" => self.epsilon_decay = optional(key, v, float)?,
            "epsilon_linear" => self.epsilon_linear = optional(key, v, int)?,
            "adaptive_epsilon" => self.adaptive_epsilon = optional(key, v, float)?,
            "epsilon_min" => self.epsilon_min = float(key, v)?,
            "lr" => self.lr = float(key, v)?,
            "lr_min" => self.lr_min = float(key, v)?,
            "lr_decay_steps" => self.lr_decay_steps = int(key, v)?,
            "optimizer" => self.optimizer = text(key, v)?,
            "beta1" => self.beta1 = float(key, v)?,
            "beta2" => self.beta2 = float(key, v)?,
            "adam_eps" => self.adam_eps = float(key, v)?,
            "huber" => self.huber = float(key, v)?,
            "mse" => self.mse = boolean(key, v)?,
            "grad_clip" => self.grad_clip = optional(key, v, float)?,
            "weight_decay" => self.weight_decay = float(key, v)?,
            "batch_size" => self.batch_size = int(key, v)?,
            "buffer" => self.buffer = int(key, v)?,
            "holdout" => self.holdout = int(key, v)?,
            "learn_start" => self.learn_start = int(key, v)?,
            "train_every" => self.train_every = int(key, v)?,
            "updates_per_step" => self.updates_per_step = int(key, v)?,
            "target_update" => self.target_update = int(key, v)?,
            "tau" => self.tau = optional(key, v, float)?,
            "no_double" => self.no_double = boolean(key, v)?,
            "stop_at_converged" => self.stop_at_converged = boolean(key, v)?,
            "n_step" => self.n_step = int(key, v)?,
            "q_init" => self.q_init = float(key, v)?,
            "fixed_tail" => self.fixed_tail = float(key, v)?,
            "reward_goal" => self.reward_goal = float(key, v)?,
            "reward_step" => self.reward_step = float(key, v)?,
            "reward_wall" => self.reward_wall = float(key, v)?,
            "fixed_start" => self.fixed_start = boolean(key, v)?,
            "alternate_starts" => self.alternate_starts = boolean(key, v)?,
            "check_every" => self.check_every = int(key, v)?,
            other => return Err(unknown_dqn_key(other)),
        }
        Ok(())
    }

    pub fn rewards(&self) -> Rewards {
        Rewards { goal: self.reward_goal, step: self.reward_step, wall: self.reward_wall }
    }

    pub fn encoding(&self) -> Result<Encoding> {
        match self.encoding.as_str() {
            "onehot" | "one-hot" => Ok(Encoding::OneHot),
            "coords" => Ok(Encoding::Coords),
            "sensors" => Ok(Encoding::Sensors),
            other => {
                Err(Error::setting("encoding", format!("'{other}' is not one of onehot, coords, sensors")))
            }
        }
    }

    /// The epsilon schedule; more than one schedule option is an error, as on the command line.
    pub fn schedule(&self) -> Result<EpsilonSchedule> {
        at_most_one_schedule(&[
            ("no_epsilon", self.no_epsilon),
            ("epsilon_fixed", self.epsilon_fixed),
            ("epsilon_decay", self.epsilon_decay.is_some()),
            ("epsilon_linear", self.epsilon_linear.is_some()),
            ("adaptive_epsilon", self.adaptive_epsilon.is_some()),
        ])?;
        let min = self.epsilon_min;
        let default_decay = match DqnConfig::default().epsilon_schedule {
            EpsilonSchedule::Decay { decay, .. } => decay,
            _ => 1e-5,
        };
        Ok(if self.no_epsilon {
            EpsilonSchedule::None
        } else if self.epsilon_fixed {
            EpsilonSchedule::Fixed
        } else if let Some(steps) = self.epsilon_linear {
            EpsilonSchedule::Linear { steps, min }
        } else if let Some(rate) = self.adaptive_epsilon {
            EpsilonSchedule::Adaptive { rate, min }
        } else {
            EpsilonSchedule::Decay { decay: self.epsilon_decay.unwrap_or(default_decay), min }
        })
    }

    fn optimizer(&self) -> Result<Optimizer> {
        match self.optimizer.as_str() {
            "sgd" => Ok(Optimizer::Sgd),
            "adam" => Ok(Optimizer::Adam { beta1: self.beta1, beta2: self.beta2, eps: self.adam_eps }),
            other => Err(Error::setting("optimizer", format!("'{other}' is not one of sgd, adam"))),
        }
    }

    /// The network for run `stream` with `seed`, cycling through `maze_count` mazes of its batch.
    /// Validated; errors name the spec key (`train dqn` renames them back to its flags).
    pub fn dqn_config(&self, seed: u32, stream: u32, maze_count: u32) -> Result<DqnConfig> {
        if self.tau.is_some() && self.target_update != DqnSettings::default().target_update {
            return Err(Error::setting(
                "tau",
                "soft (tau) and hard (target_update) target updates exclude each other; keep one",
            ));
        }
        if self.mse && self.huber != DqnSettings::default().huber {
            return Err(Error::setting("mse", "the loss is either mse or huber; keep one"));
        }
        if self.fixed_start && self.alternate_starts {
            return Err(Error::setting(
                "alternate_starts",
                "alternates fixed and random starts, so it excludes fixed_start",
            ));
        }
        let config = DqnConfig {
            hidden: self.hidden,
            gamma: self.gamma,
            epsilon: self.epsilon,
            epsilon_schedule: self.schedule()?,
            lr: self.lr,
            lr_decay: (self.lr_decay_steps > 0)
                .then_some(LrDecay { min: self.lr_min, steps: self.lr_decay_steps }),
            optimizer: self.optimizer()?,
            loss: if self.mse { Loss::Mse } else { Loss::Huber { delta: self.huber } },
            grad_clip: self.grad_clip,
            weight_decay: self.weight_decay,
            batch_size: self.batch_size,
            buffer: self.buffer,
            holdout: self.holdout,
            learn_start: self.learn_start,
            train_every: self.train_every,
            updates_per_step: self.updates_per_step,
            target: self
                .tau
                .map_or(TargetUpdate::Hard { every: self.target_update }, |tau| TargetUpdate::Soft { tau }),
            double_q: !self.no_double,
            stop_at_converged: self.stop_at_converged,
            n_step: self.n_step,
            q_init: self.q_init,
            fixed_tail: self.fixed_tail,
            max_steps: self.max_steps,
            episodes: self.iterations,
            seed,
            stream,
            maze: 0,
            maze_count,
        };
        self.encoding()?;
        config.validate(None).map_err(spec_names)?;
        self.rewards().validate().map_err(spec_names)?;
        Ok(config)
    }

    /// The shared settings of this run's batch.
    pub fn batch_config(&self) -> Result<DqnBatchConfig> {
        Ok(DqnBatchConfig {
            rewards: self.rewards(),
            start: if self.fixed_start { StartMode::Fixed } else { StartMode::RandomOpen },
            alternate_starts: self.alternate_starts,
            encoding: self.encoding()?,
            check_every: self.check_every,
            ..DqnBatchConfig::default()
        })
    }

    /// Runs with equal keys can share a batch: maze, rewards, starts, encoding, check interval
    /// and iteration budget (the learning-curve layout follows the largest budget).
    pub fn batch_key(&self) -> BatchKey {
        BatchKey(format!(
            "dqn|{}|{:08x}{:08x}{:08x}|{}|{}|{}|{}|{}",
            self.maze,
            self.reward_goal.to_bits(),
            self.reward_step.to_bits(),
            self.reward_wall.to_bits(),
            self.fixed_start,
            self.alternate_starts,
            self.encoding,
            self.check_every,
            self.iterations
        ))
    }
}

/// The error for a setting name that does not exist, listing those that do.
pub fn unknown_dqn_key(key: &str) -> Error {
    Error::setting(key, format!("is not a DQN setting; the settings are: {}", DQN_KEYS.join(", ")))
}
