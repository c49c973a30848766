//! The task ingredients of the objective, one file each: what the [`Command`] asks for, how it is checked and which
//! rows it adds. They are registered, in accumulation order, in [`TASKS`]; the [`Task`] trait and the [`Command`]
//! that bundles their targets sit here, with them.
//!
//! | ingredient       | command field               | rows                                    | error               |
//! |------------------|-----------------------------|-----------------------------------------|---------------------|
//! | [`TipPose`]      | `tip: TipCommand::Pose`     | 6: tip twist toward the pose            | position, orientation |
//! | [`TipPosition`]  | `tip: TipCommand::Position` | 3: tip linear velocity                  | position            |
//! | [`TipTwist`]     | `tip: TipCommand::Twist`    | 3 or 6: the commanded twist             | –                   |
//! | [`PointTargets`] | `points`                    | 3 per point; +3 with a rotation (pose)  | point (position)    |
//! | [`ShapeTargets`] | `shapes`                    | 1–3 per section (length, curvature)     | length, curvature   |
//! | [`PostureTask`]  | `posture`                   | m: one per actuator                     | –                   |
//! | [`Pointing`]     | `pointing`                  | 2: tip axis toward a direction or point | pointing            |
//!
//! Every task asks for a velocity v_k of some quantity with Jacobian J_k and adds ½ w_k² ‖J_k u − v_k‖² to the
//! objective. For targets, v_k = K e saturated to a maximum speed, e the error. Weights set priorities (tip ≫ shape
//! ≫ posture with ratios of 10²–10³ approximates a strict hierarchy well at these sizes).

pub mod point;
pub mod pointing;
pub mod posture;
pub mod shape;
pub mod tip;

pub use point::{PointTarget, PointTargets};
pub use pointing::{Aim, Pointing, PointingTarget};
pub use posture::{Posture, PostureTask};
pub use shape::{ShapeTarget, ShapeTargets};
pub use tip::{PoseTarget, PositionTarget, TipCommand, TipPose, TipPosition, TipTwist, TwistCommand};

use super::ingredient::TickContext;
use super::objective::{Objective, TaskErrors};

/// The task ingredients, in the order they add their rows to the objective (and check their part of a command).
pub const TASKS: &[&dyn Task] =
    &[&TipPose, &TipPosition, &TipTwist, &PointTargets, &ShapeTargets, &PostureTask, &Pointing];

/// An objective ingredient: reads its part of the [`Command`] and adds ½ w² (a·x − v)² rows for it.
///
/// Tasks hold no state (their scratch is the context's), so one list of them serves every controller and
/// [`Command::check`].
pub trait Task {
    /// Short name, for messages.
    fn name(&self) -> &'static str;
    /// Checks this task's part of the command (finite numbers, non-negative gains and weights, indices that exist);
    /// the message names the offender.
    fn check(&self, command: &Command, dims: Dims) -> Result<(), &'static str>;
    /// Adds this task's rows at the measured state (nothing if the command does not ask for it) and records its
    /// error in `errors`. Rows of tip tasks also feed the singularity damping ([`Objective::add_jacobian_rows`]).
    fn add(&self, ctx: &mut TickContext, command: &Command, objective: &mut Objective, errors: &mut TaskErrors);
}

/// The sizes a command is checked against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    /// Sections of the robot.
    pub sections: usize,
    /// Actuators of the robot.
    pub actuators: usize,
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
    /// The tip's camera axis toward a direction or a point, position and roll free.
    pub pointing: Option<PointingTarget>,
}

impl Command {
    /// A command with only a tip task.
    pub fn tip(tip: TipCommand) -> Self {
        Command { tip, ..Command::default() }
    }

    /// Checks that every number is finite, gains and weights non-negative, and indices exist; names the first
    /// offender. Each task ingredient checks its own part ([`Task::check`]), in the order of [`TASKS`].
    pub fn check(&self, sections: usize, actuators: usize) -> Result<(), &'static str> {
        let dims = Dims { sections, actuators };
        TASKS.iter().try_for_each(|task| task.check(self, dims))
    }
}

/// Non-negative and finite: what every gain, weight and speed must be.
pub(crate) fn nonneg(v: f64) -> bool {
    v.is_finite() && v >= 0.0
}

/// Every component finite.
pub(crate) fn finite3(v: &nalgebra::Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}
