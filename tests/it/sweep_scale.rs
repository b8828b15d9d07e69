//! Issue 29: sweeps of millions of runs. `summary`, resume, `merge` and `export` read runs.jsonl
//! in one pass with memory that does not grow with the runs (measured in a child process's VmHWM
//! on synthetic folders of 20,000 and 200,000 runs), a merge sorted through many chunks equals one
//! sorted in memory, a merge killed with SIGKILL leaves a folder every command refuses (or a
//! whole one), and folders of the first format (settings in every line) are still read.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use super::sweep::{canonical, manifest_path, mazerl, p, tmp};
use mazerl::kernels::DeviceRequest;
use mazerl::learn::Outcome;
use mazerl::sweep::merge::{merge, merge_with, Sorting};
use mazerl::sweep::store::{self, Curve, Manifest, RunRecord, RunsWriter, Timing};
use mazerl::sweep::{run_sweep, RunOptions, Shard, Spec};

/// A Q-learning spec of `configs` configurations (an alpha grid) x `repeats` on the 5x5 maze.
pub(crate) fn scale_spec(dir: &Path, configs: u32, repeats: u32) -> PathBuf {
    let alphas: Vec<String> = (1..=configs).map(|i| format!("{}", i as f64 / configs as f64)).collect();
    let text = format!(
        "algorithm = \"q\"\nname = \"scale\"\nseed = 3\nrepeats = {repeats}\n[fixed]\nmaze = \"{}\"\n\
         episodes = 50\n[grid]\nalpha = [{}]\n",
        manifest_path("mazes/tiny-5x5.txt"),
        alphas.join(", ")
    );
    let path = dir.join(format!("scale-{configs}x{repeats}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// What run `id` of `spec` "did": values that vary with the id, as a training would give.
fn synthetic(spec: &Spec, id: u32) -> RunRecord {
    let run = spec.run(id);
    let h = mazerl::rng::hash(7, id, 0, 0);
    let converged = h % 4 != 0;
    let outcome = Outcome {
        episodes: 50,
        goals: 40 + h % 11,
        steps: 2000 + h % 5000,
        steps_to_first_goal: Some(10 + h % 300),
        converged,
        converged_episode: converged.then_some(5 + h % 40),
        converged_steps: converged.then_some(100 + h % 900),
        converged_seconds: converged.then_some((h % 1000) as f64 * 1e-4),
        final_path_len: (h % 7 != 0).then_some(8 + h % 3),
        shortest_path: Some(8),
        final_alpha: Some(0.5),
        final_gamma: Some(0.9),
        final_epsilon: 0.3,
        mean_steps: Some(40.0 + (h % 10_000) as f64 / 7.0),
        mean_return: Some((h % 1000) as f64 / 1000.0),
        ..Outcome::default()
    };
    let steps = (0..50).map(|w| (w + id) % 9 != 0).map(|on| on.then_some((h % 97) as f64 / 3.0)).collect();
    RunRecord {
        id,
        config: run.config,
        case: spec.configs[run.config as usize].case,
        repeat: run.repeat,
        seed: run.seed,
        settings: spec.settings(id).clone(),
        outcome,
        curve: Curve { every: 1, steps, loss: None },
        timing: Timing {
            backend: "cpu".into(),
            adapter: "cpu (2 threads)".into(),
            software_adapter: false,
            batch_runs: 256,
            batch_seconds: 0.5,
        },
        schedule: None,
    }
}

/// A sweep folder of `spec`'s runs in `shard` with synthetic results, written as `sweep run` does.
pub(crate) fn synthetic_folder(spec: &Spec, dir: &Path, shard: Option<Shard>) {
    let manifest = Manifest::new(spec, shard);
    store::write_header(dir, &manifest, spec).unwrap();
    let mut w = RunsWriter::open(dir).unwrap();
    let ids: Vec<u32> = (0..spec.total_runs()).filter(|&id| manifest.expected(id)).collect();
    for block in ids.chunks(10_000) {
        w.append(&block.iter().map(|&id| synthetic(spec, id)).collect::<Vec<_>>()).unwrap();
    }
}

/// Run by [`memory_stays_flat_from_20k_to_200k_runs`] in a child process: one operation on the
/// folders named by `MAZERL_PROBE`, then this process's peak resident memory (VmHWM) printed.
#[test]
#[ignore = "a helper: memory_stays_flat_from_20k_to_200k_runs runs it in a child process"]
fn memory_probe() {
    let Ok(probe) = std::env::var("MAZERL_PROBE") else { return };
    let args: Vec<&str> = probe.split('\n').collect();
    match args[0] {
        "summary" => {
            let s = mazerl::sweep::write_summary(Path::new(args[1])).unwrap();
            println!("FOUND={}", s.found);
        }
        "resume" => {
            let spec = Spec::load(Path::new(args[1])).unwrap();
            let opts = RunOptions {
                out: args[2].into(),
                backend: DeviceRequest::Cpu,
                resume: true,
                shard: Shard::ALL,
                batch: None,
                progress: false,
            };
            let r = run_sweep(&spec, &opts, &AtomicBool::new(false), &mut |_| {}).unwrap();
            println!("FOUND={}", r.done_before);
        }
        "export" => {
            // Row groups of 4096 rows, so both sizes fill some (the default is 65,536).
            let r = mazerl::sweep::export::export_parquet_with(Path::new(args[1]), Path::new(args[2]), 4096)
                .unwrap();
            println!("FOUND={}", r.rows);
        }
        "merge" => {
            let dirs: Vec<PathBuf> = args[2..].iter().map(PathBuf::from).collect();
            let r = merge(Path::new(args[1]), &dirs).unwrap();
            println!("FOUND={}", r.merged);
        }
        other => panic!("no probe {other}"),
    }
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let hwm = status.lines().find(|l| l.starts_with("VmHWM:")).expect("VmHWM in /proc/self/status");
    println!("PEAK_KB={}", hwm.split_whitespace().nth(1).unwrap());
}

/// Runs [`memory_probe`] in a child process: (runs it reports, peak kB).
fn probe(args: &[&str]) -> (u64, u64) {
    let out = Command::new(std::env::current_exe().unwrap())
        .args(["sweep_scale::memory_probe", "--exact", "--ignored", "--nocapture", "--test-threads=1"])
        .env("MAZERL_PROBE", args.join("\n"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{args:?}: {text}");
    let value = |key: &str| -> u64 {
        let line =
            text.lines().find_map(|l| l.split(key).nth(1)).unwrap_or_else(|| panic!("no {key} in {text}"));
        line.trim().parse().unwrap()
    };
    (value("FOUND="), value("PEAK_KB="))
}

#[test]
fn memory_stays_flat_from_20k_to_200k_runs() {
    if !Path::new("/proc/self/status").exists() {
        eprintln!("skipped: no /proc/self/status to read peak memory from");
        return;
    }
    let dir = tmp("scale-memory");
    let mut peaks = Vec::new();
    for repeats in [1_000u32, 10_000] {
        let spec_path = scale_spec(&dir, 20, repeats);
        let spec = Spec::load(&spec_path).unwrap();
        let n = spec.total_runs() as u64;
        let (s0, s1, merged) =
            (dir.join(format!("a{n}")), dir.join(format!("b{n}")), dir.join(format!("m{n}")));
        synthetic_folder(&spec, &s0, Some(Shard { index: 0, count: 2 }));
        synthetic_folder(&spec, &s1, Some(Shard { index: 1, count: 2 }));
        // The merged folder is the whole sweep, which summary and resume read.
        let merge = probe(&["merge", p(&merged), p(&s0), p(&s1)]);
        let summary = probe(&["summary", p(&merged)]);
        let resume = probe(&["resume", p(&spec_path), p(&merged)]);
        let parquet = dir.join(format!("e{n}.parquet"));
        let export = probe(&["export", p(&merged), p(&parquet)]);
        for (what, (found, _)) in
            [("summary", summary), ("resume", resume), ("merge", merge), ("export", export)]
        {
            assert_eq!(found, n, "{what} of {n} runs");
        }
        peaks.push((n, summary.1, resume.1, merge.1, export.1));
        for d in [&s0, &s1, &merged] {
            let _ = std::fs::remove_dir_all(d);
        }
        let _ = std::fs::remove_file(&parquet);
    }
    let [(n0, s0, r0, m0, e0), (n1, s1, r1, m1, e1)] = [peaks[0], peaks[1]];
    let table = format!(
        "peak kB at {n0} and {n1} runs: summary {s0} -> {s1}, resume {r0} -> {r1}, merge {m0} -> {m1}, \
         export {e0} -> {e1}"
    );
    eprintln!("{table}");
    // Ten times the runs: at most a few MB more (a merge's sort buffer fills up to its 16 MiB),
    // where holding the runs would take hundreds.
    for (a, b) in [(s0, s1), (r0, r1), (m0, m1), (e0, e1)] {
        assert!(b < a + 24 * 1024, "{table}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_merge_through_many_chunks_and_rounds_equals_one_in_memory() {
    let dir = tmp("scale-chunks");
    let spec = Spec::load(&scale_spec(&dir, 7, 300)).unwrap();
    let shards: Vec<PathBuf> = (0..3).map(|k| dir.join(format!("s{k}"))).collect();
    for (k, s) in shards.iter().enumerate() {
        synthetic_folder(&spec, s, Some(Shard { index: k as u32, count: 3 }));
    }
    // Shard 1 twice: its runs are duplicates, kept once.
    let inputs = vec![shards[0].clone(), shards[1].clone(), shards[2].clone(), shards[1].clone()];
    let (small, big) = (dir.join("small"), dir.join("big"));
    let r = merge_with(&small, &inputs, Sorting { chunk_bytes: 20_000, fan_in: 3 }).unwrap();
    let whole = merge(&big, &inputs).unwrap();
    assert_eq!((r.merged, r.duplicates, r.missing), (2100, 700, 0));
    assert_eq!((whole.merged, whole.duplicates), (2100, 700));
    let text = std::fs::read(small.join("runs.jsonl")).unwrap();
    assert_eq!(text, std::fs::read(big.join("runs.jsonl")).unwrap());
    let ids: Vec<u64> = String::from_utf8(text)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["id"].as_u64().unwrap())
        .collect();
    assert_eq!(ids, (0..2100).collect::<Vec<_>>());
    assert!(!small.join(".merge-chunks").exists() && !small.join("MERGE_IN_PROGRESS").exists());
    // A shard left out: its runs are counted missing, the first ten listed.
    let partial =
        merge_with(&dir.join("partial"), &inputs[..2], Sorting { chunk_bytes: 5_000, fan_in: 2 }).unwrap();
    assert_eq!((partial.merged, partial.missing), (1400, 700));
    assert_eq!(partial.missing_ids, (0..10).map(|i| 2 + 3 * i).collect::<Vec<_>>());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_merge_killed_midway_leaves_a_folder_every_command_refuses() {
    let dir = tmp("scale-kill");
    let spec_path = scale_spec(&dir, 20, 2_500);
    let spec = Spec::load(&spec_path).unwrap();
    let (s0, s1) = (dir.join("s0"), dir.join("s1"));
    synthetic_folder(&spec, &s0, Some(Shard { index: 0, count: 2 }));
    synthetic_folder(&spec, &s1, Some(Shard { index: 1, count: 2 }));
    let mut refused = 0;
    for (k, wait_ms) in [0u64, 100, 300].into_iter().enumerate() {
        let out = dir.join(format!("m{k}"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_mazerl"))
            .args(["sweep", "merge", p(&out), p(&s0), p(&s1)])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        while !out.join("MERGE_IN_PROGRESS").exists() && child.try_wait().unwrap().is_none() {
            assert!(Instant::now() < deadline, "the merge never started");
            std::thread::sleep(Duration::from_millis(1));
        }
        std::thread::sleep(Duration::from_millis(wait_ms));
        let _ = child.kill(); // SIGKILL
        let status = child.wait().unwrap();
        let (code, text) = mazerl(&["sweep", "summary", p(&out)]);
        if status.success() {
            // It finished first: then the folder is whole.
            assert_eq!(code, 0, "{text}");
            assert!(text.contains("50000 of 50000 runs"), "{text}");
            continue;
        }
        refused += 1;
        assert_ne!(code, 0, "a killed merge left a folder that summarises: {text}");
        assert!(text.contains("MERGE_IN_PROGRESS") && text.contains("merge again"), "{text}");
        assert_eq!(text.trim().lines().count(), 1, "{text}");
        let (code, text) = mazerl(&["sweep", "run", p(&spec_path), "--out", p(&out), "--resume"]);
        assert_ne!(code, 0, "{text}");
        assert!(text.contains("MERGE_IN_PROGRESS"), "{text}");
        let (code, text) = mazerl(&["sweep", "merge", p(&out), p(&s0), p(&s1)]);
        assert_ne!(code, 0, "{text}");
        assert!(text.contains("MERGE_IN_PROGRESS"), "{text}");
        let parquet = dir.join("killed.parquet");
        let (code, text) = mazerl(&["sweep", "export", p(&out), "--parquet", p(&parquet)]);
        assert_ne!(code, 0, "{text}");
        assert!(text.contains("MERGE_IN_PROGRESS") && !parquet.exists(), "{text}");
        if refused == 1 {
            // As the message says: remove it and merge again.
            std::fs::remove_dir_all(&out).unwrap();
            let (code, text) = mazerl(&["sweep", "merge", p(&out), p(&s0), p(&s1)]);
            assert_eq!(code, 0, "{text}");
            let (code, text) = mazerl(&["sweep", "summary", p(&out)]);
            assert!(code == 0 && text.contains("50000 of 50000 runs"), "{text}");
        }
    }
    assert!(refused > 0, "every merge finished before it was killed: kill sooner");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Copies the checked-in folder of the first format (`tests/data/sweep-v1`, written by mazerl
/// before the compact records) to `to`.
pub(crate) fn format_1_folder(to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for f in ["spec.toml", "manifest.json", "runs.jsonl"] {
        std::fs::copy(manifest_path(&format!("tests/data/sweep-v1/{f}")), to.join(f)).unwrap();
    }
}

#[test]
fn folders_of_the_first_format_are_read_and_converted_by_merge() {
    let dir = tmp("format-1");
    let old = dir.join("old");
    format_1_folder(&old);
    let before = std::fs::read(old.join("runs.jsonl")).unwrap();
    let (code, text) = mazerl(&["sweep", "summary", p(&old)]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("4 configurations, 12 of 12 runs"), "{text}");
    // Resume would append lines of another format: refused, saying how to convert.
    let spec = old.join("spec.toml");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&old), "--resume"]);
    assert_ne!(code, 0, "{text}");
    assert!(
        text.contains("mazerl-sweep/1") && text.contains(&format!("sweep merge NEW {}", p(&old))),
        "{text}"
    );
    assert_eq!(std::fs::read(old.join("runs.jsonl")).unwrap(), before, "runs.jsonl changed");
    let new = dir.join("new");
    let (code, text) = mazerl(&["sweep", "merge", p(&new), p(&old)]);
    assert_eq!(code, 0, "{text}");
    let manifest = std::fs::read_to_string(new.join("manifest.json")).unwrap();
    assert!(manifest.contains("mazerl-sweep/2"), "{manifest}");
    // Each converted line is the old one without its case and settings, which configs.jsonl holds once.
    let configs: Vec<serde_json::Value> = std::fs::read_to_string(new.join("configs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(configs.len(), 4);
    let old_lines: Vec<serde_json::Value> =
        String::from_utf8(before).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let mut new_lines: Vec<serde_json::Value> = std::fs::read_to_string(new.join("runs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(new_lines.len(), 12);
    for mut o in old_lines {
        let id = o["id"].as_u64().unwrap();
        let n = new_lines.iter_mut().find(|n| n["id"] == id).unwrap();
        let c = &configs[o["config"].as_u64().unwrap() as usize];
        assert_eq!(o["settings"], c["settings"], "run {id}");
        assert_eq!(o["case"], c["case"], "run {id}");
        assert_eq!(n["config_hash"], c["hash"], "run {id}");
        let o = o.as_object_mut().unwrap();
        let n = n.as_object_mut().unwrap();
        o.remove("settings");
        o.remove("case");
        n.remove("config_hash");
        n.remove("spec");
        assert_eq!(o, n, "run {id}");
    }
    // The converted folder resumes (nothing to do) and summarises as the old one did.
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&new), "--resume"]);
    assert!(code == 0 && text.contains("nothing to do"), "{text}");
    let (code, text) = mazerl(&["sweep", "summary", p(&new)]);
    assert_eq!(code, 0, "{text}");
    let csv = |d: &Path| std::fs::read_to_string(d.join("summary.csv")).unwrap();
    assert_eq!(csv(&old), csv(&new));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_torn_last_line_is_noted_and_left_out_and_a_deleted_configs_file_is_rewritten() {
    let dir = tmp("scale-torn");
    let spec_path = scale_spec(&dir, 3, 4);
    let spec = Spec::load(&spec_path).unwrap();
    let out = dir.join("out");
    synthetic_folder(&spec, &out, None);
    let runs = out.join("runs.jsonl");
    let text = std::fs::read_to_string(&runs).unwrap();
    let mut f = std::fs::OpenOptions::new().append(true).open(&runs).unwrap();
    f.write_all(&text.as_bytes()[..100]).unwrap();
    drop(f);
    let (code, msg) = mazerl(&["sweep", "summary", p(&out)]);
    assert_eq!(code, 0, "{msg}");
    assert!(msg.contains("12 of 12 runs") && msg.contains("torn"), "{msg}");
    std::fs::remove_file(out.join("configs.jsonl")).unwrap();
    let (code, msg) = mazerl(&["sweep", "run", p(&spec_path), "--out", p(&out), "--resume"]);
    assert_eq!(code, 0, "{msg}");
    assert!(msg.contains("configs.jsonl was missing") && msg.contains("torn line"), "{msg}");
    assert_eq!(std::fs::read_to_string(&runs).unwrap(), text, "the torn line was not cut off");
    assert_eq!(canonical(&out).len(), 12);
    let _ = std::fs::remove_dir_all(&dir);
}
