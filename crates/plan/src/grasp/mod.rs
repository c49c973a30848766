//! Grasp and place: the whole arm's shape is planned before the arm moves, then tracked.
//!
//! **Planning** ([`GraspPlanner::plan`], the program in `shape.rs`). The planner chooses which distal sections
//! wrap, where on the object the wrap lies (its plane across the object's axis, its start and where along the
//! axis) and every section's shape, by a nonlinear program over all the section shapes solved by sequential QP
//! with Clarabel subproblems from several starts (the method and the program are in the docs of `shape.rs` and
//! `sqp.rs`). From the grasp shape it solves the *keyframes*, each the same program with the wrap's points
//! asked somewhere: the **pre-wrap** (the wrap opened to a fraction of its curvature and backed off from the
//! object by [`GraspConfig::wrap_gap`]), the **lifted** shape (the ring raised by the lift, its orientation kept),
//! and for a placing task the **carried** (over the place), **placed** and **released** shapes. The moves between
//! them are straight lines in shape space, checked at [`PATH_SAMPLES`] points with the controller's own proximity
//! queries: the approach must keep clear of the object and the obstacles (through a retracted shape if the
//! straight move is blocked). Any of these that cannot be met is a [`CannotDo`] naming why — too large, too
//! small, out of reach, blocked, too heavy, cannot place — and every plan reports its residuals
//! ([`GraspPlan::report`]).
//!
//! **Execution** ([`Plan::update`]). Each phase moves a reference shape from one keyframe to the next (eased, at
//! most [`GraspConfig::max_speed`] for any sampled point below the wrap and twice that for the wrap's), and the
//! command asks for it: the end of every section below the wrap as a point target, the wrap's start frame's
//! orientation, every section's shape (lightly for the sections below the wrap, whose points lead), and, while the
//! wrap holds the object, the middle and end of each wrapping section as point targets moved into the object by
//! the squeeze (the object resists them: that is the grip). Point targets are measured by the controller on its
//! sensed estimate, and a move ends when the arm has arrived there ([`Observation::estimate`]) or is overdue.
//! Phases: *approach* (start → pre-wrap, the object an obstacle); *wrap* (pre-wrap → grasp: the start closes the
//! gap while the wrap curls, and since an arc curling about a fixed tangent point stays outside the circle it
//! closes onto, the wrap meets the object without sweeping into it); *settle* (the squeeze ramps up); *lift*;
//! *hold*; then, placing: *place* (carried, then set down), *release* (the wrap opens and backs off); *done*.

pub(crate) mod shape;

use std::time::Instant;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use wholearm_core::actuation::Actuation;
use wholearm_core::control::{Command, PointTarget, ShapeTarget, TipCommand};
use wholearm_core::kinematics::{BackbonePoint, ChainState, Shape};
use wholearm_core::robot::{Payload, Robot};

use crate::arm::inside_travel;
use crate::path::{self, MoveCheck, ease, lerp};
use crate::planner::{
    CannotDo, Decision, Observation, Phase, Plan, Planner, SearchReport, Stage, Step, TimedOut, not_negative, positive,
    start_shapes,
};
use crate::sqp::SqpConfig;
use crate::task::GraspTask;
use shape::{Arm, Clearances, GraspShape, ShapeSearch, Surface};

/// Where on each wrapping section the wrap's point targets are (fractions).
const WRAP_POINTS: [f64; 2] = [0.5, 1.0];

pub use crate::path::PATH_SAMPLES;

/// Settings of the grasp planner: the wrap's geometry, the program and the phases.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspConfig {
    /// Largest speed of any sampled backbone point along the planned moves, m/s. Default 0.05.
    pub max_speed: f64,
    /// How far the pre-wrap keeps the wrap from the object, m. Default 0.02.
    pub wrap_gap: f64,
    /// Fraction of the grasp's curvature the wrap has in the pre-wrap (opened). Default 0.3.
    pub open_fraction: f64,
    /// Clearance kept from the obstacles (the object's support) by the planned shapes and moves, m. Default 0.01.
    pub obstacle_clearance: f64,
    /// Clearance of the sections below the wrap from the object in the grasp, m. Default 0.003.
    pub object_clearance: f64,
    /// Largest distance of the grasp's wrap from the object's surface for a plan, m. Default 0.015.
    pub surface_tolerance: f64,
    /// Largest distance of a keyframe's wrap points from where they are asked (placed, pre-wrap), m. Default 0.01.
    pub keyframe_tolerance: f64,
    /// A phase's move ends when its time is up and every section end is this close to the reference, m …
    /// Default 0.005.
    pub tolerance: f64,
    /// … (this close while the wrap holds the object: its ends press into it by the squeeze) … Default 0.02.
    pub wrap_tolerance: f64,
    /// … or this long after its time is up in any case, s. Default 3. A move that runs out of time is reported
    /// ([`TimedOut`]: its largest section-end error) and the plan goes on from where the arm is: the soft arm
    /// often stops short of a planned wrap against the object it squeezes, and the run's criteria (rise, push,
    /// contact) judge the grasp that results.
    pub overtime: f64,
    /// Weight of the wrap's points (the middle and end of each wrapping section, measured by the controller on
    /// its sensed estimate) while the wrap holds the object, against 1 for the points below it; 0 leaves the wrap
    /// to its shape targets. Default 1.
    pub wrap_point_weight: f64,
    /// Gain of the shape targets, 1/s. Default 2.
    pub wrap_gain: f64,
    /// How long the closed wrap settles (the squeeze ramping up) before lifting, s. Default 1.
    pub settle: f64,
    /// Weight of the wrap frame's orientation (per rad/s, against 1 per m/s for the points) where at least two
    /// sections lie below the wrap. Default 0.1.
    pub lift_orientation_weight: f64,
    /// The same where one section alone lies below the wrap (it cannot raise the wrap's frame without turning
    /// it). Default 0.
    pub lift_orientation_weight_one_below: f64,
    /// Smallest angle the wrap must go around the object, rad. Default 200° (more than half way round, so that
    /// the object cannot leave the ring sideways).
    pub min_wrap_angle: f64,
    /// Enclosure aimed for, rad. Default 300°.
    pub enclosure_target: f64,
    /// Largest lift moment as a fraction of the actuators' strength. Default 1.
    pub max_load: f64,
    /// Whether the arm sags under gravity (a soft arm: the compliant plant, a real pneumatic arm). Each keyframe
    /// is then commanded as the shapes whose sagged equilibrium is the planned one, from the robot's statics
    /// (`Robot::sag_fitted`, or `Robot::sag_compensated` where the fit leaves the actuators' range; the object's
    /// weight on the wrap from the lift until it is set down), the point targets aimed at the command shifted by
    /// the sensed estimate's offset and corrected by the sensed error, and the squeeze grown until the soft wrap
    /// grips. Default false: the arm is its model.
    pub sag: bool,
    /// On an arm that sags, measured by sensors: the rate at which the sensed error of each point target is
    /// integrated into its correction (the residual of the sag model), 1/s. Default 1.
    pub sag_correction_gain: f64,
    /// … and the largest correction, m. Default 0.15.
    pub sag_correction_limit: f64,
    /// On an arm that sags: how many times the object's weight over its friction the wrap's squeeze presses with
    /// (by the estimate F ≈ EI Δκ / ρ, which the compliant arm was measured to press at about 40 % of). Default 3.
    pub grip_safety: f64,
}

impl Default for GraspConfig {
    fn default() -> Self {
        GraspConfig {
            max_speed: 0.05,
            wrap_gap: 0.02,
            open_fraction: 0.3,
            obstacle_clearance: 0.01,
            object_clearance: 0.003,
            surface_tolerance: 0.015,
            keyframe_tolerance: 0.01,
            tolerance: 0.005,
            wrap_tolerance: 0.02,
            overtime: 3.0,
            wrap_point_weight: 1.0,
            wrap_gain: 2.0,
            settle: 1.0,
            lift_orientation_weight: 0.1,
            lift_orientation_weight_one_below: 0.0,
            min_wrap_angle: 200f64.to_radians(),
            enclosure_target: 300f64.to_radians(),
            max_load: 1.0,
            sag: false,
            sag_correction_gain: 1.0,
            sag_correction_limit: 0.15,
            grip_safety: 3.0,
        }
    }
}

/// Plans grasps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GraspPlanner {
    /// Its settings.
    pub config: GraspConfig,
}

/// What the planner found, reported with the plan.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspReport {
    /// The sections that wrap.
    pub wrapping: std::ops::Range<usize>,
    /// Where along the object's axis the wrap lies, m from its centre.
    pub along: f64,
    /// Enclosure angle, rad.
    pub enclosure: f64,
    /// Largest distance of the wrap from the object's surface, m.
    pub surface_error: f64,
    /// Constraint residual of the grasp shape (max(0, max c); 0.1 per mm of clearance).
    pub violation: f64,
    /// Largest keyframe point error (pre-wrap, lifted, placed, released), m.
    pub keyframe_error: f64,
    /// Largest constraint residual of the keyframes.
    pub keyframe_violation: f64,
    /// Largest lift moment as a fraction of the actuators' strength (`None` without mechanics).
    pub load: Option<f64>,
    /// SQP iterations over all starts and keyframes.
    pub iterations: usize,
    /// Whether the approach goes through another shape (retracted, or backed off further) on its way.
    pub retracted: bool,
    /// The planner's time, s.
    pub time: f64,
}

/// One move of the plan: a phase taking the reference shape from one keyframe to the next.
#[derive(Clone, Debug)]
struct Move {
    phase: Phase,
    /// The arm's shapes at the end of the move.
    to: Vec<Shape>,
    /// The shapes commanded for them: `to`, or what sags into it ([`GraspConfig::sag`]).
    command: Vec<Shape>,
    /// The section ends of `to` and of `command`, base frame (the arrival check on the sensed estimate and on the
    /// model; computed when planned, so updates allocate nothing).
    ends: Vec<Vector3<f64>>,
    command_ends: Vec<Vector3<f64>>,
    /// How long the move takes from the previous keyframe, s.
    duration: f64,
    /// Squeeze at the end of the move (fraction), ramped from the previous.
    squeeze: f64,
    /// Whether the wrap's section ends are point targets (not while the wrap holds the object).
    wrap_points: bool,
}

impl Move {
    /// A move to `to`, its command and arrival points set once the plan is whole ([`Move::finish`]).
    fn new(phase: Phase, to: Vec<Shape>, squeeze: f64, wrap_points: bool) -> Move {
        Move {
            phase,
            to,
            command: Vec::new(),
            ends: Vec::new(),
            command_ends: Vec::new(),
            duration: 0.0,
            squeeze,
            wrap_points,
        }
    }

    /// Sets the command (`command`: the shapes commanded for `to`), the arrival points and the duration from
    /// the previous move `prev` (the start if none): as long as the planned move or the commanded one takes.
    fn finish(&mut self, command: Vec<Shape>, prev: (&[Shape], &[Shape]), first: usize, speed: f64) {
        self.duration = duration(prev.0, &self.to, first, speed, 1);
        if command != self.to {
            self.duration = self.duration.max(duration(prev.1, &command, first, speed, COMMAND_STEPS));
        }
        self.ends = path::section_ends(&self.to);
        self.command_ends = path::section_ends(&command);
        self.command = command;
    }
}

/// A grasp in progress.
#[derive(Clone, Debug)]
pub struct GraspPlan {
    config: GraspConfig,
    report: GraspReport,
    first: usize,
    moves: Vec<Move>,
    /// The move under way (its duration is the move's), the shape, command and squeeze it started from.
    current: usize,
    from: Vec<Shape>,
    from_command: Vec<Shape>,
    from_squeeze: f64,
    stage: Stage,
    hold: f64,
    ring_weight: f64,
    /// Per wrap point target (each wrapping section's middle and end): the unit direction into the object at the
    /// grasp and how far the squeeze moves the point along it per unit of squeeze (the wrap's radius there), base
    /// frame. The ring only translates after the grasp, so the directions hold for every keyframe.
    inward: Vec<(Vector3<f64>, f64)>,
    /// Scratch: the reference shape and its command, and their chains.
    reference: Vec<Shape>,
    chain: ChainState,
    command_reference: Vec<Shape>,
    command_chain: ChainState,
    /// Sagging arm: per point target slot (each section's middle and end) the correction the sensed error has
    /// integrated, base frame, and the time of the last update.
    corrections: Vec<Vector3<f64>>,
    last_t: Option<f64>,
    /// Per section: what multiplies the squeeze (1 but on the wrap of an arm that sags, whose soft body presses
    /// the object only as hard as its commanded overbend, see [`grip`]).
    grip: Vec<f64>,
}

/// How much faster than [`GraspConfig::max_speed`] the wrap's own points may move (its sections curl and open
/// quickly; the sections below carry the arm).
const WRAP_SPEEDUP: f64 = 2.0;

/// Duration of the move from `a` to `b` (wrap from section `first`) at `speed` for any sampled backbone point
/// below the wrap and [`WRAP_SPEEDUP`] × that for the wrap's, s (at least 0.5; [`path::duration`]).
fn duration(a: &[Shape], b: &[Shape], first: usize, speed: f64, steps: usize) -> f64 {
    path::duration(a, b, |i| if i < first { speed } else { WRAP_SPEEDUP * speed }, steps)
}

/// Pieces of a commanded move on a sagging arm along which its duration is measured (its points' paths bend).
const COMMAND_STEPS: usize = 8;

impl GraspPlanner {
    fn search(&self) -> ShapeSearch {
        let c = self.config;
        ShapeSearch {
            min_wrap_angle: c.min_wrap_angle,
            max_wrap_angle: 340f64.to_radians(),
            enclosure_target: c.enclosure_target,
            object_clearance: c.object_clearance,
            sqp: SqpConfig::default(),
        }
    }

    /// The wrap counts (as the first wrapping section) the object allows, or why none.
    fn candidates(&self, task: &GraspTask, robot: &Robot, radius: f64) -> Result<Vec<usize>, CannotDo> {
        let n = robot.section_count();
        let name = &task.object.body.name;
        let counts: Vec<usize> = match task.sections {
            Some(k) if k == 0 || k >= n => {
                return Err(CannotDo::new(format!(
                    "{k} wrapping sections: between 1 and {} of the {n} sections can wrap (one must stay to lift)",
                    n.saturating_sub(1)
                )));
            }
            Some(k) => vec![k],
            None => (1..n).collect(),
        };
        let radii = robot.body_radii();
        let (mut small, mut large) = (None, None);
        let mut ok = Vec::new();
        for k in counts {
            let first = n - k;
            let mut angle = 0.0;
            let mut too_small = None;
            for (i, section) in robot.sections.iter().enumerate().skip(first) {
                let kappa = 1.0 / (radius + radii[i]);
                match longest_at(robot, i, kappa) {
                    _ if kappa > section.max_curvature => {
                        too_small = Some(format!(
                            "section {i} would bend to {kappa:.3} 1/m around it, beyond its {:.3} 1/m",
                            section.max_curvature
                        ))
                    }
                    None => {
                        too_small = Some(format!(
                            "section {i} cannot bend to {kappa:.3} 1/m around it within its actuators' travel"
                        ))
                    }
                    Some(s) => angle += kappa * s,
                }
            }
            if let Some(why) = too_small {
                small.get_or_insert(why);
            } else if angle < self.config.min_wrap_angle {
                // The most sections that still go too little of the way round: the closest the arm comes.
                large = Some(format!(
                    "the {k} distal section(s) go at most {:.0}° around it, less than {:.0}°",
                    angle.to_degrees(),
                    self.config.min_wrap_angle.to_degrees()
                ));
            } else {
                ok.push(first);
            }
        }
        if ok.is_empty() {
            return Err(CannotDo::new(match (large, small) {
                // Some counts of wrapping sections are too few to go round it, the others bend too tight.
                (Some(few), Some(tight)) => format!(
                    "cannot grasp \"{name}\": no number of wrapping sections fits it: too large to wrap with some \
                     ({few}), too small to wrap with the others ({tight})"
                ),
                (Some(why), None) => format!("cannot grasp \"{name}\": too large to wrap: {why}"),
                (None, Some(why)) => format!("cannot grasp \"{name}\": too small to wrap: {why}"),
                (None, None) => format!("cannot grasp \"{name}\": no section can wrap it"),
            }));
        }
        // More sections below the wrap first: they can lift the ring without turning it.
        ok.sort_by(|a, b| b.cmp(a));
        Ok(ok)
    }
}

/// The longest section `i` can be bent to curvature `kappa` (in its best direction) with every actuator inside its
/// travel, less the program's margin; `None` if no length can. The other sections straight at mid length (a tendon
/// drive's cables through them change little with their shape).
fn longest_at(robot: &Robot, i: usize, kappa: f64) -> Option<f64> {
    let section = &robot.sections[i];
    let mut shapes = robot.home_shapes();
    let mut actuators = vec![0.0; robot.actuator_count()];
    let inside =
        |shapes: &[Shape], actuators: &mut [f64]| inside_travel(robot, shapes, actuators, shape::TRAVEL_MARGIN);
    let mut best: Option<f64> = None;
    for k in 0..24 {
        let phi = k as f64 * std::f64::consts::TAU / 24.0;
        // Lengths that fit form an interval: scan for one, then push its top end up by bisection.
        let steps = 32;
        let at = |j: usize| section.length.min + (section.length.max - section.length.min) * j as f64 / steps as f64;
        let Some(j) = (0..=steps).rev().find(|&j| {
            shapes[i] = Shape::from_polar(at(j), kappa, phi);
            inside(&shapes, &mut actuators)
        }) else {
            continue;
        };
        let (mut lo, mut hi) = (at(j), if j == steps { at(j) } else { at(j + 1) });
        for _ in 0..20 {
            let mid = 0.5 * (lo + hi);
            shapes[i] = Shape::from_polar(mid, kappa, phi);
            if inside(&shapes, &mut actuators) { lo = mid } else { hi = mid }
        }
        best = Some(best.map_or(lo, |b: f64| b.max(lo)));
    }
    best
}

/// Checks the straight move `a` → `b` in shape space ([`MoveCheck::check`], nothing nearer than required).
fn check_move(
    a: &[Shape],
    b: &[Shape],
    clear: &Clearances,
    radii: &[f64],
    object_clear: &dyn Fn(usize) -> Option<f64>,
    skip_last: bool,
) -> Result<(), (f64, String)> {
    MoveCheck { clear, radii, object_clear, floor: 0.0 }.check(a, b, skip_last)
}

impl Planner for GraspPlanner {
    type Task = GraspTask;
    type Plan = GraspPlan;

    fn plan(&self, task: &GraspTask, robot: &Robot) -> Result<GraspPlan, CannotDo> {
        let clock = Instant::now();
        let c = self.config;
        positive(&[("max_speed", c.max_speed), ("the lift", task.lift), ("the hold time", task.hold)])?;
        for (name, v) in [
            ("lift_orientation_weight", c.lift_orientation_weight),
            ("lift_orientation_weight_one_below", c.lift_orientation_weight_one_below),
            ("the squeeze", task.squeeze),
            ("wrap_gap", c.wrap_gap),
        ] {
            not_negative(name, v, "")?;
        }
        if let Some(p) = task.place
            && !p.iter().all(|v| v.is_finite())
        {
            return Err(CannotDo::new(format!("the place target {p:?} must be finite")));
        }
        let name = task.object.body.name.clone();
        let world_to_base = task.base.inverse();
        let radii = robot.body_radii();
        let thickest = radii.iter().copied().fold(0.0, f64::max);
        let surface = Surface::of(&task.object, &world_to_base, thickest).map_err(CannotDo::new)?;
        let firsts = self.candidates(task, robot, surface.radius())?;
        let arm = Arm::new(robot, &world_to_base).sagging(c.sag, None);
        let clear = Clearances::new(&task.obstacles, Some(&task.object.body), &world_to_base, c.obstacle_clearance)
            .map_err(CannotDo::new)?;
        let start = start_shapes(task.start.as_deref(), robot)?;
        let search = self.search();
        // Wrap counts in order (more sections below the wrap first: they lift the ring level); for each, starts
        // until GOOD_ENOUGH of them meet the surface within the constraints, and the best of those that makes a
        // whole plan (keyframes, a clear approach and closing) is the plan. When none does, the reason is the best
        // candidate's.
        let good = |g: &GraspShape| g.violation < 1e-3 && g.surface_error < c.surface_tolerance;
        let by_quality = |a: &GraspShape, b: &GraspShape| {
            good(b).cmp(&good(a)).then(b.first.cmp(&a.first)).then(a.cost.total_cmp(&b.cost))
        };
        let context =
            Context { task, robot, arm: &arm, clear: &clear, surface: &surface, search: &search, start: &start };
        let (mut all, mut first_error, mut iterations) = (Vec::new(), None, 0);
        for first in firsts {
            let wrap = shape::Wrapping { surface: &surface, first, mass: task.object.mass };
            let mut found =
                search.grasp((&arm, &clear), &wrap, &start, &|f| f.iter().filter(|g| good(g)).count() >= GOOD_ENOUGH);
            iterations += found.iter().map(|g| g.iterations).sum::<usize>();
            found.sort_by(by_quality);
            for g in found.iter().take_while(|g| good(g)) {
                match self.build(&context, g) {
                    Ok(mut plan) => {
                        plan.report.iterations = iterations;
                        plan.report.time = clock.elapsed().as_secs_f64();
                        return Ok(plan);
                    }
                    Err(e) => {
                        first_error.get_or_insert(e);
                    }
                }
            }
            all.extend(found);
        }
        all.sort_by(by_quality);
        Err(match (first_error, all.first()) {
            (Some(e), _) => e,
            (None, Some(best)) => match self.build(&context, best) {
                Err(e) => e,
                Ok(_) => CannotDo::new(format!("cannot grasp \"{name}\": no wrap found")),
            },
            (None, None) => CannotDo::new(format!("cannot grasp \"{name}\": no wrap found")),
        })
    }
}

/// Solutions within tolerance a wrap count's starts look for before its best is tried.
const GOOD_ENOUGH: usize = 3;

/// What building a plan from a grasp shape needs.
struct Context<'a> {
    task: &'a GraspTask,
    robot: &'a Robot,
    arm: &'a Arm,
    clear: &'a Clearances,
    surface: &'a Surface,
    search: &'a ShapeSearch,
    start: &'a [Shape],
}

impl GraspPlanner {
    /// The plan from grasp shape `g`: its verdicts (reach, clearance, load, friction), keyframes and moves.
    fn build(&self, x: &Context, g: &GraspShape) -> Result<GraspPlan, CannotDo> {
        let c = self.config;
        let (task, robot, arm, clear, surface, search) = (x.task, x.robot, x.arm, x.clear, *x.surface, x.search);
        let start = x.start.to_vec();
        let n = robot.section_count();
        let name = task.object.body.name.clone();
        let world_to_base = task.base.inverse();
        let radii = robot.body_radii();
        let first = g.first;
        if g.surface_error >= c.surface_tolerance {
            return Err(CannotDo::new(format!(
                "cannot grasp \"{name}\": out of reach: the best wrap comes no nearer than {:.1} mm to its surface \
                 (tolerance {:.1} mm)",
                g.surface_error * 1e3,
                c.surface_tolerance * 1e3
            )));
        }
        let chain = ChainState::new(&g.shapes);
        if g.violation >= 1e-3 {
            let (d, what) = clear.worst(&chain, &radii, &|i| Some(if i < first { c.object_clearance } else { -0.001 }));
            if g.load.is_some_and(|l| l > 1.0) {
                return Err(CannotDo::new(format!(
                    "cannot grasp \"{name}\": too heavy: lifting it needs {:.0} % of the actuators' strength",
                    100.0 * g.load.unwrap_or(0.0)
                )));
            }
            return Err(CannotDo::new(format!(
                "cannot grasp \"{name}\": blocked: a wrap around it leaves {what} {:.1} mm too close (constraint \
                 residual {:.3})",
                -d.min(0.0) * 1e3,
                g.violation
            )));
        }
        if let Some(load) = g.load
            && load > c.max_load
        {
            return Err(CannotDo::new(format!(
                "cannot grasp \"{name}\": too heavy: lifting {:.2} kg needs {:.0} % of the actuators' strength below \
                 the wrap, more than {:.0} %",
                task.object.mass,
                100.0 * load,
                100.0 * c.max_load
            )));
        }
        // Holding by friction against the slide along the axis (an estimate: each wrapping section can press with
        // about 2 M / ρ, M its actuators' moment beyond the bend's own stiffness, ρ the wrap's radius).
        if let Surface::Axis { axis, .. } = surface {
            let g_axis = arm.gravity().dot(&axis).abs();
            let press: f64 = (first..n)
                .filter_map(|i| {
                    let m = robot.actuator_strength(i)?.max_moment;
                    let ei = robot.effective_bending_stiffness(i).unwrap_or(0.0);
                    let rho = surface.radius() + radii[i];
                    Some(2.0 * (m - ei / rho).max(0.0) / rho)
                })
                .sum();
            let need = task.object.mass * g_axis;
            if press > 0.0 && task.object.friction * press < need {
                return Err(CannotDo::new(format!(
                    "cannot grasp \"{name}\": too heavy to hold by friction: it needs {need:.2} N along its axis, \
                     the wrap presses about {press:.1} N at friction {:.2}",
                    task.object.friction
                )));
            }
        }

        // Keyframes.
        let up = world_to_base.rotation * Vector3::z();
        let ring = shape::wrap_points(&g.shapes, first);
        let mut open = g.shapes.clone();
        for sh in open.iter_mut().skip(first) {
            sh.kx *= c.open_fraction;
            sh.ky *= c.open_fraction;
        }
        let out = surface.outward(&ring[0]);
        let backed = Isometry3::from_parts(Translation3::from(out * c.wrap_gap), UnitQuaternion::identity());
        let opened = shape::moved(&shape::wrap_points(&open, first), &backed);
        let mut worst_key = (0.0_f64, 0.0_f64);
        // A keyframe away from the object (pre-wrap, released) need only come within the gap of where it is asked.
        let loose = c.keyframe_tolerance.max(c.wrap_gap);
        // Carrying the object: its weight on the wrap (for an arm that sags).
        let carrying = arm.sagging(c.sag, Some(Payload { mass: task.object.mass, first }));
        let mut solve = |targets: &[Vector3<f64>], reference: &[Shape], object: Option<f64>, arm: &Arm| {
            let (shapes, error, violation) = search.keyframe(arm, clear, first, targets, reference, object);
            worst_key = (worst_key.0.max(error), worst_key.1.max(violation));
            (shapes, error, violation)
        };
        let check = |(shapes, error, violation): (Vec<Shape>, f64, f64), what: &str, tol: f64| {
            if error > tol || violation > 1e-2 {
                Err(CannotDo::new(format!(
                    "cannot grasp \"{name}\": {what}: the wrap comes {:.1} mm from where it is asked (tolerance {:.1} \
                     mm), constraint residual {violation:.3}",
                    error * 1e3,
                    tol * 1e3
                )))
            } else {
                Ok(shapes)
            }
        };
        let prewrap =
            check(solve(&opened, &open, Some(0.5 * c.wrap_gap), arm), "no pre-wrap shape clear of it", loose)?;
        let lift = Isometry3::from_parts(Translation3::from(up * task.lift), UnitQuaternion::identity());
        // A lifted ring a little off its rigid motion still carries the object most of the way (the criterion is 80 %).
        let lift_tolerance = c.keyframe_tolerance.max(if c.sag { 0.3 } else { 0.2 } * task.lift);
        let lifted = solve(&shape::moved(&ring, &lift), &g.shapes, None, &carrying);
        let lifted = if first < 2 {
            // With one section below the wrap the ring cannot rise level: the lift tilts it (see `note`), and the
            // closest the program comes to the rigid lift is the plan.
            lifted.0
        } else {
            check(lifted, "cannot lift it", lift_tolerance)?
        };
        let mut moves = vec![
            Move::new(Phase::Approach, prewrap.clone(), 0.0, true),
            Move::new(Phase::Wrap, g.shapes.clone(), 0.0, false),
            Move::new(Phase::Settle, g.shapes.clone(), task.squeeze, false),
            Move::new(Phase::Lift, lifted.clone(), task.squeeze, false),
            Move::new(Phase::Hold, lifted.clone(), task.squeeze, false),
        ];
        if let Some(place) = task.place {
            let shift = world_to_base.rotation * (place - task.object.body.pose.translation.vector);
            let set = Isometry3::from_parts(Translation3::from(shift), UnitQuaternion::identity());
            let over = Isometry3::from_parts(Translation3::from(shift + up * task.lift), UnitQuaternion::identity());
            let cannot_place = "cannot place it there (out of reach or blocked)";
            let tol = c.keyframe_tolerance;
            let carried = check(solve(&shape::moved(&ring, &over), &lifted, None, &carrying), cannot_place, tol)?;
            let placed = check(solve(&shape::moved(&ring, &set), &carried, None, &carrying), cannot_place, tol)?;
            let released = check(solve(&shape::moved(&opened, &set), &placed, None, arm), cannot_place, loose)?;
            moves.push(Move::new(Phase::Place, carried, task.squeeze, false));
            moves.push(Move::new(Phase::Place, placed.clone(), task.squeeze, false));
            moves.push(Move::new(Phase::Release, placed, 0.0, false));
            moves.push(Move::new(Phase::Release, released, 0.0, true));
        }
        // The approach: straight, or through a retracted shape, or through the pre-wrap backed off further.
        let obj_all = |_: usize| Some(0.0);
        let mut retracted = false;
        if let Err((d, what)) = check_move(&start, &prewrap, clear, &radii, &obj_all, false) {
            let retract: Vec<Shape> = start
                .iter()
                .zip(&robot.sections)
                .map(|(s, sec)| Shape { s: sec.length.min, kx: 0.2 * s.kx, ky: 0.2 * s.ky })
                .collect();
            let far = Isometry3::from_parts(Translation3::from(out * 4.0 * c.wrap_gap), UnitQuaternion::identity());
            let standoff = search
                .keyframe(
                    arm,
                    clear,
                    first,
                    &shape::moved(&shape::wrap_points(&open, first), &far),
                    &open,
                    Some(c.wrap_gap),
                )
                .0;
            // The sections below the wrap first (the wrap as at the start), or the wrap first.
            let mixed = |below_from: &[Shape], wrap_from: &[Shape]| -> Vec<Shape> {
                (0..n).map(|i| if i < first { below_from[i] } else { wrap_from[i] }).collect()
            };
            let candidates =
                [retract, standoff.clone(), mixed(&prewrap, &start), mixed(&start, &prewrap), mixed(&standoff, &start)];
            let check = MoveCheck { clear, radii: &radii, object_clear: &obj_all, floor: 0.0 };
            let Some(route) = check.routes(&start, &prewrap, &candidates, 1).into_iter().next() else {
                return Err(CannotDo::new(format!(
                    "cannot grasp \"{name}\": blocked: the approach from the start to the pre-wrap brings {what} {:.1} \
                     mm too close, also through a retracted or a backed-off shape",
                    -d * 1e3
                )));
            };
            retracted = true;
            for &i in route.iter().rev() {
                moves.insert(0, Move::new(Phase::Approach, candidates[i].clone(), 0.0, true));
            }
        }
        // Closing the wrap: the sections below it keep clear of the object; the wrap touches it only at the end.
        let below = |i: usize| (i < first).then_some(0.0);
        if let Err((d, what)) = check_move(&prewrap, &g.shapes, clear, &radii, &below, false)
            .and_then(|_| check_move(&prewrap, &g.shapes, clear, &radii, &|_| Some(-0.002), true))
        {
            return Err(CannotDo::new(format!(
                "cannot grasp \"{name}\": blocked: closing the wrap brings {what} {:.1} mm too close",
                -d * 1e3
            )));
        }
        let report = GraspReport {
            wrapping: first..n,
            along: g.along,
            enclosure: g.enclosure,
            surface_error: g.surface_error,
            violation: g.violation,
            keyframe_error: worst_key.0,
            keyframe_violation: worst_key.1,
            load: g.load,
            // The caller counts every start's iterations and times the whole planning.
            iterations: 0,
            retracted,
            time: 0.0,
        };
        let grasp_chain = ChainState::new(&g.shapes);
        let inward = (first..n)
            .flat_map(|i| WRAP_POINTS.map(|f| (i, f)))
            .map(|(i, f)| {
                let p = grasp_chain.point(BackbonePoint { section: i, fraction: f }).translation.vector;
                (-surface.outward(&p), surface.radius() + radii[i])
            })
            .collect();
        // The arm at the start: sagged from its commanded start if it sags.
        let at_start = if c.sag {
            let mut sagged = Vec::new();
            robot
                .sagged(&start, &arm.gravity(), None, &mut sagged)
                .ok_or_else(|| sag_refusal(&name, "start", "more than a static equilibrium (or mechanics)"))?;
            sagged
        } else {
            start.clone()
        };
        let (mut prev, mut prev_command) = (at_start.clone(), start.clone());
        for m in &mut moves {
            let carried = matches!(m.phase, Phase::Lift | Phase::Hold | Phase::Place);
            let command = commanded_for(robot, if carried { &carrying } else { arm }, &m.to)
                .map_err(|why| sag_refusal(&name, m.phase.name(), &why))?;
            m.finish(command, (&prev, &prev_command), first, c.max_speed);
            prev.clone_from(&m.to);
            prev_command.clone_from(&m.command);
        }
        Ok(GraspPlan {
            config: c,
            report,
            first,
            moves,
            current: 0,
            from: at_start.clone(),
            from_command: start.clone(),
            from_squeeze: 0.0,
            stage: Stage::new(Phase::Approach),
            hold: task.hold,
            ring_weight: if first >= 2 { c.lift_orientation_weight } else { c.lift_orientation_weight_one_below },
            inward,
            reference: at_start.clone(),
            chain: ChainState::new(&at_start),
            command_reference: start.clone(),
            command_chain: ChainState::new(&start),
            corrections: vec![Vector3::zeros(); 2 * n],
            last_t: None,
            grip: grip(robot, task, &g.shapes, first, surface.radius(), c),
        })
    }
}

impl GraspPlan {
    /// Its settings.
    pub fn config(&self) -> &GraspConfig {
        &self.config
    }

    /// What the planner found: the wrap, its residuals, the planner's time.
    pub fn report(&self) -> &GraspReport {
        &self.report
    }

    /// Weight of the wrap frame's orientation (0: free), chosen by the number of sections below the wrap.
    pub fn ring_weight(&self) -> f64 {
        self.ring_weight
    }

    /// The planned shapes at the end of each move, with the phase of the move.
    pub fn keyframes(&self) -> impl Iterator<Item = (Phase, &[Shape])> {
        self.moves.iter().map(|m| (m.phase, m.to.as_slice()))
    }
}

/// The shapes to command for `wanted` on `arm` (what sags into it, if the arm sags: the fitted command, or the
/// first-order one where the fit leaves the actuators' range), if its actuators can hold them; else what they
/// cannot do.
fn commanded_for(robot: &Robot, arm: &Arm, wanted: &[Shape]) -> Result<Vec<Shape>, String> {
    let mut fitted = Vec::new();
    arm.fitted_command(wanted, &mut fitted);
    let why = match holds(robot, arm, &fitted) {
        Ok(()) => return Ok(fitted),
        Err(why) => why,
    };
    let mut first = Vec::new();
    arm.command(wanted, &mut first);
    holds(robot, arm, &first).map(|()| first).map_err(|_| why)
}

/// Whether the actuators hold `command`: within their travel and, on an arm that sags (held by force), each
/// actuator's force within its range; else which does not, and by how much.
fn holds(robot: &Robot, arm: &Arm, command: &[Shape]) -> Result<(), String> {
    let mut actuators = vec![0.0; robot.actuator_count()];
    robot.drive.actuators(command, &mut actuators).map_err(|e| format!("its actuators cannot make it ({e})"))?;
    for (k, (a, r)) in actuators.iter().zip(&robot.limits.travel).enumerate() {
        if !(r.min - 1e-9..=r.max + 1e-9).contains(a) {
            return Err(format!("actuator {k} at {a:.4} beyond its travel [{:.4}, {:.4}]", r.min, r.max));
        }
    }
    if arm.sags() {
        for (i, sh) in command.iter().enumerate() {
            let Some(h) = robot.holding(i) else { continue };
            for (j, u) in h.load(sh.s, sh.kx, sh.ky).into_iter().enumerate() {
                if !(-1e-6..=1.0 + 1e-6).contains(&u) {
                    return Err(format!("section {i}'s actuator {j} at {:.0} % of its force range", 100.0 * u));
                }
            }
        }
    }
    Ok(())
}

/// The refusal of a plan whose `what` the actuators cannot hold against the arm's sag (`why`).
fn sag_refusal(name: &str, what: &str, why: &str) -> CannotDo {
    CannotDo::new(format!(
        "cannot grasp \"{name}\": too heavy: the arm sags under its weight and the object's, and holding the {what} \
         shape against it needs {why}"
    ))
}

/// Per section, what multiplies the task's squeeze. On the wrap of an arm that sags (its soft body presses the
/// object only as hard as its commanded overbend): a wrapping section of bending stiffness EI overbent by Δκ around
/// a ring of radius ρ presses the object with about F = EI Δκ / ρ at its end, and the wrap's sections together must
/// press with [`GraspConfig::grip_safety`] × m g / μ to hold the object's weight by friction; the squeeze grows
/// until each section gives its share (its curvature kept within 98 % of its limit). Elsewhere 1.
fn grip(robot: &Robot, task: &GraspTask, grasp: &[Shape], first: usize, radius: f64, c: GraspConfig) -> Vec<f64> {
    let n = grasp.len();
    let mut out = vec![1.0; n];
    let (mass, mu) = (task.object.mass, task.object.friction);
    if !c.sag || task.squeeze <= 0.0 || mu <= 0.0 || first >= n {
        return out;
    }
    let share = c.grip_safety * mass * 9.81 / mu / (n - first) as f64;
    let radii = robot.body_radii();
    for i in first..n {
        let (Some(ei), kappa) = (robot.effective_bending_stiffness(i), grasp[i].kappa()) else { continue };
        if kappa <= 0.0 {
            continue;
        }
        let need = share * (radius + radii[i]) / ei;
        let room = (0.98 * robot.sections[i].max_curvature / kappa - 1.0).max(0.0);
        out[i] = (need / (task.squeeze * kappa)).min(room / task.squeeze).max(1.0);
    }
    out
}

/// Where a point target goes, for the arm the controller observes.
struct Aim<'o, 'a> {
    o: &'o Observation<'a>,
    sag: bool,
    gain: f64,
    limit: f64,
    dt: f64,
}

impl Aim<'_, '_> {
    /// The target for the backbone point `at` whose planned position is `planned` and commanded (the model's,
    /// at the commanded shapes) `commanded`.
    /// - Measured on the model (no sensor shapes the estimate): the commanded position.
    /// - Measured on the sensed estimate, the arm its model: the planned position (feedback).
    /// - Measured on the sensed estimate, the arm sagging: the commanded position shifted by the estimate's
    ///   offset there (the model goes to the command, which sags into the plan: feedforward) and by
    ///   `correction`, the sensed error toward the plan integrated at `gain` up to `limit` (the statics' residual).
    fn at(
        &mut self,
        correction: &mut Vector3<f64>,
        at: BackbonePoint,
        planned: Vector3<f64>,
        commanded: Vector3<f64>,
    ) -> Vector3<f64> {
        let Some(e) = self.o.estimate.filter(|e| !e.is_model()) else { return commanded };
        if !self.sag {
            return planned;
        }
        let model = self.o.state.chain().point(at).translation.vector;
        let sensed = e.point(at, &model);
        *correction += (planned - sensed) * (self.gain * self.dt);
        let norm = correction.norm();
        if norm > self.limit {
            *correction *= self.limit / norm;
        }
        commanded + (sensed - model) + *correction
    }
}

impl Plan for GraspPlan {
    fn search(&self) -> Option<SearchReport> {
        let r = &self.report;
        Some(SearchReport { iterations: r.iterations, violation: r.violation.max(r.keyframe_violation), time: r.time })
    }

    /// With one section below the wrap, the lift tilts the ring.
    fn note(&self) -> Option<&'static str> {
        (self.first < 2).then_some(
            "one section below the wrap: its end cannot rise without turning, so the lift tilts the wrapped ring \
             (about 2h/s for a rise h, s the section's length) and the object rises less than commanded",
        )
    }

    fn update(&mut self, o: &Observation, command: &mut Command) -> Step {
        crate::clear(command);
        let c = self.config;
        let t = o.t;
        let n = self.from.len();
        // Move on when this move's time is up and the arm has arrived (or is overdue: reported, and go on).
        let mut timed_out = None;
        loop {
            let in_move = t - self.stage.since;
            let mv = &self.moves[self.current];
            let duration = mv.duration;
            let hold_for = if mv.phase == Phase::Hold {
                self.hold
            } else if mv.phase == Phase::Settle {
                c.settle
            } else {
                0.0
            };
            if self.stage.phase == Phase::Done || in_move < duration.max(hold_for) {
                break;
            }
            // Where the sensors place the arm, against the planned shapes; with no sensor shaping the estimate,
            // the model against the command.
            let chain = o.state.chain();
            let sensed = o.estimate.filter(|e| !e.is_model());
            let worst = (0..n)
                .map(|i| {
                    let model = chain.frame(i + 1).translation.vector;
                    match sensed {
                        Some(e) => (e.point(BackbonePoint::section_end(i), &model) - mv.ends[i]).norm(),
                        None => (model - mv.command_ends[i]).norm(),
                    }
                })
                .fold(0.0, f64::max);
            let tolerance = if mv.wrap_points { c.tolerance } else { c.wrap_tolerance };
            let done = worst < tolerance || {
                let overdue = in_move > duration.max(hold_for) + c.overtime;
                if overdue {
                    // Go on: the next move starts from where the arm is, and the run's criteria judge the grasp.
                    timed_out = Some(TimedOut {
                        phase: mv.phase,
                        after: in_move,
                        quantity: "the largest distance of a section end from its planned place",
                        unit: "m",
                        value: worst,
                        tolerance,
                        decision: Decision::GoOn,
                    });
                }
                overdue
            };
            if !done || self.current + 1 >= self.moves.len() {
                if done {
                    self.stage.enter(Phase::Done, t);
                }
                break;
            }
            self.from.clone_from(&self.moves[self.current].to);
            self.from_command.clone_from(&self.moves[self.current].command);
            self.from_squeeze = self.moves[self.current].squeeze;
            self.current += 1;
            self.stage.enter(self.moves[self.current].phase, t);
        }
        let mv = &self.moves[self.current];
        let phase = self.stage.phase;
        let tau = if phase == Phase::Done { 1.0 } else { ease((t - self.stage.since) / mv.duration) };
        lerp(&self.from, &mv.to, tau, &mut self.reference);
        self.chain.update(&self.reference);
        // On an arm that does not sag the command is the plan: one reference and one chain serve both.
        if c.sag {
            lerp(&self.from_command, &mv.command, tau, &mut self.command_reference);
            self.command_chain.update(&self.command_reference);
        }
        let (commands, command_chain) =
            if c.sag { (&self.command_reference, &self.command_chain) } else { (&self.reference, &self.chain) };
        let squeeze = self.from_squeeze + tau * (mv.squeeze - self.from_squeeze);
        let dt = self.last_t.map_or(0.0, |last| (t - last).clamp(0.0, 0.1));
        self.last_t = Some(t);
        let mut aim = Aim { o, sag: c.sag, gain: c.sag_correction_gain, limit: c.sag_correction_limit, dt };
        let speed = c.max_speed;
        let wrap_weight = c.wrap_point_weight;
        for i in 0..n {
            let wrap = i >= self.first;
            if wrap && !mv.wrap_points {
                if wrap_weight > 0.0 {
                    for (j, f) in WRAP_POINTS.into_iter().enumerate() {
                        let at = BackbonePoint { section: i, fraction: f };
                        // Squeezed: moved into the object by the squeeze, which the object resists with the arm's
                        // stiffness (the contact force).
                        let (into, radius) = self.inward[(i - self.first) * WRAP_POINTS.len() + j];
                        let planned = self.chain.point(at).translation.vector;
                        let commanded = command_chain.point(at).translation.vector;
                        let p = aim.at(&mut self.corrections[2 * i + j], at, planned, commanded)
                            + into * (radius * squeeze * self.grip[i]);
                        command.points.push(PointTarget {
                            max_speed: 2.0 * speed,
                            weight: wrap_weight,
                            ..PointTarget::new(at, p)
                        });
                    }
                }
                continue;
            }
            let at = BackbonePoint::section_end(i);
            let (planned, commanded) =
                (self.chain.frame(i + 1).translation.vector, command_chain.frame(i + 1).translation.vector);
            let p = aim.at(&mut self.corrections[2 * i + 1], at, planned, commanded);
            let mut target = PointTarget { max_speed: 2.0 * speed, ..PointTarget::new(at, p) };
            if i + 1 == self.first && self.ring_weight > 0.0 {
                // Measured on the model: the command's orientation.
                let r = UnitQuaternion::from_rotation_matrix(&command_chain.frame(i + 1).rotation);
                target = PointTarget { orientation_weight: self.ring_weight, ..target.with_rotation(r) };
            }
            command.points.push(target);
        }
        for (i, (sh, planned)) in commands.iter().zip(&self.reference).enumerate() {
            let wrap = i >= self.first;
            // The wrap squeezed: its planned curvature grown by the squeeze, on top of the command.
            let grow = if wrap { squeeze * self.grip[i] } else { 0.0 };
            let polar = Shape { s: sh.s, kx: sh.kx + grow * planned.kx, ky: sh.ky + grow * planned.ky }.to_polar();
            let mut target = ShapeTarget { gain: c.wrap_gain, ..ShapeTarget::new(i).curvature(polar.kappa, polar.phi) };
            if wrap {
                target = target.length(polar.s);
            } else {
                target.curvature_weight *= 0.1;
            }
            command.shapes.push(target);
        }
        command.tip = TipCommand::None;
        let objects_are_obstacles = phase == Phase::Approach;
        Step { phase, objects_are_obstacles, timed_out }
    }

    fn phase(&self) -> Phase {
        self.stage.phase
    }

    fn wrapping(&self) -> Option<std::ops::Range<usize>> {
        Some(self.first..self.from.len())
    }

    fn reserve(&self, command: &mut Command) {
        let n = self.from.len();
        command.points.reserve((2 * n).saturating_sub(command.points.len()));
        command.shapes.reserve(n.saturating_sub(command.shapes.len()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wholearm_core::world::{GraspObject, Obstacle, ObstacleShape};

    fn robot(name: &str) -> Robot {
        Robot::from_file(format!("{}/../../scenarios/robots/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
    }

    fn horizontal() -> Isometry3<f64> {
        Isometry3::new(Vector3::new(0.0, 0.0, 0.3), Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0))
    }

    fn can(radius: f64, at: Vector3<f64>) -> GraspObject {
        let body = Obstacle {
            name: "can".into(),
            shape: ObstacleShape::Cylinder { radius, half_length: 0.1 },
            pose: Isometry3::translation(at.x, at.y, at.z),
        };
        GraspObject { body, mass: 0.3, friction: 0.9 }
    }

    fn table(at: Vector3<f64>) -> Obstacle {
        Obstacle {
            name: "table".into(),
            shape: ObstacleShape::Box { half_extents: Vector3::new(0.13, 0.13, 0.1) },
            pose: Isometry3::translation(at.x, at.y, at.z - 0.2),
        }
    }

    fn task(object: GraspObject, obstacles: Vec<Obstacle>) -> GraspTask {
        GraspTask {
            base: horizontal(),
            object,
            obstacles,
            sections: None,
            start: None,
            squeeze: 0.05,
            lift: 0.06,
            hold: 2.0,
            place: None,
        }
    }

    /// A can 35 cm beside the arm's line, well beyond the band the old plan could reach (2–5 cm beside the arc of
    /// the sections below the wrap), on octarm4: the program finds a wrap whose surface error and constraint
    /// residual are within tolerance, the wrap more than 200° around.
    #[test]
    fn a_can_far_out_is_grasped_by_the_whole_arm() {
        let at = Vector3::new(0.7, 0.35, 0.3);
        let plan = GraspPlanner::default().plan(&task(can(0.09, at), vec![table(at)]), &robot("octarm4")).unwrap();
        let r = plan.report();
        assert!(r.surface_error < GraspConfig::default().surface_tolerance && r.violation < 1e-3, "{r:?}");
        assert!(r.enclosure > 200f64.to_radians(), "{r:?}");
        assert!(r.wrapping.start >= 1 && r.wrapping.end == 4, "{r:?}");
    }

    /// The arm hanging down (base frame z toward −z) wraps a can lying on its side (axis horizontal) held by two
    /// posts at its ends: the wrap lies across the axis between them.
    #[test]
    fn a_lying_can_is_grasped_by_a_hanging_arm() {
        let base = Isometry3::new(Vector3::new(0.0, 0.0, 1.45), Vector3::new(std::f64::consts::PI, 0.0, 0.0));
        let lying = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        let body = Obstacle {
            name: "can".into(),
            shape: ObstacleShape::Cylinder { radius: 0.08, half_length: 0.15 },
            pose: Isometry3::from_parts(Translation3::new(0.3, 0.0, 0.75), lying),
        };
        let post = |y: f64| Obstacle {
            name: format!("post {y}"),
            shape: ObstacleShape::Box { half_extents: Vector3::new(0.03, 0.02, 0.335) },
            pose: Isometry3::translation(0.3, y, 0.335),
        };
        let t = GraspTask {
            base,
            object: GraspObject { body, mass: 0.3, friction: 0.9 },
            obstacles: vec![post(-0.13), post(0.13)],
            ..task(can(0.09, Vector3::zeros()), vec![])
        };
        let plan = GraspPlanner::default().plan(&t, &robot("octarm4")).unwrap();
        let r = plan.report();
        assert!(r.surface_error < GraspConfig::default().surface_tolerance && r.violation < 1e-3, "{r:?}");
        assert!(r.along.abs() < 0.1, "the wrap lies between the posts: {r:?}");
    }

    /// A move whose arm does not arrive is reported when its overtime runs out, with its largest section-end
    /// error, and the plan goes on to the next move (here: an arm held at its start never reaches the approach's
    /// pre-wrap shape).
    #[test]
    fn a_move_the_arm_does_not_finish_is_reported_and_the_plan_goes_on() {
        let robot = robot("octarm");
        let at = Vector3::new(0.375, 0.165, 0.3);
        let t = GraspTask { sections: Some(2), ..task(can(0.09, at), vec![table(at)]) };
        let mut plan = GraspPlanner::default().plan(&t, &robot).unwrap();
        let state = wholearm_core::robot::ArmState::new(&robot).unwrap();
        let approach = plan.moves[0].duration;
        let c = GraspConfig::default();
        let mut command = Command::default();
        let mut got = Vec::new();
        for k in 0..=((approach + c.overtime + 1.0) * 100.0) as usize {
            let t = k as f64 * 0.01;
            let step = plan.update(&Observation { t, state: &state, object: None, estimate: None }, &mut command);
            got.extend(step.timed_out.map(|x| (t, x, step.phase)));
        }
        assert_eq!(got.len(), 1, "{got:?}");
        let (t, x, phase) = got[0];
        assert!(t > approach + c.overtime && t <= approach + c.overtime + 0.011, "{t}");
        assert_eq!(
            (x.phase, x.decision, phase, x.tolerance),
            (Phase::Approach, Decision::GoOn, Phase::Wrap, c.tolerance)
        );
        assert!(x.value > c.tolerance, "{x:?}");
    }

    /// On an arm that sags (the shipped grasp-cylinder's can, octarm horizontal), every move's command sags, by the
    /// robot's statics with the can's weight on the wrap from the lift on, onto the planned shapes' section ends
    /// within 1 cm, while the planned shapes themselves are 5 cm and more from their own sag; the actuators hold
    /// each command within their force range; the wrap's squeeze grows to grip the can; the same task planned for a
    /// stiff arm commands its planned shapes.
    #[test]
    fn a_plan_for_a_sagging_arm_commands_what_sags_into_its_shapes() {
        let robot = robot("octarm");
        let at = Vector3::new(0.375, 0.165, 0.3);
        let t = GraspTask { sections: Some(2), ..task(can(0.09, at), vec![table(at)]) };
        let config = GraspConfig { sag: true, ..GraspConfig::default() };
        let plan = GraspPlanner { config }.plan(&t, &robot).unwrap();
        let gravity = horizontal().inverse().rotation * Vector3::new(0.0, 0.0, -9.81);
        let worst =
            |a: &[Vector3<f64>], b: &[Vector3<f64>]| a.iter().zip(b).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        let mut sagged = Vec::new();
        let sagged_ends = |points: &[Vector3<f64>]| points.iter().skip(1).step_by(2).copied().collect::<Vec<_>>();
        for m in &plan.moves {
            let carried = matches!(m.phase, Phase::Lift | Phase::Hold | Phase::Place);
            let payload = carried.then_some(Payload { mass: 0.3, first: plan.first });
            robot.sagged_points(&m.command, &gravity, payload, &mut sagged).unwrap();
            let miss = worst(&sagged_ends(&sagged), &m.ends);
            assert!(miss < 0.01, "{:?}: the command sags {miss} m from the plan", m.phase);
            robot.sagged_points(&m.to, &gravity, payload, &mut sagged).unwrap();
            let uncompensated = worst(&sagged_ends(&sagged), &m.ends);
            assert!(uncompensated > 0.05, "{:?}: the planned shape itself sags only {uncompensated} m", m.phase);
            for (i, sh) in m.command.iter().enumerate() {
                let load = robot.holding(i).unwrap().load(sh.s, sh.kx, sh.ky);
                assert!(load.iter().all(|u| (0.0..=1.0).contains(u)), "{:?} section {i}: {load:?}", m.phase);
            }
        }
        assert!(plan.grip[plan.first..].iter().all(|g| *g > 1.0) && plan.grip[..plan.first].iter().all(|g| *g == 1.0));
        let stiff = GraspPlanner::default().plan(&t, &robot).unwrap();
        assert!(stiff.moves.iter().all(|m| m.command == m.to) && stiff.grip.iter().all(|g| *g == 1.0));
    }

    /// A can larger than the wrap can close around is refused before the arm moves, saying so; so is one too small
    /// for the wrapping sections' curvature.
    #[test]
    fn too_large_and_too_small_are_refused() {
        let at = Vector3::new(0.6, 0.3, 0.3);
        let e = GraspPlanner::default().plan(&task(can(0.3, at), vec![]), &robot("octarm")).unwrap_err();
        assert!(e.to_string().contains("cannot grasp \"can\": too large to wrap"), "{e}");
        let e = GraspPlanner::default().plan(&task(can(0.02, at), vec![]), &robot("octarm")).unwrap_err();
        assert!(e.to_string().contains("too small to wrap"), "{e}");
    }

    /// A can between the sizes of the arm's wraps (on octarm4, R = 7 cm: too large for the distal section alone to
    /// go round, too small for section 2 to bend about) is refused with both reasons, not only the first.
    #[test]
    fn a_can_between_wrap_sizes_is_refused_with_both_reasons() {
        let e = GraspPlanner::default().plan(&task(can(0.07, Vector3::new(0.6, 0.3, 0.3)), vec![]), &robot("octarm4"));
        let e = e.unwrap_err().to_string();
        assert!(e.contains("no number of wrapping sections fits it"), "{e}");
        assert!(e.contains("the 1 distal section(s) go at most 168° around it, less than 200°"), "{e}");
        assert!(e.contains("section 2 would bend to 9.615 1/m around it, beyond its 9.000 1/m"), "{e}");
    }

    /// Beyond the arm's length: out of reach.
    #[test]
    fn a_can_beyond_the_arm_is_out_of_reach() {
        let at = Vector3::new(2.5, 0.0, 0.3);
        let e = GraspPlanner::default().plan(&task(can(0.09, at), vec![]), &robot("octarm")).unwrap_err();
        assert!(e.to_string().contains("out of reach"), "{e}");
    }

    /// A heavy can whose lift would need more than the actuators below the wrap can give is too heavy.
    #[test]
    fn a_can_too_heavy_for_the_actuators_is_refused() {
        let at = Vector3::new(0.7, 0.35, 0.3);
        let mut heavy = can(0.09, at);
        heavy.mass = 20.0;
        let e = GraspPlanner::default().plan(&task(heavy, vec![table(at)]), &robot("octarm4")).unwrap_err();
        assert!(e.to_string().contains("too heavy"), "{e}");
    }

    /// A plan that places goes through place and release; one that does not ends holding.
    #[test]
    fn a_placing_plan_has_place_and_release_keyframes() {
        let at = Vector3::new(0.7, 0.35, 0.3);
        let t = GraspTask { place: Some(at + Vector3::new(0.0, 0.05, 0.0)), ..task(can(0.09, at), vec![table(at)]) };
        let plan = GraspPlanner::default().plan(&t, &robot("octarm4")).unwrap();
        let phases: Vec<Phase> = plan.keyframes().map(|(p, _)| p).collect();
        assert!(phases.contains(&Phase::Place) && phases.ends_with(&[Phase::Release]), "{phases:?}");
        let plan = GraspPlanner::default().plan(&task(can(0.09, at), vec![table(at)]), &robot("octarm4")).unwrap();
        assert_eq!(plan.keyframes().last().map(|(p, _)| p), Some(Phase::Hold));
    }
}
