// env_step: one invocation per environment, k_steps steps in a loop, state kept in registers and
// written back once. Actions are drawn from the counter RNG or read from a step-major buffer
// (actions[k * n_envs + i]). With PARAM_ENV_SEEDS each environment draws with its own seed
// (env_seed[i]) on stream 0, so its draws do not depend on where it sits in the batch. The maze of
// each environment's episode is its state's FIELD_MAZE (on a pool, drawn at each episode start).
// Prepended by the kernel table (src/kernels/table.rs): the constants and structs of
// src/kernels/layout.rs, common/rng.wgsl, common/env.wgsl.
// SYNC: src/kernels/cpu/env_step.rs

@group(0) @binding(0) var<uniform> params: EnvParams;
@group(0) @binding(1) var<storage, read> descs: array<MazeDesc>;
@group(0) @binding(2) var<storage, read> trans: array<u32>;
@group(0) @binding(3) var<storage, read> open_cells: array<u32>;
@group(0) @binding(4) var<storage, read> actions: array<u32>;
@group(0) @binding(5) var<storage, read_write> state: array<u32>;
@group(0) @binding(6) var<storage, read> env_seed: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.y * params.row_width + gid.x;
    let n = params.n_envs;
    if (i >= n) {
        return;
    }
    var p = params;
    var stream = p.stream_offset + i;
    if ((p.mode & PARAM_ENV_SEEDS) != 0u) {
        p.seed = env_seed[i];
        stream = 0u;
    }
    let supplied = (p.mode & PARAM_SUPPLIED_ACTIONS) != 0u;

    var s: EnvLocal;
    s.pos = state[FIELD_POS * n + i];
    s.t = state[FIELD_T * n + i];
    s.clock = state[FIELD_CLOCK * n + i];
    s.episodes = state[FIELD_EPISODES * n + i];
    s.goals = state[FIELD_GOALS * n + i];
    s.flags = state[FIELD_FLAGS * n + i];
    s.ret = bitcast<f32>(state[FIELD_RET * n + i]);
    s.last_ret = bitcast<f32>(state[FIELD_LAST_RET * n + i]);
    s.reward = bitcast<f32>(state[FIELD_REWARD * n + i]);
    s.maze = state[FIELD_MAZE * n + i];

    var word = 0u;
    for (var k = 0u; k < p.k_steps; k = k + 1u) {
        var a: u32;
        if (supplied) {
            a = actions[k * n + i];
        } else {
            word = refresh_action_word(word, k == 0u, p.seed, stream, s.clock);
            a = random_action(word, s.clock);
        }
        env_step_one(&s, a, p, stream);
    }

    state[FIELD_POS * n + i] = s.pos;
    state[FIELD_T * n + i] = s.t;
    state[FIELD_CLOCK * n + i] = s.clock;
    state[FIELD_EPISODES * n + i] = s.episodes;
    state[FIELD_GOALS * n + i] = s.goals;
    state[FIELD_FLAGS * n + i] = s.flags;
    state[FIELD_RET * n + i] = bitcast<u32>(s.ret);
    state[FIELD_LAST_RET * n + i] = bitcast<u32>(s.last_ret);
    state[FIELD_REWARD * n + i] = bitcast<u32>(s.reward);
    state[FIELD_MAZE * n + i] = s.maze;
}
