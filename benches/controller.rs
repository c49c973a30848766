//! Controller benchmarks: one full tick (kinematics, objective, collision queries, Clarabel solve, projection) of
//! each shipped robot tracking a moving target, with 0, 8 and 32 inequality rows in the QP, and `octarm/8` with a
//! new tip-tracker reading, and a tracker and a 16-point shape reading, every tick (`wholearm::bench`).
//! `wholearm bench` measures the same workloads as latency percentiles over 10⁵ ticks.
//!
//! Each iteration times the tick alone: the sensor readings (`Run::sense`, the plant's part) are made before the
//! clock starts, for every workload alike.

use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use wholearm::bench::{Run, workloads};
use wholearm::control::ControllerConfig;

fn ticks(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/robots");
    for w in workloads(&dir).unwrap() {
        let mut run = Run::new(&w, ControllerConfig::default()).unwrap();
        // Settle onto the circle first, so that the measured ticks are the steady tracking ones.
        for _ in 0..500 {
            run.sense();
            run.tick();
        }
        c.bench_function(&format!("tick {} rows", w.name), |b| {
            b.iter_custom(|iters| {
                let mut spent = Duration::ZERO;
                for _ in 0..iters {
                    run.sense();
                    let start = Instant::now();
                    black_box(run.tick().rates[0]);
                    spent += start.elapsed();
                }
                spent
            })
        });
    }
}

criterion_group!(benches, ticks);
criterion_main!(benches);
