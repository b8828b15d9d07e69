//! Host wrapper of `shaders/rng_test.wgsl` (mirror: [`super::cpu::rng_test`]), for the RNG
//! parity test only.

use super::exec::{params_block, Exec};
use super::gpu::Part;
use super::layout::RngTestParams;
use super::table::bind::rng_test::{self, Named};
use super::table::RNG_TEST;
use super::Device;
use crate::error::Result;

/// Runs the kernel on `device`: the words [`super::cpu::rng_test::rng_test`] computes, if the
/// device agrees. The output starts filled with a sentinel (`u32::MAX`), so a slot the kernel
/// never wrote shows.
pub fn rng_test(
    device: &Device,
    count: u32,
    seed: u32,
    counter: u32,
    draws: u32,
    n: u32,
) -> Result<Vec<u32>> {
    let host = Named { params: params_block::<RngTestParams>(), out: vec![u32::MAX; 2 * count as usize] };
    let mut exec = Exec::new(
        device,
        &RNG_TEST,
        host.into_vec(),
        Named { params: Part::Shared, out: Part::Fields(2) }.into_vec(),
        &[],
        count as usize,
        usize::MAX,
    )?;
    exec.dispatch(|span| {
        let p = RngTestParams {
            count: span.n,
            seed,
            counter,
            draws,
            n,
            row_width: span.row_width,
            _pad0: 0,
            _pad1: 0,
        };
        bytemuck::cast_slice(&[p]).to_vec()
    })?;
    exec.read(rng_test::out)
}
