//! Controller benchmarks: one full tick (kinematics, objective, collision queries, Clarabel solve, projection) of
//! each shipped robot tracking a moving target, with 0, 8 and 32 inequality rows in the QP (`wholearm::bench`).
//! `wholearm bench` measures the same workloads as latency percentiles over 10⁵ ticks.

use criterion::{Criterion, criterion_group, criterion_main};
use wholearm::bench::{Run, workloads};
use wholearm::control::ControllerConfig;

fn ticks(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/robots");
    for w in workloads(&dir).unwrap() {
        let mut run = Run::new(&w, ControllerConfig::default()).unwrap();
        // Settle onto the circle first, so that the measured ticks are the steady tracking ones.
        for _ in 0..500 {
            run.tick();
        }
        c.bench_function(&format!("tick {} rows", w.name), |b| b.iter(|| run.tick().rates[0]));
    }
}

criterion_group!(benches, ticks);
criterion_main!(benches);
