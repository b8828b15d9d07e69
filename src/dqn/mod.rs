//! Deep Q-networks, thousands at once: per-agent settings (every width, seed and optimiser setting of
//! a sweep in one batch), the batch's buffers on the CPU or the GPU, and the training loop with its
//! metrics.
//!
//! The network is the paper's (section 3.2): input -> `h` ReLU -> `h` ReLU -> 4 linear Q-values,
//! with `h` per agent (1..=[`HMAX`]). One **iteration** is one training episode, as MATLAB counts
//! them; within it the agent acts epsilon-greedily on the online network and, once `learn_start`
//! transitions are stored, takes `updates_per_step` gradient steps every `train_every` environment
//! steps, each:
//!
//! 1. draw `batch` transitions uniformly (with replacement) from the agent's replay memory
//!    (capacity `buffer`), key `hash(seed, stream, updates, draw::SAMPLE + i)`;
//! 2. target: the n-step return `r_t + gamma r_{t+1} + ... + gamma^(k-1) r_{t+k-1}`, plus
//!    `gamma^k max_a Q_target(s_{t+k}, a)` unless a goal ended the episode (double DQN:
//!    `Q_target(s', argmax_a Q_online(s', a))`), `k = n_step` or fewer where the episode was truncated,
//!    a transition was held out, or the replay has nothing newer; a truncated episode still
//!    bootstraps. `n_step = 1` is the classic DQN target;
//! 3. loss: mean over the minibatch of `(Q(s, a) - y)^2` (MSE) or Huber with `delta`;
//! 4. gradient: clipped element-wise to `[-clip, clip]`, plus `weight_decay * theta` (L2);
//!    SGD `theta -= lr g` or Adam (bias-corrected, `eps` outside the square root);
//! 5. the target network is copied every `target_every` gradient steps, or moved by `tau` every step.
//!
//! Every `holdout_every`-th transition goes to a small held-out memory instead of the replay: it is
//! never trained on, and the "regression" R^2 of the paper is measured on it ([`metrics`]).
//!
//! Kernel: `shaders/dqn_train.wgsl`; CPU mirror: [`crate::cpu::dqn_train`].

pub mod metrics;
mod train;
pub mod weights;

pub use train::{train, DqnAgentResult, DqnCurvePoint, DqnTrainResult};

use std::sync::Arc;

use crate::env::{MazeSet, Rewards, StartMode, ENTRY_BUMP};
use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::layout::{DqnAgentParams, DqnAgentState, DqnParams};
use crate::maze::Maze;
use crate::qlearn::rules::NEVER;
use crate::qlearn::{check, schedule_params, unit, validate_schedule, EpsilonSchedule};
use crate::rng;

/// Widest hidden layer (the GPU's workgroup size: one thread per neuron).
pub const HMAX: usize = 64;
/// Largest minibatch.
pub const MAX_BATCH: u32 = 64;
/// The RNG draw of the `i`-th minibatch sample is `SAMPLE_DRAW + i`.
pub const SAMPLE_DRAW: u32 = rng::draw::SAMPLE;
/// Most mazes one agent trains on (the maze slot of a stored transition has 6 bits).
pub const MAX_TRAIN_MAZES: usize = 64;
/// Longest n-step return.
pub const MAX_N_STEP: u32 = 64;
/// Words per stored transition: `cell | action << 24 | maze slot << 26`, the transition-table
/// entry of the move (with [`ENTRY_LAST`] when the episode was truncated there), and the agent's
/// step clock (n-step returns follow a transition only into the one stored at the next clock).
pub const REPLAY_WORDS: usize = 3;
/// In a stored entry: the episode ended here by truncation (the next stored transition starts a
/// new episode). Bit 29 is free in transition-table entries.
pub const ENTRY_LAST: u32 = 1 << 29;

/// [`DqnParams::mode`]: odd episodes start on a random open cell, even ones on the start cell
/// (beside [`crate::env::PARAM_RANDOM_START`]; the env's other mode bits are 2 and 4).
pub const PARAM_ALTERNATE_START: u32 = 8;

/// State encodings ([`DqnParams::encoding`]).
pub const ENC_ONEHOT: u32 = 0;
pub const ENC_COORDS: u32 = 1;
pub const ENC_SENSORS: u32 = 2;
/// Optimisers ([`DqnAgentParams::optimizer`]).
pub const OPT_SGD: u32 = 0;
pub const OPT_ADAM: u32 = 1;
/// Losses ([`DqnAgentParams::loss`]).
pub const LOSS_MSE: u32 = 0;
pub const LOSS_HUBER: u32 = 1;

/// `DqnAgentParams::flags`: double DQN targets.
pub const FLAG_DOUBLE_Q: u32 = 1;
/// `DqnAgentParams::flags`: end training at the first check whose greedy path is a shortest path
/// (early stopping; the network is kept as it was at that check).
pub const FLAG_STOP_CONVERGED: u32 = 2;

/// What the network sees of a cell.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Encoding {
    /// One input per cell of the maze: the network can learn any value per cell, like a table,
    /// but learns nothing that carries to another maze. The paper reproduction uses it: the
    /// paper's input "represents the environment's state space", and its R^2 against the exact
    /// values is what a table-free learner of this maze can reach.
    #[default]
    OneHot,
    /// Normalised (row, col) in [0, 1]^2.
    Coords,
    /// What a robot without the map senses: walls in the 4 neighbour cells (1 = wall), its
    /// normalised position, and the normalised offset to the nearest goal (by Manhattan distance).
    Sensors,
}

impl Encoding {
    pub fn code(self) -> u32 {
        match self {
            Encoding::OneHot => ENC_ONEHOT,
            Encoding::Coords => ENC_COORDS,
            Encoding::Sensors => ENC_SENSORS,
        }
    }

    /// Inputs of the network for mazes of at most `cells` cells.
    pub fn in_dim(self, cells: u32) -> u32 {
        match self {
            Encoding::OneHot => cells,
            Encoding::Coords => 2,
            Encoding::Sensors => 8,
        }
    }

    /// The encoding of a device code (unknown codes read as one-hot).
    pub fn from_code(code: u32) -> Self {
        match code {
            ENC_COORDS => Encoding::Coords,
            ENC_SENSORS => Encoding::Sensors,
            _ => Encoding::OneHot,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Encoding::OneHot => "onehot",
            Encoding::Coords => "coords",
            Encoding::Sensors => "sensors",
        }
    }
}

/// Offsets (in f32s) of the parameters of a network with `d` inputs and `h` hidden neurons.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NetLayout {
    pub d: usize,
    pub h: usize,
    /// `W1[d][h]`, input-major.
    pub w1: usize,
    pub b1: usize,
    /// `W2[h][h]`, input-major.
    pub w2: usize,
    pub b2: usize,
    /// `W3[h][4]`, input-major.
    pub w3: usize,
    pub b3: usize,
    /// Parameters in all.
    pub len: usize,
}

impl NetLayout {
    // SYNC: shaders/dqn_train.wgsl (net_layout)
    pub fn new(d: u32, h: u32) -> Self {
        let (d, h) = (d as usize, h as usize);
        let b1 = d * h;
        let w2 = b1 + h;
        let b2 = w2 + h * h;
        let w3 = b2 + h;
        let b3 = w3 + 4 * h;
        Self { d, h, w1: 0, b1, w2, b2, w3, b3, len: b3 + 4 }
    }
}

/// f32s of one agent's network region: online, target and gradient, then Adam's m and v.
pub fn net_region_len(p: &DqnParams, ap: &DqnAgentParams) -> usize {
    let copies = if ap.optimizer == OPT_ADAM { 5 } else { 3 };
    NetLayout::new(p.in_dim, ap.hidden).len * copies
}

/// A linear learning-rate decay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LrDecay {
    pub min: f32,
    /// Gradient steps from `lr` down to `min`.
    pub steps: u32,
}

/// The optimiser.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Optimizer {
    Sgd,
    Adam { beta1: f32, beta2: f32, eps: f32 },
}

/// The loss on the TD error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Loss {
    Mse,
    Huber { delta: f32 },
}

/// How the target network follows the online one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TargetUpdate {
    /// Copied every `every` gradient steps.
    Hard { every: u32 },
    /// `target += tau (online - target)` every gradient step.
    Soft { tau: f32 },
}

/// One DQN agent's settings. The defaults are the documented configuration of the paper
/// reproduction (see the README's DQN section for how they were chosen).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DqnConfig {
    pub hidden: u32,
    pub gamma: f32,
    pub epsilon: f32,
    pub epsilon_schedule: EpsilonSchedule,
    pub lr: f32,
    /// Linear learning-rate decay: to `lr_min` over `steps` gradient steps, then `lr_min`.
    pub lr_decay: Option<LrDecay>,
    pub optimizer: Optimizer,
    pub loss: Loss,
    /// Element-wise gradient clip.
    pub grad_clip: Option<f32>,
    pub weight_decay: f32,
    pub batch_size: u32,
    /// Replay capacity.
    pub buffer: u32,
    /// Held-out memory capacity (0: no held-out R^2).
    pub holdout: u32,
    pub learn_start: u32,
    pub train_every: u32,
    /// Gradient steps (each on its own minibatch) at every training step.
    pub updates_per_step: u32,
    pub target: TargetUpdate,
    pub double_q: bool,
    /// End training at the first check that finds the shortest path (early stopping).
    pub stop_at_converged: bool,
    /// Steps of reward before bootstrapping (1 = the classic one-step target).
    pub n_step: u32,
    /// Initial bias of the Q outputs: with the zero output layer, every Q starts at this value.
    pub q_init: f32,
    /// The fraction of the iterations, at the end of training, whose episodes start on the maze's
    /// start cell even with exploring starts: the last stretch trains on the states the greedy
    /// path from the start visits, where exploring starts leave the data thinnest.
    pub fixed_tail: f32,
    pub max_steps: u32,
    /// Iterations: training episodes.
    pub episodes: u32,
    pub seed: u32,
    pub stream: u32,
    /// First maze of the agent's training set, and how many consecutive mazes of the set it cycles
    /// through, one per episode.
    pub maze: u32,
    pub maze_count: u32,
}

impl Default for DqnConfig {
    fn default() -> Self {
        Self {
            hidden: 20,
            gamma: 0.98,
            epsilon: 1.0,
            epsilon_schedule: EpsilonSchedule::Decay { decay: 1e-5, min: 0.02 },
            lr: 3e-4,
            lr_decay: Some(LrDecay { min: 3e-5, steps: 250_000 }),
            optimizer: Optimizer::Adam { beta1: 0.9, beta2: 0.999, eps: 1e-8 },
            loss: Loss::Huber { delta: 1.0 },
            grad_clip: None,
            weight_decay: 0.0,
            batch_size: 64,
            buffer: 50_000,
            holdout: 512,
            learn_start: 256,
            train_every: 1,
            updates_per_step: 1,
            target: TargetUpdate::Hard { every: 125 },
            double_q: true,
            stop_at_converged: false,
            n_step: 2,
            q_init: 0.3,
            fixed_tail: 0.25,
            max_steps: 300,
            episodes: 2000,
            seed: 0,
            stream: 0,
            maze: 0,
            maze_count: 1,
        }
    }
}

fn positive(v: f32) -> bool {
    v.is_finite() && v > 0.0
}

impl DqnConfig {
    /// Errors for settings that make no sense, naming the option (and the agent when `index` is
    /// given).
    pub fn validate(&self, index: Option<usize>) -> Result<()> {
        let who = index.map_or(String::new(), |i| format!(" (agent {i})"));
        let w = who.as_str();
        check((1..=HMAX as u32).contains(&self.hidden), w, "--hidden", || {
            format!("{} must be between 1 and {HMAX}", self.hidden)
        })?;
        check(unit(self.gamma), w, "--gamma", || format!("{} must be in [0, 1]", self.gamma))?;
        check(unit(self.fixed_tail), w, "--fixed-tail", || format!("{} must be in [0, 1]", self.fixed_tail))?;
        check(unit(self.epsilon), w, "--epsilon", || format!("{} must be in [0, 1]", self.epsilon))?;
        validate_schedule(self.epsilon, self.epsilon_schedule, w)?;
        check(positive(self.lr) && self.lr <= 10.0, w, "--lr", || format!("{} must be in (0, 10]", self.lr))?;
        if let Some(d) = self.lr_decay {
            check(d.min.is_finite() && d.min > 0.0 && d.min <= self.lr, w, "--lr-min", || {
                format!(
                    "{} must be in (0, --lr {}]; lower --lr-min, or give --lr-decay-steps 0 for a constant rate",
                    d.min, self.lr
                )
            })?;
            check(d.steps >= 1, w, "--lr-decay-steps", || "must be at least 1 gradient step".into())?;
        }
        if let Optimizer::Adam { beta1, beta2, eps } = self.optimizer {
            check((0.0..1.0).contains(&beta1) && (0.0..1.0).contains(&beta2), w, "--adam-betas", || {
                format!("{beta1},{beta2} must both be in [0, 1)")
            })?;
            check(positive(eps), w, "--adam-eps", || format!("{eps} must be a positive number"))?;
        }
        if let Loss::Huber { delta } = self.loss {
            check(positive(delta), w, "--huber", || format!("{delta} must be a positive number"))?;
        }
        if let Some(c) = self.grad_clip {
            check(positive(c), w, "--grad-clip", || format!("{c} must be a positive number"))?;
        }
        check(self.weight_decay.is_finite() && self.weight_decay >= 0.0, w, "--weight-decay", || {
            format!("{} must be 0 or positive", self.weight_decay)
        })?;
        check((1..=MAX_BATCH).contains(&self.batch_size), w, "--batch-size", || {
            format!("{} must be between 1 and {MAX_BATCH}", self.batch_size)
        })?;
        check((1..=1 << 24).contains(&self.buffer), w, "--buffer", || {
            format!("{} must be between 1 and 2^24 transitions", self.buffer)
        })?;
        check(self.holdout <= 1 << 20, w, "--holdout", || format!("{} must be at most 2^20", self.holdout))?;
        check(self.learn_start >= 1, w, "--learn-start", || "must be at least 1 transition".into())?;
        check(self.train_every >= 1, w, "--train-every", || "must be at least 1 step".into())?;
        check((1..=16).contains(&self.updates_per_step), w, "--updates-per-step", || {
            format!("{} must be between 1 and 16", self.updates_per_step)
        })?;
        match self.target {
            TargetUpdate::Hard { every } => {
                check(every >= 1, w, "--target-update", || "must be at least 1 gradient step".into())?
            }
            TargetUpdate::Soft { tau } => {
                check(positive(tau) && tau <= 1.0, w, "--tau", || format!("{tau} must be in (0, 1]"))?
            }
        }
        check((1..=MAX_N_STEP).contains(&self.n_step), w, "--n-step", || {
            format!("{} must be between 1 and {MAX_N_STEP}", self.n_step)
        })?;
        check(self.q_init.is_finite(), w, "--q-init", || format!("{} is not a finite number", self.q_init))?;
        check(self.max_steps >= 1, w, "--max-steps", || "must be at least 1".into())?;
        check(self.episodes >= 1, w, "--iterations", || "must be at least 1".into())?;
        check((self.episodes as u64) * (self.max_steps as u64) < u32::MAX as u64, w, "--iterations", || {
            format!(
                "{} iterations x {} max steps passes 2^32 steps per agent; lower one of them",
                self.episodes, self.max_steps
            )
        })?;
        check((1..=MAX_TRAIN_MAZES as u32).contains(&self.maze_count), w, "--maze", || {
            format!("an agent trains on 1 to {MAX_TRAIN_MAZES} mazes, not {}", self.maze_count)
        })?;
        Ok(())
    }

    /// The device form; `net_offset` and `replay_offset` are filled in by the batch.
    pub fn params(&self) -> DqnAgentParams {
        let (eps_mode, eps_param, eps_min) = schedule_params(self.epsilon, self.epsilon_schedule);
        let (optimizer, beta1, beta2, adam_eps) = match self.optimizer {
            Optimizer::Sgd => (OPT_SGD, 0.0, 0.0, 0.0),
            Optimizer::Adam { beta1, beta2, eps } => (OPT_ADAM, beta1, beta2, eps),
        };
        let (loss, huber_delta) = match self.loss {
            Loss::Mse => (LOSS_MSE, 0.0),
            Loss::Huber { delta } => (LOSS_HUBER, delta),
        };
        let (target_every, tau) = match self.target {
            TargetUpdate::Hard { every } => (every, 0.0),
            TargetUpdate::Soft { tau } => (0, tau),
        };
        DqnAgentParams {
            hidden: self.hidden,
            batch: self.batch_size,
            capacity: self.buffer,
            holdout: self.holdout,
            learn_start: self.learn_start,
            train_every: self.train_every,
            target_every,
            tau,
            gamma: self.gamma,
            epsilon: self.epsilon,
            eps_mode,
            eps_param,
            eps_min,
            lr: self.lr,
            optimizer,
            beta1,
            beta2,
            adam_eps,
            loss,
            huber_delta,
            grad_clip: self.grad_clip.unwrap_or(0.0),
            weight_decay: self.weight_decay,
            flags: if self.double_q { FLAG_DOUBLE_Q } else { 0 }
                | if self.stop_at_converged { FLAG_STOP_CONVERGED } else { 0 },
            inv_batch: (1.0 / self.batch_size as f64) as f32,
            max_steps: self.max_steps,
            episodes: self.episodes,
            seed: self.seed,
            stream: self.stream,
            maze: self.maze,
            maze_count: self.maze_count,
            net_offset: 0,
            replay_offset: 0,
            n_step: self.n_step,
            updates_per_step: self.updates_per_step,
            lr_min: self.lr_decay.map_or(self.lr, |d| d.min),
            lr_slope: self.lr_decay.map_or(0.0, |d| ((self.lr - d.min) as f64 / d.steps as f64) as f32),
            fixed_from: self.fixed_from(),
        }
    }

    /// The first episode of the fixed tail ([`Self::fixed_tail`]), or `NEVER` when it is empty.
    pub fn fixed_from(&self) -> u32 {
        let tail = (self.fixed_tail as f64 * self.episodes as f64).round() as u32;
        if tail == 0 {
            NEVER
        } else {
            self.episodes - tail.min(self.episodes)
        }
    }
}

/// Settings shared by a whole batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DqnBatchConfig {
    pub rewards: Rewards,
    pub start: StartMode,
    pub encoding: Encoding,
    /// With `start: RandomOpen`: alternate, even episodes on the start cell, odd ones random.
    pub alternate_starts: bool,
    /// Greedy-path convergence check every this many episodes (0: never).
    pub check_every: u32,
    pub curve_len: u32,
    pub curve_full: u32,
    /// Every this many transitions, one goes to the held-out memory.
    pub holdout_every: u32,
}

impl Default for DqnBatchConfig {
    fn default() -> Self {
        Self {
            rewards: Rewards::default(),
            start: StartMode::RandomOpen,
            encoding: Encoding::OneHot,
            alternate_starts: false,
            check_every: 1,
            curve_len: 512,
            curve_full: 256,
            holdout_every: 10,
        }
    }
}

/// The feature table of dense encodings: `in_dim` f32s per cell, `cells` cells per maze (the
/// largest maze's count), maze after maze. One unused entry for one-hot (a GPU binding cannot be
/// empty).
pub fn feature_table(mazes: &[Maze], encoding: Encoding, cells: u32) -> Vec<f32> {
    let d = encoding.in_dim(cells) as usize;
    if encoding == Encoding::OneHot {
        return vec![0.0];
    }
    let mut feat = vec![0.0f32; mazes.len() * cells as usize * d];
    for (m, maze) in mazes.iter().enumerate() {
        let inv = |n: usize| if n > 1 { 1.0 / (n - 1) as f64 } else { 0.0 };
        let (ih, iw) = (inv(maze.height()), inv(maze.width()));
        let goals: Vec<(usize, usize)> = maze.goals().iter().map(|&g| maze.coords(g)).collect();
        let trans = crate::env::transition_table(maze);
        for cell in 0..maze.len() {
            let (r, c) = maze.coords(cell);
            let x = &mut feat[(m * cells as usize + cell) * d..][..d];
            let pos = [r as f64 * ih, c as f64 * iw];
            match encoding {
                Encoding::OneHot => {}
                Encoding::Coords => {
                    x[0] = pos[0] as f32;
                    x[1] = pos[1] as f32;
                }
                Encoding::Sensors => {
                    for a in 0..4 {
                        x[a] = (trans[cell * 4 + a] & ENTRY_BUMP != 0) as u32 as f32;
                    }
                    x[4] = pos[0] as f32;
                    x[5] = pos[1] as f32;
                    let near = goals
                        .iter()
                        .min_by_key(|&&(gr, gc)| gr.abs_diff(r) + gc.abs_diff(c))
                        .copied()
                        .unwrap_or((r, c));
                    x[6] = ((near.0 as f64 - r as f64) * ih) as f32;
                    x[7] = ((near.1 as f64 - c as f64) * iw) as f32;
                }
            }
        }
    }
    feat
}

/// A network's initial parameters: Glorot-uniform hidden weights from the counter RNG
/// (`hash(seed, stream, index, draw::INIT)`; for one-hot inputs the fan-in is 1, since one input is
/// active), zero hidden biases, and a zero output layer with `q_init` biases: the network starts at
/// `Q = q_init` everywhere, as a Q-table does. (With random output weights, the first thousands
/// of near-zero targets of a sparse-reward maze push every hidden unit below zero before any goal
/// is seen — measured: all ReLUs dead, one Q-vector for all 743 cells — and a dead network never
/// recovers.)
pub fn init_params(l: &NetLayout, encoding: Encoding, cfg: &DqnConfig) -> Vec<f32> {
    let mut th = vec![0.0f32; l.len];
    let fan_in1 = if encoding == Encoding::OneHot { 1 } else { l.d };
    let layers = [(l.w1, l.b1, fan_in1, l.h), (l.w2, l.b2, l.h, l.h)];
    for (start, end, fan_in, fan_out) in layers {
        let limit = (6.0 / (fan_in + fan_out) as f64).sqrt();
        for (i, w) in th[start..end].iter_mut().enumerate() {
            let u =
                rng::unit_f32(rng::hash(cfg.seed, cfg.stream, (start + i) as u32, rng::draw::INIT)) as f64;
            *w = ((2.0 * u - 1.0) * limit) as f32;
        }
    }
    th[l.b3..].fill(cfg.q_init);
    th
}

/// Bytes one agent needs (host or device): networks, optimiser state, replay, curve, params, state.
pub fn bytes_per_agent(in_dim: u32, cfg: &DqnConfig, curve_len: u32) -> u64 {
    let copies = if matches!(cfg.optimizer, Optimizer::Adam { .. }) { 5 } else { 3 };
    NetLayout::new(in_dim, cfg.hidden).len as u64 * 4 * copies
        + (cfg.buffer as u64 + cfg.holdout as u64) * 4 * REPLAY_WORDS as u64
        + curve_len as u64 * 16
        + 240
}

/// A batch of DQN agents being trained, on either backend.
pub trait DqnBackend {
    /// Up to `k` environment steps for every agent that has episodes left.
    fn run(&mut self, k: u32) -> Result<()>;
    fn states(&mut self) -> Result<Vec<DqnAgentState>>;
    /// The whole network buffer (regions at each agent's `net_offset`).
    fn nets(&mut self) -> Result<Vec<f32>>;
    /// The whole replay buffer (regions at each agent's `replay_offset`, in transitions).
    fn replay(&mut self) -> Result<Vec<u32>>;
    /// All learning curves, `[agents][curve_len]` of `[steps, return bits, loss-sum bits, updates]`.
    fn curves(&mut self) -> Result<Vec<[u32; 4]>>;
    /// Seconds each agent's own computation took, where agents are timed one by one (CPU).
    fn agent_seconds(&self) -> Option<Vec<f64>> {
        None
    }
    fn backend(&self) -> &'static str;
    fn device_name(&self) -> String;
}

/// What a batch's buffers hold, built once on the host and shared by both backends.
#[derive(Clone, Debug)]
pub struct DqnBatchData {
    pub set: MazeSet,
    pub params: DqnParams,
    pub feat: Vec<f32>,
    pub agents: Vec<DqnAgentParams>,
    pub state: Vec<DqnAgentState>,
    pub net: Vec<f32>,
    pub replay: Vec<u32>,
    pub curve: Vec<[u32; 4]>,
}

impl DqnBatchData {
    /// Validates every agent and lays out the initial buffers. `mazes` are the set's mazes (for
    /// the feature table).
    pub fn new(mazes: &[Maze], configs: &[DqnConfig], batch: &DqnBatchConfig) -> Result<Self> {
        if configs.is_empty() {
            return Err(Error::setting("--agents", "at least one agent is needed"));
        }
        let set = MazeSet::new(mazes)?;
        batch.rewards.validate()?;
        if batch.curve_len == 0 {
            return Err(Error::setting("curve_len", "must be at least 1"));
        }
        if batch.holdout_every < 2 {
            return Err(Error::setting("--holdout-every", "must be at least 2"));
        }
        if batch.start == StartMode::RandomOpen {
            if let Some(m) = set.descs.iter().position(|d| d.n_open == 0) {
                return Err(Error::setting("--random-start", format!("maze {m} has no open non-goal cell")));
            }
        }
        let cells = set.descs.iter().map(|d| d.cells).max().unwrap_or(1);
        let in_dim = batch.encoding.in_dim(cells);
        for (i, c) in configs.iter().enumerate() {
            c.validate((configs.len() > 1).then_some(i))?;
            if c.maze as usize + c.maze_count as usize > set.len() {
                return Err(Error::setting(
                    "--maze",
                    format!(
                        "agent {i} trains on mazes {}..{}, the set has {}",
                        c.maze,
                        c.maze + c.maze_count,
                        set.len()
                    ),
                ));
            }
        }
        let bytes: u64 = configs.iter().map(|c| bytes_per_agent(in_dim, c, batch.curve_len)).sum();
        let largest = configs.iter().map(|c| bytes_per_agent(in_dim, c, batch.curve_len)).max().unwrap_or(1);
        crate::mem::check_host_memory(bytes, largest, "DQN agents of this size")?;
        let net_len: u64 = configs
            .iter()
            .map(|c| {
                NetLayout::new(in_dim, c.hidden).len as u64
                    * if matches!(c.optimizer, Optimizer::Adam { .. }) { 5 } else { 3 }
            })
            .sum();
        let replay_len: u64 =
            configs.iter().map(|c| REPLAY_WORDS as u64 * (c.buffer as u64 + c.holdout as u64)).sum();
        if net_len > u32::MAX as u64 || replay_len > u32::MAX as u64 {
            return Err(Error::TooLarge(format!(
                "the batch's networks ({net_len} floats) or replay ({replay_len} words) pass 2^32 entries; use fewer agents, \
                 smaller --buffer or a smaller maze"
            )));
        }
        let max_episodes = configs.iter().map(|c| c.episodes).max().unwrap_or(1);
        let curve_full = batch.curve_full.min(batch.curve_len);
        let rest = (batch.curve_len - curve_full).max(1);
        let curve_stride = max_episodes.saturating_sub(curve_full).div_ceil(rest).max(1);
        let params = DqnParams {
            n_agents: configs.len() as u32,
            k_steps: 0,
            reward_goal: batch.rewards.goal,
            reward_step: batch.rewards.step,
            reward_wall: batch.rewards.wall,
            mode: match (batch.start, batch.alternate_starts) {
                (StartMode::RandomOpen, true) => PARAM_ALTERNATE_START,
                (StartMode::RandomOpen, false) => crate::env::PARAM_RANDOM_START,
                (StartMode::Fixed, _) => 0,
            },
            row_groups: 0,
            check_every: batch.check_every,
            curve_len: batch.curve_len,
            curve_full,
            curve_stride,
            encoding: batch.encoding.code(),
            in_dim,
            cells,
            holdout_every: batch.holdout_every,
            zero: 0,
        };
        let mut net = Vec::new();
        net.try_reserve_exact(net_len as usize).map_err(|_| too_large_host(bytes))?;
        let mut agents = Vec::with_capacity(configs.len());
        let mut state = Vec::with_capacity(configs.len());
        let mut replay_offset = 0u64;
        for c in configs {
            let l = NetLayout::new(in_dim, c.hidden);
            let mut ap = c.params();
            ap.net_offset = net.len() as u32;
            ap.replay_offset = replay_offset as u32;
            replay_offset += (c.buffer + c.holdout) as u64;
            let th = init_params(&l, batch.encoding, c);
            net.extend_from_slice(&th);
            net.extend_from_slice(&th);
            let extra = net_region_len(&params, &ap) - 2 * l.len;
            net.extend(std::iter::repeat_n(0.0, extra));
            agents.push(ap);
            let desc = &set.descs[c.maze as usize];
            state.push(DqnAgentState {
                pos: crate::env::episode_start(
                    &set.open,
                    desc,
                    crate::cpu::dqn_train::random_start(params.mode, 0, c.fixed_from()),
                    c.seed,
                    c.stream,
                    0,
                ),
                epsilon: c.epsilon,
                prev_ret: -f32::MAX,
                beta1_t: 1.0,
                beta2_t: 1.0,
                maze_cur: c.maze,
                first_goal_step: NEVER,
                conv_episode: NEVER,
                conv_step: NEVER,
                greedy_len: NEVER,
                ..DqnAgentState::default()
            });
        }
        let mut replay = Vec::new();
        replay.try_reserve_exact(replay_len as usize).map_err(|_| too_large_host(bytes))?;
        replay.resize(replay_len as usize, 0);
        Ok(Self {
            feat: feature_table(mazes, batch.encoding, cells),
            params,
            agents,
            state,
            net,
            replay,
            curve: vec![[0; 4]; configs.len() * batch.curve_len as usize],
            set,
        })
    }
}

fn too_large_host(bytes: u64) -> Error {
    Error::TooLarge(format!(
        "the batch needs {:.1} MiB of host memory, which could not be allocated",
        bytes as f64 / 1048576.0
    ))
}

/// The CPU implementation.
#[derive(Debug)]
pub struct CpuDqnBatch {
    data: DqnBatchData,
    seconds: Vec<f64>,
}

impl CpuDqnBatch {
    pub fn new(data: DqnBatchData) -> Self {
        Self { seconds: vec![0.0; data.agents.len()], data }
    }
}

impl DqnBackend for CpuDqnBatch {
    fn run(&mut self, k: u32) -> Result<()> {
        let d = &mut self.data;
        let params = DqnParams { k_steps: k, ..d.params };
        crate::cpu::dqn_train::dqn_train(
            &params,
            &d.set,
            &d.feat,
            &d.agents,
            &mut d.state,
            &mut d.net,
            &mut d.replay,
            &mut d.curve,
            &mut self.seconds,
        );
        Ok(())
    }

    fn agent_seconds(&self) -> Option<Vec<f64>> {
        Some(self.seconds.clone())
    }

    fn states(&mut self) -> Result<Vec<DqnAgentState>> {
        Ok(self.data.state.clone())
    }

    fn nets(&mut self) -> Result<Vec<f32>> {
        Ok(self.data.net.clone())
    }

    fn replay(&mut self) -> Result<Vec<u32>> {
        Ok(self.data.replay.clone())
    }

    fn curves(&mut self) -> Result<Vec<[u32; 4]>> {
        Ok(self.data.curve.clone())
    }

    fn backend(&self) -> &'static str {
        "cpu"
    }

    fn device_name(&self) -> String {
        crate::batch::cpu_name()
    }
}

/// A batch on the chosen backend.
pub fn new_dqn_batch(gpu: Option<&Arc<GpuContext>>, data: DqnBatchData) -> Result<Box<dyn DqnBackend>> {
    Ok(match gpu {
        Some(ctx) => Box::new(crate::gpu::dqn_train::GpuDqnBatch::new(ctx.clone(), data)?),
        None => Box::new(CpuDqnBatch::new(data)),
    })
}
