//! Hostile input through the binary, as a user or a careless script meets it (issue 28): Ctrl-C
//! between batches, tampered sweep folders (a deleted or edited `spec.toml`, a deleted manifest, a
//! maze changed under a sweep), outputs into FIFOs, endless inputs, control characters in specs,
//! and messages that must name the real cause.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::sweep::{canonical, line_count, manifest_path, mazerl, p, tiny_spec, tmp};

fn bin() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mazerl"));
    cmd.env("MAZERL_BACKEND", "cpu");
    cmd
}

/// `mazerl args` run in folder `cwd`: exit code and stdout + stderr.
fn mazerl_in(cwd: &Path, args: &[&str]) -> (i32, String) {
    let out = bin().args(args).current_dir(cwd).output().expect("run mazerl");
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code().unwrap_or(-1), text)
}

/// Sends SIGINT (what Ctrl-C sends) to `pid`.
fn sigint(pid: u32) {
    let ok = Command::new("kill").args(["-INT", &pid.to_string()]).status().expect("run kill").success();
    assert!(ok, "kill -INT {pid} failed");
}

/// A sweep of `repeats` short runs (5 episodes on the 5x5 maze): with `--batch 1` each batch
/// ends in one dispatch, so a stop flag read only inside a batch is never seen.
fn short_spec(dir: &Path, repeats: u32) -> PathBuf {
    let text = format!(
        "algorithm = \"q\"\nname = \"short\"\nseed = 5\nrepeats = {repeats}\n[fixed]\nmaze = \"{}\"\n\
         episodes = 5\nmax_steps = 50\n",
        manifest_path("mazes/tiny-5x5.txt")
    );
    let path = dir.join("short.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Case 3: SIGINT between batches ends the sweep after the batch in flight, keeps every finished
/// batch, exits 130, and a resume completes it to the uninterrupted result.
#[test]
fn ctrl_c_between_short_batches_stops_the_sweep_with_130() {
    let dir = tmp("ctrl-c-batches");
    let spec = short_spec(&dir, 2000);
    let (out, reference) = (dir.join("out"), dir.join("ref"));
    let mut child = bin()
        .args(["sweep", "run", p(&spec), "--out", p(&out), "--batch", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while line_count(&out) < 3 {
        assert!(Instant::now() < deadline, "no results after 120 s");
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended before it could be interrupted");
        std::thread::sleep(Duration::from_millis(2));
    }
    sigint(child.id());
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    let status = child.wait().unwrap();
    let kept = line_count(&out);
    assert_eq!(status.code(), Some(130), "SIGINT between batches: {status}, {kept} of 2000 runs: {err}");
    assert!(kept < 2000, "{err}");
    assert!(err.contains(&format!("stopped: {kept} of 2000 runs")), "{err}");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&out), "--resume", "--batch", "1000"]);
    assert_eq!(code, 0, "{text}");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&reference), "--batch", "1000"]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(canonical(&out), canonical(&reference));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case 6: `--resume` rewrites a deleted `spec.toml` copy and refuses one edited so it no longer
/// gives the manifest's hash, naming both files; a comment added to it changes nothing.
#[test]
fn resume_restores_a_deleted_spec_copy_and_refuses_an_edited_one() {
    let dir = tmp("spec-copy");
    let spec = tiny_spec(&dir, 4);
    let out = dir.join("out");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&out), "--batch", "6"]);
    assert_eq!(code, 0, "{text}");
    let copy = out.join("spec.toml");
    let original = std::fs::read_to_string(&spec).unwrap();
    std::fs::remove_file(&copy).unwrap();
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&out), "--resume"]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(std::fs::read_to_string(&copy).ok().as_deref(), Some(original.as_str()), "{text}");
    assert!(text.contains("spec.toml was missing"), "{text}");
    let (code, text) = mazerl(&["sweep", "summary", p(&out)]);
    assert_eq!(code, 0, "{text}");

    std::fs::write(&copy, format!("# a note\n{original}")).unwrap();
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&out), "--resume"]);
    assert_eq!(code, 0, "a comment is not an edit: {text}");

    let edited = original.replace("seed = 4", "seed = 5");
    assert_ne!(edited, original);
    for bad in [edited.as_str(), "not a spec ["] {
        std::fs::write(&copy, bad).unwrap();
        let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&out), "--resume"]);
        assert_eq!(code, 1, "{text}");
        assert!(text.contains(p(&copy)) && text.contains(p(&out.join("manifest.json"))), "{text}");
        assert!(text.contains("edited") && text.lines().count() <= 2, "{text}");
        assert_eq!(std::fs::read_to_string(&copy).unwrap(), bad, "the edited copy was overwritten");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case 8: a maze whose cells changed under a sweep (a relative path resumed from another folder,
/// or the file edited) is named, with where it was read at the start and where now, by `--resume`
/// and by `sweep summary`, not called another spec or an edited one.
#[test]
fn a_changed_maze_is_named_with_where_it_was_read() {
    let dir = tmp("maze-changed");
    let (a, b) = (dir.join("a"), dir.join("b"));
    for (folder, row) in [(&a, "0 2 1 1 0"), (&b, "0 2 1 0 0")] {
        std::fs::create_dir_all(folder.join("rel")).unwrap();
        let maze = format!("0 0 0 0 0\n{row}\n0 1 0 1 0\n0 3 1 1 0\n0 0 0 0 0\n");
        std::fs::write(folder.join("rel/maze.txt"), maze).unwrap();
    }
    let spec = dir.join("rel.toml");
    std::fs::write(
        &spec,
        "algorithm = \"q\"\nrepeats = 2\n[fixed]\nmaze = \"rel/maze.txt\"\nepisodes = 10\nmax_steps = 50\n",
    )
    .unwrap();
    let out = dir.join("out");
    let (code, text) = mazerl_in(&a, &["sweep", "run", p(&spec), "--out", p(&out)]);
    assert_eq!(code, 0, "{text}");
    let (at_a, at_b) = (a.join("rel/maze.txt"), b.join("rel/maze.txt"));

    let (code, text) = mazerl_in(&b, &["sweep", "run", p(&spec), "--out", p(&out), "--resume"]);
    assert_eq!(code, 1, "{text}");
    assert!(!text.contains("another spec"), "{text}");
    assert!(
        text.contains("\"rel/maze.txt\"") && text.contains(p(&at_a)) && text.contains(p(&at_b)),
        "{text}"
    );
    assert!(text.contains(&format!("resolved from the current folder {}", b.display())), "{text}");

    let (code, text) = mazerl_in(&b, &["sweep", "summary", p(&out)]);
    assert_eq!(code, 1, "{text}");
    assert!(!text.contains("edited"), "{text}");
    assert!(text.contains("maze") && text.contains(p(&at_a)) && text.contains(p(&at_b)), "{text}");
    let (code, text) = mazerl_in(&a, &["sweep", "summary", p(&out)]);
    assert_eq!(code, 0, "{text}");

    // The file edited in place: the same folder at both ends.
    std::fs::copy(&at_b, &at_a).unwrap();
    let (code, text) = mazerl_in(&a, &["sweep", "run", p(&spec), "--out", p(&out), "--resume"]);
    assert_eq!(code, 1, "{text}");
    assert!(
        text.contains("other cells") && text.contains(p(&at_a)) && !text.contains("another spec"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case 10: a sweep folder whose manifest was deleted is called that, and its runs.jsonl is kept,
/// by `sweep run` (with or without `--resume`), `sweep summary` and `sweep merge`.
#[test]
fn a_deleted_manifest_is_named_and_runs_jsonl_kept() {
    let dir = tmp("no-manifest");
    let spec = tiny_spec(&dir, 6);
    let out = dir.join("out");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&out), "--batch", "6"]);
    assert_eq!(code, 0, "{text}");
    std::fs::remove_file(out.join("manifest.json")).unwrap();
    let runs = std::fs::read(out.join("runs.jsonl")).unwrap();
    let merged = dir.join("merged");
    for args in [
        vec!["sweep", "run", p(&spec), "--out", p(&out)],
        vec!["sweep", "run", p(&spec), "--out", p(&out), "--resume"],
        vec!["sweep", "summary", p(&out)],
        vec!["sweep", "merge", p(&merged), p(&out)],
    ] {
        let (code, text) = mazerl(&args);
        assert_eq!(code, 1, "{args:?}: {text}");
        assert!(text.contains("manifest.json is missing") && text.contains("is kept"), "{args:?}: {text}");
        assert!(!text.contains("holds no sweep"), "{args:?}: {text}");
        assert_eq!(std::fs::read(out.join("runs.jsonl")).unwrap(), runs, "{args:?} changed runs.jsonl");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `cmd` to its end, or kills it after `secs` seconds: its exit code (`None` when it had to
/// be killed or died by a signal) and its stderr.
fn run_for(mut cmd: Command, secs: u64) -> (Option<i32>, Vec<u8>, String) {
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("run mazerl");
    let (mut out, mut err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let out = std::thread::spawn(move || {
        let mut b = Vec::new();
        let _ = out.read_to_end(&mut b);
        b
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let deadline = Instant::now() + Duration::from_secs(secs);
    let code = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status.code();
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    (code, out.join().unwrap(), err.join().unwrap())
}

fn mazerl_cmd(args: &[&str]) -> Command {
    let mut cmd = bin();
    cmd.args(args);
    cmd
}

/// Runs `args` with every `FIFO` replaced by a FIFO's path, a reader started first that reads it
/// until end of file (as `cat f > got &` does): the exit code (`None`: it hung) and what the
/// reader got.
fn through_fifo(dir: &Path, args: &[&str]) -> (Option<i32>, Vec<u8>, String) {
    through_fifo_at(&dir.join("out.fifo"), args)
}

/// [`through_fifo`] with the FIFO at `fifo` (a file a command writes inside its output folder).
fn through_fifo_at(fifo: &Path, args: &[&str]) -> (Option<i32>, Vec<u8>, String) {
    use std::os::unix::fs::OpenOptionsExt;
    let fifo = fifo.to_path_buf();
    let _ = std::fs::remove_file(&fifo);
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success(), "mkfifo");
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(fifo).unwrap_or_default())
    };
    let args: Vec<&str> = args.iter().map(|a| if *a == "FIFO" { p(&fifo) } else { a }).collect();
    let (code, _, err) = run_for(mazerl_cmd(&args), 30);
    // A reader still waiting (mazerl never opened the FIFO, or hung) is let go: a writer that opens
    // and closes gives it its end of file. Non-blocking, so no reader left means no wait.
    let nonblock = rustix::fs::OFlags::NONBLOCK.bits() as i32;
    let _ = std::fs::OpenOptions::new().write(true).custom_flags(nonblock).open(&fifo);
    (code, reader.join().unwrap(), err)
}

/// Case 1: every file output of every command, into a FIFO whose reader reads until end of file:
/// the reader gets the whole output (what the same command writes into a regular file) and the
/// command exits 0; `--out /dev/stdout` into a pipe too.
#[test]
fn every_output_into_a_fifo_reaches_a_reader_that_reads_until_eof() {
    let dir = tmp("fifo-out");
    let tiny = manifest_path("mazes/tiny-5x5.txt");
    let train_q = ["train", "q", "--maze", &tiny, "--agents", "2", "--episodes", "20"];
    let train_dqn = ["train", "dqn", "--maze", &tiny, "--agents", "2", "--iterations", "10", "--hidden", "5"];
    let cases: Vec<Vec<&str>> = vec![
        vec!["maze", "gen", "--width", "9", "--height", "9", "--seed", "2", "--out", "FIFO"],
        vec!["maze", "show", &tiny, "--png", "FIFO"],
        vec!["maze", "show", &tiny, "--svg", "FIFO"],
        vec!["maze", "solve", &tiny, "--save-v", "FIFO"],
        [&train_q[..], &["--save-q", "FIFO"]].concat(),
        [&train_dqn[..], &["--save-q", "FIFO"]].concat(),
        [&train_dqn[..], &["--save-weights", "FIFO"]].concat(),
    ];
    let mut failed = Vec::new();
    for args in &cases {
        let file = dir.join("regular.out");
        let plain: Vec<&str> = args.iter().map(|a| if *a == "FIFO" { p(&file) } else { a }).collect();
        let (code, _, err) = run_for(mazerl_cmd(&plain), 120);
        assert_eq!(code, Some(0), "{plain:?}: {err}");
        let want = std::fs::read(&file).unwrap();
        assert!(!want.is_empty(), "{plain:?} wrote nothing");
        let (code, got, err) = through_fifo(&dir, args);
        if code != Some(0) || got != want {
            failed.push(format!(
                "{args:?}: exit {code:?} (None: hung 30 s), the reader got {} of {} bytes: {}",
                got.len(),
                want.len(),
                err.trim()
            ));
        }
    }
    let (code, out, err) =
        run_for(mazerl_cmd(&["maze", "gen", "--width", "9", "--height", "9", "--out", "/dev/stdout"]), 30);
    if code != Some(0) || !String::from_utf8_lossy(&out).starts_with("0 0 0") {
        failed.push(format!(
            "--out /dev/stdout into a pipe: exit {code:?}, {} bytes: {}",
            out.len(),
            err.trim()
        ));
    }
    // Files a command writes inside its output folder: a FIFO there is written in place too.
    let train_out = dir.join("train-out");
    std::fs::create_dir_all(&train_out).unwrap();
    let sweep_out = dir.join("sweep-out");
    let (code, text) = mazerl(&["sweep", "run", p(&tiny_spec(&dir, 1)), "--out", p(&sweep_out)]);
    assert_eq!(code, 0, "{text}");
    for (fifo, args, starts) in [
        (train_out.join("summary.json"), [&train_q[..], &["--out", p(&train_out)]].concat(), "{"),
        (sweep_out.join("summary.md"), vec!["sweep", "summary", p(&sweep_out)], "#"),
    ] {
        let (code, got, err) = through_fifo_at(&fifo, &args);
        let text = String::from_utf8_lossy(&got);
        if code != Some(0) || !text.starts_with(starts) || got.len() < 50 {
            failed.push(format!(
                "{args:?} into {}: exit {code:?}, {} bytes: {}",
                fifo.display(),
                got.len(),
                err.trim()
            ));
        }
    }
    assert!(failed.is_empty(), "outputs lost or hung:\n{}", failed.join("\n"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case 2: an endless maze file or spec file (`/dev/zero`) is refused at its size limit in one
/// line naming the file and the limit, in seconds, instead of being read forever.
#[test]
fn endless_inputs_are_refused_at_their_size_limit() {
    let dir = tmp("endless");
    let spec = dir.join("zero-maze.toml");
    std::fs::write(&spec, "algorithm = \"q\"\n[fixed]\nmaze = \"/dev/zero\"\n").unwrap();
    let out = dir.join("out");
    let cases: [(Vec<&str>, &str); 4] = [
        (vec!["maze", "info", "/dev/zero"], "64 MiB"),
        (vec!["train", "q", "--maze", "/dev/zero", "--agents", "1"], "64 MiB"),
        (vec!["sweep", "run", p(&spec), "--out", p(&out)], "64 MiB"),
        (vec!["sweep", "run", "/dev/zero", "--out", p(&out)], "16 MiB"),
    ];
    for (args, limit) in cases {
        let (code, _, err) = run_for(mazerl_cmd(&args), 20);
        assert_eq!(code, Some(1), "{args:?}: exit {code:?} (None: still reading after 20 s): {err}");
        assert!(err.contains("/dev/zero") && err.contains(limit), "{args:?}: {err}");
        assert_eq!(err.trim().lines().filter(|l| l.contains("error")).count(), 1, "{args:?}: {err}");
    }
    assert!(!out.exists(), "a refused spec made its folder");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case 4: `train q --out DIR` stopped by Ctrl-C writes its partial results, marked interrupted,
/// and exits 130 as `sweep run` does.
#[test]
fn an_interrupted_train_exits_130_with_partial_results() {
    use std::io::BufRead;
    let dir = tmp("train-ctrl-c");
    let out = dir.join("out");
    let mut child = bin()
        .args([
            "train",
            "q",
            "--agents",
            "256",
            "--episodes",
            "1000000",
            "--max-steps",
            "4000",
            "--out",
            p(&out),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    // The device line comes once the Ctrl-C handler is in place.
    while !line.starts_with("backend") {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "train q ended before training");
    }
    std::thread::sleep(Duration::from_millis(300));
    sigint(child.id());
    let mut rest = String::new();
    err.read_to_string(&mut rest).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{status}: {rest}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary.json"))
            .unwrap();
    assert_eq!(summary["interrupted"], true, "{summary}");
    assert!(out.join("agents.csv").exists() && out.join("curves.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A Q-learning spec in `dir` named `file`: `body` after the algorithm line, on the 5x5 maze
/// unless `body` names one.
fn spec_file(dir: &Path, file: &str, body: &str) -> PathBuf {
    let maze = if body.contains("maze =") {
        String::new()
    } else {
        format!("maze = \"{}\"\n", manifest_path("mazes/tiny-5x5.txt"))
    };
    let text = format!("algorithm = \"q\"\n{body}\n").replacen("[fixed]\n", &format!("[fixed]\n{maze}"), 1);
    let text = if text.contains("[fixed]") { text } else { format!("{text}[fixed]\n{maze}") };
    let path = dir.join(file);
    std::fs::write(&path, text).unwrap();
    path
}

/// Case 5: control characters from a spec (a name, a key, a value) never reach the terminal or a
/// file raw: the spec is refused, naming where, with the character escaped; a spec file whose
/// name holds one runs, shown escaped, and its summary.md holds none.
#[test]
fn control_characters_from_a_spec_are_refused_or_escaped() {
    let dir = tmp("control-chars");
    let raw = |s: &str| s.chars().any(|c| c.is_control() && c != '\n');
    let cases = [
        ("name", "name = \"evil\\u001b[2J\\r\"\n[fixed]\nepisodes = 5"),
        ("fixed.alpha\\u{1b}[31m", "[fixed]\n\"alpha\\u001b[31m\" = 0.5"),
        ("fixed.maze", "[fixed]\nmaze = \"x\\u0000\\u001b]0;title\\u0007\""),
        ("grid.a\\nb", "[grid]\nalpha = { start = 0.1, stop = 0.2, count = 2 }\n\"a\\nb\" = [1]"),
    ];
    for (i, (at, body)) in cases.iter().enumerate() {
        let spec = spec_file(&dir, &format!("c{i}.toml"), body);
        let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&dir.join(format!("out{i}")))]);
        assert_eq!(code, 1, "{body}: {text}");
        assert!(!raw(&text), "{body}: a control character reached the terminal: {text:?}");
        assert!(text.contains("control character") && text.contains(at), "{body}: {text}");
    }
    // Free text may span lines.
    let ok = spec_file(
        &dir,
        "desc.toml",
        "description = \"\"\"two\nlines\"\"\"\nrepeats = 2\n[fixed]\nepisodes = 5",
    );
    let (code, text) = mazerl(&["sweep", "run", p(&ok), "--out", p(&dir.join("desc"))]);
    assert_eq!(code, 0, "{text}");
    // A spec file named with an escape sequence and no `name`: shown escaped everywhere.
    let sub = dir.join("named");
    std::fs::create_dir_all(&sub).unwrap();
    let spec = spec_file(&sub, "evil\u{1b}[2J.toml", "repeats = 2\n[fixed]\nepisodes = 5");
    let out = dir.join("named-out");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&out)]);
    assert_eq!(code, 0, "{text:?}");
    assert!(!raw(&text), "{text:?}");
    let (code, text) = mazerl(&["sweep", "summary", p(&out)]);
    assert_eq!(code, 0, "{text:?}");
    assert!(!raw(&text), "{text:?}");
    for f in ["summary.md", "summary.csv", "manifest.json"] {
        let written = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(!written.chars().any(|c| c.is_control() && c != '\n' && c != '\r'), "{f}: {written:?}");
    }
    // An argument with one, in an error message.
    let (code, text) = mazerl(&["maze", "info", "no\u{1b}[2Jsuch.txt"]);
    assert_eq!(code, 1, "{text:?}");
    assert!(!raw(&text) && text.contains("\\u{1b}"), "{text:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case 7: a range of one value with two different ends is refused, naming `count` and both
/// ends; with equal ends it is that value.
#[test]
fn a_one_value_range_needs_equal_ends() {
    let dir = tmp("count-1");
    let bad = spec_file(
        &dir,
        "bad.toml",
        "[fixed]\nepisodes = 5\n[grid]\nalpha = { start = 0.5, stop = 0.7, count = 1 }",
    );
    let (code, text) = mazerl(&["sweep", "run", p(&bad), "--out", p(&dir.join("bad"))]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("grid.alpha.count") && text.contains("0.5") && text.contains("0.7"), "{text}");
    let good = spec_file(
        &dir,
        "good.toml",
        "[fixed]\nepisodes = 5\n[grid]\nalpha = { start = 0.5, stop = 0.5, count = 1 }",
    );
    let out = dir.join("good");
    let (code, text) = mazerl(&["sweep", "run", p(&good), "--out", p(&out)]);
    assert_eq!(code, 0, "{text}");
    let line: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(out.join("configs.jsonl")).unwrap().lines().next().unwrap(),
    )
    .unwrap();
    assert_eq!(line["settings"]["alpha"].as_f64(), Some(0.5), "{line}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case 9: a bad `MAZERL_BACKEND` is named as the variable, `--backend` as the flag.
#[test]
fn a_bad_mazerl_backend_names_the_variable() {
    let dir = tmp("backend-env");
    let spec = tiny_spec(&dir, 3);
    let tiny = manifest_path("mazes/tiny-5x5.txt");
    for args in [
        vec!["train", "q", "--maze", &tiny, "--agents", "1", "--episodes", "1"],
        vec!["sweep", "run", p(&spec), "--out", p(&dir.join("out"))],
        vec!["env", "run", "--maze", &tiny, "--envs", "1", "--steps", "1"],
    ] {
        let out = bin().args(&args).env("MAZERL_BACKEND", "bogus").output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("MAZERL_BACKEND") && err.contains("bogus") && !err.contains("--backend"),
            "{args:?}: {err}"
        );
        let mut flag = args.clone();
        flag.extend(["--backend", "bogus"]);
        let out = bin().args(&flag).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("invalid --backend") && !err.contains("MAZERL_BACKEND"), "{flag:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case 11: an output path that exists but cannot be written the way mazerl writes (a file in
/// /proc) is reported with the real cause, before any work.
#[test]
fn an_unwritable_existing_output_names_the_real_cause() {
    let tiny = manifest_path("mazes/tiny-5x5.txt");
    for args in [
        vec!["maze", "gen", "--width", "5", "--height", "5", "--out", "/proc/self/mem"],
        vec!["train", "q", "--maze", &tiny, "--agents", "1", "--episodes", "1", "--save-q", "/proc/self/mem"],
    ] {
        let (code, text) = mazerl(&args);
        assert_eq!(code, 1, "{args:?}: {text}");
        assert!(
            text.contains("/proc/self/mem") && text.contains("cannot create a file in /proc/"),
            "{args:?}: {text}"
        );
        assert!(!text.contains("wall density") && !text.contains("agent-steps"), "work ran first: {text}");
    }
}

/// Case 12: NaN and infinity in a spec are called not finite (not "null", and never "off"), and
/// a whole-number setting's range with a fractional step says the step must be whole.
#[test]
fn non_finite_and_fractional_spec_numbers_are_named() {
    let dir = tmp("numbers");
    let cases = [
        ("[fixed]\nalpha = nan", "alpha", "`nan` is not a finite number"),
        ("[fixed]\nalpha = inf", "alpha", "`inf` is not a finite number"),
        ("[fixed]\nadaptive_alpha = nan", "adaptive_alpha", "`nan` is not a finite number"),
        ("[grid]\nalpha = [0.5, -inf]", "alpha", "`-inf` is not a finite number"),
        (
            "[grid]\nepisodes = { start = 10, stop = 20, step = 2.5 }",
            "grid.episodes.step",
            "2.5 is not a whole number",
        ),
        ("[grid]\nepisodes = { start = 10, stop = 20, count = 4 }", "grid.episodes.count", "not whole"),
    ];
    for (i, (body, at, says)) in cases.iter().enumerate() {
        let spec = spec_file(&dir, &format!("n{i}.toml"), body);
        let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&dir.join(format!("out{i}")))]);
        assert_eq!(code, 1, "{body}: {text}");
        assert!(text.contains(at) && text.contains(says), "{body}: {text}");
        assert!(!text.contains("null") && !text.contains("got float"), "{body}: {text}");
    }
    // Whole values written as floats are whole.
    let spec = spec_file(&dir, "whole.toml", "[grid]\nepisodes = { start = 10.0, stop = 20.0, step = 5.0 }");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&dir.join("whole"))]);
    assert_eq!(code, 0, "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case 13: `maze = ""` names the key and says it is empty (the command line's `--maze ""` is
/// refused by the argument parser already).
#[test]
fn an_empty_maze_path_is_named() {
    let dir = tmp("empty-maze");
    let spec = spec_file(&dir, "empty.toml", "[fixed]\nmaze = \"\"");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&dir.join("out"))]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("invalid maze: is empty"), "{text}");
    let spec = spec_file(&dir, "grid.toml", "[grid]\nmaze = [\"\"]");
    let (code, text) = mazerl(&["sweep", "run", p(&spec), "--out", p(&dir.join("out"))]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("invalid maze: is empty") && !text.contains("No such file"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case 14: shard values that are k/n but out of range say which part and why; `-1/2` after a
/// space is a value, not a flag; a Slurm index past 32 bits is called too large.
#[test]
fn shard_values_out_of_range_say_which_part() {
    let dir = tmp("shards-range");
    let spec = tiny_spec(&dir, 2);
    let out = dir.join("out");
    let cases: [(&[&str], &str); 5] = [
        (&["--shard", "0/4294967296"], "the count n `4294967296` is too large"),
        (&["--shard=-1/3"], "the index k `-1` is negative"),
        (&["--shard", "1/999999999999"], "the count n `999999999999` is too large"),
        (&["--shard", "-1/2"], "the index k `-1` is negative"),
        (&["--shard", "5/4"], "shard 5 of 4"),
    ];
    for (extra, says) in cases {
        let mut args = vec!["sweep", "run", p(&spec), "--out", p(&out)];
        args.extend(extra);
        let (code, text) = mazerl(&args);
        assert_eq!(code, 1, "{extra:?}: {text}");
        assert!(text.contains(says) && !text.contains("neither k/n"), "{extra:?}: {text}");
    }
    let (code, text) = super::sweep::mazerl_env(
        &["sweep", "run", p(&spec), "--out", p(&out), "--shard", "auto"],
        &[("SLURM_ARRAY_TASK_ID", "1180591620717411303424"), ("SLURM_ARRAY_TASK_COUNT", "4")],
    );
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("SLURM_ARRAY_TASK_ID") && text.contains("is too large"), "{text}");
    assert!(!out.exists(), "a refused shard made the folder");
    let _ = std::fs::remove_dir_all(&dir);
}
