//! Reach: one phase, the tip target (position, or pose) in the base frame, at a bounded speed. The QP finds the
//! way around the obstacles within the limits.

use nalgebra::{Isometry3, Point3, UnitQuaternion};
use wholearm_core::control::{Command, PoseTarget, PositionTarget, TipCommand};
use wholearm_core::robot::Robot;

use crate::planner::{CannotDo, Observation, Phase, Plan, Planner, Step, positive};
use crate::task::{ReachTask, TargetMotion};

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
    /// The target in the base frame at rest.
    target: TipCommand,
    /// Its motion, and the world-to-base rotation it is turned by.
    motion: Option<(TargetMotion, UnitQuaternion<f64>)>,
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
        if let Some(m) = &task.motion {
            if task.rotation.is_some() {
                return Err(CannotDo::new("a moving target is a position target: it takes no rotation"));
            }
            if !(m.amplitude.iter().all(|a| a.is_finite()) && m.period.is_finite() && m.period > 0.0) {
                return Err(CannotDo::new(format!(
                    "the target's motion (amplitude {:?} m, period {} s) is not finite and positive",
                    m.amplitude.as_slice(),
                    m.period
                )));
            }
            let far = p.norm() + m.amplitude.norm();
            if c.out_of_reach == OutOfReach::Refuse && far > length {
                return Err(CannotDo::new(format!(
                    "the moving target goes {far:.4} m from the base, beyond the arm's total length {length:.4} m"
                )));
            }
        }
        let speed = c.max_speed;
        let target = match task.rotation {
            Some(r) => {
                let pose = Isometry3::from_parts(p.into(), world_to_base.rotation * r);
                TipCommand::Pose(PoseTarget { max_speed: speed, position_gain: c.gain, ..PoseTarget::new(pose) })
            }
            None => TipCommand::Position(PositionTarget { max_speed: speed, gain: c.gain, ..PositionTarget::new(p) }),
        };
        let motion = task.motion.map(|m| (m, world_to_base.rotation));
        Ok(ReachPlan { config: c, target, motion })
    }
}

impl ReachPlan {
    /// Its settings.
    pub fn config(&self) -> &ReachConfig {
        &self.config
    }
}

impl Plan for ReachPlan {
    fn update(&mut self, obs: &Observation, command: &mut Command) -> Step {
        crate::clear(command);
        command.tip = self.target.clone();
        if let (Some((motion, rotation)), TipCommand::Position(p)) = (&self.motion, &mut command.tip) {
            let (offset, velocity) = motion.at(obs.t);
            p.position += rotation * offset;
            p.velocity = rotation * velocity;
        }
        Step::new(Phase::Reach, true)
    }

    fn phase(&self) -> Phase {
        Phase::Reach
    }

    fn reserve(&self, _: &mut Command) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use wholearm_core::robot::ArmState;

    fn octarm() -> Robot {
        Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap()
    }

    /// A moving target's command follows p + a sin(2π (t − t₀)/T) turned into the base frame, with its velocity fed
    /// forward; one that would leave the arm's reach, or that asks for a rotation, is refused before the arm moves.
    #[test]
    fn a_moving_target_is_commanded_in_the_base_frame_with_its_velocity() {
        let robot = octarm();
        let state = ArmState::new(&robot).unwrap();
        // The base turned a quarter about world y: world x is the base's −z.
        let base = Isometry3::new(Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0));
        let motion = TargetMotion { amplitude: Vector3::new(0.0, 0.0, 0.05), period: 4.0, from: 1.0 };
        let task = ReachTask { base, position: Vector3::new(0.8, 0.0, 1.0), rotation: None, motion: Some(motion) };
        let mut plan = ReachPlanner::default().plan(&task, &robot).unwrap();
        let mut command = Command::default();
        let at = |plan: &mut ReachPlan, command: &mut Command, t: f64| {
            plan.update(&Observation { t, state: &state, object: None, estimate: None }, command);
            let TipCommand::Position(p) = &command.tip else { panic!("a position target") };
            (base * Point3::from(p.position), base.rotation * p.velocity)
        };
        let (p, v) = at(&mut plan, &mut command, 0.5);
        assert!((p.coords - task.position).norm() < 1e-12 && v.norm() == 0.0, "still before t₀");
        let (p, v) = at(&mut plan, &mut command, 2.0); // a quarter period in: the top, at rest
        assert!((p.coords - (task.position + motion.amplitude)).norm() < 1e-12 && v.norm() < 1e-12, "{p} {v}");
        let (p, v) = at(&mut plan, &mut command, 3.0); // half a period: back at the middle, fastest, downward
        let fastest = std::f64::consts::TAU / 4.0 * 0.05;
        assert!((p.coords - task.position).norm() < 1e-12 && (v - Vector3::new(0.0, 0.0, -fastest)).norm() < 1e-12);
        let far = TargetMotion { amplitude: Vector3::new(5.0, 0.0, 0.0), ..motion };
        assert!(ReachPlanner::default().plan(&ReachTask { motion: Some(far), ..task.clone() }, &robot).is_err());
        let turned = ReachTask { rotation: Some(UnitQuaternion::identity()), ..task };
        assert!(ReachPlanner::default().plan(&turned, &robot).unwrap_err().to_string().contains("no rotation"));
    }

    /// The configured gain is the command's (position and pose targets); a gain that is not positive is refused.
    #[test]
    fn the_gain_is_commanded_and_checked() {
        let robot =
            Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap();
        let state = ArmState::new(&robot).unwrap();
        let position = nalgebra::Vector3::new(0.1, 0.0, 0.8);
        for rotation in [None, Some(nalgebra::UnitQuaternion::identity())] {
            let task = ReachTask { base: Isometry3::identity(), position, rotation, motion: None };
            let config = ReachConfig { gain: 1.5, ..ReachConfig::default() };
            let mut plan = ReachPlanner { config }.plan(&task, &robot).unwrap();
            let mut command = Command::default();
            plan.update(&Observation { t: 0.0, state: &state, object: None, estimate: None }, &mut command);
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
