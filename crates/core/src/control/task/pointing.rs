//! Pointing ([`Pointing`]): the tip's camera axis toward a direction or a point, leaving the tip position and the
//! roll about the axis free — what a camera or a tool that only needs aiming asks, and what a full pose target
//! over-constrains.
//!
//! With a = R_tip â the camera axis in the base frame (â in the tip frame, default +z), d the unit direction to aim
//! along (for a point p*, d = (p* − p_tip)/‖p* − p_tip‖, re-evaluated every tick), θ = ∠(a, d) the error and
//! n = a × d / ‖a × d‖ the axis that turns a toward d:
//!
//! ```text
//! ω* = min(K θ, ω_max) n
//! ½ w² Σ_{e ∈ {n, a × n}} (eᵀ J_ω diag(r) x − eᵀ ω*)²        two rows: ω ⊥ a only, roll about a is free
//! ```
//!
//! J_ω is the angular part of the tip Jacobian. The rows feed the singularity damping like the other tip tasks
//! (with a tip pose as well, only the pose's six rows are counted). Aligned (θ = 0) the rows still hold the axis
//! where it is; opposite (θ = π), n is any axis perpendicular to a. For a point at the tip itself the task is idle.

use nalgebra::Vector3;

use super::{Command, Dims, Task};
use super::{finite3, nonneg};
use crate::control::MAX_ACTUATORS;
use crate::control::ingredient::TickContext;
use crate::control::objective::{Objective, TaskErrors};
use crate::kinematics::BackbonePoint;

/// Where the camera axis should point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Aim {
    /// Along a direction in the base frame (any length but zero).
    Direction(Vector3<f64>),
    /// At a point in the base frame, m: along the direction from the tip to it.
    Point(Vector3<f64>),
}

/// A pointing target for the tip's camera axis.
#[derive(Clone, Debug, PartialEq)]
pub struct PointingTarget {
    /// Where to point.
    pub aim: Aim,
    /// The camera axis in the tip frame (any length but zero). Default +z, the backbone's tangent.
    pub axis: Vector3<f64>,
    /// K, 1/s. Default 4.
    pub gain: f64,
    /// Weight of the two rows (per rad/s): a length scale, as a pose target's orientation weight. Default 0.1.
    pub weight: f64,
    /// Largest commanded angular speed of the axis, rad/s. Default 0.5.
    pub max_angular_speed: f64,
}

impl PointingTarget {
    /// Points the tip's z axis along `direction` (base frame), with the default gain and weight.
    pub fn direction(direction: Vector3<f64>) -> Self {
        PointingTarget::new(Aim::Direction(direction))
    }

    /// Points the tip's z axis at `point` (base frame, m), with the default gain and weight.
    pub fn point(point: Vector3<f64>) -> Self {
        PointingTarget::new(Aim::Point(point))
    }

    fn new(aim: Aim) -> Self {
        PointingTarget { aim, axis: Vector3::z(), gain: 4.0, weight: 0.1, max_angular_speed: 0.5 }
    }

    /// Sets the camera axis in the tip frame.
    pub fn axis(mut self, axis: Vector3<f64>) -> Self {
        self.axis = axis;
        self
    }
}

/// Unit vector along `v`, if its length is positive and finite.
fn unit(v: &Vector3<f64>) -> Option<Vector3<f64>> {
    let n = v.norm();
    (n.is_finite() && n > 0.0).then(|| v / n)
}

/// The pointing task.
pub struct Pointing;

impl Task for Pointing {
    fn name(&self) -> &'static str {
        "pointing"
    }

    fn check(&self, command: &Command, _dims: Dims) -> Result<(), &'static str> {
        let Some(p) = &command.pointing else { return Ok(()) };
        match p.aim {
            Aim::Direction(d) if unit(&d).is_none() => return Err("pointing direction must be finite and non-zero"),
            Aim::Point(q) if !finite3(&q) => return Err("pointing target point is not finite"),
            _ => {}
        }
        if unit(&p.axis).is_none() {
            return Err("pointing axis must be finite and non-zero");
        }
        if ![p.gain, p.weight, p.max_angular_speed].into_iter().all(nonneg) {
            return Err("pointing gain, weight and speed must be non-negative and finite");
        }
        Ok(())
    }

    fn add(&self, ctx: &mut TickContext, command: &Command, objective: &mut Objective, errors: &mut TaskErrors) {
        let Some(p) = &command.pointing else { return };
        let tip = BackbonePoint::tip(ctx.state.shapes().len());
        let model = ctx.state.point_jacobian(tip, ctx.jacobian);
        let pose = ctx.estimate.tip(&model);
        // Checked: the axis and a direction are non-zero.
        let Some(axis) = unit(&p.axis) else { return };
        let a = pose.rotation * axis;
        let d = match p.aim {
            Aim::Direction(d) => unit(&d),
            Aim::Point(q) => unit(&(q - pose.translation.vector)),
        };
        let Some(d) = d else { return };
        let cross = a.cross(&d);
        let theta = cross.norm().atan2(a.dot(&d));
        errors.pointing = theta;
        let n = unit(&cross).unwrap_or_else(|| crate::world::proximity::perpendicular(&a));
        let speed = (p.gain * theta).min(p.max_angular_speed);
        let m = ctx.scale.len();
        for (e, v) in [(n, speed), (a.cross(&n), 0.0)] {
            let mut row = [0.0; MAX_ACTUATORS];
            for (j, r) in row.iter_mut().enumerate().take(m) {
                *r = e.dot(&ctx.jacobian.fixed_view::<3, 1>(3, j)) * ctx.scale[j];
            }
            objective.add_scaled_row(&row[..m], p.weight, v, true);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{
        Controller, ControllerConfig, Input, InputFault, Output, PositionTarget, SolverConfig, Status,
    };
    use crate::control::{TipCommand, guarantee};
    use crate::kinematics::Shape;
    use crate::robot::{ArmState, Robot};
    use crate::world::ObstacleSet;

    const DT: f64 = 0.002;

    fn octarm() -> Robot {
        Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap()
    }

    fn config() -> ControllerConfig {
        ControllerConfig {
            solver: SolverConfig { time_limit: f64::INFINITY, ..SolverConfig::default() },
            ..ControllerConfig::default()
        }
    }

    /// The tip pose at `q`, evaluated independently of the controller.
    fn tip(robot: &Robot, q: &[f64]) -> (Vector3<f64>, Vector3<f64>) {
        let mut state = ArmState::new(robot).unwrap();
        state.set_actuators(robot, q).unwrap();
        let t = state.chain().tip();
        (t.translation.vector, t.rotation * Vector3::z())
    }

    /// Runs `ticks` ticks of `command` from `q` (ideal plant), checking the guarantee every tick; returns the last
    /// output.
    fn run(c: &mut Controller, q: &mut [f64], command: &Command, ticks: usize) -> Output {
        let mut out = c.output();
        let none = ObstacleSet::new();
        for _ in 0..ticks {
            c.tick(&Input::new(q, DT, command, &none), &mut out);
            guarantee::check(&c.robot().limits, q, &out.rates, DT).unwrap();
            q.iter_mut().zip(&out.rates).for_each(|(q, r)| *q += r * DT);
        }
        out
    }

    /// A reachable pose: the tip of a bent arm (section 0 toward +x, section 1 toward +y).
    fn bent(robot: &Robot) -> (Vector3<f64>, Vector3<f64>) {
        let mut state = ArmState::new(robot).unwrap();
        let mut shapes = robot.home_shapes();
        shapes[0] = Shape::from_polar(shapes[0].s, 1.2, 0.0);
        shapes[1] = Shape::from_polar(shapes[1].s, 1.5, 1.2);
        state.set_shapes(robot, &shapes).unwrap();
        let t = state.chain().tip();
        (t.translation.vector, t.rotation * Vector3::z())
    }

    fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        a.cross(b).norm().atan2(a.dot(b))
    }

    #[test]
    fn the_axis_turns_to_a_reachable_direction() {
        let robot = octarm();
        let mut c = Controller::new(robot.clone(), config()).unwrap();
        let mut q = ArmState::new(&robot).unwrap().actuators().to_vec();
        let (_, want) = bent(&robot);
        let command = Command { pointing: Some(PointingTarget::direction(3.0 * want)), ..Command::default() };
        let before = angle(&tip(&robot, &q).1, &want);
        assert!(before > 20f64.to_radians(), "the test should start well off: {before} rad");
        let out = run(&mut c, &mut q, &command, 3000);
        let after = angle(&tip(&robot, &q).1, &want);
        assert!(after < 1f64.to_radians(), "{after} rad off after 6 s ({:?})", out.status);
        // The reported error is the angle at the last measured state.
        assert!(out.diagnostics.errors.pointing < 1f64.to_radians(), "{:?}", out.diagnostics.errors);
    }

    #[test]
    fn a_position_target_and_a_pointing_target_both_converge() {
        let robot = octarm();
        let (p, axis) = bent(&robot);
        for pointing in [PointingTarget::direction(axis), PointingTarget::point(p + 0.25 * axis)] {
            let mut c = Controller::new(robot.clone(), config()).unwrap();
            let mut q = ArmState::new(&robot).unwrap().actuators().to_vec();
            let command = Command {
                tip: TipCommand::Position(PositionTarget::new(p)),
                pointing: Some(pointing.clone()),
                ..Command::default()
            };
            let out = run(&mut c, &mut q, &command, 5000);
            let (got, got_axis) = tip(&robot, &q);
            let (e_p, e_o) = ((got - p).norm(), angle(&got_axis, &axis));
            assert!(e_p < 1e-3 && e_o < 1f64.to_radians(), "{pointing:?}: {e_p} m, {e_o} rad ({:?})", out.status);
        }
    }

    /// What leaves the position and the roll free: the two rows span exactly the plane perpendicular to the axis,
    /// so the objective is w² (J_ω D)ᵀ (I − a aᵀ) (J_ω D) — no linear-velocity term, and nothing along a.
    #[test]
    fn the_rows_span_only_the_plane_perpendicular_to_the_axis() {
        let robot = octarm();
        let m = robot.actuator_count();
        let (_, want) = bent(&robot);
        let c = Controller::new(robot.clone(), config()).unwrap();
        let mut state = ArmState::new(&robot).unwrap();
        let mut shapes = robot.home_shapes();
        shapes[0] = Shape::from_polar(shapes[0].s, 2.0, -0.5);
        state.set_shapes(&robot, &shapes).unwrap();
        let mut jacobian = nalgebra::Matrix6xX::zeros(m);
        let scale = robot.limits.max_rate.clone();
        let none = ObstacleSet::new();
        let target = PointingTarget { weight: 0.3, ..PointingTarget::direction(want) };
        let command = Command { pointing: Some(target), ..Command::default() };
        let mut objective = Objective::new(m);
        let mut errors = TaskErrors::default();
        let mut ctx = TickContext {
            robot: &robot,
            config: c.config(),
            state: &mut state,
            scale: &scale,
            dt: DT,
            obstacles: &none,
            jacobian: &mut jacobian,
            estimate: &crate::control::Estimate::default(),
        };
        Pointing.add(&mut ctx, &command, &mut objective, &mut errors);
        let a = ctx.state.chain().tip().rotation * Vector3::z();
        let j_w = nalgebra::DMatrix::from_fn(3, m, |r, k| jacobian[(3 + r, k)] * scale[k]);
        let projector = nalgebra::Matrix3::identity() - a * a.transpose();
        let want_h = 0.09 * j_w.transpose() * projector * &j_w;
        for j in 0..m {
            for i in 0..=j {
                let (got, want) = (objective.h[(i, j)], want_h[(i, j)]);
                assert!((got - want).abs() < 1e-12 * want_h.amax(), "H[{i},{j}] = {got}, want {want}");
            }
        }
        assert!(errors.pointing > 0.1, "{errors:?}");
    }

    #[test]
    fn bad_values_are_rejected() {
        let robot = octarm();
        let mut c = Controller::new(robot.clone(), config()).unwrap();
        let q = ArmState::new(&robot).unwrap().actuators().to_vec();
        let mut out = c.output();
        let none = ObstacleSet::new();
        let good = PointingTarget::direction(Vector3::x());
        let bad = [
            PointingTarget::direction(Vector3::zeros()),
            PointingTarget::direction(Vector3::new(f64::NAN, 0.0, 1.0)),
            PointingTarget::direction(Vector3::new(f64::INFINITY, 0.0, 1.0)),
            PointingTarget::direction(Vector3::new(1e-200, 0.0, 0.0)),
            PointingTarget::point(Vector3::new(0.0, f64::NAN, 0.0)),
            good.clone().axis(Vector3::zeros()),
            PointingTarget { gain: -1.0, ..good.clone() },
            PointingTarget { weight: f64::INFINITY, ..good.clone() },
            PointingTarget { max_angular_speed: f64::NAN, ..good.clone() },
        ];
        for p in bad {
            let command = Command { pointing: Some(p.clone()), ..Command::default() };
            assert!(command.check(robot.section_count(), robot.actuator_count()).is_err(), "{p:?}");
            let status = c.tick(&Input::new(&q, DT, &command, &none), &mut out);
            assert_eq!(status, Status::InvalidInput(InputFault::BadCommand), "{p:?}");
        }
        let command = Command { pointing: Some(good), ..Command::default() };
        assert!(command.check(robot.section_count(), robot.actuator_count()).is_ok());
        assert!(!matches!(c.tick(&Input::new(&q, DT, &command, &none), &mut out), Status::InvalidInput(_)));
    }
}
