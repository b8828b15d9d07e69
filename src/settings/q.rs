//! The settings of one tabular Q-learning run: every `mazerl train q` option (field `foo_bar` is
//! flag `--foo-bar` and spec key `foo_bar`), its default, its check, and the kernel parameters it
//! makes.

use clap::Args;
use serde::{Deserialize, Serialize};

use super::{at_most_one_schedule, check, off_or, unit, PAPER_MAZE_PATH};
use crate::error::{Error, Result};
use crate::kernels::layout::{AgentParams, QParams, PARAM_RANDOM_START};
use crate::kernels::q_learn::QLearnData;
use crate::kernels::MazeSet;
use crate::learn::{CurveLayout, EpsilonSchedule};
use crate::maze::Rewards;
use crate::qlearn::MAX_STEPS_ADAPTIVE_ALPHA;

/// The settings of one Q-learning run. Options that can be off (`epsilon_decay`,
/// `adaptive_alpha`, ...) are `false` in TOML and `null` in JSON when off; `q_init` unset means
/// "the goal reward".
#[derive(Args, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QSettings {
    /// Maze file (the command line's `--maze`; default: the shipped paper maze).
    #[arg(skip = QSettings::default().maze)]
    pub maze: String,
    /// Learning rate, in (0, 1].
    #[arg(long, default_value_t = QSettings::default().alpha, allow_negative_numbers = true)]
    pub alpha: f32,
    /// Discount, in [0, 1].
    #[arg(long, default_value_t = QSettings::default().gamma, allow_negative_numbers = true)]
    pub gamma: f32,
    /// Exploration rate, in [0, 1].
    #[arg(long, default_value_t = QSettings::default().epsilon, allow_negative_numbers = true)]
    pub epsilon: f32,
    /// Pure greedy, no exploration (the paper's "without epsilon-greedy").
    #[arg(long, conflicts_with_all = ["epsilon_decay", "epsilon_linear", "adaptive_epsilon"])]
    pub no_epsilon: bool,
    /// Multiply epsilon by (1 - D) every step, down to --epsilon-min.
    #[arg(long, conflicts_with_all = ["epsilon_linear", "adaptive_epsilon"], allow_negative_numbers = true)]
    #[serde(deserialize_with = "off_or")]
    pub epsilon_decay: Option<f32>,
    /// Lower epsilon linearly to --epsilon-min over this many steps.
    #[arg(long, conflicts_with = "adaptive_epsilon")]
    #[serde(deserialize_with = "off_or")]
    pub epsilon_linear: Option<u32>,
    /// Adapt epsilon per episode with this rate (down when the return rose, back up when it fell).
    #[arg(long, allow_negative_numbers = true)]
    #[serde(deserialize_with = "off_or")]
    pub adaptive_epsilon: Option<f32>,
    /// The floor of the epsilon schedules.
    #[arg(long, default_value_t = QSettings::default().epsilon_min, allow_negative_numbers = true)]
    pub epsilon_min: f32,
    /// Adaptive alpha: alpha <- clamp(alpha * exp(-BETA * mean|dQ|), --alpha-min, 1) per episode.
    #[arg(long, allow_negative_numbers = true)]
    #[serde(deserialize_with = "off_or")]
    pub adaptive_alpha: Option<f32>,
    /// The floor of adaptive alpha.
    #[arg(long, default_value_t = QSettings::default().alpha_min, allow_negative_numbers = true)]
    pub alpha_min: f32,
    /// Adaptive gamma: gamma +/- ETA per episode as the return rose or fell.
    #[arg(long, allow_negative_numbers = true)]
    #[serde(deserialize_with = "off_or")]
    pub adaptive_gamma: Option<f32>,
    /// The floor of adaptive gamma.
    #[arg(long, default_value_t = QSettings::default().gamma_min, allow_negative_numbers = true)]
    pub gamma_min: f32,
    /// The ceiling of adaptive gamma.
    #[arg(long, default_value_t = QSettings::default().gamma_max, allow_negative_numbers = true)]
    pub gamma_max: f32,
    /// Initial Q value (default: --reward-goal, an optimistic start: untried actions look best,
    /// so agents explore systematically even without epsilon).
    #[arg(long, allow_negative_numbers = true)]
    #[serde(deserialize_with = "off_or")]
    pub q_init: Option<f32>,
    /// Episode budget per agent.
    #[arg(long, default_value_t = QSettings::default().episodes)]
    pub episodes: u32,
    /// Per-episode step cap (truncation).
    #[arg(long, default_value_t = QSettings::default().max_steps)]
    pub max_steps: u32,
    /// Reward for entering a goal cell.
    #[arg(long, default_value_t = Rewards::default().goal, allow_negative_numbers = true)]
    pub reward_goal: f32,
    /// Reward for any other move.
    #[arg(long, default_value_t = Rewards::default().step, allow_negative_numbers = true)]
    pub reward_step: f32,
    /// Reward for bumping into a wall or the grid edge (the agent stays).
    #[arg(long, default_value_t = Rewards::default().wall, allow_negative_numbers = true)]
    pub reward_wall: f32,
    /// Start episodes on random open cells.
    #[arg(long)]
    pub random_start: bool,
    /// Check the greedy path against the BFS shortest path every this many episodes (0: never).
    #[arg(long, default_value_t = QSettings::default().check_every)]
    pub check_every: u32,
}

/// The defaults of `train q`, of a Q-learning spec and of the library.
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

/// One run of a batch: its settings, seed and RNG stream.
pub type QRun<'a> = super::Run<'a, QSettings>;

impl QSettings {
    /// The rewards.
    pub fn rewards(&self) -> Rewards {
        Rewards { goal: self.reward_goal, step: self.reward_step, wall: self.reward_wall }
    }

    /// The initial Q-value: `q_init`, or the goal reward when unset.
    pub fn q_init(&self) -> f32 {
        self.q_init.unwrap_or(self.reward_goal)
    }

    /// The epsilon schedule; more than one schedule option is an error.
    pub fn schedule(&self) -> Result<EpsilonSchedule> {
        at_most_one_schedule(&[
            ("no_epsilon", self.no_epsilon),
            ("epsilon_decay", self.epsilon_decay.is_some()),
            ("epsilon_linear", self.epsilon_linear.is_some()),
            ("adaptive_epsilon", self.adaptive_epsilon.is_some()),
        ])?;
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

    /// Errors for settings that make no sense, naming the key and the fix.
    pub fn validate(&self) -> Result<()> {
        // The rewards first: q_init defaults to the goal reward, and a bad reward is the cause.
        self.rewards().validate()?;
        check(self.alpha.is_finite() && self.alpha > 0.0 && self.alpha <= 1.0, "alpha", || {
            format!("{} must be in (0, 1]", self.alpha)
        })?;
        check(unit(self.gamma), "gamma", || format!("{} must be in [0, 1]", self.gamma))?;
        check(unit(self.epsilon), "epsilon", || format!("{} must be in [0, 1]", self.epsilon))?;
        check(self.q_init().is_finite(), "q_init", || format!("{} is not a finite number", self.q_init()))?;
        check(self.max_steps >= 1, "max_steps", || "must be at least 1".into())?;
        check(self.episodes >= 1, "episodes", || "must be at least 1".into())?;
        // The step clock is 32-bit (it keys the RNG): a run must fit in 2^32 steps.
        check((self.episodes as u64) * (self.max_steps as u64) < u32::MAX as u64, "episodes", || {
            format!(
                "{} episodes x {} max steps passes 2^32 steps per agent; lower one of them",
                self.episodes, self.max_steps
            )
        })?;
        self.schedule()?.validate(self.epsilon)?;
        if let Some(beta) = self.adaptive_alpha {
            check(beta.is_finite() && beta > 0.0, "adaptive_alpha", || {
                format!("{beta} must be a positive number")
            })?;
            let min = self.alpha_min;
            check(min.is_finite() && min > 0.0 && min <= self.alpha, "alpha_min", || {
                format!("{min} must be in (0, alpha]")
            })?;
            // recip[t] for t up to max_steps lives in one table (and one GPU binding).
            check(self.max_steps <= MAX_STEPS_ADAPTIVE_ALPHA, "max_steps", || {
                format!(
                    "{} is above {MAX_STEPS_ADAPTIVE_ALPHA}, the most adaptive alpha supports",
                    self.max_steps
                )
            })?;
        }
        if let Some(eta) = self.adaptive_gamma {
            check(eta.is_finite() && eta > 0.0 && eta <= 1.0, "adaptive_gamma", || {
                format!("{eta} must be in (0, 1]")
            })?;
            let (lo, hi) = (self.gamma_min, self.gamma_max);
            check(
                unit(lo) && unit(hi) && lo <= self.gamma && self.gamma <= hi,
                "gamma_min/gamma_max",
                || format!("[{lo}, {hi}] must be a range inside [0, 1] that holds gamma {}", self.gamma),
            )?;
        }
        Ok(())
    }

    /// The kernel parameters of an agent with `seed`, `stream` on maze `maze` of its batch (the
    /// settings must be valid: see [`Self::validate`]).
    pub fn agent_params(&self, seed: u32, stream: u32, maze: u32) -> AgentParams {
        let (eps_mode, eps_param, eps_min) =
            self.schedule().unwrap_or(EpsilonSchedule::Fixed).params(self.epsilon);
        let (alpha_beta, alpha_min) = self.adaptive_alpha.map_or((0.0, 0.0), |b| (b, self.alpha_min));
        let (gamma_eta, gamma_min, gamma_max) =
            self.adaptive_gamma.map_or((0.0, 0.0, 1.0), |e| (e, self.gamma_min, self.gamma_max));
        AgentParams {
            alpha: self.alpha,
            gamma: self.gamma,
            epsilon: self.epsilon,
            alpha_beta,
            alpha_min,
            gamma_eta,
            gamma_min,
            gamma_max,
            eps_mode,
            eps_param,
            eps_min,
            max_steps: self.max_steps,
            episodes: self.episodes,
            seed,
            stream,
            maze,
        }
    }

    /// What a batch of these runs shares (rewards, starts, checks, curve layout) as the kernel's
    /// parameter block; the batch fills in the rest.
    pub fn shared_params(&self) -> QParams {
        QParams {
            reward_goal: self.reward_goal,
            reward_step: self.reward_step,
            reward_wall: self.reward_wall,
            mode: if self.random_start { PARAM_RANDOM_START } else { 0 },
            check_every: self.check_every,
            curve_len: CurveLayout::DEFAULT_LEN,
            curve_full: CurveLayout::DEFAULT_FULL,
            ..QParams::default()
        }
    }

    /// Runs with equal keys can share a batch: maze, rewards, start mode, check interval and
    /// episode budget (the learning-curve layout of a batch follows its largest budget).
    pub fn batch_key(&self) -> String {
        format!(
            "q|{}|{:08x}{:08x}{:08x}|{}|{}|{}",
            self.maze,
            self.reward_goal.to_bits(),
            self.reward_step.to_bits(),
            self.reward_wall.to_bits(),
            self.random_start,
            self.check_every,
            self.episodes
        )
    }
}

/// The buffers of a batch of `runs` on maze 0 of `set`: every run validated, and all of them
/// sharing one batch (equal [`QSettings::batch_key`] but for the maze, which `set` gives).
pub fn batch_data(set: MazeSet, runs: &[QRun<'_>]) -> Result<QLearnData> {
    let Some(first) = runs.first() else {
        return Err(Error::setting("agents", "at least one agent is needed"));
    };
    let key = |s: &QSettings| QSettings { maze: String::new(), ..s.clone() }.batch_key();
    let first_key = key(first.settings);
    let mut agents = Vec::with_capacity(runs.len());
    let mut q_init = Vec::with_capacity(runs.len());
    for r in runs {
        r.settings.validate()?;
        if key(r.settings) != first_key {
            return Err(Error::invalid(
                "runs",
                "runs of one batch must share rewards, random_start, check_every and episodes",
            ));
        }
        agents.push(r.settings.agent_params(r.seed, r.stream, 0));
        q_init.push(r.settings.q_init());
    }
    crate::qlearn::batch_data(set, &agents, &q_init, &first.settings.shared_params())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        s: QSettings,
    }

    #[test]
    fn cli_spec_and_library_defaults_agree() {
        let cli = Cli::try_parse_from(["x"]).unwrap().s;
        let spec: QSettings = super::super::from_table(&toml::Table::new(), "Q-learning").unwrap();
        assert_eq!(cli, QSettings::default());
        assert_eq!(spec, QSettings::default());
        // Every field is a flag of its own name (or a command's own --maze).
        let cmd = <Cli as clap::CommandFactory>::command();
        for key in super::super::keys::<QSettings>() {
            let found = cmd.get_arguments().any(|a| a.get_long() == Some(&key.replace('_', "-")));
            assert!(found || *key == "maze", "{key} has no flag --{}", key.replace('_', "-"));
        }
    }

    #[test]
    fn errors_name_keys_and_rewards_come_first() {
        let s = QSettings { reward_goal: f32::INFINITY, ..QSettings::default() };
        assert_eq!(s.validate().unwrap_err().setting_key(), Some("reward_goal"));
        let s = QSettings { alpha: -0.5, ..QSettings::default() };
        assert_eq!(s.validate().unwrap_err().setting_key(), Some("alpha"));
        let cli = Cli::try_parse_from(["x", "--alpha", "-0.5"]).unwrap().s;
        assert_eq!(cli.alpha, -0.5, "negative numbers parse, so the check names them");
    }
}
