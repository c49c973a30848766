//! Inputs the fuzz targets (fuzz/) once crashed on, replayed through the same decoding and checks: each must now
//! load or be rejected cleanly (files), or tick safely (ticks).

use std::path::Path;

use wholearm::control::{Controller, ControllerConfig};
use wholearm::robot::Robot;
use wholearm::soak::ArbitraryTick;

fn files(dir: &str) -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut out: Vec<_> =
        std::fs::read_dir(&dir).map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
    out.sort();
    out
}

#[test]
fn tick_crashes_found_by_fuzzing_now_tick_safely() {
    let robots: Vec<Robot> = ["air-octor", "octarm", "octarm4"]
        .iter()
        .map(|n| Robot::from_file(format!("scenarios/robots/{n}.toml")).unwrap())
        .collect();
    let inputs = files("tests/fixtures/fuzz/tick");
    assert!(!inputs.is_empty(), "the regression inputs are missing");
    for path in inputs {
        let tick = ArbitraryTick::from_bytes(&std::fs::read(&path).unwrap(), &robots);
        let mut controller = Controller::new(robots[tick.robot].clone(), ControllerConfig::default()).unwrap();
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| tick.check(&mut controller)));
        match result {
            Ok(Ok(())) => {}
            Ok(Err(e)) => panic!("{}: {e}", path.display()),
            Err(_) => panic!("{}: the tick panicked", path.display()),
        }
    }
}
