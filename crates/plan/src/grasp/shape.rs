//! The grasp as a whole-arm shape: a nonlinear program over every section's shape (κx, κy, s), solved by
//! sequential QP with Clarabel subproblems ([`crate::sqp`]) from several starts.
//!
//! **The grasp shape.** Some distal sections (the *wrap*) lie around the object: their backbone at the object's
//! wrap radius plus their body radius from its axis, in one plane across it (for a sphere: on the sphere of that
//! radius, on a great circle), so that the body touches the object along its length without pressing into it. The
//! sections below the wrap bring the wrap's start there. The variables are all the sections' shapes and, for an
//! object with an axis, where along it the wrap lies. The program:
//!
//! - *residuals* (least squares): the distance of sampled wrap points from that circle (radial and along the
//!   axis); the enclosure angle toward [`ShapeSearch::enclosure_target`]; each actuator toward the middle of its
//!   travel (margin to the limits); and the gravity moment at each section below the wrap as a fraction of what its
//!   actuators can hold (lift capacity, from the robot's mechanics: [`wholearm_core::robot::Robot::actuator_strength`]);
//! - *constraints*: curvature and actuator travel (the same limits as the controller's); clearance of every body
//!   capsule from every obstacle (the controller's own proximity queries, [`ProximityQuery`]); clearance of the
//!   sections below the wrap from the object; the enclosure at least the smallest wrap angle and short of a full
//!   turn; the lift moment within the actuators' strength.
//!
//! The starts: each number of wrapping sections the object allows (too large or too small for a count rules it out
//! before any solve), crossed with several bending directions of the wrap. The best start is the one with the
//! least constraint residual, then the least cost. Every solution reports its constraint residual and how far
//! the wrap lies from the object's surface.
//!
//! **Keyframes** ([`ShapeSearch::keyframe`]) are the same program with other residuals: sampled wrap points toward
//! given positions (the grasp's ring moved by a rigid motion: lifted, carried, set down; or the opened wrap backed
//! off from the object), near a reference shape. The plan is the grasp shape and its keyframes, all solved before
//! the arm moves.

use nalgebra::{Isometry3, Point3, Vector3};
use wholearm_core::kinematics::{BackbonePoint, ChainState, Shape};
use wholearm_core::world::{GraspObject, ObstacleShape};

pub(crate) use crate::arm::{Arm, Clearances, TRAVEL_MARGIN};
use crate::arm::{Layout, Scratch, ShapeProgram};
use crate::sqp::{self, SqpConfig};

/// Fractions at which wrap points are sampled.
const WRAP_FRACTIONS: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];
/// Of those, the first the surface residual counts on the first wrapping section: where it joins the (thicker)
/// section below, the wrap cannot touch the object yet, since the section below must keep clear of it.
const FIRST_TOUCH: usize = 2;
/// Weight of position residuals, per m.
const POSITION_WEIGHT: f64 = 100.0;
/// Weight of the lift moment (fraction of the actuators' strength).
const CAPACITY_WEIGHT: f64 = 0.2;
/// Weight of the enclosure angle's distance from its target, per rad.
const ENCLOSURE_WEIGHT: f64 = 0.3;
/// Weight of the distance from the reference shape in keyframes (scaled units).
const REFERENCE_WEIGHT: f64 = 0.05;

/// The surface the wrap lies on, base frame.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Surface {
    /// Around an axis: a cylinder, capsule, box or convex mesh about its local z; `reach` the circle's radius
    /// (the object's wrap radius), `half_length` how far along the axis the wrap may lie from the centre.
    Axis { centre: Vector3<f64>, axis: Vector3<f64>, radius: f64, half_length: f64 },
    /// On a sphere, on a great circle.
    Sphere { centre: Vector3<f64>, radius: f64 },
}

impl Surface {
    /// The object's wrap surface in the base frame, or why it has none.
    pub(crate) fn of(object: &GraspObject, world_to_base: &Isometry3<f64>, body: f64) -> Result<Surface, String> {
        let pose = world_to_base * object.body.pose;
        let centre = pose.translation.vector;
        let axis = pose.rotation * Vector3::z();
        let radius = object.wrap_radius();
        if !(radius.is_finite() && radius > 0.0) {
            return Err(format!("object \"{}\" has no shape to wrap around", object.body.name));
        }
        let along = |h: f64| (h - body - 0.005).max(0.0);
        Ok(match &object.body.shape {
            ObstacleShape::Sphere { radius } => Surface::Sphere { centre, radius: *radius },
            ObstacleShape::Cylinder { half_length, .. } | ObstacleShape::Capsule { half_length, .. } => {
                Surface::Axis { centre, axis, radius, half_length: along(*half_length) }
            }
            ObstacleShape::Box { half_extents } => {
                Surface::Axis { centre, axis, radius, half_length: along(half_extents.z) }
            }
            ObstacleShape::ConvexMesh { points } => {
                let h = points.iter().map(|p| p.z.abs()).fold(0.0, f64::max);
                Surface::Axis { centre, axis, radius, half_length: along(h) }
            }
            ObstacleShape::TriMesh { .. } | ObstacleShape::Tunnel(_) => {
                return Err(format!("object \"{}\" has no shape to wrap around", object.body.name));
            }
        })
    }

    pub(crate) fn radius(&self) -> f64 {
        match self {
            Surface::Axis { radius, .. } | Surface::Sphere { radius, .. } => *radius,
        }
    }

    pub(crate) fn centre(&self) -> Vector3<f64> {
        match self {
            Surface::Axis { centre, .. } | Surface::Sphere { centre, .. } => *centre,
        }
    }

    /// (radial, axial) distance of backbone point `p` (body radius `r`) from its place on the wrap, the wrap at
    /// `h` along the axis.
    fn residual(&self, p: &Vector3<f64>, r: f64, h: f64) -> (f64, f64) {
        match self {
            Surface::Axis { centre, axis, radius, .. } => {
                let v = p - (centre + axis * h);
                let along = v.dot(axis);
                ((v - axis * along).norm() - (radius + r), along)
            }
            Surface::Sphere { centre, radius } => ((p - centre).norm() - (radius + r), 0.0),
        }
    }

    /// Unit vector from the axis (or centre) out to `p`, perpendicular to the axis.
    pub(crate) fn outward(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let v = match self {
            Surface::Axis { centre, axis, .. } => {
                let v = p - centre;
                v - axis * v.dot(axis)
            }
            Surface::Sphere { centre, .. } => p - centre,
        };
        v.try_normalize(1e-12).unwrap_or_else(Vector3::x)
    }
}

/// Settings of the search.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShapeSearch {
    /// Smallest enclosure angle, rad.
    pub min_wrap_angle: f64,
    /// Largest, rad (short of the tip meeting the wrap's start).
    pub max_wrap_angle: f64,
    /// Enclosure aimed for, rad.
    pub enclosure_target: f64,
    /// Clearance of the sections below the wrap from the object, m.
    pub object_clearance: f64,
    /// SQP settings.
    pub sqp: SqpConfig,
}

/// What a grasp shape wraps: the surface, from which section on, and the object's mass (for the lift load).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Wrapping<'a> {
    pub surface: &'a Surface,
    pub first: usize,
    pub mass: f64,
}

/// A solved grasp shape.
#[derive(Clone, Debug)]
pub(crate) struct GraspShape {
    /// The first wrapping section.
    pub first: usize,
    /// Every section's shape.
    pub shapes: Vec<Shape>,
    /// Where along the object's axis the wrap lies, m.
    pub along: f64,
    /// Largest distance of a sampled wrap point from its place on the object's surface, m.
    pub surface_error: f64,
    /// Constraint residual max(0, max c) of the solution (scaled units: 0.1 per mm of clearance).
    pub violation: f64,
    /// The program's cost.
    pub cost: f64,
    /// Enclosure angle, rad.
    pub enclosure: f64,
    /// Largest lift moment as a fraction of the actuators' strength (below the wrap; `None` without mechanics).
    pub load: Option<f64>,
    /// SQP iterations over all starts.
    pub iterations: usize,
}

/// What the program is asked, for one solve.
enum Goal<'a> {
    /// Wrap `surface` with sections `first..`.
    Wrap { surface: &'a Surface, first: usize, mass: f64, half_length: f64 },
    /// Bring the wrap's sampled points to `targets` near `reference` (scaled), the object `object_clear` away from
    /// every section (`None`: carried, not checked).
    Keyframe { first: usize, targets: &'a [Vector3<f64>], reference: &'a [f64], object_clear: Option<f64> },
}

struct Program<'a> {
    arm: &'a Arm,
    clear: &'a Clearances,
    search: &'a ShapeSearch,
    goal: Goal<'a>,
    layout: Layout,
}

impl<'a> Program<'a> {
    fn new(arm: &'a Arm, clear: &'a Clearances, search: &'a ShapeSearch, goal: Goal<'a>) -> Program<'a> {
        let mut layout = arm.layout();
        if let Goal::Wrap { half_length, .. } = goal {
            layout.lower.push(-half_length);
            layout.upper.push(half_length);
        }
        let mut p = Program { arm, clear, search, goal, layout };
        p.layout.dims = p.measure(&vec![0.5; p.layout.lower.len()]);
        p
    }
}

impl ShapeProgram for Program<'_> {
    fn parts(&self) -> (&Arm, &Layout) {
        (self.arm, &self.layout)
    }

    fn run(&self, x: &[f64], s: &mut Scratch) {
        let n = self.arm.sections();
        let chain = self.arm.begin(&x[..3 * n], s);
        match self.goal {
            Goal::Wrap { surface, first, mass, .. } => {
                let h = x[3 * n];
                for i in first..n {
                    for (j, f) in WRAP_FRACTIONS.into_iter().enumerate() {
                        let p = chain.point(BackbonePoint { section: i, fraction: f }).translation.vector;
                        let (radial, axial) = surface.residual(&p, self.arm.radii[i], h);
                        let w = if i == first && j < FIRST_TOUCH { 0.0 } else { POSITION_WEIGHT };
                        s.r.push(w * radial);
                        s.r.push(POSITION_WEIGHT * axial);
                    }
                    if let Surface::Sphere { radius, .. } = surface {
                        let k = 1.0 / (radius + self.arm.radii[i]);
                        s.r.push(POSITION_WEIGHT * (s.shapes[i].kappa() - k) / k * 0.05);
                    }
                }
                let enclosure = enclosure(&s.shapes[first..]);
                s.r.push(ENCLOSURE_WEIGHT * (enclosure - self.search.enclosure_target));
                s.c.push(self.search.min_wrap_angle - enclosure);
                s.c.push(enclosure - self.search.max_wrap_angle);
                self.arm.lift_load(&chain, first, Some((mass, surface.centre())), &mut s.load);
                for l in &s.load {
                    if let Some(l) = l {
                        s.r.push(CAPACITY_WEIGHT * l);
                        s.c.push(l - 1.0);
                    } else {
                        s.r.push(0.0);
                        s.c.push(-1.0);
                    }
                }
                let oc = self.search.object_clearance;
                // The wrap may touch the object, pressing into it by at most a millimetre.
                self.clear.write(&chain, &self.arm.radii, &|i| Some(if i < first { oc } else { -0.001 }), &mut s.c);
            }
            Goal::Keyframe { first, targets, reference, object_clear } => {
                let mut k = 0;
                for i in first..n {
                    for f in WRAP_FRACTIONS {
                        let p = chain.point(BackbonePoint { section: i, fraction: f }).translation.vector;
                        for d in 0..3 {
                            s.r.push(POSITION_WEIGHT * (p[d] - targets[k][d]));
                        }
                        k += 1;
                    }
                }
                for (v, r) in x.iter().zip(reference) {
                    s.r.push(REFERENCE_WEIGHT * (v - r));
                }
                self.clear.write(&chain, &self.arm.radii, &|_| object_clear, &mut s.c);
            }
        }
    }
}

/// Enclosure angle of the wrapping sections, rad: how far their backbone turns.
pub(crate) fn enclosure(shapes: &[Shape]) -> f64 {
    shapes.iter().map(|s| s.kappa() * s.s).sum()
}

/// The wrap's sampled backbone points of `shapes`, sections `first..`, in the order the keyframes use.
pub(crate) fn wrap_points(shapes: &[Shape], first: usize) -> Vec<Vector3<f64>> {
    let chain = ChainState::new(shapes);
    (first..shapes.len())
        .flat_map(|i| WRAP_FRACTIONS.map(|f| chain.point(BackbonePoint { section: i, fraction: f }).translation.vector))
        .collect()
}

impl ShapeSearch {
    /// Grasp shapes wrapping `surface` with sections `first..`, one per start, until `enough` says so.
    pub(crate) fn grasp(
        &self,
        (arm, clear): (&Arm, &Clearances),
        wrap: &Wrapping,
        start: &[Shape],
        enough: &dyn Fn(&[GraspShape]) -> bool,
    ) -> Vec<GraspShape> {
        let Wrapping { surface, first, mass } = *wrap;
        let n = arm.sections();
        let half_length = match surface {
            Surface::Axis { half_length, .. } => *half_length,
            Surface::Sphere { .. } => 0.0,
        };
        let program = Program::new(arm, clear, self, Goal::Wrap { surface, first, mass, half_length });
        let mut found = Vec::new();
        let mut z = vec![0.0; 3 * n + 1];
        // Starts: the wrap bent in several directions at the curvature that conforms; the sections below as they
        // are at the start and bent toward the object.
        let toward = {
            let c = surface.centre();
            c.y.atan2(c.x)
        };
        let quarter = std::f64::consts::FRAC_PI_2;
        let below_starts = [
            (0.0, 0.5, 0.0),
            (0.5, 0.5, 0.0),
            (0.0, 1.0, 0.0),
            (0.5, 1.0, 0.0),
            (0.5, 0.75, quarter),
            (0.5, 0.75, -quarter),
            (1.0, 0.75, 0.0),
        ];
        for (below_bend, below_length, turn) in below_starts {
            for j in 0..6 {
                let phi = j as f64 * std::f64::consts::TAU / 6.0;
                let mut shapes = start.to_vec();
                for (i, sh) in shapes.iter_mut().enumerate() {
                    let sec = &arm.robot.sections[i];
                    if i < first {
                        let k = below_bend * sec.max_curvature * 0.3;
                        let s = sec.length.min + below_length * (sec.length.max - sec.length.min);
                        *sh = Shape::from_polar(s, k, toward + turn);
                    } else {
                        let k = (1.0 / (surface.radius() + arm.radii[i])).min(0.95 * sec.max_curvature);
                        *sh = Shape::from_polar(sec.length.mid(), k, phi);
                    }
                }
                arm.scale(&shapes, &mut z);
                z[3 * n] = 0.0;
                found.push(self.grasp_shape(arm, surface, first, mass, sqp::solve(&program, &z, &self.sqp)));
                if enough(&found) {
                    return found;
                }
            }
        }
        found
    }

    /// The grasp shape of a solution.
    fn grasp_shape(&self, arm: &Arm, surface: &Surface, first: usize, mass: f64, out: sqp::SqpResult) -> GraspShape {
        let n = arm.sections();
        let mut shapes = Vec::new();
        arm.shapes(&out.x[..3 * n], &mut shapes);
        let along = out.x[3 * n];
        let chain = ChainState::new(&shapes);
        let mut surface_error = 0.0_f64;
        for i in first..n {
            for (j, f) in WRAP_FRACTIONS.into_iter().enumerate() {
                let p = chain.point(BackbonePoint { section: i, fraction: f }).translation.vector;
                let (a, b) = surface.residual(&p, arm.radii[i], along);
                if !(i == first && j < FIRST_TOUCH) {
                    surface_error = surface_error.max(a.hypot(b));
                }
            }
        }
        let mut load = Vec::new();
        arm.lift_load(&chain, first, Some((mass, surface.centre())), &mut load);
        GraspShape {
            first,
            enclosure: enclosure(&shapes[first..]),
            shapes,
            along,
            surface_error,
            violation: out.violation,
            cost: out.cost,
            load: load.iter().flatten().copied().reduce(f64::max),
            iterations: out.iterations,
        }
    }

    /// The shape that brings the wrap's sampled points (sections `first..`) to `targets`, near `reference`.
    /// Returns the shapes, the largest point error (m) and the constraint residual.
    pub(crate) fn keyframe(
        &self,
        arm: &Arm,
        clear: &Clearances,
        first: usize,
        targets: &[Vector3<f64>],
        reference: &[Shape],
        object_clear: Option<f64>,
    ) -> (Vec<Shape>, f64, f64) {
        let n = arm.sections();
        let mut zref = vec![0.0; 3 * n];
        arm.scale(reference, &mut zref);
        let program = Program::new(arm, clear, self, Goal::Keyframe { first, targets, reference: &zref, object_clear });
        let out = sqp::solve(&program, &zref, &self.sqp);
        let mut shapes = Vec::new();
        arm.shapes(&out.x, &mut shapes);
        let error = wrap_points(&shapes, first).iter().zip(targets).map(|(p, t)| (p - t).norm()).fold(0.0, f64::max);
        (shapes, error, out.violation)
    }
}

/// Moves points by a rigid motion.
pub(crate) fn moved(points: &[Vector3<f64>], motion: &Isometry3<f64>) -> Vec<Vector3<f64>> {
    points.iter().map(|p| (motion * Point3::from(*p)).coords).collect()
}
