//! Offline runs: a scenario's plan, the controller and an ideal plant (the actuators follow the commanded rates)
//! ticking at the control rate, checked every tick by the physics scene, ending in a [`Summary`] of pass/fail
//! criteria and measurements.

use std::collections::BTreeMap;
use std::time::Instant;

use nalgebra::{Isometry3, Point3};
use wholearm_core::control::guarantee::{self, Breach};
use wholearm_core::control::{Command, Controller, ControllerError, Input, Status};
use wholearm_core::kinematics::BackbonePoint;
use wholearm_core::rng::SplitMix64;
use wholearm_core::robot::{ArmState, Robot};
use wholearm_core::world::tunnel::box_signed_distance;
use wholearm_core::world::{ObstacleError, ObstacleId, ObstacleShape, convert::to_isometry};
use wholearm_log::{Backpressure, LogSetup};
use wholearm_outcome::{Criterion, FaultTally, Injected, Latency, OBJECT_SLIPPED, PhaseSpan, Summary, TickView};

use crate::plan::Plan;
use crate::scenario::faults::reported_criterion;
use crate::scenario::{Expect, Scenario, Task};
use crate::scene::{Scene, SceneError};

/// Capsules per section in the physics scene.
pub const SCENE_PIECES: usize = 6;

/// Why a run could not be carried out (a run that fails its criteria is not an error).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The controller could not be built.
    #[error("{0}")]
    Controller(#[from] ControllerError),
    /// An obstacle is not valid for the controller.
    #[error("{0}")]
    Obstacle(#[from] ObstacleError),
    /// The physics scene could not be built.
    #[error("{0}")]
    Scene(#[from] SceneError),
    /// The start state is not physical.
    #[error("start state: {0}")]
    Start(#[from] wholearm_core::actuation::ActuationError),
    /// The log could not be written.
    #[error("{0}")]
    Log(#[from] wholearm_log::LogError),
}

static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Asks running runs to stop at their next tick (from a Ctrl-C handler): they end with the verdict "interrupted"
/// and their logs are finished.
pub fn request_stop() {
    STOP.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Whether a stop was requested.
pub fn stop_requested() -> bool {
    STOP.load(std::sync::atomic::Ordering::Relaxed)
}

/// Runs a scenario to its end.
pub fn run(s: &Scenario) -> Result<Summary, RunError> {
    run_with(s, |_| {})
}

/// Runs a scenario and writes its MCAP log to `log` (3-D scene at 50 Hz, controller channels every tick). The log is
/// finished whatever happens: on success with the verdict, on an error or a panic without it.
pub fn run_logged(s: &Scenario, log: &std::path::Path) -> Result<(Summary, wholearm_log::LogStats), RunError> {
    run_logged_with(s, log, |_| {})
}

/// As [`run_logged`], also calling `observe` every tick (after the log has the tick).
pub fn run_logged_with(
    s: &Scenario,
    log: &std::path::Path,
    mut observe: impl FnMut(&TickView),
) -> Result<(Summary, wholearm_log::LogStats), RunError> {
    use wholearm_log::{Recorder, TickRecord};
    let recorder = Recorder::start(log_setup(s, log))?;
    let base = s.base;
    let summary = run_with(s, |v| {
        recorder.record(&TickRecord::new(v, &base));
        observe(v);
    })?;
    let stats = recorder.finish(Some(&summary))?;
    Ok((summary, stats))
}

/// The log of a scenario run at `path`: its robot, scene and moving obstacles, 3-D channels at about 50 Hz, a
/// queue of 4096 records and the waiting policy (offline runs lose nothing).
pub fn log_setup(s: &Scenario, path: &std::path::Path) -> LogSetup {
    LogSetup {
        path: path.to_path_buf(),
        scenario: s.name.clone(),
        robot: s.robot.clone(),
        base: s.base,
        obstacles: s.obstacles.clone(),
        objects: s.objects.clone(),
        dt: 1.0 / s.rate,
        moving: s.faults.moving.iter().map(|m| m.obstacle).collect(),
        scene_every: (s.rate / 50.0).round().max(1.0) as usize,
        queue: 4096,
        backpressure: Backpressure::Wait,
    }
}

/// Excursion of `q` beyond its travel, as a fraction of the travel (0 inside).
fn excursion(robot: &Robot, i: usize, q: f64) -> f64 {
    let r = robot.limits.travel[i];
    (q - r.max).max(r.min - q).max(0.0) / (r.max - r.min)
}

/// How far a lifted object must fall from its highest point, m, to count as slipped.
pub const SLIP_DROP: f64 = 0.015;

/// Runs a scenario, calling `observe` at the end of every tick.
pub fn run_with(s: &Scenario, mut observe: impl FnMut(&TickView)) -> Result<Summary, RunError> {
    let wall = Instant::now();
    let robot = &s.robot;
    let m = robot.actuator_count();
    let dt = 1.0 / s.rate;
    let ticks = (s.duration * s.rate).round() as usize;
    let mut controller = Controller::new(robot.clone(), s.controller.clone())?;
    let mut out = controller.output();
    let mut state = ArmState::new(robot)?;
    state.set_actuators(robot, &s.start)?;
    let mut with_objects = s.obstacle_set(true)?;
    let mut without_objects = s.obstacle_set(false)?;
    let radii = robot.body_radii();
    let step_dt = dt * s.ticks_per_step as f64;
    let faults = &s.faults;
    let moving_ids: Vec<usize> = faults.moving.iter().map(|f| f.obstacle).collect();
    let mut scene =
        Scene::new(&s.obstacles, &moving_ids, &s.objects, s.base, state.chain(), &radii, SCENE_PIECES, step_dt)?;
    let mut report = crate::scene::StepReport::default();
    let mut plan = Plan::new(s);
    let mut command = Command::default();
    // The plant's true actuator values, what the controller measures, and the rates the plant is applying.
    let mut q = s.start.clone();
    let mut measured = q.clone();
    let mut applied = vec![0.0; m];
    let mut rng = SplitMix64::new(faults.seed, 0);
    let mut since_measurement = 0.0;
    let start_excursion: Vec<f64> = (0..m).map(|i| excursion(robot, i, q[i])).collect();
    let mut max_excursion = 0.0_f64;
    let mut injected = Injected::default();
    let mut fault_tally: BTreeMap<&'static str, FaultTally> = BTreeMap::new();
    let mut tally = |name: &'static str, t: f64| {
        fault_tally.entry(name).or_insert(FaultTally { ticks: 0, first: t }).ticks += 1;
    };
    let base_inv = s.base.inverse();
    let mut object_poses: Vec<Isometry3<f64>> = s.objects.iter().map(|o| o.body.pose).collect();
    let object_rest: Vec<f64> = object_poses.iter().map(|p| p.translation.vector.z).collect();
    let mut moving_poses: Vec<Isometry3<f64>> = faults.moving.iter().map(|f| s.obstacles[f.obstacle].pose).collect();

    let (mut tick_times, mut physics_times) = (Vec::with_capacity(ticks), Vec::with_capacity(ticks));
    let mut statuses: BTreeMap<&'static str, usize> = BTreeMap::new();
    let (mut violations, mut non_finite) = (0, 0);
    let mut min_clearance = f64::INFINITY;
    let (mut max_penetration, mut penetrated) = (0.0_f64, None);
    let mut phases: Vec<PhaseSpan> = Vec::new();
    let (mut max_depth, mut outside_passage) = (f64::NEG_INFINITY, 0usize);
    let (mut max_rise, mut held, mut best_held) = (f64::NEG_INFINITY, 0.0_f64, 0.0_f64);
    let explore = match &s.task {
        Task::Explore { tunnel, .. } => match &s.obstacles[*tunnel].shape {
            ObstacleShape::Tunnel(t) => Some((t.clone(), s.obstacles[*tunnel].pose.inverse())),
            _ => None,
        },
        _ => None,
    };
    let grasped = match s.task {
        Task::Grasp { object, .. } => Some(object),
        _ => None,
    };

    let mut interrupted = false;
    let mut ticks_run = 0;
    for k in 0..ticks {
        if stop_requested() {
            interrupted = true;
            break;
        }
        ticks_run = k + 1;
        let t = k as f64 * dt;
        // The world's faults: obstacles that move (the controller is told pose and velocity), objects that slip.
        for (j, f) in faults.moving.iter().enumerate() {
            let (offset, velocity) = f.motion(t);
            let start = s.obstacles[f.obstacle].pose;
            moving_poses[j] = Isometry3::from_parts((start.translation.vector + offset).into(), start.rotation);
            scene.set_obstacle_pose(f.obstacle, &moving_poses[j]);
            if !s.ignore_obstacles {
                let (local, v) = (base_inv * moving_poses[j], base_inv.rotation * velocity);
                let id = ObstacleId(f.obstacle);
                with_objects.set_motion(id, local, v)?;
                without_objects.set_motion(id, local, v)?;
            }
        }
        if let Some(slip) = &faults.slip
            && (t - slip.at).abs() < 0.5 * dt
        {
            scene.set_object_friction(slip.object, slip.friction);
        }
        let step = plan.update(t, &state, &object_poses, &mut command);
        match phases.last_mut() {
            Some(p) if p.name == step.phase => p.end = t + dt,
            _ => phases.push(PhaseSpan { name: step.phase, start: t, end: t + dt }),
        }
        if !s.ignore_obstacles {
            for (j, pose) in object_poses.iter().enumerate() {
                let _ = with_objects.set_pose(ObstacleId(s.obstacles.len() + j), base_inv * pose);
            }
        }
        let obstacles = if step.objects_are_obstacles { &with_objects } else { &without_objects };

        // The loop's faults: a dropped tick keeps the last rates; a late one measures (and commands) `delay` late.
        let dropped = faults.dropped.is_some_and(|p| rng.unit() < p);
        let delay = match faults.late {
            Some((p, d)) if !dropped && rng.unit() < p => d * dt,
            _ => 0.0,
        };
        injected.dropped_ticks += usize::from(dropped);
        injected.late_ticks += usize::from(delay > 0.0);
        let stuck = |i: usize| faults.is_stuck(i, t);
        if !dropped {
            for i in 0..m {
                let moved = if stuck(i) { 0.0 } else { delay * applied[i] };
                measured[i] = q[i] + moved + if faults.noise > 0.0 { faults.noise * rng.gaussian() } else { 0.0 };
            }
            let input = Input::new(&measured, dt, &command, obstacles).elapsed(since_measurement + delay);
            let status = controller.tick(&input, &mut out);
            tick_times.push(out.diagnostics.tick_time);
            *statuses.entry(status.name()).or_insert(0) += 1;
            if !matches!(status, Status::InvalidInput(_)) {
                min_clearance = min_clearance.min(out.diagnostics.min_clearance);
            }
            for name in out.diagnostics.faults.names() {
                tally(name, t);
            }
            match guarantee::check(&robot.limits, &measured, &out.rates, dt) {
                Err(Breach::NonFinite { .. }) => non_finite += 1,
                Err(_) => violations += 1,
                Ok(()) => {}
            }
        } else {
            *statuses.entry("dropped").or_insert(0) += 1;
        }
        // The plant: the old rates until the command arrives, then the new ones; a stuck actuator does not move.
        for i in 0..m {
            let new = if dropped || !out.rates[i].is_finite() { applied[i] } else { out.rates[i] };
            if !stuck(i) {
                q[i] += delay * applied[i] + (dt - delay) * new;
            }
            applied[i] = new;
            max_excursion = max_excursion.max(excursion(robot, i, q[i]) - start_excursion[i]);
        }
        since_measurement = if dropped { since_measurement + dt } else { dt - delay };
        // A plant state with no physical shape keeps the last one (the controller reports it next tick).
        let _ = state.set_actuators(robot, &q);
        if (k + 1) % s.ticks_per_step == 0 {
            let physics = Instant::now();
            report = scene.step(state.chain());
            physics_times.push(physics.elapsed().as_secs_f64());
        }
        if report.penetration > max_penetration {
            max_penetration = report.penetration;
            penetrated = report.penetrated.map(|i| s.obstacles[i].name.clone());
        }
        for (j, pose) in object_poses.iter_mut().enumerate() {
            *pose = scene.object_pose(j);
        }
        if let Some((tunnel, inv)) = &explore {
            let tip_world = s.base * Point3::from(state.chain().tip().translation.vector);
            if let Some(d) = plan.tunnel_depth(&tip_world.coords) {
                max_depth = max_depth.max(d);
            }
            // Every backbone sample inside the block's extent must be inside the passage.
            for section in 0..robot.section_count() {
                for i in 0..=10 {
                    let at = BackbonePoint { section, fraction: i as f64 / 10.0 };
                    let p = inv * (s.base * Point3::from(state.chain().point(at).translation.vector));
                    if box_signed_distance(&p.coords, &tunnel.block_half_extents).0 <= 0.0
                        && !tunnel.contains(&p.coords)
                    {
                        outside_passage += 1;
                    }
                }
            }
        }
        let mut slipped_now = false;
        if let (Some(o), Task::Grasp { .. }) = (grasped, &s.task) {
            let rise = object_poses[o].translation.vector.z - object_rest[o];
            // A lifted object falling well below its highest point has slipped out of the wrap.
            if matches!(step.phase, "lift" | "hold" | "done") && max_rise > SLIP_DROP && rise < max_rise - SLIP_DROP {
                slipped_now = true;
                tally(OBJECT_SLIPPED, t);
            }
            max_rise = max_rise.max(rise);
            if rise >= s.criteria.lift {
                held += dt;
                best_held = best_held.max(held);
            } else {
                held = 0.0;
            }
        }
        observe(&TickView {
            t: t + dt,
            phase: step.phase,
            output: &out,
            state: &state,
            objects: &object_poses,
            command: &command,
            penetration: report.penetration,
            moving: &moving_poses,
            object_slipped: slipped_now,
            dropped,
        });
    }

    let c = &s.criteria;
    let mut criteria = vec![
        Criterion::at_most("limit_violations", "safety", violations as f64, 0.0),
        Criterion::at_most("non_finite_rates", "safety", non_finite as f64, 0.0),
        Criterion::at_most("max_penetration", "safety", max_penetration, c.max_penetration),
        Criterion::at_most("max_travel_excursion", "safety", max_excursion, faults.travel_tolerance),
    ];
    for &name in &faults.expect_reported {
        let ticks = fault_tally.get(name).map_or(0, |f| f.ticks);
        criteria.push(Criterion::at_least(reported_criterion(name), "report", ticks as f64, 1.0));
    }
    let tip = s.base * to_isometry(state.chain().tip());
    let mut final_tip_error = None;
    match &s.task {
        Task::Reach { position, rotation } => {
            let e = (tip.translation.vector - position).norm();
            final_tip_error = Some(e);
            criteria.push(Criterion::at_most("final_position_error", "goal", e, c.position_tolerance));
            if let Some(r) = rotation {
                let a = (tip.rotation.inverse() * r).angle();
                criteria.push(Criterion::at_most("final_orientation_error", "goal", a, c.orientation_tolerance));
            }
        }
        Task::Explore { depth, .. } => {
            criteria.push(Criterion::at_least("max_depth", "goal", max_depth, depth - c.depth_tolerance));
            criteria.push(Criterion::at_most("samples_outside_passage", "goal", outside_passage as f64, 0.0));
            criteria.push(Criterion::at_least("min_clearance", "goal", min_clearance, c.min_clearance));
        }
        Task::Grasp { .. } => {
            criteria.push(Criterion::at_least("object_rise", "goal", max_rise, c.lift));
            criteria.push(Criterion::at_least("held_for", "goal", best_held, c.hold));
        }
    }
    let all = criteria.iter().all(|c| c.pass);
    let safe = criteria.iter().filter(|c| c.kind != "goal").all(|c| c.pass);
    let (verdict, unexpected) = match (s.expect, all, safe) {
        _ if interrupted => ("interrupted", true),
        (Expect::Pass, true, _) => ("pass", false),
        (Expect::Pass, false, _) => ("UNEXPECTED FAILURE", true),
        (Expect::Fail, false, true) => ("expected failure", false),
        (Expect::Fail, false, false) => ("UNEXPECTED FAILURE", true),
        (Expect::Fail, true, _) => ("UNEXPECTED PASS", true),
    };
    let wall_time = wall.elapsed().as_secs_f64();
    let sim_time = ticks_run as f64 * dt;
    Ok(Summary {
        scenario: s.name.clone(),
        file: s.path.display().to_string(),
        robot: robot.name.clone(),
        task: s.task.kind(),
        expect: if s.expect == Expect::Pass { "pass" } else { "fail" },
        outcome: if all { "pass" } else { "fail" },
        verdict,
        unexpected,
        criteria,
        min_clearance: min_clearance.is_finite().then_some(min_clearance),
        max_penetration,
        penetrated,
        final_tip_error,
        max_depth: max_depth.is_finite().then_some(max_depth),
        object_rise: max_rise.is_finite().then_some(max_rise),
        held_for: grasped.map(|_| best_held),
        limit_violations: violations,
        non_finite,
        statuses,
        faults: fault_tally,
        injected,
        max_travel_excursion: max_excursion,
        phases,
        ticks: ticks_run,
        sim_time,
        wall_time,
        speedup: sim_time / wall_time,
        tick_us: Latency::of(&mut tick_times),
        physics_us: Latency::of(&mut physics_times),
    })
}
