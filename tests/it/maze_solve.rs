//! The value-iteration oracle: closed forms on corridors, shortest paths from the greedy policy,
//! and agreement with a plain value iteration on random mazes with any sign of reward.

use mazerl::env::Rewards;
use mazerl::maze::{Action, Cell, GenOptions, Maze, ParseOptions, SolveOptions};
use mazerl::rng::Stream;

/// Rewards with step and wall penalties (goal 10, step -0.1, wall -1): they exercise every term of
/// the solver, and gamma = 1 converges with them.
fn penalties() -> Rewards {
    Rewards { goal: 10.0, step: -0.1, wall: -1.0 }
}

fn parse(text: &str) -> Maze {
    Maze::parse(text, &ParseOptions { allow_unreachable: true, file: None }).unwrap()
}

fn solve(m: &Maze, r: &Rewards, gamma: f64) -> mazerl::maze::Solution {
    let s = m.value_iteration(r, gamma, &SolveOptions::default()).unwrap();
    assert!(s.converged);
    s
}

/// V of a cell `d` moves from the goal when walking straight there: d-1 steps, then the goal.
fn corridor_value(d: u32, r: &Rewards, gamma: f64) -> f64 {
    let (step, goal) = (r.step as f64, r.goal as f64);
    (0..d - 1).map(|t| gamma.powi(t as i32) * step).sum::<f64>() + gamma.powi(d as i32 - 1) * goal
}

#[test]
fn corridor_matches_the_closed_form() {
    let m = parse("2 1 1 1 1 1 3");
    let r = penalties();
    for gamma in [0.0, 0.5, 0.9, 0.99, 1.0] {
        let s = solve(&m, &r, gamma);
        for i in 0..6 {
            let want = corridor_value(6 - i as u32, &r, gamma);
            assert!((s.v[i] - want).abs() < 1e-12, "gamma {gamma} cell {i}: {} vs {want}", s.v[i]);
            if gamma > 0.0 {
                // (At gamma 0 every step ties with stepping back, and the first action wins.)
                assert_eq!(s.policy[i], Some(Action::Right));
            }
            // A bump costs the wall reward and leaves the agent where it was.
            let bump = r.wall as f64 + gamma * s.v[i];
            assert!((s.q[i][Action::Up as usize] - bump).abs() < 1e-12);
        }
        assert_eq!(s.v[6], 0.0);
        assert_eq!(s.q[6], [0.0; 4]);
        assert_eq!(s.policy[6], None);
    }
}

#[test]
fn walls_are_nan_and_dead_regions_follow_the_convention() {
    let m = parse("2 1 0 1 1\n0 3 0 0 0");
    let r = penalties();
    let s = solve(&m, &r, 0.9);
    assert!(s.v[2].is_nan() && s.q[2].iter().all(|q| q.is_nan()) && s.policy[2].is_none());
    // Cells 3, 4 cannot reach the goal: the best is to keep stepping (-0.1 beats bumping, -1).
    assert!((s.v[3] - (r.step as f64 / (1.0 - 0.9))).abs() < 1e-12, "{}", s.v[3]);
    let s1 = solve(&m, &r, 1.0);
    assert_eq!(s1.v[3], f64::NEG_INFINITY);
    assert!((s1.v[0] - (r.step as f64 + r.goal as f64)).abs() < 1e-12);
}

#[test]
fn greedy_policy_walks_a_shortest_path() {
    let m =
        Maze::load(concat!(env!("CARGO_MANIFEST_DIR"), "/mazes/paper-61x21.txt"), &ParseOptions::default())
            .unwrap();
    let want = m.metrics().shortest_path.unwrap();
    for (r, gamma) in
        [(penalties(), 0.9), (penalties(), 1.0), (Rewards { goal: 1.0, step: -1.0, wall: -1.0 }, 0.99)]
    {
        let s = solve(&m, &r, gamma);
        let mut at = m.start();
        let mut steps = 0;
        while m.cells()[at] != Cell::Goal {
            at = m.neighbor(at, s.policy[at].unwrap()).expect("the greedy policy never bumps here");
            steps += 1;
            assert!(steps <= want, "the greedy walk is longer than the BFS path");
        }
        assert_eq!(steps, want);
    }
}

/// Plain synchronous value iteration, as a textbook writes it.
fn plain_vi(m: &Maze, r: &Rewards, gamma: f64, sweeps: usize) -> Vec<f64> {
    let mut v = vec![0.0f64; m.len()];
    for _ in 0..sweeps {
        let old = v.clone();
        for s in 0..m.len() {
            if !matches!(m.cells()[s], Cell::Open | Cell::Start) {
                continue;
            }
            v[s] = Action::ALL
                .iter()
                .map(|&a| match m.neighbor(s, a) {
                    Some(n) if m.cells()[n] == Cell::Goal => r.goal as f64,
                    Some(n) => r.step as f64 + gamma * old[n],
                    None => r.wall as f64 + gamma * old[s],
                })
                .fold(f64::NEG_INFINITY, f64::max);
        }
    }
    v
}

#[test]
fn agrees_with_plain_value_iteration_for_any_rewards() {
    let mut rng = Stream::new(11, 3);
    let mut reward = || (rng.below(41) as f32 - 20.0) / 4.0;
    for seed in 0..24u32 {
        let mut o = GenOptions::new(11 + 2 * (seed as usize % 3), 9, seed);
        o.wall_density = Some(0.45);
        let m = Maze::generate(&o).unwrap();
        let r = Rewards { goal: reward(), step: reward(), wall: reward() };
        for gamma in [0.0, 0.3, 0.8] {
            let s = solve(&m, &r, gamma);
            let v = plain_vi(&m, &r, gamma, 400);
            for (i, cell) in m.cells().iter().enumerate() {
                if cell.is_passable() && *cell != Cell::Goal {
                    assert!(
                        (s.v[i] - v[i]).abs() < 1e-9 * (1.0 + v[i].abs()),
                        "seed {seed} {r:?} gamma {gamma} cell {i}: {} vs {}",
                        s.v[i],
                        v[i]
                    );
                    let best = s.q[i].iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    assert!((best - s.v[i]).abs() < 1e-9 * (1.0 + best.abs()));
                }
            }
        }
    }
}

#[test]
fn rejects_bad_gamma_and_rewards() {
    let m = parse("2 1 3");
    let r = penalties();
    for gamma in [-0.1, 1.5, f64::NAN] {
        let e = m.value_iteration(&r, gamma, &SolveOptions::default()).unwrap_err();
        assert!(e.to_string().contains("invalid gamma"), "{e}");
    }
    let free_steps = Rewards { step: 0.0, ..r };
    let e = m.value_iteration(&free_steps, 1.0, &SolveOptions::default()).unwrap_err();
    assert!(e.to_string().contains("diverges"), "{e}");
    let nan = Rewards { wall: f32::NAN, ..r };
    let e = m.value_iteration(&nan, 0.9, &SolveOptions::default()).unwrap_err();
    assert!(e.to_string().contains("invalid reward_wall"), "{e}");
}
