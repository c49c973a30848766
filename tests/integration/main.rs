//! Integration tests, one binary with a module per claim family (shared helpers in `common`).

mod actuation;
mod bounds;
mod cli;
mod clutter;
mod common;
mod compliant;
mod contact_bound;
mod control;
mod ffi;
mod ffi_planner;
mod ffi_sensors;
mod grasps;
mod jacobians;
mod live;
mod logs;
mod pictures;
mod poses;
mod provenance;
mod robot_files;
mod scenarios;
mod sensing;
mod sensors;
mod signals;
mod sweeps;
