//! The crate's one use of `unsafe`: asking Linux to back a large buffer with transparent huge
//! pages (`madvise(MADV_HUGEPAGE)`), which the standard library cannot do.
//!
//! Why: a batch's Q-tables (or replay memories) are gigabytes touched at random. With 4 KiB pages
//! every first touch is a page fault (under a hypervisor, two) and every step's row is a TLB miss;
//! with 2 MiB pages there are 512 times fewer of both. Where THP is `always` this changes nothing;
//! where it is `madvise` (common, and this project's VMs) only advised memory gets huge pages.
//!
//! Why it is sound: `madvise(MADV_HUGEPAGE)` reads and writes no memory and changes no contents; it
//! marks the pages of the range as eligible for huge pages (the kernel may later merge them, keeping
//! their contents). The range passed is rounded inward to whole pages of the slice, so it lies in
//! memory the caller owns for as long as the call lasts, and no other allocation's pages are
//! touched. A failure (an old kernel, THP compiled out) leaves the memory as it was and is ignored.
#![allow(unsafe_code)]

/// Below this many bytes a buffer is not worth advising (it could not hold a whole huge page
/// once aligned, or sits in the malloc heap beside other allocations).
pub const MIN_BYTES: usize = 4 << 20;

/// Asks for huge pages for the whole pages of `buf` (memory the caller owns; typically a fresh
/// `Vec`'s spare capacity, before its first touch). Returns whether the kernel took the advice.
pub fn advise<T>(buf: &mut [T]) -> bool {
    advise_range(buf.as_mut_ptr() as usize, std::mem::size_of_val(buf))
}

#[cfg(target_os = "linux")]
fn advise_range(start: usize, len: usize) -> bool {
    const PAGE: usize = 4096;
    if len < MIN_BYTES {
        return false;
    }
    let (first, end) = (start.next_multiple_of(PAGE), (start + len) & !(PAGE - 1));
    if end <= first {
        return false;
    }
    // SAFETY: [first, end) is a whole number of pages inside the caller's buffer (rounded inward),
    // and MADV_HUGEPAGE neither reads nor writes memory nor changes its contents (module docs).
    let rc = unsafe { libc::madvise(first as *mut libc::c_void, end - first, libc::MADV_HUGEPAGE) };
    rc == 0
}

#[cfg(not(target_os = "linux"))]
fn advise_range(_start: usize, _len: usize) -> bool {
    false
}
