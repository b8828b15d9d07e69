// Everything shared with the host: the structs (field order, types and sizes match
// src/kernels/layout.rs exactly) and every device constant (each has a twin of the same value in
// DEVICE_CONSTANTS there; a test compares them both ways). No other shader file declares a const.
// SYNC: src/kernels/layout.rs

// Transition-table entries (cell * 4 + action).
const ENTRY_CELL: u32 = 0x00ffffffu;
const ENTRY_GOAL: u32 = 0x80000000u;
const ENTRY_BUMP: u32 = 0x40000000u;
const ENTRY_LAST: u32 = 0x20000000u;   // a stored DQN transition ended its episode by truncation

// Env step flags.
const FLAG_TERMINATED: u32 = 1u;
const FLAG_TRUNCATED: u32 = 2u;
const FLAG_BUMPED: u32 = 4u;
const FLAG_NEEDS_RESET: u32 = 8u;

// mode bits of the per-dispatch parameters.
const PARAM_RANDOM_START: u32 = 1u;
const PARAM_SAME_STEP: u32 = 2u;
const PARAM_SUPPLIED_ACTIONS: u32 = 4u;
const PARAM_ALTERNATE_START: u32 = 8u;
const PARAM_ENV_SEEDS: u32 = 16u;      // env_step: env i draws with env_seed[i] on stream 0
const PARAM_POOL: u32 = 32u;           // env_step: each episode's maze drawn from the first params.pool

// Env state is structure-of-arrays in one u32 buffer: field f of env i at f * n_envs + i.
const FIELD_POS: u32 = 0u;
const FIELD_T: u32 = 1u;
const FIELD_CLOCK: u32 = 2u;
const FIELD_EPISODES: u32 = 3u;
const FIELD_GOALS: u32 = 4u;
const FIELD_FLAGS: u32 = 5u;
const FIELD_RET: u32 = 6u;       // f32 bits
const FIELD_LAST_RET: u32 = 7u;  // f32 bits
const FIELD_REWARD: u32 = 8u;    // f32 bits
const FIELD_MAZE: u32 = 9u;      // the current episode's maze
const N_FIELDS: u32 = 10u;

// Epsilon schedules.
const EPS_FIXED: u32 = 0u;
const EPS_NONE: u32 = 1u;
const EPS_DECAY: u32 = 2u;
const EPS_LINEAR: u32 = 3u;
const EPS_ADAPTIVE: u32 = 4u;

const NEVER: u32 = 0xffffffffu;

// DQN codes.
const HMAX: u32 = 64u;
const REPLAY_WORDS: u32 = 3u;
const ENC_ONEHOT: u32 = 0u;
const ENC_COORDS: u32 = 1u;
const ENC_SENSORS: u32 = 2u;
const OPT_SGD: u32 = 0u;
const OPT_ADAM: u32 = 1u;
const LOSS_MSE: u32 = 0u;
const LOSS_HUBER: u32 = 1u;
const FLAG_DOUBLE_Q: u32 = 1u;
const FLAG_STOP_CONVERGED: u32 = 2u;
const DQN_THREADS: u32 = 64u;        // invocations of a dqn_train workgroup
const DQN_ROWS: u32 = 2048u;         // floats of each per-pass array of dqn_train's workgroup memory
const DQN_PASSES: u32 = 192u;        // forward passes a gradient step may make (3 * MAX_BATCH)
const PASS_TARGET: u32 = 0x80000000u;  // a pass input's bit: the target network

// RNG draw slots (src/rng.rs names them in its draw module).
const DRAW_ACTION: u32 = 0u;
const DRAW_START: u32 = 1u;
const DRAW_EXPLORE: u32 = 3u;
const DRAW_TIE: u32 = 5u;
const DRAW_INIT: u32 = 6u;
const DRAW_SAMPLE: u32 = 64u;
const DRAW_MAZE: u32 = 7u;

struct MazeDesc {
    trans_offset: u32,
    open_offset: u32,
    n_open: u32,
    start: u32,
    cells: u32,
    width: u32,
    height: u32,
    shortest: u32,
}

struct EnvParams {
    n_envs: u32,
    k_steps: u32,
    seed: u32,
    max_steps: u32,
    reward_goal: f32,
    reward_step: f32,
    reward_wall: f32,
    mode: u32,
    stream_offset: u32,
    row_width: u32,
    pool: u32,
    _pad1: u32,
}

struct QParams {
    n_agents: u32,
    k_steps: u32,
    reward_goal: f32,
    reward_step: f32,
    reward_wall: f32,
    mode: u32,
    row_width: u32,
    check_every: u32,
    curve_len: u32,
    curve_full: u32,
    curve_stride: u32,
    cells: u32,
    zero: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

struct AgentParams {
    alpha: f32,
    gamma: f32,
    epsilon: f32,
    alpha_beta: f32,
    alpha_min: f32,
    gamma_eta: f32,
    gamma_min: f32,
    gamma_max: f32,
    eps_mode: u32,
    eps_param: f32,
    eps_min: f32,
    max_steps: u32,
    episodes: u32,
    seed: u32,
    stream: u32,
    maze: u32,
}

struct AgentState {
    pos: u32,
    t: u32,
    clock: u32,
    episodes: u32,
    goals: u32,
    done: u32,
    ret: f32,
    prev_ret: f32,
    alpha: f32,
    gamma: f32,
    epsilon: f32,
    dq_sum: f32,
    first_goal_step: u32,
    conv_episode: u32,
    conv_step: u32,
    greedy_len: u32,
}

struct DqnParams {
    n_agents: u32,
    k_steps: u32,
    reward_goal: f32,
    reward_step: f32,
    reward_wall: f32,
    mode: u32,
    row_groups: u32,
    check_every: u32,
    curve_len: u32,
    curve_full: u32,
    curve_stride: u32,
    encoding: u32,
    in_dim: u32,
    cells: u32,
    holdout_every: u32,
    zero: u32,
}

struct DqnAgentParams {
    hidden: u32,
    batch: u32,
    capacity: u32,
    holdout: u32,
    learn_start: u32,
    train_every: u32,
    target_every: u32,
    tau: f32,
    gamma: f32,
    epsilon: f32,
    eps_mode: u32,
    eps_param: f32,
    eps_min: f32,
    lr: f32,
    optimizer: u32,
    beta1: f32,
    beta2: f32,
    adam_eps: f32,
    loss: u32,
    huber_delta: f32,
    grad_clip: f32,
    weight_decay: f32,
    flags: u32,
    inv_batch: f32,
    max_steps: u32,
    episodes: u32,
    seed: u32,
    stream: u32,
    maze: u32,
    maze_count: u32,
    net_offset: u32,
    replay_offset: u32,
    n_step: u32,
    updates_per_step: u32,
    lr_min: f32,
    lr_slope: f32,
    fixed_from: u32,
}

struct DqnAgentState {
    pos: u32,
    t: u32,
    clock: u32,
    episodes: u32,
    goals: u32,
    done: u32,
    ret: f32,
    prev_ret: f32,
    epsilon: f32,
    stored: u32,
    held: u32,
    updates: u32,
    loss_sum: f32,
    ep_updates: u32,
    beta1_t: f32,
    beta2_t: f32,
    maze_cur: u32,
    first_goal_step: u32,
    conv_episode: u32,
    conv_step: u32,
    greedy_len: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

struct CopyParams {
    n_ops: u32,
    words: u32,
    row_width: u32,
    _pad0: u32,
}

struct RngTestParams {
    count: u32,
    seed: u32,
    counter: u32,
    draws: u32,
    n: u32,
    row_width: u32,
    _pad0: u32,
    _pad1: u32,
}
