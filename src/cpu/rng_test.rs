//! CPU mirror of `shaders/rng_test.wgsl`: the words the RNG parity test expects.

use crate::rng;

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
