//! Sweeps: a TOML spec of configurations x repeats, expanded into runs with stable ids and seeds,
//! packed into batches, trained, and streamed to `runs.jsonl` so a crash loses at most the batch in
//! flight; resume, shards for clusters, merge and per-configuration summaries. See
//! `docs/sweeps.md` (format) and `docs/cluster.md` (Slurm, Kubernetes).
//!
//! Both learners: `algorithm = "q"` (settings in [`QSettings`]) and `"dqn"` ([`DqnSettings`]).

pub mod cli;
pub mod dqn_settings;
pub mod merge;
pub mod plots;
pub mod runner;
pub mod settings;
pub mod shard;
pub mod spec;
pub mod store;
pub mod summary;

pub use dqn_settings::DqnSettings;
pub use runner::{run_sweep, RunOptions, RunReport};
pub use settings::{Algorithm, QSettings, Settings};
pub use shard::Shard;
pub use spec::{run_seed, Config, Run, Spec};
pub use store::RunRecord;
