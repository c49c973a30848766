//! The insertion as a sequence of whole-arm shapes, planned before the arm moves.
//!
//! A follow-the-leader rule that only asks the backbone behind the tip to lie on the centreline leaves it to the
//! tick to decide which section advances; the tick's QP is local, and in a tight passage the distal section
//! extends first (the cheapest motion) until its actuators reach their travel, then bends, meets the safe distance
//! and stalls. Here the whole insertion is solved instead: at every keyframe depth (from the align point in front
//! of the entrance to the commanded depth, [`KEYFRAME_SPACING`] apart) a nonlinear program over every section's
//! shape ([`crate::sqp`], sequential QP with Clarabel subproblems) asks for
//!
//! - *residuals*: the tip on the centreline at that depth with its axis along the tangent; every actuator toward
//!   the middle of its travel (so the advance is shared among the sections: none runs to its limit while another
//!   has travel left); and the shape near the previous keyframe's (the sequence is continuous);
//! - *constraints*: curvature and actuator travel (the controller's limits), and every body chord at least the
//!   controller's safe distance from the passage's wall, and [`SPARE`] more where it can (the controller's own proximity
//!   query of the tunnel obstacle).
//!
//! Each keyframe starts from the one before (and, if that fails, from a few other shapes). A keyframe whose best
//! solution still breaks a constraint or leaves the tip off the centreline means there is no sequence of shapes
//! (that this search finds) inside the passage to the depth: the planner says "cannot reach depth d" with the
//! depth where it stopped and why, before the arm moves. The plan then asks the tick, at every commanded depth,
//! for the planned backbone (points of every section, interpolated between the keyframes) as well as the tip pose.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use wholearm_core::kinematics::{BackbonePoint, ChainState, Shape};

use crate::arm::{Arm, CLEARANCE_SCALE, Clearances, Layout, PIECES, Scratch, ShapeProgram};
use crate::sqp::{self, SqpConfig};
use crate::task::TunnelFrame;

/// The search's SQP settings: each keyframe starts next to the one before, so it needs fewer iterations than a
/// search from afar.
pub(crate) const SQP: SqpConfig =
    SqpConfig { max_iterations: 30, radius: 0.25, penalty: 100.0, damping: 1e-6, step_tolerance: 1e-7 };
/// Depth between keyframes, m.
pub(crate) const KEYFRAME_SPACING: f64 = 0.02;
/// The search walks to the first keyframe over this many steps …
const APPROACH_STEPS: usize = 3;
/// … this far apart along the centreline, m.
const APPROACH_SPACING: f64 = 0.02;
/// Clearance sought beyond the controller's safe distance where the passage leaves it, m (a residual, not a
/// constraint): the tick's rows bind at the safe distance, so a plan that grazes it leaves the tracking no slack.
pub(crate) const SPARE: f64 = 0.002;
/// Weight of a body chord's shortfall from that spare clearance, per m.
const SPARE_WEIGHT: f64 = 100.0;
/// Fractions of each section whose planned positions the tick is asked for (the tip is the tip task's).
pub(crate) const POINT_FRACTIONS: [f64; 2] = [0.5, 1.0];
/// Weight of the tip's distance from the centreline point, per m.
const TIP_WEIGHT: f64 = 100.0;
/// Weight of the tip axis's difference from the tangent (unit vectors).
const AXIS_WEIGHT: f64 = 0.5;
/// Weight of a sampled backbone point's distance from the centreline, inside the passage, per m.
const CENTRE_WEIGHT: f64 = 20.0;
/// Weight of the distance from the previous keyframe (scaled units).
const REFERENCE_WEIGHT: f64 = 0.5;
/// The tip is kept within this of the centreline point in each direction (a constraint), m.
pub(crate) const TIP_TOLERANCE: f64 = 0.0015;
/// A keyframe is reached when its constraint residual is at most this (scaled: 0.05 is half a millimetre of
/// clearance, or of the tip beyond its tolerance).
const VIOLATION_TOLERANCE: f64 = 0.05;

/// One planned shape of the insertion.
#[derive(Clone, Debug)]
pub(crate) struct Keyframe {
    /// Depth of the tip target, m from the entrance (negative in front of it).
    pub depth: f64,
    /// Every section's shape to command: the planned one, or on an arm that sags what sags into it.
    pub shapes: Vec<Shape>,
    /// The commanded backbone at [`POINT_FRACTIONS`] of every section, base frame (section-major).
    pub points: Vec<Vector3<f64>>,
    /// The commanded tip's z axis, base frame.
    pub axis: Vector3<f64>,
    /// Where the commanded tip is from the planned one, base frame (zero on an arm that does not sag).
    pub sag: Vector3<f64>,
    /// The turn from the planned tip's axis to the commanded one's (none on an arm that does not sag).
    pub turn: UnitQuaternion<f64>,
}

/// How the search went, for the plan's report.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InsertionReport {
    /// Keyframes solved.
    pub keyframes: usize,
    /// Largest distance of a keyframe's tip from its centreline point, m.
    pub tip_error: f64,
    /// Largest constraint residual of a keyframe (max(0, max c); 0.1 per mm of clearance).
    pub violation: f64,
    /// Largest angle of a keyframe's tip axis from the passage's direction there, rad (the axis is a wish, not a
    /// constraint: a section's arc that keeps clear of the wall need not point along the passage).
    pub axis_error: f64,
    /// Smallest clearance of the planned body from the wall less the safe distance, m (negative: the plan keeps
    /// only the least clearance somewhere, [`super::ExploreConfig::least_clearance`]).
    pub clearance: f64,
    /// SQP iterations over every keyframe and start.
    pub iterations: usize,
    /// The search's time, s.
    pub time: f64,
}

/// Where the search stopped, for a refusal.
#[derive(Clone, Debug)]
pub(crate) struct Blocked {
    /// The keyframe depth no shape reached, m.
    pub depth: f64,
    /// Why, in words.
    pub why: String,
}

/// The planned insertion.
#[derive(Clone, Debug)]
pub(crate) struct Insertion {
    frames: Vec<Keyframe>,
    /// The first keyframe's planned shapes (its `shapes` are what is commanded for them).
    first: Vec<Shape>,
    report: InsertionReport,
}

/// The passage as the program sees it: centreline in the base frame, and the clearance queries.
pub(crate) struct Passage<'a> {
    pub frame: &'a TunnelFrame,
    pub tunnel_to_base: Isometry3<f64>,
    pub base_to_world: Isometry3<f64>,
    pub clear: &'a Clearances,
    /// The same with the least clearance a plan may keep where the safe distance cannot be kept.
    pub closest: &'a Clearances,
    /// Per section, the spare clearance sought beyond the safe distance: [`SPARE`], or half of what the passage
    /// leaves around the section's body beyond the safe distance if that is less.
    pub spare: Vec<f64>,
}

impl Passage<'_> {
    /// Centreline point and unit tangent at `depth`, base frame.
    pub(crate) fn at(&self, depth: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (p, d) = self.frame.point_at(depth);
        ((self.tunnel_to_base * Point3::from(p)).coords, self.tunnel_to_base.rotation * d)
    }

    /// Depth of base-frame point `p` along the centreline and its distance from it, m (`None` before the
    /// entrance).
    fn off_centre(&self, p: &Vector3<f64>) -> Option<f64> {
        let depth = self.frame.depth_of(&(self.base_to_world * Point3::from(*p)).coords);
        (depth > 0.0).then(|| (p - self.at(depth).0).norm())
    }
}

struct Program<'a> {
    arm: &'a Arm,
    passage: &'a Passage<'a>,
    clear: &'a Clearances,
    target: (Vector3<f64>, Vector3<f64>),
    reference: &'a [f64],
    layout: Layout,
}

impl<'a> Program<'a> {
    fn new(
        arm: &'a Arm,
        (passage, clear): (&'a Passage<'a>, &'a Clearances),
        depth: f64,
        reference: &'a [f64],
    ) -> Program<'a> {
        let mut p = Program { arm, passage, clear, target: passage.at(depth), reference, layout: arm.layout() };
        p.layout.dims = p.measure(reference);
        p
    }
}

impl ShapeProgram for Program<'_> {
    fn parts(&self) -> (&Arm, &Layout) {
        (self.arm, &self.layout)
    }

    fn run(&self, x: &[f64], s: &mut Scratch) {
        let chain = self.arm.begin(x, s);
        let (p, d) = self.target;
        let tip = chain.tip();
        for k in 0..3 {
            let e = tip.translation.vector[k] - p[k];
            s.r.push(TIP_WEIGHT * e);
            s.c.push((e - TIP_TOLERANCE) / CLEARANCE_SCALE);
            s.c.push((-e - TIP_TOLERANCE) / CLEARANCE_SCALE);
        }
        let axis = tip.rotation * Vector3::z();
        for k in 0..3 {
            s.r.push(AXIS_WEIGHT * (axis[k] - d[k]));
        }
        for (v, r) in x.iter().zip(self.reference) {
            s.r.push(REFERENCE_WEIGHT * (v - r));
        }
        for i in 0..chain.sections() {
            for k in 1..=PIECES {
                let p = chain.point(BackbonePoint { section: i, fraction: k as f64 / PIECES as f64 });
                s.r.push(CENTRE_WEIGHT * self.passage.off_centre(&p.translation.vector).unwrap_or(0.0));
            }
        }
        // Each chord's clearance is a constraint, and its shortfall from the section's spare clearance a residual.
        self.clear.each(&chain, &self.arm.radii, &|_| None, |i, _, _, gap| {
            let gap = gap.unwrap_or(-CLEARANCE_SCALE);
            s.c.push(-gap / CLEARANCE_SCALE);
            s.r.push(SPARE_WEIGHT * (self.passage.spare[i] - gap).max(0.0));
        });
    }
}

/// A keyframe's solution, judged.
struct Solved {
    x: Vec<f64>,
    shapes: Vec<Shape>,
    tip_error: f64,
    axis_error: f64,
    violation: f64,
    iterations: usize,
}

impl Solved {
    fn reached(&self) -> bool {
        self.violation <= VIOLATION_TOLERANCE
    }

    /// Lower is better.
    fn badness(&self) -> f64 {
        self.violation
    }
}

fn solve_keyframe(
    arm: &Arm,
    (passage, clear): (&Passage, &Clearances),
    depth: f64,
    (start, reference): (&[f64], &[f64]),
    sqp: &SqpConfig,
) -> Solved {
    let program = Program::new(arm, (passage, clear), depth, reference);
    let out = sqp::solve(&program, start, sqp);
    let mut shapes = Vec::new();
    arm.shapes(&out.x, &mut shapes);
    let chain = ChainState::new(&shapes);
    let (p, d) = program.target;
    let tip = chain.tip();
    Solved {
        tip_error: (tip.translation.vector - p).norm(),
        axis_error: (tip.rotation * Vector3::z()).angle(&d),
        violation: out.violation,
        iterations: out.iterations,
        x: out.x,
        shapes,
    }
}

/// Other starts for a keyframe the previous one's shape did not lead to: the same with the lengths shared out
/// evenly (each section at the same fraction of its range, the total kept), and the arm straightened at that
/// length.
fn other_starts(arm: &Arm, previous: &[f64]) -> Vec<Vec<f64>> {
    let n = arm.sections();
    let mean = (0..n).map(|i| previous[3 * i + 2]).sum::<f64>() / n as f64;
    let mut even = previous.to_vec();
    let mut straight = previous.to_vec();
    for i in 0..n {
        even[3 * i + 2] = mean;
        straight[3 * i] = 0.0;
        straight[3 * i + 1] = 0.0;
        straight[3 * i + 2] = mean;
    }
    vec![even, straight]
}

impl Insertion {
    /// Plans the shapes from `from` (the align point's depth, ≤ 0) to `to`, starting the search at `start`.
    pub(crate) fn plan(
        arm: &Arm,
        passage: &Passage,
        (from, to): (f64, f64),
        start: &[Shape],
        sqp: &SqpConfig,
        least: f64,
    ) -> Result<Insertion, Blocked> {
        let began = std::time::Instant::now();
        let n = arm.sections();
        let mut x = vec![0.0; 3 * n];
        arm.scale(start, &mut x);
        let count = ((to - from) / KEYFRAME_SPACING).ceil().max(1.0) as usize;
        let mut frames = Vec::with_capacity(count + 1);
        let mut report = InsertionReport { clearance: f64::INFINITY, ..InsertionReport::default() };
        let mut first = Vec::new();
        // The first keyframe is reached from farther out, in steps, so that its search starts near it: far from the
        // passage the tip's box is easily met, and each step moves it little.
        for k in (1..=APPROACH_STEPS).rev() {
            let depth = from - k as f64 * APPROACH_SPACING;
            let reference = x.clone();
            let s = solve_keyframe(arm, (passage, passage.clear), depth, (&x, &reference), sqp);
            report.iterations += s.iterations;
            x = s.x;
        }
        for k in 0..=count {
            let depth = (from + k as f64 * KEYFRAME_SPACING).min(to);
            let reference = x.clone();
            let mut best = solve_keyframe(arm, (passage, passage.clear), depth, (&x, &reference), sqp);
            report.iterations += best.iterations;
            if !best.reached() {
                for start in other_starts(arm, &reference) {
                    let s = solve_keyframe(arm, (passage, passage.clear), depth, (&start, &reference), sqp);
                    report.iterations += s.iterations;
                    if s.badness() < best.badness() {
                        best = s;
                    }
                    if best.reached() {
                        break;
                    }
                }
            }
            if !best.reached() {
                // Where the safe distance cannot be kept, the least clearance will do (the tick then holds the body
                // as far from the wall as it can).
                let s = solve_keyframe(arm, (passage, passage.closest), depth, (&best.x, &reference), sqp);
                report.iterations += s.iterations;
                if s.reached() {
                    best = s;
                }
            }
            if !best.reached() {
                return Err(Blocked { depth, why: why(arm, passage, &best, least) });
            }
            let chain = ChainState::new(&best.shapes);
            let (worst, _) = passage.clear.worst(&chain, &arm.radii, &|_| None);
            report.clearance = report.clearance.min(worst);
            report.tip_error = report.tip_error.max(best.tip_error);
            report.axis_error = report.axis_error.max(best.axis_error);
            report.violation = report.violation.max(best.violation);
            report.keyframes += 1;
            // The tick is asked for what the arm is commanded: on an arm that sags, what sags into the plan.
            let mut command = Vec::new();
            arm.fitted_command(&best.shapes, &mut command);
            let commanded = ChainState::new(&command);
            let (axis, planned_axis) = (commanded.tip().rotation * Vector3::z(), chain.tip().rotation * Vector3::z());
            let sag = commanded.tip().translation.vector - chain.tip().translation.vector;
            let turn = UnitQuaternion::rotation_between(&planned_axis, &axis).unwrap_or_else(UnitQuaternion::identity);
            frames.push(Keyframe { depth, points: points(&commanded), axis, sag, turn, shapes: command });
            if first.is_empty() {
                first = best.shapes;
            }
            x = best.x;
        }
        report.time = began.elapsed().as_secs_f64();
        Ok(Insertion { frames, first, report })
    }

    /// Shapes with the tip on the passage's axis `backs` (m, increasing) farther out than the first keyframe, each
    /// searched from the one before and kept if it meets the constraints: ways to come at the entrance along its
    /// axis, for an approach whose straight move to the first keyframe is blocked. The search's time and
    /// iterations count in the report.
    pub(crate) fn backed_off(
        &mut self,
        arm: &Arm,
        passage: &Passage,
        backs: &[f64],
        sqp: &SqpConfig,
    ) -> Vec<Vec<Shape>> {
        let began = std::time::Instant::now();
        let from = self.first_depth();
        let mut x = vec![0.0; 3 * arm.sections()];
        arm.scale(&self.first, &mut x);
        let mut found = Vec::new();
        for back in backs {
            let reference = x.clone();
            let s = solve_keyframe(arm, (passage, passage.clear), from - back, (&x, &reference), sqp);
            self.report.iterations += s.iterations;
            if s.reached() {
                found.push(s.shapes);
                x = s.x;
            }
        }
        self.report.time += began.elapsed().as_secs_f64();
        found
    }

    /// The first keyframe's depth, m (negative: in front of the entrance).
    pub(crate) fn first_depth(&self) -> f64 {
        self.frames.first().map_or(0.0, |f| f.depth)
    }

    /// The first keyframe's planned shapes: where the align brings the arm.
    pub(crate) fn first_planned(&self) -> &[Shape] {
        &self.first
    }

    /// The first keyframe's commanded shapes.
    pub(crate) fn first_command(&self) -> &[Shape] {
        self.frames.first().map_or(&[], |f| &f.shapes)
    }

    /// How the search went.
    pub(crate) fn report(&self) -> InsertionReport {
        self.report
    }

    /// The keyframes, shallowest first.
    #[cfg(test)]
    pub(crate) fn keyframes(&self) -> &[Keyframe] {
        &self.frames
    }

    /// Number of planned points per keyframe.
    pub(crate) fn point_count(&self) -> usize {
        self.frames.first().map_or(0, |f| f.points.len())
    }

    /// The keyframes around `depth` and the fraction of the way from the first to the second (the first or last
    /// keyframe twice beyond them).
    fn around(&self, depth: f64) -> (&Keyframe, &Keyframe, f64) {
        let f = &self.frames;
        let k = f.partition_point(|k| k.depth <= depth);
        if k == 0 || k == f.len() {
            let end = &f[k.min(f.len() - 1)];
            return (end, end, 0.0);
        }
        let (a, b) = (&f[k - 1], &f[k]);
        (a, b, ((depth - a.depth) / (b.depth - a.depth).max(1e-12)).clamp(0.0, 1.0))
    }

    /// The planned position of point `j` (section-major over [`POINT_FRACTIONS`]) for the tip target at `depth`,
    /// base frame: linear between the keyframes around it.
    pub(crate) fn point_at(&self, depth: f64, j: usize) -> Vector3<f64> {
        let (a, b, t) = self.around(depth);
        a.points[j].lerp(&b.points[j], t)
    }

    /// The planned length of section `i` for the tip target at `depth`, m.
    pub(crate) fn length_at(&self, depth: f64, i: usize) -> f64 {
        let (a, b, t) = self.around(depth);
        a.shapes[i].s + t * (b.shapes[i].s - a.shapes[i].s)
    }

    /// Number of sections.
    pub(crate) fn sections(&self) -> usize {
        self.frames.first().map_or(0, |f| f.shapes.len())
    }

    /// The commanded tip axis for the tip target at `depth`, base frame.
    pub(crate) fn axis_at(&self, depth: f64) -> Vector3<f64> {
        let (a, b, t) = self.around(depth);
        a.axis.lerp(&b.axis, t).try_normalize(1e-9).unwrap_or(a.axis)
    }

    /// How far the commanded tip is from the planned one for the tip target at `depth`, and the turn from the
    /// planned axis to the commanded: what the arm's sag asks the model (the controller's) to be off by.
    pub(crate) fn sag_at(&self, depth: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let (a, b, t) = self.around(depth);
        (a.sag.lerp(&b.sag, t), a.turn.slerp(&b.turn, t))
    }
}

/// The backbone points at [`POINT_FRACTIONS`] of every section.
fn points(chain: &ChainState) -> Vec<Vector3<f64>> {
    (0..chain.sections())
        .flat_map(|i| {
            POINT_FRACTIONS.map(|fraction| chain.point(BackbonePoint { section: i, fraction }).translation.vector)
        })
        .collect()
}

/// Why the best shape found for a keyframe does not do: the wall too close (which section, by how much), the
/// actuators' travel, or the tip off the centreline.
fn why(arm: &Arm, passage: &Passage, best: &Solved, least: f64) -> String {
    let chain = ChainState::new(&best.shapes);
    let (worst, what) = passage.closest.worst(&chain, &arm.radii, &|_| None);
    let slack = VIOLATION_TOLERANCE * CLEARANCE_SCALE;
    if worst < -slack {
        format!(
            "no shape the search finds with the tip on the centreline keeps {what} even {:.1} mm apart (the least \
             clearance; the best comes {:.1} mm closer)",
            least * 1e3,
            -worst * 1e3
        )
    } else if best.tip_error > 3f64.sqrt() * TIP_TOLERANCE + slack {
        format!(
            "no shape the search finds that keeps {:.1} mm from the wall puts the tip on the centreline (the best is \
             {:.1} mm off it)",
            least * 1e3,
            best.tip_error * 1e3
        )
    } else {
        "no shape the search finds brings the tip there within the actuators' travel and the sections' curvature \
         and length"
            .to_string()
    }
}
