//! The per-tick controller: a quadratic program over normalised actuator rates, solved by Clarabel every tick.
//!
//! With q the measured actuator values, r the rate limits and x = u/r the normalised rates (u = q̇), each tick
//! solves
//!
//! ```text
//! minimise   ½ Σ_k w_k² (J_k diag(r) x − v_k)²  +  ½ (λ² + ε) ‖x‖²                   (tasks, damping)
//! subject to lower ≤ x ≤ upper                                                        (box: rate and travel)
//!            ∇g J_f2 diag(r) x ≤ γ (g_max − g)/dt                                    (shape limits)
//!            −nᵀ J_a diag(r) x ≤ γ (d − d_safe)/dt  for every near capsule–obstacle pair (collisions)
//! ```
//!
//! # Ingredients
//!
//! The problem is a list of ingredients over one [`ingredient::TickContext`] (the measured state, the rate scales,
//! the planning period, the configuration, the obstacles):
//!
//! * Tasks ([`task::Task`], one file each in [`task`], registered in [`task::TASKS`]), adding weighted least-squares
//!   rows to H and g in this order: [`task::TipPose`], [`task::TipPosition`], [`task::TipTwist`] (the tip,
//!   [`TipCommand`]), [`task::PointTargets`], [`task::ShapeTargets`], [`task::PostureTask`] and [`task::Pointing`]
//!   (the camera axis toward a direction or a point). Each checks its own part of the [`Command`]; the tip tasks'
//!   rows feed the adaptive singularity damping λ² ([`config::DampingConfig`], [`objective`]).
//! * Constraints ([`ingredient::Constraint`], registered in the controller's `constraints`), writing dense rows
//!   A x ≤ b, each declaring its row capacity when the controller is built: [`limits::ShapeLimits`] (kept: every
//!   row that can bind, 3 per section) and [`collision::Collisions`] (budgeted: the closest pairs, as many as the
//!   solver picked has rows left). The collision stage reads the obstacles through
//!   [`crate::world::ObstacleSource`].
//! * The box of rate and travel limits ([`limits::rate_box`]) is the solver's fixed first 2m rows, not an
//!   ingredient; whatever the solver returns, the rates sent are clipped into it, so that guarantee does not
//!   depend on the solver.
//!
//! A new task goes in a new file of [`task`] (its command type, check, rows and tests), with an optional field of
//! [`Command`] and a line in [`task::TASKS`]. A new constraint (a keep-out region, a joint coupling) is a type
//! implementing [`ingredient::Constraint`] in its own file and a line in the registry `constraints` of
//! controller.rs; its declared capacity is checked against the row ladder when the controller is built.
//!
//! [`qp`] holds the fixed-pattern Clarabel problems, one per entry of the row ladder, updated in place every tick,
//! and [`fallback`] what is sent when a solve fails. [`monitor`] compares each measurement with the last command:
//! it reports faults (stalled actuators, late ticks, inconsistent measurements, violated travel or clearance) and
//! holds stalled actuators and stretches the planning period after late ticks.
//!
//! # The tick
//!
//! validate (the input, each task's part of the command) → evaluate (the arm, the planning period, the box) →
//! assemble the objective (tasks, damping, scaling) → assemble the constraints (prepare, kept rows, the solver from
//! the ladder, budgeted rows) → solve (and relax once) → fallback and project → telemetry.
//!
//! The real-time API follows ruckig: [`Controller::new`] does every allocation and setup,
//! [`Controller::tick`] takes an [`Input`] and fills an [`Output`] allocated once by [`Controller::output`].

pub mod collision;
pub mod command;
pub mod config;
mod controller;
pub mod fallback;
pub mod guarantee;
pub mod ingredient;
pub mod limits;
pub mod monitor;
pub mod objective;
pub mod qp;
pub mod sensing;
pub mod task;
pub mod telemetry;
mod validate;

pub use command::{
    Aim, Command, PointTarget, PointingTarget, PoseTarget, PositionTarget, Posture, ShapeTarget, TipCommand,
    TwistCommand,
};
pub use config::{CollisionConfig, ControllerConfig, DampingConfig, FallbackPolicy, LimitConfig, SolverConfig};
pub use controller::{
    ActiveConstraints, Controller, ControllerError, Diagnostics, FallbackReason, Input, InputFault, MIN_PERIOD, Output,
    Status,
};
pub use ingredient::{Constraint, TickContext};
pub use monitor::{FaultSet, MonitorConfig};
pub use qp::QpProblem;
pub use sensing::{
    Estimate, MAX_SHAPE_POINTS, SensedPoint, SensingConfig, SensingReport, Sensors, ShapeReading, SilentPolicy,
    TipReading,
};
pub use task::Task;

/// Most actuators a controlled robot may have (three per section, eight sections).
pub const MAX_ACTUATORS: usize = 3 * crate::robot::file::MAX_SECTIONS;
