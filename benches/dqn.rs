//! DQN training in sample-gradients/s (minibatch samples x gradient steps; criterion
//! `Throughput::Elements`) at 1, 64 and 1024 networks of width 10 and 30, on the CPU path and on
//! the GPU when an adapter exists (a software adapter is labelled so). The workload is
//! `mazerl::bench::dqn_workload`, the one `mazerl bench` times. `MAZERL_BENCH_QUICK=1` keeps
//! to 1 and 64 networks for a smoke run.

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mazerl::bench::dqn_workload;
use mazerl::dqn::{new_dqn_batch, DqnBatchConfig, DqnBatchData};
use mazerl::gpu::GpuContext;
use mazerl::maze::{Maze, ParseOptions};

fn sizes() -> Vec<usize> {
    if std::env::var("MAZERL_BENCH_QUICK").is_ok_and(|v| v == "1") {
        vec![1, 64]
    } else {
        vec![1, 64, 1024]
    }
}

fn bench_backend(c: &mut Criterion, name: &str, gpu: Option<&Arc<GpuContext>>) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/mazes/paper-61x21.txt");
    let maze = Maze::load(path, &ParseOptions::default()).expect("paper maze");
    for hidden in [10u32, 30] {
        let mut group = c.benchmark_group(format!("dqn/{name}/h{hidden}"));
        group.measurement_time(Duration::from_secs(3)).sample_size(10);
        for n in sizes() {
            let cfgs = dqn_workload(n, hidden);
            let data = DqnBatchData::new(std::slice::from_ref(&maze), &cfgs, &DqnBatchConfig::default())
                .expect("batch");
            let mut batch = new_dqn_batch(gpu, data).expect("backend");
            // Fill the replay past learn_start, so every timed step is a gradient step.
            batch.run(80).expect("warm-up");
            let k = (4096 / n as u64).clamp(4, 256) as u32;
            group.throughput(Throughput::Elements(n as u64 * k as u64 * cfgs[0].batch_size as u64));
            group.bench_with_input(BenchmarkId::from_parameter(n), &k, |b, &k| {
                b.iter_custom(|iters| {
                    let t0 = Instant::now();
                    for _ in 0..iters {
                        batch.run(k).expect("run");
                        batch.states().expect("states");
                    }
                    t0.elapsed()
                })
            });
        }
        group.finish();
    }
}

fn dqn(c: &mut Criterion) {
    common::each_backend(|label, gpu| bench_backend(c, label, gpu));
}

criterion_group!(benches, dqn);
criterion_main!(benches);
