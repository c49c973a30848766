//! The simulation harness of wholearm: scenario files, the bridge from a scenario to a task plan, the rapier scene
//! that checks a run physically, plants, probes, offline runs and their summaries, sweeps over many runs (sharded
//! for a cluster), and the soak of the controller.
//!
//! A run is a loop over replaceable parts that meet at traits:
//!
//! ```text
//! scenario file ──scenario──▶ plan::TaskSpec ──▶ wholearm_plan::Planner ──▶ Plan (phases → Command each tick)
//!                                                                            │
//!             Plant (IdealPlant, Faulty<P>) ◀── rates ── Controller ◀────────┘
//!                 │ readings ─────────────────────────────▲
//!                 └─▶ scene (rapier check) ─▶ Probe (measurements, criteria) ─▶ Summary (wholearm-outcome), log
//! ```
//!
//! * [`scenario`]: scenario files (robot, base, start, obstacles, graspable objects, task, criteria, faults,
//!   families).
//! * [`plan`]: a scenario's task as a [`wholearm_plan`] task description, and the plan for it.
//! * [`scene`]: the rapier scene that checks a run: fixed obstacles, dynamic objects, the arm as kinematic capsules.
//! * [`sensors`]: the sensors on the arm (a tip tracker, a shape sensor), sampling its true shape with their noise,
//!   latency and silences.
//! * [`plant`]: what the rates drive ([`plant::Plant`]): the ideal actuators, and the scenario's faults as a
//!   wrapper around any plant.
//! * [`probe`]: per task, what a run measures each tick and the criteria it is judged by; the safety criteria
//!   every run shares.
//! * [`run`]: an offline run of a scenario ending in a [`wholearm_outcome::Summary`], stopped early by a
//!   [`run::Cancel`] token; [`sweep`]: many runs, shards and merges.
//! * [`soak`]: millions of random ticks against the controller's guarantee, on the same ideal plant.
//! * [`bench`](mod@bench): the benchmark workloads behind `wholearm bench` and the criterion benches.
#![deny(missing_docs)]

pub mod bench;
pub mod plan;
pub mod plant;
pub mod probe;
pub mod run;
pub mod scenario;
pub mod scene;
pub mod sensors;
pub mod soak;
pub mod sweep;
