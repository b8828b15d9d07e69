//! The integration tests, one module per concern, in one binary (one link of wgpu and naga
//! instead of one per file). GPU tests run on the adapter `common::device_gpu` finds, skip with a
//! notice without one, and fail instead when `MAZERL_REQUIRE_GPU=1` (CI sets it, with lavapipe).

mod common;

mod cli;
mod dqn_golden;
mod dqn_grad;
mod dqn_learning;
mod dqn_parity;
mod env_parity;
mod env_rules;
mod hostile;
mod kernel_table;
mod learner;
mod maze_formats;
mod maze_fuzz;
mod maze_metrics;
mod maze_render;
mod maze_shipped;
mod maze_solve;
mod paper;
mod q_learning;
mod q_parity;
mod rng;
mod sweep;
mod sweep_export;
mod sweep_scale;
mod sweep_search;
mod sweep_trust;
