//! One controller tick on arbitrary numbers ([`wholearm::soak::ArbitraryTick`]): a shipped robot, measured values,
//! dt, elapsed, a tip command and up to three obstacles. The tick must not panic and its rates must be finite,
//! within the rate limits, and keep the travel. Crashes found here go to tests/fixtures/fuzz/tick/, which
//! `cargo test` replays.
#![no_main]

use std::cell::RefCell;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use wholearm::control::{Controller, ControllerConfig};
use wholearm::robot::Robot;
use wholearm::soak::ArbitraryTick;

fn robots() -> &'static [Robot] {
    static ROBOTS: OnceLock<Vec<Robot>> = OnceLock::new();
    ROBOTS.get_or_init(|| {
        ["air-octor", "octarm", "octarm4"]
            .iter()
            .map(|n| Robot::from_file(format!("{}/../scenarios/robots/{n}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap())
            .collect()
    })
}

thread_local! {
    /// One controller per robot, built once (setting up the QP solvers dominates otherwise); each input starts
    /// with the fault monitor's history cleared, so inputs stay independent.
    static CONTROLLERS: RefCell<Vec<Controller>> = RefCell::new(
        robots().iter().map(|r| Controller::new(r.clone(), ControllerConfig::default()).unwrap()).collect(),
    );
}

fuzz_target!(|data: &[u8]| {
    let tick = ArbitraryTick::from_bytes(data, robots());
    CONTROLLERS.with(|cache| {
        let mut cache = cache.borrow_mut();
        let controller = &mut cache[tick.robot];
        controller.reset_faults();
        if let Err(e) = tick.check(controller) {
            panic!("{e}");
        }
    });
});
