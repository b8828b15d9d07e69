//! Shared test helpers: a GPU context that may be absent, and mazes built without the parser.
#![allow(dead_code)]

use std::sync::{Arc, OnceLock};

use mazerl::gpu::GpuContext;
use mazerl::maze::{Cell, Maze};
use mazerl::rng::Stream;

/// The GPU for GPU tests, shared by the tests of one binary. `None` (with a printed notice) when
/// no adapter exists, unless `MAZERL_REQUIRE_GPU=1`, where a missing adapter fails the test.
pub fn gpu() -> Option<Arc<GpuContext>> {
    static CTX: OnceLock<Result<Arc<GpuContext>, String>> = OnceLock::new();
    let ctx = CTX.get_or_init(|| GpuContext::new(true).map(Arc::new).map_err(|e| e.to_string()));
    match ctx {
        Ok(ctx) => Some(ctx.clone()),
        Err(e) => {
            if std::env::var("MAZERL_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("MAZERL_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            eprintln!("SKIPPED (no GPU adapter): {e}");
            None
        }
    }
}

/// A maze from ASCII rows: `#` wall, `.` open, `S` start, `G` goal.
pub fn ascii(rows: &[&str]) -> Maze {
    let width = rows[0].len();
    let cells = rows
        .iter()
        .flat_map(|r| {
            assert_eq!(r.len(), width, "ragged test maze");
            r.chars().map(|c| match c {
                '#' => Cell::Wall,
                '.' => Cell::Open,
                'S' => Cell::Start,
                'G' => Cell::Goal,
                other => panic!("bad test maze char {other:?}"),
            })
        })
        .collect();
    Maze::new(width, rows.len(), cells).expect("valid test maze")
}

/// A random `width x height` maze (walls with probability ~`walls`), start top-left, goal
/// bottom-right; reachability not guaranteed (steppers don't need it).
pub fn random_maze(width: usize, height: usize, walls: f32, seed: u32) -> Maze {
    let mut rng = Stream::new(seed, 99);
    let mut cells: Vec<Cell> =
        (0..width * height).map(|_| if rng.unit_f32() < walls { Cell::Wall } else { Cell::Open }).collect();
    cells[0] = Cell::Start;
    cells[width * height - 1] = Cell::Goal;
    Maze::new(width, height, cells).expect("valid random maze")
}
