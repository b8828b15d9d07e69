//! The binary: bad input gives one clear message and a non-zero exit, never a panic; the JSON
//! interfaces scripts rely on keep their keys.

use std::process::Command;

use mazerl::rng::Stream;

fn mazerl(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mazerl"))
        .args(args)
        .env("MAZERL_BACKEND", "cpu")
        .output()
        .expect("run mazerl");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn manifest(path: &str) -> String {
    format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))
}

fn temp_file(name: &str, bytes: &[u8]) -> String {
    let dir = std::env::temp_dir().join(format!("mazerl-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path.display().to_string()
}

#[test]
fn info_json_has_the_documented_keys_and_table2_metrics() {
    let (code, out, err) = mazerl(&["maze", "info", &manifest("mazes/paper-61x21.txt"), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    for key in
        ["width", "height", "wall_density", "open_ratio", "branching_factor", "shortest_path", "dead_ends"]
    {
        assert!(v.get(key).is_some(), "missing key {key} in {out}");
    }
    assert_eq!((v["width"].as_u64(), v["height"].as_u64()), (Some(61), Some(21)));
    assert!((v["wall_density"].as_f64().unwrap() - 0.42).abs() <= 0.01);
    assert!((v["open_ratio"].as_f64().unwrap() - 0.58).abs() <= 0.01);
    assert!((v["branching_factor"].as_f64().unwrap() - 2.5).abs() <= 0.1);
    assert!((v["shortest_path"].as_i64().unwrap() - 93).abs() <= 2);
}

#[test]
fn malformed_mazes_fail_with_the_line_and_no_panic() {
    let cases: [(&str, &[u8], &str); 5] = [
        ("ragged.txt", b"0 0 0\n0 2 3 1\n0 0 0\n", ":2:"),
        ("char.txt", b"0 0 0\n0 2 x\n0 3 0\n", ":2:5"),
        ("nostart.txt", b"0 0 0\n0 1 3\n", "no start"),
        ("empty.txt", b"", "empty"),
        ("twostart.txt", b"2 1 2\n1 1 3\n", "several starts"),
    ];
    for (name, bytes, needle) in cases {
        let path = temp_file(name, bytes);
        let (code, _, err) = mazerl(&["maze", "info", &path]);
        assert_ne!(code, 0, "{name}: exit 0");
        assert!(err.contains(needle), "{name}: message lacks {needle:?}: {err}");
        assert!(err.contains(name), "{name}: message lacks the file name: {err}");
        assert!(!err.contains("panicked") && !err.contains("internal error"), "{name}: {err}");
    }
    let (code, _, err) = mazerl(&["maze", "info", "/nonexistent/maze.txt"]);
    assert_ne!(code, 0);
    assert!(err.contains("/nonexistent/maze.txt"), "{err}");
}

#[test]
fn random_bytes_never_panic_the_binary() {
    let mut rng = Stream::new(9, 9);
    for case in 0..40 {
        let len = rng.below(300) as usize;
        let bytes: Vec<u8> = (0..len)
            .map(|_| match rng.below(4) {
                0 => b"0123\n ;,[]#.SG"[rng.below(14) as usize],
                _ => rng.below(256) as u8,
            })
            .collect();
        let path = temp_file(&format!("fuzz{case}.txt"), &bytes);
        for cmd in [&["maze", "info"][..], &["maze", "show"], &["maze", "solve"]] {
            let mut args = cmd.to_vec();
            args.push(&path);
            let (code, _, err) = mazerl(&args);
            assert!(code == 0 || code == 1, "{cmd:?} on case {case}: exit {code}: {err}");
            assert!(
                !err.contains("panicked") && !err.contains("internal error"),
                "{cmd:?} case {case}: {err}"
            );
        }
    }
}

#[test]
fn nonsense_settings_are_named() {
    let (code, _, err) = mazerl(&["env", "run", "--max-steps", "0", "--steps", "10", "--envs", "4"]);
    assert_ne!(code, 0);
    assert!(err.contains("--max-steps"), "{err}");
    let (code, _, err) = mazerl(&["env", "run", "--backend", "tpu"]);
    assert_ne!(code, 0);
    assert!(err.contains("--backend") && err.contains("auto, gpu, cpu"), "{err}");
    let (code, _, err) = mazerl(&["maze", "solve", &manifest("mazes/tiny-5x5.txt"), "--gamma", "1.5"]);
    assert_ne!(code, 0);
    assert!(err.contains("--gamma"), "{err}");
    let (code, _, err) = mazerl(&["maze", "gen", "--width", "4", "--height", "5"]);
    assert_ne!(code, 0);
    assert!(err.contains("--width"), "{err}");
    let (code, _, err) = mazerl(&["env", "run", "--reward-goal", "NaN", "--steps", "1", "--envs", "1"]);
    assert_ne!(code, 0);
    assert!(err.contains("--reward-goal"), "{err}");
    let (code, _, err) = mazerl(&["env", "run", "--reward-step", "1e-40", "--steps", "1", "--envs", "1"]);
    assert_ne!(code, 0);
    assert!(err.contains("--reward-step"), "{err}");
    for envs in ["18446744073709551615", "5000000000", "0"] {
        let (code, _, err) = mazerl(&["env", "run", "--envs", envs, "--steps", "1"]);
        assert_eq!(code, 1, "--envs {envs}: {err}");
        assert!(err.contains("--envs"), "--envs {envs}: {err}");
        assert!(!err.contains("internal error"), "{err}");
    }
    let (code, _, err) = mazerl(&["bench", "--sizes", "0"]);
    assert_ne!(code, 0);
    assert!(err.contains("--sizes"), "{err}");
    let (code, _, err) = mazerl(&["bench", "--repeats", "0"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("--repeats") && err.contains("at least 1"), "{err}");
}

#[test]
fn gen_writes_what_info_reads() {
    let path = temp_file("gen.txt", b"");
    let (code, _, err) = mazerl(&[
        "maze",
        "gen",
        "--width",
        "31",
        "--height",
        "11",
        "--seed",
        "4",
        "--wall-density",
        "0.45",
        "--out",
        &path,
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = mazerl(&["maze", "info", &path, "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["width"].as_u64(), Some(31));
    assert!((v["wall_density"].as_f64().unwrap() - 0.45).abs() < 0.01);
}

/// `--mazes` takes maze files and generated sizes; each workload runs on each maze, and each row
/// says which, with its batch's bytes and set-up time.
#[test]
fn bench_runs_every_workload_on_every_maze() {
    let tiny = concat!(env!("CARGO_MANIFEST_DIR"), "/mazes/tiny-5x5.txt");
    let mazes = format!("21x11,{tiny}");
    let (code, out, err) = mazerl(&[
        "bench",
        "--json",
        "--quick",
        "--backend",
        "cpu",
        "--mazes",
        &mazes,
        "--sizes",
        "3",
        "--dqn-sizes",
        "1",
        "--dqn-hidden",
        "5",
        "--repeats",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    let rows: Vec<serde_json::Value> = serde_json::from_str(&out).unwrap();
    let got: Vec<(&str, &str)> =
        rows.iter().map(|r| (r["workload"].as_str().unwrap(), r["maze"].as_str().unwrap())).collect();
    let want = [("env_step", "21x11"), ("q_learn", "21x11"), ("dqn_h5", "21x11")];
    let pool = [("env_step_pool", "21x21")];
    let want: Vec<(&str, &str)> = pool.into_iter().chain(want).chain(want.map(|(w, _)| (w, "5x5"))).collect();
    assert_eq!(got, want);
    for r in &rows {
        assert!(r["setup_seconds"].as_f64().unwrap() >= 0.0, "{r}");
        assert!(r["batch_bytes"].as_u64().unwrap() > 0, "{r}");
    }
    // The Q-learning row counts its tables: 3 agents x 231 cells x 16 bytes, and more.
    assert!(rows[2]["batch_bytes"].as_u64().unwrap() > 3 * 231 * 16, "{}", rows[2]);
    let (code, _, err) = mazerl(&["bench", "--mazes", "12xfoo"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("--mazes") && err.contains("12xfoo"), "{err}");
}

#[test]
fn env_run_and_bench_json() {
    let (code, out, err) =
        mazerl(&["env", "run", "--envs", "65", "--steps", "500", "--json", "--backend", "cpu"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["total_steps"].as_u64(), Some(65 * 500));
    assert_eq!(v["backend"].as_str(), Some("cpu"));
    assert!(err.contains("backend cpu"), "the choice is announced: {err}");

    // On a pool of generated mazes: the pool and its tables' bytes are in the summary.
    let (code, out, err) = mazerl(&[
        "env",
        "run",
        "--pool",
        "20",
        "--pool-size",
        "9x7",
        "--envs",
        "65",
        "--steps",
        "300",
        "--max-steps",
        "30",
        "--json",
        "--backend",
        "cpu",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["pool"].as_u64(), Some(20));
    // 20 mazes of 63 cells: descriptors, 4-entry transition rows and start cells.
    let bytes = v["maze_table_bytes"].as_u64().unwrap();
    assert!(bytes > 20 * (32 + 63 * 16) && bytes < 20 * (32 + 63 * 20), "{v}");
    assert!(v["episodes_ended"].as_u64().unwrap() >= 65 * 9, "{v}");
    for (args, want) in [
        (&["--pool", "3", "--pool-size", "9by7"][..], "--pool-size"),
        (&["--pool", "0"][..], "pool"),
        (&["--pool", "3", "--pool-size", "8x7"][..], "--pool-size: invalid width: 8 must be odd"),
        (&["--pool", "3", "--maze", "mazes/tiny-5x5.txt"][..], "cannot be used with"),
    ] {
        let (code, _, err) = mazerl(&[&["env", "run", "--steps", "5"][..], args].concat());
        assert_ne!(code, 0, "{args:?}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }

    let (code, out, err) = mazerl(&[
        "bench",
        "--json",
        "--quick",
        "--backend",
        "cpu",
        "--sizes",
        "1,64",
        "--dqn-sizes",
        "2",
        "--dqn-hidden",
        "10",
        "--repeats",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    let rows: Vec<serde_json::Value> = serde_json::from_str(&out).unwrap();
    assert_eq!(rows.len(), 7, "env_step, env_step_pool and q_learn at n = 1 and 64, dqn_h10 at 2");
    for r in &rows {
        for key in ["workload", "backend", "adapter", "n", "steps_per_second", "unit", "repeats"] {
            assert!(r.get(key).is_some(), "bench row lacks {key}: {r}");
        }
        let rate = |k: &str| r[k].as_f64().unwrap();
        assert!(rate("steps_per_second") > 0.0);
        assert_eq!(r["repeats"].as_u64(), Some(3), "{r}");
        // The median between the slowest and the fastest run, and the row's own steps/seconds.
        assert!(rate("min_per_second") <= rate("steps_per_second"), "{r}");
        assert!(rate("steps_per_second") <= rate("max_per_second"), "{r}");
        let own = r["steps"].as_f64().unwrap() / rate("seconds");
        assert!((own / rate("steps_per_second") - 1.0).abs() < 1e-9, "{r}");
    }
    let workloads: Vec<&str> = rows.iter().map(|r| r["workload"].as_str().unwrap()).collect();
    assert_eq!(
        workloads,
        ["env_step_pool", "env_step_pool", "env_step", "env_step", "q_learn", "q_learn", "dqn_h10"]
    );
    let units: Vec<&str> = rows.iter().map(|r| r["unit"].as_str().unwrap()).collect();
    let env = "env-steps/s";
    assert_eq!(units, [env, env, env, env, "agent-steps/s", "agent-steps/s", "sample-gradients/s"]);
}

#[test]
fn show_writes_png_and_svg() {
    let png = temp_file("m.png", b"");
    let svg = temp_file("m.svg", b"");
    let (code, _, err) =
        mazerl(&["maze", "show", &manifest("mazes/paper-61x21.txt"), "--png", &png, "--svg", &svg, "--path"]);
    assert_eq!(code, 0, "{err}");
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    assert!(std::fs::read_to_string(&svg).unwrap().trim_start().starts_with("<svg"));
}

#[test]
fn solve_saves_a_numpy_array() {
    let v = temp_file("v.npy", b"");
    let (code, out, err) = mazerl(&["maze", "solve", &manifest("mazes/paper-61x21.txt"), "--save-v", &v]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("greedy path  93 steps"), "{out}");
    let bytes = std::fs::read(&v).unwrap();
    assert!(bytes.starts_with(b"\x93NUMPY"));
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'<f8'") && header.contains("(21, 61)"), "{header}");
    assert_eq!(bytes.len(), 10 + header_len + 21 * 61 * 8);
}

#[test]
fn train_q_case_8_converges_and_writes_everything() {
    let q = temp_file("q.npy", b"");
    let out = std::env::temp_dir().join(format!("mazerl-cli-{}/train-out", std::process::id()));
    let (code, stdout, err) = mazerl(&[
        "train",
        "q",
        "--agents",
        "6",
        "--alpha",
        "0.7",
        "--gamma",
        "0.7",
        "--epsilon",
        "0.3",
        "--json",
        "--save-q",
        &q,
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("json summary");
    for key in [
        "agents",
        "backend",
        "adapter",
        "total_steps",
        "wall_seconds",
        "agent_steps_per_second",
        "converged_fraction",
        "mean_final_path_len",
        "rows",
    ] {
        assert!(v.get(key).is_some(), "summary lacks {key}");
    }
    assert_eq!(v["converged_fraction"].as_f64(), Some(1.0), "{stdout}");
    assert_eq!(v["mean_final_path_len"].as_f64(), Some(93.0));
    assert_eq!(v["rows"].as_array().unwrap().len(), 6);
    let bytes = std::fs::read(&q).unwrap();
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'<f4'") && header.contains("(6, 21, 61, 4)"), "{header}");
    assert_eq!(bytes.len(), 10 + header_len + 6 * 21 * 61 * 4 * 4);
    let agents = std::fs::read_to_string(out.join("agents.csv")).unwrap();
    assert_eq!(agents.lines().count(), 7, "header + 6 agents");
    assert!(std::fs::read_to_string(out.join("curves.csv")).unwrap().lines().count() > 6);
    assert!(std::fs::read_to_string(out.join("summary.json")).unwrap().contains("converged_fraction"));
}

#[test]
fn train_q_rejects_nonsense() {
    for (args, name) in [
        (&["--alpha", "0"][..], "--alpha"),
        (&["--gamma", "1.5"], "--gamma"),
        (&["--epsilon", "NaN"], "--epsilon"),
        (&["--agents", "0"], "--agents"),
        (&["--epsilon-decay", "2"], "--epsilon-decay"),
    ] {
        let mut all = vec!["train", "q", "--episodes", "1"];
        all.extend_from_slice(args);
        let (code, _, err) = mazerl(&all);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(name), "{args:?}: {err}");
    }
}

#[test]
fn train_dqn_writes_what_train_q_writes_plus_its_own_keys() {
    let dir = std::env::temp_dir().join(format!("mazerl-cli-{}/dqn-out", std::process::id()));
    let q = temp_file("dqn-q.npy", b"");
    let w = temp_file("dqn.safetensors", b"");
    let (code, stdout, err) = mazerl(&[
        "train",
        "dqn",
        "--maze",
        &manifest("mazes/tiny-5x5.txt"),
        "--agents",
        "3",
        "--hidden",
        "4,9",
        "--iterations",
        "60",
        "--json",
        "--out",
        dir.to_str().unwrap(),
        "--save-q",
        &q,
        "--save-weights",
        &w,
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("json summary");
    for key in [
        "agents",
        "backend",
        "adapter",
        "software_adapter",
        "total_steps",
        "wall_seconds",
        "agent_steps_per_second",
        "converged_fraction",
        "mean_final_path_len",
        "interrupted",
        "rows",
        "r2_targets_mean",
        "r2_vstar_mean",
        "sample_gradients_per_second",
    ] {
        assert!(v.get(key).is_some(), "summary lacks {key}");
    }
    let widths: Vec<u64> =
        v["rows"].as_array().unwrap().iter().map(|r| r["hidden"].as_u64().unwrap()).collect();
    assert_eq!(widths, [4, 9, 4], "agents take the widths in turn");
    let bytes = std::fs::read(&q).unwrap();
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'<f4'") && header.contains("(3, 5, 5, 4)"), "{header}");
    let st = std::fs::read(&w).unwrap();
    let n = u64::from_le_bytes(st[..8].try_into().unwrap()) as usize;
    let h: serde_json::Value = serde_json::from_slice(&st[8..8 + n]).unwrap();
    assert_eq!(h["agent1.w2"]["shape"], serde_json::json!([9, 9]));
    assert_eq!(std::fs::read_to_string(dir.join("agents.csv")).unwrap().lines().count(), 4);
    let curves = std::fs::read_to_string(dir.join("curves.csv")).unwrap();
    assert!(curves.starts_with("agent,episode,steps,return,loss\n") && curves.lines().count() > 3);
    assert!(std::fs::read_to_string(dir.join("summary.json")).unwrap().contains("r2_vstar_mean"));
}

#[test]
fn train_dqn_on_a_pool_reports_the_held_out_pool_beside_a_random_policy() {
    let run = |seed: &str| {
        let (code, stdout, err) = mazerl(&[
            "train",
            "dqn",
            "--pool",
            "30",
            "--pool-size",
            "7x5",
            "--pool-braid",
            "1",
            "--eval-pool",
            "8",
            "--encoding",
            "sensors",
            "--agents",
            "2",
            "--hidden",
            "8",
            "--iterations",
            "40",
            "--max-steps",
            "30",
            "--seed",
            seed,
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str::<serde_json::Value>(&stdout).expect("json summary")
    };
    let v = run("3");
    for r in v["rows"].as_array().unwrap() {
        let s = r["eval_success"].as_f64().expect("eval_success");
        assert!((0.0..=1.0).contains(&s), "{r}");
        // 8 mazes: a success rate is a multiple of 1/8.
        assert_eq!((s * 8.0).fract(), 0.0, "{r}");
        assert!(r.get("eval_path_ratio").is_some(), "{r}");
        if let Some(p) = r["eval_path_ratio"].as_f64() {
            assert!(p >= 1.0, "a path is never shorter than the shortest: {r}");
        }
    }
    let random = &v["eval_random"];
    assert_eq!((random["walks"].as_u64(), random["max_steps"].as_u64()), (Some(20), Some(30)), "{v}");
    assert!(
        random["success"].as_f64().unwrap() > 0.0,
        "random walks of 30 steps on 7x5 mazes reach goals: {v}"
    );
    assert!(random["path_ratio"].as_f64().unwrap() >= 1.0, "{v}");
    // Deterministic: the same command gives the same rows (wall times aside).
    let again = run("3");
    let keep = |v: &serde_json::Value| {
        v["rows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| (r["steps"].clone(), r["eval_success"].clone()))
            .collect::<Vec<_>>()
    };
    assert_eq!(keep(&v), keep(&again));
    assert_eq!(v["eval_random"], again["eval_random"]);
    let (code, text, err) = mazerl(&[
        "train",
        "dqn",
        "--pool",
        "5",
        "--pool-size",
        "7x5",
        "--eval-pool",
        "3",
        "--encoding",
        "view",
        "--view-size",
        "3",
        "--agents",
        "1",
        "--hidden",
        "4",
        "--iterations",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("encoding view"), "{text}");
    assert!(text.contains("on a pool of 5 7x5 mazes") && text.contains("greedy on 3 unseen mazes"), "{text}");
    assert!(text.contains("random policy there"), "{text}");
}

#[test]
fn train_dqn_refuses_pools_that_make_no_sense() {
    let tiny = manifest("mazes/tiny-5x5.txt");
    let q = temp_file("pool-q.npy", b"");
    for (args, name) in [
        (&["--pool", "0"][..], "--pool"),
        (&["--eval-pool", "0"], "--eval-pool"),
        (&["--pool", "20000000"], "--pool"),
        (&["--pool", "3", "--pool-size", "8x5"], "--pool-size"),
        (&["--pool", "3", "--pool-size", "seven"], "--pool-size"),
        (&["--pool", "3", "--pool-size", "7x5", "--pool-braid", "2"], "--pool-braid"),
        (&["--pool", "3", "--pool-size", "7x5", "--pool-path-length", "0"], "--pool-path-length"),
        // Wanted wall density below what a maze's border allows: no maze can meet it.
        (&["--pool", "3", "--pool-size", "7x5", "--pool-wall-density", "0.1"], "--pool-wall-density"),
        (&["--pool-size", "7x5"], "--pool-size"),
        (&["--pool-braid", "0.5"], "--pool-braid"),
        (&["--eval-pool-seed", "4"], "--eval-pool-seed"),
        (&["--eval-pool", "3", "--pool-seed", "4"], "--pool-seed"),
        (
            &["--pool", "3", "--pool-size", "7x5", "--eval-pool", "2", "--eval-pool-seed", "0"],
            "--eval-pool-seed",
        ),
        (&["--pool", "3", "--pool-size", "7x5", "--maze", &tiny], "--maze"),
        (&["--pool", "3", "--pool-size", "7x5", "--save-q", &q], "--save-q"),
        (&["--pool", "3", "--pool-size", "7x5", "--stop-at-converged"], "--stop-at-converged"),
    ] {
        let mut all = vec!["train", "dqn", "--iterations", "1", "--agents", "1"];
        all.extend_from_slice(args);
        let (code, _, err) = mazerl(&all);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(name), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn train_dqn_rejects_nonsense() {
    for (args, name) in [
        (&["--hidden", "0"][..], "--hidden"),
        (&["--hidden", "65"], "--hidden"),
        (&["--encoding", "pixels"], "--encoding"),
        (&["--optimizer", "rmsprop"], "--optimizer"),
        (&["--batch-size", "100"], "--batch-size"),
        (&["--lr", "-1"], "--lr"),
        (&["--agents", "0"], "--agents"),
        (&["--tau", "2"], "--tau"),
        (&["--eval-mazes", "/nonexistent/maze.txt"], "/nonexistent/maze.txt"),
        (&["--encoding", "view", "--view-size", "4"], "--view-size"),
        (&["--encoding", "view", "--view-size", "65"], "--view-size"),
        (&["--encoding", "view", "--view-size", "7"], "--view-size"),
        (&["--encoding", "sensors", "--view-size", "3"], "--view-size"),
        (&["--eval-epsilon", "1.5"], "--eval-epsilon"),
    ] {
        let mut all = vec!["train", "dqn", "--iterations", "1"];
        all.extend_from_slice(args);
        let (code, _, err) = mazerl(&all);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(name), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
