//! Tabular Q-learning in agent-steps/s (criterion `Throughput::Elements`): the paper's case 8
//! (alpha 0.7, gamma 0.7, epsilon 0.3) with both adaptive rules on, on the CPU path and on the GPU
//! when an adapter exists (a software adapter is labelled so). `MAZERL_BENCH_QUICK=1` shrinks the
//! sizes for a smoke run.

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mazerl::bench::q_learn_workload;
use mazerl::env::MazeSet;
use mazerl::gpu::GpuContext;
use mazerl::maze::{Maze, ParseOptions};
use mazerl::qlearn::{new_q_batch, BatchConfig, QBatchData};

fn sizes() -> Vec<usize> {
    if std::env::var("MAZERL_BENCH_QUICK").is_ok_and(|v| v == "1") {
        vec![1, 64, 1024]
    } else {
        vec![1, 64, 1024, 4096, 65536]
    }
}

fn bench_backend(c: &mut Criterion, name: &str, gpu: Option<&Arc<GpuContext>>) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/mazes/paper-61x21.txt");
    let set = MazeSet::single(&Maze::load(path, &ParseOptions::default()).expect("paper maze")).expect("set");
    let mut group = c.benchmark_group(format!("q_learning/{name}"));
    group.measurement_time(Duration::from_secs(3)).sample_size(10);
    for n in sizes() {
        let data =
            QBatchData::new(set.clone(), &q_learn_workload(n), &BatchConfig::default()).expect("batch");
        let mut batch = new_q_batch(gpu, data).expect("backend");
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
    common::each_backend(|label, gpu| bench_backend(c, label, gpu));
}

criterion_group!(benches, q_learning);
criterion_main!(benches);
