//! Every `#[repr(C)]` plain-old-data struct that crosses to the GPU, with its size pinned.
//! u32/f32 scalars only (no vec3 in storage, no implicit padding).
// SYNC: shaders/common/layout.wgsl

use bytemuck::{Pod, Zeroable};

/// One maze of a [`crate::env::MazeSet`]: where its tables start in the shared buffers.
// SYNC: shaders/common/layout.wgsl (struct MazeDesc)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct MazeDesc {
    /// Offset of this maze's transition table (cells * 4 entries) in the shared table buffer.
    pub trans_offset: u32,
    /// Offset of this maze's list of start candidates (passable, non-goal cells).
    pub open_offset: u32,
    /// Number of start candidates.
    pub n_open: u32,
    /// The start cell (row-major index).
    pub start: u32,
    pub cells: u32,
    pub width: u32,
    pub height: u32,
    pub _pad: u32,
}
const _: () = assert!(std::mem::size_of::<MazeDesc>() == 32);

/// Uniform parameters of one `env_step` dispatch.
// SYNC: shaders/common/layout.wgsl (struct EnvParams)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct EnvParams {
    /// Environments in this batch.
    pub n_envs: u32,
    /// Steps each environment takes in this dispatch.
    pub k_steps: u32,
    pub seed: u32,
    /// The per-episode step cap (truncation).
    pub max_steps: u32,
    pub reward_goal: f32,
    pub reward_step: f32,
    pub reward_wall: f32,
    /// [`crate::env::PARAM_RANDOM_START`] | [`crate::env::PARAM_SAME_STEP`] | [`crate::env::PARAM_SUPPLIED_ACTIONS`].
    pub mode: u32,
    /// Added to the environment index to form its RNG stream (so a batch split in chunks draws
    /// the same numbers as the whole).
    pub stream_offset: u32,
    /// Invocations per row of a 2-D dispatch (`workgroups_x * 64`).
    pub row_width: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}
const _: () = assert!(std::mem::size_of::<EnvParams>() == 48);
