//! Prints a scenario run as it goes: every N ticks the phase, the model's tip, each section's (s, κ, φ), the
//! controller's status and task errors, the smallest clearance, the rows, the first object's position, the physics
//! scene's penetration, the true body's tip and the controller's estimate of it (the model's tip moved by the sensed
//! offset; the model's own without sensors); then the verdict. For looking into a run before the logs of the review tools.
//!
//! `cargo run --release --example trace -- scenarios/grasp-cylinder.toml [every_n_ticks] [instance]` (a family's
//! instance)

use wholearm::run::{Cancel, run_with};
use wholearm::scenario::Scenario;

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next() else {
        eprintln!("usage: trace SCENARIO [every_n_ticks] [instance]");
        std::process::exit(2);
    };
    let every: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(250);
    let instance: Option<usize> = args.next().and_then(|s| s.parse().ok());
    let scenario = match instance.map_or_else(|| Scenario::from_file(&path), |k| wholearm::scenario::instance(&path, k))
    {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let mut k = 0;
    let result = run_with(&scenario, &Cancel::new(), |v| {
        if k % every == 0 {
            let shapes: Vec<String> = v
                .state
                .shapes()
                .iter()
                .map(|s| {
                    let p = s.to_polar();
                    format!("({:.3}, {:.2}, {:.2})", p.s, p.kappa, p.phi)
                })
                .collect();
            let tip = v.state.chain().tip().translation.vector;
            let d = &v.output.diagnostics;
            let object = v.objects.first().map(|p| p.translation.vector);
            let n = v.state.shapes().len();
            let body = v.body.point(n - 1, 1.0);
            let estimate = tip + d.sensing.tip_offset;
            println!(
                "t {:6.2} {:8} tip ({:.3}, {:.3}, {:.3}) sections {} | {} pos {:.4} point {:.4} curv {:.3} | \
                 clearance {:.4} rows {} | object {:?} | penetration {:.4} | body tip ({:.3}, {:.3}, {:.3}) \
                 estimate ({:.3}, {:.3}, {:.3})",
                v.t,
                v.phase,
                tip.x,
                tip.y,
                tip.z,
                shapes.join(" "),
                v.output.status.name(),
                d.errors.position,
                d.errors.point,
                d.errors.curvature,
                d.min_clearance,
                d.collision_rows,
                object.map(|o| [o.x, o.y, o.z]),
                v.penetration,
                body.x,
                body.y,
                body.z,
                estimate.x,
                estimate.y,
                estimate.z
            );
        }
        k += 1;
    });
    match result {
        Ok(s) => println!("{}: {}", s.scenario, s.verdict),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
