//! What the exact passage wall (`scene/solid.rs`) saves a tunnel run's physics step against the wall as convex
//! pieces (with the cull of far pairs, `scene/cull.rs`): runs each scenario once, records the arm's commanded shape
//! at every physics step, then replays that sequence through two copies of the run's scene, one with each wall
//! model, stepping them alternately (which goes first alternates too), so both see the same machine load. Prints
//! each copy's step time (median and 99th percentile) and their ratio, the deepest penetration each reports over
//! the replay, and the largest difference between the two at a step. Results: results/scene-speed.md.
//!
//! `cargo run --release --example tunnel_model -- scenarios/tunnel-bent.toml scenarios/hole-narrow.toml`
//! (a family file: its instance 0)

use std::time::Instant;

use wholearm::robot::ArmState;
use wholearm::run::{Cancel, run_with, scene_for};
use wholearm::scenario::{Scenario, instance};
use wholearm::scene::{Scene, TunnelModel};
use wholearm::stats::percentiles_us;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        return Err("usage: tunnel_model SCENARIO.toml ...".into());
    }
    println!(
        "| scenario | plant | physics steps | exact wall p50 / p99 (µs) | pieces p50 / p99 (µs) | p50 ratio | \
         deepest penetration exact / pieces (m) | largest difference at a step (m) |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    for path in paths {
        let s = Scenario::from_file(&path).or_else(|_| instance(&path, 0))?;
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
        let (mut exact, mut pieces) = (scene_for(&s, &state)?, scene_for(&s, &state)?);
        pieces.set_tunnel_model(TunnelModel::Mesh)?;
        let (mut t_exact, mut t_pieces) = (Vec::with_capacity(shapes.len()), Vec::with_capacity(shapes.len()));
        let (mut deepest, mut differ) = ([0.0_f64; 2], 0.0_f64);
        for (i, step) in shapes.iter().enumerate() {
            state.set_shapes(&s.robot, step)?;
            let time = |scene: &mut Scene, into: &mut Vec<f64>| {
                let start = Instant::now();
                let report = scene.step(state.chain());
                into.push(start.elapsed().as_secs_f64());
                report.penetration
            };
            let (a, b) = if i % 2 == 0 {
                let a = time(&mut exact, &mut t_exact);
                (a, time(&mut pieces, &mut t_pieces))
            } else {
                let b = time(&mut pieces, &mut t_pieces);
                (time(&mut exact, &mut t_exact), b)
            };
            deepest = [deepest[0].max(a), deepest[1].max(b)];
            differ = differ.max((a - b).abs());
        }
        let [e50, e99, _, _] = percentiles_us(&mut t_exact);
        let [p50, p99, _, _] = percentiles_us(&mut t_pieces);
        println!(
            "| {} | {} | {} | {e50:.0} / {e99:.0} | {p50:.0} / {p99:.0} | {:.2} | {:.1e} / {:.1e} | {differ:.1e} |",
            s.name,
            s.plant.name(),
            shapes.len(),
            p50 / e50,
            deepest[0],
            deepest[1],
        );
    }
    Ok(())
}
