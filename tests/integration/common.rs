//! Helpers shared by the integration tests: the shipped robots, random states inside their limits, and finite
//! differences of the forward maps.

use nalgebra::{IsometryMatrix3, Matrix6xX, Vector3};
use proptest::prelude::*;
use wholearm::actuation::Actuation;
use wholearm::kinematics::{BackbonePoint, ChainState, Shape};
use wholearm::robot::Robot;

pub const ROBOTS: [&str; 3] =
    ["scenarios/robots/air-octor.toml", "scenarios/robots/octarm.toml", "scenarios/robots/octarm4.toml"];

pub fn robot(path: &str) -> Robot {
    Robot::from_file(path).unwrap_or_else(|e| panic!("{e}"))
}

/// Shapes inside each section's length and curvature limits, from unit-interval samples (three per section).
pub fn shapes_from_unit(robot: &Robot, u: &[f64]) -> Vec<Shape> {
    robot
        .sections
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let s = spec.length.min + u[3 * i] * (spec.length.max - spec.length.min);
            let kappa = u[3 * i + 1] * spec.max_curvature;
            let phi = (u[3 * i + 2] * 2.0 - 1.0) * std::f64::consts::PI;
            Shape::from_polar(s, kappa, phi)
        })
        .collect()
}

/// A strategy for 3 × `sections` unit-interval numbers.
pub fn unit_samples(sections: usize) -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(0.0..1.0_f64, 3 * sections)
}

/// Angular velocity that turns `minus` into `plus` over 2h (base frame): the axis of the relative rotation A times
/// sin of its angle, read from the skew part of A (accurate for tiny angles, unlike an acos of the trace).
fn angular_difference(plus: &IsometryMatrix3<f64>, minus: &IsometryMatrix3<f64>, h: f64) -> Vector3<f64> {
    let a = plus.rotation.matrix() * minus.rotation.matrix().transpose();
    let skew = 0.5 * (a - a.transpose());
    Vector3::new(skew[(2, 1)], skew[(0, 2)], skew[(1, 0)]) / (2.0 * h)
}

/// Central-difference Jacobian (6 × k) of a pose-valued map of k coordinates.
pub fn fd_jacobian(x: &[f64], h: &[f64], mut pose: impl FnMut(&[f64]) -> IsometryMatrix3<f64>) -> Matrix6xX<f64> {
    let mut j = Matrix6xX::zeros(x.len());
    let mut xp = x.to_vec();
    for c in 0..x.len() {
        xp[c] = x[c] + h[c];
        let plus = pose(&xp);
        xp[c] = x[c] - h[c];
        let minus = pose(&xp);
        xp[c] = x[c];
        let v = (plus.translation.vector - minus.translation.vector) / (2.0 * h[c]);
        j.fixed_view_mut::<3, 1>(0, c).copy_from(&v);
        j.fixed_view_mut::<3, 1>(3, c).copy_from(&angular_difference(&plus, &minus, h[c]));
    }
    j
}

/// Shape coordinates flattened as (s, κx, κy) per section, and back.
pub fn flatten(shapes: &[Shape]) -> Vec<f64> {
    shapes.iter().flat_map(|s| [s.s, s.kx, s.ky]).collect()
}

pub fn unflatten(x: &[f64]) -> Vec<Shape> {
    x.chunks(3).map(|c| Shape { s: c[0], kx: c[1], ky: c[2] }).collect()
}

/// Pose of a backbone point as a function of the flattened shape coordinates.
pub fn point_of_shapes(x: &[f64], at: BackbonePoint) -> IsometryMatrix3<f64> {
    ChainState::new(&unflatten(x)).point(at)
}

/// Pose of a backbone point as a function of the actuator values.
pub fn point_of_actuators(robot: &Robot, q: &[f64], at: BackbonePoint) -> IsometryMatrix3<f64> {
    let mut shapes = vec![Shape::default(); robot.section_count()];
    robot.drive.shapes(q, &mut shapes).unwrap_or_else(|e| panic!("forward map failed at {q:?}: {e}"));
    ChainState::new(&shapes).point(at)
}

/// Worst column-wise error: max over columns of |a_c − b_c|∞ / |b_c|∞, with a floor of 1e-9 times the largest
/// entry of `b` so that columns that are (near) zero are judged absolutely.
pub fn relative_error(a: &Matrix6xX<f64>, b: &Matrix6xX<f64>) -> f64 {
    let floor = 1e-9 * b.abs().max().max(1e-300);
    (0..b.ncols())
        .map(|c| (a.column(c) - b.column(c)).abs().max() / b.column(c).abs().max().max(floor))
        .fold(0.0, f64::max)
}

/// A directory under the system's temp dir, unique to this process and `tag`, removed when dropped: where the
/// tests that spawn the binary put their inputs and outputs (never the repository's results/).
pub struct TempDir(pub std::path::PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> TempDir {
        let dir = std::env::temp_dir().join(format!("wholearm-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }

    pub fn path(&self, rel: &str) -> std::path::PathBuf {
        self.0.join(rel)
    }

    pub fn str(&self, rel: &str) -> String {
        self.path(rel).display().to_string()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Writes the shipped scenario `shipped` (e.g. "reach-pillar.toml") to `to` with its robot path made absolute and
/// each `(from, to)` replacement applied (each must match, so a changed shipped file fails loudly).
pub fn scenario_copy(shipped: &str, to: &std::path::Path, edits: &[(&str, &str)]) {
    let root = std::env::current_dir().unwrap();
    let mut text = std::fs::read_to_string(root.join("scenarios").join(shipped)).unwrap();
    let robots = root.join("scenarios/robots/");
    text = text.replace("\"robots/", &format!("\"{}", robots.display()));
    for (from, with) in edits {
        assert!(text.contains(from), "{shipped} no longer contains {from:?}");
        text = text.replacen(from, with, 1);
    }
    if let Some(dir) = to.parent() {
        std::fs::create_dir_all(dir).unwrap();
    }
    std::fs::write(to, text).unwrap();
}

/// Runs the binary with `args` in the working directory `cwd`: exit code (-1 if a signal ended it), stdout,
/// stderr.
pub fn wholearm_in(cwd: &std::path::Path, args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run wholearm");
    (out.status.code().unwrap_or(-1), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
}
