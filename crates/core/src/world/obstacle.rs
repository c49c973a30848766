//! Obstacles: their description (what scenario files and the C API give), validated once into the geometry the
//! proximity queries use ([`ObstacleEntry`]), kept in an [`ObstacleSet`] with typed handles so that poses can change
//! every tick without rebuilding anything.
//!
//! The controller reads obstacles through [`ObstacleSource`]: which entries may be near a box, and which point
//! clouds there are. [`ObstacleSet`] answers through its broad phase ([`super::broad`]: a bounding-volume hierarchy
//! over its entries, refitted as they move), so a tick costs the obstacles near the arm, not the whole set; its
//! point clouds and voxel grids ([`super::cloud`]) are swapped in whole, frame by frame.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Pose;
use parry3d_f64::shape::{ConvexPolyhedron, Cuboid, Cylinder, Shape, TriMesh};

use super::broad::Bvh;
use super::cloud::{CloudError, CloudId, PointCloud};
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

/// Most obstacles one [`ObstacleSet`] holds (and a C caller's `count`, `WA_MAX_OBSTACLES`): a bound against a
/// garbage count. The broad phase makes the tick's cost grow with the obstacles near the arm only (the tree's depth,
/// ⌈log₂(n/4)⌉ + 1, is ≤ 20 here); memory is the limit, a few hundred bytes per shape obstacle. Sensor data in the
/// millions of points is a point cloud ([`super::cloud`]), not a million obstacles.
pub const MAX_OBSTACLES: usize = 1_000_000;

/// Most point clouds and voxel grids one [`ObstacleSet`] holds (`WA_MAX_CLOUDS`): one per sensor.
pub const MAX_CLOUDS: usize = 8;

/// Entries added since the last build of the broad phase are tested one by one until there are more than this
/// plus an eighth of the indexed ones; then the tree is rebuilt (so n additions one at a time cost O(n log n)).
const UNINDEXED_SLACK: usize = 16;

/// The obstacles the controller avoids, built once (validation and geometry construction allocate) and then
/// moved without allocation through [`ObstacleSet::set_pose`]; plus the point clouds and voxel grids of its
/// sensors, each replaced whole by a new frame ([`ObstacleSet::swap_cloud`]).
#[derive(Clone, Default)]
pub struct ObstacleSet {
    entries: Vec<ObstacleEntry>,
    /// Each entry's bounding box (the tree's view of the entries).
    boxes: Vec<Aabb3>,
    /// The broad phase over `entries[..indexed]`; the rest are tested one by one.
    bvh: Bvh,
    indexed: usize,
    clouds: Vec<PointCloud>,
}

impl std::fmt::Debug for ObstacleSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.entries.iter().map(|e| &e.obstacle.name)).finish()
    }
}

impl ObstacleSet {
    /// An empty set.
    pub fn new() -> Self {
        ObstacleSet::default()
    }

    /// Validates and adds an obstacle; the set holds at most [`MAX_OBSTACLES`]. The broad phase takes it in at
    /// once or at its next rebuild (until then it is tested on its own); adding many, prefer
    /// [`ObstacleSet::from_obstacles`], which builds the tree once.
    pub fn add(&mut self, obstacle: Obstacle) -> Result<ObstacleId, ObstacleError> {
        let id = self.push(obstacle)?;
        if self.entries.len() - self.indexed > UNINDEXED_SLACK + self.indexed / 8 {
            self.reindex();
        }
        Ok(id)
    }

    /// Rebuilds the broad phase over every entry (after obstacles have moved far, the refitted tree's boxes
    /// overlap more than a new tree's would). No allocation if no entry was added since the last build.
    pub fn reindex(&mut self) {
        self.bvh.rebuild(&self.boxes);
        self.indexed = self.entries.len();
    }

    /// Validates and appends an obstacle, without indexing it.
    fn push(&mut self, obstacle: Obstacle) -> Result<ObstacleId, ObstacleError> {
        if self.entries.len() >= MAX_OBSTACLES {
            return Err(ObstacleError {
                field: None,
                kind: obstacle.shape.kind(),
                name: obstacle.name,
                reason: format!("a set holds at most {MAX_OBSTACLES} obstacles"),
            });
        }
        let entry = ObstacleEntry::new(obstacle)?;
        self.boxes.push(entry.aabb);
        self.entries.push(entry);
        Ok(ObstacleId(self.entries.len() - 1))
    }

    /// Builds a set from a list of obstacles (and its broad phase, once).
    pub fn from_obstacles(obstacles: impl IntoIterator<Item = Obstacle>) -> Result<Self, ObstacleError> {
        let mut set = ObstacleSet::new();
        for o in obstacles {
            set.push(o)?;
        }
        set.reindex();
        Ok(set)
    }

    /// Moves an obstacle (its box in the broad phase too; no allocation). Unknown handles and non-finite poses are
    /// errors.
    pub fn set_pose(&mut self, id: ObstacleId, pose: Isometry3<f64>) -> Result<(), ObstacleError> {
        self.entry_mut(id)?.set_pose(pose)?;
        self.boxes[id.0] = self.entries[id.0].aabb;
        if id.0 < self.indexed {
            self.bvh.refit(&self.boxes, id.0);
        }
        Ok(())
    }

    /// Adds a point cloud or voxel grid (a sensor's obstacles); the set holds at most [`MAX_CLOUDS`]. Its frames
    /// are replaced with [`ObstacleSet::swap_cloud`].
    pub fn add_cloud(&mut self, cloud: PointCloud) -> Result<CloudId, CloudError> {
        if self.clouds.len() >= MAX_CLOUDS {
            return Err(CloudError::new(cloud.name(), format!("a set holds at most {MAX_CLOUDS} point clouds")));
        }
        self.clouds.push(cloud);
        Ok(CloudId(self.clouds.len() - 1))
    }

    /// Swaps a cloud of the set with `frame` (a new frame the caller prepared on its own thread): O(1), no
    /// allocation, no copy. Afterwards `frame` holds the old frame, whose buffers the caller fills next.
    pub fn swap_cloud(&mut self, id: CloudId, frame: &mut PointCloud) -> Result<(), CloudError> {
        let n = self.clouds.len();
        let slot = self
            .clouds
            .get_mut(id.0)
            .ok_or_else(|| CloudError::new(frame.name(), format!("no cloud #{} (the set has {n})", id.0)))?;
        std::mem::swap(slot, frame);
        Ok(())
    }

    /// The point clouds and voxel grids.
    pub fn clouds(&self) -> &[PointCloud] {
        &self.clouds
    }

    /// Removes every point cloud (the shapes stay).
    pub fn take_clouds(&mut self) -> Vec<PointCloud> {
        std::mem::take(&mut self.clouds)
    }

    /// The entry of a handle; an unknown handle is an error.
    fn entry_mut(&mut self, id: ObstacleId) -> Result<&mut ObstacleEntry, ObstacleError> {
        self.entries.get_mut(id.0).ok_or_else(|| ObstacleError {
            field: None,
            name: format!("#{}", id.0),
            kind: "unknown",
            reason: "no such obstacle".into(),
        })
    }

    /// Lets the arm touch an obstacle up to a contact force (`None`: keep the safe distance from it again).
    pub fn set_contact(&mut self, id: ObstacleId, contact: Option<ContactBound>) -> Result<(), ObstacleError> {
        let entry = self.entry_mut(id)?;
        if let Some(c) = &contact {
            c.validate().map_err(|reason| ObstacleError {
                field: Some("contact".into()),
                name: entry.obstacle.name.clone(),
                kind: entry.obstacle.shape.kind(),
                reason,
            })?;
        }
        entry.contact = contact;
        Ok(())
    }

    /// Moves an obstacle and sets its linear velocity (m/s, same frame): the collision rows then keep the
    /// clearance against the obstacle's own motion too. Rotation of the obstacle is not accounted for.
    pub fn set_motion(
        &mut self,
        id: ObstacleId,
        pose: Isometry3<f64>,
        velocity: Vector3<f64>,
    ) -> Result<(), ObstacleError> {
        self.set_pose(id, pose)?;
        let entry = &mut self.entries[id.0];
        if !velocity.iter().all(|v| v.is_finite()) {
            return Err(ObstacleError {
                field: None,
                name: entry.obstacle.name.clone(),
                kind: entry.obstacle.shape.kind(),
                reason: "velocity is not finite".into(),
            });
        }
        entry.velocity = velocity;
        Ok(())
    }

    /// Number of shape obstacles (point clouds aside).
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True if there are no shape obstacles and no cloud has a point.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty() && self.clouds.iter().all(PointCloud::is_empty)
    }

    /// The obstacles with their query data.
    pub fn entries(&self) -> &[ObstacleEntry] {
        &self.entries
    }

    /// Looks an obstacle up by name.
    pub fn find(&self, name: &str) -> Option<ObstacleId> {
        self.entries.iter().position(|e| e.obstacle.name == name).map(ObstacleId)
    }
}

/// An axis-aligned box: min corner, max corner, base frame, m.
pub type Aabb3 = (Vector3<f64>, Vector3<f64>);

/// Euclidean distance between two axis-aligned boxes (0 if they overlap).
pub fn aabb_gap(a: &Aabb3, b: &Aabb3) -> f64 {
    let mut gap2 = 0.0;
    for k in 0..3 {
        let g = (a.0[k] - b.1[k]).max(b.0[k] - a.1[k]).max(0.0);
        gap2 += g * g;
    }
    gap2.sqrt()
}

/// Where the controller's collision stage finds obstacles: the entries that may lie within a distance of a box
/// (a capsule of the arm's body, inflated), and the point clouds. [`ObstacleSet`] answers through its broad phase;
/// another source (obstacles from a user's own map) implements the same question. The exact distance is then the
/// collision stage's ([`crate::world::ProximityQuery`]), so a source may report more entries than are near, but
/// must not miss one.
///
/// Called every tick, on the real-time path: an implementation must not allocate. For deterministic ticks, report
/// entries in the same order for the same query (the closest pairs are kept when rows run out, ties by order).
pub trait ObstacleSource {
    /// How many entries there are (the indices `near` reports are below it).
    fn len(&self) -> usize;

    /// True if there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Calls `visit(index, entry)` for every entry whose bounding box may come within `margin` of `aabb`.
    fn near(&self, aabb: &Aabb3, margin: f64, visit: &mut dyn FnMut(usize, &ObstacleEntry));

    /// The point clouds and voxel grids (their nearest points become rows, [`PointCloud::nearest`]). Default none.
    fn clouds(&self) -> &[PointCloud] {
        &[]
    }

    /// The source as an [`ObstacleSet`], if it is one: the collision stage then runs the set's bounding-box test
    /// inline rather than through `near` (a call per candidate saved on the real-time path). Default `None`.
    fn as_set(&self) -> Option<&ObstacleSet> {
        None
    }
}

impl ObstacleSet {
    /// Calls `visit(index, entry)` for every entry whose bounding box is within `margin` of `aabb` (in the broad
    /// phase's order, the same for the same set and query): [`ObstacleSource::near`] of a set, statically
    /// dispatched. No allocation.
    #[inline]
    pub fn each_near(&self, aabb: &Aabb3, margin: f64, mut visit: impl FnMut(usize, &ObstacleEntry)) {
        self.bvh.each_near(&self.boxes, aabb, margin, |i| visit(i, &self.entries[i]));
        for (index, entry) in self.entries.iter().enumerate().skip(self.indexed) {
            // Not `<=`: a NaN gap is visited (must not miss one), the exact query decides.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(aabb_gap(aabb, &entry.aabb) > margin) {
                visit(index, entry);
            }
        }
    }
}

impl ObstacleSource for ObstacleSet {
    fn len(&self) -> usize {
        self.entries.len()
    }

    /// Every entry whose bounding box is within `margin` of `aabb`.
    fn near(&self, aabb: &Aabb3, margin: f64, visit: &mut dyn FnMut(usize, &ObstacleEntry)) {
        self.each_near(aabb, margin, visit);
    }

    fn clouds(&self) -> &[PointCloud] {
        &self.clouds
    }

    fn as_set(&self) -> Option<&ObstacleSet> {
        Some(self)
    }
}

impl std::fmt::Debug for dyn ObstacleSource + '_ {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ObstacleSource({} entries)", self.len())
    }
}

/// A pose from a translation alone.
pub fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::identity())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_shapes_with_names() {
        let bad =
            Obstacle { name: "post".into(), shape: ObstacleShape::Sphere { radius: -1.0 }, pose: at(0.0, 0.0, 0.0) };
        let e = ObstacleSet::new().add(bad).unwrap_err().to_string();
        assert!(e.contains("\"post\"") && e.contains("radius = -1"), "{e}");
        let flat = ObstacleShape::ConvexMesh { points: vec![Vector3::zeros(), Vector3::x(), Vector3::y()] };
        assert!(
            ObstacleSet::new().add(Obstacle { name: "flat".into(), shape: flat, pose: at(0.0, 0.0, 0.0) }).is_err()
        );
    }

    #[test]
    fn a_set_holds_at_most_max_obstacles() {
        let ball = |i: usize| Obstacle {
            name: format!("b{i}"),
            shape: ObstacleShape::Sphere { radius: 0.01 },
            pose: at((i % 1000) as f64, (i / 1000) as f64, 0.0),
        };
        let mut set = ObstacleSet::from_obstacles((0..MAX_OBSTACLES).map(ball)).unwrap();
        let e = set.add(ball(MAX_OBSTACLES)).unwrap_err().to_string();
        assert_eq!(e, "obstacle \"b1000000\" (sphere): a set holds at most 1000000 obstacles");
        assert_eq!(set.len(), MAX_OBSTACLES);
    }

    #[test]
    fn cylinder_aabb_follows_local_z() {
        let mut set = ObstacleSet::new();
        let id = set
            .add(Obstacle {
                name: "c".into(),
                shape: ObstacleShape::Cylinder { radius: 0.1, half_length: 0.5 },
                pose: at(1.0, 0.0, 0.0),
            })
            .unwrap();
        let (lo, hi) = set.entries()[id.0].aabb();
        assert!((hi.z - 0.5).abs() < 1e-9 && (lo.z + 0.5).abs() < 1e-9 && (hi.x - 1.1).abs() < 1e-9, "{lo} {hi}");
        set.set_pose(id, at(0.0, 2.0, 0.0)).unwrap();
        assert!((set.entries()[0].aabb().1.y - 2.1).abs() < 1e-9);
    }
}
