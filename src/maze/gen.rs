//! The seeded maze generator ([`Maze::generate`]): a perfect maze by recursive backtracking, then
//! walls opened until a target wall density and/or branching factor, then start and goal.
//!
//! 1. **Perfect maze.** Cells at odd `(row, col)` form a lattice; an iterative (explicit-stack)
//!    recursive backtracker carves a spanning tree through it, starting at `(1, 1)` and taking the
//!    unvisited lattice neighbours (up, down, left, right) by `below(count)`. The result has
//!    exactly one path between any two passable cells; every border cell stays a wall.
//! 2. **Braid** (`braid = p`): each dead end of the lattice, visited in shuffled order, is opened
//!    with probability `p` into a neighbour, preferring a neighbour that is also a dead end.
//! 3. **Open walls** to reach `wall_density` and/or `branching`. The candidates are the interior
//!    walls next to a passable cell; those next to a dead end go first. With both targets the
//!    number of walls to open is fixed, and each opening is steered: opening a wall with `g`
//!    passable neighbours adds one cell and `g` adjacent pairs, so the generator picks the `g`
//!    that spreads the adjacent pairs still needed evenly over the openings left (rooms appear
//!    where `g = 3, 4`). With `branching` alone it opens walls that raise the mean degree until it
//!    reaches the target.
//! 4. **Start and goal.** The start is `(1, 1)`. The goal is a cell at BFS distance `path_length`
//!    from the start, or the largest distance there is when `path_length` is larger (or not
//!    given); among several such cells, the last in row-major order (nearest the bottom right).
//!
//! Every random draw is an integer from [`Stream`] keyed by `(seed, 0)`; float options become
//! integer counts once (`round(density * cells)` walls, `round(branching * passable / 2)` pairs), so
//! a seed gives the same maze on every platform.
//!
//! A **pool** ([`Maze::generate_pool`]) is `count` mazes of one size and one set of targets; maze `j`
//! of the pool with seed `s` is generated with the seed [`pool_seed`]`(s, j)` (a hash, so the pools
//! of seeds `s` and `s + 1` share no seeds: another pool seed gives held-out mazes).

use rayon::prelude::*;

use super::{Action, Cell, Maze, MazeError, MazeErrorKind, MAX_CELLS, MAX_SIDE};
use crate::rng::{self, Stream};

/// The generator's RNG stream id (the seed is the user's).
const GEN_STREAM: u32 = 0;

/// Options of [`Maze::generate`]; the fields map one to one onto the flags of `mazerl maze gen`
/// (`--width`, `--height`, `--seed`, `--wall-density`, `--branching`, `--path-length`, `--braid`).
#[derive(Clone, Debug, PartialEq)]
pub struct GenOptions {
    /// Columns; odd, at least 3.
    pub width: usize,
    /// Rows; odd, at least 3.
    pub height: usize,
    /// Seed of the generator's RNG stream: the same options and seed give the same maze.
    pub seed: u32,
    /// Target fraction of wall cells, reached exactly up to rounding to whole cells. It can only
    /// go down from the perfect maze's density (about 0.53 for 61x21), and not below the border.
    pub wall_density: Option<f64>,
    /// Target mean number of passable neighbours of a passable cell (a perfect maze has just under
    /// 2). Best effort when given with `wall_density`: `metrics()` tells what was reached. Alone,
    /// a target at or below the perfect maze's mean is already met and opens nothing.
    pub branching: Option<f64>,
    /// Wanted BFS distance from start to goal; clamped to the largest distance in the maze.
    pub path_length: Option<u32>,
    /// Fraction of dead ends to remove before the density/branching step, in `[0, 1]`.
    pub braid: Option<f64>,
}

impl GenOptions {
    /// A perfect maze of `width x height` for `seed`, with no other targets.
    pub fn new(width: usize, height: usize, seed: u32) -> Self {
        Self { width, height, seed, wall_density: None, branching: None, path_length: None, braid: None }
    }

    /// Errors for options that make no sense, naming the flag.
    pub fn validate(&self) -> Result<(), MazeError> {
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if v < 3 || v % 2 == 0 {
                return Err(MazeError::option(
                    name,
                    format!("{v} must be odd and at least 3 (walls sit on even rows and columns)"),
                ));
            }
        }
        if self.width > MAX_SIDE || self.height > MAX_SIDE || self.width * self.height > MAX_CELLS {
            return Err(MazeError::new(MazeErrorKind::TooLarge { width: self.width, height: self.height }));
        }
        if self.width == 3 && self.height == 3 {
            return Err(MazeError::option("width", "a 3x3 maze has room for one cell; use 5x3 or larger"));
        }
        for (name, v) in [("wall_density", self.wall_density), ("braid", self.braid)] {
            if let Some(v) = v {
                if !(0.0..=1.0).contains(&v) {
                    return Err(MazeError::option(name, format!("{v} must be in [0, 1]")));
                }
            }
        }
        if let Some(b) = self.branching {
            if !(0.0..=4.0).contains(&b) {
                return Err(MazeError::option("branching", format!("{b} must be in [0, 4]")));
            }
        }
        if self.path_length == Some(0) {
            return Err(MazeError::option("path_length", "must be at least 1 (the goal is not the start)"));
        }
        Ok(())
    }
}

/// The grid being carved, with the counts the targets are measured in.
struct Carver {
    w: usize,
    h: usize,
    cells: Vec<Cell>,
    walls: usize,
    /// Unordered pairs of 4-adjacent passable cells (sum of degrees / 2).
    pairs: usize,
}

impl Carver {
    fn passable(&self, r: usize, c: usize, dr: isize, dc: isize) -> Option<usize> {
        let (nr, nc) = (r as isize + dr, c as isize + dc);
        if nr < 0 || nc < 0 || nr as usize >= self.h || nc as usize >= self.w {
            return None;
        }
        let n = nr as usize * self.w + nc as usize;
        self.cells[n].is_passable().then_some(n)
    }

    fn neighbours(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        let (r, c) = (i / self.w, i % self.w);
        Action::ALL.into_iter().filter_map(move |a| {
            let (dr, dc) = a.delta();
            self.passable(r, c, dr, dc)
        })
    }

    fn degree(&self, i: usize) -> usize {
        self.neighbours(i).count()
    }

    fn is_interior(&self, i: usize) -> bool {
        let (r, c) = (i / self.w, i % self.w);
        r > 0 && c > 0 && r + 1 < self.h && c + 1 < self.w
    }

    fn open(&mut self, i: usize) {
        let gain = self.degree(i);
        self.cells[i] = Cell::Open;
        self.walls -= 1;
        self.pairs += gain;
    }

    /// A lattice cell's closed edge walls toward in-grid lattice neighbours: (wall, neighbour).
    fn closed_edges(&self, i: usize) -> Vec<(usize, usize)> {
        let (r, c) = (i / self.w, i % self.w);
        let mut out = Vec::with_capacity(4);
        for a in Action::ALL {
            let (dr, dc) = a.delta();
            let (nr, nc) = (r as isize + 2 * dr, c as isize + 2 * dc);
            if nr < 1 || nc < 1 || nr as usize >= self.h - 1 || nc as usize >= self.w - 1 {
                continue;
            }
            let wall = ((r as isize + dr) as usize) * self.w + (c as isize + dc) as usize;
            if self.cells[wall] == Cell::Wall {
                out.push((wall, nr as usize * self.w + nc as usize));
            }
        }
        out
    }
}

fn carve_perfect(k: &mut Carver, rng: &mut Stream) {
    let w = k.w;
    let mut visited = vec![false; k.cells.len()];
    let first = w + 1;
    visited[first] = true;
    k.open(first);
    let mut stack = vec![first];
    let mut choices = Vec::with_capacity(4);
    while let Some(&at) = stack.last() {
        choices.clear();
        choices.extend(k.closed_edges(at).into_iter().filter(|&(_, n)| !visited[n]));
        if choices.is_empty() {
            stack.pop();
            continue;
        }
        let (wall, next) = choices[rng.below(choices.len() as u32) as usize];
        k.open(wall);
        k.open(next);
        visited[next] = true;
        stack.push(next);
    }
}

fn braid(k: &mut Carver, rng: &mut Stream, p: f64) {
    let threshold = (p * 16_777_216.0).round() as u32;
    let mut dead: Vec<usize> = (0..k.cells.len())
        .filter(|&i| (i / k.w) % 2 == 1 && (i % k.w) % 2 == 1 && k.cells[i].is_passable() && k.degree(i) == 1)
        .collect();
    rng.shuffle(&mut dead);
    for i in dead {
        if k.degree(i) != 1 || rng.below(1 << 24) >= threshold {
            continue;
        }
        let edges = k.closed_edges(i);
        let preferred: Vec<_> = edges.iter().copied().filter(|&(_, n)| k.degree(n) == 1).collect();
        let pool = if preferred.is_empty() { edges } else { preferred };
        if !pool.is_empty() {
            let (wall, _) = pool[rng.below(pool.len() as u32) as usize];
            k.open(wall);
        }
    }
}

/// Interior walls next to a passable cell, bucketed by `gain * 2 + next_to_dead_end`, with O(1)
/// moves between buckets as neighbours open.
struct Candidates {
    buckets: [Vec<usize>; 10],
    /// Per cell: (bucket, position in it), or `NONE`.
    slot: Vec<(u8, u32)>,
}

const NONE: (u8, u32) = (u8::MAX, u32::MAX);

impl Candidates {
    fn new(k: &Carver) -> Self {
        let mut c = Self { buckets: Default::default(), slot: vec![NONE; k.cells.len()] };
        for i in 0..k.cells.len() {
            c.rekey(k, i);
        }
        c
    }

    fn key(k: &Carver, i: usize) -> Option<u8> {
        if k.cells[i] != Cell::Wall || !k.is_interior(i) {
            return None;
        }
        let mut gain = 0u8;
        let mut dead = 0u8;
        for n in k.neighbours(i) {
            gain += 1;
            if k.degree(n) == 1 {
                dead = 1;
            }
        }
        (gain > 0).then_some(gain * 2 + dead)
    }

    fn remove(&mut self, i: usize) {
        let (b, p) = self.slot[i];
        if b == u8::MAX {
            return;
        }
        let bucket = &mut self.buckets[b as usize];
        bucket.swap_remove(p as usize);
        if let Some(&moved) = bucket.get(p as usize) {
            self.slot[moved] = (b, p);
        }
        self.slot[i] = NONE;
    }

    fn rekey(&mut self, k: &Carver, i: usize) {
        let key = Self::key(k, i);
        if key == Some(self.slot[i].0) {
            return;
        }
        self.remove(i);
        if let Some(b) = key {
            self.slot[i] = (b, self.buckets[b as usize].len() as u32);
            self.buckets[b as usize].push(i);
        }
    }

    /// Re-keys every cell within two steps of `i` (gains change next to it, dead-end flags next
    /// to the cells whose degree changed).
    fn touch(&mut self, k: &Carver, i: usize) {
        let (r, c) = ((i / k.w) as isize, (i % k.w) as isize);
        for dr in -2isize..=2 {
            for dc in -2isize..=2 {
                let (nr, nc) = (r + dr, c + dc);
                if dr.abs() + dc.abs() <= 2
                    && nr >= 0
                    && nc >= 0
                    && (nr as usize) < k.h
                    && (nc as usize) < k.w
                {
                    self.rekey(k, nr as usize * k.w + nc as usize);
                }
            }
        }
    }

    /// A random candidate among `gains`, next to a dead end if any such exists.
    fn pick(&self, gains: &[u8], rng: &mut Stream) -> Option<usize> {
        for dead in [1u8, 0] {
            let total: usize = gains.iter().map(|&g| self.buckets[(g * 2 + dead) as usize].len()).sum();
            if total == 0 {
                continue;
            }
            let mut n = rng.below(total as u32) as usize;
            for &g in gains {
                let bucket = &self.buckets[(g * 2 + dead) as usize];
                if n < bucket.len() {
                    return Some(bucket[n]);
                }
                n -= bucket.len();
            }
        }
        None
    }
}

fn open_to_targets(k: &mut Carver, rng: &mut Stream, opts: &GenOptions) -> Result<(), MazeError> {
    let cells = k.cells.len();
    let target_walls = match opts.wall_density {
        Some(d) => {
            let t = (d * cells as f64).round() as usize;
            let border = 2 * (k.w + k.h) - 4;
            if t > k.walls {
                return Err(MazeError::option(
                    "wall_density",
                    format!(
                        "{d} needs {t} walls but the maze starts with {} ({:.4}); the generator only opens walls",
                        k.walls,
                        k.walls as f64 / cells as f64
                    ),
                ));
            }
            if t < border {
                return Err(MazeError::option(
                    "wall_density",
                    format!("{d} is below the border walls alone ({:.4})", border as f64 / cells as f64),
                ));
            }
            Some(t)
        }
        None => None,
    };
    if target_walls.is_none() && opts.branching.is_none() {
        return Ok(());
    }
    let mut cand = Candidates::new(k);
    loop {
        let passable = cells - k.walls;
        let choice = match (target_walls, opts.branching) {
            (Some(t), _) if k.walls <= t => break,
            (Some(t), Some(b)) => {
                let left = (k.walls - t) as i64;
                let target_pairs = (b * (cells - t) as f64 / 2.0).round() as i64;
                let needed = target_pairs - k.pairs as i64;
                // ceil(needed / left), clamped to the gains a wall can have.
                let want = (needed + left - 1).div_euclid(left).clamp(1, 4) as u8;
                let mut order: Vec<u8> = (1..=4).collect();
                order.sort_by_key(|&g| ((g as i16 - want as i16).abs(), g));
                order.iter().find_map(|&g| cand.pick(&[g], rng))
            }
            (Some(_), None) => cand.pick(&[1, 2, 3, 4], rng),
            (None, Some(b)) => {
                if (2 * k.pairs) as f64 >= b * passable as f64 {
                    break;
                }
                // Opening a wall with g passable neighbours raises the mean degree iff g > pairs / passable.
                let raising: Vec<u8> = (1..=4).filter(|&g| g as usize * passable > k.pairs).collect();
                cand.pick(&raising, rng)
            }
            (None, None) => break,
        };
        let Some(i) = choice else {
            let reached = 2.0 * k.pairs as f64 / passable as f64;
            return Err(MazeError::option(
                if opts.branching.is_some() { "branching" } else { "wall_density" },
                format!("target out of reach for {}x{} (stopped at branching {reached:.3})", k.w, k.h),
            ));
        };
        cand.remove(i);
        k.open(i);
        cand.touch(k, i);
    }
    Ok(())
}

impl Maze {
    /// A seeded maze (see the module docs of `maze::gen` for the algorithm and the guarantees).
    pub fn generate(opts: &GenOptions) -> Result<Maze, MazeError> {
        opts.validate()?;
        let (w, h) = (opts.width, opts.height);
        let mut k = Carver { w, h, cells: vec![Cell::Wall; w * h], walls: w * h, pairs: 0 };
        let mut rng = Stream::new(opts.seed, GEN_STREAM);
        carve_perfect(&mut k, &mut rng);
        if let Some(p) = opts.braid {
            braid(&mut k, &mut rng, p);
        }
        open_to_targets(&mut k, &mut rng, opts)?;

        let start = w + 1;
        k.cells[start] = Cell::Start;
        let dist = super::metrics::bfs_grid(&k.cells, w, [start]);
        let far = dist.iter().filter(|&&d| d != u32::MAX).max().copied().unwrap_or(0);
        let want = opts.path_length.map_or(far, |l| l.min(far));
        let goal = dist.iter().rposition(|&d| d == want).filter(|&g| g != start).ok_or_else(|| {
            MazeError::option("path_length", "the maze has no cell apart from the start to put a goal on")
        })?;
        k.cells[goal] = Cell::Goal;
        Maze::new(w, h, k.cells)
    }
}

/// The generator seed of maze `j` of the pool with seed `seed`.
pub fn pool_seed(seed: u32, j: u32) -> u32 {
    rng::hash(seed, j, 0, rng::draw::POOL)
}

/// Most mazes in one pool (maze indices are u32 on the device).
pub const MAX_POOL: usize = 1 << 24;

impl Maze {
    /// `count` mazes of `opts` (its `seed` is the pool's: maze `j` is generated with
    /// [`pool_seed`]`(opts.seed, j)`), generated in parallel. Options no maze can meet are the error
    /// of the first maze that fails, naming it.
    pub fn generate_pool(opts: &GenOptions, count: usize) -> Result<Vec<Maze>, MazeError> {
        if count == 0 || count > MAX_POOL {
            return Err(MazeError::option("pool", format!("{count} mazes: a pool holds 1 to {MAX_POOL}")));
        }
        opts.validate()?;
        (0..count as u32)
            .into_par_iter()
            .map(|j| {
                let o = GenOptions { seed: pool_seed(opts.seed, j), ..opts.clone() };
                Maze::generate(&o).map_err(|e| match e.kind {
                    MazeErrorKind::InvalidOption { name, message } => MazeError::option(
                        name,
                        format!("{message} (maze {j} of the pool, generator seed {})", o.seed),
                    ),
                    _ => e,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pools_are_deterministic_distinct_and_refuse_bad_counts() {
        let o = GenOptions::new(9, 7, 4);
        let a = Maze::generate_pool(&o, 20).unwrap();
        assert_eq!(a, Maze::generate_pool(&o, 20).unwrap());
        assert_eq!(a[3], Maze::generate(&GenOptions { seed: pool_seed(4, 3), ..o.clone() }).unwrap());
        let other = Maze::generate_pool(&GenOptions { seed: 5, ..o.clone() }, 20).unwrap();
        assert!(a.iter().zip(&other).any(|(x, y)| x != y));
        assert!(Maze::generate_pool(&o, 0).is_err());
        let tight = GenOptions { wall_density: Some(0.0), ..o };
        assert!(Maze::generate_pool(&tight, 3).unwrap_err().to_string().contains("of the pool"));
    }

    #[test]
    fn perfect_maze_keeps_border_and_pillars() {
        let m = Maze::generate(&GenOptions::new(21, 11, 3)).unwrap();
        for i in 0..m.len() {
            let (r, c) = m.coords(i);
            let border = r == 0 || c == 0 || r == 10 || c == 20;
            if border || (r % 2 == 0 && c % 2 == 0) {
                assert_eq!(m.cells()[i], Cell::Wall, "({r}, {c})");
            }
            if r % 2 == 1 && c % 2 == 1 {
                assert!(m.cells()[i].is_passable(), "lattice cell ({r}, {c})");
            }
        }
        assert_eq!(m.start(), 22);
    }

    #[test]
    fn candidate_buckets_stay_consistent() {
        let mut k = Carver { w: 15, h: 9, cells: vec![Cell::Wall; 135], walls: 135, pairs: 0 };
        let mut rng = Stream::new(1, GEN_STREAM);
        carve_perfect(&mut k, &mut rng);
        let mut cand = Candidates::new(&k);
        for _ in 0..20 {
            let i = cand.pick(&[1, 2, 3, 4], &mut rng).unwrap();
            cand.remove(i);
            k.open(i);
            cand.touch(&k, i);
            for j in 0..k.cells.len() {
                let (b, p) = cand.slot[j];
                assert_eq!(Candidates::key(&k, j), (b != u8::MAX).then_some(b), "cell {j}");
                if b != u8::MAX {
                    assert_eq!(cand.buckets[b as usize][p as usize], j);
                }
            }
        }
        let degrees: usize =
            (0..k.cells.len()).filter(|&i| k.cells[i].is_passable()).map(|i| k.degree(i)).sum();
        assert_eq!(degrees, 2 * k.pairs);
    }
}
