//! What the benches share: run a bench body on the CPU path, then on the GPU when an adapter
//! exists (labelled `gpu-software` for a software adapter, whose figures are not speed figures),
//! and the sizes (`MAZERL_BENCH_QUICK=1` shrinks them for a smoke run).

use mazerl::kernels::Device;
use mazerl::maze::{Maze, ParseOptions};

/// Calls `bench(label, device)` for the CPU path (`"cpu"`) and for the GPU, if any.
pub fn each_device(mut bench: impl FnMut(&str, &Device)) {
    bench("cpu", &Device::Cpu);
    match Device::gpu(true) {
        Ok(gpu) => {
            let label = if gpu.is_software() { "gpu-software" } else { "gpu" };
            let note = if gpu.is_software() { " (software: not a speed figure)" } else { "" };
            eprintln!("GPU adapter: {}{note}", gpu.name());
            bench(label, &gpu);
        }
        Err(e) => eprintln!("no GPU benchmark: {e}"),
    }
}

/// `full`, or `quick` under `MAZERL_BENCH_QUICK=1`.
pub fn sizes(full: &[usize], quick: &[usize]) -> Vec<usize> {
    if std::env::var("MAZERL_BENCH_QUICK").is_ok_and(|v| v == "1") {
        quick.to_vec()
    } else {
        full.to_vec()
    }
}

/// The shipped paper maze.
pub fn paper_maze() -> Maze {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/mazes/paper-61x21.txt");
    Maze::load(path, &ParseOptions::default()).expect("shipped paper maze")
}
