#![doc = include_str!("../README.md")]

pub mod backend;
pub mod batch;
pub mod bench;
pub mod cpu;
pub mod dqn;
pub mod env;
pub mod error;
pub mod fit;
pub mod gpu;
pub mod layout;
pub mod maze;
pub mod mem;
pub mod npy;
pub mod paper;
pub mod qlearn;
pub mod report;
pub mod rng;
pub mod sweep;

pub use error::{Error, Result};
