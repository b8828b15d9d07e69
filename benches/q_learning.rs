//! Tabular Q-learning in agent-steps/s (criterion `Throughput::Elements`): the paper's case 8
//! (alpha 0.7, gamma 0.7, epsilon 0.3) with both adaptive rules on (`mazerl::bench::q_learn_batch`,
//! the workload `mazerl bench` times), on the CPU path and on the GPU when an adapter exists (a
//! software adapter is labelled so). `MAZERL_BENCH_QUICK=1` shrinks the sizes for a smoke run.

mod common;

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mazerl::bench::q_learn_batch;
use mazerl::kernels::Device;

fn bench_device(c: &mut Criterion, name: &str, device: &Device) {
    let maze = common::paper_maze();
    let mut group = c.benchmark_group(format!("q_learning/{name}"));
    group.measurement_time(Duration::from_secs(3)).sample_size(10);
    for n in common::sizes(&[1, 64, 1024, 4096, 65536], &[1, 64, 1024]) {
        let mut batch = q_learn_batch(&maze, device, n).expect("batch");
        let k = ((1u64 << 21) / n as u64).clamp(64, 1 << 15) as u32;
        group.throughput(Throughput::Elements(n as u64 * k as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &k, |b, &k| {
            // Timed through completion: the state readback waits for the GPU.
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

fn q_learning(c: &mut Criterion) {
    common::each_device(|label, device| bench_device(c, label, device));
}

criterion_group!(benches, q_learning);
criterion_main!(benches);
