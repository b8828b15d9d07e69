//! Host wrapper of `shaders/env_step.wgsl` (mirror: [`super::cpu::env_step`]): environments whose
//! state lives on the device, stepped with random or supplied actions. The state is read back only
//! when asked.
//!
//! Environments draw with the batch's seed on stream `index`, or each with its own seed on stream 0
//! ([`EnvStep::set_seeds`], mode bit [`PARAM_ENV_SEEDS`]).
//!
//! A batch whose state would pass the device's storage binding limit runs in chunks; a chunk's RNG
//! streams start at its first environment's index, so the split never shows in the results.

use super::exec::{params_block, Exec};
use super::gpu::Part;
use super::layout::{EnvParams, N_FIELDS, PARAM_ENV_SEEDS, PARAM_SUPPLIED_ACTIONS};
use super::table::bind::env_step::{actions as ACTIONS, env_seed as ENV_SEED, state as STATE, Named};
use super::table::ENV_STEP;
use super::{Device, MazeSet};
use crate::error::Result;

/// Steps per GPU dispatch at most: keeps each submission short (drivers kill very long ones) while
/// staying large enough that launch costs vanish.
pub const MAX_STEPS_PER_DISPATCH: u32 = 1024;

/// The env_step kernel's buffers on a device.
#[derive(Debug)]
pub struct EnvStep {
    exec: Exec,
    /// The parameters of every dispatch but `n_envs`, `k_steps`, the mode's supplied-actions bit,
    /// `stream_offset` and `row_width`, which each dispatch sets.
    params: EnvParams,
}

impl EnvStep {
    /// `state` is the initial state of all `n` environments, field-major (`N_FIELDS * n` words);
    /// environment `i` runs on the maze of `set` that its `FIELD_MAZE` names.
    pub fn new(
        device: &Device,
        set: &MazeSet,
        n: usize,
        state: Vec<u32>,
        params: EnvParams,
        max_chunk: usize,
    ) -> Result<Self> {
        let host = Named {
            params: params_block::<EnvParams>(),
            descs: bytemuck::cast_slice(&set.descs).to_vec(),
            trans: set.trans.clone(),
            open_cells: set.open.clone(),
            actions: Vec::new(),
            state,
            env_seed: vec![0; n],
        };
        let parts = Named {
            params: Part::Shared,
            descs: Part::Shared,
            trans: Part::Shared,
            open_cells: Part::Shared,
            actions: Part::Fields(0),
            state: Part::Fields(N_FIELDS),
            env_seed: Part::Fields(1),
        };
        let (host, parts) = (host.into_vec(), parts.into_vec());
        Ok(Self { exec: Exec::new(device, &ENV_STEP, host, parts, &[], n, max_chunk)?, params })
    }

    /// The device.
    pub fn device(&self) -> &Device {
        self.exec.device()
    }

    /// Environments.
    pub fn len(&self) -> usize {
        self.exec.len()
    }

    /// True for a batch without environments (never, for a constructed one).
    pub fn is_empty(&self) -> bool {
        self.exec.is_empty()
    }

    /// `k` steps of every environment; `actions` (step-major, `k * n` of them, checked by the
    /// caller) or random actions when `None`.
    pub fn run(&mut self, actions: Option<&[u32]>, k: u32) -> Result<()> {
        let n = self.len();
        let gpu = self.device().gpu_context().is_some();
        let per = match actions {
            _ if !gpu => k.max(1),
            None => MAX_STEPS_PER_DISPATCH,
            // The actions of a dispatch fit one binding per chunk.
            Some(_) => {
                let limit = self.exec.binding_limit_words().unwrap_or(u64::MAX);
                (limit / self.exec.largest_span().max(1) as u64).clamp(1, MAX_STEPS_PER_DISPATCH as u64)
                    as u32
            }
        };
        let mut done = 0;
        while done < k {
            let kk = (k - done).min(per);
            if let Some(all) = actions {
                self.exec.write(ACTIONS, &all[done as usize * n..(done + kk) as usize * n])?;
            }
            let mut p = self.params;
            p.k_steps = kk;
            if actions.is_some() {
                p.mode |= PARAM_SUPPLIED_ACTIONS;
            }
            self.exec.dispatch(|span| {
                let params =
                    EnvParams { n_envs: span.n, stream_offset: span.first, row_width: span.row_width, ..p };
                bytemuck::cast_slice(&[params]).to_vec()
            })?;
            done += kk;
        }
        Ok(())
    }

    /// The state of every environment, field-major (a readback on a GPU).
    pub fn state(&self) -> Result<Vec<u32>> {
        self.exec.read(STATE)
    }

    /// Runs `f` on the state of every environment, field-major: borrowed on the CPU (no copy),
    /// read back on a GPU.
    pub fn with_state<R>(&self, f: impl FnOnce(&[u32]) -> R) -> Result<R> {
        self.exec.with_words(STATE, f)
    }

    /// Replaces the state of every environment (field-major), and the parameters (their
    /// [`PARAM_ENV_SEEDS`] bit is kept as [`Self::set_seeds`] last set it).
    pub fn reset(&mut self, state: &[u32], params: EnvParams) -> Result<()> {
        let own = self.params.mode & PARAM_ENV_SEEDS;
        self.params = EnvParams { mode: (params.mode & !PARAM_ENV_SEEDS) | own, ..params };
        self.exec.write(STATE, state)
    }

    /// `Some(seeds)`: environment `i` draws with `seeds[i]` on stream 0 from now on (one seed per
    /// environment, checked by the caller); `None`: every environment draws with the batch's seed
    /// on its own stream, as at construction.
    pub fn set_seeds(&mut self, seeds: Option<&[u32]>) -> Result<()> {
        match seeds {
            Some(s) => {
                self.exec.write(ENV_SEED, s)?;
                self.params.mode |= PARAM_ENV_SEEDS;
            }
            None => self.params.mode &= !PARAM_ENV_SEEDS,
        }
        Ok(())
    }
}
