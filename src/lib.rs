//! wholearm plans and controls the whole shape of multisection continuum robots: elephant-trunk and octopus-arm
//! manipulators whose sections bend and extend, driven by cables or pneumatic muscles.
//!
//! This crate is the command-line tool and a facade over the workspace, so that a Rust user who wants the whole
//! toolkit names one crate. Each module below is a crate of its own; a real-time user links only
//! [`wholearm_core`] (or, from C and C++, `wholearm-ffi`), without the physics engine, logging or plotting stacks.
//! ARCHITECTURE.md maps the crates and where each kind of change goes.
//!
//! | module | crate | what |
//! | --- | --- | --- |
//! | [`actuation`], [`kinematics`], [`robot`], [`world`], [`control`], [`file`], [`rng`], [`stats`] | `wholearm-core` | robot files, kinematics, actuation, obstacles, the control tick |
//! | [`ffi`] | `wholearm-ffi` | the C ABI (`include/wholearm.h`) |
//! | [`outcome`] | `wholearm-outcome` | what a run produces: tick views, summaries |
//! | [`log`], [`review`] | `wholearm-log` | MCAP logs for Foxglove, read back; review |
//! | [`plan`] | `wholearm-plan` | task descriptions and planners: reach, explore, grasp |
//! | [`scenario`], [`scenario_plan`], [`scene`], [`plant`], [`probe`], [`run`], [`sweep`], [`soak`], [`bench`] | `wholearm-sim` | scenario files, their plans, the rapier check, plants, probes, runs, sweeps, soak |
#![deny(missing_docs)]

pub use wholearm_core::{actuation, control, file, kinematics, rng, robot, stats, world};
pub use wholearm_ffi as ffi;
pub use wholearm_log as log;
pub use wholearm_log::{render, review};
pub use wholearm_outcome as outcome;
pub use wholearm_plan as plan;
/// The bridge from a scenario's task to a plan (wholearm-sim).
pub use wholearm_sim::plan as scenario_plan;
pub use wholearm_sim::{bench, plant, probe, run, scenario, scene, soak, sweep};
