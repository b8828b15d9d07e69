//! Stateless counter-based random numbers, bit-identical to `shaders/common/rng.wgsl`.
//!
//! Every draw in the engine is `hash(seed, stream, counter, draw)`: a pure function of its key, so a
//! result never depends on thread count, workgroup size, batch size or shard. The hash is `pcg4d`
//! from Jarzynski & Olano, "Hash Functions for GPU Rendering" (JCGT 2020): an integer-only
//! PCG-family permutation of four 32-bit words. Its low output bits are weak (bit 0 of the first
//! word is set 75% of the time when only the counter varies — `tests/rng.rs` checks this no longer
//! shows), so the first word goes through the `lowbias32` finalizer (C. Wellons' integer hash
//! prospector). Only wrapping u32 multiply, add, xor and shift: WGSL and Rust compute them identically.
//!
//! Conventions: `seed` is the user's seed; `stream` is usually the agent or environment id;
//! `counter` is a per-stream clock (step, episode, ...); `draw` names which quantity is being drawn
//! (see [`draw`]), so two uses of the same clock never share bits.
// SYNC: shaders/common/rng.wgsl

/// Named `draw` slots, so independent quantities keyed by the same counter get independent bits.
// DRAW_* of src/kernels/layout.rs, generated into every kernel, name these slots.
pub mod draw {
    /// Random actions of the environment stepper: one word carries 16 two-bit actions.
    pub const ACTION: u32 = 0;
    /// The start cell of an episode when starts are random.
    pub const START: u32 = 1;
    /// Host-side sequential streams ([`super::Stream`]), e.g. the maze generator.
    pub const HOST: u32 = 2;
    /// Epsilon-greedy: the explore-or-exploit coin.
    pub const EXPLORE: u32 = 3;
    /// Reserved (unused): the exploring action is the low two bits of the `EXPLORE` word.
    pub const EXPLORE_ACTION: u32 = 4;
    /// Tie-breaking among equal Q-values.
    pub const TIE: u32 = 5;
    /// DQN weight initialisation (counter = the parameter's index).
    pub const INIT: u32 = 6;
    /// The maze of an episode drawn from a pool (counter = the episode).
    pub const MAZE: u32 = 7;
    /// Host: the generator seed of each maze of a generated pool (stream = the maze's index).
    pub const POOL: u32 = 8;
    /// DQN minibatch sampling: `SAMPLE + i` for the `i`-th transition of a minibatch (counter = the
    /// gradient step); `i < 64`.
    pub const SAMPLE: u32 = 64;
}

/// The pcg4d permutation on four words (all arithmetic wrapping, as in WGSL).
#[inline(always)]
pub fn pcg4d(v: [u32; 4]) -> [u32; 4] {
    let [mut x, mut y, mut z, mut w] = v.map(lcg);
    x = x.wrapping_add(y.wrapping_mul(w));
    y = y.wrapping_add(z.wrapping_mul(x));
    z = z.wrapping_add(x.wrapping_mul(y));
    w = w.wrapping_add(y.wrapping_mul(z));
    x ^= x >> 16;
    y ^= y >> 16;
    z ^= z >> 16;
    w ^= w >> 16;
    x = x.wrapping_add(y.wrapping_mul(w));
    y = y.wrapping_add(z.wrapping_mul(x));
    z = z.wrapping_add(x.wrapping_mul(y));
    w = w.wrapping_add(y.wrapping_mul(z));
    [x, y, z, w]
}

/// The `lowbias32` finalizer: a bijection that spreads every input bit over the whole word.
#[inline(always)]
pub fn lowbias32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// One random word for the key `(seed, stream, counter, draw)`.
#[inline(always)]
pub fn hash(seed: u32, stream: u32, counter: u32, draw: u32) -> u32 {
    lowbias32(pcg4d([seed, stream, counter, draw])[0])
}

/// [`hash`] for `N` lanes whose `(seed, stream, draw)` stay fixed while their counters move, as a
/// learner's per-step draws do: what depends only on the fixed part (pcg4d's first `x`, its shift)
/// is computed once in [`LaneKeys::new`], and [`LaneKeys::hash`] does the rest op by op across the
/// lanes, so the compiler keeps each op in SIMD lanes (AVX2: eight 32-bit multiplies per
/// instruction). Equal to `N` calls of [`hash`], bit for bit: six multiplies a word instead of
/// eleven, since only the words [`hash`] reads are computed.
#[derive(Clone, Copy, Debug)]
pub struct LaneKeys<const N: usize> {
    /// pcg4d's `x` after its first round (it reads only seed, stream and draw).
    x1: [u32; N],
    /// `x1 ^ (x1 >> 16)`.
    x1s: [u32; N],
    /// The LCG of the stream.
    y0: [u32; N],
    /// The LCG of the draw.
    w0: u32,
}

#[inline(always)]
fn lcg(v: u32) -> u32 {
    v.wrapping_mul(1664525).wrapping_add(1013904223)
}

impl<const N: usize> LaneKeys<N> {
    /// The fixed part of the keys `(seed[l], stream[l], _, draw)`.
    #[inline(always)]
    pub fn new(seed: [u32; N], stream: [u32; N], draw: u32) -> Self {
        let w0 = lcg(draw);
        let y0 = stream.map(lcg);
        let x1: [u32; N] = std::array::from_fn(|l| lcg(seed[l]).wrapping_add(y0[l].wrapping_mul(w0)));
        Self { x1, x1s: x1.map(|x| x ^ (x >> 16)), y0, w0 }
    }

    /// `hash(seed[l], stream[l], counter[l], draw)` for every lane.
    #[inline(always)]
    pub fn hash(&self, counter: [u32; N]) -> [u32; N] {
        let z0 = counter.map(lcg);
        let mut out = [0u32; N];
        for l in 0..N {
            let (x1, y0) = (self.x1[l], self.y0[l]);
            let y1 = y0.wrapping_add(z0[l].wrapping_mul(x1));
            let z1 = z0[l].wrapping_add(x1.wrapping_mul(y1));
            let w1 = self.w0.wrapping_add(y1.wrapping_mul(z1));
            let (ys, ws) = (y1 ^ (y1 >> 16), w1 ^ (w1 >> 16));
            out[l] = lowbias32(self.x1s[l].wrapping_add(ys.wrapping_mul(ws)));
        }
        out
    }
}

/// `hash(seed, stream, counter, draw + l)` for the lanes `l < N`: one key but for consecutive
/// draws, as a DQN minibatch's samples are keyed. Op by op across the lanes, so the compiler keeps
/// each op in SIMD lanes, and only the words [`hash`] reads are computed; equal to `N` calls of
/// [`hash`], bit for bit.
#[inline(always)]
pub fn hash_draws<const N: usize>(seed: u32, stream: u32, counter: u32, draw: u32) -> [u32; N] {
    let (x0, y0, z0) = (lcg(seed), lcg(stream), lcg(counter));
    let mut out = [0u32; N];
    for (l, o) in out.iter_mut().enumerate() {
        let w0 = lcg(draw.wrapping_add(l as u32));
        let x1 = x0.wrapping_add(y0.wrapping_mul(w0));
        let y1 = y0.wrapping_add(z0.wrapping_mul(x1));
        let z1 = z0.wrapping_add(x1.wrapping_mul(y1));
        let w1 = w0.wrapping_add(y1.wrapping_mul(z1));
        let (xs, ys, ws) = (x1 ^ (x1 >> 16), y1 ^ (y1 >> 16), w1 ^ (w1 >> 16));
        *o = lowbias32(xs.wrapping_add(ys.wrapping_mul(ws)));
    }
    out
}

/// A word to `f32` in `[0, 1)` from its top 24 bits (exact: every result is a multiple of 2^-24).
#[inline(always)]
pub fn unit_f32(word: u32) -> f32 {
    (word >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// A word to an integer in `[0, n)` by the high half of `word * n` (Lemire's method without
/// rejection: bias below n / 2^32, far under anything a maze-sized `n` could show).
#[inline(always)]
pub fn below(word: u32, n: u32) -> u32 {
    ((word as u64 * n as u64) >> 32) as u32
}

/// A sequential host-side stream over the counter RNG: draw `i` is
/// `hash(seed, stream, i, draw::HOST)`. For host algorithms (the maze generator) that want
/// "the next number"; identical on every platform because it is the same pure hash.
#[derive(Clone, Debug)]
pub struct Stream {
    seed: u32,
    stream: u32,
    counter: u32,
}

impl Stream {
    /// A stream keyed by `(seed, stream)`, starting at counter 0.
    pub fn new(seed: u32, stream: u32) -> Self {
        Self { seed, stream, counter: 0 }
    }

    /// The next word.
    pub fn next_u32(&mut self) -> u32 {
        let w = hash(self.seed, self.stream, self.counter, draw::HOST);
        self.counter = self.counter.wrapping_add(1);
        w
    }

    /// The next integer in `[0, n)`; `n` must be non-zero.
    pub fn below(&mut self, n: u32) -> u32 {
        below(self.next_u32(), n)
    }

    /// The next `f32` in `[0, 1)`.
    pub fn unit_f32(&mut self) -> f32 {
        unit_f32(self.next_u32())
    }

    /// Fisher-Yates shuffle driven by this stream.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below(i as u32 + 1) as usize;
            items.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_keys_hash_equals_hash() {
        for k in 0..2000u32 {
            let seed: [u32; 8] = std::array::from_fn(|l| k.wrapping_mul(2654435761) ^ l as u32);
            let stream: [u32; 8] = std::array::from_fn(|l| (k + l as u32).wrapping_mul(40503));
            let counter: [u32; 8] = std::array::from_fn(|l| u32::MAX - k - l as u32);
            let got = LaneKeys::new(seed, stream, k % 7).hash(counter);
            for l in 0..8 {
                assert_eq!(got[l], hash(seed[l], stream[l], counter[l], k % 7), "key {k} lane {l}");
            }
        }
    }

    #[test]
    fn hash_draws_equals_hash() {
        for k in 0..2000u32 {
            let (seed, stream, counter) = (k.wrapping_mul(2654435761), k ^ 0x5bd1_e995, u32::MAX - 3 * k);
            // Draws that wrap past u32::MAX too.
            let draw = if k % 2 == 0 { k } else { u32::MAX - k % 16 };
            let got = hash_draws::<8>(seed, stream, counter, draw);
            for (l, &w) in got.iter().enumerate() {
                assert_eq!(w, hash(seed, stream, counter, draw.wrapping_add(l as u32)), "key {k} lane {l}");
            }
        }
    }

    #[test]
    fn unit_f32_range_is_half_open() {
        assert_eq!(unit_f32(0), 0.0);
        assert!(unit_f32(u32::MAX) < 1.0);
        assert_eq!(unit_f32(u32::MAX), 1.0 - 1.0 / 16_777_216.0);
    }

    #[test]
    fn below_stays_in_range() {
        for n in [1u32, 2, 3, 7, 1281, u32::MAX] {
            for w in [0u32, 1, 0x8000_0000, u32::MAX] {
                assert!(below(w, n) < n, "below({w}, {n})");
            }
        }
        assert_eq!(below(u32::MAX, 4), 3);
        assert_eq!(below(0x4000_0000, 4), 1);
    }

    #[test]
    fn streams_differ_and_repeat() {
        let mut a = Stream::new(7, 0);
        let mut b = Stream::new(7, 1);
        let mut a2 = Stream::new(7, 0);
        let xs: Vec<u32> = (0..8).map(|_| a.next_u32()).collect();
        let ys: Vec<u32> = (0..8).map(|_| b.next_u32()).collect();
        let xs2: Vec<u32> = (0..8).map(|_| a2.next_u32()).collect();
        assert_ne!(xs, ys);
        assert_eq!(xs, xs2);
    }
}
