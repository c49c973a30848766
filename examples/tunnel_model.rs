//! What the cull of far wall pairs (`scene/cull.rs`) saves a tunnel run's physics step: runs each scenario once,
//! records the arm's commanded shape at every physics step, then replays that sequence through two copies of the
//! run's scene, one with the cull and one without, stepping them alternately (which goes first alternates too), so
//! both see the same machine load. Prints each copy's step time (median and 99th percentile) and their ratio, and
//! the largest difference in the penetration the two copies report at a step (0 on the ideal arm; on the compliant
//! arm the contacts are solved in another order once pairs are culled, and the two bodies drift apart by
//! micrometres). Results: results/scene-speed.md.
//!
//! `cargo run --release --example wall_cull -- scenarios/tunnel-bent.toml scenarios/hole-narrow.toml`

use std::time::Instant;

use wholearm::robot::ArmState;
use wholearm::run::{Cancel, run_with, scene_for};
use wholearm::scenario::Scenario;
use wholearm::stats::percentiles_us;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        return Err("usage: wall_cull SCENARIO.toml ...".into());
    }
    println!(
        "| scenario | plant | physics steps | step with the cull p50 / p99 (µs) | without p50 / p99 (µs) | p50 ratio | \
         largest penetration difference (m) |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    for path in paths {
        let s = Scenario::from_file(&path)?;
        let mut shapes = Vec::new();
        let mut k = 0usize;
        run_with(&s, &Cancel::new(), |v| {
            if k.is_multiple_of(s.ticks_per_step.max(1)) {
                shapes.push(v.state.shapes().to_vec());
            }
            k += 1;
        })?;
        let mut state = ArmState::new(&s.robot)?;
        state.set_actuators(&s.robot, &s.start)?;
        let (mut on, mut off) = (scene_for(&s, &state)?, scene_for(&s, &state)?);
        off.set_wall_culling(false);
        let (mut t_on, mut t_off) = (Vec::with_capacity(shapes.len()), Vec::with_capacity(shapes.len()));
        let mut differ = 0.0_f64;
        for (i, step) in shapes.iter().enumerate() {
            state.set_shapes(&s.robot, step)?;
            let time = |scene: &mut wholearm::scene::Scene, into: &mut Vec<f64>| {
                let start = Instant::now();
                let report = scene.step(state.chain());
                into.push(start.elapsed().as_secs_f64());
                report.penetration
            };
            let (a, b) = if i % 2 == 0 {
                let a = time(&mut on, &mut t_on);
                (a, time(&mut off, &mut t_off))
            } else {
                let b = time(&mut off, &mut t_off);
                (time(&mut on, &mut t_on), b)
            };
            differ = differ.max((a - b).abs());
        }
        let [on50, on99, _, _] = percentiles_us(&mut t_on);
        let [off50, off99, _, _] = percentiles_us(&mut t_off);
        println!(
            "| {} | {} | {} | {on50:.0} / {on99:.0} | {off50:.0} / {off99:.0} | {:.2} | {differ:.1e} |",
            s.name,
            s.plant.name(),
            shapes.len(),
            off50 / on50
        );
    }
    Ok(())
}
