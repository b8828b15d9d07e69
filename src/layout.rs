//! Every `#[repr(C)]` plain-old-data struct that crosses to the GPU, with its size pinned.
//! u32/f32 scalars only (no vec3 in storage, no implicit padding).
// SYNC: shaders/common/layout.wgsl

use bytemuck::{Pod, Zeroable};

/// One maze of a [`crate::env::MazeSet`]: where its tables start in the shared buffers.
// SYNC: shaders/common/layout.wgsl (struct MazeDesc)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct MazeDesc {
    /// Offset of this maze's transition table (cells * 4 entries) in the shared table buffer.
    pub trans_offset: u32,
    /// Offset of this maze's list of start candidates (passable, non-goal cells).
    pub open_offset: u32,
    /// Number of start candidates.
    pub n_open: u32,
    /// The start cell (row-major index).
    pub start: u32,
    pub cells: u32,
    pub width: u32,
    pub height: u32,
    /// BFS steps from the start to the nearest goal; `u32::MAX` when no goal is reachable.
    pub shortest: u32,
}
const _: () = assert!(std::mem::size_of::<MazeDesc>() == 32);

/// Uniform parameters of one `env_step` dispatch.
// SYNC: shaders/common/layout.wgsl (struct EnvParams)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct EnvParams {
    /// Environments in this batch.
    pub n_envs: u32,
    /// Steps each environment takes in this dispatch.
    pub k_steps: u32,
    pub seed: u32,
    /// The per-episode step cap (truncation).
    pub max_steps: u32,
    pub reward_goal: f32,
    pub reward_step: f32,
    pub reward_wall: f32,
    /// [`crate::env::PARAM_RANDOM_START`] | [`crate::env::PARAM_SAME_STEP`] | [`crate::env::PARAM_SUPPLIED_ACTIONS`].
    pub mode: u32,
    /// Added to the environment index to form its RNG stream (so a batch split in chunks draws
    /// the same numbers as the whole).
    pub stream_offset: u32,
    /// Invocations per row of a 2-D dispatch (`workgroups_x * 64`).
    pub row_width: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}
const _: () = assert!(std::mem::size_of::<EnvParams>() == 48);

/// Uniform parameters of one `q_learn` dispatch (settings shared by the whole batch).
// SYNC: shaders/common/layout.wgsl (struct QParams)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct QParams {
    /// Agents in this dispatch.
    pub n_agents: u32,
    /// Steps each agent takes in this dispatch (fewer once its episode budget is spent).
    pub k_steps: u32,
    pub reward_goal: f32,
    pub reward_step: f32,
    pub reward_wall: f32,
    /// [`crate::env::PARAM_RANDOM_START`] only.
    pub mode: u32,
    /// Invocations per row of a 2-D dispatch.
    pub row_width: u32,
    /// Greedy-path convergence check every this many episodes.
    pub check_every: u32,
    /// Learning-curve slots per agent.
    pub curve_len: u32,
    /// Episodes recorded one by one before the curve thins out.
    pub curve_full: u32,
    /// After `curve_full`, every `curve_stride`-th episode is recorded.
    pub curve_stride: u32,
    /// Cells of the largest maze (the stride of one agent's Q-table, in vec4s).
    pub cells: u32,
    /// Always 0: the contraction barrier of `mulb` (see [`crate::qlearn::rules`]). A value the
    /// shader compiler cannot know stops it from fusing a product into the following add.
    pub zero: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}
const _: () = assert!(std::mem::size_of::<QParams>() == 64);

/// One agent's settings.
// SYNC: shaders/common/layout.wgsl (struct AgentParams)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct AgentParams {
    /// Initial learning rate.
    pub alpha: f32,
    /// Initial discount.
    pub gamma: f32,
    /// Initial exploration rate.
    pub epsilon: f32,
    /// Adaptive alpha: `alpha *= exp(-alpha_beta * mean|dQ|)` per episode; 0 = fixed.
    pub alpha_beta: f32,
    pub alpha_min: f32,
    /// Adaptive gamma step; 0 = fixed.
    pub gamma_eta: f32,
    pub gamma_min: f32,
    pub gamma_max: f32,
    /// `EPS_*` in [`crate::qlearn::rules`].
    pub eps_mode: u32,
    /// Multiplicative decay: the factor `1 - decay`; linear: the drop per step; adaptive: the rate.
    pub eps_param: f32,
    pub eps_min: f32,
    /// Per-episode step cap.
    pub max_steps: u32,
    /// Episode budget; the agent stops after this many episodes.
    pub episodes: u32,
    pub seed: u32,
    /// RNG stream (the agent's id in its run or sweep).
    pub stream: u32,
    /// Index of the agent's maze in the batch's maze set.
    pub maze: u32,
}
const _: () = assert!(std::mem::size_of::<AgentParams>() == 64);

/// One agent's running state and results.
// SYNC: shaders/common/layout.wgsl (struct AgentState)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct AgentState {
    pub pos: u32,
    /// Steps in the current episode.
    pub t: u32,
    /// Steps since the start of training: the RNG counter.
    pub clock: u32,
    /// Episodes completed.
    pub episodes: u32,
    /// Episodes that reached a goal.
    pub goals: u32,
    /// 1 once the episode budget is spent.
    pub done: u32,
    pub ret: f32,
    /// Return of the last completed episode (`-f32::MAX` before the first).
    pub prev_ret: f32,
    /// Current alpha, gamma and epsilon.
    pub alpha: f32,
    pub gamma: f32,
    pub epsilon: f32,
    /// Sum of |dQ| over the current episode.
    pub dq_sum: f32,
    /// Clock at the first goal (`u32::MAX`: none yet).
    pub first_goal_step: u32,
    /// Episode count and clock when the greedy path first equalled the BFS shortest path.
    pub conv_episode: u32,
    pub conv_step: u32,
    /// Greedy path length from the start at the last check (`u32::MAX`: it does not reach a goal).
    pub greedy_len: u32,
}
const _: () = assert!(std::mem::size_of::<AgentState>() == 64);

/// Uniform parameters of one `dqn_train` dispatch (settings shared by the whole batch).
// SYNC: shaders/common/layout.wgsl (struct DqnParams)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct DqnParams {
    /// Agents in this dispatch.
    pub n_agents: u32,
    /// Environment steps each agent takes in this dispatch (fewer once its budget is spent).
    pub k_steps: u32,
    pub reward_goal: f32,
    pub reward_step: f32,
    pub reward_wall: f32,
    /// [`crate::env::PARAM_RANDOM_START`] only.
    pub mode: u32,
    /// Workgroups per row of a 2-D dispatch (one workgroup per agent).
    pub row_groups: u32,
    /// Greedy-path convergence check every this many episodes (0: never).
    pub check_every: u32,
    pub curve_len: u32,
    pub curve_full: u32,
    pub curve_stride: u32,
    /// `ENC_*` in [`crate::dqn`].
    pub encoding: u32,
    /// Input width: cells of the largest maze (one-hot) or features per cell.
    pub in_dim: u32,
    /// Cells of the largest maze: the stride of one maze's rows in the feature table.
    pub cells: u32,
    /// Every `holdout_every`-th transition goes to the held-out memory instead of the replay.
    pub holdout_every: u32,
    /// Always 0: the contraction barrier of `mulb` (see [`crate::qlearn::rules`]).
    pub zero: u32,
}
const _: () = assert!(std::mem::size_of::<DqnParams>() == 64);

/// One DQN agent's settings and where its buffers start.
// SYNC: shaders/common/layout.wgsl (struct DqnAgentParams)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct DqnAgentParams {
    /// Neurons in each of the two hidden layers.
    pub hidden: u32,
    /// Minibatch size.
    pub batch: u32,
    /// Replay capacity (transitions).
    pub capacity: u32,
    /// Held-out memory capacity (transitions).
    pub holdout: u32,
    /// Transitions stored before the first gradient step.
    pub learn_start: u32,
    /// A gradient step every this many environment steps.
    pub train_every: u32,
    /// Hard target update every this many gradient steps; 0 = soft updates with `tau`.
    pub target_every: u32,
    pub tau: f32,
    pub gamma: f32,
    pub epsilon: f32,
    pub eps_mode: u32,
    pub eps_param: f32,
    pub eps_min: f32,
    pub lr: f32,
    /// `OPT_*` in [`crate::dqn`].
    pub optimizer: u32,
    pub beta1: f32,
    pub beta2: f32,
    pub adam_eps: f32,
    /// `LOSS_*` in [`crate::dqn`].
    pub loss: u32,
    pub huber_delta: f32,
    /// Element-wise gradient clip (0: none).
    pub grad_clip: f32,
    /// L2 weight decay (added to the gradient).
    pub weight_decay: f32,
    /// `FLAG_*` bits in [`crate::dqn`]: double DQN targets, stop training once converged.
    pub flags: u32,
    /// `1 / batch`, computed on the host.
    pub inv_batch: f32,
    pub max_steps: u32,
    pub episodes: u32,
    pub seed: u32,
    pub stream: u32,
    /// First maze of the agent's training set in the batch's maze set, and how many it cycles
    /// through (episode `e` runs on maze `maze + e % maze_count`).
    pub maze: u32,
    pub maze_count: u32,
    /// Offset (in f32s) of the agent's network region: online, target, gradient, then Adam's m and v.
    pub net_offset: u32,
    /// Offset (in transitions of [`crate::dqn::REPLAY_WORDS`] words) of the agent's replay region:
    /// `capacity` then `holdout` transitions.
    pub replay_offset: u32,
    /// Steps of reward summed before bootstrapping (n-step targets; 1 = the classic DQN target).
    pub n_step: u32,
    /// Gradient steps at each training step.
    pub updates_per_step: u32,
    /// Learning-rate floor and the drop per gradient step (host-computed): the rate in use is
    /// `max(lr_min, lr - lr_slope * updates)`.
    pub lr_min: f32,
    pub lr_slope: f32,
    /// Episodes from this one on start on the maze's start cell, whatever the batch's start mode
    /// (`NEVER`: none); the host computes it from [`crate::dqn::DqnConfig::fixed_tail`].
    pub fixed_from: u32,
}
const _: () = assert!(std::mem::size_of::<DqnAgentParams>() == 148);

/// One DQN agent's running state and results.
// SYNC: shaders/common/layout.wgsl (struct DqnAgentState)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct DqnAgentState {
    pub pos: u32,
    /// Steps in the current episode.
    pub t: u32,
    /// Environment steps since the start of training: the RNG counter of acting.
    pub clock: u32,
    pub episodes: u32,
    pub goals: u32,
    /// 1 once the episode budget is spent.
    pub done: u32,
    pub ret: f32,
    /// Return of the last completed episode (`-f32::MAX` before the first).
    pub prev_ret: f32,
    pub epsilon: f32,
    /// Transitions written to the replay memory, and to the held-out memory.
    pub stored: u32,
    pub held: u32,
    /// Gradient steps taken: the RNG counter of minibatch sampling.
    pub updates: u32,
    /// Sum of minibatch losses and gradient steps in the current episode.
    pub loss_sum: f32,
    pub ep_updates: u32,
    /// beta1^updates and beta2^updates (Adam's bias correction).
    pub beta1_t: f32,
    pub beta2_t: f32,
    /// The maze of the current episode.
    pub maze_cur: u32,
    pub first_goal_step: u32,
    pub conv_episode: u32,
    pub conv_step: u32,
    /// Greedy path length at the last check (`u32::MAX`: it does not reach a goal).
    pub greedy_len: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}
const _: () = assert!(std::mem::size_of::<DqnAgentState>() == 96);
