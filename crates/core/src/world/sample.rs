//! What a depth sensor would return from the obstacles: points on their surfaces, about `spacing` apart, with
//! Gaussian noise, for scenarios whose controller sees the world as a point cloud while the physics check keeps
//! the true shapes.
//!
//! Each surface is triangulated (balls are sampled directly) and each triangle gets a number of uniform samples
//! proportional to its area (area / spacing², the fraction drawn), so the density is the same on every obstacle.
//! Seeded: the same obstacles, spacing, noise and seed give the same points.

use nalgebra::Vector3;
use parry3d_f64::shape::Capsule;

use super::convert::{from_glam, to_glam};
use super::obstacle::{Geometry, ObstacleEntry};
use crate::rng::SplitMix64;

/// Subdivisions of a cylinder's or capsule's round faces when triangulated for sampling.
const ROUND: u32 = 48;

/// Points on the surface of `entry` (base frame, where the entry is), `spacing` apart on average, each moved by
/// Gaussian noise of σ `noise` per axis. Appended to `out`.
pub fn surface_points(
    entry: &ObstacleEntry,
    spacing: f64,
    noise: f64,
    rng: &mut SplitMix64,
    out: &mut Vec<Vector3<f64>>,
) {
    let pose = entry.query_pose;
    let jitter = |rng: &mut SplitMix64| noise * Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian());
    let (vertices, triangles): (Vec<Vector3<f64>>, Vec<[u32; 3]>) = match &entry.geometry {
        Geometry::Ball { radius } => {
            let centre = from_glam(pose.translation);
            let n = draw_count(4.0 * std::f64::consts::PI * radius * radius / (spacing * spacing), rng);
            for _ in 0..n {
                let d = Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian());
                let d = d.try_normalize(1e-12).unwrap_or_else(Vector3::z);
                out.push(centre + *radius * d + jitter(rng));
            }
            return;
        }
        Geometry::Capsule { half_length, radius } => {
            glam_mesh(Capsule::new_z(*half_length, *radius).to_trimesh(ROUND, ROUND / 2))
        }
        Geometry::Cuboid(s) => glam_mesh(s.to_trimesh()),
        Geometry::Cylinder(s) => glam_mesh(s.to_trimesh(ROUND)),
        Geometry::Convex(s) => glam_mesh(s.to_trimesh()),
        Geometry::Mesh(m) => (m.vertices().iter().map(|v| from_glam(*v)).collect(), m.indices().to_vec()),
        Geometry::Tunnel(t) => {
            let m = super::mesh::tunnel(t);
            (m.vertices, m.triangles)
        }
    };
    let world = |v: &Vector3<f64>| from_glam(pose.transform_point(to_glam(v)));
    for [i, j, k] in triangles {
        let (a, b, c) = (world(&vertices[i as usize]), world(&vertices[j as usize]), world(&vertices[k as usize]));
        let area = 0.5 * (b - a).cross(&(c - a)).norm();
        for _ in 0..draw_count(area / (spacing * spacing), rng) {
            // Uniform in the triangle (the square-root warp of two uniforms).
            let (r1, r2) = (rng.unit().sqrt(), rng.unit());
            let p = a * (1.0 - r1) + b * (r1 * (1.0 - r2)) + c * (r1 * r2);
            out.push(p + jitter(rng));
        }
    }
}

fn glam_mesh((v, t): (Vec<parry3d_f64::math::Vector>, Vec<[u32; 3]>)) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
    (v.into_iter().map(from_glam).collect(), t)
}

/// ⌊expected⌋ samples, plus one with the probability of the fraction left.
fn draw_count(expected: f64, rng: &mut SplitMix64) -> usize {
    let whole = expected.floor();
    whole as usize + usize::from(rng.unit() < expected - whole)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::obstacle::at;
    use crate::world::{Obstacle, ObstacleSet, ObstacleShape};

    /// Points on a box, a ball, a cylinder and a capsule lie on their surfaces (no noise), at the density asked:
    /// area / spacing² of them within a few per cent.
    #[test]
    fn points_lie_on_the_surface_at_the_density_asked() {
        let shapes = [
            (ObstacleShape::Box { half_extents: Vector3::new(0.1, 0.2, 0.3) }, 8.0 * (0.02 + 0.03 + 0.06)),
            (ObstacleShape::Sphere { radius: 0.2 }, 4.0 * std::f64::consts::PI * 0.04),
            (ObstacleShape::Cylinder { radius: 0.1, half_length: 0.3 }, std::f64::consts::TAU * 0.1 * 0.7),
            (
                ObstacleShape::Capsule { radius: 0.1, half_length: 0.3 },
                std::f64::consts::TAU * 0.1 * 0.6 + 4.0 * std::f64::consts::PI * 0.01,
            ),
        ];
        let spacing = 0.01;
        for (shape, area) in shapes {
            let kind = shape.kind();
            let set =
                ObstacleSet::from_obstacles([Obstacle { name: "o".into(), shape, pose: at(1.0, 0.5, 0.2) }]).unwrap();
            let mut rng = SplitMix64::new(1, 0);
            let mut points = Vec::new();
            surface_points(&set.entries()[0], spacing, 0.0, &mut rng, &mut points);
            let expected = area / (spacing * spacing);
            assert!((points.len() as f64 / expected - 1.0).abs() < 0.05, "{kind}: {} of {expected}", points.len());
            let mut q = crate::world::ProximityQuery::new();
            for p in points.iter().step_by(37) {
                // A tiny capsule at the point: its distance to the shape is its radius below zero.
                let d = q.capsule(p, p, 0.0, &set.entries()[0], 1.0).map(|x| x.distance).unwrap();
                assert!(d.abs() < 2e-3, "{kind}: a point {d} m off the surface");
            }
        }
    }
}
