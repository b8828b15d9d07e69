//! The rayon reference path: one file per kernel and per shared WGSL file, named as in `shaders/`
//! (`env_step.rs` mirrors `shaders/env_step.wgsl`, `common/env.rs` mirrors
//! `shaders/common/env.wgsl`), written to be compared line by line with the WGSL. It is also a
//! real, fast fallback when no GPU is present. The DQN kernel is the one whose CPU side needs more
//! than the mirror to be fast: `dqn_train/mirror.rs` reads line by line against the WGSL (the
//! parity tests' reference), and a fast path beside it computes the same bits (`dqn_train.rs`
//! says how, and which tests hold it to the mirror).
//!
//! Every kernel's mirror has a `run` entry point that takes the same buffers the GPU binds, in
//! the kernel table's binding order ([`CpuArgs`]), so one executor drives both devices.

pub mod common;
pub mod copy_items;
pub mod dqn_train;
pub mod env_step;
pub mod q_learn;
pub mod rng_test;

/// A kernel's buffers on the host, in binding order: what a CPU mirror's `run` reads and writes.
#[derive(Clone, Debug, Default)]
pub struct CpuArgs {
    /// One word vector per binding; binding 0 is the parameter block.
    pub bufs: Vec<Vec<u32>>,
    /// Seconds each item's own computation took so far, for mirrors that time items one by one
    /// (the DQN mirror; empty otherwise).
    pub item_seconds: Vec<f64>,
}

/// The maze tables of a batch (the first three storage bindings of every kernel that steps
/// environments; see [`crate::kernels::MazeSet`]).
#[derive(Clone, Copy, Debug)]
pub struct Tables<'a> {
    /// One descriptor per maze.
    pub descs: &'a [crate::kernels::layout::MazeDesc],
    /// The mazes' transition tables.
    pub trans: &'a [u32],
    /// The mazes' start candidates.
    pub open: &'a [u32],
}

/// The words of a parameter block as its struct.
pub(crate) fn params<T: bytemuck::Pod>(words: &[u32]) -> T {
    bytemuck::pod_read_unaligned(&bytemuck::cast_slice(words)[..std::mem::size_of::<T>()])
}
