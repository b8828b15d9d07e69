//! The shipped mazes: the paper maze matches Table 2, and every generated file is reproduced byte
//! for byte by the `mazerl maze gen` command that `mazes/README.md` documents for it.

use std::path::{Path, PathBuf};

use mazerl::maze::{GenOptions, Maze, ParseOptions};

fn mazes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("mazes")
}

fn load(name: &str) -> Maze {
    Maze::load(mazes_dir().join(name), &ParseOptions::default()).unwrap()
}

#[test]
fn paper_maze_matches_table_2() {
    let m = load("paper-61x21.txt");
    let x = m.metrics();
    assert_eq!((x.width, x.height), (61, 21));
    assert!((x.wall_density - 0.42).abs() <= 0.01, "{x:?}");
    assert!((x.open_ratio - 0.58).abs() <= 0.01, "{x:?}");
    assert!((x.branching_factor - 2.5).abs() <= 0.1, "{x:?}");
    assert_eq!(x.shortest_path, Some(93), "{x:?}");
    assert_eq!(x.reachable_cells, x.passable);
}

#[test]
fn tiny_maze() {
    let x = load("tiny-5x5.txt").metrics();
    assert_eq!((x.width, x.height, x.shortest_path, x.walls), (5, 5, Some(6), 18));
}

/// The `mazerl maze gen` commands of the README: (options, output file).
fn documented_commands() -> Vec<(GenOptions, String)> {
    let readme = std::fs::read_to_string(mazes_dir().join("README.md")).unwrap();
    let mut out = Vec::new();
    for line in readme.lines().filter(|l| l.trim_start().starts_with("mazerl maze gen ")) {
        let words: Vec<&str> = line.split_whitespace().skip(3).collect();
        let mut opts = GenOptions::new(0, 0, 0);
        let mut file = String::new();
        for pair in words.chunks(2) {
            let [flag, value] = pair else { panic!("odd flag list in {line:?}") };
            match *flag {
                "--width" => opts.width = value.parse().unwrap(),
                "--height" => opts.height = value.parse().unwrap(),
                "--seed" => opts.seed = value.parse().unwrap(),
                "--wall-density" => opts.wall_density = Some(value.parse().unwrap()),
                "--branching" => opts.branching = Some(value.parse().unwrap()),
                "--path-length" => opts.path_length = Some(value.parse().unwrap()),
                "--braid" => opts.braid = Some(value.parse().unwrap()),
                "--out" => file = value.trim_start_matches("mazes/").to_string(),
                other => panic!("unknown flag {other} in {line:?}"),
            }
        }
        out.push((opts, file));
    }
    out
}

#[test]
fn documented_commands_regenerate_every_file() {
    let commands = documented_commands();
    let files: Vec<&str> = commands.iter().map(|(_, f)| f.as_str()).collect();
    assert_eq!(files, ["paper-61x21.txt", "121x41.txt", "241x81.txt", "1001x1001.txt"]);
    for (opts, file) in &commands {
        let shipped = std::fs::read_to_string(mazes_dir().join(file)).unwrap();
        let made = Maze::generate(opts).unwrap().to_digits();
        assert!(made == shipped, "{file} differs from `mazerl maze gen` with {opts:?}");
    }
}

#[test]
fn shipped_files_parse_and_are_canonical() {
    for entry in std::fs::read_dir(mazes_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "txt") {
            let m = Maze::load(&path, &ParseOptions::default()).unwrap();
            let text = std::fs::read_to_string(&path).unwrap();
            assert_eq!(m.to_digits(), text, "{} is not in canonical form", path.display());
        }
    }
}

#[test]
fn scaling_mazes_keep_the_paper_density() {
    for name in ["121x41.txt", "241x81.txt", "1001x1001.txt"] {
        let x = load(name).metrics();
        assert!((x.wall_density - 0.42).abs() <= 0.001, "{name}: {x:?}");
        assert!((x.branching_factor - 2.5).abs() <= 0.01, "{name}: {x:?}");
        assert_eq!(x.reachable_cells, x.passable, "{name}");
    }
}
