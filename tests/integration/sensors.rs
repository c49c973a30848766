//! Claims about sensors in whole runs: with a tip tracker in the loop the compliant arm, which sags by decimetres
//! from the controller's constant-curvature model, ends its reach on its target (measured on the true body), where
//! the same run open loop ends decimetres off; a tracker that goes silent mid-run is reported, the arm holds its
//! actuators while it is silent, and the reach resumes and ends on its target when readings return; a moving target
//! is followed within millimetres. (The sensor
//! models themselves — noise, the shape error's growth, latency, rate, outages, seeds — are unit tests of
//! `wholearm_sim::sensors`.)

use wholearm::run::{Cancel, run, run_with};
use wholearm::scenario::{PlantKind, Scenario, Task, instance};

/// Instance 1 of the horizontal reach family (target (0.720, 0.127, 0.898) m) on the compliant plant, with the
/// controller settings of the shipped tracker family, cut to 12 s; with its tracker if `tracker`.
fn compliant_reach(tracker: bool) -> Scenario {
    let mut s = instance("scenarios/reach-horizontal-family.toml", 1).unwrap();
    let with = Scenario::from_file("scenarios/reach-horizontal-tracker.toml").unwrap();
    assert!(matches!(with.plant, PlantKind::Compliant { .. }) && with.sensors.tracker.is_some());
    s.plant = with.plant;
    s.ticks_per_step = with.ticks_per_step;
    s.max_speed = with.max_speed;
    s.tip_gain = with.tip_gain;
    s.controller.sensing = with.controller.sensing.clone();
    s.duration = 12.0;
    if tracker {
        s.sensors = with.sensors;
    }
    s
}

#[test]
fn the_tracker_in_the_loop_brings_the_compliant_tip_onto_its_target() {
    let closed = compliant_reach(true);
    let Task::Reach { position, .. } = closed.task else { unreachable!() };
    let mut last_tip = None;
    let summary = run_with(&closed, &Cancel::new(), |v| last_tip = Some(v.body.tip_in(&closed.base))).unwrap();
    let error = (last_tip.unwrap().coords - position).norm();
    // The summary's tip error is the true body's.
    assert!((summary.final_tip_error.unwrap() - error).abs() < 1e-9);
    assert!(error < 0.005, "closed loop ends {error} m off");
    assert_eq!(summary.verdict, "pass", "{:?}", summary.criteria);
    let sensors = summary.sensors.unwrap();
    let tracker = sensors.tracker.unwrap();
    // About 100 readings a second, a few lost to dropouts; the model was off by decimetres.
    assert!(tracker.readings + tracker.lost >= 1190 && tracker.readings > 1100, "{tracker:?}");
    assert!(sensors.max_tip_offset > 0.2 && sensors.holding_ticks == 0, "{sensors:?}");
    let open = run(&compliant_reach(false), &Cancel::new()).unwrap();
    assert!(open.sensors.is_none());
    assert!(open.final_tip_error.unwrap() >= 0.10, "open loop ends {:?} m off", open.final_tip_error);
}

#[test]
fn a_silent_tracker_is_reported_and_the_arm_holds_until_it_returns() {
    let s = Scenario::from_file("scenarios/fault-tracker-dropout.toml").unwrap();
    let outage = s.sensors.tracker.as_ref().unwrap().timing.outages[0];
    let silent_after = s.controller.sensing.silent_after;
    let (mut held, mut fastest, mut stale) = (0usize, 0.0_f64, true);
    let (mut first_hold, mut last_hold) = (f64::INFINITY, 0.0_f64);
    let summary = run_with(&s, &Cancel::new(), |v| {
        let sensing = &v.output.diagnostics.sensing;
        if sensing.holding {
            held += 1;
            (first_hold, last_hold) = (first_hold.min(v.t), last_hold.max(v.t));
            // Holding: no actuator moves (no limit or collision row asks for motion here).
            fastest = fastest.max(v.output.rates.iter().fold(0.0_f64, |m, r| m.max(r.abs())));
            assert_eq!(v.output.diagnostics.active.travel + v.output.diagnostics.active.collision, 0);
        }
        // The controller is handed the last reading before the outage throughout it.
        if v.t > outage.from + 0.01 && v.t < outage.until {
            stale &= v.sensors.tip.is_some_and(|r| r.time < outage.from);
        }
    })
    .unwrap();
    assert!(stale, "a reading was delivered during the outage");
    let silent = summary.faults.get("sensor_silent").expect("sensor_silent reported");
    assert!((silent.first - (outage.from + silent_after)).abs() < 0.02, "first silent at {}", silent.first);
    // The tasks hold from silent_after into the outage until a new reading arrives (4 ms latency).
    assert!(
        (first_hold - silent.first).abs() < 0.01 && (last_hold - outage.until).abs() < 0.02,
        "{first_hold}..{last_hold}"
    );
    assert_eq!(summary.sensors.unwrap().holding_ticks, held);
    assert!(fastest < 1e-9, "an actuator moved at {fastest} while holding");
    // Then the reach resumes and ends on its target, safely.
    assert_eq!(summary.verdict, "pass", "{:?}", summary.criteria);
    assert!(summary.final_tip_error.unwrap() < 0.005);
    assert!(summary.criteria.iter().any(|c| c.name == "reported_sensor_silent" && c.pass));
}

/// A moving target (scenarios/reach-horizontal-moving.toml: ±4 cm sideways, ±2 cm up and down, a 32 s period) on
/// the compliant arm with the tracker: the true tip stays within 5 mm of it (95th percentile, every tick while it
/// moves), and the probe measures the distance to where the target is at each tick, not to where it started.
#[test]
fn the_compliant_tip_follows_a_moving_target_with_the_tracker() {
    let s = Scenario::from_file("scenarios/reach-horizontal-moving.toml").unwrap();
    let Task::Reach { position, motion: Some(m), .. } = s.task else { panic!("a moving reach: {:?}", s.task) };
    let mut worst_from_start = 0.0_f64;
    let summary = run_with(&s, &Cancel::new(), |v| {
        if v.t > m.from + m.period / 4.0 - 0.01 && v.t < m.from + m.period / 4.0 + 0.01 {
            // A quarter period in, the target is a whole amplitude away from where it started.
            worst_from_start = worst_from_start.max((v.body.tip_in(&s.base).coords - position).norm());
        }
    })
    .unwrap();
    let tracking = summary.tracking_error.expect("a moving target's tracking error");
    assert!(tracking.p95 < 0.005 && tracking.median < 0.004, "{tracking:?}");
    assert!(worst_from_start > 0.9 * m.amplitude.norm(), "the tip moved with the target: {worst_from_start}");
    assert_eq!(summary.verdict, "pass", "{:?}", summary.criteria);
    assert!(summary.criteria.iter().any(|c| c.name == "tracking_error_p95" && c.pass));
}
