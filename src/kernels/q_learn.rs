//! Host wrapper of `shaders/q_learn.wgsl` (mirror: [`super::cpu::q_learn`]): agents, Q-tables and
//! learning curves in device memory; the host writes the step count, dispatches, and reads back
//! agent states (64 bytes an agent) after each dispatch, Q-tables and curves only at the end.
//!
//! Q-tables grow as agents x cells x 16 bytes. A batch whose tables would pass the device's
//! storage binding limit runs in chunks with their own buffers; results do not change, since each
//! agent's draws depend only on its own seed and stream.

use super::exec::{params_block, words, Exec};
use super::gpu::Part;
use super::layout::{AgentParams, AgentState, QParams};
use super::table::bind::q_learn::{agents as AGENTS, curve as CURVE, q_table as Q, state as STATE, Named};
use super::table::Q_LEARN;
use super::{Device, MazeSet};
use crate::error::Result;

/// Steps per GPU dispatch at most. llvmpipe silently stops a shader's loops once they have run
/// 65535 iterations in all (measured: a 2^20-step dispatch "ran" at 1e10 steps/s, and 16384-step
/// dispatches lost steps once tie-breaking and greedy-path loops added their iterations), and long
/// dispatches trip driver watchdogs elsewhere; larger `run` requests are split. At 65536 agents a
/// 4096-step dispatch is still 2.7e8 agent-steps, so the split costs nothing measurable.
pub const MAX_STEPS_PER_DISPATCH: u32 = 4096;

/// What the kernel's buffers hold at the start, built on the host.
#[derive(Clone, Debug)]
pub struct QLearnData {
    /// The batch's mazes.
    pub set: MazeSet,
    /// The settings the batch shares (`k_steps` and `row_width` are set per dispatch).
    pub params: QParams,
    /// One entry per agent.
    pub agents: Vec<AgentParams>,
    /// `recip[t] = 1 / t`, for adaptive alpha's mean |dQ| (at least one entry).
    pub recip: Vec<f32>,
    /// Initial agent states.
    pub state: Vec<AgentState>,
    /// Initial Q-tables, `params.cells` entries per agent.
    pub q: Vec<[f32; 4]>,
    /// Learning curves, `params.curve_len` slots of `[steps, return bits]` per agent.
    pub curve: Vec<[u32; 2]>,
}

/// The q_learn kernel's buffers on a device.
#[derive(Debug)]
pub struct QLearn {
    exec: Exec,
    params: QParams,
    /// Steps per dispatch at most on this device (see [`MAX_STEPS_PER_DISPATCH`]).
    steps_cap: u32,
}

impl QLearn {
    /// Uploads `data`, at most `max_chunk` agents per GPU chunk (`usize::MAX`: as the binding
    /// limit allows; tests cross chunk boundaries with small values).
    pub fn new(device: &Device, data: QLearnData, max_chunk: usize) -> Result<Self> {
        let n = data.agents.len();
        let cells = data.params.cells as u64;
        let curve_len = data.params.curve_len as u64;
        // On llvmpipe every loop iteration counts toward its limit: a step may add up to 4
        // tie-breaking iterations and, at a checked episode end, a greedy walk of up to
        // min(shortest, cells) more. Size dispatches so that even one episode per step stays under.
        let walk = if data.params.check_every > 0 { longest_walk(&data.set) } else { 0 };
        let steps_cap = match device {
            Device::Cpu => u32::MAX,
            d if d.is_software() => (60_000 / (5 + walk)).clamp(1, MAX_STEPS_PER_DISPATCH),
            _ => MAX_STEPS_PER_DISPATCH,
        };
        // Moved, not copied: the Q-tables are most of a large batch's memory.
        let host = Named {
            params: params_block::<QParams>(),
            descs: words(data.set.descs),
            trans: data.set.trans,
            open_cells: data.set.open,
            agents: words(data.agents),
            recip: words(data.recip),
            state: words(data.state),
            q_table: words(data.q),
            curve: words(data.curve),
        };
        let stride = |w: u64| Part::stride(w, n);
        let parts = Named {
            params: Part::Shared,
            descs: Part::Shared,
            trans: Part::Shared,
            open_cells: Part::Shared,
            agents: stride(16),
            recip: Part::Shared,
            state: stride(16),
            q_table: stride(cells * 4),
            curve: stride(curve_len * 2),
        };
        let (host, parts) = (host.into_vec(), parts.into_vec());
        let exec = Exec::new(device, &Q_LEARN, host, parts, &[], n, max_chunk)?;
        Ok(Self { exec, params: data.params, steps_cap })
    }

    /// The device.
    pub fn device(&self) -> &Device {
        self.exec.device()
    }

    /// Up to `k` steps for every agent that has episodes left.
    pub fn run(&mut self, k: u32) -> Result<()> {
        let mut done = 0;
        while done < k {
            let kk = (k - done).min(self.steps_cap);
            let p = QParams { k_steps: kk, ..self.params };
            self.exec.dispatch(|span| {
                let params = QParams { n_agents: span.n, row_width: span.row_width, ..p };
                bytemuck::cast_slice(&[params]).to_vec()
            })?;
            done += kk;
        }
        Ok(())
    }

    /// Agent states (a readback on a GPU).
    pub fn states(&self) -> Result<Vec<AgentState>> {
        self.exec.read_as(STATE)
    }

    /// Replaces every agent's parameters (a new budget or new settings between dispatches).
    pub fn write_agents(&mut self, agents: &[AgentParams]) -> Result<()> {
        self.exec.write(AGENTS, bytemuck::cast_slice(agents))
    }

    /// Replaces every agent's state (to wake agents paused at a boundary, or restore them).
    pub fn write_states(&mut self, states: &[AgentState]) -> Result<()> {
        self.exec.write(STATE, bytemuck::cast_slice(states))
    }

    /// Copies agent `src`'s Q-table onto agent `dst`'s for every pair (the `copy_items` kernel).
    pub fn copy_tables(&mut self, pairs: &[(usize, usize)]) -> Result<()> {
        self.exec.copy_items(Q, pairs)
    }

    /// All Q-tables, `[agents][cells][4]`.
    pub fn q_tables(&self) -> Result<Vec<[f32; 4]>> {
        self.exec.read_as(Q)
    }

    /// All Q-tables, as [`Self::q_tables`], ending the kernel: on the CPU the tables themselves,
    /// moved out rather than copied.
    pub fn into_q_tables(self) -> Result<Vec<[f32; 4]>> {
        self.exec.into_binding(Q)
    }

    /// All learning curves, `[agents][curve_len]` of `[steps, return bits]`.
    pub fn curves(&self) -> Result<Vec<[u32; 2]>> {
        self.exec.read_as(CURVE)
    }
}

/// The longest greedy walk a convergence check may take in any maze of `set` (`min(shortest,
/// cells)`; 0 when no maze has a reachable goal).
pub fn longest_walk(set: &MazeSet) -> u32 {
    set.descs.iter().map(|d| d.shortest.min(d.cells)).filter(|&w| w != u32::MAX).max().unwrap_or(0)
}
