// Stateless counter-based random numbers, bit-identical to src/rng.rs.
// Every draw is rng_hash(seed, stream, counter, draw): pcg4d (Jarzynski & Olano, JCGT 2020),
// integer-only, first output word through the lowbias32 finalizer (see src/rng.rs for why). u32 arithmetic in WGSL wraps, as the Rust side spells out.
// SYNC: src/rng.rs


fn pcg4d(key: vec4<u32>) -> vec4<u32> {
    var v = key * 1664525u + 1013904223u;
    v.x += v.y * v.w;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v.w += v.y * v.z;
    v = v ^ (v >> vec4<u32>(16u));
    v.x += v.y * v.w;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v.w += v.y * v.z;
    return v;
}

fn lowbias32(word: u32) -> u32 {
    var x = word;
    x ^= x >> 16u;
    x *= 0x7feb352du;
    x ^= x >> 15u;
    x *= 0x846ca68bu;
    x ^= x >> 16u;
    return x;
}

fn rng_hash(seed: u32, stream: u32, counter: u32, draw: u32) -> u32 {
    return lowbias32(pcg4d(vec4<u32>(seed, stream, counter, draw)).x);
}

// Top 24 bits to [0, 1); exact in f32.
fn rng_unit_f32(word: u32) -> f32 {
    return f32(word >> 8u) * (1.0 / 16777216.0);
}

// High 32 bits of the 64-bit product word * n, from 16-bit limbs (WGSL has no u64).
// Equals Rust's ((word as u64 * n as u64) >> 32) as u32 for every input.
fn rng_below(word: u32, n: u32) -> u32 {
    let a_lo = word & 0xffffu;
    let a_hi = word >> 16u;
    let b_lo = n & 0xffffu;
    let b_hi = n >> 16u;
    let lo_lo = a_lo * b_lo;
    let hi_lo = a_hi * b_lo;
    let lo_hi = a_lo * b_hi;
    let hi_hi = a_hi * b_hi;
    let cross = (lo_lo >> 16u) + (hi_lo & 0xffffu) + (lo_hi & 0xffffu);
    return hi_hi + (hi_lo >> 16u) + (lo_hi >> 16u) + (cross >> 16u);
}
