//! `sweep merge OUT DIR...`: joins the folders of a sweep's shards (or of any runs of one spec)
//! into one folder holding runs.jsonl sorted by id, refusing folders of different specs.
//!
//! A run found in several folders is kept once when its deterministic fields agree, and is an
//! error when they differ (that would be a bug, or results of another mazerl). Runs no folder has
//! are reported; the merged folder is a whole-sweep folder, so `sweep run SPEC --out OUT --resume`
//! trains exactly those.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::store::{self, Manifest, RunRecord, RunsWriter};
use crate::error::{Error, Result};

/// What a merge found.
#[derive(Clone, Debug)]
pub struct MergeReport {
    /// Folders given to merge.
    pub folders: usize,
    /// Runs of the whole sweep (the manifests' `total_runs`).
    pub total_runs: u32,
    /// Distinct runs written to the merged runs.jsonl.
    pub merged: u32,
    /// Lines dropped because another folder (or the same one) already had that run.
    pub duplicates: u32,
    /// Ids of the runs no folder holds, ascending.
    pub missing: Vec<u32>,
    /// Folders whose runs.jsonl ended in a torn line (skipped).
    pub torn: Vec<PathBuf>,
}

/// Merges `dirs` into the new folder `out`.
pub fn merge(out: &Path, dirs: &[PathBuf]) -> Result<MergeReport> {
    let Some(first_dir) = dirs.first() else {
        return Err(Error::invalid("DIR", "give one or more sweep folders to merge"));
    };
    if store::read_manifest(out)?.is_some() || out.join(store::RUNS_FILE).exists() {
        return Err(Error::invalid(
            "OUT",
            format!("{} already holds a sweep; merge into a new folder", out.display()),
        ));
    }
    crate::io::check_dir(out)?;
    let first = store::require_manifest(first_dir)?;
    let spec = store::folder_spec(first_dir, &first)?;
    let mut runs: BTreeMap<u32, (RunRecord, &Path)> = BTreeMap::new();
    let mut report = MergeReport {
        folders: dirs.len(),
        total_runs: first.total_runs,
        merged: 0,
        duplicates: 0,
        missing: vec![],
        torn: vec![],
    };
    for dir in dirs {
        let m = store::require_manifest(dir)?;
        if m.spec_hash != first.spec_hash {
            return Err(Error::invalid(
                dir.display().to_string(),
                format!(
                    "holds results of another spec ({} with hash {}) than {} ({} with hash {}); merge only \
                     shards of one sweep",
                    m.name,
                    m.spec_hash,
                    first_dir.display(),
                    first.name,
                    first.spec_hash
                ),
            ));
        }
        let (records, torn) = store::read_runs(dir, false)?;
        if torn {
            report.torn.push(dir.clone());
        }
        let file = dir.join(store::RUNS_FILE);
        for r in records {
            store::check_record(&spec, &r, &file)?;
            if !m.expected(r.id) {
                return Err(Error::invalid(
                    file.display().to_string(),
                    format!(
                        "run {} does not belong to this folder's {}",
                        r.id,
                        m.shard.map_or("sweep".to_string(), |s| format!("shard {s}"))
                    ),
                ));
            }
            match runs.get(&r.id) {
                None => {
                    runs.insert(r.id, (r, dir));
                }
                // Timing differs between two trainings of one run; nothing else may.
                Some((kept, _)) if kept.same_result(&r) => {
                    report.duplicates += 1;
                }
                Some((_, from)) => {
                    return Err(Error::invalid(
                        "DIR",
                        format!(
                            "run {} differs between {} and {}: the same run of one spec must give the same result",
                            r.id,
                            from.display(),
                            dir.display()
                        ),
                    ))
                }
            }
        }
    }
    crate::io::make_dir(out)?;
    let _lock = crate::io::lock::lock_dir(out, "OUT")?;
    if store::read_manifest(out)?.is_some() || out.join(store::RUNS_FILE).exists() {
        return Err(Error::invalid(
            "OUT",
            format!("{} already holds a sweep; merge into a new folder", out.display()),
        ));
    }
    store::write_header(out, &Manifest { shard: None, ..first.clone() }, &spec.text)?;
    let records: Vec<RunRecord> = runs.into_values().map(|(r, _)| r).collect();
    RunsWriter::open(out)?.append(&records)?;
    report.merged = records.len() as u32;
    let have: std::collections::HashSet<u32> = records.iter().map(|r| r.id).collect();
    report.missing = (0..first.total_runs).filter(|id| !have.contains(id)).collect();
    Ok(report)
}
