//! Host memory: refuse a batch the machine cannot hold before allocating it, naming the largest
//! that would fit ([`check_host_memory`], [`items_that_fit`]); and allocate a batch's large
//! per-agent buffers once, in place, in parallel, on huge pages where Linux allows it
//! ([`par_collect`]).

mod huge_pages;

use rayon::prelude::*;

use crate::error::{Error, Result};

/// Memory a batch leaves to everything else in the process (mazes, results, the runtime): the
/// check refuses a batch whose buffers would leave less than this of `MemAvailable`.
pub const RESERVE_BYTES: u64 = 256 << 20;

/// Refuses a batch of `bytes` when the host's available memory, less [`RESERVE_BYTES`], cannot
/// hold it, naming the largest number of items of `per_item` bytes that fits (`what` names the
/// unit, e.g. "agents of this maze").
pub fn check_host_memory(bytes: u64, per_item: u64, what: &str) -> Result<()> {
    let Some(avail) = available_memory() else { return Ok(()) };
    if bytes.saturating_add(RESERVE_BYTES) > avail {
        return Err(Error::TooLarge(format!(
            "the batch needs {:.1} MiB but the host has {:.1} MiB available; at most {} {what} fit",
            bytes as f64 / 1048576.0,
            avail as f64 / 1048576.0,
            fit_in(avail, per_item, 0)
        )));
    }
    Ok(())
}

/// How many items of `per_item` bytes, beside `fixed` bytes shared by the batch, the host can hold
/// now by the rule of [`check_host_memory`] (`None` where the host does not say how much memory is
/// available). A sweep sizes its batches with it, so that none is refused.
pub fn items_that_fit(per_item: u64, fixed: u64) -> Option<u64> {
    available_memory().map(|avail| fit_in(avail, per_item, fixed))
}

fn fit_in(avail: u64, per_item: u64, fixed: u64) -> u64 {
    avail.saturating_sub(RESERVE_BYTES).saturating_sub(fixed) / per_item.max(1)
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

/// `[f(0), f(1), .., f(len - 1)]`, allocated once at its final size (an error, not an abort, when
/// that fails) and written in place by all threads, each value once: a large buffer's pages are
/// first touched by the threads that fill them, and, where Linux allows, as huge pages (advised
/// before the first touch). This is how a batch's per-agent buffers are made: no second copy, no
/// growth, no single-threaded first touch.
pub fn par_collect<T: Send>(len: usize, f: impl Fn(usize) -> T + Sync + Send) -> Result<Vec<T>> {
    let mut v = reserve(len)?;
    // Indexed: rayon writes each value straight into the reserved capacity.
    (0..len).into_par_iter().with_min_len(4096).map(f).collect_into_vec(&mut v);
    Ok(v)
}

/// An empty vector with room for exactly `len` values (an error, not an abort, when that fails),
/// advised to huge pages before its first touch, for a buffer filled in order by the caller.
pub fn reserve<T>(len: usize) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| too_large_host(len as u64 * std::mem::size_of::<T>() as u64))?;
    huge_pages::advise(v.spare_capacity_mut());
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn par_collect_writes_every_value_in_order() {
        // Across rayon's minimum chunk, and one large enough to be advised to huge pages.
        for len in [0, 1, 4095, 4097, 100_003, (huge_pages::MIN_BYTES / 4) + 12_345] {
            let v = par_collect(len, |i| (i as u32).wrapping_mul(2_654_435_761)).unwrap();
            assert_eq!(v.len(), len);
            assert_eq!(v.capacity(), len, "allocated once at its size");
            if let Some(i) = (0..len).find(|&i| v[i] != (i as u32).wrapping_mul(2_654_435_761)) {
                panic!("len {len}: value {i} is {}", v[i]);
            }
        }
        let rows = par_collect(3 * 5000, |r| [r as f32 / 5000.0; 4]).unwrap();
        assert_eq!(rows[4999], [4999.0 / 5000.0; 4]);
    }

    #[test]
    fn the_largest_batch_that_fits_leaves_the_reserve() {
        let avail = RESERVE_BYTES + 10_000;
        assert_eq!(fit_in(avail, 1000, 0), 10);
        assert_eq!(fit_in(avail, 1000, 5_500), 4);
        assert_eq!(fit_in(RESERVE_BYTES / 2, 1000, 0), 0);
        assert_eq!(fit_in(avail, 0, 0), 10_000, "a zero-sized item counts as one byte");
    }

    #[test]
    fn a_batch_larger_than_the_host_is_refused_naming_what_fits() {
        let Some(avail) = available_memory() else { return };
        let per = 1 << 20;
        let e = check_host_memory(avail * 4, per, "agents of this maze").unwrap_err().to_string();
        assert!(e.contains("at most") && e.contains("agents of this maze fit") && e.contains("MiB"), "{e}");
        assert!(check_host_memory(1 << 20, per, "agents").is_ok());
    }
}
