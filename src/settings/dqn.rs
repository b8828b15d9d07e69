//! The settings of one DQN run: every `mazerl train dqn` option that shapes a network's training
//! (field `foo_bar` is flag `--foo-bar` and spec key `foo_bar`), its default, its check, and the
//! kernel parameters it makes. The defaults are the documented configuration of the paper
//! reproduction (`docs/learners.md`'s DQN section and `docs/dqn.md` say how they were chosen).

use clap::Args;
use serde::{Deserialize, Serialize};

use super::{at_most_one_schedule, check, off_or, unit, PAPER_MAZE_PATH};
use crate::dqn::{MAX_N_STEP, MAX_TRAIN_MAZES};
use crate::env::encoding::{check_view_size, Encoding};
use crate::error::{Error, Result};
use crate::kernels::dqn_train::DqnTrainData;
use crate::kernels::layout::{
    DqnAgentParams, DqnParams, FLAG_DOUBLE_Q, FLAG_STOP_CONVERGED, HMAX, LOSS_HUBER, LOSS_MSE, MAX_BATCH,
    NEVER, OPT_ADAM, OPT_SGD, PARAM_ALTERNATE_START, PARAM_POOL, PARAM_RANDOM_START,
};
use crate::learn::{CurveLayout, EpsilonSchedule};
use crate::maze::{GenOptions, Maze, MazeError, MazeErrorKind, Rewards, MAX_POOL};

/// Every `holdout_every`-th transition goes to the held-out memory (the batch default).
pub const HOLDOUT_EVERY: u32 = 10;

/// The decay of the default epsilon schedule (per step).
pub const EPSILON_DECAY: f32 = 1e-5;

/// The settings of one DQN run. Options that can be off (`epsilon_decay`, `tau`, `grad_clip`, ...)
/// are `false` in TOML and `null` in JSON when off. `epsilon_decay` unset means the default
/// schedule (decay by [`EPSILON_DECAY`]) unless another schedule is chosen.
#[derive(Args, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DqnSettings {
    /// Maze file (the command line's `--maze` takes several; default: the shipped paper maze).
    #[arg(skip = DqnSettings::default().maze)]
    pub maze: String,
    /// Neurons in each hidden layer, 1..=64 (the command line's `--hidden` takes a list).
    #[arg(skip = DqnSettings::default().hidden)]
    pub hidden: u32,
    /// Iterations per network: one iteration is one training episode.
    #[arg(long, default_value_t = DqnSettings::default().iterations)]
    pub iterations: u32,
    /// Per-episode step cap.
    #[arg(long, default_value_t = DqnSettings::default().max_steps)]
    pub max_steps: u32,
    /// What the network sees: onehot (cell index), coords (row, col), sensors (walls around,
    /// position, offset to the goal), view (the --view-size square around the agent, walls and
    /// goal, flattened).
    #[arg(long, default_value_t = DqnSettings::default().encoding)]
    pub encoding: String,
    /// Side of the view encoding's square: 3 or 5 (2 k^2 inputs, at most 64; cells outside the
    /// maze read as walls).
    #[arg(long, default_value_t = DQN_VIEW)]
    #[serde(default = "default_view_size")]
    pub view_size: u32,
    /// Discount, in [0, 1].
    #[arg(long, default_value_t = DqnSettings::default().gamma, allow_negative_numbers = true)]
    pub gamma: f32,
    /// Exploration rate at the start, in [0, 1].
    #[arg(long, default_value_t = DqnSettings::default().epsilon, allow_negative_numbers = true)]
    pub epsilon: f32,
    /// Pure greedy, no exploration.
    #[arg(long, conflicts_with_all = ["epsilon_decay", "epsilon_linear", "adaptive_epsilon", "epsilon_fixed"])]
    pub no_epsilon: bool,
    /// Keep epsilon constant.
    #[arg(long, conflicts_with_all = ["epsilon_decay", "epsilon_linear", "adaptive_epsilon"])]
    pub epsilon_fixed: bool,
    /// Multiply epsilon by (1 - D) every step, down to --epsilon-min (the default schedule, with
    /// D = 1e-5).
    #[arg(long, conflicts_with_all = ["epsilon_linear", "adaptive_epsilon"], allow_negative_numbers = true)]
    #[serde(deserialize_with = "off_or")]
    pub epsilon_decay: Option<f32>,
    /// Lower epsilon linearly to --epsilon-min over this many steps.
    #[arg(long, conflicts_with = "adaptive_epsilon")]
    #[serde(deserialize_with = "off_or")]
    pub epsilon_linear: Option<u32>,
    /// Adapt epsilon per episode with this rate.
    #[arg(long, allow_negative_numbers = true)]
    #[serde(deserialize_with = "off_or")]
    pub adaptive_epsilon: Option<f32>,
    /// The floor of the epsilon schedules.
    #[arg(long, default_value_t = DqnSettings::default().epsilon_min, allow_negative_numbers = true)]
    pub epsilon_min: f32,
    /// Learning rate.
    #[arg(long, default_value_t = DqnSettings::default().lr, allow_negative_numbers = true)]
    pub lr: f32,
    /// Decay the learning rate linearly to this value over --lr-decay-steps gradient steps.
    #[arg(long, default_value_t = DqnSettings::default().lr_min, allow_negative_numbers = true)]
    pub lr_min: f32,
    /// Gradient steps of the learning-rate decay (0: a constant rate).
    #[arg(long, default_value_t = DqnSettings::default().lr_decay_steps)]
    pub lr_decay_steps: u32,
    /// sgd or adam.
    #[arg(long, default_value_t = DqnSettings::default().optimizer)]
    pub optimizer: String,
    /// Adam's first-moment decay.
    #[arg(long, default_value_t = DqnSettings::default().beta1, allow_negative_numbers = true)]
    pub beta1: f32,
    /// Adam's second-moment decay.
    #[arg(long, default_value_t = DqnSettings::default().beta2, allow_negative_numbers = true)]
    pub beta2: f32,
    /// Adam's epsilon (outside the square root).
    #[arg(long, default_value_t = DqnSettings::default().adam_eps, allow_negative_numbers = true)]
    pub adam_eps: f32,
    /// Huber loss with this delta (default 1; --mse for the paper's mean squared error).
    #[arg(long, default_value_t = DqnSettings::default().huber, conflicts_with = "mse", allow_negative_numbers = true)]
    pub huber: f32,
    /// Mean squared error loss instead of Huber.
    #[arg(long)]
    pub mse: bool,
    /// Clip every gradient element to [-C, C].
    #[arg(long, allow_negative_numbers = true)]
    #[serde(deserialize_with = "off_or")]
    pub grad_clip: Option<f32>,
    /// L2 weight decay (added to the gradient).
    #[arg(long, default_value_t = DqnSettings::default().weight_decay, allow_negative_numbers = true)]
    pub weight_decay: f32,
    /// Minibatch size (1..=64).
    #[arg(long, default_value_t = DqnSettings::default().batch_size)]
    pub batch_size: u32,
    /// Replay memory capacity (transitions).
    #[arg(long, default_value_t = DqnSettings::default().buffer)]
    pub buffer: u32,
    /// Held-out memory capacity (transitions never trained on, for the R^2 against TD targets).
    #[arg(long, default_value_t = DqnSettings::default().holdout)]
    pub holdout: u32,
    /// Transitions stored before the first gradient step.
    #[arg(long, default_value_t = DqnSettings::default().learn_start)]
    pub learn_start: u32,
    /// A gradient step every this many environment steps.
    #[arg(long, default_value_t = DqnSettings::default().train_every)]
    pub train_every: u32,
    /// Gradient steps (each on its own minibatch) at every training step.
    #[arg(long, default_value_t = DqnSettings::default().updates_per_step)]
    pub updates_per_step: u32,
    /// Copy the online network to the target network every this many gradient steps.
    #[arg(long, default_value_t = DqnSettings::default().target_update, conflicts_with = "tau")]
    pub target_update: u32,
    /// Soft target updates: target += TAU (online - target) every gradient step.
    #[arg(long, allow_negative_numbers = true)]
    #[serde(deserialize_with = "off_or")]
    pub tau: Option<f32>,
    /// Plain DQN targets (default: double DQN, the online network picks the bootstrap action).
    #[arg(long)]
    pub no_double: bool,
    /// Early stopping: end a network's training at the first check (--check-every) whose greedy
    /// path is a shortest path, keeping the network as it was then.
    #[arg(long)]
    #[serde(default)]
    pub stop_at_converged: bool,
    /// n-step targets: sum this many rewards before bootstrapping (1 = classic DQN).
    #[arg(long, default_value_t = DqnSettings::default().n_step)]
    pub n_step: u32,
    /// Initial bias of the Q outputs: every Q starts here (the default is mildly optimistic far
    /// from the goal of the paper maze, where V* is 0.16 at the start).
    #[arg(long, default_value_t = DqnSettings::default().q_init, allow_negative_numbers = true)]
    pub q_init: f32,
    /// The last fraction of the iterations starts on the maze's start cell even with exploring
    /// starts, so training ends on the states of the path it is judged on (0: never). Records
    /// written before it existed read as 0, which is how those runs trained.
    #[arg(long, default_value_t = DqnSettings::default().fixed_tail, allow_negative_numbers = true)]
    #[serde(default)]
    pub fixed_tail: f32,
    /// Reward for entering a goal cell.
    #[arg(long, default_value_t = Rewards::default().goal, allow_negative_numbers = true)]
    pub reward_goal: f32,
    /// Reward for any other move.
    #[arg(long, default_value_t = Rewards::default().step, allow_negative_numbers = true)]
    pub reward_step: f32,
    /// Reward for bumping into a wall or the grid edge (the agent stays).
    #[arg(long, default_value_t = Rewards::default().wall, allow_negative_numbers = true)]
    pub reward_wall: f32,
    /// Start every episode on the maze's start cell (default: exploring starts, a random open
    /// cell per episode; the greedy path is always measured from the start cell).
    #[arg(long)]
    pub fixed_start: bool,
    /// Alternate the starts: even iterations on the start cell, odd ones on a random open cell.
    #[arg(long, conflicts_with = "fixed_start")]
    pub alternate_starts: bool,
    /// Check the greedy path against the BFS shortest path every this many iterations (0: never).
    #[arg(long, default_value_t = DqnSettings::default().check_every)]
    pub check_every: u32,
    /// Train on a pool of this many generated mazes instead of --maze: each iteration's maze is
    /// drawn from it by the counter RNG (seed, network, iteration), as `env run --pool` draws.
    #[arg(long)]
    #[serde(default, deserialize_with = "off_or")]
    pub pool: Option<u32>,
    /// Size of the generated mazes (training and evaluation pools), WIDTHxHEIGHT, odd sides.
    #[arg(long, default_value_t = DqnSettings::default().pool_size)]
    #[serde(default = "default_pool_size")]
    pub pool_size: String,
    /// Seed of the training pool's generator (maze j has generator seed hash(seed, j)).
    #[arg(long, default_value_t = 0)]
    #[serde(default)]
    pub pool_seed: u32,
    /// The generator's braid (fraction of dead ends removed, in [0, 1]) for both pools.
    #[arg(long)]
    #[serde(default, deserialize_with = "off_or")]
    pub pool_braid: Option<f32>,
    /// The generator's wall density for both pools (see `maze gen --wall-density`).
    #[arg(long)]
    #[serde(default, deserialize_with = "off_or")]
    pub pool_wall_density: Option<f32>,
    /// The generator's branching for both pools (see `maze gen --branching`).
    #[arg(long)]
    #[serde(default, deserialize_with = "off_or")]
    pub pool_branching: Option<f32>,
    /// The generator's start-to-goal distance for both pools (see `maze gen --path-length`).
    #[arg(long)]
    #[serde(default, deserialize_with = "off_or")]
    pub pool_path_length: Option<u32>,
    /// Evaluate every network after training on a held-out pool of this many generated mazes
    /// (--pool-size and the generator settings, seed --eval-pool-seed): greedy success rate and
    /// path length against the shortest path, beside a random policy's.
    #[arg(long)]
    #[serde(default, deserialize_with = "off_or")]
    pub eval_pool: Option<u32>,
    /// Seed of the evaluation pool's generator (default 1: pools of seeds 0 and 1 share no maze seed).
    #[arg(long, default_value_t = DqnSettings::default().eval_pool_seed)]
    #[serde(default = "default_eval_pool_seed")]
    pub eval_pool_seed: u32,
    /// Score the evaluation mazes with an epsilon-greedy policy of this epsilon, one walk of at
    /// most --max-steps a maze (default 0: greedy, where a bump ends the walk).
    #[arg(long, default_value_t = 0.0)]
    #[serde(default)]
    pub eval_epsilon: f32,
}

fn default_view_size() -> u32 {
    DQN_VIEW
}

/// The DQN's view side when none is given: 5, the largest whose 2 k^2 inputs fit a network's
/// [`HMAX`] (the environments' default is 7).
pub const DQN_VIEW: u32 = 5;

fn default_pool_size() -> String {
    "21x21".into()
}

fn default_eval_pool_seed() -> u32 {
    1
}

/// The defaults of `train dqn`, of a DQN spec and of the library.
impl Default for DqnSettings {
    fn default() -> Self {
        let r = Rewards::default();
        Self {
            maze: PAPER_MAZE_PATH.into(),
            hidden: 20,
            iterations: 2000,
            max_steps: 300,
            encoding: "onehot".into(),
            view_size: DQN_VIEW,
            gamma: 0.98,
            epsilon: 1.0,
            no_epsilon: false,
            epsilon_fixed: false,
            epsilon_decay: None,
            epsilon_linear: None,
            adaptive_epsilon: None,
            epsilon_min: 0.02,
            lr: 3e-4,
            lr_min: 3e-5,
            lr_decay_steps: 250_000,
            optimizer: "adam".into(),
            beta1: 0.9,
            beta2: 0.999,
            adam_eps: 1e-8,
            huber: 1.0,
            mse: false,
            grad_clip: None,
            weight_decay: 0.0,
            batch_size: 64,
            buffer: 50_000,
            holdout: 512,
            learn_start: 256,
            train_every: 1,
            updates_per_step: 1,
            target_update: 125,
            tau: None,
            no_double: false,
            stop_at_converged: false,
            n_step: 2,
            q_init: 0.3,
            fixed_tail: 0.25,
            reward_goal: r.goal,
            reward_step: r.step,
            reward_wall: r.wall,
            fixed_start: false,
            alternate_starts: false,
            check_every: 1,
            pool: None,
            pool_size: default_pool_size(),
            pool_seed: 0,
            pool_braid: None,
            pool_wall_density: None,
            pool_branching: None,
            pool_path_length: None,
            eval_pool: None,
            eval_pool_seed: default_eval_pool_seed(),
            eval_epsilon: 0.0,
        }
    }
}

/// One network of a batch: its settings, seed and RNG stream.
pub type DqnRun<'a> = super::Run<'a, DqnSettings>;

fn positive(v: f32) -> bool {
    v.is_finite() && v > 0.0
}

impl DqnSettings {
    /// The rewards.
    pub fn rewards(&self) -> Rewards {
        Rewards { goal: self.reward_goal, step: self.reward_step, wall: self.reward_wall }
    }

    /// The state encoding.
    pub fn encoding(&self) -> Result<Encoding> {
        let e = Encoding::from_name(&self.encoding).ok_or_else(|| {
            Error::setting(
                "encoding",
                format!("'{}' is not one of onehot, coords, sensors, view", self.encoding),
            )
        })?;
        match e {
            Encoding::View(_) => {
                let k = check_view_size(self.view_size)?;
                check(2 * k * k <= HMAX, "view_size", || {
                    format!(
                        "{k} gives {} inputs, the networks take at most {HMAX} (the CPU path's rows); use 3 or 5",
                        2 * k * k
                    )
                })?;
                Ok(Encoding::View(k))
            }
            _ if self.view_size != DQN_VIEW => {
                Err(Error::setting("view_size", "sets the view encoding's side; give encoding view too"))
            }
            e => Ok(e),
        }
    }

    /// The epsilon schedule; more than one schedule option is an error.
    pub fn schedule(&self) -> Result<EpsilonSchedule> {
        at_most_one_schedule(&[
            ("no_epsilon", self.no_epsilon),
            ("epsilon_fixed", self.epsilon_fixed),
            ("epsilon_decay", self.epsilon_decay.is_some()),
            ("epsilon_linear", self.epsilon_linear.is_some()),
            ("adaptive_epsilon", self.adaptive_epsilon.is_some()),
        ])?;
        let min = self.epsilon_min;
        Ok(if self.no_epsilon {
            EpsilonSchedule::None
        } else if self.epsilon_fixed {
            EpsilonSchedule::Fixed
        } else if let Some(steps) = self.epsilon_linear {
            EpsilonSchedule::Linear { steps, min }
        } else if let Some(rate) = self.adaptive_epsilon {
            EpsilonSchedule::Adaptive { rate, min }
        } else {
            EpsilonSchedule::Decay { decay: self.epsilon_decay.unwrap_or(EPSILON_DECAY), min }
        })
    }

    fn adam(&self) -> Result<bool> {
        match self.optimizer.as_str() {
            "sgd" => Ok(false),
            "adam" => Ok(true),
            other => Err(Error::setting("optimizer", format!("'{other}' is not one of sgd, adam"))),
        }
    }

    /// Errors for settings that make no sense, naming the key and the fix (`maze_count`: the
    /// mazes each network trains on).
    pub fn validate(&self, maze_count: u32) -> Result<()> {
        let d = DqnSettings::default();
        if self.tau.is_some() && self.target_update != d.target_update {
            return Err(Error::setting(
                "tau/target_update",
                "soft (tau) and hard (target_update) target updates exclude each other; keep one",
            ));
        }
        if self.mse && self.huber != d.huber {
            return Err(Error::setting("mse/huber", "the loss is either mse or huber; keep one"));
        }
        if self.fixed_start && self.alternate_starts {
            return Err(Error::setting(
                "alternate_starts",
                "alternates fixed and random starts, so it excludes fixed_start",
            ));
        }
        self.encoding()?;
        self.rewards().validate()?;
        check(unit(self.eval_epsilon), "eval_epsilon", || {
            format!("{} must be in [0, 1]", self.eval_epsilon)
        })?;
        check((1..=HMAX).contains(&self.hidden), "hidden", || {
            format!("{} must be between 1 and {HMAX}", self.hidden)
        })?;
        check(unit(self.gamma), "gamma", || format!("{} must be in [0, 1]", self.gamma))?;
        check(unit(self.fixed_tail), "fixed_tail", || format!("{} must be in [0, 1]", self.fixed_tail))?;
        check(unit(self.epsilon), "epsilon", || format!("{} must be in [0, 1]", self.epsilon))?;
        self.schedule()?.validate(self.epsilon)?;
        check(positive(self.lr) && self.lr <= 10.0, "lr", || format!("{} must be in (0, 10]", self.lr))?;
        if self.lr_decay_steps > 0 {
            let min = self.lr_min;
            check(min.is_finite() && min > 0.0 && min <= self.lr, "lr_min", || {
                format!(
                    "{min} must be in (0, lr {}]; lower lr_min, or give lr_decay_steps 0 for a constant rate",
                    self.lr
                )
            })?;
        }
        if self.adam()? {
            let (b1, b2) = (self.beta1, self.beta2);
            check((0.0..1.0).contains(&b1) && (0.0..1.0).contains(&b2), "beta1/beta2", || {
                format!("{b1},{b2} must both be in [0, 1)")
            })?;
            check(positive(self.adam_eps), "adam_eps", || {
                format!("{} must be a positive number", self.adam_eps)
            })?;
        }
        if !self.mse {
            check(positive(self.huber), "huber", || format!("{} must be a positive number", self.huber))?;
        }
        if let Some(c) = self.grad_clip {
            check(positive(c), "grad_clip", || format!("{c} must be a positive number"))?;
        }
        check(self.weight_decay.is_finite() && self.weight_decay >= 0.0, "weight_decay", || {
            format!("{} must be 0 or positive", self.weight_decay)
        })?;
        check((1..=MAX_BATCH).contains(&self.batch_size), "batch_size", || {
            format!("{} must be between 1 and {MAX_BATCH}", self.batch_size)
        })?;
        check((1..=1 << 24).contains(&self.buffer), "buffer", || {
            format!("{} must be between 1 and 2^24 transitions", self.buffer)
        })?;
        check(self.holdout <= 1 << 20, "holdout", || format!("{} must be at most 2^20", self.holdout))?;
        check(self.learn_start >= 1, "learn_start", || "must be at least 1 transition".into())?;
        check(self.train_every >= 1, "train_every", || "must be at least 1 step".into())?;
        check((1..=16).contains(&self.updates_per_step), "updates_per_step", || {
            format!("{} must be between 1 and 16", self.updates_per_step)
        })?;
        match self.tau {
            None => {
                check(self.target_update >= 1, "target_update", || "must be at least 1 gradient step".into())?
            }
            Some(tau) => check(positive(tau) && tau <= 1.0, "tau", || format!("{tau} must be in (0, 1]"))?,
        }
        check((1..=MAX_N_STEP).contains(&self.n_step), "n_step", || {
            format!("{} must be between 1 and {MAX_N_STEP}", self.n_step)
        })?;
        check(self.q_init.is_finite(), "q_init", || format!("{} is not a finite number", self.q_init))?;
        check(self.max_steps >= 1, "max_steps", || "must be at least 1".into())?;
        check(self.iterations >= 1, "iterations", || "must be at least 1".into())?;
        check((self.iterations as u64) * (self.max_steps as u64) < u32::MAX as u64, "iterations", || {
            format!(
                "{} iterations x {} max steps passes 2^32 steps per agent; lower one of them",
                self.iterations, self.max_steps
            )
        })?;
        self.validate_pools()?;
        check((1..=MAX_TRAIN_MAZES as u32).contains(&maze_count), "maze", || {
            format!("an agent trains on 1 to {MAX_TRAIN_MAZES} mazes, not {maze_count}")
        })
    }

    /// The generator options of the pools (generator seed `seed`); errors name the pool keys.
    pub fn pool_options(&self, seed: u32) -> Result<GenOptions> {
        let (width, height) = parse_pool_size(&self.pool_size)?;
        let o = GenOptions {
            wall_density: self.pool_wall_density.map(f64::from),
            branching: self.pool_branching.map(f64::from),
            path_length: self.pool_path_length,
            braid: self.pool_braid.map(f64::from),
            ..GenOptions::new(width, height, seed)
        };
        o.validate().map_err(pool_error)?;
        Ok(o)
    }

    /// The generated pools: the training pool (`None` without [`Self::pool`]) and the
    /// evaluation pool (empty without [`Self::eval_pool`]). Generator settings that a maze of
    /// the pool cannot meet are the error of the first such maze.
    pub fn pools(&self) -> Result<(Option<Vec<Maze>>, Vec<Maze>)> {
        let gen = |count: u32, seed: u32| -> Result<Vec<Maze>> {
            Maze::generate_pool(&self.pool_options(seed)?, count as usize).map_err(pool_error)
        };
        let train = self.pool.map(|n| gen(n, self.pool_seed)).transpose()?;
        let eval = self.eval_pool.map_or(Ok(Vec::new()), |n| gen(n, self.eval_pool_seed))?;
        Ok((train, eval))
    }

    /// Errors for pool settings that make no sense (no maze generated).
    fn validate_pools(&self) -> Result<()> {
        let d = DqnSettings::default();
        for (key, n) in [("pool", self.pool), ("eval_pool", self.eval_pool)] {
            if let Some(n) = n {
                check((1..=MAX_POOL).contains(&(n as usize)), key, || {
                    format!("{n} mazes: a pool holds 1 to {MAX_POOL}")
                })?;
            }
        }
        if self.pool.is_none() && self.eval_pool.is_none() {
            let given = [
                ("pool_size", self.pool_size != d.pool_size),
                ("pool_seed", self.pool_seed != d.pool_seed),
                ("pool_braid", self.pool_braid.is_some()),
                ("pool_wall_density", self.pool_wall_density.is_some()),
                ("pool_branching", self.pool_branching.is_some()),
                ("pool_path_length", self.pool_path_length.is_some()),
                ("eval_pool_seed", self.eval_pool_seed != d.eval_pool_seed),
            ];
            if let Some((key, _)) = given.iter().find(|(_, g)| *g) {
                return Err(Error::setting(*key, "describes a generated pool; give pool or eval_pool too"));
            }
            return Ok(());
        }
        self.pool_options(0)?;
        if self.pool.is_some() {
            if self.maze != d.maze {
                return Err(Error::setting("maze/pool", "a pool replaces the maze; give one of them"));
            }
            if self.stop_at_converged {
                return Err(Error::setting(
                    "stop_at_converged",
                    "stops at the shortest path of one training maze; a pool has none (drop it, or train on one maze)",
                ));
            }
            if self.eval_pool.is_some() && self.eval_pool_seed == self.pool_seed {
                return Err(Error::setting(
                    "eval_pool_seed",
                    format!(
                        "{} is the training pool's seed: the evaluation pool would repeat its first mazes; give another",
                        self.eval_pool_seed
                    ),
                ));
            }
        } else if self.pool_seed != d.pool_seed {
            return Err(Error::setting("pool_seed", "seeds the training pool; give pool too"));
        }
        Ok(())
    }

    /// The first episode of the fixed tail ([`Self::fixed_tail`]), or `NEVER` when it is empty.
    pub fn fixed_from(&self) -> u32 {
        let tail = (self.fixed_tail as f64 * self.iterations as f64).round() as u32;
        if tail == 0 {
            NEVER
        } else {
            self.iterations - tail.min(self.iterations)
        }
    }

    /// The kernel parameters of a network with `seed`, `stream`, training on mazes
    /// `maze ..+ maze_count` of its batch (the settings must be valid: see [`Self::validate`]);
    /// the batch fills in `net_offset` and `replay_offset`.
    pub fn agent_params(&self, seed: u32, stream: u32, maze: u32, maze_count: u32) -> DqnAgentParams {
        let (eps_mode, eps_param, eps_min) =
            self.schedule().unwrap_or(EpsilonSchedule::Fixed).params(self.epsilon);
        let adam = self.adam().unwrap_or(true);
        let lr_decay = (self.lr_decay_steps > 0).then_some((self.lr_min, self.lr_decay_steps));
        DqnAgentParams {
            hidden: self.hidden,
            batch: self.batch_size,
            capacity: self.buffer,
            holdout: self.holdout,
            learn_start: self.learn_start,
            train_every: self.train_every,
            target_every: if self.tau.is_some() { 0 } else { self.target_update },
            tau: self.tau.unwrap_or(0.0),
            gamma: self.gamma,
            epsilon: self.epsilon,
            eps_mode,
            eps_param,
            eps_min,
            lr: self.lr,
            optimizer: if adam { OPT_ADAM } else { OPT_SGD },
            beta1: if adam { self.beta1 } else { 0.0 },
            beta2: if adam { self.beta2 } else { 0.0 },
            adam_eps: if adam { self.adam_eps } else { 0.0 },
            loss: if self.mse { LOSS_MSE } else { LOSS_HUBER },
            huber_delta: if self.mse { 0.0 } else { self.huber },
            grad_clip: self.grad_clip.unwrap_or(0.0),
            weight_decay: self.weight_decay,
            flags: if self.no_double { 0 } else { FLAG_DOUBLE_Q }
                | if self.stop_at_converged { FLAG_STOP_CONVERGED } else { 0 },
            inv_batch: (1.0 / self.batch_size as f64) as f32,
            max_steps: self.max_steps,
            episodes: self.iterations,
            seed,
            stream,
            maze,
            maze_count,
            net_offset: 0,
            replay_offset: 0,
            n_step: self.n_step,
            updates_per_step: self.updates_per_step,
            lr_min: lr_decay.map_or(self.lr, |(min, _)| min),
            lr_slope: lr_decay.map_or(0.0, |(min, steps)| ((self.lr - min) as f64 / steps as f64) as f32),
            fixed_from: self.fixed_from(),
        }
    }

    /// What a batch of these runs shares (rewards, starts, encoding, checks, curve layout) as the
    /// kernel's parameter block; the batch fills in the rest.
    pub fn shared_params(&self) -> DqnParams {
        DqnParams {
            reward_goal: self.reward_goal,
            reward_step: self.reward_step,
            reward_wall: self.reward_wall,
            mode: match (self.fixed_start, self.alternate_starts) {
                (false, true) => PARAM_ALTERNATE_START,
                (false, false) => PARAM_RANDOM_START,
                (true, _) => 0,
            } | if self.pool.is_some() { PARAM_POOL } else { 0 },
            check_every: self.check_every,
            curve_len: CurveLayout::DEFAULT_LEN,
            curve_full: CurveLayout::DEFAULT_FULL,
            encoding: self.encoding().map_or(0, Encoding::code),
            holdout_every: HOLDOUT_EVERY,
            ..DqnParams::default()
        }
    }

    /// Runs with equal keys can share a batch: maze or pools, rewards, starts, encoding, check
    /// interval and iteration budget (the learning-curve layout follows the largest budget).
    pub fn batch_key(&self) -> String {
        format!(
            "dqn|{}|{:08x}{:08x}{:08x}|{}|{}|{}|{}|{}",
            self.maze_key(),
            self.reward_goal.to_bits(),
            self.reward_step.to_bits(),
            self.reward_wall.to_bits(),
            self.fixed_start,
            self.alternate_starts,
            if self.encoding == "view" { format!("view {}", self.view_size) } else { self.encoding.clone() },
            self.check_every,
            self.iterations
        )
    }

    /// The key of the mazes a batch of these settings trains and is evaluated on: the maze,
    /// or the pools' settings.
    pub fn maze_key(&self) -> String {
        if self.pool.is_none() && self.eval_pool.is_none() {
            return self.maze.clone();
        }
        format!(
            "{}|pool {:?} {} {} {:?} {:?} {:?} {:?}|eval {:?} {} {}",
            if self.pool.is_some() { "" } else { self.maze.as_str() },
            self.pool,
            self.pool_size,
            self.pool_seed,
            self.pool_braid,
            self.pool_wall_density,
            self.pool_branching,
            self.pool_path_length,
            self.eval_pool,
            self.eval_pool_seed,
            self.eval_epsilon
        )
    }
}

/// `WIDTHxHEIGHT` (the `pool_size` setting) as two numbers.
pub fn parse_pool_size(text: &str) -> Result<(usize, usize)> {
    let bad = || Error::setting("pool_size", format!("'{text}' is not WIDTHxHEIGHT (for example 21x11)"));
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    Ok((w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?))
}

/// A generator error about pool settings, named by the pool key (`width` is `pool_size`,
/// `braid` is `pool_braid`, ...).
fn pool_error(e: MazeError) -> Error {
    match e.kind {
        MazeErrorKind::InvalidOption { name, message } => {
            let (key, message) = match name.as_str() {
                "width" | "height" => ("pool_size".to_string(), format!("{name} {message}")),
                "pool" => ("pool".to_string(), message),
                other => (format!("pool_{other}"), message),
            };
            Error::setting(key, message)
        }
        _ => e.into(),
    }
}

/// The buffers of a batch of `runs`, every network training on all of `mazes` (one per
/// iteration, in turn): every run validated, and all of them sharing one batch (equal
/// [`DqnSettings::batch_key`] but for the maze, which `mazes` gives).
pub fn batch_data(mazes: &[Maze], runs: &[DqnRun<'_>]) -> Result<DqnTrainData> {
    let Some(first) = runs.first() else {
        return Err(Error::setting("agents", "at least one agent is needed"));
    };
    let key = |s: &DqnSettings| DqnSettings { maze: String::new(), ..s.clone() }.batch_key();
    let first_key = key(first.settings);
    let maze_count = mazes.len() as u32;
    let mut agents = Vec::with_capacity(runs.len());
    let mut q_init = Vec::with_capacity(runs.len());
    for r in runs {
        r.settings.validate(maze_count)?;
        if key(r.settings) != first_key {
            return Err(Error::invalid(
                "runs",
                "networks of one batch must share rewards, starts, encoding, check_every and iterations",
            ));
        }
        agents.push(r.settings.agent_params(r.seed, r.stream, 0, maze_count));
        q_init.push(r.settings.q_init);
    }
    crate::dqn::batch_data(mazes, &agents, &q_init, &first.settings.shared_params())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        s: DqnSettings,
    }

    #[test]
    fn cli_spec_and_library_defaults_agree() {
        let cli = Cli::try_parse_from(["x"]).unwrap().s;
        let spec: DqnSettings = super::super::from_table(&toml::Table::new(), "DQN").unwrap();
        assert_eq!(cli, DqnSettings::default());
        assert_eq!(spec, DqnSettings::default());
        let cmd = <Cli as clap::CommandFactory>::command();
        for key in super::super::keys::<DqnSettings>() {
            let found = cmd.get_arguments().any(|a| a.get_long() == Some(&key.replace('_', "-")));
            assert!(
                found || ["maze", "hidden"].contains(key),
                "{key} has no flag --{}",
                key.replace('_', "-")
            );
        }
    }

    #[test]
    fn the_default_schedule_decays() {
        let s = DqnSettings::default();
        assert_eq!(s.schedule().unwrap(), EpsilonSchedule::Decay { decay: EPSILON_DECAY, min: 0.02 });
        assert!(s.validate(1).is_ok());
    }
}
