//! Claim: the closed-form poses are the solution of the arc ODE p' = R e3, R' = R [u]× with the constant body
//! curvature u = (−κy, κx, 0) of each section, for single sections and chains, bent, straight and nearly straight;
//! and every rotation they produce is orthonormal with determinant 1.

use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;
use wholearm::kinematics::{BackbonePoint, ChainState, Shape, section};

use crate::common::{ROBOTS, robot, shapes_from_unit, unit_samples};

fn skew(u: &Vector3<f64>) -> Matrix3<f64> {
    u.cross_matrix()
}

/// Integrates the arc ODE through the sections with classical RK4 (`steps` per section), from the identity frame.
fn integrate(shapes: &[Shape], steps: usize) -> (Matrix3<f64>, Vector3<f64>) {
    let (mut r, mut p) = (Matrix3::identity(), Vector3::zeros());
    let e3 = Vector3::z();
    for sh in shapes {
        let uhat = skew(&Vector3::new(-sh.ky, sh.kx, 0.0));
        let h = sh.s / steps as f64;
        for _ in 0..steps {
            let f = |r: &Matrix3<f64>| (r * e3, r * uhat);
            let (p1, r1) = f(&r);
            let (p2, r2) = f(&(r + 0.5 * h * r1));
            let (p3, r3) = f(&(r + 0.5 * h * r2));
            let (p4, r4) = f(&(r + h * r3));
            p += h / 6.0 * (p1 + 2.0 * p2 + 2.0 * p3 + p4);
            r += h / 6.0 * (r1 + 2.0 * r2 + 2.0 * r3 + r4);
        }
    }
    (r, p)
}

fn check_against_ode(shapes: &[Shape]) {
    let (r, p) = integrate(shapes, 4000);
    let tip = ChainState::new(shapes).tip().to_owned();
    let dp = (tip.translation.vector - p).norm();
    let dr = (tip.rotation.matrix() - r).abs().max();
    assert!(dp < 1e-10 && dr < 1e-10, "shapes {shapes:?}: position error {dp:e} m, rotation error {dr:e}");
}

#[test]
fn single_sections_match_ode() {
    for &(s, kappa, phi) in &[(0.3, 4.0, 0.3), (0.5, 12.0, -2.5), (0.2, 0.0, 0.0), (0.4, 1e-9, 1.0), (0.1, 30.0, 3.1)] {
        check_against_ode(&[Shape::from_polar(s, kappa, phi)]);
    }
}

#[test]
fn interior_points_match_ode_over_partial_length() {
    let sh = Shape::from_polar(0.4, 7.0, 2.2);
    for &eta in &[0.1, 0.5, 0.9] {
        let (r, p) = integrate(&[Shape { s: eta * sh.s, ..sh }], 4000);
        let pose = section::pose(&sh, eta);
        assert!((pose.translation.vector - p).norm() < 1e-10);
        assert!((pose.rotation.matrix() - r).abs().max() < 1e-10);
        let chain = ChainState::new(&[Shape::straight(0.2), sh]);
        let through_chain = chain.point(BackbonePoint { section: 1, fraction: eta });
        assert!((through_chain.translation.vector - (p + Vector3::new(0.0, 0.0, 0.2))).norm() < 1e-10);
    }
}

#[test]
fn chains_of_shipped_robots_match_ode() {
    for path in ROBOTS {
        let robot = robot(path);
        let n = robot.section_count();
        for k in 0..5 {
            let u: Vec<f64> = (0..3 * n).map(|i| ((i * 37 + k * 11) % 17) as f64 / 16.0).collect();
            check_against_ode(&shapes_from_unit(&robot, &u));
        }
        // Straight, and one section exactly straight between bent ones.
        check_against_ode(&robot.home_shapes());
        let mut mixed = shapes_from_unit(&robot, &vec![0.7; 3 * n]);
        mixed[n / 2] = Shape::straight(0.3);
        check_against_ode(&mixed);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Random bent chains of the 4-section arm: rotations orthonormal, det 1, at every sampled point.
    #[test]
    fn rotations_are_orthonormal(u in unit_samples(4)) {
        let robot = robot(ROBOTS[2]);
        let chain = ChainState::new(&shapes_from_unit(&robot, &u));
        for k in 0..=20 {
            let at = BackbonePoint { section: k % 4, fraction: k as f64 / 20.0 };
            let r = *chain.point(at).rotation.matrix();
            prop_assert!((r.transpose() * r - Matrix3::identity()).abs().max() < 1e-14);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-14);
        }
    }

    /// The closed form matches the ODE at random shapes inside the robots' limits.
    #[test]
    fn random_chains_match_ode(u in unit_samples(3)) {
        check_against_ode(&shapes_from_unit(&robot(ROBOTS[1]), &u));
    }
}
