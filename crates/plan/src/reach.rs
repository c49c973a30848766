//! Reach: one phase, the tip target (position, or pose) in the base frame, at a bounded speed. The QP finds the
//! way around the obstacles within the limits.

use nalgebra::{Isometry3, Point3};
use wholearm_core::control::{Command, PoseTarget, PositionTarget, TipCommand};
use wholearm_core::robot::Robot;

use crate::planner::{CannotDo, Observation, Phase, Plan, Planner, Step, positive};
use crate::task::ReachTask;

/// What to do with a target farther from the base than the arm's longest total length.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum OutOfReach {
    /// Refuse it before the arm moves ([`CannotDo`]). The default.
    #[default]
    Refuse,
    /// Reach toward it as far as the arm goes (offline runs that show the arm stretching safely).
    Stretch,
}

/// Settings of the reach planner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReachConfig {
    /// Largest tip speed commanded, m/s. Default 0.05.
    pub max_speed: f64,
    /// Proportional gain of the tip position, 1/s: the speed commanded per metre of error below `max_speed`.
    /// Default 4 (the tip task's). A compliant arm whose tip is sensed closes its loop through its own swaying
    /// dynamics: it needs a gain well below its lowest bending mode (results/sensors.md).
    pub gain: f64,
    /// Targets beyond the arm's length. Default [`OutOfReach::Refuse`].
    pub out_of_reach: OutOfReach,
}

impl Default for ReachConfig {
    fn default() -> Self {
        ReachConfig { max_speed: 0.05, gain: 4.0, out_of_reach: OutOfReach::Refuse }
    }
}

/// Plans reaches.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReachPlanner {
    /// Its settings.
    pub config: ReachConfig,
}

/// A reach in progress.
#[derive(Clone, Debug)]
pub struct ReachPlan {
    config: ReachConfig,
    /// The target in the base frame, fixed once.
    target: TipCommand,
}

impl Planner for ReachPlanner {
    type Task = ReachTask;
    type Plan = ReachPlan;

    fn plan(&self, task: &ReachTask, robot: &Robot) -> Result<ReachPlan, CannotDo> {
        let c = self.config;
        positive(&[("max_speed", c.max_speed), ("gain", c.gain)])?;
        if task.position.iter().any(|x| !x.is_finite()) {
            return Err(CannotDo::new(format!("the target position {:?} is not finite", task.position.as_slice())));
        }
        let world_to_base = task.base.inverse();
        let p = (world_to_base * Point3::from(task.position)).coords;
        // The tip is never farther from the base than the arc length of the backbone.
        let length: f64 = robot.sections.iter().map(|s| s.length.max).sum();
        if c.out_of_reach == OutOfReach::Refuse && p.norm() > length {
            return Err(CannotDo::new(format!(
                "the target is {:.4} m from the base, beyond the arm's total length {length:.4} m",
                p.norm()
            )));
        }
        let speed = c.max_speed;
        let target = match task.rotation {
            Some(r) => {
                let pose = Isometry3::from_parts(p.into(), world_to_base.rotation * r);
                TipCommand::Pose(PoseTarget { max_speed: speed, position_gain: c.gain, ..PoseTarget::new(pose) })
            }
            None => TipCommand::Position(PositionTarget { max_speed: speed, gain: c.gain, ..PositionTarget::new(p) }),
        };
        Ok(ReachPlan { config: c, target })
    }
}

impl ReachPlan {
    /// Its settings.
    pub fn config(&self) -> &ReachConfig {
        &self.config
    }
}

impl Plan for ReachPlan {
    fn update(&mut self, _: &Observation, command: &mut Command) -> Step {
        crate::clear(command);
        command.tip = self.target.clone();
        Step { phase: Phase::Reach, objects_are_obstacles: true }
    }

    fn phase(&self) -> Phase {
        Phase::Reach
    }

    fn reserve(&self, _: &mut Command) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use wholearm_core::robot::ArmState;

    /// The configured gain is the command's (position and pose targets); a gain that is not positive is refused.
    #[test]
    fn the_gain_is_commanded_and_checked() {
        let robot =
            Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap();
        let state = ArmState::new(&robot).unwrap();
        let position = nalgebra::Vector3::new(0.1, 0.0, 0.8);
        for rotation in [None, Some(nalgebra::UnitQuaternion::identity())] {
            let task = ReachTask { base: Isometry3::identity(), position, rotation };
            let config = ReachConfig { gain: 1.5, ..ReachConfig::default() };
            let mut plan = ReachPlanner { config }.plan(&task, &robot).unwrap();
            let mut command = Command::default();
            plan.update(&Observation { t: 0.0, state: &state, object: None }, &mut command);
            let gain = match &command.tip {
                TipCommand::Position(p) => p.gain,
                TipCommand::Pose(p) => p.position_gain,
                other => panic!("{other:?}"),
            };
            assert_eq!(gain, 1.5);
            let config = ReachConfig { gain: 0.0, ..ReachConfig::default() };
            assert!(ReachPlanner { config }.plan(&task, &robot).is_err());
        }
    }
}
