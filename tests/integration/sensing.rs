//! Claims about sensors in the loop at the controller (the plant and its sensor models are `sensors`): on an arm
//! whose true shape is off its constant-curvature model by a configuration-dependent sag, a tip tracker with
//! latency and noise brings the TRUE tip to its target where the model alone leaves the sag; the error the tasks
//! report is the measured one; a shape sensor moves the collision capsules onto the true backbone, so the true body
//! keeps the safe distance from a wall the model thinks it clears; a tracker that goes silent is reported and the
//! arm holds (or, by choice, goes on on the model) and resumes when the readings come back.

use nalgebra::{Isometry3, IsometryMatrix3, UnitQuaternion, Vector3};
use wholearm::control::*;
use wholearm::kinematics::{BackbonePoint, ChainState, Shape};
use wholearm::rng::SplitMix64;
use wholearm::robot::{ArmState, Robot};
use wholearm::world::obstacle::at;
use wholearm::world::{Obstacle, ObstacleEntry, ObstacleSet, ObstacleShape, ProximityQuery};

use crate::common::*;
use crate::control::{assert_safe, config};

const DT: f64 = 0.002;

/// The "true arm": the model's backbone plus a sag toward base −x growing as (σ/n)² along the arm and with the
/// tip's reach from the base axis, as gravity does to a horizontally mounted arm (a model error the controller
/// does not know).
fn sag(chain: &ChainState, sigma: f64) -> Vector3<f64> {
    let n = chain.sections() as f64;
    let reach = chain.tip().translation.vector.xy().norm();
    Vector3::new(-0.04 * (1.0 + 2.0 * reach) * (sigma / n).powi(2), 0.0, 0.0)
}

fn true_point(chain: &ChainState, at: BackbonePoint) -> Vector3<f64> {
    chain.point(at).translation.vector + sag(chain, at.section as f64 + at.fraction)
}

fn true_tip(chain: &ChainState) -> IsometryMatrix3<f64> {
    let n = chain.sections();
    let tip = *chain.tip();
    IsometryMatrix3::from_parts((tip.translation.vector + sag(chain, n as f64)).into(), tip.rotation)
}

/// A tracker of the true tip: sampled every `every` ticks, delivered `delay` ticks later, with Gaussian noise.
struct Tracker {
    every: usize,
    delay: usize,
    noise: (f64, f64),
    rng: SplitMix64,
    /// Samples taken, (time, pose), the last `delay` + 1 of them.
    samples: Vec<(f64, Isometry3<f64>)>,
    latest: Option<TipReading>,
}

impl Tracker {
    fn new(every: usize, delay: usize, noise: (f64, f64)) -> Self {
        Tracker { every, delay, noise, rng: SplitMix64::new(13, 0), samples: Vec::new(), latest: None }
    }

    /// Tick `k` at time `t`: samples the true tip if due, and delivers what is `delay` ticks old.
    fn tick(&mut self, k: usize, t: f64, chain: &ChainState) -> Option<TipReading> {
        if k.is_multiple_of(self.every) {
            let tip = true_tip(chain);
            let (sp, sa) = self.noise;
            let mut g = || self.rng.gaussian();
            let dp = Vector3::new(sp * g(), sp * g(), sp * g());
            let da = UnitQuaternion::from_scaled_axis(Vector3::new(sa * g(), sa * g(), sa * g()));
            let rotation = da * UnitQuaternion::from_rotation_matrix(&tip.rotation);
            self.samples.push((t, Isometry3::from_parts((tip.translation.vector + dp).into(), rotation)));
        }
        let due = t - self.delay as f64 * DT;
        while let Some(&(ts, pose)) = self.samples.first() {
            if ts > due + 1e-12 {
                break;
            }
            self.latest = Some(TipReading { pose, time: ts });
            self.samples.remove(0);
        }
        self.latest
    }
}

/// A reachable tip position: the model's tip at a bent shape.
fn target(robot: &Robot) -> Vector3<f64> {
    let mut state = ArmState::new(robot).unwrap();
    let mut shapes = robot.home_shapes();
    shapes[0] = Shape::from_polar(shapes[0].s, 1.5, 0.3);
    shapes[1] = Shape::from_polar(shapes[1].s, 2.0, 2.0);
    state.set_shapes(robot, &shapes).unwrap();
    state.chain().tip().translation.vector
}

/// Runs `ticks` ticks on the true arm with an optional tracker; `sensor_on(k)` says whether the tracker sends at
/// tick k. Returns the final true tip error and every output.
fn reach(
    robot: &Robot,
    cfg: ControllerConfig,
    tracker: Option<Tracker>,
    ticks: usize,
    mut sensor_on: impl FnMut(usize) -> bool,
) -> (f64, Vec<Output>, Vec<Vec<f64>>) {
    let mut c = Controller::new(robot.clone(), cfg).unwrap();
    let mut state = ArmState::new(robot).unwrap();
    let mut q = state.actuators().to_vec();
    let goal = target(robot);
    let cmd = Command::tip(TipCommand::Position(PositionTarget::new(goal)));
    let none = ObstacleSet::new();
    let mut out = c.output();
    let mut tracker = tracker;
    let (mut outs, mut qs) = (Vec::new(), Vec::new());
    for k in 0..ticks {
        let t = k as f64 * DT;
        state.set_actuators(robot, &q).unwrap();
        let tip = tracker.as_mut().and_then(|tr| tr.tick(k, t, state.chain())).filter(|_| sensor_on(k));
        let input = Input::new(&q, DT, &cmd, &none).at(t).sensors(Sensors { tip, shape: None });
        c.tick(&input, &mut out);
        assert!(out.rates.iter().all(|r| r.is_finite()));
        assert_safe(robot, &q, &out.rates);
        q.iter_mut().zip(&out.rates).for_each(|(q, r)| *q += r * DT);
        outs.push(out.clone());
        qs.push(q.clone());
    }
    state.set_actuators(robot, &q).unwrap();
    ((true_tip(state.chain()).translation.vector - goal).norm(), outs, qs)
}

/// Open loop the sag stays; a 100 Hz tracker with 4 ms of latency brings the true tip onto the target, and the
/// error the task reports is the measured one (the true error), not the model's (which ends a sag away).
#[test]
fn a_tracker_closes_the_error_the_model_leaves() {
    let robot = robot(ROBOTS[1]);
    let (open, outs, _) = reach(&robot, config(), None, 5000, |_| true);
    assert!(open > 0.03, "the true arm is off its model by centimetres open loop: {open}");
    assert!(outs.last().unwrap().diagnostics.errors.position < 1e-3, "the model thinks it arrived");
    let (closed, outs, _) = reach(&robot, config(), Some(Tracker::new(5, 2, (0.0, 0.0))), 5000, |_| true);
    assert!(closed < 5e-4, "closed loop the true tip ends {closed} m off");
    let d = &outs.last().unwrap().diagnostics;
    assert!((d.errors.position - closed).abs() < 5e-4, "measured {} vs true {closed}", d.errors.position);
    assert!(d.sensing.tip_offset.norm() > 0.03, "the estimated model error is the sag: {:?}", d.sensing.tip_offset);
    assert!((d.sensing.tip_age - 0.004).abs() < 2.1 * DT, "{}", d.sensing.tip_age);
    assert!(d.faults.is_empty(), "{}", d.faults);
}

/// With 1 mm and 0.5° of tracker noise the true tip settles within 2 mm (median over the last second) of its
/// target: the loop averages the noise; the estimate's filter and the task's gain keep it from chasing it.
#[test]
fn tracker_noise_leaves_millimetres() {
    let robot = robot(ROBOTS[1]);
    let tracker = Tracker::new(5, 2, (1e-3, 0.5f64.to_radians()));
    let (_, _, qs) = reach(&robot, config(), Some(tracker), 5500, |_| true);
    let goal = target(&robot);
    let mut state = ArmState::new(&robot).unwrap();
    let mut errors: Vec<f64> = qs[5000..]
        .iter()
        .map(|q| {
            state.set_actuators(&robot, q).unwrap();
            (true_tip(state.chain()).translation.vector - goal).norm()
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let (median, worst) = (errors[errors.len() / 2], errors[errors.len() - 1]);
    assert!(median < 2e-3 && worst < 5e-3, "median {median} m, worst {worst} m");
}

/// A tracker that goes silent is reported after `silent_after`; the tasks then hold (no rate beyond the solver's
/// tolerance), and when readings come back the arm goes on to the target. With the `Model` policy it goes on on
/// the last offset instead.
#[test]
fn a_silent_tracker_is_reported_and_the_arm_holds() {
    let robot = robot(ROBOTS[1]);
    let out_from = 300; // 0.6 s: mid-motion
    let back_at = 900;
    let silent = |k: usize| !(out_from..back_at).contains(&k);
    let (closed, outs, _) = reach(&robot, config(), Some(Tracker::new(5, 2, (0.0, 0.0))), 6500, silent);
    assert!(closed < 5e-4, "after the outage the arm still arrives: {closed}");
    let silent_after = ControllerConfig::default().sensing.silent_after;
    let first = outs.iter().position(|o| o.diagnostics.faults.contains(FaultSet::SENSOR_SILENT)).unwrap();
    // The last reading before the outage was taken 2 ticks before it started (plus sampling at 100 Hz).
    let t_first = first as f64 * DT;
    assert!(t_first > out_from as f64 * DT && t_first < out_from as f64 * DT + silent_after + 0.02, "{t_first}");
    for o in &outs[first + 1..back_at] {
        assert!(o.diagnostics.sensing.holding, "held while silent");
        let still = o.rates.iter().zip(&robot.limits.max_rate).all(|(r, max)| r.abs() < 1e-5 * max);
        assert!(still, "holding: {:?}", o.rates);
    }
    assert!(!outs[back_at + 10].diagnostics.faults.contains(FaultSet::SENSOR_SILENT));
    // The Model policy goes on moving during the outage.
    let cfg = ControllerConfig {
        sensing: SensingConfig { on_silent: SilentPolicy::Model, ..SensingConfig::default() },
        ..config()
    };
    let (_, outs, _) = reach(&robot, cfg, Some(Tracker::new(5, 2, (0.0, 0.0))), 1000, silent);
    let moving = outs[first + 5..back_at].iter().filter(|o| o.rates.iter().any(|r| r.abs() > 1e-4)).count();
    assert!(moving > 100, "the model policy keeps moving: {moving} ticks");
}

/// The true body's smallest clearance to `wall`, sampling the true backbone as capsules of the body radius.
fn true_clearance(robot: &Robot, chain: &ChainState, wall: &ObstacleEntry) -> f64 {
    let mut query = ProximityQuery::new();
    let radii = robot.body_radii();
    let mut least = f64::INFINITY;
    for (section, radius) in radii.iter().enumerate() {
        for k in 0..8 {
            let a = BackbonePoint { section, fraction: k as f64 / 8.0 };
            let b = BackbonePoint { section, fraction: (k + 1) as f64 / 8.0 };
            let (pa, pb) = (true_point(chain, a), true_point(chain, b));
            if let Some(p) = query.capsule(&pa, &pb, *radius, wall, 1.0) {
                least = least.min(p.distance);
            }
        }
    }
    least
}

/// A wall beside the arm on the side it sags to: the model's backbone would keep the safe distance from it while
/// the true one goes nearer. With a shape sensor the collision rows see the true backbone (plus the margin), and
/// the true body keeps the safe distance; without one it does not.
#[test]
fn a_shape_sensor_keeps_the_true_body_clear() {
    let robot = robot(ROBOTS[1]);
    let home = ArmState::new(&robot).unwrap().actuators().to_vec();
    let x_wall = -0.1;
    let wall = Obstacle {
        name: "wall".into(),
        shape: ObstacleShape::Box { half_extents: Vector3::new(0.02, 0.5, 0.8) },
        pose: at(x_wall - 0.02, 0.0, 0.5),
    };
    let obstacles = ObstacleSet::from_obstacles([wall.clone()]).unwrap();
    let entry = ObstacleEntry::new(wall).unwrap();
    // A target that bends the arm toward the wall, its model tip 3 cm from it.
    let cmd = Command::tip(TipCommand::Position(PositionTarget::new(Vector3::new(x_wall + 0.03, 0.0, 0.95))));
    let safe = config().collision.safe_distance;
    let run = |shape_sensor: bool| {
        let mut c = Controller::new(robot.clone(), config()).unwrap();
        let mut q = home.clone();
        let mut out = c.output();
        let mut points = Vec::new();
        let mut least = f64::INFINITY;
        let mut st = ArmState::new(&robot).unwrap();
        for k in 0..2500 {
            let t = k as f64 * DT;
            st.set_actuators(&robot, &q).unwrap();
            points.clear();
            for section in 0..robot.section_count() {
                for f in [0.5, 1.0] {
                    let at = BackbonePoint { section, fraction: f };
                    points.push(SensedPoint { at, position: true_point(st.chain(), at) });
                }
            }
            let shape = shape_sensor.then_some(ShapeReading { points: &points, time: t });
            c.tick(&Input::new(&q, DT, &cmd, &obstacles).at(t).sensors(Sensors { tip: None, shape }), &mut out);
            q.iter_mut().zip(&out.rates).for_each(|(q, r)| *q += r * DT);
            st.set_actuators(&robot, &q).unwrap();
            least = least.min(true_clearance(&robot, st.chain(), &entry));
        }
        least
    };
    let blind = run(false);
    let sensed = run(true);
    assert!(blind < safe - 2e-3, "without the shape sensor the true body goes nearer than d_safe: {blind}");
    assert!(sensed >= safe - 1e-3, "with it the true body keeps d_safe = {safe}: {sensed}");
}

/// A target moving ±3 cm with a 4 s period, on the sagging arm with the tracker in the loop: with the target's
/// velocity fed forward the true tip stays within 2 mm of it (median while it moves); a pure position loop lags it
/// by about v/K.
#[test]
fn a_moving_target_is_tracked_with_its_velocity_fed_forward() {
    let robot = robot(ROBOTS[1]);
    let centre = target(&robot);
    let (amplitude, period) = (Vector3::new(0.0, 0.03, 0.0), 4.0);
    let none = ObstacleSet::new();
    let track = |feedforward: bool| {
        let mut c = Controller::new(robot.clone(), config()).unwrap();
        let mut state = ArmState::new(&robot).unwrap();
        let mut q = state.actuators().to_vec();
        let mut tracker = Tracker::new(5, 2, (0.0, 0.0));
        let mut out = c.output();
        let mut errors = Vec::new();
        for k in 0..9000 {
            let t = k as f64 * DT;
            // Moves from t = 8 s, once the reach has settled.
            let phase = std::f64::consts::TAU * (t - 8.0).max(0.0) / period;
            let w = std::f64::consts::TAU / period;
            let moving = t >= 8.0;
            let mut p = PositionTarget::new(centre + amplitude * phase.sin());
            if feedforward && moving {
                p.velocity = amplitude * (w * phase.cos());
            }
            let cmd = Command::tip(TipCommand::Position(p));
            state.set_actuators(&robot, &q).unwrap();
            let tip = tracker.tick(k, t, state.chain());
            c.tick(&Input::new(&q, DT, &cmd, &none).at(t).sensors(Sensors { tip, shape: None }), &mut out);
            q.iter_mut().zip(&out.rates).for_each(|(q, r)| *q += r * DT);
            if t >= 9.0 {
                state.set_actuators(&robot, &q).unwrap();
                let goal = centre + amplitude * (std::f64::consts::TAU * (t + DT - 8.0) / period).sin();
                errors.push((true_tip(state.chain()).translation.vector - goal).norm());
            }
        }
        errors.sort_by(f64::total_cmp);
        errors[errors.len() / 2]
    };
    let (with, without) = (track(true), track(false));
    let lag = std::f64::consts::TAU / period * 0.03 / 4.0;
    assert!(with < 2e-3, "fed forward, the median tracking error is {with} m");
    assert!(without > 0.3 * lag && without > 3.0 * with, "a position loop lags: {without} m (v/K = {lag})");
}
