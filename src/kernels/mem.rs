//! Host memory checks: refuse a batch the machine cannot hold before allocating it, with the
//! largest batch that would fit.

use crate::error::{Error, Result};

/// Refuses a batch larger than the memory the host says is available, naming the largest that
/// fits (`what` names the unit, e.g. "agents of this maze").
pub fn check_host_memory(bytes: u64, per_item: u64, what: &str) -> Result<()> {
    let Some(avail) = available_memory() else { return Ok(()) };
    if bytes > avail {
        return Err(Error::TooLarge(format!(
            "the batch needs {:.1} MiB but the host has {:.1} MiB available; at most {} {what} fit",
            bytes as f64 / 1048576.0,
            avail as f64 / 1048576.0,
            avail / per_item.max(1)
        )));
    }
    Ok(())
}

/// `MemAvailable` from /proc/meminfo, where there is one.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The error for a host allocation of `bytes` that failed.
pub fn too_large_host(bytes: u64) -> Error {
    Error::TooLarge(format!(
        "the batch needs {:.1} MiB of host memory, which could not be allocated",
        bytes as f64 / 1048576.0
    ))
}
