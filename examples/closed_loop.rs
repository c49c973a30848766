//! Sensors in the loop against the open loop: every instance of a reach scenario run with its sensors and without
//! them (the controller closing its loop on actuator values only), on the scenario's plant. Prints a Markdown table:
//! per instance the target, the final tip error of each run (on the true body), when the closed-loop tip came
//! within 5 mm of its target to stay, the largest error over the last 2 s (steady state), the largest actuator
//! travel used (1: an actuator at its bound), the largest model offset the controller estimated at the tip, the
//! tracker's readings, and the faults the closed-loop run reported.
//!
//! `cargo run --release --example closed_loop -- SCENARIO [--sensors-from FILE] [--gain G] [--speed V] [--duration D]`
//!
//! `--sensors-from` takes the plant, the sensors and the controller's sensing settings of another scenario file
//! (e.g. reach-horizontal-family.toml's whole box with reach-horizontal-tracker.toml's tracker); `--gain`,
//! `--speed`, `--duration` override `[controller] tip_gain`, `max_speed` and `duration`.

use wholearm::run::{Cancel, run_with};
use wholearm::scenario::{Scenario, Task, instances};

fn fail(message: String) -> ! {
    eprintln!("error: {message}");
    std::process::exit(1)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: closed_loop SCENARIO [--sensors-from FILE] [--gain G] [--speed V] [--duration D]");
        std::process::exit(2);
    };
    let option = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1));
    let number =
        |name: &str| option(name).map(|v| v.parse::<f64>().unwrap_or_else(|e| fail(format!("{name} {v}: {e}"))));
    let from = option("--sensors-from").map(|p| Scenario::from_file(p).unwrap_or_else(|e| fail(e.to_string())));
    let scenarios = instances(path).unwrap_or_else(|e| fail(e.to_string()));
    println!(
        "| instance | target (m) | open loop: tip error (mm) | closed loop: tip error (mm) | within 5 mm from (s) | \
         last 2 s: largest error (mm) | travel used | largest tip offset (m) | tracker readings (lost) | faults |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    let (mut open_errors, mut closed_errors) = (Vec::new(), Vec::new());
    for mut s in scenarios {
        if let Some(f) = &from {
            (s.plant, s.ticks_per_step, s.sensors) = (f.plant, f.ticks_per_step, f.sensors.clone());
            s.controller.sensing = f.controller.sensing.clone();
        }
        s.tip_gain = number("--gain").unwrap_or(s.tip_gain);
        s.max_speed = number("--speed").unwrap_or(s.max_speed);
        s.duration = number("--duration").unwrap_or(s.duration);
        let Task::Reach { position, .. } = s.task else { fail(format!("{}: not a reach", s.name)) };
        if s.sensors.is_empty() {
            fail(format!("{}: no sensors (give --sensors-from)", s.name));
        }
        let open = Scenario { sensors: Default::default(), ..s.clone() };
        let a = run_with(&open, &Cancel::new(), |_| {}).unwrap_or_else(|e| fail(format!("{}: {e}", s.name)));
        let travel = s.robot.limits.travel.clone();
        let (mut within, mut late, mut used) = (None, 0.0_f64, 0.0_f64);
        let b = run_with(&s, &Cancel::new(), |v| {
            let e = (v.body.tip_in(&s.base).coords - position).norm();
            match within {
                None if e < 0.005 => within = Some(v.t),
                Some(_) if e >= 0.005 => within = None,
                _ => {}
            }
            if v.t > s.duration - 2.0 {
                late = late.max(e);
            }
            for (q, r) in v.state.actuators().iter().zip(&travel) {
                used = used.max((q - r.min) / (r.max - r.min)).max((r.max - q) / (r.max - r.min));
            }
        })
        .unwrap_or_else(|e| fail(format!("{}: {e}", s.name)));
        let (ea, eb) = (a.final_tip_error.unwrap_or(f64::NAN), b.final_tip_error.unwrap_or(f64::NAN));
        open_errors.push(ea);
        closed_errors.push(eb);
        let tracker =
            b.sensors.and_then(|r| r.tracker).map_or("—".into(), |t| format!("{} ({})", t.readings, t.lost));
        let offset = b.sensors.map_or(f64::NAN, |r| r.max_tip_offset);
        let faults: Vec<&str> = b.faults.keys().copied().collect();
        println!(
            "| {} | ({:.3}, {:.3}, {:.3}) | {:.1} | {:.2} | {} | {:.2} | {:.2} | {offset:.3} | {tracker} | {} |",
            s.name,
            position.x,
            position.y,
            position.z,
            ea * 1e3,
            eb * 1e3,
            within.map_or("—".into(), |t| format!("{t:.2}")),
            late * 1e3,
            used,
            faults.join(", "),
        );
    }
    for (name, errors) in [("open loop", &mut open_errors), ("closed loop", &mut closed_errors)] {
        errors.sort_by(f64::total_cmp);
        if let (Some(median), Some(largest)) = (errors.get(errors.len() / 2), errors.last()) {
            println!(
                "\n{name}, {} reaches: median tip error {:.2} mm, largest {:.2} mm",
                errors.len(),
                median * 1e3,
                largest * 1e3
            );
        }
    }
}
