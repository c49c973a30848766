//! Offline runs: a scenario's [`Plan`], the controller and a [`Plant`] (the ideal actuators with the scenario's
//! faults) ticking at the control rate, checked every tick by the physics scene and measured by a [`Probe`],
//! ending in a [`Summary`] of pass/fail criteria and measurements. A [`Cancel`] token stops a run at its next
//! tick (verdict "interrupted", log finished).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use nalgebra::{Isometry3, Vector3};
use wholearm_core::control::{Command, Controller, ControllerError, Input, Output};
use wholearm_core::kinematics::Body;
use wholearm_core::robot::ArmState;
use wholearm_core::world::{CloudId, Obstacle, ObstacleError, ObstacleId, ObstacleSet, PointCloud};
use wholearm_log::{Backpressure, LogSetup};
use wholearm_outcome::{Criterion, Latency, OBJECT_SLIPPED, PhaseSpan, PhaseTimeout, PlanSearch, Summary, TickView};
use wholearm_plan::{CannotDo, Observation, Plan, Step};

use crate::plan::TaskSpec;
use crate::plant::{Drive, Faulty, Plant, ScenePlant};
use crate::probe::{Findings, Probe, Safety, TickFacts, TrueClearance, probe_for};
use crate::scenario::{Expect, PlantKind, Scenario};
use crate::scene::{CompliantConfig, Scene, SceneError};
use crate::sensors::SensorSuite;

pub use crate::probe::SLIP_DROP;

pub use crate::scenario::SCENE_PIECES;

/// Why a run could not be carried out (a run that fails its criteria is not an error).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The controller could not be built.
    #[error(transparent)]
    Controller(#[from] ControllerError),
    /// An obstacle is not valid for the controller.
    #[error(transparent)]
    Obstacle(#[from] ObstacleError),
    /// The physics scene could not be built.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The start state is not physical.
    #[error("start state: {0}")]
    Start(wholearm_core::actuation::ActuationError),
    /// The scenario puts the arm's start inside a solid ([`Scenario::start_clear`]).
    #[error(transparent)]
    StartInside(wholearm_core::file::FileError),
    /// The planner refused the task before the arm moved.
    #[error(transparent)]
    CannotDo(#[from] CannotDo),
    /// The log could not be written.
    #[error(transparent)]
    Log(#[from] wholearm_log::LogError),
    /// A depth sensor's cloud could not be made.
    #[error(transparent)]
    Cloud(#[from] wholearm_core::world::CloudError),
}

impl From<wholearm_core::actuation::ActuationError> for RunError {
    fn from(e: wholearm_core::actuation::ActuationError) -> Self {
        RunError::Start(e)
    }
}

/// A request to stop, shared between whoever may ask (a Ctrl-C handler, a supervisor thread) and the runs and
/// sweeps that check it once per tick. Clones share one flag.
#[derive(Clone, Debug, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// A token nobody has cancelled yet.
    pub fn new() -> Cancel {
        Cancel::default()
    }

    /// Asks every run holding this token (or a clone) to stop at its next tick: they end with the verdict
    /// "interrupted" and their logs are finished.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether a stop was asked for.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// The shared flag itself, for a signal handler that may only store to an atomic (`signal_hook::flag`):
    /// setting it is [`Cancel::cancel`].
    pub fn flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.0)
    }
}

/// Runs a scenario to its end (or until `cancel`).
pub fn run(s: &Scenario, cancel: &Cancel) -> Result<Summary, RunError> {
    run_with(s, cancel, |_| {})
}

/// Runs a scenario and writes its MCAP log to `log` (3-D scene at 50 Hz, controller channels every tick). The log is
/// finished whatever happens: on success with the verdict, on an error or a panic without it.
pub fn run_logged(
    s: &Scenario,
    log: &std::path::Path,
    cancel: &Cancel,
) -> Result<(Summary, wholearm_log::LogStats), RunError> {
    run_logged_with(s, log, cancel, |_| {})
}

/// As [`run_logged`], also calling `observe` every tick (after the log has the tick).
pub fn run_logged_with(
    s: &Scenario,
    log: &std::path::Path,
    cancel: &Cancel,
    observe: impl FnMut(&TickView),
) -> Result<(Summary, wholearm_log::LogStats), RunError> {
    let recorder = wholearm_log::Recorder::start(log_setup(s, log))?;
    let summary = run_recorded(s, &recorder, cancel, observe)?;
    let stats = recorder.finish(Some(&summary))?;
    Ok((summary, stats))
}

/// Runs a scenario into a log the caller started (a file, a live view, or both: `log_setup` and the fields of
/// [`LogSetup`]), calling `observe` every tick after the log has it. The caller finishes the log with the summary
/// (dropping the recorder finishes it without one, as on an error).
pub fn run_recorded(
    s: &Scenario,
    recorder: &wholearm_log::Recorder,
    cancel: &Cancel,
    mut observe: impl FnMut(&TickView),
) -> Result<Summary, RunError> {
    let base = s.base;
    run_with(s, cancel, |v| {
        recorder.record(&wholearm_log::TickRecord::new(v, &base));
        observe(v);
    })
}

/// The log of a scenario run at `path`: its robot, scene and moving obstacles, 3-D channels at about 50 Hz, and
/// the waiting policy (offline runs lose nothing) with a queue of a quarter of a second of run: an offline run goes
/// faster than real time and keeps the queue full, so its length is run that a killed process loses on top of the
/// writer's last second (see `wholearm_log::writer`).
pub fn log_setup(s: &Scenario, path: &std::path::Path) -> LogSetup {
    LogSetup {
        path: Some(path.to_path_buf()),
        scenario: s.name.clone(),
        base: s.base,
        obstacles: s.obstacles.clone(),
        objects: s.objects.clone(),
        moving: s.faults.moving.iter().map(|m| m.obstacle).collect(),
        backpressure: Backpressure::Wait,
        provenance: Some(s.provenance()),
        ..LogSetup::new(s.robot.clone(), 1.0 / s.rate)
    }
}

/// The world of a run, in one place: the controller's obstacles (base frame), the poses of what moves, and the
/// scenario's world faults (obstacles that move, an object that slips), applied to the physics scene the plant
/// owns.
///
/// The controller gets one of two sets: the static obstacles followed by the objects (object `j` has id
/// `obstacles + j`), or the static obstacles alone, for when the plan lets the arm touch the objects. Only this
/// type changes them, so both stay in step. An obstacle with a contact bound (`[[obstacles]] max_contact_force`)
/// is touchable in both; a grasp with one (`[task] max_contact_force`) puts its object into the second set as a
/// touchable obstacle (id `obstacles`) instead of leaving it out.
///
/// The physics check's world (`truth`) holds every obstacle and object where it really is, whether or not the
/// controller is given them (`ignore_obstacles`).
struct World<'s> {
    s: &'s Scenario,
    with_objects: ObstacleSet,
    without_objects: ObstacleSet,
    /// The grasped object the arm may touch while it wraps, and its id in `without_objects`.
    touchable_object: Option<(usize, ObstacleId)>,
    /// The static obstacles followed by the objects, base frame, where they are after the last physics step.
    truth: ObstacleSet,
    base_inv: Isometry3<f64>,
    /// World poses of the moving obstacles (in `faults.moving` order) and of the objects.
    moving: Vec<Isometry3<f64>>,
    objects: Vec<Isometry3<f64>>,
    /// A depth sensor that samples again (`[sensors.depth] rate`): its next frame's cloud, the points' buffer,
    /// the frames made.
    depth: Option<DepthFrames>,
}

/// The frames of a refreshing depth sensor: each samples the true world where it is, prepared into `spare` and
/// swapped into the controller's set (O(1)), as a real sensor's driver would.
struct DepthFrames {
    spare: PointCloud,
    points: Vec<Vector3<f64>>,
    /// Frames made (the first is the scenario's); frame k is due at k · period.
    frames: usize,
    period: f64,
}

/// Rigid pieces per section of the body the probes measure on the ideal plant: the chain sampled at tenths.
const BODY_PIECES: usize = 10;

/// The arm's true shape into `body`: the compliant scene's, or on the ideal plant `state`'s chain (every tick,
/// while the scene may step less often).
fn true_body(scene: &Scene, state: &ArmState, body: &mut Body) {
    if scene.is_compliant() {
        body.clone_from(scene.body());
    } else {
        body.set_from_chain(state.chain(), BODY_PIECES);
    }
}

/// How long a compliant arm may settle under gravity before the run starts, s.
pub const SETTLE_TIME: f64 = 3.0;

/// The physics scene of `s` with its arm at `state` (ideal: kinematic capsules; compliant: the robot's body), as a
/// run builds it.
pub fn scene_for(s: &Scenario, state: &ArmState) -> Result<Scene, SceneError> {
    let moving_ids: Vec<usize> = s.faults.moving.iter().map(|f| f.obstacle).collect();
    let step_dt = (1.0 / s.rate) * s.ticks_per_step as f64;
    match s.plant {
        PlantKind::Ideal => {
            let radii = s.robot.body_radii();
            Scene::new(&s.obstacles, &moving_ids, &s.objects, s.base, state.chain(), &radii, SCENE_PIECES, step_dt)
        }
        PlantKind::Compliant { segments } => {
            let config = CompliantConfig { segments, ..CompliantConfig::default() };
            Scene::compliant(&s.obstacles, &moving_ids, &s.objects, s.base, &s.robot, state, step_dt, &config)
        }
    }
}

impl<'s> World<'s> {
    /// The world of `s`, whose task grasps the object `grasped`, if any.
    fn new(s: &'s Scenario, grasped: Option<usize>) -> Result<World<'s>, RunError> {
        // A depth sensor's cloud shows the objects too: one set ([`World::obstacles`]).
        let mut with_objects = s.obstacle_set(true)?;
        let mut without_objects = if s.depth.is_some() { ObstacleSet::new() } else { s.obstacle_set(false)? };
        let mut touchable_object = None;
        if s.controller_sees_shapes() {
            for (i, bound) in s.obstacle_contact.iter().enumerate().filter(|(_, b)| b.is_some()) {
                with_objects.set_contact(ObstacleId(i), *bound)?;
                without_objects.set_contact(ObstacleId(i), *bound)?;
            }
            if let (Some(j), Some(bound)) = (grasped, s.object_contact) {
                let o = &s.objects[j].body;
                let id = without_objects.add(Obstacle { pose: s.base.inverse() * o.pose, ..o.clone() })?;
                without_objects.set_contact(id, Some(bound))?;
                touchable_object = Some((j, id));
            }
        }
        Ok(World {
            s,
            with_objects,
            without_objects,
            touchable_object,
            truth: s.world_set(true)?,
            base_inv: s.base.inverse(),
            moving: s.faults.moving.iter().map(|f| s.obstacles[f.obstacle].pose).collect(),
            objects: s.objects.iter().map(|o| o.body.pose).collect(),
            depth: match s.depth.as_ref().and_then(|d| Some((d, d.rate?))) {
                Some((d, rate)) => Some(DepthFrames {
                    spare: PointCloud::with_capacity("depth", d.capacity(), d.settings)?,
                    points: Vec::with_capacity(d.capacity()),
                    frames: 1,
                    period: 1.0 / rate,
                }),
                None => None,
            },
        })
    }

    /// A refreshing depth sensor's frame, when one is due at `t`: the true world sampled again (new noise), and
    /// swapped into the controller's set. A frame with more points than the cloud holds keeps the last one.
    fn depth_frame(&mut self, t: f64) {
        let (Some(f), Some(d)) = (self.depth.as_mut(), self.s.depth.as_ref()) else { return };
        if t + 1e-9 < f.frames as f64 * f.period {
            return;
        }
        d.resample(&self.truth, f.frames, &mut f.points);
        f.frames += 1;
        if f.spare.set_points(&f.points).is_ok() {
            let _ = self.with_objects.swap_cloud(CloudId(0), &mut f.spare);
        }
    }

    /// The world's faults at `t`: moving obstacles (the controller is told pose and velocity, as a tracker would)
    /// and the slipping object.
    fn faults(&mut self, scene: &mut Scene, t: f64, dt: f64) -> Result<(), ObstacleError> {
        let s = self.s;
        for (j, f) in s.faults.moving.iter().enumerate() {
            let (offset, velocity) = f.motion(t);
            let start = s.obstacles[f.obstacle].pose;
            self.moving[j] = Isometry3::from_parts((start.translation.vector + offset).into(), start.rotation);
            scene.set_obstacle_pose(f.obstacle, &self.moving[j]);
            let (local, v) = (self.base_inv * self.moving[j], self.base_inv.rotation * velocity);
            let id = ObstacleId(f.obstacle);
            self.truth.set_pose(id, local)?;
            if s.controller_sees_shapes() {
                self.with_objects.set_motion(id, local, v)?;
                self.without_objects.set_motion(id, local, v)?;
            }
        }
        if let Some(slip) = &s.faults.slip
            && (t - slip.at).abs() < 0.5 * dt
        {
            scene.set_object_friction(slip.object, slip.friction);
        }
        Ok(())
    }

    /// The controller's obstacles for this tick's plan step, with the objects where they are now (a depth
    /// sensor's cloud shows everything, the objects too).
    fn obstacles(&mut self, step: &Step) -> &ObstacleSet {
        if self.s.depth.is_some() {
            return &self.with_objects;
        }
        if self.s.controller_sees_shapes() {
            for (j, pose) in self.objects.iter().enumerate() {
                let _ = self.with_objects.set_pose(ObstacleId(self.s.obstacles.len() + j), self.base_inv * pose);
            }
            if let Some((j, id)) = self.touchable_object {
                let _ = self.without_objects.set_pose(id, self.base_inv * self.objects[j]);
            }
        }
        if step.objects_are_obstacles { &self.with_objects } else { &self.without_objects }
    }

    /// The objects' poses after the plant's physics step.
    fn track_objects(&mut self, scene: &Scene) {
        let n = self.s.obstacles.len();
        for (j, pose) in self.objects.iter_mut().enumerate() {
            *pose = scene.object_pose(j);
            // A pose the physics made non-finite stays where it was last (the penetration check reports the run).
            let _ = self.truth.set_pose(ObstacleId(n + j), self.base_inv * *pose);
        }
    }

    /// Whether entry `i` of `truth` is one the arm must keep clear of at this plan step: a static obstacle without
    /// a contact bound, or an object while the plan keeps the objects obstacles (not one being wrapped).
    fn keeps_clear(&self, step: &Step) -> impl Fn(usize) -> bool + use<'s> {
        let (s, objects) = (self.s, step.objects_are_obstacles);
        move |i| s.obstacle_contact.get(i).map_or(objects, Option::is_none)
    }

    /// The name of entry `i` of `truth`.
    fn name(&self, i: usize) -> &str {
        &self.truth.entries()[i].obstacle().name
    }
}

/// Runs a scenario, calling `observe` at the end of every tick.
pub fn run_with(s: &Scenario, cancel: &Cancel, mut observe: impl FnMut(&TickView)) -> Result<Summary, RunError> {
    let wall = Instant::now();
    let ticks = (s.duration * s.rate).round() as usize;
    let mut harness = Harness::new(s, ticks)?;
    for k in 0..ticks {
        if cancel.is_cancelled() {
            break;
        }
        harness.tick(k, &mut observe)?;
    }
    // The loop ends early only when cancelled.
    let interrupted = harness.ticks_run < ticks;
    Ok(harness.finish(interrupted, wall))
}

/// The parts of a run (the plan, the controller, the plant, the world, the probes) and what it has recorded.
struct Harness<'s> {
    s: &'s Scenario,
    dt: f64,
    plan: Box<dyn Plan>,
    probe: Box<dyn Probe>,
    /// Grasp: the object whose tracked pose the plan gets.
    grasped: Option<usize>,
    controller: Controller,
    out: Output,
    command: Command,
    /// The actuator state the plant's true actuator values make and the constant-curvature shape they command
    /// (base frame): the controller's model of the arm.
    state: ArmState,
    /// The arm's true shape (base frame): `state`'s on the ideal plant, the physics' on a compliant one.
    body: Body,
    world: World<'s>,
    plant: Faulty<ScenePlant>,
    /// The sensors on the arm, sampling `body`.
    sensors: SensorSuite,
    safety: Safety,
    /// The physics check's clearance of the true body.
    clearance: TrueClearance,
    phases: Vec<PhaseSpan>,
    timeouts: Vec<PhaseTimeout>,
    tick_times: Vec<f64>,
    physics_times: Vec<f64>,
    ticks_run: usize,
}

impl<'s> Harness<'s> {
    fn new(s: &'s Scenario, ticks: usize) -> Result<Harness<'s>, RunError> {
        let robot = &s.robot;
        let dt = 1.0 / s.rate;
        let task = TaskSpec::of(s);
        let controller = Controller::new(robot.clone(), s.controller.clone())?;
        let mut state = ArmState::new(robot)?;
        state.set_actuators(robot, &s.start)?;
        s.start_clear().map_err(RunError::StartInside)?;
        let scene = scene_for(s, &state)?;
        let plant = ScenePlant::new(robot, &s.start, scene, s.ticks_per_step, SETTLE_TIME)?;
        let mut body = Body::default();
        true_body(plant.scene(), &state, &mut body);
        let grasped = match task {
            TaskSpec::Grasp(_, object, _, _) => Some(object),
            _ => None,
        };
        let plan = task.plan(s)?;
        let probe = probe_for(s, &task, plan.wrapping());
        Ok(Harness {
            s,
            dt,
            plan,
            probe,
            grasped,
            out: controller.output(),
            controller,
            command: Command::default(),
            world: World::new(s, grasped)?,
            state,
            body,
            plant: Faulty::new(plant, &s.faults, dt),
            sensors: SensorSuite::new(&s.sensors, robot.section_count()),
            safety: Safety::new(robot, &s.start),
            clearance: TrueClearance::new(robot, s.controller.collision.influence_distance),
            phases: Vec::new(),
            timeouts: Vec::new(),
            tick_times: Vec::with_capacity(ticks),
            physics_times: Vec::with_capacity(ticks),
            ticks_run: 0,
        })
    }

    /// Tick `k`: the world's faults, the plan, the controller on the plant's readings, the plant, the physics
    /// check, the probes; then `observe`.
    fn tick(&mut self, k: usize, observe: &mut impl FnMut(&TickView)) -> Result<(), RunError> {
        let (s, dt, robot) = (self.s, self.dt, &self.s.robot);
        self.ticks_run = k + 1;
        let t = k as f64 * dt;
        self.world.faults(self.plant.inner_mut().scene_mut(), t, dt)?;
        self.world.depth_frame(t);
        let object = self.grasped.map(|o| self.world.objects[o]);
        let step = self.plan.update(
            &Observation { t, state: &self.state, object, estimate: Some(self.controller.estimate()) },
            &mut self.command,
        );
        match self.phases.last_mut() {
            Some(p) if p.name == step.phase.name() => p.end = t + dt,
            _ => self.phases.push(PhaseSpan { name: step.phase.name(), start: t, end: t + dt }),
        }
        let timed_out = step.timed_out.map(|x| PhaseTimeout {
            phase: x.phase.name(),
            t,
            after: x.after,
            quantity: x.quantity,
            unit: x.unit,
            value: x.value,
            tolerance: x.tolerance,
            decision: x.decision.name(),
        });
        self.timeouts.extend(timed_out);
        let obstacles = self.world.obstacles(&step);
        let readings = self.plant.readings();
        let delivered = readings.delivered;
        // The sensors sample the true body as it is when the actuators are read.
        self.sensors.update(readings.t, &self.body);
        let sensors = self.sensors.latest();
        if delivered {
            let input = Input::new(&readings.actuators, dt, &self.command, obstacles)
                .elapsed(readings.elapsed)
                .at(readings.t)
                .sensors(sensors);
            let status = self.controller.tick(&input, &mut self.out);
            self.tick_times.push(self.out.diagnostics.tick_time);
            self.safety.ticked(robot, t, &readings.actuators, dt, status, &self.out);
        } else {
            self.safety.dropped();
        }
        self.plant.step(&Drive::new(delivered.then_some(&self.out.rates[..]), dt));
        self.safety.plant(robot, self.plant.actuators());
        // A plant state with no physical shape keeps the last one (the controller reports it next tick).
        let _ = self.state.set_actuators(robot, self.plant.actuators());
        let plant = self.plant.inner();
        if let Some(time) = plant.physics_time() {
            self.physics_times.push(time);
        }
        let scene = plant.scene();
        self.world.track_objects(scene);
        true_body(scene, &self.state, &mut self.body);
        self.clearance.observe(t + dt, &self.body, &self.world.truth, self.world.keeps_clear(&step));
        let report = *plant.report();
        self.safety.physics(t + dt, &report, scene.contact_forces());
        let (state, body, objects, moving) = (&self.state, &self.body, &self.world.objects, &self.world.moving);
        let contact = scene.contact_forces();
        let facts = TickFacts { t: t + dt, dt, phase: step.phase, body, base: &s.base, objects, contact };
        let slipped = self.probe.observe(&facts);
        if slipped {
            self.safety.tally(OBJECT_SLIPPED, t);
        }
        observe(&TickView {
            t: t + dt,
            phase: step.phase.name(),
            output: &self.out,
            state,
            body,
            contact,
            objects,
            command: &self.command,
            penetration: report.penetration,
            moving,
            object_slipped: slipped,
            timed_out,
            dropped: !delivered,
            sensors,
        });
        if delivered {
            self.sensors.record(&self.out.diagnostics.sensing);
        }
        Ok(())
    }

    /// The run's summary: criteria, figures and verdict.
    fn finish(mut self, interrupted: bool, wall: Instant) -> Summary {
        let s = self.s;
        let mut findings = Findings::default();
        self.safety.criteria(&s.criteria, &s.faults, &s.obstacles, &mut findings.criteria);
        self.safety.contact_bound_criterion(s, self.grasped, &mut findings.criteria);
        let clearance = &self.clearance;
        let clearance_of = clearance.obstacle.map(|i| self.world.name(i).to_string());
        if let Some(limit) = s.criteria.min_true_clearance {
            let mut criterion = Criterion::at_least("min_true_clearance", "safety", clearance.min, limit);
            if let Some(name) = &clearance_of {
                criterion = criterion.with_detail(format!("'{name}' at t = {:.3} s", clearance.t));
            }
            findings.criteria.push(criterion);
        }
        self.probe.finish(&self.body, &s.base, &self.safety, &mut findings);
        if let Some(abort) = self.timeouts.iter().find(|x| x.aborted()) {
            findings.criteria.push(Criterion::at_most("aborted", "goal", 1.0, 0.0).with_detail(abort.to_string()));
        }
        let criteria = findings.criteria;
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
        let sim_time = self.ticks_run as f64 * self.dt;
        let bounded = self.safety.bounded_contact(s, self.grasped);
        let (true_clearance, true_clearance_at) = (self.clearance.min, self.clearance.t);
        let safety = self.safety;
        let pushed = safety.pushed_hardest(|_| true);
        let segment = safety.segment_force;
        Summary {
            scenario: s.name.clone(),
            file: s.path.display().to_string(),
            robot: s.robot.name.clone(),
            task: s.task.kind(),
            plant: s.plant.name(),
            expect: if s.expect == Expect::Pass { "pass" } else { "fail" },
            outcome: if all { "pass" } else { "fail" },
            verdict,
            unexpected,
            criteria,
            plan_note: self.plan.note(),
            plan_search: self.plan.search().map(|r| PlanSearch {
                iterations: r.iterations,
                violation: r.violation,
                time: r.time,
            }),
            min_clearance: safety.min_clearance.is_finite().then_some(safety.min_clearance),
            min_true_clearance: true_clearance.is_finite().then_some(true_clearance),
            min_true_clearance_at: true_clearance.is_finite().then_some(true_clearance_at),
            min_true_clearance_of: clearance_of,
            max_penetration: safety.max_penetration,
            penetrated: safety.penetrated.map(|i| s.obstacles[i].name.clone()),
            final_tip_error: findings.final_tip_error,
            tracking_error: findings.tracking_error,
            max_depth: findings.max_depth,
            object_rise: findings.object_rise,
            held_for: findings.held_for,
            push: findings.push,
            place_error: findings.place_error,
            released: findings.released,
            limit_violations: safety.violations,
            non_finite: safety.non_finite,
            statuses: safety.statuses,
            faults: safety.faults,
            injected: self.plant.injected(),
            max_travel_excursion: safety.max_excursion,
            phases: self.phases,
            timeouts: self.timeouts,
            ticks: self.ticks_run,
            sim_time,
            wall_time,
            speedup: sim_time / wall_time,
            tick_us: Latency::of(&mut self.tick_times),
            physics_us: Latency::of(&mut self.physics_times),
            max_contact_force: pushed.map(|p| p.force),
            pushed_hardest: pushed.and_then(|p| p.index).and_then(|i| s.obstacles.get(i)).map(|o| o.name.clone()),
            pushed_hardest_at: pushed.map(|p| p.t),
            max_object_force: safety.object_force.force,
            max_segment_force: segment.force,
            hardest_segment: segment.index,
            max_bounded_contact_force: bounded.as_ref().map(|b| b.force),
            contact_force_bound: bounded.as_ref().map(|b| b.bound),
            max_predicted_contact_force: bounded.as_ref().map(|_| safety.predicted_contact_force),
            sensors: self.sensors.summary(),
            provenance: s.provenance(),
        }
    }
}
