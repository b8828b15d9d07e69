//! Shards: `--shard k/n` takes the runs whose id % n == k (round robin, so every shard gets a fair
//! mix of cheap and expensive configurations, which sit next to each other in id order);
//! `--shard auto` reads the index and count from a Slurm job array or a Kubernetes Indexed Job.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Shard `index` of `count` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard's index, in `0..count`; it holds the runs whose id % count == index.
    pub index: u32,
    /// Shards the sweep is split into (at least 1).
    pub count: u32,
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Shard `index` of `count`, or an error naming `what` (where the numbers came from) when
    /// `count` is 0 or `index` is not below it.
    pub fn new(index: u32, count: u32, what: &str) -> Result<Self> {
        if count == 0 || index >= count {
            return Err(Error::invalid(
                "--shard",
                format!("{what} gives shard {index} of {count}; the index must be in 0..count and count at least 1"),
            ));
        }
        Ok(Self { index, count })
    }

    /// True when run `id` belongs to this shard.
    pub fn contains(&self, id: u32) -> bool {
        id % self.count == self.index
    }

    /// `k/n`, or `auto` resolved from the environment through `var` (see [`Shard::auto`]);
    /// `shards` is `--shards`, the count for a Kubernetes index.
    pub fn parse(text: &str, shards: Option<u32>, var: impl Fn(&str) -> Option<String>) -> Result<Self> {
        if text.trim() == "auto" {
            return Self::auto(shards, var);
        }
        let bad = || Error::invalid("--shard", format!("`{text}` is neither k/n (like 0/4) nor auto"));
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let k: u32 = k.trim().parse().map_err(|_| bad())?;
        let n: u32 = n.trim().parse().map_err(|_| bad())?;
        Self::new(k, n, &format!("`{text}`"))
    }

    /// From Slurm (`SLURM_ARRAY_TASK_ID` minus `SLURM_ARRAY_TASK_MIN`, of `SLURM_ARRAY_TASK_COUNT`)
    /// or from a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX` of `--shards` or
    /// `MAZERL_SHARD_COUNT`). Slurm wins when both are set.
    pub fn auto(shards: Option<u32>, var: impl Fn(&str) -> Option<String>) -> Result<Self> {
        let num = |name: &str| -> Result<Option<u32>> {
            match var(name) {
                None => Ok(None),
                Some(v) => v.trim().parse().map(Some).map_err(|_| {
                    Error::invalid(name, format!("`{v}` is not a whole number (read for --shard auto)"))
                }),
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let count = num("SLURM_ARRAY_TASK_COUNT")?.ok_or_else(|| {
                Error::invalid(
                    "SLURM_ARRAY_TASK_COUNT",
                    "is not set but SLURM_ARRAY_TASK_ID is (--shard auto)",
                )
            })?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            // A stepped (0-6:2) or listed (1,3,5) array leaves holes: its tasks would run some shards
            // twice and never run others.
            let step = num("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1);
            let max = num("SLURM_ARRAY_TASK_MAX")?;
            let span = max.map(|m| m as u64 + 1 - min.min(m) as u64);
            if step != 1 || span.is_some_and(|s| s != count as u64) {
                return Err(Error::invalid(
                    "--shard",
                    format!(
                        "auto needs a contiguous Slurm array, but this one runs {count} tasks from {min} to {} \
                         in steps of {step}; submit with --array={min}-{} (no step, no list)",
                        max.map_or("?".into(), |m| m.to_string()),
                        min as u64 + count as u64 - 1
                    ),
                ));
            }
            let index = id.checked_sub(min).ok_or_else(|| {
                Error::invalid("SLURM_ARRAY_TASK_ID", format!("{id} is below SLURM_ARRAY_TASK_MIN {min}"))
            })?;
            return Self::new(
                index,
                count,
                "the Slurm job array (use a contiguous --array range such as 0-7)",
            );
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let count = match shards {
                Some(n) => n,
                None => num("MAZERL_SHARD_COUNT")?.ok_or_else(|| {
                    Error::invalid(
                        "--shards",
                        "JOB_COMPLETION_INDEX is set but not the shard count: pass --shards N (the Job's \
                         completions) or set MAZERL_SHARD_COUNT",
                    )
                })?,
            };
            return Self::new(index, count, "the Kubernetes Indexed Job");
        }
        Err(Error::invalid(
            "--shard",
            "auto found neither SLURM_ARRAY_TASK_ID (Slurm job array) nor JOB_COMPLETION_INDEX \
             (Kubernetes Indexed Job); give --shard k/n instead",
        ))
    }
}
