//! The checked-in C header must be what cbindgen makes of the C ABI's sources (crates/ffi/src/*.rs: the controller in
//! lib.rs, the planners in planner.rs, which lib.rs declares) today: a stale header is a silent ABI mismatch for every
//! C caller.
//! `WHOLEARM_BLESS=1 cargo test --test header` rewrites it.

use std::path::Path;

#[test]
fn the_checked_in_header_is_current() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(root.join("cbindgen.toml")).expect("cbindgen.toml");
    // lib.rs only: cbindgen follows the modules it declares (`mod planner;`), and a file given as well would have
    // its functions declared twice.
    let dir = root.join("crates/ffi/src");
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(dir.join("lib.rs"))
        .generate()
        .expect("cbindgen parses crates/ffi/src");
    let mut generated = Vec::new();
    bindings.write(&mut generated);
    let generated = String::from_utf8(generated).expect("UTF-8 header");
    let path = root.join("include/wholearm.h");
    if std::env::var_os("WHOLEARM_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &generated).unwrap();
        return;
    }
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        checked_in == generated,
        "include/wholearm.h is stale (or missing): regenerate it with `WHOLEARM_BLESS=1 cargo test --test header` \
         and commit it"
    );
    // Every exported function of every source file of the C ABI is in it, once.
    let sources = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path());
    for path in sources.filter(|p| p.extension().is_some_and(|x| x == "rs")) {
        let source = std::fs::read_to_string(&path).unwrap();
        for line in source.lines().filter(|l| l.contains("extern \"C\" fn ")) {
            let name = line.split("fn ").nth(1).unwrap().split('(').next().unwrap();
            // Lines outside comments that name it as a whole word followed by its arguments.
            let declared = generated
                .lines()
                .filter(|l| !l.starts_with(" *") && l.contains(&format!("{name}(")))
                .filter(|l| l.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).any(|w| w == name))
                .count();
            assert!(declared == 1, "{name} ({}) declared {declared} times in the header", path.display());
        }
    }
}
