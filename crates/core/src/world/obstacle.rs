//! Obstacles: their description (what scenario files and the C API give), validated once into the geometry the
//! proximity queries use ([`ObstacleEntry`]), kept in an [`ObstacleSet`] with typed handles so that poses can change
//! every tick without rebuilding anything.
//!
//! The set they are kept in, with its broad phase and point clouds, is [`super::set`].

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Pose;
use parry3d_f64::shape::{ConvexPolyhedron, Cuboid, Cylinder, Shape, TriMesh};

use super::convert::{from_glam, pose_to_glam, to_glam};
use super::tunnel::Tunnel;

/// The shape of an obstacle, in its own frame. Axes of cylinders and capsules are the local z axis.
#[derive(Clone, Debug, PartialEq)]
pub enum ObstacleShape {
    /// A ball.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// A box centred at the origin.
    Box {
        /// Half extents along x, y, z, m.
        half_extents: Vector3<f64>,
    },
    /// A cylinder along local z, centred at the origin.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Half of the length along z, m.
        half_length: f64,
    },
    /// A capsule along local z, centred at the origin.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Half of the length of the axis segment, m.
        half_length: f64,
    },
    /// The convex hull of a point cloud.
    ConvexMesh {
        /// The points, m.
        points: Vec<Vector3<f64>>,
    },
    /// A triangle mesh, treated as a surface (it has no inside).
    TriMesh {
        /// Vertices, m.
        vertices: Vec<Vector3<f64>>,
        /// Triangles as vertex indices.
        triangles: Vec<[u32; 3]>,
    },
    /// A block with a round passage through (or into) it.
    Tunnel(Tunnel),
}

impl ObstacleShape {
    /// Name of the variant as used in files.
    pub fn kind(&self) -> &'static str {
        match self {
            ObstacleShape::Sphere { .. } => "sphere",
            ObstacleShape::Box { .. } => "box",
            ObstacleShape::Cylinder { .. } => "cylinder",
            ObstacleShape::Capsule { .. } => "capsule",
            ObstacleShape::ConvexMesh { .. } => "convex_mesh",
            ObstacleShape::TriMesh { .. } => "trimesh",
            ObstacleShape::Tunnel(_) => "tunnel",
        }
    }
}

/// An obstacle: a name (for messages and logs), a shape and a pose in the arm's base frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Name, for messages and logs.
    pub name: String,
    /// Shape in the obstacle's frame.
    pub shape: ObstacleShape,
    /// Pose of the obstacle's frame in the arm's base frame.
    pub pose: Isometry3<f64>,
}

/// Why an obstacle description cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("obstacle {name:?} ({kind}): {reason}")]
pub struct ObstacleError {
    /// The obstacle's name.
    pub name: String,
    /// Its shape kind.
    pub kind: &'static str,
    /// What is wrong.
    pub reason: String,
    /// The field of the shape the reason is about (`radius`, `points[3]`, `triangles`), when it is one: where a file
    /// reports it.
    pub field: Option<String>,
}

/// The geometry a proximity query works on. Balls and capsules are kept as a core (point, segment) plus a radius
/// so that their distances are exact; other convex shapes go through GJK/EPA.
#[derive(Clone)]
pub(crate) enum Geometry {
    /// Centre point plus radius.
    Ball {
        radius: f64,
    },
    /// Segment along local z from −h to +h, plus radius.
    Capsule {
        half_length: f64,
        radius: f64,
    },
    Cuboid(Cuboid),
    /// Parry's cylinder has its axis along local y; its pose is rotated accordingly.
    Cylinder(Cylinder),
    // Boxed: an entry of a primitive stays small (a set may hold a million).
    Convex(Box<ConvexPolyhedron>),
    Mesh(Box<TriMesh>),
    Tunnel(Box<Tunnel>),
}

/// Handle of an obstacle in an [`ObstacleSet`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ObstacleId(pub usize);

/// One validated obstacle with its query geometry, pose and bounding box.
#[derive(Clone)]
pub struct ObstacleEntry {
    pub(crate) obstacle: Obstacle,
    pub(crate) geometry: Geometry,
    /// Pose of the query geometry (differs from the obstacle pose for cylinders), parry types.
    pub(crate) query_pose: Pose,
    /// World-frame bounding box: min and max corners.
    pub(crate) aabb: (Vector3<f64>, Vector3<f64>),
    /// Linear velocity, m/s (zero for a static obstacle).
    pub(crate) velocity: Vector3<f64>,
    /// If the arm may touch it, how hard.
    pub(crate) contact: Option<ContactBound>,
}

/// An obstacle the arm may touch (the object it wraps, a tunnel wall it leans on), and how hard.
///
/// The collision stage does not keep a clearance from it: it bounds the contact force the model predicts,
/// stiffness × the penetration the commanded (model) shape makes, by `max_force` (a row of the QP), so the
/// arm may press on it up to a penetration of `max_force / stiffness` ([`crate::control::collision`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactBound {
    /// Largest contact force allowed, N.
    pub max_force: f64,
    /// Stiffness of the contact, N/m: how much force a millimetre of commanded penetration makes. `None`: the
    /// arm's own lateral stiffness at the contact point, from the robot's mechanics
    /// ([`crate::robot::Robot::lateral_stiffness`]; the configured default without mechanics).
    pub stiffness: Option<f64>,
}

impl ContactBound {
    /// Checks the bound's numbers; the error names the field and value.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.max_force.is_finite() && self.max_force > 0.0) {
            return Err(format!("max_contact_force = {} must be positive and finite", self.max_force));
        }
        match self.stiffness {
            Some(k) if !(k.is_finite() && k > 0.0) => {
                Err(format!("contact_stiffness = {k} must be positive and finite"))
            }
            _ => Ok(()),
        }
    }
}

impl ObstacleEntry {
    /// The obstacle as described.
    pub fn obstacle(&self) -> &Obstacle {
        &self.obstacle
    }

    /// World-frame bounding box (min corner, max corner).
    pub fn aabb(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.aabb
    }

    /// Linear velocity, m/s.
    pub fn velocity(&self) -> Vector3<f64> {
        self.velocity
    }

    /// How hard the arm may touch it, if it may.
    pub fn contact(&self) -> Option<ContactBound> {
        self.contact
    }
}

/// Smallest and largest obstacle dimension accepted, m: a micrometre to ten kilometres. Beyond them the distance
/// queries lose all precision (parry's EPA was found by fuzzing to fail on a 10¹⁷⁶ m by 10⁻³⁰⁶ m box).
pub const MIN_SIZE: f64 = 1e-6;
/// See [`MIN_SIZE`]; also the largest coordinate of a point of a mesh or centreline.
pub const MAX_SIZE: f64 = 1e4;

/// The one size rule of every obstacle dimension (radius, half length, half extent), with its one text: `Err` says
/// why `v` cannot be one. Scenario files and the C ABI report it at their own field.
pub fn check_size(v: f64) -> Result<(), String> {
    if v.is_finite() && (MIN_SIZE..=MAX_SIZE).contains(&v) {
        Ok(())
    } else {
        Err(format!("must be between {MIN_SIZE:?} and {MAX_SIZE:?} m"))
    }
}

fn check_positive(v: f64, what: &str) -> Result<(), String> {
    check_size(v).map_err(|reason| format!("{what} = {v:?} {reason}"))
}

fn check_points(points: &[Vector3<f64>], what: &str) -> Result<(), String> {
    match points.iter().position(|p| !p.iter().all(|v| v.is_finite() && v.abs() <= MAX_SIZE)) {
        Some(i) => Err(format!("{what}[{i}] = {:?} must be finite and within ±{MAX_SIZE} m", points[i].as_slice())),
        None => Ok(()),
    }
}

/// True if the points are not all (nearly) on one plane: a convex hull of them has volume.
fn spans_volume(points: &[Vector3<f64>]) -> bool {
    let Some(p0) = points.first() else { return false };
    let farthest = |f: &dyn Fn(&Vector3<f64>) -> f64| points.iter().copied().max_by(|a, b| f(a).total_cmp(&f(b)));
    let Some(p1) = farthest(&|p| (p - p0).norm()) else { return false };
    let axis = p1 - p0;
    let scale = axis.norm();
    if scale == 0.0 {
        return false;
    }
    let Some(p2) = farthest(&|p| (p - p0).cross(&axis).norm()) else { return false };
    let normal = axis.cross(&(p2 - p0));
    if normal.norm() <= 1e-9 * scale * scale {
        return false;
    }
    let normal = normal.normalize();
    points.iter().any(|p| (p - p0).dot(&normal).abs() > 1e-9 * scale)
}

/// Rotation taking parry's cylinder axis (local y) onto our local z.
pub fn y_to_z() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2)
}

impl ObstacleEntry {
    /// Validates an obstacle and builds its query geometry and bounding box (this allocates; do it once, then move
    /// it with [`ObstacleEntry::set_pose`]).
    pub fn new(obstacle: Obstacle) -> Result<Self, ObstacleError> {
        let (name, kind) = (obstacle.name.clone(), obstacle.shape.kind());
        let fail = |reason: String| {
            // The reason begins with the field it is about (`radius = …`, `points[3] = …`, `triangles[0] refers`),
            // or says which (`the 4 points do not span…`, `invalid mesh`).
            let head = reason.split([' ', '=']).next().unwrap_or_default();
            let named = ["radius", "half_length", "half_extents", "block_half_extents", "points", "vertices"]
                .iter()
                .chain(&["triangles", "centreline"])
                .find(|f| head == **f || head.starts_with(&format!("{f}[")));
            let field = match named {
                Some(_) => Some(head.to_string()),
                None if reason.contains("points do not span") => Some("points".into()),
                None if reason.starts_with("invalid mesh") => Some("triangles".into()),
                None => None,
            };
            ObstacleError { name: name.clone(), kind, reason, field }
        };
        let geometry = match &obstacle.shape {
            ObstacleShape::Sphere { radius } => {
                check_positive(*radius, "radius").map_err(fail)?;
                Geometry::Ball { radius: *radius }
            }
            ObstacleShape::Box { half_extents } => {
                for (i, v) in half_extents.iter().enumerate() {
                    check_positive(*v, &format!("half_extents[{i}]")).map_err(fail)?;
                }
                Geometry::Cuboid(Cuboid::new(to_glam(half_extents)))
            }
            ObstacleShape::Cylinder { radius, half_length } => {
                check_positive(*radius, "radius").map_err(fail)?;
                check_positive(*half_length, "half_length").map_err(fail)?;
                Geometry::Cylinder(Cylinder::new(*half_length, *radius))
            }
            ObstacleShape::Capsule { radius, half_length } => {
                check_positive(*radius, "radius").map_err(fail)?;
                check_positive(*half_length, "half_length").map_err(fail)?;
                Geometry::Capsule { half_length: *half_length, radius: *radius }
            }
            ObstacleShape::ConvexMesh { points } => {
                check_points(points, "points").map_err(fail)?;
                if !spans_volume(points) {
                    return Err(fail(format!("the {} points do not span a 3-D convex hull", points.len())));
                }
                let pts: Vec<_> = points.iter().map(to_glam).collect();
                let hull = ConvexPolyhedron::from_convex_hull(&pts)
                    .ok_or_else(|| fail(format!("the {} points do not span a 3-D convex hull", points.len())))?;
                Geometry::Convex(Box::new(hull))
            }
            ObstacleShape::TriMesh { vertices, triangles } => {
                check_points(vertices, "vertices").map_err(fail)?;
                if let Some(i) = triangles.iter().position(|t| t.iter().any(|&k| k as usize >= vertices.len())) {
                    return Err(fail(format!("triangles[{i}] refers to a vertex beyond the {} given", vertices.len())));
                }
                let mesh = TriMesh::new(vertices.iter().map(to_glam).collect(), triangles.clone())
                    .map_err(|e| fail(format!("invalid mesh: {e:?}")))?;
                Geometry::Mesh(Box::new(mesh))
            }
            ObstacleShape::Tunnel(t) => {
                check_positive(t.radius, "radius").map_err(fail)?;
                for (i, v) in t.block_half_extents.iter().enumerate() {
                    check_positive(*v, &format!("block_half_extents[{i}]")).map_err(fail)?;
                }
                if t.centreline.len() < 2 {
                    return Err(fail(format!("centreline needs at least 2 points, got {}", t.centreline.len())));
                }
                check_points(&t.centreline, "centreline").map_err(fail)?;
                if let Some(i) = t.centreline.windows(2).position(|w| (w[1] - w[0]).norm() == 0.0) {
                    return Err(fail(format!("centreline points {i} and {} coincide", i + 1)));
                }
                Geometry::Tunnel(Box::new(t.clone()))
            }
        };
        let mut entry = ObstacleEntry {
            obstacle,
            geometry,
            query_pose: Pose::identity(),
            aabb: (Vector3::zeros(), Vector3::zeros()),
            velocity: Vector3::zeros(),
            contact: None,
        };
        let pose = entry.obstacle.pose;
        entry.place(pose).map_err(fail)?;
        Ok(entry)
    }

    /// Moves the obstacle (no allocation). A non-finite pose, or one beyond ±[`MAX_SIZE`], is an error and leaves
    /// it where it was.
    pub fn set_pose(&mut self, pose: Isometry3<f64>) -> Result<(), ObstacleError> {
        self.place(pose).map_err(|reason| ObstacleError {
            field: None,
            name: self.obstacle.name.clone(),
            kind: self.obstacle.shape.kind(),
            reason,
        })
    }

    fn place(&mut self, pose: Isometry3<f64>) -> Result<(), String> {
        if !pose.translation.vector.iter().chain(pose.rotation.coords.iter()).all(|v| v.is_finite()) {
            return Err("pose is not finite".to_string());
        }
        if pose.translation.vector.iter().any(|v| v.abs() > MAX_SIZE) {
            return Err(format!("position {:?} is beyond ±{MAX_SIZE} m", pose.translation.vector.as_slice()));
        }
        self.obstacle.pose = pose;
        let query = match self.geometry {
            Geometry::Cylinder(_) => pose * y_to_z(),
            _ => pose,
        };
        self.query_pose = pose_to_glam(&query);
        let aabb = |a: Aabb| (from_glam(a.mins), from_glam(a.maxs));
        self.aabb = match &self.geometry {
            Geometry::Ball { radius } => {
                let c = pose.translation.vector;
                (c.add_scalar(-radius), c.add_scalar(*radius))
            }
            Geometry::Capsule { half_length, radius } => {
                let a = pose * nalgebra::Point3::new(0.0, 0.0, -half_length);
                let b = pose * nalgebra::Point3::new(0.0, 0.0, *half_length);
                (a.coords.inf(&b.coords).add_scalar(-radius), a.coords.sup(&b.coords).add_scalar(*radius))
            }
            Geometry::Cuboid(s) => aabb(s.compute_aabb(&self.query_pose)),
            Geometry::Cylinder(s) => aabb(s.compute_aabb(&self.query_pose)),
            Geometry::Convex(s) => aabb(s.compute_aabb(&self.query_pose)),
            Geometry::Mesh(s) => aabb(s.compute_aabb(&self.query_pose)),
            Geometry::Tunnel(t) => aabb(Cuboid::new(to_glam(&t.block_half_extents)).compute_aabb(&self.query_pose)),
        };
        Ok(())
    }
}

/// An axis-aligned box: min corner, max corner, base frame, m.
pub type Aabb3 = (Vector3<f64>, Vector3<f64>);

/// True unless box `b` is certainly farther than `margin` from box `a`: the one broad-phase test. A NaN gap counts
/// as near (a broad phase must not miss an entry; the exact query decides).
#[inline]
pub fn may_be_near(a: &Aabb3, b: &Aabb3, margin: f64) -> bool {
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    !(aabb_gap(a, b) > margin)
}

/// Euclidean distance between two axis-aligned boxes (0 if they overlap).
pub fn aabb_gap(a: &Aabb3, b: &Aabb3) -> f64 {
    let mut gap2 = 0.0;
    for k in 0..3 {
        let g = (a.0[k] - b.1[k]).max(b.0[k] - a.1[k]).max(0.0);
        gap2 += g * g;
    }
    gap2.sqrt()
}

/// A pose from a translation alone.
pub fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::identity())
}
