//! The paper's Table 2 complexity metrics ([`Maze::metrics`]) and the breadth-first distance
//! fields they rest on ([`Maze::distance_to_goal`], [`Maze::distances_from`],
//! [`Maze::shortest_path_cells`]). Moves are the env's: one step to a passable 4-neighbour.

use std::collections::VecDeque;

use serde::Serialize;

use super::{Action, Cell, Maze};

/// Table 2 of the paper, and a few counts behind it.
///
/// "Passable" means open, start or goal. Neighbours are the four in-grid cells next to a cell.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Columns of the grid.
    pub width: usize,
    /// Rows of the grid.
    pub height: usize,
    /// Wall cells / all cells (the paper's obstacle density).
    pub wall_density: f64,
    /// Passable cells / all cells (the paper's open-space ratio); `1 - wall_density`.
    pub open_ratio: f64,
    /// Mean number of passable neighbours over passable cells (the paper's branching factor).
    pub branching_factor: f64,
    /// Fewest moves from the start to the nearest goal; `None` when no goal is reachable.
    pub shortest_path: Option<u32>,
    /// Passable cells with exactly one passable neighbour; start and goal cells count too.
    pub dead_ends: usize,
    /// Passable cells reachable from the start, the start included.
    pub reachable_cells: usize,
    /// Number of wall cells.
    pub walls: usize,
    /// Number of passable cells.
    pub passable: usize,
}

/// Multi-source BFS over passable cells of a row-major grid; `u32::MAX` marks cells no source
/// reaches.
pub(crate) fn bfs_grid(cells: &[Cell], width: usize, sources: impl IntoIterator<Item = usize>) -> Vec<u32> {
    let mut dist = vec![u32::MAX; cells.len()];
    let mut queue = VecDeque::new();
    for s in sources {
        if cells.get(s).is_some_and(|c| c.is_passable()) && dist[s] == u32::MAX {
            dist[s] = 0;
            queue.push_back(s);
        }
    }
    let height = cells.len().checked_div(width).unwrap_or(0);
    while let Some(i) = queue.pop_front() {
        let next = dist[i] + 1;
        let (r, c) = (i / width, i % width);
        let mut visit = |n: usize| {
            if cells[n].is_passable() && dist[n] == u32::MAX {
                dist[n] = next;
                queue.push_back(n);
            }
        };
        // Up, down, left, right: the order of `Action::ALL`.
        if r > 0 {
            visit(i - width);
        }
        if r + 1 < height {
            visit(i + width);
        }
        if c > 0 {
            visit(i - 1);
        }
        if c + 1 < width {
            visit(i + 1);
        }
    }
    dist
}

fn bfs(maze: &Maze, sources: impl IntoIterator<Item = usize>) -> Vec<u32> {
    bfs_grid(maze.cells(), maze.width(), sources)
}

fn to_options(dist: Vec<u32>) -> Vec<Option<u32>> {
    dist.into_iter().map(|d| (d != u32::MAX).then_some(d)).collect()
}

impl Maze {
    /// Number of passable 4-neighbours of cell `index`.
    pub fn degree(&self, index: usize) -> usize {
        Action::ALL.iter().filter(|&&a| self.neighbor(index, a).is_some()).count()
    }

    /// Per cell, the fewest moves to the nearest goal (`Some(0)` on goals); `None` for walls and
    /// for cells from which no goal can be reached.
    pub fn distance_to_goal(&self) -> Vec<Option<u32>> {
        to_options(self.goal_distances_raw())
    }

    pub(crate) fn goal_distances_raw(&self) -> Vec<u32> {
        bfs(self, self.goals())
    }

    /// Per cell, the fewest moves from cell `from`; `None` for walls and unreachable cells (all
    /// `None` when `from` is a wall or outside the grid).
    pub fn distances_from(&self, from: usize) -> Vec<Option<u32>> {
        to_options(bfs(self, [from]))
    }

    /// One shortest path from the start to the nearest goal, both included (so it has
    /// `shortest_path + 1` cells); `None` when no goal is reachable. Deterministic: from each cell
    /// it takes the first action, in the order up, down, left, right, that gets one step closer.
    pub fn shortest_path_cells(&self) -> Option<Vec<usize>> {
        let dist = self.goal_distances_raw();
        let mut at = self.start();
        let mut d = *dist.get(at)?;
        if d == u32::MAX {
            return None;
        }
        let mut path = Vec::with_capacity(d as usize + 1);
        path.push(at);
        while d > 0 {
            at = Action::ALL.iter().filter_map(|&a| self.neighbor(at, a)).find(|&n| dist[n] == d - 1)?;
            path.push(at);
            d -= 1;
        }
        Some(path)
    }

    /// The paper's Table 2 metrics (see [`Metrics`]).
    pub fn metrics(&self) -> Metrics {
        let cells = self.len();
        let passable = self.cells().iter().filter(|c| c.is_passable()).count();
        let walls = cells - passable;
        let mut degree_sum = 0usize;
        let mut dead_ends = 0usize;
        for i in 0..cells {
            if self.cells()[i] != Cell::Wall {
                let d = self.degree(i);
                degree_sum += d;
                dead_ends += usize::from(d == 1);
            }
        }
        let reachable_cells = bfs(self, [self.start()]).iter().filter(|&&d| d != u32::MAX).count();
        let shortest = self.goal_distances_raw()[self.start()];
        Metrics {
            width: self.width(),
            height: self.height(),
            wall_density: walls as f64 / cells as f64,
            open_ratio: passable as f64 / cells as f64,
            branching_factor: if passable == 0 { 0.0 } else { degree_sum as f64 / passable as f64 },
            shortest_path: (shortest != u32::MAX).then_some(shortest),
            dead_ends,
            reachable_cells,
            walls,
            passable,
        }
    }
}
