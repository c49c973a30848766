//! Claim: the analytic Jacobians (shape coordinates and actuator coordinates, tip and interior points) equal central
//! finite differences of the forward maps, at random configurations, exactly at κ = 0 and at κ = 1e-9, for both
//! actuation kinds; and they stay finite there.

use nalgebra::Matrix6xX;
use proptest::prelude::*;
use wholearm::actuation::{Actuation, ActuatorKind};
use wholearm::kinematics::{BackbonePoint, ChainState, Shape};
use wholearm::robot::{ArmState, Robot};

use crate::common::*;

/// Backbone points to check on an arm of `n` sections: tip, section ends, interior points, a base.
fn points(n: usize) -> Vec<BackbonePoint> {
    let mut out = vec![BackbonePoint::tip(n), BackbonePoint { section: 0, fraction: 0.0 }];
    for section in 0..n {
        out.push(BackbonePoint { section, fraction: 0.37 });
        out.push(BackbonePoint::section_end(section));
    }
    out
}

fn check_shape_jacobian(shapes: &[Shape], tol: f64) {
    let chain = ChainState::new(shapes);
    let x = flatten(shapes);
    let h: Vec<f64> = x.iter().enumerate().map(|(i, _)| if i % 3 == 0 { 1e-6 } else { 1e-5 }).collect();
    let mut j = Matrix6xX::zeros(0);
    for at in points(shapes.len()) {
        chain.point_jacobian(at, &mut j);
        assert!(j.iter().all(|v| v.is_finite()));
        let fd = fd_jacobian(&x, &h, |x| point_of_shapes(x, at));
        let err = relative_error(&j, &fd);
        assert!(err < tol, "shape Jacobian at {at:?}, shapes {shapes:?}: error {err:e}\n{j}\n{fd}");
    }
}

fn check_actuator_jacobian(robot: &Robot, shapes: &[Shape], tol: f64) {
    let mut state = ArmState::new(robot).unwrap();
    state.set_shapes(robot, shapes).unwrap_or_else(|e| panic!("{e} at {shapes:?}"));
    let q = state.actuators().to_vec();
    let step = match robot.kind() {
        ActuatorKind::Lengths => 1e-7,
        ActuatorKind::Pressures => 1.0,
    };
    let h = vec![step; q.len()];
    let mut j = Matrix6xX::zeros(0);
    for at in points(shapes.len()) {
        state.point_jacobian(at, &mut j);
        assert!(j.iter().all(|v| v.is_finite()));
        let fd = fd_jacobian(&q, &h, |q| point_of_actuators(robot, q, at));
        let err = relative_error(&j, &fd);
        assert!(err < tol, "actuator Jacobian of {} at {at:?}, q {q:?}: error {err:e}\n{j}\n{fd}", robot.name);
    }
}

#[test]
fn straight_and_nearly_straight() {
    for path in ROBOTS {
        let robot = robot(path);
        let home = robot.home_shapes();
        for kappa in [0.0, 1e-9] {
            let shapes: Vec<Shape> = home.iter().map(|s| Shape::from_polar(s.s, kappa, 0.4)).collect();
            check_shape_jacobian(&shapes, 1e-6);
            check_actuator_jacobian(&robot, &shapes, 1e-6);
        }
        // One straight section between bent ones.
        let mut mixed = shapes_from_unit(&robot, &vec![0.6; 3 * robot.section_count()]);
        mixed[0] = Shape::straight(mixed[0].s);
        check_shape_jacobian(&mixed, 1e-6);
        check_actuator_jacobian(&robot, &mixed, 1e-6);
    }
}

#[test]
fn strongly_bent_sections() {
    // Bend angles beyond 180°: the closed forms, not the series, are in use.
    let shapes =
        [Shape::from_polar(0.4, 9.0, 1.0), Shape::from_polar(0.3, 15.0, -2.0), Shape::from_polar(0.2, 25.0, 3.0)];
    check_shape_jacobian(&shapes, 1e-6);
}

#[test]
fn tendon_routing_couples_sections() {
    // Section 1's cables run through section 0: bending section 0 changes their motor lengths, so ∂q/∂shape has a
    // non-zero block below the diagonal, and J_f2 too.
    let robot = robot(ROBOTS[0]);
    let mut state = ArmState::new(&robot).unwrap();
    state.set_shapes(&robot, &[Shape::from_polar(0.35, 3.0, 0.5), Shape::from_polar(0.3, 2.0, 2.0)]).unwrap();
    let jf2 = state.shape_jacobian();
    assert!(jf2.view((3, 0), (3, 3)).abs().max() > 1e-3, "no coupling block:\n{jf2}");
    assert_eq!(jf2.view((0, 3), (3, 3)).abs().max(), 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn random_tendon_states(u in unit_samples(2)) {
        let robot = robot(ROBOTS[0]);
        let shapes = shapes_from_unit(&robot, &u);
        check_shape_jacobian(&shapes, 1e-6);
        check_actuator_jacobian(&robot, &shapes, 1e-6);
    }

    /// Pneumatic states from random pressures inside the travel limits.
    #[test]
    fn random_pneumatic_states(u in unit_samples(4)) {
        let robot = robot(ROBOTS[2]);
        let q: Vec<f64> = robot.limits.travel.iter().zip(&u).map(|(r, v)| r.min + (0.001 + 0.998 * v) * (r.max - r.min)).collect();
        let mut shapes = vec![Shape::default(); robot.section_count()];
        robot.drive.shapes(&q, &mut shapes).unwrap();
        check_shape_jacobian(&shapes, 1e-6);
        check_actuator_jacobian(&robot, &shapes, 1e-6);
    }
}
