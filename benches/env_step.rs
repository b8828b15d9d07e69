//! Random-action env stepping, in env-steps/s (criterion `Throughput::Elements`), on the CPU path
//! and on the GPU when an adapter exists (named in the benchmark id; a software adapter is
//! labelled so). `MAZERL_BENCH_QUICK=1` shrinks the sizes for a smoke run.

use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mazerl::batch::{new_batch, Actions};
use mazerl::env::{EnvConfig, MazeSet};
use mazerl::gpu::GpuContext;
use mazerl::maze::{Maze, ParseOptions};

fn paper_maze() -> Maze {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/mazes/paper-61x21.txt");
    Maze::load(path, &ParseOptions::default()).expect("shipped paper maze")
}

fn sizes() -> Vec<usize> {
    if std::env::var("MAZERL_BENCH_QUICK").is_ok_and(|v| v == "1") {
        vec![1, 64, 1024]
    } else {
        vec![1, 64, 1024, 4096, 65536]
    }
}

fn bench_backend(c: &mut Criterion, name: &str, gpu: Option<&Arc<GpuContext>>) {
    let set = MazeSet::single(&paper_maze()).expect("maze set");
    let mut group = c.benchmark_group(format!("env_step/{name}"));
    group.measurement_time(Duration::from_secs(3)).sample_size(10);
    for n in sizes() {
        // Steps per environment per iteration: about 2^22 env-steps per sample.
        let k = ((1u64 << 22) / n as u64).clamp(64, 1 << 16) as u32;
        let mut batch = new_batch(gpu, set.clone(), vec![0; n], EnvConfig::default()).expect("batch");
        group.throughput(Throughput::Elements(n as u64 * k as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &k, |b, &k| {
            // Timed through completion: submit, then wait for the GPU.
            b.iter_custom(|iters| {
                let t0 = Instant::now();
                for _ in 0..iters {
                    batch.run(Actions::Random, k).expect("run");
                    batch.sync().expect("sync");
                }
                t0.elapsed()
            })
        });
    }
    group.finish();
}

fn env_step(c: &mut Criterion) {
    bench_backend(c, "cpu", None);
    match GpuContext::new(true) {
        Ok(ctx) => {
            let label = if ctx.is_software() {
                format!("gpu-software-{}", ctx.adapter.name)
            } else {
                format!("gpu-{}", ctx.adapter.name)
            };
            let label: String =
                label.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
            eprintln!(
                "GPU adapter: {}{}",
                ctx.adapter.name,
                if ctx.is_software() { " (software: not a speed figure)" } else { "" }
            );
            bench_backend(c, &label, Some(&Arc::new(ctx)));
        }
        Err(e) => eprintln!("no GPU benchmark: {e}"),
    }
}

criterion_group!(benches, env_step);
criterion_main!(benches);
