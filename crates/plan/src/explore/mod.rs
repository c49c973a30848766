//! Explore a tunnel: *align* the tip in front of the entrance with its z axis (the camera axis) along the
//! centreline; *insert* by moving the tip target along the centreline at the task's speed; *dwell*; *retract* the
//! same way; *done*. Throughout (from the align on) the whole arm's backbone is asked onto the shapes planned for
//! each depth before the arm moved ([`insertion`]: the advance shared among the sections, every body the safe
//! distance from the wall): the align goes to the first of them, the shape the insertion starts from.
//!
//! Before them, if the way there is blocked, an *approach*: the align's own way (the tick's tasks pull every
//! backbone point straight toward the first shape's) is checked from the task's start, and where it would take
//! the body into the block (a hole in a block's underside whose edge stands between the straight arm's tip and the
//! mouth) the tick, whose QP is local, would stall against the block; the planner then routes the arm through one
//! or two other shapes (the start or the align shape retracted, the align shape backed off along the passage's
//! axis), each leg a straight move in shape space checked with the controller's proximity queries
//! (`path.rs`), and the approach tracks those legs before the align.
//!
//! Before the arm moves the planner refuses a depth it cannot reach: beyond the arm's length, past a section too
//! thick for the passage, where the insertion search finds no shape inside the passage, or whose approach no route
//! it tries keeps clear of the block ("cannot reach depth d").

mod insertion;

pub use insertion::InsertionReport;

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use wholearm_core::control::{Command, ControllerConfig, PointTarget, PoseTarget, ShapeTarget, TipCommand};
use wholearm_core::kinematics::{BackbonePoint, ChainState, Shape};
use wholearm_core::robot::{ArmState, Robot};
use wholearm_core::world::convert::to_isometry;

use crate::arm::{Arm, Clearances, inside_travel};
use crate::path::{self, MoveCheck, ease, lerp};
use crate::planner::{
    CannotDo, Decision, Observation, Phase, Plan, Planner, SearchReport, Stage, Step, TimedOut, not_negative, positive,
    start_shapes,
};
use crate::task::{ExploreTask, TunnelFrame};
use insertion::{Insertion, POINT_FRACTIONS, Passage};

/// Settings of the explore planner: when phases end, and how the backbone follows the tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExploreConfig {
    /// Largest tip speed commanded, m/s. Default 0.05.
    pub max_speed: f64,
    /// An approach leg (from the start, through a shape that goes round the block, to the align shape) ends when
    /// its time is up and every section end of the model is this close to the leg's, m. Default 0.01.
    pub approach_tolerance: f64,
    /// … or this long after its time is up (reported, [`TimedOut`], and the plan goes on to the next leg and
    /// the align, which judges the tip), s. Default 4.
    pub approach_overtime: f64,
    /// Align ends when the tip is this close to the point in front of the entrance, m. Default 0.003.
    pub align_position_tolerance: f64,
    /// … and its z axis this close to the centreline's direction, rad. Default 3°.
    pub align_angle_tolerance: f64,
    /// Align ends after this long beyond the time its way takes (the tip's distance from the point in front of
    /// the entrance when the align begins, at `max_speed`) in any case, s. Default 8: a far hole's align is not
    /// cut short while it closes in (`probe-hole.toml`'s holes 0.58–0.59 m out were aborted at 8 s, 3–6 cm off
    /// and closing at the speed limit, when the limit did not count the way). A timed-out align is reported
    /// ([`TimedOut`]) and goes on to insert only if the tip is within `align_go_on` of the passage's radial room (its radius less the
    /// distal body's) from the point in front of the entrance and its axis within three times the angle
    /// tolerance; otherwise the exploration is aborted before the tip goes in.
    pub align_timeout: f64,
    /// Of the passage's radial room, how far off the entrance point a timed-out align may be and still go on.
    /// Default 0.5.
    pub align_go_on: f64,
    /// Insert ends when the tip is this close to the commanded depth, m. Default 0.001.
    pub depth_tolerance: f64,
    /// … or this long after the insertion should have arrived (depth plus standoff over speed), s. Default 6.
    /// A timed-out insert is reported ([`TimedOut`]: the depth it came short by) and goes on to dwell and retract:
    /// the way back out.
    pub insert_overtime: f64,
    /// How long the tip dwells at depth, s. Default 0.5.
    pub dwell: f64,
    /// After the retraction target is back in front of the entrance, how long before done (at least), s.
    /// Default 0.5.
    pub retract_settle: f64,
    /// Weight of the tip orientation against its position. Default 0.3.
    pub orientation_weight: f64,
    /// How far the insertion's target may run ahead of the tip's depth, m. Default 0.01.
    pub leash: f64,
    /// Weight of each planned backbone point (two per section: its middle and its end). Default 0.5.
    pub follow_weight: f64,
    /// The controller's safe distance ([`wholearm_core::control::CollisionConfig::safe_distance`]), m: a section
    /// whose body must enter the passage needs this much room around it. Default 0.01 (the controller's default).
    pub safe_distance: f64,
    /// What the controller adds to its safe distance while sensors shape its estimate
    /// ([`wholearm_core::control::sensing::SensingConfig::margin`]), m; 0 without sensors. A section that must
    /// enter the passage needs the safe distance and this margin around it, and the insertion is planned to keep
    /// both (the tick's collision rows do). Default 0.
    pub sensing_margin: f64,
    /// Of every actuator's travel, and of every section's curvature and length range, the fraction the planned
    /// insertion keeps free at the limits (the controller slows a rate toward a limit inside its influence margin,
    /// [`wholearm_core::control::config::LimitConfig::influence_fraction`], so a plan at a limit lags). Default
    /// 0.02 (as the grasp plan's travel margin: 0.05 refused passages the arm reaches on its last few percent of
    /// length).
    pub limit_margin: f64,
    /// The least clearance of the body from the passage's wall a planned insertion may keep where no shape keeps
    /// the safe distance, m (the tick then holds the body as far out as it can). Default 0.005.
    pub least_clearance: f64,
    /// Whether the arm sags under gravity (a soft arm: the compliant plant, a real pneumatic arm) and the tick's
    /// tasks are measured on the controller's model (no sensors shape its estimate). The insertion's shapes are then
    /// planned as the body's sagged equilibrium, and the tick is asked for the shapes that sag into them
    /// (`Robot::sag_fitted`; the limits bind those), as the grasp plan does ([`crate::GraspConfig::sag`]); the
    /// phases judge the tip by the model less that command's offset. With sensors, leave it off: the tasks are then
    /// measured on the sensed arm, which is to be at the planned shapes. Default false.
    pub sag: bool,
}

impl Default for ExploreConfig {
    fn default() -> Self {
        ExploreConfig {
            max_speed: 0.05,
            approach_tolerance: 0.01,
            approach_overtime: 4.0,
            align_position_tolerance: 0.003,
            align_angle_tolerance: 3f64.to_radians(),
            align_timeout: 8.0,
            align_go_on: 0.5,
            depth_tolerance: 0.001,
            insert_overtime: 6.0,
            dwell: 0.5,
            retract_settle: 0.5,
            orientation_weight: 0.3,
            leash: 0.01,
            follow_weight: 0.5,
            safe_distance: 0.01,
            sensing_margin: 0.0,
            limit_margin: 0.02,
            least_clearance: 0.005,
            sag: false,
        }
    }
}

impl ExploreConfig {
    /// This configuration with the clearance `controller` keeps from the wall: its safe distance, and with sensors
    /// in the loop (`sensed`) its sensing margin too.
    pub fn keeping(self, controller: &ControllerConfig, sensed: bool) -> Self {
        let sensing_margin = if sensed { controller.sensing.margin } else { 0.0 };
        ExploreConfig { safe_distance: controller.collision.safe_distance, sensing_margin, ..self }
    }

    /// The clearance the tick keeps from the wall: the safe distance plus the sensing margin, m.
    pub fn kept_distance(&self) -> f64 {
        self.safe_distance + self.sensing_margin
    }

    /// [`ExploreConfig::kept_distance`] in words, for a refusal.
    fn describe_kept_distance(&self) -> String {
        if self.sensing_margin > 0.0 {
            format!(
                "the {:.1} mm the controller keeps with sensors in the loop (the safe distance {:.1} mm and the \
                 sensing margin {:.1} mm)",
                self.kept_distance() * 1e3,
                self.safe_distance * 1e3,
                self.sensing_margin * 1e3
            )
        } else {
            format!("the safe distance {:.1} mm", self.safe_distance * 1e3)
        }
    }
}

/// Plans explorations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExplorePlanner {
    /// Its settings.
    pub config: ExploreConfig,
}

/// An exploration in progress.
#[derive(Clone, Debug)]
pub struct ExplorePlan {
    config: ExploreConfig,
    task: ExploreTask,
    frame: TunnelFrame,
    /// Base to world (the inverse of world to base, as the tip is measured in the base frame).
    base_to_world: Isometry3<f64>,
    /// Tunnel frame to base.
    tunnel_to_base: Isometry3<f64>,
    stage: Stage,
    /// The commanded depth, m.
    depth: f64,
    /// The passage's radial room around the distal section: its radius less the body's, m.
    room: f64,
    /// The planned shapes, from the align point to the depth.
    insertion: Insertion,
    /// The way from the start to the align shape where the straight move is blocked (no legs: the align goes
    /// there straight).
    approach: Approach,
    /// How long the align may take, s: set when it begins ([`ExploreConfig::align_timeout`]).
    align_limit: Option<f64>,
}

/// The approach: moves in shape space from the start through shapes that go round the block to the align shape
/// (the first keyframe), each eased over its duration and tracked as the backbone's points and the tip's pose.
#[derive(Clone, Debug)]
struct Approach {
    legs: Vec<Leg>,
    /// The leg under way.
    current: usize,
    /// When it began, s (`None`: at the first update).
    since: Option<f64>,
    /// The commanded shapes the leg starts from.
    from: Vec<Shape>,
    /// The shapes commanded now and their chain (kept: an update allocates nothing).
    reference: Vec<Shape>,
    chain: ChainState,
}

/// One move of the approach.
#[derive(Clone, Debug)]
struct Leg {
    /// The shapes commanded at its end (on an arm that sags, what sags into the planned ones).
    command: Vec<Shape>,
    /// Their section ends, base frame (the arrival check).
    ends: Vec<Vector3<f64>>,
    /// How long it takes, s.
    duration: f64,
}

/// How far beyond the align point (m, along the passage's axis) the approach's backed-off shapes put the tip.
const BACKS: [f64; 3] = [0.1, 0.2, 0.3];

/// A leg is timed for its farthest-moving point to go at this times the plan's `max_speed` on average: the eased
/// profile's peak (1.5 × the mean) then asks a little more than the tick's speed limit, which clamps it, and the
/// arm, lagging at mid-leg, arrives as the reference slows down. Timed for the peak instead (1), the approaches of
/// `scenarios/probes/probe-hole.toml` took 13–20 s of their 20 s; at 1.5, 8–12 s (2.5 saved 1–1.5 s more).
const LEG_SPEEDUP: f64 = 1.5;

/// Pieces of a leg along which its duration is measured.
const LEG_STEPS: usize = 8;

impl Approach {
    /// The legs from `start` (commanded) through `vias` (planned) to `goal` (commanded) on `arm`, at `speed`; no
    /// legs for `None` (the align goes straight to the goal).
    fn new(arm: &Arm, start: &[Shape], vias: Option<&[Vec<Shape>]>, goal: &[Shape], speed: f64) -> Approach {
        let mut legs: Vec<Leg> = Vec::new();
        let mut from = start.to_vec();
        if let Some(vias) = vias {
            let commands = vias.iter().map(|v| {
                let mut command = Vec::new();
                arm.fitted_command(v, &mut command);
                command
            });
            for command in commands.chain(std::iter::once(goal.to_vec())) {
                let duration = path::duration(&from, &command, |_| LEG_SPEEDUP * speed, LEG_STEPS);
                legs.push(Leg { ends: path::section_ends(&command), duration, command: command.clone() });
                from = command;
            }
        }
        Approach {
            legs,
            current: 0,
            since: None,
            from: start.to_vec(),
            reference: start.to_vec(),
            chain: ChainState::new(start),
        }
    }
}

/// The rotation that turns the tip's z axis onto `dir` by the smallest angle, applied to the tip's orientation:
/// the target orientation that aligns the camera axis and leaves the roll alone.
fn aim(tip: &UnitQuaternion<f64>, dir: &Vector3<f64>) -> UnitQuaternion<f64> {
    let z = tip * Vector3::z();
    let turn = UnitQuaternion::rotation_between(&z, dir)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&(tip * Vector3::x_axis()), std::f64::consts::PI));
    turn * tip
}

impl Planner for ExplorePlanner {
    type Task = ExploreTask;
    type Plan = ExplorePlan;

    fn plan(&self, task: &ExploreTask, robot: &Robot) -> Result<ExplorePlan, CannotDo> {
        let c = self.config;
        positive(&[("max_speed", c.max_speed), ("the insertion speed", task.speed), ("the depth", task.depth)])?;
        not_negative("the standoff", task.standoff, " m")?;
        let frame = TunnelFrame::new(&task.tunnel)?;
        if task.depth > frame.deepest() {
            return Err(CannotDo::new(format!(
                "the depth {} m is beyond the end of tunnel \"{}\" ({:.4} m from its entrance)",
                short(task.depth),
                task.tunnel.name,
                frame.deepest()
            )));
        }
        let world_to_base = task.base.inverse();
        let room = frame.radius() - robot.sections.last().map_or(0.0, |s| s.body_radius);
        not_negative("safe_distance", c.safe_distance, " m")?;
        not_negative("sensing_margin", c.sensing_margin, " m")?;
        let longest = robot.sections.iter().map(|s| s.length.max).sum();
        reachable_depth(task, &frame, robot, longest, &c)?;
        let tunnel_to_base = world_to_base * *frame.pose();
        not_negative("limit_margin", c.limit_margin, "")?;
        not_negative("least_clearance", c.least_clearance, " m")?;
        let (insertion, approach) = plan_insertion(task, &frame, robot, tunnel_to_base, &c)?;
        let first = if approach.legs.is_empty() { Phase::Align } else { Phase::Approach };
        Ok(ExplorePlan {
            config: c,
            tunnel_to_base,
            frame,
            base_to_world: world_to_base.inverse(),
            task: task.clone(),
            stage: Stage::new(first),
            depth: -task.standoff,
            room,
            insertion,
            approach,
            align_limit: None,
        })
    }
}

/// The insertion's shapes from the align point to the depth and the approach to them from the start, or "cannot
/// reach depth d" where the search stopped or the approach is blocked.
fn plan_insertion(
    task: &ExploreTask,
    frame: &TunnelFrame,
    robot: &Robot,
    tunnel_to_base: Isometry3<f64>,
    c: &ExploreConfig,
) -> Result<(Insertion, Approach), CannotDo> {
    let world_to_base = task.base.inverse();
    let arm = Arm::new(robot, &world_to_base).with_margin(c.limit_margin.min(0.45)).sagging(c.sag, None);
    let clearances = |d: f64| {
        Clearances::new(std::slice::from_ref(&task.tunnel), None, &world_to_base, d)
            .map(Clearances::measured_as_controller)
            .map_err(CannotDo::new)
    };
    let (clear, closest) = (clearances(c.kept_distance())?, clearances(c.least_clearance)?);
    let spare = robot
        .sections
        .iter()
        .map(|s| (0.5 * (frame.radius() - s.body_radius - c.kept_distance())).clamp(0.0, insertion::SPARE))
        .collect();
    let passage = Passage { frame, tunnel_to_base, base_to_world: task.base, clear: &clear, closest: &closest, spare };
    let start = start_shapes(task.start.as_deref(), robot)?;
    let search_start: Vec<_> = robot.sections.iter().map(|s| Shape::straight(s.length.mid())).collect();
    let span = (-task.standoff, task.depth);
    let cannot = |depth: f64, why: &str| {
        CannotDo::new(format!(
            "cannot reach depth {} m in tunnel \"{}\": at {depth:.3} m {why}",
            short(task.depth),
            task.tunnel.name,
        ))
    };
    let mut insertion = Insertion::plan(&arm, &passage, span, &search_start, &insertion::SQP, c.least_clearance)
        .map_err(|b| cannot(b.depth, &b.why))?;
    let vias = approach_vias(&arm, &passage, &mut insertion, robot, &start, c).map_err(|why| {
        CannotDo::new(format!("cannot reach depth {} m in tunnel \"{}\": {why}", short(task.depth), task.tunnel.name))
    })?;
    let approach = Approach::new(&arm, &start, vias.as_deref(), insertion.first_command(), c.max_speed);
    Ok((insertion, approach))
}

/// How far from either end of its travel (fraction) a retracted shape keeps every actuator: just outside the tick's
/// limit influence margin ([`wholearm_core::control::config::LimitConfig::influence_fraction`], 0.05 by default),
/// inside which the tick slows a rate toward the limit and the arm would arrive late. (At 0.1, `probe-hole`'s
/// instance 3 found no route: octarm's length is not linear in its pressure.)
const RETRACTED: f64 = 0.06;

/// `shapes` with every section as short as its actuators allow at its curvature and bending direction, keeping
/// [`RETRACTED`] of their travel from either end (so that the tick, which slows a rate inside its limit margin,
/// still arrives there); `None` if some section cannot be bent so at any length.
fn shortened(robot: &Robot, shapes: &[Shape]) -> Option<Vec<Shape>> {
    const STEPS: usize = 32;
    let mut out: Vec<Shape> = robot.sections.iter().map(|s| Shape::straight(s.length.mid())).collect();
    let mut actuators = vec![0.0; robot.actuator_count()];
    for (i, (sec, shape)) in robot.sections.iter().zip(shapes).enumerate() {
        let polar = shape.to_polar();
        (0..=STEPS).find(|&j| {
            let s = sec.length.min + (sec.length.max - sec.length.min) * j as f64 / STEPS as f64;
            out[i] = Shape::from_polar(s, polar.kappa, polar.phi);
            inside_travel(robot, &out, &mut actuators, RETRACTED)
        })?;
    }
    Some(out)
}

/// How the approach from `start` goes to the insertion's first keyframe: `None` if the straight move in shape
/// space keeps the clearance the tick keeps (or, from a start already nearer, comes no nearer), or if the align's
/// own way (every sampled point straight to its place in space) keeps the body out of the block (within the safe
/// distance the tick's rows slide it along the surface; into the block, its local QP stalls there): the align goes
/// there itself, the tick choosing the way. Else the quickest of the ways the check passes through one or two of:
/// the start and the align shape retracted (the start with a fifth of its curvature; [`shortened`]), and the align
/// shape backed off along the passage's axis ([`BACKS`]), every leg keeping that clearance; or the straight move
/// itself, tracked, if it keeps the least clearance. `Some`: the shapes to pass through (none: the straight move,
/// tracked). `Err`: why none does.
fn approach_vias(
    arm: &Arm,
    passage: &Passage,
    insertion: &mut Insertion,
    robot: &Robot,
    start: &[Shape],
    c: &ExploreConfig,
) -> Result<Option<Vec<Vec<Shape>>>, String> {
    let goal = insertion.first_planned().to_vec();
    let (at_start, _) = passage.clear.worst(&ChainState::new(start), &arm.radii, &|_| None);
    let floor = at_start.min(0.0);
    let check = MoveCheck { clear: passage.clear, radii: &arm.radii, object_clear: &|_| None, floor };
    let Err((d, what)) = check.check(start, &goal, false) else {
        return Ok(None);
    };
    // The align's own way (every sampled point on its straight line to the goal's, as its tasks ask) need only
    // keep out of the block (or, from a start inside it, go no deeper): within the safe distance the tick's rows
    // slide the body along the surface.
    if check.straight_in_space(start, &goal) >= (-c.kept_distance()).min(at_start) - 1e-4 {
        return Ok(None);
    }
    // Retracted: the start with a fifth of its curvature and the align shape, each as short as the actuators
    // allow (a shape they cannot take is no way the arm goes).
    let fifth: Vec<Shape> = start.iter().map(|s| Shape { s: s.s, kx: 0.2 * s.kx, ky: 0.2 * s.ky }).collect();
    let mut vias: Vec<Vec<Shape>> =
        [fifth.as_slice(), goal.as_slice()].into_iter().filter_map(|s| shortened(robot, s)).collect();
    vias.extend(insertion.backed_off(arm, passage, &BACKS, &insertion::SQP));
    let speed = c.max_speed;
    let time = |route: &[usize]| {
        let stops: Vec<&[Shape]> =
            std::iter::once(start).chain(route.iter().map(|&i| vias[i].as_slice())).chain([goal.as_slice()]).collect();
        stops.windows(2).map(|w| path::duration(w[0], w[1], |_| speed, LEG_STEPS)).sum::<f64>()
    };
    let mut routes = check.routes(start, &goal, &vias, 2);
    let least = MoveCheck { clear: passage.closest, ..check };
    if least.check(start, &goal, false).is_ok() {
        routes.push(Vec::new());
    }
    let quickest = routes.into_iter().map(|r| (time(&r), r)).min_by(|a, b| a.0.total_cmp(&b.0));
    let Some((_, route)) = quickest else {
        return Err(format!(
            "blocked: the approach from the start to the align shape ({} m before the entrance) brings {what} \
             {:.1} mm inside {}, also through a retracted or a backed-off shape",
            short(-insertion.first_depth()),
            (floor - d) * 1e3,
            c.describe_kept_distance()
        ));
    };
    Ok(Some(route.into_iter().map(|i| vias[i].clone()).collect()))
}

/// A length as a message shows it: to 0.1 mm, no trailing zeros (a drawn 0.16661638 m reads 0.1666 m, a written
/// 0.16 m as written).
fn short(metres: f64) -> f64 {
    (metres * 1e4).round() / 1e4
}

/// Refuses a depth the arm cannot reach whatever its shape: its backbone, at its longest, is shorter than the
/// straight line from its base to the entrance plus the centreline from the entrance to the depth (the shortest
/// path the tip can take there), or a section that must enter the passage (the sections from the tip back, at
/// their longest, until they cover the depth) has less room around its body than the controller's safe distance.
/// `longest` is the arm's backbone at its longest, m.
fn reachable_depth(
    task: &ExploreTask,
    frame: &TunnelFrame,
    robot: &Robot,
    longest: f64,
    c: &ExploreConfig,
) -> Result<(), CannotDo> {
    let safe = c.kept_distance();
    let (entrance, _) = frame.point_at(0.0);
    let entrance = frame.pose() * Point3::from(entrance);
    let to_entrance = (entrance.coords - task.base.translation.vector).norm();
    let reach = longest - to_entrance;
    if task.depth > reach {
        return Err(CannotDo::new(format!(
            "cannot reach depth {} m in tunnel \"{}\": the arm is at most {longest:.3} m long and the entrance is \
             {to_entrance:.3} m from its base, so its tip reaches at most {:.3} m in",
            short(task.depth),
            task.tunnel.name,
            reach.max(0.0)
        )));
    }
    // The sections that enter: from the tip back over the depth (at their longest: the fewest that can).
    let mut inside = 0.0;
    for (i, s) in robot.sections.iter().enumerate().rev() {
        let room = frame.radius() - s.body_radius;
        if room < safe {
            return Err(CannotDo::new(format!(
                "cannot reach depth {} m in tunnel \"{}\": section {i}'s body (radius {} m) must enter its passage \
                 (radius {} m), which leaves it {:.2} mm of room, less than {}",
                short(task.depth),
                task.tunnel.name,
                short(s.body_radius),
                short(frame.radius()),
                room * 1e3,
                c.describe_kept_distance()
            )));
        }
        inside += s.length.max;
        if inside >= task.depth {
            break;
        }
    }
    Ok(())
}

impl ExplorePlan {
    /// The tunnel being explored.
    pub fn tunnel(&self) -> &TunnelFrame {
        &self.frame
    }

    /// The depth the tip is commanded to now, m from the entrance.
    pub fn commanded_depth(&self) -> f64 {
        self.depth
    }

    /// Its settings.
    pub fn config(&self) -> &ExploreConfig {
        &self.config
    }

    /// How the insertion's search went: keyframes, their largest tip error and constraint residual, the planned
    /// body's smallest clearance beyond the safe distance.
    pub fn insertion(&self) -> InsertionReport {
        self.insertion.report()
    }

    /// Centreline point and tangent at depth δ from the entrance, base frame.
    fn at(&self, delta: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (p, d) = self.frame.point_at(delta);
        ((self.tunnel_to_base * Point3::from(p)).coords, self.tunnel_to_base.rotation * d)
    }

    /// Where the model's (the controller's) tip is to be for the tip at depth δ on the centreline, and its axis,
    /// base frame: the centreline's point and tangent, moved by what the arm's sag asks of the command.
    fn commanded_at(&self, delta: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (p, d) = self.at(delta);
        let (sag, turn) = self.insertion.sag_at(delta);
        (p + sag, turn * d)
    }
}

impl ExplorePlan {
    /// Moves the approach on when its leg's time is up and the model's section ends are at the leg's (or it is
    /// overdue: reported, and the next leg starts from where the arm is); after the last leg, the align. The
    /// overdue leg, if one was.
    fn approach_arrived(&mut self, state: &ArmState, t: f64) -> Option<TimedOut> {
        let c = self.config;
        let a = &mut self.approach;
        let since = *a.since.get_or_insert(t);
        let leg = &a.legs[a.current];
        let in_leg = t - since;
        if in_leg < leg.duration {
            return None;
        }
        let chain = state.chain();
        let worst = (0..leg.ends.len())
            .map(|i| (chain.frame(i + 1).translation.vector - leg.ends[i]).norm())
            .fold(0.0, f64::max);
        let overdue = in_leg > leg.duration + c.approach_overtime;
        if worst >= c.approach_tolerance && !overdue {
            return None;
        }
        let timed_out = (worst >= c.approach_tolerance).then_some(TimedOut {
            phase: Phase::Approach,
            after: in_leg,
            quantity: "the largest distance of a section end from the approach leg's",
            unit: "m",
            value: worst,
            tolerance: c.approach_tolerance,
            decision: Decision::GoOn,
        });
        a.from.clone_from(&leg.command);
        a.current += 1;
        a.since = Some(t);
        if a.current == a.legs.len() {
            self.stage.enter(Phase::Align, t);
        }
        timed_out
    }

    /// The approach's command at `t`: the leg's shapes eased from its start to its end, as the backbone's points
    /// (every section's middle and end), the tip's pose and every section's length.
    fn approach_command(&mut self, t: f64, command: &mut Command) {
        let c = self.config;
        let a = &mut self.approach;
        let leg = &a.legs[a.current];
        let tau = ease((t - a.since.unwrap_or(t)) / leg.duration);
        lerp(&a.from, &leg.command, tau, &mut a.reference);
        a.chain.update(&a.reference);
        command.tip = TipCommand::Pose(PoseTarget {
            max_speed: c.max_speed,
            orientation_weight: c.orientation_weight,
            ..PoseTarget::new(to_isometry(a.chain.tip()))
        });
        let per = POINT_FRACTIONS.len();
        for j in 0..a.reference.len() * per - 1 {
            let at = BackbonePoint { section: j / per, fraction: POINT_FRACTIONS[j % per] };
            command.points.push(PointTarget {
                weight: c.follow_weight,
                max_speed: c.max_speed,
                ..PointTarget::new(at, a.chain.point(at).translation.vector)
            });
        }
        for (i, shape) in a.reference.iter().enumerate() {
            command.shapes.push(ShapeTarget::new(i).length(shape.s));
        }
    }
}

impl Plan for ExplorePlan {
    fn search(&self) -> Option<SearchReport> {
        let r = self.insertion.report();
        Some(SearchReport { iterations: r.iterations, violation: r.violation, time: r.time })
    }

    fn update(&mut self, o: &Observation, command: &mut Command) -> Step {
        crate::clear(command);
        let c = self.config;
        let (t, state) = (o.t, o.state);
        let ExploreTask { depth, speed: insert_speed, standoff, .. } = self.task;
        let tip = to_isometry(state.chain().tip());
        let in_phase = t - self.stage.since;
        // The model's tip less what the sag asks of it: where the body's tip is, as planned.
        let tip_depth = {
            let body_tip = tip.translation.vector - self.insertion.sag_at(self.depth).0;
            let world = (self.base_to_world * Point3::from(body_tip)).coords;
            self.frame.depth_of(&world)
        };
        let mut timed_out = None;
        match self.stage.phase {
            Phase::Approach => timed_out = self.approach_arrived(state, t),
            Phase::Align => {
                self.depth = -standoff;
                let (p, d) = self.commanded_at(-standoff);
                let off = (tip.translation.vector - p).norm();
                let angle = (tip.rotation * Vector3::z()).angle(&d);
                if off < c.align_position_tolerance && angle < c.align_angle_tolerance {
                    self.stage.enter(Phase::Insert, t);
                } else if in_phase > *self.align_limit.get_or_insert(c.align_timeout + off / c.max_speed) {
                    let go_on = off <= c.align_go_on * self.room && angle < 3.0 * c.align_angle_tolerance;
                    let decision = if go_on { Decision::GoOn } else { Decision::Abort };
                    // The larger miss, position or angle, as a fraction of its tolerance names the shortfall.
                    let (quantity, unit, value, tolerance) =
                        if off / c.align_position_tolerance >= angle / c.align_angle_tolerance {
                            (
                                "the tip's distance from the point in front of the entrance",
                                "m",
                                off,
                                c.align_position_tolerance,
                            )
                        } else {
                            ("the angle of the tip's axis from the centreline", "rad", angle, c.align_angle_tolerance)
                        };
                    timed_out = Some(TimedOut {
                        phase: Phase::Align,
                        after: in_phase,
                        quantity,
                        unit,
                        value,
                        tolerance,
                        decision,
                    });
                    self.stage.enter(if go_on { Phase::Insert } else { Phase::Done }, t);
                }
            }
            Phase::Insert => {
                // The target runs ahead of the tip by at most the leash: an arm slowed near its limits is asked for
                // the shape of where its tip is, not of where the schedule has got to.
                let scheduled = -standoff + insert_speed * in_phase;
                self.depth = scheduled.min(tip_depth + c.leash).max(self.depth).min(depth);
                if tip_depth >= depth - c.depth_tolerance {
                    self.stage.enter(Phase::Dwell, t);
                } else if in_phase > (depth + standoff) / insert_speed + c.insert_overtime {
                    timed_out = Some(TimedOut {
                        phase: Phase::Insert,
                        after: in_phase,
                        quantity: "the depth the tip came short by",
                        unit: "m",
                        value: depth - tip_depth,
                        tolerance: c.depth_tolerance,
                        decision: Decision::GoOn,
                    });
                    self.stage.enter(Phase::Dwell, t);
                }
            }
            Phase::Dwell if in_phase > c.dwell => self.stage.enter(Phase::Retract, t),
            Phase::Retract => {
                self.depth = (depth - insert_speed * in_phase).max(-standoff);
                if self.depth <= -standoff && in_phase > c.retract_settle {
                    self.stage.enter(Phase::Done, t);
                }
            }
            _ => {}
        }
        if self.stage.phase == Phase::Approach {
            self.approach_command(t, command);
            return Step { phase: self.stage.phase, objects_are_obstacles: true, timed_out };
        }
        // In front of the entrance the tip's axis along the centreline; inside, the planned one (the shapes that
        // keep the body clear need not point the tip exactly along the passage).
        let (p, d) = self.commanded_at(self.depth);
        let axis = if self.stage.phase == Phase::Align { d } else { self.insertion.axis_at(self.depth) };
        let target = Isometry3::from_parts(p.into(), aim(&tip.rotation, &axis));
        command.tip = TipCommand::Pose(PoseTarget {
            max_speed: c.max_speed,
            orientation_weight: c.orientation_weight,
            ..PoseTarget::new(target)
        });
        // The whole backbone onto the shape planned for the commanded depth (the tip is the pose task's); while
        // aligning, the first planned shape.
        if self.stage.phase != Phase::Done {
            let per = POINT_FRACTIONS.len();
            for j in 0..self.insertion.point_count() - 1 {
                let at = BackbonePoint { section: j / per, fraction: POINT_FRACTIONS[j % per] };
                command.points.push(PointTarget {
                    weight: c.follow_weight,
                    max_speed: c.max_speed,
                    ..PointTarget::new(at, self.insertion.point_at(self.depth, j))
                });
            }
            // Each section's share of the advance, as planned: the tick, left to itself, extends the distal section
            // first (the cheapest motion) until its travel ends.
            for i in 0..self.insertion.sections() {
                command.shapes.push(ShapeTarget::new(i).length(self.insertion.length_at(self.depth, i)));
            }
        }
        Step { phase: self.stage.phase, objects_are_obstacles: true, timed_out }
    }

    fn phase(&self) -> Phase {
        self.stage.phase
    }

    fn reserve(&self, command: &mut Command) {
        let most = self.insertion.point_count();
        command.points.reserve(most.saturating_sub(command.points.len()));
        let sections = self.insertion.sections();
        command.shapes.reserve(sections.saturating_sub(command.shapes.len()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wholearm_core::actuation::Actuation;
    use wholearm_core::kinematics::ChainState;
    use wholearm_core::robot::ArmState;
    use wholearm_core::world::{Obstacle, ObstacleShape, Tunnel};

    fn octarm() -> Robot {
        Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap()
    }

    /// A straight hole along world z whose align point is `off` beside the tip of the arm at `state` (the base at
    /// the world's origin), its axis along the tip's.
    fn hole_beside(state: &ArmState, off: f64, standoff: f64) -> ExploreTask {
        let tip = to_isometry(state.chain().tip());
        assert!((tip.rotation * Vector3::z()).angle(&Vector3::z()) < 1e-9, "the arm starts straight up");
        let half = Vector3::new(0.2, 0.2, 0.08);
        let centre = tip.translation.vector + Vector3::new(off, 0.0, standoff + half.z);
        let tunnel = Tunnel {
            block_half_extents: half,
            centreline: vec![Vector3::new(0.0, 0.0, -0.15), Vector3::new(0.0, 0.0, 0.15)],
            radius: 0.055,
        };
        ExploreTask {
            base: Isometry3::identity(),
            tunnel: Obstacle {
                name: "hole".into(),
                shape: ObstacleShape::Tunnel(tunnel),
                pose: Isometry3::translation(centre.x, centre.y, centre.z),
            },
            depth: 0.08,
            speed: 0.02,
            standoff,
            start: None,
        }
    }

    /// Runs the plan on an arm that never moves until `until` s, ticking at 100 Hz: the ticks that timed out.
    fn timeouts(plan: &mut ExplorePlan, state: &ArmState, until: f64) -> Vec<(f64, TimedOut, Phase)> {
        let mut command = Command::default();
        let mut out = Vec::new();
        for k in 0..=(until * 100.0) as usize {
            let t = k as f64 * 0.01;
            let step = plan.update(&Observation { t, state, object: None, estimate: None }, &mut command);
            if let Some(x) = step.timed_out {
                out.push((t, x, step.phase));
            }
        }
        out
    }

    /// A depth beyond what the arm's longest backbone reaches past the entrance is refused before the arm moves,
    /// naming the lengths; one just within it is planned; a passage narrower than the body that must enter it is
    /// refused naming the section.
    #[test]
    fn a_depth_the_arm_cannot_reach_is_refused_with_the_reason() {
        let robot = octarm();
        let state = ArmState::new(&robot).unwrap();
        let hole = hole_beside(&state, 0.0, 0.03);
        let longest: f64 = robot.sections.iter().map(|s| s.length.max).sum();
        let frame = TunnelFrame::new(&hole.tunnel).unwrap();
        let entrance = (frame.pose() * Point3::from(frame.point_at(0.0).0)).coords.norm();
        let planner = ExplorePlanner::default();
        // The block is 0.16 m deep: the hole goes 0.16 m in; this one is out of reach only by the arm's length.
        let long = Tunnel {
            centreline: vec![Vector3::new(0.0, 0.0, -0.15), Vector3::new(0.0, 0.0, 0.08)],
            block_half_extents: Vector3::new(0.2, 0.2, 0.08),
            radius: 0.055,
        };
        let mut far = hole.clone();
        far.tunnel.shape = ObstacleShape::Tunnel(long);
        far.tunnel.pose.translation.vector.z += (longest - entrance) - 0.05;
        far.depth = 0.1;
        let err = planner.plan(&far, &robot).unwrap_err().to_string();
        assert!(err.contains("cannot reach depth 0.1 m") && err.contains(&format!("{longest:.3} m long")), "{err}");
        assert!(err.contains("reaches at most 0.050 m in"), "{err}");
        // A drawn depth reads to 0.1 mm, not to its last digit.
        far.depth = 0.10006638301677512;
        let err = planner.plan(&far, &robot).unwrap_err().to_string();
        assert!(err.contains("cannot reach depth 0.1001 m in"), "{err}");
        // Within it (less the 2 % of each range the planned insertion keeps from the limits): planned.
        far.depth = 0.035;
        assert!(planner.plan(&far, &robot).is_ok());
        let ObstacleShape::Tunnel(t) = &mut far.tunnel.shape else { unreachable!() };
        t.radius = 0.03;
        let err = planner.plan(&far, &robot).unwrap_err().to_string();
        assert!(err.contains("section 2's body (radius 0.032 m)") && err.contains("passage (radius 0.03 m)"), "{err}");
        // Room for the body, but not the safe distance: 3 mm against 10 mm.
        let ObstacleShape::Tunnel(t) = &mut far.tunnel.shape else { unreachable!() };
        t.radius = 0.035;
        let err = planner.plan(&far, &robot).unwrap_err().to_string();
        assert!(err.contains("3.00 mm of room, less than the safe distance 10.0 mm"), "{err}");
        let lax = ExplorePlanner { config: ExploreConfig { safe_distance: 0.002, ..ExploreConfig::default() } };
        assert!(lax.plan(&far, &robot).is_ok(), "a smaller safe distance lets it in");
        // With sensors in the loop the tick keeps their margin too: 3 mm of room against 2 + 2 mm.
        let sensed = ExploreConfig { safe_distance: 0.002, sensing_margin: 0.002, ..ExploreConfig::default() };
        let err = ExplorePlanner { config: sensed }.plan(&far, &robot).unwrap_err().to_string();
        assert!(
            err.contains(
                "3.00 mm of room, less than the 4.0 mm the controller keeps with sensors in the loop (the safe \
                          distance 2.0 mm and the sensing margin 2.0 mm)"
            ),
            "{err}"
        );
    }

    /// An align that runs out of time is reported with its shortfall; it goes on to insert when the tip is well
    /// inside the passage's room, and aborts (done, never inserting) when it is not; an insert that runs out of
    /// time is reported with the depth it came short by and goes on to the way back out.
    #[test]
    fn a_phase_that_runs_out_of_time_is_reported_and_decided() {
        let robot = octarm();
        let state = ArmState::new(&robot).unwrap();
        let c = ExploreConfig::default();
        let room = 0.055 - robot.sections.last().unwrap().body_radius;
        // Within the go-on share of the room (but beyond the align tolerance): reported, then insert.
        let near = hole_beside(&state, 0.6 * c.align_go_on * room, 0.03);
        let mut plan = ExplorePlanner::default().plan(&near, &robot).unwrap();
        // The align's limit counts its way: the tip's distance from the align point at the plan's speed.
        let align_ends = c.align_timeout + 0.6 * c.align_go_on * room / c.max_speed;
        let insert_ends = align_ends + (near.depth + near.standoff) / near.speed + c.insert_overtime;
        let got = timeouts(&mut plan, &state, insert_ends + 1.0);
        assert_eq!(got.len(), 2, "{got:?}");
        let (t, align, phase) = got[0];
        assert!((t - align_ends).abs() <= 0.011, "{t} against {align_ends}");
        assert_eq!(
            (align.phase, align.decision, phase, align.unit),
            (Phase::Align, Decision::GoOn, Phase::Insert, "m")
        );
        assert!(
            (align.value - 0.6 * c.align_go_on * room).abs() < 1e-6 && align.tolerance == c.align_position_tolerance
        );
        let (t, insert, phase) = got[1];
        assert!((t - insert_ends).abs() <= 0.021, "{t} against {insert_ends}");
        assert_eq!((insert.phase, insert.decision, phase), (Phase::Insert, Decision::GoOn, Phase::Dwell));
        // The arm never moved: it came short by the whole depth and the standoff.
        assert!((insert.value - (near.depth + near.standoff)).abs() < 1e-6, "{insert:?}");
        let text = insert.to_string();
        assert!(text.contains("phase insert timed out") && text.contains("went on"), "{text}");
        // Beyond it: reported, and the exploration stops before the tip goes in.
        let far = hole_beside(&state, 1.5 * c.align_go_on * room, 0.03);
        let mut plan = ExplorePlanner::default().plan(&far, &robot).unwrap();
        let got = timeouts(&mut plan, &state, 30.0);
        assert_eq!(got.len(), 1, "{got:?}");
        let (_, align, phase) = got[0];
        assert_eq!((align.phase, align.decision, phase), (Phase::Align, Decision::Abort, Phase::Done));
        assert_eq!(plan.commanded_depth(), -far.standoff, "the tip target stays in front of the entrance");
        // Aligned: nothing to report.
        let on = hole_beside(&state, 0.0, 0.03);
        let mut plan = ExplorePlanner::default().plan(&on, &robot).unwrap();
        let mut command = Command::default();
        let step = plan.update(&Observation { t: 0.0, state: &state, object: None, estimate: None }, &mut command);
        assert_eq!((step.phase, step.timed_out), (Phase::Insert, None));
    }

    /// On an arm that sags, each keyframe is commanded as what sags into the planned shape: the statics' sagged
    /// arm of the command has its tip on the centreline (to within the fit's residual), the command's own tip is
    /// off it by the sag the keyframe records, and the tick's tip target is there.
    #[test]
    fn on_an_arm_that_sags_the_insertion_commands_what_sags_into_the_plan() {
        let robot = octarm();
        let state = ArmState::new(&robot).unwrap();
        let hole = hole_beside(&state, 0.12, 0.03);
        let config = ExploreConfig { sag: true, ..ExploreConfig::default() };
        let mut plan = ExplorePlanner { config }.plan(&hole, &robot).unwrap();
        let gravity = Vector3::new(0.0, 0.0, -9.81);
        let mut largest = 0.0_f64;
        for f in plan.insertion.keyframes() {
            let (p, _) = plan.at(f.depth);
            let commanded = ChainState::new(&f.shapes).tip().translation.vector;
            let mut sagged = Vec::new();
            robot.sagged_points(&f.shapes, &gravity, None, &mut sagged).unwrap();
            let body = sagged[sagged.len() - 1];
            assert!((body - p).norm() < 0.003, "at {} m the sagged tip is {} m off", f.depth, (body - p).norm());
            assert!(
                ((commanded - p) - f.sag).norm() < 0.005,
                "at {} m: {:?} against {:?}",
                f.depth,
                commanded - p,
                f.sag
            );
            largest = largest.max(f.sag.norm());
        }
        assert!(largest > 0.01, "the bent arm sags by centimetres ({largest} m)");
        let mut command = Command::default();
        plan.update(&Observation { t: 0.0, state: &state, object: None, estimate: None }, &mut command);
        let TipCommand::Pose(target) = &command.tip else { panic!("{:?}", command.tip) };
        let (p, _) = plan.at(-hole.standoff);
        let sag = plan.insertion.keyframes()[0].sag;
        assert!((target.pose.translation.vector - (p + sag)).norm() < 1e-9, "the align goes to the command's tip");
    }

    /// The insertion is planned before the arm moves as whole-arm shapes at every keyframe depth: the tip on the
    /// centreline, every body at least the safe distance from the wall, the advance shared among the sections
    /// (more than one section lengthens, none runs to its limit); inside, each tick asks for the planned backbone
    /// (every section's middle and end, the tip by the pose task) and each section's planned length.
    #[test]
    fn the_insertion_is_planned_as_whole_arm_shapes_that_share_the_advance() {
        let robot = octarm();
        let state = ArmState::new(&robot).unwrap();
        let hole = hole_beside(&state, 0.0, 0.03);
        let plan = ExplorePlanner::default().plan(&hole, &robot).unwrap();
        let report = plan.insertion();
        let frames = plan.insertion.keyframes();
        assert_eq!(report.keyframes, frames.len());
        let expected = ((hole.depth + hole.standoff) / insertion::KEYFRAME_SPACING).ceil() as usize + 1;
        assert_eq!(frames.len(), expected, "{report:?}");
        assert_eq!((frames[0].depth, frames[frames.len() - 1].depth), (-hole.standoff, hole.depth));
        assert!(report.violation <= 0.05 && report.tip_error <= 3f64.sqrt() * insertion::TIP_TOLERANCE, "{report:?}");
        assert!(report.clearance >= -1e-4, "the wide hole leaves the safe distance everywhere: {report:?}");
        let (first, last) = (&frames[0].shapes, &frames[frames.len() - 1].shapes);
        let grown = first.iter().zip(last).filter(|(a, b)| b.s - a.s > 0.005).count();
        assert!(grown >= 2, "the advance is shared: {first:?} -> {last:?}");
        for (sh, sec) in last.iter().zip(&robot.sections) {
            assert!(sh.s <= sec.length.max - 0.01 * (sec.length.max - sec.length.min), "{sh:?} at its limit");
        }
        // Each keyframe's tip on the centreline at its depth.
        for f in frames {
            let tip = ChainState::new(&f.shapes).tip().translation.vector;
            let (p, _) = plan.at(f.depth);
            assert!((tip - p).norm() <= 3f64.sqrt() * insertion::TIP_TOLERANCE + 1e-4, "{} m", f.depth);
        }
        // Inside: the planned points and lengths. The arm at the align point holds the target a leash (half the
        // keyframe spacing) ahead: halfway between the first two keyframes.
        let mut plan = plan;
        let mut command = Command::default();
        for t in [0.0, 2.0] {
            plan.update(&Observation { t, state: &state, object: None, estimate: None }, &mut command);
        }
        assert_eq!(plan.phase(), Phase::Insert);
        let (a, b) = (&plan.insertion.keyframes()[0], &plan.insertion.keyframes()[1]);
        assert!((plan.commanded_depth() - 0.5 * (a.depth + b.depth)).abs() < 1e-9, "{}", plan.commanded_depth());
        let n = robot.section_count();
        assert_eq!((command.points.len(), command.shapes.len()), (2 * n - 1, n));
        for (i, target) in command.shapes.iter().enumerate() {
            let s = target.length.unwrap();
            assert!((s - 0.5 * (a.shapes[i].s + b.shapes[i].s)).abs() < 1e-9, "section {i}: {s}");
        }
        for (j, target) in command.points.iter().enumerate() {
            assert!((target.position - 0.5 * (a.points[j] + b.points[j])).norm() < 1e-9, "point {j}");
        }
        let last_point = &command.points[2 * n - 2];
        assert_eq!((last_point.at.section, last_point.at.fraction), (n - 1, 0.5));
    }

    /// A passage the arm's sections cannot bend through is refused before the arm moves, naming the depth where
    /// the search stopped; the same passage asked only to its straight start is planned.
    #[test]
    fn a_passage_no_shape_fits_is_refused_before_the_arm_moves() {
        let robot = octarm();
        let state = ArmState::new(&robot).unwrap();
        let mut hole = hole_beside(&state, 0.0, 0.03);
        let bend = wholearm_core::world::Bend {
            angle: std::f64::consts::FRAC_PI_2,
            radius: 0.04,
            direction: 0.0,
            before: 0.02,
            after: 0.05,
        };
        // 12 mm of room around the distal body, a turn tighter than its curvature limit allows.
        hole.tunnel.shape = ObstacleShape::Tunnel(Tunnel::bent(Vector3::new(0.2, 0.2, 0.08), 0.044, &bend));
        hole.depth = 0.1;
        let err = ExplorePlanner::default().plan(&hole, &robot).unwrap_err().to_string();
        assert!(err.starts_with("cannot do: cannot reach depth 0.1 m in tunnel \"hole\": at "), "{err}");
        assert!(err.contains("no shape the search finds"), "{err}");
        hole.depth = 0.02;
        assert!(ExplorePlanner::default().plan(&hole, &robot).is_ok());
    }

    /// During the insertion the target runs ahead of a tip that does not follow by at most the leash (the arm is
    /// asked for the shape of where its tip is), and goes on when the tip moves.
    #[test]
    fn the_insertion_target_waits_for_a_tip_that_lags() {
        let robot = octarm();
        let state = ArmState::new(&robot).unwrap();
        let hole = hole_beside(&state, 0.0, 0.03);
        let mut plan = ExplorePlanner::default().plan(&hole, &robot).unwrap();
        let leash = plan.config().leash;
        let mut command = Command::default();
        let mut deepest = f64::NEG_INFINITY;
        for k in 0..300 {
            let step = plan
                .update(&Observation { t: k as f64 * 0.01, state: &state, object: None, estimate: None }, &mut command);
            assert_eq!(step.phase, Phase::Insert, "the tip starts aligned");
            deepest = deepest.max(plan.commanded_depth());
        }
        // The tip stays at the align point, the standoff in front of the entrance.
        assert!((deepest - (-hole.standoff + leash)).abs() < 1e-9, "{deepest}");
        // A tip that advances lets the target advance with it.
        let mut moved = state.clone();
        let mut shapes = moved.shapes().to_vec();
        shapes[0].s += 0.02;
        moved.set_shapes(&robot, &shapes).unwrap();
        plan.update(&Observation { t: 3.0, state: &moved, object: None, estimate: None }, &mut command);
        assert!((plan.commanded_depth() - (-hole.standoff + 0.02 + leash)).abs() < 1e-6, "{}", plan.commanded_depth());
    }

    /// A hole in the underside of a block that the straight arm's tip stands above (as `probe-hole.toml`'s
    /// instance 10 draws it): the align's own way takes the body into the block, so the approach is routed
    /// through other shapes, every leg keeping the clearance the tick keeps; an arm that follows the legs arrives
    /// at the align shape and the align is then done at once. A hole beside the straight arm's tip is aligned
    /// straight, and an approach that no route clears is refused naming what blocks it.
    #[test]
    fn a_hole_behind_the_edge_of_its_block_is_approached_round_it() {
        let robot = octarm();
        let tunnel = Tunnel {
            block_half_extents: Vector3::new(0.2, 0.2, 0.08),
            centreline: vec![Vector3::new(0.0, 0.0, -0.15), Vector3::new(0.0, 0.0, 0.15)],
            radius: 0.054,
        };
        let pose = Isometry3::new(Vector3::new(0.407, 0.063, 0.97), Vector3::new(0.0, 8.227f64.to_radians(), 0.0));
        let task = ExploreTask {
            base: Isometry3::new(Vector3::zeros(), Vector3::new(0.0, 0.0, 310.68f64.to_radians())),
            tunnel: Obstacle { name: "underside".into(), shape: ObstacleShape::Tunnel(tunnel), pose },
            depth: 0.032,
            speed: 0.02,
            standoff: 0.03,
            start: None,
        };
        let c = ExploreConfig { max_speed: 0.06, ..ExploreConfig::default() };
        let mut plan = ExplorePlanner { config: c }.plan(&task, &robot).unwrap();
        assert_eq!(plan.phase(), Phase::Approach);
        let legs = plan.approach.legs.clone();
        assert!(!legs.is_empty());
        // Why: the align's own way goes deep into the block.
        let world_to_base = task.base.inverse();
        let clear = Clearances::new(std::slice::from_ref(&task.tunnel), None, &world_to_base, c.kept_distance())
            .unwrap()
            .measured_as_controller();
        let radii = robot.body_radii();
        let check = MoveCheck { clear: &clear, radii: &radii, object_clear: &|_| None, floor: 0.0 };
        let home = robot.home_shapes();
        let goal = plan.insertion.first_command().to_vec();
        assert!(check.straight_in_space(&home, &goal) < -c.kept_distance());
        // Every leg keeps the tick's clearance (the least clearance where the route is the straight move).
        let least = Clearances::new(std::slice::from_ref(&task.tunnel), None, &world_to_base, c.least_clearance)
            .unwrap()
            .measured_as_controller();
        let leg_check = MoveCheck { clear: if legs.len() == 1 { &least } else { &clear }, ..check };
        let mut from = home.clone();
        let mut actuators = vec![0.0; robot.actuator_count()];
        for leg in &legs {
            assert!(leg_check.check(&from, &leg.command, false).is_ok());
            // Every stop is a shape the actuators can take.
            robot.drive.actuators(&leg.command, &mut actuators).unwrap();
            assert!(actuators.iter().zip(&robot.limits.travel).all(|(a, r)| r.contains(*a)), "{actuators:?}");
            from = leg.command.clone();
        }
        assert_eq!(from, goal, "the last leg ends at the align shape");
        // An arm that is where the command asks arrives: leg after leg, then the align, then the insertion.
        let mut state = ArmState::new(&robot).unwrap();
        let mut command = Command::default();
        let (mut t, mut phases) = (0.0, vec![Phase::Approach]);
        while t < 60.0 && plan.phase() != Phase::Insert {
            let step = plan.update(&Observation { t, state: &state, object: None, estimate: None }, &mut command);
            assert!(step.timed_out.is_none(), "{:?}", step.timed_out);
            if phases.last() != Some(&step.phase) {
                phases.push(step.phase);
            }
            if step.phase == Phase::Approach {
                state.set_shapes(&robot, &plan.approach.reference).unwrap();
            }
            t += 0.01;
        }
        assert_eq!(phases, [Phase::Approach, Phase::Align, Phase::Insert]);
        let expected: f64 = legs.iter().map(|l| l.duration).sum();
        assert!(t >= expected && t < expected + 0.1, "{t} s for legs of {expected} s");

        // Beside the straight arm's tip: straight to the align.
        let beside = hole_beside(&ArmState::new(&robot).unwrap(), 0.0, 0.03);
        assert_eq!(ExplorePlanner::default().plan(&beside, &robot).unwrap().phase(), Phase::Align);

        // Lower and nearer (as `probe-hole.toml`'s instance 23): no way found; refused before the arm moves.
        let ObstacleShape::Tunnel(mut lower) = task.tunnel.shape.clone() else { unreachable!() };
        lower.radius = 0.052;
        let pose = Isometry3::new(Vector3::new(0.452, -0.019, 0.852), Vector3::new(0.0, 9.368f64.to_radians(), 0.0));
        let blocked = ExploreTask {
            base: Isometry3::new(Vector3::zeros(), Vector3::new(0.0, 0.0, 19.229f64.to_radians())),
            tunnel: Obstacle { shape: ObstacleShape::Tunnel(lower), pose, ..task.tunnel.clone() },
            depth: 0.048,
            ..task.clone()
        };
        let err = ExplorePlanner { config: c }.plan(&blocked, &robot).unwrap_err().to_string();
        assert!(
            err.contains(
                "blocked: the approach from the start to the align shape (0.03 m before the entrance) brings \
                          section 2"
            ) && err.contains("inside the safe distance 10.0 mm, also through a retracted or a backed-off shape"),
            "{err}"
        );
    }
}
