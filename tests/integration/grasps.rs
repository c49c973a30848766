//! Claims about grasps in the physics scene: the controller sees the object where the physics has it (a can stands
//! upright for both, from the first tick to the last), so nothing reports a clearance change or a penetration while
//! nothing moves or touches — on the shipped can and on one close beside the arm. With two sections below the wrap
//! (octarm4), the lift raises the wrapped ring level: its tilt stays within 5° and the object rises at least 80 % of
//! the commanded lift, beside the arm and off to its side; without the orientation hold it tilts 8° and more.

use nalgebra::UnitQuaternion;
use wholearm::run::{Cancel, run_with};
use wholearm::scenario::{Scenario, Task};
use wholearm::scenario_plan::TaskSpec;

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

/// A grasp run's largest tilt of the wrapped ring over lift and hold (the angle between the wrap frame's orientation
/// at the lift's first tick and at each later one), rad, and the object's rise at the end over the commanded lift,
/// with the scenario's ring weight replaced by `ring_weight` if given.
fn ring_tilt_and_rise(path: &str, ring_weight: Option<f64>) -> (f64, f64) {
    let mut s = Scenario::from_file(path).unwrap_or_else(|e| panic!("{e}"));
    let Task::Grasp { lift, ring_weight: w, .. } = &mut s.task else { panic!("{path} is not a grasp") };
    if ring_weight.is_some() {
        *w = ring_weight;
    }
    let lift = *lift;
    // The wrap's first section, as the plan chooses it.
    let first = TaskSpec::of(&s).plan(&s).unwrap_or_else(|e| panic!("{path}: {e}")).wrapping().unwrap().start;
    let (mut start, mut tilt, mut z) = (None::<UnitQuaternion<f64>>, 0.0_f64, Vec::new());
    let mut phases = Vec::new();
    run_with(&s, &Cancel::new(), |v| {
        z.push(v.objects[0].translation.z);
        if phases.last() != Some(&v.phase) {
            phases.push(v.phase);
        }
        if matches!(v.phase, "lift" | "hold" | "done") {
            let q = UnitQuaternion::from_rotation_matrix(&v.state.chain().frame(first).rotation);
            tilt = tilt.max(start.get_or_insert(q).angle_to(&q));
        }
    })
    .unwrap_or_else(|e| panic!("{path}: {e}"));
    assert_eq!(phases, ["approach", "wrap", "settle", "lift", "hold", "done"], "{path}");
    (tilt, (z[z.len() - 1] - z[0]) / lift)
}

const OCTARM4_GRASPS: [&str; 2] = ["scenarios/grasp-cylinder-octarm4.toml", "scenarios/grasp-side-octarm4.toml"];

/// octarm4 wraps with its distal two sections and lifts with the proximal two, six shape parameters for the wrap
/// frame's six pose values: holding its orientation (the planner's default there), the ring stays within 5° of
/// level and the can rises at least 80 % of the commanded 6 cm (measured: 0.4° and 96 % beside the arm, 1.2° and
/// 88 % off to its side).
#[test]
fn on_octarm4_the_lift_raises_the_ring_level() {
    for path in OCTARM4_GRASPS {
        let (tilt, rise) = ring_tilt_and_rise(path, None);
        assert!(tilt <= 5f64.to_radians(), "{path}: the ring tilts {:.2}°", tilt.to_degrees());
        assert!(rise >= 0.8, "{path}: the can rises {:.0} % of the lift", 100.0 * rise);
    }
}

/// The same lifts without the orientation row (weight 0): the plan's lifted keyframe already moves the whole ring
/// rigidly (every sampled wrap point raised by the lift, solved before the arm moves), and tracking it keeps the
/// ring level by itself (measured 0.6°), where raising only the wrap's start (the planner before issue 14) turned
/// it by 8.2° and 8.7°.
#[test]
fn on_octarm4_the_planned_lift_keeps_the_ring_level_without_the_orientation_row() {
    for path in OCTARM4_GRASPS {
        let (tilt, rise) = ring_tilt_and_rise(path, Some(0.0));
        assert!(tilt <= 3f64.to_radians(), "{path}: the ring tilts {:.2}°", tilt.to_degrees());
        assert!(rise >= 0.8, "{path}: the can rises {:.0} % of the lift", 100.0 * rise);
    }
}

/// On the three-section octarm one section lies below the wrap: its end cannot rise without turning, so the
/// planner leaves the ring free by default and grasp-cylinder lifts with the ring tilted (measured with the shape
/// plan of issue 14: 11.7° and 61 % of the commanded lift; the scenario asks for 3 of 6 cm).
#[test]
fn on_octarm_the_lift_tilts_the_ring_as_documented() {
    let summary = |path: &str| run_with(&Scenario::from_file(path).unwrap(), &Cancel::new(), |_| {}).unwrap();
    let cylinder = summary("scenarios/grasp-cylinder.toml");
    let note = cylinder.plan_note;
    assert!(note.is_some_and(|n| n.contains("tilts the wrapped ring")), "the summary says so: {note:?}");
    // The summary carries the planner's search too: its residual is the plan's (results/grasp-plan.md: 0 to 1e-6).
    let search = cylinder.plan_search.expect("a grasp is planned by a search");
    assert!(search.iterations > 0 && search.time > 0.0 && search.violation < 1e-3, "{search:?}");
    assert_eq!(summary(OCTARM4_GRASPS[0]).plan_note, None, "octarm4 holds the ring: nothing to say");
    let (tilt, rise) = ring_tilt_and_rise("scenarios/grasp-cylinder.toml", None);
    assert!((5f64.to_radians()..20f64.to_radians()).contains(&tilt), "the ring tilts {:.2}°", tilt.to_degrees());
    assert!((0.5..0.8).contains(&rise), "the can rises {:.0} % of the lift", 100.0 * rise);
}

/// The grasp families sample what a user varies (object kind and size over the wrap range, position on both sides
/// and in front, base pose, mass, friction): inside their stated ranges the planner refuses at most one of the
/// first ten instances of each (a refusal inside the range is a failure; measured over all 20: none for cans and
/// boxes, 2 of 20 for the tilted base, results/grasp-plan.md), and each plan's wrap lies on the object within
/// tolerance with its constraints holding.
#[test]
fn the_planner_refuses_at_most_one_in_ten_inside_the_families_ranges() {
    use wholearm::plan::{GraspConfig, GraspPlanner, Planner};
    for path in [
        "scenarios/grasp-family-octarm4.toml",
        "scenarios/grasp-family-boxes.toml",
        "scenarios/grasp-family-hanging.toml",
        "scenarios/grasp-family-tilted-base.toml",
    ] {
        let mut refused = Vec::new();
        for s in wholearm::scenario::instances(path).unwrap().iter().take(10) {
            let TaskSpec::Grasp(task, _, _, _) = TaskSpec::of(s) else { panic!("{path}: not a grasp") };
            let config = GraspConfig { max_speed: s.max_speed, ..GraspConfig::default() };
            let planned = GraspPlanner { config }.plan(&task, &s.robot);
            let plan = match planned {
                Ok(plan) => plan,
                Err(e) => {
                    assert!(e.to_string().starts_with("cannot do: cannot grasp"), "{}: {e}", s.name);
                    refused.push(format!("{}: {e}", s.name));
                    continue;
                }
            };
            let r = plan.report();
            assert!(r.violation < 1e-3 && r.surface_error < config.surface_tolerance, "{}: {r:?}", s.name);
            assert!(r.enclosure >= config.min_wrap_angle - 1e-6, "{}: {r:?}", s.name);
        }
        assert!(refused.len() <= 1, "{path}: {refused:#?}");
    }
}

/// Pick and place on the ideal plant: the can is lifted, carried 6 cm along the table, set down within the 1 cm
/// tolerance (measured 1.6–2.5 mm) and let go, pushed less than 1 cm while the wrap closed.
#[test]
fn a_placed_can_ends_within_tolerance_and_released() {
    let s = Scenario::from_file("scenarios/grasp-place-octarm4.toml").unwrap();
    let summary = run_with(&s, &Cancel::new(), |_| {}).unwrap();
    let names: Vec<_> = summary.phases.iter().map(|p| p.name).collect();
    assert_eq!(names, ["approach", "wrap", "settle", "lift", "hold", "place", "release", "done"]);
    assert!(summary.place_error.is_some_and(|e| e <= 0.01), "{:?}", summary.place_error);
    assert_eq!(summary.released, Some(true));
    assert!(summary.push.is_some_and(|p| p <= 0.01), "{:?}", summary.push);
    assert!(summary.object_rise.is_some_and(|r| r >= 0.048), "{:?}", summary.object_rise);
}

/// The compliant arm, sensed, with the sag-aware plan: the first instances of the compliant families (both sides
/// of the arm) lift their cans, hold them and push them less than 1 cm while the wrap closes (measured over all 40:
/// 38 pass, pushes ≤ 6 mm, results/grasp-plan.md); each instance's plan commands what sags into its shapes.
#[test]
fn the_compliant_arm_grasps_the_first_instances_of_its_families() {
    for path in ["scenarios/grasp-family-compliant.toml", "scenarios/grasp-family-compliant-mirrored.toml"] {
        for s in wholearm::scenario::instances(path).unwrap().iter().take(2) {
            let TaskSpec::Grasp(_, _, _, sag) = TaskSpec::of(s) else { panic!("{path}: not a grasp") };
            assert!(sag, "{}: a compliant plant's grasp plans for the sag", s.name);
            let summary = run_with(s, &Cancel::new(), |_| {}).unwrap();
            assert_eq!(summary.verdict, "pass", "{}: {:?}", s.name, summary.criteria);
            assert!(summary.push.is_some_and(|p| p <= 0.01), "{}: {:?}", s.name, summary.push);
            assert!(summary.max_object_force > 1.0, "{}: no grip", s.name);
        }
    }
}
