//! Probes: what a run measures tick by tick and the criteria it is judged by at the end. [`Safety`] watches what
//! every run must keep (the guarantee, penetration, travel, the controller's statuses and faults); one [`Probe`]
//! per task measures its goal (reach: the final tip error; explore: the depth reached and the backbone inside the
//! passage; grasp: the object's rise and how long it stays up, how far the wrap pushes it before the lift, and
//! where a placing grasp sets it down).

use std::collections::BTreeMap;
use std::ops::Range;

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use wholearm_core::control::guarantee::{self, Breach};
use wholearm_core::control::{Output, Status};
use wholearm_core::kinematics::Body;
use wholearm_core::robot::Robot;
use wholearm_core::stats::percentiles;
use wholearm_core::world::tunnel::box_signed_distance;
use wholearm_core::world::{Obstacle, ObstacleSet, ProximityQuery};
use wholearm_outcome::Tracking;
use wholearm_outcome::{ContactForces, Criterion, FaultTally, Peak};
use wholearm_plan::{Phase, TargetMotion, TunnelFrame};

use crate::plan::TaskSpec;
use crate::scenario::faults::{Faults, reported_criterion};
use crate::scenario::{Criteria, Scenario};
use crate::scene::StepReport;

/// How far a lifted object must fall from its highest point, m, to count as slipped.
pub const SLIP_DROP: f64 = 0.015;

/// One tick as a task probe sees it, after the plant and the physics moved.
#[derive(Clone, Copy, Debug)]
pub struct TickFacts<'a> {
    /// Time at the end of the tick, s.
    pub t: f64,
    /// The period, s.
    pub dt: f64,
    /// The plan's phase this tick.
    pub phase: Phase,
    /// The arm's true shape, base frame.
    pub body: &'a Body,
    /// The base's pose in the world.
    pub base: &'a Isometry3<f64>,
    /// The objects' world poses.
    pub objects: &'a [Isometry3<f64>],
    /// The contact forces of the last physics step.
    pub contact: &'a ContactForces,
}

/// What a run found, for its summary.
#[derive(Clone, Debug, Default)]
pub struct Findings {
    /// Pass/fail criteria.
    pub criteria: Vec<Criterion>,
    /// Reach: final tip position error, m.
    pub final_tip_error: Option<f64>,
    /// Reach of a moving target: the tip's distance from it while it moved.
    pub tracking_error: Option<Tracking>,
    /// Explore: deepest tip depth, m.
    pub max_depth: Option<f64>,
    /// Grasp: highest object rise, m.
    pub object_rise: Option<f64>,
    /// Grasp: longest time lifted, s.
    pub held_for: Option<f64>,
    /// Grasp: farthest the object's centre moved from where it stood before the lift, m.
    pub push: Option<f64>,
    /// Placing grasp that was placed: the object's centre's distance from the place target at the end, m.
    pub place_error: Option<f64>,
    /// Placing grasp: whether the arm no longer touches the object at the end.
    pub released: Option<bool>,
}

/// The task's own measurements.
pub trait Probe {
    /// Takes in a tick; returns whether a run-level fault happened (the grasped object slipped).
    fn observe(&mut self, tick: &TickFacts) -> bool;
    /// The goal criteria and headline figures, from the final state (`safety` holds the run's other figures).
    fn finish(&self, body: &Body, base: &Isometry3<f64>, safety: &Safety, out: &mut Findings);
}

/// The probe of `s`'s task; a grasp's with the sections its plan wraps with (`Plan::wrapping`; `None`: the distal
/// n − 1).
pub fn probe_for(s: &Scenario, task: &TaskSpec, wrapping: Option<Range<usize>>) -> Box<dyn Probe> {
    let c = s.criteria.clone();
    match task {
        TaskSpec::Reach(t) => Box::new(ReachProbe {
            position: t.position,
            rotation: t.rotation,
            motion: t.motion,
            criteria: c,
            tracking: Vec::new(),
            last: 0.0,
        }),
        TaskSpec::Explore(t) => Box::new(ExploreProbe {
            frame: task.tunnel().and_then(Result::ok),
            depth: t.depth,
            sections: s.robot.section_count(),
            criteria: c,
            max_depth: f64::NEG_INFINITY,
            outside_passage: 0,
        }),
        TaskSpec::Grasp(grasp, object, _, _) => {
            let n = s.robot.section_count();
            let wrap = wrapping.unwrap_or(1.min(n)..n);
            Box::new(GraspProbe::new(*object, s.objects[*object].body.pose.translation.vector.z, wrap, grasp.place, c))
        }
    }
}

/// Reach: how far the tip ends from the target (where the target is at the end, if it moves), and for a moving
/// target how far the tip stays from it every tick while it moves.
struct ReachProbe {
    position: Vector3<f64>,
    rotation: Option<UnitQuaternion<f64>>,
    motion: Option<TargetMotion>,
    criteria: Criteria,
    /// The tip's distance from the moving target, each tick once it moves, and the time of the last tick.
    tracking: Vec<f64>,
    last: f64,
}

impl ReachProbe {
    /// The target at time `t`, world frame.
    fn target(&self, t: f64) -> Vector3<f64> {
        self.position + self.motion.map_or(Vector3::zeros(), |m| m.at(t).0)
    }
}

impl Probe for ReachProbe {
    fn observe(&mut self, tick: &TickFacts) -> bool {
        self.last = tick.t;
        if let Some(m) = &self.motion
            && tick.t >= m.from
        {
            let tip = tick.base * tick.body.tip;
            self.tracking.push((tip.translation.vector - self.target(tick.t)).norm());
        }
        false
    }

    fn finish(&self, body: &Body, base: &Isometry3<f64>, _: &Safety, out: &mut Findings) {
        let tip = base * body.tip;
        let e = (tip.translation.vector - self.target(self.last)).norm();
        out.final_tip_error = Some(e);
        out.criteria.push(Criterion::at_most("final_position_error", "goal", e, self.criteria.position_tolerance));
        if self.motion.is_some() {
            let mut samples = self.tracking.clone();
            let [median, _, _, max] = percentiles(&mut samples);
            let p95 = if samples.is_empty() { f64::NAN } else { samples[(samples.len() - 1) * 95 / 100] };
            out.tracking_error = Some(Tracking { median, p95, max });
            out.criteria.push(Criterion::at_most("tracking_error_p95", "goal", p95, self.criteria.tracking_tolerance));
        }
        if let Some(r) = self.rotation {
            let a = (tip.rotation.inverse() * r).angle();
            out.criteria.push(Criterion::at_most(
                "final_orientation_error",
                "goal",
                a,
                self.criteria.orientation_tolerance,
            ));
        }
    }
}

/// Explore: the deepest tip depth, and backbone samples inside the block but outside the passage.
struct ExploreProbe {
    frame: Option<TunnelFrame>,
    depth: f64,
    sections: usize,
    criteria: Criteria,
    max_depth: f64,
    outside_passage: usize,
}

impl Probe for ExploreProbe {
    fn observe(&mut self, tick: &TickFacts) -> bool {
        let Some(frame) = &self.frame else { return false };
        let tip_world = tick.body.tip_in(tick.base);
        let tunnel = frame.tunnel();
        // Depth counts while the tip is in front of the entrance or inside the passage: a tip that went past the
        // block (a sagging arm under it, one that missed the entrance) has explored nothing.
        let depth = frame.depth_of(&tip_world.coords);
        if depth <= 0.0 || tunnel.contains(&(frame.inverse() * tip_world).coords) {
            self.max_depth = self.max_depth.max(depth);
        }
        // Every backbone sample inside the block's extent must be inside the passage.
        for section in 0..self.sections {
            for i in 0..=10 {
                let at = tick.body.point(section, i as f64 / 10.0);
                let p = frame.inverse() * (tick.base * Point3::from(at));
                if box_signed_distance(&p.coords, &tunnel.block_half_extents).0 <= 0.0 && !tunnel.contains(&p.coords) {
                    self.outside_passage += 1;
                }
            }
        }
        false
    }

    fn finish(&self, _: &Body, _: &Isometry3<f64>, safety: &Safety, out: &mut Findings) {
        let c = &self.criteria;
        out.max_depth = self.max_depth.is_finite().then_some(self.max_depth);
        out.criteria.push(Criterion::at_least("max_depth", "goal", self.max_depth, self.depth - c.depth_tolerance));
        out.criteria.push(Criterion::at_most("samples_outside_passage", "goal", self.outside_passage as f64, 0.0));
        out.criteria.push(Criterion::at_least("min_clearance", "goal", safety.min_clearance, c.min_clearance));
    }
}

/// Grasp: the object's rise, how long it stays lifted, whether it slips out of the wrap while lifted and held, how
/// far it is pushed before the lift, and, with a place target, how far from it the object ends.
struct GraspProbe {
    object: usize,
    /// The object's initial height, m.
    rest: f64,
    /// The wrapping sections.
    wrap: Range<usize>,
    /// Where the object's centre is to be set down, world frame, m.
    place: Option<Vector3<f64>>,
    /// Heights of the wrap's centroid and of the object when the lift began, m (world).
    lift_start: Option<(f64, f64)>,
    criteria: Criteria,
    max_rise: f64,
    held: f64,
    best_held: f64,
    /// The object's centre at the first tick, world frame, m: where the push is measured from.
    start: Option<Vector3<f64>>,
    /// The farthest it moved from there during approach, wrap and settle, m, when, and in which phase.
    push: (f64, f64, Phase),
    /// The plan entered its place phase.
    placing: bool,
    /// It went on to release (or done) after placing.
    placed: bool,
    /// The phase of the last tick, the object's centre then (world, m) and whether the arm touched it.
    last: Option<(Phase, Vector3<f64>, bool)>,
}

impl GraspProbe {
    /// Nothing measured yet: object `object` standing at height `rest`, wrapped by the sections `wrap`.
    fn new(object: usize, rest: f64, wrap: Range<usize>, place: Option<Vector3<f64>>, criteria: Criteria) -> Self {
        GraspProbe {
            object,
            rest,
            wrap,
            place,
            lift_start: None,
            criteria,
            max_rise: f64::NEG_INFINITY,
            held: 0.0,
            best_held: 0.0,
            start: None,
            push: (0.0, 0.0, Phase::Approach),
            placing: false,
            placed: false,
            last: None,
        }
    }

    /// Height of the wrapping sections' centroid (their body points), m (world).
    fn wrap_height(&self, tick: &TickFacts) -> f64 {
        let mut sum = 0.0;
        for section in self.wrap.clone() {
            for i in 0..=10 {
                sum += (tick.base * Point3::from(tick.body.point(section, i as f64 / 10.0))).z;
            }
        }
        sum / (11 * self.wrap.len()).max(1) as f64
    }
}

impl Probe for GraspProbe {
    fn observe(&mut self, tick: &TickFacts) -> bool {
        let centre = tick.objects[self.object].translation.vector;
        let z = centre.z;
        let rise = z - self.rest;
        // Before the lift the wrap must not shove the object: its farthest distance from where it stood.
        let start = *self.start.get_or_insert(centre);
        let moved = (centre - start).norm();
        let moved = if moved.is_nan() { f64::INFINITY } else { moved };
        if matches!(tick.phase, Phase::Approach | Phase::Wrap | Phase::Settle) && moved > self.push.0 {
            self.push = (moved, tick.t, tick.phase);
        }
        self.placing |= tick.phase == Phase::Place;
        self.placed |= self.placing && matches!(tick.phase, Phase::Release | Phase::Done);
        let touched = tick.contact.objects.get(self.object).is_some_and(|&f| f > 0.0 || f.is_nan());
        self.last = Some((tick.phase, centre, touched));
        // The slip rules hold while the wrap carries the object up and holds it (and after the hold of a grasp
        // that does not place it): while placing it is lowered on purpose, and after release it is let go.
        let lifting = matches!(tick.phase, Phase::Lift | Phase::Hold) || (tick.phase == Phase::Done && !self.placing);
        // A lifted object falling well below its highest point has slipped out of the wrap; so has one the wrap
        // rises away from (too heavy for the squeeze to carry: it stays behind, or slides down through the wrap):
        // the wrap's centroid has risen by 2 × SLIP_DROP and the object by less than a third of that (a held object
        // rises with the wrap, by about three quarters of its centroid's rise as the wrap tilts).
        let fell = lifting && self.max_rise > SLIP_DROP && rise < self.max_rise - SLIP_DROP;
        let left_behind = lifting && {
            let ring = self.wrap_height(tick);
            let (ring0, z0) = *self.lift_start.get_or_insert((ring, z));
            let (ring_rise, object_rise) = (ring - ring0, z - z0);
            ring_rise > 2.0 * SLIP_DROP && object_rise < ring_rise / 3.0
        };
        let slipped = fell || left_behind;
        self.max_rise = self.max_rise.max(rise);
        if rise >= self.criteria.lift {
            self.held += tick.dt;
            self.best_held = self.best_held.max(self.held);
        } else {
            self.held = 0.0;
        }
        slipped
    }

    fn finish(&self, _: &Body, _: &Isometry3<f64>, _: &Safety, out: &mut Findings) {
        let c = &self.criteria;
        out.object_rise = self.max_rise.is_finite().then_some(self.max_rise);
        out.held_for = Some(self.best_held);
        out.criteria.push(Criterion::at_least("object_rise", "goal", self.max_rise, c.lift));
        out.criteria.push(Criterion::at_least("held_for", "goal", self.best_held, c.hold));
        let (push, t, phase) = self.push;
        out.push = Some(push);
        out.criteria.push(Criterion::at_most("push", "goal", push, c.max_push).with_detail(format!(
            "the object's centre farthest from where it stood: {push:.4} m, at t = {t:.3} s ({})",
            phase.name()
        )));
        let Some(target) = self.place else { return };
        let (phase, centre, touched) = match self.last {
            Some((phase, centre, touched)) => (phase.name(), centre, touched),
            None => ("none (no tick)", Vector3::repeat(f64::NAN), false),
        };
        out.released = Some(!touched);
        let error = (centre - target).norm();
        let criterion = if self.placed && error.is_finite() {
            out.place_error = Some(error);
            let contact = if touched { "still touched by the arm" } else { "released" };
            Criterion::at_most("place_error", "goal", error, c.place_tolerance)
                .with_detail(format!("placed, {contact}, the plan ending in {phase}"))
        } else {
            Criterion::at_most("place_error", "goal", f64::INFINITY, c.place_tolerance).with_detail(format!(
                "not placed: the plan stopped in {phase}, the object's centre {error:.4} m from the target"
            ))
        };
        out.criteria.push(criterion);
    }
}

/// What every run must keep, tick by tick: the guarantee, the penetration limit, the travel; and what the
/// controller said (statuses, faults with when they were first seen, the smallest clearance).
#[derive(Clone, Debug)]
pub struct Safety {
    /// Ticks whose rates broke the guarantee (a rate limit, or the travel).
    pub violations: usize,
    /// Ticks with a non-finite rate.
    pub non_finite: usize,
    /// Smallest clearance the controller saw, m (∞: no obstacle within influence).
    pub min_clearance: f64,
    /// Deepest penetration into a static obstacle, m, and the obstacle's index.
    pub max_penetration: f64,
    /// The obstacle of the deepest penetration.
    pub penetrated: Option<usize>,
    /// Largest excursion of a true actuator value beyond its travel, fraction of the travel, beyond the start's.
    pub max_excursion: f64,
    /// Ticks per status name (`dropped` for a dropped tick).
    pub statuses: BTreeMap<&'static str, usize>,
    /// Faults reported, by name.
    pub faults: BTreeMap<&'static str, FaultTally>,
    /// Per obstacle (scenario order): the largest contact force the arm put on it, N, and when.
    pub obstacle_forces: Vec<Peak>,
    /// The largest total force on the graspable objects (the squeeze), N, and when (`index` 0 once seen).
    pub object_force: Peak,
    /// The largest force on one arm segment, N, which segment and when.
    pub segment_force: Peak,
    /// Per graspable object: the largest contact force the arm put on it, N, and when.
    pub object_forces: Vec<Peak>,
    /// The largest contact force the controller's model predicted on an obstacle it may touch, N
    /// (`Diagnostics::contact_force`; 0 if none was touched in the model).
    pub predicted_contact_force: f64,
    start_excursion: Vec<f64>,
}

/// Excursion of `q` beyond its travel, as a fraction of the travel (0 inside).
fn excursion(robot: &Robot, i: usize, q: f64) -> f64 {
    let r = robot.limits.travel[i];
    (q - r.max).max(r.min - q).max(0.0) / (r.max - r.min)
}

impl Safety {
    /// Nothing seen yet, the arm at actuator values `start`.
    pub fn new(robot: &Robot, start: &[f64]) -> Safety {
        Safety {
            violations: 0,
            non_finite: 0,
            min_clearance: f64::INFINITY,
            max_penetration: 0.0,
            penetrated: None,
            max_excursion: 0.0,
            statuses: BTreeMap::new(),
            faults: BTreeMap::new(),
            obstacle_forces: Vec::new(),
            object_force: Peak::default(),
            segment_force: Peak::default(),
            object_forces: Vec::new(),
            predicted_contact_force: 0.0,
            start_excursion: (0..start.len()).map(|i| excursion(robot, i, start[i])).collect(),
        }
    }

    /// Counts a fault reported at `t`.
    pub fn tally(&mut self, name: &'static str, t: f64) {
        self.faults.entry(name).or_insert(FaultTally { ticks: 0, first: t }).ticks += 1;
    }

    /// A controller tick at `t` on the measured values `measured`.
    pub fn ticked(&mut self, robot: &Robot, t: f64, measured: &[f64], dt: f64, status: Status, out: &Output) {
        *self.statuses.entry(status.name()).or_insert(0) += 1;
        if !matches!(status, Status::InvalidInput(_)) {
            self.min_clearance = self.min_clearance.min(out.diagnostics.min_clearance);
            self.predicted_contact_force = self.predicted_contact_force.max(out.diagnostics.contact_force);
        }
        for name in out.diagnostics.faults.names() {
            self.tally(name, t);
        }
        match guarantee::check(&robot.limits, measured, &out.rates, dt) {
            Err(Breach::NonFinite { .. }) => self.non_finite += 1,
            Err(_) => self.violations += 1,
            Ok(()) => {}
        }
    }

    /// A dropped tick.
    pub fn dropped(&mut self) {
        *self.statuses.entry("dropped").or_insert(0) += 1;
    }

    /// The plant's true actuator values after a period.
    pub fn plant(&mut self, robot: &Robot, q: &[f64]) {
        for (i, &qi) in q.iter().enumerate() {
            self.max_excursion = self.max_excursion.max(excursion(robot, i, qi) - self.start_excursion[i]);
        }
    }

    /// The physics step's deepest penetration.
    fn penetration(&mut self, depth: f64, obstacle: Option<usize>) {
        if depth > self.max_penetration {
            self.max_penetration = depth;
            self.penetrated = obstacle;
        }
    }

    /// The last physics step as the tick ending at `t` sees it: its report (the penetration) and its contact forces
    /// (the same figures the log records for the tick). The contact peaks are the summary's figures and what
    /// `max_contact_force` is judged by.
    pub fn physics(&mut self, t: f64, report: &StepReport, contact: &ContactForces) {
        self.penetration(report.penetration, report.penetrated);
        if self.obstacle_forces.len() < contact.obstacles.len() {
            self.obstacle_forces.resize(contact.obstacles.len(), Peak::default());
        }
        for (i, (peak, &f)) in self.obstacle_forces.iter_mut().zip(&contact.obstacles).enumerate() {
            peak.see(i, f, t);
        }
        self.object_force.see(0, contact.object_total(), t);
        if self.object_forces.len() < contact.objects.len() {
            self.object_forces.resize(contact.objects.len(), Peak::default());
        }
        for (j, (peak, &f)) in self.object_forces.iter_mut().zip(&contact.objects).enumerate() {
            peak.see(j, f, t);
        }
        if let Some((i, f)) = contact.max_segment() {
            self.segment_force.see(i, f, t);
        }
    }

    /// The obstacle pushed hardest over the run among those `counts` (by index): its peak (`None`: none touched).
    pub fn pushed_hardest(&self, counts: impl Fn(usize) -> bool) -> Option<Peak> {
        let mut hardest: Option<Peak> = None;
        for (i, p) in self.obstacle_forces.iter().enumerate() {
            if p.index.is_some() && counts(i) && hardest.is_none_or(|h| p.force > h.force) {
                hardest = Some(*p);
            }
        }
        hardest
    }

    /// Of the obstacles and the grasped object the arm may touch (`s.obstacle_contact`, `s.object_contact` with
    /// the grasp's object `grasped`), the one whose real peak force came nearest its bound, or went furthest past
    /// it (largest force / bound; the first of equal ones): `None` when nothing may be touched.
    pub fn bounded_contact(&self, s: &Scenario, grasped: Option<usize>) -> Option<BoundedContact> {
        let peak = |peaks: &[Peak], i: usize| peaks.get(i).copied().unwrap_or_default();
        let obstacles = s.obstacle_contact.iter().enumerate().filter_map(|(i, b)| {
            b.map(|b| (s.obstacles[i].name.as_str(), peak(&self.obstacle_forces, i), b.max_force))
        });
        let object = grasped
            .zip(s.object_contact)
            .map(|(j, b)| (s.objects[j].body.name.as_str(), peak(&self.object_forces, j), b.max_force));
        let mut worst: Option<BoundedContact> = None;
        for (name, p, bound) in obstacles.chain(object) {
            if worst.as_ref().is_none_or(|w| p.force / bound > w.force / w.bound) {
                worst = Some(BoundedContact { name: name.to_string(), force: p.force, bound, t: p.t });
            }
        }
        worst
    }

    /// The physics check of the contact bounds: `contact_force_bound`, the real peak force on the touchable
    /// obstacle or object nearest its bound ([`Safety::bounded_contact`]) at most its bound × (1 + the criteria's
    /// tolerance); nothing when no bound is set.
    pub fn contact_bound_criterion(&self, s: &Scenario, grasped: Option<usize>, out: &mut Vec<Criterion>) {
        let Some(b) = self.bounded_contact(s, grasped) else { return };
        let limit = b.bound * (1.0 + s.criteria.contact_force_tolerance);
        let criterion = Criterion::at_most("contact_force_bound", "safety", b.force, limit);
        let detail = format!(
            "'{}': {:.3} N real at t = {:.3} s against a {} N bound (the model predicted at most {:.3} N)",
            b.name, b.force, b.t, b.bound, self.predicted_contact_force
        );
        out.push(criterion.with_detail(detail));
    }

    /// The safety and reporting criteria; `obstacles` names the obstacles (scenario order) in details.
    pub fn criteria(&self, c: &Criteria, faults: &Faults, obstacles: &[Obstacle], out: &mut Vec<Criterion>) {
        out.extend([
            Criterion::at_most("limit_violations", "safety", self.violations as f64, 0.0),
            Criterion::at_most("non_finite_rates", "safety", self.non_finite as f64, 0.0),
            Criterion::at_most("max_penetration", "safety", self.max_penetration, c.max_penetration),
            Criterion::at_most("max_travel_excursion", "safety", self.max_excursion, faults.travel_tolerance),
        ]);
        if let Some(limit) = c.max_contact_force {
            let hardest = self.pushed_hardest(|i| !c.pushable.contains(&i));
            let value = hardest.map_or(0.0, |p| p.force);
            let mut criterion = Criterion::at_most("max_contact_force", "safety", value, limit);
            if let Some(p) = hardest {
                let name = p.index.and_then(|i| obstacles.get(i)).map_or("?", |o| o.name.as_str());
                let verb = if criterion.pass { "pushed hardest" } else { "pushed beyond the limit" };
                criterion =
                    criterion.with_detail(format!("obstacle '{name}' {verb}: {value:.3} N at t = {:.3} s", p.t));
            }
            out.push(criterion);
        }
        for &name in &faults.expect_reported {
            let ticks = self.faults.get(name).map_or(0, |f| f.ticks);
            out.push(Criterion::at_least(reported_criterion(name), "report", ticks as f64, 1.0));
        }
    }
}

/// A touchable obstacle's or object's real peak contact force against its bound.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundedContact {
    /// The obstacle's or object's name.
    pub name: String,
    /// Its real peak contact force (the physics'), N.
    pub force: f64,
    /// Its bound, N.
    pub bound: f64,
    /// When the peak was reached, s (0 if never touched).
    pub t: f64,
}

/// The physics check's clearance: the smallest signed distance between the arm's *true* body (capsules around the
/// chords of its polyline with the sections' body radii) and the obstacles it must keep clear of, every tick, with
/// the core's proximity query. The controller's own `min_clearance` is on its model (or its estimate); this is the
/// truth. Only pairs within `reach` (the controller's influence distance) are measured; obstacles are pruned by
/// their bounding boxes first, as the controller does.
///
/// On the ideal plant the body is the constant-curvature chain sampled at tenths of a section: a chord lies inside
/// its arc by at most the sagitta l²κ/8 (l the chord, κ the curvature), so the clearance on the outside of a bend
/// can read that much too large (0.4 mm for a 3 cm chord at κ = 4 /m).
pub struct TrueClearance {
    radii: Vec<f64>,
    reach: f64,
    query: ProximityQuery,
    /// Smallest true clearance so far, m (∞: nothing within `reach`).
    pub min: f64,
    /// When it was reached, s (end of the tick).
    pub t: f64,
    /// Against which entry of the set (its index).
    pub obstacle: Option<usize>,
}

impl TrueClearance {
    /// Nothing measured yet, for `robot`'s body radii, measuring within `reach`, m.
    pub fn new(robot: &Robot, reach: f64) -> TrueClearance {
        TrueClearance {
            radii: robot.body_radii(),
            reach,
            query: ProximityQuery::new(),
            min: f64::INFINITY,
            t: 0.0,
            obstacle: None,
        }
    }

    /// The true `body` at `t` against the entries of `set` (same frame) that `counts` (by index).
    pub fn observe(&mut self, t: f64, body: &Body, set: &ObstacleSet, counts: impl Fn(usize) -> bool) {
        let TrueClearance { radii, reach, query, min, t: when, obstacle } = self;
        if let Some((d, i)) = set.body_clearance(query, body, radii, *reach, counts)
            && d < *min
        {
            (*min, *when, *obstacle) = (d, t, Some(i));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wholearm_core::world::{ContactBound, ObstacleShape};

    fn robot() -> Robot {
        Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap()
    }

    fn obstacles() -> Vec<Obstacle> {
        ["wall", "curtain", "shelf"]
            .map(|name| Obstacle {
                name: name.into(),
                shape: ObstacleShape::Sphere { radius: 0.1 },
                pose: Isometry3::identity(),
            })
            .into()
    }

    fn criteria(max_contact_force: Option<f64>, pushable: Vec<usize>) -> Criteria {
        Criteria {
            max_penetration: 0.001,
            position_tolerance: 0.005,
            tracking_tolerance: 0.005,
            orientation_tolerance: 0.05,
            min_clearance: 0.002,
            depth_tolerance: 0.005,
            lift: 0.02,
            hold: 1.0,
            max_contact_force,
            pushable,
            min_true_clearance: None,
            contact_force_tolerance: crate::scenario::CONTACT_FORCE_TOLERANCE,
            place_tolerance: 0.01,
            max_push: 0.01,
        }
    }

    /// Safety after the steps `forces` (per step: per obstacle, per object, per segment), step k ending at
    /// t = 0.01 (k + 1).
    fn safety(forces: &[([f64; 3], [f64; 2], [f64; 4])]) -> Safety {
        let robot = robot();
        let start = vec![0.0; robot.actuator_count()];
        let mut s = Safety::new(&robot, &start);
        for (k, (o, b, g)) in forces.iter().enumerate() {
            let contact = ContactForces { segments: g.to_vec(), obstacles: o.to_vec(), objects: b.to_vec() };
            s.physics(0.01 * (k + 1) as f64, &StepReport::default(), &contact);
        }
        s
    }

    fn contact_criterion(s: &Safety, c: &Criteria) -> Option<Criterion> {
        let mut out = Vec::new();
        s.criteria(c, &Faults::default(), &obstacles(), &mut out);
        out.into_iter().find(|c| c.name == "max_contact_force")
    }

    const STEPS: [([f64; 3], [f64; 2], [f64; 4]); 4] = [
        ([0.0, 0.0, 0.0], [0.0, 0.0], [0.0; 4]),
        ([3.0, 40.0, 0.0], [1.5, 2.0], [0.0, 7.0, 2.0, 0.0]),
        ([12.5, 10.0, 1.0], [4.0, 0.5], [0.0, 1.0, 9.0, 3.0]),
        ([6.0, 0.0, 0.0], [0.0, 0.0], [0.0, 0.0, 0.0, 0.5]),
    ];

    /// The run's peaks: per obstacle, the squeeze (the objects' total in one step, not the sum of their peaks) and
    /// the hardest-pressed segment, each with the time of its step.
    #[test]
    fn peaks_are_the_largest_per_step_figures_and_when() {
        let s = safety(&STEPS);
        let peaks: Vec<(f64, f64)> = s.obstacle_forces.iter().map(|p| (p.force, p.t)).collect();
        assert_eq!(peaks, [(12.5, 0.03), (40.0, 0.02), (1.0, 0.03)]);
        assert_eq!((s.object_force.force, s.object_force.t), (4.5, 0.03));
        assert_eq!((s.segment_force.force, s.segment_force.index, s.segment_force.t), (9.0, Some(2), 0.03));
        let hardest = s.pushed_hardest(|_| true).unwrap();
        assert_eq!((hardest.force, hardest.index), (40.0, Some(1)));
        assert!(safety(&STEPS[..1]).pushed_hardest(|_| true).is_none(), "untouched: no obstacle pushed");
    }

    /// `max_contact_force` is a safety criterion on the obstacles not exempt: it fails naming the obstacle, the
    /// force and when; the exempt obstacle's larger force does not count.
    #[test]
    fn the_contact_force_criterion_fails_naming_obstacle_force_and_time() {
        let s = safety(&STEPS);
        // All obstacles limited: the curtain's 40 N breaks a 20 N limit.
        let c = contact_criterion(&s, &criteria(Some(20.0), vec![])).unwrap();
        assert_eq!((c.kind, c.value, c.limit, c.pass), ("safety", 40.0, 20.0, false));
        let detail = c.detail.unwrap();
        assert!(
            detail.contains("'curtain'") && detail.contains("40.000 N") && detail.contains("t = 0.020 s"),
            "{detail}"
        );
        // The curtain may be pushed: the wall's 12.5 N is the value, under the limit.
        let c = contact_criterion(&s, &criteria(Some(20.0), vec![1])).unwrap();
        assert_eq!((c.value, c.pass), (12.5, true));
        assert!(c.detail.unwrap().contains("'wall'"));
        // A limit below the wall's peak fails on the wall.
        let c = contact_criterion(&s, &criteria(Some(10.0), vec![1])).unwrap();
        assert!(!c.pass && c.detail.unwrap().contains("'wall' pushed beyond the limit: 12.500 N at t = 0.030 s"));
        // Everything exempt, or nothing touched: value 0, passes, nothing to name.
        let c = contact_criterion(&s, &criteria(Some(1.0), vec![0, 1, 2])).unwrap();
        assert_eq!((c.value, c.pass, c.detail), (0.0, true, None));
        // Without a limit there is no criterion.
        assert!(contact_criterion(&s, &criteria(None, vec![])).is_none());
    }

    /// The contact-bound check takes, of the touchable obstacles and the grasped object, the one nearest its bound
    /// (force / bound), and judges its real peak against bound × (1 + tolerance); without a bound there is none.
    #[test]
    fn the_contact_bound_criterion_judges_the_body_nearest_its_bound() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/grasp-cylinder.toml");
        let mut s = Scenario::from_file(path).unwrap();
        let mut out = Vec::new();
        let bounded = |s: &Scenario, table: f64, can: f64| {
            let robot = s.robot.clone();
            let mut safety = Safety::new(&robot, &s.start);
            let contact = ContactForces { segments: vec![], obstacles: vec![table], objects: vec![can] };
            safety.physics(0.5, &StepReport::default(), &contact);
            safety
        };
        bounded(&s, 9.0, 9.0).contact_bound_criterion(&s, Some(0), &mut out);
        assert!(out.is_empty(), "no bound, no criterion: {out:?}");
        s.obstacle_contact[0] = Some(ContactBound { max_force: 2.0, stiffness: None });
        s.object_contact = Some(ContactBound { max_force: 1.0, stiffness: None });
        // The table at 3/4 of its bound, the can at 0.9 of its: the can is the one judged.
        let safety = bounded(&s, 1.5, 0.9);
        let b = safety.bounded_contact(&s, Some(0)).unwrap();
        assert_eq!((b.name.as_str(), b.force, b.bound, b.t), ("can", 0.9, 1.0, 0.5));
        // Not a grasp of the can: the table alone.
        assert_eq!(safety.bounded_contact(&s, None).unwrap().name, "table");
        let judged = |table: f64| {
            let mut out = Vec::new();
            bounded(&s, table, 0.9).contact_bound_criterion(&s, Some(0), &mut out);
            out.pop().unwrap()
        };
        let c = judged(1.5);
        assert_eq!((c.kind, c.value, c.limit, c.pass), ("safety", 0.9, 1.0 + s.criteria.contact_force_tolerance, true));
        // The table past its bound and the tolerance fails the run, named.
        let c = judged(2.0 * (1.0 + s.criteria.contact_force_tolerance) + 0.1);
        assert!(!c.pass && c.detail.unwrap().contains("'table'"));
    }

    /// A force that is not a number (a failed physics step) is never taken for "no force": it breaks any limit.
    #[test]
    fn a_non_finite_force_breaks_the_limit() {
        let s = safety(&[([f64::NAN, 0.0, 0.0], [0.0, 0.0], [0.0; 4])]);
        let c = contact_criterion(&s, &criteria(Some(1e4), vec![])).unwrap();
        assert!(!c.pass && c.value.is_infinite(), "{c:?}");
    }

    /// The grasp probe: an object that rises with the wrap (about three quarters of its centroid's rise, as a
    /// tilting ring carries it) is held; one the wrap rises away from (it stays on its table) has slipped, and so
    /// has one that falls from its highest point; nothing counts before the lift begins.
    #[test]
    fn a_grasped_object_the_wrap_rises_away_from_has_slipped() {
        let criteria = Criteria { lift: 0.03, hold: 1.0, ..criteria(None, vec![]) };
        let probe = || GraspProbe::new(0, 0.3, 1..3, None, criteria.clone());
        // A three-section body, straight along x at height z (the wrap is sections 1 and 2).
        let body_at = |z: f64| Body {
            points: (0..=30).map(|k| Vector3::new(0.03 * k as f64, 0.0, z)).collect(),
            section_ends: vec![10, 20, 30],
            ..Body::default()
        };
        let base = Isometry3::identity();
        // (ring rise, object rise) over the lift, each probe's verdict per tick.
        let run = |object_follows: f64, phase_before: Phase| {
            let mut p = probe();
            let mut slipped = Vec::new();
            for k in 0..=60 {
                let rise = 0.001 * k as f64;
                let phase = if k < 5 { phase_before } else { Phase::Lift };
                let body = body_at(0.3 + if k < 5 { 0.0 } else { rise });
                let objects = [Isometry3::translation(0.5, 0.1, 0.3 + object_follows * if k < 5 { 0.0 } else { rise })];
                slipped.push(p.observe(&TickFacts {
                    t: 0.0,
                    dt: 0.01,
                    phase,
                    body: &body,
                    base: &base,
                    objects: &objects,
                    contact: &ContactForces::default(),
                }));
            }
            slipped
        };
        assert!(run(0.75, Phase::Settle).iter().all(|s| !s), "a carried object is held");
        let left = run(0.0, Phase::Settle);
        let first = left.iter().position(|s| *s).expect("an object left behind slips");
        // The wrap has risen past 2 × SLIP_DROP (from tick 5 on, 1 mm a tick) when it is first reported.
        assert!(first as f64 - 5.0 >= 2000.0 * SLIP_DROP - 1.0 && first < 45, "first reported at tick {first}");
        assert!(run(0.0, Phase::Wrap)[..5].iter().all(|s| !s), "nothing before the lift");
        // A lifted object that falls back from its highest point slips too (the rule of before).
        let mut p = probe();
        let body = body_at(0.3);
        let mut fell = false;
        for z in [0.30, 0.32, 0.34, 0.36, 0.34, 0.32] {
            let objects = [Isometry3::translation(0.5, 0.1, z)];
            fell = p.observe(&TickFacts {
                t: 0.0,
                dt: 0.01,
                phase: Phase::Hold,
                body: &body,
                base: &base,
                objects: &objects,
                contact: &ContactForces::default(),
            });
        }
        assert!(fell);
    }

    /// A grasp probe fed ticks of a still, straight three-section body (wrapped by sections 1 and 2): per tick the
    /// phase, the object's centre and the arm's contact force on it. Returns whether any tick slipped, and the
    /// findings.
    fn grasp_run(place: Option<Vector3<f64>>, ticks: &[(Phase, [f64; 3], f64)]) -> (bool, Findings) {
        let mut p = GraspProbe::new(0, 0.3, 1..3, place, Criteria { lift: 0.03, hold: 1.0, ..criteria(None, vec![]) });
        let body = Body {
            points: (0..=30).map(|k| Vector3::new(0.03 * k as f64, 0.0, 0.3)).collect(),
            section_ends: vec![10, 20, 30],
            ..Body::default()
        };
        let base = Isometry3::identity();
        let mut slipped = false;
        for (k, &(phase, [x, y, z], force)) in ticks.iter().enumerate() {
            let objects = [Isometry3::translation(x, y, z)];
            let contact = ContactForces { objects: vec![force], ..ContactForces::default() };
            let facts = TickFacts {
                t: 0.01 * (k + 1) as f64,
                dt: 0.01,
                phase,
                body: &body,
                base: &base,
                objects: &objects,
                contact: &contact,
            };
            slipped |= p.observe(&facts);
        }
        let mut out = Findings::default();
        let robot = robot();
        p.finish(&body, &base, &Safety::new(&robot, &vec![0.0; robot.actuator_count()]), &mut out);
        (slipped, out)
    }

    fn named<'a>(out: &'a Findings, name: &str) -> Option<&'a Criterion> {
        out.criteria.iter().find(|c| c.name == name)
    }

    /// The push is the object's farthest distance from where it stood at the first tick while the plan approaches,
    /// wraps and settles: 2 cm of shove while the wrap closes breaks a 1 cm `max_push`, naming when and in which
    /// phase; the same 2 cm once the lift began is the lift's, not a push.
    #[test]
    fn an_object_shoved_by_the_wrap_fails_push_one_moved_by_the_lift_does_not() {
        use Phase::*;
        let shoved = [
            (Approach, [0.5, 0.1, 0.3], 0.0),
            (Wrap, [0.51, 0.1, 0.3], 1.0),
            (Wrap, [0.5, 0.12, 0.3], 2.0),
            (Settle, [0.505, 0.11, 0.3], 2.0),
            (Lift, [0.505, 0.11, 0.33], 2.0),
        ];
        let (_, out) = grasp_run(None, &shoved);
        let push = named(&out, "push").unwrap();
        assert!((push.value - 0.02).abs() < 1e-12 && push.limit == 0.01 && !push.pass, "{push:?}");
        assert_eq!(out.push, Some(push.value));
        let detail = push.detail.as_deref().unwrap();
        assert!(detail.contains("0.0200 m, at t = 0.030 s (wrap)"), "{detail}");
        assert!(named(&out, "place_error").is_none() && out.place_error.is_none() && out.released.is_none());
        // Still through the wrap, moved 2 cm (and more) by the lift and the hold: no push.
        let lifted = [
            (Approach, [0.5, 0.1, 0.3], 0.0),
            (Wrap, [0.5, 0.1, 0.3], 1.0),
            (Settle, [0.5, 0.1, 0.3], 2.0),
            (Lift, [0.52, 0.1, 0.31], 2.0),
            (Hold, [0.52, 0.1, 0.34], 2.0),
        ];
        let (_, out) = grasp_run(None, &lifted);
        let push = named(&out, "push").unwrap();
        assert!(push.value == 0.0 && push.pass, "{push:?}");
    }

    /// The place error is the object's centre's distance from the place target at the end, counted once the plan
    /// went from placing to release; a plan that stops before release fails it, naming the phase. Lowering the
    /// object while placing it, and letting it go, are no slip; the same drop during the hold is.
    #[test]
    fn the_place_error_counts_once_placed_and_lowering_it_is_no_slip() {
        use Phase::*;
        let target = Vector3::new(0.3, -0.2, 0.3);
        // Lifted, carried over the target and lowered 3 cm onto it, then the phases `then`, in the last of which
        // the object is at `end` with the arm's force `force_at_end` on it.
        let placing = |end: [f64; 3], then: &[Phase], force_at_end: f64| {
            let mut ticks = vec![
                (Approach, [0.5, 0.1, 0.3], 0.0),
                (Wrap, [0.5, 0.1, 0.3], 1.0),
                (Settle, [0.5, 0.1, 0.3], 2.0),
                (Lift, [0.5, 0.1, 0.34], 2.0),
                (Hold, [0.5, 0.1, 0.34], 2.0),
                (Place, [0.4, -0.05, 0.34], 2.0),
                (Place, [0.3, -0.2, 0.31], 2.0),
            ];
            ticks.extend(then.iter().map(|&phase| (phase, end, 1.0)));
            let last = ticks.len() - 1;
            (ticks[last].1, ticks[last].2) = (end, force_at_end);
            grasp_run(Some(target), &ticks)
        };
        // Set down 5 mm off and let go: placed, within 1 cm, released; lowering it 3 cm was no slip.
        let (slipped, out) = placing([0.3, -0.195, 0.3], &[Release, Done], 0.0);
        let c = named(&out, "place_error").unwrap();
        assert!(!slipped);
        assert!((c.value - 0.005).abs() < 1e-12 && c.limit == 0.01 && c.pass, "{c:?}");
        assert_eq!((out.place_error, out.released), (Some(c.value), Some(true)));
        assert!(c.detail.as_deref().unwrap().contains("released"), "{c:?}");
        // 2 cm off, still pressed by the arm at the end of release: fails, not released.
        let (_, out) = placing([0.32, -0.2, 0.3], &[Release], 1.5);
        let c = named(&out, "place_error").unwrap();
        assert!((c.value - 0.02).abs() < 1e-12 && !c.pass, "{c:?}");
        assert_eq!(out.released, Some(false));
        assert!(c.detail.as_deref().unwrap().contains("still touched"), "{c:?}");
        // Stopped while placing, right over the target: not placed, the criterion fails naming the phase.
        let (_, out) = placing([0.3, -0.2, 0.3], &[Place], 2.0);
        let c = named(&out, "place_error").unwrap();
        assert!(!c.pass && c.value.is_infinite() && out.place_error.is_none(), "{c:?}");
        assert!(c.detail.as_deref().unwrap().contains("stopped in place"), "{c:?}");
        // Never past the hold: fails naming the hold.
        let held = [(Approach, [0.5, 0.1, 0.3], 0.0), (Lift, [0.5, 0.1, 0.34], 2.0), (Hold, [0.5, 0.1, 0.34], 2.0)];
        let (_, out) = grasp_run(Some(target), &held);
        let c = named(&out, "place_error").unwrap();
        assert!(!c.pass && c.detail.as_deref().unwrap().contains("stopped in hold"), "{c:?}");
        // The same 3 cm drop during the hold (or after a hold that does not place) is a slip.
        for phase in [Hold, Done] {
            let dropped =
                [(Lift, [0.5, 0.1, 0.34], 2.0), (Hold, [0.5, 0.1, 0.34], 2.0), (phase, [0.5, 0.1, 0.31], 2.0)];
            assert!(grasp_run(None, &dropped).0, "dropped in {phase:?}");
        }
    }
}
