//! Nothing to build: the build script exists so that this crate's build-dependencies (syn's features for the
//! proc macros) count in the host's feature resolution (Cargo.toml says why).
fn main() {}
