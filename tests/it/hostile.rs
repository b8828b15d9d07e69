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
