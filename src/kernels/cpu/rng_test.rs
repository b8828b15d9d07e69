//! CPU mirror of `shaders/rng_test.wgsl`: the words the RNG parity test expects.
// SYNC: shaders/rng_test.wgsl

use super::{params, CpuArgs};
use crate::kernels::layout::RngTestParams;
use crate::kernels::table::bind::rng_test::Named;
use crate::rng;

/// The kernel table's entry point: the bindings of `shaders/rng_test.wgsl`, in order.
pub fn run(a: &mut CpuArgs) {
    let Named { params: p, out } = Named::of(&mut a.bufs);
    let p: RngTestParams = params(p);
    *out = rng_test(p.count, p.seed, p.counter, p.draws, p.n);
}

/// `out[i] = hash(seed, i / draws, counter, i % draws)`, then `below(word, n + i)` in the second half.
pub fn rng_test(count: u32, seed: u32, counter: u32, draws: u32, n: u32) -> Vec<u32> {
    let mut out = vec![0u32; 2 * count as usize];
    for i in 0..count {
        let word = rng::hash(seed, i / draws, counter, i % draws);
        out[i as usize] = word;
        out[(count + i) as usize] = rng::below(word, n.wrapping_add(i));
    }
    out
}
