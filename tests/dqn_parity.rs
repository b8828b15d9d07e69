//! CPU mirror vs `shaders/dqn_train.wgsl`, one test body for both backends.
//!
//! With SGD every operation of the kernel is exactly rounded and done in the mirror's order
//! (products never fused, see `src/cpu/dqn_train.rs`), so states, replay memories, curves and
//! every weight must agree **bit for bit**. Adam adds `sqrt` and a division, which Vulkan only
//! bounds (sqrt inherits 1/inversesqrt's precision, division 2.5 ulp); its weights are held to a
//! relative tolerance of 1e-5 and everything integer still to equality. (On llvmpipe both are
//! exactly rounded, and the Adam runs are bit-exact too; the tolerance is for other GPUs.)

mod common;

use mazerl::dqn::{
    CpuDqnBatch, DqnBackend, DqnBatchConfig, DqnBatchData, DqnConfig, Encoding, Loss, Optimizer, TargetUpdate,
};
use mazerl::env::StartMode;
use mazerl::gpu::dqn_train::GpuDqnBatch;
use mazerl::maze::Maze;
use mazerl::qlearn::EpsilonSchedule;

fn mazes() -> Vec<Maze> {
    vec![
        common::ascii(&["S..#...", ".#.#.#.", ".#...#.", ".####..", "......G"]),
        common::ascii(&["S....#...", ".###.#.#.", "...#...#G"]),
    ]
}

/// Agents that vary every per-agent setting; `sgd` picks the optimiser family.
fn configs(n: usize, sgd: bool, maze_count: u32) -> Vec<DqnConfig> {
    let widths = [1, 7, 33, 64, 5, 20];
    (0..n)
        .map(|i| {
            let base = DqnConfig {
                hidden: widths[i % widths.len()],
                batch_size: [8, 3, 16, 1][i % 4],
                buffer: [64, 500, 37][i % 3],
                holdout: [16, 0, 5][i % 3],
                learn_start: [16, 40][i % 2],
                train_every: [1, 2, 3][i % 3],
                target: if i % 4 == 1 {
                    TargetUpdate::Soft { tau: 0.05 }
                } else {
                    TargetUpdate::Hard { every: 7 }
                },
                double_q: i % 2 == 1,
                stop_at_converged: i % 7 == 2,
                n_step: [1, 3, 8][i % 3],
                updates_per_step: [1, 1, 2, 1][i % 4],
                loss: if i % 3 == 2 { Loss::Huber { delta: 0.3 } } else { Loss::Mse },
                grad_clip: (i % 5 == 3).then_some(0.05),
                weight_decay: if i % 5 == 4 { 1e-3 } else { 0.0 },
                gamma: [0.9, 0.99, 0.5][i % 3],
                epsilon: 0.5,
                epsilon_schedule: [
                    EpsilonSchedule::Decay { decay: 1e-3, min: 0.05 },
                    EpsilonSchedule::Fixed,
                    EpsilonSchedule::Linear { steps: 300, min: 0.1 },
                    EpsilonSchedule::Adaptive { rate: 0.2, min: 0.05 },
                    EpsilonSchedule::None,
                ][i % 5],
                q_init: [0.0, 0.5][i % 2],
                // No fixed tail, fixed from episode 1 on, from the start, from episode 900.
                fixed_tail: [0.0, 0.999, 1.0, 0.1][i % 4],
                max_steps: [40, 400][i % 2],
                episodes: 1000,
                seed: 3,
                stream: i as u32,
                maze: 0,
                maze_count,
                ..DqnConfig::default()
            };
            let lr_decay = (i % 2 == 0).then_some(mazerl::dqn::LrDecay { min: 1e-4, steps: 150 });
            if sgd {
                DqnConfig { optimizer: Optimizer::Sgd, lr: 0.05, lr_decay, ..base }
            } else {
                DqnConfig { lr: 3e-3, lr_decay, ..base }
            }
        })
        .collect()
}

fn run(batch: &mut dyn DqnBackend, steps: u32, per_dispatch: u32) {
    let mut done = 0;
    while done < steps {
        let k = per_dispatch.min(steps - done);
        batch.run(k).unwrap();
        done += k;
    }
}

fn first_diff<T: PartialEq>(a: &[T], b: &[T]) -> Option<usize> {
    (0..a.len().max(b.len())).find(|&i| a.get(i) != b.get(i))
}

fn parity(n: usize, enc: Encoding, start: StartMode, sgd: bool, maze_count: u32, chunk: usize, steps: u32) {
    let Some(ctx) = common::gpu() else { return };
    let cfgs = configs(n, sgd, maze_count);
    let batch = DqnBatchConfig { encoding: enc, start, check_every: 3, ..DqnBatchConfig::default() };
    let data = DqnBatchData::new(&mazes()[..maze_count as usize], &cfgs, &batch).unwrap();
    let mut cpu = CpuDqnBatch::new(data.clone());
    let mut gpu = GpuDqnBatch::with_chunk_limit(ctx, data.clone(), chunk).unwrap();
    run(&mut cpu, steps, 37);
    run(&mut gpu, steps, 11);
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
    let (cn, gn) = (cpu.nets().unwrap(), gpu.nets().unwrap());
    assert_eq!(cn.len(), gn.len());
    if sgd {
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        if let Some(i) = first_diff(&bits(&cn), &bits(&gn)) {
            panic!("network word {i}: cpu {} gpu {}", cn[i], gn[i]);
        }
    } else {
        for (i, (c, g)) in cn.iter().zip(&gn).enumerate() {
            assert!((c - g).abs() <= 1e-5 * c.abs().max(g.abs()) + 1e-7, "network word {i}: cpu {c} gpu {g}");
        }
    }
}

#[test]
fn sgd_onehot_bit_exact() {
    parity(6, Encoding::OneHot, StartMode::Fixed, true, 1, usize::MAX, 300);
}

#[test]
fn sgd_sensors_random_start_two_mazes() {
    parity(7, Encoding::Sensors, StartMode::RandomOpen, true, 2, usize::MAX, 300);
}

#[test]
fn adam_coords_random_start_within_tolerance() {
    parity(5, Encoding::Coords, StartMode::RandomOpen, false, 1, usize::MAX, 300);
}

#[test]
fn adam_onehot_chunked() {
    parity(9, Encoding::OneHot, StartMode::RandomOpen, false, 1, 4, 200);
}

#[test]
fn sgd_onehot_alternate_starts() {
    let Some(ctx) = common::gpu() else { return };
    let cfgs = configs(4, true, 1);
    let batch = DqnBatchConfig { alternate_starts: true, ..DqnBatchConfig::default() };
    let data = DqnBatchData::new(&mazes()[..1], &cfgs, &batch).unwrap();
    let mut cpu = CpuDqnBatch::new(data.clone());
    let mut gpu = GpuDqnBatch::new(ctx, data).unwrap();
    run(&mut cpu, 300, 50);
    run(&mut gpu, 300, 13);
    let (cs, gs) = (cpu.states().unwrap(), gpu.states().unwrap());
    assert_eq!(cs, gs);
    assert!(cs.iter().any(|s| s.episodes > 3), "episodes must end to alternate");
    assert_eq!(first_diff(&cpu.replay().unwrap(), &gpu.replay().unwrap()), None);
}

/// Early stopping: networks that find the shortest path stop there, on both backends alike.
#[test]
fn stop_at_converged_ends_training_at_the_check_on_both_backends() {
    let Some(ctx) = common::gpu() else { return };
    let maze = common::ascii(&["S..#.", ".#...", "...#G"]);
    let cfgs: Vec<DqnConfig> = (0..8)
        .map(|i| DqnConfig {
            hidden: 8,
            gamma: 0.9,
            lr: 3e-3,
            epsilon_schedule: EpsilonSchedule::Decay { decay: 2e-3, min: 0.05 },
            batch_size: 8,
            buffer: 2000,
            learn_start: 16,
            target: TargetUpdate::Hard { every: 50 },
            stop_at_converged: true,
            max_steps: 40,
            episodes: 150,
            seed: 11,
            stream: i,
            ..DqnConfig::default()
        })
        .collect();
    let batch = DqnBatchConfig { check_every: 2, ..DqnBatchConfig::default() };
    let data = DqnBatchData::new(std::slice::from_ref(&maze), &cfgs, &batch).unwrap();
    let mut cpu = CpuDqnBatch::new(data.clone());
    let mut gpu = GpuDqnBatch::new(ctx, data.clone()).unwrap();
    run(&mut cpu, 6000, 500);
    run(&mut gpu, 6000, 300);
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
    let (cn, gn) = (cpu.nets().unwrap(), gpu.nets().unwrap());
    for (i, (c, g)) in cn.iter().zip(&gn).enumerate() {
        assert!((c - g).abs() <= 1e-5 * c.abs().max(g.abs()) + 1e-7, "network word {i}: cpu {c} gpu {g}");
    }
}
