//! The log writer: a thread that owns the MCAP file, fed through a bounded queue of [`TickRecord`]s.
//!
//! The run loop only copies a fixed-size record into the queue; the writer thread turns records into messages,
//! encodes them and writes them, so the control tick never waits on encoding, compression or the disk. With
//! [`Backpressure::Drop`] a full queue drops the record and counts it (a real-time loop must not wait); with
//! [`Backpressure::Wait`] the run loop waits for room (an offline run loses nothing). The count is in the file.
//! Dropping the [`Recorder`] — including while a panic unwinds — finishes the file (summary and index written).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

use foxglove::messages::log::Level;
use foxglove::messages::{FrameTransforms, Log, PoseInFrame, PosesInFrame, SceneUpdate};
use foxglove::{Channel, Context, McapCompression, McapWriteOptions, McapWriter};
use nalgebra::Isometry3;
use wholearm_core::control::telemetry::{self, Telemetry};
use wholearm_core::control::{FaultSet, Status};
use wholearm_core::kinematics::ChainState;
use wholearm_core::kinematics::backbone::{self, Capsule};
use wholearm_core::robot::Robot;
use wholearm_core::world::{GraspObject, Obstacle};
use wholearm_outcome::Summary;

use super::messages::{ActuatorLimits, CommandState, ControllerState, RunResult, topic};
use super::record::{TickRecord, TipTarget};
use super::scene::{self, WORLD, color, stamp};

/// Why a log could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file could not be created.
    #[error("{path}: cannot create the log: {source}")]
    Create {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{path}: writing the log failed: {message}")]
    Write {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
}

/// What to do when the queue to the writer is full.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backpressure {
    /// Drop the record and count it (for a real-time loop).
    Drop,
    /// Wait for room (for an offline run: nothing is lost).
    Wait,
}

/// What the log describes: the run's fixed context.
#[derive(Clone)]
pub struct LogSetup {
    /// The MCAP file to write (replaced if it exists).
    pub path: PathBuf,
    /// Scenario name.
    pub scenario: String,
    /// The robot.
    pub robot: Robot,
    /// Base pose in the world.
    pub base: Isometry3<f64>,
    /// Static obstacles, world frame.
    pub obstacles: Vec<Obstacle>,
    /// Graspable objects, world frame (initial poses).
    pub objects: Vec<GraspObject>,
    /// Control period, s.
    pub dt: f64,
    /// Indices of the obstacles that move (their poses come with every record).
    pub moving: Vec<usize>,
    /// 3-D scene messages (arm, objects, targets, frames) every this many ticks.
    pub scene_every: usize,
    /// Queue length, records.
    pub queue: usize,
    /// Full-queue policy.
    pub backpressure: Backpressure,
}

/// Sizes of a finished log.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LogStats {
    /// Ticks recorded.
    pub ticks: u64,
    /// Records dropped at a full queue.
    pub dropped: u64,
    /// File size, bytes.
    pub bytes: u64,
}

// The queue's slots hold records by value (no allocation per tick), so the large variant is the point.
#[allow(clippy::large_enum_variant)]
enum Event {
    Tick(TickRecord),
    Finish(Option<Box<Summary>>),
}

/// The run loop's end of the log.
pub struct Recorder {
    tx: Option<SyncSender<Event>>,
    dropped: Arc<AtomicU64>,
    backpressure: Backpressure,
    thread: Option<JoinHandle<Result<LogStats, LogError>>>,
    path: PathBuf,
}

impl Recorder {
    /// Creates the file and starts the writer thread.
    pub fn start(setup: LogSetup) -> Result<Recorder, LogError> {
        let path = setup.path.clone();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|source| LogError::Create { path: path.display().to_string(), source })?;
        }
        let file =
            File::create(&path).map_err(|source| LogError::Create { path: path.display().to_string(), source })?;
        let (tx, rx) = sync_channel(setup.queue.max(1));
        let dropped = Arc::new(AtomicU64::new(0));
        let counter = Arc::clone(&dropped);
        let backpressure = setup.backpressure;
        let thread = std::thread::Builder::new()
            .name("wholearm-log".into())
            .spawn(move || write(setup, file, rx, counter))
            .map_err(|source| LogError::Create { path: path.display().to_string(), source })?;
        Ok(Recorder { tx: Some(tx), dropped, backpressure, thread: Some(thread), path })
    }

    /// Queues one tick: a copy into a slot of the bounded queue, no allocation. Never blocks with
    /// [`Backpressure::Drop`].
    pub fn record(&self, r: &TickRecord) {
        let Some(tx) = &self.tx else { return };
        match self.backpressure {
            Backpressure::Drop => {
                if let Err(TrySendError::Full(_)) = tx.try_send(Event::Tick(*r)) {
                    self.dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            Backpressure::Wait => {
                let _ = tx.send(Event::Tick(*r));
            }
        }
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes the verdict, finishes the file and waits for the writer.
    pub fn finish(mut self, summary: Option<&Summary>) -> Result<LogStats, LogError> {
        self.close(summary.cloned().map(Box::new))
    }

    fn close(&mut self, summary: Option<Box<Summary>>) -> Result<LogStats, LogError> {
        if let Some(tx) = self.tx.take() {
            let _ = tx.send(Event::Finish(summary));
        }
        match self.thread.take() {
            Some(t) => t.join().unwrap_or_else(|_| {
                Err(LogError::Write {
                    path: self.path.display().to_string(),
                    message: "the writer thread panicked".into(),
                })
            }),
            None => Ok(LogStats::default()),
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.close(None);
    }
}

fn fail(path: &Path, e: impl std::fmt::Display) -> LogError {
    LogError::Write { path: path.display().to_string(), message: e.to_string() }
}

/// The writer thread: the fixed context, then each tick as it comes, then the verdict.
fn write(setup: LogSetup, file: File, rx: Receiver<Event>, dropped: Arc<AtomicU64>) -> Result<LogStats, LogError> {
    let path = setup.path.clone();
    let ctx = Context::new();
    let options = McapWriteOptions::new().compression(Some(McapCompression::Zstd)).chunk_size(Some(256 * 1024));
    let handle =
        McapWriter::with_options(options).context(&ctx).create(BufWriter::new(file)).map_err(|e| fail(&path, e))?;
    let mut w = Writer::new(&setup, Channels::open(&ctx));
    w.static_scene();
    let mut summary = None;
    while let Ok(event) = rx.recv() {
        let r = match event {
            Event::Tick(r) => r,
            Event::Finish(s) => {
                summary = s;
                break;
            }
        };
        w.tick(&r);
        // Flush about every second of run, so a killed process leaves most of its log readable.
        if w.ticks.is_multiple_of(w.per_second) {
            handle.flush().map_err(|e| fail(&path, e))?;
        }
    }
    let lost = dropped.load(Ordering::Relaxed);
    w.result(summary.as_deref(), lost);
    handle.close().map_err(|e| fail(&path, e))?;
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    Ok(LogStats { ticks: w.ticks, dropped: lost, bytes })
}

/// Every channel of a log (see the table in the crate's docs), opened once.
struct Channels {
    state: Channel<ControllerState>,
    command: Channel<CommandState>,
    limits: Channel<ActuatorLimits>,
    obstacles: Channel<SceneUpdate>,
    objects: Channel<SceneUpdate>,
    arm: Channel<SceneUpdate>,
    target_markers: Channel<SceneUpdate>,
    tf: Channel<FrameTransforms>,
    target_poses: Channel<PosesInFrame>,
    tip_path: Channel<PosesInFrame>,
    log: Channel<Log>,
    result: Channel<RunResult>,
}

impl Channels {
    fn open(ctx: &Arc<Context>) -> Channels {
        Channels {
            state: ctx.channel_builder(topic::STATE).build(),
            command: ctx.channel_builder(topic::COMMAND).build(),
            limits: ctx.channel_builder(topic::LIMITS).build(),
            obstacles: ctx.channel_builder(topic::OBSTACLES).build(),
            objects: ctx.channel_builder(topic::OBJECTS).build(),
            arm: ctx.channel_builder(topic::ARM).build(),
            target_markers: ctx.channel_builder(topic::TARGET_MARKERS).build(),
            tf: ctx.channel_builder(topic::TF).build(),
            target_poses: ctx.channel_builder(topic::TARGET_POSES).build(),
            tip_path: ctx.channel_builder(topic::TIP_PATH).build(),
            log: ctx.channel_builder(topic::LOG).build(),
            result: ctx.channel_builder(topic::RESULT).build(),
        }
    }
}

/// What the writer thread keeps between ticks.
struct Writer<'a> {
    setup: &'a LogSetup,
    ch: Channels,
    /// Wall-clock time of the run's start, ns: log times are this plus the simulated time.
    start_ns: u64,
    /// Ticks written.
    ticks: u64,
    /// Ticks in a second of run: a fault is logged again after this many ticks without it, and the file flushed.
    per_second: u64,
    /// Simulated time of the last tick, s.
    last_t: f64,
    last_phase: &'static str,
    last_status: Option<Status>,
    /// Ticks the last status has lasted.
    status_run: u64,
    /// Per fault: name, tick last seen, ticks seen.
    fault_seen: Vec<(&'static str, u64, u64)>,
    radii: Vec<f64>,
    /// The chain, evaluated only for the ticks the 3-D channels draw.
    chain: ChainState,
    capsules: Vec<Capsule>,
    tip_path: Vec<PoseInFrame>,
}

impl<'a> Writer<'a> {
    fn new(setup: &'a LogSetup, ch: Channels) -> Writer<'a> {
        let start_ns =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
        Writer {
            setup,
            ch,
            start_ns,
            ticks: 0,
            per_second: (1.0 / setup.dt).round().max(1.0) as u64,
            last_t: 0.0,
            last_phase: "",
            last_status: None,
            status_run: 0,
            fault_seen: Vec::new(),
            radii: setup.robot.body_radii(),
            chain: ChainState::new(&setup.robot.home_shapes()),
            capsules: Vec::new(),
            tip_path: Vec::new(),
        }
    }

    /// Log time of simulated time `t`, ns.
    fn at(&self, t: f64) -> u64 {
        self.start_ns + (t.max(0.0) * 1e9) as u64
    }

    /// One `/log` event.
    fn event(&self, ns: u64, level: Level, message: String) {
        let log = Log {
            timestamp: Some(stamp(ns)),
            level: level as i32,
            message,
            name: "wholearm".into(),
            file: String::new(),
            line: 0,
        };
        self.ch.log.log_with_time(&log, ns);
    }

    /// The fixed context, at time 0: limits, static obstacles, and what the run is.
    fn static_scene(&self) {
        let (setup, robot, ns) = (self.setup, &self.setup.robot, self.at(0.0));
        self.ch.limits.log_with_time(
            &ActuatorLimits {
                kind: robot.kind().name().into(),
                unit: robot.kind().unit().into(),
                min: robot.limits.travel.iter().map(|r| r.min).collect(),
                max: robot.limits.travel.iter().map(|r| r.max).collect(),
                max_rate: robot.limits.max_rate.clone(),
            },
            ns,
        );
        let entities = setup
            .obstacles
            .iter()
            .map(|o| scene::shape_entity(&o.name, &o.shape, &o.pose, color(0.55, 0.6, 0.7, 0.6), ns))
            .collect();
        self.ch.obstacles.log_with_time(&SceneUpdate { deletions: vec![], entities }, ns);
        self.event(
            ns,
            Level::Info,
            format!(
                "{}: robot {} ({} sections, {})",
                setup.scenario,
                robot.name,
                robot.section_count(),
                robot.kind().name()
            ),
        );
    }

    /// One tick: its state and command, its events, and (on sampled ticks) the 3-D frames.
    fn tick(&mut self, r: &TickRecord) {
        let ns = self.at(r.t);
        self.last_t = r.t;
        self.ch.state.log_with_time(&controller_state(r), ns);
        self.ch.command.log_with_time(&command_state(r), ns);
        self.status_events(r, ns);
        self.fault_events(r, ns);
        if self.ticks.is_multiple_of(self.setup.scene_every.max(1) as u64) {
            self.frames(r, ns);
        }
        self.ticks += 1;
    }

    /// Events: phase changes, and the first tick of every stretch of fallbacks or rejected input.
    fn status_events(&mut self, r: &TickRecord, ns: u64) {
        if r.phase != self.last_phase {
            self.event(ns, Level::Info, format!("t = {:.3} s: phase {}", r.t, r.phase));
            self.last_phase = r.phase;
        }
        if Some(r.status) != self.last_status {
            if let Some(prev) = self.last_status
                && self.status_run > 1
                && matches!(prev, Status::Fallback(_) | Status::InvalidInput(_))
            {
                let run = self.status_run;
                self.event(ns, Level::Warning, format!("t = {:.3} s: {} for {run} ticks", r.t, prev.name()));
            }
            match r.status {
                Status::Fallback(reason) => {
                    self.event(ns, Level::Warning, format!("t = {:.3} s: fallback used ({reason:?})", r.t))
                }
                Status::InvalidInput(fault) => {
                    self.event(ns, Level::Error, format!("t = {:.3} s: input rejected ({fault:?})", r.t))
                }
                _ => {}
            }
            self.last_status = Some(r.status);
            self.status_run = 0;
        }
        self.status_run += 1;
    }

    /// Fault events: when a fault is first reported, and again after a second without it.
    fn fault_events(&mut self, r: &TickRecord, ns: u64) {
        let d = &r.diagnostics;
        let faults = reported_faults(r);
        let monitor = FaultSet::ALL.into_iter().filter(|(f, _)| faults.contains(*f)).map(|(f, n)| (Some(f), n));
        let run_fault = r.object_slipped.then_some((None, wholearm_outcome::OBJECT_SLIPPED));
        for (fault, name) in monitor.chain(run_fault) {
            let slot = self.fault_seen.iter().position(|(n, _, _)| *n == name).unwrap_or_else(|| {
                self.fault_seen.push((name, u64::MAX, 0));
                self.fault_seen.len() - 1
            });
            let (_, last, _) = self.fault_seen[slot];
            if last == u64::MAX || self.ticks.saturating_sub(last) > self.per_second {
                let which = if fault == Some(FaultSet::ACTUATOR_STALLED) {
                    let held: Vec<String> =
                        (0..r.m).filter(|a| d.stalled & (1 << a) != 0).map(|a| a.to_string()).collect();
                    format!(" (actuators {} held)", held.join(", "))
                } else if fault == Some(FaultSet::LATE_TICK) {
                    format!(" (planning period {:.1} ms)", d.planning_period * 1e3)
                } else {
                    String::new()
                };
                self.event(ns, Level::Warning, format!("t = {:.3} s: fault {name}{which}", r.t));
            }
            let (_, last, count) = &mut self.fault_seen[slot];
            *last = self.ticks;
            *count += 1;
        }
    }

    /// The sampled 3-D channels: moving obstacles, arm, objects, targets, frames and the tip path.
    fn frames(&mut self, r: &TickRecord, ns: u64) {
        let setup = self.setup;
        self.chain.update(&r.shapes[..r.n]);
        if !setup.moving.is_empty() {
            let entities = setup
                .moving
                .iter()
                .zip(&r.moving[..r.moving_len])
                .map(|(&i, p)| {
                    let o = &setup.obstacles[i];
                    scene::shape_entity(&o.name, &o.shape, p, color(0.9, 0.45, 0.2, 0.7), ns)
                })
                .collect();
            self.ch.obstacles.log_with_time(&SceneUpdate { deletions: vec![], entities }, ns);
        }
        backbone::capsules(&self.chain, &self.radii, 4, &mut self.capsules);
        let arm = scene::arm_entity(&setup.base, &self.chain, &self.capsules, ns);
        self.ch.arm.log_with_time(&SceneUpdate { deletions: vec![], entities: vec![arm] }, ns);
        let objects = setup
            .objects
            .iter()
            .zip(&r.objects[..r.objects_len])
            .map(|(o, p)| scene::shape_entity(&o.body.name, &o.body.shape, p, color(0.2, 0.6, 0.9, 0.9), ns))
            .collect();
        self.ch.objects.log_with_time(&SceneUpdate { deletions: vec![], entities: objects }, ns);
        self.targets(r, ns);
        self.ch.tf.log_with_time(&FrameTransforms { transforms: scene::transforms(&setup.base, &self.chain, ns) }, ns);
        let tip = setup.base * wholearm_core::world::convert::to_isometry(self.chain.tip());
        self.tip_path.push(PoseInFrame {
            timestamp: Some(stamp(ns)),
            frame_id: WORLD.into(),
            pose: Some(scene::pose(&tip)),
        });
        if self.tip_path.len() % 10 == 1 {
            let poses = self.tip_path.iter().filter_map(|p| p.pose).collect();
            self.ch
                .tip_path
                .log_with_time(&PosesInFrame { timestamp: Some(stamp(ns)), frame_id: WORLD.into(), poses }, ns);
        }
    }

    /// Target markers (replacing the previous set) and target poses.
    fn targets(&self, r: &TickRecord, ns: u64) {
        let mut targets = Vec::new();
        let mut poses = Vec::new();
        match r.tip {
            TipTarget::Position(p) => {
                targets.push(scene::marker("tip target", &p, 0.012, color(0.1, 0.8, 0.2, 0.9), ns));
                poses.push(scene::pose(&Isometry3::translation(p.x, p.y, p.z)));
            }
            TipTarget::Pose(p) => {
                targets.push(scene::marker("tip target", &p.translation.vector, 0.012, color(0.1, 0.8, 0.2, 0.9), ns));
                poses.push(scene::pose(&p));
            }
            _ => {}
        }
        for (i, p) in r.points[..r.points_len].iter().enumerate() {
            targets.push(scene::marker(&format!("point target {i}"), p, 0.008, color(0.9, 0.8, 0.1, 0.8), ns));
            poses.push(scene::pose(&Isometry3::translation(p.x, p.y, p.z)));
        }
        // Markers persist until replaced; clear the previous set first.
        let clear = foxglove::messages::SceneEntityDeletion {
            timestamp: Some(stamp(ns)),
            r#type: foxglove::messages::scene_entity_deletion::Type::All as i32,
            id: String::new(),
        };
        self.ch.target_markers.log_with_time(&SceneUpdate { deletions: vec![clear], entities: targets }, ns);
        self.ch
            .target_poses
            .log_with_time(&PosesInFrame { timestamp: Some(stamp(ns)), frame_id: WORLD.into(), poses }, ns);
    }

    /// The end of the log: fault counts, dropped records, the verdict and the result, at the last tick's time.
    fn result(&self, summary: Option<&Summary>, lost: u64) {
        let ns = self.at(self.last_t);
        for (name, _, count) in &self.fault_seen {
            self.event(ns, Level::Warning, format!("fault {name} reported in {count} ticks"));
        }
        if lost > 0 {
            self.event(
                ns,
                Level::Warning,
                format!("{lost} tick records were dropped: the log writer's queue was full"),
            );
        }
        let (verdict, json) = match summary {
            Some(s) => (s.verdict.to_string(), serde_json::to_string(s).unwrap_or_default()),
            None => ("interrupted".to_string(), String::new()),
        };
        let level = if verdict == "pass" || verdict == "expected failure" { Level::Info } else { Level::Error };
        self.event(ns, level, format!("verdict: {verdict}"));
        let result = RunResult { scenario: self.setup.scenario.clone(), verdict, dropped: lost, summary_json: json };
        self.ch.result.log_with_time(&result, ns);
    }
}

/// The faults a record reports: a dropped tick's diagnostics are the last tick's, so its faults are not reported
/// again.
fn reported_faults(r: &TickRecord) -> FaultSet {
    if r.dropped { FaultSet::NONE } else { r.diagnostics.faults }
}

/// A `ControllerState` from the run's fields (`run`) and a [`Telemetry`] destructured whole, so that a field added
/// to the table does not compile until it is listed here: `same` fields are logged as they are, `scaled` ones under
/// their log name in their log unit, and `dropped` ones not from the table (a run's field reports them).
macro_rules! controller_state {
    (
        $telemetry:expr;
        same: $($same:ident),+;
        scaled: $($from:ident => $to:ident * $scale:expr),+;
        dropped: $($drop:ident),+;
        run: $($field:ident: $value:expr),+ $(,)?
    ) => {{
        let Telemetry { $($same,)+ $($from,)+ $($drop: _,)+ } = $telemetry;
        ControllerState { $($same,)+ $($to: $from * $scale,)+ $($field: $value,)+ }
    }};
}

/// A record's `/controller/state` message: the run's fields and the controller's telemetry
/// ([`telemetry`], destructured whole, so that a new field there does not compile until it is logged here).
fn controller_state(r: &TickRecord) -> ControllerState {
    let faults = reported_faults(r);
    let shapes = &r.shapes[..r.n];
    controller_state!(Telemetry::of(&r.diagnostics);
        same: position_error, orientation_error, point_error, curvature_error, sigma_min, damping, iterations,
            min_clearance, near_pairs, collision_rows, active_travel, active_rate, active_shape, active_collision,
            relaxed, deadline_exceeded, stalled, planning_period;
        scaled: solve_time => solve_time_us * telemetry::SOLVE_TIME.log_scale,
            tick_time => tick_time_us * telemetry::TICK_TIME.log_scale;
        // The log reports the faults of the record (`reported_faults`), not the table's.
        dropped: faults;
        run: t: r.t,
            phase: r.phase.into(),
            status: if r.dropped { "dropped".into() } else { r.status.name().into() },
            actuators: r.actuators[..r.m].to_vec(),
            rates: r.rates[..r.m].to_vec(),
            s: shapes.iter().map(|s| s.s).collect(),
            kappa: shapes.iter().map(|s| s.kappa()).collect(),
            phi: shapes.iter().map(|s| s.phi()).collect(),
            penetration: r.penetration,
            faults: faults.to_string(),
            fault_bits: faults.0,
            object_slipped: r.object_slipped,
            dropped: r.dropped,
    )
}

/// A record's `/controller/command` message.
fn command_state(r: &TickRecord) -> CommandState {
    let (tip_kind, tip_position, tip_orientation) = match r.tip {
        TipTarget::None => ("none", vec![], vec![]),
        TipTarget::Position(p) => ("position", vec![p.x, p.y, p.z], vec![]),
        TipTarget::Pose(p) => {
            let (v, q) = (p.translation.vector, p.rotation);
            ("pose", vec![v.x, v.y, v.z], vec![q.i, q.j, q.k, q.w])
        }
        TipTarget::Twist(l, a) => ("twist", vec![l.x, l.y, l.z], vec![a.x, a.y, a.z]),
    };
    let shapes = &r.shape_targets[..r.shapes_len];
    CommandState {
        t: r.t,
        tip: tip_kind.into(),
        tip_position,
        tip_orientation,
        points: r.points[..r.points_len].iter().flat_map(|p| [p.x, p.y, p.z]).collect(),
        shape_sections: shapes.iter().map(|s| s.0).collect(),
        shape_kappa: shapes.iter().map(|s| s.1).collect(),
        shape_phi: shapes.iter().map(|s| s.2).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{limits, result, state};
    use foxglove::Encode;
    use prost_reflect::{DescriptorPool, DynamicMessage, Kind as ProtoKind, MessageDescriptor, Value as ProtoValue};
    use wholearm_core::control::telemetry::{FIELDS, Kind};
    use wholearm_core::control::{Diagnostics, MAX_ACTUATORS};
    use wholearm_core::kinematics::Shape;
    use wholearm_core::robot::file::MAX_SECTIONS;

    use crate::record::{MAX_OBJECTS, MAX_POINTS, MAX_SHAPES};

    /// The message descriptor of a channel type, from the schema the log embeds.
    fn descriptor<T: Encode>() -> MessageDescriptor {
        let schema = T::get_schema().expect("a schema");
        let pool = DescriptorPool::decode(schema.data.as_ref()).expect("a file descriptor set");
        pool.get_message_by_name(&schema.name).expect("the schema's message")
    }

    /// Diagnostics with a different value in every published field.
    fn distinct() -> Diagnostics {
        wholearm_core::control::telemetry::distinct_diagnostics()
    }

    fn record(d: Diagnostics) -> TickRecord {
        TickRecord {
            t: 1.5,
            phase: "reach",
            status: Status::Ok,
            diagnostics: d,
            m: 0,
            actuators: [0.0; MAX_ACTUATORS],
            rates: [0.0; MAX_ACTUATORS],
            n: 0,
            shapes: [Shape::default(); MAX_SECTIONS],
            objects_len: 0,
            objects: [Isometry3::identity(); MAX_OBJECTS],
            tip: TipTarget::None,
            points_len: 0,
            points: [nalgebra::Vector3::zeros(); MAX_POINTS],
            shapes_len: 0,
            shape_targets: [(0, f64::NAN, f64::NAN); MAX_SHAPES],
            penetration: 0.0,
            moving_len: 0,
            moving: [Isometry3::identity(); MAX_OBJECTS],
            object_slipped: false,
            dropped: false,
        }
    }

    /// Every telemetry field is in the `ControllerState` schema under its log name with its type, and the
    /// names readers use for the other fields of the log's messages are in their schemas.
    #[test]
    fn the_state_schema_carries_every_telemetry_field() {
        let state_desc = descriptor::<ControllerState>();
        for f in FIELDS {
            let field = state_desc
                .get_field_by_name(f.log_name)
                .unwrap_or_else(|| panic!("telemetry field {} ({}) is not in ControllerState", f.name, f.log_name));
            let kind = match f.kind {
                Kind::F64 => ProtoKind::Double,
                Kind::U32 => ProtoKind::Uint32,
                Kind::Bool => ProtoKind::Bool,
            };
            assert_eq!(field.kind(), kind, "{}", f.log_name);
            assert!(!field.is_list(), "{}", f.log_name);
        }
        for name in [state::T, state::PHASE, state::STATUS, state::ACTUATORS, state::PENETRATION] {
            assert!(state_desc.get_field_by_name(name).is_some(), "{name}");
        }
        for name in [result::SCENARIO, result::VERDICT, result::DROPPED] {
            assert!(descriptor::<RunResult>().get_field_by_name(name).is_some(), "{name}");
        }
        for name in [limits::MIN, limits::MAX] {
            assert!(descriptor::<ActuatorLimits>().get_field_by_name(name).is_some(), "{name}");
        }
    }

    /// The state message carries each telemetry value (in the log's unit), read back through the embedded schema.
    #[test]
    fn the_state_message_carries_every_telemetry_value() {
        let d = distinct();
        let mut bytes = Vec::new();
        controller_state(&record(d)).encode(&mut bytes).unwrap();
        let message = DynamicMessage::decode(descriptor::<ControllerState>(), bytes.as_slice()).unwrap();
        for (f, v) in FIELDS.iter().zip(Telemetry::of(&d).values()) {
            let logged = match &*message.get_field_by_name(f.log_name).unwrap() {
                ProtoValue::F64(x) => *x,
                ProtoValue::U32(x) => f64::from(*x),
                ProtoValue::Bool(b) => f64::from(u8::from(*b)),
                other => panic!("{}: {other:?}", f.log_name),
            };
            assert_eq!(logged, v.as_f64() * f.log_scale, "{}", f.log_name);
            assert_ne!(v.as_f64(), 0.0, "{}: the test's diagnostics should set it", f.name);
        }
        // A dropped tick does not report its (repeated) faults again.
        let mut dropped = record(d);
        dropped.dropped = true;
        let s = controller_state(&dropped);
        assert_eq!((s.fault_bits, s.faults.as_str(), s.status.as_str()), (0, "none", "dropped"));
    }
}
