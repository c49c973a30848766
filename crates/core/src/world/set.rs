//! The obstacle set the controller reads: validated obstacles with typed handles, their broad phase
//! ([`super::broad`]), and the point clouds of the sensors ([`super::cloud`]); and [`ObstacleSource`], the
//! question the collision stage asks of any set of obstacles.

use nalgebra::{Isometry3, Vector3};

use super::broad::Bvh;
use super::cloud::{CloudError, CloudId, PointCloud};
use super::obstacle::{Aabb3, ContactBound, Obstacle, ObstacleEntry, ObstacleError, ObstacleId, may_be_near};
use super::proximity::ProximityQuery;
use crate::kinematics::Body;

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

    /// True if there are no shape obstacles and no cloud has a point ([`ObstacleSource::is_empty`]).
    pub fn is_empty(&self) -> bool {
        ObstacleSource::is_empty(self)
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

    /// True if there are no entries and no cloud has a point: nothing for the collision stage to query.
    fn is_empty(&self) -> bool {
        self.len() == 0 && self.clouds().iter().all(PointCloud::is_empty)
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
            if may_be_near(aabb, &entry.aabb, margin) {
                visit(index, entry);
            }
        }
    }
}

impl ObstacleSet {
    /// The smallest clearance of `body` (each chord a capsule of its section's radius in `radii`, the last one
    /// beyond them) from the entries that `counts` (by index), measured by `query` up to `reach` (an entry farther
    /// is not measured), and that entry's index; `None` if nothing is within `reach`. A run's true clearance and a
    /// scenario's check of its start measure the body with this.
    pub fn body_clearance(
        &self,
        query: &mut ProximityQuery,
        body: &Body,
        radii: &[f64],
        reach: f64,
        counts: impl Fn(usize) -> bool,
    ) -> Option<(f64, usize)> {
        let mut closest: Option<(f64, usize)> = None;
        for (section, a, b) in body.chords() {
            let r = radii.get(section).or(radii.last()).copied().unwrap_or(0.0);
            let aabb = (a.inf(&b).add_scalar(-r), a.sup(&b).add_scalar(r));
            self.each_near(&aabb, reach, |i, entry| {
                if !counts(i) {
                    return;
                }
                if let Some(p) = query.capsule(&a, &b, r, entry, reach)
                    && closest.is_none_or(|(d, _)| p.distance < d)
                {
                    closest = Some((p.distance, i));
                }
            });
        }
        closest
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::obstacle::{ObstacleShape, at};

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
