//! [`EnvBatch`]: N environments stepped at once on a [`Device`], with bit-identical state on the CPU
//! and on a GPU.
//!
//! Each environment points at one maze of a [`MazeSet`] (`env_maze[i]`), so a batch runs on one
//! maze replicated or on thousands of different (even differently sized) mazes; or, on a pool
//! ([`super::EnvConfig::pool`]), each episode runs on a maze drawn from the set.

use super::{EnvConfig, EnvState, MazeSet, StartMode, StateView};
use crate::error::{Error, Result};
use crate::kernels::cpu::env_step::splits;
use crate::kernels::env_step::EnvStep;
use crate::kernels::Device;

/// Where the actions of a multi-step run come from.
#[derive(Clone, Copy, Debug)]
pub enum Actions<'a> {
    /// Uniform random actions from the counter RNG (`hash(seed, stream, clock / 16, DRAW_ACTION)`,
    /// the stream being the environment's index in the batch).
    Random,
    /// Given actions, step-major: `actions[k * n + i]` is env `i`'s action at step `k`.
    Supplied(&'a [u32]),
}

/// Most environments in one batch (their ids, the RNG streams, must fit u32).
pub const MAX_ENVS: usize = u32::MAX as usize;

/// Bytes of host memory a batch of `n` environments needs for its state (plus its maze tables).
pub fn env_state_bytes(n: usize) -> u64 {
    n as u64 * (super::N_FIELDS as u64 * 4 + 4)
}

/// The environment list of `n` environments on maze 0, refusing sizes the host cannot hold
/// before allocating anything (the message gives the largest that would fit).
pub fn replicate(n: usize) -> Result<Vec<u32>> {
    if n == 0 || n > MAX_ENVS {
        return Err(Error::setting("envs", format!("{n} must be between 1 and {MAX_ENVS}")));
    }
    crate::kernels::mem::check_host_memory(env_state_bytes(n), env_state_bytes(1), "environments")?;
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| Error::TooLarge(format!("could not allocate {n} environments; use a smaller --envs")))?;
    v.resize(n, 0);
    Ok(v)
}

/// Checks a batch's construction arguments.
fn check_batch(set: &MazeSet, env_maze: &[u32], config: &EnvConfig) -> Result<()> {
    config.validate()?;
    if env_maze.is_empty() {
        return Err(Error::setting("envs", "at least one environment is needed"));
    }
    if env_maze.len() > MAX_ENVS {
        return Err(Error::setting(
            "envs",
            format!("{} is more than the {MAX_ENVS} one batch can hold", env_maze.len()),
        ));
    }
    if config.pool as usize > set.len() {
        return Err(Error::setting(
            "pool",
            format!("a pool of {} mazes needs as many in the set, which has {}", config.pool, set.len()),
        ));
    }
    if let Some((i, &m)) = env_maze.iter().enumerate().find(|(_, &m)| m as usize >= set.len()) {
        return Err(Error::invalid(
            "env_maze",
            format!("environment {i} points at maze {m}, but the set has {} mazes", set.len()),
        ));
    }
    if config.start == StartMode::RandomOpen {
        if let Some(m) = set.descs.iter().position(|d| d.n_open == 0) {
            return Err(Error::setting(
                "random_start",
                format!("maze {m} has no open non-goal cell to start on"),
            ));
        }
    }
    Ok(())
}

/// Checks supplied actions: `k * n` of them, each 0..=3.
pub fn check_actions(actions: Actions<'_>, n: usize, k: u32) -> Result<()> {
    if let Actions::Supplied(a) = actions {
        if a.len() != n * k as usize {
            return Err(Error::invalid(
                "actions",
                format!(
                    "expected {} actions ({k} steps x {n} environments), got {}",
                    n * k as usize,
                    a.len()
                ),
            ));
        }
        // One vectorised pass for the common case (every action valid); then the first bad one.
        let any_bad = a.iter().fold(0, |m, &x| m | x) > 3;
        if let Some(pos) = any_bad.then(|| a.iter().position(|&x| x > 3)).flatten() {
            return Err(Error::invalid(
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

/// A batch of environments on one device.
#[derive(Debug)]
pub struct EnvBatch {
    set: MazeSet,
    env_maze: Vec<u32>,
    config: EnvConfig,
    kernel: EnvStep,
    /// Per-environment seeds since [`Self::reset_each`] (`None`: the batch's seed).
    seeds: Option<Vec<u32>>,
}

impl EnvBatch {
    /// Environment `i` on maze `env_maze[i]` of `set`, every one at the start of its episode 0.
    pub fn new(device: &Device, set: MazeSet, env_maze: Vec<u32>, config: EnvConfig) -> Result<Self> {
        Self::with_chunk_limit(device, set, env_maze, config, usize::MAX)
    }

    /// Like [`Self::new`], with at most `max_chunk` environments per GPU chunk (normally the
    /// device's binding limit decides; tests use this to cross chunk boundaries with small batches).
    pub fn with_chunk_limit(
        device: &Device,
        set: MazeSet,
        env_maze: Vec<u32>,
        config: EnvConfig,
        max_chunk: usize,
    ) -> Result<Self> {
        check_batch(&set, &env_maze, &config)?;
        let state = EnvState::initial(&set, &env_maze, &config, 0).to_words();
        let params = config.params(env_maze.len() as u32, 0, false);
        let kernel = EnvStep::new(device, &set, env_maze.len(), state, params, max_chunk)?;
        Ok(Self { set, env_maze, config, kernel, seeds: None })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.env_maze.len()
    }

    /// True when the batch has no environments (never, for a constructed batch).
    pub fn is_empty(&self) -> bool {
        self.env_maze.is_empty()
    }

    /// The device it runs on.
    pub fn device(&self) -> &Device {
        self.kernel.device()
    }

    /// Puts every environment at the start of its episode 0 with `seed`, all counters zero.
    pub fn reset(&mut self, seed: u32) -> Result<()> {
        self.config.seed = seed;
        self.seeds = None;
        self.kernel.set_seeds(None)?;
        let state = EnvState::initial(&self.set, &self.env_maze, &self.config, 0).to_words();
        self.kernel.reset(&state, self.config.params(self.len() as u32, 0, false))
    }

    /// Gives environment `i` its own seed `seeds[i]` and puts it at the start of episode
    /// `episodes[i]` (other counters zero). From then on it draws with that seed on stream 0, as a
    /// batch of one would: its trajectory depends on its seed, its maze and its actions only, never
    /// on the batch's size or its place in it. (A Gymnasium front end seeds env `i` with
    /// `seed + i`, and a reset without a seed moves on to the next episode's draw.)
    pub fn reset_each(&mut self, seeds: &[u32], episodes: &[u32]) -> Result<()> {
        let n = self.len();
        for (what, len) in [("seeds", seeds.len()), ("episodes", episodes.len())] {
            if len != n {
                return Err(Error::invalid(
                    what,
                    format!("expected {n} values (one per environment), got {len}"),
                ));
            }
        }
        let state = EnvState::start_each(&self.set, &self.env_maze, &self.config, seeds, episodes).to_words();
        self.kernel.set_seeds(Some(seeds))?;
        self.seeds = Some(seeds.to_vec());
        self.kernel.reset(&state, self.config.params(n as u32, 0, false))
    }

    /// Like [`Self::reset_each`] for the environments where `mask` is true: each of them gets the
    /// seed `seeds[i]` and starts episode `episodes[i]`; the others keep their state and seed. The
    /// batch must have per-environment seeds already (a [`Self::reset_each`] first).
    pub fn reset_masked(&mut self, mask: &[bool], seeds: &[u32], episodes: &[u32]) -> Result<()> {
        let n = self.len();
        for (what, len) in [("reset_mask", mask.len()), ("seeds", seeds.len()), ("episodes", episodes.len())]
        {
            if len != n {
                return Err(Error::invalid(
                    what,
                    format!("expected {n} values (one per environment), got {len}"),
                ));
            }
        }
        let Some(old) = self.seeds.clone() else {
            return Err(Error::invalid(
                "reset_mask",
                "a masked reset needs a first reset of every environment",
            ));
        };
        let merged: Vec<u32> = (0..n).map(|i| if mask[i] { seeds[i] } else { old[i] }).collect();
        let fresh = EnvState::start_each(&self.set, &self.env_maze, &self.config, &merged, episodes);
        let mut state = self.state()?;
        for i in (0..n).filter(|&i| mask[i]) {
            state.copy_env(i, &fresh, i);
        }
        self.kernel.set_seeds(Some(&merged))?;
        self.seeds = Some(merged);
        self.kernel.reset(&state.to_words(), self.config.params(n as u32, 0, false))
    }

    /// Puts the batch in `state` with per-environment `seeds` (`None`: the batch's seed), as
    /// [`Self::state`] and [`Self::seeds`] gave them: a saved batch continues exactly as it would have.
    /// Every environment's maze and cell must exist in the set.
    pub fn restore(&mut self, state: &EnvState, seeds: Option<&[u32]>) -> Result<()> {
        let n = self.len();
        if state.len() != n || seeds.is_some_and(|s| s.len() != n) {
            return Err(Error::invalid("state", format!("expected the state of {n} environments")));
        }
        let bad = (0..n).find(|&i| {
            let m = state.maze[i] as usize;
            m >= self.set.len()
                || state.pos[i] >= self.set.descs[m].cells
                || (self.config.pool == 0 && state.maze[i] != self.env_maze[i])
                || (self.config.pool > 0 && state.maze[i] >= self.config.pool)
        });
        if let Some(i) = bad {
            return Err(Error::invalid(
                "state",
                format!(
                    "environment {i} is on maze {} cell {}, which this batch does not have",
                    state.maze[i], state.pos[i]
                ),
            ));
        }
        self.kernel.set_seeds(seeds)?;
        self.seeds = seeds.map(<[u32]>::to_vec);
        self.kernel.reset(&state.to_words(), self.config.params(n as u32, 0, false))
    }

    /// The per-environment seeds of the last [`Self::reset_each`] (`None`: the batch's seed).
    pub fn seeds(&self) -> Option<&[u32]> {
        self.seeds.as_deref()
    }

    /// The batch's settings.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The batch's mazes.
    pub fn maze_set(&self) -> &MazeSet {
        &self.set
    }

    /// The maze each environment was given (an index into [`Self::maze_set`]); on a pool the
    /// current episode's maze is the state's `maze` field instead.
    pub fn env_maze(&self) -> &[u32] {
        &self.env_maze
    }

    /// Takes `k` steps in every environment.
    pub fn run(&mut self, actions: Actions<'_>, k: u32) -> Result<()> {
        check_actions(actions, self.len(), k)?;
        match actions {
            Actions::Random => self.kernel.run(None, k),
            Actions::Supplied(a) => self.kernel.run(Some(a), k),
        }
    }

    /// True when [`Self::run`] of `k` steps would split the environments across rayon's threads
    /// (a CPU batch with enough environment steps, [`splits`]); false when it runs on the
    /// calling thread, or on a GPU. A caller with more serial work around each run can put the
    /// whole of it on the pool when this is true, so the pool's threads start the run from inside.
    pub fn parallel(&self, k: u32) -> bool {
        self.device().gpu_context().is_none() && splits(self.len(), k)
    }

    /// One step with one action per environment.
    pub fn step(&mut self, actions: &[u32]) -> Result<()> {
        self.run(Actions::Supplied(actions), 1)
    }

    /// The current state (a readback on a GPU).
    pub fn state(&self) -> Result<EnvState> {
        Ok(EnvState::from_words(&self.kernel.state()?))
    }

    /// Runs `f` on a view of the current state: borrowed on the CPU (no copy), read back on a GPU.
    pub fn with_state<R>(&self, f: impl FnOnce(StateView<'_>) -> R) -> Result<R> {
        self.kernel.with_state(|words| f(StateView::new(words)))
    }

    /// Blocks until all submitted steps have run (a no-op on the CPU, where `run` is synchronous).
    pub fn sync(&self) -> Result<()> {
        self.device().wait()
    }
}
