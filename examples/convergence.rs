//! How often the controller reaches random reachable tip poses of the 3-section pneumatic arm, and from how far.
//!
//! Targets: the tip poses of random pressures in the middle 60 % of every actuator's travel (20 seeds); starts: the
//! straight home state and another random state. Success: < 1 mm and < 1° after 16 s at 500 Hz with the default
//! configuration (no solver time limit, so the result does not depend on machine load). Prints one line per run and
//! a summary. `cargo run --release --example convergence`.

use wholearm::control::*;
use wholearm::robot::{ArmState, Robot};
use wholearm::world::{ObstacleSet, convert::to_isometry};

fn random_state(robot: &Robot, seed: usize) -> Vec<f64> {
    let m = robot.actuator_count();
    let u = (0..m).map(|i| 0.2 + 0.6 * (((i + 1) * (seed + 3) * 7919) % 1000) as f64 / 1000.0);
    robot.limits.travel.iter().zip(u).map(|(t, v)| t.min + v * (t.max - t.min)).collect()
}

fn main() {
    let robot = Robot::from_file("scenarios/robots/octarm.toml").expect("run from the repository root");
    let home = ArmState::new(&robot).unwrap().actuators().to_vec();
    let tip = |q: &[f64]| {
        let mut s = ArmState::new(&robot).unwrap();
        s.set_actuators(&robot, q).unwrap();
        to_isometry(s.chain().tip())
    };
    let (mut ok_count, mut total, mut worst_ok_turn, mut best_failed_turn) = (0, 0, 0.0_f64, f64::INFINITY);
    for seed in 0..20 {
        let target = random_state(&robot, seed);
        let goal = tip(&target);
        for (label, start) in [("straight", home.clone()), ("bent", random_state(&robot, seed + 100))] {
            let turn = (tip(&start).rotation.inverse() * goal.rotation).angle();
            let config = ControllerConfig {
                solver: SolverConfig { time_limit: f64::INFINITY, ..SolverConfig::default() },
                ..ControllerConfig::default()
            };
            let mut c = Controller::new(robot.clone(), config).unwrap();
            let mut out = c.output();
            let cmd = Command::tip(TipCommand::Pose(PoseTarget::new(goal)));
            let none = ObstacleSet::new();
            let mut q = start;
            for _ in 0..8000 {
                c.tick(&Input::new(&q, 0.002, &cmd, &none), &mut out);
                q.iter_mut().zip(&out.rates).for_each(|(q, r)| *q += r * 0.002);
            }
            let now = tip(&q);
            let pos = (now.translation.vector - goal.translation.vector).norm();
            let ori = (now.rotation.inverse() * goal.rotation).angle();
            let ok = pos < 1e-3 && ori < 1f64.to_radians();
            total += 1;
            if ok {
                ok_count += 1;
                worst_ok_turn = worst_ok_turn.max(turn);
            } else {
                best_failed_turn = best_failed_turn.min(turn);
            }
            println!(
                "seed {seed:2} from {label:8} reorientation {turn:.2} rad: {} (error {pos:.1e} m, {ori:.1e} rad, {:?})",
                if ok { "reached" } else { "NOT reached" },
                out.status
            );
        }
    }
    println!(
        "reached {ok_count}/{total}; largest reorientation reached {worst_ok_turn:.2} rad; smallest not reached \
         {best_failed_turn:.2} rad"
    );
}
