//! Which learner a sweep trains, and one run's settings for either learner
//! ([`crate::settings::QSettings`] or [`crate::settings::DqnSettings`]), as `runs.jsonl` holds them.

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::settings::{from_table, keys, DqnSettings, QSettings};

/// The learner a sweep trains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Tabular Q-learning.
    Q,
    /// Deep Q-networks.
    Dqn,
}

impl Algorithm {
    /// The spec's name for it.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Q => "q",
            Algorithm::Dqn => "dqn",
        }
    }

    /// What errors call its settings.
    pub fn title(self) -> &'static str {
        match self {
            Algorithm::Q => "Q-learning",
            Algorithm::Dqn => "DQN",
        }
    }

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

    /// The `maze` setting.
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

    /// Checks the settings as training would.
    pub fn validate(&self) -> Result<()> {
        match self {
            Settings::Q(s) => s.validate(),
            Settings::Dqn(s) => s.validate(1),
        }
    }

    /// Runs with equal keys share a batch.
    pub fn batch_key(&self) -> String {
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
