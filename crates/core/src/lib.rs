//! The core of wholearm: what a real-time control loop links. Robot files, the exact constant-curvature
//! kinematics of multisection continuum robots, their cable and pneumatic actuation, the world of obstacles, and
//! the per-tick quadratic program that turns a task into safe actuator rates. It depends on nalgebra, parry,
//! Clarabel, serde and toml only: no physics engine, logging, plotting, threads or command line (those sit in the
//! crates above, see ARCHITECTURE.md).
//!
//! # The pipeline
//!
//! ```text
//! robot file ──robot──▶ Robot { sections, drive, limits }
//! measured q ──actuation (f2)──▶ shapes (s, κx, κy) ──kinematics (f1, chain)──▶ poses, Jacobians
//!            ──control (monitor: faults; QP: tasks, limits, collisions vs world)──▶ safe actuator rates q̇
//! ```
//!
//! * [`robot`]: loads and validates a robot file; [`robot::ArmState`] evaluates the whole chain at one state.
//! * [`actuation`]: actuator values ↔ section shapes, for cables ([`actuation::TendonDrive`], with distal cables
//!   routed through proximal sections) and McKibben actuators ([`actuation::PneumaticDrive`]).
//! * [`kinematics`]: constant-curvature sections, their composition, the 6 × 3n Jacobian of any backbone point,
//!   and sampling of the body into capsules.
//! * [`world`]: obstacles, graspable objects, and the signed distances between them and the arm's capsules (parry).
//! * [`control`]: the per-tick quadratic program over actuator rates, solved by Clarabel, with task ingredients,
//!   travel, rate and shape limits, singularity damping, collision constraints and a safe fallback; its fault
//!   monitor ([`control::monitor`]) and the guarantee every tick keeps ([`control::guarantee`]).
//! * [`file`]: the input-file error every loader returns (file, line, field, value).
//! * [`rng`], [`stats`]: the seeded generator and the percentiles every crate above shares.
//!
//! The kinematics follow Jones & Walker, "Kinematics for Multisection Continuum Robots" (IEEE T-RO 2006), rewritten
//! in curvature components so that every formula and derivative is exact and finite through the straight
//! configuration, where the paper's expressions divide by zero.
//!
//! # Example
//!
//! ```
//! use wholearm_core::kinematics::{BackbonePoint, Shape};
//! use wholearm_core::robot::{ArmState, Robot};
//!
//! let robot = Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/air-octor.toml"))?;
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
//! use wholearm_core::control::{Command, Controller, ControllerConfig, Input, PositionTarget, TipCommand};
//! use wholearm_core::robot::{ArmState, Robot};
//! use wholearm_core::world::ObstacleSet;
//!
//! let robot = Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml"))?;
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
pub mod control;
pub mod file;
pub mod kinematics;
pub mod rng;
pub mod robot;
pub mod stats;
pub mod world;
