//! The learner abstraction's promise, for both learners on every device: a batch advanced to
//! boundaries in several steps, or saved at a boundary and restored into a batch packed another
//! way, ends with exactly the bits of one uninterrupted run (states, tables or networks, curves,
//! outcomes). Halving and PBT sweeps rest on it.

use std::sync::atomic::AtomicBool;

use mazerl::dqn::DqnBatch;
use mazerl::kernels::{Device, MazeSet};
use mazerl::learn::{Outcome, Saved};
use mazerl::maze::Maze;
use mazerl::qlearn::QBatch;
use mazerl::settings::{DqnSettings, Learner, Mazes, QSettings, Run};

use crate::common::{self, test_device};

/// What must agree between two ways of training: the outcome without its window and timing
/// fields, and every agent's whole saved state.
type Finish = (Vec<Outcome>, Vec<Saved>);

fn finish<L: Learner>(batch: &L, mazes: &Mazes<'_>) -> Finish {
    let outcomes = batch
        .outcomes(mazes)
        .unwrap()
        .into_iter()
        .map(|o| Outcome {
            mean_steps: None,
            mean_return: None,
            converged_seconds: None,
            agent_seconds: None,
            ..o
        })
        .collect();
    (outcomes, batch.save().unwrap())
}

fn runs<S>(settings: &[S]) -> Vec<Run<'_, S>> {
    settings.iter().enumerate().map(|(i, s)| Run { settings: s, seed: 7, stream: i as u32 }).collect()
}

/// One uninterrupted run against (a) the same batch advanced through `bounds`, and (b) a batch
/// saved at the first bound and restored, agents in reverse order, into a fresh batch.
fn same_bits<L: Learner>(device: &Device, mazes: &Mazes<'_>, settings: &[L::Settings], bounds: &[u32]) {
    let stop = AtomicBool::new(false);
    let runs = runs(settings);
    let mut whole = L::build(device, mazes, &runs, &[]).unwrap();
    whole.advance(u32::MAX, &stop, &mut |_| {}).unwrap();
    let want = finish(&whole, mazes);

    let mut steps = L::build(device, mazes, &runs, &[]).unwrap();
    for &b in bounds {
        steps.advance(b, &stop, &mut |_| {}).unwrap();
        let at = steps.outcomes(mazes).unwrap();
        assert!(at.iter().all(|o| o.episodes <= b), "an agent ran past the boundary {b}");
    }
    steps.advance(u32::MAX, &stop, &mut |_| {}).unwrap();
    let got = finish(&steps, mazes);
    for i in 0..runs.len() {
        assert_eq!(got.0[i], want.0[i], "agent {i}: outcome after boundaries {bounds:?}");
        assert!(got.1[i] == want.1[i], "agent {i}: state after boundaries {bounds:?} differs");
    }

    let mut first = L::build(device, mazes, &runs, &[]).unwrap();
    first.advance(bounds[0], &stop, &mut |_| {}).unwrap();
    let saved = first.save().unwrap();
    let reversed: Vec<_> = runs.iter().rev().copied().collect();
    let restored: Vec<Option<&Saved>> = saved.iter().rev().map(Some).collect();
    let mut second = L::build(device, mazes, &reversed, &restored).unwrap();
    second.advance(u32::MAX, &stop, &mut |_| {}).unwrap();
    let got = finish(&second, mazes);
    let n = runs.len();
    for i in 0..n {
        assert_eq!(got.0[n - 1 - i], want.0[i], "agent {i}: outcome after save and restore");
        assert!(got.1[n - 1 - i] == want.1[i], "agent {i}: state after save and restore differs");
    }
}

fn q_settings() -> Vec<QSettings> {
    let base = QSettings { episodes: 60, max_steps: 400, ..QSettings::default() };
    vec![
        QSettings { alpha: 0.5, epsilon: 0.2, ..base.clone() },
        QSettings { adaptive_alpha: Some(1.0), adaptive_gamma: Some(0.01), gamma_min: 0.5, ..base.clone() },
        QSettings { no_epsilon: true, q_init: Some(1.0), ..base.clone() },
        QSettings { epsilon_linear: Some(2000), epsilon: 0.5, ..base.clone() },
        QSettings { adaptive_epsilon: Some(0.1), epsilon: 0.4, random_start: false, ..base.clone() },
        QSettings { epsilon_decay: Some(0.001), epsilon: 0.6, ..base.clone() },
        QSettings { gamma: 0.95, ..base.clone() },
        QSettings { alpha: 0.9, epsilon: 0.05, ..base.clone() },
        QSettings { alpha: 0.3, ..base },
    ]
}

fn q_advances_and_restores(device: &Device) {
    let maze = common::paper_maze();
    let set = MazeSet::single(&maze).unwrap();
    let mazes = Mazes { train: std::slice::from_ref(&maze), set: &set, eval: &[] };
    same_bits::<QBatch>(device, &mazes, &q_settings(), &[10, 11, 40]);
}
test_device!(q_advances_and_restores_bit_for_bit, q_advances_and_restores);

fn dqn_settings() -> Vec<DqnSettings> {
    let base = DqnSettings {
        iterations: 24,
        max_steps: 60,
        buffer: 300,
        holdout: 16,
        learn_start: 32,
        batch_size: 8,
        hidden: 6,
        target_update: 20,
        ..DqnSettings::default()
    };
    vec![
        DqnSettings { optimizer: "sgd".into(), lr: 0.01, ..base.clone() },
        DqnSettings { tau: Some(0.05), target_update: DqnSettings::default().target_update, ..base.clone() },
        DqnSettings { hidden: 9, n_step: 3, mse: true, huber: DqnSettings::default().huber, ..base.clone() },
        DqnSettings { stop_at_converged: true, ..base },
    ]
}

fn dqn_advances_and_restores(device: &Device) {
    let maze = common::ascii(&["S....#", ".##.#.", "......", "#.##.G"]);
    let set = MazeSet::single(&maze).unwrap();
    let mazes = Mazes { train: std::slice::from_ref(&maze), set: &set, eval: &[] };
    same_bits::<DqnBatch>(device, &mazes, &dqn_settings(), &[5, 6, 17]);
}
test_device!(dqn_advances_and_restores_bit_for_bit, dqn_advances_and_restores);

#[test]
fn a_boundary_off_the_check_interval_is_refused() {
    let maze: Maze = common::ascii(&["S...G"]);
    let set = MazeSet::single(&maze).unwrap();
    let mazes = Mazes { train: std::slice::from_ref(&maze), set: &set, eval: &[] };
    let s = [QSettings { episodes: 20, check_every: 4, ..QSettings::default() }];
    let mut b = QBatch::build(&Device::Cpu, &mazes, &runs(&s), &[]).unwrap();
    let e = Learner::advance(&mut b, 10, &AtomicBool::new(false), &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("not a multiple of check_every 4"), "{e}");
    assert!(Learner::advance(&mut b, 12, &AtomicBool::new(false), &mut |_| {}).is_ok());
}

#[test]
fn a_saved_state_of_other_settings_is_refused() {
    let maze: Maze = common::ascii(&["S...G"]);
    let set = MazeSet::single(&maze).unwrap();
    let mazes = Mazes { train: std::slice::from_ref(&maze), set: &set, eval: &[] };
    let s = [QSettings { episodes: 5, ..QSettings::default() }];
    let wrong = Saved { words: vec![0; 3] };
    let e = QBatch::build(&Device::Cpu, &mazes, &runs(&s), &[Some(&wrong)]).unwrap_err().to_string();
    assert!(e.contains("saved state has 3 words"), "{e}");
}
