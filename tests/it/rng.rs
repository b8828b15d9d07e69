//! The counter RNG: known answers, distribution sanity, and bit-identity with the WGSL kernel.

use crate::common::test_device;

use mazerl::kernels::cpu::rng_test::rng_test;
use mazerl::kernels::Device;
use mazerl::rng::{below, hash, pcg4d, unit_f32};

/// Values from an independent Python implementation of pcg4d (`tests/data/pcg4d_reference.py`).
#[test]
fn known_answers() {
    assert_eq!(pcg4d([0, 0, 0, 0]), [0x0f02f829, 0x2d568769, 0x32b0c43b, 0xd32548ea]);
    assert_eq!(pcg4d([1, 2, 3, 4]), [0x3622cd16, 0xf11471d8, 0xe1109b3f, 0x02b94c2f]);
    assert_eq!(hash(0, 0, 0, 0), 0x464c21a5);
    assert_eq!(hash(42, 7, 1000, 3), 0x7d89cbff);
    assert_eq!(hash(u32::MAX, u32::MAX, u32::MAX, u32::MAX), 0xf6e87787);
}

#[test]
fn bits_are_balanced_whichever_key_word_varies() {
    // Every output bit is set about half the time over keys that differ in one word only. The
    // random actions take two bits at a time from all 32, so a weak low bit would bias the walk
    // (bare pcg4d sets bit 0 in 75% of words when only the counter varies).
    let n = 1u32 << 16;
    type Key = fn(u32) -> [u32; 4];
    let keys: [(&str, Key); 4] = [
        ("seed", |c| [c, 3, 5, 0]),
        ("stream", |c| [7, c, 5, 0]),
        ("counter", |c| [7, 3, c, 0]),
        ("draw", |c| [7, 3, 5, c]),
    ];
    // 5 standard deviations of a fair coin over n flips.
    let tol = 5.0 * 0.5 / (n as f64).sqrt();
    for (name, key) in keys {
        let mut ones = [0u32; 32];
        for c in 0..n {
            let [s, st, co, d] = key(c);
            let w = hash(s, st, co, d);
            for (b, count) in ones.iter_mut().enumerate() {
                *count += (w >> b) & 1;
            }
        }
        for (b, &count) in ones.iter().enumerate() {
            let frac = count as f64 / n as f64;
            assert!((frac - 0.5).abs() < tol, "varying {name}: bit {b} set {frac:.4} of the time");
        }
    }
}

#[test]
fn draws_of_one_key_are_unrelated() {
    let same = (0..1u32 << 16).filter(|&c| hash(1, 2, c, 0) == hash(1, 2, c, 1)).count();
    assert_eq!(same, 0);
}

#[test]
fn unit_and_below_are_uniform_enough() {
    let n = 1 << 16;
    let mean: f64 = (0..n).map(|c| unit_f32(hash(3, 0, c, 0)) as f64).sum::<f64>() / n as f64;
    assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
    let mut counts = [0u32; 4];
    for c in 0..n {
        counts[below(hash(3, 1, c, 0), 4) as usize] += 1;
    }
    for &k in &counts {
        assert!((k as f64 / n as f64 - 0.25).abs() < 0.01, "{counts:?}");
    }
}

fn matches_the_cpu(device: &Device) {
    let count = 1 << 20;
    for (seed, counter, draws, n) in
        [(0u32, 0u32, 6u32, 1u32), (0xdead_beef, 12345, 1, 0xffff_fff0), (7, u32::MAX, 16, 1281)]
    {
        let want = rng_test(count, seed, counter, draws, n);
        let got = mazerl::kernels::rng_test::rng_test(device, count, seed, counter, draws, n)
            .expect("rng_test kernel");
        if let Some(i) = want.iter().zip(&got).position(|(a, b)| a != b) {
            panic!(
                "seed {seed} counter {counter}: word {i} differs: cpu {:#010x} gpu {:#010x} ({})",
                want[i],
                got[i],
                if i < count as usize { "hash" } else { "below" }
            );
        }
    }
}
test_device!(matches_the_cpu_over_a_million_keys, matches_the_cpu);
