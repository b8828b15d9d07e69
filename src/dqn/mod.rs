//! Deep Q-networks, thousands at once: per-agent settings (every width, seed and optimiser setting of
//! a sweep in one batch), the batch's buffers on the CPU or the GPU, and the training loop with its
//! metrics.
//!
//! The network is the paper's (section 3.2): input -> `h` ReLU -> `h` ReLU -> 4 linear Q-values,
//! with `h` per agent (1..=[`HMAX`](crate::kernels::layout::HMAX)). One **iteration** is one training episode, as MATLAB counts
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
//!    SGD `theta -= lr g` or Adam (bias-corrected, `eps` outside the square root, moments below
//!    f32's smallest normal set to 0 on every device, as `crate::fit` does);
//! 5. the target network is copied every `target_every` gradient steps, or moved by `tau` every step.
//!
//! Every `holdout_every`-th transition goes to a small held-out memory instead of the replay: it is
//! never trained on, and the "regression" R^2 of the paper is measured on it ([`metrics`]).
//!
//! Kernel: `shaders/dqn_train.wgsl`; CPU mirror: [`crate::kernels::cpu::dqn_train`]. A batch takes
//! the kernel's own parameter structs ([`DqnAgentParams`] per agent, [`DqnParams`] for what the
//! batch shares): `crate::settings::DqnSettings` makes them from the settings users type.

pub mod metrics;
mod train;
pub mod weights;

pub use train::restore;

use crate::env::encoding::{feature_table, Encoding};
use crate::error::{Error, Result};
use crate::kernels::cpu::common::env::episode_start;
use crate::kernels::cpu::dqn_train::{episode_maze, net_region_len, random_start, NetLayout, REPLAY_WORDS};
use crate::kernels::dqn_train::{DqnTrain, DqnTrainData};
use crate::kernels::layout::{
    DqnAgentParams, DqnAgentState, DqnParams, DRAW_INIT, NEVER, OPT_ADAM, PARAM_ALTERNATE_START,
    PARAM_RANDOM_START,
};
use crate::kernels::mem::{check_host_memory, par_collect, reserve};
use crate::kernels::{Device, MazeSet};
use crate::learn::{CurveLayout, Window};
use crate::maze::{Maze, Rewards};
use crate::rng;

/// Most mazes one agent trains on (the maze slot of a stored transition has 24 bits, as a pool
/// has at most [`crate::maze::MAX_POOL`] mazes).
pub const MAX_TRAIN_MAZES: usize = crate::kernels::layout::ENTRY_CELL as usize + 1;
/// Longest n-step return.
pub const MAX_N_STEP: u32 = 64;

/// A network's initial parameters: Glorot-uniform hidden weights from the counter RNG
/// (`hash(seed, stream, index, DRAW_INIT)`; for one-hot inputs the fan-in is 1, since one input is
/// active), zero hidden biases, and a zero output layer with `q_init` biases: the network starts at
/// `Q = q_init` everywhere, as a Q-table does. (With random output weights, the first thousands
/// of near-zero targets of a sparse-reward maze push every hidden unit below zero before any goal
/// is seen — measured: all ReLUs dead, one Q-vector for all 743 cells — and a dead network never
/// recovers.)
pub fn init_params(l: &NetLayout, encoding: Encoding, seed: u32, stream: u32, q_init: f32) -> Vec<f32> {
    let mut th = vec![0.0f32; l.len];
    let fan_in1 = if encoding == Encoding::OneHot { 1 } else { l.d };
    let layers = [(l.w1, l.b1, fan_in1, l.h), (l.w2, l.b2, l.h, l.h)];
    for (start, end, fan_in, fan_out) in layers {
        let limit = (6.0 / (fan_in + fan_out) as f64).sqrt();
        for (i, w) in th[start..end].iter_mut().enumerate() {
            let u = rng::unit_f32(rng::hash(seed, stream, (start + i) as u32, DRAW_INIT)) as f64;
            *w = ((2.0 * u - 1.0) * limit) as f32;
        }
    }
    th[l.b3..].fill(q_init);
    th
}

/// Bytes one agent needs (host or device): networks, optimiser state, replay, curve, params, state.
pub fn bytes_per_agent(in_dim: u32, ap: &DqnAgentParams, curve_len: u32) -> u64 {
    let copies = if ap.optimizer == OPT_ADAM { 5 } else { 3 };
    NetLayout::new(in_dim, ap.hidden).len as u64 * 4 * copies
        + (ap.capacity as u64 + ap.holdout as u64) * 4 * REPLAY_WORDS as u64
        + curve_len as u64 * 16
        + 240
}

/// The rewards of a batch's parameter block.
pub fn rewards_of(p: &DqnParams) -> Rewards {
    Rewards { goal: p.reward_goal, step: p.reward_step, wall: p.reward_wall }
}

/// Lays out a batch's initial buffers: agent `i` trains `agents[i]` (its `net_offset` and
/// `replay_offset` are filled in here) from a network whose Q-values all start at `q_init[i]`,
/// on the mazes `agents[i].maze ..+ maze_count` of `mazes`. `shared` holds what the batch
/// shares (rewards, `mode`, `encoding`, `check_every`, `curve_len`, `curve_full`,
/// `holdout_every`); its derived fields (`n_agents`, `in_dim`, `cells`, `curve_stride`) are filled
/// in here. Checks the batch's shape (the settings themselves are validated where they are made).
pub fn batch_data(
    mazes: &[Maze],
    agents: &[DqnAgentParams],
    q_init: &[f32],
    shared: &DqnParams,
) -> Result<DqnTrainData> {
    if agents.is_empty() {
        return Err(Error::setting("agents", "at least one agent is needed"));
    }
    if q_init.len() != agents.len() {
        return Err(Error::invalid("q_init", format!("{} values for {} agents", q_init.len(), agents.len())));
    }
    let set = MazeSet::new(mazes)?;
    rewards_of(shared).validate()?;
    if shared.curve_len == 0 {
        return Err(Error::invalid("curve_len", "must be at least 1"));
    }
    if shared.holdout_every < 2 {
        return Err(Error::invalid("holdout_every", "must be at least 2"));
    }
    if shared.mode & (PARAM_RANDOM_START | PARAM_ALTERNATE_START) != 0 {
        if let Some(m) = set.descs.iter().position(|d| d.n_open == 0) {
            return Err(Error::setting(
                "fixed_start",
                format!("maze {m} has no open non-goal cell for random starts"),
            ));
        }
    }
    let encoding = Encoding::from_code(shared.encoding);
    if let Encoding::View(k) = encoding {
        crate::env::encoding::check_view_size(k)?;
        if 2 * k * k > crate::kernels::layout::HMAX {
            return Err(Error::setting("view_size", format!("{k}: more than 64 inputs; use 3 or 5")));
        }
    }
    let cells = set.descs.iter().map(|d| d.cells).max().unwrap_or(1);
    let in_dim = encoding.in_dim(cells);
    for (i, ap) in agents.iter().enumerate() {
        if ap.maze as usize + ap.maze_count as usize > set.len() {
            return Err(Error::invalid(
                "maze",
                format!(
                    "agent {i} trains on mazes {}..{}, the set has {}",
                    ap.maze,
                    ap.maze + ap.maze_count,
                    set.len()
                ),
            ));
        }
    }
    let max_episodes = agents.iter().map(|c| c.episodes).max().unwrap_or(1);
    let curve = CurveLayout::new(shared.curve_len, shared.curve_full, max_episodes);
    let bytes: u64 = agents.iter().map(|c| bytes_per_agent(in_dim, c, curve.len)).sum();
    let largest = agents.iter().map(|c| bytes_per_agent(in_dim, c, curve.len)).max().unwrap_or(1);
    check_host_memory(bytes, largest, "DQN agents of this size")?;
    let params = DqnParams {
        n_agents: agents.len() as u32,
        k_steps: 0,
        row_groups: 0,
        curve_len: curve.len,
        curve_full: curve.full,
        curve_stride: curve.stride,
        in_dim,
        cells,
        zero: 0,
        ..*shared
    };
    let net_len: u64 = agents.iter().map(|ap| net_region_len(&params, ap) as u64).sum();
    let replay_len: u64 =
        agents.iter().map(|c| REPLAY_WORDS as u64 * (c.capacity as u64 + c.holdout as u64)).sum();
    if net_len > u32::MAX as u64 || replay_len > u32::MAX as u64 {
        return Err(Error::TooLarge(format!(
            "the batch's networks ({net_len} floats) or replay ({replay_len} words) pass 2^32 entries; use fewer agents, \
             smaller --buffer or a smaller maze"
        )));
    }
    // Every per-agent buffer is allocated once at its size (on huge pages where the host allows)
    // and moved, not copied, into the kernel: the replay memories zeroed by all threads at once.
    let mut net = reserve(net_len as usize)?;
    let mut out = Vec::with_capacity(agents.len());
    let mut state = Vec::with_capacity(agents.len());
    let mut replay_offset = 0u64;
    for (ap, &q0) in agents.iter().zip(q_init) {
        let l = NetLayout::new(in_dim, ap.hidden);
        let mut ap = *ap;
        ap.net_offset = net.len() as u32;
        ap.replay_offset = replay_offset as u32;
        replay_offset += (ap.capacity + ap.holdout) as u64;
        let th = init_params(&l, encoding, ap.seed, ap.stream, q0);
        net.extend_from_slice(&th);
        net.extend_from_slice(&th);
        let extra = net_region_len(&params, &ap) - 2 * l.len;
        net.extend(std::iter::repeat_n(0.0, extra));
        let maze0 = episode_maze(params.mode, &ap, 0);
        let desc = &set.descs[maze0 as usize];
        state.push(DqnAgentState {
            pos: episode_start(
                &set.open,
                desc,
                random_start(params.mode, 0, ap.fixed_from),
                ap.seed,
                ap.stream,
                0,
            ),
            epsilon: ap.epsilon,
            prev_ret: -f32::MAX,
            beta1_t: 1.0,
            beta2_t: 1.0,
            maze_cur: maze0,
            first_goal_step: NEVER,
            conv_episode: NEVER,
            conv_step: NEVER,
            greedy_len: NEVER,
            ..DqnAgentState::default()
        });
        out.push(ap);
    }
    let replay = par_collect(replay_len as usize, |_| 0u32)?;
    Ok(DqnTrainData {
        feat: feature_table(mazes, encoding, cells),
        params,
        curve: vec![[0; 4]; agents.len() * curve.len as usize],
        agents: out,
        state,
        net,
        replay,
        set,
    })
}

/// DQN agents being trained on one device, with what the metrics need of their layout.
#[derive(Debug)]
pub struct DqnBatch {
    kernel: DqnTrain,
    /// The batch's mazes, parameters, features and agents (offsets filled in, whole budgets).
    layout: BatchShape,
    /// The parameters on the device: the agents with the budgets of the current boundary.
    running: Vec<DqnAgentParams>,
    /// Where each network stood when the last advance began.
    window: Window,
    /// `(steps per network, seconds)` at the end of each dispatch of the last advance.
    marks: Vec<(u64, f64)>,
    /// The exploration rate of the policy scored on the evaluation mazes (0: greedy).
    eval_epsilon: f32,
}

/// What a [`DqnBatch`] keeps on the host of the data it was built from: enough to read its buffers.
#[derive(Clone, Debug)]
pub struct BatchShape {
    /// The batch's mazes.
    pub set: MazeSet,
    /// The batch's parameter block.
    pub params: DqnParams,
    /// The feature table of dense encodings.
    pub feat: Vec<f32>,
    /// Every agent's parameters, with its regions' offsets.
    pub agents: Vec<DqnAgentParams>,
}

impl DqnBatch {
    /// Uploads `data` to `device`.
    pub fn new(device: &Device, data: DqnTrainData) -> Result<Self> {
        Self::with_chunk_limit(device, data, usize::MAX)
    }

    /// Like [`Self::new`] with at most `max_chunk` agents per GPU chunk (tests cross chunk
    /// boundaries with this; normally the binding limits decide).
    pub fn with_chunk_limit(device: &Device, data: DqnTrainData, max_chunk: usize) -> Result<Self> {
        let layout = BatchShape {
            set: data.set.clone(),
            params: data.params,
            feat: data.feat.clone(),
            agents: data.agents.clone(),
        };
        let window = Window::of(data.state.iter().map(|s| (s.episodes, s.clock)));
        Ok(Self {
            kernel: DqnTrain::new(device, data, max_chunk)?,
            running: layout.agents.clone(),
            layout,
            window,
            marks: Vec::new(),
            eval_epsilon: 0.0,
        })
    }

    /// Scores the evaluation mazes with an epsilon-greedy policy of this `epsilon` (0, the
    /// default: greedy); see [`metrics::EvalSet::score`].
    pub fn set_eval_epsilon(&mut self, epsilon: f32) {
        self.eval_epsilon = epsilon;
    }

    /// The device.
    pub fn device(&self) -> &Device {
        self.kernel.device()
    }

    /// The batch's layout: mazes, parameters, features, agents.
    pub fn layout(&self) -> &BatchShape {
        &self.layout
    }

    /// Up to `k` environment steps for every agent that has episodes left.
    pub fn run(&mut self, k: u32) -> Result<()> {
        self.kernel.run(k)
    }

    /// Agent states (a readback on a GPU).
    pub fn states(&self) -> Result<Vec<DqnAgentState>> {
        self.kernel.states()
    }

    /// The whole network buffer (regions at each agent's `net_offset`).
    pub fn nets(&self) -> Result<Vec<f32>> {
        self.kernel.nets().map(|n| n.into_owned())
    }

    /// The whole replay buffer (regions at each agent's `replay_offset`, in transitions).
    pub fn replay(&self) -> Result<Vec<u32>> {
        self.kernel.replay().map(|r| r.into_owned())
    }

    /// All learning curves, `[agents][curve_len]` of `[steps, return bits, loss-sum bits, updates]`.
    pub fn curves(&self) -> Result<Vec<[u32; 4]>> {
        self.kernel.curves()
    }

    /// Seconds each agent's own computation took, where agents are timed one by one (the CPU).
    pub fn agent_seconds(&self) -> Option<Vec<f64>> {
        self.kernel.agent_seconds()
    }

    /// Q-values of every cell of maze `maze` of the batch under each agent's online network,
    /// `[agents][cells][4]` (walls included, as the networks see them): the `--save-q` layout.
    pub fn q_values(&self, maze: u32) -> Result<Vec<[f32; 4]>> {
        let nets = self.kernel.nets()?;
        let d = &self.layout;
        let cells = d.set.descs[maze as usize].cells;
        let mut out = Vec::with_capacity(d.agents.len() * cells as usize);
        for ap in &d.agents {
            let l = NetLayout::new(d.params.in_dim, ap.hidden);
            let th = &nets[ap.net_offset as usize..][..l.len];
            out.extend(metrics::q_values(th, &l, &d.params, &d.feat, maze, cells));
        }
        Ok(out)
    }
}
