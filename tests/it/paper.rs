//! `mazerl paper` end to end (a quick run), its resume, and the statistics its findings use.

use std::path::{Path, PathBuf};
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mazerl-paper-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn mazerl(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mazerl"))
        .args(args)
        .env("MAZERL_BACKEND", "cpu")
        .output()
        .expect("run mazerl");
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code().unwrap_or(-1), text)
}

fn png_size(path: &Path) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let reader = decoder.read_info().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (reader.info().width, reader.info().height)
}

#[test]
fn quick_paper_writes_every_table_plot_and_raw_file_and_resumes() {
    let out = tmp("quick");
    let dir = out.to_str().unwrap();
    let (code, text) =
        mazerl(&["paper", "--quick", "--repeats", "3", "--dqn-iterations", "20", "--out", dir]);
    assert_eq!(code, 0, "{text}");
    assert!(!text.contains("panicked"), "{text}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for needle in [
        "## Table 2: the maze",
        "| shortest path | 93 steps | ~93 steps |",
        "## Tables 3 and 4",
        "### Adaptive alpha/gamma off",
        "### Adaptive alpha/gamma on",
        "| 9 | 0.2 | 0.5 | 0.1 |",
        "1803.50",
        "## Table 5",
        "### The paper's reading: a regression of Q*, 2000 full-batch iterations",
        "### The RL reading: a DQN trained for 20 episodes",
        "| 7 | 30 | 1 |",
        "0.88963",
        "## Table 6",
        "## What agrees with the paper and what does not",
        "**Epsilon-greedy against pure greedy (Tables 3-4).**",
        "**Adaptive alpha and gamma (section 3.1).**",
        "**Width against time (Table 5).**",
        "**Width against regression (Table 5).**",
        "**Deep Q-learning against Q-learning (Table 6).**",
        "**Run time:**",
    ] {
        assert!(md.contains(needle), "report.md lacks {needle:?}:\n{md}");
    }
    for stem in ["maze", "q_curves", "q_epsilon_bars", "q_heatmap", "dqn_time", "dqn_r2", "dqn_curves"] {
        let png = out.join(format!("{stem}.png"));
        let (w, h) = png_size(&png);
        assert!(w >= 300 && h >= 100, "{stem}.png is {w}x{h}");
        let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{stem}.svg");
        assert!(md.contains(&format!("{stem}.png")), "report.md does not show {stem}.png");
    }
    // Raw results: 36 Q configurations x 3 repeats, 9 networks x 1 seed.
    let lines = |p: &str| std::fs::read_to_string(out.join(p)).unwrap().lines().count();
    assert_eq!(lines("q/runs.jsonl"), 108);
    assert_eq!(lines("dqn/runs.jsonl"), 9);
    assert_eq!(lines("tables3_4.csv"), 1 + 36);
    assert_eq!(lines("table5.csv"), 1 + 9);
    assert_eq!(lines("table5_supervised.csv"), 1 + 9);
    assert_eq!(lines("table2.csv"), 1 + 4);
    assert!(out.join("q/summary.csv").exists() && out.join("dqn/summary.md").exists());
    // Running it again trains nothing and writes the same tables.
    let before = std::fs::read_to_string(out.join("tables3_4.csv")).unwrap();
    let (code, text) =
        mazerl(&["paper", "--quick", "--repeats", "3", "--dqn-iterations", "20", "--out", dir]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("0 trained now, 108 found done"), "{text}");
    assert_eq!(std::fs::read_to_string(out.join("tables3_4.csv")).unwrap(), before);
    // Another configuration into the same folder is refused, naming the way out.
    let (code, text) =
        mazerl(&["paper", "--quick", "--repeats", "4", "--dqn-iterations", "20", "--out", dir]);
    assert_ne!(code, 0);
    assert!(text.contains("another spec") && text.contains("another --out"), "{text}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn paper_rejects_nonsense_counts() {
    for (flag, value) in [("--repeats", "0"), ("--dqn-seeds", "0"), ("--dqn-iterations", "0")] {
        let (code, text) = mazerl(&["paper", "--quick", flag, value, "--out", tmp("bad").to_str().unwrap()]);
        assert_ne!(code, 0, "{text}");
        assert!(text.contains(flag) && text.contains("at least 1"), "{text}");
    }
}
