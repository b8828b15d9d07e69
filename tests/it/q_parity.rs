//! Q-learning on every device: identical trajectories, statistics, learning curves and Q-tables,
//! bit for bit, for mixed per-agent settings, whatever the dispatch lengths and chunks.
//! Bit-exactness holds by construction (no fused multiply-add, no device division, polynomial
//! exp; see src/kernels/cpu/common/policy.rs); any difference is a bug.

use crate::common::{self, test_device};

use mazerl::env::MazeSet;
use mazerl::kernels::q_learn::QLearnData;
use mazerl::kernels::Device;
use mazerl::maze::Maze;
use mazerl::qlearn::QBatch;
use mazerl::settings::QSettings;

/// Agent `i` of a mixed batch: every schedule, with and without the adaptive rules.
fn mixed(i: usize) -> QSettings {
    let mut s = QSettings {
        alpha: [0.2, 0.5, 0.7][i % 3],
        gamma: [0.5, 0.7, 0.9, 0.99][i % 4],
        epsilon: [0.1, 0.3, 0.5][i % 3],
        adaptive_alpha: (i % 2 == 0).then_some(0.5),
        alpha_min: 0.05,
        adaptive_gamma: (i % 3 == 1).then_some(0.01),
        gamma_min: 0.3,
        gamma_max: 0.99,
        q_init: Some([0.0, 0.5][i % 2]),
        max_steps: 150,
        episodes: 12 + (i % 7) as u32,
        ..QSettings::default()
    };
    match i % 5 {
        1 => s.no_epsilon = true,
        2 => (s.epsilon_decay, s.epsilon_min) = (Some(0.001), 0.01),
        3 => (s.epsilon_linear, s.epsilon_min) = (Some(3000), 0.05),
        4 => (s.adaptive_epsilon, s.epsilon_min) = (Some(0.1), 0.02),
        _ => {}
    }
    s
}

/// The buffers of `settings` (agent `i` with stream `i`, seed 77), with a short learning curve so
/// its thinning is exercised.
fn data(maze: &Maze, settings: &[QSettings], random_start: bool, check_every: u32) -> QLearnData {
    let streams: Vec<u32> = (0..settings.len() as u32).collect();
    data_streams(maze, settings, &streams, random_start, check_every)
}

/// [`data`] with agent `i` on stream `streams[i]`.
fn data_streams(
    maze: &Maze,
    settings: &[QSettings],
    streams: &[u32],
    random_start: bool,
    check_every: u32,
) -> QLearnData {
    let on_first = vec![0; settings.len()];
    multi_maze_data(MazeSet::single(maze).unwrap(), settings, streams, &on_first, random_start, check_every)
}

/// [`data_streams`] on the mazes of `set`, agent `i` on maze `maze_of[i]`.
fn multi_maze_data(
    set: MazeSet,
    settings: &[QSettings],
    streams: &[u32],
    maze_of: &[u32],
    random_start: bool,
    check_every: u32,
) -> QLearnData {
    let agents: Vec<_> = settings
        .iter()
        .zip(streams.iter().zip(maze_of))
        .map(|(s, (&stream, &maze))| {
            s.validate().unwrap();
            s.agent_params(77, stream, maze)
        })
        .collect();
    let q_init: Vec<f32> = settings.iter().map(QSettings::q_init).collect();
    let mut shared = QSettings { random_start, check_every, ..QSettings::default() }.shared_params();
    (shared.curve_len, shared.curve_full) = (16, 8);
    mazerl::qlearn::batch_data(set, &agents, &q_init, &shared).unwrap()
}

fn compare(what: &str, reference: &QBatch, other: &QBatch) {
    let (a, b) = (reference.states().unwrap(), other.states().unwrap());
    if let Some(i) = (0..a.len()).find(|&i| bytemuck::bytes_of(&a[i]) != bytemuck::bytes_of(&b[i])) {
        panic!("{what}: agent {i} state differs:\n cpu {:?}\n dev {:?}", a[i], b[i]);
    }
    let (qa, qb) = (reference.q_tables().unwrap(), other.q_tables().unwrap());
    let qa: &[u32] = bytemuck::cast_slice(&qa);
    let qb: &[u32] = bytemuck::cast_slice(&qb);
    if let Some(j) = (0..qa.len()).find(|&j| qa[j] != qb[j]) {
        panic!(
            "{what}: Q word {j} (agent {}) differs: cpu {} dev {}",
            j / (qa.len() / a.len()),
            f32::from_bits(qa[j]),
            f32::from_bits(qb[j])
        );
    }
    assert_eq!(reference.curves().unwrap(), other.curves().unwrap(), "{what}: learning curves differ");
}

fn agree_bit_for_bit(device: &Device) {
    let maze = common::ascii(&["S...#......", ".##.#.####.", ".#.......#.", ".#.###.#.#.", "...#...#..G"]);
    for (n, random) in [(1, false), (63, true), (64, false), (65, true), (1000, true)] {
        let settings: Vec<QSettings> = (0..n).map(mixed).collect();
        let d = data(&maze, &settings, random, 2);
        let mut cpu = QBatch::new(&Device::Cpu, d.clone()).unwrap();
        let mut dev = QBatch::new(device, d).unwrap();
        // Different dispatch lengths on each side: results must not depend on them.
        for k in [37, 463, 1000] {
            cpu.run(k).unwrap();
        }
        dev.run(500).unwrap();
        dev.run(1000).unwrap();
        compare(&format!("{n} agents, random starts {random}, mid-run"), &cpu, &dev);
        for _ in 0..10 {
            cpu.run(1000).unwrap();
            dev.run(1000).unwrap();
        }
        let states = cpu.states().unwrap();
        assert!(states.iter().all(|s| s.done == 1), "{n} agents: budget not spent; test too short");
        assert!(states.iter().any(|s| s.goals > 0), "{n} agents: nobody reached the goal; test too weak");
        compare(&format!("{n} agents, random starts {random}, finished"), &cpu, &dev);
    }
}
test_device!(agree_with_the_cpu_bit_for_bit, agree_bit_for_bit);

fn chunked(device: &Device) {
    let maze = common::random_maze(21, 9, 0.25, 3);
    let settings: Vec<QSettings> = (0..150).map(mixed).collect();
    // The random maze may not connect start and goal; trajectories still have to agree.
    let d = data(&maze, &settings, true, 1);
    let mut cpu = QBatch::new(&Device::Cpu, d.clone()).unwrap();
    let mut dev = QBatch::with_chunk_limit(device, d, 64).unwrap();
    for _ in 0..3 {
        cpu.run(900).unwrap();
        dev.run(900).unwrap();
    }
    compare("150 agents in chunks of 64", &cpu, &dev);
}
test_device!(chunked_batches_agree_with_the_cpu, chunked);

fn one_long_run(device: &Device) {
    // 70 000 steps in one call: more than one dispatch may loop on some drivers (llvmpipe ends
    // shader loops after 65535 iterations), so the GPU side must split it, invisibly.
    let maze = common::random_maze(15, 7, 0.2, 4);
    let settings: Vec<QSettings> =
        (0..3).map(|i| QSettings { episodes: 5000, max_steps: 100, ..mixed(i) }).collect();
    let d = data(&maze, &settings, false, 1);
    let mut cpu = QBatch::new(&Device::Cpu, d.clone()).unwrap();
    let mut dev = QBatch::new(device, d).unwrap();
    for _ in 0..70 {
        cpu.run(1000).unwrap();
    }
    dev.run(70_000).unwrap();
    let clocks: Vec<u32> = dev.states().unwrap().iter().map(|s| s.clock).collect();
    assert!(clocks.iter().all(|&c| c == 70_000), "clocks {clocks:?}");
    compare("3 agents, one 70000-step run", &cpu, &dev);
}
test_device!(one_long_run_is_split_without_losing_steps, one_long_run);

/// The CPU path steps agents in lockstep groups of `LANES` (with the last, partial group one at a
/// time): every agent of a mixed batch must end exactly as it does alone, in a batch of one.
#[test]
fn lockstep_lanes_change_no_bit() {
    let maze = common::ascii(&["S...#......", ".##.#.####.", ".#.......#.", ".#.###.#.#.", "...#...#..G"]);
    lockstep_against_alone(&[maze]);
}

/// [`lockstep_lanes_change_no_bit`] with the agents of each lane group on two different mazes
/// (alternating), so each lane reads its own maze's transitions.
#[test]
fn lockstep_lanes_on_two_mazes_change_no_bit() {
    let a = common::ascii(&["S...#......", ".##.#.####.", ".#.......#.", ".#.###.#.#.", "...#...#..G"]);
    let b = common::ascii(&["S.........#", "####.####.#", "...#....#..", ".#...##.#.#", ".#.#..#...G"]);
    lockstep_against_alone(&[a, b]);
}

fn lockstep_against_alone(mazes: &[Maze]) {
    use mazerl::kernels::cpu::q_learn::LANES;
    let n = 2 * LANES + 5;
    // One episode budget for all, so a batch of one thins its learning curve as the batch of n does.
    let settings: Vec<QSettings> = (0..n).map(|i| QSettings { episodes: 18, ..mixed(i) }).collect();
    let streams: Vec<u32> = (0..n as u32).collect();
    let maze_of: Vec<u32> = (0..n as u32).map(|i| i % mazes.len() as u32).collect();
    let data = |range: std::ops::Range<usize>| {
        let set = MazeSet::new(mazes).unwrap();
        multi_maze_data(set, &settings[range.clone()], &streams[range.clone()], &maze_of[range], true, 2)
    };
    let mut all = QBatch::new(&Device::Cpu, data(0..n)).unwrap();
    for k in [1, 333, 5000, 20_000] {
        all.run(k).unwrap();
    }
    let (states, q, curves) = (all.states().unwrap(), all.q_tables().unwrap(), all.curves().unwrap());
    let cells = q.len() / n;
    let curve_len = curves.len() / n;
    for i in 0..n {
        // Agent i alone, on its own stream and maze, in one call.
        let mut alone = QBatch::new(&Device::Cpu, data(i..i + 1)).unwrap();
        alone.run(25_334).unwrap();
        let (s1, q1, c1) = (alone.states().unwrap(), alone.q_tables().unwrap(), alone.curves().unwrap());
        assert_eq!(bytemuck::bytes_of(&s1[0]), bytemuck::bytes_of(&states[i]), "agent {i} state");
        assert_eq!(
            bytemuck::cast_slice::<_, u32>(&q1),
            bytemuck::cast_slice::<_, u32>(&q[i * cells..(i + 1) * cells]),
            "agent {i} Q-table"
        );
        assert_eq!(c1[..], curves[i * curve_len..(i + 1) * curve_len], "agent {i} learning curve");
    }
    assert!(states.iter().all(|s| s.done == 1), "budgets not spent; test too short");
}
