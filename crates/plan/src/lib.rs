//! Task planners of wholearm: what to ask the controller each tick so that the arm reaches a target, explores a
//! tunnel or grasps an object. The plan decides *what* to ask (tip, point and shape targets, recomputed every tick
//! from the current state); the controller's QP decides how, within the limits and around the obstacles.
//!
//! * [`task`]: the task descriptions, plain data in the world frame ([`ReachTask`], [`ExploreTask`],
//!   [`GraspTask`]), and [`TunnelFrame`], the one definition of depth along a tunnel.
//! * [`planner`]: the [`Planner`] trait (a task and the robot in, a [`Plan`] or [`CannotDo`] out, checked before
//!   the arm moves) and the [`Plan`] trait (an [`Observation`] in, the controller's `Command` and a [`Step`] out,
//!   once per tick).
//! * [`reach`], [`explore`], [`grasp`]: one planner per task, each with a documented `Config` whose defaults are
//!   the thresholds the shipped scenarios are tuned for.
//!
//! Nothing here depends on a physics engine, a scenario file or a loop: the simulation harness (wholearm-sim), a
//! user's Rust loop and the C ABI (`wa_planner_*`) drive the same plans.
//!
//! ```
//! use nalgebra::{Isometry3, Vector3};
//! use wholearm_core::control::{Command, TipCommand};
//! use wholearm_core::robot::{ArmState, Robot};
//! use wholearm_plan::{Observation, Phase, Plan, Planner, ReachPlanner, ReachTask};
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/air-octor.toml");
//! let robot = Robot::from_file(path).unwrap();
//! let state = ArmState::new(&robot).unwrap();
//! let task = ReachTask { base: Isometry3::identity(), position: Vector3::new(0.2, 0.1, 0.5), rotation: None, motion: None };
//! let mut plan = ReachPlanner::default().plan(&task, &robot).unwrap();
//! let mut command = Command::default();
//! // Once per tick, before the controller's tick:
//! let step = plan.update(&Observation { t: 0.0, state: &state, object: None, estimate: None }, &mut command);
//! assert_eq!(step.phase, Phase::Reach);
//! assert!(matches!(command.tip, TipCommand::Position(_)));
//!
//! // A target beyond the arm's length is refused before the arm moves.
//! let far = ReachTask { position: Vector3::new(0.0, 0.0, 5.0), ..task };
//! let refusal = ReachPlanner::default().plan(&far, &robot).unwrap_err();
//! assert!(refusal.to_string().starts_with("cannot do: the target is 5.0000 m from the base"));
//! ```
#![deny(missing_docs)]

mod arm;
pub mod explore;
pub mod grasp;
pub mod ik;
mod path;
pub mod planner;
pub mod reach;
mod sqp;
pub mod task;

pub use explore::{ExploreConfig, ExplorePlan, ExplorePlanner};
pub use grasp::{GraspConfig, GraspPlan, GraspPlanner, GraspReport};
pub use planner::{CannotDo, Decision, Observation, Phase, Plan, Planner, SearchReport, Step, TimedOut};
pub use reach::{OutOfReach, ReachConfig, ReachPlan, ReachPlanner};
pub use task::{ExploreTask, GraspTask, ReachTask, TargetMotion, TunnelFrame};

use wholearm_core::control::Command;

/// Empties the command's lists and posture before a plan fills it (keeping their capacity: no allocation).
fn clear(command: &mut Command) {
    command.shapes.clear();
    command.points.clear();
    command.posture = None;
}
