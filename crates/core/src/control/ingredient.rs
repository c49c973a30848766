//! What the ingredients of the per-tick QP share: the [`TickContext`] every task and constraint sees, and the
//! [`Constraint`] trait with the [`Rows`] a constraint writes (the [`super::task::Task`] trait sits with the
//! command it reads, in [`super::task`]).
//!
//! ```text
//! objective    ½ xᵀ H x + gᵀ x  ←  Σ over the tasks of ½ w² (a·x − v)²   (then damping, regularisation, scaling)
//! constraints  A x ≤ b          ←  rows of every constraint, kept ones first, then the budgeted ones
//! ```
//!
//! A new task is one file in [`super::task`] (its command type, its check, its rows, its tests), an optional field
//! of [`super::Command`] and one line in [`super::task::TASKS`]. A new constraint is one file (a type implementing
//! [`Constraint`], allocating its buffers in its constructor) and one line in the controller's constraint registry
//! (`constraints` in controller.rs), which asks each for its row capacity when the controller is built: the
//! kept capacities must fit the largest solver of the row ladder.
//!
//! Order is part of the formulation: tasks accumulate into H and g in the order of `TASKS`, and constraint rows
//! are laid out in registry order (kept ones first). Floating-point sums depend on it, and the bit-for-bit
//! recording of the QP (`tests/qp_identity.rs`) holds the order fixed.

use std::any::Any;

use nalgebra::{DMatrix, Matrix6xX};

use super::config::ControllerConfig;
use crate::robot::{ArmState, Robot};
use crate::world::ObstacleSource;

/// What every ingredient sees of one tick.
pub struct TickContext<'a> {
    /// The robot.
    pub robot: &'a Robot,
    /// The controller's configuration.
    pub config: &'a ControllerConfig,
    /// The arm evaluated at the measured state (mutable for its point-Jacobian scratch).
    pub state: &'a mut ArmState,
    /// r_i: the rate limits that normalise each variable, x_i = u_i / r_i. A row over actuator rates becomes a row
    /// over x by scaling its column j by `scale[j]`.
    pub scale: &'a [f64],
    /// The period the bounds are planned for, s (dt, or longer after late ticks).
    pub dt: f64,
    /// The obstacles of this tick.
    pub obstacles: &'a dyn ObstacleSource,
    /// Scratch for a 6 × m point Jacobian ([`ArmState::point_jacobian`]), shared by the tasks.
    pub jacobian: &'a mut Matrix6xX<f64>,
    /// The arm as the sensors correct the model ([`super::sensing`]): what task errors and clearances are measured
    /// on. The Jacobians stay the model's.
    pub estimate: &'a super::sensing::Estimate,
}

/// How many dense rows a constraint ingredient may write, declared when the controller is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowCapacity {
    /// Every row that can bind is written, at most this many: the controller checks at build that the kept
    /// capacities fit the largest solver. These rows come first.
    Kept(usize),
    /// Writes at most this many, and no more than the solver picked for the tick has left (dropping its own least
    /// urgent rows first). These rows follow the kept ones.
    Budgeted(usize),
}

/// Which count of [`super::ActiveConstraints`] a constraint's binding rows add to (and, for collisions, the
/// `collision_rows` of the diagnostics).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConstraintKind {
    /// Shape limits of the sections.
    Shape,
    /// Clearance to obstacles.
    Collision,
}

/// What a constraint on obstacles found this tick, for the monitor and the diagnostics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clearance {
    /// Smallest signed clearance found, m (∞ if nothing is within the influence distance).
    pub min_clearance: f64,
    /// Pairs within the influence distance (may exceed the rows written).
    pub near: usize,
    /// Exact proximity queries run.
    pub queries: usize,
    /// Fastest approach of a near obstacle toward the arm, m/s (0 if none moves closer).
    pub max_approach: f64,
    /// Largest contact force the model predicts on an obstacle the arm may touch, N (0 if none).
    pub contact_force: f64,
}

impl Clearance {
    /// Nothing near.
    pub const NONE: Clearance =
        Clearance { min_clearance: f64::INFINITY, near: 0, queries: 0, max_approach: 0.0, contact_force: 0.0 };

    /// Both reports in one.
    pub fn merge(self, other: Clearance) -> Clearance {
        Clearance {
            min_clearance: self.min_clearance.min(other.min_clearance),
            near: self.near + other.near,
            queries: self.queries + other.queries,
            max_approach: self.max_approach.max(other.max_approach),
            contact_force: self.contact_force.max(other.contact_force),
        }
    }
}

/// A constraint ingredient: linearised inequality rows a·x ≤ b over the normalised rates.
pub trait Constraint: Any {
    /// Short name, for messages.
    fn name(&self) -> &'static str;
    /// Its row capacity (fixed when the controller is built).
    fn capacity(&self) -> RowCapacity;
    /// Which binding count its rows add to.
    fn kind(&self) -> ConstraintKind;
    /// Finds what this tick needs before any row is written (e.g. the near pairs). Default: nothing.
    fn prepare(&mut self, _ctx: &mut TickContext) {}
    /// What it found near the arm, if it is about obstacles.
    fn clearance(&self) -> Option<Clearance> {
        None
    }
    /// Writes its rows that can bind into `rows`, until it has no more or `rows` is full.
    fn write(&mut self, ctx: &mut TickContext, rows: &mut Rows);
}

/// The consecutive dense rows one constraint writes this tick: from a first row, at most a budget.
pub struct Rows<'a> {
    a: &'a mut DMatrix<f64>,
    b: &'a mut [f64],
    first: usize,
    budget: usize,
    len: usize,
}

impl<'a> Rows<'a> {
    /// At most `budget` rows of `a` and `b` from row `first`.
    pub fn new(a: &'a mut DMatrix<f64>, b: &'a mut [f64], first: usize, budget: usize) -> Self {
        Rows { a, b, first, budget, len: 0 }
    }

    /// Rows written.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True if none was written.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// True if the budget is used up.
    pub fn is_full(&self) -> bool {
        self.len >= self.budget
    }

    /// Writes a·x ≤ bound(reach) as the next row ([`write_row`]: scaled to unit ∞-norm, skipped if no point of the
    /// unit box can violate it). Returns whether a row was written (false also when full).
    #[inline]
    pub fn push(&mut self, a: &[f64], bound: impl FnOnce(f64) -> f64) -> bool {
        if self.is_full() {
            return false;
        }
        let written = write_row(self.a, self.b, self.first + self.len, a, bound);
        self.len += usize::from(written);
        written
    }
}

/// Bound on the rate of a quantity that must keep a margin `gap` ≥ 0 (its distance to a limit, in its own units),
/// shared by the shape-limit and collision rows: approach at most at `reach · gap / margin` (full speed at the edge
/// of the influence margin, falling linearly to zero at the limit: smooth, as a classical velocity damper) and at
/// most `γ gap / dt` (the next tick stays short of the limit). `reach` is the fastest the quantity can change at
/// full rates. A negative gap (the limit already violated) demands a return at `min(γ |gap| / dt, recovery)`.
pub fn damper_bound(gap: f64, reach: f64, margin: f64, gain: f64, dt: f64, recovery: f64) -> f64 {
    if gap >= 0.0 { (reach * gap / margin).min(gain * gap / dt) } else { -(gain * -gap / dt).min(recovery) }
}

/// Writes one inequality row a·x ≤ b into row `row` of the dense block, scaled to unit ∞-norm, with the bound
/// computed from the row's reach Σ|a_j| (the largest a·x over the unit box). A row that no point of the unit box
/// can violate, or that has no coefficients, is not written. Returns whether it was.
pub fn write_row(
    dense_a: &mut DMatrix<f64>,
    dense_b: &mut [f64],
    row: usize,
    a: &[f64],
    bound: impl FnOnce(f64) -> f64,
) -> bool {
    let norm = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let reach: f64 = a.iter().map(|v| v.abs()).sum();
    let b = bound(reach);
    if norm == 0.0 || !norm.is_finite() || !b.is_finite() || reach <= b {
        return false;
    }
    for (j, v) in a.iter().enumerate() {
        dense_a[(row, j)] = v / norm;
    }
    dense_b[row] = b / norm;
    true
}
