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

use foxglove::messages::{FrameTransforms, Log, PoseInFrame, PosesInFrame, SceneUpdate};
use foxglove::{Context, McapCompression, McapWriteOptions, McapWriter};
use nalgebra::Isometry3;
use wholearm_core::control::{FaultSet, Status};
use wholearm_core::kinematics::{ChainState, backbone};
use wholearm_core::robot::Robot;
use wholearm_core::world::{GraspObject, Obstacle};
use wholearm_outcome::Summary;

use super::messages::{ActuatorLimits, CommandState, ControllerState, RunResult};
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

fn level(l: foxglove::messages::log::Level) -> i32 {
    l as i32
}

/// The writer thread.
fn write(setup: LogSetup, file: File, rx: Receiver<Event>, dropped: Arc<AtomicU64>) -> Result<LogStats, LogError> {
    let path = setup.path.clone();
    let ctx = Context::new();
    let options = McapWriteOptions::new().compression(Some(McapCompression::Zstd)).chunk_size(Some(256 * 1024));
    let handle =
        McapWriter::with_options(options).context(&ctx).create(BufWriter::new(file)).map_err(|e| fail(&path, e))?;
    let state_ch = ctx.channel_builder("/controller/state").build::<ControllerState>();
    let command_ch = ctx.channel_builder("/controller/command").build::<CommandState>();
    let limits_ch = ctx.channel_builder("/robot/limits").build::<ActuatorLimits>();
    let obstacles_ch = ctx.channel_builder("/scene/obstacles").build::<SceneUpdate>();
    let objects_ch = ctx.channel_builder("/scene/objects").build::<SceneUpdate>();
    let arm_ch = ctx.channel_builder("/scene/arm").build::<SceneUpdate>();
    let targets_ch = ctx.channel_builder("/scene/targets").build::<SceneUpdate>();
    let tf_ch = ctx.channel_builder("/tf").build::<FrameTransforms>();
    let target_poses_ch = ctx.channel_builder("/targets").build::<PosesInFrame>();
    let path_ch = ctx.channel_builder("/tip_path").build::<PosesInFrame>();
    let log_ch = ctx.channel_builder("/log").build::<Log>();
    let result_ch = ctx.channel_builder("/run/result").build::<RunResult>();

    let start_ns =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
    let at = |t: f64| start_ns + (t.max(0.0) * 1e9) as u64;
    let log = |ns: u64, l: foxglove::messages::log::Level, message: String| {
        log_ch.log_with_time(
            &Log {
                timestamp: Some(stamp(ns)),
                level: level(l),
                message,
                name: "wholearm".into(),
                file: String::new(),
                line: 0,
            },
            ns,
        );
    };
    use foxglove::messages::log::Level;

    // Fixed context, at time 0.
    let robot = &setup.robot;
    limits_ch.log_with_time(
        &ActuatorLimits {
            kind: robot.kind().name().into(),
            unit: robot.kind().unit().into(),
            min: robot.limits.travel.iter().map(|r| r.min).collect(),
            max: robot.limits.travel.iter().map(|r| r.max).collect(),
            max_rate: robot.limits.max_rate.clone(),
        },
        at(0.0),
    );
    let entities = setup
        .obstacles
        .iter()
        .map(|o| scene::shape_entity(&o.name, &o.shape, &o.pose, color(0.55, 0.6, 0.7, 0.6), at(0.0)))
        .collect();
    obstacles_ch.log_with_time(&SceneUpdate { deletions: vec![], entities }, at(0.0));
    log(
        at(0.0),
        Level::Info,
        format!(
            "{}: robot {} ({} sections, {})",
            setup.scenario,
            robot.name,
            robot.section_count(),
            robot.kind().name()
        ),
    );

    let radii = robot.body_radii();
    let mut chain = ChainState::new(&robot.home_shapes());
    let mut capsules = Vec::new();
    let mut tip_path: Vec<PoseInFrame> = Vec::new();
    let (mut ticks, mut last_phase, mut last_status): (u64, &str, Option<Status>) = (0, "", None);
    let mut status_run = 0u64;
    // Per fault: name, tick last seen, ticks seen.
    let mut fault_seen: Vec<(&'static str, u64, u64)> = Vec::new();
    let mut last_t = 0.0;
    let mut summary = None;
    // Ticks in a second of run: a fault is logged again after this many ticks without it, and the file flushed.
    let per_second = (1.0 / setup.dt).round().max(1.0) as u64;
    while let Ok(event) = rx.recv() {
        let r = match event {
            Event::Tick(r) => r,
            Event::Finish(s) => {
                summary = s;
                break;
            }
        };
        let ns = at(r.t);
        last_t = r.t;
        let d = &r.diagnostics;
        // A dropped tick's diagnostics are the last tick's: its faults are not reported again.
        let faults = if r.dropped { FaultSet::NONE } else { d.faults };
        let shapes = &r.shapes[..r.n];
        state_ch.log_with_time(
            &ControllerState {
                t: r.t,
                phase: r.phase.into(),
                status: if r.dropped { "dropped".into() } else { r.status.name().into() },
                actuators: r.actuators[..r.m].to_vec(),
                rates: r.rates[..r.m].to_vec(),
                s: shapes.iter().map(|s| s.s).collect(),
                kappa: shapes.iter().map(|s| s.kappa()).collect(),
                phi: shapes.iter().map(|s| s.phi()).collect(),
                position_error: d.errors.position,
                orientation_error: d.errors.orientation,
                point_error: d.errors.point,
                curvature_error: d.errors.curvature,
                sigma_min: if d.sigma_min.is_finite() { d.sigma_min } else { 0.0 },
                damping: d.damping,
                iterations: d.iterations,
                solve_time_us: d.solve_time * 1e6,
                tick_time_us: d.tick_time * 1e6,
                min_clearance: if d.min_clearance.is_finite() { d.min_clearance } else { 0.0 },
                near_pairs: d.near_pairs,
                collision_rows: d.collision_rows,
                active_travel: d.active.travel,
                active_rate: d.active.rate,
                active_shape: d.active.shape,
                active_collision: d.active.collision,
                relaxed: d.relaxed,
                deadline_exceeded: d.deadline_exceeded,
                penetration: r.penetration,
                faults: faults.to_string(),
                fault_bits: faults.0,
                stalled: d.stalled,
                planning_period: d.planning_period,
                object_slipped: r.object_slipped,
                dropped: r.dropped,
            },
            ns,
        );
        let (tip_kind, tip_position, tip_orientation) = match r.tip {
            TipTarget::None => ("none", vec![], vec![]),
            TipTarget::Position(p) => ("position", vec![p.x, p.y, p.z], vec![]),
            TipTarget::Pose(p) => {
                let (v, q) = (p.translation.vector, p.rotation);
                ("pose", vec![v.x, v.y, v.z], vec![q.i, q.j, q.k, q.w])
            }
            TipTarget::Twist(l, a) => ("twist", vec![l.x, l.y, l.z], vec![a.x, a.y, a.z]),
        };
        command_ch.log_with_time(
            &CommandState {
                t: r.t,
                tip: tip_kind.into(),
                tip_position,
                tip_orientation,
                points: r.points[..r.points_len].iter().flat_map(|p| [p.x, p.y, p.z]).collect(),
                shape_sections: r.shape_targets[..r.shapes_len].iter().map(|s| s.0).collect(),
                shape_kappa: r.shape_targets[..r.shapes_len].iter().map(|s| s.1).collect(),
                shape_phi: r.shape_targets[..r.shapes_len].iter().map(|s| s.2).collect(),
            },
            ns,
        );
        // Events: phase changes, and the first tick of every stretch of fallbacks or rejected input.
        if r.phase != last_phase {
            log(ns, Level::Info, format!("t = {:.3} s: phase {}", r.t, r.phase));
            last_phase = r.phase;
        }
        if Some(r.status) != last_status {
            if let Some(prev) = last_status
                && status_run > 1
                && matches!(prev, Status::Fallback(_) | Status::InvalidInput(_))
            {
                log(ns, Level::Warning, format!("t = {:.3} s: {} for {status_run} ticks", r.t, prev.name()));
            }
            match r.status {
                Status::Fallback(reason) => {
                    log(ns, Level::Warning, format!("t = {:.3} s: fallback used ({reason:?})", r.t))
                }
                Status::InvalidInput(fault) => {
                    log(ns, Level::Error, format!("t = {:.3} s: input rejected ({fault:?})", r.t))
                }
                _ => {}
            }
            last_status = Some(r.status);
            status_run = 0;
        }
        status_run += 1;
        // Fault events: when a fault is first reported, and again after a second without it.
        let run_fault = r.object_slipped.then_some(wholearm_outcome::OBJECT_SLIPPED);
        for name in faults.names().chain(run_fault) {
            let slot = fault_seen.iter().position(|(n, _, _)| *n == name).unwrap_or_else(|| {
                fault_seen.push((name, u64::MAX, 0));
                fault_seen.len() - 1
            });
            let (_, last, count) = &mut fault_seen[slot];
            if *last == u64::MAX || ticks.saturating_sub(*last) > per_second {
                let which = if name == "actuator_stalled" {
                    let held: Vec<String> =
                        (0..r.m).filter(|a| d.stalled & (1 << a) != 0).map(|a| a.to_string()).collect();
                    format!(" (actuators {} held)", held.join(", "))
                } else if name == "late_tick" {
                    format!(" (planning period {:.1} ms)", d.planning_period * 1e3)
                } else {
                    String::new()
                };
                log(ns, Level::Warning, format!("t = {:.3} s: fault {name}{which}", r.t));
            }
            *last = ticks;
            *count += 1;
        }
        if ticks % setup.scene_every.max(1) as u64 == 0 {
            // The 3-D channels are sampled: the chain is evaluated only for the ticks they draw.
            chain.update(&r.shapes[..r.n]);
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
                obstacles_ch.log_with_time(&SceneUpdate { deletions: vec![], entities }, ns);
            }
            backbone::capsules(&chain, &radii, 4, &mut capsules);
            arm_ch.log_with_time(
                &SceneUpdate {
                    deletions: vec![],
                    entities: vec![scene::arm_entity(&setup.base, &chain, &capsules, ns)],
                },
                ns,
            );
            let objects = setup
                .objects
                .iter()
                .zip(&r.objects[..r.objects_len])
                .map(|(o, p)| scene::shape_entity(&o.body.name, &o.body.shape, p, color(0.2, 0.6, 0.9, 0.9), ns))
                .collect();
            objects_ch.log_with_time(&SceneUpdate { deletions: vec![], entities: objects }, ns);
            let mut targets = Vec::new();
            let mut poses = Vec::new();
            match r.tip {
                TipTarget::Position(p) => {
                    targets.push(scene::marker("tip target", &p, 0.012, color(0.1, 0.8, 0.2, 0.9), ns));
                    poses.push(scene::pose(&Isometry3::translation(p.x, p.y, p.z)));
                }
                TipTarget::Pose(p) => {
                    targets.push(scene::marker(
                        "tip target",
                        &p.translation.vector,
                        0.012,
                        color(0.1, 0.8, 0.2, 0.9),
                        ns,
                    ));
                    poses.push(scene::pose(&p));
                }
                _ => {}
            }
            for (i, p) in r.points[..r.points_len].iter().enumerate() {
                targets.push(scene::marker(&format!("point target {i}"), p, 0.008, color(0.9, 0.8, 0.1, 0.8), ns));
                poses.push(scene::pose(&Isometry3::translation(p.x, p.y, p.z)));
            }
            // Markers persist until replaced; clear the previous set first.
            targets_ch.log_with_time(
                &SceneUpdate {
                    deletions: vec![foxglove::messages::SceneEntityDeletion {
                        timestamp: Some(stamp(ns)),
                        r#type: foxglove::messages::scene_entity_deletion::Type::All as i32,
                        id: String::new(),
                    }],
                    entities: targets,
                },
                ns,
            );
            target_poses_ch
                .log_with_time(&PosesInFrame { timestamp: Some(stamp(ns)), frame_id: WORLD.into(), poses }, ns);
            tf_ch.log_with_time(&FrameTransforms { transforms: scene::transforms(&setup.base, &chain, ns) }, ns);
            let tip = setup.base * wholearm_core::world::convert::to_isometry(chain.tip());
            tip_path.push(PoseInFrame {
                timestamp: Some(stamp(ns)),
                frame_id: WORLD.into(),
                pose: Some(scene::pose(&tip)),
            });
            if tip_path.len() % 10 == 1 {
                let poses = tip_path.iter().filter_map(|p| p.pose).collect();
                path_ch.log_with_time(&PosesInFrame { timestamp: Some(stamp(ns)), frame_id: WORLD.into(), poses }, ns);
            }
        }
        ticks += 1;
        // Flush about every second of run, so a killed process leaves most of its log readable.
        if ticks % per_second == 0 {
            handle.flush().map_err(|e| fail(&path, e))?;
        }
    }
    let ns = at(last_t);
    for (name, _, count) in &fault_seen {
        log(ns, Level::Warning, format!("fault {name} reported in {count} ticks"));
    }
    let lost = dropped.load(Ordering::Relaxed);
    if lost > 0 {
        log(ns, Level::Warning, format!("{lost} tick records were dropped: the log writer's queue was full"));
    }
    let (verdict, json) = match &summary {
        Some(s) => (s.verdict.to_string(), serde_json::to_string(s).unwrap_or_default()),
        None => ("interrupted".to_string(), String::new()),
    };
    log(
        ns,
        if verdict == "pass" || verdict == "expected failure" { Level::Info } else { Level::Error },
        format!("verdict: {verdict}"),
    );
    result_ch
        .log_with_time(&RunResult { scenario: setup.scenario.clone(), verdict, dropped: lost, summary_json: json }, ns);
    handle.close().map_err(|e| fail(&path, e))?;
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    Ok(LogStats { ticks, dropped: lost, bytes })
}
