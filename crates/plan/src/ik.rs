//! Inverse kinematics: the section shapes (and actuator values) that put a backbone point at a position, or a
//! pose, within the robot's limits.
//!
//! Why a search and not a formula: a multisection arm is redundant (3n shape coordinates for 3 or 6 task
//! coordinates) and its limits (curvature, actuator travel) cut the shape space into a box with curved faces, so
//! there is no closed-form inverse. The problem is the planners' kind of shape program ([`crate::arm`]):
//!
//! ```text
//! minimise  ½ ‖(p(z) − p*) / 1 mm‖² + ½ ‖log(R*ᵀ R(z)) / 0.01 rad‖² + ½ Σ (0.05 (u_a − ½))²
//! subject to  the curvature and actuator-travel limits of every section,  z in its box
//! ```
//!
//! over the scaled shapes z, solved by the same sequential QP with Clarabel subproblems
//! ([`crate::sqp`]), from the caller's start (or the home shape) and then from seeded random starts until one
//! reaches the target. The last term (each actuator's distance from mid-travel) only picks among exact solutions.
//! Obstacles are not considered here: the controller keeps clear of them while it moves to the answer.

use nalgebra::{Matrix3, Vector3};
use wholearm_core::kinematics::{BackbonePoint, ChainState, Shape, rotation};
use wholearm_core::rng::SplitMix64;
use wholearm_core::robot::Robot;

use crate::arm::{Arm, Layout, Scratch, ShapeProgram};
use crate::sqp::{self, SqpConfig};

/// Scale of the position residual, m: an error of 1 mm reads 1.
const POSITION_SCALE: f64 = 1e-3;
/// Scale of the orientation residual, rad.
const ROTATION_SCALE: f64 = 1e-2;

/// What to solve for, in the arm's base frame.
#[derive(Clone, Debug, PartialEq)]
pub struct IkTarget {
    /// The backbone point that should reach the target (the tip: `BackbonePoint::tip(n)`).
    pub point: BackbonePoint,
    /// Where it should be, m.
    pub position: Vector3<f64>,
    /// Its frame's orientation, if it matters (the torsion-free frame of the kinematics).
    pub rotation: Option<Matrix3<f64>>,
}

/// Settings of [`solve`].
#[derive(Clone, Debug, PartialEq)]
pub struct IkConfig {
    /// Largest position error that counts as reached, m.
    pub position_tolerance: f64,
    /// Largest orientation error that counts as reached, rad (with a rotation target).
    pub rotation_tolerance: f64,
    /// Starts tried in all, the caller's first (1 to 64).
    pub starts: usize,
    /// Seed of the random starts after the first.
    pub seed: u64,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig { position_tolerance: 1e-4, rotation_tolerance: 1e-3, starts: 12, seed: 1 }
    }
}

/// What [`solve`] found: the best shapes over all starts, reached or not.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    /// Section shapes.
    pub shapes: Vec<Shape>,
    /// Their actuator values (m or Pa).
    pub actuators: Vec<f64>,
    /// Distance of the point from the target position, m.
    pub position_error: f64,
    /// Angle between its frame and the target rotation, rad (0 without a rotation target).
    pub rotation_error: f64,
    /// The constraint residual: the largest violation of a limit row (scaled), 0 when every limit holds.
    pub violation: f64,
    /// Whether the errors are within the tolerances and every limit holds.
    pub reached: bool,
    /// The tolerances it was judged by (position m, rotation rad).
    pub tolerances: (f64, f64),
    /// Starts tried.
    pub starts: usize,
    /// SQP iterations over all starts.
    pub iterations: usize,
}

impl IkSolution {
    /// Why the target was not reached ("cannot reach: ..."), or `None` if it was.
    pub fn reason(&self) -> Option<String> {
        if self.reached {
            return None;
        }
        Some(if self.violation > 1e-6 {
            format!("cannot reach: no start ended within the limits (constraint residual {:.2e})", self.violation)
        } else if self.position_error <= self.tolerances.0 {
            format!(
                "cannot reach: within the limits the point comes to {:.4} m of the position with its frame {:.2}° \
                 off the rotation",
                self.position_error,
                self.rotation_error.to_degrees()
            )
        } else {
            format!(
                "cannot reach: within the limits the point comes no closer than {:.4} m to the target",
                self.position_error
            )
        })
    }
}

/// Why [`solve`] refused its input: the text names the field and its value.
#[derive(Clone, Debug, PartialEq)]
pub struct IkError(pub String);

impl std::fmt::Display for IkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for IkError {}

struct Program<'a> {
    arm: &'a Arm,
    layout: Layout,
    target: &'a IkTarget,
}

impl ShapeProgram for Program<'_> {
    fn parts(&self) -> (&Arm, &Layout) {
        (self.arm, &self.layout)
    }

    fn run(&self, x: &[f64], s: &mut Scratch) {
        let chain = self.arm.begin(x, s);
        let (dp, dr) = errors(&chain, self.target);
        s.r.extend(dp.iter().map(|e| e / POSITION_SCALE));
        if let Some(dr) = dr {
            s.r.extend(dr.iter().map(|e| e / ROTATION_SCALE));
        }
    }
}

/// The point's position error (current − target) and orientation error (if the target has a rotation).
fn errors(chain: &ChainState, target: &IkTarget) -> (Vector3<f64>, Option<Vector3<f64>>) {
    let pose = chain.point(target.point);
    let dp = pose.translation.vector - target.position;
    let dr = target.rotation.as_ref().map(|r| rotation::error(r, pose.rotation.matrix()));
    (dp, dr)
}

fn check(robot: &Robot, target: &IkTarget, start: Option<&[Shape]>, config: &IkConfig) -> Result<(), IkError> {
    let invalid = |s: String| Err(IkError(s));
    let n = robot.section_count();
    if target.point.section >= n || !(0.0..=1.0).contains(&target.point.fraction) {
        return invalid(format!(
            "point (section {}, fraction {}) is not on the arm: sections 0 to {}, fractions 0 to 1",
            target.point.section,
            target.point.fraction,
            n.saturating_sub(1)
        ));
    }
    if !target.position.iter().all(|v| v.is_finite()) {
        return invalid(format!("position {:?} must be finite", target.position.as_slice()));
    }
    if let Some(r) = &target.rotation
        && !rotation::is_proper(r)
    {
        return invalid(format!("rotation {:?} must be a finite proper rotation matrix", r.as_slice()));
    }
    if let Some(start) = start
        && (start.len() != n || !start.iter().all(Shape::is_finite))
    {
        return invalid(format!("start must be {n} finite section shapes (got {})", start.len()));
    }
    if !(config.position_tolerance.is_finite() && config.position_tolerance > 0.0) {
        return invalid(format!("position_tolerance = {} must be positive", config.position_tolerance));
    }
    if !(config.rotation_tolerance.is_finite() && config.rotation_tolerance > 0.0) {
        return invalid(format!("rotation_tolerance = {} must be positive", config.rotation_tolerance));
    }
    if !(1..=64).contains(&config.starts) {
        return invalid(format!("starts = {} must be 1 to 64", config.starts));
    }
    Ok(())
}

/// The shapes within `robot`'s limits that bring `target.point` closest to the target, from `start` (or the home
/// shapes) and then from random starts, stopping at the first that reaches it.
pub fn solve(
    robot: &Robot,
    target: &IkTarget,
    start: Option<&[Shape]>,
    config: &IkConfig,
) -> Result<IkSolution, IkError> {
    check(robot, target, start, config)?;
    let arm = Arm::new(robot, &nalgebra::Isometry3::identity());
    let mut program = Program { arm: &arm, layout: arm.layout(), target };
    let n = robot.section_count();
    let mut z = vec![0.0; 3 * n];
    arm.scale(start.map_or(&robot.home_shapes()[..], |s| s), &mut z);
    program.layout.dims = program.measure(&z);
    let sqp_config = SqpConfig { max_iterations: 80, ..SqpConfig::default() };
    let mut rng = SplitMix64::new(config.seed, 0);
    let mut best: Option<IkSolution> = None;
    let (mut iterations, mut tried) = (0, 0);
    for k in 0..config.starts {
        tried += 1;
        if k > 0 {
            for (v, (lo, hi)) in z.iter_mut().zip(program.layout.lower.iter().zip(&program.layout.upper)) {
                *v = rng.between(*lo, *hi);
            }
        }
        let out = sqp::solve(&program, &z, &sqp_config);
        iterations += out.iterations;
        let found = solution(&program, &out.x, out.violation, config);
        let better = best.as_ref().is_none_or(|b| rank(&found) < rank(b));
        if better {
            best = Some(found);
        }
        if best.as_ref().is_some_and(|b| b.reached) {
            break;
        }
    }
    let mut best = best.expect("at least one start");
    best.iterations = iterations;
    best.starts = tried;
    Ok(best)
}

/// Order of solutions: within the limits first, then by the errors (each over its tolerance, the larger counts).
fn rank(s: &IkSolution) -> (bool, f64) {
    (s.violation > 1e-6, s.position_error.max(s.rotation_error * 0.1))
}

fn solution(program: &Program, z: &[f64], violation: f64, config: &IkConfig) -> IkSolution {
    let arm = program.arm;
    let mut shapes = Vec::new();
    arm.shapes(z, &mut shapes);
    let mut actuators = vec![f64::NAN; arm.robot.actuator_count()];
    use wholearm_core::actuation::Actuation;
    let mapped = arm.robot.drive.actuators(&shapes, &mut actuators).is_ok();
    let (dp, dr) = errors(&ChainState::new(&shapes), program.target);
    let position_error = dp.norm();
    let rotation_error = dr.map_or(0.0, |d| d.norm());
    let violation = if mapped { violation } else { violation.max(1.0) };
    let reached =
        violation <= 1e-6 && position_error <= config.position_tolerance && rotation_error <= config.rotation_tolerance;
    let tolerances = (config.position_tolerance, config.rotation_tolerance);
    IkSolution {
        shapes,
        actuators,
        position_error,
        rotation_error,
        violation,
        reached,
        tolerances,
        starts: 0,
        iterations: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wholearm_core::robot::ArmState;

    fn robot(name: &str) -> Robot {
        Robot::from_file(format!("{}/../../scenarios/robots/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
    }

    /// A position the arm reaches at a known shape is found again (to the tolerance), within the limits, from
    /// the home shape: on a cable arm and a pneumatic one.
    #[test]
    fn it_finds_a_position_the_arm_can_reach() {
        for name in ["air-octor", "octarm"] {
            let robot = robot(name);
            let n = robot.section_count();
            let mut state = ArmState::new(&robot).unwrap();
            let shapes: Vec<Shape> = robot
                .sections
                .iter()
                .enumerate()
                .map(|(i, s)| Shape::from_polar(s.length.mid(), 0.5 * s.max_curvature, 0.7 + i as f64))
                .collect();
            state.set_shapes(&robot, &shapes).unwrap();
            let goal = state.chain().tip().translation.vector;
            let target = IkTarget { point: BackbonePoint::tip(n), position: goal, rotation: None };
            let s = solve(&robot, &target, None, &IkConfig::default()).unwrap();
            assert!(s.reached, "{name}: {s:?}");
            assert!(s.position_error <= 1e-4 && s.violation <= 1e-6, "{name}: {s:?}");
            assert!(robot.limit_violations(&s.actuators, &s.shapes).is_empty(), "{name}: {s:?}");
            let mut check = ArmState::new(&robot).unwrap();
            check.set_actuators(&robot, &s.actuators).unwrap();
            assert!((check.chain().tip().translation.vector - goal).norm() < 2e-4, "{name}");
        }
    }

    /// A pose (position and rotation) of a reachable state is found again.
    #[test]
    fn it_finds_a_pose() {
        let robot = robot("air-octor");
        let n = robot.section_count();
        let mut state = ArmState::new(&robot).unwrap();
        let shapes: Vec<Shape> =
            robot.sections.iter().map(|s| Shape::from_polar(s.length.mid(), 0.4 * s.max_curvature, 1.0)).collect();
        state.set_shapes(&robot, &shapes).unwrap();
        let tip = *state.chain().tip();
        let target = IkTarget {
            point: BackbonePoint::tip(n),
            position: tip.translation.vector,
            rotation: Some(*tip.rotation.matrix()),
        };
        let s = solve(&robot, &target, None, &IkConfig::default()).unwrap();
        assert!(s.reached && s.rotation_error < 1e-3, "{s:?}");
    }

    /// A position beyond the arm's longest extension is not reached, and the reason says how close it came.
    #[test]
    fn an_unreachable_position_is_reported_with_its_distance() {
        let robot = robot("air-octor");
        let longest: f64 = robot.sections.iter().map(|s| s.length.max).sum();
        let target = IkTarget {
            point: BackbonePoint::tip(robot.section_count()),
            position: Vector3::new(0.0, 0.0, longest + 0.2),
            rotation: None,
        };
        let s = solve(&robot, &target, None, &IkConfig { starts: 3, ..IkConfig::default() }).unwrap();
        assert!(!s.reached);
        assert!((s.position_error - 0.2).abs() < 0.01, "{s:?}");
        let reason = s.reason().unwrap();
        assert!(reason.starts_with("cannot reach:") && reason.contains("0.2"), "{reason}");
        assert_eq!(s.starts, 3);
    }

    /// Out-of-range input is refused naming it.
    #[test]
    fn bad_input_is_refused_by_name() {
        let robot = robot("air-octor");
        let ok = IkTarget { point: BackbonePoint::tip(2), position: Vector3::new(0.1, 0.0, 0.4), rotation: None };
        let cases = [
            (IkTarget { point: BackbonePoint { section: 7, fraction: 1.0 }, ..ok.clone() }, "section 7"),
            (IkTarget { position: Vector3::new(f64::NAN, 0.0, 0.0), ..ok.clone() }, "position"),
            (IkTarget { rotation: Some(Matrix3::identity() * 2.0), ..ok.clone() }, "rotation"),
        ];
        for (t, field) in cases {
            let e = solve(&robot, &t, None, &IkConfig::default()).unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
        let e = solve(&robot, &ok, None, &IkConfig { starts: 0, ..IkConfig::default() }).unwrap_err().to_string();
        assert!(e.contains("starts = 0"), "{e}");
    }
}
