//! Claims about the pictures `wholearm review --plot` draws of a run's scene from its log alone: three views of
//! the scene at the first 3-D frame of each phase and of the final state, the run as an animation of at most a
//! hundred frames spread over it, the object's rise beside the time series; a log cut short still gives pictures
//! of what it holds, and a file that is not a log is an error naming it, never a panic. The logs are synthetic
//! (written through the recorder, without physics), so each test takes a second or two.

use nalgebra::{Isometry3, Vector3};
use wholearm::kinematics::Shape;
use wholearm::log::record::ContactRecord;
use wholearm::log::{Recorder, TickRecord};
use wholearm::render;
use wholearm::world::{GraspObject, Obstacle, ObstacleShape};

use crate::common::{TempDir, wholearm_in};
use crate::logs::synthetic_setup;

/// The phases of [`grasp_log`], each for a third of the run.
const PHASES: [&str; 3] = ["approach", "wrap", "lift"];

/// A synthetic grasp of `ticks` ticks at 500 Hz (3-D frames every 10): the OctArm, upright at the origin, bends
/// toward a can on a table (approach), curls its distal sections around it (wrap) and the can rises 5 cm while
/// it is squeezed (lift). The number of 3-D frames written.
fn grasp_log(path: &std::path::Path, ticks: usize) -> usize {
    let at = |x: f64, y: f64, z: f64| Isometry3::translation(x, y, z);
    let table = Obstacle {
        name: "table".into(),
        shape: ObstacleShape::Box { half_extents: Vector3::new(0.15, 0.15, 0.1) },
        pose: at(0.35, 0.0, 0.1),
    };
    let can = Obstacle {
        name: "can".into(),
        shape: ObstacleShape::Cylinder { radius: 0.04, half_length: 0.06 },
        pose: at(0.35, 0.0, 0.26),
    };
    let setup = wholearm::log::LogSetup {
        obstacles: vec![table],
        objects: vec![GraspObject { body: can.clone(), mass: 0.2, friction: 0.8 }],
        ..synthetic_setup(path, "synthetic-grasp")
    };
    let home = setup.robot.home_shapes();
    let recorder = Recorder::start(setup).unwrap();
    let mut frames = 0;
    for k in 0..ticks {
        let f = k as f64 / ticks as f64;
        let phase = PHASES[(3 * k / ticks).min(2)];
        let (bend, curl, rise) = ((3.0 * f).min(1.0), (3.0 * f - 1.0).clamp(0.0, 1.0), (3.0 * f - 2.0).clamp(0.0, 1.0));
        let mut shapes = [Shape::default(); wholearm::robot::file::MAX_SECTIONS];
        for (i, h) in home.iter().enumerate() {
            let kx = if i == 0 { 1.5 * bend } else { 6.0 * curl };
            shapes[i] = Shape { s: h.s, kx, ky: 0.0 };
        }
        let mut objects = [Isometry3::identity(); wholearm::log::record::MAX_OBJECTS];
        objects[0] = at(0.35, 0.0, 0.26 + 0.05 * rise);
        let contact = ContactRecord { objects_len: 1, object_total: 20.0 * curl, ..ContactRecord::default() };
        let record = TickRecord {
            t: 0.002 * (k + 1) as f64,
            phase,
            n: home.len(),
            shapes,
            objects_len: 1,
            objects,
            contact,
            ..TickRecord::default()
        };
        recorder.record(&record);
        frames += usize::from(k % 10 == 0);
    }
    recorder.finish(None).unwrap();
    frames
}

/// The frames the animation of a run of `n` 3-D frames has: every s-th from the first, s the smallest power of two
/// that keeps at most 99, and the last.
fn animation_frames(n: usize) -> usize {
    let s = (0..).map(|k| 1usize << k).find(|s| n.div_ceil(*s) <= 99).unwrap();
    n.div_ceil(s) + usize::from(!(n - 1).is_multiple_of(s))
}

/// The frames of a GIF and its size.
fn gif(path: &std::path::Path) -> (usize, (u32, u32)) {
    let mut d = gif::DecodeOptions::new().read_info(std::fs::File::open(path).unwrap()).unwrap();
    let size = (u32::from(d.width()), u32::from(d.height()));
    let mut frames = 0;
    while d.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    (frames, size)
}

/// The files `review` says it wrote.
fn wrote(out: &str) -> Vec<String> {
    out.lines()
        .filter_map(|l| l.trim().strip_prefix("wrote "))
        .map(|p| p.rsplit('/').next().unwrap().to_string())
        .collect()
}

/// Pixels of a PNG that pass `test`.
fn count(path: &std::path::Path, test: impl Fn([u8; 3]) -> bool) -> usize {
    image::open(path).unwrap().to_rgb8().pixels().filter(|p| test(p.0)).count()
}

/// Blue, as the objects are drawn (0.2, 0.6, 0.9), however shaded.
fn blue(p: [u8; 3]) -> bool {
    p[2] > p[1] && p[1] > p[0] && p[2] > p[0] + 60
}

#[test]
fn review_pictures_each_phase_the_final_state_and_the_run() {
    let t = TempDir::new("pictures");
    let log = t.path("log.mcap");
    let frames = grasp_log(&log, 1500);
    assert_eq!(frames, 150);
    let (code, out, err) = wholearm_in(&t.0, &["review", &t.str("log.mcap"), "--plot", &t.str("plots")]);
    assert_eq!(code, 0, "{out}{err}");
    let files = wrote(&out);
    let scenes: Vec<&String> = files.iter().filter(|f| f.starts_with("scene-")).collect();
    assert_eq!(
        scenes,
        ["scene-01-approach.png", "scene-02-wrap.png", "scene-03-lift.png", "scene-04-final.png"],
        "{out}"
    );
    assert!(files.contains(&"object.png".to_string()) && files.contains(&"run.gif".to_string()), "{out}");
    let scene = |n: &str| t.path(&format!("plots/{n}"));
    for s in &scenes {
        let png = image::open(scene(s)).unwrap();
        assert_eq!((png.width(), png.height()), (1500, 500), "{s}");
        assert!(count(&scene(s), blue) > 500, "{s}: the can shows in the three views");
    }
    // Each picture is its own state: the arm bends, curls, the can rises.
    let pixels = |n: &str| image::open(scene(n)).unwrap().to_rgb8().into_raw();
    for pair in scenes.windows(2) {
        assert_ne!(pixels(pair[0]), pixels(pair[1]), "{pair:?}");
    }
    // 150 frames: every other one (75) and the last.
    assert_eq!(gif(&scene("run.gif")), (animation_frames(150), (480, 360)));
    assert_eq!(animation_frames(150), 76);
    assert!(std::fs::metadata(scene("object.png")).unwrap().len() > 0);
}

/// The animation of a longer run is still at most a hundred frames, spread evenly from the first (a run of
/// 600 frames: every 8th, 75, and the last).
#[test]
fn a_longer_run_animates_in_at_most_a_hundred_frames() {
    let t = TempDir::new("pictures-long");
    let frames = grasp_log(&t.path("log.mcap"), 6000);
    let (code, out, err) = wholearm_in(&t.0, &["review", &t.str("log.mcap"), "--plot", &t.str("plots")]);
    assert_eq!(code, 0, "{out}{err}");
    let (n, _) = gif(&t.path("plots/run.gif"));
    assert_eq!((frames, n), (600, animation_frames(600)));
    assert!(n <= render::GIF_FRAMES && n == 76, "{n}");
}

/// A log cut short (a killed run) gives the pictures of what it holds, one cut before any 3-D frame a picture of
/// nothing; a file that is not a log is an error that names it. No panic either way.
#[test]
fn a_cut_log_gives_pictures_of_what_it_holds() {
    let t = TempDir::new("pictures-cut");
    grasp_log(&t.path("log.mcap"), 1500);
    let bytes = std::fs::read(t.path("log.mcap")).unwrap();
    for (name, keep) in [("half", bytes.len() / 2), ("start", 600)] {
        let cut = t.path(&format!("{name}.mcap"));
        std::fs::write(&cut, &bytes[..keep]).unwrap();
        let plots = t.str(&format!("{name}-plots"));
        let (code, out, err) = wholearm_in(&t.0, &["review", &cut.display().to_string(), "--plot", &plots]);
        assert_eq!(code, 0, "{name}: {out}{err}");
        assert!(out.contains("not finished"), "{out}");
        let files = wrote(&out);
        let last = files.iter().rfind(|f| f.starts_with("scene-")).unwrap();
        assert!(last.ends_with("-final.png"), "{files:?}");
        let (frames, _) = gif(&t.path(&format!("{name}-plots/run.gif")));
        assert!(frames >= 1, "{name}");
        if name == "half" {
            assert!(files.iter().any(|f| f == "scene-01-approach.png"), "{files:?}");
        }
    }
    std::fs::write(t.path("junk.mcap"), b"not a log at all").unwrap();
    let (code, out, err) = wholearm_in(&t.0, &["review", &t.str("junk.mcap"), "--plot", &t.str("junk-plots")]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains(&t.str("junk.mcap")) && !err.contains("panicked"), "{err}");
}
