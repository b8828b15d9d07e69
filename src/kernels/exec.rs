//! One executor for every kernel on either device: [`Exec`] holds a kernel's buffers (host word
//! vectors on the CPU, chunked wgpu buffers on a GPU) and runs dispatches of it. The kernel
//! wrappers (`env_step`, `q_learn`, `dqn_train`) only say what goes in each binding, how it splits
//! ([`Part`]) and what the parameter block of a dispatch holds.

use super::cpu::CpuArgs;
use super::device::Device;
use super::gpu::{Chunked, Part, Rebase};
use super::table::Kernel;
use crate::error::Result;

/// The items of one dispatch (a GPU chunk, or every item on the CPU).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    /// First item (its global index: RNG streams and offsets start there).
    pub first: u32,
    /// Items.
    pub n: u32,
    /// Invocations per row of the dispatch grid (0 on the CPU).
    pub row_width: u32,
}

/// A zeroed parameter block of type `T`, as binding 0's host words (its size sizes the uniform).
pub fn params_block<T: bytemuck::Pod>() -> Vec<u32> {
    vec![0; std::mem::size_of::<T>().div_ceil(4)]
}

/// `v` as host words, moved where `T`'s alignment is a word's (every layout struct: no copy; a
/// batch's Q-tables are most of its memory), copied otherwise.
pub fn words<T: bytemuck::Pod>(v: Vec<T>) -> Vec<u32> {
    bytemuck::allocation::try_cast_vec(v).unwrap_or_else(|(_, v)| bytemuck::pod_collect_to_vec(&v))
}

/// Host words as a vector of `T`, moved where the layouts allow it (as [`words`]), copied
/// otherwise.
pub fn from_words<T: bytemuck::Pod>(w: Vec<u32>) -> Vec<T> {
    bytemuck::allocation::try_cast_vec(w).unwrap_or_else(|(_, w)| bytemuck::pod_collect_to_vec(&w))
}

enum Imp {
    Cpu(CpuArgs),
    Gpu(Chunked),
}

/// A kernel's buffers on one device, and its dispatches.
pub struct Exec {
    kernel: &'static Kernel,
    device: Device,
    n: usize,
    /// How each binding splits into items (where an item's words are).
    parts: Vec<Part>,
    imp: Imp,
}

impl std::fmt::Debug for Exec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Exec")
            .field("kernel", &self.kernel.name)
            .field("device", &self.device.kind())
            .field("items", &self.n)
            .finish()
    }
}

impl Exec {
    /// `host` holds one word vector per binding of `kernel`, in order (binding 0, the parameter
    /// block, is written by each dispatch; its length, see [`params_block`], sizes the uniform); `parts` says how each splits across GPU
    /// chunks of at most `max_chunk` items (`usize::MAX`: as the binding limit allows).
    pub fn new(
        device: &Device,
        kernel: &'static Kernel,
        host: Vec<Vec<u32>>,
        parts: Vec<Part>,
        rebase: &[Rebase],
        n: usize,
        max_chunk: usize,
    ) -> Result<Self> {
        let imp = match device {
            Device::Cpu => Imp::Cpu(CpuArgs { bufs: host, item_seconds: Vec::new() }),
            Device::Gpu(ctx) => {
                Imp::Gpu(Chunked::new(ctx.clone(), kernel, &host, parts.clone(), rebase, n, max_chunk)?)
            }
        };
        Ok(Self { kernel, device: device.clone(), n, parts, imp })
    }

    /// The device it runs on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Copies item `src`'s words of binding `b` onto item `dst`'s for every `(src, dst)` of
    /// `pairs`: the `copy_items` kernel on a GPU (through the host for pairs in different chunks),
    /// its copies as slice moves on the CPU. No item may be both copied from and copied onto.
    pub fn copy_items(&mut self, b: usize, pairs: &[(usize, usize)]) -> Result<()> {
        let Some(Part::Items(offsets)) = self.parts.get(b) else {
            return Err(crate::error::Error::invalid(
                "copy",
                format!("binding {b} does not hold whole items"),
            ));
        };
        match &mut self.imp {
            Imp::Cpu(args) => {
                let ops = super::cpu::copy_items::ops(offsets, pairs, 0)?;
                super::cpu::copy_items::copy_ops(&ops, &mut args.bufs[b]);
                Ok(())
            }
            Imp::Gpu(g) => g.copy_items(b, pairs),
        }
    }

    /// Items (environments or agents).
    pub fn len(&self) -> usize {
        self.n
    }

    /// True for an executor without items.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The spans one dispatch covers: every item on the CPU, one span per chunk on a GPU.
    pub fn spans(&self) -> Vec<Span> {
        match &self.imp {
            Imp::Cpu(_) => vec![Span { first: 0, n: self.n as u32, row_width: 0 }],
            Imp::Gpu(g) => g
                .chunks()
                .iter()
                .enumerate()
                .map(|(c, &(first, n))| Span { first: first as u32, n: n as u32, row_width: g.row_width(c) })
                .collect(),
        }
    }

    /// One dispatch: for every span, the parameter block `params(span)` (as words), then the
    /// kernel over the span's items. On the CPU it runs to completion; on a GPU it is submitted.
    pub fn dispatch(&mut self, params: impl Fn(Span) -> Vec<u32>) -> Result<()> {
        let spans = self.spans();
        match &mut self.imp {
            Imp::Cpu(args) => {
                args.bufs[0] = params(spans[0]);
                (self.kernel.cpu)(args);
                Ok(())
            }
            Imp::Gpu(g) => {
                for (c, span) in spans.into_iter().enumerate() {
                    g.dispatch(c, &params(span));
                }
                g.ctx().check()
            }
        }
    }

    /// Binding `b`'s words, as the host laid them out (a readback on a GPU).
    pub fn read(&self, b: usize) -> Result<Vec<u32>> {
        match &self.imp {
            Imp::Cpu(args) => Ok(args.bufs[b].clone()),
            Imp::Gpu(g) => g.read(b),
        }
    }

    /// Runs `f` on binding `b`'s words: borrowed on the CPU (no copy), read back on a GPU.
    pub fn with_words<R>(&self, b: usize, f: impl FnOnce(&[u32]) -> R) -> Result<R> {
        match &self.imp {
            Imp::Cpu(args) => Ok(f(&args.bufs[b])),
            Imp::Gpu(g) => Ok(f(&g.read(b)?)),
        }
    }

    /// Binding `b` as a vector of `T` (a copy on the CPU; on a GPU the readback itself).
    pub fn read_as<T: bytemuck::Pod>(&self, b: usize) -> Result<Vec<T>> {
        match &self.imp {
            Imp::Cpu(args) => Ok(bytemuck::pod_collect_to_vec(&args.bufs[b])),
            Imp::Gpu(g) => Ok(from_words(g.read(b)?)),
        }
    }

    /// Binding `b` as a slice of `T`: borrowed on the CPU (no copy: a batch's networks are most of
    /// its memory), read back on a GPU. `T` must have a word's alignment.
    pub fn borrow_as<T: bytemuck::Pod>(&self, b: usize) -> Result<std::borrow::Cow<'_, [T]>> {
        match &self.imp {
            Imp::Cpu(args) => Ok(std::borrow::Cow::Borrowed(bytemuck::cast_slice(&args.bufs[b]))),
            Imp::Gpu(g) => Ok(std::borrow::Cow::Owned(from_words(g.read(b)?))),
        }
    }

    /// Binding `b` as a vector of `T`, ending the executor: on the CPU the buffer itself, moved
    /// out (no copy, so no second copy of a batch's tables at its end); on a GPU a readback.
    pub fn into_binding<T: bytemuck::Pod>(self, b: usize) -> Result<Vec<T>> {
        match self.imp {
            Imp::Cpu(mut args) => Ok(from_words(std::mem::take(&mut args.bufs[b]))),
            Imp::Gpu(g) => Ok(from_words(g.read(b)?)),
        }
    }

    /// Replaces binding `b`'s words (laid out as at construction; a [`Part::Fields`] binding may
    /// change its number of fields).
    pub fn write(&mut self, b: usize, words: &[u32]) -> Result<()> {
        match &mut self.imp {
            Imp::Cpu(args) => {
                args.bufs[b].clear();
                args.bufs[b].extend_from_slice(words);
                Ok(())
            }
            Imp::Gpu(g) => g.write(b, words),
        }
    }

    /// Seconds each item's own computation took, where the CPU mirror times items one by one.
    pub fn item_seconds(&self) -> Option<&[f64]> {
        match &self.imp {
            Imp::Cpu(args) if !args.item_seconds.is_empty() => Some(&args.item_seconds),
            _ => None,
        }
    }

    /// Words one binding may hold per chunk on this device (`None`: no limit, the CPU).
    pub fn binding_limit_words(&self) -> Option<u64> {
        self.device.gpu_context().map(|ctx| ctx.max_binding() / 4)
    }

    /// Items of the largest span.
    pub fn largest_span(&self) -> usize {
        self.spans().iter().map(|s| s.n as usize).max().unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::gpu::Part;
    use crate::kernels::layout::{AgentState, RngTestParams};
    use crate::kernels::table::bind::rng_test::{self, Named};
    use crate::kernels::table::RNG_TEST;

    /// A batch's buffers go into the kernel and come out of it moved, not copied (a large batch's
    /// tables would otherwise exist twice).
    #[test]
    fn host_buffers_are_moved_in_and_out() {
        let q: Vec<[f32; 4]> = (0..5000).map(|i| [i as f32; 4]).collect();
        let at = q.as_ptr() as usize;
        let w = words(q);
        assert_eq!((w.as_ptr() as usize, w.len()), (at, 20_000));
        let back: Vec<[f32; 4]> = from_words(w.clone());
        assert_eq!(back[4321], [4321.0; 4]);
        let states = words(vec![AgentState::default(); 3]);
        assert_eq!(states.len(), 3 * std::mem::size_of::<AgentState>() / 4);

        let out = vec![7u32; 2 * 1000];
        let at = out.as_ptr() as usize;
        let host = Named { params: params_block::<RngTestParams>(), out };
        let exec = Exec::new(
            &Device::Cpu,
            &RNG_TEST,
            host.into_vec(),
            Named { params: Part::Shared, out: Part::Fields(2) }.into_vec(),
            &[],
            1000,
            usize::MAX,
        )
        .unwrap();
        let out: Vec<[u32; 2]> = exec.into_binding(rng_test::out).unwrap();
        assert_eq!((out.as_ptr() as usize, out.len(), out[999]), (at, 1000, [7, 7]));
    }
}
