//! Mirrors of `shaders/common/*.wgsl`, file for file: the environment rules, what both learners
//! share (policy), and the Q-learning step. `shaders/common/layout.wgsl` pairs with
//! `src/kernels/layout.rs`, `shaders/common/rng.wgsl` with `src/rng.rs`.

pub mod env;
pub mod policy;
pub mod qlearn;
