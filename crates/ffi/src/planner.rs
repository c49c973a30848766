//! Task planners in the C ABI: a reach, an exploration of a tunnel or a grasp, planned against a controller's
//! robot from plain C structs and updated once per tick in the caller's own loop, writing the controller's
//! command before [`wa_tick`](crate::wa_tick).
//!
//! A loop creates a planner once (`wa_planner_reach`, `wa_planner_explore` or `wa_planner_grasp`: these allocate,
//! and refuse a task the robot cannot do with `WA_ERR_CANNOT_DO` and the reason in `wa_last_error(NULL, ..)`),
//! then every period calls [`wa_planner_update`] with the measured actuator values (and, for a grasp, the tracked
//! object pose) and then `wa_tick`. [`wa_planner_update`] allocates nothing and takes no lock. Free it with
//! [`wa_planner_free`]. A planner handle is not thread-safe; use it from one thread at a time, with its
//! controller.

use std::ffi::c_char;
use std::io::Write;

use nalgebra::Vector3;
use wholearm_core::robot::ArmState;
use wholearm_core::world::{GraspObject, Obstacle, ObstacleShape, Tunnel};
use wholearm_plan::{
    CannotDo, ExploreConfig, ExplorePlanner, ExploreTask, GraspConfig, GraspPlanner, GraspTask, Observation, Phase,
    Plan, Planner, ReachConfig, ReachPlanner, ReachTask,
};

use crate::{
    SizedStruct, WA_ERR_CANNOT_DO, WA_ERR_INPUT, WA_ERR_INVALID, WA_ERR_NULL, WA_ERR_SIZE, WA_OK, WaController,
    WaObstacle, WaPose, creation_failed, declared_size, guard, obstacle_from_c, pose, read_sized,
};

/// Phase: reach the tip target (a reach's only phase).
pub const WA_PHASE_REACH: u32 = Phase::Reach as u32;
/// Phase: explore, align in front of the entrance.
pub const WA_PHASE_ALIGN: u32 = Phase::Align as u32;
/// Phase: explore, insert along the centreline.
pub const WA_PHASE_INSERT: u32 = Phase::Insert as u32;
/// Phase: explore, dwell at depth.
pub const WA_PHASE_DWELL: u32 = Phase::Dwell as u32;
/// Phase: explore, retract along the centreline.
pub const WA_PHASE_RETRACT: u32 = Phase::Retract as u32;
/// Phase: grasp, approach the object.
pub const WA_PHASE_APPROACH: u32 = Phase::Approach as u32;
/// Phase: grasp, wrap around it.
pub const WA_PHASE_WRAP: u32 = Phase::Wrap as u32;
/// Phase: grasp, settle before lifting.
pub const WA_PHASE_SETTLE: u32 = Phase::Settle as u32;
/// Phase: grasp, lift.
pub const WA_PHASE_LIFT: u32 = Phase::Lift as u32;
/// Phase: grasp, hold.
pub const WA_PHASE_HOLD: u32 = Phase::Hold as u32;
/// Phase: the task is over (explore, grasp).
pub const WA_PHASE_DONE: u32 = Phase::Done as u32;
/// Grasp: the held object moves to where it is to be set down.
pub const WA_PHASE_PLACE: u32 = Phase::Place as u32;
/// Grasp: the wrap opens and the arm backs away.
pub const WA_PHASE_RELEASE: u32 = Phase::Release as u32;

/// A reach: bring the tip to a position (and, if `use_orientation`, an orientation), world frame.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct WaReachTask {
    /// `sizeof(WaReachTask)`: checked at creation, so that a later, longer layout can be told apart.
    pub size: u32,
    /// Pose of the robot's base frame in the world.
    pub base: WaPose,
    /// Target tip pose, world frame (the quaternion is used only if `use_orientation` is 1).
    pub target: WaPose,
    /// 1: reach the orientation too; 0: position only.
    pub use_orientation: u32,
    /// Largest tip speed commanded, m/s (e.g. 0.05).
    pub max_speed: f64,
}

/// An exploration: follow a tunnel's centreline to a depth and back.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct WaExploreTask {
    /// `sizeof(WaExploreTask)`: checked at creation, so that a later, longer layout can be told apart.
    pub size: u32,
    /// Pose of the robot's base frame in the world.
    pub base: WaPose,
    /// Pose of the tunnel's frame in the world.
    pub tunnel_pose: WaPose,
    /// Centreline points in the tunnel's frame, x y z each (`3 * centreline_points` values), m.
    pub centreline: *const f64,
    /// Number of centreline points (at least 2).
    pub centreline_points: usize,
    /// Radius of the passage, m.
    pub radius: f64,
    /// Half extents of the block the passage goes through, tunnel frame, m.
    pub block_half_extents: [f64; 3],
    /// Depth to reach along the centreline from the entrance, m.
    pub depth: f64,
    /// Insertion and retraction speed, m/s.
    pub speed: f64,
    /// Distance before the entrance at which to align, m.
    pub standoff: f64,
    /// Largest tip speed commanded, m/s (e.g. 0.05).
    pub max_speed: f64,
}

/// A grasp: wrap the distal sections around an object, lift it, hold it.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct WaGraspTask {
    /// `sizeof(WaGraspTask)`: checked at creation, so that a later, longer layout can be told apart.
    pub size: u32,
    /// Pose of the robot's base frame in the world.
    pub base: WaPose,
    /// The object at its initial pose, world frame (`WA_SPHERE`, `WA_BOX`, `WA_CYLINDER` or `WA_CAPSULE`).
    pub object: WaObstacle,
    /// Number of distal sections that wrap (at least one section must stay to lift); 0: the planner chooses.
    pub sections: u32,
    /// How much tighter than conforming the wrap curvature is (fraction, e.g. 0.05).
    pub squeeze: f64,
    /// Commanded lift, m.
    pub lift: f64,
    /// Time to hold after lifting, s.
    pub hold: f64,
    /// Largest speed of the commanded points, m/s (e.g. 0.05).
    pub max_speed: f64,
}

// SAFETY: repr(C), `size: u32` first; numbers, or (the explore task's centreline) a pointer the
// caller owns, for which any bit pattern read over a null default is what the caller wrote.
sized_structs!(WaReachTask, WaExploreTask, WaGraspTask);

/// The identity pose (the defaults of the task structs).
const IDENTITY: WaPose = WaPose { position: [0.0; 3], quaternion: [0.0, 0.0, 0.0, 1.0] };

impl Default for WaReachTask {
    /// Identity base, a target at the origin, position only, 0.05 m/s; `size` = `sizeof(WaReachTask)`.
    fn default() -> Self {
        WaReachTask {
            size: size_of::<WaReachTask>() as u32,
            base: IDENTITY,
            target: IDENTITY,
            use_orientation: 0,
            max_speed: 0.05,
        }
    }
}

impl Default for WaExploreTask {
    /// Identity poses and no centreline (a caller must give one); `size` = `sizeof(WaExploreTask)`.
    fn default() -> Self {
        WaExploreTask {
            size: size_of::<WaExploreTask>() as u32,
            base: IDENTITY,
            tunnel_pose: IDENTITY,
            centreline: std::ptr::null(),
            centreline_points: 0,
            radius: 0.0,
            block_half_extents: [0.0; 3],
            depth: 0.0,
            speed: 0.0,
            standoff: 0.0,
            max_speed: 0.05,
        }
    }
}

impl Default for WaGraspTask {
    /// Identity base, a default object, one wrapping section; `size` = `sizeof(WaGraspTask)`.
    fn default() -> Self {
        WaGraspTask {
            size: size_of::<WaGraspTask>() as u32,
            base: IDENTITY,
            object: WaObstacle::default(),
            sections: 1,
            squeeze: 0.0,
            lift: 0.0,
            hold: 0.0,
            max_speed: 0.05,
        }
    }
}

/// What [`wa_planner_update`] reports.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct WaPlanStep {
    /// The phase after this update: a `WA_PHASE_*` value.
    pub phase: u32,
    /// 1 once the task is over (`WA_PHASE_DONE`).
    pub done: u32,
    /// 1 if graspable objects should be obstacles for the controller now (0 once a grasp wraps its object).
    pub objects_are_obstacles: u32,
}

/// An opaque planner handle.
pub struct WaPlanner {
    plan: Box<dyn Plan>,
    /// The robot's sizes, checked against the controller at each update.
    actuators: usize,
    sections: usize,
    /// The arm's state at the measured values (scratch: no allocation per update).
    state: ArmState,
    error: [u8; 256],
    error_len: usize,
}

impl WaPlanner {
    fn set_error(&mut self, args: std::fmt::Arguments) {
        let mut cursor = std::io::Cursor::new(&mut self.error[..]);
        let _ = cursor.write_fmt(args);
        self.error_len = cursor.position() as usize;
    }
}

/// Copies `bytes` into `buf` (NUL-terminated, cut to fit) and returns their full length.
fn copy_text(bytes: &[u8], buf: *mut c_char, len: usize) -> i32 {
    if !buf.is_null() && len > 0 {
        let n = bytes.len().min(len - 1);
        unsafe {
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf as *mut u8, n);
            *buf.add(n) = 0;
        }
    }
    bytes.len() as i32
}

/// Why a task was not planned.
enum Refused {
    /// A null pointer in the task: `WA_ERR_NULL` (no text).
    Null,
    /// A field out of range or not finite: `WA_ERR_INVALID` with this text.
    Invalid(String),
    /// The planner cannot do the task: `WA_ERR_CANNOT_DO` with its reason.
    CannotDo(CannotDo),
}

impl From<String> for Refused {
    fn from(text: String) -> Refused {
        Refused::Invalid(text)
    }
}

impl From<&str> for Refused {
    fn from(text: &str) -> Refused {
        Refused::Invalid(text.into())
    }
}

impl From<CannotDo> for Refused {
    fn from(cannot: CannotDo) -> Refused {
        Refused::CannotDo(cannot)
    }
}

/// Reads the caller's `task` and plans it with `make` against the controller's robot, reserves room in its command
/// and writes the handle to `out`: the body of every `wa_planner_*` constructor.
fn create<T: SizedStruct>(
    controller: *mut WaController,
    task: *const T,
    out: *mut *mut WaPlanner,
    make: impl FnOnce(&T, &wholearm_core::robot::Robot) -> Result<Box<dyn Plan>, Refused>,
) -> i32 {
    if task.is_null() {
        return WA_ERR_NULL;
    }
    let t = match read_sized(task) {
        Ok(t) => t,
        Err(e) => return creation_failed(WA_ERR_SIZE, e.to_string()),
    };
    guard(|| {
        let (Some(c), false) = (unsafe { controller.as_mut() }, out.is_null()) else { return WA_ERR_NULL };
        let robot = c.controller.robot();
        let plan = match make(&t, robot) {
            Err(Refused::Null) => return WA_ERR_NULL,
            Err(Refused::Invalid(e)) => return creation_failed(WA_ERR_INVALID, e),
            Err(Refused::CannotDo(cannot)) => return creation_failed(WA_ERR_CANNOT_DO, cannot.to_string()),
            Ok(plan) => plan,
        };
        let state = c.controller.state().clone();
        let (actuators, sections) = (robot.actuator_count(), robot.section_count());
        plan.reserve(&mut c.command);
        let handle = Box::new(WaPlanner { plan, actuators, sections, state, error: [0; 256], error_len: 0 });
        unsafe { *out = Box::into_raw(handle) };
        WA_OK
    })
}

fn base(p: &WaPose) -> Result<nalgebra::Isometry3<f64>, String> {
    pose(p).ok_or_else(|| "base: pose not finite, or a zero quaternion".to_string())
}

/// Creates a reach planner for the robot of `controller` (it reserves room in the controller's command; allocates).
/// `WA_ERR_CANNOT_DO`: the target is beyond the arm's length, or the speed is not positive (reason in
/// `wa_last_error(NULL, ..)`).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_reach(
    controller: *mut WaController,
    task: *const WaReachTask,
    out: *mut *mut WaPlanner,
) -> i32 {
    create(controller, task, out, |t, robot| {
        let target = pose(&t.target).ok_or("target: pose not finite, or a zero quaternion")?;
        let task = ReachTask {
            base: base(&t.base)?,
            position: target.translation.vector,
            rotation: (t.use_orientation != 0).then_some(target.rotation),
            motion: None,
        };
        let config = ReachConfig { max_speed: t.max_speed, ..ReachConfig::default() };
        Ok(Box::new(ReachPlanner { config }.plan(&task, robot)?))
    })
}

/// Creates an exploration planner (as [`wa_planner_reach`]). `WA_ERR_CANNOT_DO`: the centreline does not make a
/// tunnel, or the depth is beyond its end. The controller is not given the tunnel as an obstacle by this call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_explore(
    controller: *mut WaController,
    task: *const WaExploreTask,
    out: *mut *mut WaPlanner,
) -> i32 {
    create(controller, task, out, |t, robot| {
        if t.centreline.is_null() {
            return Err(Refused::Null);
        }
        if t.centreline_points < 2 || t.centreline_points > 1 << 20 {
            return Err(format!("centreline: {} points (2 or more are needed)", t.centreline_points).into());
        }
        let raw = unsafe { std::slice::from_raw_parts(t.centreline, 3 * t.centreline_points) };
        if !raw.iter().chain(&t.block_half_extents).chain(&[t.radius]).all(|v| v.is_finite()) {
            return Err("tunnel: centreline, radius and block must be finite".into());
        }
        let centreline = raw.chunks_exact(3).map(|p| Vector3::new(p[0], p[1], p[2])).collect();
        let tunnel = Tunnel { block_half_extents: Vector3::from(t.block_half_extents), centreline, radius: t.radius };
        let pose = pose(&t.tunnel_pose).ok_or("tunnel_pose: pose not finite, or a zero quaternion")?;
        let task = ExploreTask {
            base: base(&t.base)?,
            tunnel: Obstacle { name: "tunnel".into(), shape: ObstacleShape::Tunnel(tunnel), pose },
            depth: t.depth,
            speed: t.speed,
            standoff: t.standoff,
        };
        let config = ExploreConfig { max_speed: t.max_speed, ..ExploreConfig::default() };
        Ok(Box::new(ExplorePlanner { config }.plan(&task, robot)?))
    })
}

/// Creates a grasp planner (as [`wa_planner_reach`]). `WA_ERR_CANNOT_DO`: the wrapping sections are not between 1
/// and the section count − 1, or the object is too small (beyond the sections' curvature) or too large (the
/// sections do not go half way round it) to wrap.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_grasp(
    controller: *mut WaController,
    task: *const WaGraspTask,
    out: *mut *mut WaPlanner,
) -> i32 {
    create(controller, task, out, |t, robot| {
        // The embedded object's size follows the same rule as a WaObstacle passed by pointer.
        if let Err(e) = declared_size(&t.object) {
            return Err(format!("object: {e}").into());
        }
        let body = obstacle_from_c(&t.object, "object")?;
        let task = GraspTask {
            base: base(&t.base)?,
            object: GraspObject { body, mass: 0.0, friction: 0.0 },
            obstacles: Vec::new(),
            sections: (t.sections > 0).then_some(t.sections as usize),
            start: None,
            squeeze: t.squeeze,
            lift: t.lift,
            hold: t.hold,
            place: None,
        };
        let config = GraspConfig { max_speed: t.max_speed, ..GraspConfig::default() };
        Ok(Box::new(GraspPlanner { config }.plan(&task, robot)?))
    })
}

/// Writes this tick's command into `controller` from the `count` measured actuator values at time `t` (s since
/// the plan began) and, for a grasp, the tracked object pose (world frame; null: its initial pose). `step` (may be
/// null) receives the phase. Call it before [`wa_tick`](crate::wa_tick) with the same measurements. Allocates
/// nothing and takes no lock.
///
/// Returns `WA_OK`, `WA_ERR_NULL`, `WA_ERR_SIZE` (count, or a controller of another robot), `WA_ERR_INVALID`
/// (t or the object pose not finite) or `WA_ERR_INPUT` (the measured values have no physical shape: the command is
/// left as it was); the planner's error text says which (`wa_planner_last_error`).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_update(
    planner: *mut WaPlanner,
    controller: *mut WaController,
    t: f64,
    measured: *const f64,
    count: usize,
    object_pose: *const WaPose,
    step: *mut WaPlanStep,
) -> i32 {
    guard(|| {
        let (Some(p), Some(c)) = (unsafe { planner.as_mut() }, unsafe { controller.as_mut() }) else {
            return WA_ERR_NULL;
        };
        if measured.is_null() {
            p.set_error(format_args!("measured values: null pointer"));
            return WA_ERR_NULL;
        }
        let robot = c.controller.robot();
        if robot.actuator_count() != p.actuators || robot.section_count() != p.sections {
            p.set_error(format_args!("the controller's robot is not the one the planner was made for"));
            return WA_ERR_SIZE;
        }
        if count != p.actuators {
            let m = p.actuators;
            p.set_error(format_args!("measured values: {count} given, the robot has {m} actuators"));
            return WA_ERR_SIZE;
        }
        let object = match unsafe { object_pose.as_ref() } {
            None => None,
            Some(o) => match pose(o) {
                Some(o) => Some(o),
                None => {
                    p.set_error(format_args!("object pose: not finite, or a zero quaternion"));
                    return WA_ERR_INVALID;
                }
            },
        };
        if !t.is_finite() {
            p.set_error(format_args!("t = {t}: not finite"));
            return WA_ERR_INVALID;
        }
        let q = unsafe { std::slice::from_raw_parts(measured, count) };
        if let Err(e) = p.state.set_actuators(robot, q) {
            p.set_error(format_args!("measured values: {e}"));
            return WA_ERR_INPUT;
        }
        let s = p.plan.update(
            &Observation { t, state: &p.state, object, estimate: Some(c.controller.estimate()) },
            &mut c.command,
        );
        if let Some(out) = unsafe { step.as_mut() } {
            *out = WaPlanStep {
                phase: s.phase as u32,
                done: u32::from(s.phase == Phase::Done),
                objects_are_obstacles: u32::from(s.objects_are_obstacles),
            };
        }
        WA_OK
    })
}

/// The planner's current phase (`WA_PHASE_*`), or a negative code for a null handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_phase(planner: *const WaPlanner) -> i32 {
    guard(|| match unsafe { planner.as_ref() } {
        Some(p) => p.plan.phase() as i32,
        None => WA_ERR_NULL,
    })
}

/// Copies the planner's last error text (UTF-8, NUL-terminated, cut to fit) into `buf`; returns its full length.
/// The reason a creation failed is in `wa_last_error(NULL, ..)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_last_error(planner: *const WaPlanner, buf: *mut c_char, len: usize) -> i32 {
    guard(|| {
        let Some(p) = (unsafe { planner.as_ref() }) else { return WA_ERR_NULL };
        copy_text(&p.error[..p.error_len], buf, len)
    })
}

/// Frees a planner (null is allowed).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_free(planner: *mut WaPlanner) {
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        if !planner.is_null() {
            drop(unsafe { Box::from_raw(planner) });
        }
    }));
}
