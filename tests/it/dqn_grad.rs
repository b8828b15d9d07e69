//! The DQN backward pass against finite differences of its own loss, for every encoding and loss,
//! with and without double DQN targets. The CPU mirror is the reference the GPU kernel is held to,
//! so its gradient must be right.

use crate::common;

use mazerl::env::{ENTRY_CELL, ENTRY_GOAL};
use mazerl::kernels::cpu::dqn_train::{
    forward, minibatch_grad, mirror, Acts, DqnCtx, Input, NetLayout, Scratch, REPLAY_WORDS,
};
use mazerl::kernels::dqn_train::DqnTrainData;
use mazerl::rng::Stream;
use mazerl::settings::dqn::{batch_data, DqnRun};
use mazerl::settings::DqnSettings;

/// The loss to check.
#[derive(Clone, Copy, Debug)]
enum Loss {
    Mse,
    Huber(f32),
}

/// A batch of one agent whose replay holds `n` random valid transitions; returns the data, the
/// agent's replay region and the minibatch (replay indices).
fn setup(cfg: &DqnSettings, seed: u32) -> (DqnTrainData, Vec<u32>, Vec<u32>) {
    let maze = common::ascii(&["S..#...", ".#.#.#.", ".#...#.", ".####..", "......G"]);
    let data = batch_data(&[maze], &[DqnRun { settings: cfg, seed: 11, stream: 0 }]).unwrap();
    let mut rng = Stream::new(seed, 7);
    let n = 64u32;
    let desc = data.set.descs[0];
    let w = REPLAY_WORDS;
    let mut replay = vec![0u32; w * (cfg.buffer + cfg.holdout) as usize];
    let mut goals = 0;
    for i in 0..n as usize {
        let cell = data.set.open[rng.below(desc.n_open) as usize];
        let a = rng.below(4);
        let entry = data.set.trans[(desc.trans_offset + cell * 4 + a) as usize];
        goals += (entry & ENTRY_GOAL != 0) as u32;
        replay[w * i] = cell | a << 24;
        // Maze slot 0 and the move's flags (the next cell is read back from the table).
        replay[w * i + 1] = entry & !ENTRY_CELL;
        // Consecutive clocks: n-step targets chain through them (the gradient does not care
        // that the cells do not connect).
        replay[w * i + 2] = i as u32;
    }
    assert!(entry_cells_valid(&replay[..w * n as usize], w));
    let _ = goals;
    let samples = (0..cfg.batch_size).map(|_| rng.below(n)).collect();
    (data, replay, samples)
}

fn entry_cells_valid(r: &[u32], w: usize) -> bool {
    r.chunks(w).all(|t| (t[0] & ENTRY_CELL) < 35 && (t[1] & ENTRY_CELL) == 0)
}

fn check(enc: &str, loss: Loss, double_q: bool, n_step: u32) {
    let cfg = DqnSettings {
        hidden: 7,
        batch_size: 12,
        buffer: 64,
        holdout: 0,
        encoding: enc.into(),
        mse: matches!(loss, Loss::Mse),
        huber: if let Loss::Huber(d) = loss { d } else { 1.0 },
        no_double: !double_q,
        n_step,
        gamma: 0.9,
        q_init: 0.3,
        ..DqnSettings::default()
    };
    let (mut data, replay, samples) = setup(&cfg, 5);
    let ap = data.agents[0];
    let p = data.params;
    let l = NetLayout::new(p.in_dim, ap.hidden);
    let pn = l.len;
    // A generic point: biases start at 0, and with the coords encoding the start cell's input is
    // (0, 0), which would put its pre-activations exactly on ReLU's kink, where finite differences
    // see half a slope. And a target network different from the online one, so the two roles
    // cannot be swapped unseen.
    let mut rng = Stream::new(3, 3);
    for i in (l.b1..l.w2).chain(l.b2..l.w3).chain(l.b3..pn) {
        data.net[i] = 0.2 * (rng.unit_f32() - 0.3);
    }
    for w in &mut data.net[pn..2 * pn] {
        *w += 0.1 * (rng.unit_f32() - 0.5);
    }
    let set = data.set.clone();
    let feat = data.feat.clone();
    let cx = DqnCtx { p: &p, ap: &ap, set: set.tables(), feat: &feat, l };
    let mut sc = Scratch::default();
    sc.cells = samples.clone();
    let mut net = data.net.clone();
    let mean_loss = |net: &mut Vec<f32>, sc: &mut Scratch| {
        minibatch_grad(net, &replay, &cx, sc) as f64 * ap.inv_batch as f64
    };
    let base = mean_loss(&mut net, &mut sc);
    assert!(base > 0.0, "a zero loss checks nothing");
    let grad: Vec<f32> = net[2 * pn..3 * pn].to_vec();
    // Parameters with a gradient: all but the W1 rows of unsampled cells (one-hot).
    let sampled: Vec<usize> =
        samples.iter().map(|&i| (replay[REPLAY_WORDS * i as usize] & ENTRY_CELL) as usize).collect();
    let params: Vec<usize> =
        (0..pn).filter(|&i| enc != "onehot" || i >= l.b1 || sampled.contains(&(i / l.h))).collect();
    let eps = 2e-4f32;
    let (mut dot, mut nf, mut ng, mut bad) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    for &i in &params {
        let orig = net[i];
        net[i] = orig + eps;
        let up = mean_loss(&mut net, &mut sc);
        net[i] = orig - eps;
        let down = mean_loss(&mut net, &mut sc);
        net[i] = orig;
        let fd = (up - down) / (2.0 * eps as f64);
        let g = grad[i] as f64;
        dot += fd * g;
        nf += fd * fd;
        ng += g * g;
        if (fd - g).abs() > 2e-2 * fd.abs().max(g.abs()) + 2e-4 {
            bad += 1;
        }
    }
    let cos = dot / (nf.sqrt() * ng.sqrt()).max(1e-30);
    assert!(ng > 0.0, "zero gradient");
    assert!(cos > 0.9995, "{enc:?} {loss:?} double={double_q}: cosine(fd, grad) = {cos}");
    assert!(
        (nf.sqrt() / ng.sqrt() - 1.0).abs() < 1e-2,
        "{enc:?}: |fd| {} vs |grad| {}",
        nf.sqrt(),
        ng.sqrt()
    );
    // ReLU kinks within eps of a pre-activation may spoil a few single entries, never many.
    assert!(bad * 50 <= params.len(), "{enc:?} {loss:?}: {bad} of {} entries off", params.len());
}

#[test]
fn onehot_mse() {
    check("onehot", Loss::Mse, false, 1);
}

#[test]
fn onehot_huber_double() {
    check("onehot", Loss::Huber(0.2), true, 4);
}

#[test]
fn sensors_mse_double() {
    check("sensors", Loss::Mse, true, 1);
}

#[test]
fn coords_huber() {
    check("coords", Loss::Huber(0.5), false, 3);
}

/// The layer `z[j] = b[j] + w[0][j] x[0] + w[1][j] x[1] + ...` as the kernel's thread `j` runs
/// it: one serial loop per output.
fn serial_layer(w: &[f32], b: &[f32], x: &[f32], n_out: usize) -> Vec<f32> {
    (0..n_out)
        .map(|j| {
            let mut z = b[j];
            for (k, &xk) in x.iter().enumerate() {
                z += w[k * n_out + j] * xk;
            }
            z
        })
        .collect()
}

fn relu(z: &[f32]) -> Vec<f32> {
    z.iter().map(|&z| if z > 0.0 { z } else { 0.0 }).collect()
}

/// The single-sample forward pass (what picks every action and walks every greedy path) against
/// the serial loops it unrolls into register blocks, bit for bit, at every width and for both
/// kinds of input. Its activations start as NaN, so an output it never writes cannot pass. Widths
/// whose last block was more than 8 lanes wide (9-15, 25-31, ...) once went uncomputed.
#[test]
fn forward_pass_equals_the_serial_loops_at_every_width() {
    let mut rng = Stream::new(11, 0);
    for h in 1..=64u32 {
        for dense in [false, true] {
            let d = if dense { 7 } else { 5 };
            let l = NetLayout::new(d, h);
            let th: Vec<f32> = (0..l.len).map(|_| rng.unit_f32() * 2.0 - 1.0).collect();
            let x: Vec<f32> = (0..d).map(|_| rng.unit_f32()).collect();
            let hu = h as usize;
            let z1 = if dense {
                serial_layer(&th[l.w1..l.b1], &th[l.b1..l.w2], &x, hu)
            } else {
                (0..hu).map(|j| th[l.b1 + j] + th[l.w1 + 3 * hu + j]).collect()
            };
            let a1 = relu(&z1);
            let a2 = relu(&serial_layer(&th[l.w2..l.b2], &th[l.b2..l.w3], &a1, hu));
            let q = serial_layer(&th[l.w3..l.b3], &th[l.b3..], &a2, 4);
            let nan = [f32::NAN; mazerl::kernels::layout::HMAX as usize];
            let mut acts = Acts { z1: nan, a1: nan, z2: nan, a2: nan, q: [f32::NAN; 4] };
            forward(&th, &l, if dense { Input::Dense(&x) } else { Input::OneHot(3) }, &mut acts);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let what = format!("h = {h}, dense = {dense}");
            assert_eq!(bits(&acts.a1[..hu]), bits(&a1), "{what}: layer 1");
            assert_eq!(bits(&acts.a2[..hu]), bits(&a2), "{what}: layer 2");
            assert_eq!(bits(&acts.q), bits(&q), "{what}: Q-values");
        }
    }
}

/// The fast path's minibatch gradient (blocked products, distinct inputs, the target cache)
/// against the plain mirror's, bit for bit, at every width from 1 to 64 for each encoding, both
/// losses and both kinds of target: the gradient region, the summed loss, and the networks
/// untouched.
#[test]
fn fast_gradient_equals_the_mirrors_at_every_width() {
    let cases = [
        ("onehot", Loss::Huber(0.2), true, 3),
        ("coords", Loss::Mse, false, 1),
        ("sensors", Loss::Huber(0.5), true, 2),
    ];
    for (enc, loss, double_q, n_step) in cases {
        for h in 1..=64u32 {
            let cfg = DqnSettings {
                hidden: h,
                batch_size: [13, 64, 1, 8][h as usize % 4],
                buffer: 64,
                holdout: 0,
                encoding: enc.into(),
                mse: matches!(loss, Loss::Mse),
                huber: if let Loss::Huber(d) = loss { d } else { 1.0 },
                no_double: !double_q,
                n_step,
                gamma: 0.9,
                ..DqnSettings::default()
            };
            let (mut data, replay, samples) = setup(&cfg, h);
            let (ap, p) = (data.agents[0], data.params);
            let l = NetLayout::new(p.in_dim, ap.hidden);
            let mut rng = Stream::new(h, 9);
            for w in &mut data.net[..2 * l.len] {
                *w = rng.unit_f32() - 0.45;
            }
            let (set, feat) = (data.set.clone(), data.feat.clone());
            let cx = DqnCtx { p: &p, ap: &ap, set: set.tables(), feat: &feat, l };
            let mut sc = Scratch::default();
            sc.cells = samples.clone();
            let mut fast = data.net.clone();
            let fast_loss = minibatch_grad(&mut fast, &replay, &cx, &mut sc);
            let mut wg = mirror::Workgroup::with_samples(&samples);
            let mut plain = data.net.clone();
            let plain_loss = mirror::minibatch_grad(&mut wg, &mut plain, &replay, &cx);
            let what = format!("{enc} h = {h} batch {}", cfg.batch_size);
            assert_eq!(
                fast_loss.to_bits(),
                plain_loss.to_bits(),
                "{what}: loss {fast_loss} against {plain_loss}"
            );
            if let Some(i) = (0..fast.len()).find(|&i| fast[i].to_bits() != plain[i].to_bits()) {
                panic!(
                    "{what}: word {i} (parameter {} of {}) fast {} mirror {}",
                    i % l.len,
                    l.len,
                    fast[i],
                    plain[i]
                );
            }
        }
    }
}
