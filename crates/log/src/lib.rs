//! Logs of record (`wholearm-log`): every run written as an MCAP file that Foxglove opens, and read back for review.
//!
//! Channels (topic → schema; protobuf, schemas embedded):
//!
//! | topic | schema | rate |
//! | --- | --- | --- |
//! | `/controller/state` | `controllerstate.ControllerState` | every tick: actuators, rates, shapes, errors, QP status, iterations, times, clearance (NaN: nothing within the influence distance), rows, penetration |
//! | `/controller/command` | `commandstate.CommandState` | every tick: the tip, point and shape targets (world frame) |
//! | `/robot/limits` | `actuatorlimits.ActuatorLimits` | once: travel and rate limits |
//! | `/scene/obstacles` | `foxglove.SceneUpdate` | once |
//! | `/scene/objects`, `/scene/arm`, `/scene/targets` | `foxglove.SceneUpdate` | 3-D frames: objects' poses; the arm's true shape (entity `arm`: its polyline and a tube of capsules along it) and the controller's constant-curvature model (entity `model`: its backbone line), which differ where a compliant arm sags; with sensors, what they say (entity `sensed`: a line from the base through the last shape reading's points, a sphere at the last tip reading); target markers |
//! | `/tf` | `foxglove.FrameTransforms` | 3-D frames: world → base → each section's end (the model's), base → tip (the true tip; the camera frame); with sensors, base → `tip_sensed` (the last tip reading) and base → `tip_estimated` (the controller's estimate: the model's tip moved by the sensed offset) |
//! | `/targets`, `/tip_path` | `foxglove.PosesInFrame` | 3-D frames; `/tip_path` (every tenth frame) is the whole path so far in at most [`writer::TIP_PATH_POSES`] poses, sampled more coarsely as the run goes on |
//! | `/log` | `foxglove.Log` | phase changes, fallbacks, rejected input, dropped records, the verdict |
//! | `/run/result` | `runresult.RunResult` | once, last: verdict and the summary as JSON |
//! | `/physics/contact` | `contactforces.ContactForces` | every tick: the last physics step's contact forces (N) per arm segment, per obstacle, per object, the largest obstacle force and its obstacle, the objects' total, the largest segment force; the names in the first message |
//! | `/sensors/tip` | `sensortip.SensorTip` | each new tip-tracker reading once, at the tick the controller first got it (log time the tick's): its measurement time, its age at the tick, the pose (world frame), the controller's estimated model error then |
//! | `/sensors/shape` | `sensorshape.SensorShape` | each new shape reading once, likewise: time, age, the points (world frame) with their sections and fractions, the largest offset from the model |
//!
//! A channel with no message is not in the file: the `/sensors/*` channels (the [`messages::topic::SENSORS`]) and
//! the sensed entity and frames are in logs of runs with sensors only, and a log without sensors is as it was.
//!
//! The topics are the constants of [`messages::topic`]; the controller's telemetry in `/controller/state` is the
//! table `wholearm_core::control::telemetry` (its [`Field::log_name`](wholearm_core::control::telemetry::Field)s),
//! and the state's other fields are named in [`messages::state`]: writer, reader, review and tests use those names.
//!
//! The 3-D channels are drawn without Foxglove too: [`render`] turns them into pictures of the arm (a review's at
//! each phase and its animation of the run, a sweep's contact sheet of every run's final state).
//!
//! Why the official Foxglove SDK (`foxglove` crate, default features off, `derive` and `zstd` on): it provides the
//! well-known schemas exactly as Foxglove expects them (no hand-maintained copies to drift), embeds each
//! channel's schema in the file, derives schemas for wholearm's own structs, and writes through the same `mcap`
//! crate that [`read`] uses to read files back. Its WebSocket server serves the same channels live ([`live`]),
//! behind this crate's `live` feature (it pulls in tokio).

#![deny(missing_docs)]

pub mod live;
pub mod messages;
pub mod provenance;
pub mod read;
pub mod record;
pub mod render;
pub mod review;
pub mod scene;
pub mod writer;

pub use live::LiveSetup;
pub use record::TickRecord;
pub use writer::{Backpressure, LogError, LogSetup, LogStats, Recorder};
