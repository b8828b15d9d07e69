//! Observations of a batch's environments, computed on the host from their mazes and cells: what a
//! Python agent (or any front end) sees of an environment. Five kinds ([`ObsKind`]):
//!
//! - `coords`: normalised (row, column), `[r / (H - 1), c / (W - 1)]`, float32 — the DQN's
//!   `coords` encoding;
//! - `onehot`: one float32 per cell of the largest maze, 1 at the agent's cell (row-major index in
//!   its own maze) — the DQN's `onehot` encoding;
//! - `sensors`: 8 float32s, walls in the 4 neighbour cells (up, down, left, right; 1 = wall),
//!   normalised position, normalised offset to the nearest goal — the DQN's `sensors` encoding;
//! - `grid`: `H x W x 3` uint8 for the largest maze's `H x W`, channels walls, agent, goal (1 =
//!   present), as MiniGrid's fully observable view and jumanji's `walls` field; cells outside a
//!   smaller maze read as walls.
//! - `view`: the `k x k` cells around the agent (`k` odd), `k x k x 2` uint8, channels walls and
//!   goal, cells outside the maze read as walls ([`ViewTable`]): MiniGrid's partial view without a
//!   facing direction. It does not depend on the maze's size, so one network sees every maze of a
//!   pool the same way.
//!
//! `coords` and `sensors` are rows of [`super::encoding::feature_table`] (the one definition the DQN's
//! kernels read too), so an agent brought from Python sees exactly what mazerl's DQN sees. On
//! several mazes (a pool) `coords` is computed by [`CoordsScale`], which the table's rows come
//! from too, instead of read from a table of every maze's cells.

use rayon::prelude::*;

use super::encoding::{check_view_size, feature_table, CoordsScale, Encoding, ViewTable};
use crate::error::{Error, Result};
use crate::maze::{Cell, Maze};

/// What an observation holds (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ObsKind {
    /// Normalised (row, column).
    #[default]
    Coords,
    /// One-hot cell.
    OneHot,
    /// Walls around, position, offset to the nearest goal.
    Sensors,
    /// `H x W x 3` walls, agent, goal.
    Grid,
    /// `k x k x 2` walls and goal around the agent (`k` odd).
    View(u32),
}

impl ObsKind {
    /// The kind a name gives: `coords`, `onehot` (or `one-hot`), `sensors`, `grid`, `view` (of
    /// side 7; [`Self::with_view_size`] sets another).
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "coords" => Ok(Self::Coords),
            "onehot" | "one-hot" => Ok(Self::OneHot),
            "sensors" => Ok(Self::Sensors),
            "grid" => Ok(Self::Grid),
            "view" => Ok(Self::View(7)),
            other => Err(Error::setting(
                "obs",
                format!("'{other}' is not one of coords, onehot, sensors, grid, view"),
            )),
        }
    }

    /// A `view` of side `k` (odd, 3 to 63); for any other kind, an error unless `k` is `None`.
    pub fn with_view_size(self, k: Option<u32>) -> Result<Self> {
        match (self, k) {
            (Self::View(_), Some(k)) => Ok(Self::View(check_view_size(k)?)),
            (_, None) => Ok(self),
            (other, Some(_)) => Err(Error::setting(
                "view_size",
                format!("applies to obs=\"view\" only, not to \"{}\"", other.name()),
            )),
        }
    }

    /// The kind's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Coords => "coords",
            Self::OneHot => "onehot",
            Self::Sensors => "sensors",
            Self::Grid => "grid",
            Self::View(_) => "view",
        }
    }
}

/// A buffer of observations, `n * Observer::len()` elements: float32 for every kind but `grid` and
/// `view`, which are uint8.
#[derive(Debug)]
pub enum ObsBuf<'a> {
    /// `coords`, `onehot`, `sensors`.
    F32(&'a mut [f32]),
    /// `grid`, `view`.
    U8(&'a mut [u8]),
}

/// Observations that are rows of a feature table of `L` floats per cell, `cells` cells per maze:
/// `out[i] = feat[env_maze[i] * cells + pos[i]]`, one pass of row copies (a Python step's hot loop).
fn rows<const L: usize>(out: &mut [f32], feat: &[f32], cells: usize, env_maze: &[u32], pos: &[u32]) {
    let out: &mut [[f32; L]] = bytemuck::cast_slice_mut(out);
    let feat: &[[f32; L]] = bytemuck::cast_slice(feat);
    if feat.len() == cells {
        // One maze: every environment's (maze 0, the only one there is).
        for (x, &cell) in out.iter_mut().zip(pos) {
            *x = feat[cell as usize];
        }
        return;
    }
    for ((x, &m), &cell) in out.iter_mut().zip(env_maze).zip(pos) {
        *x = feat[m as usize * cells + cell as usize];
    }
}

/// `coords` observations of environments on several mazes, computed from each maze's
/// [`CoordsScale`] (the feature table's rows, without reading a table of 8 bytes a cell of every
/// maze at random).
fn coords_of(out: &mut [f32], scales: &[CoordsScale], env_maze: &[u32], pos: &[u32]) {
    let out: &mut [[f32; 2]] = bytemuck::cast_slice_mut(out);
    for ((x, &m), &cell) in out.iter_mut().zip(env_maze).zip(pos) {
        *x = scales[m as usize].of(cell);
    }
}

/// Below this many output bytes a batch is written on the calling thread: waking rayon's workers
/// costs more than it saves.
const PARALLEL_BYTES: usize = 1 << 18;

/// Computes observations of one kind for environments on a set of mazes.
#[derive(Clone, Debug)]
pub struct Observer {
    kind: ObsKind,
    /// Elements per environment.
    len: usize,
    /// Cells of the largest maze (the stride of `feat` per maze).
    cells: usize,
    /// `(height, width)` of the grid: the largest height and width.
    hw: (usize, usize),
    /// Per maze its width (grid coordinates of a cell).
    widths: Vec<usize>,
    /// `coords` on one maze, `sensors`: the DQN's feature table, `len` floats per cell, `cells`
    /// cells per maze.
    feat: Vec<f32>,
    /// `coords` on several mazes: each maze's scale (its rows computed, not stored).
    scales: Vec<CoordsScale>,
    /// `grid`: per maze its walls and goal channels (agent channel zero), `h * w * 3` bytes.
    grid: Vec<u8>,
    /// `view`: the padded mazes the views are cut from.
    view: Option<ViewTable>,
}

impl Observer {
    /// An observer of `kind` for environments on `mazes` (an environment on maze `m` is
    /// observed by `mazes[m]`'s geometry).
    pub fn new(mazes: &[Maze], kind: ObsKind) -> Result<Self> {
        if mazes.is_empty() {
            return Err(Error::invalid("mazes", "at least one maze is needed"));
        }
        let cells = mazes.iter().map(Maze::len).max().unwrap_or(1);
        let h = mazes.iter().map(Maze::height).max().unwrap_or(1);
        let w = mazes.iter().map(Maze::width).max().unwrap_or(1);
        let view = match kind {
            ObsKind::View(k) => Some(ViewTable::new(mazes, k)?),
            _ => None,
        };
        let (len, feat, grid) = match kind {
            ObsKind::View(k) => (k as usize * k as usize * 2, Vec::new(), Vec::new()),
            ObsKind::Coords if mazes.len() == 1 => {
                (2, feature_table(mazes, Encoding::Coords, cells as u32), Vec::new())
            }
            ObsKind::Coords => (2, Vec::new(), Vec::new()),
            ObsKind::Sensors => (8, feature_table(mazes, Encoding::Sensors, cells as u32), Vec::new()),
            ObsKind::OneHot => (cells, Vec::new(), Vec::new()),
            ObsKind::Grid => {
                let mut grid = vec![0u8; mazes.len() * h * w * 3];
                for (m, maze) in mazes.iter().enumerate() {
                    let g = &mut grid[m * h * w * 3..(m + 1) * h * w * 3];
                    for r in 0..h {
                        for c in 0..w {
                            let cell = if r < maze.height() && c < maze.width() {
                                maze.cells()[r * maze.width() + c]
                            } else {
                                Cell::Wall
                            };
                            g[(r * w + c) * 3] = (cell == Cell::Wall) as u8;
                            g[(r * w + c) * 3 + 2] = (cell == Cell::Goal) as u8;
                        }
                    }
                }
                (h * w * 3, Vec::new(), grid)
            }
        };
        let widths = mazes.iter().map(Maze::width).collect();
        let scales = if kind == ObsKind::Coords && mazes.len() > 1 {
            mazes.iter().map(CoordsScale::new).collect()
        } else {
            Vec::new()
        };
        Ok(Self { kind, len, cells, hw: (h, w), widths, feat, scales, grid, view })
    }

    /// The kind.
    pub fn kind(&self) -> ObsKind {
        self.kind
    }

    /// Elements of one environment's observation.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True for an observation without elements (never).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The shape of one environment's observation: `[2]`, `[cells]`, `[8]`, `[H, W, 3]` or
    /// `[k, k, 2]`.
    pub fn shape(&self) -> Vec<usize> {
        match self.kind {
            ObsKind::Grid => vec![self.hw.0, self.hw.1, 3],
            ObsKind::View(k) => vec![k as usize, k as usize, 2],
            _ => vec![self.len],
        }
    }

    /// The bounds of every element, `(low, high)`.
    pub fn bounds(&self) -> (f32, f32) {
        match self.kind {
            // The offset to the goal is negative when the goal lies up or left.
            ObsKind::Sensors => (-1.0, 1.0),
            _ => (0.0, 1.0),
        }
    }

    /// True when observations are uint8 (`grid`, `view`), false for float32.
    pub fn is_u8(&self) -> bool {
        matches!(self.kind, ObsKind::Grid | ObsKind::View(_))
    }

    /// True when [`Self::update`] writes only what changed (`onehot`, `grid`): the buffer must then
    /// hold exactly what the last call wrote.
    pub fn incremental(&self) -> bool {
        matches!(self.kind, ObsKind::OneHot | ObsKind::Grid)
    }

    /// Index of the agent channel of `cell` of maze `m` in one `grid` observation.
    fn agent_byte(&self, m: usize, cell: u32) -> usize {
        let w = self.widths[m];
        let (r, c) = (cell as usize / w, cell as usize % w);
        (r * self.hw.1 + c) * 3 + 1
    }

    /// Writes the observation of environment `i` (on maze `env_maze[i]`, at cell `pos[i]`) into
    /// `out[i * len..(i + 1) * len]`, for every environment.
    pub fn write(&self, env_maze: &[u32], pos: &[u32], out: ObsBuf<'_>) -> Result<()> {
        self.fill(env_maze, None, pos, out)
    }

    /// Like [`Self::write`] for a buffer that holds the observations of cells `prev` on mazes
    /// `prev_maze`: writes only what differs (for `onehot` and `grid`, two elements an environment
    /// instead of all of them, unless its maze changed).
    pub fn update(
        &self,
        env_maze: &[u32],
        prev_maze: &[u32],
        prev: &[u32],
        pos: &[u32],
        out: ObsBuf<'_>,
    ) -> Result<()> {
        self.fill(env_maze, Some((prev_maze, prev)), pos, out)
    }

    fn fill(
        &self,
        env_maze: &[u32],
        prev: Option<(&[u32], &[u32])>,
        pos: &[u32],
        out: ObsBuf<'_>,
    ) -> Result<()> {
        let n = env_maze.len();
        let got = match &out {
            ObsBuf::F32(o) => o.len(),
            ObsBuf::U8(o) => o.len(),
        };
        if pos.len() != n || prev.is_some_and(|(m, p)| p.len() != n || m.len() != n) || got != n * self.len {
            return Err(Error::invalid(
                "out",
                format!("expected {} elements for {n} environments, got {got}", n * self.len),
            ));
        }
        if matches!(out, ObsBuf::U8(_)) != self.is_u8() {
            return Err(Error::invalid(
                "out",
                format!("{} observations are not of this dtype", self.kind.name()),
            ));
        }
        let bytes = n * self.len * if self.is_u8() { 1 } else { 4 };
        let per = if bytes < PARALLEL_BYTES {
            n.max(1)
        } else {
            n.div_ceil(4 * rayon::current_num_threads()).max(1)
        };
        let len = self.len;
        match out {
            // coords on several mazes: computed, in one pass (a Python step's hot loop).
            ObsBuf::F32(o) if !self.scales.is_empty() => coords_of(o, &self.scales, env_maze, pos),
            // coords on one maze and sensors: rows of the feature table, in one pass.
            ObsBuf::F32(o) if self.kind != ObsKind::OneHot => match len {
                2 => rows::<2>(o, &self.feat, self.cells, env_maze, pos),
                8 => rows::<8>(o, &self.feat, self.cells, env_maze, pos),
                _ => unreachable!("coords has 2 features and sensors 8"),
            },
            // onehot: the agent's cell set, the previous one cleared (or the whole row when new).
            ObsBuf::F32(o) => {
                let one = |(c, o): (usize, &mut [f32])| {
                    for (k, x) in o.chunks_exact_mut(len).enumerate() {
                        let i = c * per + k;
                        onehot(prev.map(|(_, p)| p[i]), pos[i], x);
                    }
                };
                if bytes < PARALLEL_BYTES {
                    o.chunks_mut(per * len).enumerate().for_each(one);
                } else {
                    o.par_chunks_mut(per * len).enumerate().for_each(one);
                }
            }
            ObsBuf::U8(o) => {
                let one = |(c, o): (usize, &mut [u8])| {
                    for (k, x) in o.chunks_exact_mut(len).enumerate() {
                        let i = c * per + k;
                        let m = env_maze[i];
                        match &self.view {
                            Some(v) => v.write(m as usize, pos[i], x),
                            None => {
                                let prev = prev.and_then(|(pm, p)| (pm[i] == m).then_some(p[i]));
                                self.env_u8(m as usize, prev, pos[i], x)
                            }
                        }
                    }
                };
                if bytes < PARALLEL_BYTES {
                    o.chunks_mut(per * len).enumerate().for_each(one);
                } else {
                    o.par_chunks_mut(per * len).enumerate().for_each(one);
                }
            }
        }
        Ok(())
    }

    #[inline]
    fn env_u8(&self, m: usize, prev: Option<u32>, cell: u32, x: &mut [u8]) {
        match prev {
            Some(p) => x[self.agent_byte(m, p)] = 0,
            None => x.copy_from_slice(&self.grid[m * self.len..(m + 1) * self.len]),
        }
        x[self.agent_byte(m, cell)] = 1;
    }
}

/// One `onehot` observation `x` of an agent at `cell`; `prev`: the cell `x` shows now (only it is
/// cleared), `None`: `x` is written whole.
#[inline]
fn onehot(prev: Option<u32>, cell: u32, x: &mut [f32]) {
    match prev {
        Some(p) => x[p as usize] = 0.0,
        None => x.fill(0.0),
    }
    x[cell as usize] = 1.0;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maze::ParseOptions;

    fn maze(text: &str) -> Maze {
        Maze::parse(text, &ParseOptions::default()).unwrap()
    }

    #[test]
    fn every_kind_encodes_the_cell() {
        let m = maze("S.#\n..G\n");
        let coords = Observer::new(std::slice::from_ref(&m), ObsKind::Coords).unwrap();
        let mut o = vec![9.0; 4];
        coords.write(&[0, 0], &[0, 5], ObsBuf::F32(&mut o)).unwrap();
        assert_eq!(o, [0.0, 0.0, 1.0, 1.0]);

        let onehot = Observer::new(std::slice::from_ref(&m), ObsKind::OneHot).unwrap();
        let mut o = vec![9.0; 12];
        onehot.write(&[0, 0], &[1, 3], ObsBuf::F32(&mut o)).unwrap();
        assert_eq!(&o[..6], &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        onehot.update(&[0, 0], &[0, 0], &[1, 3], &[4, 3], ObsBuf::F32(&mut o)).unwrap();
        assert_eq!(&o[..6], &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(&o[6..], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);

        let sensors = Observer::new(std::slice::from_ref(&m), ObsKind::Sensors).unwrap();
        let mut o = vec![0.0; 8];
        sensors.write(&[0], &[1], ObsBuf::F32(&mut o)).unwrap();
        // Cell (0, 1): wall above (the edge), open below, open left, wall right; goal at (1, 2).
        assert_eq!(o, [1.0, 0.0, 0.0, 1.0, 0.0, 0.5, 1.0, 0.5]);

        let grid = Observer::new(std::slice::from_ref(&m), ObsKind::Grid).unwrap();
        assert_eq!(grid.shape(), [2, 3, 3]);
        let mut o = vec![7u8; 18];
        grid.write(&[0], &[4], ObsBuf::U8(&mut o)).unwrap();
        let channel = |c: usize| o.iter().skip(c).step_by(3).copied().collect::<Vec<_>>();
        assert_eq!(channel(0), [0, 0, 1, 0, 0, 0]);
        assert_eq!(channel(1), [0, 0, 0, 0, 1, 0]);
        assert_eq!(channel(2), [0, 0, 0, 0, 0, 1]);
    }

    #[test]
    fn views_are_centred_pad_with_walls_and_refuse_bad_sizes() {
        let m = maze("S.#\n..G\n");
        let kind = ObsKind::from_name("view").unwrap().with_view_size(Some(3)).unwrap();
        let view = Observer::new(std::slice::from_ref(&m), kind).unwrap();
        assert_eq!(view.shape(), [3, 3, 2]);
        let mut o = vec![9u8; 18 * 2];
        // Cell (0, 1) and cell (1, 2), the goal.
        view.write(&[0, 0], &[1, 5], ObsBuf::U8(&mut o)).unwrap();
        let channel =
            |e: usize, c: usize| o[e * 18..][..18].iter().skip(c).step_by(2).copied().collect::<Vec<_>>();
        assert_eq!(channel(0, 0), [1, 1, 1, 0, 0, 1, 0, 0, 0]);
        assert_eq!(channel(0, 1), [0, 0, 0, 0, 0, 0, 0, 0, 1]);
        assert_eq!(channel(1, 0), [0, 1, 1, 0, 0, 1, 1, 1, 1]);
        assert_eq!(channel(1, 1), [0, 0, 0, 0, 1, 0, 0, 0, 0]);
        for bad in [2, 1, 0, 65] {
            assert_eq!(kind.with_view_size(Some(bad)).unwrap_err().setting_key(), Some("view_size"));
        }
        assert_eq!(ObsKind::Coords.with_view_size(Some(5)).unwrap_err().setting_key(), Some("view_size"));
    }

    #[test]
    fn grid_updates_rewrite_an_env_whose_maze_changed() {
        let a = maze("S.\n.G\n");
        let b = maze("S#\n.G\n");
        let grid = Observer::new(&[a, b], ObsKind::Grid).unwrap();
        let mut o = vec![0u8; 12];
        grid.write(&[0], &[0], ObsBuf::U8(&mut o)).unwrap();
        grid.update(&[1], &[0], &[0], &[2], ObsBuf::U8(&mut o)).unwrap();
        let mut fresh = vec![0u8; 12];
        grid.write(&[1], &[2], ObsBuf::U8(&mut fresh)).unwrap();
        assert_eq!(o, fresh);
    }

    #[test]
    fn smaller_mazes_pad_with_walls_and_bad_buffers_are_errors() {
        let big = maze("S...\n...G\n");
        let small = maze("SG\n");
        let grid = Observer::new(&[big, small], ObsKind::Grid).unwrap();
        let mut o = vec![0u8; 24];
        grid.write(&[1], &[0], ObsBuf::U8(&mut o)).unwrap();
        let walls: Vec<u8> = o.iter().step_by(3).copied().collect();
        assert_eq!(walls, [0, 0, 1, 1, 1, 1, 1, 1]);
        let mut f = vec![0.0; 24];
        assert!(grid.write(&[1], &[0], ObsBuf::F32(&mut f)).is_err());
        assert!(grid.write(&[1, 1], &[0, 0], ObsBuf::U8(&mut o)).is_err());
        assert_eq!(ObsKind::from_name("pixels").unwrap_err().setting_key(), Some("obs"));
    }
}
