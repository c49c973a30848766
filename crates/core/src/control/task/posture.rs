//! Posture regularisation ([`PostureTask`]): a weak pull toward preferred actuator values, so that a redundant arm
//! does not drift.
//!
//! ```text
//! ½ w² Σ_j (x_j − K (q*_j − q_j)/r_j)²
//! ```

use super::nonneg;
use super::{Command, Dims, Task};
use crate::control::MAX_ACTUATORS;
use crate::control::ingredient::TickContext;
use crate::control::objective::{Objective, TaskErrors};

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

/// The posture task.
pub struct PostureTask;

impl Task for PostureTask {
    fn name(&self) -> &'static str {
        "posture"
    }

    fn check(&self, command: &Command, dims: Dims) -> Result<(), &'static str> {
        let Some(p) = &command.posture else { return Ok(()) };
        if p.actuators.len() != dims.actuators {
            return Err("posture has the wrong number of actuator values");
        }
        if !p.actuators.iter().all(|v| v.is_finite()) || !nonneg(p.gain) || !nonneg(p.weight) {
            return Err("posture is not finite or has a negative gain or weight");
        }
        Ok(())
    }

    fn add(&self, ctx: &mut TickContext, command: &Command, objective: &mut Objective, _errors: &mut TaskErrors) {
        let Some(p) = &command.posture else { return };
        let m = ctx.scale.len();
        let q = ctx.state.actuators();
        for j in 0..m {
            let mut a = [0.0; MAX_ACTUATORS];
            a[j] = 1.0;
            objective.add_row(&a[..m], p.weight, p.gain * (p.actuators[j] - q[j]) / ctx.scale[j]);
        }
    }
}
