//! Claims: the shipped robot files load and describe the paper's two designs; every shape inside a shipped
//! robot's section limits is one its actuators can take; loading rejects bad files with errors naming the file,
//! the field and the value.

use wholearm::actuation::{Actuation, ActuatorKind};
use wholearm::kinematics::Shape;
use wholearm::robot::{Drive, Robot};

use crate::common::*;

#[test]
fn shipped_robots_describe_the_papers_designs() {
    let air = robot(ROBOTS[0]);
    assert_eq!((air.section_count(), air.kind()), (2, ActuatorKind::Lengths));
    let Drive::Tendon(t) = &air.drive else { panic!("air-octor is not tendon-driven") };
    assert!(t.section_geometry().iter().all(|s| s.guides == 8));
    assert!((t.section_geometry()[1].offset - 60f64.to_radians()).abs() < 1e-15);
    let oct = robot(ROBOTS[1]);
    assert_eq!((oct.section_count(), oct.kind()), (3, ActuatorKind::Pressures));
    assert_eq!(robot(ROBOTS[2]).section_count(), 4);
}

/// The corners of the section limits (shortest/longest, straight/most bent, every direction) map to actuator
/// values inside the tendon arm's travel limits, so its limits are consistent with each other.
#[test]
fn tendon_section_limits_fit_inside_travel_limits() {
    let robot = robot(ROBOTS[0]);
    let mut q = vec![0.0; 6];
    for &u0 in &[0.0, 1.0] {
        for &u1 in &[0.0, 1.0] {
            for k in 0..12 {
                let phi = k as f64 / 12.0;
                let shapes = shapes_from_unit(&robot, &[u0, 1.0 - 1e-12, phi, u1, 1.0 - 1e-12, 1.0 - phi]);
                robot.drive.actuators(&shapes, &mut q).unwrap();
                let v = robot.limit_violations(&q, &shapes);
                assert!(v.is_empty(), "{shapes:?} -> {q:?}: {v:?}");
            }
        }
    }
}

#[test]
fn pneumatic_home_is_inside_limits() {
    for path in [ROBOTS[1], ROBOTS[2]] {
        let robot = robot(path);
        let home = robot.home_shapes();
        let mut q = vec![0.0; robot.actuator_count()];
        robot.drive.actuators(&home, &mut q).unwrap();
        assert!(robot.limit_violations(&q, &home).is_empty());
        // Zero pressure is the rest length.
        let mut shapes = vec![Shape::default(); robot.section_count()];
        robot.drive.shapes(&vec![0.0; robot.actuator_count()], &mut shapes).unwrap();
        for (sh, spec) in shapes.iter().zip(&robot.sections) {
            assert!((sh.s - spec.length.min).abs() < 1e-12 && sh.kappa() < 1e-12);
        }
    }
}

/// Each case (from, to, expected): `text` with the first `from` replaced by `to` is refused with a one-line error
/// that names bad.toml and its line and contains `expected`.
fn assert_refused(text: &str, cases: &[(&str, &str, &str)]) {
    for &(from, to, expected) in cases {
        assert!(text.contains(from), "{from}");
        let e = Robot::from_toml(&text.replacen(from, to, 1), "bad.toml").unwrap_err().to_string();
        assert!(e.starts_with("bad.toml:") && e.contains(expected) && !e.contains('\n'), "{e}\nexpected {expected}");
    }
}

#[test]
fn bad_files_name_file_field_and_value() {
    let text = std::fs::read_to_string(ROBOTS[1]).unwrap();
    let cases = [
        ("pressure = [0.0, 5.5e5]", "pressure = [6.0e5, 5.5e5]", "sections[0].pressure = [600000.0, 550000.0]"),
        ("actuator_radius = 0.032", "actuator_radius = 0.0", "sections[0].actuator_radius = 0.0"),
        ("max_curvature = 6.0", "max_curvature = 40.0", "sections[0].max_curvature = 40.0"),
        ("pressure_rate = 3.0e5", "pressure_rate = -1.0", "sections[0].pressure_rate = -1.0"),
        (
            "length_polynomial = [0.30, 4.363636e-07, -4.462810e-13, 2.704733e-19]",
            "length_polynomial = [0.30, 4.0e-7, -4.0e-13, 0.0]",
            "sections[0].length_polynomial = [0.3, 4e-7, -4e-13, 0.0]: not monotonic",
        ),
    ];
    assert_refused(&text, &cases);
    // Missing fields, wrong types, absurd dimensions.
    let cases = [
        ("pressure_rate = 3.0e5\n", "", "pressure_rate"),
        ("length = [0.30, 0.45]", "length = \"long\"", "length"),
        ("length = [0.30, 0.45]", "length = [0.30, 4500.0]", "sections[0].length"),
        ("length = [0.30, 0.45]", "length = [0.45, 0.30]", "sections[0].length"),
        ("body_radius = 0.055", "body_radius = 1e9", "sections[0].body_radius"),
        ("body_radius = 0.055", "body_radius = nan", "sections[0].body_radius"),
    ];
    assert_refused(&text, &cases);
    let tendon = std::fs::read_to_string(ROBOTS[0]).unwrap();
    let cases = [
        ("cable_length = [0.17, 0.59]", "cable_length = [0.59, 0.17]", "sections[0].cable_length"),
        ("guides = 8", "guides = 0", "sections[0].guides"),
        ("cable_radius = 0.05", "cable_radius = -0.05", "sections[0].cable_radius"),
        ("cable_rate = 0.1", "cable_rate = inf", "sections[0].cable_rate"),
    ];
    assert_refused(&tendon, &cases);
    let e = Robot::from_toml(&text.replace("actuation = \"pneumatic\"", "actuation = \"hydraulic\""), "bad.toml");
    let e = e.unwrap_err().to_string();
    assert!(e.starts_with("bad.toml:") && e.contains("hydraulic"), "{e}");
}
