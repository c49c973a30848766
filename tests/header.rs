//! The checked-in C header must be what cbindgen makes of crates/ffi/src/lib.rs today: a stale header is a silent ABI
//! mismatch for every C caller. `WHOLEARM_BLESS=1 cargo test --test header` rewrites it.

use std::path::Path;

#[test]
fn the_checked_in_header_is_current() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(root.join("cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(root.join("crates/ffi/src/lib.rs"))
        .generate()
        .expect("cbindgen parses crates/ffi/src/lib.rs");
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
    // Every exported function is in it.
    let source = std::fs::read_to_string(root.join("crates/ffi/src/lib.rs")).unwrap();
    for line in source.lines().filter(|l| l.contains("extern \"C\" fn ")) {
        let name = line.split("fn ").nth(1).unwrap().split('(').next().unwrap();
        assert!(generated.contains(&format!("{name}(")), "{name} missing from the header");
    }
}
