//! What the controller is asked to do this tick: the task ingredients, each with its target, gain and weight.
//!
//! Every task asks for a velocity v_k of some quantity with Jacobian J_k and adds ½ w_k² ‖J_k u − v_k‖² to the
//! objective. For targets, v_k = K e saturated to a maximum speed, e the error. Weights set priorities (tip ≫ shape
//! ≫ posture with ratios of 10²–10³ approximates a strict hierarchy well at these sizes).

use nalgebra::{Isometry3, Vector3};

use crate::kinematics::BackbonePoint;

/// A target pose for the tip (position and orientation).
#[derive(Clone, Debug, PartialEq)]
pub struct PoseTarget {
    /// Target pose of the tip frame in the base frame.
    pub pose: Isometry3<f64>,
    /// K_p, 1/s. Default 4.
    pub position_gain: f64,
    /// K_o, 1/s. Default 4.
    pub orientation_gain: f64,
    /// Weight of the linear-velocity rows (per m/s). Default 1.
    pub position_weight: f64,
    /// Weight of the angular-velocity rows (per rad/s): a length scale. Default 0.1.
    pub orientation_weight: f64,
    /// Largest commanded tip speed, m/s. Default 0.1.
    pub max_speed: f64,
    /// Largest commanded tip angular speed, rad/s. Default 0.5.
    pub max_angular_speed: f64,
}

impl PoseTarget {
    /// A pose target with the default gains and weights.
    pub fn new(pose: Isometry3<f64>) -> Self {
        PoseTarget {
            pose,
            position_gain: 4.0,
            orientation_gain: 4.0,
            position_weight: 1.0,
            orientation_weight: 0.1,
            max_speed: 0.1,
            max_angular_speed: 0.5,
        }
    }
}

/// A target position for the tip (orientation free).
#[derive(Clone, Debug, PartialEq)]
pub struct PositionTarget {
    /// Target tip position in the base frame, m.
    pub position: Vector3<f64>,
    /// K_p, 1/s. Default 4.
    pub gain: f64,
    /// Weight (per m/s). Default 1.
    pub weight: f64,
    /// Largest commanded speed, m/s. Default 0.1.
    pub max_speed: f64,
}

impl PositionTarget {
    /// A position target with the default gain and weight.
    pub fn new(position: Vector3<f64>) -> Self {
        PositionTarget { position, gain: 4.0, weight: 1.0, max_speed: 0.1 }
    }
}

/// A commanded tip twist (teleoperation, the paper's joystick mode).
#[derive(Clone, Debug, PartialEq)]
pub struct TwistCommand {
    /// Linear velocity of the tip, base frame, m/s.
    pub linear: Vector3<f64>,
    /// Angular velocity of the tip frame, base frame, rad/s.
    pub angular: Vector3<f64>,
    /// Weight of the linear rows. Default 1.
    pub linear_weight: f64,
    /// Weight of the angular rows; 0 leaves the orientation free. Default 0.1.
    pub angular_weight: f64,
}

impl TwistCommand {
    /// A twist with the default weights.
    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        TwistCommand { linear, angular, linear_weight: 1.0, angular_weight: 0.1 }
    }
}

/// What the tip should do.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum TipCommand {
    /// No tip task.
    #[default]
    None,
    /// Move to a pose.
    Pose(PoseTarget),
    /// Move to a position.
    Position(PositionTarget),
    /// Follow a twist.
    Twist(TwistCommand),
}

/// A whole-arm shape target for one section: what wrapping an object or following a tunnel needs.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeTarget {
    /// Section index.
    pub section: usize,
    /// Target arc length s, m (None: free).
    pub length: Option<f64>,
    /// Target curvature κ (1/m) and bending direction φ (rad) (None: free).
    pub curvature: Option<(f64, f64)>,
    /// Gain, 1/s. Default 4.
    pub gain: f64,
    /// Weight of the length row (per m/s). Default 1.
    pub length_weight: f64,
    /// Weight of the two curvature rows (per (1/m)/s). Default 0.1.
    pub curvature_weight: f64,
}

impl ShapeTarget {
    /// A target for section `section` with the default gain and weights and nothing fixed yet.
    pub fn new(section: usize) -> Self {
        ShapeTarget { section, length: None, curvature: None, gain: 4.0, length_weight: 1.0, curvature_weight: 0.1 }
    }

    /// Sets the target curvature and direction.
    pub fn curvature(mut self, kappa: f64, phi: f64) -> Self {
        self.curvature = Some((kappa, phi));
        self
    }

    /// Sets the target length.
    pub fn length(mut self, s: f64) -> Self {
        self.length = Some(s);
        self
    }
}

/// A target position for a backbone point.
#[derive(Clone, Debug, PartialEq)]
pub struct PointTarget {
    /// The backbone point.
    pub at: BackbonePoint,
    /// Its target position, base frame, m.
    pub position: Vector3<f64>,
    /// Gain, 1/s. Default 4.
    pub gain: f64,
    /// Weight (per m/s). Default 1.
    pub weight: f64,
    /// Largest commanded speed, m/s. Default 0.1.
    pub max_speed: f64,
}

impl PointTarget {
    /// A point target with the default gain and weight.
    pub fn new(at: BackbonePoint, position: Vector3<f64>) -> Self {
        PointTarget { at, position, gain: 4.0, weight: 1.0, max_speed: 0.1 }
    }
}

/// Posture regularisation: a weak pull toward preferred actuator values (so a redundant arm does not drift).
#[derive(Clone, Debug, PartialEq)]
pub struct Posture {
    /// Preferred actuator values.
    pub actuators: Vec<f64>,
    /// Gain, 1/s. Default 1.
    pub gain: f64,
    /// Weight, per unit normalised rate. Default 1e-3.
    pub weight: f64,
}

/// The command of one tick: any combination of tasks.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Command {
    /// The tip task.
    pub tip: TipCommand,
    /// Shape targets (at most one per section is meaningful; later ones add to earlier ones).
    pub shapes: Vec<ShapeTarget>,
    /// Backbone-point targets.
    pub points: Vec<PointTarget>,
    /// Posture regularisation.
    pub posture: Option<Posture>,
}

impl Command {
    /// A command with only a tip task.
    pub fn tip(tip: TipCommand) -> Self {
        Command { tip, ..Command::default() }
    }

    /// Checks that every number is finite, gains and weights non-negative, and indices exist; names the first
    /// offender.
    pub fn check(&self, sections: usize, actuators: usize) -> Result<(), &'static str> {
        let ok = |v: f64| v.is_finite();
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        let vec_ok = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        match &self.tip {
            TipCommand::None => {}
            TipCommand::Pose(p) => {
                let iso_ok = vec_ok(&p.pose.translation.vector) && p.pose.rotation.coords.iter().all(|x| x.is_finite());
                if !iso_ok {
                    return Err("tip pose target is not finite");
                }
                if ![p.position_gain, p.orientation_gain, p.position_weight, p.orientation_weight, p.max_speed]
                    .into_iter()
                    .chain([p.max_angular_speed])
                    .all(nonneg)
                {
                    return Err("tip pose gains, weights and speeds must be non-negative and finite");
                }
            }
            TipCommand::Position(p) => {
                if !vec_ok(&p.position) || ![p.gain, p.weight, p.max_speed].into_iter().all(nonneg) {
                    return Err("tip position target is not finite or has a negative gain or weight");
                }
            }
            TipCommand::Twist(t) => {
                if !vec_ok(&t.linear) || !vec_ok(&t.angular) || !nonneg(t.linear_weight) || !nonneg(t.angular_weight) {
                    return Err("tip twist is not finite or has a negative weight");
                }
            }
        }
        for s in &self.shapes {
            if s.section >= sections {
                return Err("shape target names a section the robot does not have");
            }
            if s.length.is_some_and(|v| !ok(v)) || s.curvature.is_some_and(|(k, p)| !ok(k) || !ok(p)) {
                return Err("shape target is not finite");
            }
            if ![s.gain, s.length_weight, s.curvature_weight].into_iter().all(nonneg) {
                return Err("shape target gains and weights must be non-negative and finite");
            }
        }
        for p in &self.points {
            if p.at.section >= sections || !(0.0..=1.0).contains(&p.at.fraction) {
                return Err("point target names a backbone point the robot does not have");
            }
            if !vec_ok(&p.position) || ![p.gain, p.weight, p.max_speed].into_iter().all(nonneg) {
                return Err("point target is not finite or has a negative gain or weight");
            }
        }
        if let Some(p) = &self.posture {
            if p.actuators.len() != actuators {
                return Err("posture has the wrong number of actuator values");
            }
            if !p.actuators.iter().all(|v| v.is_finite()) || !nonneg(p.gain) || !nonneg(p.weight) {
                return Err("posture is not finite or has a negative gain or weight");
            }
        }
        Ok(())
    }
}
