//! The interface every task shares: a [`Planner`] checks a task against the robot once, before the arm moves, and
//! returns a [`Plan`] (or [`CannotDo`] with the reason); the plan then writes the controller's [`Command`] every
//! tick from an [`Observation`] and says which [`Phase`] it is in.

use nalgebra::Isometry3;
use wholearm_core::control::Command;
use wholearm_core::control::sensing::Estimate;
use wholearm_core::kinematics::Shape;
use wholearm_core::robot::{ArmState, Robot};

/// Why a planner refuses a task, found before the arm moves. Displays as `cannot do: <reason>`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CannotDo {
    /// What makes the task impossible, naming the quantity, its value and the limit.
    pub reason: String,
}

impl CannotDo {
    /// A refusal with this reason.
    pub fn new(reason: impl Into<String>) -> CannotDo {
        CannotDo { reason: reason.into() }
    }
}

impl std::fmt::Display for CannotDo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot do: {}", self.reason)
    }
}

impl std::error::Error for CannotDo {}

/// The phases of all tasks, in the order each task goes through its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Phase {
    /// Reach: the tip goes to the target (the only phase).
    Reach = 0,
    /// Explore: the tip goes to the point in front of the entrance, its z axis along the centreline.
    Align = 1,
    /// Explore: the tip target moves into the tunnel along the centreline, the backbone following.
    Insert = 2,
    /// Explore: the tip stays at the commanded depth.
    Dwell = 3,
    /// Explore: the tip target moves back out along the centreline.
    Retract = 4,
    /// Grasp: the start of the wrapping sections goes next to the object, the object still an obstacle.
    Approach = 5,
    /// Grasp: the wrapping sections bend around the object.
    Wrap = 6,
    /// Grasp: the wrap holds still before lifting.
    Settle = 7,
    /// Grasp: the wrap's start rises.
    Lift = 8,
    /// Grasp: the object is held up.
    Hold = 9,
    /// The task is over (explore: back at the entrance; grasp: held for the hold time, or placed and let go).
    /// Reach never ends.
    Done = 10,
    /// Grasp: the held object moves to where it is to be set down, and down onto its support.
    Place = 11,
    /// Grasp: the wrap opens and the arm backs away from the placed object.
    Release = 12,
}

impl Phase {
    /// The phase's name, as logs and summaries print it.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Reach => "reach",
            Phase::Align => "align",
            Phase::Insert => "insert",
            Phase::Dwell => "dwell",
            Phase::Retract => "retract",
            Phase::Approach => "approach",
            Phase::Wrap => "wrap",
            Phase::Settle => "settle",
            Phase::Lift => "lift",
            Phase::Hold => "hold",
            Phase::Done => "done",
            Phase::Place => "place",
            Phase::Release => "release",
        }
    }
}

/// What a plan reports each tick besides the command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// The phase after this tick's update.
    pub phase: Phase,
    /// Whether the graspable objects are obstacles for the controller now (false once the wrap begins).
    pub objects_are_obstacles: bool,
    /// A phase that ran out of time this tick, before its end condition held, and what the plan did about it;
    /// `None` on every other tick.
    pub timed_out: Option<TimedOut>,
}

impl Step {
    /// A step in `phase`, nothing timed out.
    pub fn new(phase: Phase, objects_are_obstacles: bool) -> Step {
        Step { phase, objects_are_obstacles, timed_out: None }
    }
}

/// A phase that ran out of time before its end condition held: which, how far from the condition, and what the
/// plan decided. A plan never moves on from a timed-out phase without saying so.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedOut {
    /// The phase that ran out of time.
    pub phase: Phase,
    /// How long it had run, s.
    pub after: f64,
    /// What its end condition measures (e.g. "the tip's distance from the point in front of the entrance").
    pub quantity: &'static str,
    /// The quantity's unit ("m", "rad").
    pub unit: &'static str,
    /// That quantity when time ran out.
    pub value: f64,
    /// What it had to come within to end the phase.
    pub tolerance: f64,
    /// What the plan did.
    pub decision: Decision,
}

/// What a plan does when a phase runs out of time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decision {
    /// Go on to the next phase as planned: close enough to carry on, or the next phase is the way back.
    GoOn,
    /// Stop the task here (the plan is then [`Phase::Done`] and holds the arm where it is asked to be): going on
    /// would do harm or cannot succeed. The run counts it as a failure.
    Abort,
}

impl Decision {
    /// The decision's name, as logs and summaries print it.
    pub fn name(self) -> &'static str {
        match self {
            Decision::GoOn => "went on",
            Decision::Abort => "aborted",
        }
    }
}

impl std::fmt::Display for TimedOut {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "phase {} timed out after {:.2} s: {} {:.4} {u}, to come within {:.4} {u}; {}",
            self.phase.name(),
            self.after,
            self.quantity,
            self.value,
            self.tolerance,
            self.decision.name(),
            u = self.unit
        )
    }
}

/// What a plan is told each tick.
#[derive(Clone, Copy, Debug)]
pub struct Observation<'a> {
    /// Time since the plan began, s.
    pub t: f64,
    /// The arm's state, base frame.
    pub state: &'a ArmState,
    /// Grasp: the object's pose now (world frame), as a tracker sees it; `None`: not tracked, the task's initial
    /// pose is used.
    pub object: Option<Isometry3<f64>>,
    /// The controller's estimate of the arm at its last tick (the model corrected by the sensors,
    /// `Controller::estimate`): where a plan that waits for the arm to arrive looks. `None`: the model.
    pub estimate: Option<&'a Estimate>,
}

/// A task in progress: built by a [`Planner`], updated once per tick.
pub trait Plan: Send {
    /// Fills `command` for this tick (tip, point, shape and posture targets, base frame) and moves the phase on.
    /// Allocates nothing once the command's target lists have grown to their size (after the first ticks).
    fn update(&mut self, observation: &Observation, command: &mut Command) -> Step;

    /// The current phase.
    fn phase(&self) -> Phase;

    /// Grows the command's target lists to the most this plan ever fills, so that [`Plan::update`] then
    /// allocates nothing (call it once, outside the real-time loop).
    fn reserve(&self, command: &mut Command);

    /// What this plan will not do that its task may lead a user to expect (a lift that tilts the wrapped ring,
    /// say), known when the plan is made, before the arm moves; `None` when there is nothing to say. A task the
    /// robot cannot do at all is a [`CannotDo`] instead.
    fn note(&self) -> Option<&'static str> {
        None
    }

    /// Grasp: the sections that wrap the object (chosen by the planner); `None` for other tasks.
    fn wrapping(&self) -> Option<std::ops::Range<usize>> {
        None
    }

    /// How the planner's search went, for a plan found by one (the grasp's shapes, the insertion's keyframes);
    /// `None` for a plan made without a search (a reach).
    fn search(&self) -> Option<SearchReport> {
        None
    }
}

/// How a planner's nonlinear search went (sequential QP with Clarabel subproblems): what every plan found by one
/// reports, whatever its task.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SearchReport {
    /// SQP iterations over every start and shape.
    pub iterations: usize,
    /// Largest constraint residual of a shape the plan uses (max(0, max c); 0.1 per mm of clearance).
    pub violation: f64,
    /// The planner's time, s (one core).
    pub time: f64,
}

/// Turns a task description into a [`Plan`], checking before the arm moves that the robot can do it.
pub trait Planner {
    /// The task description (plain data, world frame).
    type Task;
    /// The plan it makes.
    type Plan: Plan;

    /// The plan for `task` on `robot`, or why it cannot be done.
    fn plan(&self, task: &Self::Task, robot: &Robot) -> Result<Self::Plan, CannotDo>;
}

/// The current phase and when it began.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stage {
    pub(crate) phase: Phase,
    pub(crate) since: f64,
}

impl Stage {
    pub(crate) fn new(phase: Phase) -> Stage {
        Stage { phase, since: 0.0 }
    }

    pub(crate) fn enter(&mut self, phase: Phase, t: f64) {
        self.phase = phase;
        self.since = t;
    }
}

/// Numbers (name, value) that must be finite and positive: `Err` names the first that is not.
pub(crate) fn positive(numbers: &[(&str, f64)]) -> Result<(), CannotDo> {
    match numbers.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        None => Ok(()),
        Some((name, v)) => Err(CannotDo::new(format!("{name} = {v} must be finite and positive"))),
    }
}

/// A number that must be finite and not negative: `Err` names it, with the value and its `unit` (" m", or "").
pub(crate) fn not_negative(name: &str, v: f64, unit: &str) -> Result<(), CannotDo> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(CannotDo::new(format!("{name} {v}{unit} must be finite and not negative")))
    }
}

/// A task's start: the shapes given (one finite shape per section of `robot`), or `None`: the robot's home shape.
pub(crate) fn start_shapes(start: Option<&[Shape]>, robot: &Robot) -> Result<Vec<Shape>, CannotDo> {
    let n = robot.section_count();
    match start {
        Some(s) if s.len() != n => Err(CannotDo::new(format!("the start has {} shapes for {n} sections", s.len()))),
        Some(s) if !s.iter().all(Shape::is_finite) => Err(CannotDo::new("the start's shapes must be finite")),
        Some(s) => Ok(s.to_vec()),
        None => Ok(robot.home_shapes()),
    }
}
