//! Records the commit this crate was built from, for every run's provenance (`wholearm_outcome::BUILD_COMMIT`):
//! `git describe --always --dirty --abbrev=12` of the repository, or "unknown" outside a git checkout (a packaged
//! crate). The script reruns when HEAD, a branch, the index or any source file of the workspace changes, so a
//! binary built from edited sources says `-dirty`.

use std::path::Path;
use std::process::Command;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for watched in [".git/HEAD", ".git/index", ".git/refs", "src", "crates", "Cargo.toml", "Cargo.lock"] {
        let path = root.join(watched);
        if path.exists() {
            println!("cargo:rerun-if-changed={}", path.display());
        }
    }
    let described = Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12", "--exclude", "*"])
        .current_dir(&root)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty());
    println!("cargo:rustc-env=WHOLEARM_BUILD_COMMIT={}", described.as_deref().unwrap_or("unknown"));
}
