//! The kernels: every compute kernel as WGSL (`shaders/`), its CPU mirror ([`cpu`]) and its host
//! wrapper (one module per kernel here), the structs and constants they share ([`layout`]), one
//! table pairing them ([`table`]), one executor for both devices ([`exec`]) and the [`Device`]
//! that picks between them.
//!
//! A kernel's interface is written in three places: `shaders/<name>.wgsl`, its entry in the
//! table's `kernels!` (imports, threads, bindings in order; the [`table::Kernel`], the binding
//! indices and `table::bind::<name>::Named` come from it) and its struct and constants in
//! [`layout`] (generated into the WGSL). Its mirror `cpu/<name>.rs` (a `run` entry point) and its
//! wrapper `<name>.rs` take bindings, structs and constants from those by name; the tests then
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
