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
    /// Frames per second (`sensors.depth.rate`): each frame samples the obstacles and objects again where they
    /// are, with a new draw of the noise (`None`: the one frame for the whole run; a file is one frame).
    pub rate: Option<f64>,
    /// The sampling's spacing and noise, m (a sampled sensor's; zero for a file).
    pub sample_spacing: f64,
    /// σ of the noise per axis, m.
    pub noise: f64,
}

impl DepthCloud {
    /// The capacity of the controller's cloud: the first frame's points, and for a sensor that samples again
    /// (each frame draws its own count, about the same) a quarter more.
    pub fn capacity(&self) -> usize {
        let n = self.points.len();
        if self.rate.is_some() { n + n / 4 + 64 } else { n }
    }

    /// Frame `k` (k ≥ 1) of a sampled sensor: points on the surfaces of `world`'s entries where they are now
    /// (base frame), into `out` (cleared first), with frame `k`'s own noise.
    pub fn resample(&self, world: &ObstacleSet, k: usize, out: &mut Vec<Vector3<f64>>) {
        out.clear();
        let mut rng = SplitMix64::new(self.seed.unwrap_or(1), k);
        for e in world.entries() {
            sample::surface_points(e, self.sample_spacing, self.noise, &mut rng, out);
        }
    }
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
    let rate = match r.rate {
        None => None,
        Some(rate) if rate.is_finite() && (1.0..=100.0).contains(&rate) => Some(rate),
        Some(rate) => return Err(v.invalid("sensors.depth.rate", rate, "must be between 1 and 100 Hz")),
    };
    let (points, source, seed, sample_spacing, noise) = match &r.file {
        Some(file) => {
            if r.sample_spacing.is_some() || r.noise.is_some() || r.seed.is_some() || r.rate.is_some() {
                return Err(v.invalid(
                    "sensors.depth.file",
                    file,
                    "either a file (one frame) or sample_spacing/noise/seed/rate, not both",
                ));
            }
            let points = points_file::read_points(&dir.join(file))
                .map_err(|e| v.invalid("sensors.depth.file", file, e.to_string()))?;
            (points, file.clone(), None, 0.0, 0.0)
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
            (points, "sampled".to_string(), Some(seed), spacing, noise)
        }
    };
    if points.is_empty() {
        return Err(v.invalid("sensors.depth", &source, "gives no point"));
    }
    Ok(Some(DepthCloud { points, settings, source, seed, rate, sample_spacing, noise }))
}
