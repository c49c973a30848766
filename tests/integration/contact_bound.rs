//! Claims about obstacles the arm may touch (`ContactBound`): the controller bounds the contact force its model
//! predicts, stiffness × the commanded penetration, by the bound, so an arm whose tip target lies inside a touchable
//! box settles with its model pressed into the box by at most max_force / k (and the predicted force at most
//! max_force), while the same box untouchable keeps the safe distance; without a stiffness of its own the bound
//! takes the arm's lateral stiffness at the contact point from the robot's mechanics; and in the physics check the
//! compliant arm's real force on a touchable obstacle is reported against its bound.

use nalgebra::Vector3;
use wholearm::control::*;
use wholearm::kinematics::{BackbonePoint, Shape};
use wholearm::robot::{ArmState, Robot};
use wholearm::run::{Cancel, run};
use wholearm::scenario::Scenario;
use wholearm::world::obstacle::at;
use wholearm::world::{ContactBound, Obstacle, ObstacleSet, ObstacleShape};

use crate::common::*;
use crate::control::{config, run as run_ticks};

/// The face of the box the arm presses, m (world x): the box spans x ≥ FACE.
const FACE: f64 = 0.41;

/// The tendon arm, straight up, with a tip target 2.2 cm inside a box whose face is at x = FACE (the tip of shapes
/// (0.35, 2, 0), (0.35, 3, 0)); the box touchable with `bound`, or not.
fn pressing(bound: Option<ContactBound>) -> (Robot, Vec<f64>, Command, ObstacleSet) {
    let robot = robot(ROBOTS[0]);
    let mut state = ArmState::new(&robot).unwrap();
    state.set_shapes(&robot, &[Shape::straight(0.35), Shape::straight(0.35)]).unwrap();
    let q = state.actuators().to_vec();
    let mut obstacles = ObstacleSet::from_obstacles([Obstacle {
        name: "pad".into(),
        shape: ObstacleShape::Box { half_extents: Vector3::new(0.05, 0.2, 0.2) },
        pose: at(FACE + 0.05, 0.0, 0.435),
    }])
    .unwrap();
    obstacles.set_contact(wholearm::world::ObstacleId(0), bound).unwrap();
    let cmd = Command::tip(TipCommand::Position(PositionTarget {
        max_speed: 0.1,
        ..PositionTarget::new(Vector3::new(0.432, 0.0, 0.435))
    }));
    (robot, q, cmd, obstacles)
}

/// How far the model's body reaches past the box face, m (negative: clear of it), and where: the backbone sampled
/// densely, each point with its section's body radius (the box is far larger than the contact, so the face is
/// what is pressed). Also the largest sagitta of the controller's capsules, by which they reach further than the
/// body (the collision rows' capsules are the body radius plus the sagitta of their chord).
fn reach_past_face(robot: &Robot, state: &mut ArmState, q: &[f64]) -> (f64, BackbonePoint, f64) {
    state.set_actuators(robot, q).unwrap();
    let pieces = config().collision.capsules_per_section as f64;
    let sagitta = state.shapes().iter().map(|s| s.kappa() * (s.s / pieces).powi(2) / 8.0).fold(0.0, f64::max);
    let mut deepest = (f64::NEG_INFINITY, BackbonePoint { section: 0, fraction: 0.0 });
    for section in 0..robot.section_count() {
        for k in 0..=200 {
            let at = BackbonePoint { section, fraction: k as f64 / 200.0 };
            let p = state.chain().point(at).translation.vector;
            let depth = p.x + robot.sections[section].body_radius - FACE;
            if depth > deepest.0 {
                deepest = (depth, at);
            }
        }
    }
    (deepest.0, deepest.1, sagitta)
}

/// What a press ended with.
struct Pressed {
    /// The model body's final penetration past the face, m, and where.
    depth: f64,
    at: BackbonePoint,
    /// The capsules' largest sagitta then, m.
    sagitta: f64,
    /// The last tick's predicted contact force, N.
    force: f64,
    /// The deepest penetration over the run, m.
    worst: f64,
    robot: Robot,
    q: Vec<f64>,
}

/// Runs `ticks` ticks against the box touchable with `bound` (or not).
fn press(bound: Option<ContactBound>, ticks: usize) -> Pressed {
    let (robot, mut q, cmd, obstacles) = pressing(bound);
    let mut c = Controller::new(robot.clone(), config()).unwrap();
    let mut state = ArmState::new(&robot).unwrap();
    let mut worst = f64::NEG_INFINITY;
    let out = run_ticks(&mut c, &mut q, &cmd, &obstacles, ticks, |_, q| {
        worst = worst.max(reach_past_face(&robot, &mut state, q).0);
    });
    let (depth, at, sagitta) = reach_past_face(&robot, &mut state, &q);
    Pressed { depth, at, sagitta, force: out.diagnostics.contact_force, worst, robot, q }
}

/// A touchable box with its own stiffness: the commanded penetration settles at max_force / k (the damper closes
/// the gap to it from above, so it does not go past it by more than a tenth of a millimetre; the body itself
/// stays shallower by up to the capsules' sagitta), the predicted force at max_force; the same box untouchable
/// keeps the safe distance, its force 0.
#[test]
fn the_commanded_penetration_settles_at_the_force_bound_over_the_stiffness() {
    let (max_force, k) = (1.0, 100.0);
    let allowed = max_force / k;
    let p = press(Some(ContactBound { max_force, stiffness: Some(k) }), 2500);
    assert!(p.worst <= allowed + 1e-4, "the model went {} m into the box, {allowed} m allowed", p.worst);
    assert!(
        p.depth >= allowed - p.sagitta - 5e-4,
        "the target lies 2 cm inside: the arm should press to {allowed} m (less the sagitta {} m), is at {}",
        p.sagitta,
        p.depth
    );
    assert!(
        (p.force - max_force).abs() <= 0.05 * max_force,
        "predicted force {} N at the bound {max_force} N (penetration {} m)",
        p.force,
        p.depth
    );
    let predicted_depth = p.force / k;
    assert!(
        (-1e-4..=p.sagitta + 2e-4).contains(&(predicted_depth - p.depth)),
        "predicted {} N is not k × the penetration {} m (sagitta {} m)",
        p.force,
        p.depth,
        p.sagitta
    );

    let d_safe = config().collision.safe_distance;
    let p = press(None, 2500);
    assert!(p.worst <= -d_safe + 2e-4, "untouchable: the model came within {} m of the box", -p.worst);
    assert!(p.depth >= -d_safe - 3e-3, "the arm should wait at the safe distance: {} m away", -p.depth);
    assert_eq!(p.force, 0.0);
}

/// A bound without a stiffness takes the arm's own lateral stiffness at the contact point (the robot's mechanics):
/// the predicted force is that stiffness × the penetration, and the penetration settles at max_force over it, not
/// over the configured default stiffness.
#[test]
fn the_stiffness_comes_from_the_mechanics_when_the_bound_gives_none() {
    let max_force = 1.0;
    let p = press(Some(ContactBound { max_force, stiffness: None }), 2500);
    let mut state = ArmState::new(&p.robot).unwrap();
    state.set_actuators(&p.robot, &p.q).unwrap();
    let lengths: Vec<f64> = state.shapes().iter().map(|s| s.s).collect();
    let k = p.robot.lateral_stiffness(&lengths, p.at).expect("the tendon arm has mechanics");
    let default = config().collision.contact_stiffness;
    assert!((k - default).abs() > 0.3 * default, "the test cannot tell k = {k} from the default {default}");
    assert!(p.depth > 0.0, "the arm does not press the box: {} m", p.depth);
    assert!((p.force - max_force).abs() <= 0.05 * max_force, "predicted {} N, bound {max_force} N", p.force);
    // The predicted force over the arm's stiffness there is the controller's penetration: the body's, up to the
    // capsules' sagitta (and the contact point's resolution along the backbone).
    let predicted_depth = p.force / k;
    assert!(
        (-2e-4..=p.sagitta + 5e-4).contains(&(predicted_depth - p.depth)),
        "predicted {} N over k = {k} N/m is {predicted_depth} m; the body is {} m in (sagitta {} m)",
        p.force,
        p.depth,
        p.sagitta
    );
}

/// The physics check on the compliant arm: reach-press's tendon arm presses its touchable pad; the summary reports
/// the real force on the pad (the physics'), its bound and the model's prediction, and the contact_force_bound
/// criterion judges the real force against the bound and its tolerance.
#[test]
fn the_compliant_arm_real_force_on_a_touchable_obstacle_is_checked_against_its_bound() {
    let mut s = Scenario::from_file("scenarios/reach-press.toml").unwrap();
    s.duration = 6.5;
    let summary = run(&s, &Cancel::new()).unwrap();
    let (real, bound, predicted) = (
        summary.max_bounded_contact_force.unwrap(),
        summary.contact_force_bound.unwrap(),
        summary.max_predicted_contact_force.unwrap(),
    );
    assert_eq!(bound, 2.0);
    assert!(real > 0.25 * bound, "the arm should press the pad: {real} N");
    assert!(predicted > 0.9 * bound && predicted <= 1.05 * bound, "the model predicted {predicted} N");
    let criterion = summary.criteria.iter().find(|c| c.name == "contact_force_bound").unwrap();
    assert_eq!((criterion.value, criterion.limit), (real, bound * (1.0 + s.criteria.contact_force_tolerance)));
    assert!(criterion.pass, "{criterion:?}");
    // The pad is touchable: it is no obstacle the true clearance is measured against (there is none other).
    assert_eq!(summary.min_true_clearance, None);
}

/// `[task] max_contact_force` makes the wrapped object a touchable obstacle of the controller from the wrap on
/// (instead of leaving it out): the model then predicts a contact force on it, which it cannot without the field;
/// the physics check lists the criterion, and the object stays out of the true clearance while wrapped.
#[test]
fn a_grasp_bound_puts_the_wrapped_object_into_the_controller_obstacles() {
    let text = std::fs::read_to_string("scenarios/grasp-cylinder.toml").unwrap();
    let text = text.replace("duration = 14.0", "duration = 2.5");
    let plain = Scenario::from_toml(&text, "scenarios/grasp-cylinder-short.toml").unwrap();
    let bounded = Scenario::from_toml(
        &text.replacen("object = \"can\"", "object = \"can\"\nmax_contact_force = 5.0", 1),
        "scenarios/grasp-cylinder-short.toml",
    )
    .unwrap();
    let (plain, bounded) = (run(&plain, &Cancel::new()).unwrap(), run(&bounded, &Cancel::new()).unwrap());
    assert_eq!(plain.max_predicted_contact_force, None);
    assert!(plain.criteria.iter().all(|c| c.name != "contact_force_bound"));
    let predicted = bounded.max_predicted_contact_force.unwrap();
    assert!(predicted > 0.5, "the wrap presses the can in the model: {predicted} N");
    assert_eq!(bounded.contact_force_bound, Some(5.0));
    assert!(bounded.criteria.iter().any(|c| c.name == "contact_force_bound"));
    assert!(bounded.min_true_clearance.unwrap() > 0.005, "{:?}", bounded.min_true_clearance);
}
