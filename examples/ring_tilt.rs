//! The wrapped ring's tilt and the object's rise over a grasp scenario's lift and hold: the largest angle between
//! the wrap frame's orientation at the lift's start and at any later tick, the object's largest rise and its rise
//! at the end, against the commanded lift.
//!
//! `cargo run --release --example ring_tilt -- scenarios/grasp-cylinder.toml [ring_weight]`

use nalgebra::UnitQuaternion;
use wholearm::run::{Cancel, run_with};
use wholearm::scenario::{Scenario, Task};
use wholearm::scenario_plan::TaskSpec;

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next() else {
        eprintln!("usage: ring_tilt SCENARIO [ring_weight]");
        std::process::exit(2);
    };
    let mut s = Scenario::from_file(&path).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    let Task::Grasp { lift, ring_weight, .. } = &mut s.task else {
        eprintln!("{path} is not a grasp");
        std::process::exit(1)
    };
    if let Some(w) = args.next().and_then(|a| a.parse().ok()) {
        *ring_weight = Some(w);
    }
    let lift = *lift;
    // The wrap's first section, as the plan chooses it.
    let first = match TaskSpec::of(&s).plan(&s).map(|p| p.wrapping()) {
        Ok(Some(wrapping)) => wrapping.start,
        other => {
            eprintln!("{path}: no wrapping sections ({:?})", other.err());
            std::process::exit(1)
        }
    };
    let mut start: Option<UnitQuaternion<f64>> = None;
    let (mut tilt, mut z0, mut z_end) = (0.0_f64, f64::NAN, f64::NAN);
    let summary = run_with(&s, &Cancel::new(), |v| {
        let z = v.objects[0].translation.z;
        if z0.is_nan() {
            z0 = z;
        }
        z_end = z;
        if matches!(v.phase, "lift" | "hold" | "done") {
            let q = UnitQuaternion::from_rotation_matrix(&v.state.chain().frame(first).rotation);
            tilt = tilt.max(start.get_or_insert(q).angle_to(&q));
        }
    })
    .unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    let rise = summary.object_rise.unwrap_or(f64::NAN);
    println!(
        "{}: ring tilt {:.2}°, object rise {:.1} mm (max) / {:.1} mm (end) of {:.0} mm commanded ({:.0} %), verdict {}",
        s.name,
        tilt.to_degrees(),
        rise * 1e3,
        (z_end - z0) * 1e3,
        lift * 1e3,
        100.0 * (z_end - z0) / lift,
        summary.verdict
    );
}
