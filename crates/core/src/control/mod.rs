//! The per-tick controller: a quadratic program over normalised actuator rates, solved by Clarabel every tick.
//!
//! With q the measured actuator values, r the rate limits and x = u/r the normalised rates (u = q̇), each tick
//! solves
//!
//! ```text
//! minimise   ½ Σ_k w_k² (J_k diag(r) x − v_k)²  +  ½ (λ² + ε) ‖x‖²  (+ posture)      (objective)
//! subject to lower ≤ x ≤ upper                                                        (limits: rate and travel)
//!            ∇g J_f2 diag(r) x ≤ γ (g_max − g)/dt                                    (limits: shape)
//!            −nᵀ J_a diag(r) x ≤ γ (d − d_safe)/dt  for every near capsule–obstacle pair (collision)
//! ```
//!
//! J_k are the chained Jacobians of the tasks ([`command`]: tip pose, position or twist, shape targets, backbone
//! points, posture), λ² the adaptive singularity damping ([`config::DampingConfig`]), and the constraint
//! ingredients live in [`limits`] and [`collision`]. [`qp`] holds the fixed-pattern Clarabel problems, one per
//! collision row count, and [`fallback`] what is sent when a solve fails. Whatever the solver returns, the rates
//! sent are clipped into the rate and travel box, so that guarantee does not depend on it. [`monitor`] compares each
//! measurement with the last command: it reports faults (stalled actuators, late ticks, inconsistent measurements,
//! violated travel or clearance) and holds stalled actuators and stretches the planning period after late ticks.
//!
//! The real-time API follows ruckig: [`Controller::new`] does every allocation and setup,
//! [`Controller::tick`] takes an [`Input`] and fills an [`Output`] allocated once by [`Controller::output`].

pub mod collision;
pub mod command;
pub mod config;
mod controller;
pub mod fallback;
pub mod guarantee;
pub mod limits;
pub mod monitor;
pub mod objective;
pub mod qp;
pub mod telemetry;
mod validate;

pub use command::{Command, PointTarget, PoseTarget, PositionTarget, Posture, ShapeTarget, TipCommand, TwistCommand};
pub use config::{CollisionConfig, ControllerConfig, DampingConfig, FallbackPolicy, LimitConfig, SolverConfig};
pub use controller::{
    ActiveConstraints, Controller, ControllerError, Diagnostics, FallbackReason, Input, InputFault, MIN_PERIOD, Output,
    Status,
};
pub use monitor::{FaultSet, MonitorConfig};
pub use qp::QpProblem;

/// Most actuators a controlled robot may have (three per section, eight sections).
pub const MAX_ACTUATORS: usize = 3 * crate::robot::file::MAX_SECTIONS;
