//! Sweeps: a TOML spec of configurations x repeats, expanded into runs with stable ids and seeds,
//! packed into batches, trained, and streamed to `runs.jsonl` so a crash loses at most the batch in
//! flight; resume, shards for clusters, merge and per-configuration summaries. See
//! `docs/sweeps.md` (format) and `docs/cluster.md` (Slurm, Kubernetes).
//!
//! Both learners: `algorithm = "q"` (settings in [`crate::settings::QSettings`]) and `"dqn"`
//! ([`crate::settings::DqnSettings`]).

pub mod merge;
pub mod plots;
pub mod runner;
pub mod shard;
pub mod spec;
pub mod store;
pub mod summary;

pub use crate::learn::Algorithm;
pub use crate::settings::Settings;
pub use runner::{run_sweep, RunOptions, RunReport};
pub use shard::Shard;
pub use spec::{run_seed, Config, Run, Spec};
pub use store::RunRecord;

/// `sweep summary`: writes `summary.csv`, `summary.md` and the plots of [`plots`] into `dir`.
pub fn write_summary(dir: &std::path::Path) -> crate::Result<summary::Summary> {
    let s = summary::summarize(dir)?;
    let plots = plots::draw(&s, dir)?;
    let mut md = s.markdown();
    if !plots.is_empty() {
        md.push_str("\n## Plots\n\n");
        for p in &plots {
            md.push_str(&format!("![{}]({p}.png)\n\n[SVG]({p}.svg)\n\n", p.replace('_', " ")));
        }
    }
    crate::io::write_file(&dir.join("summary.csv"), s.csv().as_bytes())?;
    crate::io::write_file(&dir.join("summary.md"), md.as_bytes())?;
    Ok(s)
}
