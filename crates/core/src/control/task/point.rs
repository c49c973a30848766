//! Backbone-point targets ([`PointTargets`]): a point along the arm (the end of a section, its middle) moved to a
//! position, as wrapping an object or threading a passage needs; optionally with the orientation of the backbone
//! frame there too ([`PointTarget::rotation`]): a pose target for a frame along the arm, as carrying what the
//! distal sections hold without turning it needs.
//!
//! ```text
//! ½ w² ‖J_a diag(r) x − sat(K (p* − p_a), v_max)‖²      for every target, J_a the linear Jacobian of the point
//! ½ w_o² ‖J_ω diag(r) x − sat(K_o log(R* R_aᵀ), ω_max)‖²  with a rotation R*, J_ω the angular Jacobian there
//! ```
//!
//! A frame part-way along the arm has only the sections before it to move it (three parameters each): when they
//! cannot give both the position and the orientation, the weights w and w_o (a length scale, as a tip pose's
//! orientation weight) set the compromise.

use nalgebra::{UnitQuaternion, Vector3};

use super::{Command, Dims, Task};
use super::{finite3, nonneg};
use crate::control::ingredient::TickContext;
use crate::control::objective::{Objective, TaskErrors, saturate};
use crate::kinematics::{BackbonePoint, rotation};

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
    /// Target orientation of the backbone frame at the point, base frame; `None` (the default): free.
    pub rotation: Option<UnitQuaternion<f64>>,
    /// Gain of the orientation, 1/s. Default 4.
    pub orientation_gain: f64,
    /// Weight of the three angular rows (per rad/s): a length scale. Default 0.1.
    pub orientation_weight: f64,
    /// Largest commanded angular speed of the frame, rad/s. Default 0.5.
    pub max_angular_speed: f64,
}

impl PointTarget {
    /// A point target with the default gain and weight, the orientation free.
    pub fn new(at: BackbonePoint, position: Vector3<f64>) -> Self {
        PointTarget {
            at,
            position,
            gain: 4.0,
            weight: 1.0,
            max_speed: 0.1,
            rotation: None,
            orientation_gain: 4.0,
            orientation_weight: 0.1,
            max_angular_speed: 0.5,
        }
    }

    /// Also asks for the frame's orientation `rotation` (base frame), with the default orientation gain and weight.
    pub fn with_rotation(mut self, rotation: UnitQuaternion<f64>) -> Self {
        self.rotation = Some(rotation);
        self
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
            if p.rotation.is_some_and(|r| !r.coords.iter().all(|x| x.is_finite()))
                || ![p.orientation_gain, p.orientation_weight, p.max_angular_speed].into_iter().all(nonneg)
            {
                return Err("point target orientation is not finite or has a negative gain, weight or speed");
            }
        }
        Ok(())
    }

    fn add(&self, ctx: &mut TickContext, command: &Command, objective: &mut Objective, errors: &mut TaskErrors) {
        for p in &command.points {
            let pose = ctx.state.point_jacobian(p.at, ctx.jacobian);
            let e = p.position - ctx.estimate.point(p.at, &pose.translation.vector);
            errors.point = errors.point.max(e.norm());
            let v = saturate(p.gain * e, p.max_speed);
            objective.add_jacobian_rows(ctx.jacobian, 0..3, ctx.scale, p.weight, &v, false);
            if let Some(target) = &p.rotation {
                let e_o = rotation::error(target.to_rotation_matrix().matrix(), pose.rotation.matrix());
                let w = saturate(p.orientation_gain * e_o, p.max_angular_speed);
                objective.add_jacobian_rows(ctx.jacobian, 3..6, ctx.scale, p.orientation_weight, &w, false);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{Controller, ControllerConfig, Input, InputFault, SolverConfig, Status, guarantee};
    use crate::kinematics::Shape;
    use crate::robot::{ArmState, Robot};
    use crate::world::ObstacleSet;

    const DT: f64 = 0.002;

    fn octarm() -> Robot {
        Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap()
    }

    /// The end of section 1 of a bent arm: a pose the first two sections can reach.
    fn reachable(robot: &Robot) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let mut state = ArmState::new(robot).unwrap();
        let mut shapes = robot.home_shapes();
        shapes[0] = Shape::from_polar(0.40, 1.0, 0.4);
        shapes[1] = Shape::from_polar(0.30, 2.0, 2.5);
        state.set_shapes(robot, &shapes).unwrap();
        let f = state.chain().frame(2);
        (f.translation.vector, UnitQuaternion::from_rotation_matrix(&f.rotation))
    }

    /// Runs `command` for `ticks` ticks from home (ideal plant), checking the guarantee; returns the frame at the end
    /// of section 1.
    fn run(robot: &Robot, command: &Command, ticks: usize) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let config = ControllerConfig {
            solver: SolverConfig { time_limit: f64::INFINITY, ..SolverConfig::default() },
            ..ControllerConfig::default()
        };
        let mut c = Controller::new(robot.clone(), config).unwrap();
        let mut state = ArmState::new(robot).unwrap();
        let mut q = state.actuators().to_vec();
        let mut out = c.output();
        let none = ObstacleSet::new();
        for _ in 0..ticks {
            c.tick(&Input::new(&q, DT, command, &none), &mut out);
            guarantee::check(&robot.limits, &q, &out.rates, DT).unwrap();
            q.iter_mut().zip(&out.rates).for_each(|(q, r)| *q += r * DT);
        }
        state.set_actuators(robot, &q).unwrap();
        let f = state.chain().frame(2);
        (f.translation.vector, UnitQuaternion::from_rotation_matrix(&f.rotation))
    }

    /// With a rotation, the frame at the point takes the target pose (a point the sections before it can reach in
    /// position and orientation); without one, the same position target leaves the orientation well off.
    #[test]
    fn a_point_target_with_a_rotation_brings_its_frame_to_the_pose() {
        let robot = octarm();
        let at = BackbonePoint { section: 1, fraction: 1.0 };
        let (p, r) = reachable(&robot);
        let free = Command { points: vec![PointTarget::new(at, p)], ..Command::default() };
        let (got_p, got_r) = run(&robot, &free, 4000);
        assert!((got_p - p).norm() < 2e-3, "position alone: {} m off", (got_p - p).norm());
        assert!(
            got_r.angle_to(&r) > 10f64.to_radians(),
            "the test needs the free orientation off: {}",
            got_r.angle_to(&r)
        );
        let posed = Command { points: vec![PointTarget::new(at, p).with_rotation(r)], ..Command::default() };
        let (got_p, got_r) = run(&robot, &posed, 4000);
        let (e_p, e_o) = ((got_p - p).norm(), got_r.angle_to(&r));
        assert!(e_p < 2e-3 && e_o < 1f64.to_radians(), "with the rotation: {e_p} m, {} deg off", e_o.to_degrees());
    }

    #[test]
    fn bad_orientation_values_are_rejected() {
        let robot = octarm();
        let mut c = Controller::new(robot.clone(), ControllerConfig::default()).unwrap();
        let q = ArmState::new(&robot).unwrap().actuators().to_vec();
        let mut out = c.output();
        let none = ObstacleSet::new();
        let good = PointTarget::new(BackbonePoint { section: 0, fraction: 1.0 }, Vector3::new(0.0, 0.0, 0.4))
            .with_rotation(UnitQuaternion::identity());
        let nan = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
        let bad = [
            PointTarget { rotation: Some(nan), ..good.clone() },
            PointTarget { orientation_gain: -1.0, ..good.clone() },
            PointTarget { orientation_weight: f64::INFINITY, ..good.clone() },
            PointTarget { max_angular_speed: f64::NAN, ..good.clone() },
        ];
        for p in bad {
            let command = Command { points: vec![p.clone()], ..Command::default() };
            assert!(command.check(robot.section_count(), robot.actuator_count()).is_err(), "{p:?}");
            let status = c.tick(&Input::new(&q, DT, &command, &none), &mut out);
            assert_eq!(status, Status::InvalidInput(InputFault::BadCommand), "{p:?}");
        }
        let command = Command { points: vec![good], ..Command::default() };
        assert!(command.check(robot.section_count(), robot.actuator_count()).is_ok());
    }
}
