//! Integration tests, one binary with a module per claim family (shared helpers in `common`).

mod actuation;
mod bounds;
mod cli;
mod common;
mod compliant;
mod control;
mod ffi;
mod ffi_planner;
mod grasps;
mod jacobians;
mod logs;
mod poses;
mod robot_files;
mod scenarios;
mod sensors;
mod signals;
mod sweeps;
