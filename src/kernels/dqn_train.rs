//! Host wrapper of `shaders/dqn_train.wgsl` (CPU side: [`super::cpu::dqn_train`]): networks,
//! optimiser state, replay memories and learning curves in device memory, one workgroup per agent;
//! the host writes the step count, dispatches, and reads back agent states (96 bytes an agent)
//! after each dispatch, the rest at the end.
//!
//! A batch whose buffers would pass the storage binding limit runs in chunks of agents with their
//! own buffers (network and replay offsets rebased to the chunk); results do not change, since an
//! agent's draws depend only on its own seed and stream.

use std::borrow::Cow;

use super::cpu::dqn_train::mirror::chunk_passes;
use super::cpu::dqn_train::{net_region_len, NetLayout, REPLAY_WORDS};
use super::exec::{params_block, words, Exec};
use super::gpu::{Part, Rebase};
use super::layout::{DqnAgentParams, DqnAgentState, DqnParams, DQN_THREADS, ENC_ONEHOT, FLAG_DOUBLE_Q};
use super::q_learn::longest_walk;
use super::table::bind::dqn_train::{
    agents as AGENTS, curve as CURVE, net as NET, replay as REPLAY, state as STATE, Named,
};
use super::table::{Kernel, DQN_TRAIN, DQN_TRAIN_MIRROR, WORKGROUP};
use super::{Device, MazeSet};
use crate::error::{Error, Result};

/// Environment steps per GPU dispatch at most (each step may be a gradient step of a minibatch).
pub const MAX_STEPS_PER_DISPATCH: u32 = 256;

/// Loop iterations a software-adapter dispatch may plan for (llvmpipe stops at about 65535).
const SOFTWARE_LOOP_BUDGET: u64 = 30_000;

/// What the kernel's buffers hold at the start, built on the host.
#[derive(Clone, Debug)]
pub struct DqnTrainData {
    /// The batch's mazes.
    pub set: MazeSet,
    /// The settings the batch shares (`k_steps` and `row_groups` are set per dispatch).
    pub params: DqnParams,
    /// Dense encodings' feature table (`in_dim` f32s per cell, `params.cells` cells per maze; one
    /// unused entry for one-hot).
    pub feat: Vec<f32>,
    /// One entry per agent, with its network and replay regions' offsets.
    pub agents: Vec<DqnAgentParams>,
    /// Initial agent states.
    pub state: Vec<DqnAgentState>,
    /// Every agent's network region (online, target, gradient, then Adam's m and v), in order.
    pub net: Vec<f32>,
    /// Every agent's replay memory (`capacity` then `holdout` transitions), in order.
    pub replay: Vec<u32>,
    /// Learning curves, `params.curve_len` slots of `[steps, return, loss sum, updates]` per agent.
    pub curve: Vec<[u32; 4]>,
}

/// Loop iterations one agent's environment step may cost a kernel thread, at most (llvmpipe
/// silently ends a shader's loops after about 65535 iterations in all; see [`super::q_learn`]):
/// every loop of the kernel with its inner loops, items shared out among `DQN_THREADS` threads,
/// for an environment step that trains and ends an episode with a greedy walk of `walk` steps.
fn loop_cost(p: &DqnParams, ap: &DqnAgentParams, walk: u32) -> u64 {
    let items = |n: u64| n.div_ceil(DQN_THREADS as u64);
    let (h, b) = (ap.hidden as u64, ap.batch as u64);
    let onehot = p.encoding == ENC_ONEHOT;
    let d = if onehot { 0 } else { p.in_dim as u64 };
    let l = NetLayout::new(p.in_dim, ap.hidden);
    let (nk, nk1) = (h.div_ceil(4), (h + 4) / 4);
    // Loops of four (a tile's lanes) are unrolled by the compiler and cost no iteration.
    let forward = |n: u64| {
        let nr = n.div_ceil(4);
        items(nr * nk) * (2 + 4 * d + h) + items(nr) * (1 + h)
    };
    // Sums over a chunk's samples run over blocks of four (a vec4 of four samples' values).
    let backward = |n: u64| {
        let rows = if onehot { items(n * nk) * (1 + n) } else { items(d.div_ceil(4) * nk) * (1 + n) };
        let blocks = 1 + n.div_ceil(4);
        items(n)
            + items(n * h)
            + items(h + 1) * blocks
            + items(n.div_ceil(4) * nk) * (1 + h)
            + (items(nk1 * nk) + items((h + 1) * nk)) * blocks
            + items(nk) * blocks
            + rows
    };
    let bp = b.div_ceil(4) * 4;
    let np = if ap.flags & FLAG_DOUBLE_Q != 0 { 3 } else { 2 } * bp;
    let per = chunk_passes(np as usize, h as usize) as u64;
    let (mut passes, mut p0) = (0, 0);
    while p0 < np {
        let p1 = (p0 + per).min(np);
        let samples = p1.saturating_sub(np - bp).min(b).saturating_sub(p0.saturating_sub(np - bp).min(b));
        passes += forward(p1 - p0) + backward(samples);
        p0 = p1;
    }
    let lists = if onehot { items(b) * (1 + b) } else { 0 };
    let dense = if onehot { (l.len - l.b1) as u64 } else { l.len as u64 };
    let grad_step = items(bp) * (2 + ap.n_step as u64)
        + lists
        + passes
        + b
        + items(dense)
        + items(b * h)
        + items(l.len as u64);
    let one = forward(1);
    one + 4 + ap.updates_per_step as u64 * grad_step + walk as u64 * one
}

/// The dqn_train kernel's buffers on a device.
#[derive(Debug)]
pub struct DqnTrain {
    exec: Exec,
    params: DqnParams,
    steps_cap: u32,
}

impl DqnTrain {
    /// Uploads `data`, at most `max_chunk` agents per GPU chunk (`usize::MAX`: as the binding
    /// limits allow; tests cross chunk boundaries with small values).
    pub fn new(device: &Device, data: DqnTrainData, max_chunk: usize) -> Result<Self> {
        Self::with_kernel(device, data, max_chunk, &DQN_TRAIN)
    }

    /// `data` on the CPU through the plain mirror of the kernel
    /// ([`super::cpu::dqn_train::mirror`]) instead of the fast path: the reference the parity
    /// tests compare both devices with.
    pub fn reference(data: DqnTrainData) -> Result<Self> {
        Self::with_kernel(&Device::Cpu, data, usize::MAX, &DQN_TRAIN_MIRROR)
    }

    fn with_kernel(
        device: &Device,
        data: DqnTrainData,
        max_chunk: usize,
        kernel: &'static Kernel,
    ) -> Result<Self> {
        let p = data.params;
        let n = data.agents.len();
        let mut steps_cap = u32::MAX;
        if let Some(ctx) = device.gpu_context() {
            steps_cap = MAX_STEPS_PER_DISPATCH;
            if ctx.is_software() {
                let walk = if p.check_every > 0 { longest_walk(&data.set) } else { 0 };
                let worst = data.agents.iter().map(|ap| loop_cost(&p, ap, walk)).max().unwrap_or(1);
                if worst > 60_000 {
                    return Err(Error::setting(
                        "backend",
                        format!(
                            "one step of these networks needs about {worst} shader loop iterations, more than the \
                             software adapter runs in one dispatch (65535); use --backend cpu or a smaller \
                             --batch-size / --hidden"
                        ),
                    ));
                }
                // Half the limit: `loop_cost` leaves out the few loops of the environment side
                // (tie-breaking, the episode's end), and an undercount loses steps silently.
                // Measured: 200-step dispatches of h = 30, batch 64 networks on the paper maze
                // stopped after 111 steps (48 gradient steps), where the estimate of a gradient
                // step without the target copy is 1,340 iterations (65,535 / 48 = 1,365).
                steps_cap =
                    (SOFTWARE_LOOP_BUDGET / worst.max(1)).clamp(1, MAX_STEPS_PER_DISPATCH as u64) as u32;
            }
        }
        let offsets = |len: &dyn Fn(&DqnAgentParams) -> u64| {
            let mut off = Vec::with_capacity(n + 1);
            let mut at = 0u64;
            off.push(0);
            for ap in &data.agents {
                at += len(ap);
                off.push(at);
            }
            off
        };
        let net_off = offsets(&|ap| net_region_len(&p, ap) as u64);
        let replay_off = offsets(&|ap| REPLAY_WORDS as u64 * (ap.capacity + ap.holdout) as u64);
        let host = Named {
            params: params_block::<DqnParams>(),
            // Moved, not copied: networks and replay memories are most of a batch's memory.
            descs: words(data.set.descs),
            trans: data.set.trans,
            open_cells: data.set.open,
            feat: words(data.feat),
            agents: words(data.agents),
            state: words(data.state),
            net: words(data.net),
            replay: data.replay,
            curve: words(data.curve),
        };
        let words = |w: usize| Part::stride(w as u64 / 4, n);
        let parts = Named {
            params: Part::Shared,
            descs: Part::Shared,
            trans: Part::Shared,
            open_cells: Part::Shared,
            feat: Part::Shared,
            agents: words(std::mem::size_of::<DqnAgentParams>()),
            state: words(std::mem::size_of::<DqnAgentState>()),
            net: Part::Items(net_off),
            replay: Part::Items(replay_off),
            curve: Part::stride(p.curve_len as u64 * 4, n),
        };
        let (host, parts) = (host.into_vec(), parts.into_vec());
        let word = |bytes: usize| bytes / 4;
        let rebase = [
            Rebase {
                binding: AGENTS,
                word: word(std::mem::offset_of!(DqnAgentParams, net_offset)),
                of: NET,
                unit: 1,
            },
            Rebase {
                binding: AGENTS,
                word: word(std::mem::offset_of!(DqnAgentParams, replay_offset)),
                of: REPLAY,
                unit: REPLAY_WORDS as u64,
            },
        ];
        let exec = Exec::new(device, kernel, host, parts, &rebase, n, max_chunk)?;
        Ok(Self { exec, params: p, steps_cap })
    }

    /// The device.
    pub fn device(&self) -> &Device {
        self.exec.device()
    }

    /// Up to `k` environment steps for every agent that has episodes left.
    pub fn run(&mut self, k: u32) -> Result<()> {
        let mut done = 0;
        while done < k {
            let kk = (k - done).min(self.steps_cap);
            let p = DqnParams { k_steps: kk, ..self.params };
            self.exec.dispatch(|span| {
                let params = DqnParams { n_agents: span.n, row_groups: span.row_width / WORKGROUP, ..p };
                bytemuck::cast_slice(&[params]).to_vec()
            })?;
            done += kk;
        }
        Ok(())
    }

    /// Agent states (a readback on a GPU).
    pub fn states(&self) -> Result<Vec<DqnAgentState>> {
        self.exec.read_as(STATE)
    }

    /// Replaces every agent's parameters (`net_offset` and `replay_offset` as the batch laid
    /// them out; a GPU chunk rebases them as at construction).
    pub fn write_agents(&mut self, agents: &[DqnAgentParams]) -> Result<()> {
        self.exec.write(AGENTS, bytemuck::cast_slice(agents))
    }

    /// Replaces every agent's state (to wake agents paused at a boundary, or restore them).
    pub fn write_states(&mut self, states: &[DqnAgentState]) -> Result<()> {
        self.exec.write(STATE, bytemuck::cast_slice(states))
    }

    /// Copies network `src`'s region (online and target networks, optimiser moments) onto network
    /// `dst`'s for every pair (the `copy_items` kernel).
    pub fn copy_nets(&mut self, pairs: &[(usize, usize)]) -> Result<()> {
        self.exec.copy_items(NET, pairs)
    }

    /// The whole network buffer (regions at each agent's `net_offset`): borrowed on the CPU, a
    /// readback on a GPU (so measuring a batch needs no second copy of its networks).
    pub fn nets(&self) -> Result<Cow<'_, [f32]>> {
        self.exec.borrow_as(NET)
    }

    /// The whole replay buffer (regions at each agent's `replay_offset`, in transitions), borrowed
    /// on the CPU as [`Self::nets`].
    pub fn replay(&self) -> Result<Cow<'_, [u32]>> {
        self.exec.borrow_as(REPLAY)
    }

    /// All learning curves, `[agents][curve_len]` of `[steps, return bits, loss-sum bits, updates]`.
    pub fn curves(&self) -> Result<Vec<[u32; 4]>> {
        self.exec.read_as(CURVE)
    }

    /// Seconds each agent's own computation took, where agents are timed one by one (the CPU).
    pub fn agent_seconds(&self) -> Option<Vec<f64>> {
        self.exec.item_seconds().map(<[f64]>::to_vec)
    }
}
