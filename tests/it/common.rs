//! Shared test helpers: the devices tests run on, the macro that runs one test body on each, and
//! mazes built without the parser.

use std::sync::OnceLock;

use mazerl::kernels::Device;
use mazerl::maze::{Cell, Maze};
use mazerl::rng::Stream;

/// The GPU for GPU tests, shared by every test. `None` (with a printed notice) when no adapter
/// exists, unless `MAZERL_REQUIRE_GPU=1`, where a missing adapter fails the test.
pub fn gpu() -> Option<Device> {
    static DEVICE: OnceLock<Result<Device, String>> = OnceLock::new();
    match DEVICE.get_or_init(|| Device::gpu(true).map_err(|e| e.to_string())) {
        Ok(d) => Some(d.clone()),
        Err(e) => {
            if std::env::var("MAZERL_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("MAZERL_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            eprintln!("SKIPPED (no GPU adapter): {e}");
            None
        }
    }
}

/// Runs one test body on every device, as candle's `test_device!`: `test_device!(name, body)`
/// makes the tests `name::cpu` and `name::gpu` (the latter skips without an adapter, see [`gpu`]).
/// `body` takes `&Device`; parity bodies compare what the device computes with the CPU reference
/// computed another way (other dispatch lengths, chunks or thread counts), so the CPU variant
/// checks that those choices never show.
macro_rules! test_device {
    ($name:ident, $body:ident) => {
        mod $name {
            #[test]
            fn cpu() {
                super::$body(&mazerl::kernels::Device::Cpu);
            }

            #[test]
            fn gpu() {
                if let Some(device) = crate::common::gpu() {
                    super::$body(&device);
                }
            }
        }
    };
}
pub(crate) use test_device;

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

/// The shipped paper maze.
pub fn paper_maze() -> Maze {
    Maze::load(concat!(env!("CARGO_MANIFEST_DIR"), "/mazes/paper-61x21.txt"), &Default::default()).unwrap()
}
