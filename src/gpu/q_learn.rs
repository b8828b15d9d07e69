//! Host side of `shaders/q_learn.wgsl`: agents, Q-tables and learning curves in device memory;
//! the host writes the step count, dispatches, and reads back agent states (64 bytes an agent)
//! after each dispatch, Q-tables and curves only at the end.
//!
//! Q-tables grow as agents x cells x 16 bytes. A batch whose tables would pass the device's
//! storage binding limit is split into chunks with their own buffers and dispatches; results do
//! not change, since each agent's draws depend only on its own seed and stream.

use std::sync::Arc;

use super::{shaders, GpuContext};
use crate::error::{Error, Result};
use crate::layout::{AgentState, QParams};
use crate::qlearn::{QBackend, QBatchData};

/// Steps per dispatch at most. llvmpipe silently stops a shader's loops once they have run
/// 65535 iterations in all (measured: a 2^20-step dispatch "ran" at 1e10 steps/s, and 16384-step
/// dispatches lost steps once tie-breaking and greedy-path loops added their iterations), and long
/// dispatches trip driver watchdogs elsewhere; larger `run` requests are split. At 65536 agents a
/// 4096-step dispatch is still 2.7e8 agent-steps, so the split costs nothing measurable.
pub const MAX_STEPS_PER_DISPATCH: u32 = 4096;

struct Chunk {
    n: usize,
    params: wgpu::Buffer,
    state: wgpu::Buffer,
    q: wgpu::Buffer,
    curve: wgpu::Buffer,
    bind: wgpu::BindGroup,
}

/// Q-learning agents on the GPU.
pub struct GpuQBatch {
    ctx: Arc<GpuContext>,
    params: QParams,
    pipeline: Arc<wgpu::ComputePipeline>,
    chunks: Vec<Chunk>,
    /// Steps per dispatch at most on this adapter (see [`MAX_STEPS_PER_DISPATCH`]).
    steps_cap: u32,
    // Kept alive for the bind groups.
    _shared: Vec<wgpu::Buffer>,
}

impl std::fmt::Debug for GpuQBatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuQBatch")
            .field("agents", &self.params.n_agents)
            .field("chunks", &self.chunks.len())
            .finish()
    }
}

impl GpuQBatch {
    pub fn new(ctx: Arc<GpuContext>, data: QBatchData) -> Result<Self> {
        Self::with_chunk_limit(ctx, data, usize::MAX)
    }

    /// Like [`Self::new`] with at most `max_chunk` agents per chunk (tests cross chunk boundaries
    /// with this; normally the binding limit decides).
    pub fn with_chunk_limit(ctx: Arc<GpuContext>, data: QBatchData, max_chunk: usize) -> Result<Self> {
        let pipeline = ctx.pipeline(&shaders::Q_LEARN)?;
        let cells = data.params.cells as u64;
        let curve_len = data.params.curve_len as u64;
        let per_agent_max = (cells * 16).max(curve_len * 8).max(64);
        let fit = (ctx.max_binding() / per_agent_max) as usize;
        if fit == 0 {
            return Err(Error::TooLarge(format!(
                "one agent's Q-table ({} bytes) passes {}'s storage binding limit of {} bytes; use a smaller maze",
                cells * 16,
                ctx.adapter.name,
                ctx.max_binding()
            )));
        }
        let chunk_agents = fit.min(max_chunk.max(1));
        let descs = ctx.storage_buffer("mazerl.maze_descs", bytemuck::cast_slice(&data.set.descs), false)?;
        let trans = ctx.storage_buffer("mazerl.maze_trans", bytemuck::cast_slice(&data.set.trans), false)?;
        let open = ctx.storage_buffer("mazerl.maze_open", bytemuck::cast_slice(&data.set.open), false)?;
        let recip = ctx.storage_buffer("mazerl.q_recip", bytemuck::cast_slice(&data.recip), false)?;
        let n = data.agents.len();
        let mut chunks = Vec::new();
        let mut start = 0;
        while start < n {
            let len = chunk_agents.min(n - start);
            let end = start + len;
            let params = ctx.uniform_buffer("mazerl.q_params", std::mem::size_of::<QParams>() as u64);
            let agents =
                ctx.storage_buffer("mazerl.q_agents", bytemuck::cast_slice(&data.agents[start..end]), false)?;
            let state =
                ctx.storage_buffer("mazerl.q_state", bytemuck::cast_slice(&data.state[start..end]), true)?;
            let q_range = start * cells as usize..end * cells as usize;
            let q = ctx.storage_buffer("mazerl.q_table", bytemuck::cast_slice(&data.q[q_range]), true)?;
            let curve = ctx.zeroed_buffer("mazerl.q_curve", len as u64 * curve_len * 8, true)?;
            let entries = [&params, &descs, &trans, &open, &agents, &recip, &state, &q, &curve];
            let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("mazerl.q_learn"),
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
            // The bind group keeps the agents buffer alive.
            chunks.push(Chunk { n: len, params, state, q, curve, bind });
            start = end;
        }
        ctx.check().map_err(|e| match e {
            Error::Gpu(msg) if msg.to_lowercase().contains("memory") => Error::TooLarge(format!(
                "the GPU could not allocate the batch ({:.1} MiB of Q-tables): {msg}; use fewer agents",
                (n as u64 * cells * 16) as f64 / 1048576.0
            )),
            other => other,
        })?;
        // On llvmpipe every loop iteration counts toward its limit: a step may add up to 4
        // tie-breaking iterations and, at a checked episode end, a greedy walk of up to
        // min(shortest, cells) more. Size dispatches so that even one episode per step stays under.
        let walk = if data.params.check_every > 0 {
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
        let steps_cap = if ctx.is_software() {
            (60_000 / (5 + walk)).clamp(1, MAX_STEPS_PER_DISPATCH)
        } else {
            MAX_STEPS_PER_DISPATCH
        };
        Ok(Self {
            ctx,
            params: data.params,
            pipeline,
            chunks,
            steps_cap,
            _shared: vec![descs, trans, open, recip],
        })
    }

    fn read<T: bytemuck::Pod>(&self, pick: impl Fn(&Chunk) -> (&wgpu::Buffer, u64)) -> Result<Vec<T>> {
        let mut out = Vec::new();
        for chunk in &self.chunks {
            let (buf, bytes) = pick(chunk);
            out.extend(bytemuck::pod_collect_to_vec::<u8, T>(&self.ctx.read_buffer(buf, bytes)?));
        }
        Ok(out)
    }
}

impl QBackend for GpuQBatch {
    fn run(&mut self, k: u32) -> Result<()> {
        let mut done = 0;
        while done < k {
            let kk = (k - done).min(self.steps_cap);
            self.dispatch(kk)?;
            done += kk;
        }
        Ok(())
    }

    fn states(&mut self) -> Result<Vec<AgentState>> {
        self.read(|c| (&c.state, c.n as u64 * 64))
    }

    fn q_tables(&mut self) -> Result<Vec<[f32; 4]>> {
        let cells = self.params.cells as u64;
        self.read(|c| (&c.q, c.n as u64 * cells * 16))
    }

    fn curves(&mut self) -> Result<Vec<[u32; 2]>> {
        let len = self.params.curve_len as u64;
        self.read(|c| (&c.curve, c.n as u64 * len * 8))
    }

    fn backend(&self) -> &'static str {
        "gpu"
    }

    fn device_name(&self) -> String {
        self.ctx.adapter.name.clone()
    }
}

impl GpuQBatch {
    /// One dispatch of `k` steps per chunk.
    fn dispatch(&self, k: u32) -> Result<()> {
        let ctx = &self.ctx;
        for chunk in &self.chunks {
            let (_, _, row_width) = ctx.grid(chunk.n as u32);
            let params = QParams { n_agents: chunk.n as u32, k_steps: k, row_width, ..self.params };
            ctx.queue.write_buffer(&chunk.params, 0, bytemuck::bytes_of(&params));
            ctx.dispatch(&self.pipeline, &chunk.bind, chunk.n as u32, "mazerl.q_learn");
        }
        ctx.check()
    }
}
