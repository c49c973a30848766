//! The tip tasks: a target pose ([`TipPose`]), a target position with the orientation free ([`TipPosition`]) and a
//! commanded twist ([`TipTwist`]), selected by [`TipCommand`]. Their rows feed the singularity damping.
//!
//! ```text
//! pose      v = c K_p (p* − p),  ω = c K_o log(R* Rᵀ),  c ≤ 1 one common scale for both speed limits
//!           ½ w_p² ‖J_v diag(r) x − v‖² + ½ w_o² ‖J_ω diag(r) x − ω‖²
//! position  ½ w² ‖J_v diag(r) x − sat(v* + K (p* − p), v_max)‖²   v* the target's own velocity (feedforward)
//! twist     ½ w_l² ‖J_v diag(r) x − v_cmd‖² + ½ w_a² ‖J_ω diag(r) x − ω_cmd‖²   (angular rows only if w_a > 0)
//! ```

use nalgebra::{Isometry3, Vector3};

use super::{Command, Dims, Task};
use super::{finite3, nonneg};
use crate::control::ingredient::TickContext;
use crate::control::objective::{Objective, TaskErrors, saturate};
use crate::kinematics::{BackbonePoint, rotation};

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
    /// The target's own velocity, m/s, base frame: fed forward, so that a moving target is tracked without the lag
    /// v/K a pure position loop has. Default zero.
    pub velocity: Vector3<f64>,
}

impl PositionTarget {
    /// A position target with the default gain and weight.
    pub fn new(position: Vector3<f64>) -> Self {
        PositionTarget { position, gain: 4.0, weight: 1.0, max_speed: 0.1, velocity: Vector3::zeros() }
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

/// The tip-pose task.
pub struct TipPose;

impl Task for TipPose {
    fn name(&self) -> &'static str {
        "tip_pose"
    }

    fn check(&self, command: &Command, _dims: Dims) -> Result<(), &'static str> {
        let TipCommand::Pose(p) = &command.tip else { return Ok(()) };
        if !(finite3(&p.pose.translation.vector) && p.pose.rotation.coords.iter().all(|x| x.is_finite())) {
            return Err("tip pose target is not finite");
        }
        let numbers = [p.position_gain, p.orientation_gain, p.position_weight, p.orientation_weight, p.max_speed];
        if !numbers.into_iter().chain([p.max_angular_speed]).all(nonneg) {
            return Err("tip pose gains, weights and speeds must be non-negative and finite");
        }
        Ok(())
    }

    fn add(&self, ctx: &mut TickContext, command: &Command, objective: &mut Objective, errors: &mut TaskErrors) {
        let TipCommand::Pose(t) = &command.tip else { return };
        let tip = BackbonePoint::tip(ctx.state.shapes().len());
        let model = ctx.state.point_jacobian(tip, ctx.jacobian);
        // The error is measured (target − the sensed estimate); the Jacobian is the model's.
        let pose = ctx.estimate.tip(&model);
        let e_p = t.pose.translation.vector - pose.translation.vector;
        let target = t.pose.rotation.to_rotation_matrix();
        let e_o = rotation::error(target.matrix(), pose.rotation.matrix());
        errors.position = e_p.norm();
        errors.orientation = e_o.norm();
        // One common scale for both parts, so position and orientation arrive together (a straight path in pose
        // space) instead of the faster one finishing first and leaving the other to a contorted arm.
        let (v, w) = (t.position_gain * e_p, t.orientation_gain * e_o);
        let common = 1.0_f64.min(t.max_speed / v.norm()).min(t.max_angular_speed / w.norm());
        let (v, w) = (v * common, w * common);
        objective.add_jacobian_rows(ctx.jacobian, 0..3, ctx.scale, t.position_weight, &v, true);
        objective.add_jacobian_rows(ctx.jacobian, 3..6, ctx.scale, t.orientation_weight, &w, true);
    }
}

/// The tip-position task.
pub struct TipPosition;

impl Task for TipPosition {
    fn name(&self) -> &'static str {
        "tip_position"
    }

    fn check(&self, command: &Command, _dims: Dims) -> Result<(), &'static str> {
        let TipCommand::Position(p) = &command.tip else { return Ok(()) };
        if !finite3(&p.position) || !finite3(&p.velocity) || ![p.gain, p.weight, p.max_speed].into_iter().all(nonneg) {
            return Err("tip position target is not finite or has a negative gain or weight");
        }
        Ok(())
    }

    fn add(&self, ctx: &mut TickContext, command: &Command, objective: &mut Objective, errors: &mut TaskErrors) {
        let TipCommand::Position(t) = &command.tip else { return };
        let tip = BackbonePoint::tip(ctx.state.shapes().len());
        let model = ctx.state.point_jacobian(tip, ctx.jacobian);
        let e_p = t.position - ctx.estimate.tip(&model).translation.vector;
        errors.position = e_p.norm();
        let v = saturate(t.velocity + t.gain * e_p, t.max_speed);
        objective.add_jacobian_rows(ctx.jacobian, 0..3, ctx.scale, t.weight, &v, true);
    }
}

/// The tip-twist task.
pub struct TipTwist;

impl Task for TipTwist {
    fn name(&self) -> &'static str {
        "tip_twist"
    }

    fn check(&self, command: &Command, _dims: Dims) -> Result<(), &'static str> {
        let TipCommand::Twist(t) = &command.tip else { return Ok(()) };
        if !finite3(&t.linear) || !finite3(&t.angular) || !nonneg(t.linear_weight) || !nonneg(t.angular_weight) {
            return Err("tip twist is not finite or has a negative weight");
        }
        Ok(())
    }

    fn add(&self, ctx: &mut TickContext, command: &Command, objective: &mut Objective, _errors: &mut TaskErrors) {
        let TipCommand::Twist(t) = &command.tip else { return };
        let tip = BackbonePoint::tip(ctx.state.shapes().len());
        ctx.state.point_jacobian(tip, ctx.jacobian);
        objective.add_jacobian_rows(ctx.jacobian, 0..3, ctx.scale, t.linear_weight, &t.linear, true);
        if t.angular_weight > 0.0 {
            objective.add_jacobian_rows(ctx.jacobian, 3..6, ctx.scale, t.angular_weight, &t.angular, true);
        }
    }
}
