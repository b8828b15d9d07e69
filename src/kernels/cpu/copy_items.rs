//! CPU mirror of `shaders/copy_items.wgsl`: whole items copied within one buffer (the exploit
//! step of population-based training), [`copy_ops`], the same copies as slice moves, and [`ops`],
//! the list of copies both take.
// SYNC: shaders/copy_items.wgsl

use super::{params, CpuArgs};
use crate::error::{Error, Result};
use crate::kernels::layout::CopyParams;
use crate::kernels::table::bind::copy_items::Named;

/// The kernel table's entry point: the bindings of `shaders/copy_items.wgsl`, in order.
pub fn run(a: &mut CpuArgs) {
    let Named { params: p, ops, data } = Named::of(&mut a.bufs);
    let p: CopyParams = params(p);
    copy_items(&p, bytemuck::cast_slice(ops), data);
}

/// Flat word `w` of the ops laid end to end goes from `src + k` to `dst + k` of its op, `k` its
/// place in the op: the shader's invocation `w`, one after another.
pub fn copy_items(p: &CopyParams, ops: &[[u32; 4]], data: &mut [u32]) {
    for w in 0..p.words {
        let (mut lo, mut hi) = (0u32, p.n_ops);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if ops[mid as usize][3] <= w {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let op = ops[lo as usize];
        let k = w - op[3];
        data[(op[1] + k) as usize] = data[(op[0] + k) as usize];
    }
}

/// The same copies as [`copy_items`], op by op (sources never overlap destinations).
pub fn copy_ops(ops: &[[u32; 4]], data: &mut [u32]) {
    for &[src, dst, len, _] in ops {
        data.copy_within(src as usize..(src + len) as usize, dst as usize);
    }
}

/// The ops that copy item `src` onto item `dst` for every `(src, dst)` of `pairs`, in a binding
/// whose item `i` holds words `offsets[i]..offsets[i + 1]`, minus `base` (a chunk's first word):
/// `[src word, dst word, len, first flat word]`. Errors when an item is out of range, two items
/// differ in length, or an item is both a source and a destination (a copy would then depend on
/// the order of the copies).
pub fn ops(offsets: &[u64], pairs: &[(usize, usize)], base: u64) -> Result<Vec<[u32; 4]>> {
    let n = offsets.len().saturating_sub(1);
    let mut role = vec![0u8; n];
    let mut out = Vec::with_capacity(pairs.len());
    let mut first = 0u64;
    for &(src, dst) in pairs {
        if src >= n || dst >= n {
            return Err(Error::invalid("copy", format!("item {} is not one of the {n} items", src.max(dst))));
        }
        role[src] |= 1;
        role[dst] |= 2;
        let len = offsets[src + 1] - offsets[src];
        if len != offsets[dst + 1] - offsets[dst] {
            return Err(Error::invalid("copy", format!("items {src} and {dst} differ in length")));
        }
        if src == dst || len == 0 {
            continue;
        }
        let word = |x: u64| u32::try_from(x).map_err(|_| Error::TooLarge(format!("a copy reaches word {x}")));
        out.push([word(offsets[src] - base)?, word(offsets[dst] - base)?, word(len)?, word(first)?]);
        first += len;
        word(first)?;
    }
    if let Some(i) = role.iter().position(|&r| r == 3) {
        return Err(Error::invalid("copy", format!("item {i} is both copied from and copied onto")));
    }
    Ok(out)
}
