//! DQN learning on the CPU path: a small maze is learned in well under a second, the measurements
//! agree with their definitions, the schedules and settings behave as documented, and nonsense is
//! refused by name.

use std::sync::atomic::AtomicBool;

use mazerl::dqn::{self, metrics, BatchShape, DqnBatch};
use mazerl::kernels::cpu::common::policy::max4;
use mazerl::kernels::cpu::dqn_train::{forward, input, Acts, NetLayout};
use mazerl::kernels::Device;
use mazerl::learn::{Shown, TrainResult};
use mazerl::maze::{GenOptions, Maze, SolveOptions};
use mazerl::settings::dqn::{batch_data, DqnRun};
use mazerl::settings::DqnSettings;

/// 21 x 11, shortest path 26 (generated; the same bytes every run).
fn small_maze(seed: u32) -> Maze {
    Maze::generate(&GenOptions { wall_density: Some(0.42), ..GenOptions::new(21, 11, seed) }).unwrap()
}

/// A CPU batch of `settings` on `mazes`, network `i` on stream `i` (seed 0).
fn batch(mazes: &[Maze], settings: &[DqnSettings]) -> DqnBatch {
    let runs: Vec<DqnRun<'_>> =
        settings.iter().enumerate().map(|(i, s)| DqnRun { settings: s, seed: 0, stream: i as u32 }).collect();
    DqnBatch::new(&Device::Cpu, batch_data(mazes, &runs).unwrap()).unwrap()
}

fn train(mazes: &[Maze], settings: &[DqnSettings], eval: &[Maze]) -> (TrainResult, BatchShape, Vec<f32>) {
    let mut b = batch(mazes, settings);
    let r = b.train(mazes, eval, 0, &AtomicBool::new(false), |_| {}).unwrap();
    let nets = b.nets().unwrap();
    (r, b.layout().clone(), nets)
}

/// Settings for the 21 x 11 maze (the defaults are sized for the paper maze).
fn small_config() -> DqnSettings {
    DqnSettings {
        hidden: 16,
        iterations: 300,
        gamma: 0.95,
        epsilon_decay: Some(1e-4),
        epsilon_min: 0.05,
        lr: 1e-3,
        mse: true,
        batch_size: 16,
        buffer: 10_000,
        target_update: 200,
        no_double: true,
        // One-step targets: with epsilon still 0.05 at the end, n-step returns would estimate the
        // epsilon-greedy values, below V*, and this test measures R^2 against V*.
        n_step: 1,
        // Q starts at 0, as this setting was tuned (the default's mild optimism is sized for the
        // paper maze's values).
        q_init: 0.0,
        max_steps: 500,
        ..DqnSettings::default()
    }
}

#[test]
fn learns_a_small_maze_in_seconds() {
    let maze = small_maze(3);
    assert_eq!(maze.metrics().shortest_path, Some(26));
    // The defaults are sized for the 61x21 paper maze (epsilon decays over ~500k steps); a maze of
    // 134 open cells wants faster decay, a smaller minibatch, and fixed starts.
    // Fixed starts, checked every 10 iterations, so the convergence episodes below fall on checks.
    let small = DqnSettings { fixed_start: true, check_every: 10, ..small_config() };
    let cfgs = vec![small; 4];
    let (r, data, nets) = train(std::slice::from_ref(&maze), &cfgs, &[]);
    assert_eq!(r.rows.len(), 4);
    let totals = r.dqn.as_ref().expect("DQN totals");
    let paths: Vec<_> = r.rows.iter().map(|r| r.outcome.final_path_len).collect();
    assert!(totals.optimal_fraction >= 0.75, "{paths:?}");
    assert!(totals.r2_vstar_mean.unwrap() > 0.7, "R^2 vs V* {:?}", totals.r2_vstar_mean);
    assert!(totals.r2_targets_mean.unwrap() > 0.9, "R^2 vs targets {:?}", totals.r2_targets_mean);
    for row in &r.rows {
        assert_eq!(row.outcome.episodes, 300);
        assert_eq!(row.outcome.success, row.outcome.final_path_len.is_some());
        assert_eq!(row.outcome.optimal, row.outcome.final_path_len == Some(26));
        if row.outcome.converged {
            assert!(
                row.outcome.converged_episode.unwrap() <= 300
                    && row.outcome.converged_episode.unwrap() % 10 == 0
            );
        }
        assert!(row.outcome.updates.unwrap() > 0 && row.outcome.updates.unwrap() <= row.outcome.steps);
        assert!(row.curve.len() > 100 && row.curve.iter().skip(50).all(|p| p.loss.is_some()));
        assert!(row.outcome.agent_seconds.unwrap() > 0.0);
    }
    // R^2 against V* recomputed here from the read-back weights, by its definition.
    let sol =
        maze.value_iteration(&Default::default(), cfgs[0].gamma as f64, &SolveOptions::default()).unwrap();
    let ap = data.agents[0];
    let l = NetLayout::new(data.params.in_dim, ap.hidden);
    let th = &nets[ap.net_offset as usize..][..l.len];
    let mut acts = Acts::default();
    let (mut pred, mut want) = (Vec::new(), Vec::new());
    for c in 0..maze.len() {
        if maze.cells()[c].is_passable() && maze.cells()[c] != mazerl::maze::Cell::Goal {
            forward(th, &l, input(&data.params, &data.feat, 0, c as u32), &mut acts);
            pred.push(max4(acts.q) as f64);
            want.push(sol.v[c]);
        }
    }
    let mine = mazerl::stats::r_squared(&pred, &want).unwrap();
    assert!(
        (mine - r.rows[0].outcome.r2_vstar.unwrap()).abs() < 1e-9,
        "{mine} vs {:?}",
        r.rows[0].outcome.r2_vstar
    );
}

#[test]
fn widths_sweep_in_one_batch_and_results_do_not_depend_on_the_batch() {
    let maze = small_maze(3);
    let cfgs: Vec<DqnSettings> = [5u32, 30, 12]
        .iter()
        .map(|&h| DqnSettings { hidden: h, iterations: 40, ..DqnSettings::default() })
        .collect();
    let mazes = std::slice::from_ref(&maze);
    let (all, _, _) = train(mazes, &cfgs, &[]);
    // The 30-neuron network alone, on the stream it had in the batch.
    let runs = [DqnRun { settings: &cfgs[1], seed: 0, stream: 1 }];
    let mut b = DqnBatch::new(&Device::Cpu, batch_data(mazes, &runs).unwrap()).unwrap();
    let alone = b.train(mazes, &[], 0, &AtomicBool::new(false), |_| {}).unwrap();
    assert_eq!(
        all.rows.iter().map(|r| r.shown[0]).collect::<Vec<_>>(),
        [5, 30, 12].map(|h| ("hidden", Shown::U32(h)))
    );
    let (a, b) = (&all.rows[1], &alone.rows[0]);
    assert_eq!(
        (a.outcome.steps, a.outcome.updates, a.outcome.goals, a.outcome.final_path_len),
        (b.outcome.steps, b.outcome.updates, b.outcome.goals, b.outcome.final_path_len)
    );
    assert_eq!(a.outcome.r2_vstar, b.outcome.r2_vstar);
}

#[test]
fn unseen_mazes_are_scored_and_training_mazes_score_as_themselves() {
    let train_set: Vec<Maze> = (10..14).map(small_maze).collect();
    let cfg =
        DqnSettings { hidden: 24, iterations: 80, encoding: "sensors".into(), ..DqnSettings::default() };
    let unseen: Vec<Maze> = (20..26).map(small_maze).collect();
    let (r, _, _) = train(&train_set, std::slice::from_ref(&cfg), &unseen);
    let e = r.rows[0].outcome.eval_success.expect("evaluated");
    assert!((0.0..=1.0).contains(&e) && (e * 6.0).fract() == 0.0, "a share of 6 mazes: {e}");
    // Scored on the first training maze alone, the evaluation equals the training-maze result.
    let (r1, _, _) = train(&train_set[..1], &[cfg], &train_set[..1]);
    assert_eq!(r1.rows[0].outcome.eval_success, Some(if r1.rows[0].outcome.success { 1.0 } else { 0.0 }));
}

#[test]
fn one_hot_networks_refuse_larger_unseen_mazes() {
    let maze = small_maze(3);
    let b = batch(std::slice::from_ref(&maze), &[DqnSettings::default()]);
    let big = Maze::generate(&GenOptions::new(31, 21, 1)).unwrap();
    let err = metrics::EvalSet::new(&[big], &b.layout().params).unwrap_err();
    assert_eq!(err.setting_key(), Some("eval_mazes"), "{err}");
    assert!(err.to_string().contains("sensors"), "{err}");
}

#[test]
fn epsilon_schedules_end_where_documented() {
    let maze = small_maze(3);
    let base = DqnSettings {
        hidden: 4,
        iterations: 5,
        max_steps: 100,
        learn_start: 1 << 20,
        ..DqnSettings::default()
    };
    let cfgs = [
        DqnSettings { epsilon: 0.4, epsilon_fixed: true, ..base.clone() },
        DqnSettings { epsilon: 1.0, epsilon_decay: Some(0.5), epsilon_min: 0.05, ..base.clone() },
        DqnSettings { epsilon: 1.0, epsilon_linear: Some(10), epsilon_min: 0.2, ..base.clone() },
    ];
    let (r, _, _) = train(std::slice::from_ref(&maze), &cfgs, &[]);
    assert_eq!(r.rows[0].outcome.final_epsilon, 0.4);
    assert_eq!(r.rows[1].outcome.final_epsilon, 0.05);
    assert!((r.rows[2].outcome.final_epsilon - 0.2).abs() < 1e-6);
    assert!(
        r.rows.iter().all(|row| row.outcome.updates == Some(0)),
        "learn_start above the run: no gradient step"
    );
}

#[test]
fn nonsense_settings_are_errors_naming_the_key() {
    let maze = small_maze(3);
    let d = DqnSettings::default;
    let bad = [
        (DqnSettings { hidden: 0, ..d() }, "hidden"),
        (DqnSettings { hidden: 65, ..d() }, "hidden"),
        (DqnSettings { batch_size: 0, ..d() }, "batch_size"),
        (DqnSettings { batch_size: 65, ..d() }, "batch_size"),
        (DqnSettings { lr: 0.0, ..d() }, "lr"),
        (DqnSettings { lr: f32::NAN, ..d() }, "lr"),
        (DqnSettings { gamma: 1.5, ..d() }, "gamma"),
        (DqnSettings { fixed_tail: 1.5, ..d() }, "fixed_tail"),
        (DqnSettings { fixed_tail: f32::NAN, ..d() }, "fixed_tail"),
        (DqnSettings { buffer: 0, ..d() }, "buffer"),
        (DqnSettings { learn_start: 0, ..d() }, "learn_start"),
        (DqnSettings { train_every: 0, ..d() }, "train_every"),
        (DqnSettings { tau: Some(1.5), ..d() }, "tau"),
        (DqnSettings { tau: Some(0.1), target_update: 10, ..d() }, "tau/target_update"),
        (DqnSettings { target_update: 0, ..d() }, "target_update"),
        (DqnSettings { huber: -1.0, ..d() }, "huber"),
        (DqnSettings { mse: true, huber: 0.5, ..d() }, "mse/huber"),
        (DqnSettings { grad_clip: Some(0.0), ..d() }, "grad_clip"),
        (DqnSettings { weight_decay: -1.0, ..d() }, "weight_decay"),
        (DqnSettings { iterations: 0, ..d() }, "iterations"),
        (DqnSettings { lr_min: 1.0, lr_decay_steps: 10, ..d() }, "lr_min"),
        (DqnSettings { beta1: 1.0, ..d() }, "beta1/beta2"),
        (DqnSettings { encoding: "pixels".into(), ..d() }, "encoding"),
        (DqnSettings { optimizer: "rmsprop".into(), ..d() }, "optimizer"),
        (DqnSettings { fixed_start: true, alternate_starts: true, ..d() }, "alternate_starts"),
        (DqnSettings { epsilon_fixed: true, epsilon_linear: Some(5), ..d() }, "epsilon_fixed/epsilon_linear"),
    ];
    for (s, key) in bad {
        let runs = [DqnRun { settings: &s, seed: 0, stream: 0 }];
        let err = batch_data(std::slice::from_ref(&maze), &runs).unwrap_err();
        assert_eq!(err.setting_key(), Some(key), "{err}");
    }
}

/// The fixed tail: with exploring starts, the last `fixed_tail` of the iterations start on the
/// maze's start cell, and the rest do not.
#[test]
fn fixed_tail_starts_the_last_iterations_on_the_start_cell() {
    use mazerl::kernels::cpu::dqn_train::random_start;
    use mazerl::kernels::layout::PARAM_RANDOM_START;
    let at = |tail: f32, iterations: u32| {
        DqnSettings { fixed_tail: tail, iterations, ..DqnSettings::default() }.fixed_from()
    };
    assert_eq!(at(0.1, 2000), 1800);
    assert_eq!(at(0.0, 2000), u32::MAX, "no tail");
    assert_eq!(at(1.0, 2000), 0, "all fixed");
    assert_eq!(at(0.1, 4), u32::MAX, "rounds to no episode");
    assert_eq!(at(0.1, 5), 4, "rounds half up");
    assert!(random_start(PARAM_RANDOM_START, 1799, 1800) && !random_start(PARAM_RANDOM_START, 1800, 1800));
    assert!(!random_start(0, 3, u32::MAX), "fixed starts stay fixed");

    // Trained with exploring starts: the tail's episodes all start on the start cell, the others
    // on random open cells (of 134, so hardly ever the start cell).
    let maze = small_maze(3);
    let start = maze.start() as u32;
    let cfg =
        DqnSettings { hidden: 8, iterations: 60, fixed_tail: 0.25, max_steps: 200, ..DqnSettings::default() };
    let mut b = batch(std::slice::from_ref(&maze), &[cfg]);
    let mut starts = vec![b.states().unwrap()[0].pos];
    let mut episodes = 0;
    while b.states().unwrap()[0].done == 0 {
        b.run(1).unwrap();
        let s = b.states().unwrap()[0];
        if s.episodes != episodes && s.done == 0 {
            starts.push(s.pos);
            episodes = s.episodes;
        }
    }
    assert_eq!(starts.len(), 60);
    assert!(starts[45..].iter().all(|&p| p == start), "{:?}", &starts[45..]);
    assert!(starts[..45].iter().filter(|&&p| p != start).count() >= 40, "{:?}", &starts[..45]);
}

#[test]
fn weights_export_as_safetensors_the_network_computes() {
    let maze = small_maze(3);
    let cfgs = [
        DqnSettings { hidden: 6, iterations: 20, ..DqnSettings::default() },
        DqnSettings { hidden: 3, iterations: 20, ..DqnSettings::default() },
    ];
    let (_, data, nets) = train(std::slice::from_ref(&maze), &cfgs, &[]);
    let bytes = dqn::weights::safetensors(&nets, &data).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    assert_eq!((8 + n) % 8, 0, "data 8-byte aligned");
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let body = &bytes[8 + n..];
    let tensor = |name: &str| -> (Vec<usize>, Vec<f32>) {
        let t = &header[name];
        assert_eq!(t["dtype"], "F32", "{name}");
        let shape = t["shape"].as_array().unwrap().iter().map(|d| d.as_u64().unwrap() as usize).collect();
        let (a, b) = (
            t["data_offsets"][0].as_u64().unwrap() as usize,
            t["data_offsets"][1].as_u64().unwrap() as usize,
        );
        (shape, body[a..b].chunks(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect())
    };
    assert_eq!(header["__metadata__"]["agent1.hidden"], "3");
    // Layer by layer in numpy's convention (x @ w + b) on the start cell, against the engine.
    let (s1, w1) = tensor("agent1.w1");
    assert_eq!(s1, vec![maze.len(), 3]);
    let (_, b1) = tensor("agent1.b1");
    let (_, w2) = tensor("agent1.w2");
    let (_, b2) = tensor("agent1.b2");
    let (s3, w3) = tensor("agent1.w3");
    assert_eq!(s3, vec![3, 4]);
    let (_, b3) = tensor("agent1.b3");
    let c = maze.start();
    let a1: Vec<f32> = (0..3).map(|j| (w1[c * 3 + j] + b1[j]).max(0.0)).collect();
    let a2: Vec<f32> =
        (0..3).map(|j| ((0..3).map(|k| a1[k] * w2[k * 3 + j]).sum::<f32>() + b2[j]).max(0.0)).collect();
    let q: Vec<f32> = (0..4).map(|a| (0..3).map(|k| a2[k] * w3[k * 4 + a]).sum::<f32>() + b3[a]).collect();
    let ap = data.agents[1];
    let l = NetLayout::new(data.params.in_dim, ap.hidden);
    let mine = metrics::q_values(
        &nets[ap.net_offset as usize..][..l.len],
        &l,
        &data.params,
        &data.feat,
        0,
        maze.len() as u32,
    );
    for a in 0..4 {
        assert!(
            (q[a] - mine[c][a]).abs() <= 1e-5 * (1.0 + q[a].abs()),
            "action {a}: {} vs {}",
            q[a],
            mine[c][a]
        );
    }
}

#[test]
fn stop_at_converged_keeps_the_network_of_the_converged_check() {
    let maze = small_maze(3);
    let base = DqnSettings { fixed_start: true, ..small_config() };
    let cfgs: Vec<DqnSettings> =
        (0..4).map(|i| DqnSettings { stop_at_converged: i % 2 == 0, ..base.clone() }).collect();
    let (r, _, _) = train(std::slice::from_ref(&maze), &cfgs, &[]);
    let stopped: Vec<_> =
        r.rows.iter().filter(|row| cfgs[row.agent].stop_at_converged && row.outcome.converged).collect();
    assert!(!stopped.is_empty(), "no early-stopping network converged: {:?}", r.rows);
    for row in &stopped {
        // Training ended at the check that found the path, and that network is what was kept.
        assert_eq!(Some(row.outcome.episodes), row.outcome.converged_episode, "{row:?}");
        assert_eq!(row.outcome.final_path_len, Some(26), "{row:?}");
        assert!(row.outcome.episodes < 300);
    }
    // The same streams without the flag train on to the budget, unchanged up to the check.
    for row in r.rows.iter().filter(|row| !cfgs[row.agent].stop_at_converged) {
        assert_eq!(row.outcome.episodes, 300, "{row:?}");
    }
}
