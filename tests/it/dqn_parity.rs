//! The plain CPU mirror of `shaders/dqn_train.wgsl` (`DqnTrain::reference`) against every device:
//! one test body per case, run on the CPU device (the fast path) and on the GPU, each with other
//! dispatch lengths than the reference's. The fast path must give the mirror's bits with either
//! optimiser.
//!
//! With SGD every operation of the kernel is exactly rounded and done in the mirror's order
//! (products never fused, see `src/kernels/cpu/dqn_train.rs`), so states, replay memories, curves and
//! every weight must agree **bit for bit**. Adam adds `sqrt` and a division, which Vulkan only
//! bounds (sqrt inherits 1/inversesqrt's precision, division 2.5 ulp); its weights are held to a
//! relative tolerance of 1e-5 and everything integer still to equality. (On llvmpipe both are
//! exactly rounded, and the Adam runs are bit-exact too; the tolerance is for other GPUs.)

use crate::common::{self, test_device};

use mazerl::dqn::DqnBatch;
use mazerl::env::encoding::ViewTable;
use mazerl::env::ENTRY_CELL;
use mazerl::kernels::cpu::common::env::pool_maze;
use mazerl::kernels::cpu::dqn_train::REPLAY_WORDS;
use mazerl::kernels::dqn_train::{DqnTrain, DqnTrainData};
use mazerl::kernels::Device;
use mazerl::maze::{GenOptions, Maze};
use mazerl::settings::dqn::{batch_data, DqnRun};
use mazerl::settings::DqnSettings;

fn mazes() -> Vec<Maze> {
    vec![
        common::ascii(&["S..#...", ".#.#.#.", ".#...#.", ".####..", "......G"]),
        common::ascii(&["S....#...", ".###.#.#.", "...#...#G"]),
    ]
}

/// Networks that vary every per-network setting; `sgd` picks the optimiser family.
fn settings(n: usize, sgd: bool) -> Vec<DqnSettings> {
    // 10 and 30 end in a partial register block of more than 8 lanes (blocks of 16, then 8),
    // a tail the CPU's single-sample pass once left uncomputed.
    let widths = [1, 7, 33, 64, 10, 30, 5, 20];
    (0..n)
        .map(|i| {
            let mut s = DqnSettings {
                hidden: widths[i % widths.len()],
                batch_size: [8, 3, 16, 1][i % 4],
                buffer: [64, 500, 37][i % 3],
                holdout: [16, 0, 5][i % 3],
                learn_start: [16, 40][i % 2],
                train_every: [1, 2, 3][i % 3],
                no_double: i % 2 != 1,
                stop_at_converged: i % 7 == 2,
                n_step: [1, 3, 8][i % 3],
                updates_per_step: [1, 1, 2, 1][i % 4],
                grad_clip: (i % 5 == 3).then_some(0.05),
                weight_decay: if i % 5 == 4 { 1e-3 } else { 0.0 },
                gamma: [0.9, 0.99, 0.5][i % 3],
                epsilon: 0.5,
                q_init: [0.0, 0.5][i % 2],
                // No fixed tail, fixed from episode 1 on, from the start, from episode 900.
                fixed_tail: [0.0, 0.999, 1.0, 0.1][i % 4],
                max_steps: [40, 400][i % 2],
                iterations: 1000,
                ..DqnSettings::default()
            };
            if i % 4 == 1 {
                s.tau = Some(0.05);
            } else {
                s.target_update = 7;
            }
            if i % 3 == 2 {
                s.huber = 0.3;
            } else {
                s.mse = true;
            }
            match i % 5 {
                0 => (s.epsilon_decay, s.epsilon_min) = (Some(1e-3), 0.05),
                1 => s.epsilon_fixed = true,
                2 => (s.epsilon_linear, s.epsilon_min) = (Some(300), 0.1),
                3 => (s.adaptive_epsilon, s.epsilon_min) = (Some(0.2), 0.05),
                _ => s.no_epsilon = true,
            }
            (s.lr_min, s.lr_decay_steps) = if i % 2 == 0 { (1e-4, 150) } else { (0.0, 0) };
            if sgd {
                (s.optimizer, s.lr) = ("sgd".into(), 0.05);
            } else {
                s.lr = 3e-3;
            }
            s
        })
        .collect()
}

/// The batch of `settings` (seed `seed`, network `i` on stream `i`) on `mazes`, each setting
/// given the shared ones of `shared`.
fn data(
    mazes: &[Maze],
    settings: &[DqnSettings],
    shared: impl Fn(&mut DqnSettings),
    seed: u32,
) -> DqnTrainData {
    let settings: Vec<DqnSettings> = settings
        .iter()
        .map(|s| {
            let mut s = s.clone();
            shared(&mut s);
            s
        })
        .collect();
    let runs: Vec<DqnRun<'_>> =
        settings.iter().enumerate().map(|(i, s)| DqnRun { settings: s, seed, stream: i as u32 }).collect();
    batch_data(mazes, &runs).unwrap()
}

/// `steps` steps of a batch, `per_dispatch` at a time.
fn run(mut batch: impl FnMut(u32) -> mazerl::Result<()>, steps: u32, per_dispatch: u32) {
    let mut done = 0;
    while done < steps {
        let k = per_dispatch.min(steps - done);
        batch(k).unwrap();
        done += k;
    }
}

fn first_diff<T: PartialEq>(a: &[T], b: &[T]) -> Option<usize> {
    (0..a.len().max(b.len())).find(|&i| a.get(i) != b.get(i))
}

/// One parity case: `n` networks with `encoding`, random or fixed starts, SGD or Adam, on
/// `maze_count` mazes, in GPU chunks of `chunk`, for `steps` steps: the device's run (dispatches of
/// 11 steps) against the mirror's (dispatches of 37).
struct Case {
    n: usize,
    encoding: &'static str,
    random_start: bool,
    sgd: bool,
    maze_count: usize,
    chunk: usize,
    steps: u32,
}

fn parity(device: &Device, c: Case) {
    let d = data(
        &mazes()[..c.maze_count],
        &settings(c.n, c.sgd),
        |s| {
            s.encoding = c.encoding.into();
            s.fixed_start = !c.random_start;
            s.check_every = 3;
        },
        3,
    );
    parity_of(device, d, c.encoding, c.sgd, c.chunk, c.steps);
}

/// The batch `d` on `device` in GPU chunks of `chunk`, `steps` steps in dispatches of 11, against
/// the mirror's run in dispatches of 37: states, replay, curves and networks.
fn parity_of(device: &Device, d: DqnTrainData, enc: &str, sgd: bool, chunk: usize, steps: u32) {
    let mut cpu = DqnTrain::reference(d.clone()).unwrap();
    let mut gpu = DqnBatch::with_chunk_limit(device, d, chunk).unwrap();
    run(|k| cpu.run(k), steps, 37);
    run(|k| gpu.run(k), steps, 11);
    let (cs, gs) = (cpu.states().unwrap(), gpu.states().unwrap());
    for (i, (c, g)) in cs.iter().zip(&gs).enumerate() {
        assert_eq!(c, g, "agent {i} state ({enc:?}, sgd={sgd})");
    }
    assert!(
        cs.iter().all(|s| s.updates > 0),
        "every agent must have trained: {:?}",
        cs.iter().map(|s| s.updates).collect::<Vec<_>>()
    );
    // Terminal targets and episode ends must be covered too.
    let goals: u32 = cs.iter().map(|s| s.goals).sum();
    assert!(
        goals > 0 && cs.iter().any(|s| s.episodes > 2),
        "no agent reached a goal: the run checks too little"
    );
    let (cr, gr) = (cpu.replay().unwrap(), gpu.replay().unwrap());
    assert_eq!(first_diff(&cr, &gr), None, "replay memories differ");
    let (cc, gc) = (cpu.curves().unwrap(), gpu.curves().unwrap());
    assert_eq!(first_diff(&cc, &gc), None, "learning curves differ");
    assert_nets(device, sgd, &cpu.nets().unwrap(), &gpu.nets().unwrap());
}

/// The device's network words `gn` against the mirror's `cn`: bit for bit with SGD or on the CPU
/// (the fast path), within Adam's GPU tolerance otherwise (see the module docs).
fn assert_nets(device: &Device, sgd: bool, cn: &[f32], gn: &[f32]) {
    assert_eq!(cn.len(), gn.len());
    if sgd || device.gpu_context().is_none() {
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        if let Some(i) = first_diff(&bits(cn), &bits(gn)) {
            panic!("network word {i}: mirror {} {} {}", cn[i], device.kind(), gn[i]);
        }
    } else {
        for (i, (c, g)) in cn.iter().zip(gn).enumerate() {
            assert!(
                (c - g).abs() <= 1e-5 * c.abs().max(g.abs()) + 1e-7,
                "network word {i}: mirror {c} gpu {g}"
            );
        }
    }
}

fn sgd_onehot(device: &Device) {
    let c = Case {
        n: 6,
        encoding: "onehot",
        random_start: false,
        sgd: true,
        maze_count: 1,
        chunk: usize::MAX,
        steps: 300,
    };
    parity(device, c);
}
test_device!(sgd_onehot_bit_exact, sgd_onehot);

fn sgd_sensors(device: &Device) {
    let c = Case {
        n: 7,
        encoding: "sensors",
        random_start: true,
        sgd: true,
        maze_count: 2,
        chunk: usize::MAX,
        steps: 300,
    };
    parity(device, c);
}
test_device!(sgd_sensors_random_start_two_mazes, sgd_sensors);

/// Agents training on 70 mazes in turn: maze slots past the 6 bits a stored transition once had
/// (the slot is read back for every sample and bootstrap).
fn sgd_seventy_mazes(device: &Device) {
    let mazes =
        Maze::generate_pool(&GenOptions { braid: Some(1.0), ..GenOptions::new(5, 5, 4) }, 70).unwrap();
    let d = data(
        &mazes,
        &settings(3, true),
        |s| {
            s.encoding = "sensors".into();
            s.max_steps = 6;
        },
        9,
    );
    let mut cpu = DqnTrain::reference(d.clone()).unwrap();
    run(|k| cpu.run(k), 700, 100);
    let replay = cpu.replay().unwrap();
    assert!(
        replay.chunks(REPLAY_WORDS).any(|r| r[1] & ENTRY_CELL >= 64),
        "no stored transition on a maze past the 64th: the run checks too little"
    );
    parity_of(device, d, "sensors", true, usize::MAX, 700);
}
test_device!(sgd_sensors_seventy_mazes_in_turn, sgd_seventy_mazes);

/// Agents on a pool: each iteration's maze drawn by the counter RNG of the agent's seed, stream
/// and iteration (the environments' `pool_maze`), the same on every device and whatever else is
/// in the batch.
fn sgd_pool(device: &Device) {
    let mazes =
        Maze::generate_pool(&GenOptions { braid: Some(1.0), ..GenOptions::new(7, 5, 2) }, 40).unwrap();
    let shared = |s: &mut DqnSettings| {
        s.encoding = "sensors".into();
        s.max_steps = 8;
        s.pool = Some(40);
        s.pool_size = "7x5".into();
        s.stop_at_converged = false;
    };
    let all = settings(3, true);
    let d = data(&mazes, &all, shared, 5);
    let mut cpu = DqnTrain::reference(d.clone()).unwrap();
    run(|k| cpu.run(k), 400, 100);
    let states = cpu.states().unwrap();
    let replay = cpu.replay().unwrap();
    for (i, (s, ap)) in states.iter().zip(&d.agents).enumerate() {
        assert!(s.episodes > 20, "agent {i}: {} episodes check too little", s.episodes);
        assert_eq!(s.maze_cur, pool_maze(40, ap.seed, ap.stream, s.episodes), "agent {i}'s maze");
        // Agent i alone in a batch (same seed and stream) trains the same.
        let mut s1 = all[i].clone();
        shared(&mut s1);
        let one = batch_data(&mazes, &[DqnRun { settings: &s1, seed: 5, stream: i as u32 }]).unwrap();
        let mut alone = DqnTrain::reference(one).unwrap();
        run(|k| alone.run(k), 400, 400);
        assert_eq!(alone.states().unwrap()[0], *s, "agent {i} alone");
    }
    let slots: std::collections::BTreeSet<u32> =
        replay.chunks(REPLAY_WORDS).map(|r| r[1] & ENTRY_CELL).collect();
    assert!(slots.len() > 10, "the pool's mazes must be visited: {slots:?}");
    parity_of(device, d, "sensors", true, usize::MAX, 400);
}
test_device!(sgd_sensors_on_a_pool, sgd_pool);

/// The view encoding (5 x 5 around the agent, flattened: 50 inputs) on a pool: its inputs are
/// the environment's views, and every device trains the mirror's bits.
fn sgd_view(device: &Device) {
    let mazes =
        Maze::generate_pool(&GenOptions { braid: Some(0.5), ..GenOptions::new(9, 7, 8) }, 12).unwrap();
    let d = data(
        &mazes,
        &settings(3, true),
        |s| {
            s.encoding = "view".into();
            s.view_size = 5;
            s.max_steps = 12;
            s.pool = Some(12);
            s.pool_size = "9x7".into();
            s.stop_at_converged = false;
        },
        4,
    );
    assert_eq!(d.params.in_dim, 50);
    let view = ViewTable::new(&mazes, 5).unwrap();
    let mut bytes = vec![0u8; 50];
    for (m, maze) in mazes.iter().enumerate() {
        for cell in 0..maze.len() {
            view.write(m, cell as u32, &mut bytes);
            let row = &d.feat[(m * d.params.cells as usize + cell) * 50..][..50];
            assert!(row.iter().zip(&bytes).all(|(&x, &b)| x == b as f32), "maze {m} cell {cell}");
        }
    }
    parity_of(device, d, "view", true, usize::MAX, 300);
}
test_device!(sgd_view_on_a_pool, sgd_view);

fn adam_coords(device: &Device) {
    let c = Case {
        n: 5,
        encoding: "coords",
        random_start: true,
        sgd: false,
        maze_count: 1,
        chunk: usize::MAX,
        steps: 300,
    };
    parity(device, c);
}
test_device!(adam_coords_random_start_within_tolerance, adam_coords);

fn adam_chunked(device: &Device) {
    let c = Case {
        n: 9,
        encoding: "onehot",
        random_start: true,
        sgd: false,
        maze_count: 1,
        chunk: 4,
        steps: 200,
    };
    parity(device, c);
}
test_device!(adam_onehot_chunked, adam_chunked);

/// Wide networks with full minibatches: more passes than the kernel's workgroup memory holds at
/// once, so the bootstrap states run in chunks, then the samples in chunks each followed by its
/// backward pass, whose gradient sums carry over from chunk to chunk (and a one-hot row's samples
/// fall in both chunks).
fn wide_full_minibatches(device: &Device) {
    let wide = |hidden, batch_size, no_double| DqnSettings {
        hidden,
        batch_size,
        no_double,
        optimizer: "sgd".into(),
        lr: 0.02,
        buffer: 300,
        holdout: 0,
        learn_start: 16,
        target_update: 9,
        n_step: 2,
        epsilon_fixed: true,
        epsilon: 0.4,
        max_steps: 30,
        iterations: 1000,
        ..DqnSettings::default()
    };
    for enc in ["onehot", "sensors"] {
        // Passes a chunk (2048 / h): 62 and 51, so each minibatch's samples take two chunks.
        let nets = [wide(33, 64, false), wide(40, 52, true)];
        let d = data(&mazes()[..1], &nets, |s| s.encoding = enc.into(), 5);
        parity_of(device, d, enc, true, usize::MAX, 120);
    }
}
test_device!(sgd_wide_networks_full_minibatches_in_chunks, wide_full_minibatches);

fn alternate_starts(device: &Device) {
    let d = data(&mazes()[..1], &settings(4, true), |s| s.alternate_starts = true, 3);
    let mut cpu = DqnTrain::reference(d.clone()).unwrap();
    let mut gpu = DqnBatch::new(device, d).unwrap();
    run(|k| cpu.run(k), 300, 50);
    run(|k| gpu.run(k), 300, 13);
    let (cs, gs) = (cpu.states().unwrap(), gpu.states().unwrap());
    assert_eq!(cs, gs);
    assert!(cs.iter().any(|s| s.episodes > 3), "episodes must end to alternate");
    assert_eq!(first_diff(&cpu.replay().unwrap(), &gpu.replay().unwrap()), None);
}
test_device!(sgd_onehot_alternate_starts, alternate_starts);

/// Early stopping: networks that find the shortest path stop there, on every device alike.
fn stop_at_converged(device: &Device) {
    let maze = common::ascii(&["S..#.", ".#...", "...#G"]);
    let s = DqnSettings {
        hidden: 8,
        gamma: 0.9,
        lr: 3e-3,
        epsilon_decay: Some(2e-3),
        epsilon_min: 0.05,
        batch_size: 8,
        buffer: 2000,
        learn_start: 16,
        target_update: 50,
        stop_at_converged: true,
        max_steps: 40,
        iterations: 150,
        check_every: 2,
        ..DqnSettings::default()
    };
    let d = data(std::slice::from_ref(&maze), &vec![s; 8], |_| {}, 11);
    let mut cpu = DqnTrain::reference(d.clone()).unwrap();
    let mut gpu = DqnBatch::new(device, d).unwrap();
    run(|k| cpu.run(k), 6000, 500);
    run(|k| gpu.run(k), 6000, 300);
    let (cs, gs) = (cpu.states().unwrap(), gpu.states().unwrap());
    for (i, (c, g)) in cs.iter().zip(&gs).enumerate() {
        assert_eq!(c, g, "agent {i} state");
    }
    let stopped: Vec<&_> = cs.iter().filter(|s| s.done != 0 && s.episodes < 150).collect();
    assert!(
        !stopped.is_empty(),
        "no network stopped early: {:?}",
        cs.iter().map(|s| s.episodes).collect::<Vec<_>>()
    );
    for s in &stopped {
        // Stopped at the check that converged: its episode count is that check's.
        assert_eq!(s.conv_episode, s.episodes, "{s:?}");
        assert_eq!(s.greedy_len, 6, "{s:?}");
    }
    assert_nets(device, false, &cpu.nets().unwrap(), &gpu.nets().unwrap());
}
test_device!(stop_at_converged_ends_training_at_the_check_on_every_device, stop_at_converged);
