//! The rayon reference path: one file per kernel, named as in `shaders/`, written to be compared
//! line by line with the WGSL. It is also a real, fast fallback when no GPU is present.

pub mod dqn_train;
pub mod env_step;
pub mod q_learn;
pub mod rng_test;
