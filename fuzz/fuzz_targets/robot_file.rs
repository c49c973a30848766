//! Robot files: any text either loads or is an error; loading never panics, and a robot that loads has a home
//! state and a controller.
#![no_main]

use libfuzzer_sys::fuzz_target;
use wholearm::control::{Controller, ControllerConfig};
use wholearm::robot::Robot;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(robot) = Robot::from_toml(text, "fuzz.toml") {
        let _ = Controller::new(robot, ControllerConfig::default());
    }
});
