//! Backbone-point targets ([`PointTargets`]): a point along the arm (the end of a section, its middle) moved to a
//! position, as wrapping an object or threading a passage needs.
//!
//! ```text
//! ½ w² ‖J_a diag(r) x − sat(K (p* − p_a), v_max)‖²      for every target, J_a the linear Jacobian of the point
//! ```

use nalgebra::Vector3;

use super::{Command, Dims, Task};
use super::{finite3, nonneg};
use crate::control::ingredient::TickContext;
use crate::control::objective::{Objective, TaskErrors, saturate};
use crate::kinematics::BackbonePoint;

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

/// The backbone-point targets task.
pub struct PointTargets;

impl Task for PointTargets {
    fn name(&self) -> &'static str {
        "points"
    }

    fn check(&self, command: &Command, dims: Dims) -> Result<(), &'static str> {
        for p in &command.points {
            if p.at.section >= dims.sections || !(0.0..=1.0).contains(&p.at.fraction) {
                return Err("point target names a backbone point the robot does not have");
            }
            if !finite3(&p.position) || ![p.gain, p.weight, p.max_speed].into_iter().all(nonneg) {
                return Err("point target is not finite or has a negative gain or weight");
            }
        }
        Ok(())
    }

    fn add(&self, ctx: &mut TickContext, command: &Command, objective: &mut Objective, errors: &mut TaskErrors) {
        for p in &command.points {
            let pose = ctx.state.point_jacobian(p.at, ctx.jacobian);
            let e = p.position - pose.translation.vector;
            errors.point = errors.point.max(e.norm());
            let v = saturate(p.gain * e, p.max_speed);
            objective.add_jacobian_rows(ctx.jacobian, 0..3, ctx.scale, p.weight, &v, false);
        }
    }
}
