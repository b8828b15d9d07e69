//! Mirrors of `shaders/common/*.wgsl`, file for file: the environment rules, what both learners
//! share (policy), and the Q-learning step; `shaders/common/rng.wgsl` pairs with `src/rng.rs`.
//! (The WGSL constants and structs are generated from `src/kernels/layout.rs`.)

pub mod env;
pub mod policy;
pub mod qlearn;
