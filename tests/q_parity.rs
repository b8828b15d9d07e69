//! Q-learning on CPU and GPU: identical trajectories, statistics, learning curves and Q-tables,
//! bit for bit, for mixed per-agent settings. Bit-exactness holds by construction (explicit fma,
//! no device division, polynomial exp; see src/qlearn/rules.rs); any difference is a bug.

mod common;

use mazerl::env::{MazeSet, StartMode};
use mazerl::gpu::q_learn::GpuQBatch;
use mazerl::qlearn::{
    AdaptiveAlpha, AdaptiveGamma, AgentConfig, BatchConfig, CpuQBatch, EpsilonSchedule, QBackend, QBatchData,
};

/// Agent `i` of a mixed batch: every schedule, with and without the adaptive rules.
fn mixed(i: usize) -> AgentConfig {
    let schedules = [
        EpsilonSchedule::Fixed,
        EpsilonSchedule::None,
        EpsilonSchedule::Decay { decay: 0.001, min: 0.01 },
        EpsilonSchedule::Linear { steps: 3000, min: 0.05 },
        EpsilonSchedule::Adaptive { rate: 0.1, min: 0.02 },
    ];
    AgentConfig {
        alpha: [0.2, 0.5, 0.7][i % 3],
        gamma: [0.5, 0.7, 0.9, 0.99][i % 4],
        epsilon: [0.1, 0.3, 0.5][i % 3],
        epsilon_schedule: schedules[i % 5],
        adaptive_alpha: (i % 2 == 0).then_some(AdaptiveAlpha { beta: 0.5, min: 0.05 }),
        adaptive_gamma: (i % 3 == 1).then_some(AdaptiveGamma { eta: 0.01, min: 0.3, max: 0.99 }),
        q_init: [0.0, 0.5][i % 2],
        max_steps: 150,
        episodes: 12 + (i % 7) as u32,
        seed: 77,
        stream: i as u32,
        maze: 0,
    }
}

fn compare(what: &str, cpu: &mut dyn QBackend, gpu: &mut dyn QBackend) {
    let (a, b) = (cpu.states().unwrap(), gpu.states().unwrap());
    if let Some(i) = (0..a.len()).find(|&i| bytemuck::bytes_of(&a[i]) != bytemuck::bytes_of(&b[i])) {
        panic!("{what}: agent {i} state differs:\n cpu {:?}\n gpu {:?}", a[i], b[i]);
    }
    let (qa, qb) = (cpu.q_tables().unwrap(), gpu.q_tables().unwrap());
    let qa: &[u32] = bytemuck::cast_slice(&qa);
    let qb: &[u32] = bytemuck::cast_slice(&qb);
    if let Some(j) = (0..qa.len()).find(|&j| qa[j] != qb[j]) {
        panic!(
            "{what}: Q word {j} (agent {}) differs: cpu {} gpu {}",
            j / (qa.len() / a.len()),
            f32::from_bits(qa[j]),
            f32::from_bits(qb[j])
        );
    }
    assert_eq!(cpu.curves().unwrap(), gpu.curves().unwrap(), "{what}: learning curves differ");
}

fn data(maze: &mazerl::maze::Maze, n: usize, start: StartMode) -> QBatchData {
    let configs: Vec<AgentConfig> = (0..n).map(mixed).collect();
    let batch = BatchConfig { start, check_every: 2, curve_len: 16, curve_full: 8, ..BatchConfig::default() };
    QBatchData::new(MazeSet::single(maze).unwrap(), &configs, &batch).unwrap()
}

#[test]
fn cpu_and_gpu_agree_bit_for_bit() {
    let Some(ctx) = common::gpu() else { return };
    let maze = common::ascii(&["S...#......", ".##.#.####.", ".#.......#.", ".#.###.#.#.", "...#...#..G"]);
    for (n, start) in [
        (1, StartMode::Fixed),
        (63, StartMode::RandomOpen),
        (64, StartMode::Fixed),
        (65, StartMode::RandomOpen),
        (1000, StartMode::RandomOpen),
    ] {
        let d = data(&maze, n, start);
        let mut cpu = CpuQBatch::new(d.clone());
        let mut gpu = GpuQBatch::new(ctx.clone(), d).unwrap();
        // Different dispatch lengths on each side: results must not depend on them.
        for k in [37, 463, 1000] {
            cpu.run(k).unwrap();
        }
        gpu.run(500).unwrap();
        gpu.run(1000).unwrap();
        compare(&format!("{n} agents, {start:?}, mid-run"), &mut cpu, &mut gpu);
        for _ in 0..10 {
            cpu.run(1000).unwrap();
            gpu.run(1000).unwrap();
        }
        let states = cpu.states().unwrap();
        assert!(states.iter().all(|s| s.done == 1), "{n} agents: budget not spent; test too short");
        assert!(states.iter().any(|s| s.goals > 0), "{n} agents: nobody reached the goal; test too weak");
        compare(&format!("{n} agents, {start:?}, finished"), &mut cpu, &mut gpu);
    }
}

#[test]
fn chunked_gpu_batch_agrees_with_the_cpu() {
    let Some(ctx) = common::gpu() else { return };
    let maze = common::random_maze(21, 9, 0.25, 3);
    let mut d = data(&maze, 150, StartMode::RandomOpen);
    // The random maze may not connect start and goal; trajectories still have to agree.
    d.params.check_every = 1;
    let mut cpu = CpuQBatch::new(d.clone());
    let mut gpu = GpuQBatch::with_chunk_limit(ctx, d, 64).unwrap();
    for _ in 0..3 {
        cpu.run(900).unwrap();
        gpu.run(900).unwrap();
    }
    compare("150 agents in chunks of 64", &mut cpu, &mut gpu);
}

#[test]
fn one_long_run_is_split_without_losing_steps() {
    // 70 000 steps in one call: more than one dispatch may loop on some drivers (llvmpipe ends
    // shader loops after 65535 iterations), so the GPU side must split it, invisibly.
    let Some(ctx) = common::gpu() else { return };
    let maze = common::random_maze(15, 7, 0.2, 4);
    let configs: Vec<AgentConfig> =
        (0..3).map(|i| AgentConfig { episodes: 5000, max_steps: 100, ..mixed(i) }).collect();
    let batch = BatchConfig { curve_len: 8, curve_full: 4, ..BatchConfig::default() };
    let d = QBatchData::new(MazeSet::single(&maze).unwrap(), &configs, &batch).unwrap();
    let mut cpu = CpuQBatch::new(d.clone());
    let mut gpu = GpuQBatch::new(ctx, d).unwrap();
    cpu.run(70_000).unwrap();
    gpu.run(70_000).unwrap();
    let clocks: Vec<u32> = gpu.states().unwrap().iter().map(|s| s.clock).collect();
    assert!(clocks.iter().all(|&c| c == 70_000), "GPU clocks {clocks:?}");
    compare("3 agents, one 70000-step run", &mut cpu, &mut gpu);
}
