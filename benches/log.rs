//! Logging cost on the run loop: queueing one tick's record to the log writer (a copy into a bounded queue), with
//! the writer thread turning records into MCAP messages on the other core. This is all a tick pays for its log.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use wholearm::log::{Backpressure, LogSetup, Recorder, TickRecord};
use wholearm::run::{Cancel, run_with};
use wholearm::scenario::Scenario;

fn record(c: &mut Criterion) {
    let path = std::env::temp_dir().join(format!("wholearm-bench-{}.mcap", std::process::id()));
    let s = Scenario::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/grasp-cylinder.toml")).unwrap();
    // A realistic record: the last tick of a short run.
    let mut last = None;
    let mut short = s.clone();
    short.duration = 0.2;
    run_with(&short, &Cancel::new(), |v| last = Some(TickRecord::new(v, &s.base))).unwrap();
    let rec = last.unwrap();
    let recorder =
        Recorder::start(LogSetup { backpressure: Backpressure::Drop, ..wholearm::run::log_setup(&s, &path) }).unwrap();
    c.bench_function("log: queue one tick record (drop when full)", |b| b.iter(|| recorder.record(black_box(&rec))));
    let stats = recorder.finish(None).unwrap();
    eprintln!("writer kept {} records, dropped {}", stats.ticks, stats.dropped);
    std::fs::remove_file(path).ok();
}

criterion_group!(benches, record);
criterion_main!(benches);
