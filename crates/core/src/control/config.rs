//! Controller configuration: every constant of the per-tick problem, with its units, default and effect.

use super::validate::positive;

/// How the controller treats travel and shape limits.
#[derive(Clone, Debug, PartialEq)]
pub struct LimitConfig {
    /// γ: fraction of the remaining travel (or shape margin) the next tick may use, in (0, 1]. Default 0.5.
    pub gain: f64,
    /// Influence margin as a fraction of each actuator's travel: inside it the allowed rate toward the bound falls
    /// linearly to zero at the bound (Drake's velocity-limit attenuation). Default 0.05.
    pub influence_fraction: f64,
    /// Fastest rate of return demanded of a section that starts outside its curvature limit, 1/m per s.
    /// Default 2.0.
    pub curvature_recovery: f64,
    /// Fastest rate of return demanded of a section that starts outside its length range, m/s. Default 0.02.
    pub length_recovery: f64,
}

impl Default for LimitConfig {
    fn default() -> Self {
        LimitConfig { gain: 0.5, influence_fraction: 0.05, curvature_recovery: 2.0, length_recovery: 0.02 }
    }
}

/// Collision constraints: velocity dampers between backbone capsules and obstacles.
#[derive(Clone, Debug, PartialEq)]
pub struct CollisionConfig {
    /// Capsules per section along the backbone. Default 4.
    pub capsules_per_section: usize,
    /// d_safe: clearance the arm keeps from every obstacle, m. Default 0.01.
    pub safe_distance: f64,
    /// d_influence: pairs closer than this get a constraint row, m. Default 0.06.
    pub influence_distance: f64,
    /// γ: fraction of the margin d − d_safe the next tick may close, in (0, 1]. Default 0.3.
    pub gain: f64,
    /// Fastest separation speed demanded when a pair is already closer than d_safe, m/s. Default 0.02.
    pub max_recovery_speed: f64,
    /// Stiffness of a contact the arm may make, N/m, when neither the obstacle's bound nor the robot's mechanics
    /// give one ([`super::collision`]). Default 200.
    pub contact_stiffness: f64,
    /// Inequality-row counts of the pre-built solvers. Each tick packs the shape-limit and collision rows that can
    /// bind into the smallest solver that holds them (keeping the closest pairs if the largest is too small).
    /// Ascending. Default [0, 4, 8, 16, 32, 48].
    pub row_ladder: Vec<usize>,
}

impl Default for CollisionConfig {
    fn default() -> Self {
        CollisionConfig {
            capsules_per_section: 4,
            safe_distance: 0.01,
            influence_distance: 0.06,
            gain: 0.3,
            max_recovery_speed: 0.02,
            contact_stiffness: 200.0,
            row_ladder: vec![0, 4, 8, 16, 32, 48],
        }
    }
}

/// Adaptive damped least squares (Nakamura & Hanafusa 1986; Chiaverini 1997): with σ the smallest singular value
/// of the weighted tip-task Jacobian (per unit normalised rate), the damping is
/// λ² = (1 − (σ/σ0)²) λ_max² for σ < σ0 and 0 otherwise.
#[derive(Clone, Debug, PartialEq)]
pub struct DampingConfig {
    /// σ0: below this singular value damping starts, in weighted task units (m/s at full rate). Default 0.02.
    pub sigma_threshold: f64,
    /// λ_max: damping at an exact singularity, same units. Default 0.02.
    pub max_damping: f64,
    /// ε: tiny regularisation of every rate, so the problem stays strictly convex. Default 1e-6.
    pub regularisation: f64,
}

impl Default for DampingConfig {
    fn default() -> Self {
        DampingConfig { sigma_threshold: 0.02, max_damping: 0.02, regularisation: 1e-4 }
    }
}

/// Clarabel settings that matter for the per-tick QP.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverConfig {
    /// Absolute and relative duality-gap and feasibility tolerance. Default 1e-6 (the problem is scaled to unit
    /// rates, so this is a millionth of full rate).
    pub tolerance: f64,
    /// Iteration cap. Default 40 (the QP normally takes 6–12).
    pub max_iterations: u32,
    /// Wall-clock limit for one solve, s; `f64::INFINITY` for none. Default 0.002 (a full 500 Hz period). A solve cut
    /// short falls back, so with a finite limit a tick's result can depend on machine load.
    pub time_limit: f64,
    /// Clarabel's iterative refinement of each KKT solve. Default false: on these small, well-scaled problems it
    /// costs time without changing the answer beyond the tolerance.
    pub iterative_refinement: bool,
}

impl Default for SolverConfig {
    fn default() -> Self {
        SolverConfig { tolerance: 1e-6, max_iterations: 40, time_limit: 0.002, iterative_refinement: false }
    }
}

/// What the controller commands when the QP gives no usable answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FallbackPolicy {
    /// Zero rates (or the smallest motion back inside violated travel limits).
    Hold,
    /// The unconstrained damped-least-squares rates, clipped to the rate and travel box and scaled down until the
    /// linearised collision and shape rows hold (down to holding). Default.
    DampedLeastSquares,
}

/// Everything the controller needs besides the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerConfig {
    /// Travel and shape limits.
    pub limits: LimitConfig,
    /// Collision constraints.
    pub collision: CollisionConfig,
    /// Singularity damping.
    pub damping: DampingConfig,
    /// QP solver.
    pub solver: SolverConfig,
    /// Fallback when the QP fails.
    pub fallback: FallbackPolicy,
    /// Fault monitor.
    pub monitor: super::monitor::MonitorConfig,
    /// Sensors in the loop.
    pub sensing: super::sensing::SensingConfig,
    /// Tick budget, s: ticks that take longer are flagged in the diagnostics. Default 0.002 (500 Hz).
    pub deadline: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            limits: LimitConfig::default(),
            collision: CollisionConfig::default(),
            damping: DampingConfig::default(),
            solver: SolverConfig::default(),
            fallback: FallbackPolicy::DampedLeastSquares,
            monitor: super::monitor::MonitorConfig::default(),
            sensing: super::sensing::SensingConfig::default(),
            deadline: 0.002,
        }
    }
}

/// Most collision rows a solver may carry.
pub const MAX_COLLISION_ROWS: usize = 256;

impl ControllerConfig {
    /// Checks every field; the error names it and its value.
    pub fn validate(&self) -> Result<(), String> {
        let fraction = |v: f64, name: &str| {
            if v.is_finite() && v > 0.0 && v <= 1.0 { Ok(()) } else { Err(format!("{name} = {v} must be in (0, 1]")) }
        };
        fraction(self.limits.gain, "limits.gain")?;
        if !(self.limits.influence_fraction.is_finite()
            && self.limits.influence_fraction > 0.0
            && self.limits.influence_fraction <= 0.5)
        {
            return Err(format!("limits.influence_fraction = {} must be in (0, 0.5]", self.limits.influence_fraction));
        }
        positive(self.limits.curvature_recovery, "limits.curvature_recovery")?;
        positive(self.limits.length_recovery, "limits.length_recovery")?;
        let c = &self.collision;
        if c.capsules_per_section == 0 || c.capsules_per_section > 64 {
            return Err(format!("collision.capsules_per_section = {} must be 1 to 64", c.capsules_per_section));
        }
        if !(c.safe_distance.is_finite() && c.safe_distance >= 0.0) {
            return Err(format!("collision.safe_distance = {} must be non-negative and finite", c.safe_distance));
        }
        if !(c.influence_distance.is_finite() && c.influence_distance > c.safe_distance) {
            return Err(format!(
                "collision.influence_distance = {} must be finite and greater than safe_distance = {}",
                c.influence_distance, c.safe_distance
            ));
        }
        fraction(c.gain, "collision.gain")?;
        positive(c.max_recovery_speed, "collision.max_recovery_speed")?;
        positive(c.contact_stiffness, "collision.contact_stiffness")?;
        if c.row_ladder.is_empty()
            || c.row_ladder.windows(2).any(|w| w[0] >= w[1])
            || c.row_ladder.last().is_some_and(|&k| k > MAX_COLLISION_ROWS)
        {
            return Err(format!(
                "collision.row_ladder = {:?} must be non-empty, strictly ascending, at most {MAX_COLLISION_ROWS}",
                c.row_ladder
            ));
        }
        positive(self.damping.sigma_threshold, "damping.sigma_threshold")?;
        if !(self.damping.max_damping.is_finite() && self.damping.max_damping >= 0.0) {
            return Err(format!("damping.max_damping = {} must be non-negative and finite", self.damping.max_damping));
        }
        positive(self.damping.regularisation, "damping.regularisation")?;
        if !(self.solver.tolerance.is_finite() && self.solver.tolerance > 0.0 && self.solver.tolerance <= 1e-3) {
            return Err(format!("solver.tolerance = {} must be in (0, 1e-3]", self.solver.tolerance));
        }
        if self.solver.max_iterations == 0 {
            return Err("solver.max_iterations = 0 must be at least 1".into());
        }
        if self.solver.time_limit.is_nan() || self.solver.time_limit <= 0.0 {
            return Err(format!("solver.time_limit = {} must be positive (or infinite)", self.solver.time_limit));
        }
        positive(self.deadline, "deadline")?;
        self.monitor.validate()?;
        self.sensing.validate()
    }
}
