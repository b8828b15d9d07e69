//! Sweeps end to end: spec checks and expansion, results independent of batching, a real sweep
//! killed with SIGKILL and resumed, torn lines, shards merged back, and summaries.
//!
//! Results are compared on their deterministic fields: every field of a runs.jsonl line except
//! `timing`, lines sorted by id.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use mazerl::kernels::DeviceRequest;
use mazerl::maze::{GenOptions, Maze};
use mazerl::sweep::{run_sweep, RunOptions, Shard, Spec};

pub(crate) fn manifest_path(p: &str) -> String {
    format!("{}/{p}", env!("CARGO_MANIFEST_DIR"))
}

/// A fresh folder for one test.
pub(crate) fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mazerl-sweep-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub(crate) fn mazerl(args: &[&str]) -> (i32, String) {
    mazerl_env(args, &[])
}

pub(crate) fn mazerl_env(args: &[&str], env: &[(&str, &str)]) -> (i32, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mazerl"));
    // Only the variables a test sets: a test run inside a Slurm or Kubernetes job must not see its own.
    for var in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_MAX",
        "SLURM_ARRAY_TASK_STEP",
        "JOB_COMPLETION_INDEX",
        "MAZERL_SHARD_COUNT",
    ] {
        cmd.env_remove(var);
    }
    let out =
        cmd.args(args).env("MAZERL_BACKEND", "cpu").envs(env.iter().copied()).output().expect("run mazerl");
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code().unwrap_or(-1), text)
}

pub(crate) fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The deterministic content of a sweep folder: each line without `timing`, sorted by id.
pub(crate) fn canonical(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
    let mut rows: Vec<(u64, String)> = text
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).expect("a whole JSON line");
            v.as_object_mut().unwrap().remove("timing").expect("a timing field");
            (v["id"].as_u64().unwrap(), v.to_string())
        })
        .collect();
    rows.sort();
    let ids: Vec<u64> = rows.iter().map(|r| r.0).collect();
    let mut dedup = ids.clone();
    dedup.dedup();
    assert_eq!(ids, dedup, "{} holds a run twice", dir.display());
    rows.into_iter().map(|r| r.1).collect()
}

pub(crate) fn line_count(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("runs.jsonl")).map_or(0, |t| t.matches('\n').count())
}

/// A small spec on the 5x5 maze: 2 cases x 2 schedules x 3 repeats = 12 runs, two batch keys
/// (episodes differ between cases).
pub(crate) fn tiny_spec(dir: &Path, seed: u32) -> PathBuf {
    let text = format!(
        r#"
algorithm = "q"
name = "tiny"
seed = {seed}
repeats = 3

[fixed]
maze = "{maze}"
max_steps = 200

[cases]
alpha = [0.5, 0.9]
gamma = [0.9, 0.8]
episodes = [30, 40]

[grid]
no_epsilon = [false, true]
"#,
        maze = manifest_path("mazes/tiny-5x5.txt")
    );
    let path = dir.join(format!("tiny-{seed}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

pub(crate) fn lib_run(
    spec: &Path,
    out: &Path,
    batch: usize,
    shard: Shard,
    resume: bool,
) -> mazerl::sweep::RunReport {
    let spec = Spec::load(spec).unwrap();
    let opts = RunOptions {
        out: out.to_path_buf(),
        backend: DeviceRequest::Cpu,
        resume,
        shard,
        batch: Some(batch),
        progress: false,
    };
    run_sweep(&spec, &opts, &AtomicBool::new(false), &mut |_| {}).unwrap()
}

#[test]
fn paper_q_example_is_the_papers_nine_cases_with_and_without_epsilon_and_adaptive() {
    let spec = Spec::load(Path::new(&manifest_path("examples/paper-q.toml"))).unwrap();
    assert_eq!((spec.configs.len(), spec.repeats, spec.total_runs()), (36, 50, 1800));
    let alpha = [0.2, 0.5, 0.7, 0.5, 0.7, 0.2, 0.5, 0.7, 0.2];
    let gamma = [0.5, 0.7, 0.9, 0.9, 0.5, 0.9, 0.7, 0.7, 0.5];
    let epsilon = [0.1, 0.3, 0.5, 0.1, 0.3, 0.5, 0.1, 0.3, 0.1];
    for (i, c) in spec.configs.iter().enumerate() {
        let case = i / 4; // cases outermost, then adaptive (2), then no_epsilon (2)
        assert_eq!(c.case, Some(case as u32 + 1));
        let s = c.settings.as_q().expect("a Q-learning spec");
        assert_eq!((s.alpha, s.gamma, s.epsilon), (alpha[case], gamma[case], epsilon[case]), "config {i}");
        assert_eq!(s.no_epsilon, i % 2 == 1, "config {i}");
        assert_eq!(s.adaptive_alpha.is_some(), (i / 2) % 2 == 1, "config {i}");
        assert_eq!(s.adaptive_gamma.is_some(), s.adaptive_alpha.is_some(), "config {i}");
        assert_eq!((s.episodes, s.maze.as_str()), (1000, "mazes/paper-61x21.txt"));
    }
    let seeds: std::collections::HashSet<u32> = (0..spec.total_runs()).map(|id| spec.run(id).seed).collect();
    assert_eq!(seeds.len(), 1800, "run seeds collide");
}

#[test]
fn paper_dqn_example_is_table_5s_nine_widths() {
    let spec = Spec::load(Path::new(&manifest_path("examples/paper-dqn.toml"))).unwrap();
    assert_eq!(spec.algorithm, mazerl::sweep::Algorithm::Dqn);
    let widths: Vec<u32> = spec.configs.iter().map(|c| c.settings.as_dqn().unwrap().hidden).collect();
    assert_eq!(widths, [20, 20, 15, 10, 25, 5, 30, 18, 15]);
    for c in &spec.configs {
        let s = c.settings.as_dqn().unwrap();
        assert_eq!(
            (s.iterations, s.maze.as_str(), s.encoding.as_str(), s.fixed_tail),
            (2000, "mazes/paper-61x21.txt", "onehot", 0.0)
        );
    }
    assert_eq!(spec.total_runs(), 9 * spec.repeats);
}

/// A DQN spec on the 5x5 maze: 2 widths x 2 learning rates x 2 repeats = 8 runs, learning fast.
pub(crate) fn tiny_dqn_spec(dir: &Path) -> PathBuf {
    let text = format!(
        r#"
algorithm = "dqn"
name = "tiny-dqn"
seed = 5
repeats = 2

[fixed]
maze = "{maze}"
iterations = 100
max_steps = 50
gamma = 0.9
n_step = 1 # one-step targets and a zero start: this 5x5 setting was tuned with them
q_init = 0.0
epsilon_decay = 0.002
epsilon_min = 0.05
buffer = 2000
learn_start = 32
batch_size = 16
target_update = 50
check_every = 5

[grid]
hidden = [4, 9]
lr = [0.003, 0.01]
"#,
        maze = manifest_path("mazes/tiny-5x5.txt")
    );
    let path = dir.join("tiny-dqn.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn dqn_sweeps_learn_do_not_depend_on_batching_and_shard_cleanly() {
    let dir = tmp("dqn");
    let spec = tiny_dqn_spec(&dir);
    let whole = dir.join("whole");
    let r = lib_run(&spec, &whole, 8, Shard::ALL, false);
    assert_eq!((r.expected, r.trained, r.batches), (8, 8, 1));
    let one_by_one = dir.join("one");
    assert_eq!(lib_run(&spec, &one_by_one, 1, Shard::ALL, false).batches, 8);
    assert_eq!(canonical(&whole), canonical(&one_by_one), "results depend on the batch size");
    let records = mazerl::sweep::store::read_runs(&whole, false).unwrap().0;
    let dqn: Vec<_> = records
        .iter()
        .map(|r| {
            assert_eq!(r.outcome.algorithm(), mazerl::sweep::Algorithm::Dqn, "run {}", r.id);
            &r.outcome
        })
        .collect();
    assert!(dqn.iter().all(|m| m.updates.unwrap() > 0 && m.r2_targets.is_some()), "{dqn:?}");
    // The 5x5 maze is learnt by most of these networks; a broken learner reaches the goal by luck only.
    let converged = dqn.iter().filter(|m| m.converged).count();
    assert!(converged >= 6, "only {converged} of 8 networks converged: {dqn:?}");
    assert!(records.iter().all(|r| r.curve.loss.is_some() && !r.curve.steps.is_empty()));
    // Two shards merge back to the whole sweep.
    for k in 0..2 {
        lib_run(&spec, &dir.join(format!("s{k}")), 3, Shard { index: k, count: 2 }, false);
    }
    let merged = dir.join("merged");
    let (code, text) = mazerl(&["sweep", "merge", p(&merged), p(&dir.join("s0")), p(&dir.join("s1"))]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(canonical(&merged), canonical(&whole));
    let (code, text) = mazerl(&["sweep", "summary", p(&whole)]);
    assert_eq!(code, 0, "{text}");
    let md = std::fs::read_to_string(whole.join("summary.md")).unwrap();
    assert!(md.contains("R² vs V*") && md.contains("| hidden | lr |"), "{md}");
    for stem in ["curves", "heatmap", "width_time", "width_r2"] {
        assert_plot(&whole, stem);
    }
}

/// A DQN sweep on a training pool with a held-out pool: the records and the summary carry the
/// held-out success rate and path ratio, and the results do not depend on batching.
#[test]
fn dqn_sweeps_on_pools_record_the_held_out_scores() {
    let dir = tmp("dqn-pool");
    let spec = dir.join("pool.toml");
    std::fs::write(
        &spec,
        r#"
algorithm = "dqn"
seed = 2
[fixed]
pool = 20
pool_size = "7x5"
pool_braid = 1.0
eval_pool = 6
encoding = "sensors"
iterations = 30
max_steps = 20
buffer = 500
learn_start = 16
batch_size = 8
[grid]
hidden = [4, 8]
"#,
    )
    .unwrap();
    let whole = dir.join("whole");
    assert_eq!(lib_run(&spec, &whole, 2, Shard::ALL, false).expected, 2);
    let one = dir.join("one");
    lib_run(&spec, &one, 1, Shard::ALL, false);
    assert_eq!(canonical(&whole), canonical(&one), "results depend on the batch size");
    let records = mazerl::sweep::store::read_runs(&whole, false).unwrap().0;
    for r in &records {
        let s = r.outcome.eval_success.expect("eval_success in the record");
        assert_eq!((s * 6.0).fract(), 0.0, "6 mazes: {s}");
    }
    let line = std::fs::read_to_string(whole.join("runs.jsonl")).unwrap();
    assert!(line.contains("\"eval_success\"") && line.contains("\"eval_path_ratio\""), "{line}");
    let (code, text) = mazerl(&["sweep", "summary", p(&whole)]);
    assert_eq!(code, 0, "{text}");
    let md = std::fs::read_to_string(whole.join("summary.md")).unwrap();
    assert!(md.contains("success on unseen mazes"), "{md}");
}

#[test]
fn dqn_spec_errors_name_the_key() {
    let cases: Vec<(&str, &str)> = vec![
        ("algorithm = \"dqn\"\n[fixed]\nalpha = 0.5", "fixed.alpha"),
        ("algorithm = \"dqn\"\n[fixed]\nhidden = 65", "invalid hidden: 65 must be between 1 and 64"),
        ("algorithm = \"dqn\"\n[fixed]\nencoding = \"pixels\"", "invalid encoding: 'pixels'"),
        ("algorithm = \"dqn\"\n[fixed]\noptimizer = \"rmsprop\"", "invalid optimizer"),
        (
            "algorithm = \"dqn\"\n[fixed]\nepsilon_fixed = true\nepsilon_linear = 100",
            "epsilon_fixed/epsilon_linear",
        ),
        ("algorithm = \"dqn\"\n[fixed]\nbatch_size = 0", "invalid batch_size"),
        ("algorithm = \"dqn\"\n[grid]\nhidden = [10, 0]", "(configuration 1: hidden = 0)"),
        ("algorithm = \"dqn\"\n[fixed]\nfixed_start = true\nalternate_starts = true", "alternate_starts"),
        ("algorithm = \"dqn\"\n[fixed]\npool = 0", "invalid pool: 0 mazes"),
        ("algorithm = \"dqn\"\n[fixed]\npool = 3\npool_size = \"8x5\"", "invalid pool_size: width 8"),
        (
            "algorithm = \"dqn\"\n[fixed]\npool = 3\npool_size = \"7x5\"\npool_braid = 2.0",
            "invalid pool_braid",
        ),
        ("algorithm = \"dqn\"\n[fixed]\npool_size = \"7x5\"", "invalid pool_size"),
        ("algorithm = \"dqn\"\n[fixed]\npool = 3\nmaze = \"x.txt\"", "maze/pool"),
        (
            "algorithm = \"dqn\"\n[fixed]\npool = 3\npool_size = \"7x5\"\nstop_at_converged = true",
            "stop_at_converged",
        ),
    ];
    for (text, needle) in cases {
        let err = Spec::parse(text, "test.toml").expect_err(text).to_string();
        assert!(err.contains(needle), "spec:\n{text}\nerror: {err}\nwanted: {needle}");
    }
}

#[test]
fn spec_errors_name_the_key() {
    let maze = manifest_path("mazes/tiny-5x5.txt");
    let cases: Vec<(String, &str)> = vec![
        ("repeats = 2".into(), "algorithm"),
        ("algorithm = \"sarsa\"".into(), "\"q\", \"dqn\""),
        ("algorithm = \"q\"\nrepeat = 3".into(), "repeat"),
        ("algorithm = \"q\"\nrepeats = 0".into(), "repeats"),
        ("algorithm = \"q\"\n[fixed]\nalpah = 0.5".into(), "fixed.alpah"),
        ("algorithm = \"q\"\n[fixed]\nalpha = 1.5".into(), "invalid alpha: 1.5 must be in (0, 1]"),
        (
            "algorithm = \"q\"\n[fixed]\nepisodes = \"ten\"".into(),
            "invalid episodes: expected a whole number",
        ),
        ("algorithm = \"q\"\n[fixed]\nepisodes = -1".into(), "invalid episodes"),
        ("algorithm = \"q\"\n[fixed]\nadaptive_alpha = true".into(), "adaptive_alpha"),
        (
            "algorithm = \"q\"\n[fixed]\nno_epsilon = true\nepsilon_decay = 0.01".into(),
            "no_epsilon/epsilon_decay",
        ),
        (
            "algorithm = \"q\"\n[fixed]\nalpha = 0.5\n[grid]\nalpha = [0.1, 0.2]".into(),
            "both [fixed] and grid.alpha",
        ),
        ("algorithm = \"q\"\n[grid]\nalpha = 0.5".into(), "grid.alpha"),
        ("algorithm = \"q\"\n[grid]\nalpha = []".into(), "grid.alpha"),
        (
            "algorithm = \"q\"\n[grid]\nalpha = { start = 0.5, stop = 0.1, step = 0.1 }".into(),
            "grid.alpha.step",
        ),
        (
            "algorithm = \"q\"\n[grid]\nalpha = { start = 0.1, stop = 0.5 }".into(),
            "exactly one of step and count",
        ),
        ("algorithm = \"q\"\n[grid]\nbundle = [{ alpha = 0.5, gama = 0.1 }]".into(), "grid.bundle[0].gama"),
        ("algorithm = \"q\"\n[cases]\nalpha = [0.1, 0.2]\ngamma = [0.5]".into(), "cases.gamma"),
        (
            "algorithm = \"q\"\n[cases]\nalpha = [0.5, 0.2]\n[fixed]\nadaptive_alpha = 0.1\nalpha_min = 0.3"
                .into(),
            "invalid alpha_min: 0.3 must be in (0, alpha] (configuration 1: case 2)",
        ),
        ("algorithm = \"q\"\n[fixed]\nmaze = \"/no/such/maze.txt\"".into(), "/no/such/maze.txt"),
        (
            format!("algorithm = \"q\"\n[fixed]\nmaze = \"{maze}\"\nreward_goal = 1.0\nreward_step = inf"),
            "reward_step",
        ),
    ];
    for (text, needle) in cases {
        let err = Spec::parse(&text, "test.toml").expect_err(&text).to_string();
        assert!(err.contains(needle), "spec:\n{text}\nerror: {err}\nwanted: {needle}");
    }
}

#[test]
fn grid_ranges_bundles_ids_and_seeds_follow_the_documented_order() {
    let text = format!(
        r#"
algorithm = "q"
seed = 77
repeats = 2
[fixed]
maze = "{}"
[grid]
gamma = {{ start = 0.5, stop = 0.9, count = 3 }}
alpha = {{ start = 0.1, stop = 0.5, step = 0.2 }}
episodes = {{ start = 10, stop = 30, step = 10 }}
sched = [{{ no_epsilon = true }}, {{ epsilon_decay = 0.01, epsilon_min = 0.05 }}]
"#,
        manifest_path("mazes/tiny-5x5.txt")
    );
    let spec = Spec::parse(&text, "t").unwrap();
    // Axes in alphabetical order, the last fastest: alpha, episodes, gamma, sched.
    assert_eq!(spec.configs.len(), 3 * 3 * 3 * 2);
    let key = |i: usize| {
        let s = spec.configs[i].settings.as_q().unwrap();
        (s.alpha, s.episodes, s.gamma, s.no_epsilon, s.epsilon_decay)
    };
    assert_eq!(key(0), (0.1, 10, 0.5, true, None));
    assert_eq!(key(1), (0.1, 10, 0.5, false, Some(0.01)));
    assert_eq!(key(2), (0.1, 10, 0.7, true, None));
    assert_eq!(key(6), (0.1, 20, 0.5, true, None));
    assert_eq!(key(53), (0.5, 30, 0.9, false, Some(0.01)));
    assert_eq!(spec.configs[1].settings.as_q().unwrap().epsilon_min, 0.05);
    assert_eq!(spec.total_runs(), 108);
    for id in [0, 1, 2, 107] {
        let run = spec.run(id);
        assert_eq!((run.config, run.repeat), (id / 2, id % 2));
        assert_eq!(run.seed, mazerl::rng::hash(77, id, 0, mazerl::sweep::spec::SEED_DRAW));
    }
    // A comment or reordering does not change the spec's identity; a value does.
    let same = Spec::parse(&format!("# note\n{text}"), "t").unwrap();
    assert_eq!(same.hash, spec.hash);
    let other = Spec::parse(&text.replace("seed = 77", "seed = 78"), "t").unwrap();
    assert_ne!(other.hash, spec.hash);
}

#[test]
fn results_do_not_depend_on_batch_size() {
    let dir = tmp("batch");
    let spec = tiny_spec(&dir, 5);
    lib_run(&spec, &dir.join("b1"), 1, Shard::ALL, false);
    let r = lib_run(&spec, &dir.join("b7"), 7, Shard::ALL, false);
    assert_eq!(r.trained, 12);
    // Two batch keys (episodes 30 and 40), six runs each: one batch per key.
    assert_eq!(r.batches, 2);
    let a = canonical(&dir.join("b1"));
    assert_eq!(a.len(), 12);
    assert_eq!(a, canonical(&dir.join("b7")));
    // Pure greedy and epsilon-greedy agents of one config differ, and so do repeats.
    assert_eq!(a.iter().collect::<std::collections::HashSet<_>>().len(), 12);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sweep that takes over a second on one core in small batches: a generated 31x31 maze.
pub(crate) fn slow_spec(dir: &Path) -> PathBuf {
    let maze = Maze::generate(&GenOptions::new(31, 31, 3)).unwrap();
    let maze_path = dir.join("maze.txt");
    std::fs::write(&maze_path, maze.to_digits()).unwrap();
    let text = format!(
        r#"
algorithm = "q"
name = "slow"
seed = 11
repeats = 16
[fixed]
maze = "{}"
episodes = 400
max_steps = 3000
[grid]
alpha = [0.3, 0.6, 0.9]
no_epsilon = [false, true]
"#,
        maze_path.display()
    );
    let path = dir.join("slow.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_sweep_killed_with_sigkill_resumes_to_the_uninterrupted_result() {
    let dir = tmp("kill");
    let spec = slow_spec(&dir);
    let (full, killed) = (dir.join("full"), dir.join("killed"));
    let t0 = Instant::now();
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&full), "--batch", "5"]);
    assert_eq!(code, 0, "{text}");
    let uninterrupted = t0.elapsed();
    let total = line_count(&full);
    assert_eq!(total, 96);

    let mut child = Command::new(env!("CARGO_BIN_EXE_mazerl"))
        .args(["sweep", "run", p(&spec), "--out", p(&killed), "--batch", "2"])
        .env("MAZERL_BACKEND", "cpu")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while line_count(&killed) < 4 {
        assert!(Instant::now() < deadline, "no results after 120 s");
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended before it could be killed");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL: no handler runs, nothing is flushed
    child.wait().unwrap();
    let at_kill = line_count(&killed);
    assert!(
        at_kill < total,
        "the sweep finished ({at_kill} lines) before the kill; make slow_spec slower (full run took {uninterrupted:?})"
    );

    // Without --resume the folder is refused; with it, the sweep completes.
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&killed)]);
    assert_ne!(code, 0);
    assert!(text.contains("--resume"), "{text}");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&killed), "--resume", "--batch", "3"]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(canonical(&killed), canonical(&full));
    // A second resume has nothing to do.
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&killed), "--resume"]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("nothing to do"), "{text}");
    assert_eq!(line_count(&killed), total);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_torn_last_line_is_cut_and_its_run_trained_again() {
    let dir = tmp("torn");
    let spec = tiny_spec(&dir, 9);
    let (full, torn) = (dir.join("full"), dir.join("torn"));
    lib_run(&spec, &full, 4, Shard::ALL, false);
    lib_run(&spec, &torn, 4, Shard::ALL, false);
    // Keep 5 whole lines and half of the sixth, as a crash mid-write would.
    let text = std::fs::read_to_string(torn.join("runs.jsonl")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let cut = lines[..5].join("\n") + "\n" + &lines[5][..lines[5].len() / 2];
    std::fs::write(torn.join("runs.jsonl"), &cut).unwrap();
    let r = lib_run(&spec, &torn, 4, Shard::ALL, true);
    assert_eq!((r.done_before, r.trained), (5, 7));
    assert_eq!(canonical(&torn), canonical(&full));
    // A damaged line before the last is not a crash artefact: it is refused, not dropped.
    let text = std::fs::read_to_string(torn.join("runs.jsonl")).unwrap();
    std::fs::write(torn.join("runs.jsonl"), text.replacen("{\"id\"", "{\"idx\"", 1)).unwrap();
    let spec_v = Spec::load(&spec).unwrap();
    let opts = RunOptions {
        out: torn.clone(),
        backend: DeviceRequest::Cpu,
        resume: true,
        shard: Shard::ALL,
        batch: None,
        progress: false,
    };
    let err = run_sweep(&spec_v, &opts, &AtomicBool::new(false), &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("runs.jsonl:1"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_refuses_another_spec_or_shard() {
    let dir = tmp("refuse");
    let (a, b) = (tiny_spec(&dir, 1), tiny_spec(&dir, 2));
    let out = dir.join("out");
    let (code, text) = mazerl(&["sweep", "run", p(&a), "--out", p(&out), "--shard", "0/2"]);
    assert_eq!(code, 0, "{text}");
    let (code, text) = mazerl(&["sweep", "run", p(&b), "--out", p(&out), "--shard", "0/2", "--resume"]);
    assert_ne!(code, 0);
    assert!(text.contains("another spec"), "{text}");
    let (code, text) = mazerl(&["sweep", "run", p(&a), "--out", p(&out), "--shard", "1/2", "--resume"]);
    assert_ne!(code, 0);
    assert!(text.contains("shard 0/2"), "{text}");
    let (code, text) = mazerl(&["sweep", "run", p(&a), "--out", p(&out), "--shard", "2/2"]);
    assert_ne!(code, 0);
    assert!(text.contains("--shard") && !text.contains("panicked"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn merged_shards_equal_the_unsharded_run_bit_for_bit() {
    let dir = tmp("shards");
    let spec = tiny_spec(&dir, 3);
    let full = dir.join("full");
    lib_run(&spec, &full, 100, Shard::ALL, false);
    let shards: Vec<PathBuf> = (0..3).map(|k| dir.join(format!("shard{k}"))).collect();
    for (k, s) in shards.iter().enumerate() {
        let (code, text) = match k {
            // As a Slurm array task and as a Kubernetes Indexed Job pod would run them.
            0 => mazerl_env(
                &["sweep", "run", p(&spec), "--out", p(s), "--shard", "auto", "--resume"],
                &[
                    ("SLURM_ARRAY_TASK_ID", "1"),
                    ("SLURM_ARRAY_TASK_MIN", "1"),
                    ("SLURM_ARRAY_TASK_COUNT", "3"),
                ],
            ),
            1 => mazerl_env(
                &["sweep", "run", p(&spec), "--out", p(s), "--shard", "auto", "--shards", "3"],
                &[("JOB_COMPLETION_INDEX", "1")],
            ),
            _ => mazerl(&["sweep", "run", p(&spec), "--out", p(s), "--shard", "2/3"]),
        };
        assert_eq!(code, 0, "{text}");
        assert!(text.contains(&format!("shard {k}/3")), "{text}");
        assert_eq!(line_count(s), 4);
    }
    let merged = dir.join("merged");
    let mut args = vec!["sweep", "merge", p(&merged)];
    args.extend(shards.iter().map(|s| p(s)));
    let (code, text) = mazerl(&args);
    assert_eq!(code, 0, "{text}");
    assert_eq!(canonical(&merged), canonical(&full));
    // Written in id order.
    let ids: Vec<u64> = std::fs::read_to_string(merged.join("runs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["id"].as_u64().unwrap())
        .collect();
    assert_eq!(ids, (0..12).collect::<Vec<_>>());

    // A shard given twice is reported as duplicates; a shard left out as missing runs, which a
    // resume of the merged folder then trains.
    let partial = dir.join("partial");
    let (code, text) = mazerl(&["sweep", "merge", p(&partial), p(&shards[0]), p(&shards[0]), p(&shards[2])]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("4 duplicate"), "{text}");
    assert!(text.contains("missing 4 runs (ids 1, 4, 7, 10)"), "{text}");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&partial), "--resume"]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(canonical(&partial), canonical(&full));

    // A shard trained twice differs in its timings only (the wall times of its batches and of its
    // runs' convergence): its runs are duplicates, not conflicts.
    let again = dir.join("again");
    lib_run(&spec, &again, 100, Shard { index: 0, count: 3 }, false);
    let runs = again.join("runs.jsonl");
    let retimed: String = std::fs::read_to_string(&runs)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["timing"]["converged_seconds"] = serde_json::json!(99.5);
            v["timing"]["batch_seconds"] = serde_json::json!(12.25);
            v.to_string() + "\n"
        })
        .collect();
    std::fs::write(&runs, retimed).unwrap();
    let (code, text) = mazerl(&["sweep", "merge", p(&dir.join("twice")), p(&shards[0]), p(&again)]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("4 duplicate"), "{text}");

    // Shards of another spec are refused.
    let other = tiny_spec(&dir, 4);
    let foreign = dir.join("foreign");
    lib_run(&other, &foreign, 100, Shard { index: 1, count: 3 }, false);
    let (code, text) = mazerl(&["sweep", "merge", p(&dir.join("bad")), p(&shards[0]), p(&foreign)]);
    assert_ne!(code, 0);
    assert!(text.contains("another spec"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shard_auto_reads_slurm_and_kubernetes_variables() {
    let env = |pairs: &'static [(&'static str, &'static str)]| {
        move |k: &str| pairs.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
    };
    let slurm =
        env(&[("SLURM_ARRAY_TASK_ID", "5"), ("SLURM_ARRAY_TASK_COUNT", "4"), ("SLURM_ARRAY_TASK_MIN", "3")]);
    assert_eq!(Shard::parse("auto", None, slurm).unwrap(), Shard { index: 2, count: 4 });
    let k8s = env(&[("JOB_COMPLETION_INDEX", "3")]);
    assert_eq!(Shard::parse("auto", Some(8), k8s).unwrap(), Shard { index: 3, count: 8 });
    let k8s_env = env(&[("JOB_COMPLETION_INDEX", "0"), ("MAZERL_SHARD_COUNT", "2")]);
    assert_eq!(Shard::parse("auto", None, k8s_env).unwrap(), Shard { index: 0, count: 2 });
    let no_count = Shard::parse("auto", None, env(&[("JOB_COMPLETION_INDEX", "0")])).unwrap_err().to_string();
    assert!(no_count.contains("--shards"), "{no_count}");
    let nothing = Shard::parse("auto", None, env(&[])).unwrap_err().to_string();
    assert!(nothing.contains("SLURM_ARRAY_TASK_ID") && nothing.contains("JOB_COMPLETION_INDEX"), "{nothing}");
    let too_big = env(&[("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_ARRAY_TASK_COUNT", "4")]);
    assert!(Shard::parse("auto", None, too_big).is_err());
    assert_eq!(Shard::parse("1/3", None, env(&[])).unwrap(), Shard { index: 1, count: 3 });
    for bad in ["3/3", "1/0", "x", "1-3"] {
        assert!(Shard::parse(bad, None, env(&[])).is_err(), "{bad}");
    }
}

#[test]
fn summary_csv_has_a_row_per_configuration_with_its_rates() {
    let dir = tmp("summary");
    let spec = tiny_spec(&dir, 6);
    let out = dir.join("out");
    lib_run(&spec, &out, 100, Shard::ALL, false);
    let (code, text) = mazerl(&["sweep", "summary", p(&out)]);
    assert_eq!(code, 0, "{text}");
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert!(csv.ends_with("\r\n"));
    let rows: Vec<Vec<&str>> =
        csv.split("\r\n").filter(|l| !l.is_empty()).map(|l| l.split(',').collect()).collect();
    let header = &rows[0];
    assert_eq!(&header[..4], ["config", "case", "alpha", "gamma"]);
    assert!(
        header.contains(&"no_epsilon") && header.contains(&"episodes") && header.contains(&"converged_rate")
    );
    assert!(rows.iter().all(|r| r.len() == header.len()), "ragged CSV");
    assert_eq!(rows.len(), 1 + 4);
    // Each row's convergence rate is the fraction of its runs' lines that converged.
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let text = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    let runs: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    for row in &rows[1..] {
        let config: u64 = row[0].parse().unwrap();
        let mine: Vec<&serde_json::Value> = runs.iter().filter(|r| r["config"] == config).collect();
        assert_eq!(row[col("runs")], "3");
        let conv = mine.iter().filter(|r| r["metrics"]["converged"] == true).count() as f64 / 3.0;
        assert_eq!(row[col("converged_rate")].parse::<f64>().unwrap(), conv);
        let eps: Vec<f64> = mine.iter().filter_map(|r| r["metrics"]["converged_episode"].as_f64()).collect();
        assert_eq!(row[col("converged_episode_n")], eps.len().to_string());
        if !eps.is_empty() {
            let mean = eps.iter().sum::<f64>() / eps.len() as f64;
            assert!((row[col("converged_episode_mean")].parse::<f64>().unwrap() - mean).abs() < 1e-9);
        }
    }
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("All 12 runs") && md.lines().filter(|l| l.starts_with("| ")).count() == 5, "{md}");
    // Case and no_epsilon vary: learning curves, a heat map over them, with/without-epsilon bars.
    for stem in ["curves", "heatmap", "epsilon_bars"] {
        assert_plot(&out, stem);
        assert!(md.contains(&format!("({stem}.png)")), "summary.md does not show {stem}:\n{md}");
    }
    assert!(!out.join("width_time.png").exists(), "a Q-learning sweep has no widths");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `stem.png` decodes to a picture of a sensible size and `stem.svg` is a whole SVG document.
fn assert_plot(dir: &Path, stem: &str) {
    let png = dir.join(format!("{stem}.png"));
    let file = std::fs::File::open(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
    let reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().unwrap();
    let (w, h) = (reader.info().width, reader.info().height);
    assert!(w >= 400 && h >= 300, "{stem}.png is {w}x{h}");
    let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{stem}.svg");
}
