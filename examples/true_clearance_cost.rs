//! What the physics check's true clearance costs a run: runs scenarios and times, every tick, the same check the run
//! makes (`probe::TrueClearance::observe` on the tick's true body against the obstacles and objects where they are,
//! as the run does: touchable obstacles left out, and the objects once a grasp's approach is over), beside the
//! run's own controller tick and physics step. Results: results/contact-bound.md.
//!
//! `cargo run --release --example true_clearance_cost -- scenarios/tunnel-bent.toml scenarios/reach-pillar.toml`

use std::time::Instant;

use wholearm::probe::TrueClearance;
use wholearm::run::{Cancel, run_with};
use wholearm::scenario::Scenario;
use wholearm::stats::percentiles_us;
use wholearm::world::ObstacleId;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        return Err("usage: true_clearance_cost SCENARIO.toml ...".into());
    }
    println!(
        "| scenario | plant | ticks | check p50 / p99 (µs) | controller tick p50 (µs) | physics step p50 (µs) | run wall per tick (µs) | check / wall |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    for path in paths {
        let s = Scenario::from_file(&path)?;
        let mut truth = s.world_set(true)?;
        let mut check = TrueClearance::new(&s.robot, s.controller.collision.influence_distance);
        let (n, inv) = (s.obstacles.len(), s.base.inverse());
        let mut times = Vec::new();
        let summary = run_with(&s, &Cancel::new(), |v| {
            let start = Instant::now();
            for (j, pose) in v.objects.iter().enumerate() {
                let _ = truth.set_pose(ObstacleId(n + j), inv * pose);
            }
            // The run's rule (`World::keeps_clear`): the objects are obstacles only while the plan says so, which
            // for a grasp is its approach.
            let objects = s.objects.is_empty() || v.phase == "approach";
            check.observe(v.t, v.body, &truth, |i| s.obstacle_contact.get(i).map_or(objects, Option::is_none));
            times.push(start.elapsed().as_secs_f64());
        })?;
        let [p50, p99, _, _] = percentiles_us(&mut times);
        let total: f64 = times.iter().sum();
        let wall = summary.wall_time - total;
        println!(
            "| {} | {} | {} | {p50:.1} / {p99:.1} | {:.1} | {:.1} | {:.1} | {:.1} % |",
            s.name,
            summary.plant,
            summary.ticks,
            summary.tick_us.p50,
            summary.physics_us.p50,
            1e6 * wall / summary.ticks as f64,
            100.0 * total / wall,
        );
    }
    Ok(())
}
