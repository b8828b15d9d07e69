//! What a network sees of a cell ([`Encoding`]) and the feature table of the dense encodings: the
//! one definition that the DQN's kernels and the environments' observations ([`super::obs`]) both
//! read.

use crate::kernels::layout::{ENC_COORDS, ENC_ONEHOT, ENC_SENSORS, ENTRY_BUMP};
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
}

impl Encoding {
    /// The device code (`ENC_*`).
    pub fn code(self) -> u32 {
        match self {
            Encoding::OneHot => ENC_ONEHOT,
            Encoding::Coords => ENC_COORDS,
            Encoding::Sensors => ENC_SENSORS,
        }
    }

    /// Inputs of the network for mazes of at most `cells` cells.
    pub fn in_dim(self, cells: u32) -> u32 {
        match self {
            Encoding::OneHot => cells,
            Encoding::Coords => 2,
            Encoding::Sensors => 8,
        }
    }

    /// The encoding `--encoding` names (`onehot`, `coords`, `sensors`; `one-hot` too).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "onehot" | "one-hot" => Some(Encoding::OneHot),
            "coords" => Some(Encoding::Coords),
            "sensors" => Some(Encoding::Sensors),
            _ => None,
        }
    }

    /// The encoding of a device code (unknown codes read as one-hot).
    pub fn from_code(code: u32) -> Self {
        match code {
            ENC_COORDS => Encoding::Coords,
            ENC_SENSORS => Encoding::Sensors,
            _ => Encoding::OneHot,
        }
    }

    /// The name `--encoding` takes.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::OneHot => "onehot",
            Encoding::Coords => "coords",
            Encoding::Sensors => "sensors",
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
    for (m, maze) in mazes.iter().enumerate() {
        let inv = |n: usize| if n > 1 { 1.0 / (n - 1) as f64 } else { 0.0 };
        let (ih, iw) = (inv(maze.height()), inv(maze.width()));
        let goals: Vec<(usize, usize)> = maze.goals().iter().map(|&g| maze.coords(g)).collect();
        let trans = transition_table(maze);
        for cell in 0..maze.len() {
            let (r, c) = maze.coords(cell);
            let x = &mut feat[(m * cells as usize + cell) * d..][..d];
            let pos = [r as f64 * ih, c as f64 * iw];
            match encoding {
                Encoding::OneHot => {}
                Encoding::Coords => {
                    x[0] = pos[0] as f32;
                    x[1] = pos[1] as f32;
                }
                Encoding::Sensors => {
                    for a in 0..4 {
                        x[a] = (trans[cell * 4 + a] & ENTRY_BUMP != 0) as u32 as f32;
                    }
                    x[4] = pos[0] as f32;
                    x[5] = pos[1] as f32;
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
