//! Host side of `shaders/dqn_train.wgsl`: networks, optimiser state, replay memories and learning
//! curves in device memory, one workgroup per agent; the host writes the step count, dispatches,
//! and reads back agent states (96 bytes an agent) after each dispatch, the rest at the end.
//!
//! A batch whose buffers would pass the storage binding limit is split into chunks of agents with
//! their own buffers (offsets rebased to the chunk); results do not change, since an agent's draws
//! depend only on its own seed and stream.

use std::sync::Arc;

use super::{shaders, GpuContext, WORKGROUP};
use crate::dqn::{net_region_len, DqnBackend, DqnBatchData, NetLayout, ENC_ONEHOT};
use crate::error::{Error, Result};
use crate::layout::{DqnAgentState, DqnParams};

/// Environment steps per dispatch at most (each step may be a gradient step of a whole minibatch).
pub const MAX_STEPS_PER_DISPATCH: u32 = 256;

/// Loop iterations a software-adapter dispatch may plan for (llvmpipe stops at about 65535).
const SOFTWARE_LOOP_BUDGET: u64 = 30_000;

struct Chunk {
    n: usize,
    params: wgpu::Buffer,
    state: wgpu::Buffer,
    net: wgpu::Buffer,
    net_len: u64,
    replay: wgpu::Buffer,
    replay_len: u64,
    curve: wgpu::Buffer,
    bind: wgpu::BindGroup,
}

/// DQN agents on the GPU.
pub struct GpuDqnBatch {
    ctx: Arc<GpuContext>,
    params: DqnParams,
    pipeline: Arc<wgpu::ComputePipeline>,
    chunks: Vec<Chunk>,
    steps_cap: u32,
    _shared: Vec<wgpu::Buffer>,
}

impl std::fmt::Debug for GpuDqnBatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuDqnBatch")
            .field("agents", &self.params.n_agents)
            .field("chunks", &self.chunks.len())
            .finish()
    }
}

/// Loop iterations one agent's environment step may cost a kernel thread, at most (llvmpipe
/// silently ends a shader's loops after about 65535 iterations in all; see `gpu::q_learn`).
fn loop_cost(p: &DqnParams, hidden: u32, batch: u32, n_step: u32, walk: u32) -> u64 {
    let l = NetLayout::new(p.in_dim, hidden);
    let h = hidden as u64;
    let dense = if p.encoding == ENC_ONEHOT { 0 } else { p.in_dim as u64 };
    let forward = 2 * h + dense;
    let per_sample = 3 * forward + 2 * h + dense + n_step as u64;
    let b = batch as u64;
    let net_loops = 4 * (l.len as u64).div_ceil(WORKGROUP as u64);
    forward + b * per_sample + b * b + b + net_loops + walk as u64 * forward
}

impl GpuDqnBatch {
    pub fn new(ctx: Arc<GpuContext>, data: DqnBatchData) -> Result<Self> {
        Self::with_chunk_limit(ctx, data, usize::MAX)
    }

    /// Like [`Self::new`] with at most `max_chunk` agents per chunk (tests cross chunk boundaries
    /// with this; normally the binding limit decides).
    pub fn with_chunk_limit(ctx: Arc<GpuContext>, data: DqnBatchData, max_chunk: usize) -> Result<Self> {
        let pipeline = ctx.pipeline(&shaders::DQN_TRAIN)?;
        let p = data.params;
        let limit = ctx.max_binding();
        let descs = ctx.storage_buffer("mazerl.maze_descs", bytemuck::cast_slice(&data.set.descs), false)?;
        let trans = ctx.storage_buffer("mazerl.maze_trans", bytemuck::cast_slice(&data.set.trans), false)?;
        let open = ctx.storage_buffer("mazerl.maze_open", bytemuck::cast_slice(&data.set.open), false)?;
        let feat = ctx.storage_buffer("mazerl.dqn_features", bytemuck::cast_slice(&data.feat), false)?;
        let n = data.agents.len();
        let curve_bytes = p.curve_len as u64 * 16;
        let mut chunks = Vec::new();
        let mut start = 0;
        while start < n {
            // As many agents as fit every binding.
            let (mut end, mut net_len, mut replay_len) = (start, 0u64, 0u64);
            while end < n && end - start < max_chunk.max(1) {
                let ap = &data.agents[end];
                let nl = net_region_len(&p, ap) as u64;
                let rl = crate::dqn::REPLAY_WORDS as u64 * (ap.capacity + ap.holdout) as u64;
                let fits = (net_len + nl) * 4 <= limit
                    && (replay_len + rl) * 4 <= limit
                    && (end - start + 1) as u64 * curve_bytes <= limit;
                if !fits {
                    break;
                }
                net_len += nl;
                replay_len += rl;
                end += 1;
            }
            if end == start {
                return Err(Error::TooLarge(format!(
                    "one DQN agent ({} bytes of networks and optimiser state) passes {}'s storage binding limit of \
                     {limit} bytes; use a smaller maze, --encoding sensors, or a smaller --buffer",
                    net_region_len(&p, &data.agents[start]) * 4,
                    ctx.adapter.name
                )));
            }
            let net_from = data.agents[start].net_offset as usize;
            let replay_from = data.agents[start].replay_offset as usize;
            let agents: Vec<_> = data.agents[start..end]
                .iter()
                .map(|ap| crate::layout::DqnAgentParams {
                    net_offset: ap.net_offset - net_from as u32,
                    replay_offset: ap.replay_offset - replay_from as u32,
                    ..*ap
                })
                .collect();
            let len = end - start;
            let params = ctx.uniform_buffer("mazerl.dqn_params", std::mem::size_of::<DqnParams>() as u64);
            let agents = ctx.storage_buffer("mazerl.dqn_agents", bytemuck::cast_slice(&agents), false)?;
            let state =
                ctx.storage_buffer("mazerl.dqn_state", bytemuck::cast_slice(&data.state[start..end]), true)?;
            let net = ctx.storage_buffer(
                "mazerl.dqn_net",
                bytemuck::cast_slice(&data.net[net_from..net_from + net_len as usize]),
                true,
            )?;
            let replay = ctx.zeroed_buffer("mazerl.dqn_replay", replay_len.max(1) * 4, true)?;
            let curve = ctx.zeroed_buffer("mazerl.dqn_curve", len as u64 * curve_bytes, true)?;
            let entries = [&params, &descs, &trans, &open, &feat, &agents, &state, &net, &replay, &curve];
            let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("mazerl.dqn_train"),
                layout: &pipeline.get_bind_group_layout(0),
                entries: &entries
                    .iter()
                    .enumerate()
                    .map(|(b, buf)| wgpu::BindGroupEntry {
                        binding: b as u32,
                        resource: buf.as_entire_binding(),
                    })
                    .collect::<Vec<_>>(),
            });
            chunks.push(Chunk { n: len, params, state, net, net_len, replay, replay_len, curve, bind });
            start = end;
        }
        ctx.check().map_err(|e| match e {
            Error::Gpu(msg) if msg.to_lowercase().contains("memory") => Error::TooLarge(format!(
                "the GPU could not allocate the batch ({:.1} MiB of networks): {msg}; use fewer agents",
                data.net.len() as f64 * 4.0 / 1048576.0
            )),
            other => other,
        })?;
        let walk = if p.check_every > 0 {
            data.set
                .descs
                .iter()
                .map(|d| d.shortest.min(d.cells))
                .filter(|&w| w != u32::MAX)
                .max()
                .unwrap_or(0)
        } else {
            0
        };
        let worst = data
            .agents
            .iter()
            .map(|ap| loop_cost(&p, ap.hidden, ap.batch * ap.updates_per_step, ap.n_step, walk))
            .max()
            .unwrap_or(1);
        // Half the limit: `loop_cost` is an estimate, and it was measured to undercount by about 20%
        // (two-step targets, hidden 8, batch 8: results went wrong from ~75 steps per dispatch
        // where it allowed 82; `tests/dqn_parity.rs` stop_at_converged catches it).
        let steps_cap = if ctx.is_software() {
            (SOFTWARE_LOOP_BUDGET / worst.max(1)).clamp(1, MAX_STEPS_PER_DISPATCH as u64) as u32
        } else {
            MAX_STEPS_PER_DISPATCH
        };
        if ctx.is_software() && worst > 60_000 {
            return Err(Error::setting(
                "--backend",
                format!(
                    "one step of these networks needs about {worst} shader loop iterations, more than the software \
                     adapter runs in one dispatch (65535); use --backend cpu or a smaller --batch-size / --hidden"
                ),
            ));
        }
        Ok(Self { ctx, params: p, pipeline, chunks, steps_cap, _shared: vec![descs, trans, open, feat] })
    }

    fn read<T: bytemuck::Pod>(&self, pick: impl Fn(&Chunk) -> (&wgpu::Buffer, u64)) -> Result<Vec<T>> {
        let mut out = Vec::new();
        for chunk in &self.chunks {
            let (buf, bytes) = pick(chunk);
            out.extend(bytemuck::pod_collect_to_vec::<u8, T>(&self.ctx.read_buffer(buf, bytes)?));
        }
        Ok(out)
    }

    /// One dispatch of `k` steps per chunk.
    fn dispatch(&self, k: u32) -> Result<()> {
        let ctx = &self.ctx;
        for chunk in &self.chunks {
            let invocations = chunk.n as u32 * WORKGROUP;
            let (_, _, row_width) = ctx.grid(invocations);
            let params = DqnParams {
                n_agents: chunk.n as u32,
                k_steps: k,
                row_groups: row_width / WORKGROUP,
                ..self.params
            };
            ctx.queue.write_buffer(&chunk.params, 0, bytemuck::bytes_of(&params));
            ctx.dispatch(&self.pipeline, &chunk.bind, invocations, "mazerl.dqn_train");
        }
        ctx.check()
    }
}

impl DqnBackend for GpuDqnBatch {
    fn run(&mut self, k: u32) -> Result<()> {
        let mut done = 0;
        while done < k {
            let kk = (k - done).min(self.steps_cap);
            self.dispatch(kk)?;
            done += kk;
        }
        Ok(())
    }

    fn states(&mut self) -> Result<Vec<DqnAgentState>> {
        self.read(|c| (&c.state, c.n as u64 * std::mem::size_of::<DqnAgentState>() as u64))
    }

    fn nets(&mut self) -> Result<Vec<f32>> {
        self.read(|c| (&c.net, c.net_len * 4))
    }

    fn replay(&mut self) -> Result<Vec<u32>> {
        self.read(|c| (&c.replay, c.replay_len * 4))
    }

    fn curves(&mut self) -> Result<Vec<[u32; 4]>> {
        let len = self.params.curve_len as u64;
        self.read(|c| (&c.curve, c.n as u64 * len * 16))
    }

    fn backend(&self) -> &'static str {
        "gpu"
    }

    fn device_name(&self) -> String {
        self.ctx.adapter.name.clone()
    }
}
