//! The scenario file's schema as serde reads it, before validation. Every shape-specific field is optional here
//! and checked against the shape kind when the scenario is validated (`Validator::shape` in `super`), so that a
//! misplaced field is an error that names it.

use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    pub name: String,
    pub description: Option<String>,
    pub robot: String,
    pub duration: f64,
    pub rate: f64,
    pub physics_rate: Option<f64>,
    pub expect: Option<String>,
    pub base: Option<RawPose>,
    pub start: RawStart,
    #[serde(default)]
    pub obstacles: Vec<RawShape>,
    #[serde(default)]
    pub objects: Vec<RawShape>,
    pub task: RawTask,
    pub criteria: Option<RawCriteria>,
    pub controller: Option<RawController>,
    pub faults: Option<RawFaults>,
    pub family: Option<RawFamily>,
    pub plant: Option<RawPlant>,
    pub sensors: Option<RawSensors>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSensors {
    pub tracker: Option<RawTracker>,
    pub shape: Option<RawShapeSensor>,
    pub depth: Option<RawDepth>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDepth {
    pub file: Option<String>,
    pub sample_spacing: Option<f64>,
    pub noise: Option<f64>,
    pub seed: Option<u64>,
    pub point_radius: Option<f64>,
    pub cell_size: Option<f64>,
    pub per_capsule: Option<usize>,
    pub row_spacing: Option<f64>,
    pub rate: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTracker {
    pub rate: f64,
    pub latency: Option<f64>,
    pub position_noise: Option<f64>,
    pub angle_noise: Option<f64>,
    pub dropout_rate: Option<f64>,
    pub dropout_duration: Option<f64>,
    pub seed: Option<u64>,
    #[serde(default)]
    pub outages: Vec<RawOutage>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawShapeSensor {
    pub rate: f64,
    pub latency: Option<f64>,
    pub points: usize,
    pub strain_noise: Option<f64>,
    pub strain_bias: Option<f64>,
    pub seed: Option<u64>,
    #[serde(default)]
    pub outages: Vec<RawOutage>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOutage {
    pub from: f64,
    pub until: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSensing {
    pub filter_time: Option<f64>,
    pub max_latency: Option<f64>,
    pub silent_after: Option<f64>,
    pub on_silent: Option<String>,
    pub disagreement: Option<f64>,
    pub margin: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPlant {
    pub kind: String,
    pub segments: Option<usize>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPose {
    pub position: Option<[f64; 3]>,
    pub rotation_deg: Option<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStart {
    pub shapes: Option<Vec<[f64; 3]>>,
    pub actuators: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawShape {
    pub name: String,
    pub shape: String,
    pub position: Option<[f64; 3]>,
    pub rotation_deg: Option<[f64; 3]>,
    pub radius: Option<f64>,
    pub half_extents: Option<[f64; 3]>,
    pub half_length: Option<f64>,
    pub points: Option<Vec<[f64; 3]>>,
    pub vertices: Option<Vec<[f64; 3]>>,
    pub triangles: Option<Vec<[u32; 3]>>,
    pub centreline: Option<Vec<[f64; 3]>>,
    pub block_half_extents: Option<[f64; 3]>,
    pub bend: Option<RawBend>,
    // Graspable objects only.
    pub mass: Option<f64>,
    pub friction: Option<f64>,
    // Obstacles only: the arm may touch it, up to this force (N), at this stiffness (N/m).
    pub max_contact_force: Option<f64>,
    pub contact_stiffness: Option<f64>,
}

/// A tunnel's passage given by its bend instead of a centreline.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBend {
    pub angle_deg: f64,
    pub radius: f64,
    pub direction_deg: Option<f64>,
    pub before: Option<f64>,
    pub after: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTask {
    pub kind: String,
    // reach
    pub position: Option<[f64; 3]>,
    pub rotation_deg: Option<[f64; 3]>,
    pub motion_amplitude: Option<[f64; 3]>,
    pub motion_period: Option<f64>,
    pub motion_from: Option<f64>,
    // explore
    pub tunnel: Option<String>,
    pub depth: Option<f64>,
    pub speed: Option<f64>,
    pub standoff: Option<f64>,
    // grasp
    pub object: Option<String>,
    pub sections: Option<usize>,
    /// Read as any value so that one of the wrong type is refused naming the field (`Validator::place`).
    pub place: Option<toml::Value>,
    pub squeeze: Option<f64>,
    pub lift: Option<f64>,
    pub hold: Option<f64>,
    pub ring_weight: Option<f64>,
    pub sag: Option<bool>,
    pub max_contact_force: Option<f64>,
    pub contact_stiffness: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCriteria {
    pub max_penetration: Option<f64>,
    pub position_tolerance: Option<f64>,
    pub tracking_tolerance: Option<f64>,
    pub orientation_tolerance_deg: Option<f64>,
    pub min_clearance: Option<f64>,
    pub depth_tolerance: Option<f64>,
    pub lift: Option<f64>,
    pub hold: Option<f64>,
    pub max_contact_force: Option<f64>,
    pub pushable: Option<Vec<String>>,
    pub min_true_clearance: Option<f64>,
    pub contact_force_tolerance: Option<f64>,
    pub place_tolerance: Option<f64>,
    pub max_push: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawController {
    pub safe_distance: Option<f64>,
    pub influence_distance: Option<f64>,
    pub capsules_per_section: Option<usize>,
    pub max_speed: Option<f64>,
    pub tip_gain: Option<f64>,
    pub ignore_obstacles: Option<bool>,
    pub sensing: Option<RawSensing>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFamily {
    pub count: usize,
    pub seed: u64,
    pub min_success: Option<f64>,
    pub vary: toml::Table,
    #[serde(default)]
    pub link: toml::Table,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFaults {
    pub seed: Option<u64>,
    pub noise: Option<f64>,
    #[serde(default)]
    pub stuck: Vec<RawStuck>,
    pub late_ticks: Option<RawLate>,
    pub dropped_ticks: Option<RawDropped>,
    #[serde(default)]
    pub moving_obstacles: Vec<RawMoving>,
    pub slip: Option<RawSlip>,
    #[serde(default)]
    pub expect_reported: Vec<String>,
    pub travel_tolerance: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStuck {
    pub actuator: usize,
    pub from: f64,
    pub until: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLate {
    pub probability: f64,
    pub delay: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDropped {
    pub probability: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMoving {
    pub obstacle: String,
    pub velocity: [f64; 3],
    pub from: f64,
    pub until: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSlip {
    pub object: String,
    pub at: f64,
    pub friction: f64,
}
