//! Claims about grasps in the physics scene: the controller sees the object where the physics has it (a can stands
//! upright for both, from the first tick to the last), so nothing reports a clearance change or a penetration while
//! nothing moves or touches — on the shipped can and on one close beside the arm.

use wholearm::run::{Cancel, run_with};
use wholearm::scenario::Scenario;

/// grasp-cylinder with the can (and its table) moved to `x`, `y`.
fn cylinder_at(x: f64, y: f64) -> Scenario {
    let path = "scenarios/grasp-cylinder.toml";
    let text = std::fs::read_to_string(path).unwrap();
    let text = text
        .replace("position = [0.375, 0.165, 0.10]", &format!("position = [{x}, {y}, 0.10]"))
        .replace("position = [0.375, 0.165, 0.30]", &format!("position = [{x}, {y}, 0.30]"));
    let mut s = Scenario::from_toml(&text, path).unwrap_or_else(|e| panic!("{e}"));
    s.duration = 0.4;
    s
}

/// The controller's smallest clearance over the first ticks of grasp-cylinder, while the arm has barely moved: the
/// can, 2 cm from the arm, stays 2 cm away. (It used to drop to 1 cm at the second tick, when the run began
/// feeding the controller the physics' pose of the can, which carried the collider's y→z turn: a can on its side.)
#[test]
fn the_cans_clearance_does_not_jump_when_the_physics_pose_takes_over() {
    let mut s = Scenario::from_file("scenarios/grasp-cylinder.toml").unwrap_or_else(|e| panic!("{e}"));
    s.duration = 0.02;
    let mut clearance = Vec::new();
    run_with(&s, &Cancel::new(), |v| clearance.push(v.output.diagnostics.min_clearance)).unwrap();
    assert_eq!(clearance.len(), 10);
    for (k, c) in clearance.iter().enumerate() {
        assert!((c - 0.02).abs() < 5e-4, "tick {k}: clearance {c} m, want the 0.02 m gap ({clearance:?})");
    }
}

/// A can 5 mm beside the arm: the approach sees it 5 mm away (inside the safe distance, which is reported), never
/// inside the arm (it used to see the lying can cut through the arm: penetration faults from the first tick, and a
/// clearance of −4.9 mm, with nothing touching).
#[test]
fn a_can_close_beside_the_arm_is_not_seen_inside_it() {
    let s = cylinder_at(0.375, 0.15);
    let summary = wholearm::run::run(&s, &Cancel::new()).unwrap();
    let clearance = summary.min_clearance.unwrap();
    assert!(clearance > 0.004, "smallest clearance {clearance} m");
    assert!(!summary.faults.contains_key("penetration"), "{:?}", summary.faults);
}
