//! The C ABI as a C program sees it: examples/rt_loop.c compiled by the system C compiler against the static
//! library cargo built next to this test, and run for a thousand ticks at 500 Hz, must bring its simulated arm's
//! true tip (the model's, sagged) to the goal through the tip tracker it feeds wa_tick, with no error code from
//! any call; examples/planner_loop.c, where wholearm also plans an exploration, must go through its phases to
//! the end and reach the depth; examples/depth_loop.c must swap in a sensor thread's point-cloud frames and stop
//! the arm at the wall they show.

use std::path::{Path, PathBuf};
use std::process::Command;

/// target/<profile>/deps: where cargo writes the crate's libraries as it builds them for this test (the copies one
/// level up are only refreshed by `cargo build`).
fn library_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent().expect("target/<profile>/deps/<test>").to_path_buf()
}

/// Compiles examples/`name`.c against the static library; returns the executable.
fn compile(name: &str) -> PathBuf {
    compile_with(name, &[], name)
}

/// Compiles examples/`name`.c with the preprocessor `defines` into `exe_name`.
fn compile_with(name: &str, defines: &[&str], exe_name: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lib = library_dir().join("libwholearm_ffi.a");
    assert!(lib.exists(), "{} was not built (the crate's staticlib)", lib.display());
    let exe = Path::new(env!("CARGO_TARGET_TMPDIR")).join(exe_name);
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let build = Command::new(&cc)
        .args(["-O2", "-std=c11", "-Wall", "-Wextra", "-Werror"])
        .args(defines.iter().map(|d| format!("-D{d}")))
        .arg(root.join(format!("examples/{name}.c")))
        .arg("-I")
        .arg(root.join("include"))
        .arg(&lib)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("running the C compiler `{cc}`: {e}"));
    assert!(build.status.success(), "cc failed on {name}.c:\n{}", String::from_utf8_lossy(&build.stderr));
    exe
}

/// Compiles examples/`name`.c and runs it from the repository root with `args`: (the compiled program, its
/// exit status, stdout, stderr).
fn run_example(name: &str, args: &[&str]) -> (PathBuf, std::process::ExitStatus, String, String) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let exe = compile(name);
    let run =
        Command::new(&exe).current_dir(root).args(args).output().unwrap_or_else(|e| panic!("running {name}: {e}"));
    let (stdout, stderr) =
        (String::from_utf8_lossy(&run.stdout).into_owned(), String::from_utf8_lossy(&run.stderr).into_owned());
    (exe, run.status, stdout, stderr)
}

#[test]
fn the_c_example_loop_links_runs_and_converges() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (exe, status, stdout, stderr) = run_example("rt_loop", &["scenarios/robots/octarm.toml", "1000", "500"]);
    assert!(status.success(), "rt_loop failed ({:?}):\n{stdout}\n{stderr}", status.code());
    assert!(stdout.contains("errors 0"), "{stdout}");
    let figure = |prefix: &str| -> f64 {
        stdout
            .lines()
            .find_map(|l| l.strip_prefix(prefix))
            .and_then(|l| l.split(" m").next())
            .and_then(|l| l.parse().ok())
            .unwrap_or_else(|| panic!("no {prefix} in:\n{stdout}"))
    };
    // The true tip converges although the model alone misses the goal by centimetres, because the controller
    // measured that sag from the tracker's delayed samples.
    let (error, sag, estimated) =
        (figure("final tip error "), figure("sag at the goal "), figure("estimated model error "));
    assert!(error < 0.002 && sag > 0.01, "final tip error {error} m, sag {sag} m\n{stdout}");
    assert!((estimated - sag).abs() < 0.001, "estimated {estimated} m of a sag of {sag} m\n{stdout}");
    assert!(stdout.lines().filter(|l| l.contains("true tip error")).count() == 10, "{stdout}");

    // A robot that does not load is reported by text, with exit status 2.
    let bad = Command::new(&exe).current_dir(root).arg("no/such/robot.toml").output().expect("running rt_loop");
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("no/such/robot.toml"));
}

/// The same loop with a live view (the library built with the `live` feature, the header's WHOLEARM_LIVE part):
/// it serves, still converges, and says how many ticks its view dropped; compiled without the define, `--live` is
/// refused with a reason.
#[test]
fn the_c_example_loop_serves_itself_live() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let exe = compile_with("rt_loop", &["WHOLEARM_LIVE"], "rt_loop_live");
    let args = ["scenarios/robots/octarm.toml", "1000", "500", "--live", "127.0.0.1:0"];
    let run = Command::new(&exe).current_dir(root).args(args).output().expect("running rt_loop_live");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&run.stderr));
    assert!(stdout.contains("live view at port ") && stdout.contains("ticks dropped at its queue"), "{stdout}");
    assert!(stdout.contains("errors 0"), "{stdout}");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let busy = Command::new(&exe).current_dir(root).args([args[0], "10", "500", "--live", &addr]).output().unwrap();
    assert_eq!(busy.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&busy.stderr).contains(&addr), "{}", String::from_utf8_lossy(&busy.stderr));
    let plain = compile_with("rt_loop", &[], "rt_loop_plain");
    let refused = Command::new(&plain).current_dir(root).args(args).output().unwrap();
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("WHOLEARM_LIVE"));
}

#[test]
fn the_c_planner_loop_explores_the_hole_to_the_end() {
    let (_, status, stdout, stderr) = run_example("planner_loop", &[]);
    assert!(status.success(), "planner_loop failed ({:?}):\n{stdout}\n{stderr}", status.code());
    assert!(stdout.contains("reach 3 m away: cannot do: the target is 3.0000 m from the base"), "{stdout}");
    for phase in ["align", "insert", "dwell", "retract", "done"] {
        assert!(stdout.lines().any(|l| l.ends_with(&format!("  {phase}"))), "no {phase} in:\n{stdout}");
    }
    assert!(stdout.contains("errors 0") && stdout.lines().last() == Some("explored"), "{stdout}");
}

/// examples/depth_loop.c: a sensor thread fills point-cloud frames that the control loop swaps in between ticks
/// (never waiting for the sensor); the arm sent to a target behind the seen wall stops at it, keeping the safe
/// distance from the points, with no error code from any call.
#[test]
fn the_c_depth_loop_swaps_frames_from_a_sensor_thread_and_stops_at_the_wall() {
    let (_, status, stdout, stderr) = run_example("depth_loop", &["scenarios/robots/octarm.toml", "2500"]);
    assert!(status.success(), "depth_loop failed ({:?}):\n{stdout}\n{stderr}", status.code());
    assert!(stdout.contains("errors 0"), "{stdout}");
}
