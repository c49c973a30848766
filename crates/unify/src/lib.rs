//! `wholearm-unify` has no code: it only asks for the features of shared dependencies that the test build and the
//! Python package's build must agree on, so that the second reuses the first's artefacts (Cargo.toml says why).
