//! Batched environments give bit-identical state on every device, whatever the dispatch lengths
//! and chunks, on one maze, many mazes or a pool, and the CPU result does not depend on the number
//! of threads. Observations (views included) are computed on the host from that state.

use crate::common::{self, test_device};

use mazerl::env::obs::ObsBuf;
use mazerl::env::{Actions, AutoReset, EnvBatch, EnvConfig, MazeSet, ObsKind, Observer, StartMode};
use mazerl::kernels::Device;
use mazerl::maze::Maze;
use mazerl::rng::{hash, Stream};

const SIZES: [usize; 5] = [1, 63, 64, 65, 1000];

fn mazes() -> Vec<(&'static str, Maze)> {
    vec![
        ("7x5", common::ascii(&["S..#...", ".#.#.#.", ".#...#.", ".####..", "......G"])),
        ("61x21", common::random_maze(61, 21, 0.35, 5)),
    ]
}

fn configs() -> Vec<(&'static str, EnvConfig)> {
    let base = EnvConfig { max_steps: 40, seed: 11, ..EnvConfig::default() };
    vec![
        ("fixed start, next-step reset", base),
        (
            "random start, same-step reset",
            EnvConfig { start: StartMode::RandomOpen, autoreset: AutoReset::SameStep, ..base },
        ),
        (
            "random start, next-step reset",
            EnvConfig { start: StartMode::RandomOpen, seed: 0xffff_ffff, ..base },
        ),
    ]
}

fn assert_same(what: &str, cpu: &EnvBatch, gpu: &EnvBatch) {
    let a = cpu.state().expect("cpu state");
    let b = gpu.state().expect("gpu state");
    if let Some((env, field)) = a.first_difference(&b) {
        panic!("{what}: env {env} differs in {field}: cpu {:?} vs gpu {:?}", pick(&a, env), pick(&b, env));
    }
}

fn pick(s: &mazerl::env::EnvState, i: usize) -> String {
    format!(
        "pos {} t {} clock {} episodes {} goals {} flags {} ret {} last_ret {} reward {} maze {}",
        s.pos[i],
        s.t[i],
        s.clock[i],
        s.episodes[i],
        s.goals[i],
        s.flags[i],
        s.ret[i],
        s.last_ret[i],
        s.reward[i],
        s.maze[i]
    )
}

fn cpu(set: &MazeSet, env_maze: Vec<u32>, config: EnvConfig) -> EnvBatch {
    EnvBatch::new(&Device::Cpu, set.clone(), env_maze, config).unwrap()
}

fn random_actions(device: &Device) {
    for (mname, maze) in mazes() {
        let set = MazeSet::single(&maze).unwrap();
        for (cname, config) in configs() {
            for n in SIZES {
                let what = format!("{mname}, {cname}, {n} envs");
                let mut cpu = cpu(&set, vec![0; n], config);
                let mut gpu = EnvBatch::new(device, set.clone(), vec![0; n], config).unwrap();
                assert_same(&format!("{what}, after reset"), &cpu, &gpu);
                // Uneven run lengths cross the 16-steps-per-word boundary of random actions; the
                // reference splits each run in two.
                for k in [1, 17, 300] {
                    cpu.run(Actions::Random, k / 2).unwrap();
                    cpu.run(Actions::Random, k - k / 2).unwrap();
                    gpu.run(Actions::Random, k).unwrap();
                    assert_same(&format!("{what}, after {k} more steps"), &cpu, &gpu);
                }
                let s = cpu.state().unwrap();
                assert!(s.episodes.iter().any(|&e| e > 0), "{what}: no episode ended; test too weak");
            }
        }
    }
}
test_device!(random_actions_match_bit_for_bit, random_actions);

fn supplied_actions(device: &Device) {
    let (_, maze) = &mazes()[0];
    let set = MazeSet::single(maze).unwrap();
    for (cname, config) in configs() {
        // Random starts reach the goal often: single steps then cross terminations as well as
        // truncations (and next-step resets after each).
        let config = EnvConfig { max_steps: 12, ..config };
        for n in SIZES {
            let what = format!("{cname}, {n} envs");
            let k = 50u32;
            let actions: Vec<u32> = (0..k as usize * n).map(|j| hash(5, j as u32, 0, 0) & 3).collect();
            let mut cpu = cpu(&set, vec![0; n], config);
            let mut gpu = EnvBatch::new(device, set.clone(), vec![0; n], config).unwrap();
            // The reference takes the supplied steps one by one.
            for step in 0..k as usize {
                cpu.step(&actions[step * n..(step + 1) * n]).unwrap();
            }
            gpu.run(Actions::Supplied(&actions), k).unwrap();
            assert_same(&format!("{what}, {k} supplied steps"), &cpu, &gpu);
            let goals = cpu.state().unwrap().goals.iter().sum::<u32>();
            for step in 0..40 {
                let one: Vec<u32> = (0..n).map(|i| hash(6, i as u32, step, 0) & 3).collect();
                cpu.step(&one).unwrap();
                gpu.step(&one).unwrap();
            }
            assert_same(&format!("{what}, single steps"), &cpu, &gpu);
            if config.start == StartMode::RandomOpen && n >= 64 {
                let more = cpu.state().unwrap().goals.iter().sum::<u32>() - goals;
                assert!(more > 0, "{what}: no goal in the single steps; test too weak");
            }
        }
    }
}
test_device!(supplied_actions_and_single_steps_match, supplied_actions);

fn many_mazes(device: &Device) {
    // 40 mazes of several sizes; each env points at one of them.
    let mazes: Vec<Maze> =
        (0..40).map(|m| common::random_maze(5 + (m % 7) * 6, 3 + (m % 5) * 4, 0.3, m as u32)).collect();
    let set = MazeSet::new(&mazes).unwrap();
    let mut rng = Stream::new(1, 2);
    let n = 1000;
    let env_maze: Vec<u32> = (0..n).map(|_| rng.below(40)).collect();
    let config = EnvConfig { start: StartMode::RandomOpen, max_steps: 25, seed: 3, ..EnvConfig::default() };
    let mut cpu = cpu(&set, env_maze.clone(), config);
    let mut gpu = EnvBatch::new(device, set, env_maze, config).unwrap();
    cpu.run(Actions::Random, 200).unwrap();
    cpu.run(Actions::Random, 300).unwrap();
    gpu.run(Actions::Random, 500).unwrap();
    assert_same("40 mazes, 1000 envs", &cpu, &gpu);
}
test_device!(many_different_mazes_in_one_batch_match, many_mazes);

#[test]
fn cpu_result_does_not_depend_on_thread_count() {
    let maze = common::random_maze(61, 21, 0.35, 5);
    let set = MazeSet::single(&maze).unwrap();
    let config = EnvConfig { start: StartMode::RandomOpen, max_steps: 30, ..EnvConfig::default() };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut b = cpu(&set, vec![0; 1000], config);
            b.run(Actions::Random, 333).unwrap();
            b.state().unwrap()
        })
    };
    let one = run(1);
    for threads in [2, 3, 7] {
        let other = run(threads);
        assert_eq!(one.first_difference(&other), None, "{threads} threads differ from 1");
    }
}

#[test]
fn chunked_runs_equal_one_long_run() {
    // 10 + 7 + 1000 steps equal 1017 steps at once: no state hides in the dispatch boundaries.
    let maze = common::random_maze(61, 21, 0.35, 8);
    let set = MazeSet::single(&maze).unwrap();
    let config = EnvConfig { max_steps: 64, ..EnvConfig::default() };
    let mut a = cpu(&set, vec![0; 65], config);
    let mut b = cpu(&set, vec![0; 65], config);
    a.run(Actions::Random, 1017).unwrap();
    for k in [10, 7, 1000] {
        b.run(Actions::Random, k).unwrap();
    }
    assert_eq!(a.state().unwrap().first_difference(&b.state().unwrap()), None);
}

fn chunked(device: &Device) {
    // Chunks of 100 environments on a GPU: streams and supplied actions are sliced per chunk.
    let maze = common::random_maze(61, 21, 0.35, 6);
    let set = MazeSet::single(&maze).unwrap();
    let config = EnvConfig { start: StartMode::RandomOpen, max_steps: 30, seed: 21, ..EnvConfig::default() };
    let n = 257;
    let mut cpu = cpu(&set, vec![0; n], config);
    let mut gpu = EnvBatch::with_chunk_limit(device, set, vec![0; n], config, 100).unwrap();
    assert_same("chunks of 100, after reset", &cpu, &gpu);
    cpu.run(Actions::Random, 77).unwrap();
    gpu.run(Actions::Random, 77).unwrap();
    assert_same("chunks of 100, random actions", &cpu, &gpu);
    let actions: Vec<u32> = (0..9 * n).map(|j| hash(8, j as u32, 1, 0) & 3).collect();
    cpu.run(Actions::Supplied(&actions), 9).unwrap();
    gpu.run(Actions::Supplied(&actions), 9).unwrap();
    assert_same("chunks of 100, supplied actions", &cpu, &gpu);
    gpu.reset(4).unwrap();
    cpu.reset(4).unwrap();
    assert_same("chunks of 100, after a reset with another seed", &cpu, &gpu);
}
test_device!(chunked_batches_match_the_cpu, chunked);

fn own_seeds(device: &Device) {
    // Per-environment seeds (`reset_each`): random starts and random actions drawn with env i's own
    // seed on stream 0, the same on every device, in chunks, and whatever the env's place in the
    // batch: env i of a batch equals a batch of one with env i's seed and episode.
    let maze = common::random_maze(61, 21, 0.35, 5);
    let set = MazeSet::single(&maze).unwrap();
    for autoreset in [AutoReset::NextStep, AutoReset::SameStep] {
        let config = EnvConfig {
            start: StartMode::RandomOpen,
            autoreset,
            max_steps: 30,
            seed: 2,
            ..EnvConfig::default()
        };
        let n = 129;
        let seeds: Vec<u32> = (0..n as u32).map(|i| hash(3, i, 0, 0)).collect();
        let episodes: Vec<u32> = (0..n as u32).map(|i| i % 5).collect();
        let mut cpu = cpu(&set, vec![0; n], config);
        let mut gpu = EnvBatch::with_chunk_limit(device, set.clone(), vec![0; n], config, 50).unwrap();
        cpu.reset_each(&seeds, &episodes).unwrap();
        gpu.reset_each(&seeds, &episodes).unwrap();
        assert_same(&format!("{autoreset:?}, own seeds, after reset"), &cpu, &gpu);
        cpu.run(Actions::Random, 150).unwrap();
        gpu.run(Actions::Random, 100).unwrap();
        gpu.run(Actions::Random, 50).unwrap();
        assert_same(&format!("{autoreset:?}, own seeds, random actions"), &cpu, &gpu);
        let actions: Vec<u32> = (0..40 * n).map(|j| hash(8, j as u32, 1, 0) & 3).collect();
        cpu.run(Actions::Supplied(&actions), 40).unwrap();
        gpu.run(Actions::Supplied(&actions), 40).unwrap();
        assert_same(&format!("{autoreset:?}, own seeds, supplied actions"), &cpu, &gpu);
        let all = cpu.state().unwrap();
        assert!(all.episodes.iter().zip(&episodes).any(|(a, b)| a > b), "no episode ended; test too weak");
        for i in [0, 1, 64, 128] {
            let mut one = EnvBatch::new(device, set.clone(), vec![0], config).unwrap();
            one.reset_each(&seeds[i..=i], &episodes[i..=i]).unwrap();
            one.run(Actions::Random, 150).unwrap();
            let mine: Vec<u32> = (0..40).map(|k| actions[k * n + i]).collect();
            one.run(Actions::Supplied(&mine), 40).unwrap();
            let s = one.state().unwrap();
            assert_eq!(
                pick(&s, 0),
                pick(&all, i),
                "{autoreset:?}: env {i} alone differs from env {i} of {n}"
            );
        }
        // A plain reset goes back to the batch's seed on per-env streams.
        cpu.reset(2).unwrap();
        assert_eq!(cpu.seeds(), None);
        assert_eq!(
            cpu.state().unwrap(),
            EnvBatch::new(&Device::Cpu, set.clone(), vec![0; n], config).unwrap().state().unwrap()
        );
    }
    let mut b = cpu(&set, vec![0; 3], EnvConfig::default());
    let e = b.reset_each(&[1, 2], &[0, 0, 0]).unwrap_err().to_string();
    assert!(e.contains("expected 3 values"), "{e}");
}
test_device!(own_seeds_match_on_every_device_and_batch_size, own_seeds);

fn pools(device: &Device) {
    // A pool of 30 mazes of several sizes: each episode draws its maze. Every autoreset and start
    // mode, the batch's seed and per-env seeds, chunks of 50 on the GPU, random and supplied
    // actions: the same state on every device, and env i of a batch replays a batch of one.
    let mazes: Vec<Maze> =
        (0..30).map(|m| common::random_maze(5 + (m % 5) * 4, 3 + (m % 4) * 4, 0.3, 40 + m as u32)).collect();
    let set = MazeSet::new(&mazes).unwrap();
    for (cname, config) in configs() {
        let config = EnvConfig { pool: 30, max_steps: 12, ..config };
        let n = 129;
        let what = format!("pool, {cname}");
        let mut cpu = cpu(&set, vec![0; n], config);
        let mut gpu = EnvBatch::with_chunk_limit(device, set.clone(), vec![0; n], config, 50).unwrap();
        assert_same(&format!("{what}, after reset"), &cpu, &gpu);
        cpu.run(Actions::Random, 100).unwrap();
        cpu.run(Actions::Random, 33).unwrap();
        gpu.run(Actions::Random, 133).unwrap();
        assert_same(&format!("{what}, random actions"), &cpu, &gpu);
        let seeds: Vec<u32> = (0..n as u32).map(|i| hash(9, i, 0, 0)).collect();
        let episodes: Vec<u32> = (0..n as u32).map(|i| i % 3).collect();
        cpu.reset_each(&seeds, &episodes).unwrap();
        gpu.reset_each(&seeds, &episodes).unwrap();
        let actions: Vec<u32> = (0..60 * n).map(|j| hash(10, j as u32, 0, 0) & 3).collect();
        for k in 0..60 {
            cpu.step(&actions[k * n..(k + 1) * n]).unwrap();
        }
        gpu.run(Actions::Supplied(&actions), 60).unwrap();
        assert_same(&format!("{what}, own seeds, supplied actions"), &cpu, &gpu);
        let all = cpu.state().unwrap();
        let mut seen: Vec<u32> = all.maze.clone();
        seen.sort_unstable();
        seen.dedup();
        assert!(seen.len() > 20, "{what}: only {} mazes of 30 in use; test too weak", seen.len());
        assert!(
            all.episodes.iter().zip(&episodes).all(|(a, b)| a > b),
            "{what}: an env never ended an episode"
        );
        for i in [0, 64, 128] {
            let mut one = EnvBatch::new(device, set.clone(), vec![0], config).unwrap();
            one.reset_each(&seeds[i..=i], &episodes[i..=i]).unwrap();
            let mine: Vec<u32> = (0..60).map(|k| actions[k * n + i]).collect();
            one.run(Actions::Supplied(&mine), 60).unwrap();
            assert_eq!(pick(&one.state().unwrap(), 0), pick(&all, i), "{what}: env {i} alone differs");
        }
        // Views of the two states are the same bytes.
        let view = Observer::new(&mazes, ObsKind::View(5)).unwrap();
        let obs = |b: &EnvBatch| {
            let mut o = vec![0u8; n * view.len()];
            b.with_state(|v| view.write(v.maze, v.pos, ObsBuf::U8(&mut o))).unwrap().unwrap();
            o
        };
        assert_eq!(obs(&cpu), obs(&gpu), "{what}: views differ");
    }
}
test_device!(pools_match_on_every_device_and_replay_alone, pools);

#[test]
fn masked_resets_and_restores_continue_exactly() {
    let mazes: Vec<Maze> = (0..8).map(|m| common::random_maze(9, 7, 0.3, m)).collect();
    let set = MazeSet::new(&mazes).unwrap();
    let config = EnvConfig { pool: 8, start: StartMode::RandomOpen, max_steps: 9, ..EnvConfig::default() };
    let n = 20;
    let seeds: Vec<u32> = (0..n as u32).collect();
    let mut a = cpu(&set, vec![0; n], config);
    a.reset_each(&seeds, &vec![0; n]).unwrap();
    a.run(Actions::Random, 25).unwrap();
    // A masked reset restarts only the masked envs, as a full reset of them would.
    let before = a.state().unwrap();
    let mask: Vec<bool> = (0..n).map(|i| i % 3 == 0).collect();
    let new_seeds: Vec<u32> = (0..n as u32).map(|i| 100 + i).collect();
    a.reset_masked(&mask, &new_seeds, &vec![2; n]).unwrap();
    let after = a.state().unwrap();
    let mut fresh = cpu(&set, vec![0; n], config);
    fresh.reset_each(&new_seeds, &vec![2; n]).unwrap();
    let fresh = fresh.state().unwrap();
    for i in 0..n {
        let want = if mask[i] { pick(&fresh, i) } else { pick(&before, i) };
        assert_eq!(pick(&after, i), want, "env {i} after a masked reset");
    }
    // A restored copy continues bit for bit.
    let mut b = cpu(&set, vec![0; n], config);
    b.restore(&after, a.seeds()).unwrap();
    a.run(Actions::Random, 40).unwrap();
    b.run(Actions::Random, 40).unwrap();
    assert_eq!(a.state().unwrap().first_difference(&b.state().unwrap()), None);
    // A state naming a maze or cell the batch does not have is refused.
    let mut bad = after.clone();
    bad.maze[3] = 8;
    assert!(b.restore(&bad, a.seeds()).unwrap_err().to_string().contains("environment 3"));
    let mut bad = after.clone();
    bad.pos[4] = 63;
    assert!(b.restore(&bad, a.seeds()).is_err());
    // A pool larger than the set is a setting error.
    let e = EnvBatch::new(&Device::Cpu, set, vec![0; 2], EnvConfig { pool: 9, ..config }).unwrap_err();
    assert_eq!(e.setting_key(), Some("pool"));
}
