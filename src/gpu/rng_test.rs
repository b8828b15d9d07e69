//! Host side of `shaders/rng_test.wgsl` (RNG parity only).

use bytemuck::{Pod, Zeroable};

use super::{shaders, GpuContext};
use crate::error::Result;

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct RngTestParams {
    count: u32,
    seed: u32,
    counter: u32,
    draws: u32,
    n: u32,
    row_width: u32,
    _pad0: u32,
    _pad1: u32,
}
const _: () = assert!(std::mem::size_of::<RngTestParams>() == 32);

/// Runs the kernel; returns what [`crate::cpu::rng_test::rng_test`] computes, if the GPU agrees.
pub fn rng_test(
    ctx: &GpuContext,
    count: u32,
    seed: u32,
    counter: u32,
    draws: u32,
    n: u32,
) -> Result<Vec<u32>> {
    let pipeline = ctx.pipeline(&shaders::RNG_TEST)?;
    let (_, _, row_width) = ctx.grid(count);
    let params = RngTestParams { count, seed, counter, draws, n, row_width, _pad0: 0, _pad1: 0 };
    let uniform = ctx.uniform_buffer("mazerl.rng_test.params", std::mem::size_of::<RngTestParams>() as u64);
    ctx.queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&params));
    // Sentinel-filled, so a slot the kernel never wrote shows up as u32::MAX.
    let out_bytes = vec![0xffu8; 8 * count as usize];
    let out = ctx.storage_buffer("mazerl.rng_test.out", &out_bytes, true)?;
    let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("mazerl.rng_test"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: out.as_entire_binding() },
        ],
    });
    ctx.dispatch(&pipeline, &bind, count, "mazerl.rng_test");
    let bytes = ctx.read_buffer(&out, out_bytes.len() as u64)?;
    Ok(bytemuck::pod_collect_to_vec(&bytes))
}
