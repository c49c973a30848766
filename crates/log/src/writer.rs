//! The log writer: a thread that owns the MCAP file, fed through a bounded queue of [`TickRecord`]s.
//!
//! The run loop only copies a fixed-size record into the queue; the writer thread turns records into messages,
//! encodes them and writes them, so the control tick never waits on encoding, compression or the disk. With
//! [`Backpressure::Drop`] a full queue drops the record and counts it (a real-time loop must not wait); with
//! [`Backpressure::Wait`] the run loop waits for room (an offline run loses nothing). The count is in the file.
//! Dropping the [`Recorder`] — including while a panic unwinds — finishes the file (summary and index written).
//!
//! What a killed process (SIGKILL: nothing runs after it) loses is what was queued but not yet written plus what
//! was written but not yet flushed. The writer flushes (closing the current MCAP chunk) at least every second of
//! run *and* every second of wall time, so the unflushed part is at most a second of run; the queued part is at most
//! [`LogSetup::queue`] records, so a queue sized in run time bounds it (offline runs, faster than real time, keep
//! their queue full: `wholearm-sim` sizes it to a quarter of a second of run). Measured: results/log-loss.md.
//!
//! The first I/O error of the file (a full disk, say) is the one reported, with its OS reason: the MCAP writer
//! answers every later write with "attempted another write after a write method failed", and the Foxglove sink
//! drops the errors of its logging calls, so the writer watches the file itself and stops at the first failure.

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use foxglove::messages::log::Level;
use foxglove::messages::{FrameTransforms, Log, Pose, PosesInFrame, SceneUpdate};
use foxglove::{Channel, Context, McapCompression, McapWriteOptions, McapWriter};
use nalgebra::{Isometry3, Translation3, Vector3};
use wholearm_core::control::telemetry::{self, Telemetry};
use wholearm_core::control::{FaultSet, Status};
use wholearm_core::kinematics::ChainState;
use wholearm_core::kinematics::backbone::{self, Capsule};
use wholearm_core::robot::Robot;
use wholearm_core::world::{GraspObject, Obstacle};
use wholearm_outcome::{Provenance, Summary};

use super::live::{Latch, LiveSetup};
use super::messages::{
    ActuatorLimits, CommandState, ContactForces, ControllerState, RunResult, SensorShape, SensorTip, topic,
};
use super::record::{MAX_FORCE_OBSTACLES, MAX_OBJECTS, TickRecord, TipTarget};
use super::scene::{self, WORLD, color, stamp};

/// Why a log could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file could not be created.
    #[error("{path}: cannot create the log: {error}")]
    Create {
        /// The file.
        path: String,
        /// The OS error (in the message, not a separate cause, so that it is said once).
        error: std::io::Error,
    },
    /// Writing the file failed: the first I/O error, with its OS reason (e.g. no space left on the device).
    #[error("{path}: writing the log failed: {error}")]
    Io {
        /// The file.
        path: String,
        /// The first OS error (in the message, not a separate cause, so that it is said once).
        error: std::io::Error,
    },
    /// The MCAP writer failed for another reason than an I/O error.
    #[error("{path}: writing the log failed: {message}")]
    Write {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
    /// The live view could not be served (the address is taken or not this machine's, or the library was built
    /// without the `live` feature).
    #[error("live view at {addr}: {message}")]
    Live {
        /// The address asked for.
        addr: String,
        /// Why not.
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
    /// The MCAP file to write (replaced if it exists); `None`: no file (a live view only).
    pub path: Option<PathBuf>,
    /// Serve the run live over the Foxglove WebSocket protocol ([`crate::live`]; needs the `live` feature).
    pub live: Option<LiveSetup>,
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
    /// Queue length, records. With [`Backpressure::Wait`] an offline run keeps it full, so this many records are
    /// what a killed process loses beyond the last flush: size it in run time (see the module's docs).
    pub queue: usize,
    /// Full-queue policy.
    pub backpressure: Backpressure,
    /// What produced the run, written first ([`crate::provenance`]); `None` for a log of a loop that is not a
    /// scenario run (the real-time plug-in's, a test's).
    pub provenance: Option<Provenance>,
}

impl LogSetup {
    /// The log of a loop that is not a scenario run (a user's real-time loop, say): `robot` at the world's origin
    /// ticking every `dt` s, no file and no live view yet (set [`LogSetup::path`], [`LogSetup::live`]), an empty
    /// scene, 3-D frames at about 50 Hz, a queue of a quarter of a second, and full-queue records dropped and
    /// counted ([`Backpressure::Drop`]: the loop never waits).
    pub fn new(robot: Robot, dt: f64) -> LogSetup {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.01 };
        let rate = 1.0 / dt;
        LogSetup {
            path: None,
            live: None,
            scenario: robot.name.clone(),
            robot,
            base: Isometry3::identity(),
            obstacles: Vec::new(),
            objects: Vec::new(),
            dt,
            moving: Vec::new(),
            scene_every: (rate / 50.0).round().max(1.0) as usize,
            queue: (rate / 4.0).ceil().max(16.0) as usize,
            backpressure: Backpressure::Drop,
            provenance: None,
        }
    }

    /// What the log is called in errors: its file, or the live view's address.
    fn name(&self) -> String {
        match (&self.path, &self.live) {
            (Some(p), _) => p.display().to_string(),
            (None, Some(l)) => format!("live view at {}", l.addr),
            (None, None) => "(a log with neither file nor live view)".into(),
        }
    }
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
    path: Option<PathBuf>,
    name: String,
    #[cfg(feature = "live")]
    live: Option<crate::live::Server>,
    /// The context, held until the live view has stopped: the server and its viewers hold it weakly, and its drop
    /// unadvertises every channel to them.
    ctx: Option<Arc<Context>>,
}

impl Recorder {
    /// Creates the file, starts the live view if asked, and starts the writer thread.
    pub fn start(setup: LogSetup) -> Result<Recorder, LogError> {
        let (path, name) = (setup.path.clone(), setup.name());
        let ctx = Context::new();
        // Every channel before the live view starts: a viewer is then told of all of them in one advertisement,
        // never of each in a message of its own (which a small backlog would not hold).
        let channels = Channels::open(&ctx);
        let latch = Arc::new(Latch::default());
        #[cfg(feature = "live")]
        let live = match &setup.live {
            Some(l) => Some(crate::live::Server::start(&ctx, l, Arc::clone(&latch))?),
            None => None,
        };
        #[cfg(not(feature = "live"))]
        if let Some(l) = &setup.live {
            return Err(LogError::Live {
                addr: l.addr.to_string(),
                message: "this build of wholearm has no live view (build it with the `live` feature)".into(),
            });
        }
        // The file after the server, so that an address that cannot be served leaves an earlier log as it was;
        // if what follows fails, the server is stopped (a server never stopped would hold its port).
        let started = (|| {
            let file = match &path {
                Some(path) => Some(create(path)?),
                None => None,
            };
            let (tx, rx) = sync_channel(setup.queue.max(1));
            let dropped = Arc::new(AtomicU64::new(0));
            let counter = Arc::clone(&dropped);
            let backpressure = setup.backpressure;
            let sinks = Sinks { ctx: Arc::clone(&ctx), channels, file, latch };
            let thread = std::thread::Builder::new()
                .name("wholearm-log".into())
                .spawn(move || write(setup, sinks, rx, counter))
                .map_err(|error| LogError::Create { path: name.clone(), error })?;
            Ok((tx, dropped, backpressure, thread))
        })();
        let (tx, dropped, backpressure, thread) = match started {
            Ok(started) => started,
            Err(e) => {
                #[cfg(feature = "live")]
                if let Some(live) = live {
                    live.stop();
                }
                return Err(e);
            }
        };
        Ok(Recorder {
            tx: Some(tx),
            dropped,
            backpressure,
            thread: Some(thread),
            path,
            name,
            #[cfg(feature = "live")]
            live,
            ctx: Some(ctx),
        })
    }

    /// The live view's address (the port taken, for port 0), if the log has one.
    pub fn live_addr(&self) -> Option<std::net::SocketAddr> {
        #[cfg(feature = "live")]
        return self.live.as_ref().map(|l| l.addr());
        #[cfg(not(feature = "live"))]
        None
    }

    /// Viewers of the live view connected now (0 without one).
    pub fn viewers(&self) -> usize {
        #[cfg(feature = "live")]
        return self.live.as_ref().map_or(0, |l| l.connected());
        #[cfg(not(feature = "live"))]
        0
    }

    /// Waits until a viewer of the live view has subscribed to the per-tick state (`/controller/state`), at most
    /// `timeout`; whether one has (at once `false` without a live view). For an offline run, which may otherwise
    /// be over before anyone connects.
    pub fn wait_for_viewer(&self, timeout: Duration) -> bool {
        #[cfg(feature = "live")]
        return self.live.as_ref().is_some_and(|l| l.wait_for_viewer(timeout));
        #[cfg(not(feature = "live"))]
        {
            let _ = timeout;
            false
        }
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

    /// The file being written, if any.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// Writes the verdict, finishes the file and waits for the writer.
    pub fn finish(mut self, summary: Option<&Summary>) -> Result<LogStats, LogError> {
        self.close(summary.cloned().map(Box::new))
    }

    fn close(&mut self, summary: Option<Box<Summary>>) -> Result<LogStats, LogError> {
        if let Some(tx) = self.tx.take() {
            let _ = tx.send(Event::Finish(summary));
        }
        let stats = match self.thread.take() {
            Some(t) => t.join().unwrap_or_else(|_| {
                Err(LogError::Write { path: self.name.clone(), message: "the writer thread panicked".into() })
            }),
            None => Ok(LogStats::default()),
        };
        // After the writer's last message (the verdict), so that viewers can still get it during the linger.
        #[cfg(feature = "live")]
        if let Some(live) = self.live.take() {
            live.stop();
        }
        self.ctx.take();
        stats
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.close(None);
    }
}

/// Creates the log file (and its directory).
fn create(path: &Path) -> Result<File, LogError> {
    let error = |error| LogError::Create { path: path.display().to_string(), error };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(error)?;
    }
    File::create(path).map_err(error)
}

/// Where the writer's messages go: a context whose sinks are the file (if any) and the live view's viewers (if
/// any), and the latch of messages written once.
struct Sinks {
    ctx: Arc<Context>,
    channels: Channels,
    file: Option<File>,
    latch: Arc<Latch>,
}

/// The writer flushes at least this often, in run time and in wall time.
const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// How long the writer sleeps when it finds its queue empty.
///
/// The writer drains the queue, then sleeps, rather than blocking on it: a writer blocked on an empty queue is
/// woken by every record, a futex wake-up and a context switch per tick that the *sender* (the control loop) pays,
/// and on one core the two threads then alternate at every tick. Sleeping, it drains the records of 2 ms in one
/// go and a sender finds nobody to wake. Measured: results/scene-speed.md, *The writer's wake-ups*. The queue
/// holds a quarter of a second of run, so at the offline runs' 20–50× real time it does not fill in 2 ms.
const IDLE_SLEEP: Duration = Duration::from_millis(2);

/// The next event, or `None` after sleeping [`IDLE_SLEEP`] (at most `wait`) on an empty queue; `Err` once every
/// sender is gone.
fn next_event(rx: &Receiver<Event>, wait: Duration) -> Result<Option<Event>, TryRecvError> {
    match rx.try_recv() {
        Ok(event) => Ok(Some(event)),
        Err(TryRecvError::Empty) => {
            std::thread::sleep(IDLE_SLEEP.min(wait));
            Ok(None)
        }
        Err(e) => Err(e),
    }
}

/// The file under the MCAP writer, keeping its first I/O error (see the module's docs).
struct Watched {
    file: File,
    first: Arc<Mutex<Option<std::io::Error>>>,
}

impl Watched {
    /// Keeps the first error and hands the MCAP writer a copy of it.
    fn keep(&self, e: std::io::Error) -> std::io::Error {
        let copy = match e.raw_os_error() {
            Some(code) => std::io::Error::from_raw_os_error(code),
            None => std::io::Error::new(e.kind(), e.to_string()),
        };
        if e.kind() != std::io::ErrorKind::Interrupted
            && let Ok(mut first) = self.first.lock()
            && first.is_none()
        {
            *first = Some(e);
        }
        copy
    }
}

impl Write for Watched {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file.write(buf).map_err(|e| self.keep(e))
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush().map_err(|e| self.keep(e))
    }
}

impl Seek for Watched {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.file.seek(pos).map_err(|e| self.keep(e))
    }
}

/// Zstandard level of the log's chunks: 1, its fastest standard level. The MCAP writer's default (zstd's 3) cost
/// ~8 % of a tunnel run's wall time on one core for 3 % smaller files (results/log-overhead.md). Compression runs on
/// the writer thread itself (`compression_threads(0)`): the MCAP writer's default starts a zstd worker per physical
/// CPU for every log, so a sweep running one run per core had every run's log competing for all the cores.
const ZSTD_LEVEL: u32 = 1;

/// The writer thread: the fixed context, then each tick as it comes, then the verdict. It stops at the first I/O
/// error and reports that one.
fn write(setup: LogSetup, sinks: Sinks, rx: Receiver<Event>, dropped: Arc<AtomicU64>) -> Result<LogStats, LogError> {
    let name = setup.name();
    let first = Arc::new(Mutex::new(None));
    let io_error = || first.lock().ok().and_then(|mut e| e.take());
    // An error of the MCAP writer is reported as the file's first I/O error if there was one.
    let fail = |e: &dyn std::fmt::Display| match io_error() {
        Some(error) => LogError::Io { path: name.clone(), error },
        None => LogError::Write { path: name.clone(), message: e.to_string() },
    };
    let Sinks { ctx, channels, file, latch } = sinks;
    let options = McapWriteOptions::new()
        .compression(Some(McapCompression::Zstd))
        .compression_level(ZSTD_LEVEL)
        .compression_threads(0)
        .chunk_size(Some(256 * 1024));
    let handle = match file {
        Some(file) => {
            let watched = Watched { file, first: Arc::clone(&first) };
            let writer = McapWriter::with_options(options).context(&ctx).create(BufWriter::new(watched));
            Some(writer.map_err(|e| fail(&e))?)
        }
        None => None,
    };
    let mut w = Writer::new(&setup, channels, latch);
    if let (Some(p), Some(handle)) = (&setup.provenance, &handle) {
        crate::provenance::write(handle, p, w.at(0.0)).map_err(|e| fail(&e))?;
    }
    w.static_scene();
    let mut summary = None;
    let (mut last_flush, mut unflushed) = (Instant::now(), false);
    while let Ok(event) = next_event(&rx, FLUSH_EVERY.saturating_sub(last_flush.elapsed())) {
        match event {
            Some(Event::Tick(r)) => {
                w.tick(&r);
                unflushed = true;
            }
            Some(Event::Finish(s)) => {
                summary = s;
                break;
            }
            None => {}
        }
        // Flush every second of run and every second of wall time, so a killed process leaves all but the last
        // second of its log readable (and the queue: see the module's docs).
        let wall_due = last_flush.elapsed() >= FLUSH_EVERY;
        if unflushed && (w.ticks.is_multiple_of(w.per_second) || wall_due) {
            if let Some(handle) = &handle {
                handle.flush().map_err(|e| fail(&e))?;
            }
            (last_flush, unflushed) = (Instant::now(), false);
        } else if wall_due {
            last_flush = Instant::now();
        }
        // The Foxglove sink drops the errors of logging calls: stop at the file's first one.
        if let Some(error) = io_error() {
            return Err(LogError::Io { path: name, error });
        }
    }
    let lost = dropped.load(Ordering::Relaxed);
    w.result(summary.as_deref(), lost);
    if let Some(handle) = handle {
        handle.close().map_err(|e| fail(&e))?;
    }
    if let Some(error) = io_error() {
        return Err(LogError::Io { path: name, error });
    }
    let bytes = setup.path.as_ref().and_then(|p| std::fs::metadata(p).ok()).map_or(0, |m| m.len());
    Ok(LogStats { ticks: w.ticks, dropped: lost, bytes })
}

/// Poses a `/tip_path` message carries at most, however long the run.
pub const TIP_PATH_POSES: usize = 256;

/// The tip path, bounded: every `stride`-th sample of the tip, the stride doubling (every other kept pose
/// dropped) whenever the path would exceed [`TIP_PATH_POSES`] with the current pose, so a message shows the
/// whole path from the start at a resolution that coarsens as the run goes on.
#[derive(Debug, Default)]
struct TipPath {
    kept: Vec<Pose>,
    stride: u64,
    seen: u64,
}

impl TipPath {
    fn push(&mut self, pose: Pose) {
        self.stride = self.stride.max(1);
        if self.seen.is_multiple_of(self.stride) {
            if self.kept.len() + 1 >= TIP_PATH_POSES {
                let mut i = 0;
                self.kept.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
            }
            if self.seen.is_multiple_of(self.stride) {
                self.kept.push(pose);
            }
        }
        self.seen += 1;
    }

    /// The path to send: the kept samples and the current pose (at most [`TIP_PATH_POSES`]).
    fn poses(&self, current: Pose) -> Vec<Pose> {
        let mut poses = self.kept.clone();
        if poses.last() != Some(&current) {
            poses.push(current);
        }
        poses
    }
}

/// Every channel of a log (see the table in the crate's docs), opened once.
struct Channels {
    state: Channel<ControllerState>,
    command: Channel<CommandState>,
    limits: Arc<Channel<ActuatorLimits>>,
    obstacles: Arc<Channel<SceneUpdate>>,
    objects: Channel<SceneUpdate>,
    arm: Channel<SceneUpdate>,
    target_markers: Channel<SceneUpdate>,
    tf: Channel<FrameTransforms>,
    target_poses: Channel<PosesInFrame>,
    tip_path: Channel<PosesInFrame>,
    log: Channel<Log>,
    result: Channel<RunResult>,
    contact: Channel<ContactForces>,
    sensor_tip: Channel<SensorTip>,
    sensor_shape: Channel<SensorShape>,
}

impl Channels {
    fn open(ctx: &Arc<Context>) -> Channels {
        Channels {
            state: ctx.channel_builder(topic::STATE).build(),
            command: ctx.channel_builder(topic::COMMAND).build(),
            limits: Arc::new(ctx.channel_builder(topic::LIMITS).build()),
            obstacles: Arc::new(ctx.channel_builder(topic::OBSTACLES).build()),
            objects: ctx.channel_builder(topic::OBJECTS).build(),
            arm: ctx.channel_builder(topic::ARM).build(),
            target_markers: ctx.channel_builder(topic::TARGET_MARKERS).build(),
            tf: ctx.channel_builder(topic::TF).build(),
            target_poses: ctx.channel_builder(topic::TARGET_POSES).build(),
            tip_path: ctx.channel_builder(topic::TIP_PATH).build(),
            log: ctx.channel_builder(topic::LOG).build(),
            result: ctx.channel_builder(topic::RESULT).build(),
            contact: ctx.channel_builder(topic::CONTACT).build(),
            sensor_tip: ctx.channel_builder(topic::SENSOR_TIP).build(),
            sensor_shape: ctx.channel_builder(topic::SENSOR_SHAPE).build(),
        }
    }
}

/// What the writer thread keeps between ticks.
struct Writer<'a> {
    setup: &'a LogSetup,
    ch: Channels,
    /// The messages written once, kept for the live view's late viewers.
    latch: Arc<Latch>,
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
    tip_path: TipPath,
    /// 3-D frames written.
    frames: u64,
    /// The times of the last tip and shape readings logged, s.
    last_tip_time: Option<f64>,
    last_shape_time: Option<f64>,
    /// The last tip reading logged (base frame), and the points of the last shape reading (base frame).
    sensed_tip: Option<Isometry3<f64>>,
    sensed_points: Vec<Vector3<f64>>,
}

impl<'a> Writer<'a> {
    fn new(setup: &'a LogSetup, ch: Channels, latch: Arc<Latch>) -> Writer<'a> {
        let start_ns =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
        Writer {
            setup,
            ch,
            latch,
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
            tip_path: TipPath::default(),
            frames: 0,
            last_tip_time: None,
            last_shape_time: None,
            sensed_tip: None,
            sensed_points: Vec::new(),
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
        let limits = ActuatorLimits {
            kind: robot.kind().name().into(),
            unit: robot.kind().unit().into(),
            min: robot.limits.travel.iter().map(|r| r.min).collect(),
            max: robot.limits.travel.iter().map(|r| r.max).collect(),
            max_rate: robot.limits.max_rate.clone(),
        };
        // Kept before it is logged: a viewer that subscribes between the two then gets it from the latch (or, if
        // its subscription lands just before the log, twice), never not at all.
        self.latch.keep(&self.ch.limits, limits.clone(), ns);
        self.ch.limits.log_with_time(&limits, ns);
        let entities = setup
            .obstacles
            .iter()
            .map(|o| scene::shape_entity(&o.name, &o.shape, &o.pose, color(0.55, 0.6, 0.7, 0.6), ns))
            .collect();
        let obstacles = SceneUpdate { deletions: vec![], entities };
        self.latch.keep(&self.ch.obstacles, obstacles.clone(), ns);
        self.ch.obstacles.log_with_time(&obstacles, ns);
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
        self.ch.contact.log_with_time(&contact_forces(r, self.setup, self.ticks == 0), ns);
        self.sensors(r, ns);
        self.status_events(r, ns);
        self.fault_events(r, ns);
        if self.ticks.is_multiple_of(self.setup.scene_every.max(1) as u64) {
            self.frames(r, ns);
        }
        self.ticks += 1;
    }

    /// Events: phase changes (a phase that ran out of time first: a warning if the plan went on, an error if it
    /// aborted), and the first tick of every stretch of fallbacks or rejected input.
    fn status_events(&mut self, r: &TickRecord, ns: u64) {
        if let Some(timeout) = &r.timed_out {
            let level = if timeout.aborted() { Level::Error } else { Level::Warning };
            self.event(ns, level, timeout.to_string());
        }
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

    /// The sensor channels: each reading once, at the first tick that gives it to the controller with a time newer
    /// than the last one logged (a caller hands the latest reading every tick). A reading whose time is not finite
    /// is not logged (the controller rejects it: `sensor_rejected` in the state), nor are the readings of a dropped
    /// tick (the controller did not run: it gets them, or newer ones, at a later tick).
    fn sensors(&mut self, r: &TickRecord, ns: u64) {
        if r.dropped {
            return;
        }
        let (base, sensing) = (&self.setup.base, &r.diagnostics.sensing);
        let new = |time: f64, last: Option<f64>| time.is_finite() && last.is_none_or(|last| time > last);
        if let Some(tip) = r.sensors.tip
            && new(tip.time, self.last_tip_time)
        {
            let world = base * tip.pose;
            let (p, q) = (world.translation.vector, world.rotation);
            let message = SensorTip {
                t: r.t,
                time: tip.time,
                age: r.t - tip.time,
                position: vec![p.x, p.y, p.z],
                orientation: vec![q.i, q.j, q.k, q.w],
                model_error: sensing.tip_offset.norm(),
            };
            self.ch.sensor_tip.log_with_time(&message, ns);
            (self.last_tip_time, self.sensed_tip) = (Some(tip.time), Some(tip.pose));
        }
        if let Some(time) = r.sensors.shape_time
            && new(time, self.last_shape_time)
        {
            let points = r.sensors.shape_points();
            self.sensed_points.clear();
            self.sensed_points.extend(points.iter().map(|p| p.position));
            let message = SensorShape {
                t: r.t,
                time,
                age: r.t - time,
                points: self
                    .sensed_points
                    .iter()
                    .flat_map(|p| {
                        let w = base * nalgebra::Point3::from(*p);
                        [w.x, w.y, w.z]
                    })
                    .collect(),
                sections: points.iter().map(|p| p.at.section.min(u32::MAX as usize) as u32).collect(),
                fractions: points.iter().map(|p| p.at.fraction).collect(),
                model_error: sensing.shape_offset,
            };
            self.ch.sensor_shape.log_with_time(&message, ns);
            self.last_shape_time = Some(time);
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
        let model = scene::model_entity(&setup.base, &self.chain, ns);
        let arm = if r.body.len >= 2 {
            scene::body_entity(&setup.base, r.body.points(), &r.body.sections[..r.body.len], &self.radii, ns)
        } else {
            // No true shape in the record: the model's shape is the arm's (the ideal plant).
            backbone::capsules(&self.chain, &self.radii, 4, &mut self.capsules);
            scene::arm_entity(&setup.base, &self.chain, &self.capsules, ns)
        };
        let mut entities = vec![arm, model];
        if self.last_tip_time.is_some() || self.last_shape_time.is_some() {
            let tip = self.sensed_tip.map(|p| p.translation.vector);
            entities.push(scene::sensed_entity(&setup.base, &self.sensed_points, tip.as_ref(), ns));
        }
        self.ch.arm.log_with_time(&SceneUpdate { deletions: vec![], entities }, ns);
        let objects = setup
            .objects
            .iter()
            .zip(&r.objects[..r.objects_len])
            .map(|(o, p)| scene::shape_entity(&o.body.name, &o.body.shape, p, color(0.2, 0.6, 0.9, 0.9), ns))
            .collect();
        self.ch.objects.log_with_time(&SceneUpdate { deletions: vec![], entities: objects }, ns);
        self.targets(r, ns);
        // The tip frame and its path are the arm's true tip where the record has the true shape.
        let tip =
            if r.body.len >= 2 { r.body.tip } else { wholearm_core::world::convert::to_isometry(self.chain.tip()) };
        let mut transforms = scene::transforms(&setup.base, &self.chain, &tip, ns);
        if let Some(sensed) = &self.sensed_tip {
            transforms.push(scene::frame(scene::BASE, scene::TIP_SENSED.into(), sensed, ns));
        }
        let sensing = &r.diagnostics.sensing;
        if sensing.tip_age.is_finite() || sensing.shape_age.is_finite() {
            // The controller's estimate: the model's tip moved by the sensed offset (the orientation the model's).
            let model = wholearm_core::world::convert::to_isometry(self.chain.tip());
            let moved = Translation3::from(model.translation.vector + sensing.tip_offset);
            let estimated = Isometry3::from_parts(moved, model.rotation);
            transforms.push(scene::frame(scene::BASE, scene::TIP_ESTIMATED.into(), &estimated, ns));
        }
        self.ch.tf.log_with_time(&FrameTransforms { transforms }, ns);
        let tip = scene::pose(&(setup.base * tip));
        self.tip_path.push(tip);
        if self.frames.is_multiple_of(10) {
            let poses = self.tip_path.poses(tip);
            self.ch
                .tip_path
                .log_with_time(&PosesInFrame { timestamp: Some(stamp(ns)), frame_id: WORLD.into(), poses }, ns);
        }
        self.frames += 1;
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
/// their log name in their log unit, `infinite_as_nan` ones with an "absent" +∞ as NaN, and `dropped` ones not from the table (a run's field reports them).
macro_rules! controller_state {
    (
        $telemetry:expr;
        same: $($same:ident),+;
        scaled: $($from:ident => $to:ident * $scale:expr),+;
        infinite_as_nan: $($absent:ident),+;
        dropped: $($drop:ident),+;
        run: $($field:ident: $value:expr),+ $(,)?
    ) => {{
        let Telemetry { $($same,)+ $($from,)+ $($absent,)+ $($drop: _,)+ } = $telemetry;
        ControllerState {
            $($same,)+
            $($to: $from * $scale,)+
            $($absent: if $absent.is_infinite() { f64::NAN } else { $absent },)+
            $($field: $value,)+
        }
    }};
}

/// A record's `/controller/state` message: the run's fields and the controller's telemetry
/// ([`telemetry`], destructured whole, so that a new field there does not compile until it is logged here).
pub(crate) fn controller_state(r: &TickRecord) -> ControllerState {
    let faults = reported_faults(r);
    let shapes = &r.shapes[..r.n];
    controller_state!(Telemetry::of(&r.diagnostics);
        same: position_error, orientation_error, point_error, curvature_error, sigma_min, damping, iterations,
            near_pairs, collision_rows, active_travel, active_rate, active_shape, active_collision,
            relaxed, deadline_exceeded, stalled, planning_period, tip_model_error, tip_angle_error,
            shape_model_error, sensing_margin, sensing_hold, contact_force;
        scaled: solve_time => solve_time_us * telemetry::SOLVE_TIME.log_scale,
            tick_time => tick_time_us * telemetry::TICK_TIME.log_scale;
        // "Nothing within the influence distance" (+∞ in the telemetry) is NaN in the log: a gap in a plot.
        // So is the age of a sensor never used.
        infinite_as_nan: min_clearance, tip_sensor_age, shape_sensor_age;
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

/// A record's `/physics/contact` message; the `first` carries the obstacles' and objects' names.
fn contact_forces(r: &TickRecord, setup: &LogSetup, first: bool) -> ContactForces {
    let c = &r.contact;
    let (obstacle_names, object_names) = if first {
        (
            setup.obstacles.iter().take(MAX_FORCE_OBSTACLES).map(|o| o.name.clone()).collect(),
            setup.objects.iter().take(MAX_OBJECTS).map(|o| o.body.name.clone()).collect(),
        )
    } else {
        (vec![], vec![])
    };
    ContactForces {
        t: r.t,
        segments: c.segments[..c.segments_len].to_vec(),
        obstacles: c.obstacles[..c.obstacles_len].to_vec(),
        objects: c.objects[..c.objects_len].to_vec(),
        max_obstacle: c.max_obstacle.map_or(0.0, |(_, f)| f),
        pushed: c.max_obstacle.and_then(|(i, _)| setup.obstacles.get(i)).map(|o| o.name.clone()).unwrap_or_default(),
        object_total: c.object_total,
        max_segment: c.max_segment,
        obstacle_names,
        object_names,
    }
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
    use crate::messages::{contact, limits, result, state};
    use foxglove::Encode;
    use nalgebra::Vector3;
    use prost_reflect::{DescriptorPool, DynamicMessage, Kind as ProtoKind, MessageDescriptor, Value as ProtoValue};
    use wholearm_core::control::telemetry::{FIELDS, Kind};
    use wholearm_core::control::{Diagnostics, SensedPoint, TipReading};
    use wholearm_core::kinematics::{BackbonePoint, Shape};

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
        TickRecord { t: 1.5, phase: "reach", diagnostics: d, ..TickRecord::default() }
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

    fn setup(path: &Path, queue: usize) -> LogSetup {
        let robot =
            Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap();
        LogSetup {
            path: Some(path.to_path_buf()),
            scenario: "synthetic".into(),
            queue,
            backpressure: Backpressure::Wait,
            ..LogSetup::new(robot, 0.002)
        }
    }

    /// A record of tick `k` (t = k·dt) whose arm bends a little more each tick, so the tip moves.
    fn tick(k: u64, robot: &Robot) -> TickRecord {
        let mut r = record(Diagnostics { min_clearance: f64::INFINITY, ..distinct() });
        r.t = k as f64 * 0.002;
        let home = robot.home_shapes();
        r.n = home.len();
        for (i, h) in home.iter().enumerate() {
            r.shapes[i] = Shape { s: h.s, kx: 1e-4 * k as f64, ky: 0.0 };
        }
        r
    }

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("wholearm-writer-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("log.mcap")
    }

    /// However long the run, a `/tip_path` message carries at most `TIP_PATH_POSES` poses, from the path's start to
    /// the current tip (the old writer re-sent every pose of the path in each message).
    #[test]
    fn tip_path_messages_stay_bounded_and_span_the_whole_path() {
        let mut path = TipPath::default();
        let pose =
            |x: f64| Pose { position: Some(foxglove::messages::Vector3 { x, y: 0.0, z: 0.0 }), orientation: None };
        for k in 0..100_000u64 {
            path.push(pose(k as f64));
            let poses = path.poses(pose(k as f64));
            if k % 997 == 0 || k == 99_999 {
                assert!(poses.len() <= TIP_PATH_POSES, "{} poses at sample {k}", poses.len());
                assert_eq!(poses[0], pose(0.0));
                assert_eq!(*poses.last().unwrap(), pose(k as f64));
                let x: Vec<f64> = poses.iter().map(|p| p.position.unwrap().x).collect();
                assert!(x.windows(2).all(|w| w[0] < w[1]), "in order, no repeats");
            }
        }
        assert!(path.poses(pose(1e9)).len() > TIP_PATH_POSES / 2, "the resolution halves, never more");

        // Through the writer: a 40 s synthetic run, 2 000 frames.
        let file = temp("tip-path");
        let s = setup(&file, 64);
        let robot = s.robot.clone();
        let recorder = Recorder::start(s).unwrap();
        for k in 0..20_000 {
            recorder.record(&tick(k, &robot));
        }
        recorder.finish(None).unwrap();
        let log = crate::read::read(&file).unwrap();
        let sizes: Vec<usize> = log
            .topic(topic::TIP_PATH)
            .map(|m| m.message.get_field_by_name("poses").unwrap().as_list().unwrap().len())
            .collect();
        assert!(sizes.len() >= 190, "{} tip path messages", sizes.len());
        assert!(sizes.iter().all(|&n| n <= TIP_PATH_POSES), "largest {:?}", sizes.iter().max());
        assert!(*sizes.last().unwrap() > TIP_PATH_POSES / 2);
        std::fs::remove_dir_all(file.parent().unwrap()).ok();
    }

    /// Tick `k` of a run loop at 500 Hz (t = 0.002·(k + 1)), reaching with no command, no objects and no sensor.
    fn view<'a>(
        k: usize,
        output: &'a wholearm_core::control::Output,
        state: &'a wholearm_core::robot::ArmState,
        body: &'a wholearm_core::kinematics::Body,
        contact: &'a wholearm_outcome::ContactForces,
    ) -> wholearm_outcome::TickView<'a> {
        use wholearm_core::control::{Command, TipCommand};
        static NO_COMMAND: Command =
            Command { tip: TipCommand::None, shapes: Vec::new(), points: Vec::new(), posture: None, pointing: None };
        wholearm_outcome::TickView {
            t: 0.002 * (k + 1) as f64,
            phase: "reach",
            output,
            state,
            body,
            contact,
            objects: &[],
            command: &NO_COMMAND,
            penetration: 0.0,
            moving: &[],
            object_slipped: false,
            timed_out: None,
            dropped: false,
            sensors: wholearm_core::control::Sensors::NONE,
        }
    }

    /// Contact forces of tick `k`: they differ from tick to tick and from entry to entry.
    fn forces(k: usize) -> wholearm_outcome::ContactForces {
        let f = |i: usize, scale: f64| scale * (1.0 + i as f64) + 0.25 * (k % 7) as f64;
        wholearm_outcome::ContactForces {
            segments: (0..10).map(|i| f(i, 0.5)).collect(),
            obstacles: vec![f(0, 3.0), if k == 17 { 55.5 } else { f(1, 1.0) }, 0.0],
            objects: vec![f(0, 0.1), f(1, 0.2)],
        }
    }

    /// A run's ticks with synthetic contact forces and a sagging true shape, through `TickRecord::new` (the run's
    /// path), the writer and the reader: `/physics/contact` carries every tick's forces as given, the figures of
    /// each step, and the names once; `/scene/arm` draws the true shape (`arm`) and the model (`model`).
    #[test]
    fn contact_forces_and_the_true_shape_round_trip() {
        use wholearm_core::control::Output;
        use wholearm_core::kinematics::Body;
        use wholearm_core::robot::ArmState;
        use wholearm_core::world::{GraspObject, ObstacleShape};
        use wholearm_outcome::TickView;
        let file = temp("contact");
        let mut s = setup(&file, 64);
        let ball = |name: &str| Obstacle {
            name: name.into(),
            shape: ObstacleShape::Sphere { radius: 0.05 },
            pose: Isometry3::translation(1.0, 0.0, 0.0),
        };
        s.obstacles = vec![ball("wall"), ball("curtain"), ball("shelf")];
        s.objects = ["can", "cup"].map(|n| GraspObject { body: ball(n), mass: 0.2, friction: 0.8 }).into();
        s.base = Isometry3::translation(0.0, 0.0, 0.5);
        let (robot, base) = (s.robot.clone(), s.base);
        let state = ArmState::new(&robot).unwrap();
        let output = Output {
            rates: vec![0.0; robot.actuator_count()],
            status: Status::default(),
            diagnostics: Diagnostics::default(),
        };
        let poses = [Isometry3::identity(); 2];
        let model = Body::of_chain(state.chain(), 4);
        // The true shape sags below the model, more toward the tip.
        let sag = |k: usize| {
            let mut b = model.clone();
            for (i, p) in b.points.iter_mut().enumerate() {
                p.x -= 1e-3 * i as f64 * (1 + k) as f64;
            }
            b.tip.translation.vector = *b.points.last().unwrap();
            b
        };
        let recorder = Recorder::start(s).unwrap();
        let ticks = 40;
        for k in 0..ticks {
            let (contact, body) = (forces(k), sag(k));
            let view = TickView { objects: &poses, ..view(k, &output, &state, &body, &contact) };
            recorder.record(&TickRecord::new(&view, &base));
        }
        recorder.finish(None).unwrap();
        let log = crate::read::read(&file).unwrap();
        let msgs: Vec<_> = log.topic(topic::CONTACT).collect();
        assert_eq!(msgs.len(), ticks);
        for (k, m) in msgs.iter().enumerate() {
            let c = forces(k);
            assert_eq!(m.f64(contact::T), Some(0.002 * (k + 1) as f64));
            assert_eq!(m.f64s(contact::SEGMENTS), c.segments, "tick {k}");
            assert_eq!(m.f64s(contact::OBSTACLES), c.obstacles, "tick {k}");
            assert_eq!(m.f64s(contact::OBJECTS), c.objects, "tick {k}");
            let (pushed, most) = if k == 17 { ("curtain", 55.5) } else { ("wall", c.obstacles[0]) };
            assert_eq!((m.str(contact::PUSHED).unwrap().as_str(), m.f64(contact::MAX_OBSTACLE)), (pushed, Some(most)));
            assert_eq!(m.f64(contact::OBJECT_TOTAL), Some(c.objects[0] + c.objects[1]));
            assert_eq!(m.f64(contact::MAX_SEGMENT), Some(c.segments[9]));
            let names = |f: &str| -> Vec<String> {
                m.message
                    .get_field_by_name(f)
                    .unwrap()
                    .as_list()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_str().unwrap().to_string())
                    .collect()
            };
            if k == 0 {
                assert_eq!(names(contact::OBSTACLE_NAMES), ["wall", "curtain", "shelf"]);
                assert_eq!(names(contact::OBJECT_NAMES), ["can", "cup"]);
            } else {
                assert!(names(contact::OBSTACLE_NAMES).is_empty() && names(contact::OBJECT_NAMES).is_empty());
            }
        }
        // The 3-D arm: the true shape's polyline, and the model's backbone, which it has sagged away from.
        let frames: Vec<_> = log.topic(topic::ARM).collect();
        assert_eq!(frames.len(), ticks.div_ceil(10));
        for (f, m) in frames.iter().enumerate() {
            let entities = m.message.get_field_by_name("entities").unwrap();
            let entities = entities.as_list().unwrap();
            let line = |e: &prost_reflect::Value| -> (String, Vec<Vector3<f64>>) {
                let e = e.as_message().unwrap();
                let id = e.get_field_by_name("id").unwrap().as_str().unwrap().to_string();
                let lines = e.get_field_by_name("lines").unwrap();
                let pts = lines.as_list().unwrap()[0].as_message().unwrap().get_field_by_name("points").unwrap();
                let xyz = |p: &prost_reflect::Value, c: &str| {
                    p.as_message().unwrap().get_field_by_name(c).unwrap().as_f64().unwrap()
                };
                (
                    id,
                    pts.as_list()
                        .unwrap()
                        .iter()
                        .map(|p| Vector3::new(xyz(p, "x"), xyz(p, "y"), xyz(p, "z")))
                        .collect(),
                )
            };
            let count = |field: &str| {
                entities[0].as_message().unwrap().get_field_by_name(field).unwrap().as_list().unwrap().len()
            };
            let points = model.points.len();
            assert_eq!((count("cylinders"), count("spheres")), (points - 1, points), "a capsule a segment");
            let (arm_id, arm) = line(&entities[0]);
            let (model_id, model_line) = line(&entities[1]);
            assert_eq!((arm_id.as_str(), model_id.as_str()), ("arm", "model"));
            let body = sag(10 * f);
            let expected: Vec<Vector3<f64>> = body.points.iter().map(|p| p + base.translation.vector).collect();
            assert_eq!(arm.len(), expected.len());
            for (a, b) in arm.iter().zip(&expected) {
                assert!((a - b).norm() < 1e-12, "frame {f}: {a:?} against {b:?}");
            }
            let tip_gap = (arm.last().unwrap() - model_line.last().unwrap()).norm();
            let sagged = 1e-3 * (body.points.len() - 1) as f64 * (1 + 10 * f) as f64;
            assert!((tip_gap - sagged).abs() < 1e-9, "frame {f}: the model's tip is {tip_gap} m from the arm's");
        }
        // The tip frame and the tip path follow the true tip, not the model's.
        let xyz = |m: &prost_reflect::DynamicMessage, field: &str| {
            let v = m.get_field_by_name(field).unwrap();
            let v = v.as_message().unwrap();
            let c = |c: &str| v.get_field_by_name(c).unwrap().as_f64().unwrap();
            Vector3::new(c("x"), c("y"), c("z"))
        };
        let tfs: Vec<_> = log.topic(topic::TF).collect();
        assert_eq!(tfs.len(), frames.len());
        for (f, m) in tfs.iter().enumerate() {
            let list = m.message.get_field_by_name("transforms").unwrap();
            let list = list.as_list().unwrap();
            let tip = list
                .iter()
                .map(|t| t.as_message().unwrap())
                .find(|t| t.get_field_by_name("child_frame_id").unwrap().as_str() == Some("tip"))
                .expect("a tip frame");
            let expected = sag(10 * f).tip.translation.vector;
            assert!((xyz(tip, "translation") - expected).norm() < 1e-12, "frame {f}: tip frame off the true tip");
        }
        // A path message every 10th frame, ending at that frame's tip.
        let paths: Vec<_> = log.topic(topic::TIP_PATH).collect();
        let poses = paths.last().expect("a tip path").message.get_field_by_name("poses").unwrap();
        let last = poses.as_list().unwrap().last().unwrap().as_message().unwrap().clone();
        let frame = 10 * (paths.len() - 1);
        let expected = base * nalgebra::Point3::from(sag(10 * frame).tip.translation.vector);
        assert!((xyz(&last, "position") - expected.coords).norm() < 1e-12, "the tip path ends off the true tip");
        std::fs::remove_dir_all(file.parent().unwrap()).ok();
    }

    /// The readings of tick `k` of a synthetic run with sensors at 500 Hz: a tracker at 100 Hz (each reading handed
    /// to the controller for five ticks, 3 ms old when it first comes) that drops out from t = 0.1 to 0.2 s, whose
    /// reading at tick 30 is an old one handed again and whose reading at tick 60 has no finite time; and a shape
    /// sensor at 50 Hz whose first reading comes at tick 10. `None`: no reading that tick. Tick [`DROPPED`], when the
    /// tracker's fifth reading first comes, is dropped.
    const DROPPED: usize = 24;

    fn sensed(k: usize) -> (Option<TipReading>, Option<(f64, Vec<SensedPoint>)>) {
        let t = 0.002 * (k + 1) as f64;
        let reading = |j: usize| {
            let time = 0.01 * j as f64 - 0.003;
            TipReading { pose: Isometry3::translation(0.01 * j as f64, 0.2, 0.9), time }
        };
        let j = (t / 0.01 + 1e-9).floor() as usize;
        let tip = match k {
            _ if j == 0 => None,
            30 => Some(reading(1)),
            60 => Some(TipReading { time: f64::NAN, ..reading(j) }),
            // The dropout: the last reading before it is handed on.
            _ if (10..20).contains(&j) => Some(reading(9)),
            _ => Some(reading(j)),
        };
        let jj = (t / 0.02 + 1e-9).floor() as usize;
        let shape = (k >= 10).then(|| {
            let at = |section, fraction, z: f64| SensedPoint {
                at: BackbonePoint { section, fraction },
                position: Vector3::new(0.001 * jj as f64, 0.0, z),
            };
            (0.02 * jj as f64 - 0.001, vec![at(0, 1.0, 0.3), at(1, 0.5, 0.5), at(2, 1.0, 0.8)])
        });
        (tip, shape)
    }

    /// A run with a tracker and a shape sensor (TickViews with `sensors` filled in, through `TickRecord::new`): one
    /// `/sensors/tip` message per new reading (not per tick: a reading handed again, an older one, one without a
    /// finite time are not logged again), at the tick it first came (the next if that one was dropped), with its time, its age and the controller's
    /// model error then; one `/sensors/shape` message per shape reading; the `sensed` entity in `/scene/arm` once a
    /// sensor was read; the `tip_sensed` and `tip_estimated` frames in `/tf`.
    #[test]
    fn sensor_readings_are_logged_once_each_and_drawn() {
        use crate::messages::sensor;
        use wholearm_core::control::{Output, SensingReport, Sensors, ShapeReading};
        use wholearm_core::kinematics::Body;
        use wholearm_core::robot::ArmState;
        use wholearm_outcome::TickView;
        let file = temp("sensors");
        let mut s = setup(&file, 64);
        s.base = Isometry3::translation(0.0, 0.0, 0.5);
        let (robot, base) = (s.robot.clone(), s.base);
        let state = ArmState::new(&robot).unwrap();
        let body = Body::of_chain(state.chain(), 4);
        let offset = |k: usize| Vector3::new(0.001 * k as f64, -0.002, 0.0);
        let recorder = Recorder::start(s).unwrap();
        let ticks = 200;
        for k in 0..ticks {
            let (tip, shape) = sensed(k);
            let sensing = SensingReport {
                tip_offset: offset(k),
                shape_offset: 0.0005 * k as f64,
                tip_age: if tip.is_some() { 0.003 } else { f64::INFINITY },
                ..SensingReport::default()
            };
            let output = Output {
                rates: vec![0.0; robot.actuator_count()],
                status: Status::default(),
                diagnostics: Diagnostics { sensing, ..Diagnostics::default() },
            };
            let sensors =
                Sensors { tip, shape: shape.as_ref().map(|(time, points)| ShapeReading { points, time: *time }) };
            let contact = wholearm_outcome::ContactForces::default();
            let view = TickView { sensors, dropped: k == DROPPED, ..view(k, &output, &state, &body, &contact) };
            recorder.record(&TickRecord::new(&view, &base));
        }
        recorder.finish(None).unwrap();
        let log = crate::read::read(&file).unwrap();

        // The tip: each reading once, at the first tick it came.
        let mut expected = Vec::new();
        let mut last = f64::NEG_INFINITY;
        for k in (0..ticks).filter(|&k| k != DROPPED) {
            if let Some(r) = sensed(k).0
                && r.time > last
            {
                expected.push((k, r));
                last = r.time;
            }
        }
        let tips: Vec<_> = log.topic(topic::SENSOR_TIP).collect();
        // 40 readings at 100 Hz over 0.4 s, less the 10 of the dropout.
        assert_eq!(tips.len(), 40 - 10, "one message a new reading, not one a tick ({ticks} ticks)");
        assert_eq!(tips.len(), expected.len());
        for (m, (k, r)) in tips.iter().zip(&expected) {
            let t = 0.002 * (k + 1) as f64;
            assert_eq!((m.f64(sensor::T), m.f64(sensor::TIME)), (Some(t), Some(r.time)), "tick {k}");
            assert!((m.f64(sensor::AGE).unwrap() - (t - r.time)).abs() < 1e-15);
            let world = (base * r.pose).translation.vector;
            assert_eq!(m.f64s(sensor::POSITION), [world.x, world.y, world.z], "tick {k}");
            assert_eq!(m.f64(sensor::MODEL_ERROR), Some(offset(*k).norm()), "tick {k}");
            assert_eq!(m.log_time - log.topic(topic::STATE).nth(*k).unwrap().log_time, 0, "logged at its tick");
        }
        let times: Vec<f64> = tips.iter().map(|m| m.f64(sensor::TIME).unwrap()).collect();
        assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
        assert!(times.windows(2).any(|w| w[1] - w[0] > 0.1 - 1e-9), "the dropout is a gap: {times:?}");

        // The shape: every 20 ms from tick 10, points in the world frame with their sections and fractions.
        let shapes: Vec<_> = log.topic(topic::SENSOR_SHAPE).collect();
        assert_eq!(shapes.len(), 20);
        for (i, m) in shapes.iter().enumerate() {
            let j = i + 1;
            assert_eq!(m.f64(sensor::TIME), Some(0.02 * j as f64 - 0.001));
            let x = 0.001 * j as f64;
            assert_eq!(m.f64s(sensor::POINTS), [x, 0.0, 0.8, x, 0.0, 1.0, x, 0.0, 1.3]);
            assert_eq!(m.f64s("sections"), [0.0, 1.0, 2.0]);
            assert_eq!(m.f64s("fractions"), [1.0, 0.5, 1.0]);
        }
        assert_eq!(shapes[0].f64(sensor::MODEL_ERROR), Some(0.0005 * 10.0), "at tick 10");

        // The 3-D arm: `sensed` beside `arm` and `model` once a sensor was read, the line from the base through the
        // last shape reading's points, a sphere at the last tip reading.
        let frames: Vec<_> = log.topic(topic::ARM).collect();
        assert_eq!(frames.len(), ticks / 10);
        for (f, m) in frames.iter().enumerate() {
            let entities = m.message.get_field_by_name("entities").unwrap();
            let entities: Vec<_> =
                entities.as_list().unwrap().iter().map(|e| e.as_message().unwrap().clone()).collect();
            let ids: Vec<String> =
                entities.iter().map(|e| e.get_field_by_name("id").unwrap().as_str().unwrap().into()).collect();
            let k = 10 * f;
            let (tip, shape) = (expected.iter().rfind(|(i, _)| *i <= k), sensed(k).1);
            if tip.is_none() && shape.is_none() {
                assert_eq!(ids, ["arm", "model"], "frame {f}");
                continue;
            }
            assert_eq!(ids, ["arm", "model", "sensed"], "frame {f}");
            let sensed = &entities[2];
            let list =
                |e: &DynamicMessage, field: &str| e.get_field_by_name(field).unwrap().as_list().unwrap().to_vec();
            let xyz = |p: &ProtoValue| {
                let p = p.as_message().unwrap();
                let c = |c: &str| p.get_field_by_name(c).unwrap().as_f64().unwrap();
                Vector3::new(c("x"), c("y"), c("z"))
            };
            let lines = list(sensed, "lines");
            match &shape {
                Some((_, points)) => {
                    let line: Vec<Vector3<f64>> =
                        list(lines[0].as_message().unwrap(), "points").iter().map(xyz).collect();
                    let mut want = vec![base.translation.vector];
                    want.extend(points.iter().map(|p| (base * nalgebra::Point3::from(p.position)).coords));
                    assert_eq!(line, want, "frame {f}");
                }
                None => assert!(lines.is_empty(), "frame {f}: no shape read yet"),
            }
            let spheres = list(sensed, "spheres");
            match tip {
                Some((_, r)) => {
                    let pose = spheres[0].as_message().unwrap().get_field_by_name("pose").unwrap();
                    let centre = pose.as_message().unwrap().get_field_by_name("position").unwrap();
                    assert_eq!(xyz(&centre), (base * r.pose).translation.vector, "frame {f}");
                }
                None => assert!(spheres.is_empty(), "frame {f}"),
            }
        }

        // The frames: the last tip reading, and the estimate (the model's tip moved by the offset) when the
        // controller had a tip reading.
        let model_tip = wholearm_core::world::convert::to_isometry(state.chain().tip()).translation.vector;
        for (f, m) in log.topic(topic::TF).enumerate() {
            let k = 10 * f;
            let list = m.message.get_field_by_name("transforms").unwrap();
            let frame = |child: &str| {
                list.as_list()
                    .unwrap()
                    .iter()
                    .map(|t| t.as_message().unwrap().clone())
                    .find(|t| t.get_field_by_name("child_frame_id").unwrap().as_str() == Some(child))
            };
            let translation = |t: &DynamicMessage| {
                let v = t.get_field_by_name("translation").unwrap();
                let v = v.as_message().unwrap();
                let c = |c: &str| v.get_field_by_name(c).unwrap().as_f64().unwrap();
                Vector3::new(c("x"), c("y"), c("z"))
            };
            match expected.iter().rfind(|(i, _)| *i <= k) {
                Some((_, r)) => assert_eq!(translation(&frame(scene::TIP_SENSED).unwrap()), r.pose.translation.vector),
                None => assert!(frame(scene::TIP_SENSED).is_none(), "frame {f}"),
            }
            match sensed(k).0 {
                Some(_) => {
                    let estimated = translation(&frame(scene::TIP_ESTIMATED).unwrap());
                    assert!((estimated - (model_tip + offset(k))).norm() < 1e-12, "frame {f}");
                }
                None => assert!(frame(scene::TIP_ESTIMATED).is_none(), "frame {f}"),
            }
        }
        std::fs::remove_dir_all(file.parent().unwrap()).ok();
    }

    /// "Nothing within the influence distance" (+∞ in the diagnostics) is logged as NaN, distinct from a clearance
    /// of 0 (touching), which the old log wrote for it.
    #[test]
    fn none_near_is_logged_as_nan_not_as_touching() {
        let far = controller_state(&record(Diagnostics { min_clearance: f64::INFINITY, near_pairs: 0, ..distinct() }));
        assert!(far.min_clearance.is_nan(), "{}", far.min_clearance);
        let touching = controller_state(&record(Diagnostics { min_clearance: 0.0, near_pairs: 1, ..distinct() }));
        assert_eq!(touching.min_clearance, 0.0);
        let inside = controller_state(&record(Diagnostics { min_clearance: -0.003, near_pairs: 2, ..distinct() }));
        assert_eq!(inside.min_clearance, -0.003);
        // A sensor never used has an age of +∞: NaN in the log too, not 0 (a fresh reading).
        let mut d = distinct();
        d.sensing.tip_age = f64::INFINITY;
        let unused = controller_state(&record(d));
        assert!(unused.tip_sensor_age.is_nan() && unused.shape_sensor_age == d.sensing.shape_age);
    }

    /// A full disk (/dev/full gives ENOSPC) is reported once, as the OS says it, with the path — not as the MCAP
    /// writer's "attempted another write after a write method failed".
    #[cfg(target_os = "linux")]
    #[test]
    fn a_full_disk_is_reported_with_its_os_reason_and_the_path() {
        let s = setup(Path::new("/dev/full"), 64);
        let robot = s.robot.clone();
        let recorder = Recorder::start(s).unwrap();
        for k in 0..3_000 {
            recorder.record(&tick(k, &robot));
        }
        let err = recorder.finish(None).unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, LogError::Io { .. }), "{err:?}");
        assert!(text.starts_with("/dev/full: writing the log failed: "), "{text}");
        assert!(text.contains("No space left on device"), "{text}");
        assert!(!text.contains("attempted another write"), "{text}");
        if let LogError::Io { error, .. } = &err {
            assert_eq!(error.raw_os_error(), Some(28), "ENOSPC");
        }
    }

    /// Records that arrive slower than a second of run per second (here: a few ticks, then nothing) are on disk
    /// within about a second of wall time: the old writer flushed only every 500 ticks, so these 20 stayed in
    /// memory until the end. (The loop waits for them for up to a minute: no timing is asserted.)
    #[test]
    fn the_writer_flushes_on_wall_time_too() {
        let file = temp("wall-flush");
        let s = setup(&file, 64);
        let robot = s.robot.clone();
        let recorder = Recorder::start(s).unwrap();
        for k in 0..20 {
            recorder.record(&tick(k, &robot));
        }
        let mut states = 0;
        for _ in 0..600 {
            std::thread::sleep(Duration::from_millis(100));
            states = crate::read::read(&file).map_or(0, |l| l.topic(topic::STATE).count());
            if states == 20 {
                break;
            }
        }
        assert_eq!(states, 20, "the ticks never reached the file before the run ended");
        recorder.finish(None).unwrap();
        std::fs::remove_dir_all(file.parent().unwrap()).ok();
    }

    /// A run's provenance goes into its log as one metadata record and the files as attachments, read back equal,
    /// also from a log cut short (they come first); a log without it says so by name.
    #[test]
    fn provenance_round_trips_and_its_absence_is_named() {
        let file = temp("provenance");
        let p = Provenance {
            version: "9.9.9".into(),
            commit: "abc123-dirty".into(),
            scenario_file: "scenarios/x.toml".into(),
            scenario_text: "name = \"x\"\n# ünïcode\n".into(),
            robot_file: "robots/r.toml".into(),
            robot_text: "name = \"r\"\n".into(),
            family: Some("x".into()),
            instance: Some(7),
            drawn: vec![("task.position[0]".into(), 0.25), ("objects[0].radius".into(), -1e-9)],
            seeds: [("family.seed".to_string(), 5u64), ("faults.seed".into(), u64::MAX)].into(),
            instance_toml: Some("name = \"x\"\n".into()),
            controller: "ControllerConfig { .. }".into(),
        };
        let robot = setup(&file, 64).robot;
        let recorder = Recorder::start(LogSetup { provenance: Some(p.clone()), ..setup(&file, 64) }).unwrap();
        for k in 0..5 {
            recorder.record(&tick(k, &robot));
        }
        recorder.finish(None).unwrap();
        assert_eq!(crate::provenance::read(&file).unwrap(), p);
        // Cut short: the attachments and the metadata are still at the front.
        let bytes = std::fs::read(&file).unwrap();
        std::fs::write(&file, &bytes[..bytes.len() * 2 / 3]).unwrap();
        assert_eq!(crate::provenance::read(&file).unwrap(), p);

        let recorder = Recorder::start(setup(&file, 64)).unwrap();
        recorder.finish(None).unwrap();
        let e = crate::provenance::read(&file).unwrap_err().to_string();
        assert!(e.contains(&file.display().to_string()) && e.contains("records no 'wholearm' metadata"), "{e}");
        std::fs::remove_dir_all(file.parent().unwrap()).ok();
    }
}
