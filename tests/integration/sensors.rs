//! Claims about sensors in a run.

use wholearm::run::{Cancel, run_with};
use wholearm::scenario::instance;

#[test]
fn scratch_probe() {
    let speed: f64 = std::env::var("WA_SPEED").unwrap().parse().unwrap();
    for k in 0..12usize {
        let mut s = instance("scenarios/reach-horizontal-tracker.toml", k).unwrap();
        s.duration = 20.0; s.tip_gain = std::env::var("WA_GAIN").unwrap().parse().unwrap();
        s.max_speed = speed;
        let wholearm::scenario::Task::Reach { position, .. } = s.task else { unreachable!() };
        let travel = s.robot.limits.travel.clone();
        let (mut within, mut qmax, mut late_max) = (None, 0.0f64, 0.0f64);
        let summary = run_with(&s, &Cancel::new(), |v| {
            let tip = v.body.tip_in(&s.base);
            let e = (tip.coords - position).norm();
            if e < 0.005 && within.is_none() { within = Some(v.t); }
            if e > 0.01 { within = None; }
            if v.t > 15.0 { late_max = late_max.max(e); }
            for (q, r) in v.state.actuators().iter().zip(&travel) {
                qmax = qmax.max((q - r.min) / (r.max - r.min));
            }
        })
        .unwrap();
        println!("{k} target ({:.3},{:.3},{:.3}) err {:.4} max_after15 {:.4} within5mm_from {:?} qmax {:.2} wall {:.1}", position.x, position.y, position.z, summary.final_tip_error.unwrap(), late_max, within, qmax, summary.wall_time);
    }
}
