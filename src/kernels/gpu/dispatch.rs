//! The one chunked dispatcher: a kernel's buffers in device memory, split into chunks of items
//! (environments, agents) so that no binding passes the device's storage binding limit, with one
//! bind group per chunk built in the kernel table's binding order.
//!
//! How each binding splits is its [`Part`]: shared by every chunk (maze tables), a run of words per
//! item (Q-tables, networks: the chunk takes its items' runs), or structure of arrays (the env
//! state: the chunk takes its slice of every field). Items whose parameters hold offsets into
//! another binding ([`Rebase`]) get those offsets rebased to their chunk. Results never depend on
//! the split: every item's draws are keyed by its own seed and stream.
//!
//! Submission order is execution order on one queue, and a `queue.write_buffer` lands before the
//! next submit, so each dispatch sees the parameters written just before it.

use std::sync::Arc;

use super::GpuContext;
use crate::error::{Error, Result};
use crate::kernels::layout::CopyParams;
use crate::kernels::table::bind::copy_items as copy_bind;
use crate::kernels::table::{Access, Kernel, COPY_ITEMS};

/// How one binding's host words split into chunks.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Part {
    /// The whole buffer, bound in every chunk (read-only tables; the uniform at binding 0).
    Shared,
    /// Item `i`'s words are `offsets[i]..offsets[i + 1]` (`offsets` has one entry more than there
    /// are items); see [`Part::stride`] for a fixed run per item.
    Items(Vec<u64>),
    /// Structure of arrays: `fields` runs of one word per item, field-major (word `f * n + i`).
    /// A binding written before each dispatch (supplied actions) gives its field count at write time.
    Fields(u32),
}

impl Part {
    /// `words` words per item, for `n` items.
    pub fn stride(words: u64, n: usize) -> Part {
        Part::Items((0..=n as u64).map(|i| i * words).collect())
    }
}

/// Item parameters that hold an offset into another binding: word `word` of every item's run in
/// binding `binding` counts `unit`-word units of binding `of`, and is rebased to the chunk's start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rebase {
    /// The binding whose items hold the offset (their parameter structs).
    pub binding: usize,
    /// The offset's word within one item's run.
    pub word: usize,
    /// The binding the offset points into.
    pub of: usize,
    /// Words per unit of the offset.
    pub unit: u64,
}

/// One chunk: items `first..first + n`, its buffers and bind group.
struct Chunk {
    first: usize,
    n: usize,
    uniform: wgpu::Buffer,
    /// Per binding: the chunk's own buffer (`None` for shared ones and the uniform), and its size
    /// in words.
    own: Vec<Option<(wgpu::Buffer, u64)>>,
    bind: wgpu::BindGroup,
}

/// A kernel's buffers on a GPU, split into chunks.
pub struct Chunked {
    ctx: Arc<GpuContext>,
    kernel: &'static Kernel,
    pipeline: Arc<wgpu::ComputePipeline>,
    parts: Vec<Part>,
    /// Per binding: the shared buffer (`None` for per-chunk ones).
    shared: Vec<Option<wgpu::Buffer>>,
    /// Offsets into other bindings, rebased to each chunk's start on upload and on write.
    rebase: Vec<Rebase>,
    chunks: Vec<Chunk>,
    n: usize,
}

impl std::fmt::Debug for Chunked {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Chunked")
            .field("kernel", &self.kernel.name)
            .field("items", &self.n)
            .field("chunks", &self.chunks.len())
            .finish()
    }
}

/// The first chunk's first item and every chunk's item count, greedily as many items as fit every
/// per-item binding's limit (and `max_chunk`).
fn plan(parts: &[Part], n: usize, limit_words: u64, max_chunk: usize) -> Result<Vec<(usize, usize)>> {
    let mut out = Vec::new();
    let mut first = 0;
    while first < n {
        let mut end = first;
        while end < n && end - first < max_chunk.max(1) {
            let fits = parts.iter().all(|p| match p {
                Part::Items(off) => off[end + 1] - off[first] <= limit_words,
                Part::Fields(f) => *f as u64 * (end + 1 - first) as u64 <= limit_words,
                Part::Shared => true,
            });
            if !fits {
                break;
            }
            end += 1;
        }
        if end == first {
            let need = parts
                .iter()
                .map(|p| match p {
                    Part::Items(off) => off[first + 1] - off[first],
                    Part::Fields(f) => *f as u64,
                    Part::Shared => 0,
                })
                .max()
                .unwrap_or(0);
            return Err(Error::TooLarge(format!(
                "one item needs {} bytes in one binding, more than the device's storage binding limit of {} bytes; \
                 use a smaller maze, network or buffer",
                need * 4,
                limit_words * 4
            )));
        }
        out.push((first, end - first));
        first = end;
    }
    Ok(out)
}

impl Chunked {
    /// Uploads `host` (one word vector per binding, in the kernel's binding order; binding 0, the
    /// uniform, is left empty) for `n` items split by `parts`, at most `max_chunk` items a chunk.
    pub fn new(
        ctx: Arc<GpuContext>,
        kernel: &'static Kernel,
        host: &[Vec<u32>],
        parts: Vec<Part>,
        rebase: &[Rebase],
        n: usize,
        max_chunk: usize,
    ) -> Result<Self> {
        debug_assert_eq!(host.len(), kernel.bindings.len());
        debug_assert_eq!(parts.len(), kernel.bindings.len());
        let pipeline = ctx.pipeline(kernel)?;
        let label = |b: usize| format!("mazerl.{}.{}", kernel.name, kernel.bindings[b].name);
        let readable = |b: usize| kernel.bindings[b].access == Access::ReadWrite;
        let mut shared = Vec::with_capacity(parts.len());
        for (b, part) in parts.iter().enumerate() {
            shared.push(match part {
                Part::Shared if b > 0 => {
                    Some(ctx.storage_buffer(&label(b), bytemuck::cast_slice(&host[b]), readable(b))?)
                }
                _ => None,
            });
        }
        let plan = plan(&parts, n, ctx.max_binding() / 4, max_chunk)?;
        let mut this =
            Self { ctx, kernel, pipeline, parts, shared, rebase: rebase.to_vec(), chunks: Vec::new(), n };
        for (first, len) in plan {
            let mut own = Vec::with_capacity(this.parts.len());
            for b in 0..this.parts.len() {
                own.push(match this.chunk_words(&host[b], b, first, len) {
                    Some(words) => {
                        let buf =
                            this.ctx.storage_buffer(&label(b), bytemuck::cast_slice(&words), readable(b))?;
                        Some((buf, words.len() as u64))
                    }
                    None => None,
                });
            }
            let size = (host[0].len().max(1) * 4) as u64;
            let uniform = this.ctx.uniform_buffer(&label(0), size);
            let bind = this.bind_group(&uniform, &own);
            this.chunks.push(Chunk { first, n: len, uniform, own, bind });
        }
        let bytes: u64 = host.iter().map(|h| h.len() as u64 * 4).sum();
        this.ctx.check().map_err(|e| match e {
            Error::Gpu(msg) if msg.to_lowercase().contains("memory") => Error::TooLarge(format!(
                "the GPU could not allocate the batch ({:.1} MiB): {msg}; use fewer agents or environments",
                bytes as f64 / 1048576.0
            )),
            other => other,
        })?;
        Ok(this)
    }

    /// The words of binding `b` for items `first..first + len` (`None`: shared or the uniform).
    fn chunk_words(&self, host: &[u32], b: usize, first: usize, len: usize) -> Option<Vec<u32>> {
        match &self.parts[b] {
            Part::Shared => None,
            Part::Items(off) => {
                let (from, to) = (off[first] as usize, off[first + len] as usize);
                let mut words = host[from..to].to_vec();
                for r in self.rebase.iter().filter(|r| r.binding == b) {
                    let Part::Items(target) = &self.parts[r.of] else { continue };
                    let delta = (target[first] / r.unit) as u32;
                    for i in first..first + len {
                        let at = (off[i] - off[first]) as usize + r.word;
                        words[at] -= delta;
                    }
                }
                Some(words)
            }
            Part::Fields(f) => Some(fields_of(host, *f as usize, self.n, first, len)),
        }
    }

    fn bind_group(&self, uniform: &wgpu::Buffer, own: &[Option<(wgpu::Buffer, u64)>]) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry<'_>> = (0..self.parts.len())
            .map(|b| {
                let buffer = if b == 0 {
                    uniform
                } else {
                    match (&own[b], &self.shared[b]) {
                        (Some((buf, _)), _) => buf,
                        (None, Some(buf)) => buf,
                        (None, None) => unreachable!("every storage binding has a buffer"),
                    }
                };
                wgpu::BindGroupEntry { binding: b as u32, resource: buffer.as_entire_binding() }
            })
            .collect();
        self.ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&self.kernel.label()),
            layout: &self.pipeline.get_bind_group_layout(0),
            entries: &entries,
        })
    }

    /// Copies item `src`'s words of binding `b` onto item `dst`'s for every pair (see
    /// [`crate::kernels::Exec::copy_items`]): the `copy_items` kernel on the chunk's own buffer
    /// when both items are in one chunk, a read, copy and write through the host otherwise.
    pub fn copy_items(&mut self, b: usize, pairs: &[(usize, usize)]) -> Result<()> {
        let Part::Items(offsets) = &self.parts[b] else {
            return Err(Error::invalid("copy", format!("binding {b} does not hold whole items")));
        };
        let offsets = offsets.clone();
        crate::kernels::cpu::copy_items::ops(&offsets, pairs, 0)?;
        let chunk_of = |i: usize| self.chunks.iter().position(|c| (c.first..c.first + c.n).contains(&i));
        let (inside, across): (Vec<_>, Vec<_>) =
            pairs.iter().partition(|&&(s, d)| chunk_of(s) == chunk_of(d));
        let pipeline = self.ctx.pipeline(&COPY_ITEMS)?;
        let at = |b: usize| b as u32;
        for (c, chunk) in self.chunks.iter().enumerate() {
            let mine: Vec<(usize, usize)> =
                inside.iter().copied().filter(|&(s, _)| chunk_of(s) == Some(c)).collect();
            let ops = crate::kernels::cpu::copy_items::ops(&offsets, &mine, offsets[chunk.first])?;
            let Some(last) = ops.last() else { continue };
            let words = last[3] + last[2];
            let label = COPY_ITEMS.label();
            let params =
                CopyParams { n_ops: ops.len() as u32, words, row_width: self.ctx.grid(words).2, _pad0: 0 };
            let uniform = self.ctx.uniform_buffer(&label, std::mem::size_of::<CopyParams>() as u64);
            self.ctx.queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&params));
            let ops_buf =
                self.ctx.storage_buffer(&format!("{label}.ops"), bytemuck::cast_slice(&ops), false)?;
            let data = match (&chunk.own[b], &self.shared[b]) {
                (Some((buf, _)), _) | (None, Some(buf)) => buf,
                (None, None) => unreachable!("every storage binding has a buffer"),
            };
            let bind = self.ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(&label),
                layout: &pipeline.get_bind_group_layout(0),
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: at(copy_bind::params),
                        resource: uniform.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: at(copy_bind::ops),
                        resource: ops_buf.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry { binding: at(copy_bind::data), resource: data.as_entire_binding() },
                ],
            });
            self.ctx.dispatch(&pipeline, &bind, words, &label);
        }
        self.ctx.check()?;
        if !across.is_empty() {
            let mut words = self.read(b)?;
            let ops = crate::kernels::cpu::copy_items::ops(&offsets, &across, 0)?;
            crate::kernels::cpu::copy_items::copy_ops(&ops, &mut words);
            self.write(b, &words)?;
        }
        Ok(())
    }

    /// The GPU context.
    pub fn ctx(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// `(first item, items)` of every chunk.
    pub fn chunks(&self) -> Vec<(usize, usize)> {
        self.chunks.iter().map(|c| (c.first, c.n)).collect()
    }

    /// Invocations per row of chunk `c`'s dispatch grid (kernels rebuild their linear index from it).
    pub fn row_width(&self, c: usize) -> u32 {
        self.ctx.grid(self.chunks[c].n as u32 * self.kernel.threads_per_item).2
    }

    /// Writes `params` into chunk `c`'s uniform and submits one dispatch over its items.
    pub fn dispatch(&self, c: usize, params: &[u32]) {
        let chunk = &self.chunks[c];
        self.ctx.queue.write_buffer(&chunk.uniform, 0, bytemuck::cast_slice(params));
        let invocations = chunk.n as u32 * self.kernel.threads_per_item;
        self.ctx.dispatch(&self.pipeline, &chunk.bind, invocations, &self.kernel.label());
    }

    /// Binding `b` read back whole, as the host laid it out.
    pub fn read(&self, b: usize) -> Result<Vec<u32>> {
        if let Some(buf) = &self.shared[b] {
            return words(&self.ctx.read_buffer(buf, buf.size())?);
        }
        match &self.parts[b] {
            Part::Fields(f) => {
                let f = *f as usize;
                let mut out = vec![0u32; f * self.n];
                for c in &self.chunks {
                    let (buf, len) = c.own[b].as_ref().expect("per-chunk buffer");
                    let part = words(&self.ctx.read_buffer(buf, len * 4)?)?;
                    for field in 0..f {
                        out[field * self.n + c.first..][..c.n].copy_from_slice(&part[field * c.n..][..c.n]);
                    }
                }
                Ok(out)
            }
            _ => {
                let mut out = Vec::new();
                for c in &self.chunks {
                    let (buf, len) = c.own[b].as_ref().expect("per-chunk buffer");
                    out.extend(words(&self.ctx.read_buffer(buf, len * 4)?)?);
                }
                Ok(out)
            }
        }
    }

    /// Replaces binding `b`'s contents with `host` (the whole batch's words, laid out as at
    /// construction). A [`Part::Fields`] binding takes any whole number of fields, and grows its
    /// buffers (rebuilding the bind groups) when it needs more room.
    pub fn write(&mut self, b: usize, host: &[u32]) -> Result<()> {
        if let Some(buf) = &self.shared[b] {
            self.ctx.queue.write_buffer(buf, 0, bytemuck::cast_slice(host));
            return self.ctx.check();
        }
        for c in 0..self.chunks.len() {
            let (first, len) = (self.chunks[c].first, self.chunks[c].n);
            let words = match &self.parts[b] {
                // A field-major binding may change its number of fields.
                Part::Fields(_) => fields_of(host, host.len() / self.n.max(1), self.n, first, len),
                // Item offsets into other bindings are rebased to the chunk, as at construction.
                _ => self.chunk_words(host, b, first, len).expect("an item binding"),
            };
            let room = self.chunks[c].own[b].as_ref().map_or(0, |(_, w)| *w);
            if (words.len() as u64) > room {
                let label = format!("mazerl.{}.{}", self.kernel.name, self.kernel.bindings[b].name);
                let readable = self.kernel.bindings[b].access == Access::ReadWrite;
                let buf = self.ctx.zeroed_buffer(&label, words.len() as u64 * 4, readable)?;
                self.chunks[c].own[b] = Some((buf, words.len() as u64));
                let bind = self.bind_group(&self.chunks[c].uniform, &self.chunks[c].own);
                self.chunks[c].bind = bind;
            }
            let (buf, _) = self.chunks[c].own[b].as_ref().expect("just made");
            self.ctx.queue.write_buffer(buf, 0, bytemuck::cast_slice(&words));
        }
        self.ctx.check()
    }
}

/// Items `first..first + len` of every field of a field-major buffer of `n` items.
fn fields_of(host: &[u32], fields: usize, n: usize, first: usize, len: usize) -> Vec<u32> {
    let mut out = Vec::with_capacity(fields * len);
    for f in 0..fields {
        out.extend_from_slice(&host[f * n + first..f * n + first + len]);
    }
    out
}

fn words(bytes: &[u8]) -> Result<Vec<u32>> {
    Ok(bytemuck::pod_collect_to_vec::<u8, u32>(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_fit_every_binding() {
        let parts = vec![Part::Shared, Part::stride(10, 7), Part::Fields(3)];
        // 25 words: two items of the 10-word binding a chunk.
        assert_eq!(plan(&parts, 7, 25, usize::MAX).unwrap(), vec![(0, 2), (2, 2), (4, 2), (6, 1)]);
        assert_eq!(plan(&parts, 7, 1000, 3).unwrap(), vec![(0, 3), (3, 3), (6, 1)]);
        assert!(plan(&parts, 7, 9, usize::MAX).is_err(), "one item does not fit");
        let ragged = vec![Part::Items(vec![0, 5, 6, 16, 17])];
        assert_eq!(plan(&ragged, 4, 10, usize::MAX).unwrap(), vec![(0, 2), (2, 1), (3, 1)]);
    }

    #[test]
    fn fields_slice_every_field() {
        let host: Vec<u32> = (0..12).collect(); // 3 fields of 4 items
        assert_eq!(fields_of(&host, 3, 4, 1, 2), vec![1, 2, 5, 6, 9, 10]);
    }
}
