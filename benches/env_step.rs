//! Random-action env stepping, in env-steps/s (criterion `Throughput::Elements`), on the CPU path
//! and on the GPU when an adapter exists (a software adapter is labelled so).
//! `MAZERL_BENCH_QUICK=1` shrinks the sizes for a smoke run.

mod common;

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mazerl::env::{Actions, EnvBatch, EnvConfig, MazeSet};
use mazerl::kernels::Device;

fn bench_device(c: &mut Criterion, name: &str, device: &Device) {
    let set = MazeSet::single(&common::paper_maze()).expect("maze set");
    let mut group = c.benchmark_group(format!("env_step/{name}"));
    group.measurement_time(Duration::from_secs(3)).sample_size(10);
    for n in common::sizes(&[1, 64, 1024, 4096, 65536], &[1, 64, 1024]) {
        // Steps per environment per iteration: about 2^22 env-steps per sample.
        let k = ((1u64 << 22) / n as u64).clamp(64, 1 << 16) as u32;
        let mut batch = EnvBatch::new(device, set.clone(), vec![0; n], EnvConfig::default()).expect("batch");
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
    common::each_device(|label, device| bench_device(c, label, device));
}

criterion_group!(benches, env_step);
criterion_main!(benches);
