//! wholearm's own log channels: plain structs whose protobuf schemas the Foxglove SDK derives and embeds in the
//! file, so that any MCAP reader can decode them (and Foxglove can plot every field by name); and the names every
//! writer and reader of a log uses: [`topic`] for the channels, [`state`] for the fields of [`ControllerState`]
//! that are not the controller's telemetry (those are named by `wholearm_core::control::telemetry`).

/// The log's topics, one constant each: the writer opens its channels with them, and readers look them up.
pub mod topic {
    /// Every tick: [`super::ControllerState`].
    pub const STATE: &str = "/controller/state";
    /// Every tick: [`super::CommandState`].
    pub const COMMAND: &str = "/controller/command";
    /// Once: [`super::ActuatorLimits`].
    pub const LIMITS: &str = "/robot/limits";
    /// Once (and moving obstacles on 3-D frames): `foxglove.SceneUpdate`.
    pub const OBSTACLES: &str = "/scene/obstacles";
    /// 3-D frames: graspable objects, `foxglove.SceneUpdate`.
    pub const OBJECTS: &str = "/scene/objects";
    /// 3-D frames: backbone and capsules, `foxglove.SceneUpdate`.
    pub const ARM: &str = "/scene/arm";
    /// 3-D frames: target markers, `foxglove.SceneUpdate`.
    pub const TARGET_MARKERS: &str = "/scene/targets";
    /// 3-D frames: `foxglove.FrameTransforms`.
    pub const TF: &str = "/tf";
    /// 3-D frames: target poses, `foxglove.PosesInFrame`.
    pub const TARGET_POSES: &str = "/targets";
    /// 3-D frames: the accumulated tip path, `foxglove.PosesInFrame`.
    pub const TIP_PATH: &str = "/tip_path";
    /// Events: `foxglove.Log`.
    pub const LOG: &str = "/log";
    /// Once, last: [`super::RunResult`].
    pub const RESULT: &str = "/run/result";
    /// Every tick: [`super::ContactForces`] (logs written before issue 12 do not have it).
    pub const CONTACT: &str = "/physics/contact";
    /// Each new reading of the tip tracker: [`super::SensorTip`]. Only in logs of runs with a tracker (a channel
    /// with no message is not in the file).
    pub const SENSOR_TIP: &str = "/sensors/tip";
    /// Each new reading of the shape sensor: [`super::SensorShape`]. Only in logs of runs with a shape sensor.
    pub const SENSOR_SHAPE: &str = "/sensors/shape";
    /// The channels only a run with sensors writes.
    pub const SENSORS: [&str; 2] = [SENSOR_TIP, SENSOR_SHAPE];
    /// Every topic, in the order the writer opens them (the [`SENSORS`] last: only runs with sensors have them).
    pub const ALL: [&str; 15] = [
        STATE,
        COMMAND,
        LIMITS,
        OBSTACLES,
        OBJECTS,
        ARM,
        TARGET_MARKERS,
        TF,
        TARGET_POSES,
        TIP_PATH,
        LOG,
        RESULT,
        CONTACT,
        SENSOR_TIP,
        SENSOR_SHAPE,
    ];
}

/// Names of the [`SensorTip`] and [`SensorShape`] fields that readers look up.
pub mod sensor {
    /// Simulated time of the tick the reading was first given to the controller, s.
    pub const T: &str = "t";
    /// When the reading was measured, s.
    pub const TIME: &str = "time";
    /// Its age at the tick, s.
    pub const AGE: &str = "age";
    /// The tracker's tip position (x, y, z), world frame, m.
    pub const POSITION: &str = "position";
    /// The sensed points, flattened (x, y, z) triples, world frame, m.
    pub const POINTS: &str = "points";
    /// The controller's estimate of the model's error at the tick, m.
    pub const MODEL_ERROR: &str = "model_error";
}

/// Names of the [`CommandState`] fields that readers look up.
pub mod command {
    /// "none", "pose", "position" or "twist".
    pub const TIP: &str = "tip";
    /// The tip target's position, world frame.
    pub const TIP_POSITION: &str = "tip_position";
}

/// Names of the [`RunResult`] fields that readers look up.
pub mod result {
    /// Scenario name.
    pub const SCENARIO: &str = "scenario";
    /// The verdict.
    pub const VERDICT: &str = "verdict";
    /// Records dropped.
    pub const DROPPED: &str = "dropped";
    /// The run's summary, as JSON.
    pub const SUMMARY_JSON: &str = "summary_json";
}

/// Names of the [`ContactForces`] fields that readers look up.
pub mod contact {
    /// Simulated time, s.
    pub const T: &str = "t";
    /// Per arm segment, N.
    pub const SEGMENTS: &str = "segments";
    /// Per obstacle, N.
    pub const OBSTACLES: &str = "obstacles";
    /// Per object, N.
    pub const OBJECTS: &str = "objects";
    /// The largest obstacle force, N.
    pub const MAX_OBSTACLE: &str = "max_obstacle";
    /// Its obstacle's name.
    pub const PUSHED: &str = "pushed";
    /// The objects' total, N.
    pub const OBJECT_TOTAL: &str = "object_total";
    /// The largest segment force, N.
    pub const MAX_SEGMENT: &str = "max_segment";
    /// The obstacles' names (first message).
    pub const OBSTACLE_NAMES: &str = "obstacle_names";
    /// The objects' names (first message).
    pub const OBJECT_NAMES: &str = "object_names";
}

/// Names of the [`ActuatorLimits`] fields that readers look up.
pub mod limits {
    /// Travel lower bounds.
    pub const MIN: &str = "min";
    /// Travel upper bounds.
    pub const MAX: &str = "max";
}

/// Names of the [`ControllerState`] fields that the run adds to the controller's telemetry (the telemetry's own
/// names are `wholearm_core::control::telemetry::FIELDS`, [`Field::log_name`](wholearm_core::control::telemetry::Field)).
pub mod state {
    /// Simulated time, s.
    pub const T: &str = "t";
    /// Task phase.
    pub const PHASE: &str = "phase";
    /// Controller status name.
    pub const STATUS: &str = "status";
    /// Measured actuator values.
    pub const ACTUATORS: &str = "actuators";
    /// Deepest static penetration, m.
    pub const PENETRATION: &str = "penetration";
}

/// One control tick: what the controller measured, commanded and reported.
#[derive(foxglove::Encode, Clone, Debug, Default, PartialEq)]
pub struct ControllerState {
    /// Simulated time, s.
    pub t: f64,
    /// Task phase.
    pub phase: String,
    /// Controller status (`ok`, `limits_active`, `fallback_…`, `invalid_input`), or `dropped` for a dropped tick.
    pub status: String,
    /// Measured actuator values (m or Pa), section-major.
    pub actuators: Vec<f64>,
    /// Commanded actuator rates (m/s or Pa/s).
    pub rates: Vec<f64>,
    /// Section arc lengths, m.
    pub s: Vec<f64>,
    /// Section curvatures, 1/m.
    pub kappa: Vec<f64>,
    /// Section bending directions, rad.
    pub phi: Vec<f64>,
    /// Tip position error, m.
    pub position_error: f64,
    /// Tip orientation error, rad.
    pub orientation_error: f64,
    /// Largest backbone-point target error, m.
    pub point_error: f64,
    /// Largest shape-target curvature error, 1/m.
    pub curvature_error: f64,
    /// Smallest singular value of the weighted tip Jacobian (0 without a tip task).
    pub sigma_min: f64,
    /// Damping λ².
    pub damping: f64,
    /// QP iterations.
    pub iterations: u32,
    /// QP stage time, µs.
    pub solve_time_us: f64,
    /// Whole tick time, µs.
    pub tick_time_us: f64,
    /// Smallest clearance to an obstacle within the influence distance, m; NaN if nothing is within it
    /// (`near_pairs` is 0: "none near", a gap in a plot, not a clearance of 0).
    pub min_clearance: f64,
    /// Capsule–obstacle pairs within the influence distance.
    pub near_pairs: u32,
    /// Collision rows in the QP.
    pub collision_rows: u32,
    /// Binding travel, rate, shape and collision constraints.
    pub active_travel: u32,
    /// See `active_travel`.
    pub active_rate: u32,
    /// See `active_travel`.
    pub active_shape: u32,
    /// See `active_travel`.
    pub active_collision: u32,
    /// Rows demanding a return were relaxed this tick.
    pub relaxed: bool,
    /// The tick took longer than its deadline.
    pub deadline_exceeded: bool,
    /// Deepest penetration of the arm into a static obstacle in the physics scene's last step, m.
    pub penetration: f64,
    /// Faults the controller's monitor reported, comma-separated names ("none" if none).
    pub faults: String,
    /// The same as bits (`WA_FAULT_*` of the C header).
    pub fault_bits: u32,
    /// Actuators held because they stalled, one bit per index.
    pub stalled: u32,
    /// Period the bounds were planned for, s.
    pub planning_period: f64,
    /// Distance of the sensed (estimated) tip from the model's tip, m (0 without a tip estimate).
    pub tip_model_error: f64,
    /// Angle of the estimated tip orientation from the model's, rad.
    pub tip_angle_error: f64,
    /// Largest offset of a sensed backbone point from the model, m.
    pub shape_model_error: f64,
    /// Age of the tip tracker's latest used reading, s; NaN if none was ever used (a gap in a plot).
    pub tip_sensor_age: f64,
    /// Age of the shape sensor's latest used reading, s; NaN if none was ever used.
    pub shape_sensor_age: f64,
    /// Margin added to the collision safe distance for the sensed estimate, m.
    pub sensing_margin: f64,
    /// The tasks held because a sensor is silent.
    pub sensing_hold: bool,
    /// Largest contact force the model predicts on an obstacle the arm may touch, N.
    pub contact_force: f64,
    /// The run saw the grasped object slip this tick.
    pub object_slipped: bool,
    /// The tick was dropped (an injected fault): the controller did not run, the last rates were held, and the
    /// status is `dropped` with no faults; the solver fields repeat the last tick's.
    pub dropped: bool,
}

/// The robot's actuator limits, logged once.
#[derive(foxglove::Encode, Clone, Debug, Default, PartialEq)]
pub struct ActuatorLimits {
    /// "lengths" or "pressures".
    pub kind: String,
    /// "m" or "Pa".
    pub unit: String,
    /// Travel lower bounds.
    pub min: Vec<f64>,
    /// Travel upper bounds.
    pub max: Vec<f64>,
    /// Rate limits (per second).
    pub max_rate: Vec<f64>,
}

/// The command of a tick, in the world frame.
#[derive(foxglove::Encode, Clone, Debug, Default, PartialEq)]
pub struct CommandState {
    /// Simulated time, s.
    pub t: f64,
    /// "none", "pose", "position" or "twist".
    pub tip: String,
    /// Tip target position (x, y, z), m, when there is one.
    pub tip_position: Vec<f64>,
    /// Tip target orientation (x, y, z, w), for pose targets.
    pub tip_orientation: Vec<f64>,
    /// Backbone-point targets, flattened (x, y, z) triples, m.
    pub points: Vec<f64>,
    /// Shape targets: section indices.
    pub shape_sections: Vec<u32>,
    /// Shape targets: curvatures, 1/m (NaN: free).
    pub shape_kappa: Vec<f64>,
    /// Shape targets: bending directions, rad.
    pub shape_phi: Vec<f64>,
}

/// The contact forces of a tick's last physics step, N: the magnitude of the total contact force (normal and
/// friction) between the arm and each arm segment, obstacle and object. Logged every tick, with the controller's
/// state: a contact can last a few physics steps only, and the review's figures are then taken on the samples the
/// run's summary and criteria are (one a tick). Fixed obstacles against the ideal kinematic arm report 0 N.
#[derive(foxglove::Encode, Clone, Debug, Default, PartialEq)]
pub struct ContactForces {
    /// Simulated time, s.
    pub t: f64,
    /// Per arm segment, base first (a scene with more than `record::MAX_SEGMENTS` segments: the largest of each
    /// run of neighbours).
    pub segments: Vec<f64>,
    /// Per obstacle, in the scenario's order (the first `record::MAX_FORCE_OBSTACLES`).
    pub obstacles: Vec<f64>,
    /// Per graspable object.
    pub objects: Vec<f64>,
    /// The largest force on any one obstacle (all of them), 0 if none is touched.
    pub max_obstacle: f64,
    /// The name of that obstacle ("" if none is touched).
    pub pushed: String,
    /// The total force on the objects: the squeeze.
    pub object_total: f64,
    /// The largest force on any one segment.
    pub max_segment: f64,
    /// The obstacles' names, in the order of `obstacles`: in the channel's first message only (empty after).
    pub obstacle_names: Vec<String>,
    /// The objects' names, in the order of `objects`: in the channel's first message only.
    pub object_names: Vec<String>,
}

/// A new reading of the tip tracker, logged once, at the tick the controller is first given it (its `time` newer
/// than the last logged); the log time is the tick's, the measurement time is `time`.
#[derive(foxglove::Encode, Clone, Debug, Default, PartialEq)]
pub struct SensorTip {
    /// Simulated time of the tick (its end, the log's clock), s.
    pub t: f64,
    /// When the pose was measured, s (the clock of the controller's input).
    pub time: f64,
    /// Its age at the tick, `t − time`, s.
    pub age: f64,
    /// The tip position the tracker measured (x, y, z), world frame, m.
    pub position: Vec<f64>,
    /// The tip orientation it measured (x, y, z, w), world frame.
    pub orientation: Vec<f64>,
    /// The controller's estimate of its model's tip error at the tick, |estimated − model tip|, m (the norm of
    /// `SensingReport::tip_offset`).
    pub model_error: f64,
}

/// A new reading of the shape sensor, logged once, as [`SensorTip`].
#[derive(foxglove::Encode, Clone, Debug, Default, PartialEq)]
pub struct SensorShape {
    /// Simulated time of the tick (its end, the log's clock), s.
    pub t: f64,
    /// When the points were measured, s (the clock of the controller's input).
    pub time: f64,
    /// Their age at the tick, `t − time`, s.
    pub age: f64,
    /// The sensed points, base to tip, flattened (x, y, z) triples, world frame, m.
    pub points: Vec<f64>,
    /// Each point's section.
    pub sections: Vec<u32>,
    /// Each point's fraction of its section's length.
    pub fractions: Vec<f64>,
    /// The controller's largest offset of a sensed point from its model at the tick, m
    /// (`SensingReport::shape_offset`).
    pub model_error: f64,
}

/// The run's verdict, logged last.
#[derive(foxglove::Encode, Clone, Debug, Default, PartialEq)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: String,
    /// "pass", "expected failure", "UNEXPECTED FAILURE", "UNEXPECTED PASS" or "interrupted".
    pub verdict: String,
    /// Messages the writer dropped because its queue was full.
    pub dropped: u64,
    /// The whole summary, as JSON.
    pub summary_json: String,
}
