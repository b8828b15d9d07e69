// What both learners share: the epsilon-schedule codes, the contraction barrier mulb, the greedy
// choices and the learning-curve slots. Mirror: src/kernels/cpu/common/policy.rs (read its module docs for why
// no product is ever fused into an add). The including kernel must declare a uniform `params`
// with a `zero: u32` field (always 0).
// SYNC: src/kernels/cpu/common/policy.rs


// The product rounded on its own: params.zero is 0 at run time, but the compiler cannot know it,
// so it cannot contract the product into a following add.
fn mulb(a: f32, b: f32) -> f32 {
    return bitcast<f32>(bitcast<u32>(a * b) ^ params.zero);
}

// Epsilon after one step (the per-step schedules); clock is the step count after the step.
fn epsilon_after_step(eps: f32, eps0: f32, mode: u32, param: f32, eps_min: f32, clock: u32) -> f32 {
    if (mode == EPS_DECAY) {
        return max(eps * param, eps_min);
    } else if (mode == EPS_LINEAR) {
        return max(eps0 - mulb(param, f32(clock)), eps_min);
    }
    return eps;
}

// Epsilon after an episode (the adaptive rule; rose: the return rose).
fn epsilon_after_episode(eps: f32, eps0: f32, mode: u32, param: f32, eps_min: f32, rose: bool) -> f32 {
    if (mode != EPS_ADAPTIVE) {
        return eps;
    } else if (rose) {
        return max(eps * (1.0 - param), eps_min);
    }
    return min(eps + mulb(param, eps0 - eps), eps0);
}

fn max4(q: vec4<f32>) -> f32 {
    return max(max(q.x, q.y), max(q.z, q.w));
}

fn argmax_first(q: vec4<f32>) -> u32 {
    let m = max4(q);
    return select(select(select(3u, 2u, q.z == m), 1u, q.y == m), 0u, q.x == m);
}

fn argmax_tie(q: vec4<f32>, seed: u32, stream: u32, clock: u32) -> u32 {
    let m = max4(q);
    let mask = select(0u, 1u, q.x == m) | select(0u, 2u, q.y == m) | select(0u, 4u, q.z == m)
        | select(0u, 8u, q.w == m);
    let ties = countOneBits(mask);
    if (ties <= 1u) {
        return select(countTrailingZeros(mask), 0u, mask == 0u);
    }
    var k = rng_below(rng_hash(seed, stream, clock, DRAW_TIE), ties);
    var chosen = 0u;
    for (var a = 0u; a < 4u; a = a + 1u) {
        if ((mask & (1u << a)) != 0u) {
            if (k == 0u) {
                chosen = a;
                break;
            }
            k = k - 1u;
        }
    }
    return chosen;
}

// The learning-curve slot of episode e, or NEVER when it is not recorded: episodes below
// curve_full each get a slot, then every curve_stride-th one until the curve is full.
fn curve_slot_of(e: u32, curve_full: u32, curve_stride: u32, curve_len: u32) -> u32 {
    var slot: u32;
    if (e < curve_full) {
        slot = e;
    } else if ((e - curve_full) % curve_stride == 0u) {
        slot = curve_full + (e - curve_full) / curve_stride;
    } else {
        return NEVER;
    }
    return select(NEVER, slot, slot < curve_len);
}
