//! The arm as the planners' shape searches see it: its sections' shapes as scaled variables, the limit
//! constraints (curvature, actuator travel, and on an arm that sags the force its actuators hold), the margin to
//! mid-travel, the lift load, and the clearance of every body chord from the obstacles by the controller's own
//! proximity queries. One implementation serves the grasp search ([`crate::grasp`]) and the insertion search
//! ([`crate::explore`]).

use std::cell::RefCell;

use nalgebra::{Isometry3, Vector3};
use wholearm_core::actuation::Actuation;
use wholearm_core::kinematics::backbone::{self, Capsule};
use wholearm_core::kinematics::{BackbonePoint, ChainState, Shape};
use wholearm_core::robot::{Payload, Robot};
use wholearm_core::world::{Obstacle, ObstacleEntry, ProximityQuery};

use crate::sqp::Nlp;

/// Backbone points sampled per section for clearance (chords) and residuals.
pub(crate) const PIECES: usize = 4;
/// Scale of clearances in the constraints, m (a violation of 1 mm reads 0.1).
pub(crate) const CLEARANCE_SCALE: f64 = 0.01;
/// Weight of the actuators' distance from mid-travel (fraction of travel).
pub(crate) const MARGIN_WEIGHT: f64 = 0.05;
/// Fraction of each actuator's travel kept free at both ends.
pub(crate) const TRAVEL_MARGIN: f64 = 0.02;
/// Largest distance a proximity query reports, m.
pub(crate) const QUERY_REACH: f64 = 0.3;

/// What the sections can do, for the search: limits, radii and strength.
#[derive(Clone, Debug)]
pub(crate) struct Arm {
    pub(crate) robot: Robot,
    /// Body radius of each section, m.
    pub(crate) radii: Vec<f64>,
    /// Gravity in the base frame, m/s².
    gravity: Vector3<f64>,
    /// Per section: mass per sample point, kg.
    point_mass: Vec<f64>,
    /// Per section: the largest bending moment of its actuators, N·m (`None` without mechanics).
    max_moment: Vec<Option<f64>>,
    /// Whether the arm sags under gravity: the limits then bind the shapes commanded for the planned ones
    /// (`Robot::sag_compensated`), with the payload it carries.
    sag: bool,
    payload: Option<Payload>,
    /// Fraction of each actuator's travel kept free at both ends.
    travel_margin: f64,
    /// Fraction of each section's curvature and length range kept free at the limits.
    pub(crate) shape_margin: f64,
}

impl Arm {
    pub(crate) fn new(robot: &Robot, world_to_base: &Isometry3<f64>) -> Arm {
        let n = robot.section_count();
        let point_mass = robot
            .sections
            .iter()
            .map(|s| s.mechanics.map_or(0.0, |m| m.mass_per_length * m.rest_length / (PIECES + 1) as f64))
            .collect();
        Arm {
            robot: robot.clone(),
            radii: robot.body_radii(),
            gravity: world_to_base.rotation * Vector3::new(0.0, 0.0, -9.81),
            point_mass,
            max_moment: (0..n).map(|i| robot.actuator_strength(i).map(|s| s.max_moment)).collect(),
            sag: false,
            payload: None,
            travel_margin: TRAVEL_MARGIN,
            shape_margin: 0.0,
        }
    }

    /// The same arm sagging under gravity (`sag`), carrying `payload`.
    pub(crate) fn sagging(&self, sag: bool, payload: Option<Payload>) -> Arm {
        Arm { sag, payload, ..self.clone() }
    }

    /// The same arm with `margin` of every actuator's travel, and of every section's curvature and length range,
    /// kept free at the limits (as a fraction of each).
    pub(crate) fn with_margin(&self, margin: f64) -> Arm {
        Arm { travel_margin: margin, shape_margin: margin, ..self.clone() }
    }

    /// Whether the arm sags.
    pub(crate) fn sags(&self) -> bool {
        self.sag
    }

    /// The shapes to command for `planned` on this arm, fitted (what its sagged rod passes closest to; the same
    /// if it does not sag), into `out`.
    pub(crate) fn fitted_command(&self, planned: &[Shape], out: &mut Vec<Shape>) {
        if !(self.sag && self.robot.sag_fitted(planned, &self.gravity, self.payload, out).is_some()) {
            self.command(planned, out);
        }
    }

    /// The shapes to command for `planned` (the same unless the arm sags), into `out`.
    pub(crate) fn command(&self, planned: &[Shape], out: &mut Vec<Shape>) {
        if !(self.sag && self.robot.sag_compensated(planned, &self.gravity, self.payload, out).is_some()) {
            out.clear();
            out.extend_from_slice(planned);
        }
    }

    /// Gravity in the base frame, m/s².
    pub(crate) fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    pub(crate) fn sections(&self) -> usize {
        self.radii.len()
    }

    /// Variables (scaled) of `shapes`: per section κx/κmax, κy/κmax, and the length's fraction of its range.
    pub(crate) fn scale(&self, shapes: &[Shape], z: &mut [f64]) {
        for (i, (sh, sec)) in shapes.iter().zip(&self.robot.sections).enumerate() {
            let k = sec.max_curvature.max(1e-9);
            let span = (sec.length.max - sec.length.min).max(1e-9);
            z[3 * i] = sh.kx / k;
            z[3 * i + 1] = sh.ky / k;
            z[3 * i + 2] = (sh.s - sec.length.min) / span;
        }
    }

    /// The shapes of scaled variables `z`.
    pub(crate) fn shapes(&self, z: &[f64], out: &mut Vec<Shape>) {
        out.clear();
        for (i, sec) in self.robot.sections.iter().enumerate() {
            let k = sec.max_curvature;
            let s = sec.length.min + z[3 * i + 2] * (sec.length.max - sec.length.min);
            out.push(Shape { s, kx: z[3 * i] * k, ky: z[3 * i + 1] * k });
        }
    }

    /// Writes the limit constraints (curvature, then actuator travel at both ends) of `shapes` into `c`. A shape
    /// the drive cannot map at all (beyond its actuators' model) is mapped with its curvatures scaled back until it
    /// can, and the scale-back is added to the upper travel rows, so that the rows stay continuous and lead back.
    /// On an arm that sags, the limits bind the commanded shapes.
    pub(crate) fn limits(&self, planned: &[Shape], command: &mut Vec<Shape>, actuators: &mut [f64], c: &mut Vec<f64>) {
        self.command(planned, command);
        let shapes = &command[..];
        for (sh, sec) in shapes.iter().zip(&self.robot.sections) {
            let k = sec.max_curvature.max(1e-9);
            c.push((sh.kx / k).powi(2) + (sh.ky / k).powi(2) - (1.0 - self.shape_margin).powi(2));
        }
        let mut excess = 0.0;
        if self.robot.drive.actuators(shapes, actuators).is_err() {
            let (mut lo, mut hi) = (0.0, 1.0);
            let mut scaled = shapes.to_vec();
            for _ in 0..12 {
                let mid = 0.5 * (lo + hi);
                for (t, s) in scaled.iter_mut().zip(shapes) {
                    *t = Shape { s: s.s, kx: mid * s.kx, ky: mid * s.ky };
                }
                if self.robot.drive.actuators(&scaled, actuators).is_ok() { lo = mid } else { hi = mid }
            }
            for (t, s) in scaled.iter_mut().zip(shapes) {
                *t = Shape { s: s.s, kx: lo * s.kx, ky: lo * s.ky };
            }
            if self.robot.drive.actuators(&scaled, actuators).is_err() {
                actuators.iter_mut().for_each(|a| *a = f64::NAN);
            }
            excess = 5.0 * (1.0 - lo);
        }
        for (a, range) in actuators.iter().zip(&self.robot.limits.travel) {
            let u = (a - range.min) / (range.max - range.min);
            let u = if u.is_finite() { u } else { 2.0 };
            c.push(self.travel_margin - u);
            c.push(u - 1.0 + self.travel_margin + excess);
        }
        // A sagging arm holds its commanded shapes by actuator force: each within its range.
        if self.sag {
            for (i, sh) in shapes.iter().enumerate() {
                let Some(h) = self.robot.holding(i) else { continue };
                for u in h.load(sh.s, sh.kx, sh.ky) {
                    c.push(self.travel_margin - u);
                    c.push(u - 1.0 + self.travel_margin);
                }
            }
        }
    }

    /// Residuals of each actuator's distance from mid-travel.
    pub(crate) fn margins(&self, actuators: &[f64], r: &mut Vec<f64>) {
        for (a, range) in actuators.iter().zip(&self.robot.limits.travel) {
            let u = (a - range.min) / (range.max - range.min);
            r.push(MARGIN_WEIGHT * if u.is_finite() { u - 0.5 } else { 1.0 });
        }
    }

    /// Gravity moment at the base of each section in `below`, as a fraction of its actuators' strength, with an
    /// object of `mass` at `centre` held by the sections after them (`None`: the section has no mechanics).
    pub(crate) fn lift_load(
        &self,
        chain: &ChainState,
        below: usize,
        object: Option<(f64, Vector3<f64>)>,
        out: &mut Vec<Option<f64>>,
    ) {
        out.clear();
        for j in 0..below {
            let Some(max) = self.max_moment[j] else {
                out.push(None);
                continue;
            };
            let root = chain.frame(j).translation.vector;
            let mut moment = Vector3::zeros();
            for i in j..self.sections() {
                for k in 0..=PIECES {
                    let p = chain.point(BackbonePoint { section: i, fraction: k as f64 / PIECES as f64 });
                    moment += (p.translation.vector - root).cross(&(self.gravity * self.point_mass[i]));
                }
            }
            if let Some((m, c)) = object {
                moment += (c - root).cross(&(self.gravity * m));
            }
            out.push(Some(moment.norm() / max.max(1e-9)));
        }
    }
}

/// Whether `robot`'s drive has actuator values for `shapes` (written into `actuators`) with every one at least
/// `margin` of its travel (fraction) from either end.
pub(crate) fn inside_travel(robot: &Robot, shapes: &[Shape], actuators: &mut [f64], margin: f64) -> bool {
    robot.drive.actuators(shapes, actuators).is_ok()
        && actuators.iter().zip(&robot.limits.travel).all(|(a, r)| {
            let u = (a - r.min) / (r.max - r.min);
            (margin..=1.0 - margin).contains(&u)
        })
}

/// The obstacles and the object, base frame, for the clearance constraints.
pub(crate) struct Clearances {
    obstacles: Vec<(ObstacleEntry, f64)>,
    object: Option<ObstacleEntry>,
    query: RefCell<ProximityQuery>,
    /// The body's capsules ([`backbone::capsules`], [`PIECES`] per section), reused.
    capsules: RefCell<Vec<Capsule>>,
    /// Whether a capsule's radius is the controller's (the body's plus the sagitta of its arc over the chord, so
    /// that the clearance is the one the tick's rows keep) or the body's alone (a chord of the wrap may then touch
    /// the object it curves around).
    as_controller: bool,
    /// Per capsule (by index), the distances measured for it at the last evaluation.
    measured: RefCell<Vec<Measured>>,
}

/// A capsule's distances from the obstacles and the object, kept with the capsule they were measured for.
///
/// The SQP's central differences perturb one variable at a time, and a shape variable of section k moves only the
/// capsules of sections k and beyond: the capsules before it are the same, bit for bit, as at the evaluation before,
/// and their distances (a pure function of the capsule and the obstacle) are reused rather than measured again.
/// The results are the same as measuring every time; only the exact queries (GJK on the support maps) are saved.
#[derive(Default)]
struct Measured {
    /// The capsule's ends and radius.
    key: Option<(Vector3<f64>, Vector3<f64>, f64)>,
    /// Its distance from each obstacle, in order.
    obstacles: Vec<f64>,
    /// Its distance from the object, once asked.
    object: Option<f64>,
}

impl Clearances {
    /// `obstacles` (world) kept `safe` away; the object (world) too if given.
    pub(crate) fn new(
        obstacles: &[Obstacle],
        object: Option<&Obstacle>,
        world_to_base: &Isometry3<f64>,
        safe: f64,
    ) -> Result<Clearances, String> {
        let entry = |o: &Obstacle| {
            ObstacleEntry::new(Obstacle { pose: world_to_base * o.pose, ..o.clone() }).map_err(|e| e.to_string())
        };
        Ok(Clearances {
            obstacles: obstacles.iter().map(|o| entry(o).map(|e| (e, safe))).collect::<Result<_, _>>()?,
            object: object.map(entry).transpose()?,
            query: RefCell::new(ProximityQuery::new()),
            capsules: RefCell::new(Vec::new()),
            as_controller: false,
            measured: RefCell::new(Vec::new()),
        })
    }

    /// The same, measuring each capsule as the controller does: the body's radius plus the sagitta of its arc.
    pub(crate) fn measured_as_controller(self) -> Clearances {
        Clearances { as_controller: true, ..self }
    }

    fn distance(&self, a: &Vector3<f64>, b: &Vector3<f64>, r: f64, e: &ObstacleEntry) -> f64 {
        self.query.borrow_mut().capsule(a, b, r, e, QUERY_REACH).map_or(QUERY_REACH, |p| p.distance)
    }

    /// Visits every body chord's clearance from every obstacle and from the object: section, the entry, whether it
    /// is the object, and the clearance less the required distance (`None`: the object is not checked for this
    /// section, `object_clear(i)` being `None`).
    pub(crate) fn each(
        &self,
        chain: &ChainState,
        radii: &[f64],
        object_clear: &dyn Fn(usize) -> Option<f64>,
        mut visit: impl FnMut(usize, &ObstacleEntry, bool, Option<f64>),
    ) {
        let mut capsules = self.capsules.borrow_mut();
        backbone::capsules(chain, radii, PIECES, &mut capsules);
        let mut measured = self.measured.borrow_mut();
        measured.resize_with(capsules.len(), Measured::default);
        for (c, m) in capsules.iter().zip(measured.iter_mut()) {
            let (i, r) = (c.section, if self.as_controller { c.radius } else { radii[c.section] });
            let key = Some((c.a, c.b, r));
            if m.key != key {
                m.key = key;
                m.obstacles.clear();
                m.obstacles.extend(self.obstacles.iter().map(|(e, _)| self.distance(&c.a, &c.b, r, e)));
                m.object = None;
            }
            for ((e, safe), d) in self.obstacles.iter().zip(&m.obstacles) {
                visit(i, e, false, Some(d - safe));
            }
            if let Some(e) = &self.object {
                let mut distance = || *m.object.get_or_insert_with(|| self.distance(&c.a, &c.b, r, e));
                visit(i, e, true, object_clear(i).map(|clear| distance() - clear));
            }
        }
    }

    /// The smallest clearance of the body as capsules between consecutive `points` (the k-th of radius
    /// `radii[k]`) from the obstacles, less each one's required distance.
    pub(crate) fn worst_polyline(&self, points: &[Vector3<f64>], radii: &[f64]) -> f64 {
        let mut worst = f64::INFINITY;
        for (w, r) in points.windows(2).zip(radii) {
            for (e, safe) in &self.obstacles {
                worst = worst.min(self.distance(&w[0], &w[1], *r, e) - safe);
            }
        }
        worst
    }

    /// Constraints of every body chord: clearance from the obstacles, and from the object of `object_clear(i)`
    /// for section i (`None`: the object may be touched or is carried).
    pub(crate) fn write(
        &self,
        chain: &ChainState,
        radii: &[f64],
        object_clear: &dyn Fn(usize) -> Option<f64>,
        c: &mut Vec<f64>,
    ) {
        self.each(chain, radii, object_clear, |_, _, _, gap| c.push(gap.map_or(-1.0, |g| -g / CLEARANCE_SCALE)));
    }

    /// The smallest clearance of `shapes` from the obstacles (and from the object for sections with
    /// `object_clear`), less each one's required distance, and what it is from.
    pub(crate) fn worst(
        &self,
        chain: &ChainState,
        radii: &[f64],
        object_clear: &dyn Fn(usize) -> Option<f64>,
    ) -> (f64, String) {
        let mut worst = (f64::INFINITY, String::new());
        self.each(chain, radii, object_clear, |i, e, object, gap| {
            if let Some(d) = gap.filter(|d| *d < worst.0) {
                let what = if object { "the object" } else { "obstacle" };
                worst = (d, format!("section {i} and {what} \"{}\"", e.obstacle().name));
            }
        });
        worst
    }
}

/// Scratch of one evaluation of a shape program.
pub(crate) struct Scratch {
    pub(crate) shapes: Vec<Shape>,
    /// The shapes commanded for `shapes`.
    pub(crate) command: Vec<Shape>,
    pub(crate) actuators: Vec<f64>,
    pub(crate) load: Vec<Option<f64>>,
    pub(crate) r: Vec<f64>,
    pub(crate) c: Vec<f64>,
}

impl Arm {
    /// The box on the shape variables (κx/κmax and κy/κmax in [−1, 1], the length's fraction in [0, 1], less the
    /// shape margin at the length's ends); sizes not yet measured.
    pub(crate) fn layout(&self) -> Layout {
        let m = self.shape_margin;
        let n = self.sections();
        Layout {
            lower: (0..n).flat_map(|_| [-1.0, -1.0, m]).collect(),
            upper: (0..n).flat_map(|_| [1.0, 1.0, 1.0 - m]).collect(),
            dims: (0, 0, 0),
        }
    }

    /// What every shape program's evaluation begins with, for shape variables `z`: clears the residuals and
    /// constraints, writes the shapes, the limit constraints and the margin residuals; returns the chain.
    pub(crate) fn begin(&self, z: &[f64], s: &mut Scratch) -> ChainState {
        s.r.clear();
        s.c.clear();
        self.shapes(z, &mut s.shapes);
        self.limits(&s.shapes, &mut s.command, &mut s.actuators, &mut s.c);
        self.margins(&s.actuators, &mut s.r);
        ChainState::new(&s.shapes)
    }

    /// Empty scratch for this arm's programs.
    pub(crate) fn scratch(&self) -> Scratch {
        Scratch {
            shapes: Vec::new(),
            command: Vec::new(),
            actuators: vec![0.0; self.robot.actuator_count()],
            load: Vec::new(),
            r: Vec::new(),
            c: Vec::new(),
        }
    }
}

/// A shape program's box on its variables and its sizes.
#[derive(Clone, Debug, Default)]
pub(crate) struct Layout {
    pub(crate) lower: Vec<f64>,
    pub(crate) upper: Vec<f64>,
    /// Number of variables, residuals and constraints.
    pub(crate) dims: (usize, usize, usize),
}

/// A program over the arm's scaled shapes: it writes its residuals and constraints into a [`Scratch`]; the
/// [`Nlp`] the SQP solves follows from it.
pub(crate) trait ShapeProgram {
    /// The arm and the layout.
    fn parts(&self) -> (&Arm, &Layout);
    /// Writes r(x) and c(x) into `s` (clearing them first).
    fn run(&self, x: &[f64], s: &mut Scratch);
    /// The sizes of the program at `x` (its residual and constraint counts do not depend on x).
    fn measure(&self, x: &[f64]) -> (usize, usize, usize) {
        let mut s = self.parts().0.scratch();
        self.run(x, &mut s);
        (x.len(), s.r.len(), s.c.len())
    }
}

impl<T: ShapeProgram> Nlp for T {
    fn dims(&self) -> (usize, usize, usize) {
        self.parts().1.dims
    }
    fn eval(&self, x: &[f64], r: &mut [f64], c: &mut [f64]) {
        let mut s = self.parts().0.scratch();
        self.run(x, &mut s);
        r.copy_from_slice(&s.r);
        c.copy_from_slice(&s.c);
    }
    fn bounds(&self) -> (&[f64], &[f64]) {
        let layout = self.parts().1;
        (&layout.lower, &layout.upper)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wholearm_core::world::ObstacleShape;

    fn clearances() -> Clearances {
        let block = Obstacle {
            name: "block".into(),
            shape: ObstacleShape::Box { half_extents: Vector3::new(0.05, 0.05, 0.05) },
            pose: Isometry3::translation(0.12, 0.0, 0.4),
        };
        let ball = Obstacle {
            name: "ball".into(),
            shape: ObstacleShape::Sphere { radius: 0.04 },
            pose: Isometry3::translation(-0.1, 0.05, 0.5),
        };
        Clearances::new(&[block], Some(&ball), &Isometry3::identity(), 0.01).unwrap()
    }

    fn gaps(c: &Clearances, shapes: &[Shape]) -> Vec<Option<f64>> {
        let mut out = Vec::new();
        let object = |i: usize| (i > 0).then_some(0.005);
        c.each(&ChainState::new(shapes), &[0.02, 0.018, 0.015], &object, |_, _, _, g| out.push(g));
        out
    }

    /// The distances kept from one evaluation are the ones measured afresh: moving the distal section (as a
    /// central difference does) changes its gaps and leaves the others' as they were, and a clearance that has
    /// seen other shapes reports what a new one does, bit for bit.
    #[test]
    fn kept_distances_are_the_measured_ones() {
        let before = [
            Shape { s: 0.2, kx: 1.5, ky: 0.0 },
            Shape { s: 0.2, kx: -2.0, ky: 1.0 },
            Shape { s: 0.15, kx: 0.0, ky: 3.0 },
        ];
        let mut after = before;
        after[2].kx += 1e-4;
        let kept = clearances();
        let first = gaps(&kept, &before);
        let second = gaps(&kept, &after);
        assert_eq!(second, gaps(&clearances(), &after));
        assert_eq!(first, gaps(&clearances(), &before));
        assert_eq!(gaps(&kept, &before), first);
        let per_section = first.len() / 3;
        assert_eq!(first[..2 * per_section], second[..2 * per_section]);
        assert_ne!(first[2 * per_section..], second[2 * per_section..]);
        assert!(first.iter().any(|g| g.is_none()) && first.iter().all(|g| g.is_none_or(f64::is_finite)));
    }
}
