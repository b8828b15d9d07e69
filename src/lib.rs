#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod bench;
pub mod dqn;
pub mod env;
pub mod error;
pub mod fit;
pub mod io;
pub mod kernels;
pub mod learn;
pub mod maze;
mod nn;
pub mod paper;
pub mod progress;
pub mod qlearn;
mod report;
pub mod rng;
pub mod settings;
pub mod stats;
pub mod sweep;

pub use error::{Error, Result};
pub use kernels::{Device, DeviceRequest};
