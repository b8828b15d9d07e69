// Environment rules, the mirror of src/kernels/cpu/common/env.rs (step_one, begin_episode,
// pool_maze, episode_start, random_action).
// Needs the layout block (src/kernels/layout.rs) and rng.wgsl, and the including kernel must declare the storage
// bindings `descs: array<MazeDesc>`, `open_cells: array<u32>` and `trans: array<u32>` (the
// MazeSet tables).
// SYNC: src/kernels/cpu/common/env.rs




struct EnvLocal {
    pos: u32,
    t: u32,
    clock: u32,
    episodes: u32,
    goals: u32,
    flags: u32,
    ret: f32,
    last_ret: f32,
    reward: f32,
    maze: u32,
}

fn pool_maze(pool: u32, seed: u32, stream: u32, episode: u32) -> u32 {
    return rng_below(rng_hash(seed, stream, episode, DRAW_MAZE), pool);
}

fn episode_start(desc: MazeDesc, random: bool, seed: u32, stream: u32, episode: u32) -> u32 {
    if (random) {
        let word = rng_hash(seed, stream, episode, DRAW_START);
        return open_cells[desc.open_offset + rng_below(word, desc.n_open)];
    }
    return desc.start;
}

fn random_action(word: u32, clock: u32) -> u32 {
    return (word >> ((clock & 15u) * 2u)) & 3u;
}

fn refresh_action_word(word: u32, first: bool, seed: u32, stream: u32, clock: u32) -> u32 {
    if (first || (clock & 15u) == 0u) {
        return rng_hash(seed, stream, clock >> 4u, DRAW_ACTION);
    }
    return word;
}

fn begin_episode(s: ptr<function, EnvLocal>, p: EnvParams, stream: u32) {
    if ((p.mode & PARAM_POOL) != 0u) {
        (*s).maze = pool_maze(p.pool, p.seed, stream, (*s).episodes);
    }
    let random_start = (p.mode & PARAM_RANDOM_START) != 0u;
    (*s).pos = episode_start(descs[(*s).maze], random_start, p.seed, stream, (*s).episodes);
}

fn env_step_one(s: ptr<function, EnvLocal>, action: u32, p: EnvParams, stream: u32) {
    (*s).clock = (*s).clock + 1u;
    if (((*s).flags & FLAG_NEEDS_RESET) != 0u) {
        begin_episode(s, p, stream);
        (*s).t = 0u;
        (*s).ret = 0.0;
        (*s).reward = 0.0;
        (*s).flags = 0u;
        return;
    }
    let desc = descs[(*s).maze];
    let entry = trans[desc.trans_offset + (*s).pos * 4u + (action & 3u)];
    let goal = (entry & ENTRY_GOAL) != 0u;
    let bump = (entry & ENTRY_BUMP) != 0u;
    let r = select(select(p.reward_step, p.reward_wall, bump), p.reward_goal, goal);
    (*s).pos = entry & ENTRY_CELL;
    (*s).t = (*s).t + 1u;
    (*s).reward = r;
    (*s).ret = (*s).ret + r;
    let truncated = !goal && (*s).t >= p.max_steps;
    (*s).flags = select(0u, FLAG_TERMINATED, goal) | select(0u, FLAG_TRUNCATED, truncated)
        | select(0u, FLAG_BUMPED, bump);
    if (goal || truncated) {
        (*s).episodes = (*s).episodes + 1u;
        (*s).goals = (*s).goals + select(0u, 1u, goal);
        (*s).last_ret = (*s).ret;
        if ((p.mode & PARAM_SAME_STEP) != 0u) {
            begin_episode(s, p, stream);
            (*s).t = 0u;
            (*s).ret = 0.0;
        } else {
            (*s).flags = (*s).flags | FLAG_NEEDS_RESET;
        }
    }
}
