//! Scenario files: any text either loads or is an error naming the file; loading never panics. The scenario is
//! placed in scenarios/ so that its `robot = "robots/…"` resolves to a shipped robot.
#![no_main]

use libfuzzer_sys::fuzz_target;
use wholearm::scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/fuzz.toml");
    if let Err(e) = Scenario::from_toml(text, path) {
        assert!(e.to_string().contains("fuzz.toml"), "{e}");
    }
});
