//! Issue 13: sweeps you can trust at scale. Locked output folders (two processes on one `--out`),
//! every record checked against the spec on resume, merge and summary, options checked before the
//! folder is made, memory independent of the run count, and folders that are not sweeps left alone.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::sweep::{
    canonical, lib_run, line_count, manifest_path, mazerl, mazerl_env, p, slow_spec, tiny_spec, tmp,
};
use mazerl::sweep::Shard;

/// A tiny spec like `tiny_spec` but with other alphas (same seed, same run count).
fn other_alpha_spec(dir: &Path, seed: u32) -> std::path::PathBuf {
    let text = std::fs::read_to_string(tiny_spec(dir, seed)).unwrap().replace("[0.5, 0.9]", "[0.4, 0.9]");
    let path = dir.join(format!("other-{seed}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn pid_in_lock(dir: &Path) -> Option<u32> {
    std::fs::read_to_string(dir.join(".mazerl.lock")).ok()?.trim().parse().ok()
}

#[test]
fn a_second_process_on_one_sweep_folder_is_refused_naming_the_holder() {
    let dir = tmp("lock2");
    let spec = slow_spec(&dir);
    let out = dir.join("out");
    let mut first = Command::new(env!("CARGO_BIN_EXE_mazerl"))
        .args(["sweep", "run", p(&spec), "--out", p(&out), "--batch", "2", "--resume"])
        .env("MAZERL_BACKEND", "cpu")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while pid_in_lock(&out) != Some(first.id()) {
        assert!(Instant::now() < deadline, "the first sweep never locked its folder");
        assert!(first.try_wait().unwrap().is_none(), "the first sweep ended too soon");
        std::thread::sleep(Duration::from_millis(5));
    }
    // The same command again (two identical --resume runs), and another shard into the same folder.
    for args in [vec!["--batch", "2", "--resume"], vec!["--shard", "1/2"]] {
        let mut all = vec!["sweep", "run", p(&spec), "--out", p(&out)];
        all.extend(args);
        let (code, text) = mazerl(&all);
        assert_ne!(code, 0, "{text}");
        assert!(text.contains(&format!("pid {}", first.id())) && text.contains("in use"), "{text}");
        assert_eq!(text.trim().lines().filter(|l| l.contains("error")).count(), 1, "{text}");
    }
    assert!(first.try_wait().unwrap().is_none(), "the first sweep ended before the second was refused");
    assert!(first.wait().unwrap().success());
    // Every run once, and the folder resumes cleanly: nothing to do.
    assert_eq!(canonical(&out).len(), 96);
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&out), "--resume"]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("nothing to do"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_locked_train_out_folder_is_refused_before_training() {
    let dir = tmp("lock-train");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // This test process holds the folder, as a running `train` would.
    let held = mazerl::io::lock::lock_dir(&out, "--out").unwrap();
    let maze = manifest_path("mazes/tiny-5x5.txt");
    let args = ["train", "q", "--maze", &maze, "--agents", "2", "--episodes", "5", "--out", p(&out)];
    let (code, text) = mazerl(&args);
    assert_ne!(code, 0, "{text}");
    assert!(text.contains(&format!("pid {}", std::process::id())), "{text}");
    assert!(!out.join("agents.csv").exists());
    drop(held);
    let (code, text) = mazerl(&args);
    assert_eq!(code, 0, "{text}");
    assert!(out.join("agents.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The `spec` hash of a folder's manifest.
fn spec_hash(dir: &Path) -> String {
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    m["spec_hash"].as_str().unwrap().to_string()
}

#[test]
fn resume_refuses_records_of_another_spec_naming_run_field_and_values() {
    let dir = tmp("verify-resume");
    let (a, b) = (tiny_spec(&dir, 5), other_alpha_spec(&dir, 5));
    let (out_a, out_b) = (dir.join("a"), dir.join("b"));
    lib_run(&a, &out_a, 4, Shard::ALL, false);
    let (code, text) = mazerl(&["sweep", "run", p(&b), "--out", p(&out_b), "--shard", "0/1"]);
    assert_eq!(code, 0, "{text}");
    // b's folder now holds a's records (same seed, same ids): not "nothing to do". Each line
    // carries its spec's hash, which names the mismatch.
    std::fs::copy(out_a.join("runs.jsonl"), out_b.join("runs.jsonl")).unwrap();
    let (code, text) = mazerl(&["sweep", "run", p(&b), "--out", p(&out_b), "--shard", "0/1", "--resume"]);
    assert_ne!(code, 0, "{text}");
    let (ha, hb) = (spec_hash(&out_a), spec_hash(&out_b));
    assert_ne!(ha, hb);
    assert!(text.contains(&format!("spec is \"{ha}\" here but the spec gives \"{hb}\"")), "{text}");
    assert!(text.contains("run "), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn merge_and_summary_refuse_edited_records() {
    let dir = tmp("verify-merge");
    let spec = tiny_spec(&dir, 6);
    let (s0, s1) = (dir.join("s0"), dir.join("s1"));
    lib_run(&spec, &s0, 4, Shard { index: 0, count: 2 }, false);
    lib_run(&spec, &s1, 4, Shard { index: 1, count: 2 }, false);
    let merged = dir.join("all");
    // A setting edited in configs.jsonl is named with the configuration, the key and both values.
    let configs = s1.join("configs.jsonl");
    let text = std::fs::read_to_string(&configs).unwrap();
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    let old_alpha = first["settings"]["alpha"].to_string();
    std::fs::write(&configs, text.replacen(&format!("\"alpha\":{old_alpha}"), "\"alpha\":0.77", 1)).unwrap();
    for args in [vec!["sweep", "merge", p(&merged), p(&s0), p(&s1)], vec!["sweep", "summary", p(&s1)]] {
        let (code, out) = mazerl(&args);
        assert_ne!(code, 0, "{out}");
        assert!(
            out.contains("configs.jsonl:1") && out.contains("configuration 0: settings.alpha is 0.77"),
            "{out}"
        );
        assert!(out.contains(&format!("the spec gives {old_alpha}")), "{out}");
    }
    assert!(!merged.join("runs.jsonl").exists());
    std::fs::write(&configs, &text).unwrap();
    // A line whose configuration hash was edited.
    let runs = s1.join("runs.jsonl");
    let text = std::fs::read_to_string(&runs).unwrap();
    let line: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    let (id, hash) = (line["id"].as_u64().unwrap(), line["config_hash"].as_str().unwrap().to_string());
    std::fs::write(&runs, text.replacen(&hash, "0123456789abcdef", 1)).unwrap();
    let (code, out) = mazerl(&["sweep", "merge", p(&merged), p(&s0), p(&s1)]);
    assert_ne!(code, 0, "{out}");
    assert!(
        out.contains(&format!(
            "run {id}: config_hash is \"0123456789abcdef\" here but the spec gives \"{hash}\""
        )),
        "{out}"
    );
    assert!(!merged.join("runs.jsonl").exists() && !merged.join("manifest.json").exists());
    let (code, out) = mazerl(&["sweep", "summary", p(&s1)]);
    assert_ne!(code, 0, "{out}");
    assert!(out.contains("config_hash"), "{out}");
    // A record of the other shard in this shard's folder is foreign.
    std::fs::write(&runs, &text).unwrap();
    let other = std::fs::read_to_string(s0.join("runs.jsonl")).unwrap();
    std::fs::write(&runs, format!("{text}{}\n", other.lines().next().unwrap())).unwrap();
    let (code, out) = mazerl(&["sweep", "merge", p(&merged), p(&s0), p(&s1)]);
    assert_ne!(code, 0, "{out}");
    assert!(out.contains("does not belong to this folder's shard 1/2"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn summary_drops_exact_duplicates_and_rejects_foreign_ids() {
    let dir = tmp("summary-dups");
    let spec = tiny_spec(&dir, 7);
    let out = dir.join("out");
    lib_run(&spec, &out, 4, Shard::ALL, false);
    let runs = out.join("runs.jsonl");
    let text = std::fs::read_to_string(&runs).unwrap();
    let first = text.lines().next().unwrap().to_string();
    std::fs::write(&runs, format!("{text}{first}\n")).unwrap();
    let (code, msg) = mazerl(&["sweep", "summary", p(&out)]);
    assert_eq!(code, 0, "{msg}");
    assert!(msg.contains("12 of 12 runs"), "{msg}");
    // An id the sweep does not have (its settings and seed copied from run 0).
    let mut v: serde_json::Value = serde_json::from_str(&first).unwrap();
    v["id"] = serde_json::json!(16);
    std::fs::write(&runs, format!("{text}{v}\n")).unwrap();
    let (code, msg) = mazerl(&["sweep", "summary", p(&out)]);
    assert_ne!(code, 0, "{msg}");
    assert!(msg.contains("run 16 is not a run of this sweep"), "{msg}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_options_make_no_folder_so_a_plain_retry_works() {
    let dir = tmp("no-folder");
    let spec = tiny_spec(&dir, 8);
    let out = dir.join("out");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&out), "--batch", "0"]);
    assert_ne!(code, 0, "{text}");
    assert!(text.contains("--batch"), "{text}");
    assert!(!out.exists(), "--batch 0 made the folder");
    // No Vulkan driver to be found: --backend gpu fails, and makes nothing.
    let (code, text) = mazerl_env(
        &["sweep", "run", p(&spec), "--out", p(&out), "--backend", "gpu"],
        &[("VK_DRIVER_FILES", "/nonexistent.json"), ("VK_ICD_FILENAMES", "/nonexistent.json")],
    );
    assert_ne!(code, 0, "{text}");
    assert!(!out.exists(), "--backend gpu without an adapter made the folder: {text}");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&out), "--batch", "4"]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(line_count(&out), 12);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_folder_that_is_not_a_sweep_is_left_alone() {
    let dir = tmp("not-sweep");
    let spec = tiny_spec(&dir, 9);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("spec.toml"), "my own notes\n").unwrap();
    std::fs::write(out.join("notes.txt"), "keep me\n").unwrap();
    for extra in [vec![], vec!["--resume"]] {
        let mut args = vec!["sweep", "run", p(&spec), "--out", p(&out)];
        args.extend(extra);
        let (code, text) = mazerl(&args);
        assert_ne!(code, 0, "{text}");
        assert!(text.contains("holds no sweep"), "{text}");
    }
    assert_eq!(std::fs::read_to_string(out.join("spec.toml")).unwrap(), "my own notes\n");
    assert!(!out.join("manifest.json").exists());
    // An empty folder is fine.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&empty), "--batch", "6"]);
    assert_eq!(code, 0, "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn rss_mib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? / 1024)
}

#[test]
fn memory_does_not_grow_with_the_run_count() {
    let dir = tmp("huge");
    let maze = manifest_path("mazes/tiny-5x5.txt");
    let spec = dir.join("huge.toml");
    let text = format!("algorithm = \"q\"\nrepeats = 2000000000\n[fixed]\nmaze = \"{maze}\"\nepisodes = 2\n");
    std::fs::write(&spec, text).unwrap();
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_mazerl"))
        .args(["sweep", "run", p(&spec), "--out", p(&out), "--batch", "64"])
        .env("MAZERL_BACKEND", "cpu")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while line_count(&out) < 128 {
        assert!(child.try_wait().unwrap().is_none(), "a sweep of 2e9 runs ended (allocation failure?)");
        assert!(Instant::now() < deadline, "no runs trained in 60 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    let rss = rss_mib(child.id()).unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(rss < 200, "{rss} MiB resident for a sweep of 2e9 runs");
    // Past 2^32 - 1 runs: one clear line, no folder.
    std::fs::write(
        &spec,
        std::fs::read_to_string(&spec)
            .unwrap()
            .replace("repeats = 2000000000", "repeats = 4294967295\n[grid]\nalpha = [0.5, 0.6]"),
    )
    .unwrap();
    let fresh = dir.join("fresh");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&fresh)]);
    assert_ne!(code, 0, "{text}");
    assert!(text.contains("runs") && text.contains("repeats"), "{text}");
    assert!(!fresh.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_stepped_slurm_array_is_refused_by_every_task_before_any_work() {
    let dir = tmp("stepped");
    let spec = tiny_spec(&dir, 10);
    for id in ["0", "2", "4", "6"] {
        let out = dir.join(format!("shard-{id}"));
        let env = [
            ("SLURM_ARRAY_TASK_ID", id),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "6"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        let (code, text) = mazerl_env(&["sweep", "run", p(&spec), "--out", p(&out), "--shard", "auto"], &env);
        assert_ne!(code, 0, "{text}");
        assert!(text.contains("--array=0-3") && text.contains("steps of 2"), "{text}");
        assert!(!out.exists(), "task {id} made its folder");
    }
    // A contiguous 1-4 array is fine.
    let env = [
        ("SLURM_ARRAY_TASK_ID", "2"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_MAX", "4"),
        ("SLURM_ARRAY_TASK_STEP", "1"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
    ];
    let out = dir.join("ok");
    let (code, text) = mazerl_env(&["sweep", "run", p(&spec), "--out", p(&out), "--shard", "auto"], &env);
    assert_eq!(code, 0, "{text}");
    assert_eq!(line_count(&out), 3);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gpu_probes_print_no_loader_noise_without_xdg_runtime_dir() {
    let maze = manifest_path("mazes/tiny-5x5.txt");
    let runs: [&[&str]; 2] = [
        &["devices"],
        &["train", "q", "--maze", &maze, "--agents", "1", "--episodes", "2", "--backend", "auto"],
    ];
    for args in runs {
        let out = Command::new(env!("CARGO_BIN_EXE_mazerl"))
            .args(args)
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("MAZERL_BACKEND")
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{args:?}: {text}");
        assert!(!text.contains("XDG_RUNTIME_DIR"), "{args:?} printed the loader's noise: {text}");
    }
}
