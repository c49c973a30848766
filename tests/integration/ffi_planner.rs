//! The planners of the C ABI (`wa_planner_*`), called from Rust exactly as C would call them: a planner built from
//! plain C structs drives a controller tick by tick as the Rust plan of the same task does; a task the robot cannot
//! do is refused before the arm moves with "cannot do: <reason>"; bad pointers, sizes and numbers are codes with a
//! text; an exploration through the ABI goes through its phases to the end.

use std::ffi::{CStr, CString, c_char};
use std::ptr::{null, null_mut};

use nalgebra::Isometry3;
use wholearm::control::{Command, Controller, ControllerConfig, Input};
use wholearm::ffi::*;
use wholearm::plan::{GraspConfig, GraspPlanner, GraspReport, GraspTask, Observation, Plan, Planner};
use wholearm::robot::ArmState;
use wholearm::scenario::Scenario;
use wholearm::scenario_plan::TaskSpec;
use wholearm::world::{Obstacle, ObstacleShape};

const DT: f64 = 0.002;

/// A controller for `robot` with no solver time limit (reproducible ticks).
fn controller(robot: &std::path::Path) -> *mut WaController {
    let path = CString::new(robot.to_str().unwrap()).unwrap();
    let mut config = WaConfig::default();
    assert_eq!(unsafe { wa_config_default(&mut config) }, WA_OK);
    config.solver_time_limit = f64::INFINITY;
    let mut c = null_mut();
    assert_eq!(unsafe { wa_controller_new(WA_ABI_VERSION, path.as_ptr(), &config, &mut c) }, WA_OK);
    c
}

fn wa_pose(p: &Isometry3<f64>) -> WaPose {
    let (t, r) = (p.translation.vector, p.rotation);
    WaPose { position: [t.x, t.y, t.z], quaternion: [r.i, r.j, r.k, r.w] }
}

fn creation_error() -> String {
    let mut buf = [0 as c_char; 512];
    unsafe { wa_last_error(null(), buf.as_mut_ptr(), buf.len()) };
    unsafe { CStr::from_ptr(buf.as_ptr()) }.to_string_lossy().into_owned()
}

fn planner_error(p: *const WaPlanner) -> String {
    let mut buf = [0 as c_char; 256];
    unsafe { wa_planner_last_error(p, buf.as_mut_ptr(), buf.len()) };
    unsafe { CStr::from_ptr(buf.as_ptr()) }.to_string_lossy().into_owned()
}

/// A WaObstacle of `o`'s shape at `pose`.
fn wa_obstacle(o: &Obstacle, pose: &Isometry3<f64>) -> WaObstacle {
    let (kind, dims) = match o.shape {
        ObstacleShape::Sphere { radius } => (WA_SPHERE, [radius, 0.0, 0.0]),
        ObstacleShape::Box { half_extents } => (WA_BOX, half_extents.into()),
        ObstacleShape::Cylinder { radius, half_length } => (WA_CYLINDER, [radius, half_length, 0.0]),
        ObstacleShape::Capsule { radius, half_length } => (WA_CAPSULE, [radius, half_length, 0.0]),
        _ => panic!("{} is no primitive", o.name),
    };
    WaObstacle { size: std::mem::size_of::<WaObstacle>() as u32, kind, dims, pose: wa_pose(pose) }
}

/// The scenario's grasp as a C task: the object with its mass and friction, the place target, and the start as
/// the scenario's actuator values (`s.start`, which the task points at).
fn grasp_task(s: &Scenario) -> WaGraspTask {
    let TaskSpec::Grasp(task, _, _, sag) = TaskSpec::of(s) else { panic!("{} is not a grasp", s.name) };
    WaGraspTask {
        size: std::mem::size_of::<WaGraspTask>() as u32,
        base: wa_pose(&task.base),
        object: wa_obstacle(&task.object.body, &task.object.body.pose),
        sections: task.sections.unwrap_or(0) as u32,
        squeeze: task.squeeze,
        lift: task.lift,
        hold: task.hold,
        max_speed: s.max_speed,
        mass: task.object.mass,
        friction: task.object.friction,
        use_place: u32::from(task.place.is_some()),
        place: task.place.map_or([0.0; 3], Into::into),
        start: s.start.as_ptr(),
        start_count: s.start.len(),
        sag: u32::from(sag),
    }
}

/// Gives the C controller `c` the scenario's obstacles (and, if `with_objects`, its objects), base frame, as a
/// caller does with `wa_set_obstacles`.
fn set_obstacles(c: *mut WaController, s: &Scenario, with_objects: bool) {
    let set = s.obstacle_set(with_objects).unwrap();
    let list: Vec<WaObstacle> = set.entries().iter().map(|e| wa_obstacle(e.obstacle(), &e.obstacle().pose)).collect();
    assert_eq!(unsafe { wa_set_obstacles(c, list.as_ptr(), list.len()) }, WA_OK);
}

/// The scenario's obstacles as the C planner sees them: given to the controller in the base frame
/// ([`set_obstacles`]), and taken back to the world frame with the task's base.
fn controller_obstacles(s: &Scenario) -> Vec<Obstacle> {
    let set = s.obstacle_set(false).unwrap();
    set.entries().iter().map(|e| Obstacle { pose: s.base * e.obstacle().pose, ..e.obstacle().clone() }).collect()
}

/// The Rust plan of a grasp task on the scenario's robot, with its speed and whether it plans for the sag.
fn rust_plan(s: &Scenario, task: &GraspTask) -> wholearm::plan::GraspPlan {
    let TaskSpec::Grasp(_, _, _, sag) = TaskSpec::of(s) else { panic!("{} is not a grasp", s.name) };
    let config = GraspConfig { max_speed: s.max_speed, sag, ..GraspConfig::default() };
    GraspPlanner { config }.plan(task, &s.robot).unwrap()
}

/// The C planner's report.
fn c_report(p: *mut WaPlanner) -> WaGraspReport {
    let mut r = WaGraspReport { size: std::mem::size_of::<WaGraspReport>() as u32, ..WaGraspReport::default() };
    assert_eq!(unsafe { wa_planner_grasp_report(p, &mut r) }, WA_OK, "{}", planner_error(p));
    r
}

/// Asserts that a C report carries the Rust report's values (the planner's time apart: each plan times itself).
fn assert_same_report(c: &WaGraspReport, r: &GraspReport, what: &str) {
    assert_eq!(
        (c.wrapping_first as usize, c.wrapping_last as usize + 1, c.iterations as usize, c.retracted == 1),
        (r.wrapping.start, r.wrapping.end, r.iterations, r.retracted),
        "{what}"
    );
    let values = [
        ("along", c.along, r.along),
        ("enclosure", c.enclosure, r.enclosure),
        ("surface_error", c.surface_error, r.surface_error),
        ("constraint_residual", c.constraint_residual, r.violation),
        ("keyframe_error", c.keyframe_error, r.keyframe_error),
        ("keyframe_residual", c.keyframe_residual, r.keyframe_violation),
        ("load", c.load, r.load.unwrap_or(0.0)),
    ];
    for (name, a, b) in values {
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{what}: {name}: C {a} vs Rust {b}");
    }
    assert_eq!(c.has_load == 1, r.load.is_some(), "{what}");
    assert!(c.planner_time > 0.0 && c.planner_time.is_finite(), "{what}: {}", c.planner_time);
}

/// Tick by tick on the same measurements (the ideal plant, no physics: the object stays where it was), the C
/// planner and controller of the scenario's whole grasp task give the rates and phases of the Rust plan and
/// controller of the same task, for `ticks` ticks or until done; both controllers hold the scenario's obstacles,
/// and the C planner sees them through its controller. Returns the phases in order.
fn same_rates_as_rust(scenario: &str, ticks: usize) -> Vec<u32> {
    let s = Scenario::from_file(scenario).unwrap();
    let c = controller(&s.robot_path);
    set_obstacles(c, &s, false);
    let mut p = null_mut();
    assert_eq!(unsafe { wa_planner_grasp(c, &grasp_task(&s), &mut p) }, WA_OK, "{}", creation_error());

    let TaskSpec::Grasp(mut task, object, _, _) = TaskSpec::of(&s) else { unreachable!() };
    assert!(!task.obstacles.is_empty() && task.start.is_some() && task.object.mass > 0.0, "{scenario}");
    // The C planner's obstacles are the controller's (base frame) taken back to the world frame: the scenario's,
    // to the last bits of their poses (on which the SQP's iteration count can turn).
    task.obstacles = controller_obstacles(&s);
    let mut plan = rust_plan(&s, &task);
    assert_same_report(&c_report(p), plan.report(), scenario);
    let mut config = ControllerConfig::default();
    config.solver.time_limit = f64::INFINITY;
    let mut rust = Controller::new(s.robot.clone(), config).unwrap();
    let mut out = rust.output();
    let (mut command, obstacles) = (Command::default(), s.obstacle_set(false).unwrap());
    let mut state = ArmState::new(&s.robot).unwrap();
    let mut q = s.start.clone();
    let mut rates = vec![0.0; q.len()];
    let object_pose = wa_pose(&s.objects[object].body.pose);
    let mut phases = Vec::new();
    for k in 0..ticks {
        let t = k as f64 * DT;
        state.set_actuators(&s.robot, &q).unwrap();
        let step = plan.update(
            &Observation {
                t,
                state: &state,
                object: Some(s.objects[object].body.pose),
                estimate: Some(rust.estimate()),
            },
            &mut command,
        );
        rust.tick(&Input::new(&q, DT, &command, &obstacles).elapsed(DT), &mut out);

        let mut c_step = WaPlanStep::default();
        let code = unsafe { wa_planner_update(p, c, t, q.as_ptr(), q.len(), &object_pose, &mut c_step) };
        assert_eq!(code, WA_OK, "{}", planner_error(p));
        let mut d = WaDiagnostics::default();
        let code = unsafe {
            wa_tick(c, q.as_ptr(), q.len(), 0.0, DT, DT, std::ptr::null(), rates.as_mut_ptr(), rates.len(), &mut d)
        };
        assert!(code >= 0, "tick {k}: code {code}");
        assert_eq!(c_step.phase, step.phase as u32, "tick {k}");
        assert_eq!(c_step.objects_are_obstacles, u32::from(step.objects_are_obstacles));
        assert_eq!(unsafe { wa_planner_phase(p) }, step.phase as i32);
        for (a, b) in rates.iter().zip(&out.rates) {
            assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "tick {k}: C {rates:?} vs Rust {:?}", out.rates);
        }
        if phases.last() != Some(&c_step.phase) {
            phases.push(c_step.phase);
        }
        if c_step.done == 1 {
            break;
        }
        for (qi, r) in q.iter_mut().zip(&out.rates) {
            *qi += r * DT;
        }
    }
    unsafe { wa_planner_free(p) };
    unsafe { wa_controller_free(c) };
    phases
}

/// Tick by tick on the same measurements, the C planner and controller give the rates and phases of the Rust
/// plan and controller of the same grasp (the table, the can's mass and friction, the scenario's start).
#[test]
fn a_grasp_planned_through_the_c_abi_drives_the_controller_as_the_rust_plan_does() {
    let phases = same_rates_as_rust("scenarios/grasp-cylinder.toml", 4500);
    // Without physics the object never rises, but the plan goes from the approach into the wrap and beyond.
    assert_eq!(&phases[..2], &[WA_PHASE_APPROACH, WA_PHASE_WRAP], "{phases:?}");
}

/// A grasp planned for an arm that sags (`WaGraspTask::sag`, the compliant scenario's default) through the C
/// planner drives the controller as the Rust plan for the sag does, and differs from the stiff arm's plan; a `sag`
/// other than 0 or 1 is refused.
#[test]
fn a_grasp_planned_for_the_sag_through_the_c_abi_drives_the_controller_as_the_rust_plan_does() {
    let phases = same_rates_as_rust("scenarios/grasp-cylinder-compliant.toml", 4000);
    assert_eq!(phases[0], WA_PHASE_APPROACH, "{phases:?}");
    let s = Scenario::from_file("scenarios/grasp-cylinder-compliant.toml").unwrap();
    let c = controller(&s.robot_path);
    set_obstacles(c, &s, false);
    let mut reports = Vec::new();
    for sag in [0, 1] {
        let mut p = null_mut();
        let task = WaGraspTask { sag, ..grasp_task(&s) };
        assert_eq!(unsafe { wa_planner_grasp(c, &task, &mut p) }, WA_OK, "{}", creation_error());
        reports.push(c_report(p));
        unsafe { wa_planner_free(p) };
    }
    assert_ne!(reports[0].keyframe_error, reports[1].keyframe_error, "the sag changes the plan");
    let mut p = null_mut();
    let code = unsafe { wa_planner_grasp(c, &WaGraspTask { sag: 2, ..grasp_task(&s) }, &mut p) };
    assert_eq!(code, WA_ERR_INVALID);
    assert!(creation_error().contains("WaGraspTask.sag = 2"), "{}", creation_error());
    unsafe { wa_controller_free(c) };
}

/// A placing grasp (the table, the can's mass and friction, the scenario's start, a place target) through the C
/// planner goes through every phase to the end with the Rust plan's rates.
#[test]
fn a_placing_grasp_through_the_c_abi_drives_the_controller_as_the_rust_plan_does_to_the_end() {
    let phases = same_rates_as_rust("scenarios/grasp-place-octarm4.toml", 25_000);
    let expected = [
        WA_PHASE_APPROACH,
        WA_PHASE_WRAP,
        WA_PHASE_SETTLE,
        WA_PHASE_LIFT,
        WA_PHASE_HOLD,
        WA_PHASE_PLACE,
        WA_PHASE_RELEASE,
        WA_PHASE_DONE,
    ];
    assert_eq!(phases, expected);
}

/// Asserts that the scenario's grasp, changed by `change`, is refused on `c` with `code`, writes no handle, and
/// leaves a creation error that contains `text`.
fn refused_grasp(c: *mut WaController, s: &Scenario, change: impl FnOnce(&mut WaGraspTask), code: i32, text: &str) {
    let mut task = grasp_task(s);
    change(&mut task);
    let mut p = null_mut();
    assert_eq!(unsafe { wa_planner_grasp(c, &task, &mut p) }, code, "{text}");
    assert!(p.is_null(), "{text}");
    let e = creation_error();
    assert!(e.contains(text), "{e}");
}

/// Tasks the robot cannot do are refused at creation with the reason; a refused creation writes no handle.
#[test]
fn impossible_tasks_are_refused_with_cannot_do_and_the_reason() {
    let s = Scenario::from_file("scenarios/grasp-cylinder.toml").unwrap();
    let c = controller(&s.robot_path);
    let mut p = null_mut();

    // A reach beyond the arm's total length.
    let far = WaReachTask {
        size: std::mem::size_of::<WaReachTask>() as u32,
        base: wa_pose(&Isometry3::identity()),
        target: WaPose { position: [0.0, 0.0, 3.0], quaternion: [0.0, 0.0, 0.0, 1.0] },
        use_orientation: 0,
        max_speed: 0.05,
    };
    assert_eq!(unsafe { wa_planner_reach(c, &far, &mut p) }, WA_ERR_CANNOT_DO);
    assert!(p.is_null());
    let e = creation_error();
    assert!(e.starts_with("cannot do: the target is 3.0000 m from the base, beyond the arm's total length"), "{e}");

    // Every section wrapping: none left to lift.
    let all = s.robot.section_count() as u32;
    refused_grasp(c, &s, |t| t.sections = all, WA_ERR_CANNOT_DO, "one must stay to lift");

    // An object too small for the sections' curvature, and one too large to go half way round.
    refused_grasp(c, &s, |t| t.object.dims[0] = 0.001, WA_ERR_CANNOT_DO, "too small to wrap");
    refused_grasp(c, &s, |t| t.object.dims[0] = 1.0, WA_ERR_CANNOT_DO, "too large to wrap");

    // An exploration deeper than the tunnel.
    let centreline = [0.0, 0.0, -0.15, 0.0, 0.0, 0.15];
    let deep = WaExploreTask {
        size: std::mem::size_of::<WaExploreTask>() as u32,
        base: wa_pose(&Isometry3::identity()),
        tunnel_pose: wa_pose(&Isometry3::translation(0.0, 0.0, 1.2)),
        centreline: centreline.as_ptr(),
        centreline_points: 2,
        radius: 0.055,
        block_half_extents: [0.2, 0.2, 0.08],
        depth: 0.5,
        speed: 0.02,
        standoff: 0.03,
        max_speed: 0.05,
        ..WaExploreTask::default()
    };
    assert_eq!(unsafe { wa_planner_explore(c, &deep, &mut p) }, WA_ERR_CANNOT_DO);
    assert!(creation_error().contains("beyond the end of tunnel"), "{}", creation_error());
    assert!(p.is_null());
    unsafe { wa_controller_free(c) };
}

/// Null pointers, wrong counts, bad numbers and a controller of another robot are codes with a text.
#[test]
fn bad_arguments_are_codes_with_text() {
    let s = Scenario::from_file("scenarios/grasp-cylinder.toml").unwrap();
    let c = controller(&s.robot_path);
    let mut p = null_mut();
    let task = grasp_task(&s);
    assert_eq!(unsafe { wa_planner_grasp(null_mut(), &task, &mut p) }, WA_ERR_NULL);
    assert_eq!(unsafe { wa_planner_grasp(c, null(), &mut p) }, WA_ERR_NULL);
    assert_eq!(unsafe { wa_planner_grasp(c, &task, null_mut()) }, WA_ERR_NULL);
    refused_grasp(c, &s, |t| t.object.kind = 9, WA_ERR_INVALID, "kind 9");
    refused_grasp(c, &s, |t| t.base.quaternion = [0.0; 4], WA_ERR_INVALID, "base: pose not finite");
    // The fields the Rust task has beyond the first layout: mass, friction, place and start.
    refused_grasp(c, &s, |t| t.mass = -1.0, WA_ERR_INVALID, "WaGraspTask.mass = -1: must be 0 or more and finite");
    refused_grasp(c, &s, |t| t.friction = f64::INFINITY, WA_ERR_INVALID, "WaGraspTask.friction = inf");
    refused_grasp(
        c,
        &s,
        |t| (t.use_place, t.place) = (1, [f64::NAN, 0.0, 0.3]),
        WA_ERR_INVALID,
        "WaGraspTask.place = [NaN, 0.0, 0.3]",
    );
    refused_grasp(c, &s, |t| t.use_place = 2, WA_ERR_INVALID, "WaGraspTask.use_place = 2: must be 0 or 1");
    let m = s.start.len();
    let text = format!("WaGraspTask.start_count = {}: the robot has {m} actuators", m - 1);
    refused_grasp(c, &s, |t| t.start_count = m - 1, WA_ERR_SIZE, &text);
    let mut bad_start = s.start.clone();
    bad_start[4] = f64::NAN;
    refused_grasp(c, &s, |t| t.start = bad_start.as_ptr(), WA_ERR_INVALID, "WaGraspTask.start: ");
    let mut p_null = null_mut();
    let null_start = WaGraspTask { start: null(), ..grasp_task(&s) };
    assert_eq!(unsafe { wa_planner_grasp(c, &null_start, &mut p_null) }, WA_ERR_NULL);
    assert!(p_null.is_null());
    let one = [0.0; 3];
    let short = WaExploreTask {
        size: std::mem::size_of::<WaExploreTask>() as u32,
        base: task.base,
        tunnel_pose: task.base,
        centreline: one.as_ptr(),
        centreline_points: 1,
        radius: 0.05,
        block_half_extents: [0.1; 3],
        depth: 0.05,
        speed: 0.02,
        standoff: 0.03,
        max_speed: 0.05,
        ..WaExploreTask::default()
    };
    assert_eq!(unsafe { wa_planner_explore(c, &short, &mut p) }, WA_ERR_INVALID);
    assert!(creation_error().contains("2 or more"), "{}", creation_error());
    // A task struct of a layout this library does not know (a caller built against another header).
    refused_grasp(c, &s, |t| t.size -= 4, WA_ERR_SIZE, "WaGraspTask.size");
    refused_grasp(c, &s, |t| t.object.size += 8, WA_ERR_INVALID, "WaObstacle.size");
    let reach = WaReachTask { size: 0, ..WaReachTask::default() };
    assert_eq!(unsafe { wa_planner_reach(c, &reach, &mut p) }, WA_ERR_SIZE);
    assert!(p.is_null());

    assert_eq!(unsafe { wa_planner_grasp(c, &task, &mut p) }, WA_OK);
    let q = s.start.clone();
    let update = |p, c, t: f64, q: &[f64], object: *const WaPose| unsafe {
        wa_planner_update(p, c, t, q.as_ptr(), q.len(), object, null_mut())
    };
    assert_eq!(update(null_mut(), c, 0.0, &q, null()), WA_ERR_NULL);
    assert_eq!(update(p, null_mut(), 0.0, &q, null()), WA_ERR_NULL);
    assert_eq!(update(p, c, 0.0, &q[1..], null()), WA_ERR_SIZE);
    assert!(planner_error(p).contains("actuators"), "{}", planner_error(p));
    assert_eq!(update(p, c, f64::NAN, &q, null()), WA_ERR_INVALID);
    let nan = WaPose { position: [f64::NAN; 3], quaternion: [0.0, 0.0, 0.0, 1.0] };
    assert_eq!(update(p, c, 0.0, &q, &nan), WA_ERR_INVALID);
    assert_eq!(update(p, c, 0.0, &q, null()), WA_OK);
    // A controller of another robot (air-octor has two sections, the octarm three).
    let other = controller(std::path::Path::new("scenarios/robots/air-octor.toml"));
    assert_eq!(update(p, other, 0.0, &q, null()), WA_ERR_SIZE);
    assert_eq!(unsafe { wa_planner_phase(null()) }, WA_ERR_NULL);
    unsafe { wa_planner_free(p) };
    unsafe { wa_planner_free(null_mut()) };
    unsafe { wa_controller_free(c) };
    unsafe { wa_controller_free(other) };
}

/// Asserts that two C reports are the same plan's (the planner's time apart).
fn assert_same_plan(a: &WaGraspReport, b: &WaGraspReport, what: &str) {
    let key = |r: &WaGraspReport| {
        let values = [r.along, r.enclosure, r.surface_error, r.constraint_residual, r.keyframe_error, r.load];
        (r.wrapping_first, r.wrapping_last, r.iterations, r.retracted, r.has_load, values.map(f64::to_bits))
    };
    assert_eq!(key(a), key(b), "{what}: {a:?} vs {b:?}");
}

/// A caller built against the first layout of `WaGraspTask` (up to `max_speed`) is accepted: the library reads
/// only that much (whatever follows in its memory), and the later fields take their defaults: no mass or
/// friction, no place, the home shape; so is one built against the second (up to `start_count`), without `sag`. A
/// size between the layouts is refused, naming all three.
#[test]
fn a_grasp_task_of_the_first_layout_is_accepted_with_the_later_fields_defaulted() {
    let s = Scenario::from_file("scenarios/grasp-cylinder.toml").unwrap();
    let c = controller(&s.robot_path);
    set_obstacles(c, &s, false);
    let first = std::mem::offset_of!(WaGraspTask, mass);
    let garbage = [f64::NAN; 2];
    let old = WaGraspTask {
        size: first as u32,
        mass: -1.0,
        friction: f64::NAN,
        use_place: 7,
        place: [f64::NAN; 3],
        start: garbage.as_ptr(),
        start_count: 2,
        ..grasp_task(&s)
    };
    let mut p = null_mut();
    assert_eq!(unsafe { wa_planner_grasp(c, &old, &mut p) }, WA_OK, "{}", creation_error());
    let defaults = WaGraspTask {
        size: std::mem::size_of::<WaGraspTask>() as u32,
        ..WaGraspTask { mass: 0.0, friction: 0.0, use_place: 0, start: null(), start_count: 0, ..grasp_task(&s) }
    };
    let mut q = null_mut();
    assert_eq!(unsafe { wa_planner_grasp(c, &defaults, &mut q) }, WA_OK, "{}", creation_error());
    assert_same_plan(&c_report(p), &c_report(q), "first layout vs defaults");
    // The Rust task of those defaults: no mass, no friction, no place, the home shape; the controller's obstacles.
    let TaskSpec::Grasp(task, _, _, _) = TaskSpec::of(&s) else { unreachable!() };
    let mut task = GraspTask { obstacles: controller_obstacles(&s), start: None, place: None, ..task };
    (task.object.mass, task.object.friction) = (0.0, 0.0);
    assert_same_report(&c_report(p), rust_plan(&s, &task).report(), "first layout");

    let between = WaGraspTask { size: first as u32 + 8, ..grasp_task(&s) };
    let mut r = null_mut();
    assert_eq!(unsafe { wa_planner_grasp(c, &between, &mut r) }, WA_ERR_SIZE);
    let (e, full) = (creation_error(), std::mem::size_of::<WaGraspTask>());
    let second = std::mem::offset_of!(WaGraspTask, sag);
    assert!(
        e.contains(&format!("WaGraspTask.size = {}", first + 8))
            && e.contains(&format!("{first} or {second} or {full}")),
        "{e}"
    );
    // The second layout (before `sag`) is read with `sag` at its default, 0: a bit pattern past its end is not
    // read (here a 1, which a full-size task would plan for).
    let (mut a, mut b) = (null_mut(), null_mut());
    let second_layout = WaGraspTask { size: second as u32, sag: 1, ..grasp_task(&s) };
    assert_eq!(unsafe { wa_planner_grasp(c, &second_layout, &mut a) }, WA_OK, "{}", creation_error());
    let stiff = WaGraspTask { sag: 0, ..grasp_task(&s) };
    assert_eq!(unsafe { wa_planner_grasp(c, &stiff, &mut b) }, WA_OK, "{}", creation_error());
    assert_same_plan(&c_report(a), &c_report(b), "second layout vs sag 0");
    unsafe { wa_planner_free(a) };
    unsafe { wa_planner_free(b) };
    assert!(r.is_null());
    unsafe { wa_planner_free(p) };
    unsafe { wa_planner_free(q) };
    unsafe { wa_controller_free(c) };
}

/// The grasp planner plans around the controller's obstacles: a wall the controller holds just beyond the can
/// leaves no wrap ("cannot do: cannot grasp ..."); the can itself among the controller's obstacles (as a caller
/// who gives the controller its objects has it) is left out, and the plan is the one without it.
#[test]
fn the_grasp_planner_plans_around_the_controllers_obstacles_less_the_object() {
    let s = Scenario::from_file("scenarios/grasp-cylinder.toml").unwrap();
    let c = controller(&s.robot_path);
    let task = grasp_task(&s);
    let mut plans = Vec::new();
    for with_object in [false, true] {
        set_obstacles(c, &s, with_object);
        let mut p = null_mut();
        assert_eq!(unsafe { wa_planner_grasp(c, &task, &mut p) }, WA_OK, "{}", creation_error());
        plans.push(c_report(p));
        unsafe { wa_planner_free(p) };
    }
    assert_same_plan(&plans[0], &plans[1], "the can among the controller's obstacles");

    // A wall just beyond the can (its far side at y = 0.255 m, the wall from y = 0.265 m), in the base frame.
    let wall = WaObstacle {
        size: std::mem::size_of::<WaObstacle>() as u32,
        kind: WA_BOX,
        dims: [0.5, 0.1, 0.3],
        pose: wa_pose(&(s.base.inverse() * Isometry3::translation(0.375, 0.365, 0.3))),
    };
    assert_eq!(unsafe { wa_set_obstacles(c, &wall, 1) }, WA_OK);
    let mut p = null_mut();
    assert_eq!(unsafe { wa_planner_grasp(c, &task, &mut p) }, WA_ERR_CANNOT_DO);
    let e = creation_error();
    // (The planner's reason: no wrap it finds both clear of the wall and near enough the can's surface.)
    assert!(e.starts_with("cannot do: cannot grasp \"object\": "), "{e}");
    assert!(p.is_null());
    unsafe { wa_controller_free(c) };
}

/// The report getter: the plan's report for a grasp planner; `WA_ERR_INVALID` with a text for another planner,
/// `WA_ERR_NULL` for a null pointer, `WA_ERR_SIZE` for a report of a size this library does not know.
#[test]
fn the_grasp_report_is_refused_for_other_planners_and_bad_pointers() {
    let s = Scenario::from_file("scenarios/grasp-cylinder.toml").unwrap();
    let c = controller(&s.robot_path);
    let reach = WaReachTask {
        target: WaPose { position: [0.3, 0.0, 0.7], quaternion: [0.0, 0.0, 0.0, 1.0] },
        ..WaReachTask::default()
    };
    let mut p = null_mut();
    assert_eq!(unsafe { wa_planner_reach(c, &reach, &mut p) }, WA_OK, "{}", creation_error());
    let mut r = WaGraspReport { size: std::mem::size_of::<WaGraspReport>() as u32, ..WaGraspReport::default() };
    assert_eq!(unsafe { wa_planner_grasp_report(p, &mut r) }, WA_ERR_INVALID);
    assert!(planner_error(p).contains("not a grasp's"), "{}", planner_error(p));
    assert_eq!(r.iterations, 0, "nothing written");
    unsafe { wa_planner_free(p) };

    assert_eq!(unsafe { wa_planner_grasp(c, &grasp_task(&s), &mut p) }, WA_OK, "{}", creation_error());
    assert_eq!(unsafe { wa_planner_grasp_report(null_mut(), &mut r) }, WA_ERR_NULL);
    assert_eq!(unsafe { wa_planner_grasp_report(p, null_mut()) }, WA_ERR_NULL);
    let mut wrong = WaGraspReport { size: 12, ..WaGraspReport::default() };
    assert_eq!(unsafe { wa_planner_grasp_report(p, &mut wrong) }, WA_ERR_SIZE);
    assert!(planner_error(p).contains("WaGraspReport.size = 12"), "{}", planner_error(p));
    assert_eq!((wrong.size, wrong.iterations), (12, 0), "nothing written");
    let r = c_report(p);
    assert_eq!(r.size as usize, std::mem::size_of::<WaGraspReport>());
    assert!(r.iterations > 0 && r.enclosure > 0.0, "{r:?}");
    unsafe { wa_planner_free(p) };
    unsafe { wa_controller_free(c) };
}

/// The C task of scenario `s`'s exploration, and the centreline values it points into (keep them alive).
fn explore_task(s: &Scenario) -> (WaExploreTask, Vec<f64>) {
    let TaskSpec::Explore(task) = TaskSpec::of(s) else { panic!("not an exploration") };
    let ObstacleShape::Tunnel(tunnel) = &task.tunnel.shape else { unreachable!() };
    let centreline: Vec<f64> = tunnel.centreline.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let explore = WaExploreTask {
        base: wa_pose(&task.base),
        tunnel_pose: wa_pose(&task.tunnel.pose),
        centreline: centreline.as_ptr(),
        centreline_points: tunnel.centreline.len(),
        radius: tunnel.radius,
        block_half_extents: tunnel.block_half_extents.into(),
        depth: task.depth,
        speed: task.speed,
        standoff: task.standoff,
        max_speed: s.max_speed,
        ..WaExploreTask::default()
    };
    (explore, centreline)
}

/// An exploration of a straight tunnel through the ABI (the ideal plant, the tunnel not given to the controller)
/// goes align → insert → dwell → retract → done.
#[test]
fn an_exploration_through_the_c_abi_goes_through_its_phases_to_the_end() {
    let s = Scenario::from_file("scenarios/hole-straight.toml").unwrap();
    let (explore, _centreline) = explore_task(&s);
    let c = controller(&s.robot_path);
    let mut p = null_mut();
    assert_eq!(unsafe { wa_planner_explore(c, &explore, &mut p) }, WA_OK, "{}", creation_error());
    let mut q = s.start.clone();
    let mut rates = vec![0.0; q.len()];
    let mut phases = vec![];
    let mut step = WaPlanStep::default();
    for k in 0..(s.duration / DT) as usize {
        let t = k as f64 * DT;
        assert_eq!(unsafe { wa_planner_update(p, c, t, q.as_ptr(), q.len(), null(), &mut step) }, WA_OK);
        let mut d = WaDiagnostics::default();
        let code = unsafe {
            wa_tick(c, q.as_ptr(), q.len(), 0.0, DT, DT, std::ptr::null(), rates.as_mut_ptr(), rates.len(), &mut d)
        };
        assert!(code >= 0, "tick {k}: code {code}");
        if phases.last() != Some(&step.phase) {
            phases.push(step.phase);
        }
        if step.done == 1 {
            break;
        }
        for (qi, r) in q.iter_mut().zip(&rates) {
            *qi += r * DT;
        }
    }
    let expected = [WA_PHASE_ALIGN, WA_PHASE_INSERT, WA_PHASE_DWELL, WA_PHASE_RETRACT, WA_PHASE_DONE];
    assert_eq!(phases, expected);
    let mut last = WaPhaseTimeout { phase: 99, ..WaPhaseTimeout::default() };
    assert_eq!(unsafe { wa_planner_timeouts(p, &mut last) }, 0, "every phase ended on its condition");
    assert_eq!(last.phase, 99, "nothing written");
    unsafe { wa_planner_free(p) };
    // An arm that never moves: the align runs out of time far from the entrance, and the plan aborts.
    let mut p = null_mut();
    assert_eq!(unsafe { wa_planner_explore(c, &explore, &mut p) }, WA_OK, "{}", creation_error());
    let q = s.start.clone();
    for k in 0..(30.0 / DT) as usize {
        assert_eq!(unsafe { wa_planner_update(p, c, k as f64 * DT, q.as_ptr(), q.len(), null(), &mut step) }, WA_OK);
        if step.done == 1 {
            break;
        }
    }
    assert_eq!((step.phase, step.done), (WA_PHASE_DONE, 1));
    assert_eq!(unsafe { wa_planner_timeouts(p, &mut last) }, 1);
    assert_eq!((last.phase, last.decision), (WA_PHASE_ALIGN, WA_DECISION_ABORT), "{last:?}");
    assert!(last.after >= 8.0 && last.t >= 8.0 && last.value > 0.05 && last.tolerance == 0.003, "{last:?}");
    assert_eq!(unsafe { wa_planner_timeouts(null(), &mut last) }, WA_ERR_NULL);
    unsafe { wa_planner_free(p) };
    unsafe { wa_controller_free(c) };
}

/// With sensors in the loop (`sensed` 1) the explore plan keeps, and checks, the safe distance plus the sensing
/// margin, as the controller does: a passage with room between the two is planned without sensors and refused with
/// them. A flag other than 0 or 1 is invalid, and a caller of the first layout (up to `max_speed`) is accepted.
#[test]
fn a_sensed_exploration_through_the_c_abi_keeps_the_sensing_margin() {
    let s = Scenario::from_file("scenarios/hole-straight.toml").unwrap();
    let (explore, _centreline) = explore_task(&s);
    // 13 mm around the distal section: more than the safe distance (10 mm), less than it and the margin (15 mm).
    let explore = WaExploreTask { radius: s.robot.sections.last().unwrap().body_radius + 0.013, ..explore };
    let c = controller(&s.robot_path);
    let mut p = null_mut();
    assert_eq!(unsafe { wa_planner_explore(c, &explore, &mut p) }, WA_OK, "{}", creation_error());
    unsafe { wa_planner_free(p) };
    let mut p = null_mut();
    let sensed = WaExploreTask { sensed: 1, ..explore };
    assert_eq!(unsafe { wa_planner_explore(c, &sensed, &mut p) }, WA_ERR_CANNOT_DO);
    let e = creation_error();
    assert!(e.contains("13.00 mm of room") && e.contains("the sensing margin 5.0 mm"), "{e}");
    assert!(p.is_null());
    for bad in [WaExploreTask { sensed: 2, ..explore }, WaExploreTask { sag: 7, ..explore }] {
        assert_eq!(unsafe { wa_planner_explore(c, &bad, &mut p) }, WA_ERR_INVALID);
        assert!(creation_error().contains("must be 0 or 1"), "{}", creation_error());
    }
    // The first layout: the same bytes, `size` its length; the flags read as 0.
    let first = WaExploreTask { size: std::mem::offset_of!(WaExploreTask, sag) as u32, ..sensed };
    assert_eq!(unsafe { wa_planner_explore(c, &first, &mut p) }, WA_OK, "{}", creation_error());
    unsafe { wa_planner_free(p) };
    unsafe { wa_controller_free(c) };
}

/// The exploration's start through the ABI (`start`, `start_count`: actuator values): the planner checks the
/// approach from it. A hole in a block's underside that the straight arm's tip stands above (`probe-hole.toml`'s
/// instance 10) begins with the approach round the block; one it cannot come round to is refused naming what
/// blocks it; a straight hole above the tip is aligned straight. A count that is not the actuator count, a null
/// array with a count and values that are not finite are refused; a caller of the second layout (up to `sensed`)
/// starts from the home shape.
#[test]
fn an_exploration_through_the_c_abi_checks_the_approach_from_its_start() {
    let first_phase = |s: &Scenario, with_start: bool, size: Option<usize>| -> Result<u32, (i32, String)> {
        let (mut explore, _centreline) = explore_task(s);
        if with_start {
            (explore.start, explore.start_count) = (s.start.as_ptr(), s.start.len());
        }
        if let Some(size) = size {
            explore.size = size as u32;
        }
        let c = controller(&s.robot_path);
        let mut p = null_mut();
        let code = unsafe { wa_planner_explore(c, &explore, &mut p) };
        let out = if code == WA_OK {
            let mut step = WaPlanStep::default();
            let q = &s.start;
            assert_eq!(unsafe { wa_planner_update(p, c, 0.0, q.as_ptr(), q.len(), null(), &mut step) }, WA_OK);
            unsafe { wa_planner_free(p) };
            Ok(step.phase)
        } else {
            Err((code, creation_error()))
        };
        unsafe { wa_controller_free(c) };
        out
    };
    let under = wholearm::scenario::instance("scenarios/probes/probe-hole.toml", 10).unwrap();
    assert_eq!(first_phase(&under, true, None), Ok(WA_PHASE_APPROACH));
    let second = std::mem::offset_of!(WaExploreTask, start);
    assert_eq!(first_phase(&under, false, Some(second)), Ok(WA_PHASE_APPROACH), "from the home shape, the same");
    let blocked = wholearm::scenario::instance("scenarios/probes/probe-hole.toml", 23).unwrap();
    let (code, e) = first_phase(&blocked, true, None).unwrap_err();
    assert_eq!(code, WA_ERR_CANNOT_DO);
    assert!(e.contains("blocked: the approach from the start to the align shape"), "{e}");
    let straight = Scenario::from_file("scenarios/hole-straight.toml").unwrap();
    assert_eq!(first_phase(&straight, true, None), Ok(WA_PHASE_ALIGN));

    let (explore, _centreline) = explore_task(&under);
    let c = controller(&under.robot_path);
    let mut p = null_mut();
    let q = under.start.clone();
    let short = WaExploreTask { start: q.as_ptr(), start_count: q.len() - 1, ..explore };
    assert_eq!(unsafe { wa_planner_explore(c, &short, &mut p) }, WA_ERR_SIZE);
    assert!(
        creation_error().contains("WaExploreTask.start_count = 8: the robot has 9 actuators"),
        "{}",
        creation_error()
    );
    let null_start = WaExploreTask { start: null(), start_count: q.len(), ..explore };
    assert_eq!(unsafe { wa_planner_explore(c, &null_start, &mut p) }, WA_ERR_NULL);
    let mut nan = q.clone();
    nan[4] = f64::NAN;
    let bad = WaExploreTask { start: nan.as_ptr(), start_count: nan.len(), ..explore };
    assert_eq!(unsafe { wa_planner_explore(c, &bad, &mut p) }, WA_ERR_INVALID);
    assert!(creation_error().contains("WaExploreTask.start"), "{}", creation_error());
    assert!(p.is_null());
    unsafe { wa_controller_free(c) };
}
