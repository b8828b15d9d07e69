//! Tabular Q-learning learns what it should: Q approaches the value-iteration oracle V*, the
//! paper's best cases find the 93-step path on paper-61x21, and the schedules behave as documented.

mod common;

use std::sync::atomic::AtomicBool;

use mazerl::env::{MazeSet, Rewards, StartMode};
use mazerl::maze::{Maze, ParseOptions, SolveOptions};
use mazerl::qlearn::{
    train, AdaptiveAlpha, AdaptiveGamma, AgentConfig, BatchConfig, CpuQBatch, EpsilonSchedule, QBackend,
    QBatchData, TrainResult,
};

fn paper_maze() -> Maze {
    Maze::load(concat!(env!("CARGO_MANIFEST_DIR"), "/mazes/paper-61x21.txt"), &ParseOptions::default())
        .unwrap()
}

fn run(maze: &Maze, configs: &[AgentConfig], batch: &BatchConfig) -> (TrainResult, Vec<[f32; 4]>) {
    let set = MazeSet::single(maze).unwrap();
    let data = QBatchData::new(set.clone(), configs, batch).unwrap();
    let params = data.params;
    let mut b = CpuQBatch::new(data);
    let r = train(&mut b, &set, configs, &params, 0, false, &AtomicBool::new(false), |_| {}).unwrap();
    (r, b.q_tables().unwrap())
}

#[test]
fn max_q_approaches_value_iteration() {
    // A small maze with loops; random starts visit every cell.
    let maze = common::ascii(&["S....#.", ".##.#..", "...#..#", ".#...#.", "...#..G"]);
    let gamma = 0.9;
    let rewards = Rewards::default();
    let vstar = maze.value_iteration(&rewards, gamma as f64, &SolveOptions::default()).unwrap();
    let cfg = AgentConfig {
        alpha: 0.5,
        gamma,
        epsilon: 0.3,
        q_init: 0.0,
        episodes: 4000,
        max_steps: 200,
        ..AgentConfig::default()
    };
    let batch = BatchConfig { start: StartMode::RandomOpen, ..BatchConfig::default() };
    let (r, q) = run(&maze, &[cfg], &batch);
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
    let configs: Vec<AgentConfig> = [(0.7, 0.7, 0.3), (0.5, 0.7, 0.1)]
        .iter()
        .flat_map(|&(alpha, gamma, epsilon)| {
            (0..8).map(move |i| AgentConfig {
                alpha,
                gamma,
                epsilon,
                q_init: 1.0,
                episodes: 1000,
                stream: i,
                ..AgentConfig::default()
            })
        })
        .collect();
    let (r, _) = run(&maze, &configs, &BatchConfig::default());
    for row in &r.rows {
        assert!(
            row.converged,
            "agent {} (alpha {}, gamma {}) did not converge",
            row.agent, row.alpha, row.gamma
        );
        assert_eq!(row.final_path_len, Some(93), "agent {}", row.agent);
        assert!(row.converged_episode.unwrap() <= row.episodes);
        assert!(row.steps_to_first_goal.unwrap() <= row.converged_steps.unwrap());
    }
    assert_eq!(r.converged_fraction, 1.0);
    assert_eq!(r.mean_final_path_len, Some(93.0));
}

#[test]
fn schedules_and_adaptive_rules_behave_as_documented() {
    let maze = common::ascii(&["S....", ".###.", "....G"]);
    let base = AgentConfig { episodes: 300, max_steps: 100, q_init: 1.0, ..AgentConfig::default() };
    let configs = [
        AgentConfig {
            epsilon: 0.5,
            epsilon_schedule: EpsilonSchedule::Decay { decay: 0.01, min: 0.05 },
            ..base
        },
        AgentConfig {
            epsilon: 0.5,
            epsilon_schedule: EpsilonSchedule::Linear { steps: 100, min: 0.02 },
            ..base
        },
        AgentConfig {
            epsilon: 0.5,
            epsilon_schedule: EpsilonSchedule::Adaptive { rate: 0.2, min: 0.1 },
            ..base
        },
        AgentConfig { adaptive_alpha: Some(AdaptiveAlpha { beta: 2.0, min: 0.05 }), ..base },
        AgentConfig {
            gamma: 0.8,
            adaptive_gamma: Some(AdaptiveGamma { eta: 0.01, min: 0.6, max: 0.95 }),
            ..base
        },
        AgentConfig { epsilon_schedule: EpsilonSchedule::None, ..base },
    ];
    let (r, _) = run(&maze, &configs, &BatchConfig::default());
    let rows = &r.rows;
    assert_eq!(rows[0].final_epsilon, 0.05, "multiplicative decay ends on its floor");
    assert_eq!(rows[1].final_epsilon, 0.02, "linear decay ends on its floor");
    assert!((0.1..=0.5).contains(&rows[2].final_epsilon), "adaptive epsilon {}", rows[2].final_epsilon);
    assert!(
        rows[3].final_alpha < 0.7 && rows[3].final_alpha >= 0.05,
        "adaptive alpha {}",
        rows[3].final_alpha
    );
    assert!((0.6..=0.95).contains(&rows[4].final_gamma), "adaptive gamma {}", rows[4].final_gamma);
    assert_eq!(rows[5].final_epsilon, base.epsilon, "greedy mode leaves epsilon alone");
    for row in rows {
        assert_eq!(row.episodes, 300);
        assert_eq!(row.final_path_len, Some(6), "agent {}: the shortest path is 6", row.agent);
    }
    // Curves: the first episodes one by one.
    assert_eq!(rows[0].curve[0].episode, 0);
    assert_eq!(rows[0].curve[1].episode, 1);
    assert_eq!(rows[0].curve.len(), 300.min(BatchConfig::default().curve_len as usize));
}

#[test]
fn nonsense_settings_are_errors_naming_the_option() {
    let maze = common::ascii(&["S.G"]);
    let set = MazeSet::single(&maze).unwrap();
    let bad = [
        (AgentConfig { alpha: 0.0, ..AgentConfig::default() }, "--alpha"),
        (AgentConfig { alpha: 1.5, ..AgentConfig::default() }, "--alpha"),
        (AgentConfig { gamma: 1.01, ..AgentConfig::default() }, "--gamma"),
        (AgentConfig { epsilon: f32::NAN, ..AgentConfig::default() }, "--epsilon"),
        (AgentConfig { episodes: 0, ..AgentConfig::default() }, "--episodes"),
        (AgentConfig { episodes: 1_000_000, max_steps: 1_000_000, ..AgentConfig::default() }, "--episodes"),
        (AgentConfig { max_steps: 0, ..AgentConfig::default() }, "--max-steps"),
        (
            AgentConfig {
                epsilon_schedule: EpsilonSchedule::Decay { decay: 1.0, min: 0.0 },
                ..AgentConfig::default()
            },
            "--epsilon-decay",
        ),
        (
            AgentConfig {
                adaptive_alpha: Some(AdaptiveAlpha { beta: -1.0, min: 0.1 }),
                ..AgentConfig::default()
            },
            "--adaptive-alpha",
        ),
        (
            AgentConfig {
                adaptive_gamma: Some(AdaptiveGamma { eta: 0.1, min: 0.9, max: 0.5 }),
                ..AgentConfig::default()
            },
            "--gamma-min",
        ),
    ];
    let more = [
        (
            AgentConfig {
                epsilon: 0.005,
                epsilon_schedule: EpsilonSchedule::Decay { decay: 0.001, min: 0.01 },
                ..AgentConfig::default()
            },
            "--epsilon-min",
        ),
        (
            AgentConfig {
                alpha: 0.005,
                adaptive_alpha: Some(AdaptiveAlpha { beta: 1.0, min: 0.01 }),
                ..AgentConfig::default()
            },
            "--alpha-min",
        ),
        (
            AgentConfig {
                gamma: 0.99,
                adaptive_gamma: Some(AdaptiveGamma { eta: 0.1, min: 0.5, max: 0.9 }),
                ..AgentConfig::default()
            },
            "--gamma-min",
        ),
    ];
    for (cfg, name) in bad.into_iter().chain(more) {
        let err = QBatchData::new(set.clone(), &[cfg], &BatchConfig::default()).unwrap_err().to_string();
        assert!(err.contains(name), "expected {name} in: {err}");
    }
    let err = QBatchData::new(set, &[], &BatchConfig::default()).unwrap_err().to_string();
    assert!(err.contains("--agents"), "{err}");
}

#[test]
fn a_stop_request_returns_partial_results() {
    let maze = paper_maze();
    let configs = [AgentConfig { episodes: 100_000, ..AgentConfig::default() }];
    let set = MazeSet::single(&maze).unwrap();
    let data = QBatchData::new(set.clone(), &configs, &BatchConfig::default()).unwrap();
    let params = data.params;
    let mut b = CpuQBatch::new(data);
    let r = train(&mut b, &set, &configs, &params, 1000, false, &AtomicBool::new(true), |_| {}).unwrap();
    assert!(r.interrupted);
    assert_eq!(r.total_steps, 1000, "stops after the dispatch in flight");
    assert_eq!(r.rows.len(), 1);
}

#[test]
fn the_last_episode_counts_and_interrupted_agents_get_a_full_greedy_walk() {
    let maze = paper_maze();
    let set = MazeSet::single(&maze).unwrap();
    // Checks every 5000 episodes never fire in a 1000-episode budget: convergence must still be
    // seen at the end.
    let configs = [AgentConfig { q_init: 1.0, episodes: 1000, ..AgentConfig::default() }];
    let batch = BatchConfig { check_every: 5000, ..BatchConfig::default() };
    let (r, _) = run(&maze, &configs, &batch);
    assert_eq!(r.rows[0].final_path_len, Some(93));
    assert!(r.rows[0].converged && r.rows[0].converged_episode == Some(1000));

    // Train to convergence, then stop a second batch with the same agent mid-budget: its final
    // path comes from a full walk, not the last (capped) check.
    let configs = [AgentConfig { q_init: 1.0, episodes: 100_000, ..AgentConfig::default() }];
    let data =
        QBatchData::new(set.clone(), &configs, &BatchConfig { check_every: 0, ..BatchConfig::default() })
            .unwrap();
    let params = data.params;
    let mut b = CpuQBatch::new(data);
    b.run(3_000_000).unwrap();
    let r = train(&mut b, &set, &configs, &params, 1000, false, &AtomicBool::new(true), |_| {}).unwrap();
    assert!(r.interrupted);
    assert_eq!(r.rows[0].final_path_len, Some(93));
}
