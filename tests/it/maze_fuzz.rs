//! Robustness: random bytes and random near-mazes never panic the reader; random valid grids
//! round-trip through both writers; the generator is valid and deterministic across sizes/seeds.

use mazerl::maze::{Cell, GenOptions, Maze, MazeErrorKind, ParseOptions};
use mazerl::rng::Stream;

fn parse_any(text: &str) {
    for allow in [false, true] {
        if let Err(e) = Maze::parse(text, &ParseOptions { allow_unreachable: allow, file: Some("f".into()) })
        {
            // Every parse error of text carries a location, and displays it.
            assert!(e.line.is_some() && e.column.is_some(), "{e:?} for {text:?}");
            assert!(e.to_string().starts_with("f:"), "{e}");
        }
    }
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = Stream::new(1, 0);
    for len in 0..2000usize {
        let bytes: Vec<u8> = (0..len % 300).map(|_| rng.next_u32() as u8).collect();
        parse_any(&String::from_utf8_lossy(&bytes));
    }
}

#[test]
fn random_near_mazes_never_panic() {
    let alphabet: Vec<char> = "0123 ,;\t\n\r[]%=m#.SG \n\n0123#é\u{feff}4".chars().collect();
    let mut rng = Stream::new(2, 0);
    for n in 0..20_000usize {
        let len = 1 + n % 60;
        let text: String = (0..len).map(|_| alphabet[rng.below(alphabet.len() as u32) as usize]).collect();
        parse_any(&text);
    }
    for text in [
        "[", "]", "[[", "=", "maze", "maze =", "maze = [", "%", "\u{feff}", "\r", "\n\n\n", "S", "G", "SG",
        "2 3",
    ] {
        parse_any(text);
    }
}

#[test]
fn huge_single_line_is_an_error_not_a_hang() {
    let text = "1".repeat(1 << 20);
    let e = Maze::parse(&text, &ParseOptions::default()).unwrap_err();
    assert!(matches!(e.kind, MazeErrorKind::TooLarge { .. }));
    let text = "#".repeat(1 << 20);
    assert!(Maze::parse(&text, &ParseOptions::default()).is_err());
}

fn random_maze(rng: &mut Stream) -> Maze {
    let (w, h) = (1 + rng.below(12) as usize, 1 + rng.below(12) as usize);
    let n = w * h;
    let mut cells: Vec<Cell> =
        (0..n).map(|_| if rng.below(3) == 0 { Cell::Wall } else { Cell::Open }).collect();
    for _ in 0..rng.below(3) {
        cells[rng.below(n as u32) as usize] = Cell::Goal;
    }
    let start = rng.below(n as u32) as usize;
    cells[start] = Cell::Start;
    let goal = (start + 1 + rng.below(n as u32) as usize) % n;
    if goal != start {
        cells[goal] = Cell::Goal;
    }
    match Maze::new(w, h, cells.clone()) {
        Ok(m) => m,
        // A 1x1 grid has no room for a goal next to the start; use a 1x2.
        Err(_) => Maze::new(2, 1, vec![Cell::Start, Cell::Goal]).unwrap(),
    }
}

#[test]
fn random_grids_round_trip() {
    let mut rng = Stream::new(3, 0);
    let opts = ParseOptions { allow_unreachable: true, file: None };
    for _ in 0..3000 {
        let m = random_maze(&mut rng);
        assert_eq!(Maze::parse(&m.to_digits(), &opts).as_ref(), Ok(&m), "{}", m.to_digits());
        assert_eq!(Maze::parse(&m.to_ascii(), &opts).as_ref(), Ok(&m), "{}", m.to_ascii());
        let x = m.metrics();
        assert_eq!(x.walls + x.passable, m.len());
        assert!(x.reachable_cells >= 1 && x.reachable_cells <= x.passable);
        assert_eq!(x.shortest_path.is_some(), m.shortest_path_cells().is_some());
        if let (Some(d), Some(p)) = (x.shortest_path, m.shortest_path_cells()) {
            assert_eq!(p.len(), d as usize + 1);
            assert!(p
                .windows(2)
                .all(|w| mazerl::maze::Action::ALL.iter().any(|&a| m.neighbor(w[0], a) == Some(w[1]))));
        }
        // Strict parsing fails exactly when some goal is unreachable.
        let strict = Maze::parse(&m.to_digits(), &ParseOptions::default());
        let reach = m.distances_from(m.start());
        assert_eq!(strict.is_ok(), m.goals().iter().all(|&g| reach[g].is_some()));
    }
}

#[test]
fn generator_is_valid_and_deterministic() {
    for seed in 0..40u32 {
        let (w, h) = (5 + 2 * (seed as usize % 7), 3 + 2 * (seed as usize % 5));
        let mut o = GenOptions::new(w, h, seed);
        let perfect = Maze::generate(&o).unwrap();
        let x = perfect.metrics();
        // A perfect maze is a tree: passable - 1 adjacent pairs, everything reachable.
        assert_eq!((x.branching_factor * x.passable as f64).round() as usize, 2 * (x.passable - 1));
        assert_eq!(x.reachable_cells, x.passable);
        assert_eq!(Maze::generate(&o).unwrap(), perfect);

        o.braid = Some(0.5);
        o.path_length = Some(3);
        let braided = Maze::generate(&o).unwrap();
        let far = braided.distances_from(braided.start()).into_iter().flatten().max().unwrap();
        assert_eq!(braided.metrics().shortest_path, Some(far.min(3)), "clamped to the farthest cell");
        assert_eq!(Maze::generate(&o).unwrap(), braided);

        let mut d = GenOptions::new(w, h, seed);
        d.wall_density = Some(0.5);
        if let Ok(m) = Maze::generate(&d) {
            let target = (0.5 * m.len() as f64).round() as usize;
            assert_eq!(m.metrics().walls, target);
        }
        d.branching = Some(2.4);
        if let Ok(m) = Maze::generate(&d) {
            assert_eq!(m.metrics().reachable_cells, m.metrics().passable);
        }
        let mut b = GenOptions::new(w, h, seed);
        b.branching = Some(2.2);
        if let Ok(m) = Maze::generate(&b) {
            assert!(m.metrics().branching_factor >= 2.2);
        }
    }
}

#[test]
fn generator_handles_a_large_maze() {
    let mut o = GenOptions::new(1001, 1001, 7);
    o.wall_density = Some(0.42);
    o.branching = Some(2.5);
    let x = Maze::generate(&o).unwrap().metrics();
    assert_eq!(x.walls, 420_840);
    assert!((x.branching_factor - 2.5).abs() < 1e-3, "{x:?}");
}

#[test]
fn generator_rejects_bad_options() {
    let cases: Vec<(GenOptions, &str)> = vec![
        (GenOptions::new(4, 5, 0), "invalid width"),
        (GenOptions::new(5, 1, 0), "invalid height"),
        (GenOptions::new(3, 3, 0), "3x3"),
        (GenOptions { wall_density: Some(1.5), ..GenOptions::new(5, 5, 0) }, "invalid wall_density"),
        (GenOptions { wall_density: Some(0.9), ..GenOptions::new(21, 21, 0) }, "only opens walls"),
        (GenOptions { wall_density: Some(0.1), ..GenOptions::new(21, 21, 0) }, "border"),
        (GenOptions { braid: Some(-0.1), ..GenOptions::new(5, 5, 0) }, "invalid braid"),
        (GenOptions { branching: Some(f64::NAN), ..GenOptions::new(5, 5, 0) }, "invalid branching"),
        (GenOptions { branching: Some(3.99), ..GenOptions::new(7, 7, 0) }, "out of reach"),
        (GenOptions { path_length: Some(0), ..GenOptions::new(5, 5, 0) }, "invalid path_length"),
        (GenOptions::new(8191, 8191, 0), "too large"),
    ];
    for (o, needle) in cases {
        let e = Maze::generate(&o).unwrap_err().to_string();
        assert!(e.contains(needle), "{o:?}: {e}");
    }
}
