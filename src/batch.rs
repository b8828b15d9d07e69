//! Batched environments: N mazes stepped at once, behind one trait with a CPU and a GPU
//! implementation that give bit-identical state.
//!
//! Each environment points at one maze of a [`MazeSet`] (`env_maze[i]`), so a batch runs on one
//! maze replicated or on thousands of different (even differently sized) mazes.

use std::sync::Arc;

use crate::env::{EnvConfig, EnvState, MazeSet};
use crate::error::{Error, Result};
use crate::gpu::GpuContext;

/// Where the actions of a multi-step run come from.
#[derive(Clone, Copy, Debug)]
pub enum Actions<'a> {
    /// Uniform random actions from the counter RNG (`hash(seed, stream, clock / 16, draw::ACTION)`,
    /// the stream being the environment's index in the batch).
    Random,
    /// Given actions, step-major: `actions[k * n + i]` is env `i`'s action at step `k`.
    Supplied(&'a [u32]),
}

/// A batch of environments.
pub trait BatchEnv {
    /// Number of environments.
    fn len(&self) -> usize;
    /// True when the batch has no environments (never, for a constructed batch).
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Puts every environment at the start of its episode 0, with all counters zero.
    fn reset(&mut self, seed: u32) -> Result<()>;
    /// Takes `k` steps in every environment.
    fn run(&mut self, actions: Actions<'_>, k: u32) -> Result<()>;
    /// One step with one action per environment.
    fn step(&mut self, actions: &[u32]) -> Result<()> {
        self.run(Actions::Supplied(actions), 1)
    }
    /// The current state (a readback on the GPU).
    fn state(&mut self) -> Result<EnvState>;
    /// Blocks until all submitted steps have run (a no-op on the CPU, where `run` is synchronous).
    fn sync(&mut self) -> Result<()> {
        Ok(())
    }
    /// "cpu" or "gpu".
    fn backend(&self) -> &'static str;
    /// The adapter name, or a description of the CPU path.
    fn device_name(&self) -> String;
}

/// Most environments in one batch (their ids, the RNG streams, must fit u32).
pub const MAX_ENVS: usize = u32::MAX as usize;

/// Bytes of host memory a batch of `n` environments needs for its state (plus its maze tables).
pub fn env_state_bytes(n: usize) -> u64 {
    n as u64 * (crate::env::N_FIELDS as u64 * 4 + 4)
}

/// The environment list of `n` environments on maze 0, refusing sizes the host cannot hold
/// before allocating anything (the message gives the largest that would fit).
pub fn replicate(n: usize) -> Result<Vec<u32>> {
    if n == 0 || n > MAX_ENVS {
        return Err(Error::setting("--envs", format!("{n} must be between 1 and {MAX_ENVS}")));
    }
    crate::mem::check_host_memory(env_state_bytes(n), env_state_bytes(1), "environments")?;
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| Error::TooLarge(format!("could not allocate {n} environments; use a smaller --envs")))?;
    v.resize(n, 0);
    Ok(v)
}

/// Checks a batch's construction arguments.
pub(crate) fn check_batch(set: &MazeSet, env_maze: &[u32], config: &EnvConfig) -> Result<()> {
    config.validate()?;
    if env_maze.is_empty() {
        return Err(Error::setting("--envs", "at least one environment is needed"));
    }
    if env_maze.len() > MAX_ENVS {
        return Err(Error::setting(
            "--envs",
            format!("{} is more than the {MAX_ENVS} one batch can hold", env_maze.len()),
        ));
    }
    if let Some((i, &m)) = env_maze.iter().enumerate().find(|(_, &m)| m as usize >= set.len()) {
        return Err(Error::setting(
            "env_maze",
            format!("environment {i} points at maze {m}, but the set has {} mazes", set.len()),
        ));
    }
    if config.start == crate::env::StartMode::RandomOpen {
        if let Some(m) = set.descs.iter().position(|d| d.n_open == 0) {
            return Err(Error::setting(
                "--random-start",
                format!("maze {m} has no open non-goal cell to start on"),
            ));
        }
    }
    Ok(())
}

/// Checks supplied actions: `k * n` of them, each 0..=3.
pub(crate) fn check_actions(actions: Actions<'_>, n: usize, k: u32) -> Result<()> {
    if let Actions::Supplied(a) = actions {
        if a.len() != n * k as usize {
            return Err(Error::setting(
                "actions",
                format!(
                    "expected {} actions ({k} steps x {n} environments), got {}",
                    n * k as usize,
                    a.len()
                ),
            ));
        }
        if let Some(pos) = a.iter().position(|&x| x > 3) {
            return Err(Error::setting(
                "actions",
                format!(
                    "action {} for environment {} at step {} is not one of 0 up, 1 down, 2 left, 3 right",
                    a[pos],
                    pos % n,
                    pos / n
                ),
            ));
        }
    }
    Ok(())
}

/// The rayon implementation: state in host memory, [`crate::cpu::env_step::env_step`] per run.
#[derive(Debug)]
pub struct CpuEnvBatch {
    set: MazeSet,
    env_maze: Vec<u32>,
    config: EnvConfig,
    state: EnvState,
}

impl CpuEnvBatch {
    pub fn new(set: MazeSet, env_maze: Vec<u32>, config: EnvConfig) -> Result<Self> {
        check_batch(&set, &env_maze, &config)?;
        let state = EnvState::initial(&set, &env_maze, &config, 0);
        Ok(Self { set, env_maze, config, state })
    }

    /// The state without a copy.
    pub fn state_ref(&self) -> &EnvState {
        &self.state
    }
}

impl BatchEnv for CpuEnvBatch {
    fn len(&self) -> usize {
        self.env_maze.len()
    }

    fn reset(&mut self, seed: u32) -> Result<()> {
        self.config.seed = seed;
        self.state = EnvState::initial(&self.set, &self.env_maze, &self.config, 0);
        Ok(())
    }

    fn run(&mut self, actions: Actions<'_>, k: u32) -> Result<()> {
        let n = self.len();
        check_actions(actions, n, k)?;
        let (supplied, slice) = match actions {
            Actions::Random => (false, &[][..]),
            Actions::Supplied(a) => (true, a),
        };
        let params = self.config.params(n as u32, k, supplied);
        crate::cpu::env_step::env_step(&params, &self.set, &self.env_maze, slice, &mut self.state);
        Ok(())
    }

    fn state(&mut self) -> Result<EnvState> {
        Ok(self.state.clone())
    }

    fn backend(&self) -> &'static str {
        "cpu"
    }

    fn device_name(&self) -> String {
        cpu_name()
    }
}

/// "cpu (N threads)", the CPU path's name in tables.
pub fn cpu_name() -> String {
    format!("cpu ({} threads)", rayon::current_num_threads())
}

/// A batch on the chosen backend.
pub fn new_batch(
    gpu: Option<&Arc<GpuContext>>,
    set: MazeSet,
    env_maze: Vec<u32>,
    config: EnvConfig,
) -> Result<Box<dyn BatchEnv>> {
    Ok(match gpu {
        Some(ctx) => Box::new(crate::gpu::env_step::GpuEnvBatch::new(ctx.clone(), set, env_maze, config)?),
        None => Box::new(CpuEnvBatch::new(set, env_maze, config)?),
    })
}
