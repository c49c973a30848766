//! wholearm plans and controls the whole shape of multisection continuum robots: elephant-trunk and octopus-arm
//! manipulators whose sections bend and extend, driven by cables or pneumatic muscles.
//!
//! # The pipeline
//!
//! A robot file goes through one module per step:
//!
//! ```text
//! robot file ──robot──▶ Robot { sections, drive, limits }
//! measured q ──actuation (f2)──▶ shapes (s, κx, κy) ──kinematics (f1, chain)──▶ poses, Jacobians
//!            ──control (monitor: faults; QP: tasks, limits, collisions vs world)──▶ safe actuator rates q̇
//!            (Rust: control::Controller::tick; C and C++: ffi, include/wholearm.h)
//! scenario file ──scenario──▶ plan (phases → commands) ─┐
//!                      world ──▶ scene (rapier check) ◀──run──┴──▶ summary, sweep
//!                                                        └──▶ log (MCAP) ──▶ review, Foxglove
//! ```
//!
//! * [`robot`]: loads and validates a robot file; [`robot::ArmState`] evaluates the whole chain at one state.
//! * [`actuation`]: actuator values ↔ section shapes, for cables ([`actuation::TendonDrive`], with distal cables
//!   routed through proximal sections) and McKibben actuators ([`actuation::PneumaticDrive`]).
//! * [`kinematics`]: constant-curvature sections, their composition, the 6 × 3n Jacobian of any backbone point,
//!   and sampling of the body into capsules.
//! * [`world`]: obstacles and the signed distances between them and the arm's capsules (parry).
//! * [`control`]: the per-tick quadratic program over actuator rates, solved by Clarabel, with task ingredients,
//!   travel, rate and shape limits, singularity damping, collision constraints and a safe fallback; its fault
//!   monitor ([`control::monitor`]) reports stalled actuators, late ticks and inconsistent measurements.
//! * [`ffi`]: the controller behind a C ABI (`wa_*`), for control loops in C and C++.
//! * [`soak`]: millions of random ticks against the controller's guarantee.
//! * [`scenario`]: scenario files (robot, base, start, obstacles, graspable objects, task, criteria, families).
//! * [`plan`]: each task as phases of controller commands (reach; explore a hole; approach, wrap, lift, hold).
//! * [`scene`]: the rapier scene that checks a run: fixed obstacles, dynamic objects, the arm as kinematic capsules.
//! * [`run`]: an offline run of a scenario (with its injected faults) and its [`run::Summary`]; [`sweep`]: many
//!   runs, shards and merges.
//! * [`log`]: MCAP logs of runs for Foxglove (written off the control thread), read back with their own schemas;
//!   [`review`]: a run's summary, CSV and plots from its log alone.
//! * [`bench`]: the benchmark workloads behind `wholearm bench` and the criterion benches.
//! * [`file`]: the input-file error every loader returns (file, line, field, value).
//!
//! The kinematics follow Jones & Walker, "Kinematics for Multisection Continuum Robots" (IEEE T-RO 2006), rewritten
//! in curvature components so that every formula and derivative is exact and finite through the straight
//! configuration, where the paper's expressions divide by zero.
//!
//! # Example
//!
//! ```
//! use wholearm::kinematics::{BackbonePoint, Shape};
//! use wholearm::robot::{ArmState, Robot};
//!
//! let robot = Robot::from_file("scenarios/robots/air-octor.toml")?;
//! let mut state = ArmState::new(&robot)?;
//! // Bend the first section toward +x, the second toward +y.
//! state.set_shapes(&robot, &[Shape::from_polar(0.35, 2.0, 0.0), Shape::from_polar(0.35, 2.0, 1.57)])?;
//! let cables = state.actuators().to_vec(); // motor-side cable lengths, m
//! let mut jacobian = nalgebra::Matrix6xX::zeros(0);
//! let tip = state.point_jacobian(BackbonePoint::tip(2), &mut jacobian); // 6 × 6: tip twist per cable rate
//! assert_eq!((cables.len(), jacobian.ncols()), (6, 6));
//! assert!(tip.translation.vector.x > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A control loop builds a [`control::Controller`] once and calls `tick` every period:
//!
//! ```
//! use wholearm::control::{Command, Controller, ControllerConfig, Input, PositionTarget, TipCommand};
//! use wholearm::robot::{ArmState, Robot};
//! use wholearm::world::ObstacleSet;
//!
//! let robot = Robot::from_file("scenarios/robots/octarm.toml")?;
//! let mut q = ArmState::new(&robot)?.actuators().to_vec(); // measured pressures, Pa
//! let mut controller = Controller::new(robot, ControllerConfig::default())?;
//! let mut out = controller.output();
//! let command = Command::tip(TipCommand::Position(PositionTarget::new(nalgebra::Vector3::new(0.2, 0.0, 0.9))));
//! let obstacles = ObstacleSet::new();
//! for _ in 0..500 {
//!     controller.tick(&Input::new(&q, 0.002, &command, &obstacles), &mut out);
//!     q.iter_mut().zip(&out.rates).for_each(|(q, r)| *q += r * 0.002); // the plant
//! }
//! assert!(out.diagnostics.errors.position < 0.2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Conventions
//!
//! SI units (m, rad, s, Pa), f64, right-handed frames. Each section's base frame has z along the backbone; φ is the
//! direction in its xy-plane toward which the section bends; tip frames are torsion-free
//! (R = Rz(φ) Ry(κs) Rz(−φ)); the three cables or actuators of a section sit at 90°, 210°, 330° plus the section's
//! offset. Jacobian rows are linear then angular velocity in the arm's base frame.
#![deny(missing_docs)]

pub mod actuation;
pub mod bench;
pub mod control;
pub mod ffi;
pub mod file;
pub mod kinematics;
pub mod log;
pub mod plan;
pub mod review;
pub mod robot;
pub mod run;
pub mod scenario;
pub mod scene;
pub mod soak;
pub mod sweep;
pub mod world;
