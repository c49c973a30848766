//! Obstacles from a depth sensor: a point cloud (each point a ball of the sensor's point radius) or a voxel
//! occupancy grid (each surface voxel a ball through its corners), held in a hashed uniform grid so that the
//! collision stage finds the points near each capsule of the arm without looking at the rest.
//!
//! Why a grid and not a tree: a sensor gives a new frame 10–60 times a second, and the frame must be prepared on
//! the caller's thread in a few milliseconds for 10⁵ points. A grid is a counting sort of the points by cell, O(n)
//! with no comparison, into buffers whose size is fixed when the cloud is made ([`PointCloud::with_capacity`]):
//! preparing a frame never allocates, and a frame larger than the capacity is an error, not a reallocation. The
//! controller holds one frame and the caller fills another; [`super::ObstacleSet::swap_cloud`] exchanges them in
//! O(1) between ticks.
//!
//! Bounded rows: a dense cloud puts thousands of points within the influence distance, far more rows than a QP of
//! a 2 ms tick can carry, and neighbouring points give nearly the same row. Each capsule keeps at most
//! [`CloudSettings::per_capsule`] points: the nearest, and then the nearest that lie at least
//! [`CloudSettings::spacing`] from every point kept so far (a nearer point within the spacing replaces the one it
//! crowds), so the kept rows face the arm from different sides. A point that is not kept is farther than the
//! kept ones of its neighbourhood; as the arm approaches it, it becomes the nearest and gets its row, before the
//! damper lets the arm close the gap (the per-tick gain bounds the approach).
//!
//! Noise, returns with no depth (NaN) and points beyond ±[`super::obstacle::MAX_SIZE`] are skipped when a frame is
//! prepared, and counted ([`PointCloud::skipped`]).

use nalgebra::Vector3;

use super::obstacle::{Aabb3, MAX_SIZE, check_size};
use super::proximity::{Proximity, perpendicular};
use super::tunnel::closest_on_segment;

/// Most points one cloud holds (`WA_MAX_CLOUD_POINTS`): about 48 bytes a point of memory in all.
pub const MAX_CLOUD_POINTS: usize = 16_000_000;

/// Most points per capsule [`CloudSettings::per_capsule`] may ask for.
pub const MAX_PER_CAPSULE: usize = 8;

/// Handle of a cloud in an [`super::ObstacleSet`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct CloudId(pub usize);

/// Why a cloud or a frame cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("point cloud {name:?}: {reason}")]
pub struct CloudError {
    /// The cloud's name.
    pub name: String,
    /// What is wrong.
    pub reason: String,
}

impl CloudError {
    pub(crate) fn new(name: &str, reason: String) -> Self {
        CloudError { name: name.to_string(), reason }
    }
}

/// How a cloud's points become rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CloudSettings {
    /// Radius of the ball each point stands for, m (the sensor's footprint plus its noise). Default 0.005.
    pub point_radius: f64,
    /// Edge of the grid's cells, m: about the arm's body radius plus the influence distance. Smaller cells test
    /// fewer far points but visit more cells. Default 0.1.
    pub cell_size: f64,
    /// Most points of the cloud kept per capsule of the arm (each a row), 1–[`MAX_PER_CAPSULE`]. Default 3.
    pub per_capsule: usize,
    /// Least distance between two points kept for one capsule, m. Default 0.03.
    pub spacing: f64,
}

impl Default for CloudSettings {
    fn default() -> Self {
        CloudSettings { point_radius: 0.005, cell_size: 0.1, per_capsule: 3, spacing: 0.03 }
    }
}

impl CloudSettings {
    /// Checks each number; the error names the field and the value.
    pub fn validate(&self) -> Result<(), String> {
        check_size(self.point_radius).map_err(|r| format!("point_radius = {:?} {r}", self.point_radius))?;
        if !(self.cell_size.is_finite() && (1e-3..=MAX_SIZE).contains(&self.cell_size)) {
            return Err(format!("cell_size = {:?} must be between 0.001 and {MAX_SIZE:?} m", self.cell_size));
        }
        if !(1..=MAX_PER_CAPSULE).contains(&self.per_capsule) {
            return Err(format!("per_capsule = {} must be between 1 and {MAX_PER_CAPSULE}", self.per_capsule));
        }
        if !(self.spacing.is_finite() && (0.0..=MAX_SIZE).contains(&self.spacing)) {
            return Err(format!("spacing = {:?} must be between 0 and {MAX_SIZE:?} m", self.spacing));
        }
        Ok(())
    }
}

/// A voxel occupancy grid as a sensor or a mapping stack gives it: `occupied[x + nx (y + ny z)]` non-zero for an
/// occupied voxel, voxel (x, y, z) centred at `origin + size (x + ½, y + ½, z + ½)`, base frame.
#[derive(Clone, Copy, Debug)]
pub struct VoxelGrid<'a> {
    /// Corner of voxel (0, 0, 0), m.
    pub origin: Vector3<f64>,
    /// Edge of a voxel, m.
    pub size: f64,
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Occupancy, x fastest.
    pub occupied: &'a [u8],
}

impl VoxelGrid<'_> {
    fn check(&self) -> Result<(), String> {
        check_size(self.size).map_err(|r| format!("voxel size = {:?} {r}", self.size))?;
        if !self.origin.iter().all(|v| v.is_finite() && v.abs() <= MAX_SIZE) {
            return Err(format!("origin = {:?} must be finite and within ±{MAX_SIZE} m", self.origin.as_slice()));
        }
        let n = self.dims.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
        if n != Some(self.occupied.len()) {
            return Err(format!(
                "dims = {:?} need {} occupancy values, got {}",
                self.dims,
                n.map_or("more than usize::MAX".into(), |n| n.to_string()),
                self.occupied.len()
            ));
        }
        Ok(())
    }

    fn is_occupied(&self, x: isize, y: isize, z: isize) -> bool {
        let [nx, ny, nz] = self.dims.map(|d| d as isize);
        (0..nx).contains(&x)
            && (0..ny).contains(&y)
            && (0..nz).contains(&z)
            && self.occupied[(x + nx * (y + ny * z)) as usize] != 0
    }

    /// Centres of the occupied voxels with a free (or outside) face neighbour: the only ones that can be nearest to
    /// an arm outside the occupied region.
    fn surface(&self) -> impl Iterator<Item = Vector3<f64>> + Clone + '_ {
        let [nx, ny, _] = self.dims;
        self.occupied.iter().enumerate().filter(|(_, v)| **v != 0).filter_map(move |(i, _)| {
            let (x, y, z) = ((i % nx) as isize, ((i / nx) % ny) as isize, (i / (nx * ny)) as isize);
            let inner = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
                .iter()
                .all(|(dx, dy, dz)| self.is_occupied(x + dx, y + dy, z + dz));
            (!inner).then(|| self.origin + self.size * Vector3::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5))
        })
    }
}

/// One kept point of a capsule's query.
#[derive(Clone, Copy, Debug)]
struct Kept {
    /// Distance between the point and the capsule's axis, m.
    axis_distance: f64,
    point: Vector3<f64>,
    arm_point: Vector3<f64>,
    t: f64,
    index: u32,
}

/// A point cloud or voxel grid: the points of one sensor frame, in a hashed grid ([`super::cloud`]).
#[derive(Clone, Debug)]
pub struct PointCloud {
    name: String,
    settings: CloudSettings,
    capacity: usize,
    /// The frame's points grouped by bucket (point i of bucket b at `starts[b] + i`), one coordinate per array
    /// (the query's inner loop reads them in runs); `len` of them are valid.
    xs: Vec<f64>,
    ys: Vec<f64>,
    zs: Vec<f64>,
    /// The same points in f32, relative to `origin`: the query's prefilter reads these, four to a vector.
    fx: Vec<f32>,
    fy: Vec<f32>,
    fz: Vec<f32>,
    /// Centre of the frame's bounding box, and its largest edge, m.
    origin: Vector3<f64>,
    extent: f64,
    len: usize,
    starts: Vec<u32>,
    /// Each input point's bucket (scratch of the counting sort).
    bucket_of: Vec<u32>,
    mask: usize,
    aabb: Aabb3,
    skipped: usize,
}

/// ⌊v⌋ as an integer, without the libm call `f64::floor` is on a baseline x86-64 (no SSE4.1).
#[inline]
fn floor_i64(v: f64) -> i64 {
    let i = v as i64;
    i - i64::from((i as f64) > v)
}

/// The grid cell of `p` with cells of edge 1 / `inv`.
#[inline]
fn cell_of(p: &Vector3<f64>, inv: f64) -> [i64; 3] {
    [floor_i64(p.x * inv), floor_i64(p.y * inv), floor_i64(p.z * inv)]
}

fn hash(cell: [i64; 3], mask: usize) -> usize {
    let h =
        (cell[0].wrapping_mul(73_856_093)) ^ (cell[1].wrapping_mul(19_349_663)) ^ (cell[2].wrapping_mul(83_492_791));
    (h as u64 as usize) & mask
}

impl PointCloud {
    /// An empty cloud that can hold frames of up to `capacity` points (this allocates them all: about 48 bytes a
    /// point; frames then never allocate). Errors name the field.
    pub fn with_capacity(name: &str, capacity: usize, settings: CloudSettings) -> Result<Self, CloudError> {
        settings.validate().map_err(|r| CloudError::new(name, r))?;
        if capacity == 0 || capacity > MAX_CLOUD_POINTS {
            return Err(CloudError::new(
                name,
                format!("capacity = {capacity} must be between 1 and {MAX_CLOUD_POINTS} points"),
            ));
        }
        let buckets = capacity.next_power_of_two().max(16);
        Ok(PointCloud {
            name: name.to_string(),
            settings,
            capacity,
            xs: vec![0.0; capacity],
            ys: vec![0.0; capacity],
            zs: vec![0.0; capacity],
            fx: vec![0.0; capacity],
            fy: vec![0.0; capacity],
            fz: vec![0.0; capacity],
            origin: Vector3::zeros(),
            extent: 0.0,
            len: 0,
            starts: vec![0; buckets + 1],
            bucket_of: vec![0; capacity],
            mask: buckets - 1,
            aabb: (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
            skipped: 0,
        })
    }

    /// The cloud's name (for messages and logs).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its settings.
    pub fn settings(&self) -> &CloudSettings {
        &self.settings
    }

    /// Most points a frame may have.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Points in the current frame.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True if the frame has no point.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Points of the last frame skipped (not finite, or beyond ±[`MAX_SIZE`]).
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    /// Point `i` of the frame (the points are grouped by grid cell, not in the order given).
    pub fn point(&self, i: usize) -> Vector3<f64> {
        Vector3::new(self.xs[i], self.ys[i], self.zs[i])
    }

    /// The frame's points (grouped by grid cell, not in the order given).
    pub fn points(&self) -> impl ExactSizeIterator<Item = Vector3<f64>> + '_ {
        (0..self.len).map(|i| self.point(i))
    }

    /// Bounding box of the frame's points (inflated by nothing), base frame; empty (min > max) without points.
    pub fn aabb(&self) -> Aabb3 {
        self.aabb
    }

    fn cell(&self, p: &Vector3<f64>) -> [i64; 3] {
        cell_of(p, 1.0 / self.settings.cell_size)
    }

    /// A new frame from points, base frame, m (no allocation). Non-finite points and points beyond ±[`MAX_SIZE`]
    /// are skipped ([`PointCloud::skipped`]). More usable points than the capacity is an error, and leaves the
    /// previous frame as it was.
    pub fn set_points(&mut self, points: &[Vector3<f64>]) -> Result<(), CloudError> {
        self.fill(points.iter().copied())
    }

    /// A new frame from `3 n` numbers x₀ y₀ z₀ x₁ …, base frame, m: a sensor driver's buffer (as
    /// [`PointCloud::set_points`]). A length that is not a multiple of 3 is an error.
    pub fn set_xyz(&mut self, xyz: &[f64]) -> Result<(), CloudError> {
        if !xyz.len().is_multiple_of(3) {
            return Err(CloudError::new(&self.name, format!("{} numbers are not a whole number of points", xyz.len())));
        }
        self.fill(xyz.chunks_exact(3).map(|c| Vector3::new(c[0], c[1], c[2])))
    }

    /// A new frame from a voxel grid (no allocation): the centres of its surface voxels, each a ball through the
    /// voxel's corners (point radius √3/2 of the voxel: the arm keeps its distance from the voxel's box, and at
    /// most 0.37 voxel more). The settings' point radius becomes that.
    pub fn set_voxels(&mut self, grid: &VoxelGrid) -> Result<(), CloudError> {
        grid.check().map_err(|r| CloudError::new(&self.name, r))?;
        self.fill(grid.surface())?;
        self.settings.point_radius = 0.5 * 3f64.sqrt() * grid.size;
        Ok(())
    }

    /// The counting sort of a frame into the grid: count per bucket, prefix sums, scatter. Two passes over the
    /// points, so the iterator is cloned.
    fn fill<I: Iterator<Item = Vector3<f64>> + Clone>(&mut self, points: I) -> Result<(), CloudError> {
        let usable = |p: &Vector3<f64>| p.iter().all(|v| v.is_finite() && v.abs() <= MAX_SIZE);
        // Pass 1 over the input: each usable point's bucket into the scratch (the frame the queries read is not
        // touched until the count is known to fit), the count, the bounds.
        let (mut n, mut skipped) = (0usize, 0usize);
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        let inv = 1.0 / self.settings.cell_size;
        for p in points.clone() {
            if !usable(&p) {
                skipped += 1;
                continue;
            }
            if n < self.capacity {
                self.bucket_of[n] = hash(cell_of(&p, inv), self.mask) as u32;
                lo = lo.inf(&p);
                hi = hi.sup(&p);
            }
            n += 1;
        }
        if n > self.capacity {
            return Err(CloudError::new(
                &self.name,
                format!("a frame of {n} points exceeds the cloud's capacity of {}", self.capacity),
            ));
        }
        self.starts.fill(0);
        for &b in &self.bucket_of[..n] {
            self.starts[b as usize + 1] += 1;
        }
        for b in 1..self.starts.len() {
            self.starts[b] += self.starts[b - 1];
        }
        // Pass 2 over the input: scatter, each bucket filled from its start; `starts[b]` ends at bucket b + 1's
        // start and is shifted back. The f32 copy is relative to the frame's centre (the query's prefilter).
        let origin = 0.5 * (lo + hi);
        for (k, p) in points.filter(usable).enumerate() {
            let b = self.bucket_of[k] as usize;
            let at = self.starts[b] as usize;
            (self.xs[at], self.ys[at], self.zs[at]) = (p.x, p.y, p.z);
            let r = p - origin;
            (self.fx[at], self.fy[at], self.fz[at]) = (r.x as f32, r.y as f32, r.z as f32);
            self.starts[b] += 1;
        }
        for b in (1..self.starts.len()).rev() {
            self.starts[b] = self.starts[b - 1];
        }
        self.starts[0] = 0;
        self.len = n;
        self.skipped = skipped;
        self.aabb = (lo, hi);
        self.origin = origin;
        self.extent = if n > 0 { (hi - lo).amax() } else { 0.0 };
        Ok(())
    }

    /// The frame's points nearest to the capsule with axis [a, b] and radius `r`, within `max_dist` of its surface:
    /// at most [`CloudSettings::per_capsule`], spread by [`CloudSettings::spacing`] ([`super::cloud`]). Calls
    /// `visit(point index, proximity)` for each, nearest first; returns how many. No allocation.
    ///
    /// Once `per_capsule` points are kept, a point farther than all of them cannot change the answer, so the bound
    /// a point or cell must beat shrinks to the farthest kept one; the inner loop over a cell's points is then a
    /// few multiply-adds and one rarely taken branch per point.
    pub fn nearest(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        r: f64,
        max_dist: f64,
        mut visit: impl FnMut(usize, Proximity),
    ) -> usize {
        let s = &self.settings;
        let reach = r + max_dist + s.point_radius;
        if self.len == 0 || !(reach.is_finite() && a.iter().chain(b.iter()).all(|v| v.is_finite())) {
            return 0;
        }
        let lo = a.inf(b).add_scalar(-reach).sup(&self.aabb.0);
        let hi = a.sup(b).add_scalar(reach).inf(&self.aabb.1);
        if (0..3).any(|k| lo[k] > hi[k]) {
            return 0;
        }
        let mut search = Search::new(a, b, reach, s);
        let (c0, c1) = (self.cell(&lo), self.cell(&hi));
        let cells = (0..3).map(|k| (c1[k] - c0[k] + 1) as u128).product::<u128>();
        if cells as usize > self.mask + 1 || cells > (self.len as u128) {
            // More cells in the window than buckets or points (cells far smaller than the arm): every point once.
            search.run(self, 0..self.len);
        } else {
            let c = s.cell_size;
            let half_diagonal = 0.5 * 3f64.sqrt() * c;
            for x in c0[0]..=c1[0] {
                for y in c0[1]..=c1[1] {
                    for z in c0[2]..=c1[2] {
                        let centre = Vector3::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5) * c;
                        let (q, _) = closest_on_segment(&centre, a, b);
                        let lower = ((q - centre).norm() - half_diagonal).max(0.0);
                        if lower * lower >= search.bound2 {
                            continue;
                        }
                        let bucket = hash([x, y, z], self.mask);
                        search.run(self, self.starts[bucket] as usize..self.starts[bucket + 1] as usize);
                    }
                }
            }
        }
        let count = search.count;
        let kept = &mut search.kept[..count];
        kept.sort_unstable_by(|x, y| x.axis_distance.total_cmp(&y.axis_distance).then(x.index.cmp(&y.index)));
        for k in kept.iter() {
            let n = k.arm_point - k.point;
            let normal = if k.axis_distance > 0.0 { n / k.axis_distance } else { perpendicular(&(b - a)) };
            let distance = k.axis_distance - s.point_radius - r;
            visit(k.index as usize, Proximity { distance, arm_point: k.arm_point, t: k.t, normal });
        }
        count
    }
}

/// Points whose distances are computed together in [`Search::run`].
const BLOCK: usize = 8;

/// One capsule's search: the segment, the points kept so far, and the squared distance a point must beat.
struct Search {
    a: Vector3<f64>,
    b: Vector3<f64>,
    /// b − a and 1 / |b − a|² (0 for a point), for the f32 prefilter.
    ab: Vector3<f64>,
    inv_len2: f64,
    reach2: f64,
    spacing2: f64,
    per_capsule: usize,
    kept: [Kept; MAX_PER_CAPSULE],
    count: usize,
    /// A point at this squared distance from the axis or farther cannot change the answer.
    bound2: f64,
}

impl Search {
    fn new(a: &Vector3<f64>, b: &Vector3<f64>, reach: f64, s: &CloudSettings) -> Self {
        let ab = b - a;
        let len2 = ab.norm_squared();
        let empty = Kept { axis_distance: f64::INFINITY, point: Vector3::zeros(), arm_point: *a, t: 0.0, index: 0 };
        Search {
            a: *a,
            b: *b,
            ab,
            inv_len2: if len2 > 0.0 { 1.0 / len2 } else { 0.0 },
            reach2: reach * reach,
            spacing2: s.spacing * s.spacing,
            per_capsule: s.per_capsule,
            kept: [empty; MAX_PER_CAPSULE],
            count: 0,
            bound2: reach * reach,
        }
    }

    /// Tests the points `range` of `cloud`: a prefilter in f32 on blocks of [`BLOCK`] points without a branch
    /// (the compiler vectorises it, four points to an SSE register), then the exact f64 distance of the rare point
    /// the prefilter passes. The prefilter's bound is widened by its worst rounding (f32 relative to the frame's
    /// centre), so it never drops a point the exact test would keep.
    #[inline]
    fn run(&mut self, cloud: &PointCloud, range: std::ops::Range<usize>) {
        let r = range.clone();
        let (fx, fy, fz) = (&cloud.fx[r.clone()], &cloud.fy[r.clone()], &cloud.fz[r]);
        let rel = self.a - cloud.origin;
        let (ax, ay, az) = (rel.x as f32, rel.y as f32, rel.z as f32);
        let (bx, by, bz) = (self.ab.x as f32, self.ab.y as f32, self.ab.z as f32);
        let inv = self.inv_len2 as f32;
        // Rounding of coordinates up to `scale` in f32, a few ulps at each of the dozen operations.
        let scale = cloud.extent + rel.norm() + self.ab.norm() + 1e-3;
        let slack = 64.0 * f64::from(f32::EPSILON) * scale;
        let widened = |bound2: f64| ((bound2.sqrt() + slack).powi(2)) as f32;
        let mut bound = widened(self.bound2);
        let distance2 = |x: f32, y: f32, z: f32| {
            let (px, py, pz) = (x - ax, y - ay, z - az);
            let t = ((px * bx + py * by + pz * bz) * inv).clamp(0.0, 1.0);
            let (ex, ey, ez) = (px - t * bx, py - t * by, pz - t * bz);
            ex * ex + ey * ey + ez * ez
        };
        let blocks = fx.len() / BLOCK;
        for blk in 0..=blocks {
            let o = blk * BLOCK;
            let end = (o + BLOCK).min(fx.len());
            let mut d2 = [f32::INFINITY; BLOCK];
            if end - o == BLOCK {
                let (x, y, z) = (&fx[o..end], &fy[o..end], &fz[o..end]);
                for k in 0..BLOCK {
                    d2[k] = distance2(x[k], y[k], z[k]);
                }
            } else {
                for k in 0..end - o {
                    d2[k] = distance2(fx[o + k], fy[o + k], fz[o + k]);
                }
            }
            // Any lane below the bound (a compare and an or per lane, no NaN-aware minimum: vectorises).
            let any = d2.iter().fold(false, |any, &v| any | (v < bound));
            if any {
                for (k, &d) in d2.iter().enumerate().take(end - o) {
                    if d < bound {
                        self.exact(cloud, range.start + o + k);
                        bound = widened(self.bound2);
                    }
                }
            }
        }
    }

    /// The exact test of point `i`: its f64 distance to the axis, and if it beats the bound, [`Search::consider`].
    fn exact(&mut self, cloud: &PointCloud, i: usize) {
        let p = Vector3::new(cloud.xs[i], cloud.ys[i], cloud.zs[i]);
        let (q, t) = closest_on_segment(&p, &self.a, &self.b);
        let d2 = (q - p).norm_squared();
        if d2 < self.bound2 {
            self.consider(i, p, q, d2, t);
        }
    }

    /// A point nearer than the bound: kept, in place of those it crowds or of the farthest, or dropped.
    fn consider(&mut self, index: usize, p: Vector3<f64>, arm_point: Vector3<f64>, d2: f64, t: f64) {
        let d = d2.sqrt();
        let candidate = Kept { axis_distance: d, point: p, arm_point, t, index: index as u32 };
        let (kept, count, spacing2) = (&mut self.kept, &mut self.count, self.spacing2);
        // The kept points this one crowds: if it is nearer than all of them, it takes their place, else it is
        // dropped. So no two kept points are ever within the spacing, and the nearest point is always kept.
        let crowds = |k: &Kept| k.index == index as u32 || (k.point - p).norm_squared() < spacing2;
        let crowded = kept[..*count]
            .iter()
            .filter(|k| crowds(k))
            .fold(None, |m: Option<f64>, k| Some(m.map_or(k.axis_distance, |m| m.min(k.axis_distance))));
        match crowded {
            Some(nearest) if d < nearest => {
                let mut w = 0;
                for i in 0..*count {
                    if !crowds(&kept[i]) {
                        kept[w] = kept[i];
                        w += 1;
                    }
                }
                kept[w] = candidate;
                *count = w + 1;
            }
            Some(_) => return,
            None if *count < self.per_capsule => {
                kept[*count] = candidate;
                *count += 1;
            }
            None => {
                let (j, _) = kept[..*count]
                    .iter()
                    .enumerate()
                    .max_by(|x, y| x.1.axis_distance.total_cmp(&y.1.axis_distance))
                    .expect("per_capsule ≥ 1");
                kept[j] = candidate;
            }
        }
        self.bound2 = if *count == self.per_capsule {
            let worst = kept[..*count].iter().map(|k| k.axis_distance).fold(0.0, f64::max);
            worst * worst
        } else {
            self.reach2
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn random_points(rng: &mut SplitMix64, n: usize) -> Vec<Vector3<f64>> {
        (0..n).map(|_| Vector3::new(rng.between(-0.5, 0.5), rng.between(-0.5, 0.5), rng.between(0.0, 1.0))).collect()
    }

    /// The nearest points by testing every one, with the same spreading rule applied in distance order.
    fn brute_nearest(points: &[Vector3<f64>], a: &Vector3<f64>, b: &Vector3<f64>, reach: f64) -> f64 {
        points
            .iter()
            .map(|p| (closest_on_segment(p, a, b).0 - p).norm())
            .filter(|d| *d <= reach)
            .fold(f64::INFINITY, f64::min)
    }

    /// Whatever the cell size, the grid finds the nearest point as testing every point does, keeps at most
    /// `per_capsule` points no two within the spacing, all within the influence distance, nearest first.
    #[test]
    fn the_nearest_point_is_always_found_and_the_kept_are_spread() {
        let mut rng = SplitMix64::new(5, 0);
        let points = random_points(&mut rng, 4000);
        for cell_size in [0.01, 0.05, 0.3] {
            let settings = CloudSettings { cell_size, point_radius: 0.004, per_capsule: 4, spacing: 0.03 };
            let mut cloud = PointCloud::with_capacity("c", 5000, settings).unwrap();
            cloud.set_points(&points).unwrap();
            assert_eq!(cloud.len(), 4000);
            for _ in 0..50 {
                let a = Vector3::new(rng.between(-0.6, 0.6), rng.between(-0.6, 0.6), rng.between(-0.1, 1.1));
                let b = a + Vector3::new(rng.between(-0.1, 0.1), rng.between(-0.1, 0.1), rng.between(-0.1, 0.1));
                let (r, max_dist) = (0.02, 0.06);
                let mut hits = Vec::new();
                cloud.nearest(&a, &b, r, max_dist, |i, p| hits.push((i, p)));
                let best = brute_nearest(&points, &a, &b, r + max_dist + 0.004);
                match hits.first() {
                    None => assert!(best.is_infinite(), "cell {cell_size}: missed a point at {best}"),
                    Some((_, p)) => assert!((p.distance - (best - 0.004 - r)).abs() < 1e-12, "cell {cell_size}"),
                }
                assert!(hits.len() <= 4);
                for (k, (i, p)) in hits.iter().enumerate() {
                    assert!(p.distance <= max_dist + 1e-12);
                    let q = cloud.point(*i);
                    assert!((p.arm_point - q).norm() - 0.004 - r - p.distance < 1e-12);
                    assert!((p.normal.norm() - 1.0).abs() < 1e-12);
                    for (j, _) in &hits[..k] {
                        assert!((cloud.point(*j) - q).norm() >= 0.03, "two kept points within the spacing");
                    }
                    if k > 0 {
                        assert!(hits[k - 1].1.distance <= p.distance);
                    }
                }
            }
        }
    }

    /// A frame replaces the last whole; NaN and far points are skipped and counted; a frame over the capacity is
    /// refused with the numbers, and the previous frame stays.
    #[test]
    fn frames_replace_skip_and_refuse() {
        let mut cloud = PointCloud::with_capacity("lidar", 4, CloudSettings::default()).unwrap();
        cloud.set_xyz(&[0.0, 0.0, 0.5, f64::NAN, 0.0, 0.0, 0.1, 0.0, 0.5, 1e9, 0.0, 0.0]).unwrap();
        assert_eq!((cloud.len(), cloud.skipped()), (2, 2));
        let five: Vec<_> = (0..5).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
        let e = cloud.set_points(&five).unwrap_err().to_string();
        assert_eq!(e, "point cloud \"lidar\": a frame of 5 points exceeds the cloud's capacity of 4");
        assert_eq!(cloud.len(), 2);
        let e = cloud.set_xyz(&[0.0; 4]).unwrap_err().to_string();
        assert!(e.contains("4 numbers"), "{e}");
        cloud.set_points(&five[..1]).unwrap();
        assert_eq!(cloud.points().collect::<Vec<_>>(), &five[..1]);
        let mut hits = 0;
        cloud.nearest(&Vector3::new(0.0, 0.0, 0.5), &Vector3::new(0.0, 0.0, 0.6), 0.01, 0.06, |_, _| hits += 1);
        assert_eq!(hits, 0, "the old frame's points are gone");
        let bad = CloudSettings { per_capsule: 0, ..CloudSettings::default() };
        let e = PointCloud::with_capacity("x", 10, bad).unwrap_err().to_string();
        assert!(e.contains("per_capsule = 0"), "{e}");
        assert!(PointCloud::with_capacity("x", 0, CloudSettings::default()).is_err());
    }

    /// A solid block of voxels is held as its surface voxels only, and the distance to it is the distance to the
    /// voxels' boxes, less at most 0.37 voxel (the balls through their corners).
    #[test]
    fn voxels_keep_their_surface_and_are_conservative() {
        let (n, size) = (6usize, 0.02);
        let occupied = vec![1u8; n * n * n];
        let grid = VoxelGrid { origin: Vector3::new(0.2, -0.06, 0.0), size, dims: [n, n, n], occupied: &occupied };
        let mut cloud = PointCloud::with_capacity("map", 1000, CloudSettings::default()).unwrap();
        cloud.set_voxels(&grid).unwrap();
        assert_eq!(cloud.len(), n * n * n - (n - 2).pow(3));
        // A vertical capsule of radius 0.01 at x = 0.1: the block's face is at x = 0.2, 0.09 from its surface.
        let mut best = f64::INFINITY;
        cloud.nearest(&Vector3::new(0.1, 0.0, 0.02), &Vector3::new(0.1, 0.0, 0.08), 0.01, 0.2, |_, p| {
            best = best.min(p.distance)
        });
        assert!(best <= 0.09 && best >= 0.09 - 0.37 * size, "{best}");
        let short = VoxelGrid { occupied: &occupied[1..], ..grid };
        let e = cloud.set_voxels(&short).unwrap_err().to_string();
        assert!(e.contains("dims = [6, 6, 6] need 216 occupancy values, got 215"), "{e}");
    }
}
