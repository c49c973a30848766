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
//!
//! A grasp is the Rust `GraspTask` in C: the object with its mass and friction, the wrapping sections (or the
//! planner's choice), an optional place target, the start as actuator values, and as obstacles those the
//! controller holds at creation (so the plan and the controller keep clear of the same things). Its plan's report
//! (the sections it wraps with, enclosure, residuals, load, the planner's time) is [`wa_planner_grasp_report`].

use std::ffi::c_char;
use std::io::Write;

use nalgebra::{Isometry3, Vector3};
use wholearm_core::actuation::Actuation;
use wholearm_core::kinematics::Shape;
use wholearm_core::robot::{ArmState, Robot};
use wholearm_core::world::{GraspObject, Obstacle, ObstacleSet, ObstacleShape, Tunnel};
use wholearm_plan::{
    CannotDo, Decision, ExploreConfig, ExplorePlanner, ExploreTask, GraspConfig, GraspPlanner, GraspReport, GraspTask,
    Observation, Phase, Plan, Planner, ReachConfig, ReachPlanner, ReachTask, TimedOut,
};

use crate::{
    SizedStruct, WA_ERR_CANNOT_DO, WA_ERR_INPUT, WA_ERR_INVALID, WA_ERR_NULL, WA_ERR_SIZE, WA_OK, WaController,
    WaObstacle, WaPose, creation_failed, declared_size, guard, obstacle_from_c, pose, read_sized, write_sized,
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
    /// 1: the arm sags under gravity (a soft arm, e.g. pneumatic): every planned shape of the insertion is the
    /// body's sagged equilibrium, from the robot file's `[sections.mechanics]`, and the controller is asked for the
    /// shapes that sag into it; the phases judge the tip by the model less that command's offset
    /// (`wholearm_plan::ExploreConfig::sag`); 0: the arm is its model (another value is `WA_ERR_INVALID`).
    pub sag: u32,
    /// 1: sensors shape the controller's estimate (`wa_tick` is given readings): the controller then keeps its
    /// safe distance plus the sensing margin (`WaConfig`'s `sensing_margin`) from the wall, and the insertion is
    /// planned, or refused, for that (`wholearm_plan::ExploreConfig::sensing_margin`); 0: no sensors (another value
    /// is `WA_ERR_INVALID`).
    pub sensed: u32,
    /// The arm's actuator values when the exploration begins (`start_count` values, m or Pa, converted to section
    /// shapes by the robot's drive; read during `wa_planner_explore` only): the planner checks the approach from
    /// there to the align shape and routes it round the block where the straight move is blocked (or refuses it).
    /// Null with `start_count` 0: the robot's home shape (`wa_home_actuators`).
    pub start: *const f64,
    /// Number of values at `start`: the actuator count (else `WA_ERR_SIZE`), or 0 with a null `start`.
    pub start_count: usize,
}

/// A grasp: wrap the distal sections around an object, lift it, hold it and, if `use_place` is 1, set it down at
/// `place` and let go.
///
/// The planner also plans around the obstacles the controller holds when [`wa_planner_grasp`] is called (see
/// there). The struct grew under `WA_ABI_VERSION` 2: a caller built against its first layout (up to `max_speed`)
/// is still accepted, the later fields taking their defaults (no mass, no friction, no place, the home shape).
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
    /// The object's mass, kg (0 or more; 0: the planner neither bounds the lift moment by the actuators' strength
    /// nor checks that friction holds it).
    pub mass: f64,
    /// The friction coefficient between the arm and the object (0 or more), for the check that the wrap holds the
    /// object against sliding along its axis.
    pub friction: f64,
    /// 1: after the hold, set the object's centre down at `place` and release it; 0: the task ends holding it
    /// (another value is `WA_ERR_INVALID`).
    pub use_place: u32,
    /// Where to set the object's centre down, world frame, m (read if `use_place` is 1; it keeps the orientation
    /// the wrap holds it in).
    pub place: [f64; 3],
    /// The arm's actuator values when the grasp begins (`start_count` values, m or Pa, converted to section shapes
    /// by the robot's drive; read during `wa_planner_grasp` only): the planner checks the approach from there.
    /// Null with `start_count` 0: the robot's home shape (`wa_home_actuators`).
    pub start: *const f64,
    /// Number of values at `start`: the actuator count (else `WA_ERR_SIZE`), or 0 with a null `start`.
    pub start_count: usize,
    /// 1: the arm sags under gravity (a soft arm, e.g. pneumatic): every keyframe is commanded as the shapes whose
    /// sagged equilibrium is the planned one, from the robot file's `[sections.mechanics]`, within the actuators'
    /// force and travel, the point targets aimed feedforward and corrected by the sensed error, and the squeeze
    /// grown until the soft wrap grips (`wholearm_plan::GraspConfig::sag`); 0: the arm is its model (another value
    /// is `WA_ERR_INVALID`).
    pub sag: u32,
}

// SAFETY: repr(C), `size: u32` first; numbers, or (the explore task's centreline, the grasp task's start) a
// pointer the caller owns, for which any bit pattern read over a null default is what the caller wrote. The grasp
// task's first layout ended at `max_speed`; `mass`, an f64, begins right after it, so its offset is that layout's
// size, a prefix of this one. Its second ended at `start_count` (a usize, so the layout's size is its end), where
// `sag` begins. The explore task's first layout ended at `max_speed` (an f64), where `sag` begins; its second at
// `sensed` (two u32 after an f64: the layout's size is its end), where `start` begins.
sized_structs!(
    WaReachTask,
    WaExploreTask[std::mem::offset_of!(WaExploreTask, sag), std::mem::offset_of!(WaExploreTask, start)],
    WaGraspTask[std::mem::offset_of!(WaGraspTask, mass), std::mem::offset_of!(WaGraspTask, sag)],
    WaGraspReport
);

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
    /// Identity poses and no centreline (a caller must give one), no sag, no sensors; `size` =
    /// `sizeof(WaExploreTask)`. The fields an older layout lacks take these values.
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
            sag: 0,
            sensed: 0,
            start: std::ptr::null(),
            start_count: 0,
        }
    }
}

impl Default for WaGraspTask {
    /// Identity base, a default object, one wrapping section, no mass or friction, no place, the home shape;
    /// `size` = `sizeof(WaGraspTask)`. The fields an older layout lacks take these values.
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
            mass: 0.0,
            friction: 0.0,
            use_place: 0,
            place: [0.0; 3],
            start: std::ptr::null(),
            start_count: 0,
            sag: 0,
        }
    }
}

/// What the grasp planner found ([`wa_planner_grasp_report`]): the sections it wraps with and the residuals of its
/// plan (`wholearm_plan::GraspReport`). Set `size = sizeof(WaGraspReport)`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct WaGraspReport {
    /// `sizeof(WaGraspReport)` as the caller compiled it; kept, and only that much is written.
    pub size: u32,
    /// The first section that wraps (0 at the base).
    pub wrapping_first: u32,
    /// The last section that wraps (inclusive: the tip's section).
    pub wrapping_last: u32,
    /// SQP iterations over all starts and keyframes.
    pub iterations: u32,
    /// 1 if the approach goes through another shape (retracted, or backed off further) on its way.
    pub retracted: u32,
    /// 1 if `load` is known (the robot has mechanics); 0: `load` is 0.
    pub has_load: u32,
    /// Where along the object's axis the wrap lies, m from its centre.
    pub along: f64,
    /// Enclosure angle of the wrap around the object, rad.
    pub enclosure: f64,
    /// Largest distance of the wrap from the object's surface, m.
    pub surface_error: f64,
    /// Constraint residual of the grasp shape (max(0, max c); 0.1 per mm of clearance).
    pub constraint_residual: f64,
    /// Largest keyframe point error (pre-wrap, lifted, placed, released), m.
    pub keyframe_error: f64,
    /// Largest constraint residual of the keyframes.
    pub keyframe_residual: f64,
    /// Largest lift moment as a fraction of the actuators' strength (if `has_load`).
    pub load: f64,
    /// The planner's own time for this plan, s.
    pub planner_time: f64,
}

/// The C view of a grasp plan's report, destructured whole (a field added to `GraspReport` does not compile until
/// it is carried here). `size` is `sizeof(WaGraspReport)`.
fn grasp_report(r: &GraspReport) -> WaGraspReport {
    let GraspReport {
        wrapping,
        along,
        enclosure,
        surface_error,
        violation,
        keyframe_error,
        keyframe_violation,
        load,
        iterations,
        retracted,
        time,
    } = r;
    WaGraspReport {
        size: size_of::<WaGraspReport>() as u32,
        wrapping_first: wrapping.start as u32,
        wrapping_last: wrapping.end.saturating_sub(1) as u32,
        iterations: (*iterations).min(u32::MAX as usize) as u32,
        retracted: u32::from(*retracted),
        has_load: u32::from(load.is_some()),
        along: *along,
        enclosure: *enclosure,
        surface_error: *surface_error,
        constraint_residual: *violation,
        keyframe_error: *keyframe_error,
        keyframe_residual: *keyframe_violation,
        load: load.unwrap_or(0.0),
        planner_time: *time,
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
    /// A grasp plan's report (`None` for other planners).
    report: Option<WaGraspReport>,
    /// How many phases ran out of time so far, and the last of them.
    timeouts: u32,
    last_timeout: Option<(f64, TimedOut)>,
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
    /// A count that does not match the robot: `WA_ERR_SIZE` with this text.
    Size(String),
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

/// A plan made by a constructor, with its report if it is a grasp.
struct Planned {
    plan: Box<dyn Plan>,
    report: Option<WaGraspReport>,
}

impl Planned {
    /// A plan without a report.
    fn of(plan: impl Plan + 'static) -> Planned {
        Planned { plan: Box::new(plan), report: None }
    }
}

/// Reads the caller's `task` and plans it with `make` against the controller (its robot, and its obstacles for a
/// grasp), reserves room in its command and writes the handle to `out`: the body of every `wa_planner_*`
/// constructor.
fn create<T: SizedStruct>(
    controller: *mut WaController,
    task: *const T,
    out: *mut *mut WaPlanner,
    make: impl FnOnce(&T, &WaController) -> Result<Planned, Refused>,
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
        let Planned { plan, report } = match make(&t, c) {
            Err(Refused::Null) => return WA_ERR_NULL,
            Err(Refused::Size(e)) => return creation_failed(WA_ERR_SIZE, e),
            Err(Refused::Invalid(e)) => return creation_failed(WA_ERR_INVALID, e),
            Err(Refused::CannotDo(cannot)) => return creation_failed(WA_ERR_CANNOT_DO, cannot.to_string()),
            Ok(planned) => planned,
        };
        let robot = c.controller.robot();
        let state = c.controller.state().clone();
        let (actuators, sections) = (robot.actuator_count(), robot.section_count());
        plan.reserve(&mut c.command);
        let handle = Box::new(WaPlanner {
            plan,
            actuators,
            sections,
            state,
            report,
            timeouts: 0,
            last_timeout: None,
            error: [0; 256],
            error_len: 0,
        });
        unsafe { *out = Box::into_raw(handle) };
        WA_OK
    })
}

/// A task's start (`count` actuator values at `start`) as section shapes; `None` for a null `start` and 0.
/// `task` names the struct in a refusal.
fn start_shapes(robot: &Robot, start: *const f64, count: usize, task: &str) -> Result<Option<Vec<Shape>>, Refused> {
    match (start.is_null(), count) {
        (true, 0) => Ok(None),
        (true, _) => Err(Refused::Null),
        (false, n) if n != robot.actuator_count() => {
            let m = robot.actuator_count();
            Err(Refused::Size(format!("{task}.start_count = {n}: the robot has {m} actuators")))
        }
        (false, n) => {
            // SAFETY: non-null, and the caller's array holds `start_count` values (its contract).
            let q = unsafe { std::slice::from_raw_parts(start, n) };
            let mut shapes = robot.home_shapes();
            robot.drive.shapes(q, &mut shapes).map_err(|e| format!("{task}.start: {e}"))?;
            Ok(Some(shapes))
        }
    }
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
    create(controller, task, out, |t, c| {
        let robot = c.controller.robot();
        let target = pose(&t.target).ok_or("target: pose not finite, or a zero quaternion")?;
        let task = ReachTask {
            base: base(&t.base)?,
            position: target.translation.vector,
            rotation: (t.use_orientation != 0).then_some(target.rotation),
            motion: None,
        };
        let config = ReachConfig { max_speed: t.max_speed, ..ReachConfig::default() };
        Ok(Planned::of(ReachPlanner { config }.plan(&task, robot)?))
    })
}

/// Creates an exploration planner (as [`wa_planner_reach`]). `WA_ERR_CANNOT_DO`: the centreline does not make a
/// tunnel, the depth is beyond its end or beyond the arm's reach, a section that must enter has less room than the
/// controller keeps (its safe distance, plus the sensing margin with `sensed` 1), or no sequence of shapes inside
/// the passage reaches the depth, or the approach from the start to the align shape is blocked (also round the
/// block). `WA_ERR_INVALID`: `sag` or `sensed` not 0 or 1, numbers not finite, or `start` values not finite or
/// without a physical shape. `WA_ERR_NULL`: `start` null with a count. `WA_ERR_SIZE`: `start_count` not the
/// actuator count. The controller is not given the tunnel as an obstacle by this call. The struct grew under
/// `WA_ABI_VERSION` 2: a caller built against an earlier layout (up to `max_speed`, or up to `sensed`) is still
/// accepted, the later fields taking their defaults (`sag` and `sensed` 0, the home shape).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_explore(
    controller: *mut WaController,
    task: *const WaExploreTask,
    out: *mut *mut WaPlanner,
) -> i32 {
    create(controller, task, out, |t, c| {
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
            start: start_shapes(c.controller.robot(), t.start, t.start_count, "WaExploreTask")?,
        };
        let (sag, sensed) = (flag(t.sag, "WaExploreTask.sag")?, flag(t.sensed, "WaExploreTask.sensed")?);
        let config = ExploreConfig { max_speed: t.max_speed, sag, ..ExploreConfig::default() }
            .keeping(c.controller.config(), sensed);
        Ok(Planned::of(ExplorePlanner { config }.plan(&task, c.controller.robot())?))
    })
}

/// Creates a grasp planner (as [`wa_planner_reach`]) for the object `task->object` (world frame).
///
/// The obstacles it plans around are the controller's: those it holds at this call (`wa_set_obstacles`, base
/// frame, where `wa_set_obstacle_pose` last put them; turned into the world frame with `task->base`), whether or
/// not the arm may touch them (`wa_set_obstacle_contact`). One among them that is the object itself (its kind and
/// dims, at its pose within 1 µm and 1 µrad), as a caller that gives the controller its objects while
/// `WaPlanStep::objects_are_obstacles` is 1 has it, is left out. Obstacles set later do not change the plan.
///
/// `WA_ERR_INVALID` (text in `wa_last_error(NULL, ..)`): a pose not finite, an unknown object kind, `mass` or
/// `friction` negative or not finite, `use_place` or `sag` not 0 or 1, a `place` not finite, `start` values not finite or
/// without a physical shape. `WA_ERR_NULL`: `start` null with a count. `WA_ERR_SIZE`: `start_count` not the
/// actuator count. `WA_ERR_CANNOT_DO` (`cannot do: cannot grasp "object": <reason>`): the wrapping sections are not
/// between 1 and the section count − 1, the object is too small or too large to wrap, out of reach, too heavy,
/// the approach is blocked, or it cannot be placed there.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_grasp(
    controller: *mut WaController,
    task: *const WaGraspTask,
    out: *mut *mut WaPlanner,
) -> i32 {
    create(controller, task, out, |t, c| {
        let robot = c.controller.robot();
        let task = grasp_task(t, robot, &c.obstacles)?;
        let sag = flag(t.sag, "WaGraspTask.sag")?;
        let config = GraspConfig { max_speed: t.max_speed, sag, ..GraspConfig::default() };
        let plan = GraspPlanner { config }.plan(&task, robot)?;
        let report = Some(grasp_report(plan.report()));
        Ok(Planned { plan: Box::new(plan), report })
    })
}

/// A task struct's 0-or-1 field `field` (`Struct.field`) as a flag; another value is refused, naming it.
fn flag(v: u32, field: &str) -> Result<bool, Refused> {
    match v {
        0 => Ok(false),
        1 => Ok(true),
        other => Err(format!("{field} = {other}: must be 0 or 1").into()),
    }
}

/// The Rust task of a caller's grasp task on `robot`, with the controller's `obstacles` (base frame) in the world
/// frame, less the object if it is among them.
fn grasp_task(t: &WaGraspTask, robot: &Robot, obstacles: &ObstacleSet) -> Result<GraspTask, Refused> {
    // The embedded object's size follows the same rule as a WaObstacle passed by pointer.
    if let Err(e) = declared_size(&t.object) {
        return Err(format!("object: {e}").into());
    }
    let body = obstacle_from_c(&t.object, "object")?;
    let base = base(&t.base)?;
    for (name, v) in [("mass", t.mass), ("friction", t.friction)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!("WaGraspTask.{name} = {v}: must be 0 or more and finite").into());
        }
    }
    let place = match flag(t.use_place, "WaGraspTask.use_place")? {
        false => None,
        true if t.place.iter().all(|v| v.is_finite()) => Some(Vector3::from(t.place)),
        true => return Err(format!("WaGraspTask.place = {:?}: must be finite", t.place).into()),
    };
    let start = start_shapes(robot, t.start, t.start_count, "WaGraspTask")?;
    let object_in_base = base.inverse() * body.pose;
    let obstacles = obstacles
        .entries()
        .iter()
        .map(|e| e.obstacle())
        .filter(|o| !same_body(o, &body.shape, &object_in_base))
        .map(|o| Obstacle { pose: base * o.pose, ..o.clone() })
        .collect();
    Ok(GraspTask {
        base,
        object: GraspObject { body, mass: t.mass, friction: t.friction },
        obstacles,
        sections: (t.sections > 0).then_some(t.sections as usize),
        start,
        squeeze: t.squeeze,
        lift: t.lift,
        hold: t.hold,
        place,
    })
}

/// Whether obstacle `o` is a body of `shape` at `pose` (within 1 µm and 1 µrad): the grasped object, given to the
/// controller too.
fn same_body(o: &Obstacle, shape: &ObstacleShape, pose: &Isometry3<f64>) -> bool {
    o.shape == *shape
        && (o.pose.translation.vector - pose.translation.vector).norm() <= 1e-6
        && o.pose.rotation.angle_to(&pose.rotation) <= 1e-6
}

/// Writes the report of a grasp planner's plan into `report` (its `size` must be one this library knows, else
/// `WA_ERR_SIZE`; only that much is written): the sections it wraps with, the wrap's enclosure and surface error,
/// the constraint residuals, the keyframe error, the load and the planner's time. `WA_ERR_INVALID` for a planner
/// that is not a grasp's (the planner's error text says so). The report is that of the plan made at creation; it
/// does not change as the plan runs.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_grasp_report(planner: *mut WaPlanner, report: *mut WaGraspReport) -> i32 {
    guard(|| {
        let Some(p) = (unsafe { planner.as_mut() }) else { return WA_ERR_NULL };
        if report.is_null() {
            p.set_error(format_args!("report: null pointer"));
            return WA_ERR_NULL;
        }
        let Some(r) = p.report else {
            p.set_error(format_args!("report: this planner is not a grasp's (only wa_planner_grasp reports one)"));
            return WA_ERR_INVALID;
        };
        match write_sized(report, &r) {
            Ok(()) => WA_OK,
            Err(e) => {
                p.set_error(format_args!("report: {e}"));
                WA_ERR_SIZE
            }
        }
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
        if let Some(x) = s.timed_out {
            p.timeouts = p.timeouts.saturating_add(1);
            p.last_timeout = Some((t, x));
        }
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

/// A phase that ran out of time before its end condition held, and what the plan decided
/// ([`wa_planner_timeouts`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct WaPhaseTimeout {
    /// The phase that ran out of time: a `WA_PHASE_*` value.
    pub phase: u32,
    /// `WA_DECISION_GO_ON` (the plan went on to its next phase) or `WA_DECISION_ABORT` (the task stopped there:
    /// the plan is done).
    pub decision: u32,
    /// `t` of the update at which it ran out, s.
    pub t: f64,
    /// How long the phase had run, s.
    pub after: f64,
    /// Its end condition's quantity when time ran out (explore align: the tip's distance from the point in
    /// front of the entrance, m, or its axis's angle from the centreline, rad, whichever missed more; insert:
    /// the depth the tip came short by, m; grasp: the largest distance of a section end from its planned place,
    /// m).
    pub value: f64,
    /// What it had to come within.
    pub tolerance: f64,
}

/// [`WaPhaseTimeout::decision`]: the plan went on to its next phase.
pub const WA_DECISION_GO_ON: u32 = 0;
/// [`WaPhaseTimeout::decision`]: the plan stopped the task.
pub const WA_DECISION_ABORT: u32 = 1;

/// How many phases have run out of time so far (0: none), or a negative code for a null handle; the last of them
/// is written to `last` if it is not null and one has. Allocation-free.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_planner_timeouts(planner: *const WaPlanner, last: *mut WaPhaseTimeout) -> i32 {
    guard(|| {
        let Some(p) = (unsafe { planner.as_ref() }) else { return WA_ERR_NULL };
        if let (Some((t, x)), Some(out)) = (p.last_timeout, unsafe { last.as_mut() }) {
            *out = WaPhaseTimeout {
                phase: x.phase as u32,
                decision: match x.decision {
                    Decision::GoOn => WA_DECISION_GO_ON,
                    Decision::Abort => WA_DECISION_ABORT,
                },
                t,
                after: x.after,
                value: x.value,
                tolerance: x.tolerance,
            };
        }
        p.timeouts.min(i32::MAX as u32) as i32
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `WaGraspTask` as its first callers compiled it (before the mass, friction, place and start).
    #[repr(C)]
    #[derive(Clone, Copy)]
    struct FirstGraspTask {
        size: u32,
        base: WaPose,
        object: WaObstacle,
        sections: u32,
        squeeze: f64,
        lift: f64,
        hold: f64,
        max_speed: f64,
    }

    /// The first layout is a prefix of today's, accepted by its size; a struct of exactly that many bytes reads
    /// as its fields with the later ones at their defaults.
    #[test]
    fn the_first_grasp_task_layout_is_a_prefix_read_with_defaults() {
        use std::mem::offset_of;
        let sizes = <WaGraspTask as SizedStruct>::SIZES;
        assert_eq!(sizes, &[size_of::<FirstGraspTask>(), offset_of!(WaGraspTask, sag), size_of::<WaGraspTask>()]);
        assert_eq!(offset_of!(FirstGraspTask, object), offset_of!(WaGraspTask, object));
        assert_eq!(offset_of!(FirstGraspTask, sections), offset_of!(WaGraspTask, sections));
        assert_eq!(offset_of!(FirstGraspTask, max_speed), offset_of!(WaGraspTask, max_speed));
        let object = WaObstacle { kind: crate::WA_CYLINDER, dims: [0.09, 0.1, 0.0], ..WaObstacle::default() };
        let first = FirstGraspTask {
            size: size_of::<FirstGraspTask>() as u32,
            base: IDENTITY,
            object,
            sections: 2,
            squeeze: 0.05,
            lift: 0.06,
            hold: 1.5,
            max_speed: 0.04,
        };
        let t = read_sized((&first as *const FirstGraspTask).cast::<WaGraspTask>()).unwrap();
        assert_eq!((t.sections, t.squeeze, t.lift, t.hold, t.max_speed), (2, 0.05, 0.06, 1.5, 0.04));
        assert_eq!((t.object.kind, t.object.dims), (crate::WA_CYLINDER, [0.09, 0.1, 0.0]));
        let d = WaGraspTask::default();
        assert_eq!((t.mass, t.friction, t.use_place, t.place), (d.mass, d.friction, d.use_place, d.place));
        assert!(t.start.is_null() && t.start_count == 0 && t.sag == 0);
    }

    /// Every field of the Rust report lands in its C field; the wrapping range becomes its first and last section.
    #[test]
    fn the_c_report_carries_the_rust_report() {
        let r = GraspReport {
            wrapping: 1..3,
            along: 0.01,
            enclosure: 5.0,
            surface_error: 0.002,
            violation: 1e-4,
            keyframe_error: 0.003,
            keyframe_violation: 2e-4,
            load: Some(0.4),
            iterations: 77,
            retracted: true,
            time: 0.25,
        };
        let c = grasp_report(&r);
        assert_eq!((c.size as usize, c.wrapping_first, c.wrapping_last), (size_of::<WaGraspReport>(), 1, 2));
        assert_eq!((c.iterations, c.retracted, c.has_load), (77, 1, 1));
        let values = [c.along, c.enclosure, c.surface_error, c.constraint_residual, c.keyframe_error];
        assert_eq!(values, [0.01, 5.0, 0.002, 1e-4, 0.003]);
        assert_eq!((c.keyframe_residual, c.load, c.planner_time), (2e-4, 0.4, 0.25));
        let c = grasp_report(&GraspReport { load: None, retracted: false, ..r });
        assert_eq!((c.has_load, c.load, c.retracted), (0, 0.0, 0));
    }
}
