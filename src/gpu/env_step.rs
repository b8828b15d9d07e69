//! Host side of `shaders/env_step.wgsl`: a batch of environments whose state lives in device
//! memory. The host writes parameters, dispatches, and reads state back only when asked.
//!
//! A batch whose state would pass the device's storage binding limit is split into chunks, each
//! with its own buffers and dispatch; a chunk's RNG streams start at its first environment's index,
//! so the split never shows in the results.

use std::sync::Arc;

use super::{shaders, GpuContext};
use crate::batch::{check_actions, check_batch, Actions, BatchEnv};
use crate::env::{EnvConfig, EnvState, MazeSet, N_FIELDS};
use crate::error::{Error, Result};
use crate::layout::EnvParams;

/// Steps per dispatch at most: keeps each submission short (drivers kill very long ones) while
/// staying large enough that launch costs vanish.
const MAX_STEPS_PER_DISPATCH: u32 = 1024;

struct Chunk {
    start: usize,
    n: usize,
    params: wgpu::Buffer,
    env_maze: wgpu::Buffer,
    state: wgpu::Buffer,
    actions: wgpu::Buffer,
    actions_len: usize,
    bind: wgpu::BindGroup,
}

/// Environments on the GPU.
pub struct GpuEnvBatch {
    ctx: Arc<GpuContext>,
    set: MazeSet,
    env_maze: Vec<u32>,
    config: EnvConfig,
    pipeline: Arc<wgpu::ComputePipeline>,
    descs: wgpu::Buffer,
    trans: wgpu::Buffer,
    open: wgpu::Buffer,
    chunks: Vec<Chunk>,
}

impl std::fmt::Debug for GpuEnvBatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuEnvBatch")
            .field("envs", &self.env_maze.len())
            .field("chunks", &self.chunks.len())
            .finish()
    }
}

impl GpuEnvBatch {
    pub fn new(ctx: Arc<GpuContext>, set: MazeSet, env_maze: Vec<u32>, config: EnvConfig) -> Result<Self> {
        Self::with_chunk_limit(ctx, set, env_maze, config, usize::MAX)
    }

    /// Like [`Self::new`], with at most `max_chunk` environments per chunk (normally the device's
    /// binding limit decides; tests use this to cross chunk boundaries with small batches).
    pub fn with_chunk_limit(
        ctx: Arc<GpuContext>,
        set: MazeSet,
        env_maze: Vec<u32>,
        config: EnvConfig,
        max_chunk: usize,
    ) -> Result<Self> {
        check_batch(&set, &env_maze, &config)?;
        let pipeline = ctx.pipeline(&shaders::ENV_STEP)?;
        let descs = ctx.storage_buffer("mazerl.maze_descs", bytemuck::cast_slice(&set.descs), false)?;
        let trans = ctx.storage_buffer("mazerl.maze_trans", bytemuck::cast_slice(&set.trans), false)?;
        let open = ctx.storage_buffer("mazerl.maze_open", bytemuck::cast_slice(&set.open), false)?;
        let per_env = (N_FIELDS * 4) as u64;
        let chunk_envs =
            ((ctx.max_binding() / per_env).min(u32::MAX as u64 / 2) as usize).min(max_chunk.max(1));
        if chunk_envs == 0 {
            return Err(Error::TooLarge(
                "the device's storage binding limit is below one environment's state".into(),
            ));
        }
        let mut batch = Self { ctx, set, env_maze, config, pipeline, descs, trans, open, chunks: Vec::new() };
        let n = batch.env_maze.len();
        let mut start = 0;
        while start < n {
            let len = chunk_envs.min(n - start);
            let chunk = batch.make_chunk(start, len)?;
            batch.chunks.push(chunk);
            start += len;
        }
        batch.upload_initial()?;
        Ok(batch)
    }

    fn make_chunk(&self, start: usize, n: usize) -> Result<Chunk> {
        let ctx = &self.ctx;
        let params = ctx.uniform_buffer("mazerl.env_params", std::mem::size_of::<EnvParams>() as u64);
        let env_maze = ctx.storage_buffer(
            "mazerl.env_maze",
            bytemuck::cast_slice(&self.env_maze[start..start + n]),
            false,
        )?;
        let state = ctx.zeroed_buffer("mazerl.env_state", (N_FIELDS * 4 * n) as u64, true)?;
        let actions = ctx.zeroed_buffer("mazerl.env_actions", 4, false)?;
        let bind = self.bind_group(&params, &env_maze, &state, &actions);
        Ok(Chunk { start, n, params, env_maze, state, actions, actions_len: 1, bind })
    }

    fn bind_group(
        &self,
        params: &wgpu::Buffer,
        env_maze: &wgpu::Buffer,
        state: &wgpu::Buffer,
        actions: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        self.ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("mazerl.env_step"),
            layout: &self.pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: self.descs.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: self.trans.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: self.open.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 4, resource: env_maze.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 5, resource: actions.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 6, resource: state.as_entire_binding() },
            ],
        })
    }

    fn upload_initial(&mut self) -> Result<()> {
        for chunk in &self.chunks {
            let maze = &self.env_maze[chunk.start..chunk.start + chunk.n];
            let initial = EnvState::initial(&self.set, maze, &self.config, chunk.start as u32);
            self.ctx.queue.write_buffer(&chunk.state, 0, bytemuck::cast_slice(&initial.to_words()));
        }
        self.ctx.check()
    }

    /// Grows chunk `c`'s action buffer to hold `len` words (rebuilding its bind group).
    fn ensure_actions(&mut self, c: usize, len: usize) -> Result<()> {
        if self.chunks[c].actions_len >= len {
            return Ok(());
        }
        let actions = self.ctx.zeroed_buffer("mazerl.env_actions", len as u64 * 4, false)?;
        let chunk = &self.chunks[c];
        let bind = self.bind_group(&chunk.params, &chunk.env_maze, &chunk.state, &actions);
        let chunk = &mut self.chunks[c];
        chunk.actions = actions;
        chunk.actions_len = len;
        chunk.bind = bind;
        Ok(())
    }

    fn dispatch(&self, chunk: &Chunk, k: u32, supplied: bool) {
        let ctx = &self.ctx;
        let (_, _, row_width) = ctx.grid(chunk.n as u32);
        let mut params = self.config.params(chunk.n as u32, k, supplied);
        params.stream_offset = chunk.start as u32;
        params.row_width = row_width;
        ctx.queue.write_buffer(&chunk.params, 0, bytemuck::bytes_of(&params));
        ctx.dispatch(&self.pipeline, &chunk.bind, chunk.n as u32, "mazerl.env_step");
    }
}

impl BatchEnv for GpuEnvBatch {
    fn len(&self) -> usize {
        self.env_maze.len()
    }

    fn reset(&mut self, seed: u32) -> Result<()> {
        self.config.seed = seed;
        self.upload_initial()
    }

    fn run(&mut self, actions: Actions<'_>, k: u32) -> Result<()> {
        let n = self.len();
        check_actions(actions, n, k)?;
        for c in 0..self.chunks.len() {
            let (start, len) = (self.chunks[c].start, self.chunks[c].n);
            match actions {
                Actions::Random => {
                    let mut done = 0;
                    while done < k {
                        let kk = (k - done).min(MAX_STEPS_PER_DISPATCH);
                        self.dispatch(&self.chunks[c], kk, false);
                        done += kk;
                    }
                }
                Actions::Supplied(all) => {
                    let per_dispatch = ((self.ctx.max_binding() / 4) as usize / len)
                        .clamp(1, MAX_STEPS_PER_DISPATCH as usize);
                    let mut done = 0usize;
                    while done < k as usize {
                        let kk = (k as usize - done).min(per_dispatch);
                        // This chunk's slice of each step, step-major as the kernel reads it.
                        let mut local = Vec::with_capacity(kk * len);
                        for step in done..done + kk {
                            local.extend_from_slice(&all[step * n + start..step * n + start + len]);
                        }
                        self.ensure_actions(c, local.len())?;
                        self.ctx.queue.write_buffer(&self.chunks[c].actions, 0, bytemuck::cast_slice(&local));
                        self.dispatch(&self.chunks[c], kk as u32, true);
                        done += kk;
                    }
                }
            }
        }
        self.ctx.check()
    }

    fn state(&mut self) -> Result<EnvState> {
        let mut all = EnvState::default();
        for chunk in &self.chunks {
            let bytes = self.ctx.read_buffer(&chunk.state, (N_FIELDS * 4 * chunk.n) as u64)?;
            let part = EnvState::from_words(&bytemuck::pod_collect_to_vec::<u8, u32>(&bytes));
            all.pos.extend(part.pos);
            all.t.extend(part.t);
            all.clock.extend(part.clock);
            all.episodes.extend(part.episodes);
            all.goals.extend(part.goals);
            all.flags.extend(part.flags);
            all.ret.extend(part.ret);
            all.last_ret.extend(part.last_ret);
            all.reward.extend(part.reward);
        }
        Ok(all)
    }

    fn sync(&mut self) -> Result<()> {
        self.ctx.wait()
    }

    fn backend(&self) -> &'static str {
        "gpu"
    }

    fn device_name(&self) -> String {
        self.ctx.adapter.name.clone()
    }
}
