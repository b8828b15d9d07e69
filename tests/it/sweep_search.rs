//! Sweeps that search: `[sample]` draws (Sobol strata, random draws, ids and settings independent
//! of shards and batch size), the halving schedule (survivors per rung, chosen by the rung's
//! metric) and PBT (lineage, the same bits on every device, batch size and shard), both resumed
//! after SIGKILL to exactly the uninterrupted result; and the `copy_items` kernel against its
//! mirror.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use mazerl::kernels::{copy_items::copy_items, Device, DeviceRequest};
use mazerl::maze::{GenOptions, Maze};
use mazerl::sweep::sample::Dist;
use mazerl::sweep::{run_sweep, RunOptions, Shard, Spec};

use crate::common::test_device;
use crate::sweep::{canonical, mazerl, p, tmp};

fn maze_file(dir: &Path, side: usize, seed: u32) -> PathBuf {
    let maze = Maze::generate(&GenOptions::new(side, side, seed)).unwrap();
    let path = dir.join(format!("maze-{side}-{seed}.txt"));
    std::fs::write(&path, maze.to_digits()).unwrap();
    path
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn run(
    spec: &Path,
    out: &Path,
    batch: usize,
    shard: Shard,
    backend: DeviceRequest,
) -> mazerl::sweep::RunReport {
    let spec = Spec::load(spec).unwrap();
    let opts =
        RunOptions { out: out.into(), backend, resume: false, shard, batch: Some(batch), progress: false };
    run_sweep(&spec, &opts, &AtomicBool::new(false), &mut |_| {}).unwrap()
}

fn run_resume(spec: &Path, out: &Path) -> mazerl::sweep::RunReport {
    let spec = Spec::load(spec).unwrap();
    let opts = RunOptions {
        out: out.into(),
        backend: DeviceRequest::Cpu,
        resume: true,
        shard: Shard::ALL,
        batch: None,
        progress: false,
    };
    run_sweep(&spec, &opts, &AtomicBool::new(false), &mut |_| {}).unwrap()
}

fn records(dir: &Path) -> Vec<serde_json::Value> {
    let mut v: Vec<serde_json::Value> = std::fs::read_to_string(dir.join("runs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    v.sort_by_key(|r| r["id"].as_u64());
    v
}

/// The stratum (of `n` equal parts) of `x` in `[low, high]`, allowing for the f32 rounding of a
/// value that lies on a boundary.
fn stratum(x: f64, low: f64, high: f64, n: usize) -> usize {
    (((x - low) / (high - low) * n as f64 + 1e-5).floor() as usize).min(n - 1)
}

#[test]
fn sobol_samples_are_stratified_in_every_setting() {
    let text = r#"
algorithm = "q"
seed = 3
[sample]
count = 64
alpha = { low = 0.05, high = 1.0 }
epsilon = { low = 0.001, high = 0.5, log = true }
max_steps = { low = 500, high = 563, int = true }
no_epsilon = { choices = [false, true] }
"#;
    let spec = Spec::parse(text, "sobol.toml").unwrap();
    assert_eq!(spec.configs.len(), 64);
    let sample = spec.sample.as_ref().unwrap();
    // The unit draws themselves: one in each of 64 parts, in every dimension.
    for d in 0..sample.settings.len() as u32 {
        let strata: BTreeSet<usize> =
            (0..64).map(|i| (sample.unit(spec.seed, i, d) as f64 * 64.0) as usize).collect();
        assert_eq!(strata.len(), 64, "dimension {d}");
    }
    let q = |c: usize| spec.configs[c].settings.as_q().unwrap().clone();
    let alpha: BTreeSet<usize> = (0..64).map(|c| stratum(q(c).alpha as f64, 0.05, 1.0, 64)).collect();
    assert_eq!(alpha.len(), 64, "alpha is stratified");
    let eps: BTreeSet<usize> =
        (0..64).map(|c| stratum((q(c).epsilon as f64).ln(), 0.001f64.ln(), 0.5f64.ln(), 64)).collect();
    assert_eq!(eps.len(), 64, "epsilon is stratified in its log range");
    let steps: BTreeSet<u32> = (0..64).map(|c| q(c).max_steps).collect();
    assert_eq!(steps, (500..=563).collect(), "64 whole numbers in 64 draws: each once");
    let greedy = (0..64).filter(|&c| q(c).no_epsilon).count();
    assert_eq!(greedy, 32, "two choices, stratified: half each");
    // The same seed draws the same points; another seed others.
    let again = Spec::parse(text, "sobol.toml").unwrap();
    assert_eq!(again.configs, spec.configs);
    let other = Spec::parse(&text.replace("seed = 3", "seed = 4"), "sobol.toml").unwrap();
    assert_ne!(other.configs, spec.configs);
}

#[test]
fn random_samples_stay_in_range_and_times_the_grid() {
    let text = r#"
algorithm = "dqn"
seed = 9
[grid]
hidden = [8, 16]
[sample]
count = 50
method = "random"
lr = { low = 1e-4, high = 1e-2, log = true }
gamma = { low = 0.9, high = 0.99 }
n_step = { low = 1, high = 4, int = true }
"#;
    let spec = Spec::parse(text, "random.toml").unwrap();
    assert_eq!(spec.configs.len(), 100, "the sample times the grid");
    for (c, config) in spec.configs.iter().enumerate() {
        let s = config.settings.as_dqn().unwrap();
        assert_eq!(s.hidden, if c < 50 { 8 } else { 16 });
        assert!(
            (1e-4..=1e-2).contains(&s.lr) && (0.9..=0.99).contains(&s.gamma) && (1..=4).contains(&s.n_step)
        );
        // Every grid point gets the same sample points (the sample is the innermost axis).
        let twin = spec.configs[(c + 50) % 100].settings.as_dqn().unwrap();
        assert_eq!((s.lr, s.gamma, s.n_step), (twin.lr, twin.gamma, twin.n_step));
    }
    let n_steps: BTreeSet<u32> = spec.configs.iter().map(|c| c.settings.as_dqn().unwrap().n_step).collect();
    assert_eq!(n_steps.len(), 4, "50 draws reach every whole number of 1..=4");
    match &spec.sample.as_ref().unwrap().settings[0].dist {
        Dist::Range { log, .. } => assert!(!log, "gamma first: settings in alphabetical order"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_samples_and_schedules_are_errors_naming_the_key() {
    let base = "algorithm = \"q\"\n";
    for (body, key) in [
        ("[sample]\ncount = 4\nalpha = { low = 0.1, hi = 1.0 }", "sample.alpha.hi"),
        ("[sample]\ncount = 4\nalpha = { low = 0.5, high = 0.5 }", "sample.alpha"),
        ("[sample]\ncount = 4\nepsilon = { low = 0.0, high = 0.5, log = true }", "sample.epsilon.low"),
        ("[sample]\ncount = 4\nalpha = { low = 0.1, high = 1.0, int = true }", "sample.alpha.int"),
        ("[sample]\ncount = 4\nmax_steps = { low = 10, high = 100 }", "sample.max_steps"),
        ("[sample]\ncount = 0\nalpha = { low = 0.1, high = 1.0 }", "sample.count"),
        ("[sample]\ncount = 70000\nalpha = { low = 0.1, high = 1.0 }", "sample.count"),
        ("[sample]\ncount = 4\nalpah = { low = 0.1, high = 1.0 }", "sample.alpah"),
        ("[sample]\ncount = 4\nalpha = 0.5", "sample.alpha"),
        ("[sample]\ncount = 4\nmethod = \"halton\"\nalpha = { low = 0.1, high = 1.0 }", "sample.method"),
        ("[fixed]\nalpha = 0.5\n[sample]\ncount = 4\nalpha = { low = 0.1, high = 1.0 }", "alpha"),
        ("[grid]\nalpha = [0.1, 0.2]\n[sample]\ncount = 4\nalpha = { low = 0.1, high = 1.0 }", "alpha"),
        ("[sample]\ncount = 4\nalpha = { low = 0.1, high = 5.0 }", "alpha"),
        ("repeats = 4294967\n[sample]\ncount = 2000\nmethod = \"random\"\nalpha = { low = 0.1, high = 1.0 }", "repeats"),
        ("[schedule]\nkind = \"pbt\"\ninterval = 10", "schedule"),
        ("[schedule]\nkind = \"halving\"\nrungs = [10]\nkeep = 0.5\n[fixed]\ncheck_every = 3", "check_every"),
        ("[schedule]\nkind = \"halving\"\nrungs = [10]\nkeep = 0.5\n[grid]\nepisodes = [20, 30]", "schedule"),
    ] {
        let e = Spec::parse(&format!("{base}{body}"), "bad.toml").unwrap_err().to_string();
        assert!(e.contains(&format!("invalid {key}")), "{body}:\n{e}");
    }
    let dqn = "algorithm = \"dqn\"\n[schedule]\nkind = \"pbt\"\ninterval = 10\n[sample]\ncount = 4\nhidden = { low = 4, high = 8, int = true }";
    let e = Spec::parse(dqn, "bad.toml").unwrap_err().to_string();
    assert!(e.contains("invalid sample.hidden") && e.contains("cannot change it"), "{e}");
}

pub(crate) fn sampled_q(dir: &Path, schedule: &str, count: u32, repeats: u32, episodes: u32) -> PathBuf {
    let name = format!(
        "search-{}-{count}-{repeats}-{episodes}.toml",
        mazerl::sweep::spec::fnv1a(schedule.as_bytes())
    );
    let maze = maze_file(dir, 11, 4);
    write(
        dir,
        &name,
        &format!(
            r#"
algorithm = "q"
seed = 21
repeats = {repeats}
[fixed]
maze = "{maze}"
episodes = {episodes}
max_steps = 400
[sample]
count = {count}
alpha = {{ low = 0.05, high = 1.0 }}
epsilon = {{ low = 0.01, high = 0.6, log = true }}
{schedule}
"#,
            maze = maze.display()
        ),
    )
}

#[test]
fn sampled_ids_and_settings_do_not_depend_on_shards_or_batch_size() {
    let dir = tmp("sampled");
    let spec = sampled_q(&dir, "", 6, 2, 30);
    run(&spec, &dir.join("whole"), 100, Shard::ALL, DeviceRequest::Cpu);
    run(&spec, &dir.join("one"), 1, Shard::ALL, DeviceRequest::Cpu);
    assert_eq!(canonical(&dir.join("one")), canonical(&dir.join("whole")));
    for k in 0..3 {
        run(&spec, &dir.join(format!("s{k}")), 2, Shard { index: k, count: 3 }, DeviceRequest::Cpu);
    }
    let merged = dir.join("merged");
    let (code, text) =
        mazerl(&["sweep", "merge", p(&merged), p(&dir.join("s0")), p(&dir.join("s1")), p(&dir.join("s2"))]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(canonical(&merged), canonical(&dir.join("whole")));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Each configuration's mean of `metric` over its repeats, from records.
fn means(records: &[serde_json::Value], metric: &str) -> BTreeMap<u64, f64> {
    let mut sum: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
    for r in records {
        let e = sum.entry(r["config"].as_u64().unwrap()).or_default();
        e.0 += r["metrics"][metric].as_f64().unwrap();
        e.1 += 1.0;
    }
    sum.into_iter().map(|(c, (s, n))| (c, s / n)).collect()
}

#[test]
fn halving_keeps_the_best_share_of_each_rung() {
    let dir = tmp("halving");
    let schedule = "[schedule]\nkind = \"halving\"\nrungs = [8, 20]\nkeep = 0.5\nmetric = \"mean_steps\"";
    let spec = sampled_q(&dir, schedule, 16, 2, 40);
    let r = run(&spec, &dir.join("halving"), 7, Shard::ALL, DeviceRequest::Cpu);
    assert_eq!((r.expected, r.trained), (32, 32));
    let recs = records(&dir.join("halving"));
    let at = |rung: u64| recs.iter().filter(|r| r["schedule"]["rung"].as_u64() == Some(rung)).count();
    assert_eq!((at(8), at(20), at(40)), (16, 8, 8), "16 configurations, half go on from each rung");
    assert!(!dir.join("halving/state").exists(), "the state folder is removed at the end");
    // A kill after the last records and before the state was removed: the resume, with nothing
    // left to train, removes it.
    std::fs::create_dir_all(dir.join("halving/state/halving/rung-1")).unwrap();
    std::fs::write(dir.join("halving/state/halving/rung-1/b0000000000-2.st"), b"left").unwrap();
    let again = run_resume(&spec, &dir.join("halving"));
    assert_eq!(again.trained, 0);
    assert!(!dir.join("halving/state").exists(), "a resume with nothing to do removes the state left");
    // Rung 8's survivors are the best half by mean steps over episodes 0..8, which a full sweep of
    // 8 episodes measures exactly (a batch pauses at a rung with the bits of a run that ends there).
    let short = sampled_q(&dir, "", 16, 2, 8);
    run(&short, &dir.join("short"), 100, Shard::ALL, DeviceRequest::Cpu);
    let rung8 = means(&records(&dir.join("short")), "mean_steps");
    let mut order: Vec<(u64, f64)> = rung8.into_iter().collect();
    order.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    let best: BTreeSet<u64> = order[..8].iter().map(|o| o.0).collect();
    let went_on: BTreeSet<u64> = recs
        .iter()
        .filter(|r| r["schedule"]["rung"].as_u64() != Some(8))
        .map(|r| r["config"].as_u64().unwrap())
        .collect();
    assert_eq!(went_on, best);
    // Stopped runs' metrics are those of the rung: the same as the short sweep's.
    let stopped8: Vec<&serde_json::Value> =
        recs.iter().filter(|r| r["schedule"]["rung"].as_u64() == Some(8)).collect();
    let short_recs = records(&dir.join("short"));
    for s in stopped8 {
        let twin = short_recs.iter().find(|t| t["id"] == s["id"]).unwrap();
        assert_eq!(s["metrics"]["steps"], twin["metrics"]["steps"], "run {}", s["id"]);
    }
    // Fewer agent-steps than training everything to the budget.
    let full = sampled_q(&dir, "", 16, 2, 40);
    run(&full, &dir.join("full"), 100, Shard::ALL, DeviceRequest::Cpu);
    let steps = |recs: &[serde_json::Value]| {
        recs.iter().map(|r| r["metrics"]["steps"].as_u64().unwrap()).sum::<u64>()
    };
    assert!(steps(&recs) < steps(&records(&dir.join("full"))));
    // The runs that went through every rung equal the full sweep's runs (same bits to the budget).
    let full_recs = records(&dir.join("full"));
    for r in recs.iter().filter(|r| r["schedule"]["rung"].as_u64() == Some(40)) {
        let twin = full_recs.iter().find(|t| t["id"] == r["id"]).unwrap();
        assert_eq!(r["metrics"]["final_path_len"], twin["metrics"]["final_path_len"]);
        assert_eq!(r["metrics"]["steps"], twin["metrics"]["steps"]);
        assert_eq!(r["curve"], twin["curve"]);
    }
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&dir.join("x")), "--shard", "0/2"]);
    assert_ne!(code, 0);
    assert!(text.contains("one shard"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

pub(crate) fn pbt_spec(dir: &Path) -> PathBuf {
    let schedule =
        "[schedule]\nkind = \"pbt\"\ninterval = 10\nquantile = 0.25\nperturb = [0.8, 1.25]\nresample = 0.25";
    sampled_q(dir, schedule, 8, 4, 50)
}

fn pbt_is_the_same_everywhere(device: &Device) {
    let dir = tmp(&format!("pbt-{}", device.kind()));
    let spec = pbt_spec(&dir);
    let backend = if device.gpu_context().is_some() { DeviceRequest::Gpu } else { DeviceRequest::Cpu };
    run(&spec, &dir.join("here"), 100, Shard::ALL, backend);
    run(&spec, &dir.join("cpu"), 8, Shard::ALL, DeviceRequest::Cpu);
    assert_eq!(canonical(&dir.join("here")), canonical(&dir.join("cpu")), "device or batch size changed PBT");
    let recs = records(&dir.join("cpu"));
    let steps: Vec<&serde_json::Value> =
        recs.iter().flat_map(|r| r["schedule"]["lineage"].as_array().into_iter().flatten()).collect();
    // 4 boundaries below the budget, 2 of 8 members copy at each, in each of 4 populations.
    assert_eq!(steps.len(), 4 * 2 * 4);
    for s in &steps {
        let alpha = s["settings"]["alpha"].as_f64().unwrap();
        assert!((0.05..=1.0).contains(&alpha), "{s}");
        assert!(s["copied"].as_u64().unwrap() < 8 && s["episode"].as_u64().unwrap() % 10 == 0);
    }
    assert!(!dir.join("cpu/state").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
test_device!(pbt_gives_the_same_bits_on_every_device_and_batch_size, pbt_is_the_same_everywhere);

#[test]
fn pbt_shards_hold_whole_populations() {
    let dir = tmp("pbt-shards");
    let spec = pbt_spec(&dir);
    run(&spec, &dir.join("whole"), 100, Shard::ALL, DeviceRequest::Cpu);
    for k in 0..2 {
        run(&spec, &dir.join(format!("s{k}")), 100, Shard { index: k, count: 2 }, DeviceRequest::Cpu);
    }
    let merged = dir.join("merged");
    let (code, text) = mazerl(&["sweep", "merge", p(&merged), p(&dir.join("s0")), p(&dir.join("s1"))]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(canonical(&merged), canonical(&dir.join("whole")));
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&dir.join("x")), "--shard", "0/3"]);
    assert_ne!(code, 0);
    assert!(text.contains("must divide repeats"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Kills a `sweep run` of `spec` once `ready` holds for its folder, resumes it, and compares with
/// the uninterrupted run in `full`.
fn kill_and_resume(spec: &Path, full: &Path, killed: &Path, ready: impl Fn(&Path) -> bool) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_mazerl"))
        .args(["sweep", "run", p(spec), "--out", p(killed), "--batch", "4"])
        .env("MAZERL_BACKEND", "cpu")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while !ready(killed) {
        assert!(Instant::now() < deadline, "not ready after 120 s");
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended before it could be killed");
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let (code, text) = mazerl(&["sweep", "run", p(spec), "--out", p(killed), "--resume", "--batch", "3"]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(canonical(killed), canonical(full));
    assert!(!killed.join("state").exists());
}

fn state_files(dir: &Path) -> usize {
    fn walk(d: &Path) -> usize {
        std::fs::read_dir(d).map_or(0, |es| {
            es.filter_map(|e| e.ok())
                .map(|e| {
                    if e.path().is_dir() {
                        walk(&e.path())
                    } else {
                        e.path().extension().is_some_and(|x| x == "st") as usize
                    }
                })
                .sum()
        })
    }
    walk(&dir.join("state"))
}

#[test]
fn halving_and_pbt_killed_with_sigkill_resume_to_the_uninterrupted_result() {
    let dir = tmp("search-kill");
    let maze = maze_file(&dir, 31, 3);
    let spec = |schedule: &str, name: &str| {
        write(
            &dir,
            name,
            &format!(
                "algorithm = \"q\"\nseed = 5\nrepeats = 4\n[fixed]\nmaze = \"{}\"\nepisodes = 120\nmax_steps = 3000\n\
                 [sample]\ncount = 8\nalpha = {{ low = 0.1, high = 1.0 }}\nepsilon = {{ low = 0.05, high = 0.5 }}\n{schedule}",
                maze.display()
            ),
        )
    };
    let halving = spec("[schedule]\nkind = \"halving\"\nrungs = [30, 60]\nkeep = 0.5", "halving.toml");
    let full = dir.join("halving-full");
    let (code, text) = mazerl(&["sweep", "run", p(&halving), "--out", p(&full), "--batch", "5"]);
    assert_eq!(code, 0, "{text}");
    // Killed while rung 1 is being written, and again after a rung was ranked.
    kill_and_resume(&halving, &full, &dir.join("h1"), |d| state_files(d) >= 2);
    kill_and_resume(&halving, &full, &dir.join("h2"), |d| d.join("state/halving/ranking-0.json").exists());

    let pbt = spec("[schedule]\nkind = \"pbt\"\ninterval = 30", "pbt.toml");
    let full = dir.join("pbt-full");
    let (code, text) = mazerl(&["sweep", "run", p(&pbt), "--out", p(&full), "--batch", "16"]);
    assert_eq!(code, 0, "{text}");
    kill_and_resume(&pbt, &full, &dir.join("p1"), |d| state_files(d) >= 1);
    let _ = std::fs::remove_dir_all(&dir);
}

fn copy_items_matches_its_mirror(device: &Device) {
    let words = 37u64;
    let n = 130usize;
    let data: Vec<u32> = (0..words as u32 * n as u32).map(|i| mazerl::rng::hash(1, i, 2, 3)).collect();
    let pairs: Vec<(usize, usize)> = (0..40)
        .map(|k| (k * 3 + 1, (k * 3 + 2 + 5 * k) % n))
        .filter(|&(s, d)| s % 3 == 1 && d % 3 != 1)
        .collect();
    let mut dsts = BTreeSet::new();
    let pairs: Vec<(usize, usize)> = pairs.into_iter().filter(|&(_, d)| dsts.insert(d)).collect();
    let got = copy_items(device, data.clone(), words, &pairs).unwrap();
    let mut want = data.clone();
    for &(s, d) in &pairs {
        let (s, d, w) = (s * words as usize, d * words as usize, words as usize);
        want.copy_within(s..s + w, d);
    }
    assert_eq!(got.len(), want.len());
    if let Some(i) = (0..got.len()).find(|&i| got[i] != want[i]) {
        panic!("word {i} (item {}): {} != {}", i / words as usize, got[i], want[i]);
    }
    let e = copy_items(device, data, words, &[(1, 2), (2, 3)]).unwrap_err().to_string();
    assert!(e.contains("both copied from and copied onto"), "{e}");
}
test_device!(copy_items_kernel_matches_its_mirror, copy_items_matches_its_mirror);

#[test]
fn shipped_search_examples_parse_to_what_their_comments_say() {
    use mazerl::sweep::schedule::Schedule;
    let load = |name: &str| {
        Spec::load(Path::new(&crate::sweep::manifest_path(&format!("examples/{name}")))).unwrap()
    };
    let s = load("sampled-q.toml");
    assert_eq!((s.configs.len(), s.total_runs()), (4096, 204_800));
    let h = load("halving-q.toml");
    assert!(matches!(&h.schedule, Schedule::Halving(x) if x.rungs == [50, 150, 400]));
    assert_eq!(h.configs.len(), 4096);
    let p = load("pbt-q.toml");
    assert!(matches!(&p.schedule, Schedule::Pbt(x) if x.interval == 100 && x.quantile == 0.125));
    assert_eq!((p.configs.len(), p.repeats), (256, 4));
    let d = load("sampled-dqn.toml");
    assert_eq!((d.configs.len(), d.total_runs()), (64, 128));
    let widths: BTreeSet<u32> = d.configs.iter().map(|c| c.settings.as_dqn().unwrap().hidden).collect();
    assert!(widths.iter().all(|w| (5..=30).contains(w)) && widths.len() > 10, "{widths:?}");
}

#[test]
fn pbt_records_say_what_each_population_spent() {
    let dir = tmp("pbt-spent");
    let spec = pbt_spec(&dir);
    run(&spec, &dir.join("out"), 64, Shard::ALL, DeviceRequest::Cpu);
    let recs = records(&dir.join("out"));
    let mut by_pop: BTreeMap<u64, Vec<&serde_json::Value>> = BTreeMap::new();
    for r in &recs {
        by_pop.entry(r["repeat"].as_u64().unwrap()).or_default().push(r);
    }
    for (pop, members) in by_pop {
        let spent: BTreeSet<u64> =
            members.iter().map(|r| r["schedule"]["population_steps"].as_u64().unwrap()).collect();
        assert_eq!(spent.len(), 1, "population {pop}: members disagree on its agent-steps: {spent:?}");
        let spent = *spent.first().unwrap();
        // A copy moves a learner's state, not its step counter: the population took the sum of its
        // members' steps.
        let steps: u64 = members.iter().map(|r| r["metrics"]["steps"].as_u64().unwrap()).sum();
        assert_eq!(spent, steps, "population {pop}");
        let first = &members[0]["schedule"]["first_shortest"];
        let holds = members.iter().any(|r| r["metrics"]["final_path_len"] == r["metrics"]["shortest_path"]);
        if holds {
            let (e, s) = (first[0].as_u64().unwrap(), first[1].as_u64().unwrap());
            assert!(
                e >= 1 && s <= spent,
                "population {pop}: first on a shortest path {first}, spent {spent}"
            );
        }
        assert!(members.iter().all(|r| &r["schedule"]["first_shortest"] == first));
    }
}

fn dqn_search_spec(dir: &Path, schedule: &str) -> PathBuf {
    let maze = maze_file(dir, 7, 2);
    write(
        dir,
        &format!("dqn-{}.toml", mazerl::sweep::spec::fnv1a(schedule.as_bytes())),
        &format!(
            r#"
algorithm = "dqn"
seed = 5
repeats = 2
[fixed]
maze = "{maze}"
hidden = 6
iterations = 40
max_steps = 40
buffer = 256
holdout = 16
learn_start = 32
batch_size = 16
check_every = 10
[sample]
count = 4
lr = {{ low = 0.0001, high = 0.01, log = true }}
gamma = {{ low = 0.8, high = 0.99 }}
{schedule}
"#,
            maze = maze.display()
        ),
    )
}

/// DQN halving and PBT through the same Learner: the copy of networks with their optimiser
/// moments (PBT) and the pause at a rung (halving) give the same bits on every device and batch
/// size, and halving's survivors train on from their own networks.
fn dqn_schedules_are_the_same_everywhere(device: &Device) {
    let dir = tmp(&format!("dqn-search-{}", device.kind()));
    let backend = if device.gpu_context().is_some() { DeviceRequest::Gpu } else { DeviceRequest::Cpu };
    let pbt = dqn_search_spec(
        &dir,
        "[schedule]\nkind = \"pbt\"\ninterval = 10\nquantile = 0.25\nmetric = \"mean_steps\"",
    );
    run(&pbt, &dir.join("pbt-here"), 64, Shard::ALL, backend);
    run(&pbt, &dir.join("pbt-cpu"), 3, Shard::ALL, DeviceRequest::Cpu);
    assert_eq!(
        canonical(&dir.join("pbt-here")),
        canonical(&dir.join("pbt-cpu")),
        "device or batch size changed DQN PBT"
    );
    let recs = records(&dir.join("pbt-cpu"));
    let copies: usize = recs.iter().map(|r| r["schedule"]["lineage"].as_array().map_or(0, Vec::len)).sum();
    // 3 boundaries below the budget, 1 of 4 members copies at each, in each of 2 populations.
    assert_eq!(copies, 3 * 2);
    let halving = dqn_search_spec(
        &dir,
        "[schedule]\nkind = \"halving\"\nrungs = [10, 20]\nkeep = 0.5\nmetric = \"mean_steps\"",
    );
    run(&halving, &dir.join("h-here"), 64, Shard::ALL, backend);
    run(&halving, &dir.join("h-cpu"), 3, Shard::ALL, DeviceRequest::Cpu);
    assert_eq!(
        canonical(&dir.join("h-here")),
        canonical(&dir.join("h-cpu")),
        "device or batch size changed DQN halving"
    );
    let full = dqn_search_spec(&dir, "");
    run(&full, &dir.join("full"), 64, Shard::ALL, DeviceRequest::Cpu);
    let full_recs = records(&dir.join("full"));
    let h = records(&dir.join("h-cpu"));
    let last: Vec<&serde_json::Value> =
        h.iter().filter(|r| r["schedule"]["rung"].as_u64() == Some(40)).collect();
    assert_eq!(last.len(), 2, "4 configurations, 2 after rung 10, 1 after rung 20: its 2 repeats");
    for r in last {
        let twin = full_recs.iter().find(|t| t["id"] == r["id"]).unwrap();
        // Every metric but the two over the window since the last boundary (rung 20 here, the
        // start there).
        let mut a = r["metrics"].as_object().unwrap().clone();
        let mut b = twin["metrics"].as_object().unwrap().clone();
        for m in [&mut a, &mut b] {
            m.remove("mean_steps");
            m.remove("mean_return");
        }
        assert_eq!(a, b, "a survivor's network trains on from its own state");
        assert_eq!(r["curve"], twin["curve"]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
test_device!(
    dqn_halving_and_pbt_give_the_same_bits_on_every_device_and_batch_size,
    dqn_schedules_are_the_same_everywhere
);
