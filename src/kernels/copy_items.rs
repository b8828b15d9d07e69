//! Host wrapper of `shaders/copy_items.wgsl` (mirror: [`super::cpu::copy_items`]): whole items
//! of one binding copied onto others, population-based training's exploit step. A learner runs it
//! on its own buffers through [`super::Exec::copy_items`]; [`copy_items`] runs it alone, on
//! words the caller gives (the parity test).

use super::cpu::copy_items::ops;
use super::exec::{params_block, Exec};
use super::gpu::Part;
use super::layout::CopyParams;
use super::table::bind::{self, copy_items::Named};
use super::table::COPY_ITEMS;
use super::Device;
use crate::error::Result;

/// `data` after the copies of `pairs` (items of `item_words` words each), run by the kernel on
/// `device`.
pub fn copy_items(
    device: &Device,
    data: Vec<u32>,
    item_words: u64,
    pairs: &[(usize, usize)],
) -> Result<Vec<u32>> {
    let n = (data.len() as u64 / item_words.max(1)) as usize;
    let ops = ops(&(0..=n as u64).map(|i| i * item_words).collect::<Vec<_>>(), pairs, 0)?;
    let words = ops.last().map_or(0, |o| o[3] + o[2]);
    let host = Named { params: params_block::<CopyParams>(), ops: bytemuck::cast_slice(&ops).to_vec(), data };
    let mut exec = Exec::new(
        device,
        &COPY_ITEMS,
        host.into_vec(),
        Named { params: Part::Shared, ops: Part::Shared, data: Part::Shared }.into_vec(),
        &[],
        words as usize,
        usize::MAX,
    )?;
    exec.dispatch(|span| {
        let p = CopyParams { n_ops: ops.len() as u32, words, row_width: span.row_width, _pad0: 0 };
        bytemuck::cast_slice(&[p]).to_vec()
    })?;
    exec.read(bind::copy_items::data)
}
