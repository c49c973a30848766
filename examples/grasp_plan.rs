//! Plans the grasp of each scenario given and prints the planner's report: the wrap it chose, the residuals of the
//! shape program (surface error, constraint residual, keyframes), the lift load and the planner's time, or the
//! reason it cannot grasp. A family is planned instance by instance, each named with the values it drew.
//!
//! `cargo run --release --example grasp_plan -- scenarios/grasp-*.toml`

use wholearm::plan::{GraspConfig, GraspPlanner, Planner};
use wholearm::scenario::instances;
use wholearm::scenario_plan::TaskSpec;

fn main() {
    let mut times = Vec::new();
    for file in std::env::args().skip(1) {
        let scenarios = match instances(&file) {
            Ok(s) => s,
            Err(e) => {
                println!("{file}: {e}");
                continue;
            }
        };
        for s in scenarios {
            let path = match &s.instance {
                Some((k, drawn)) => {
                    let values: Vec<String> = drawn.iter().map(|(field, v)| format!("{field} = {v:.4}")).collect();
                    format!("{file}#{k} ({})", values.join(", "))
                }
                None => file.clone(),
            };
            plan(&s, &path, &mut times);
        }
    }
    times.sort_by(f64::total_cmp);
    if let (Some(mid), Some(max)) = (times.get(times.len() / 2), times.last()) {
        println!("planner time over {} plans: median {mid:.3} s, worst {max:.3} s", times.len());
    }
}

/// Plans the grasp of `s` (if it is one), prints the report under `path` and keeps the planner's time.
fn plan(s: &wholearm::scenario::Scenario, path: &str, times: &mut Vec<f64>) {
    let TaskSpec::Grasp(task, _, _, sag) = TaskSpec::of(s) else { return };
    let config = GraspConfig { max_speed: s.max_speed, sag, ..GraspConfig::default() };
    let clock = std::time::Instant::now();
    let plan = GraspPlanner { config }.plan(&task, &s.robot);
    let time = clock.elapsed().as_secs_f64();
    times.push(time);
    match plan {
        Ok(p) => {
            let r = p.report();
            println!(
                "{path}: sections {:?}, enclosure {:.0}°, surface error {:.1} mm, constraint residual {:.1e}, \
                     keyframe error {:.1} mm (residual {:.1e}), load {}, iterations {}, time {:.3} s",
                r.wrapping,
                r.enclosure.to_degrees(),
                r.surface_error * 1e3,
                r.violation,
                r.keyframe_error * 1e3,
                r.keyframe_violation,
                r.load.map_or("-".into(), |l| format!("{:.0} %", 100.0 * l)),
                r.iterations,
                time
            );
        }
        Err(e) => println!("{path}: {e} (time {time:.3} s)"),
    }
}
