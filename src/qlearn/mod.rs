//! Tabular Q-learning for thousands of agents at once: per-agent settings and schedules, a batch
//! that lives on the CPU or the GPU, and the training loop with its results.
//!
//! One batch trains a whole sweep grid: every agent has its own alpha, gamma, epsilon, schedules,
//! seed, maze and Q-table. The step rules are in [`rules`] (mirrored by `shaders/common/qlearn.wgsl`).

pub mod rules;
pub(crate) mod train;

pub use train::{train, AgentResult, CurvePoint, Progress, TrainResult};

use std::sync::Arc;

use crate::env::{MazeSet, Rewards, StartMode};
use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::layout::{AgentParams, AgentState, QParams};
use rules::{EPS_ADAPTIVE, EPS_DECAY, EPS_FIXED, EPS_LINEAR, EPS_NONE, NEVER};

/// How epsilon changes during training.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EpsilonSchedule {
    /// Constant epsilon.
    Fixed,
    /// Pure greedy (the paper's "without epsilon-greedy"); epsilon is ignored.
    None,
    /// `epsilon <- max(min, epsilon * (1 - decay))` every step (MATLAB's rule; min 0.01 by default).
    Decay { decay: f32, min: f32 },
    /// From epsilon down to `min` linearly over `steps` steps, then `min`.
    Linear { steps: u32, min: f32 },
    /// Per episode: `epsilon * (1 - rate)` when the return rose, back toward the start value by
    /// `rate` of the gap when it fell; within `[min, epsilon_0]`.
    Adaptive { rate: f32, min: f32 },
}

/// The paper's adaptive learning rate: `alpha <- clamp(alpha * exp(-beta * mean|dQ|), min, 1)` at
/// each episode end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveAlpha {
    pub beta: f32,
    pub min: f32,
}

/// The paper's adaptive discount: `gamma +/- eta` as the episode's return rose or not, kept in
/// `[min, max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveGamma {
    pub eta: f32,
    pub min: f32,
    pub max: f32,
}

/// One agent's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AgentConfig {
    pub alpha: f32,
    pub gamma: f32,
    pub epsilon: f32,
    pub epsilon_schedule: EpsilonSchedule,
    pub adaptive_alpha: Option<AdaptiveAlpha>,
    pub adaptive_gamma: Option<AdaptiveGamma>,
    /// Initial value of every Q(s, a).
    pub q_init: f32,
    /// Per-episode step cap (truncation).
    pub max_steps: u32,
    /// Episode budget.
    pub episodes: u32,
    pub seed: u32,
    /// RNG stream: the agent's id within its run or sweep.
    pub stream: u32,
    /// Index into the batch's maze set.
    pub maze: u32,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            alpha: 0.7,
            gamma: 0.7,
            epsilon: 0.3,
            epsilon_schedule: EpsilonSchedule::Fixed,
            adaptive_alpha: None,
            adaptive_gamma: None,
            q_init: 0.0,
            max_steps: 10_000,
            episodes: 500,
            seed: 0,
            stream: 0,
            maze: 0,
        }
    }
}

pub(crate) fn check(cond: bool, who: &str, name: &str, msg: impl FnOnce() -> String) -> Result<()> {
    if cond {
        Ok(())
    } else {
        Err(Error::setting(name, format!("{}{who}", msg())))
    }
}

pub(crate) fn unit(v: f32) -> bool {
    v.is_finite() && (0.0..=1.0).contains(&v)
}

/// Errors for an epsilon schedule that makes no sense with the start value `epsilon` (`who` names
/// the agent in messages).
pub fn validate_schedule(epsilon: f32, schedule: EpsilonSchedule, who: &str) -> Result<()> {
    let w = who;
    match schedule {
        EpsilonSchedule::Fixed | EpsilonSchedule::None => {}
        EpsilonSchedule::Decay { decay, min } => {
            check(decay.is_finite() && decay > 0.0 && decay < 1.0, w, "--epsilon-decay", || {
                format!("{decay} must be in (0, 1)")
            })?;
            check(unit(min) && min <= epsilon, w, "--epsilon-min", || {
                format!("{min} must be in [0, --epsilon]")
            })?;
        }
        EpsilonSchedule::Linear { steps, min } => {
            check(steps >= 1, w, "--epsilon-linear", || "must be at least 1 step".into())?;
            check(unit(min) && min <= epsilon, w, "--epsilon-min", || {
                format!("{min} must be in [0, --epsilon]")
            })?;
        }
        EpsilonSchedule::Adaptive { rate, min } => {
            check(rate.is_finite() && rate > 0.0 && rate <= 1.0, w, "--adaptive-epsilon", || {
                format!("{rate} must be in (0, 1]")
            })?;
            check(unit(min) && min <= epsilon, w, "--epsilon-min", || {
                format!("{min} must be in [0, --epsilon]")
            })?;
        }
    }
    Ok(())
}

/// The device form of an epsilon schedule: `(eps_mode, eps_param, eps_min)`.
pub fn schedule_params(epsilon: f32, schedule: EpsilonSchedule) -> (u32, f32, f32) {
    match schedule {
        EpsilonSchedule::Fixed => (EPS_FIXED, 0.0, 0.0),
        EpsilonSchedule::None => (EPS_NONE, 0.0, 0.0),
        EpsilonSchedule::Decay { decay, min } => (EPS_DECAY, 1.0 - decay, min),
        EpsilonSchedule::Linear { steps, min } => {
            (EPS_LINEAR, ((epsilon - min).max(0.0) as f64 / steps as f64) as f32, min)
        }
        EpsilonSchedule::Adaptive { rate, min } => (EPS_ADAPTIVE, rate, min),
    }
}

impl AgentConfig {
    /// Errors for settings that make no sense, naming the option (and the agent when `index` is
    /// given).
    pub fn validate(&self, index: Option<usize>) -> Result<()> {
        let who = index.map_or(String::new(), |i| format!(" (agent {i})"));
        let w = who.as_str();
        check(self.alpha.is_finite() && self.alpha > 0.0 && self.alpha <= 1.0, w, "--alpha", || {
            format!("{} must be in (0, 1]", self.alpha)
        })?;
        check(unit(self.gamma), w, "--gamma", || format!("{} must be in [0, 1]", self.gamma))?;
        check(unit(self.epsilon), w, "--epsilon", || format!("{} must be in [0, 1]", self.epsilon))?;
        check(self.q_init.is_finite(), w, "--q-init", || format!("{} is not a finite number", self.q_init))?;
        check(self.max_steps >= 1, w, "--max-steps", || "must be at least 1".into())?;
        check(self.episodes >= 1, w, "--episodes", || "must be at least 1".into())?;
        // The step clock is 32-bit (it keys the RNG): a run must fit in 2^32 steps.
        check((self.episodes as u64) * (self.max_steps as u64) < u32::MAX as u64, w, "--episodes", || {
            format!(
                "{} episodes x {} max steps passes 2^32 steps per agent; lower one of them",
                self.episodes, self.max_steps
            )
        })?;
        validate_schedule(self.epsilon, self.epsilon_schedule, w)?;
        if let Some(a) = self.adaptive_alpha {
            check(a.beta.is_finite() && a.beta > 0.0, w, "--adaptive-alpha", || {
                format!("{} must be a positive number", a.beta)
            })?;
            check(a.min.is_finite() && a.min > 0.0 && a.min <= self.alpha, w, "--alpha-min", || {
                format!("{} must be in (0, --alpha]", a.min)
            })?;
            // recip[t] for t up to max_steps lives in one table (and one GPU binding).
            check(self.max_steps <= MAX_STEPS_ADAPTIVE_ALPHA, w, "--max-steps", || {
                format!(
                    "{} is above {MAX_STEPS_ADAPTIVE_ALPHA}, the most adaptive alpha supports",
                    self.max_steps
                )
            })?;
        }
        if let Some(g) = self.adaptive_gamma {
            check(g.eta.is_finite() && g.eta > 0.0 && g.eta <= 1.0, w, "--adaptive-gamma", || {
                format!("{} must be in (0, 1]", g.eta)
            })?;
            check(
                unit(g.min) && unit(g.max) && g.min <= self.gamma && self.gamma <= g.max,
                w,
                "--gamma-min/--gamma-max",
                || {
                    format!(
                        "[{}, {}] must be a range inside [0, 1] that holds --gamma {}",
                        g.min, g.max, self.gamma
                    )
                },
            )?;
        }
        Ok(())
    }

    /// The device form.
    pub fn params(&self) -> AgentParams {
        let (eps_mode, eps_param, eps_min) = schedule_params(self.epsilon, self.epsilon_schedule);
        let (alpha_beta, alpha_min) = self.adaptive_alpha.map_or((0.0, 0.0), |a| (a.beta, a.min));
        let (gamma_eta, gamma_min, gamma_max) =
            self.adaptive_gamma.map_or((0.0, 0.0, 1.0), |g| (g.eta, g.min, g.max));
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
            seed: self.seed,
            stream: self.stream,
            maze: self.maze,
        }
    }
}

/// Settings shared by a whole batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BatchConfig {
    pub rewards: Rewards,
    pub start: StartMode,
    /// Check the greedy path against the BFS shortest path every this many episodes (0: never).
    pub check_every: u32,
    /// Learning-curve slots per agent.
    pub curve_len: u32,
    /// Episodes recorded one by one before the curve is down-sampled.
    pub curve_full: u32,
}

impl Default for BatchConfig {
    fn default() -> Self {
        Self {
            rewards: Rewards::default(),
            start: StartMode::Fixed,
            check_every: 1,
            curve_len: 512,
            curve_full: 256,
        }
    }
}

/// Largest per-episode step cap with adaptive alpha (its reciprocal table has one entry a step).
pub const MAX_STEPS_ADAPTIVE_ALPHA: u32 = 1 << 24;

/// Bytes one agent needs on the device (or host): Q-table, params, state, learning curve.
pub fn bytes_per_agent(cells: usize, curve_len: u32) -> u64 {
    cells as u64 * 16 + 128 + curve_len as u64 * 8
}

/// The initial state of an agent.
pub fn initial_state(cfg: &AgentConfig, set: &MazeSet, start: StartMode) -> AgentState {
    let desc = &set.descs[cfg.maze as usize];
    AgentState {
        pos: crate::env::episode_start(
            &set.open,
            desc,
            start == StartMode::RandomOpen,
            cfg.seed,
            cfg.stream,
            0,
        ),
        alpha: cfg.alpha,
        gamma: cfg.gamma,
        epsilon: cfg.epsilon,
        prev_ret: -f32::MAX,
        first_goal_step: NEVER,
        conv_episode: NEVER,
        conv_step: NEVER,
        greedy_len: NEVER,
        ..AgentState::default()
    }
}

/// A batch of agents being trained, on either backend.
pub trait QBackend {
    /// Up to `k` steps for every agent that has episodes left.
    fn run(&mut self, k: u32) -> Result<()>;
    /// Agent states (a readback on the GPU).
    fn states(&mut self) -> Result<Vec<AgentState>>;
    /// All Q-tables, `[agents][cells][4]`.
    fn q_tables(&mut self) -> Result<Vec<[f32; 4]>>;
    /// All learning curves, `[agents][curve_len]` of `[steps, return bits]`.
    fn curves(&mut self) -> Result<Vec<[u32; 2]>>;
    fn backend(&self) -> &'static str;
    fn device_name(&self) -> String;
}

/// What a batch's buffers hold, built once on the host and shared by both backends.
#[derive(Clone, Debug)]
pub struct QBatchData {
    pub set: MazeSet,
    pub params: QParams,
    pub agents: Vec<AgentParams>,
    pub recip: Vec<f32>,
    pub state: Vec<AgentState>,
    pub q: Vec<[f32; 4]>,
    pub curve: Vec<[u32; 2]>,
}

impl QBatchData {
    /// Validates every agent and lays out the initial buffers.
    pub fn new(set: MazeSet, configs: &[AgentConfig], batch: &BatchConfig) -> Result<Self> {
        if configs.is_empty() {
            return Err(Error::setting("--agents", "at least one agent is needed"));
        }
        batch.rewards.validate()?;
        if batch.curve_len == 0 {
            return Err(Error::setting("curve_len", "must be at least 1"));
        }
        if batch.start == StartMode::RandomOpen {
            if let Some(m) = set.descs.iter().position(|d| d.n_open == 0) {
                return Err(Error::setting("--random-start", format!("maze {m} has no open non-goal cell")));
            }
        }
        for (i, c) in configs.iter().enumerate() {
            c.validate((configs.len() > 1).then_some(i))?;
            if c.maze as usize >= set.len() {
                return Err(Error::setting(
                    "maze",
                    format!("agent {i} points at maze {}, the set has {}", c.maze, set.len()),
                ));
            }
        }
        let cells = set.descs.iter().map(|d| d.cells).max().unwrap_or(1);
        let max_episodes = configs.iter().map(|c| c.episodes).max().unwrap_or(1);
        let curve_full = batch.curve_full.min(batch.curve_len);
        let rest = (batch.curve_len - curve_full).max(1);
        let curve_stride = max_episodes.saturating_sub(curve_full).div_ceil(rest).max(1);
        // 1/t for adaptive alpha's mean |dQ|, t up to the largest step cap of an agent that adapts
        // alpha; a single unused entry when none does.
        let recip_len = configs
            .iter()
            .filter(|c| c.adaptive_alpha.is_some())
            .map(|c| c.max_steps as u64)
            .max()
            .unwrap_or(0);
        let n = configs.len();
        let bytes = bytes_per_agent(cells as usize, batch.curve_len) * n as u64;
        crate::mem::check_host_memory(
            bytes + recip_len * 4,
            bytes_per_agent(cells as usize, batch.curve_len),
            "agents of this maze",
        )?;
        let recip = std::iter::once(0.0).chain((1..=recip_len).map(|t| (1.0 / t as f64) as f32)).collect();
        let mut q = Vec::new();
        q.try_reserve_exact(n * cells as usize).map_err(|_| too_large_host(bytes))?;
        for c in configs {
            q.extend(std::iter::repeat_n([c.q_init; 4], cells as usize));
        }
        let params = QParams {
            n_agents: n as u32,
            k_steps: 0,
            reward_goal: batch.rewards.goal,
            reward_step: batch.rewards.step,
            reward_wall: batch.rewards.wall,
            mode: if batch.start == StartMode::RandomOpen { crate::env::PARAM_RANDOM_START } else { 0 },
            row_width: 0,
            check_every: batch.check_every,
            curve_len: batch.curve_len,
            curve_full,
            curve_stride,
            cells,
            ..QParams::default()
        };
        Ok(Self {
            params,
            agents: configs.iter().map(|c| c.params()).collect(),
            recip,
            state: configs.iter().map(|c| initial_state(c, &set, batch.start)).collect(),
            q,
            curve: vec![[0, 0]; n * batch.curve_len as usize],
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
pub struct CpuQBatch {
    data: QBatchData,
}

impl CpuQBatch {
    pub fn new(data: QBatchData) -> Self {
        Self { data }
    }
}

impl QBackend for CpuQBatch {
    fn run(&mut self, k: u32) -> Result<()> {
        let d = &mut self.data;
        let params = QParams { k_steps: k, ..d.params };
        crate::cpu::q_learn::q_learn(
            &params,
            &d.set,
            &d.agents,
            &d.recip,
            &mut d.state,
            &mut d.q,
            &mut d.curve,
        );
        Ok(())
    }

    fn states(&mut self) -> Result<Vec<AgentState>> {
        Ok(self.data.state.clone())
    }

    fn q_tables(&mut self) -> Result<Vec<[f32; 4]>> {
        Ok(self.data.q.clone())
    }

    fn curves(&mut self) -> Result<Vec<[u32; 2]>> {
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
pub fn new_q_batch(gpu: Option<&Arc<GpuContext>>, data: QBatchData) -> Result<Box<dyn QBackend>> {
    Ok(match gpu {
        Some(ctx) => Box::new(crate::gpu::q_learn::GpuQBatch::new(ctx.clone(), data)?),
        None => Box::new(CpuQBatch::new(data)),
    })
}
