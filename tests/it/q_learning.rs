//! Tabular Q-learning learns what it should: Q approaches the value-iteration oracle V*, the
//! paper's best cases find the 93-step path on paper-61x21, and the schedules behave as documented.

use crate::common;

use std::sync::atomic::AtomicBool;

use crate::common::paper_maze;
use mazerl::env::{MazeSet, Rewards};
use mazerl::kernels::Device;
use mazerl::learn::CurveLayout;
use mazerl::learn::TrainResult;
use mazerl::maze::{Maze, SolveOptions};
use mazerl::qlearn::QBatch;
use mazerl::settings::q::{batch_data, QRun};
use mazerl::settings::QSettings;

/// Agent `i` runs `settings[i]` with seed 0 and stream `streams[i]`.
fn batch(maze: &Maze, settings: &[QSettings], streams: &[u32]) -> QBatch {
    let runs: Vec<QRun<'_>> =
        settings.iter().zip(streams).map(|(s, &stream)| QRun { settings: s, seed: 0, stream }).collect();
    QBatch::new(&Device::Cpu, batch_data(MazeSet::single(maze).unwrap(), &runs).unwrap()).unwrap()
}

fn run(maze: &Maze, settings: &[QSettings]) -> (TrainResult, Vec<[f32; 4]>) {
    let streams: Vec<u32> = (0..settings.len() as u32).map(|_| 0).collect();
    let mut b = batch(maze, settings, &streams);
    let r = b.train(0, &AtomicBool::new(false), |_| {}).unwrap();
    (r, b.q_tables().unwrap())
}

#[test]
fn max_q_approaches_value_iteration() {
    // A small maze with loops; random starts visit every cell.
    let maze = common::ascii(&["S....#.", ".##.#..", "...#..#", ".#...#.", "...#..G"]);
    let gamma = 0.9;
    let rewards = Rewards::default();
    let vstar = maze.value_iteration(&rewards, gamma as f64, &SolveOptions::default()).unwrap();
    let cfg = QSettings {
        alpha: 0.5,
        gamma,
        epsilon: 0.3,
        q_init: Some(0.0),
        episodes: 4000,
        max_steps: 200,
        random_start: true,
        ..QSettings::default()
    };
    let (r, q) = run(&maze, &[cfg]);
    assert!(!r.interrupted);
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for cell in 0..maze.len() {
        let v = vstar.v[cell];
        if !v.is_finite() || maze.cells()[cell] == mazerl::maze::Cell::Goal || v <= 0.0 {
            continue;
        }
        let maxq = q[cell].iter().cloned().fold(f32::MIN, f32::max) as f64;
        worst = worst.max((maxq - v).abs() / v);
        checked += 1;
    }
    assert!(checked > 15, "only {checked} cells compared");
    assert!(worst < 1e-3, "max_a Q differs from V* by up to {:.2e} (relative)", worst);
}

#[test]
fn paper_best_cases_find_the_93_step_path() {
    let maze = paper_maze();
    assert_eq!(maze.metrics().shortest_path, Some(93));
    // Table 3's cases 8 (alpha 0.7, gamma 0.7, epsilon 0.3) and 7 (0.5, 0.7, 0.1), 8 seeds each.
    let settings: Vec<QSettings> = [(0.7, 0.7, 0.3), (0.5, 0.7, 0.1)]
        .iter()
        .flat_map(|&(alpha, gamma, epsilon)| {
            (0..8).map(move |_| QSettings {
                alpha,
                gamma,
                epsilon,
                q_init: Some(1.0),
                episodes: 1000,
                ..QSettings::default()
            })
        })
        .collect();
    let streams: Vec<u32> = (0..16).map(|i| i % 8).collect();
    let r = batch(&maze, &settings, &streams).train(0, &AtomicBool::new(false), |_| {}).unwrap();
    for row in &r.rows {
        assert!(row.outcome.converged, "agent {} ({:?}) did not converge", row.agent, row.shown);
        assert_eq!(row.outcome.final_path_len, Some(93), "agent {}", row.agent);
        assert!(row.outcome.converged_episode.unwrap() <= row.outcome.episodes);
        assert!(row.outcome.steps_to_first_goal.unwrap() <= row.outcome.converged_steps.unwrap());
    }
    assert_eq!(r.converged_fraction, 1.0);
    assert_eq!(r.mean_final_path_len, Some(93.0));
}

#[test]
fn schedules_and_adaptive_rules_behave_as_documented() {
    let maze = common::ascii(&["S....", ".###.", "....G"]);
    let base = QSettings { episodes: 300, max_steps: 100, q_init: Some(1.0), ..QSettings::default() };
    let settings = [
        QSettings { epsilon: 0.5, epsilon_decay: Some(0.01), epsilon_min: 0.05, ..base.clone() },
        QSettings { epsilon: 0.5, epsilon_linear: Some(100), epsilon_min: 0.02, ..base.clone() },
        QSettings { epsilon: 0.5, adaptive_epsilon: Some(0.2), epsilon_min: 0.1, ..base.clone() },
        QSettings { adaptive_alpha: Some(2.0), alpha_min: 0.05, ..base.clone() },
        QSettings { gamma: 0.8, adaptive_gamma: Some(0.01), gamma_min: 0.6, gamma_max: 0.95, ..base.clone() },
        QSettings { no_epsilon: true, ..base.clone() },
    ];
    let (r, _) = run(&maze, &settings);
    let rows = &r.rows;
    assert_eq!(rows[0].outcome.final_epsilon, 0.05, "multiplicative decay ends on its floor");
    assert_eq!(rows[1].outcome.final_epsilon, 0.02, "linear decay ends on its floor");
    assert!(
        (0.1..=0.5).contains(&rows[2].outcome.final_epsilon),
        "adaptive epsilon {}",
        rows[2].outcome.final_epsilon
    );
    let alpha = rows[3].outcome.final_alpha.unwrap();
    assert!((0.05..0.7).contains(&alpha), "adaptive alpha {alpha}");
    let gamma = rows[4].outcome.final_gamma.unwrap();
    assert!((0.6..=0.95).contains(&gamma), "adaptive gamma {gamma}");
    assert_eq!(rows[5].outcome.final_epsilon, base.epsilon, "greedy mode leaves epsilon alone");
    for row in rows {
        assert_eq!(row.outcome.episodes, 300);
        assert_eq!(row.outcome.final_path_len, Some(6), "agent {}: the shortest path is 6", row.agent);
    }
    // Curves: the first episodes one by one.
    assert_eq!(rows[0].curve[0].episode, 0);
    assert_eq!(rows[0].curve[1].episode, 1);
    assert_eq!(rows[0].curve.len(), 300.min(CurveLayout::DEFAULT_LEN as usize));
}

#[test]
fn nonsense_settings_are_errors_naming_the_key() {
    let maze = common::ascii(&["S.G"]);
    let set = MazeSet::single(&maze).unwrap();
    let d = QSettings::default;
    let bad = [
        (QSettings { alpha: 0.0, ..d() }, "alpha"),
        (QSettings { alpha: 1.5, ..d() }, "alpha"),
        (QSettings { gamma: 1.01, ..d() }, "gamma"),
        (QSettings { epsilon: f32::NAN, ..d() }, "epsilon"),
        (QSettings { episodes: 0, ..d() }, "episodes"),
        (QSettings { episodes: 1_000_000, max_steps: 1_000_000, ..d() }, "episodes"),
        (QSettings { max_steps: 0, ..d() }, "max_steps"),
        (QSettings { epsilon_decay: Some(1.0), epsilon_min: 0.0, ..d() }, "epsilon_decay"),
        (QSettings { adaptive_alpha: Some(-1.0), alpha_min: 0.1, ..d() }, "adaptive_alpha"),
        (
            QSettings { adaptive_gamma: Some(0.1), gamma_min: 0.9, gamma_max: 0.5, ..d() },
            "gamma_min/gamma_max",
        ),
        (QSettings { epsilon: 0.005, epsilon_decay: Some(0.001), epsilon_min: 0.01, ..d() }, "epsilon_min"),
        (QSettings { alpha: 0.005, adaptive_alpha: Some(1.0), alpha_min: 0.01, ..d() }, "alpha_min"),
        (
            QSettings { gamma: 0.99, adaptive_gamma: Some(0.1), gamma_min: 0.5, gamma_max: 0.9, ..d() },
            "gamma_min/gamma_max",
        ),
        (QSettings { no_epsilon: true, epsilon_decay: Some(0.01), ..d() }, "no_epsilon/epsilon_decay"),
        // The goal reward, not the q_init it defaults to, is named.
        (QSettings { reward_goal: f32::INFINITY, ..d() }, "reward_goal"),
    ];
    for (s, key) in bad {
        let runs = [QRun { settings: &s, seed: 0, stream: 0 }];
        let err = batch_data(set.clone(), &runs).unwrap_err();
        assert_eq!(err.setting_key(), Some(key), "{err}");
        assert!(err.for_cli().to_string().contains(&mazerl::error::flag(key.split('/').next().unwrap())));
    }
    let err = batch_data(set, &[]).unwrap_err();
    assert_eq!(err.setting_key(), Some("agents"), "{err}");
}

#[test]
fn a_stop_request_returns_partial_results() {
    let maze = paper_maze();
    let settings = [QSettings { episodes: 100_000, q_init: Some(0.0), ..QSettings::default() }];
    let mut b = batch(&maze, &settings, &[0]);
    let r = b.train(1000, &AtomicBool::new(true), |_| {}).unwrap();
    assert!(r.interrupted);
    assert_eq!(r.total_steps, 1000, "stops after the dispatch in flight");
    assert_eq!(r.rows.len(), 1);
}

#[test]
fn the_last_episode_counts_and_interrupted_agents_get_a_full_greedy_walk() {
    let maze = paper_maze();
    // Checks every 5000 episodes never fire in a 1000-episode budget: convergence must still be
    // seen at the end.
    let settings =
        [QSettings { q_init: Some(1.0), episodes: 1000, check_every: 5000, ..QSettings::default() }];
    let (r, _) = run(&maze, &settings);
    assert_eq!(r.rows[0].outcome.final_path_len, Some(93));
    assert!(r.rows[0].outcome.converged && r.rows[0].outcome.converged_episode == Some(1000));

    // Train to convergence, then stop a second batch with the same agent mid-budget: its final
    // path comes from a full walk, not the last (capped) check.
    let settings =
        [QSettings { q_init: Some(1.0), episodes: 100_000, check_every: 0, ..QSettings::default() }];
    let mut b = batch(&maze, &settings, &[0]);
    b.run(3_000_000).unwrap();
    let r = b.train(1000, &AtomicBool::new(true), |_| {}).unwrap();
    assert!(r.interrupted);
    assert_eq!(r.rows[0].outcome.final_path_len, Some(93));
}

/// A batch whose Q-tables cannot fit the host is refused before anything is allocated, in one
/// line naming its size and the largest agent count that fits; `into_q_tables` hands back the
/// tables `q_tables` reads.
#[test]
fn a_batch_too_large_for_the_host_is_refused_and_tables_come_back_whole() {
    let big =
        Maze::load(concat!(env!("CARGO_MANIFEST_DIR"), "/mazes/1001x1001.txt"), &Default::default()).unwrap();
    let s = QSettings::default();
    // 1e6 cells x 16 bytes x 200,000 agents: 3.2 TB.
    let runs: Vec<QRun<'_>> = (0..200_000).map(|i| QRun { settings: &s, seed: 0, stream: i }).collect();
    let e = batch_data(MazeSet::single(&big).unwrap(), &runs).unwrap_err().to_string();
    assert!(e.contains("MiB") && e.contains("agents of this maze"), "{e}");
    assert!(!e.contains('\n'), "one line: {e}");
    // The error `mazerl bench` skips a row on, with a note.
    let r = mazerl::bench::q_learn_rows(&big, &Device::Cpu, &[100_000], &Default::default(), |_| {});
    assert!(matches!(r, Err(mazerl::Error::TooLarge(_))), "{r:?}");

    let maze = paper_maze();
    let cfg = QSettings { episodes: 3, ..QSettings::default() };
    let mut b = batch(&maze, &[cfg.clone(), cfg.clone(), cfg], &[0, 1, 2]);
    b.train(0, &AtomicBool::new(false), |_| {}).unwrap();
    let read = b.q_tables().unwrap();
    assert_eq!(read.len(), 3 * maze.len());
    let moved = b.into_q_tables().unwrap();
    assert!(read.iter().zip(&moved).all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits)));
}
