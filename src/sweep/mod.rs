//! Sweeps: a TOML spec of configurations x repeats, expanded into runs with stable ids and seeds,
//! packed into batches, trained, and streamed to `runs.jsonl` so a crash loses at most the batch in
//! flight; resume, shards for clusters, merge, per-configuration summaries and a Parquet export. See
//! `docs/sweeps.md` (format) and `docs/cluster.md` (Slurm, Kubernetes).
//!
//! Both learners: `algorithm = "q"` (settings in [`crate::settings::QSettings`]) and `"dqn"`
//! ([`crate::settings::DqnSettings`]).

mod drive;
pub mod export;
pub mod halving;
pub mod merge;
pub mod pbt;
pub mod plots;
pub mod runner;
pub mod sample;
pub mod schedule;
mod search_summary;
pub mod shard;
pub mod spec;
pub mod state;
pub mod store;
pub mod summary;

pub use crate::learn::Algorithm;
pub use crate::settings::Settings;
pub use drive::RunReport;
pub use runner::{run_sweep, RunOptions};
pub use shard::Shard;
pub use spec::{run_seed, Config, Run, Spec};
pub use store::RunRecord;

/// `sweep summary`: writes `summary.csv`, `summary.md` and the plots of [`plots`] into `dir`.
pub fn write_summary(dir: &std::path::Path) -> crate::Result<summary::Summary> {
    let s = summary::summarize(dir)?;
    let mut plots = plots::draw(&s, dir)?;
    let mut md = s.markdown();
    let manifest = store::require_manifest(dir)?;
    let spec = store::folder_spec(dir, &manifest)?;
    if spec.schedule != schedule::Schedule::Full {
        let (records, _) = store::read_runs(dir, false)?;
        if let Some((section, more)) = search_summary::section(&spec, &records, dir)? {
            md.push_str(&section);
            plots.extend(more);
        }
    }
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
