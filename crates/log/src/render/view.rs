//! The cameras a picture is drawn with: each maps a world point to a pixel of its viewport and a depth (larger is
//! farther). Camera coordinates are right-handed: x to the right, y up, z toward the viewer; a pixel's y grows
//! downward. The orthographic views share one scale, equal on both axes, so that lengths compare across them.

use nalgebra::{Matrix3, Point3, Vector3};

use super::Bounds;

/// The margin around the scene's bounds in every view, as a fraction of its largest extent.
pub const MARGIN: f64 = 0.08;
/// The perspective view's direction from the scene's centre to the eye: its azimuth from +x toward +y and its
/// elevation, rad (in front of the arm, to its right, from above).
const AZIMUTH: f64 = -1.0;
const ELEVATION: f64 = 0.45;
/// Half the perspective view's field of view across the viewport's smaller side, rad.
const HALF_FIELD: f64 = 0.36;
/// The nearest depth the perspective view draws, m: a point nearer (or behind the eye) is not drawn.
pub const NEAR: f64 = 1e-3;

/// The perspective view's direction from the scene's centre toward its eye (world, unit).
pub fn toward_eye() -> Vector3<f64> {
    Vector3::new(ELEVATION.cos() * AZIMUTH.cos(), ELEVATION.cos() * AZIMUTH.sin(), ELEVATION.sin())
}

/// How a camera maps depth.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Lens {
    /// Parallel projection: `scale` pixels a metre at every depth.
    Orthographic { scale: f64 },
    /// Central projection from the camera's origin (the eye): `focal` pixels a metre at a depth of 1 m.
    Perspective { focal: f64 },
}

/// A camera over a viewport.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// World to camera coordinates: the rows are the camera's x (right), y (up) and z (toward the viewer) axes.
    axes: Matrix3<f64>,
    /// The world point at the viewport's centre (orthographic), or the eye (perspective).
    origin: Point3<f64>,
    lens: Lens,
    /// The viewport's width and height, pixels.
    size: (u32, u32),
}

/// The bounds widened by the margin on every side.
fn with_margin(b: &Bounds) -> Bounds {
    let pad = Vector3::repeat(MARGIN * b.extent().max());
    Bounds { min: b.min - pad, max: b.max + pad }
}

/// The rows of a camera's axes from its right and up directions (world).
fn axes(right: Vector3<f64>, up: Vector3<f64>) -> Matrix3<f64> {
    Matrix3::from_rows(&[right.transpose(), up.transpose(), right.cross(&up).transpose()])
}

impl Camera {
    /// The top (x–y, looking down −z) and side (x–z, looking along +y) views of `bounds` over viewports of `size`,
    /// each centred on the bounds, at the one scale that fits the bounds and their margin in both.
    pub fn orthographic(bounds: &Bounds, size: (u32, u32)) -> [Camera; 2] {
        let e = with_margin(bounds).extent();
        let (w, h) = (f64::from(size.0.max(1)), f64::from(size.1.max(1)));
        let scale = (w / e.x).min(h / e.y).min(h / e.z);
        let top = axes(Vector3::x(), Vector3::y());
        let side = axes(Vector3::x(), Vector3::z());
        [top, side].map(|axes| Camera { axes, origin: bounds.centre(), lens: Lens::Orthographic { scale }, size })
    }

    /// The oblique perspective view of `bounds` over a viewport of `size`: looking at their centre from outside
    /// the sphere around them and their margin, zoomed so that the corners of both just fit the viewport.
    pub fn perspective(bounds: &Bounds, size: (u32, u32)) -> Camera {
        let wide = with_margin(bounds);
        let radius = wide.extent().norm() / 2.0;
        let toward_eye = toward_eye();
        let right = Vector3::z().cross(&toward_eye).normalize();
        let up = toward_eye.cross(&right);
        let origin = bounds.centre() + radius / HALF_FIELD.sin() * toward_eye;
        let axes = axes(right, up);
        // The corners' largest offset from the centre of the viewport, as a fraction of its half size, at a focal
        // length of 1 pixel.
        let half = (f64::from(size.0.max(1)) / 2.0, f64::from(size.1.max(1)) / 2.0);
        let reach = wide.corners().iter().fold(0.0f64, |m, c| {
            let c = axes * (c - origin);
            let depth = (-c.z).max(NEAR);
            m.max((c.x / depth).abs() / half.0).max((c.y / depth).abs() / half.1)
        });
        let fits = half.0.min(half.1) / HALF_FIELD.tan();
        let focal = if reach > 0.0 && reach.is_finite() { 1.0 / reach } else { fits };
        Camera { axes, origin, lens: Lens::Perspective { focal }, size }
    }

    /// The viewport's width and height, pixels.
    pub fn size(&self) -> (u32, u32) {
        self.size
    }

    /// A world point's pixel coordinates (continuous: pixel (i, j) covers i..i+1, j..j+1) and depth, m; `None` for
    /// a point nearer than [`NEAR`] to a perspective eye or behind it.
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let c = self.axes * (p - self.origin);
        let (w, h) = (f64::from(self.size.0) / 2.0, f64::from(self.size.1) / 2.0);
        match self.lens {
            Lens::Orthographic { scale } => Some((w + scale * c.x, h - scale * c.y, -c.z)),
            Lens::Perspective { focal } => {
                let depth = -c.z;
                (depth >= NEAR).then(|| (w + focal * c.x / depth, h - focal * c.y / depth, depth))
            }
        }
    }

    /// Pixels a metre at `depth`.
    pub fn pixels_per_metre(&self, depth: f64) -> f64 {
        match self.lens {
            Lens::Orthographic { scale } => scale,
            Lens::Perspective { focal } => focal / depth.max(NEAR),
        }
    }

    /// A world direction in camera coordinates.
    pub fn direction(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.axes * v
    }

    /// The unit direction from world point `p` toward the viewer, in camera coordinates.
    pub fn toward_viewer(&self, p: &Point3<f64>) -> Vector3<f64> {
        match self.lens {
            Lens::Orthographic { .. } => Vector3::z(),
            Lens::Perspective { .. } => (self.axes * (self.origin - p)).try_normalize(1e-12).unwrap_or(Vector3::z()),
        }
    }

    /// The nearest and farthest depth of the corners of `b`.
    pub fn depth_range(&self, b: &Bounds) -> (f64, f64) {
        b.corners().iter().fold((f64::INFINITY, f64::NEG_INFINITY), |range, corner| {
            let depth = -(self.axes * (corner - self.origin)).z;
            (range.0.min(depth), range.1.max(depth))
        })
    }

    /// What the viewport spans, m, along the camera's right and up axes (for an orthographic view, whose axes are
    /// world axes: the ranges of its world coordinates); `None` for a perspective view.
    pub fn spans(&self) -> Option<[(f64, f64); 2]> {
        let Lens::Orthographic { scale } = self.lens else { return None };
        let centre = self.axes * self.origin.coords;
        let half = [f64::from(self.size.0), f64::from(self.size.1)].map(|p| p / 2.0 / scale);
        Some([(centre.x - half[0], centre.x + half[0]), (centre.y - half[1], centre.y + half[1])])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds(min: [f64; 3], max: [f64; 3]) -> Bounds {
        Bounds { min: Point3::from(min), max: Point3::from(max) }
    }

    /// The orthographic views put the bounds' centre at the viewport's centre, keep one scale on both axes and in
    /// both views (a metre along x is as many pixels as one along y or z), and fit the bounds with their margin.
    #[test]
    fn orthographic_views_fit_the_bounds_at_one_equal_scale() {
        let b = bounds([-0.2, -0.1, 0.0], [0.6, 0.3, 1.0]);
        let [top, side] = Camera::orthographic(&b, (400, 300));
        for cam in [top, side] {
            let (x, y, _) = cam.project(&b.centre()).unwrap();
            assert!((x - 200.0).abs() < 1e-9 && (y - 150.0).abs() < 1e-9, "{x} {y}");
        }
        let p = |x, y, z| Point3::new(x, y, z);
        let (x0, y0, _) = top.project(&p(0.0, 0.0, 0.5)).unwrap();
        let (x1, y1, _) = top.project(&p(0.1, 0.1, 0.5)).unwrap();
        assert!(((x1 - x0) - (y0 - y1)).abs() < 1e-9 && x1 > x0, "x right, y up, equal scale");
        let (sx0, sz0, _) = side.project(&p(0.0, 0.0, 0.0)).unwrap();
        let (sx1, sz1, _) = side.project(&p(0.1, 0.7, 0.1)).unwrap();
        assert!(((sx1 - sx0) - (x1 - x0)).abs() < 1e-9 && ((sz0 - sz1) - (x1 - x0)).abs() < 1e-9, "one scale");
        // z spans 1.16 m with the margin, the tallest extent: it fills the height.
        assert!(((x1 - x0) / 0.1 - 300.0 / 1.16).abs() < 1e-9);
        let [(xa, xb), (za, zb)] = side.spans().unwrap();
        assert!((xa + xb - 0.4).abs() < 1e-9 && (za - -0.08).abs() < 1e-9 && (zb - 1.08).abs() < 1e-9);
        assert!(top.project(&p(0.0, 0.0, 1.0)).unwrap().2 < top.project(&p(0.0, 0.0, 0.0)).unwrap().2, "z is near");
    }

    /// The perspective view looks at the bounds' centre, from outside them, and the bounds' corners all fall inside
    /// its viewport, nearer corners drawn larger.
    #[test]
    fn the_perspective_view_sees_the_whole_scene() {
        let b = bounds([-0.3, -0.3, 0.0], [0.3, 0.3, 0.9]);
        let cam = Camera::perspective(&b, (500, 400));
        let (x, y, depth) = cam.project(&b.centre()).unwrap();
        assert!((x - 250.0).abs() < 1e-9 && (y - 200.0).abs() < 1e-9 && depth > 0.0);
        let (near, far) = cam.depth_range(&b);
        assert!(near > NEAR && far > near);
        let (mut lo, mut hi) = ((f64::INFINITY, f64::INFINITY), (0.0f64, 0.0f64));
        for c in b.corners() {
            let (x, y, _) = cam.project(&c).unwrap();
            assert!((0.0..500.0).contains(&x) && (0.0..400.0).contains(&y), "corner {c:?} at {x}, {y}");
            (lo, hi) = ((lo.0.min(x), lo.1.min(y)), (hi.0.max(x), hi.1.max(y)));
        }
        // Zoomed to fit: the corners (with the margin) reach an edge of the viewport.
        assert!(lo.0 < 60.0 || lo.1 < 60.0 || hi.0 > 440.0 || hi.1 > 340.0, "{lo:?} {hi:?}");
        assert!(cam.pixels_per_metre(near) > cam.pixels_per_metre(far));
        assert!(cam.spans().is_none());
        let behind = cam.origin + (cam.origin - b.centre());
        assert_eq!(cam.project(&behind), None, "behind the eye");
    }
}
