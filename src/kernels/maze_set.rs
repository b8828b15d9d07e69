//! The mazes of a batch packed for the kernels: per maze a descriptor ([`MazeDesc`]), its
//! transition table (`cells * 4` words, entry `cell * 4 + action` = landing cell |
//! [`ENTRY_GOAL`] | [`ENTRY_BUMP`]) and its list of start candidates, in three shared buffers.
//!
//! The transition buffer ends with a second, compact copy of the same moves: one byte a cell
//! ([`move_byte`]: which actions bump, which enter a goal), every maze's bytes one after the other,
//! four to a word. A maze's bytes start at byte `trans_offset / 4` of that tail ([`moves`]), so the
//! descriptor needs no new field. The CPU env stepper's common case reads it: a pool of 1,000
//! 21x21 mazes is 441 KB of bytes, which stays in a core's L2 cache, where the 7 MB of transition
//! entries did not (a step read one entry at random). Every other reader, and every event of a step,
//! still reads the transition entries, so both describe one maze and a test holds them equal.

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

/// Bit `action` of a [`move_byte`]: the move bumps (wall or grid edge) and the agent stays.
pub const MOVE_BUMP: u8 = 1;
/// Bit `MOVE_GOAL_SHIFT + action` of a [`move_byte`]: the move lands on a goal.
pub const MOVE_GOAL_SHIFT: u32 = 4;

/// The move byte of cell `cell` of a maze with transition table `table` ([`transition_table`]):
/// bit `a` set when action `a` bumps, bit `4 + a` set when it enters a goal. A move that neither
/// bumps nor enters a goal lands on the neighbour in its direction (up: `cell - width`, down:
/// `cell + width`, left: `cell - 1`, right: `cell + 1`; see [`move_target`]).
pub fn move_byte(table: &[u32], cell: usize) -> u8 {
    let mut b = 0u8;
    for a in 0..4 {
        let entry = table[cell * 4 + a];
        if entry & ENTRY_BUMP != 0 {
            b |= MOVE_BUMP << a;
        }
        if entry & ENTRY_GOAL != 0 {
            b |= 1 << (MOVE_GOAL_SHIFT as usize + a);
        }
    }
    b
}

/// The cell a move from `pos` lands on, from its move byte `byte` and the maze's `width`: the
/// landing cell of its transition entry (`entry & ENTRY_CELL`), as a test holds.
#[inline(always)]
pub fn move_target(byte: u32, pos: u32, action: u32, width: u32) -> u32 {
    let step = if action < 2 { width } else { 1 };
    let moved = if action & 1 != 0 { pos.wrapping_add(step) } else { pos.wrapping_sub(step) };
    if (byte >> action) & 1 != 0 {
        pos
    } else {
        moved
    }
}

/// The move bytes of every maze in a transition buffer `trans` (the tail after the entries; see
/// the module docs): maze `m`'s cell `c` at `[descs[m].trans_offset / 4 + c]`. Empty when the
/// buffer has no tail (then nothing may read it).
pub fn moves<'a>(descs: &[MazeDesc], trans: &'a [u32]) -> &'a [u8] {
    let entries = descs.last().map_or(0, |d| (d.trans_offset + 4 * d.cells) as usize);
    let tail: &[u8] = bytemuck::cast_slice(trans.get(entries..).unwrap_or(&[]));
    if tail.len() < entries / 4 {
        return &[];
    }
    &tail[..entries / 4]
}

/// Several mazes packed for the steppers: descriptors, one shared transition buffer and one
/// shared buffer of start candidates. Mazes may differ in size.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MazeSet {
    /// One descriptor per maze.
    pub descs: Vec<MazeDesc>,
    /// Every maze's transition table, one after the other, then every maze's move bytes (four to a
    /// word; see the module docs and [`moves`]).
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
        let mut bytes: Vec<u8> = Vec::new();
        for maze in mazes {
            let open: Vec<u32> = (0..maze.len())
                .filter(|&i| maze.cells()[i].is_passable() && maze.cells()[i] != Cell::Goal)
                .map(|i| i as u32)
                .collect();
            // The entries, then the move bytes' words.
            let cells = bytes.len() as u64 + maze.len() as u64;
            if 4 * cells + cells.div_ceil(4) > u32::MAX as u64 {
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
            let table = transition_table(maze);
            bytes.extend((0..maze.len()).map(|c| move_byte(&table, c)));
            set.trans.extend(table);
            set.open.extend(open);
            set.descs.push(desc);
        }
        bytes.resize(bytes.len().next_multiple_of(4), 0);
        set.trans.extend(bytes.chunks_exact(4).map(|w| u32::from_ne_bytes([w[0], w[1], w[2], w[3]])));
        Ok(set)
    }

    /// One maze, for a batch that replicates it.
    pub fn single(maze: &Maze) -> Result<Self> {
        Self::new(std::slice::from_ref(maze))
    }

    /// Every maze's move bytes (see [`moves`]).
    pub fn moves(&self) -> &[u8] {
        moves(&self.descs, &self.trans)
    }

    /// The tables as the CPU mirrors read them.
    pub fn tables(&self) -> Tables<'_> {
        Tables { descs: &self.descs, trans: &self.trans, open: &self.open }
    }

    /// Bytes of device (and host) memory the tables take (transition entries and move bytes, start
    /// candidates, descriptors): once per batch, however many environments use them.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::layout::ENTRY_CELL;
    use crate::maze::{GenOptions, ParseOptions};

    /// Mazes of every kind the move bytes must describe: parsed ones with goals at the edge and
    /// several goals, generated perfect and braided ones, of different widths.
    fn mazes() -> Vec<Maze> {
        let parse = |t: &str| Maze::parse(t, &ParseOptions::default()).unwrap();
        let mut m = vec![parse("S.#\n..G\n"), parse("G.S.G\n.#.#.\n"), parse("SG\n")];
        m.extend(Maze::generate_pool(&GenOptions::new(21, 11, 3), 3).unwrap());
        m.push(Maze::generate(&GenOptions { braid: Some(1.0), ..GenOptions::new(15, 9, 1) }).unwrap());
        m
    }

    #[test]
    fn move_bytes_say_what_the_transition_entries_say() {
        let mazes = mazes();
        let set = MazeSet::new(&mazes).unwrap();
        let moves = set.moves();
        assert_eq!(moves.len(), mazes.iter().map(Maze::len).sum::<usize>());
        assert_eq!(set.trans.len(), 4 * moves.len() + moves.len().div_ceil(4));
        for (m, maze) in mazes.iter().enumerate() {
            let d = &set.descs[m];
            assert_eq!(&set.trans[d.trans_offset as usize..][..4 * maze.len()], &transition_table(maze)[..]);
            for cell in 0..maze.len() as u32 {
                let byte = moves[(d.trans_offset / 4 + cell) as usize] as u32;
                for a in 0..4 {
                    let entry = set.trans[(d.trans_offset + 4 * cell + a) as usize];
                    assert_eq!(
                        (byte >> a) & 1 != 0,
                        entry & ENTRY_BUMP != 0,
                        "maze {m} cell {cell} action {a}"
                    );
                    assert_eq!((byte >> (MOVE_GOAL_SHIFT + a)) & 1 != 0, entry & ENTRY_GOAL != 0);
                    assert_eq!(move_target(byte, cell, a, d.width), entry & ENTRY_CELL);
                }
            }
        }
        // A buffer without the tail has no move bytes.
        let entries = 4 * moves.len();
        assert!(super::moves(&set.descs, &set.trans[..entries]).is_empty());
        assert_eq!(set.bytes(), (set.descs.len() * 32 + (set.trans.len() + set.open.len()) * 4) as u64);
    }
}
