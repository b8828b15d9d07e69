//! Everything that crosses to the GPU: every `#[repr(C)]` plain-old-data struct (u32/f32 scalars
//! only, no vec3 in storage, no implicit padding, size pinned) and every device constant and code
//! (transition-table bits, step flags, mode bits, schedule and optimiser codes, RNG draw slots).
//!
//! Both are declared only here: [`wgsl_constants`] and [`wgsl_structs`] write them as WGSL, and
//! every kernel's source starts with those blocks ([`Kernel::source`](super::table::Kernel::source));
//! naga reads them back in the tests (constant values, struct offsets and sizes).

use bytemuck::{Pod, Zeroable};

/// Declares device constants (each a `pub const NAME: u32`) and [`DEVICE_CONSTANTS`], the table of
/// all of them, which [`wgsl_constants`] writes as WGSL for the kernels.
macro_rules! device_consts {
    ($($(#[$doc:meta])* $name:ident = $value:expr;)*) => {
        $($(#[$doc])* pub const $name: u32 = $value;)*
        /// Every device constant by its WGSL name, with its value.
        pub const DEVICE_CONSTANTS: &[(&str, u32)] = &[$((stringify!($name), $name)),*];

        /// Every device constant as a WGSL declaration (`const ENTRY_CELL: u32 = 16777215u;`),
        /// the block [`Kernel::source`](super::table::Kernel::source) puts first in every kernel.
        pub fn wgsl_constants() -> String {
            DEVICE_CONSTANTS.iter().map(|(name, value)| format!("const {name}: u32 = {value}u;\n")).collect()
        }
    };
}

device_consts! {
    // -- Transition-table entries (`cell * 4 + action` of a maze's table).
    /// Landing cell bits of a transition entry.
    ENTRY_CELL = 0x00ff_ffff;
    /// Set when the landing cell is a goal.
    ENTRY_GOAL = 1 << 31;
    /// Set when the move bumps (wall or grid edge) and the agent stays.
    ENTRY_BUMP = 1 << 30;
    /// In a stored DQN transition: the episode ended here by truncation (the next stored
    /// transition starts a new episode). Bit 29 is free in transition-table entries.
    ENTRY_LAST = 1 << 29;

    // -- Env step flags (the `flags` field of the env state).
    /// The last step reached a goal.
    FLAG_TERMINATED = 1;
    /// The last step hit the per-episode step cap without reaching a goal.
    FLAG_TRUNCATED = 2;
    /// The last step bumped into a wall or the grid edge.
    FLAG_BUMPED = 4;
    /// Next-step auto-reset: the next step resets instead of moving.
    FLAG_NEEDS_RESET = 8;

    // -- `mode` bits of the per-dispatch parameters.
    /// Random start cells.
    PARAM_RANDOM_START = 1;
    /// Same-step auto-reset (else next-step).
    PARAM_SAME_STEP = 2;
    /// Actions come from a supplied buffer (else from the RNG).
    PARAM_SUPPLIED_ACTIONS = 4;
    /// DQN: odd episodes start on a random open cell, even ones on the start cell.
    PARAM_ALTERNATE_START = 8;
    /// env_step: every environment draws with its own seed (`env_seed[i]`) on stream 0, as a batch
    /// of one would, instead of the shared seed on stream `stream_offset + i`.
    PARAM_ENV_SEEDS = 16;
    /// env_step: the environments run on a pool of mazes, each episode's maze drawn from the
    /// first `EnvParams::pool` mazes of the set (`below(hash(seed, stream, episode, DRAW_MAZE), pool)`).
    /// DQN: each episode's maze is drawn so from the agent's training set (its `maze_count` mazes
    /// from `maze`, with the agent's seed and stream) instead of taking them in turn.
    PARAM_POOL = 32;

    // -- Env state, structure of arrays in one u32 buffer: field `f` of env `i` at `f * n + i`.
    /// Current cell.
    FIELD_POS = 0;
    /// Steps in the current episode.
    FIELD_T = 1;
    /// Steps since reset: the counter of random action draws.
    FIELD_CLOCK = 2;
    /// Episodes ended.
    FIELD_EPISODES = 3;
    /// Episodes that reached a goal.
    FIELD_GOALS = 4;
    /// `FLAG_*` bits of the last step.
    FIELD_FLAGS = 5;
    /// Return of the current episode (f32 bits).
    FIELD_RET = 6;
    /// Return of the last ended episode (f32 bits).
    FIELD_LAST_RET = 7;
    /// Reward of the last step (f32 bits).
    FIELD_REWARD = 8;
    /// The maze of the current episode (an index into the batch's maze set).
    FIELD_MAZE = 9;
    /// Fields of the env state.
    N_FIELDS = 10;

    // -- Epsilon schedules (`eps_mode` of the agent parameters).
    /// Constant epsilon.
    EPS_FIXED = 0;
    /// Pure greedy: the paper's "without epsilon-greedy".
    EPS_NONE = 1;
    /// `epsilon <- max(eps_min, epsilon * eps_param)` every step (`eps_param = 1 - decay`).
    EPS_DECAY = 2;
    /// `epsilon <- max(eps_min, epsilon_0 - eps_param * clock)` (`eps_param` = drop per step).
    EPS_LINEAR = 3;
    /// Per episode: lowered by the factor `1 - eps_param` when the return rose, raised back toward
    /// `epsilon_0` by the fraction `eps_param` of the gap otherwise; within `[eps_min, epsilon_0]`.
    EPS_ADAPTIVE = 4;

    /// "Not yet" for step and episode markers, and "no path" for greedy path lengths.
    NEVER = u32::MAX;

    // -- DQN codes.
    /// Widest hidden layer: the GPU's workgroup size, one thread per neuron.
    HMAX = 64;
    /// Words per stored transition: `cell | action << 24`; the maze slot (the maze's place in the
    /// agent's training set, up to [`ENTRY_CELL`]) with the move's [`ENTRY_GOAL`] / [`ENTRY_BUMP`]
    /// flags and [`ENTRY_LAST`] when the episode was truncated there (the next cell is not stored:
    /// it is the transition table's entry of the cell, action and maze); and the agent's step
    /// clock (n-step returns follow a transition only into the next clock's).
    REPLAY_WORDS = 3;
    /// State encoding: one input per cell.
    ENC_ONEHOT = 0;
    /// State encoding: normalised (row, col).
    ENC_COORDS = 1;
    /// State encoding: walls around, position, offset to the nearest goal.
    ENC_SENSORS = 2;
    /// State encoding: the agent-centred `k x k x 2` view (walls, goal; outside reads as wall),
    /// flattened; the code is `ENC_VIEW | k << 8`.
    ENC_VIEW = 3;
    /// Optimiser: plain SGD.
    OPT_SGD = 0;
    /// Optimiser: Adam.
    OPT_ADAM = 1;
    /// Loss: mean squared error.
    LOSS_MSE = 0;
    /// Loss: Huber.
    LOSS_HUBER = 1;
    /// `DqnAgentParams::flags`: double DQN targets.
    FLAG_DOUBLE_Q = 1;
    /// `DqnAgentParams::flags`: end training at the first check whose greedy path is a shortest
    /// path (early stopping; the network is kept as it was at that check).
    FLAG_STOP_CONVERGED = 2;
    /// Invocations of a `dqn_train` workgroup (one network each): the threads its phases share
    /// out their items among (the kernel table's `WORKGROUP`).
    DQN_THREADS = 64;
    /// Floats of each of `dqn_train`'s three per-pass arrays in workgroup memory (layer-1 and
    /// layer-2 activations, the backward pass's `dz2`; `DQN_ROWS / 4` vec4s of four passes each): a
    /// gradient step runs its forward passes in chunks of at most `DQN_ROWS / h` (30 KiB of
    /// workgroup memory in all).
    DQN_ROWS = 2048;
    /// Forward passes a gradient step may make: its samples, the target network's bootstrap
    /// states and, for double DQN, the online network's (3 * `MAX_BATCH`).
    DQN_PASSES = 192;
    /// A pass input's bit in `dqn_train`: the pass runs on the target network.
    PASS_TARGET = 0x8000_0000;

    // -- RNG draw slots used on the device (the names live in `crate::rng::draw`).
    /// Random actions of the environment stepper.
    DRAW_ACTION = crate::rng::draw::ACTION;
    /// Random episode starts.
    DRAW_START = crate::rng::draw::START;
    /// The explore-or-exploit coin.
    DRAW_EXPLORE = crate::rng::draw::EXPLORE;
    /// Tie-breaking among equal Q-values.
    DRAW_TIE = crate::rng::draw::TIE;
    /// DQN weight initialisation.
    DRAW_INIT = crate::rng::draw::INIT;
    /// DQN minibatch sampling (`DRAW_SAMPLE + i` for the `i`-th sample).
    DRAW_SAMPLE = crate::rng::draw::SAMPLE;
    /// The maze of an episode drawn from a pool.
    DRAW_MAZE = crate::rng::draw::MAZE;
}

/// Largest minibatch.
pub const MAX_BATCH: u32 = HMAX;
const _: () = assert!(DQN_PASSES == 3 * MAX_BATCH);

/// Declares the structs that cross to the GPU (each `#[repr(C)]`, fields `u32` or `f32` only) and
/// [`STRUCTS`], each struct's WGSL name, size and fields with their Rust offsets, from which
/// [`wgsl_structs`] writes them as WGSL for the kernels (naga checks the offsets agree).
macro_rules! gpu_structs {
    ($($(#[$meta:meta])* pub struct $name:ident { $($(#[$fmeta:meta])* pub $field:ident: $ty:ident,)* })*) => {
        $($(#[$meta])* pub struct $name { $($(#[$fmeta])* pub $field: $ty,)* })*

        /// Every struct that crosses to the GPU: its name, its size in bytes and its fields in order
        /// (name, WGSL type, offset in bytes).
        pub const STRUCTS: &[(&str, usize, &[(&str, &str, usize)])] = &[$((
            stringify!($name),
            std::mem::size_of::<$name>(),
            &[$((stringify!($field), stringify!($ty), std::mem::offset_of!($name, $field))),*],
        )),*];

        // Fields are `u32` or `f32`: the same type names in WGSL, 4 bytes each, no padding.
        const _: () = {
            trait Scalar {}
            impl Scalar for u32 {}
            impl Scalar for f32 {}
            const fn scalar<T: Scalar>() {}
            $($(scalar::<$ty>();)*)*
        };
    };
}

/// Every struct of [`STRUCTS`] as a WGSL declaration, the block
/// [`Kernel::source`](super::table::Kernel::source) puts after the constants in every kernel.
pub fn wgsl_structs() -> String {
    let mut out = String::new();
    for (name, _, fields) in STRUCTS {
        out.push_str(&format!("struct {name} {{\n"));
        for (field, ty, _) in *fields {
            out.push_str(&format!("    {field}: {ty},\n"));
        }
        out.push_str("}\n\n");
    }
    out
}

gpu_structs! {
    /// One maze of a [`super::MazeSet`]: where its tables start in the shared buffers.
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
        /// Cells of this maze (`width * height`); its transition table has `cells * 4` entries.
        pub cells: u32,
        /// Columns of the grid (a cell's index is `row * width + col`).
        pub width: u32,
        /// Rows of the grid.
        pub height: u32,
        /// BFS steps from the start to the nearest goal; `u32::MAX` when no goal is reachable.
        pub shortest: u32,
    }

    /// Uniform parameters of one `env_step` dispatch.
    #[repr(C)]
    #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
    pub struct EnvParams {
        /// Environments in this batch.
        pub n_envs: u32,
        /// Steps each environment takes in this dispatch.
        pub k_steps: u32,
        /// RNG seed of the batch: the first word of every draw (`rng_hash(seed, stream, counter, draw)`).
        pub seed: u32,
        /// The per-episode step cap (truncation).
        pub max_steps: u32,
        /// Reward of a step that lands on a goal.
        pub reward_goal: f32,
        /// Reward of any other step that moves.
        pub reward_step: f32,
        /// Reward of a step that bumps into a wall or the grid edge (the agent stays).
        pub reward_wall: f32,
        /// [`PARAM_RANDOM_START`] | [`PARAM_SAME_STEP`] | [`PARAM_SUPPLIED_ACTIONS`] | [`PARAM_ENV_SEEDS`]
        /// | [`PARAM_POOL`].
        pub mode: u32,
        /// Added to the environment index to form its RNG stream (so a batch split in chunks draws
        /// the same numbers as the whole).
        pub stream_offset: u32,
        /// Invocations per row of a 2-D dispatch (`workgroups_x * 64`).
        pub row_width: u32,
        /// Under [`PARAM_POOL`]: each episode's maze is one of the set's first `pool` mazes.
        pub pool: u32,
        /// Padding to a 16-byte multiple (uniform layout); always 0.
        pub _pad1: u32,
    }

    /// Uniform parameters of one `q_learn` dispatch (settings shared by the whole batch).
    #[repr(C)]
    #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
    pub struct QParams {
        /// Agents in this dispatch.
        pub n_agents: u32,
        /// Steps each agent takes in this dispatch (fewer once its episode budget is spent).
        pub k_steps: u32,
        /// Reward of a step that lands on a goal.
        pub reward_goal: f32,
        /// Reward of any other step that moves.
        pub reward_step: f32,
        /// Reward of a step that bumps into a wall or the grid edge (the agent stays).
        pub reward_wall: f32,
        /// [`PARAM_RANDOM_START`] only.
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
        /// Always 0: the contraction barrier of `mulb` (see [`super::cpu::common::policy::mulb`]). A value the
        /// shader compiler cannot know stops it from fusing a product into the following add.
        pub zero: u32,
        /// Padding to a 16-byte multiple (uniform layout); always 0.
        pub _pad0: u32,
        /// Padding; always 0.
        pub _pad1: u32,
        /// Padding; always 0.
        pub _pad2: u32,
    }

    /// One agent's settings.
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
        /// Floor of the adaptive learning rate (alpha stays within `[alpha_min, 1]`).
        pub alpha_min: f32,
        /// Adaptive gamma step; 0 = fixed.
        pub gamma_eta: f32,
        /// Floor of the adaptive discount.
        pub gamma_min: f32,
        /// Ceiling of the adaptive discount.
        pub gamma_max: f32,
        /// `EPS_*`.
        pub eps_mode: u32,
        /// Multiplicative decay: the factor `1 - decay`; linear: the drop per step; adaptive: the rate.
        pub eps_param: f32,
        /// Floor of the decaying and adaptive epsilon schedules.
        pub eps_min: f32,
        /// Per-episode step cap.
        pub max_steps: u32,
        /// Episode budget; the agent stops after this many episodes.
        pub episodes: u32,
        /// RNG seed: the first word of every draw of this agent (`rng_hash(seed, stream, counter, draw)`).
        pub seed: u32,
        /// RNG stream (the agent's id in its run or sweep).
        pub stream: u32,
        /// Index of the agent's maze in the batch's maze set.
        pub maze: u32,
    }

    /// One agent's running state and results.
    #[repr(C)]
    #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
    pub struct AgentState {
        /// Current cell (row-major index into the agent's maze).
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
        /// Return of the current episode so far (sum of rewards, undiscounted).
        pub ret: f32,
        /// Return of the last completed episode (`-f32::MAX` before the first).
        pub prev_ret: f32,
        /// Current learning rate (changes only with adaptive alpha).
        pub alpha: f32,
        /// Current discount (changes only with adaptive gamma).
        pub gamma: f32,
        /// Current exploration rate (follows the agent's `eps_mode` schedule).
        pub epsilon: f32,
        /// Sum of |dQ| over the current episode.
        pub dq_sum: f32,
        /// Clock at the first goal (`u32::MAX`: none yet).
        pub first_goal_step: u32,
        /// Episode count when the greedy path first equalled the BFS shortest path (`u32::MAX`: not yet).
        pub conv_episode: u32,
        /// Clock at that check (`u32::MAX` with `conv_episode` until the greedy path converges).
        pub conv_step: u32,
        /// Greedy path length from the start at the last check (`u32::MAX`: it does not reach a goal).
        pub greedy_len: u32,
    }

    /// Uniform parameters of one `dqn_train` dispatch (settings shared by the whole batch).
    #[repr(C)]
    #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
    pub struct DqnParams {
        /// Agents in this dispatch.
        pub n_agents: u32,
        /// Environment steps each agent takes in this dispatch (fewer once its budget is spent).
        pub k_steps: u32,
        /// Reward of a step that lands on a goal.
        pub reward_goal: f32,
        /// Reward of any other step that moves.
        pub reward_step: f32,
        /// Reward of a step that bumps into a wall or the grid edge (the agent stays).
        pub reward_wall: f32,
        /// [`PARAM_RANDOM_START`] | [`PARAM_ALTERNATE_START`] | [`PARAM_POOL`].
        pub mode: u32,
        /// Workgroups per row of a 2-D dispatch (one workgroup per agent).
        pub row_groups: u32,
        /// Greedy-path convergence check every this many episodes (0: never).
        pub check_every: u32,
        /// Learning-curve slots per agent.
        pub curve_len: u32,
        /// Episodes recorded one by one before the curve thins out.
        pub curve_full: u32,
        /// After `curve_full`, every `curve_stride`-th episode is recorded.
        pub curve_stride: u32,
        /// `ENC_*`.
        pub encoding: u32,
        /// Input width: cells of the largest maze (one-hot) or features per cell.
        pub in_dim: u32,
        /// Cells of the largest maze: the stride of one maze's rows in the feature table.
        pub cells: u32,
        /// Every `holdout_every`-th transition goes to the held-out memory instead of the replay.
        pub holdout_every: u32,
        /// Always 0: the contraction barrier of `mulb` (see [`super::cpu::common::policy::mulb`]).
        pub zero: u32,
    }

    /// One DQN agent's settings and where its buffers start.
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
        /// Soft target update rate: `target += tau * (online - target)` after each gradient step when
        /// `target_every` is 0.
        pub tau: f32,
        /// Discount of the TD target.
        pub gamma: f32,
        /// Initial exploration rate.
        pub epsilon: f32,
        /// Epsilon schedule: one of the `EPS_*` codes.
        pub eps_mode: u32,
        /// Schedule parameter: multiplicative decay: the factor `1 - decay`; linear: the drop per step; adaptive:
        /// the rate.
        pub eps_param: f32,
        /// Floor of the decaying and adaptive epsilon schedules.
        pub eps_min: f32,
        /// Initial learning rate (decays linearly to `lr_min` by `lr_slope` per gradient step).
        pub lr: f32,
        /// `OPT_*`.
        pub optimizer: u32,
        /// Adam's first-moment decay.
        pub beta1: f32,
        /// Adam's second-moment decay.
        pub beta2: f32,
        /// Adam's denominator epsilon: the step is `lr_t * m / (sqrt(v) + adam_eps)`.
        pub adam_eps: f32,
        /// `LOSS_*`.
        pub loss: u32,
        /// Huber loss: the TD error beyond which the loss grows linearly (and the gradient is clipped to
        /// `±huber_delta`).
        pub huber_delta: f32,
        /// Element-wise gradient clip (0: none).
        pub grad_clip: f32,
        /// L2 weight decay (added to the gradient).
        pub weight_decay: f32,
        /// `FLAG_DOUBLE_Q` | `FLAG_STOP_CONVERGED`: double DQN targets, stop training once converged.
        pub flags: u32,
        /// `1 / batch`, computed on the host.
        pub inv_batch: f32,
        /// Per-episode step cap (truncation).
        pub max_steps: u32,
        /// Episode budget; the agent stops after this many episodes.
        pub episodes: u32,
        /// RNG seed: the first word of every draw of this agent (`rng_hash(seed, stream, counter, draw)`).
        pub seed: u32,
        /// RNG stream (the agent's id in its run or sweep).
        pub stream: u32,
        /// First maze of the agent's training set in the batch's maze set (episode `e` runs on
        /// maze `maze + e % maze_count`, or on one drawn from the set under [`PARAM_POOL`]).
        pub maze: u32,
        /// Mazes in the agent's training set (at least 1).
        pub maze_count: u32,
        /// Offset (in f32s) of the agent's network region: online, target, gradient, then Adam's m and v.
        pub net_offset: u32,
        /// Offset (in transitions of [`REPLAY_WORDS`] words) of the agent's replay region:
        /// `capacity` then `holdout` transitions.
        pub replay_offset: u32,
        /// Steps of reward summed before bootstrapping (n-step targets; 1 = the classic DQN target).
        pub n_step: u32,
        /// Gradient steps at each training step.
        pub updates_per_step: u32,
        /// Learning-rate floor and the drop per gradient step (host-computed): the rate in use is
        /// `max(lr_min, lr - lr_slope * updates)`.
        pub lr_min: f32,
        /// Drop of the learning rate per gradient step (see `lr_min`).
        pub lr_slope: f32,
        /// Episodes from this one on start on the maze's start cell, whatever the batch's start mode
        /// (`NEVER`: none); the host computes it from DQN `fixed_tail` setting.
        pub fixed_from: u32,
    }

    /// One DQN agent's running state and results.
    #[repr(C)]
    #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
    pub struct DqnAgentState {
        /// Current cell (row-major index into the current maze).
        pub pos: u32,
        /// Steps in the current episode.
        pub t: u32,
        /// Environment steps since the start of training: the RNG counter of acting.
        pub clock: u32,
        /// Episodes completed.
        pub episodes: u32,
        /// Episodes that reached a goal.
        pub goals: u32,
        /// 1 once the episode budget is spent.
        pub done: u32,
        /// Return of the current episode so far (sum of rewards, undiscounted).
        pub ret: f32,
        /// Return of the last completed episode (`-f32::MAX` before the first).
        pub prev_ret: f32,
        /// Current exploration rate (follows the agent's `eps_mode` schedule).
        pub epsilon: f32,
        /// Transitions written to the replay memory since the start (a ring of `capacity` slots).
        pub stored: u32,
        /// Transitions written to the held-out memory since the start (a ring of `holdout` slots after the
        /// replay).
        pub held: u32,
        /// Gradient steps taken: the RNG counter of minibatch sampling.
        pub updates: u32,
        /// Sum of minibatch losses in the current episode.
        pub loss_sum: f32,
        /// Gradient steps in the current episode (the divisor of `loss_sum` for the mean loss).
        pub ep_updates: u32,
        /// `beta1^updates` (Adam's bias correction).
        pub beta1_t: f32,
        /// `beta2^updates` (Adam's bias correction).
        pub beta2_t: f32,
        /// The maze of the current episode.
        pub maze_cur: u32,
        /// Clock at the first goal (`u32::MAX`: none yet).
        pub first_goal_step: u32,
        /// Episode count when the greedy path first equalled the BFS shortest path (`u32::MAX`: not yet).
        pub conv_episode: u32,
        /// Clock at that check (`u32::MAX` until the greedy path converges).
        pub conv_step: u32,
        /// Greedy path length at the last check (`u32::MAX`: it does not reach a goal).
        pub greedy_len: u32,
        /// Padding to a 16-byte multiple; always 0.
        pub _pad0: u32,
        /// Padding; always 0.
        pub _pad1: u32,
        /// Padding; always 0.
        pub _pad2: u32,
    }

    /// Uniform parameters of one `copy_items` dispatch.
    #[repr(C)]
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
    pub struct CopyParams {
        /// Ops in the `ops` binding.
        pub n_ops: u32,
        /// Words of all ops together (one invocation each).
        pub words: u32,
        /// Invocations per row of a 2-D dispatch.
        pub row_width: u32,
        /// Padding to a 16-byte multiple (uniform layout); always 0.
        pub _pad0: u32,
    }

    /// Uniform parameters of the `rng_test` kernel (the RNG parity test).
    #[repr(C)]
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
    pub struct RngTestParams {
        /// Words to write (and as many `below` results after them).
        pub count: u32,
        /// Seed of every draw (the first word of `rng_hash`).
        pub seed: u32,
        /// Counter of every draw (the third word of `rng_hash`).
        pub counter: u32,
        /// Draw slots per stream: word `i` is `hash(seed, i / draws, counter, i % draws)`.
        pub draws: u32,
        /// `below(word, n + i)` in the second half.
        pub n: u32,
        /// Invocations per row of a 2-D dispatch.
        pub row_width: u32,
        /// Padding to a 16-byte multiple (uniform layout); always 0.
        pub _pad0: u32,
        /// Padding; always 0.
        pub _pad1: u32,
    }
}

const _: () = assert!(std::mem::size_of::<MazeDesc>() == 32);
const _: () = assert!(std::mem::size_of::<EnvParams>() == 48);
const _: () = assert!(std::mem::size_of::<QParams>() == 64);
const _: () = assert!(std::mem::size_of::<AgentParams>() == 64);
const _: () = assert!(std::mem::size_of::<AgentState>() == 64);
const _: () = assert!(std::mem::size_of::<DqnParams>() == 64);
const _: () = assert!(std::mem::size_of::<DqnAgentParams>() == 148);
const _: () = assert!(std::mem::size_of::<DqnAgentState>() == 96);
const _: () = assert!(std::mem::size_of::<CopyParams>() == 16);
const _: () = assert!(std::mem::size_of::<RngTestParams>() == 32);
