//! What a network sees of a cell ([`Encoding`]) and the feature table of the dense encodings: the
//! one definition that the DQN's kernels and the environments' observations ([`super::obs`]) both
//! read.

use crate::kernels::layout::{ENC_COORDS, ENC_ONEHOT, ENC_SENSORS, ENC_VIEW, ENTRY_BUMP};
use crate::kernels::transition_table;
use crate::maze::Maze;

/// What the network sees of a cell.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Encoding {
    /// One input per cell of the maze: the network can learn any value per cell, like a table,
    /// but learns nothing that carries to another maze. The paper reproduction uses it: the
    /// paper's input "represents the environment's state space", and its R^2 against the exact
    /// values is what a table-free learner of this maze can reach.
    #[default]
    OneHot,
    /// Normalised (row, col) in [0, 1]^2.
    Coords,
    /// What a robot without the map senses: walls in the 4 neighbour cells (1 = wall), its
    /// normalised position, and the normalised offset to the nearest goal (by Manhattan distance).
    Sensors,
    /// The agent-centred `k x k` view of [`ViewTable`] (odd `k`, see [`check_view_size`]),
    /// flattened: `k * k * 2` inputs, row-major, channels wall and goal, 0 or 1; cells outside
    /// the maze read as walls.
    View(u32),
}

impl Encoding {
    /// The device code (`ENC_*`).
    pub fn code(self) -> u32 {
        match self {
            Encoding::OneHot => ENC_ONEHOT,
            Encoding::Coords => ENC_COORDS,
            Encoding::Sensors => ENC_SENSORS,
            Encoding::View(k) => ENC_VIEW | k << 8,
        }
    }

    /// Inputs of the network for mazes of at most `cells` cells.
    pub fn in_dim(self, cells: u32) -> u32 {
        match self {
            Encoding::OneHot => cells,
            Encoding::Coords => 2,
            Encoding::Sensors => 8,
            Encoding::View(k) => 2 * k * k,
        }
    }

    /// The encoding `--encoding` names (`onehot`, `coords`, `sensors`, `view`; `one-hot` too);
    /// `view` has the side [`DEFAULT_VIEW`] (the DQN's `view_size` setting sets another).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "onehot" | "one-hot" => Some(Encoding::OneHot),
            "coords" => Some(Encoding::Coords),
            "sensors" => Some(Encoding::Sensors),
            "view" => Some(Encoding::View(DEFAULT_VIEW)),
            _ => None,
        }
    }

    /// The encoding of a device code (unknown codes read as one-hot).
    pub fn from_code(code: u32) -> Self {
        match code & 0xff {
            ENC_COORDS => Encoding::Coords,
            ENC_SENSORS => Encoding::Sensors,
            ENC_VIEW => Encoding::View(code >> 8),
            _ => Encoding::OneHot,
        }
    }

    /// The name `--encoding` takes.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::OneHot => "onehot",
            Encoding::Coords => "coords",
            Encoding::Sensors => "sensors",
            Encoding::View(_) => "view",
        }
    }
}

/// The feature table of dense encodings: `in_dim` f32s per cell, `cells` cells per maze (the
/// largest maze's count), maze after maze. One unused entry for one-hot (a GPU binding cannot be
/// empty).
pub fn feature_table(mazes: &[Maze], encoding: Encoding, cells: u32) -> Vec<f32> {
    let d = encoding.in_dim(cells) as usize;
    if encoding == Encoding::OneHot {
        return vec![0.0];
    }
    let mut feat = vec![0.0f32; mazes.len() * cells as usize * d];
    if let Encoding::View(k) = encoding {
        // An invalid side (callers check it with check_view_size) leaves the table zero.
        if let Ok(view) = ViewTable::new(mazes, k) {
            let mut bytes = vec![0u8; view.len()];
            for (m, maze) in mazes.iter().enumerate() {
                for cell in 0..maze.len() {
                    view.write(m, cell as u32, &mut bytes);
                    let x = &mut feat[(m * cells as usize + cell) * d..][..d];
                    for (x, &b) in x.iter_mut().zip(&bytes) {
                        *x = b as f32;
                    }
                }
            }
        }
        return feat;
    }
    for (m, maze) in mazes.iter().enumerate() {
        let scale = CoordsScale::new(maze);
        let (ih, iw) = (scale.row, scale.col);
        let goals: Vec<(usize, usize)> = maze.goals().iter().map(|&g| maze.coords(g)).collect();
        let trans = transition_table(maze);
        for cell in 0..maze.len() {
            let (r, c) = maze.coords(cell);
            let x = &mut feat[(m * cells as usize + cell) * d..][..d];
            let pos = scale.of(cell as u32);
            match encoding {
                Encoding::OneHot | Encoding::View(_) => {}
                Encoding::Coords => x.copy_from_slice(&pos),
                Encoding::Sensors => {
                    for a in 0..4 {
                        x[a] = (trans[cell * 4 + a] & ENTRY_BUMP != 0) as u32 as f32;
                    }
                    x[4..6].copy_from_slice(&pos);
                    let near = goals
                        .iter()
                        .min_by_key(|&&(gr, gc)| gr.abs_diff(r) + gc.abs_diff(c))
                        .copied()
                        .unwrap_or((r, c));
                    x[6] = ((near.0 as f64 - r as f64) * ih) as f32;
                    x[7] = ((near.1 as f64 - c as f64) * iw) as f32;
                }
            }
        }
    }
    feat
}

/// The `coords` features of a maze's cells, computed from the cell index: `[r / (H - 1), c / (W -
/// 1)]` (0 for a dimension of one cell), each quotient taken in f64 and rounded to f32 once. The
/// feature table's rows are these, and so is a `coords` observation, which computes them instead of
/// reading a table (on a pool, 8 bytes a cell of every maze read at random).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CoordsScale {
    width: u32,
    /// `ceil(2^shift / width)`: the row of a cell is `(cell * magic) >> shift`, exact for every
    /// cell index below 2^24 ([`crate::maze::MAX_CELLS`]) with `shift = 24 + ceil(log2(width))`
    /// (Granlund and Montgomery's bound; a test checks it against integer division).
    magic: u64,
    shift: u32,
    /// `1 / (H - 1)`, or 0 for one row.
    row: f64,
    /// `1 / (W - 1)`, or 0 for one column.
    col: f64,
}

impl CoordsScale {
    /// The scale of `maze`.
    pub fn new(maze: &Maze) -> Self {
        let inv = |n: usize| if n > 1 { 1.0 / (n - 1) as f64 } else { 0.0 };
        let width = maze.width() as u32;
        let shift = 24 + (32 - (width - 1).leading_zeros());
        let magic = (1u64 << shift).div_ceil(width as u64);
        Self { width, magic, shift, row: inv(maze.height()), col: inv(maze.width()) }
    }

    /// The row and column of cell `cell` (row-major index).
    #[inline(always)]
    pub fn row_col(&self, cell: u32) -> (u32, u32) {
        let r = ((cell as u64).wrapping_mul(self.magic) >> self.shift) as u32;
        (r, cell.wrapping_sub(r.wrapping_mul(self.width)))
    }

    /// The `coords` features of cell `cell` (row-major index).
    #[inline(always)]
    pub fn of(&self, cell: u32) -> [f32; 2] {
        let (r, c) = self.row_col(cell);
        [(r as f64 * self.row) as f32, (c as f64 * self.col) as f32]
    }
}

/// Largest view side (`obs="view"`, `--view-size`).
pub const MAX_VIEW: u32 = 63;

/// The view side when none is given (MiniGrid's 7).
pub const DEFAULT_VIEW: u32 = 7;

/// Checks a view side: odd, 3 to [`MAX_VIEW`].
pub fn check_view_size(k: u32) -> crate::error::Result<u32> {
    if k < 3 || k % 2 == 0 || k > MAX_VIEW {
        return Err(crate::error::Error::setting(
            "view_size",
            format!("{k} must be odd and between 3 and {MAX_VIEW} (the agent sits in the middle cell)"),
        ));
    }
    Ok(k)
}

/// The agent-centred `k x k` view of every cell of a set of mazes: for an agent at `(row, col)`,
/// element `(dr, dc, ch)` (row-major, 2 channels) describes the cell `(row + dr - k/2, col + dc -
/// k/2)`: channel 0 is 1 for a wall (cells outside the maze read as walls), channel 1 is 1 for a goal.
/// Each maze is kept padded by `k/2` wall cells on every side, so a view is `k` copies of `2k`
/// bytes.
#[derive(Clone, Debug)]
pub struct ViewTable {
    k: usize,
    /// Per maze: the offset of its padded grid in `grid`, its padded width, and its scale (a
    /// cell's row and column without a division).
    mazes: Vec<(usize, usize, CoordsScale)>,
    /// Every maze's padded grid, `(H + k - 1) x (W + k - 1) x 2` bytes.
    grid: Vec<u8>,
}

impl ViewTable {
    /// The view table of `mazes` for views of side `k` (odd, checked by [`check_view_size`]).
    pub fn new(mazes: &[Maze], k: u32) -> crate::error::Result<Self> {
        let k = check_view_size(k)? as usize;
        let r = k / 2;
        let mut t = Self { k, mazes: Vec::with_capacity(mazes.len()), grid: Vec::new() };
        for maze in mazes {
            let (h, w) = (maze.height(), maze.width());
            let pw = w + 2 * r;
            let off = t.grid.len();
            t.grid.resize(off + (h + 2 * r) * pw * 2, 0);
            let g = &mut t.grid[off..];
            for pr in 0..h + 2 * r {
                for pc in 0..pw {
                    let inside = (r..r + h).contains(&pr) && (r..r + w).contains(&pc);
                    let cell =
                        if inside { maze.cells()[(pr - r) * w + pc - r] } else { crate::maze::Cell::Wall };
                    g[(pr * pw + pc) * 2] = (cell == crate::maze::Cell::Wall) as u8;
                    g[(pr * pw + pc) * 2 + 1] = (cell == crate::maze::Cell::Goal) as u8;
                }
            }
            t.mazes.push((off, pw, CoordsScale::new(maze)));
        }
        Ok(t)
    }

    /// The side `k`.
    pub fn size(&self) -> usize {
        self.k
    }

    /// Bytes of one view (`k * k * 2`).
    pub fn len(&self) -> usize {
        self.k * self.k * 2
    }

    /// True for a view without elements (never).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes the view of an agent on cell `cell` of maze `m` into `out` (`k * k * 2` bytes).
    #[inline]
    pub fn write(&self, m: usize, cell: u32, out: &mut [u8]) {
        // Rows of a fixed length for the common sides: the copies are moves the compiler inlines,
        // not a memcpy call per row.
        match self.k {
            3 => self.rows::<6>(m, cell, out),
            5 => self.rows::<10>(m, cell, out),
            7 => self.rows::<14>(m, cell, out),
            9 => self.rows::<18>(m, cell, out),
            11 => self.rows::<22>(m, cell, out),
            _ => self.rows_of(self.k * 2, m, cell, out),
        }
    }

    /// The bytes of the padded grid the view of `cell` on maze `m` covers (its first row starts
    /// at 0, the next ones `stride` bytes apart), and `stride`: one bounds check for the window.
    #[inline(always)]
    fn window(&self, row_bytes: usize, m: usize, cell: u32) -> (&[u8], usize) {
        let (off, pw, scale) = self.mazes[m];
        let (row, col) = scale.row_col(cell);
        let (start, stride) = (off + (row as usize * pw + col as usize) * 2, pw * 2);
        (&self.grid[start..start + (self.k - 1) * stride + row_bytes], stride)
    }

    #[inline(always)]
    fn rows<const B: usize>(&self, m: usize, cell: u32, out: &mut [u8]) {
        let (win, stride) = self.window(B, m, cell);
        for (dr, dst) in out.chunks_exact_mut(B).enumerate() {
            let src: &[u8; B] = win[dr * stride..][..B].try_into().expect("view row");
            let dst: &mut [u8; B] = dst.try_into().expect("view row");
            *dst = *src;
        }
    }

    fn rows_of(&self, row_bytes: usize, m: usize, cell: u32, out: &mut [u8]) {
        let (win, stride) = self.window(row_bytes, m, cell);
        for (dr, dst) in out.chunks_exact_mut(row_bytes).enumerate() {
            dst.copy_from_slice(&win[dr * stride..][..row_bytes]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maze::{Cell, GenOptions, ParseOptions};

    #[test]
    fn coords_scale_rows_are_integer_division() {
        for w in 1..=70u32 {
            let row = ".".repeat(w as usize - 1);
            let text = format!("S{row}\nG{row}\n");
            let maze = Maze::parse(&text, &ParseOptions::default()).unwrap();
            let s = CoordsScale::new(&maze);
            let cells = (0..5000u32).chain((1u32 << 24) - 5000..1 << 24);
            for cell in cells {
                assert_eq!(s.row_col(cell), (cell / w, cell % w), "width {w} cell {cell}");
            }
        }
    }

    /// The view by its definition, cell by cell.
    fn view_of(maze: &Maze, k: usize, cell: usize) -> Vec<u8> {
        let (row, col) = maze.coords(cell);
        let mut v = Vec::new();
        for dr in 0..k {
            for dc in 0..k {
                let (r, c) = (
                    row as isize + dr as isize - (k / 2) as isize,
                    col as isize + dc as isize - (k / 2) as isize,
                );
                let inside =
                    (0..maze.height() as isize).contains(&r) && (0..maze.width() as isize).contains(&c);
                let x =
                    if inside { maze.cells()[r as usize * maze.width() + c as usize] } else { Cell::Wall };
                v.extend([(x == Cell::Wall) as u8, (x == Cell::Goal) as u8]);
            }
        }
        v
    }

    #[test]
    fn views_of_every_cell_and_size_match_their_definition() {
        let parse = |t: &str| Maze::parse(t, &ParseOptions::default()).unwrap();
        let mut mazes = vec![parse("G.S.G\n.#.#.\n"), parse("SG\n")];
        mazes.extend(Maze::generate_pool(&GenOptions::new(21, 11, 5), 2).unwrap());
        for k in [3, 5, 7, 9, 11, 13, 17, 63] {
            let t = ViewTable::new(&mazes, k).unwrap();
            let mut out = vec![7u8; t.len()];
            for (m, maze) in mazes.iter().enumerate() {
                for cell in 0..maze.len() {
                    t.write(m, cell as u32, &mut out);
                    assert_eq!(out, view_of(maze, k as usize, cell), "k {k} maze {m} cell {cell}");
                }
            }
        }
    }
}
