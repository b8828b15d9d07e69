//! The kernels: every compute kernel as WGSL (`shaders/`), its CPU mirror ([`cpu`]) and its host
//! wrapper (one module per kernel here), the structs and constants they share ([`layout`]), one
//! table pairing them ([`table`]), one executor for both devices ([`exec`]) and the [`Device`]
//! that picks between them.
//!
//! Adding a kernel: `shaders/<name>.wgsl`, its mirror `cpu/<name>.rs` with a `run` entry point,
//! an entry in [`table::KERNELS`] (bindings in order), its structs and constants in both layout
//! files, and a wrapper `<name>.rs` that builds the buffers and parameter blocks; the tests then
//! check bindings, layouts, constants and parity.

pub mod copy_items;
pub mod cpu;
pub mod device;
pub mod dqn_train;
pub mod env_step;
pub mod exec;
pub mod gpu;
pub mod layout;
pub mod maze_set;
pub mod mem;
pub mod q_learn;
pub mod rng_test;
pub mod table;

pub use device::{cpu_name, select, Device, DeviceRequest, Selection};
pub use exec::{Exec, Span};
pub use maze_set::{transition_table, MazeSet};
