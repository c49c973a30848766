//! The planners of the C ABI (`wa_planner_*`), called from Rust exactly as C would call them: a planner built from
//! plain C structs drives a controller tick by tick as the Rust plan of the same task does; a task the robot cannot
//! do is refused before the arm moves with "cannot do: <reason>"; bad pointers, sizes and numbers are codes with a
//! text; an exploration through the ABI goes through its phases to the end.

use std::ffi::{CStr, CString, c_char};
use std::ptr::{null, null_mut};

use nalgebra::Isometry3;
use wholearm::control::{Command, Controller, ControllerConfig, Input};
use wholearm::ffi::*;
use wholearm::plan::{GraspConfig, GraspPlanner, GraspTask, Observation, Plan, Planner};
use wholearm::robot::ArmState;
use wholearm::scenario::Scenario;
use wholearm::scenario_plan::TaskSpec;
use wholearm::world::{ObstacleSet, ObstacleShape};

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

fn grasp_task(s: &Scenario) -> WaGraspTask {
    let TaskSpec::Grasp(task, _, _) = TaskSpec::of(s) else { panic!("{} is not a grasp", s.name) };
    let ObstacleShape::Cylinder { radius, half_length } = task.object.body.shape else { panic!("not a cylinder") };
    WaGraspTask {
        size: std::mem::size_of::<WaGraspTask>() as u32,
        base: wa_pose(&task.base),
        object: WaObstacle {
            size: std::mem::size_of::<WaObstacle>() as u32,
            kind: WA_CYLINDER,
            dims: [radius, half_length, 0.0],
            pose: wa_pose(&task.object.body.pose),
        },
        sections: task.sections.unwrap_or(0) as u32,
        squeeze: task.squeeze,
        lift: task.lift,
        hold: task.hold,
        max_speed: s.max_speed,
    }
}

/// Tick by tick on the same measurements, the C planner and controller give the rates and phases of the Rust
/// plan and controller of the same grasp.
#[test]
fn a_grasp_planned_through_the_c_abi_drives_the_controller_as_the_rust_plan_does() {
    let s = Scenario::from_file("scenarios/grasp-cylinder.toml").unwrap();
    let c = controller(&s.robot_path);
    let mut p = null_mut();
    assert_eq!(unsafe { wa_planner_grasp(c, &grasp_task(&s), &mut p) }, WA_OK, "{}", creation_error());

    let TaskSpec::Grasp(task, object, _) = TaskSpec::of(&s) else { unreachable!() };
    // The C task carries no obstacles and no start (the planner takes the robot's home shape, which is this
    // scenario's start): the Rust plan of the same task.
    // Nor a mass (the lift-capacity term of the shape program).
    let mut task = GraspTask { obstacles: Vec::new(), start: None, ..task };
    (task.object.mass, task.object.friction) = (0.0, 0.0);
    let config = GraspConfig { max_speed: s.max_speed, ..GraspConfig::default() };
    let mut plan = GraspPlanner { config }.plan(&task, &s.robot).unwrap();
    let mut config = ControllerConfig::default();
    config.solver.time_limit = f64::INFINITY;
    let mut rust = Controller::new(s.robot.clone(), config).unwrap();
    let mut out = rust.output();
    let (mut command, obstacles) = (Command::default(), ObstacleSet::new());
    let mut state = ArmState::new(&s.robot).unwrap();
    let mut q = s.start.clone();
    let mut rates = vec![0.0; q.len()];
    let object_pose = wa_pose(&s.objects[object].body.pose);
    let mut phases = Vec::new();
    for k in 0..3000 {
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
        for (qi, r) in q.iter_mut().zip(&out.rates) {
            *qi += r * DT;
        }
    }
    // Without physics the object never rises, but the plan goes from the approach into the wrap and beyond.
    assert_eq!(&phases[..2], &[WA_PHASE_APPROACH, WA_PHASE_WRAP], "{phases:?}");
    unsafe { wa_planner_free(p) };
    unsafe { wa_controller_free(c) };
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
    };
    assert_eq!(unsafe { wa_planner_explore(c, &short, &mut p) }, WA_ERR_INVALID);
    assert!(creation_error().contains("2 or more"), "{}", creation_error());
    // A task struct of a layout this library does not know (a caller built against another header).
    refused_grasp(c, &s, |t| t.size -= 8, WA_ERR_SIZE, "WaGraspTask.size");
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

/// An exploration of a straight tunnel through the ABI (the ideal plant, the tunnel not given to the controller)
/// goes align → insert → dwell → retract → done.
#[test]
fn an_exploration_through_the_c_abi_goes_through_its_phases_to_the_end() {
    let s = Scenario::from_file("scenarios/hole-straight.toml").unwrap();
    let TaskSpec::Explore(task) = TaskSpec::of(&s) else { panic!("not an exploration") };
    let ObstacleShape::Tunnel(tunnel) = &task.tunnel.shape else { unreachable!() };
    let centreline: Vec<f64> = tunnel.centreline.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let explore = WaExploreTask {
        size: std::mem::size_of::<WaExploreTask>() as u32,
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
    };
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
    unsafe { wa_planner_free(p) };
    unsafe { wa_controller_free(c) };
}
