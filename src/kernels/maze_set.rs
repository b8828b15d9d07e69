//! The mazes of a batch packed for the kernels: per maze a descriptor ([`MazeDesc`]), its
//! transition table (`cells * 4` words, entry `cell * 4 + action` = landing cell |
//! [`ENTRY_GOAL`] | [`ENTRY_BUMP`]) and its list of start candidates, in three shared buffers.

use super::cpu::Tables;
use super::layout::{MazeDesc, ENTRY_BUMP, ENTRY_GOAL};
use crate::error::{Error, Result};
use crate::maze::{Action, Cell, Maze};

/// The transition table of one maze: `cells * 4` entries (see the module docs).
pub fn transition_table(maze: &Maze) -> Vec<u32> {
    let mut table = Vec::with_capacity(maze.len() * 4);
    for cell in 0..maze.len() {
        for action in Action::ALL {
            let entry = match maze.neighbor(cell, action) {
                Some(next) if maze.cells()[next] == Cell::Goal => next as u32 | ENTRY_GOAL,
                Some(next) => next as u32,
                None => cell as u32 | ENTRY_BUMP,
            };
            table.push(entry);
        }
    }
    table
}

/// Several mazes packed for the steppers: descriptors, one shared transition buffer and one
/// shared buffer of start candidates. Mazes may differ in size.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MazeSet {
    /// One descriptor per maze.
    pub descs: Vec<MazeDesc>,
    /// Every maze's transition table, one after the other.
    pub trans: Vec<u32>,
    /// Every maze's start candidates (passable non-goal cells), one after the other.
    pub open: Vec<u32>,
}

impl MazeSet {
    /// Packs `mazes` in order; maze `m` of the set is `mazes[m]`.
    pub fn new(mazes: &[Maze]) -> Result<Self> {
        if mazes.is_empty() {
            return Err(Error::invalid("mazes", "at least one maze is needed"));
        }
        let mut set = MazeSet::default();
        for maze in mazes {
            let open: Vec<u32> = (0..maze.len())
                .filter(|&i| maze.cells()[i].is_passable() && maze.cells()[i] != Cell::Goal)
                .map(|i| i as u32)
                .collect();
            if set.trans.len() as u64 + 4 * maze.len() as u64 > u32::MAX as u64 {
                return Err(Error::TooLarge(
                    "the mazes together pass 2^32 transition entries; use fewer or smaller mazes".into(),
                ));
            }
            let desc = MazeDesc {
                trans_offset: set.trans.len() as u32,
                open_offset: set.open.len() as u32,
                n_open: open.len() as u32,
                start: maze.start() as u32,
                cells: maze.len() as u32,
                width: maze.width() as u32,
                height: maze.height() as u32,
                shortest: maze.distance_to_goal()[maze.start()].unwrap_or(u32::MAX),
            };
            set.trans.extend(transition_table(maze));
            set.open.extend(open);
            set.descs.push(desc);
        }
        Ok(set)
    }

    /// One maze, for a batch that replicates it.
    pub fn single(maze: &Maze) -> Result<Self> {
        Self::new(std::slice::from_ref(maze))
    }

    /// The tables as the CPU mirrors read them.
    pub fn tables(&self) -> Tables<'_> {
        Tables { descs: &self.descs, trans: &self.trans, open: &self.open }
    }

    /// Bytes of device (and host) memory the tables take: once per batch, however many
    /// environments use them.
    pub fn bytes(&self) -> u64 {
        (self.descs.len() * std::mem::size_of::<MazeDesc>() + (self.trans.len() + self.open.len()) * 4) as u64
    }

    /// The number of mazes.
    pub fn len(&self) -> usize {
        self.descs.len()
    }

    /// True for a set without mazes (never, for a constructed set).
    pub fn is_empty(&self) -> bool {
        self.descs.is_empty()
    }
}
