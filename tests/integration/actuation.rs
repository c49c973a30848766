//! Claims: the actuation maps invert each other (both kinds, with distal cables routed through proximal
//! sections); the inverse matches the paper's own formulas (15), (16), (19) as printed; the paper's limits hold
//! (κ → 0 gives l = s; n → ∞ gives the pneumatic map); invalid states give errors, not NaN.

use proptest::prelude::*;
use wholearm::actuation::geometry::{self, Segments, line_directions};
use wholearm::actuation::{Actuation, ActuationError, TendonDrive, TendonSection};
use wholearm::kinematics::Shape;
use wholearm::robot::ArmState;

use crate::common::*;

fn shapes_close(a: &[Shape], b: &[Shape], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x.s - y.s).abs() < tol && (x.kx - y.kx).abs() < tol && (x.ky - y.ky).abs() < tol)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]
    /// shapes → motor lengths → shapes, through the routing of the 2-section tendon arm.
    #[test]
    fn tendon_round_trip(u in unit_samples(2)) {
        let robot = robot(ROBOTS[0]);
        let shapes = shapes_from_unit(&robot, &u);
        let mut q = vec![0.0; 6];
        robot.drive.actuators(&shapes, &mut q).unwrap();
        let mut back = vec![Shape::default(); 2];
        robot.drive.shapes(&q, &mut back).unwrap();
        prop_assert!(shapes_close(&shapes, &back, 1e-12), "{shapes:?} -> {q:?} -> {back:?}");
        let mut q2 = vec![0.0; 6];
        robot.drive.actuators(&back, &mut q2).unwrap();
        prop_assert!(q.iter().zip(&q2).all(|(a, b)| (a - b).abs() < 1e-13));
    }

    /// pressures → shapes → pressures, for the 3- and 4-section pneumatic arms.
    #[test]
    fn pneumatic_round_trip(u in unit_samples(4)) {
        for path in [ROBOTS[1], ROBOTS[2]] {
            let robot = robot(path);
            let q: Vec<f64> = robot.limits.travel.iter().zip(&u).map(|(r, v)| r.min + v * (r.max - r.min)).collect();
            let mut shapes = vec![Shape::default(); robot.section_count()];
            robot.drive.shapes(&q, &mut shapes).unwrap();
            let mut back = vec![0.0; q.len()];
            robot.drive.actuators(&shapes, &mut back).unwrap();
            for (a, b) in q.iter().zip(&back) {
                prop_assert!((a - b).abs() < 1e-4, "{a} Pa -> {b} Pa");
            }
        }
    }

    /// The paper's eqs. (15), (16), (19) as printed give the same section shape as our inverse.
    #[test]
    fn inverse_matches_paper_formulas(s in 0.1..0.6_f64, kappa in 0.01..9.0_f64, phi in -3.1..3.1_f64, n in 1u32..12) {
        let d = 0.05;
        let sh = Shape::from_polar(s, kappa, phi);
        prop_assume!(geometry::check_shape(0, &sh, Segments::Guides(n), d).is_ok());
        let l: Vec<f64> = line_directions(0.0).iter().map(|&dir| geometry::line_length(&sh, Segments::Guides(n), d, dir)).collect();
        let (l1, l2, l3) = (l[0], l[1], l[2]);
        let q = (l1 * l1 + l2 * l2 + l3 * l3 - l1 * l2 - l2 * l3 - l1 * l3).sqrt();
        let nf = f64::from(n);
        let paper_kappa = 2.0 * q / (d * (l1 + l2 + l3));
        let paper_phi = (l2 + l3 - 2.0 * l1).atan2(3f64.sqrt() * (l2 - l3));
        let paper_s = nf * d * (l1 + l2 + l3) / q * (q / (3.0 * nf * d)).asin();
        let ours = geometry::shape_from_lengths(0, [l1, l2, l3], Segments::Guides(n), d, 0.0).unwrap();
        prop_assert!((ours.kappa() - paper_kappa).abs() < 1e-9 * paper_kappa.max(1.0));
        prop_assert!((ours.s - paper_s).abs() < 1e-9);
        // The bending direction of the shape we started from, which the paper's atan2 form recovers.
        let dphi = (paper_phi - phi + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        prop_assert!(dphi.abs() < 1e-7, "phi {phi} vs paper {paper_phi}");
    }
}

#[test]
fn straight_limit_gives_l_equals_s() {
    for kappa in [1e-3, 1e-6, 1e-9, 0.0] {
        let sh = Shape::from_polar(0.37, kappa, 1.1);
        for dir in line_directions(0.2) {
            for seg in [Segments::Guides(4), Segments::Continuous] {
                let l = geometry::line_length(&sh, seg, 0.04, dir);
                assert!((l - 0.37).abs() <= 0.37 * 0.04 * kappa * 1.0001, "κ = {kappa}: l = {l}");
            }
        }
    }
}

#[test]
fn many_guides_converge_to_pneumatic_map() {
    let sh = Shape::from_polar(0.35, 6.0, 0.7);
    let dir = line_directions(0.0)[1];
    let continuous = geometry::line_length(&sh, Segments::Continuous, 0.03, dir);
    let err = |n| (geometry::line_length(&sh, Segments::Guides(n), 0.03, dir) - continuous).abs();
    assert!(err(1000) < 1e-7, "n = 1000: {}", err(1000));
    // The chord error falls as 1/n².
    let ratio = err(10) / err(20);
    assert!((ratio - 4.0).abs() < 0.05, "error ratio {ratio}");
}

#[test]
fn invalid_states_are_errors_not_nan() {
    let robot = robot(ROBOTS[0]);
    let mut shapes = vec![Shape::default(); 2];
    // Section 0's cables pay out more on one side than any bend allows: κd ≥ 1.
    let err = robot.drive.shapes(&[0.0, 0.45, 0.45, 0.8, 0.8, 0.8], &mut shapes).unwrap_err();
    assert!(matches!(err, ActuationError::CurvatureTooLarge { section: 0, .. }), "{err}");
    let err = robot.drive.shapes(&[0.3, 0.3, 0.3, 0.2, 0.2, 0.2], &mut shapes).unwrap_err();
    assert!(matches!(err, ActuationError::NoShape { section: 1, .. }), "{err}");
    let err = robot.drive.shapes(&[0.3, f64::NAN, 0.3, 0.6, 0.6, 0.6], &mut shapes).unwrap_err();
    assert!(matches!(err, ActuationError::NonFinite { index: 1, .. }));
    let err = robot.drive.shapes(&[0.3; 5], &mut shapes).unwrap_err();
    assert!(matches!(err, ActuationError::WrongCount { expected: 6, got: 5 }));
    let mut q = [0.0; 6];
    let err = robot.drive.actuators(&[Shape::straight(-0.1), Shape::straight(0.3)], &mut q).unwrap_err();
    assert!(matches!(err, ActuationError::NonPositiveLength { section: 0, .. }));

    // A coarse cable section bent until the asin argument exceeds 1.
    let coarse = TendonDrive::new(vec![TendonSection { cable_radius: 0.05, guides: 1, offset: 0.0 }]);
    let mut one = [Shape::default()];
    let err = coarse.shapes(&[0.15, 0.375, 0.375], &mut one).unwrap_err();
    assert!(matches!(err, ActuationError::SegmentsOverbent { .. }), "{err}");

    let pneumatic = crate::common::robot(ROBOTS[1]);
    let mut shapes = vec![Shape::default(); 3];
    let mut p = vec![1e5; 9];
    p[4] = 7e5;
    let err = pneumatic.drive.shapes(&p, &mut shapes).unwrap_err();
    assert!(matches!(err, ActuationError::PressureOutOfRange { section: 1, actuator: 1, .. }), "{err}");
    // A section longer than the actuators can extend.
    let err = pneumatic.drive.actuators(&[Shape::straight(0.6), Shape::straight(0.3), Shape::straight(0.3)], &mut p);
    assert!(matches!(err, Err(ActuationError::LengthOutOfRange { section: 0, .. })));
}

#[test]
fn failed_update_keeps_previous_state() {
    let robot = robot(ROBOTS[0]);
    let mut state = ArmState::new(&robot).unwrap();
    let before = (state.actuators().to_vec(), state.chain().tip().to_owned());
    assert!(state.set_actuators(&robot, &[0.0, 0.45, 0.45, 0.8, 0.8, 0.8]).is_err());
    assert_eq!(state.actuators(), &before.0[..]);
    assert_eq!(state.chain().tip(), &before.1);
}
