// The Q-learning step, the mirror of src/kernels/cpu/common/qlearn.rs (read its module docs and
// src/kernels/cpu/common/policy.rs's for the rules, for
// why no product is ever fused into an add (mulb), and why no step divides).
// Needs the layout block, rng.wgsl, env.wgsl and policy.wgsl, and the including kernel must declare
// params: QParams and the bindings trans, open_cells, q_table: array<vec4<f32>>,
// curve: array<vec2<u32>>, recip: array<f32>.
// SYNC: src/kernels/cpu/common/qlearn.rs

fn exp_neg(x: f32) -> f32 {
    if (!(x < 87.0)) {
        return 0.0;
    }
    let y = -x;
    let n = floor(mulb(y, bitcast<f32>(0x3fb8aa3bu)) + 0.5);
    var r = mulb(-n, bitcast<f32>(0x3f317200u)) + y;
    r = mulb(-n, bitcast<f32>(0x35bfbe8eu)) + r;
    var p = bitcast<f32>(0x3ab60b61u);
    p = mulb(p, r) + bitcast<f32>(0x3c088889u);
    p = mulb(p, r) + bitcast<f32>(0x3d2aaaabu);
    p = mulb(p, r) + bitcast<f32>(0x3e2aaaabu);
    p = mulb(p, r) + 0.5;
    p = mulb(p, r) + 1.0;
    p = mulb(p, r) + 1.0;
    return p * bitcast<f32>(u32(i32(n) + 127) << 23u);
}

fn greedy_len(q_base: u32, desc: MazeDesc, limit: u32) -> u32 {
    // A path longer than the maze has cells must loop, so the walk stops there at the latest
    // (this also keeps loops short: llvmpipe aborts loops past 65535 iterations, and with them
    // the enclosing step loop).
    let steps = min(limit, desc.cells);
    var cell = desc.start;
    var len = NEVER;
    for (var i = 0u; i < steps; i = i + 1u) {
        let a = argmax_first(q_table[q_base + cell]);
        let entry = trans[desc.trans_offset + cell * 4u + a];
        if ((entry & ENTRY_BUMP) != 0u) {
            break;
        }
        if ((entry & ENTRY_GOAL) != 0u) {
            len = i + 1u;
            break;
        }
        cell = entry & ENTRY_CELL;
    }
    return len;
}

// The learning-curve slot of episode e, or NEVER when it is not recorded.
fn curve_slot(p: QParams, e: u32) -> u32 {
    return curve_slot_of(e, p.curve_full, p.curve_stride, p.curve_len);
}

fn end_episode(s: ptr<function, AgentState>, q_base: u32, curve_base: u32, p: QParams, ap: AgentParams,
               desc: MazeDesc, goal: bool) {
    let slot = curve_slot(p, (*s).episodes);
    if (slot != NEVER) {
        curve[curve_base + slot] = vec2<u32>((*s).t, bitcast<u32>((*s).ret));
    }
    if (ap.alpha_beta > 0.0) {
        let mean = (*s).dq_sum * recip[(*s).t];
        (*s).alpha = min(max((*s).alpha * exp_neg(ap.alpha_beta * mean), ap.alpha_min), 1.0);
    }
    let rose = (*s).ret > (*s).prev_ret;
    if (ap.gamma_eta > 0.0) {
        let g = select((*s).gamma - ap.gamma_eta, (*s).gamma + ap.gamma_eta, rose);
        (*s).gamma = min(max(g, ap.gamma_min), ap.gamma_max);
    }
    (*s).epsilon = epsilon_after_episode((*s).epsilon, ap.epsilon, ap.eps_mode, ap.eps_param, ap.eps_min, rose);
    (*s).prev_ret = (*s).ret;
    (*s).episodes = (*s).episodes + 1u;
    (*s).goals = (*s).goals + select(0u, 1u, goal);
    (*s).t = 0u;
    (*s).ret = 0.0;
    (*s).dq_sum = 0.0;
    (*s).pos = episode_start(desc, (p.mode & PARAM_RANDOM_START) != 0u, ap.seed, ap.stream, (*s).episodes);
    if (p.check_every > 0u && desc.shortest != NEVER && (*s).conv_episode == NEVER
        && (*s).episodes % p.check_every == 0u) {
        (*s).greedy_len = greedy_len(q_base, desc, desc.shortest);
        if ((*s).greedy_len == desc.shortest) {
            (*s).conv_episode = (*s).episodes;
            (*s).conv_step = (*s).clock;
        }
    }
    if ((*s).episodes >= ap.episodes) {
        (*s).done = 1u;
        (*s).greedy_len = greedy_len(q_base, desc, ap.max_steps);
        if (desc.shortest != NEVER && (*s).conv_episode == NEVER && (*s).greedy_len == desc.shortest) {
            (*s).conv_episode = (*s).episodes;
            (*s).conv_step = (*s).clock;
        }
    }
}

fn q_step(s: ptr<function, AgentState>, q_base: u32, curve_base: u32, p: QParams, ap: AgentParams,
          desc: MazeDesc) {
    let cell = (*s).pos;
    let qs = q_table[q_base + cell];
    let word = rng_hash(ap.seed, ap.stream, (*s).clock, DRAW_EXPLORE);
    let explore = ap.eps_mode != EPS_NONE && rng_unit_f32(word) < (*s).epsilon;
    let greedy = argmax_tie(qs, ap.seed, ap.stream, (*s).clock);
    let a = select(greedy, word & 3u, explore);
    let entry = trans[desc.trans_offset + cell * 4u + a];
    let goal = (entry & ENTRY_GOAL) != 0u;
    let bump = (entry & ENTRY_BUMP) != 0u;
    let r = select(select(p.reward_step, p.reward_wall, bump), p.reward_goal, goal);
    let next = entry & ENTRY_CELL;
    let t1 = (*s).t + 1u;
    let truncated = !goal && t1 >= ap.max_steps;
    var max_next = 0.0;
    if (!goal) {
        max_next = max4(q_table[q_base + next]);
    }
    let td_target = mulb((*s).gamma, max_next) + r;
    let change = mulb((*s).alpha, td_target - qs[a]);
    var updated = qs;
    updated[a] = qs[a] + change;
    q_table[q_base + cell] = updated;
    (*s).dq_sum = (*s).dq_sum + abs(change);
    (*s).ret = (*s).ret + r;
    (*s).t = t1;
    (*s).clock = (*s).clock + 1u;
    (*s).epsilon = epsilon_after_step((*s).epsilon, ap.epsilon, ap.eps_mode, ap.eps_param, ap.eps_min, (*s).clock);
    if (goal && (*s).first_goal_step == NEVER) {
        (*s).first_goal_step = (*s).clock;
    }
    if (goal || truncated) {
        end_episode(s, q_base, curve_base, p, ap, desc, goal);
    } else {
        (*s).pos = next;
    }
}
