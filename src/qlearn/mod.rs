//! Tabular Q-learning for thousands of agents at once: a batch of agents on one device
//! ([`QBatch`]), each with its own alpha, gamma, epsilon, schedules, seed, maze and Q-table, so one
//! dispatch trains a whole sweep grid; the training loop and its per-agent results.
//!
//! A batch takes the kernel's own parameter structs ([`AgentParams`] per agent, [`QParams`] for
//! what the batch shares): `crate::settings::QSettings` makes them from the settings users type.
//! The step rules are the kernel's ([`crate::kernels::cpu::common::qlearn`], mirrored by
//! `shaders/common/qlearn.wgsl`).

mod train;

pub use train::{rescaled, restore};

use crate::error::{Error, Result};
use crate::kernels::cpu::common::env::episode_start;
use crate::kernels::layout::{AgentParams, AgentState, QParams, NEVER, PARAM_RANDOM_START};
use crate::kernels::mem::{check_host_memory, par_collect};
use crate::kernels::q_learn::{QLearn, QLearnData};
use crate::kernels::{Device, MazeSet};
use crate::learn::{CurveLayout, Window};
use crate::maze::Rewards;

/// Largest per-episode step cap with adaptive alpha (its reciprocal table has one entry a step).
pub const MAX_STEPS_ADAPTIVE_ALPHA: u32 = 1 << 24;

/// Bytes one agent needs on the device (or host): Q-table, params, state, learning curve.
pub fn bytes_per_agent(cells: usize, curve_len: u32) -> u64 {
    cells as u64 * 16 + 128 + curve_len as u64 * 8
}

/// The initial state of agent `ap` on `set` (`random`: episodes start on random open cells).
pub fn initial_state(ap: &AgentParams, set: &MazeSet, random: bool) -> AgentState {
    let desc = &set.descs[ap.maze as usize];
    AgentState {
        pos: episode_start(&set.open, desc, random, ap.seed, ap.stream, 0),
        alpha: ap.alpha,
        gamma: ap.gamma,
        epsilon: ap.epsilon,
        prev_ret: -f32::MAX,
        first_goal_step: NEVER,
        conv_episode: NEVER,
        conv_step: NEVER,
        greedy_len: NEVER,
        ..AgentState::default()
    }
}

/// The rewards of a batch's parameter block.
pub fn rewards_of(p: &QParams) -> Rewards {
    Rewards { goal: p.reward_goal, step: p.reward_step, wall: p.reward_wall }
}

/// Lays out a batch's initial buffers: agent `i` runs `agents[i]` with every Q-value starting at
/// `q_init[i]`. `shared` holds what the batch shares (rewards, `mode`, `check_every`, `curve_len`,
/// `curve_full`); its derived fields (`n_agents`, `cells`, `curve_stride`) are filled in here.
/// Checks the batch's shape (the settings themselves are validated where they are made).
pub fn batch_data(
    set: MazeSet,
    agents: &[AgentParams],
    q_init: &[f32],
    shared: &QParams,
) -> Result<QLearnData> {
    if agents.is_empty() {
        return Err(Error::setting("agents", "at least one agent is needed"));
    }
    if q_init.len() != agents.len() {
        return Err(Error::invalid("q_init", format!("{} values for {} agents", q_init.len(), agents.len())));
    }
    rewards_of(shared).validate()?;
    if shared.curve_len == 0 {
        return Err(Error::invalid("curve_len", "must be at least 1"));
    }
    let random = shared.mode & PARAM_RANDOM_START != 0;
    if random {
        if let Some(m) = set.descs.iter().position(|d| d.n_open == 0) {
            return Err(Error::setting("random_start", format!("maze {m} has no open non-goal cell")));
        }
    }
    if let Some((i, ap)) = agents.iter().enumerate().find(|(_, ap)| ap.maze as usize >= set.len()) {
        return Err(Error::invalid(
            "maze",
            format!("agent {i} points at maze {}, the set has {}", ap.maze, set.len()),
        ));
    }
    let cells = set.descs.iter().map(|d| d.cells).max().unwrap_or(1);
    let max_episodes = agents.iter().map(|a| a.episodes).max().unwrap_or(1);
    let curve = CurveLayout::new(shared.curve_len, shared.curve_full, max_episodes);
    // 1/t for adaptive alpha's mean |dQ|, t up to the largest step cap of an agent that adapts
    // alpha; a single unused entry when none does.
    let recip_len =
        agents.iter().filter(|a| a.alpha_beta > 0.0).map(|a| a.max_steps as u64).max().unwrap_or(0);
    let n = agents.len();
    let bytes = bytes_per_agent(cells as usize, curve.len) * n as u64;
    check_host_memory(
        bytes + recip_len * 4,
        bytes_per_agent(cells as usize, curve.len),
        "agents of this maze",
    )?;
    let recip = std::iter::once(0.0).chain((1..=recip_len).map(|t| (1.0 / t as f64) as f32)).collect();
    // The tables are the batch's memory: made once at their size, filled in place by every thread
    // (on huge pages where the host allows), and moved, not copied, into the kernel's buffers.
    let rows = cells as usize;
    let q = par_collect(n * rows, |r| [q_init[r / rows]; 4])?;
    let params = QParams {
        n_agents: n as u32,
        k_steps: 0,
        row_width: 0,
        curve_len: curve.len,
        curve_full: curve.full,
        curve_stride: curve.stride,
        cells,
        zero: 0,
        ..*shared
    };
    Ok(QLearnData {
        params,
        agents: agents.to_vec(),
        recip,
        state: agents.iter().map(|a| initial_state(a, &set, random)).collect(),
        q,
        curve: vec![[0, 0]; n * curve.len as usize],
        set,
    })
}

/// Agents being trained on one device.
#[derive(Debug)]
pub struct QBatch {
    kernel: QLearn,
    set: MazeSet,
    /// Every agent's parameters with its whole episode budget.
    agents: Vec<AgentParams>,
    /// The parameters on the device: `agents` with the budgets of the current boundary.
    running: Vec<AgentParams>,
    params: QParams,
    /// Where each agent stood when the last advance began.
    window: Window,
    /// `(steps per agent, seconds)` at the end of each dispatch of the last advance.
    marks: Vec<(u64, f64)>,
}

impl QBatch {
    /// Uploads `data` to `device`.
    pub fn new(device: &Device, data: QLearnData) -> Result<Self> {
        Self::with_chunk_limit(device, data, usize::MAX)
    }

    /// Like [`Self::new`] with at most `max_chunk` agents per GPU chunk (tests cross chunk
    /// boundaries with this; normally the binding limit decides).
    pub fn with_chunk_limit(device: &Device, data: QLearnData, max_chunk: usize) -> Result<Self> {
        let (set, agents, params) = (data.set.clone(), data.agents.clone(), data.params);
        let window = Window::of(data.state.iter().map(|s| (s.episodes, s.clock)));
        Ok(Self {
            kernel: QLearn::new(device, data, max_chunk)?,
            set,
            running: agents.clone(),
            agents,
            params,
            window,
            marks: Vec::new(),
        })
    }

    /// The device.
    pub fn device(&self) -> &Device {
        self.kernel.device()
    }

    /// The batch's parameter block.
    pub fn params(&self) -> &QParams {
        &self.params
    }

    /// Up to `k` steps for every agent that has episodes left.
    pub fn run(&mut self, k: u32) -> Result<()> {
        self.kernel.run(k)
    }

    /// Agent states (a readback on a GPU).
    pub fn states(&self) -> Result<Vec<AgentState>> {
        self.kernel.states()
    }

    /// All Q-tables, `[agents][cells][4]` (`cells` of the batch's largest maze).
    pub fn q_tables(&self) -> Result<Vec<[f32; 4]>> {
        self.kernel.q_tables()
    }

    /// All Q-tables, as [`Self::q_tables`], ending the batch: on the CPU the tables themselves,
    /// moved out rather than copied (so saving them needs no second copy of a large batch).
    pub fn into_q_tables(self) -> Result<Vec<[f32; 4]>> {
        self.kernel.into_q_tables()
    }

    /// All learning curves, `[agents][curve_len]` of `[steps, return bits]`.
    pub fn curves(&self) -> Result<Vec<[u32; 2]>> {
        self.kernel.curves()
    }
}
