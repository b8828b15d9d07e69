//! The wgpu side: a context that owns device, queue and compiled pipelines
//! ([`GpuContext`]), and the one chunked dispatcher every kernel runs through ([`Chunked`]).

mod context;
mod dispatch;

pub use context::{list_adapters, no_adapter_message, AdapterSummary, GpuContext};
pub use dispatch::{Chunked, Part, Rebase};
