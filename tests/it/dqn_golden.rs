//! The golden DQN runs: short `train dqn` runs through the library (`DqnSettings` ->
//! `settings::dqn::batch_data` -> `DqnBatch`) on the CPU device, whose final weights must keep the
//! bits recorded in `tests/data/dqn_golden.txt`. They pin the CPU path: a refactor of the learners,
//! the mirror or the fast path that changes one bit of one weight fails here, with the run named.
//! The same runs through the plain mirror of the kernel (`DqnTrain::reference`) must give the same
//! lines.
//!
//! Between them the runs cover both optimisers, both losses, one-step and n-step targets, soft and
//! hard target updates, double and plain targets, each encoding, clipping with weight decay, a
//! learning-rate decay that reaches its floor, two updates per step, minibatches and hidden widths
//! that are not multiples of eight (and widths 1 and 64), and an agent training on two mazes.
//!
//! Each line of the file is `name updates online target moments`: the agent's gradient steps and
//! FNV-1a hashes of the bits of its online network, its target network and Adam's m and v (zero
//! words for SGD). The gradient region is scratch and not hashed. When a change is meant to change
//! the weights (say why in its commit), `MAZERL_BLESS=1 cargo test --test it dqn_golden` rewrites
//! the file.

use mazerl::dqn::DqnBatch;
use mazerl::kernels::cpu::dqn_train::NetLayout;
use mazerl::kernels::dqn_train::DqnTrain;
use mazerl::kernels::layout::{DqnAgentState, OPT_ADAM};
use mazerl::kernels::Device;
use mazerl::maze::{GenOptions, Maze};
use mazerl::settings::dqn::{batch_data, DqnRun};
use mazerl::settings::DqnSettings;

use crate::common;

const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/dqn_golden.txt");

/// 15 x 9, generated (the same bytes every run).
fn maze(seed: u32) -> Maze {
    Maze::generate(&GenOptions { wall_density: Some(0.42), ..GenOptions::new(15, 9, seed) }).unwrap()
}

/// What every golden run shares: short, small memories, learning from the start.
fn base() -> DqnSettings {
    DqnSettings {
        iterations: 40,
        max_steps: 80,
        epsilon_decay: Some(2e-3),
        epsilon_min: 0.1,
        lr: 2e-3,
        lr_min: 2e-4,
        lr_decay_steps: 5_000,
        buffer: 400,
        holdout: 16,
        learn_start: 32,
        batch_size: 16,
        check_every: 4,
        ..DqnSettings::default()
    }
}

/// Named networks.
type Runs = Vec<(&'static str, DqnSettings)>;

/// One batch per encoding (the settings a batch must share), its networks named.
fn batches() -> Vec<(Vec<Maze>, Runs)> {
    let b = base;
    let onehot = vec![
        // Adam, Huber, two-step double-DQN targets, hard copies: the defaults, scaled down.
        ("onehot-adam-huber-n2-hard-double-h10", DqnSettings { hidden: 10, target_update: 25, ..b() }),
        (
            "onehot-sgd-mse-n1-tau-plain-h13-b13",
            DqnSettings {
                hidden: 13,
                optimizer: "sgd".into(),
                lr: 0.05,
                lr_min: 0.05,
                lr_decay_steps: 0,
                mse: true,
                huber: 1.0,
                n_step: 1,
                tau: Some(0.1),
                no_double: true,
                batch_size: 13,
                ..b()
            },
        ),
        (
            "onehot-adam-mse-n4-tau-h64-b20-lrfloor",
            DqnSettings {
                hidden: 64,
                mse: true,
                n_step: 4,
                tau: Some(0.02),
                batch_size: 20,
                lr_decay_steps: 100,
                ..b()
            },
        ),
        (
            "onehot-sgd-huber-n3-hard-double-h1-b1",
            DqnSettings {
                hidden: 1,
                optimizer: "sgd".into(),
                lr: 0.1,
                huber: 0.5,
                n_step: 3,
                target_update: 7,
                batch_size: 1,
                ..b()
            },
        ),
    ];
    let coords = vec![
        (
            "coords-adam-huber-n2-hard-plain-h7-2upd",
            DqnSettings {
                hidden: 7,
                target_update: 10,
                no_double: true,
                updates_per_step: 2,
                train_every: 2,
                ..b()
            },
        ),
        (
            "coords-sgd-mse-n1-hard-double-h16",
            DqnSettings {
                hidden: 16,
                optimizer: "sgd".into(),
                lr: 0.02,
                mse: true,
                n_step: 1,
                target_update: 40,
                ..b()
            },
        ),
    ];
    let sensors = vec![
        (
            "sensors-adam-huber-n3-tau-double-clip-wd-h30-b20",
            DqnSettings {
                hidden: 30,
                grad_clip: Some(0.05),
                weight_decay: 1e-3,
                n_step: 3,
                tau: Some(0.05),
                batch_size: 20,
                ..b()
            },
        ),
        (
            "sensors-sgd-huber-n2-hard-plain-clip-wd-h9-b9",
            DqnSettings {
                hidden: 9,
                optimizer: "sgd".into(),
                lr: 0.03,
                grad_clip: Some(0.1),
                weight_decay: 1e-2,
                target_update: 15,
                no_double: true,
                batch_size: 9,
                ..b()
            },
        ),
    ];
    let enc = |e: &str, runs: Runs| {
        runs.into_iter().map(|(n, s)| (n, DqnSettings { encoding: e.into(), ..s })).collect()
    };
    vec![
        (vec![maze(1)], enc("onehot", onehot)),
        (vec![maze(2)], enc("coords", coords)),
        // Two mazes, one per iteration in turn (a transition's maze slot, the feature table's
        // second maze).
        (
            vec![maze(3), common::ascii(&["S..#...", ".#.#.#.", ".#...#.", ".####..", "......G"])],
            enc("sensors", sensors),
        ),
    ]
}

/// FNV-1a over the bits of `xs`.
fn fnv(xs: &[f32]) -> u64 {
    xs.iter()
        .flat_map(|x| x.to_bits().to_le_bytes())
        .fold(0xcbf2_9ce4_8422_2325, |h, byte| (h ^ byte as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The golden lines of every run, in order, through the fast path (`DqnBatch` on the CPU device)
/// or the plain mirror.
fn golden_lines(mirror: bool) -> Vec<String> {
    let mut out = Vec::new();
    for (mazes, runs) in batches() {
        let dqn_runs: Vec<DqnRun<'_>> = runs
            .iter()
            .enumerate()
            .map(|(i, (_, s))| DqnRun { settings: s, seed: 11, stream: i as u32 })
            .collect();
        let data = batch_data(&mazes, &dqn_runs).unwrap();
        let (init, agents, in_dim) = (data.net.clone(), data.agents.clone(), data.params.in_dim);
        let mut b = if mirror {
            Runner::Mirror(Box::new(DqnTrain::reference(data).unwrap()))
        } else {
            Runner::Fast(Box::new(DqnBatch::new(&Device::Cpu, data).unwrap()))
        };
        // Uneven dispatch lengths: a dispatch boundary must not show either.
        for k in (1..).map(|i| 37 + i % 5) {
            if b.states().iter().all(|s| s.done != 0) {
                break;
            }
            b.run(k);
        }
        let (nets, states) = (b.nets(), b.states());
        for (((name, _), ap), s) in runs.iter().zip(&agents).zip(&states) {
            let pn = NetLayout::new(in_dim, ap.hidden).len;
            let region = &nets[ap.net_offset as usize..];
            let moments = if ap.optimizer == OPT_ADAM { &region[3 * pn..5 * pn] } else { &[][..] };
            // Not degenerate: every network trained, and its weights moved.
            assert!(s.updates >= 100, "{name}: {} gradient steps pin too little", s.updates);
            assert_ne!(&region[..pn], &init[ap.net_offset as usize..][..pn], "{name}: weights never moved");
            out.push(format!(
                "{name} {} {:016x} {:016x} {:016x}",
                s.updates,
                fnv(&region[..pn]),
                fnv(&region[pn..2 * pn]),
                fnv(moments)
            ));
        }
    }
    out
}

/// A batch on the CPU: the fast path or the mirror.
enum Runner {
    Fast(Box<DqnBatch>),
    Mirror(Box<DqnTrain>),
}

impl Runner {
    fn run(&mut self, k: u32) {
        match self {
            Runner::Fast(b) => b.run(k).unwrap(),
            Runner::Mirror(b) => b.run(k).unwrap(),
        }
    }

    fn states(&self) -> Vec<DqnAgentState> {
        match self {
            Runner::Fast(b) => b.states().unwrap(),
            Runner::Mirror(b) => b.states().unwrap(),
        }
    }

    fn nets(&self) -> Vec<f32> {
        match self {
            Runner::Fast(b) => b.nets().unwrap(),
            Runner::Mirror(b) => b.nets().unwrap().into_owned(),
        }
    }
}

#[test]
fn golden_weights_keep_their_bits() {
    check(golden_lines(false), "fast path");
}

#[test]
fn the_plain_mirror_gives_the_golden_weights() {
    check(golden_lines(true), "mirror");
}

/// `got` against the recorded lines (or, with `MAZERL_BLESS=1`, the fast path's lines recorded).
fn check(got: Vec<String>, path: &str) {
    if path == "fast path" && std::env::var("MAZERL_BLESS").is_ok_and(|v| v == "1") {
        let text = got.iter().map(|l| format!("{l}\n")).collect::<String>();
        std::fs::write(GOLDEN, text).unwrap();
        eprintln!("wrote {GOLDEN}");
        return;
    }
    let text = std::fs::read_to_string(GOLDEN).expect("tests/data/dqn_golden.txt");
    let want: Vec<&str> = text.lines().collect();
    assert_eq!(got.len(), want.len(), "golden runs: {} computed, {} recorded", got.len(), want.len());
    let changed: Vec<String> = got
        .iter()
        .zip(&want)
        .filter(|(g, w)| g != w)
        .map(|(g, w)| format!("  recorded {w}\n  computed {g}"))
        .collect();
    assert!(
        changed.is_empty(),
        "{path}: {} of {} golden DQN runs changed (name updates online target moments):\n{}",
        changed.len(),
        got.len(),
        changed.join("\n")
    );
}
