//! DQN training in sample-gradients/s (minibatch samples x gradient steps; criterion
//! `Throughput::Elements`) at 1, 64 and 1024 networks of width 10 and 30, on the CPU path and on
//! the GPU when an adapter exists (a software adapter is labelled so). The workload is
//! `mazerl::bench::dqn_batch`, the one `mazerl bench` times. `MAZERL_BENCH_QUICK=1` keeps to 1 and
//! 64 networks for a smoke run.

mod common;

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mazerl::bench::{dqn_batch, dqn_workload};
use mazerl::kernels::Device;

fn bench_device(c: &mut Criterion, name: &str, device: &Device) {
    let maze = common::paper_maze();
    for hidden in [10u32, 30] {
        let mut group = c.benchmark_group(format!("dqn/{name}/h{hidden}"));
        group.measurement_time(Duration::from_secs(3)).sample_size(10);
        for n in common::sizes(&[1, 64, 1024], &[1, 64]) {
            let mut batch = dqn_batch(&maze, device, n, hidden).expect("batch");
            // Fill the replay past learn_start, so every timed step is a gradient step.
            batch.run(80).expect("warm-up");
            let k = (4096 / n as u64).clamp(4, 256) as u32;
            let samples = dqn_workload(hidden).batch_size as u64;
            group.throughput(Throughput::Elements(n as u64 * k as u64 * samples));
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
    common::each_device(|label, device| bench_device(c, label, device));
}

criterion_group!(benches, dqn);
criterion_main!(benches);
