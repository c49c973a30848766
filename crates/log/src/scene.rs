//! Foxglove's well-known 3-D messages for wholearm's geometry: obstacles, objects, the arm's backbone and capsules,
//! targets, and the frames of the base, the section ends and the tip; and what readers take back from them (a pose
//! as an isometry, where an entity is), beside the code that writes them.

use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, LinePrimitive, Point3, Pose, Quaternion, SceneEntity,
    SpherePrimitive, Timestamp, TriangleListPrimitive, Vector3 as FVector3,
};
use nalgebra::{Isometry3, Point3 as NPoint3, UnitQuaternion, Vector3};

use wholearm_core::kinematics::{Capsule, ChainState};
use wholearm_core::world::{ObstacleShape, mesh};

/// The world frame's id.
pub const WORLD: &str = "world";
/// The robot base's frame id (child of [`WORLD`]).
pub const BASE: &str = "base";
/// The arm's tip frame (child of [`BASE`]): the true tip where the log has the true shape; the camera frame.
pub const TIP: &str = "tip";
/// The tip tracker's latest reading (child of [`BASE`]), in logs of runs with a tracker.
pub const TIP_SENSED: &str = "tip_sensed";
/// The controller's estimate of the tip (child of [`BASE`]): the model's tip moved by the sensed offset, in the
/// model's orientation; in logs of runs with sensors.
pub const TIP_ESTIMATED: &str = "tip_estimated";

/// The arm's entity on `/scene/arm`: its true body (or its constant-curvature shape where the log has no other).
pub const ARM_ENTITY: &str = "arm";
/// The controller's model of the arm on `/scene/arm`: its backbone line.
pub const MODEL_ENTITY: &str = "model";
/// What the sensors say of the arm on `/scene/arm`, in logs of runs with sensors.
pub const SENSED_ENTITY: &str = "sensed";

fn v3(v: &Vector3<f64>) -> FVector3 {
    FVector3 { x: v.x, y: v.y, z: v.z }
}

fn quat(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }
}

/// A Foxglove pose from an isometry.
pub fn pose(iso: &Isometry3<f64>) -> Pose {
    Pose { position: Some(v3(&iso.translation.vector)), orientation: Some(quat(&iso.rotation)) }
}

fn point(p: &Vector3<f64>) -> Point3 {
    Point3 { x: p.x, y: p.y, z: p.z }
}

/// A colour.
pub fn color(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// A timestamp from nanoseconds.
pub fn stamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// A cylinder of `radius` from a to b (world frame) with spherical caps: how a capsule is drawn.
fn capsule_primitives(a: &Vector3<f64>, b: &Vector3<f64>, radius: f64, c: Color, entity: &mut SceneEntity) {
    cylinder(a, b, radius, c, entity);
    for end in [a, b] {
        ball(end, radius, c, entity);
    }
}

/// A cylinder of `radius` from a to b (world frame).
fn cylinder(a: &Vector3<f64>, b: &Vector3<f64>, radius: f64, c: Color, entity: &mut SceneEntity) {
    let (mid, half) = wholearm_core::kinematics::backbone::segment_pose(a, b);
    entity.cylinders.push(CylinderPrimitive {
        pose: Some(pose(&mid)),
        size: Some(FVector3 { x: 2.0 * radius, y: 2.0 * radius, z: 2.0 * half }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(c),
    });
}

/// A sphere of `radius` at `at` (world frame).
fn ball(at: &Vector3<f64>, radius: f64, c: Color, entity: &mut SceneEntity) {
    entity.spheres.push(SpherePrimitive {
        pose: Some(pose(&Isometry3::translation(at.x, at.y, at.z))),
        size: Some(FVector3 { x: 2.0 * radius, y: 2.0 * radius, z: 2.0 * radius }),
        color: Some(c),
    });
}

fn triangles(vertices: &[Vector3<f64>], tris: &[[u32; 3]], at: &Isometry3<f64>, c: Color) -> TriangleListPrimitive {
    let points = tris
        .iter()
        .flat_map(|t| t.iter().map(|&i| point(&(at * NPoint3::from(vertices[i as usize])).coords)))
        .collect();
    TriangleListPrimitive {
        pose: Some(pose(&Isometry3::identity())),
        points,
        color: Some(c),
        colors: vec![],
        indices: vec![],
    }
}

/// An obstacle or object as a scene entity in the world frame.
pub fn shape_entity(id: &str, shape: &ObstacleShape, at: &Isometry3<f64>, c: Color, ns: u64) -> SceneEntity {
    let mut e = SceneEntity { timestamp: Some(stamp(ns)), frame_id: WORLD.into(), id: id.into(), ..Default::default() };
    let p = Some(pose(at));
    match shape {
        ObstacleShape::Sphere { radius } => e.spheres.push(SpherePrimitive {
            pose: p,
            size: Some(FVector3 { x: 2.0 * radius, y: 2.0 * radius, z: 2.0 * radius }),
            color: Some(c),
        }),
        ObstacleShape::Box { half_extents: h } => {
            e.cubes.push(CubePrimitive { pose: p, size: Some(v3(&(2.0 * h))), color: Some(c) })
        }
        ObstacleShape::Cylinder { radius, half_length } => e.cylinders.push(CylinderPrimitive {
            pose: p,
            size: Some(FVector3 { x: 2.0 * radius, y: 2.0 * radius, z: 2.0 * half_length }),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: Some(c),
        }),
        ObstacleShape::Capsule { radius, half_length } => {
            let a = (at * NPoint3::new(0.0, 0.0, -half_length)).coords;
            let b = (at * NPoint3::new(0.0, 0.0, *half_length)).coords;
            capsule_primitives(&a, &b, *radius, c, &mut e);
        }
        ObstacleShape::ConvexMesh { points } => {
            if let Some(hull) = mesh::convex_hull(points) {
                e.triangles.push(triangles(&hull.vertices, &hull.triangles, at, c));
            }
        }
        ObstacleShape::TriMesh { vertices, triangles: t } => e.triangles.push(triangles(vertices, t, at, c)),
        ObstacleShape::Tunnel(t) => {
            let m = mesh::tunnel(t);
            e.triangles.push(triangles(&m.vertices, &m.triangles, at, c));
        }
    }
    e
}

/// A line strip through `points` (world frame).
fn line(points: Vec<Point3>, thickness: f64, c: Color) -> LinePrimitive {
    LinePrimitive {
        r#type: foxglove::messages::line_primitive::Type::LineStrip as i32,
        pose: Some(pose(&Isometry3::identity())),
        thickness,
        scale_invariant: false,
        points,
        color: Some(c),
        colors: vec![],
        indices: vec![],
    }
}

/// The colour of a section's capsules.
fn section_color(section: usize) -> Color {
    color(0.9, 0.35 + 0.15 * (section % 3) as f64, 0.2, 0.45)
}

fn arm(id: &str, ns: u64) -> SceneEntity {
    SceneEntity { timestamp: Some(stamp(ns)), frame_id: WORLD.into(), id: id.into(), ..Default::default() }
}

/// The constant-curvature backbone of `chain` as a line (world frame), 12 samples a section.
fn backbone_line(base: &Isometry3<f64>, chain: &ChainState, thickness: f64, c: Color) -> LinePrimitive {
    let mut samples = Vec::new();
    wholearm_core::kinematics::backbone::sample_points(chain, 12, &mut samples);
    line(samples.iter().map(|(_, p)| point(&(base * NPoint3::from(*p)).coords)).collect(), thickness, c)
}

/// The arm as an entity (`arm`) when its true shape is its constant-curvature one: its backbone as a line and its
/// collision capsules, in the world frame.
pub fn arm_entity(base: &Isometry3<f64>, chain: &ChainState, capsules: &[Capsule], ns: u64) -> SceneEntity {
    let mut e = arm(ARM_ENTITY, ns);
    e.lines.push(backbone_line(base, chain, 0.004, color(0.1, 0.1, 0.1, 1.0)));
    for cap in capsules {
        let a = (base * NPoint3::from(cap.a)).coords;
        let b = (base * NPoint3::from(cap.b)).coords;
        capsule_primitives(&a, &b, cap.radius, section_color(cap.section), &mut e);
    }
    e
}

/// The arm's true shape as an entity (`arm`): its polyline `points` (base frame, placed by `base`) as a line and a
/// capsule of the section's body radius along each segment (`sections[k]`: the section of the segment ending at
/// point k), neighbours sharing the sphere at their joint (one sphere a point, of the larger radius).
pub fn body_entity(
    base: &Isometry3<f64>,
    points: &[Vector3<f64>],
    sections: &[u8],
    radii: &[f64],
    ns: u64,
) -> SceneEntity {
    let mut e = arm(ARM_ENTITY, ns);
    let world: Vec<Vector3<f64>> = points.iter().map(|p| (base * NPoint3::from(*p)).coords).collect();
    e.lines.push(line(world.iter().map(point).collect(), 0.004, color(0.1, 0.1, 0.1, 1.0)));
    let section = |k: usize| sections.get(k).copied().unwrap_or(0) as usize;
    let radius = |section: usize| radii.get(section).or(radii.last()).copied().unwrap_or(0.01);
    for (k, w) in world.windows(2).enumerate() {
        let s = section(k + 1);
        cylinder(&w[0], &w[1], radius(s), section_color(s), &mut e);
    }
    for (k, p) in world.iter().enumerate() {
        // The segments ending and starting here.
        let (before, after) = (section(k.max(1)), section((k + 1).min(world.len() - 1)));
        let s = if radius(after) > radius(before) { after } else { before };
        ball(p, radius(s), section_color(s), &mut e);
    }
    e
}

/// The controller's constant-curvature model of the arm as an entity (`model`): its backbone as a thin blue line,
/// apart from the `arm` where the true shape departs from it (a compliant arm's sag).
pub fn model_entity(base: &Isometry3<f64>, chain: &ChainState, ns: u64) -> SceneEntity {
    let mut e = arm(MODEL_ENTITY, ns);
    e.lines.push(backbone_line(base, chain, 0.002, color(0.15, 0.35, 0.9, 0.9)));
    e
}

/// What the sensors say of the arm as an entity (`sensed`): the sensed backbone as a green line from the base
/// through the shape sensor's points (base frame, placed by `base`) and the tip tracker's position as a small
/// sphere, either absent if that sensor has not been read.
pub fn sensed_entity(
    base: &Isometry3<f64>,
    points: &[Vector3<f64>],
    tip: Option<&Vector3<f64>>,
    ns: u64,
) -> SceneEntity {
    let mut e = arm(SENSED_ENTITY, ns);
    let c = color(0.1, 0.75, 0.3, 0.95);
    if !points.is_empty() {
        let line_points = std::iter::once(Vector3::zeros()).chain(points.iter().copied());
        e.lines.push(line(line_points.map(|p| point(&(base * NPoint3::from(p)).coords)).collect(), 0.003, c));
    }
    if let Some(tip) = tip {
        ball(&(base * NPoint3::from(*tip)).coords, 0.008, c, &mut e);
    }
    e
}

/// A small sphere marker (targets).
pub fn marker(id: &str, at: &Vector3<f64>, radius: f64, c: Color, ns: u64) -> SceneEntity {
    SceneEntity {
        timestamp: Some(stamp(ns)),
        frame_id: WORLD.into(),
        id: id.into(),
        spheres: vec![SpherePrimitive {
            pose: Some(pose(&Isometry3::translation(at.x, at.y, at.z))),
            size: Some(FVector3 { x: 2.0 * radius, y: 2.0 * radius, z: 2.0 * radius }),
            color: Some(c),
        }],
        ..Default::default()
    }
}

/// The transform of frame `child` in frame `parent`.
pub fn frame(parent: &str, child: String, iso: &Isometry3<f64>, ns: u64) -> FrameTransform {
    FrameTransform {
        timestamp: Some(stamp(ns)),
        parent_frame_id: parent.into(),
        child_frame_id: child,
        translation: Some(v3(&iso.translation.vector)),
        rotation: Some(quat(&iso.rotation)),
    }
}

/// The frames: world → base, base → each section's end (the model's), base → [`TIP`], the arm's tip (the true one
/// where the log has the true shape; the tip frame is the camera frame).
pub fn transforms(base: &Isometry3<f64>, chain: &ChainState, tip: &Isometry3<f64>, ns: u64) -> Vec<FrameTransform> {
    let mut out = vec![frame(WORLD, BASE.into(), base, ns)];
    let n = chain.sections();
    for i in 0..n {
        let end = wholearm_core::world::convert::to_isometry(chain.frame(i + 1));
        out.push(frame(BASE, format!("section_{i}_end"), &end, ns));
    }
    out.push(frame(BASE, TIP.into(), tip, ns));
    out
}

/// A Foxglove pose read back as an isometry: no position is the origin, no orientation (or one of zero length, as
/// a writer's default leaves it) the identity; `None` if a number is not finite.
pub fn isometry(pose: Option<&Pose>) -> Option<Isometry3<f64>> {
    let Some(pose) = pose else { return Some(Isometry3::identity()) };
    let t = pose.position.map_or(Vector3::zeros(), |p| Vector3::new(p.x, p.y, p.z));
    let q =
        pose.orientation.map_or(nalgebra::Quaternion::identity(), |q| nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
    if !t.iter().chain(q.coords.iter()).all(|v| v.is_finite()) {
        return None;
    }
    let rotation = if q.norm() > 1e-9 { UnitQuaternion::from_quaternion(q) } else { UnitQuaternion::identity() };
    Some(Isometry3::from_parts(t.into(), rotation))
}

/// Where an entity written here is, read back: the mean of its primitives' positions (a sphere's, box's or
/// cylinder's centre; the mean of a line's or triangle list's points, placed by its pose), in its frame; `None` if
/// it has no primitive with a position (a line without points has none) or a number is not finite. An object's is
/// its centre: `shape_entity` draws a shape about its pose, symmetric (a capsule's cylinder and caps, too), or as a
/// mesh of its points.
pub fn entity_position(e: &SceneEntity) -> Option<Vector3<f64>> {
    let at = |pose: &Option<Pose>| isometry(pose.as_ref()).map(|iso| iso.translation.vector);
    let placed = |pose: &Option<Pose>, points: &[Point3]| {
        let iso = isometry(pose.as_ref()).filter(|_| !points.is_empty())?;
        let sum: Vector3<f64> = points.iter().map(|p| (iso * NPoint3::new(p.x, p.y, p.z)).coords).sum();
        Some(sum / points.len() as f64)
    };
    let positions: Vec<Vector3<f64>> = e
        .spheres
        .iter()
        .map(|s| at(&s.pose))
        .chain(e.cubes.iter().map(|c| at(&c.pose)))
        .chain(e.cylinders.iter().map(|c| at(&c.pose)))
        .chain(e.lines.iter().map(|l| placed(&l.pose, &l.points)))
        .chain(e.triangles.iter().map(|t| placed(&t.pose, &t.points)))
        .collect::<Option<_>>()?;
    let mean = positions.iter().sum::<Vector3<f64>>() / positions.len() as f64;
    (!positions.is_empty() && mean.iter().all(|v| v.is_finite())).then_some(mean)
}
