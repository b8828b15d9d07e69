//! The environment rules of `src/env.rs`, step by step on tiny mazes, plus bad-input errors.

use crate::common;

use mazerl::env::*;
use mazerl::kernels::{transition_table, Device};
use mazerl::maze::Maze;

const UP: u32 = 0;
const DOWN: u32 = 1;
const LEFT: u32 = 2;
const RIGHT: u32 = 3;

fn batch(maze: &Maze, config: EnvConfig) -> EnvBatch {
    EnvBatch::new(&Device::Cpu, MazeSet::single(maze).unwrap(), vec![0], config).unwrap()
}

fn corridor() -> Maze {
    // S at column 0, goal at column 3, a wall below the middle.
    common::ascii(&["S..G", ".#.."])
}

#[test]
fn moves_bumps_and_rewards() {
    let cfg = EnvConfig::default();
    let mut b = batch(&corridor(), cfg);
    let s = b.state().unwrap();
    assert_eq!((s.pos[0], s.t[0], s.flags[0]), (0, 0, 0));

    b.step(&[UP]).unwrap(); // off the grid: stays, wall reward
    let s = b.state().unwrap();
    assert_eq!((s.pos[0], s.flags[0], s.reward[0]), (0, FLAG_BUMPED, cfg.rewards.wall));
    b.step(&[LEFT]).unwrap(); // off the grid on the left
    assert_eq!(b.state().unwrap().pos[0], 0);
    b.step(&[RIGHT]).unwrap(); // open
    let s = b.state().unwrap();
    assert_eq!((s.pos[0], s.flags[0], s.reward[0], s.t[0]), (1, 0, cfg.rewards.step, 3));
    b.step(&[DOWN]).unwrap(); // into the wall at (1,1)
    let s = b.state().unwrap();
    assert_eq!((s.pos[0], s.flags[0]), (1, FLAG_BUMPED));
    let expect_ret = cfg.rewards.wall + cfg.rewards.wall + cfg.rewards.step + cfg.rewards.wall;
    assert_eq!(s.ret[0], expect_ret);
}

#[test]
fn goal_terminates_then_next_step_resets() {
    let cfg = EnvConfig::default();
    let mut b = batch(&corridor(), cfg);
    for _ in 0..3 {
        b.step(&[RIGHT]).unwrap();
    }
    let s = b.state().unwrap().clone();
    assert_eq!(s.pos[0], 3);
    assert_eq!(s.flags[0], FLAG_TERMINATED | FLAG_NEEDS_RESET);
    assert_eq!((s.episodes[0], s.goals[0], s.t[0]), (1, 1, 3));
    assert_eq!(s.reward[0], cfg.rewards.goal);
    assert_eq!(s.last_ret[0], cfg.rewards.step + cfg.rewards.step + cfg.rewards.goal);

    // The next step ignores its action, returns to the start with reward 0.
    b.step(&[DOWN]).unwrap();
    let s = b.state().unwrap();
    assert_eq!((s.pos[0], s.t[0], s.flags[0], s.reward[0], s.ret[0]), (0, 0, 0, 0.0, 0.0));
    assert_eq!((s.clock[0], s.episodes[0]), (4, 1));
}

#[test]
fn same_step_reset_moves_to_start_at_once() {
    let cfg = EnvConfig { autoreset: AutoReset::SameStep, ..EnvConfig::default() };
    let mut b = batch(&corridor(), cfg);
    for _ in 0..3 {
        b.step(&[RIGHT]).unwrap();
    }
    let s = b.state().unwrap();
    assert_eq!((s.pos[0], s.t[0], s.ret[0]), (0, 0, 0.0));
    assert_eq!(s.flags[0], FLAG_TERMINATED, "flags still say how the episode ended");
    assert_eq!((s.episodes[0], s.goals[0]), (1, 1));
    b.step(&[RIGHT]).unwrap(); // moves normally: no lost step
    assert_eq!(b.state().unwrap().pos[0], 1);
}

#[test]
fn step_cap_truncates_and_goal_at_cap_terminates() {
    let cfg = EnvConfig { max_steps: 2, ..EnvConfig::default() };
    let mut b = batch(&corridor(), cfg);
    b.run(Actions::Supplied(&[UP, UP]), 2).unwrap();
    let s = b.state().unwrap();
    assert_eq!(s.flags[0], FLAG_TRUNCATED | FLAG_BUMPED | FLAG_NEEDS_RESET);
    assert_eq!((s.episodes[0], s.goals[0]), (1, 0));

    let maze = common::ascii(&["S.G"]);
    let mut b = batch(&maze, cfg);
    b.run(Actions::Supplied(&[RIGHT, RIGHT]), 2).unwrap();
    let s = b.state().unwrap();
    assert_eq!(
        s.flags[0],
        FLAG_TERMINATED | FLAG_NEEDS_RESET,
        "goal on the last allowed step is not truncation"
    );
}

#[test]
fn random_starts_cover_open_cells_only() {
    let maze = common::ascii(&["S.#..", "#.#G.", "...#."]);
    let cfg = EnvConfig { start: StartMode::RandomOpen, max_steps: 1, ..EnvConfig::default() };
    let n = 500;
    let mut b = EnvBatch::new(&Device::Cpu, MazeSet::single(&maze).unwrap(), vec![0; n], cfg).unwrap();
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..10 {
        for &p in &b.state().unwrap().pos {
            seen.insert(p as usize);
        }
        // Step cap 1: each step ends an episode, the next one starts elsewhere.
        b.run(Actions::Random, 2).unwrap();
    }
    let expected: std::collections::BTreeSet<usize> = (0..maze.len())
        .filter(|&i| maze.cells()[i].is_passable() && maze.cells()[i] != mazerl::maze::Cell::Goal)
        .collect();
    assert_eq!(seen, expected);
}

#[test]
fn random_actions_are_uniform() {
    // From the centre of a plus, "down" enters the goal; same-step reset puts everyone back on S,
    // so each random step is one independent draw of an action.
    let maze = common::ascii(&["#.#", ".S.", "#G#"]);
    let cfg = EnvConfig { max_steps: 1, autoreset: AutoReset::SameStep, ..EnvConfig::default() };
    let (n, rounds) = (4000, 4);
    let mut b = EnvBatch::new(&Device::Cpu, MazeSet::single(&maze).unwrap(), vec![0; n], cfg).unwrap();
    let mut downs = 0;
    for _ in 0..rounds {
        b.run(Actions::Random, 1).unwrap();
        downs += b.state().unwrap().flags.iter().filter(|&&f| f & FLAG_TERMINATED != 0).count();
    }
    let frac = downs as f64 / (n * rounds) as f64;
    assert!((frac - 0.25).abs() < 0.02, "down chosen {frac:.3} of the time");
}

#[test]
fn bad_settings_are_errors_naming_the_key() {
    let maze = corridor();
    let set = MazeSet::single(&maze).unwrap();
    let new =
        |env_maze: Vec<u32>, config: EnvConfig| EnvBatch::new(&Device::Cpu, set.clone(), env_maze, config);
    let err = new(vec![0], EnvConfig { max_steps: 0, ..EnvConfig::default() }).unwrap_err();
    assert_eq!(err.setting_key(), Some("max_steps"), "{err}");
    let bad_reward =
        EnvConfig { rewards: Rewards { goal: f32::NAN, ..Rewards::default() }, ..EnvConfig::default() };
    let err = new(vec![0], bad_reward).unwrap_err();
    assert_eq!(err.setting_key(), Some("reward_goal"), "{err}");
    let err = new(vec![], EnvConfig::default()).unwrap_err();
    assert!(err.to_string().contains("at least one environment"), "{err}");
    let err = new(vec![0, 1], EnvConfig::default()).unwrap_err();
    assert!(err.to_string().contains("points at maze 1"), "{err}");

    let mut b = new(vec![0; 3], EnvConfig::default()).unwrap();
    let err = b.step(&[0, 1]).unwrap_err();
    assert!(err.to_string().contains("expected 3 actions"), "{err}");
    let err = b.run(Actions::Supplied(&[0, 1, 2, 3, 9, 0]), 2).unwrap_err();
    assert!(err.to_string().contains("action 9 for environment 1 at step 1"), "{err}");
}

#[test]
fn transition_table_encodes_walls_edges_and_goals() {
    let maze = corridor();
    let t = transition_table(&maze);
    assert_eq!(t.len(), maze.len() * 4);
    // Cell 0 (top-left): up and left leave the grid, down opens, right opens.
    assert_eq!(t[0], ENTRY_BUMP);
    assert_eq!(t[1], 4);
    assert_eq!(t[2], ENTRY_BUMP);
    assert_eq!(t[3], 1);
    // Cell 2 moving right enters the goal at 3.
    assert_eq!(t[2 * 4 + 3], 3 | ENTRY_GOAL);
    // Cell 1 moving down hits the wall at (1,1).
    assert_eq!(t[4 + 1], 1 | ENTRY_BUMP);
}
