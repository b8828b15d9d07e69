//! What the learner benches share: run a bench body on the CPU path, then on the GPU when an
//! adapter exists (labelled `gpu-software` for a software adapter, whose figures are not speed
//! figures).

use std::sync::Arc;

use mazerl::gpu::GpuContext;

/// Calls `bench(label, gpu)` for the CPU path (`"cpu"`, `None`) and for the GPU, if any.
pub fn each_backend(mut bench: impl FnMut(&str, Option<&Arc<GpuContext>>)) {
    bench("cpu", None);
    match GpuContext::new(true) {
        Ok(ctx) => {
            let label = if ctx.is_software() { "gpu-software" } else { "gpu" };
            eprintln!(
                "GPU adapter: {}{}",
                ctx.adapter.name,
                if ctx.is_software() { " (software: not a speed figure)" } else { "" }
            );
            bench(label, Some(&Arc::new(ctx)));
        }
        Err(e) => eprintln!("no GPU benchmark: {e}"),
    }
}
