// rng_test: out[i] = rng_hash(seed, stream0 + i / draws, counter, i % draws) and, in the second
// half of `out`, rng_below(word, n) for the same word. Used only by the RNG parity test.
// Prepended by the kernel table: the constants and structs of src/kernels/layout.rs,
// common/rng.wgsl.
// SYNC: src/kernels/cpu/rng_test.rs

@group(0) @binding(0) var<uniform> params: RngTestParams;
@group(0) @binding(1) var<storage, read_write> out: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.y * params.row_width + gid.x;
    if (i >= params.count) {
        return;
    }
    let word = rng_hash(params.seed, i / params.draws, params.counter, i % params.draws);
    out[i] = word;
    out[params.count + i] = rng_below(word, params.n + i);
}
