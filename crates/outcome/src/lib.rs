//! What a run produces, as plain data: the view of each tick that observers (the log, a live view) receive, and the
//! summary of measurements, criteria and the verdict at the end. The run harness (`wholearm-sim`) fills them; the
//! log (`wholearm-log`) writes and reads them. Neither knows the other: they meet here.

use std::collections::BTreeMap;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};
use wholearm_core::control::{Command, Output, Sensors};
use wholearm_core::kinematics::Body;
use wholearm_core::robot::ArmState;
use wholearm_core::stats::percentiles_us;

/// The run-level fault of a grasp whose object fell out of the wrap (the controller's own faults are in
/// [`wholearm_core::control::FaultSet`]).
pub const OBJECT_SLIPPED: &str = "object_slipped";

/// One criterion's result.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Criterion {
    /// What is checked.
    pub name: &'static str,
    /// "safety" (must hold even when the goal is expected to fail), "report" (a fault that must be reported, also
    /// always) or "goal".
    pub kind: &'static str,
    /// The measured value.
    pub value: f64,
    /// The threshold.
    pub limit: f64,
    /// "<=" or ">=": how value must compare to limit.
    pub comparison: &'static str,
    /// Whether it holds.
    pub pass: bool,
    /// What the value is about, when a number alone does not say it (`max_contact_force`: the obstacle and when);
    /// absent from the JSON when there is nothing to add.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
}

impl Criterion {
    /// `value <= limit`.
    pub fn at_most(name: &'static str, kind: &'static str, value: f64, limit: f64) -> Self {
        Criterion { name, kind, value, limit, comparison: "<=", pass: value <= limit, detail: None }
    }
    /// `value >= limit`.
    pub fn at_least(name: &'static str, kind: &'static str, value: f64, limit: f64) -> Self {
        Criterion { name, kind, value, limit, comparison: ">=", pass: value >= limit, detail: None }
    }
    /// The same criterion, saying what its value is about.
    pub fn with_detail(self, detail: impl Into<String>) -> Self {
        Criterion { detail: Some(detail.into()), ..self }
    }
}

/// When a phase began and ended.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PhaseSpan {
    /// Phase name.
    pub name: &'static str,
    /// Start, s.
    pub start: f64,
    /// End, s.
    pub end: f64,
}

/// A phase that ran out of time before its end condition held, as the plan reported it (`TimedOut` of the plan
/// crate), and what the plan decided.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct PhaseTimeout {
    /// The phase's name.
    pub phase: &'static str,
    /// When it ran out, s.
    pub t: f64,
    /// How long it had run, s.
    pub after: f64,
    /// What its end condition measures.
    pub quantity: &'static str,
    /// The quantity's unit.
    pub unit: &'static str,
    /// That quantity when time ran out.
    pub value: f64,
    /// What it had to come within.
    pub tolerance: f64,
    /// "went on" (to the next phase as planned) or "aborted" (the task stopped there: the run fails).
    pub decision: &'static str,
}

impl PhaseTimeout {
    /// Whether the plan stopped the task.
    pub fn aborted(&self) -> bool {
        self.decision == ABORTED
    }
}

impl std::fmt::Display for PhaseTimeout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let PhaseTimeout { phase, t, after, quantity, value, tolerance, unit, decision } = *self;
        f.write_str(&timeout_text(phase, t, after, quantity, value, tolerance, unit, decision))
    }
}

/// How a phase timeout reads (in `run`'s output, the log's `/log` event and `review`): what [`PhaseTimeout`]
/// displays, from its fields.
#[allow(clippy::too_many_arguments)]
pub fn timeout_text(
    phase: &str,
    t: f64,
    after: f64,
    quantity: &str,
    value: f64,
    tolerance: f64,
    unit: &str,
    decision: &str,
) -> String {
    format!(
        "t = {t:.3} s: phase {phase} timed out after {after:.2} s: {quantity} {value:.4} {unit}, to come within \
         {tolerance:.4} {unit}; {decision}"
    )
}

/// [`PhaseTimeout::decision`] of a plan that stopped its task.
pub const ABORTED: &str = "aborted";

/// Latency percentiles, µs.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Latency {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl Latency {
    /// Percentiles of durations in seconds, in µs.
    pub fn of(samples: &mut [f64]) -> Latency {
        let [p50, p99, _, max] = percentiles_us(samples);
        Latency { p50, p99, max }
    }
}

/// How far the tip stayed from a moving target, over every tick while it moved, m.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Tracking {
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

/// How often a fault was reported.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct FaultTally {
    /// Ticks it was reported in.
    pub ticks: usize,
    /// When it was first reported, s.
    pub first: f64,
}

/// What a run's `[faults]` injected.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Injected {
    /// Ticks the controller was not called in.
    pub dropped_ticks: usize,
    /// Ticks the loop woke late in.
    pub late_ticks: usize,
}

/// One sensor's readings over a run.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct SensorTally {
    /// Readings made available to the controller.
    pub readings: usize,
    /// Samples lost to dropouts and outages.
    pub lost: usize,
    /// Time the sensor was out, s: the sampling periods lost.
    pub out_time: f64,
}

/// What the sensors of a run delivered and what the controller made of them.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct SensorsSummary {
    /// The tip tracker, if the arm carries one.
    pub tracker: Option<SensorTally>,
    /// The shape sensor, if the arm carries one.
    pub shape: Option<SensorTally>,
    /// Largest model error the controller estimated at the tip over the run, m (|`sensing.tip_offset`|).
    pub max_tip_offset: f64,
    /// Largest model error the controller estimated at a sensed backbone point, m (`sensing.shape_offset`).
    pub max_shape_offset: f64,
    /// Ticks in which the tasks held because a sensor was silent (`sensing.holding`).
    pub holding_ticks: usize,
}

/// How a planner's nonlinear search went (a grasp's shapes, an insertion's keyframes), as the run's summary has it.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct PlanSearch {
    /// SQP iterations over every start and shape.
    pub iterations: usize,
    /// Largest constraint residual of a shape the plan uses (max(0, max c); 0.1 per mm of clearance).
    pub violation: f64,
    /// The planner's time, s (in the run's wall time, one core).
    pub time: f64,
}

/// The wholearm version that built this crate (the workspace's version).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The commit this crate was built from (`git describe --always --dirty`: `-dirty` when the sources differed from
/// it), or "unknown" when built outside a git checkout (`build.rs`).
pub const BUILD_COMMIT: &str = env!("WHOLEARM_BUILD_COMMIT");

/// What produced a run, enough to run it again exactly: the build, the scenario and robot files' text, the family
/// instance and what it drew, the seeds and the resolved configuration. Every summary carries it and every log
/// records it (an MCAP metadata record `wholearm` and the two files as attachments); `wholearm run --from LOG`
/// reruns from it.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Provenance {
    /// The wholearm version that ran ([`VERSION`]).
    pub version: String,
    /// The commit it was built from ([`BUILD_COMMIT`]).
    pub commit: String,
    /// The scenario file, as the run was given it.
    pub scenario_file: String,
    /// The scenario file's text, as read (a family's file: the whole family, `[family]` included).
    pub scenario_text: String,
    /// The scenario's `robot` field, as written (relative to the scenario file).
    pub robot_file: String,
    /// The robot file's text, as read.
    pub robot_text: String,
    /// For a family instance: the family's name.
    pub family: Option<String>,
    /// For a family instance: its index (`wholearm run FILE --instance K`).
    pub instance: Option<usize>,
    /// For a family instance: the value drawn for each varied field, then each linked field's, in file order.
    pub drawn: Vec<(String, f64)>,
    /// Every seed of the run by where it comes from (`family.seed`, `faults.seed`, `sensors.tracker.seed`, …).
    pub seeds: BTreeMap<String, u64>,
    /// For a family instance: the scenario as it ran, TOML with the drawn values in place and no `[family]`.
    pub instance_toml: Option<String>,
    /// The controller's resolved configuration, every default filled in (Rust debug notation).
    pub controller: String,
}

/// Everything a run measured, and its verdict.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Scenario file.
    pub file: String,
    /// Robot name.
    pub robot: String,
    /// Task kind.
    pub task: &'static str,
    /// What the rates drove: "ideal" or "compliant" (the scenario's `[plant] kind`).
    pub plant: &'static str,
    /// "pass" or "fail": what the scenario expects.
    pub expect: &'static str,
    /// "pass" or "fail": whether every criterion held.
    pub outcome: &'static str,
    /// "pass", "expected failure", "UNEXPECTED FAILURE", "UNEXPECTED PASS" or "interrupted".
    pub verdict: &'static str,
    /// True for the two unexpected verdicts.
    pub unexpected: bool,
    /// Per criterion.
    pub criteria: Vec<Criterion>,
    /// What the plan said, before the arm moved, it would not do that the task may expect (`Plan::note`).
    pub plan_note: Option<&'static str>,
    /// How the planner's search went, before the arm moved (`Plan::search`; null for a plan made without one).
    pub plan_search: Option<PlanSearch>,
    /// Smallest clearance between the arm's capsules and any obstacle the controller saw, m (None: never within
    /// its influence distance).
    pub min_clearance: Option<f64>,
    /// The physics check's smallest clearance: the smallest signed distance between the arm's *true* body (the
    /// compliant arm's, or the ideal plant's chain) and the obstacles it must keep clear of (not those it may
    /// touch, nor an object being wrapped), every tick, m (JSON `min_true_clearance`; null: never within the
    /// controller's influence distance).
    pub min_true_clearance: Option<f64>,
    /// When `min_true_clearance` was reached, s, end of the tick (null with it).
    pub min_true_clearance_at: Option<f64>,
    /// The obstacle or object of `min_true_clearance` (null with it).
    pub min_true_clearance_of: Option<String>,
    /// Deepest penetration of the arm into a static obstacle reported by the physics scene, m.
    pub max_penetration: f64,
    /// The obstacle of that penetration.
    pub penetrated: Option<String>,
    /// Reach: final tip position error, m (from where a moving target is at the end).
    pub final_tip_error: Option<f64>,
    /// Reach of a moving target: the tip's distance from it while it moved.
    pub tracking_error: Option<Tracking>,
    /// Explore: deepest tip depth along the centreline, m.
    pub max_depth: Option<f64>,
    /// Grasp: highest rise of the object's centre, m, and the longest time it stayed above the criterion, s.
    pub object_rise: Option<f64>,
    /// Grasp: longest time the object stayed lifted, s.
    pub held_for: Option<f64>,
    /// Grasp: the push during the wrap — the farthest the object's centre moved from where it stood at the first
    /// tick while the plan approached, wrapped and settled (before the lift), m (criterion `push`, at most
    /// `max_push`; null for other tasks).
    pub push: Option<f64>,
    /// Placing grasp (a `place` target): the object's centre's distance from the target at the end of the run, m,
    /// once the plan went on from placing to release (criterion `place_error`, at most `place_tolerance`; null for
    /// other tasks and for a placing grasp that stopped before release: the criterion then names the phase).
    pub place_error: Option<f64>,
    /// Placing grasp: whether the arm no longer touches the object at the end of the run (no contact force on it in
    /// the last physics step; null for other tasks and grasps without a place target).
    pub released: Option<bool>,
    /// Ticks whose rates broke a rate or travel limit (the controller guarantees 0).
    pub limit_violations: usize,
    /// Ticks with a non-finite rate (the controller guarantees 0).
    pub non_finite: usize,
    /// Ticks per controller status.
    pub statuses: BTreeMap<&'static str, usize>,
    /// Faults reported (by the controller's monitor, or `object_slipped` by the run): ticks and first time.
    pub faults: BTreeMap<&'static str, FaultTally>,
    /// Injected faults: ticks dropped and ticks late.
    pub injected: Injected,
    /// Largest excursion of the true actuator values beyond their travel, beyond where they started, as a fraction
    /// of the travel.
    pub max_travel_excursion: f64,
    /// Phases with their times.
    pub phases: Vec<PhaseSpan>,
    /// The phases that ran out of time, in order, with what the plan decided (empty: every phase ended on its
    /// condition).
    pub timeouts: Vec<PhaseTimeout>,
    /// Control ticks.
    pub ticks: usize,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Wall-clock time of the run, s.
    pub wall_time: f64,
    /// Simulated time over wall time.
    pub speedup: f64,
    /// Controller tick latency.
    pub tick_us: Latency,
    /// Physics step latency.
    pub physics_us: Latency,
    /// Largest contact force the arm put on any one obstacle over the run, N (JSON `max_contact_force`; null: no
    /// obstacle was touched with a force, which includes fixed obstacles against the ideal kinematic arm: neither
    /// body is dynamic, so the physics measures no force there).
    pub max_contact_force: Option<f64>,
    /// The obstacle of `max_contact_force` (JSON `pushed_hardest`, null with it).
    pub pushed_hardest: Option<String>,
    /// When `max_contact_force` was reached, s, end of the tick (JSON `pushed_hardest_at`, null with it).
    pub pushed_hardest_at: Option<f64>,
    /// Largest total contact force on the graspable objects over the run, N: the squeeze (JSON `max_object_force`;
    /// 0 without objects or contact).
    pub max_object_force: f64,
    /// Largest contact force on any one arm segment over the run, N (JSON `max_segment_force`; 0 without contact).
    pub max_segment_force: f64,
    /// The segment of `max_segment_force`, base first (JSON `hardest_segment`; null without contact).
    pub hardest_segment: Option<usize>,
    /// Of the obstacles and the grasped object the arm may touch (those with a contact bound), the real peak
    /// contact force of the one nearest its bound (largest force / bound), N, as the physics measured it (JSON
    /// `max_bounded_contact_force`; null: no bound set).
    pub max_bounded_contact_force: Option<f64>,
    /// Its bound, N (null with it).
    pub contact_force_bound: Option<f64>,
    /// The largest contact force the controller's model predicted on a touchable obstacle over the run, N
    /// (`Diagnostics::contact_force`; null without a bound).
    pub max_predicted_contact_force: Option<f64>,
    /// The sensors' record (JSON `sensors`; null for an arm without sensors).
    pub sensors: Option<SensorsSummary>,
    /// What produced the run.
    pub provenance: Provenance,
}

/// The largest of a series of forces, N, where (an index) and when (s); a force that is not a number counts as
/// infinite (a physics step that failed is never taken for "no force").
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Peak {
    /// The largest force so far, N (0: none yet).
    pub force: f64,
    /// Its index (obstacle, object or segment), `None` while no force above 0 was seen.
    pub index: Option<usize>,
    /// When, s.
    pub t: f64,
}

impl Peak {
    /// Takes in `force` on `index` at `t`: kept if larger than the peak so far (the first of equal forces stays).
    pub fn see(&mut self, index: usize, force: f64, t: f64) {
        let force = if force.is_nan() { f64::INFINITY } else { force };
        if force > self.force {
            *self = Peak { force, index: Some(index), t };
        }
    }
}

/// The contact forces of a physics step, N: the magnitude of the total contact force (normal and friction) each
/// arm segment, obstacle and object received.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContactForces {
    /// Per arm segment (capsule of the ideal arm, rigid segment of the compliant one), base first.
    pub segments: Vec<f64>,
    /// Per obstacle, in the scenario's order: the force the arm puts on it.
    pub obstacles: Vec<f64>,
    /// Per graspable object: the force the arm puts on it.
    pub objects: Vec<f64>,
}

impl ContactForces {
    /// The obstacle pushed hardest this step: its index and force (`None`: no obstacle force above 0).
    pub fn max_obstacle(&self) -> Option<(usize, f64)> {
        largest(&self.obstacles)
    }

    /// The arm segment pushed hardest this step: its index and force (`None`: no segment force above 0).
    pub fn max_segment(&self) -> Option<(usize, f64)> {
        largest(&self.segments)
    }

    /// The total force on the graspable objects this step, N: the squeeze.
    pub fn object_total(&self) -> f64 {
        self.objects.iter().sum()
    }
}

/// The largest entry above 0 and its index (the first of equal ones; NaN counts as infinite).
fn largest(forces: &[f64]) -> Option<(usize, f64)> {
    let mut peak = Peak::default();
    for (i, &f) in forces.iter().enumerate() {
        peak.see(i, f, 0.0);
    }
    peak.index.map(|i| (i, peak.force))
}

/// Everything the run loop knows at the end of a tick, for observers (logs).
pub struct TickView<'a> {
    /// Simulated time at the end of the tick, s.
    pub t: f64,
    /// The current phase.
    pub phase: &'static str,
    /// The controller's output.
    pub output: &'a Output,
    /// The actuator state after the plant moved and the constant-curvature shape it implies (base frame): the
    /// controller's model of the arm.
    pub state: &'a ArmState,
    /// The arm's true shape (base frame): `state`'s backbone on the ideal plant, the physics' on a compliant one.
    pub body: &'a Body,
    /// The contact forces of the last physics step.
    pub contact: &'a ContactForces,
    /// The objects' world poses.
    pub objects: &'a [Isometry3<f64>],
    /// The command of this tick.
    pub command: &'a Command,
    /// The physics step's deepest static penetration, m.
    pub penetration: f64,
    /// World poses of the obstacles the scenario moves, in `faults.moving` order.
    pub moving: &'a [Isometry3<f64>],
    /// Run-level faults of this tick (the grasped object slipped).
    pub object_slipped: bool,
    /// The phase that ran out of time this tick, if one did.
    pub timed_out: Option<PhaseTimeout>,
    /// The tick was dropped (an injected fault): the controller did not run and `output` is the last tick's.
    pub dropped: bool,
    /// The sensor readings the controller was given this tick (the latest of each sensor in the loop; none
    /// without sensors).
    pub sensors: Sensors<'a>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_figures_are_its_largest_forces_and_the_squeeze() {
        let c =
            ContactForces { segments: vec![0.0, 3.0, 3.0, 1.0], obstacles: vec![0.0, 0.0], objects: vec![1.5, 2.25] };
        assert_eq!(c.max_segment(), Some((1, 3.0)), "the first of equal forces");
        assert_eq!(c.max_obstacle(), None, "no obstacle touched");
        assert_eq!(c.object_total(), 3.75);
        let broken = ContactForces { obstacles: vec![2.0, f64::NAN], ..ContactForces::default() };
        assert_eq!(broken.max_obstacle(), Some((1, f64::INFINITY)));
    }

    /// A criterion's detail is in the JSON only when it has one (the summaries of before keep their shape).
    #[test]
    fn a_criterion_detail_is_serialized_only_when_present() {
        let plain = serde_json::to_value(Criterion::at_most("x", "safety", 1.0, 2.0)).unwrap();
        assert!(plain.get("detail").is_none(), "{plain}");
        let told = serde_json::to_value(Criterion::at_most("x", "safety", 3.0, 2.0).with_detail("on 'wall'")).unwrap();
        assert_eq!((told["detail"].as_str(), told["pass"].as_bool()), (Some("on 'wall'"), Some(false)));
    }
}
