//! Claim: reviewing a log streams. The memory a review, its CSV export and its plots' series hold grows with the
//! log's length only by the few f64s a tick they keep (the tick times for the review's percentiles; a handful of
//! series for the plots), never by its decoded messages: checked with a global allocator that tracks the peak of
//! live heap bytes on the test's own thread, reviewing synthetic logs of 5 000 and 40 000 ticks. (Reading the
//! whole log into memory, as review did before, holds every decoded message: tens of megabytes for the longer
//! log, and `/tip_path` messages that grew with the run.)

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use wholearm::control::{Diagnostics, MAX_ACTUATORS};
use wholearm::kinematics::Shape;
use wholearm::log::record::{ContactRecord, TipTarget};
use wholearm::log::{Backpressure, LogSetup, Recorder, TickRecord};
use wholearm::robot::Robot;
use wholearm::robot::file::MAX_SECTIONS;

struct Tracking;

thread_local! {
    /// Whether this thread's allocations are tracked, its live bytes and their peak since the last reset.
    static TRACK: Cell<bool> = const { Cell::new(false) };
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn add(bytes: isize) {
    if TRACK.try_with(|t| t.get()).unwrap_or(false) {
        let _ = LIVE.try_with(|l| {
            l.set(l.get() + bytes);
            let _ = PEAK.try_with(|p| p.set(p.get().max(l.get())));
        });
    }
}

unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        add(layout.size() as isize);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        add(-(layout.size() as isize));
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        add(new_size as isize - layout.size() as isize);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Tracking = Tracking;

/// The peak of live heap bytes this thread holds while `f` runs, above what it held before.
fn peak<T>(f: impl FnOnce() -> T) -> (usize, T) {
    LIVE.with(|l| l.set(0));
    PEAK.with(|p| p.set(0));
    TRACK.with(|t| t.set(true));
    let out = f();
    TRACK.with(|t| t.set(false));
    (PEAK.with(|p| p.get()).max(0) as usize, out)
}

/// A synthetic log of `ticks` ticks at 500 Hz (every tick on every per-tick channel, 3-D frames at 50 Hz).
fn synthetic_log(dir: &Path, ticks: u64) -> PathBuf {
    let robot = Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/robots/octarm.toml")).unwrap();
    let path = dir.join(format!("log-{ticks}.mcap"));
    let recorder = Recorder::start(LogSetup {
        path: Some(path.clone()),
        scenario: "synthetic".into(),
        queue: 64,
        backpressure: Backpressure::Wait,
        ..LogSetup::new(robot.clone(), 0.002)
    })
    .unwrap();
    let home = robot.home_shapes();
    let m = robot.actuator_count().min(MAX_ACTUATORS);
    for k in 0..ticks {
        let mut shapes = [Shape::default(); MAX_SECTIONS];
        for (i, h) in home.iter().enumerate() {
            shapes[i] = Shape { s: h.s, kx: 1e-4 * k as f64, ky: 0.0 };
        }
        let near = k % 3 == 0;
        let diagnostics = Diagnostics {
            min_clearance: if near { 0.01 + 1e-6 * k as f64 } else { f64::INFINITY },
            near_pairs: u32::from(near),
            tick_time: 1e-4 + 1e-9 * (k % 100) as f64,
            ..Diagnostics::default()
        };
        // Contact forces on three obstacles and an object, every value different (the review's histograms of
        // them are bounded by the forces' range, not by the number of ticks).
        let mut contact =
            ContactRecord { obstacles_len: 3, objects_len: 1, segments_len: 4, ..ContactRecord::default() };
        let f = 1.0 + (k % 1000) as f64 * 0.037 + 1e-7 * k as f64;
        contact.obstacles[..3].copy_from_slice(&[f, 2.0 * f, 0.0]);
        contact.objects[0] = 0.5 * f;
        contact.segments[..4].copy_from_slice(&[0.0, f, 0.3 * f, 0.0]);
        contact.max_obstacle = Some((1, 2.0 * f));
        (contact.object_total, contact.max_segment) = (0.5 * f, f);
        recorder.record(&TickRecord {
            contact,
            t: k as f64 * 0.002,
            phase: if k < ticks / 2 { "reach" } else { "hold" },
            diagnostics,
            m,
            actuators: [0.1; MAX_ACTUATORS],
            n: home.len(),
            shapes,
            tip: TipTarget::Position(Vector3::new(0.1, 0.0, 0.5)),
            ..TickRecord::default()
        });
    }
    recorder.finish(None).unwrap();
    path
}

#[test]
fn reviewing_a_log_holds_memory_that_does_not_grow_with_its_messages() {
    let dir = std::env::temp_dir().join(format!("wholearm-review-memory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (short, long) = (5_000u64, 40_000u64);
    let (a, b) = (synthetic_log(&dir, short), synthetic_log(&dir, long));
    let more = (long - short) as usize;
    // Fixed costs that may differ between the two files (chunk indexes of the summary, buffers): a quarter MiB.
    let slack = 256 * 1024;

    let (review_a, ra) = peak(|| wholearm::review::review_file(&a).unwrap());
    let (review_b, rb) = peak(|| wholearm::review::review_file(&b).unwrap());
    assert_eq!((ra.ticks, rb.ticks), (short as usize, long as usize));
    let contact = rb.contact.as_ref().expect("the log has contact forces");
    assert_eq!(contact.obstacles.len(), 3);
    assert!(contact.obstacles[1].max > 2.0 * 37.9, "{:?}", contact.obstacles[1]);
    assert!(rb.min_clearance.is_some_and(|(c, t)| c == 0.01 && t == 0.0), "{:?}", rb.min_clearance);
    // One f64 a tick (the tick times), its vector at most doubled and copied on growth: 24 bytes a tick.
    assert!(
        review_b <= review_a + 24 * more + slack,
        "review: {review_a} B at {short} ticks, {review_b} B at {long} ticks"
    );

    // The CSV keeps its columns only.
    let (csv_a, _) = peak(|| wholearm::review::write_csv(&a, &dir.join("csv-a")).unwrap());
    let (csv_b, _) = peak(|| wholearm::review::write_csv(&b, &dir.join("csv-b")).unwrap());
    assert!(csv_b <= csv_a + slack, "csv: {csv_a} B at {short} ticks, {csv_b} B at {long} ticks");
    let rows = std::fs::read_to_string(dir.join("csv-b/state.csv")).unwrap().lines().count();
    assert_eq!(rows, long as usize + 1);

    // The plots keep a few f64s a tick: time, 2 errors, clearance, penetration, tick time and 9 actuators; and of
    // the contact forces, their time, 3 obstacles, the objects' total and the largest segment force.
    let series = 6 + 9 + 6;
    let (fig_a, fa) = peak(|| wholearm::review::figures(&a).unwrap());
    let (fig_b, fb) = peak(|| wholearm::review::figures(&b).unwrap());
    assert_eq!((fa.ticks(), fb.ticks()), (short as usize, long as usize));
    assert_eq!((fa.contact_ticks(), fb.contact_ticks()), (short as usize, long as usize));
    assert!(
        fig_b <= fig_a + 24 * series * more + slack,
        "plots: {fig_a} B at {short} ticks, {fig_b} B at {long} ticks"
    );
    std::fs::remove_dir_all(&dir).ok();
}
