//! Pictures of the arm from its log: the 3-D scene the `/scene/*` channels carry, drawn without Foxglove, as a
//! picture at each phase change of a run, an animation of the whole run and a sweep's contact sheet.
//!
//! Why: the time-series plots say how far the tip was from its target, not what the arm did; Foxglove shows that,
//! but interactively, one run at a time. A report, a README or a sweep of hundreds of runs needs files: the arm
//! around the object when the wrap began, the final state of every run on one page.
//!
//! How, in four steps, each its own module:
//! 1. [`Scene`] (here): the latest entity per (topic, entity id) of `/scene/obstacles`, `/scene/objects`,
//!    `/scene/arm` and `/scene/targets`, deletions honoured, each entity's `foxglove.SceneEntity` turned into plain
//!    primitives in the world frame ([`Shape`]: spheres, boxes, cylinders, triangles, polylines with a width, each
//!    with a [`Colour`]). A primitive with a number that is not finite or beyond [`MAX_COORDINATE`] is dropped, so
//!    whatever a log holds, a scene can be drawn.
//! 2. `render/view.rs`: the cameras, each a map from world points to pixels and depths: two orthographic views
//!    (top x–y, side x–z, one scale in both, equal on both axes, fitted to the scene's bounds with a margin) and an
//!    oblique perspective view of the bounds' centre, zoomed until their corners fit.
//! 3. `render/raster.rs`: the primitives cut into pieces (triangles of boxes, cylinders and meshes; shaded discs
//!    for spheres), sorted far to near and filled into a pixel buffer (the painter's algorithm: each piece blended
//!    once, with its alpha), each shaded by its normal against a light fixed to the camera and dimmed with depth,
//!    so the arm's capsules read as a tube. Lines (the backbones) are drawn over the surfaces, so the controller's
//!    model line shows inside the arm's true body.
//! 4. `render/picture.rs`: plotters (its bitmap backend, as the review's plots) draws the frame around the views:
//!    the axes in metres, the title (scenario, phase, time) and the legend, and writes PNG and GIF files.
//!
//! [`Pictures`] (`render/collect.rs`) gathers, while the review streams the log, the scenes to draw: the first 3-D
//! frame of each new phase, the last frame, and the frames of the animation at a stride that doubles as the run
//! goes on (at most [`GIF_FRAMES`]); scenes share the entities that did not change (the obstacles, logged once), so
//! memory stays bounded by those few scenes. A sweep's [`overview_and_tile`] reads a run's log once for its overview
//! plot and the picture of its final state, and [`contact_sheet`] lays those pictures out with each run's name and
//! verdict.
//!
//! The picture is not Foxglove's 3-D panel: obstacles keep the log's alpha (what is behind them shows), the other
//! entities are drawn opaque (the arm's capsules are logged translucent so that Foxglove shows the backbone inside
//! them; here the backbone is drawn over them). Arrows, texts and models (which no wholearm log has) are not drawn,
//! nor entities in another frame than the world's.

use std::collections::BTreeMap;
use std::sync::Arc;

use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, LinePrimitive, SceneEntity, SceneUpdate, SpherePrimitive,
    TriangleListPrimitive,
};
use nalgebra::{Isometry3, Point3, Vector3};

use crate::messages::topic;
use crate::read::Decoded;
use crate::scene;

mod collect;
mod picture;
mod raster;
mod view;

pub use collect::{GIF_FRAMES, MAX_PHASE_PICTURES, Pictures, overview_and_tile};
pub use picture::{SHEET_CELL, SHEET_TILES, SheetTile, TILE, Verdict, contact_sheet};
pub use raster::Canvas;

/// The largest coordinate or size a primitive may have, m: a primitive beyond it (no arm's scene is kilometres
/// across) is dropped, as one with a number that is not finite, so that the scene's bounds stay drawable.
pub const MAX_COORDINATE: f64 = 1.0e4;

/// The most points or indices one line or triangle list may have: a list beyond it is dropped (as an unusable
/// one), so that a small but hostile log (zstd packs repeated indices into nothing) cannot make the review
/// allocate gigabytes or rasterise for hours. The lists a wholearm log writes (a tunnel's wall mesh the longest)
/// are far shorter.
pub const MAX_LIST_POINTS: usize = 1_000_000;

/// A colour, each channel and the opacity from 0 to 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Colour {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Opacity (1: opaque).
    pub a: f64,
}

impl Colour {
    /// A Foxglove colour, each channel clamped to 0..1 (a NaN channel 0, a NaN opacity 1); none at all is grey.
    fn of(c: Option<&Color>) -> Colour {
        let unit = |v: f64, nan: f64| if v.is_nan() { nan } else { v.clamp(0.0, 1.0) };
        match c {
            Some(c) => Colour { r: unit(c.r, 0.0), g: unit(c.g, 0.0), b: unit(c.b, 0.0), a: unit(c.a, 1.0) },
            None => Colour { r: 0.5, g: 0.5, b: 0.5, a: 1.0 },
        }
    }

    /// The channels as bytes.
    pub fn rgb8(&self) -> [u8; 3] {
        [self.r, self.g, self.b].map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
    }
}

/// How wide a polyline is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Width {
    /// Its radius in the world, m (it narrows with distance in the perspective view).
    Radius(f64),
    /// Its width on the screen, pixels (Foxglove's `scale_invariant` lines).
    Pixels(f64),
}

/// One primitive's geometry, in the world frame, m.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A sphere.
    Sphere {
        /// Its centre.
        centre: Point3<f64>,
        /// Its radius.
        radius: f64,
    },
    /// A box.
    Cuboid {
        /// Its centre and orientation.
        pose: Isometry3<f64>,
        /// Its half extents along its own axes.
        half: Vector3<f64>,
    },
    /// A cylinder (or a cone, or an elliptic one) along its own z axis.
    Cylinder {
        /// Its centre and orientation.
        pose: Isometry3<f64>,
        /// Its radii along its own x and y, and its half length along its z.
        half: Vector3<f64>,
        /// The radii's scale at its bottom (−z) and top (+z) ends.
        ends: [f64; 2],
    },
    /// Triangles.
    Mesh {
        /// Each triangle's corners.
        triangles: Vec<[Point3<f64>; 3]>,
    },
    /// Line segments through consecutive points.
    Polyline {
        /// The points.
        points: Vec<Point3<f64>>,
        /// How wide it is.
        width: Width,
    },
}

/// A primitive: a shape and its colour.
#[derive(Clone, Debug, PartialEq)]
pub struct Primitive {
    /// Its geometry.
    pub shape: Shape,
    /// Its colour.
    pub colour: Colour,
}

/// What an entity is, from its topic and id: what the legend names and how it is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Layer {
    /// An obstacle (`/scene/obstacles`): drawn with the log's alpha.
    Obstacle,
    /// A graspable object (`/scene/objects`).
    Object,
    /// The arm's true body (`/scene/arm`, entity [`scene::ARM_ENTITY`]).
    Arm,
    /// The controller's model of the arm, its backbone (entity [`scene::MODEL_ENTITY`]).
    Model,
    /// What the sensors say of the arm (entity [`scene::SENSED_ENTITY`]).
    Sensed,
    /// A target marker (`/scene/targets`).
    Target,
}

impl Layer {
    /// The scene topics: an entity's key in a [`Scene`] is its topic's index here and its id.
    const TOPICS: [&'static str; 4] = [topic::OBSTACLES, topic::OBJECTS, topic::ARM, topic::TARGET_MARKERS];

    /// The layer of entity `id` on the scene topic with index `k` of [`Layer::TOPICS`].
    fn of(k: usize, id: &str) -> Layer {
        match (k, id) {
            (0, _) => Layer::Obstacle,
            (1, _) => Layer::Object,
            (2, scene::MODEL_ENTITY) => Layer::Model,
            (2, scene::SENSED_ENTITY) => Layer::Sensed,
            (2, _) => Layer::Arm,
            _ => Layer::Target,
        }
    }

    /// Its name in a legend.
    pub fn name(self) -> &'static str {
        match self {
            Layer::Obstacle => "obstacles",
            Layer::Object => "objects",
            Layer::Arm => "arm (true body)",
            Layer::Model => "model backbone",
            Layer::Sensed => "sensed",
            Layer::Target => "targets",
        }
    }

    /// Whether its surfaces are drawn with the log's alpha (else opaque).
    fn translucent(self) -> bool {
        self == Layer::Obstacle
    }
}

/// One entity of a scene: its layer, its id and its primitives.
#[derive(Clone, Debug, PartialEq)]
pub struct Entity {
    /// What it is.
    pub layer: Layer,
    /// Its id on its topic.
    pub id: String,
    /// Its primitives, in the world frame (those with unusable numbers dropped).
    pub primitives: Vec<Primitive>,
}

/// An axis-aligned box, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// The lower corner.
    pub min: Point3<f64>,
    /// The upper corner.
    pub max: Point3<f64>,
}

impl Default for Bounds {
    /// The box of [`Bounds::MIN_HALF`] either side of the origin.
    fn default() -> Bounds {
        Bounds::point(&Point3::origin()).at_least_min()
    }
}

impl Bounds {
    /// The smallest half extent [`Scene::bounds`] gives an axis, m: a flat or empty scene still has a view.
    pub const MIN_HALF: f64 = 0.05;

    fn point(p: &Point3<f64>) -> Bounds {
        Bounds { min: *p, max: *p }
    }

    fn grow(&mut self, p: &Point3<f64>, pad: f64) {
        self.min = self.min.inf(&(p - Vector3::repeat(pad)));
        self.max = self.max.sup(&(p + Vector3::repeat(pad)));
    }

    /// The box around both.
    pub fn union(&self, other: &Bounds) -> Bounds {
        Bounds { min: self.min.inf(&other.min), max: self.max.sup(&other.max) }
    }

    /// Its centre.
    pub fn centre(&self) -> Point3<f64> {
        nalgebra::center(&self.min, &self.max)
    }

    /// Its extent along each axis.
    pub fn extent(&self) -> Vector3<f64> {
        self.max - self.min
    }

    /// Its eight corners.
    pub fn corners(&self) -> [Point3<f64>; 8] {
        std::array::from_fn(|k| {
            let pick = |bit: usize, lo: f64, hi: f64| if k & bit == 0 { lo } else { hi };
            Point3::new(
                pick(1, self.min.x, self.max.x),
                pick(2, self.min.y, self.max.y),
                pick(4, self.min.z, self.max.z),
            )
        })
    }

    /// Each axis widened to at least [`Bounds::MIN_HALF`] either side of its centre.
    fn at_least_min(self) -> Bounds {
        let (c, half) = (self.centre(), (self.extent() / 2.0).map(|h| h.max(Bounds::MIN_HALF)));
        Bounds { min: c - half, max: c + half }
    }
}

impl Shape {
    /// The box around it, m (a polyline's widened by its radius).
    fn bounds(&self) -> Option<Bounds> {
        let of_points = |points: &mut dyn Iterator<Item = Point3<f64>>, pad: f64| {
            let first = points.next()?;
            let mut b = Bounds::point(&first);
            b.grow(&first, pad);
            points.for_each(|p| b.grow(&p, pad));
            Some(b)
        };
        match self {
            Shape::Sphere { centre, radius } => of_points(&mut std::iter::once(*centre), *radius),
            Shape::Cuboid { pose, half } | Shape::Cylinder { pose, half, .. } => {
                let scale = match self {
                    Shape::Cylinder { ends, .. } => ends[0].max(ends[1]).max(0.0),
                    _ => 1.0,
                };
                let corners = (0..8).map(|k| {
                    let s = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
                    let c = Vector3::new(s(1) * half.x * scale, s(2) * half.y * scale, s(4) * half.z);
                    pose * Point3::from(c)
                });
                of_points(&mut corners.into_iter(), 0.0)
            }
            Shape::Mesh { triangles } => of_points(&mut triangles.iter().flatten().copied(), 0.0),
            Shape::Polyline { points, width } => {
                let pad = if let Width::Radius(r) = width { *r } else { 0.0 };
                of_points(&mut points.iter().copied(), pad)
            }
        }
    }
}

/// The 3-D scene of a log at one time: the latest entity per (scene topic, entity id). Cloning it is cheap (the
/// entities are shared), so that the scenes a review keeps to draw later share what did not change.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    entities: BTreeMap<(usize, String), Arc<Entity>>,
}

impl Scene {
    /// Takes a message into account if it is on a scene topic (`/scene/*`); others are ignored. Whether it was a
    /// scene message, or an error saying why it could not be read as a `foxglove.SceneUpdate`.
    pub fn add(&mut self, m: &Decoded) -> Result<bool, String> {
        let Some(k) = Layer::TOPICS.iter().position(|t| *t == m.topic) else { return Ok(false) };
        self.apply(k, &m.decode::<SceneUpdate>()?);
        Ok(true)
    }

    /// Applies an update of the scene topic with index `k`: its deletions (of what earlier updates showed), then its
    /// entities, each replacing the one of its id.
    fn apply(&mut self, k: usize, update: &SceneUpdate) {
        use foxglove::messages::scene_entity_deletion::Type;
        for d in &update.deletions {
            match Type::try_from(d.r#type) {
                Ok(Type::All) => self.entities.retain(|(topic, _), _| *topic != k),
                Ok(Type::MatchingId) => _ = self.entities.remove(&(k, d.id.clone())),
                Err(_) => {}
            }
        }
        for e in &update.entities {
            if e.frame_id.is_empty() || e.frame_id == scene::WORLD {
                let entity = Entity { layer: Layer::of(k, &e.id), id: e.id.clone(), primitives: primitives(e) };
                self.entities.insert((k, e.id.clone()), Arc::new(entity));
            }
        }
    }

    /// The entities, obstacles first, then objects, the arm's and the targets, each topic's by id.
    pub fn entities(&self) -> impl Iterator<Item = &Entity> + '_ {
        self.entities.values().map(|e| &**e)
    }

    /// The layers present, in [`Layer`] order.
    pub fn layers(&self) -> Vec<Layer> {
        let mut layers: Vec<Layer> = self.entities().filter(|e| !e.primitives.is_empty()).map(|e| e.layer).collect();
        layers.sort();
        layers.dedup();
        layers
    }

    /// The box around every primitive, each axis at least [`Bounds::MIN_HALF`] either side of its centre; a scene
    /// with nothing drawable is the box of that size around the origin.
    pub fn bounds(&self) -> Bounds {
        let all = self.entities().flat_map(|e| &e.primitives).filter_map(|p| p.shape.bounds());
        all.reduce(|a, b| a.union(&b)).unwrap_or_default().at_least_min()
    }
}

/// Whether a value is usable as a coordinate or a size: finite and within [`MAX_COORDINATE`].
fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_COORDINATE
}

/// A Foxglove pose as an isometry ([`scene::isometry`]), if its position is usable.
fn isometry(pose: Option<&foxglove::messages::Pose>) -> Option<Isometry3<f64>> {
    scene::isometry(pose).filter(|iso| iso.translation.vector.iter().all(|v| usable(*v)))
}

/// A Foxglove size as half extents, if every one is usable and none negative.
fn half_size(size: Option<&foxglove::messages::Vector3>) -> Option<Vector3<f64>> {
    let s = size.map_or(Vector3::zeros(), |s| Vector3::new(s.x, s.y, s.z));
    s.iter().all(|v| usable(*v) && *v >= 0.0).then(|| s / 2.0)
}

/// Points of a line or triangle list, placed by the primitive's pose, if every one is usable.
fn placed(pose: &Isometry3<f64>, points: &[foxglove::messages::Point3]) -> Option<Vec<Point3<f64>>> {
    if points.len() > MAX_LIST_POINTS {
        return None;
    }
    points
        .iter()
        .map(|p| [p.x, p.y, p.z].iter().all(|v| usable(*v)).then(|| pose * Point3::new(p.x, p.y, p.z)))
        .collect()
}

/// A list's points in drawing order: by `indices` where it has them (an index beyond the points makes the list
/// unusable), else as they are.
fn indexed(points: Vec<Point3<f64>>, indices: &[u32]) -> Option<Vec<Point3<f64>>> {
    if indices.is_empty() {
        return Some(points);
    }
    if indices.len() > MAX_LIST_POINTS {
        return None;
    }
    indices.iter().map(|&i| points.get(i as usize).copied()).collect()
}

/// The colour of a line or triangle list: its own, or the first of its per-point colours.
fn list_colour(c: Option<&Color>, colors: &[Color]) -> Colour {
    Colour::of(c.or(colors.first()))
}

fn sphere(s: &SpherePrimitive) -> Option<Shape> {
    let (pose, half) = (isometry(s.pose.as_ref())?, half_size(s.size.as_ref())?);
    Some(Shape::Sphere { centre: pose * Point3::origin(), radius: half.max() })
}

fn cuboid(c: &CubePrimitive) -> Option<Shape> {
    Some(Shape::Cuboid { pose: isometry(c.pose.as_ref())?, half: half_size(c.size.as_ref())? })
}

fn cylinder(c: &CylinderPrimitive) -> Option<Shape> {
    let ends = [c.bottom_scale, c.top_scale];
    if !ends.iter().all(|s| usable(*s) && *s >= 0.0) {
        return None;
    }
    Some(Shape::Cylinder { pose: isometry(c.pose.as_ref())?, half: half_size(c.size.as_ref())?, ends })
}

/// A line primitive as polylines: a strip as one, a loop closed, a list as one polyline a pair of points.
fn lines(l: &LinePrimitive) -> Vec<Shape> {
    use foxglove::messages::line_primitive::Type;
    let Some(pose) = isometry(l.pose.as_ref()) else { return Vec::new() };
    let Some(points) = placed(&pose, &l.points).and_then(|p| indexed(p, &l.indices)) else { return Vec::new() };
    if !usable(l.thickness) || l.thickness < 0.0 {
        return Vec::new();
    }
    let width = if l.scale_invariant { Width::Pixels(l.thickness) } else { Width::Radius(l.thickness / 2.0) };
    let polyline = |points: Vec<Point3<f64>>| Shape::Polyline { points, width };
    match Type::try_from(l.r#type) {
        Ok(Type::LineStrip) => vec![polyline(points)],
        Ok(Type::LineLoop) => {
            let mut closed = points;
            closed.extend(closed.first().copied());
            vec![polyline(closed)]
        }
        Ok(Type::LineList) => points.chunks_exact(2).map(|pair| polyline(pair.to_vec())).collect(),
        Err(_) => Vec::new(),
    }
}

fn mesh(t: &TriangleListPrimitive) -> Option<Shape> {
    let pose = isometry(t.pose.as_ref())?;
    let points = indexed(placed(&pose, &t.points)?, &t.indices)?;
    Some(Shape::Mesh { triangles: points.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect() })
}

/// An entity's primitives, in the world frame (its frame), those with unusable numbers dropped.
fn primitives(e: &SceneEntity) -> Vec<Primitive> {
    let mut out = Vec::new();
    let mut push = |shape: Option<Shape>, colour: Colour| {
        if let Some(shape) = shape {
            out.push(Primitive { shape, colour });
        }
    };
    for c in &e.cubes {
        push(cuboid(c), Colour::of(c.color.as_ref()));
    }
    for s in &e.spheres {
        push(sphere(s), Colour::of(s.color.as_ref()));
    }
    for c in &e.cylinders {
        push(cylinder(c), Colour::of(c.color.as_ref()));
    }
    for t in &e.triangles {
        push(mesh(t), list_colour(t.color.as_ref(), &t.colors));
    }
    for l in &e.lines {
        for shape in lines(l) {
            push(Some(shape), list_colour(l.color.as_ref(), &l.colors));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::read::decoded;
    use crate::scene::{color, marker};
    use foxglove::messages::{SceneEntityDeletion, scene_entity_deletion::Type};

    fn update(entities: Vec<SceneEntity>, deletions: Vec<SceneEntityDeletion>) -> SceneUpdate {
        SceneUpdate { deletions, entities }
    }

    fn deletion(kind: Type, id: &str) -> SceneEntityDeletion {
        SceneEntityDeletion { timestamp: None, r#type: kind as i32, id: id.into() }
    }

    fn target(id: &str, x: f64) -> SceneEntity {
        marker(id, &Vector3::new(x, 0.0, 0.0), 0.01, color(0.1, 0.8, 0.2, 0.9), 0)
    }

    /// The ids of the entities a scene holds, with their layers.
    fn ids(s: &Scene) -> Vec<(Layer, String)> {
        s.entities().map(|e| (e.layer, e.id.clone())).collect()
    }

    /// A scene keeps the latest entity per topic and id (the same id on two topics is two entities), applies a
    /// message's deletions (one id, or all of its topic) before its entities, and names each entity's layer from
    /// its topic and id.
    #[test]
    fn the_scene_keeps_the_latest_entity_per_topic_and_id_and_honours_deletions() {
        let mut s = Scene::default();
        let message = |topic: &str, u: &SceneUpdate| decoded(topic, 0, u);
        assert_eq!(s.add(&message(topic::STATE, &update(vec![], vec![]))), Ok(false), "not a scene topic");
        assert_eq!(
            s.add(&message(topic::TARGET_MARKERS, &update(vec![target("a", 0.1), target("b", 0.2)], vec![]))),
            Ok(true)
        );
        s.add(&message(topic::OBJECTS, &update(vec![target("a", 0.3)], vec![]))).unwrap();
        s.add(&message(topic::TARGET_MARKERS, &update(vec![target("a", 0.4)], vec![]))).unwrap();
        assert_eq!(ids(&s), [(Layer::Object, "a".into()), (Layer::Target, "a".into()), (Layer::Target, "b".into())]);
        let a = s.entities().find(|e| e.layer == Layer::Target && e.id == "a").unwrap();
        assert_eq!(a.primitives[0].shape, Shape::Sphere { centre: Point3::new(0.4, 0.0, 0.0), radius: 0.01 });
        s.add(&message(topic::TARGET_MARKERS, &update(vec![], vec![deletion(Type::MatchingId, "b")]))).unwrap();
        assert_eq!(ids(&s), [(Layer::Object, "a".into()), (Layer::Target, "a".into())]);
        // Delete all of the topic, then add: the writer's targets, replaced every frame.
        let replace = update(vec![target("c", 0.5)], vec![deletion(Type::All, "")]);
        s.add(&message(topic::TARGET_MARKERS, &replace)).unwrap();
        assert_eq!(ids(&s), [(Layer::Object, "a".into()), (Layer::Target, "c".into())]);
        let arm = |id: &str| SceneEntity { id: id.into(), ..target(id, 0.0) };
        s.add(&message(
            topic::ARM,
            &update(vec![arm(scene::ARM_ENTITY), arm(scene::MODEL_ENTITY), arm(scene::SENSED_ENTITY)], vec![]),
        ))
        .unwrap();
        let layers: Vec<Layer> = s.entities().map(|e| e.layer).collect();
        assert_eq!(layers, [Layer::Object, Layer::Arm, Layer::Model, Layer::Sensed, Layer::Target]);
        // Not the world's frame: not drawn.
        let elsewhere = SceneEntity { frame_id: "base".into(), ..target("d", 0.0) };
        s.add(&message(topic::TARGET_MARKERS, &update(vec![elsewhere], vec![]))).unwrap();
        assert!(!s.entities().any(|e| e.id == "d"));
        // A message of another schema on a scene topic is an error, and changes nothing.
        let state = crate::writer::controller_state(&crate::record::TickRecord { t: 1.0, ..Default::default() });
        assert!(s.add(&decoded(topic::ARM, 0, &state)).is_err());
        assert_eq!(s.entities().count(), 5);
    }

    /// Each Foxglove primitive becomes its shape in the world frame: a pose places a line's and a triangle
    /// list's points, indices pick them, a loop closes, a list pairs; scale-invariant lines keep pixels; a
    /// primitive with a number that is not finite or too large is dropped, the rest of its entity kept; a
    /// quaternion of zero length (a default) is the identity.
    #[test]
    fn primitives_convert_in_the_world_frame_and_bad_numbers_are_dropped() {
        use foxglove::messages::line_primitive::Type as Line;
        use foxglove::messages::{
            LinePrimitive, Point3 as P, Pose, Quaternion as Q, TriangleListPrimitive, Vector3 as V,
        };
        let p = |x, y, z| P { x, y, z };
        let shifted = Some(Pose {
            position: Some(V { x: 1.0, y: 0.0, z: 0.0 }),
            orientation: Some(Q { x: 0.0, y: 0.0, z: 0.0, w: 0.0 }),
        });
        let line = |kind: Line, indices: Vec<u32>, thickness: f64, invariant: bool| LinePrimitive {
            r#type: kind as i32,
            pose: shifted,
            thickness,
            scale_invariant: invariant,
            points: vec![p(0.0, 0.0, 0.0), p(0.0, 1.0, 0.0), p(0.0, 1.0, 1.0)],
            color: Some(color(0.0, 0.0, 1.0, 1.0)),
            colors: vec![],
            indices,
        };
        let mut e = SceneEntity { id: "e".into(), ..Default::default() };
        e.lines = vec![
            line(Line::LineStrip, vec![], 0.02, false),
            line(Line::LineLoop, vec![2, 0], 3.0, true),
            line(Line::LineList, vec![], 0.02, false),
            line(Line::LineStrip, vec![7], 0.02, false),
            line(Line::LineStrip, vec![], f64::NAN, false),
        ];
        e.triangles = vec![TriangleListPrimitive {
            pose: shifted,
            points: vec![p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(0.0, 1.0, 0.0), p(0.0, 0.0, 1.0)],
            color: None,
            colors: vec![color(1.0, 0.0, 0.0, 0.5)],
            indices: vec![0, 1, 2],
        }];
        let shapes: Vec<Shape> = primitives(&e).into_iter().map(|p| p.shape).collect();
        let w = |x: f64, y: f64, z: f64| Point3::new(1.0 + x, y, z);
        assert_eq!(shapes.len(), 4, "{shapes:?}");
        assert_eq!(shapes[0], Shape::Mesh { triangles: vec![[w(0., 0., 0.), w(1., 0., 0.), w(0., 1., 0.)]] });
        let strip =
            Shape::Polyline { points: vec![w(0., 0., 0.), w(0., 1., 0.), w(0., 1., 1.)], width: Width::Radius(0.01) };
        assert_eq!(shapes[1], strip);
        let closed = vec![w(0., 1., 1.), w(0., 0., 0.), w(0., 1., 1.)];
        assert_eq!(shapes[2], Shape::Polyline { points: closed, width: Width::Pixels(3.0) });
        assert_eq!(
            shapes[3],
            Shape::Polyline { points: vec![w(0., 0., 0.), w(0., 1., 0.)], width: Width::Radius(0.01) }
        );
        // The list's odd point is left out; the strip indexing a point it does not have and the one of NaN
        // thickness are not drawn, nor a mesh with a point beyond MAX_COORDINATE.
        let mut far = e.triangles[0].clone();
        far.points[3].z = 2.0 * MAX_COORDINATE;
        assert!(mesh(&far).is_none(), "a point beyond MAX_COORDINATE");
        let mut long = e.triangles[0].clone();
        long.indices = vec![0; MAX_LIST_POINTS + 1];
        assert!(mesh(&long).is_none(), "more indices than MAX_LIST_POINTS");
        long.indices = vec![0; 3];
        assert!(mesh(&long).is_some(), "the same mesh with few indices is drawn");
        long.points = vec![long.points[0]; MAX_LIST_POINTS + 1];
        assert!(mesh(&long).is_none(), "more points than MAX_LIST_POINTS");
        let bad = SceneEntity {
            spheres: vec![SpherePrimitive { pose: shifted, size: Some(V { x: -1.0, y: 1.0, z: 1.0 }), color: None }],
            ..e.clone()
        };
        assert_eq!(primitives(&bad).len(), 4, "a sphere of negative size is dropped, the rest kept");
        assert_eq!(Colour::of(None), Colour { r: 0.5, g: 0.5, b: 0.5, a: 1.0 });
        let odd = Colour::of(Some(&color(2.0, -1.0, f64::NAN, f64::NAN)));
        assert_eq!(odd, Colour { r: 1.0, g: 0.0, b: 0.0, a: 1.0 });
    }

    /// The bounds hold every primitive (a line widened by its radius, a rotated box by its corners), each axis at
    /// least `MIN_HALF` either side of its centre; no primitive is the box of that size around the origin.
    #[test]
    fn the_bounds_hold_every_primitive() {
        let mut s = Scene::default();
        let b = s.bounds();
        assert_eq!(
            (b.min, b.max),
            (Point3::from(Vector3::repeat(-Bounds::MIN_HALF)), Point3::from(Vector3::repeat(Bounds::MIN_HALF)))
        );
        let tilted = Isometry3::from_parts(
            nalgebra::Translation3::new(1.0, 0.0, 0.0),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_4),
        );
        let cube = scene::shape_entity(
            "cube",
            &wholearm_core::world::ObstacleShape::Box { half_extents: Vector3::new(0.1, 0.1, 0.2) },
            &tilted,
            color(0.5, 0.5, 0.5, 1.0),
            0,
        );
        s.apply(0, &update(vec![cube], vec![]));
        let b = s.bounds();
        let d = 0.1 * 2f64.sqrt();
        assert!(
            (b.min - Point3::new(1.0 - d, -d, -0.2)).norm() < 1e-12
                && (b.max - Point3::new(1.0 + d, d, 0.2)).norm() < 1e-12,
            "{b:?}"
        );
    }
}
