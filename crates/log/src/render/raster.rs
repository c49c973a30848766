//! Filling a view's pixels: the painter's algorithm over shaded pieces.
//!
//! Every surface primitive is cut into pieces a view fills directly: a box into its faces' triangles, a cylinder
//! into [`CYLINDER_SIDES`] side quads (two triangles each) and its caps' fans, a mesh into its triangles, a sphere
//! into one disc shaded per pixel as a ball. Closed shapes (boxes, cylinders) keep only the faces turned toward the
//! viewer; a mesh, whose orientation a log does not promise, is drawn on both sides. The pieces are sorted far to
//! near (by their centre's depth) and each is blended once into the pixels it covers (a pixel centre on an edge two
//! triangles share belongs to one of them), so a translucent obstacle is as translucent everywhere. Shading: a
//! light fixed to the camera (from the upper left, in front), an ambient part, and a dimming with depth across the
//! scene. Polylines come last, over the surfaces, each blended once as a whole.

use nalgebra::{Point3, Vector3};

use super::view::Camera;
use super::{Bounds, Entity, Primitive, Scene, Shape, Width};

/// Sides of a drawn cylinder.
pub const CYLINDER_SIDES: usize = 20;
/// The light's direction (toward it), in camera coordinates, before normalising.
const LIGHT: [f64; 3] = [-0.4, 0.6, 0.7];
/// How bright a surface is that faces away from the light, and how much the light adds facing it.
const AMBIENT: f64 = 0.45;
const DIFFUSE: f64 = 0.55;
/// How much darker the farthest surface is than the nearest.
const DEPTH_DIM: f64 = 0.25;
/// How much farther a cylinder's cap is sorted than its centre, m.
const CAP_BEHIND: f64 = 1e-9;
/// The smallest radius a disc and half width a line are drawn with, pixels (a far target still shows).
const MIN_RADIUS: f64 = 0.75;
/// The widest a stroke is drawn, half width in pixels: a line thicker on the screen (a hostile log's, or one seen
/// from very close) is drawn this wide, so that painting it stays cheap.
const MAX_STROKE_RADIUS: f64 = 32.0;

/// An RGB image, 8 bits a channel, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Canvas {
    width: u32,
    height: u32,
    pixels: Vec<u8>,
}

impl Canvas {
    /// A canvas of one colour.
    pub fn new(width: u32, height: u32, background: [u8; 3]) -> Canvas {
        let n = width as usize * height as usize;
        Canvas { width, height, pixels: background.repeat(n) }
    }

    /// A canvas of these RGB pixels, row by row (for the tests of what draws through plotters).
    #[cfg(test)]
    pub(crate) fn from_rgb(width: u32, height: u32, pixels: Vec<u8>) -> Canvas {
        assert_eq!(pixels.len(), 3 * width as usize * height as usize);
        Canvas { width, height, pixels }
    }

    /// Its width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Its height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The colour of pixel (x, y) (`None` outside).
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        (x < self.width && y < self.height).then(|| {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
        })
    }

    /// The pixels, RGB, row by row.
    pub fn rgb(&self) -> &[u8] {
        &self.pixels
    }

    /// Blends `colour` (0..1 a channel) with opacity `alpha` into pixel (x, y), which must be inside.
    fn blend(&mut self, x: usize, y: usize, colour: [f64; 3], alpha: f64) {
        let i = 3 * (y * self.width as usize + x);
        for (c, v) in self.pixels[i..i + 3].iter_mut().zip(colour) {
            let mixed = alpha * v.clamp(0.0, 1.0) * 255.0 + (1.0 - alpha) * f64::from(*c);
            *c = mixed.round().clamp(0.0, 255.0) as u8;
        }
    }

    /// The pixels whose centres a box of continuous coordinates covers, clamped to the canvas: x and y ranges.
    fn span(&self, lo: (f64, f64), hi: (f64, f64)) -> Option<(std::ops::Range<usize>, std::ops::Range<usize>)> {
        let clamp = |v: f64, n: u32| v.clamp(0.0, f64::from(n)) as usize;
        let x = clamp((lo.0 - 0.5).ceil(), self.width)..clamp((hi.0 - 0.5).floor() + 1.0, self.width);
        let y = clamp((lo.1 - 0.5).ceil(), self.height)..clamp((hi.1 - 0.5).floor() + 1.0, self.height);
        (!x.is_empty() && !y.is_empty()).then_some((x, y))
    }
}

/// A piece of a surface in pixel coordinates.
#[derive(Clone, Debug)]
enum Piece {
    /// A triangle of one (shaded) colour.
    Triangle([(f64, f64); 3], [f64; 3]),
    /// A ball's outline: its centre and radius in pixels, its radius in metres and its colour, shaded and dimmed
    /// per pixel (by the ball's normal and depth there).
    Disc { centre: (f64, f64), radius: f64, metres: f64, colour: [f64; 3] },
}

/// A piece to paint: its depth (for the order) and opacity.
#[derive(Clone, Debug)]
struct Surface {
    depth: f64,
    alpha: f64,
    piece: Piece,
}

/// A polyline in pixel coordinates: its runs of drawable points (a point behind a perspective eye breaks it), half
/// width, colour and opacity.
#[derive(Clone, Debug)]
struct Stroke {
    runs: Vec<Vec<(f64, f64)>>,
    half_width: f64,
    colour: [f64; 3],
    alpha: f64,
}

/// How a view shades: the camera, the light in its coordinates and the depths the dimming spans.
struct Shading<'a> {
    camera: &'a Camera,
    light: Vector3<f64>,
    depths: (f64, f64),
}

impl Shading<'_> {
    /// How bright a surface of normal `n` (camera coordinates, toward the viewer) is.
    fn brightness(&self, n: &Vector3<f64>) -> f64 {
        AMBIENT + DIFFUSE * n.dot(&self.light).max(0.0)
    }

    /// The dimming of a surface at `depth`.
    fn dim(&self, depth: f64) -> f64 {
        let (near, far) = self.depths;
        let f = if far > near { ((depth - near) / (far - near)).clamp(0.0, 1.0) } else { 0.0 };
        1.0 - DEPTH_DIM * f
    }

    /// A triangle of world corners and outward normal `n` (or none: two-sided, turned toward the viewer) as a piece,
    /// unless it faces away (a closed shape's back) or is not drawable.
    fn triangle(
        &self,
        corners: [Point3<f64>; 3],
        n: Option<Vector3<f64>>,
        rgb: [f64; 3],
        alpha: f64,
    ) -> Option<Surface> {
        let centre = Point3::from((corners[0].coords + corners[1].coords + corners[2].coords) / 3.0);
        let outward = match n {
            Some(n) => n,
            None => (corners[1] - corners[0]).cross(&(corners[2] - corners[0])),
        };
        let mut normal = self.camera.direction(&outward).try_normalize(1e-15)?;
        let facing = normal.dot(&self.camera.toward_viewer(&centre));
        if facing < 0.0 {
            if n.is_some() {
                return None;
            }
            normal = -normal;
        }
        let p = corners.map(|c| self.camera.project(&c));
        let [Some(a), Some(b), Some(c)] = p else { return None };
        let depth = self.camera.project(&centre).map_or(a.2, |c| c.2);
        let shade = self.brightness(&normal) * self.dim(depth);
        let piece = Piece::Triangle([(a.0, a.1), (b.0, b.1), (c.0, c.1)], rgb.map(|v| v * shade));
        Some(Surface { depth, alpha, piece })
    }
}

/// The opacity a primitive of `entity` is drawn with.
fn alpha(entity: &Entity, p: &Primitive) -> f64 {
    if entity.layer.translucent() { p.colour.a } else { 1.0 }
}

/// The corners of a box's faces (each counter-clockwise seen from outside) with their outward normals, local.
fn box_faces(half: &Vector3<f64>) -> [([Vector3<f64>; 4], Vector3<f64>); 6] {
    let c = |x: f64, y: f64, z: f64| Vector3::new(x * half.x, y * half.y, z * half.z);
    [
        ([c(1., -1., -1.), c(1., 1., -1.), c(1., 1., 1.), c(1., -1., 1.)], Vector3::x()),
        ([c(-1., 1., -1.), c(-1., -1., -1.), c(-1., -1., 1.), c(-1., 1., 1.)], -Vector3::x()),
        ([c(1., 1., -1.), c(-1., 1., -1.), c(-1., 1., 1.), c(1., 1., 1.)], Vector3::y()),
        ([c(-1., -1., -1.), c(1., -1., -1.), c(1., -1., 1.), c(-1., -1., 1.)], -Vector3::y()),
        ([c(-1., -1., 1.), c(1., -1., 1.), c(1., 1., 1.), c(-1., 1., 1.)], Vector3::z()),
        ([c(-1., 1., -1.), c(1., 1., -1.), c(1., -1., -1.), c(-1., -1., -1.)], -Vector3::z()),
    ]
}

/// The surface pieces of one primitive.
fn pieces(s: &Shading, p: &Primitive, alpha: f64, out: &mut Vec<Surface>) {
    let rgb = [p.colour.r, p.colour.g, p.colour.b];
    let quad = |q: [Point3<f64>; 4], n: Vector3<f64>, out: &mut Vec<Surface>| {
        out.extend(s.triangle([q[0], q[1], q[2]], Some(n), rgb, alpha));
        out.extend(s.triangle([q[0], q[2], q[3]], Some(n), rgb, alpha));
    };
    match &p.shape {
        Shape::Sphere { centre, radius } => {
            if let Some((x, y, depth)) = s.camera.project(centre) {
                let r = (radius * s.camera.pixels_per_metre(depth)).max(MIN_RADIUS);
                let piece = Piece::Disc { centre: (x, y), radius: r, metres: *radius, colour: rgb };
                out.push(Surface { depth, alpha, piece });
            }
        }
        Shape::Cuboid { pose, half } => {
            for (corners, n) in box_faces(half) {
                quad(corners.map(|c| pose * Point3::from(c)), pose.rotation * n, out);
            }
        }
        Shape::Cylinder { pose, half, ends } => {
            let ring = |k: usize, end: usize| {
                let a = std::f64::consts::TAU * k as f64 / CYLINDER_SIDES as f64;
                let (z, scale) = if end == 0 { (-half.z, ends[0]) } else { (half.z, ends[1]) };
                pose * Point3::new(half.x * scale * a.cos(), half.y * scale * a.sin(), z)
            };
            for k in 0..CYLINDER_SIDES {
                let mid = std::f64::consts::TAU * (k as f64 + 0.5) / CYLINDER_SIDES as f64;
                let n = pose.rotation * Vector3::new(mid.cos() / half.x.max(1e-12), mid.sin() / half.y.max(1e-12), 0.0);
                quad([ring(k, 0), ring(k + 1, 0), ring(k + 1, 1), ring(k, 1)], n, out);
            }
            for (end, n) in [(0, -Vector3::z()), (1, Vector3::z())] {
                let centre = pose * Point3::new(0.0, 0.0, if end == 0 { -half.z } else { half.z });
                // A cap is sorted as its centre, a hair farther: a ball there (a capsule's, an arm's joint) covers it.
                let Some((_, _, depth)) = s.camera.project(&centre) else { continue };
                for k in 0..CYLINDER_SIDES {
                    let (a, b) = if end == 0 { (ring(k + 1, 0), ring(k, 0)) } else { (ring(k, 1), ring(k + 1, 1)) };
                    let cap = s.triangle([centre, a, b], Some(pose.rotation * n), rgb, alpha);
                    out.extend(cap.map(|c| Surface { depth: depth + CAP_BEHIND, ..c }));
                }
            }
        }
        Shape::Mesh { triangles } => {
            out.extend(triangles.iter().filter_map(|t| s.triangle(*t, None, rgb, alpha)));
        }
        Shape::Polyline { .. } => {}
    }
}

/// A polyline as a stroke of the view.
fn stroke(camera: &Camera, points: &[Point3<f64>], width: Width, rgb: [f64; 3], alpha: f64) -> Stroke {
    let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    let mut depths = Vec::new();
    for p in points {
        match camera.project(p) {
            Some((x, y, depth)) => {
                runs.last_mut().into_iter().for_each(|r| r.push((x, y)));
                depths.push(depth);
            }
            None => runs.push(Vec::new()),
        }
    }
    runs.retain(|r| !r.is_empty());
    let half_width = match width {
        Width::Pixels(w) => w / 2.0,
        Width::Radius(r) => {
            let mean = depths.iter().sum::<f64>() / depths.len().max(1) as f64;
            r * camera.pixels_per_metre(mean)
        }
    };
    Stroke { runs, half_width: half_width.clamp(MIN_RADIUS, MAX_STROKE_RADIUS), colour: rgb, alpha }
}

/// The signed area test of pixel centre `p` against edge u → v, with the rule that a centre on an edge belongs to
/// the triangle on one side only.
fn inside_edge(u: (f64, f64), v: (f64, f64), p: (f64, f64)) -> bool {
    let (dx, dy) = (v.0 - u.0, v.1 - u.1);
    let w = dx * (p.1 - u.1) - dy * (p.0 - u.0);
    w > 0.0 || (w == 0.0 && (dy < 0.0 || (dy == 0.0 && dx > 0.0)))
}

/// Paints one surface piece.
fn paint(canvas: &mut Canvas, s: &Surface, shading: &Shading) {
    match &s.piece {
        Piece::Triangle(t, rgb) => {
            let [a, mut b, mut c] = *t;
            let area = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
            if !(area.is_finite() && area != 0.0) {
                return;
            }
            if area < 0.0 {
                std::mem::swap(&mut b, &mut c);
            }
            let lo = (a.0.min(b.0).min(c.0), a.1.min(b.1).min(c.1));
            let hi = (a.0.max(b.0).max(c.0), a.1.max(b.1).max(c.1));
            let Some((xs, ys)) = canvas.span(lo, hi) else { return };
            for y in ys {
                for x in xs.clone() {
                    let p = (x as f64 + 0.5, y as f64 + 0.5);
                    if inside_edge(a, b, p) && inside_edge(b, c, p) && inside_edge(c, a, p) {
                        canvas.blend(x, y, *rgb, s.alpha);
                    }
                }
            }
        }
        Piece::Disc { centre, radius, metres, colour } => {
            if !(centre.0.is_finite() && centre.1.is_finite() && radius.is_finite()) {
                return;
            }
            let r = *radius;
            let Some((xs, ys)) = canvas.span((centre.0 - r, centre.1 - r), (centre.0 + r, centre.1 + r)) else {
                return;
            };
            for y in ys {
                for x in xs.clone() {
                    let (dx, dy) = ((x as f64 + 0.5 - centre.0) / r, (y as f64 + 0.5 - centre.1) / r);
                    let d2 = dx * dx + dy * dy;
                    if d2 < 1.0 {
                        // The ball's normal there, camera coordinates (pixel y is down), and its depth.
                        let n = Vector3::new(dx, -dy, (1.0 - d2).sqrt());
                        let shade = shading.brightness(&n) * shading.dim(s.depth - metres * n.z);
                        canvas.blend(x, y, colour.map(|v| v * shade), s.alpha);
                    }
                }
            }
        }
    }
}

/// The squared distance from `p` to the segment a–b.
fn distance2(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let (ex, ey) = (a.0 + t * dx - p.0, a.1 + t * dy - p.1);
    ex * ex + ey * ey
}

/// Paints a stroke: the pixels within its half width of any of its segments (or of a lone point), each once.
fn paint_stroke(canvas: &mut Canvas, s: &Stroke) {
    let hw = s.half_width;
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let all = s.runs.iter().flatten().filter(|p| finite(p));
    let lo = all.clone().fold((f64::INFINITY, f64::INFINITY), |m, p| (m.0.min(p.0), m.1.min(p.1)));
    let hi = all.fold((f64::NEG_INFINITY, f64::NEG_INFINITY), |m, p| (m.0.max(p.0), m.1.max(p.1)));
    if !hw.is_finite() || !lo.0.is_finite() {
        return;
    }
    let Some((xs, ys)) = canvas.span((lo.0 - hw, lo.1 - hw), (hi.0 + hw, hi.1 + hw)) else { return };
    let (x0, y0, w) = (xs.start, ys.start, xs.len());
    let mut covered = vec![false; w * ys.len()];
    for run in &s.runs {
        let segments: Vec<((f64, f64), (f64, f64))> =
            if run.len() == 1 { vec![(run[0], run[0])] } else { run.windows(2).map(|p| (p[0], p[1])).collect() };
        for (a, b) in segments.into_iter().filter(|(a, b)| finite(a) && finite(b)) {
            let lo = (a.0.min(b.0) - hw, a.1.min(b.1) - hw);
            let hi = (a.0.max(b.0) + hw, a.1.max(b.1) + hw);
            let Some((sx, sy)) = canvas.span(lo, hi) else { continue };
            for y in sy {
                for x in sx.clone() {
                    if distance2((x as f64 + 0.5, y as f64 + 0.5), a, b) <= hw * hw {
                        covered[(y - y0) * w + (x - x0)] = true;
                    }
                }
            }
        }
    }
    for (k, _) in covered.iter().enumerate().filter(|(_, c)| **c) {
        canvas.blend(x0 + k % w, y0 + k / w, s.colour, s.alpha);
    }
}

/// Draws `scene` as `camera` sees it over a canvas of the camera's size, on white: the surfaces far to near, then
/// the polylines in the scene's order. `bounds` are the scene's (the dimming spans their depths).
pub fn render(scene: &Scene, bounds: &Bounds, camera: &Camera) -> Canvas {
    let (w, h) = camera.size();
    let mut canvas = Canvas::new(w, h, [255, 255, 255]);
    let light = Vector3::from(LIGHT).normalize();
    let shading = Shading { camera, light, depths: camera.depth_range(bounds) };
    let mut surfaces = Vec::new();
    let mut strokes = Vec::new();
    for e in scene.entities() {
        for p in &e.primitives {
            let a = alpha(e, p);
            match &p.shape {
                Shape::Polyline { points, width } => {
                    strokes.push(stroke(camera, points, *width, [p.colour.r, p.colour.g, p.colour.b], a))
                }
                _ => pieces(&shading, p, a, &mut surfaces),
            }
        }
    }
    surfaces.sort_by(|a, b| b.depth.total_cmp(&a.depth));
    for s in &surfaces {
        paint(&mut canvas, s, &shading);
    }
    for s in &strokes {
        paint_stroke(&mut canvas, s);
    }
    canvas
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::view::toward_eye;
    use crate::scene::{self, color};
    use foxglove::messages::{SceneEntity, SceneUpdate};
    use nalgebra::Isometry3;
    use wholearm_core::world::ObstacleShape;

    /// The scene topics' indices (`Layer::TOPICS`).
    const OBSTACLES: usize = 0;
    const OBJECTS: usize = 1;
    const ARM: usize = 2;

    fn scene(entities: Vec<(usize, SceneEntity)>) -> Scene {
        let mut s = Scene::default();
        for (k, e) in entities {
            s.apply(k, &SceneUpdate { deletions: vec![], entities: vec![e] });
        }
        s
    }

    fn ball(id: &str, at: [f64; 3], radius: f64, c: [f64; 4]) -> SceneEntity {
        let pose = Isometry3::translation(at[0], at[1], at[2]);
        scene::shape_entity(id, &ObstacleShape::Sphere { radius }, &pose, color(c[0], c[1], c[2], c[3]), 0)
    }

    fn cuboid(id: &str, at: [f64; 3], half: [f64; 3], c: [f64; 4]) -> SceneEntity {
        let (pose, half_extents) = (Isometry3::translation(at[0], at[1], at[2]), Vector3::from(half));
        scene::shape_entity(id, &ObstacleShape::Box { half_extents }, &pose, color(c[0], c[1], c[2], c[3]), 0)
    }

    /// Pure red, however shaded (shading scales the channels).
    fn red(p: [u8; 3]) -> bool {
        p[0] > 0 && p[1] == 0 && p[2] == 0
    }

    /// The pixels of `canvas` that pass `test`.
    fn pixels(canvas: &Canvas, test: impl Fn([u8; 3]) -> bool) -> Vec<(u32, u32)> {
        let all = (0..canvas.height()).flat_map(|y| (0..canvas.width()).map(move |x| (x, y)));
        all.filter(|&(x, y)| test(canvas.pixel(x, y).unwrap())).collect()
    }

    /// A red ball shows in the top and side views at the pixel their projection puts its centre, in a disc of its
    /// projected radius there and nowhere else.
    #[test]
    fn a_sphere_appears_where_the_views_project_it() {
        let centre = [0.3, -0.1, 0.2];
        let s = scene(vec![
            (OBJECTS, ball("ball", centre, 0.02, [1.0, 0.0, 0.0, 1.0])),
            (OBJECTS, cuboid("far", [-0.2, 0.3, 0.6], [0.02; 3], [0.0, 0.8, 0.0, 1.0])),
        ]);
        let b = s.bounds();
        for camera in Camera::orthographic(&b, (400, 300)) {
            let c = render(&s, &b, &camera);
            let (x, y, depth) = camera.project(&Point3::from(centre)).unwrap();
            assert!(red(c.pixel(x as u32, y as u32).unwrap()), "centre at {x}, {y}");
            let r = 0.02 * camera.pixels_per_metre(depth);
            let reds = pixels(&c, red);
            for &(px, py) in &reds {
                let d = ((f64::from(px) + 0.5 - x).powi(2) + (f64::from(py) + 0.5 - y).powi(2)).sqrt();
                assert!(d <= r + 0.5, "a red pixel at {px}, {py}, {d} px from the centre (radius {r})");
            }
            let area = std::f64::consts::PI * r * r;
            assert!((reds.len() as f64 - area).abs() < 0.1 * area, "{} pixels for a disc of {area}", reds.len());
        }
    }

    /// A box covers, in the top view, the rectangle between its corners' projections, and in the side view its
    /// x–z rectangle.
    #[test]
    fn a_box_projects_to_its_extent() {
        let (at, half) = ([0.2, 0.1, 0.3], [0.1, 0.05, 0.02]);
        let s = scene(vec![
            (OBJECTS, cuboid("box", at, half, [1.0, 0.0, 0.0, 1.0])),
            (OBJECTS, ball("anchor", [-0.3, -0.2, 0.0], 0.01, [0.0, 0.0, 1.0, 1.0])),
        ]);
        let b = s.bounds();
        let low = Point3::new(at[0] - half[0], at[1] - half[1], at[2] - half[2]);
        let high = Point3::new(at[0] + half[0], at[1] + half[1], at[2] + half[2]);
        for camera in Camera::orthographic(&b, (500, 400)) {
            let c = render(&s, &b, &camera);
            let reds = pixels(&c, red);
            let (p, q) = (camera.project(&low).unwrap(), camera.project(&high).unwrap());
            let (x0, x1) = (p.0.min(q.0), p.0.max(q.0));
            let (y0, y1) = (p.1.min(q.1), p.1.max(q.1));
            let xs = reds.iter().map(|r| f64::from(r.0));
            let ys = reds.iter().map(|r| f64::from(r.1));
            let (lo_x, hi_x) = (xs.clone().fold(f64::INFINITY, f64::min), xs.fold(0.0, f64::max) + 1.0);
            let (lo_y, hi_y) = (ys.clone().fold(f64::INFINITY, f64::min), ys.fold(0.0, f64::max) + 1.0);
            for (got, want) in [(lo_x, x0), (hi_x, x1), (lo_y, y0), (hi_y, y1)] {
                assert!((got - want).abs() <= 1.0, "edge at {got}, projected at {want}");
            }
            let area = (x1 - x0) * (y1 - y0);
            assert!((reds.len() as f64 - area).abs() < 0.05 * area + 2.0 * (x1 - x0 + y1 - y0), "filled");
        }
    }

    /// In the perspective view the nearer of two overlapping balls is drawn over the farther, whichever comes first
    /// in the scene.
    #[test]
    fn the_perspective_view_draws_nearer_over_farther() {
        let far = Point3::new(0.2, 0.1, 0.3);
        let near = far + 0.3 * toward_eye();
        for (near_id, far_id) in [("a", "b"), ("b", "a")] {
            let s = scene(vec![
                (OBJECTS, ball(near_id, near.coords.into(), 0.05, [0.0, 1.0, 0.0, 1.0])),
                (OBJECTS, ball(far_id, far.coords.into(), 0.08, [1.0, 0.0, 0.0, 1.0])),
            ]);
            let b = s.bounds();
            let camera = Camera::perspective(&b, (400, 300));
            let c = render(&s, &b, &camera);
            let (x, y, _) = camera.project(&near).unwrap();
            let p = c.pixel(x as u32, y as u32).unwrap();
            assert!(p[1] > 0 && p[0] == 0, "the near ball ({near_id}) over the far: {p:?}");
            assert!(!pixels(&c, red).is_empty(), "the far ball shows around the near one");
        }
    }

    /// The arm's line (its true backbone, drawn over its body) goes through every projected backbone point, in
    /// the top and the perspective view; the model's line, later in the scene, over it.
    #[test]
    fn the_arm_line_goes_through_the_backbone_points() {
        let base = Isometry3::translation(0.0, 0.0, 0.2);
        let points: Vec<Vector3<f64>> =
            (0..9).map(|k| Vector3::new(0.05 * k as f64, 0.002 * (k * k) as f64, 0.01 * k as f64)).collect();
        let sections: Vec<u8> = (0..9).map(|k| (k / 3) as u8).collect();
        let s = scene(vec![(ARM, scene::body_entity(&base, &points, &sections, &[0.03, 0.025, 0.02], 0))]);
        let b = s.bounds();
        let [top, _] = Camera::orthographic(&b, (500, 400));
        for camera in [top, Camera::perspective(&b, (500, 400))] {
            let c = render(&s, &b, &camera);
            for p in &points {
                let (x, y, _) = camera.project(&(base * Point3::from(*p))).unwrap();
                assert_eq!(c.pixel(x as u32, y as u32), Some([26, 26, 26]), "the line at {x}, {y}");
            }
            // Away from the line, the body: a section's colour, shaded.
            let (x, y, _) = camera.project(&(base * Point3::from(points[4]))).unwrap();
            let beside = c.pixel(x as u32, (y + 6.0) as u32).unwrap();
            assert!(beside[0] > beside[1] && beside[1] > beside[2], "the orange body beside the line: {beside:?}");
        }
    }

    /// An obstacle is translucent: over an object behind it, a pixel mixes both, unlike the obstacle alone; an
    /// object is opaque.
    #[test]
    fn obstacles_are_translucent_and_objects_opaque() {
        let grey = [0.55, 0.6, 0.7, 0.6];
        let s = scene(vec![
            (OBSTACLES, cuboid("slab", [0.0, 0.0, 0.3], [0.2, 0.2, 0.01], grey)),
            (OBJECTS, ball("ball", [0.05, 0.0, 0.1], 0.03, [1.0, 0.0, 0.0, 1.0])),
        ]);
        let b = s.bounds();
        let [top, side] = Camera::orthographic(&b, (400, 300));
        let c = render(&s, &b, &top);
        let at = |p: [f64; 3]| {
            let (x, y, _) = top.project(&Point3::from(p)).unwrap();
            c.pixel(x as u32, y as u32).unwrap()
        };
        let (over, alone) = (at([0.05, 0.0, 0.3]), at([-0.1, 0.0, 0.3]));
        let redness = |p: [u8; 3]| i32::from(p[0]) - i32::from(p[1]);
        assert!(redness(over) > redness(alone) + 40, "the ball shows through: {over:?} against {alone:?}");
        assert!(over[1] > 0 && over[2] > 0, "the slab over it: {over:?}");
        assert!(alone.iter().all(|&v| v < 255), "the slab shows: {alone:?}");
        // From the side the ball is not behind the slab: all red.
        let c = render(&s, &b, &side);
        let (x, y, _) = side.project(&Point3::new(0.05, 0.0, 0.1)).unwrap();
        assert!(red(c.pixel(x as u32, y as u32).unwrap()));
    }

    /// Nothing to draw, nothing drawable (a NaN pose, a size of infinity, a point beyond `MAX_COORDINATE`), or a
    /// scene of no size: a white picture or the little there is, never a panic.
    #[test]
    fn degenerate_scenes_still_render() {
        let mut nan = ball("nan", [f64::NAN, 0.0, 0.0], 0.1, [1.0, 0.0, 0.0, 1.0]);
        nan.cubes.push(foxglove::messages::CubePrimitive {
            pose: None,
            size: Some(foxglove::messages::Vector3 { x: f64::INFINITY, y: 1.0, z: 1.0 }),
            color: None,
        });
        let far = ball("far", [1e300, 0.0, 0.0], 1.0, [1.0, 0.0, 0.0, 1.0]);
        let dot = ball("dot", [0.2, 0.2, 0.2], 0.0, [1.0, 0.0, 0.0, 1.0]);
        for s in [scene(vec![]), scene(vec![(OBJECTS, nan), (OBJECTS, far)]), scene(vec![(OBJECTS, dot)])] {
            let b = s.bounds();
            assert!(b.extent().iter().all(|e| *e >= 2.0 * Bounds::MIN_HALF - 1e-12 && e.is_finite()), "{b:?}");
            let [top, side] = Camera::orthographic(&b, (64, 48));
            for camera in [top, side, Camera::perspective(&b, (64, 48))] {
                let c = render(&s, &b, &camera);
                assert_eq!((c.width(), c.height()), (64, 48));
                let reds = pixels(&c, red).len();
                let drawable = s.entities().any(|e| !e.primitives.is_empty());
                assert!(if drawable { reds > 0 && reds < 10 } else { reds == 0 }, "{reds} red pixels");
            }
        }
        // A view of no pixels.
        let s = scene(vec![(OBJECTS, ball("b", [0.0; 3], 0.1, [1.0, 0.0, 0.0, 1.0]))]);
        let b = s.bounds();
        assert_eq!(render(&s, &b, &Camera::perspective(&b, (0, 0))).rgb().len(), 0);
    }
}
