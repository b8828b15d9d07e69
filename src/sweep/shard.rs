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
        let (k, n) = text.split_once('/').ok_or_else(|| {
            Error::invalid("--shard", format!("`{text}` is neither k/n (like 0/4) nor auto"))
        })?;
        let part = |v: &str, name: &str| {
            whole(v).map_err(|why| {
                Error::invalid(
                    "--shard",
                    format!("`{text}`: {name} `{}` {why}; give k/n with 0 <= k < n (like 0/4)", v.trim()),
                )
            })
        };
        let (k, n) = (part(k, "the index k")?, part(n, "the count n")?);
        Self::new(k, n, &format!("`{text}`"))
    }

    /// From Slurm (`SLURM_ARRAY_TASK_ID` minus `SLURM_ARRAY_TASK_MIN`, of `SLURM_ARRAY_TASK_COUNT`)
    /// or from a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX` of `--shards` or
    /// `MAZERL_SHARD_COUNT`). Slurm wins when both are set.
    pub fn auto(shards: Option<u32>, var: impl Fn(&str) -> Option<String>) -> Result<Self> {
        let num = |name: &str| -> Result<Option<u32>> {
            match var(name) {
                None => Ok(None),
                Some(v) => whole(&v)
                    .map(Some)
                    .map_err(|why| Error::invalid(name, format!("`{v}` {why} (read for --shard auto)"))),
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

/// `text` as a shard number (0..=u32::MAX), or why it is not one: negative, too large, or not a
/// whole number at all.
fn whole(text: &str) -> std::result::Result<u32, String> {
    let t = text.trim();
    if let Ok(v) = t.parse::<u32>() {
        return Ok(v);
    }
    let digits = t.strip_prefix(['-', '+']).unwrap_or(t);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        Err("is not a whole number".into())
    } else if t.starts_with('-') {
        Err("is negative".into())
    } else {
        Err(format!("is too large (at most {})", u32::MAX))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        Shard::parse(text, None, |_| None).unwrap_err().to_string()
    }

    #[test]
    fn out_of_range_parts_are_named() {
        assert_eq!(Shard::parse(" 3/4 ", None, |_| None).unwrap(), Shard { index: 3, count: 4 });
        assert!(err("0/4294967296").contains("the count n `4294967296` is too large (at most 4294967295)"));
        assert!(err("1/999999999999").contains("the count n `999999999999` is too large"));
        assert!(err("-1/3").contains("the index k `-1` is negative"));
        assert!(err("x/3").contains("the index k `x` is not a whole number"));
        assert!(err("4/4").contains("shard 4 of 4"));
        assert!(err("four").contains("neither k/n"));
        let slurm = |k: &str| match k {
            "SLURM_ARRAY_TASK_ID" => Some("1180591620717411303424".to_string()),
            "SLURM_ARRAY_TASK_COUNT" => Some("4".to_string()),
            _ => None,
        };
        let e = Shard::auto(None, slurm).unwrap_err().to_string();
        assert!(e.contains("SLURM_ARRAY_TASK_ID") && e.contains("is too large"), "{e}");
    }
}
