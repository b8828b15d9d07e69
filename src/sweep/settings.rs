//! The settings of one Q-learning run, as a sweep spec names them: every `mazerl train q` option,
//! its flag spelled with underscores (`--reward-goal` is `reward_goal`). Values come in as TOML and
//! leave as the library's [`AgentConfig`] and [`BatchConfig`].

use serde::{Deserialize, Serialize};

use super::dqn_settings::{unknown_dqn_key, DqnSettings, DQN_KEYS};
use crate::env::{Rewards, StartMode};
use crate::error::{Error, Result};
use crate::qlearn::{AdaptiveAlpha, AdaptiveGamma, AgentConfig, BatchConfig, EpsilonSchedule};

/// The maze used when a spec sets none; the binary carries a copy, so specs work from any folder.
pub const PAPER_MAZE_PATH: &str = "mazes/paper-61x21.txt";

/// Every setting a spec may name, in the order runs.jsonl lists them.
pub const KEYS: &[&str] = &[
    "maze",
    "alpha",
    "gamma",
    "epsilon",
    "no_epsilon",
    "epsilon_decay",
    "epsilon_linear",
    "adaptive_epsilon",
    "epsilon_min",
    "adaptive_alpha",
    "alpha_min",
    "adaptive_gamma",
    "gamma_min",
    "gamma_max",
    "q_init",
    "episodes",
    "max_steps",
    "reward_goal",
    "reward_step",
    "reward_wall",
    "random_start",
    "check_every",
];

/// The settings of one run. Options that can be off (`epsilon_decay`, `adaptive_alpha`, ...) are
/// `false` in TOML and `null` in JSON when off; `q_init` unset means "the goal reward", as in
/// `train q`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QSettings {
    pub maze: String,
    pub alpha: f32,
    pub gamma: f32,
    pub epsilon: f32,
    pub no_epsilon: bool,
    pub epsilon_decay: Option<f32>,
    pub epsilon_linear: Option<u32>,
    pub adaptive_epsilon: Option<f32>,
    pub epsilon_min: f32,
    pub adaptive_alpha: Option<f32>,
    pub alpha_min: f32,
    pub adaptive_gamma: Option<f32>,
    pub gamma_min: f32,
    pub gamma_max: f32,
    pub q_init: Option<f32>,
    pub episodes: u32,
    pub max_steps: u32,
    pub reward_goal: f32,
    pub reward_step: f32,
    pub reward_wall: f32,
    pub random_start: bool,
    pub check_every: u32,
}

/// The `train q` defaults.
impl Default for QSettings {
    fn default() -> Self {
        let r = Rewards::default();
        Self {
            maze: PAPER_MAZE_PATH.into(),
            alpha: 0.7,
            gamma: 0.7,
            epsilon: 0.3,
            no_epsilon: false,
            epsilon_decay: None,
            epsilon_linear: None,
            adaptive_epsilon: None,
            epsilon_min: 0.01,
            adaptive_alpha: None,
            alpha_min: 0.01,
            adaptive_gamma: None,
            gamma_min: 0.0,
            gamma_max: 1.0,
            q_init: None,
            episodes: 1000,
            max_steps: 10_000,
            reward_goal: r.goal,
            reward_step: r.step,
            reward_wall: r.wall,
            random_start: false,
            check_every: 1,
        }
    }
}

/// What runs of one batch share, as text: runs that differ in it go to different batches.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct BatchKey(pub String);

/// A TOML value for an error message (written as JSON, which reads the same for scalars and lists).
pub fn show(v: &toml::Value) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

pub(super) fn type_error(key: &str, want: &str, got: &toml::Value) -> Error {
    Error::setting(key, format!("expected {want}, got {} `{}`", got.type_str(), show(got)))
}

pub(super) fn float(key: &str, v: &toml::Value) -> Result<f32> {
    match v {
        toml::Value::Float(f) => Ok(*f as f32),
        toml::Value::Integer(i) => Ok(*i as f32),
        other => Err(type_error(key, "a number", other)),
    }
}

pub(super) fn int(key: &str, v: &toml::Value) -> Result<u32> {
    match v {
        toml::Value::Integer(i) => u32::try_from(*i)
            .map_err(|_| Error::setting(key, format!("{i} must be a whole number in 0..={}", u32::MAX))),
        other => Err(type_error(key, "a whole number", other)),
    }
}

pub(super) fn boolean(key: &str, v: &toml::Value) -> Result<bool> {
    v.as_bool().ok_or_else(|| type_error(key, "true or false", v))
}

/// An option that is off (`false`) or has a value.
pub(super) fn optional<T>(
    key: &str,
    v: &toml::Value,
    parse: fn(&str, &toml::Value) -> Result<T>,
) -> Result<Option<T>> {
    match v {
        toml::Value::Boolean(false) => Ok(None),
        toml::Value::Boolean(true) => {
            Err(Error::setting(key, "`true` is not a value here: give a number, or `false` for off"))
        }
        other => parse(key, other).map(Some),
    }
}

impl QSettings {
    /// Sets `key` from a TOML value; errors name the key and what it expects.
    pub fn set(&mut self, key: &str, v: &toml::Value) -> Result<()> {
        match key {
            "maze" => {
                self.maze = v.as_str().ok_or_else(|| type_error(key, "a file path in quotes", v))?.into()
            }
            "alpha" => self.alpha = float(key, v)?,
            "gamma" => self.gamma = float(key, v)?,
            "epsilon" => self.epsilon = float(key, v)?,
            "no_epsilon" => self.no_epsilon = boolean(key, v)?,
            "epsilon_decay" => self.epsilon_decay = optional(key, v, float)?,
            "epsilon_linear" => self.epsilon_linear = optional(key, v, int)?,
            "adaptive_epsilon" => self.adaptive_epsilon = optional(key, v, float)?,
            "epsilon_min" => self.epsilon_min = float(key, v)?,
            "adaptive_alpha" => self.adaptive_alpha = optional(key, v, float)?,
            "alpha_min" => self.alpha_min = float(key, v)?,
            "adaptive_gamma" => self.adaptive_gamma = optional(key, v, float)?,
            "gamma_min" => self.gamma_min = float(key, v)?,
            "gamma_max" => self.gamma_max = float(key, v)?,
            "q_init" => self.q_init = optional(key, v, float)?,
            "episodes" => self.episodes = int(key, v)?,
            "max_steps" => self.max_steps = int(key, v)?,
            "reward_goal" => self.reward_goal = float(key, v)?,
            "reward_step" => self.reward_step = float(key, v)?,
            "reward_wall" => self.reward_wall = float(key, v)?,
            "random_start" => self.random_start = boolean(key, v)?,
            "check_every" => self.check_every = int(key, v)?,
            other => return Err(unknown_key(other)),
        }
        Ok(())
    }

    /// The rewards of the batch this run belongs to.
    pub fn rewards(&self) -> Rewards {
        Rewards { goal: self.reward_goal, step: self.reward_step, wall: self.reward_wall }
    }

    /// The epsilon schedule; more than one schedule option is an error, as on the command line.
    pub fn schedule(&self) -> Result<EpsilonSchedule> {
        let set = [
            ("no_epsilon", self.no_epsilon),
            ("epsilon_decay", self.epsilon_decay.is_some()),
            ("epsilon_linear", self.epsilon_linear.is_some()),
            ("adaptive_epsilon", self.adaptive_epsilon.is_some()),
        ];
        at_most_one_schedule(&set)?;
        let min = self.epsilon_min;
        Ok(if self.no_epsilon {
            EpsilonSchedule::None
        } else if let Some(decay) = self.epsilon_decay {
            EpsilonSchedule::Decay { decay, min }
        } else if let Some(steps) = self.epsilon_linear {
            EpsilonSchedule::Linear { steps, min }
        } else if let Some(rate) = self.adaptive_epsilon {
            EpsilonSchedule::Adaptive { rate, min }
        } else {
            EpsilonSchedule::Fixed
        })
    }

    /// The agent for run `id` with its derived `seed` (the stream is the run id), on maze 0 of its
    /// batch. Validated: errors name the spec key.
    pub fn agent_config(&self, seed: u32, id: u32) -> Result<AgentConfig> {
        let config = AgentConfig {
            alpha: self.alpha,
            gamma: self.gamma,
            epsilon: self.epsilon,
            epsilon_schedule: self.schedule()?,
            adaptive_alpha: self.adaptive_alpha.map(|beta| AdaptiveAlpha { beta, min: self.alpha_min }),
            adaptive_gamma: self.adaptive_gamma.map(|eta| AdaptiveGamma {
                eta,
                min: self.gamma_min,
                max: self.gamma_max,
            }),
            q_init: self.q_init.unwrap_or(self.reward_goal),
            max_steps: self.max_steps,
            episodes: self.episodes,
            seed,
            stream: id,
            maze: 0,
        };
        config.validate(None).map_err(spec_names)?;
        self.rewards().validate().map_err(spec_names)?;
        Ok(config)
    }

    /// The shared settings of this run's batch.
    pub fn batch_config(&self) -> BatchConfig {
        BatchConfig {
            rewards: self.rewards(),
            start: if self.random_start { StartMode::RandomOpen } else { StartMode::Fixed },
            check_every: self.check_every,
            ..BatchConfig::default()
        }
    }

    /// Runs with equal keys can share a batch: maze, rewards, start mode, check interval and
    /// episode budget (the learning-curve layout of a batch follows its largest budget).
    pub fn batch_key(&self) -> BatchKey {
        BatchKey(format!(
            "q|{}|{:08x}{:08x}{:08x}|{}|{}|{}",
            self.maze,
            self.reward_goal.to_bits(),
            self.reward_step.to_bits(),
            self.reward_wall.to_bits(),
            self.random_start,
            self.check_every,
            self.episodes
        ))
    }
}

/// An error when more than one of the named epsilon-schedule options is on: a run has one.
pub(super) fn at_most_one_schedule(options: &[(&str, bool)]) -> Result<()> {
    let set: Vec<&str> = options.iter().filter(|(_, on)| *on).map(|(k, _)| *k).collect();
    if set.len() > 1 {
        return Err(Error::setting(
            set.join("/"),
            format!(
                "{} are all set, but a run has one epsilon schedule; turn all but one off",
                set.join(", ")
            ),
        ));
    }
    Ok(())
}

/// The learner a sweep trains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    Q,
    Dqn,
}

impl Algorithm {
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Q => "q",
            Algorithm::Dqn => "dqn",
        }
    }

    /// The settings a spec of this algorithm may name.
    pub fn keys(self) -> &'static [&'static str] {
        match self {
            Algorithm::Q => KEYS,
            Algorithm::Dqn => DQN_KEYS,
        }
    }

    /// The error for a key this algorithm does not have.
    pub fn unknown(self, key: &str) -> Error {
        match self {
            Algorithm::Q => unknown_key(key),
            Algorithm::Dqn => unknown_dqn_key(key),
        }
    }

    /// The defaults of its `train` command.
    pub fn defaults(self) -> Settings {
        match self {
            Algorithm::Q => Settings::Q(QSettings::default()),
            Algorithm::Dqn => Settings::Dqn(DqnSettings::default()),
        }
    }
}

/// One run's settings, for either learner. In JSON it is the learner's settings object as is (the
/// manifest names the algorithm; the two key sets differ, so a line reads back unambiguously).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Settings {
    Q(QSettings),
    Dqn(DqnSettings),
}

impl Settings {
    pub fn algorithm(&self) -> Algorithm {
        match self {
            Settings::Q(_) => Algorithm::Q,
            Settings::Dqn(_) => Algorithm::Dqn,
        }
    }

    pub fn set(&mut self, key: &str, v: &toml::Value) -> Result<()> {
        match self {
            Settings::Q(s) => s.set(key, v),
            Settings::Dqn(s) => s.set(key, v),
        }
    }

    pub fn maze(&self) -> &str {
        match self {
            Settings::Q(s) => &s.maze,
            Settings::Dqn(s) => &s.maze,
        }
    }

    /// Whether episodes start on random open cells.
    pub fn random_start(&self) -> bool {
        match self {
            Settings::Q(s) => s.random_start,
            Settings::Dqn(s) => !s.fixed_start,
        }
    }

    /// Checks the settings as training would (a placeholder seed and stream).
    pub fn validate(&self) -> Result<()> {
        match self {
            Settings::Q(s) => s.agent_config(0, 0).map(|_| ()),
            Settings::Dqn(s) => s.dqn_config(0, 0, 1).and_then(|_| s.batch_config()).map(|_| ()),
        }
    }

    pub fn batch_key(&self) -> BatchKey {
        match self {
            Settings::Q(s) => s.batch_key(),
            Settings::Dqn(s) => s.batch_key(),
        }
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

/// The error for a setting name that does not exist, listing those that do.
pub fn unknown_key(key: &str) -> Error {
    Error::setting(key, format!("is not a Q-learning setting; the settings are: {}", KEYS.join(", ")))
}

/// Rewrites an [`AgentConfig::validate`] error from command-line flags (`--gamma-min`) to spec
/// keys (`gamma_min`).
pub(super) fn spec_names(e: Error) -> Error {
    match e {
        Error::InvalidSetting { name, message } => {
            let key = |s: &str| s.replace("--", "").replace('-', "_");
            Error::setting(key(&name), message.replace("--", ""))
        }
        other => other,
    }
}
