//! Claims (issue 11): every input size is bounded with a clear error (input files, `fk --samples`, obstacles per
//! set and per `wa_set_obstacles`, a scenario's duration × rate); every file error keeps the OS's reason, on the
//! command line and in the C ABI's error text; configurations that cannot work are refused at creation, naming the
//! field and the value; errors show values as the file writes them, at the field's own line; and a `wa_tick`
//! refused before the controller ran leaves no earlier tick's faults in the diagnostics.

use std::ffi::{CStr, CString, c_char};
use std::process::Command;
use std::ptr::{null, null_mut};

use wholearm::ffi::*;
use wholearm::scenario::Scenario;

use crate::common::{ROBOTS, TempDir, scenario_copy};

const OCTARM: &str = "scenarios/robots/octarm.toml";

fn wholearm(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_wholearm")).args(args).output().expect("run wholearm");
    (out.status.code().unwrap_or(-1), String::from_utf8(out.stderr).unwrap())
}

fn creation_error() -> String {
    let mut buf = [0 as c_char; 1024];
    unsafe { wa_last_error(null(), buf.as_mut_ptr(), buf.len()) };
    unsafe { CStr::from_ptr(buf.as_ptr()) }.to_string_lossy().into_owned()
}

fn handle_error(c: *const WaController) -> String {
    let mut buf = [0 as c_char; 512];
    unsafe { wa_last_error(c, buf.as_mut_ptr(), buf.len()) };
    unsafe { CStr::from_ptr(buf.as_ptr()) }.to_string_lossy().into_owned()
}

/// The shipped reach-pillar scenario written to `dir` as `name`, with `from` replaced by `to`.
fn reach_pillar(dir: &TempDir, name: &str, from: &str, to: &str) -> std::path::PathBuf {
    let path = dir.path(name);
    scenario_copy("reach-pillar.toml", &path, &[(from, to)]);
    path
}

#[test]
fn fk_samples_are_bounded() {
    let shape = "0.35,0,0;0.3,0,0";
    for bad in ["0", "100000000"] {
        let (code, err) = wholearm(&["fk", "--robot", ROBOTS[0], "--shape", shape, "--samples", bad]);
        assert_eq!(code, 2, "--samples {bad}: {err}");
        assert!(err.contains(&format!("'{bad}' for '--samples")) && err.contains("from 1 to 10000"), "{err}");
    }
    let (code, err) = wholearm(&["fk", "--robot", ROBOTS[0], "--shape", shape, "--samples", "10000"]);
    assert_eq!(code, 0, "{err}");
}

/// An endless robot file is an error naming the file and the limit; an unreadable one gives the OS's reason, once.
#[test]
fn input_files_are_read_with_a_limit_and_keep_the_os_reason() {
    let (code, err) = wholearm(&["fk", "--robot", "/dev/zero", "--shape", "0.3,0,0"]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(
        err.trim_end(),
        "error: /dev/zero: the file is larger than 16777216 bytes (the most an input file may be)"
    );
    let (code, err) = wholearm(&["fk", "--robot", "no/such/robot.toml", "--shape", "0.3,0,0"]);
    assert_eq!(code, 1);
    assert!(err.contains("no/such/robot.toml: cannot read the file: No such file or directory"), "{err}");
    assert_eq!(err.matches("No such file").count(), 1, "the reason once: {err}");
    let (code, err) = wholearm(&["run", "/dev/zero"]);
    assert_eq!(code, 1);
    assert!(err.contains("/dev/zero: the file is larger than 16777216 bytes"), "{err}");
}

#[test]
fn the_c_abi_file_error_keeps_the_os_reason() {
    let mut c = null_mut();
    for (path, reason) in [
        ("no/such/robot.toml", "No such file or directory"),
        ("/dev/zero", "larger than 16777216 bytes"),
        ("/", "Is a directory"),
    ] {
        let p = CString::new(path).unwrap();
        assert_eq!(unsafe { wa_controller_new(WA_ABI_VERSION, p.as_ptr(), null(), &mut c) }, WA_ERR_ROBOT, "{path}");
        let e = creation_error();
        assert!(e.starts_with(path) && e.contains(reason), "{path}: {e}");
    }
}

fn sphere(x: f64) -> WaObstacle {
    WaObstacle {
        kind: WA_SPHERE,
        dims: [0.01, 0.0, 0.0],
        pose: WaPose { position: [x, 1.0, 0.0], quaternion: [0.0, 0.0, 0.0, 1.0] },
        ..WaObstacle::default()
    }
}

fn controller(config: Option<&WaConfig>) -> Result<*mut WaController, (i32, String)> {
    let path = CString::new(OCTARM).unwrap();
    let mut c = null_mut();
    let config = config.map_or(null(), |c| c as *const WaConfig);
    match unsafe { wa_controller_new(WA_ABI_VERSION, path.as_ptr(), config, &mut c) } {
        WA_OK => Ok(c),
        code => Err((code, creation_error())),
    }
}

/// `wa_set_obstacles` takes at most `WA_MAX_OBSTACLES`; beyond, `WA_ERR_SIZE` with a text, and the set is kept.
#[test]
fn the_c_abi_obstacle_count_is_bounded() {
    let c = controller(None).unwrap();
    // Spheres on a 1000 × 1000 grid 10 cm apart (within the ±10 km every position must be in).
    let many: Vec<WaObstacle> = (0..=WA_MAX_OBSTACLES as usize)
        .map(|i| {
            let mut s = sphere((i % 1000) as f64 * 0.1);
            s.pose.position[1] = 1.0 + (i / 1000) as f64 * 0.1;
            s
        })
        .collect();
    let max = WA_MAX_OBSTACLES as usize;
    assert_eq!(unsafe { wa_set_obstacles(c, many.as_ptr(), max) }, WA_OK);
    assert_eq!(unsafe { wa_set_obstacles(c, many.as_ptr(), max + 1) }, WA_ERR_SIZE);
    assert_eq!(handle_error(c), "obstacles: count = 1000001, at most WA_MAX_OBSTACLES = 1000000");
    // The set of a million is still there: the last one can be moved, one more cannot.
    let pose = many[0].pose;
    assert_eq!(unsafe { wa_set_obstacle_pose(c, max - 1, &pose, null()) }, WA_OK);
    assert_eq!(unsafe { wa_set_obstacle_pose(c, max, &pose, null()) }, WA_ERR_SIZE);
    // A huge count (a caller's bug) is refused before anything is read.
    assert_eq!(unsafe { wa_set_obstacles(c, many.as_ptr(), usize::MAX) }, WA_ERR_SIZE);
    unsafe { wa_controller_free(c) };
}

/// Configurations that cannot work are refused at creation with the C field's name and the value.
#[test]
fn the_c_abi_refuses_configurations_that_cannot_work() {
    let config = WaConfig { max_period: 1e-9, ..WaConfig::default() };
    let (code, e) = controller(Some(&config)).unwrap_err();
    assert_eq!(code, WA_ERR_CONFIG);
    assert!(e.contains("max_period = 1e-9") && e.contains("1e-6"), "{e}");
    assert!(!e.contains("monitor."), "the C name: {e}");
    let config = WaConfig { fallback_hold: 7, ..WaConfig::default() };
    let (code, e) = controller(Some(&config)).unwrap_err();
    assert_eq!((code, e.as_str()), (WA_ERR_CONFIG, "WaConfig.fallback_hold = 7 must be 0 or 1"));
    let config = WaConfig { influence_distance: 0.001, ..WaConfig::default() };
    let (code, e) = controller(Some(&config)).unwrap_err();
    assert_eq!(code, WA_ERR_CONFIG);
    assert!(e.starts_with("WaConfig: influence_distance = 0.001"), "{e}");
    // The shortest period itself is a valid longest period.
    let config = WaConfig { max_period: 1e-6, ..WaConfig::default() };
    unsafe { wa_controller_free(controller(Some(&config)).unwrap()) };
}

/// After a tick refused for its sizes, the diagnostics carry that tick's code and no earlier tick's faults.
#[test]
fn a_size_error_tick_clears_the_diagnostics() {
    let c = controller(None).unwrap();
    let m = unsafe { wa_actuator_count(c) } as usize;
    let mut q = vec![0.0; m];
    unsafe { wa_home_actuators(c, q.as_mut_ptr(), m) };
    // An obstacle through the base section: the tick reports penetration.
    let inside = WaObstacle {
        kind: WA_BOX,
        dims: [0.04, 0.04, 0.04],
        pose: WaPose { position: [0.0, 0.0, 0.1], quaternion: [0.0, 0.0, 0.0, 1.0] },
        ..WaObstacle::default()
    };
    assert_eq!(unsafe { wa_set_obstacles(c, &inside, 1) }, WA_OK);
    let (mut rates, mut d) = (vec![0.0; m], WaDiagnostics::default());
    let code = unsafe { wa_tick(c, q.as_ptr(), m, 0.0, 0.002, 0.002, std::ptr::null(), rates.as_mut_ptr(), m, &mut d) };
    assert!(code >= 0, "{code}");
    assert_ne!(d.faults & WA_FAULT_PENETRATION, 0, "the set-up tick should see the penetration");
    assert!(d.near_pairs > 0);
    // Too few measured values: WA_ERR_SIZE, and the diagnostics say only that.
    let code =
        unsafe { wa_tick(c, q.as_ptr(), m - 1, 0.0, 0.002, 0.002, std::ptr::null(), rates.as_mut_ptr(), m, &mut d) };
    assert_eq!(code, WA_ERR_SIZE);
    assert_eq!((d.status, d.faults, d.near_pairs, d.collision_rows), (WA_ERR_SIZE, 0, 0, 0));
    assert!(handle_error(c).contains(&format!("{} given", m - 1)));
    assert!(rates.iter().all(|&r| r == 0.0));
    unsafe { wa_controller_free(c) };
}

#[test]
fn scenario_duration_times_rate_is_bounded() {
    let dir = TempDir::new("bounds-duration");
    let short = reach_pillar(&dir, "short.toml", "duration = 16.0", "duration = 1e-9");
    let e = Scenario::from_file(&short).unwrap_err().to_string();
    assert!(
        e.ends_with(":7: duration = 1e-9: is less than one tick at rate = 500.0 Hz (at least 0.002 s is needed)"),
        "{e}"
    );
    let long = reach_pillar(&dir, "long.toml", "rate = 500.0", "rate = 10000.0");
    let long_text = std::fs::read_to_string(&long).unwrap().replace("duration = 16.0", "duration = 3600.0");
    std::fs::write(&long, long_text).unwrap();
    let e = Scenario::from_file(&long).unwrap_err().to_string();
    assert!(e.contains("duration = 3600.0: × rate = 10000.0 Hz is 36000000 ticks; a run has at most 2000000"), "{e}");
    // One tick is enough.
    let one = reach_pillar(&dir, "one.toml", "duration = 16.0", "duration = 0.002");
    assert!(Scenario::from_file(&one).is_ok());
}

#[test]
fn scenario_obstacle_count_is_bounded() {
    let dir = TempDir::new("bounds-count");
    let ball = |i: usize| {
        format!("[[obstacles]]\nname = \"b{i}\"\nshape = \"sphere\"\nradius = 0.01\nposition = [{i}.0, 5.0, 0.0]\n")
    };
    // The shipped file's own obstacle plus MAX_OBSTACLES more.
    let max = wholearm::scenario::MAX_SCENARIO_BODIES;
    let many: String = (0..max).map(ball).collect();
    let path = reach_pillar(&dir, "many.toml", "[[obstacles]]", &format!("{many}\n[[obstacles]]"));
    let e = Scenario::from_file(&path).unwrap_err().to_string();
    let expected = format!("obstacles = {}: obstacles and objects together: at most {max}", max + 1);
    assert!(e.contains(&expected), "{e}");
}

/// The tester's three leaks and the wrong line, each as the file writes it now.
#[test]
fn messages_show_values_as_written_at_their_own_line() {
    let dir = TempDir::new("bounds-messages");
    let path = reach_pillar(
        &dir,
        "shapes.toml",
        "shapes = [[0.35, 0.0, 0.0], [0.35, 0.0, 0.0]]",
        "shapes = [[0.35, 1000000.0, 0.0], [0.35, 0.0, 0.0]]",
    );
    let e = Scenario::from_file(&path).unwrap_err().to_string();
    assert!(e.contains(":11: start.shapes = [[0.35, 1000000.0, 0.0], [0.35, 0.0, 0.0]]: "), "{e}");
    assert!(!e.contains("Some("), "{e}");
    // A 1e-12 radius: at the radius line (16), with the one size rule of every obstacle.
    let path = reach_pillar(&dir, "radius.toml", "radius = 0.025", "radius = 1e-12");
    let e = Scenario::from_file(&path).unwrap_err().to_string();
    assert!(e.ends_with(":16: obstacles[0].radius = 1e-12: must be between 1e-6 and 10000.0 m"), "{e}");
    let path = reach_pillar(&dir, "huge.toml", "radius = 0.025", "radius = 20000.0");
    let e = Scenario::from_file(&path).unwrap_err().to_string();
    assert!(e.ends_with(":16: obstacles[0].radius = 20000.0: must be between 1e-6 and 10000.0 m"), "{e}");
    // A field that does not apply: its value as written, not "present".
    let path = reach_pillar(&dir, "mass.toml", "half_length = 0.225", "half_length = 0.225\nmass = 2.5");
    let e = Scenario::from_file(&path).unwrap_err().to_string();
    assert!(e.ends_with(":18: obstacles[0].mass = 2.5: applies to objects only"), "{e}");
    // A family range that is not two numbers: TOML, not toml's debug form.
    let family = "[family]\ncount = 2\nseed = 1\n[family.vary]\n\"obstacles[0].radius\" = [0.45, \"x\"]\n";
    let path = reach_pillar(&dir, "family.toml", "[task]", &format!("{family}\n[task]"));
    let e = Scenario::from_file(&path).unwrap_err().to_string();
    assert!(e.contains(": family.vary.\"obstacles[0].radius\" = [0.45, \"x\"]: must be [min, max]"), "{e}");
    assert!(!e.contains("Array(") && !e.contains("Float("), "{e}");
    let line = e.split(':').nth(1).unwrap();
    assert_eq!(line, "24", "the range's own line: {e}");
    // A robot's field of the other drive: its value as written, not "present".
    let robot = std::fs::read_to_string(OCTARM).unwrap().replacen(
        "max_curvature = 6.0",
        "max_curvature = 6.0\ncable_rate = 0.1",
        1,
    );
    let e = wholearm::robot::Robot::from_toml(&robot, "r.toml").unwrap_err().to_string();
    assert!(e.contains("sections[0].cable_rate = 0.1: does not apply to a pneumatic robot"), "{e}");
    assert!(!e.contains("\"present\""), "{e}");
}
