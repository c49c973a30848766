//! The simulation harness of wholearm: scenario files, task plans, the rapier scene that checks a run physically,
//! offline runs and their summaries, sweeps over many runs (sharded for a cluster), and the soak of the controller.
//!
//! ```text
//! scenario file ──scenario──▶ plan (phases → commands) ─┐
//!                      world ──▶ scene (rapier check) ◀──run──┴──▶ summary (wholearm-outcome), sweep
//!                                                        └──▶ log (wholearm-log)
//! ```
//!
//! * [`scenario`]: scenario files (robot, base, start, obstacles, graspable objects, task, criteria, families).
//! * [`plan`]: each task as phases of controller commands (reach; explore a hole; approach, wrap, lift, hold).
//! * [`scene`]: the rapier scene that checks a run: fixed obstacles, dynamic objects, the arm as kinematic capsules.
//! * [`run`]: an offline run of a scenario (with its injected faults) ending in a [`wholearm_outcome::Summary`];
//!   [`sweep`]: many runs, shards and merges.
//! * [`soak`]: millions of random ticks against the controller's guarantee.
//! * [`bench`]: the benchmark workloads behind `wholearm bench` and the criterion benches.
#![deny(missing_docs)]

pub mod bench;
pub mod plan;
pub mod run;
pub mod scenario;
pub mod scene;
pub mod soak;
pub mod sweep;
