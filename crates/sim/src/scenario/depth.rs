//! A depth sensor's view of the world (`[sensors.depth]`): the controller is given the obstacles and objects as a
//! point cloud, not as shapes, while the physics scene and the true-clearance check keep the true shapes. The
//! points are either sampled on the scenario's own obstacles and objects (`sample_spacing`, `noise`, `seed`: what a
//! scan of them returns) or read from a point file (`file`, PLY or text, world frame; [`wholearm_core::world::points_file`]).

use std::path::Path;

use nalgebra::Vector3;
use wholearm_core::file::FileError;
use wholearm_core::rng::SplitMix64;
use wholearm_core::world::cloud::MAX_CLOUD_POINTS;
use wholearm_core::world::{CloudSettings, GraspObject, Obstacle, ObstacleSet, points_file, sample};

use super::Validator;
use super::raw::RawDepth;

/// The cloud the controller sees instead of the shapes.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthCloud {
    /// The points, world frame, m.
    pub points: Vec<Vector3<f64>>,
    /// How they become rows.
    pub settings: CloudSettings,
    /// Where they came from: `sampled` or the file's path as written.
    pub source: String,
    /// The sampling's seed (`sensors.depth.seed`), when sampled.
    pub seed: Option<u64>,
}

/// `[sensors.depth]` of a scenario whose obstacles and objects (world frame) are given.
pub(super) fn validate(
    v: &Validator,
    raw: Option<&RawDepth>,
    dir: &Path,
    obstacles: &[Obstacle],
    objects: &[GraspObject],
) -> Result<Option<DepthCloud>, FileError> {
    let Some(r) = raw else { return Ok(None) };
    let d = CloudSettings::default();
    let settings = CloudSettings {
        point_radius: r.point_radius.unwrap_or(d.point_radius),
        cell_size: r.cell_size.unwrap_or(d.cell_size),
        per_capsule: r.per_capsule.unwrap_or(d.per_capsule),
        spacing: r.row_spacing.unwrap_or(d.spacing),
    };
    settings.validate().map_err(|reason| {
        let field = reason.split(' ').next().unwrap_or_default();
        let field = if field == "spacing" { "row_spacing" } else { field };
        v.invalid(&format!("sensors.depth.{field}"), "", reason)
    })?;
    let (points, source, seed) = match &r.file {
        Some(file) => {
            if r.sample_spacing.is_some() || r.noise.is_some() || r.seed.is_some() {
                return Err(v.invalid(
                    "sensors.depth.file",
                    file,
                    "either a file or sample_spacing/noise/seed, not both",
                ));
            }
            let points = points_file::read_points(&dir.join(file))
                .map_err(|e| v.invalid("sensors.depth.file", file, e.to_string()))?;
            (points, file.clone(), None)
        }
        None => {
            let spacing = v.positive("sensors.depth.sample_spacing", r.sample_spacing.unwrap_or(0.01), 1.0)?;
            if spacing < 1e-3 {
                return Err(v.invalid("sensors.depth.sample_spacing", spacing, "must be at least 0.001 m"));
            }
            let noise = r.noise.unwrap_or(0.0);
            if !(noise.is_finite() && (0.0..=0.1).contains(&noise)) {
                return Err(v.invalid("sensors.depth.noise", noise, "must be between 0 and 0.1 m"));
            }
            let seed = r.seed.unwrap_or(1);
            let shapes =
                ObstacleSet::from_obstacles(obstacles.iter().cloned().chain(objects.iter().map(|o| o.body.clone())))
                    .map_err(|e| v.invalid("obstacles", "", e.to_string()))?;
            let mut rng = SplitMix64::new(seed, 0);
            let mut points = Vec::new();
            for e in shapes.entries() {
                sample::surface_points(e, spacing, noise, &mut rng, &mut points);
                if points.len() > MAX_CLOUD_POINTS {
                    return Err(v.invalid(
                        "sensors.depth.sample_spacing",
                        spacing,
                        format!("samples more than {MAX_CLOUD_POINTS} points"),
                    ));
                }
            }
            (points, "sampled".to_string(), Some(seed))
        }
    };
    if points.is_empty() {
        return Err(v.invalid("sensors.depth", &source, "gives no point"));
    }
    Ok(Some(DepthCloud { points, settings, source, seed }))
}
