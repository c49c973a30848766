//! A small nonlinear least-squares solver with inequality constraints, for the planners' shape searches:
//!
//! ```text
//! minimise ½ ‖r(x)‖²   subject to   c(x) ≤ 0,   lower ≤ x ≤ upper
//! ```
//!
//! **Method: sequential quadratic programming with Clarabel subproblems** (an ℓ∞ elastic Gauss–Newton SQP with a
//! trust region). Clarabel solves convex problems only, so the nonlinear program is solved as a sequence of convex
//! ones: at the iterate x, with the Jacobians R = ∂r/∂x and C = ∂c/∂x (central differences: the functions are the
//! planners' own forward kinematics and the controller's proximity queries, so one implementation of each),
//!
//! ```text
//! minimise over (d, t)   ½ dᵀ (RᵀR + μ I) d + (Rᵀ r)ᵀ d + ρ t
//! subject to             c + C d ≤ t,   t ≥ 0,   |d|∞ ≤ Δ,   lower ≤ x + d ≤ upper
//! ```
//!
//! The one elastic variable t keeps every subproblem feasible (a linearisation far from a feasible point need not
//! be), and ρ makes the merit ½‖r‖² + ρ max(0, max c) exact. A step is taken when it lowers that merit; otherwise
//! the trust radius Δ shrinks. The subproblem is the controller's own Clarabel wrapper
//! ([`wholearm_core::control::qp::QpSolver`]), so its settings (presolve off, no banner, finite bounds) are the
//! ones the tick uses.
//!
//! Variables are scaled by the caller (each about unit range), so Δ and the finite-difference step are in those
//! units.

use nalgebra::DMatrix;
use wholearm_core::control::QpProblem;
use wholearm_core::control::config::SolverConfig;
use wholearm_core::control::qp::{QpOutcome, QpSolver};

/// A problem for [`solve`]: residuals r(x), constraints c(x) ≤ 0, and a box on x.
pub(crate) trait Nlp {
    /// Number of variables, residuals and constraints.
    fn dims(&self) -> (usize, usize, usize);
    /// Writes r(x) and c(x).
    fn eval(&self, x: &[f64], r: &mut [f64], c: &mut [f64]);
    /// The box on x.
    fn bounds(&self) -> (&[f64], &[f64]);
}

/// Settings of [`solve`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct SqpConfig {
    /// Iteration cap.
    pub max_iterations: usize,
    /// Initial trust radius (scaled units).
    pub radius: f64,
    /// Penalty ρ on the largest constraint violation.
    pub penalty: f64,
    /// Levenberg–Marquardt damping μ.
    pub damping: f64,
    /// Stop when a step is shorter than this (scaled units) …
    pub step_tolerance: f64,
}

impl Default for SqpConfig {
    fn default() -> Self {
        SqpConfig { max_iterations: 60, radius: 0.25, penalty: 100.0, damping: 1e-6, step_tolerance: 1e-7 }
    }
}

/// Where [`solve`] ended.
#[derive(Clone, Debug)]
pub(crate) struct SqpResult {
    /// The last iterate.
    pub x: Vec<f64>,
    /// ½ ‖r(x)‖².
    pub cost: f64,
    /// max(0, max c(x)): the constraint residual.
    pub violation: f64,
    /// SQP iterations taken.
    pub iterations: usize,
}

struct Eval {
    r: Vec<f64>,
    c: Vec<f64>,
}

impl Eval {
    fn cost(&self) -> f64 {
        0.5 * self.r.iter().map(|v| v * v).sum::<f64>()
    }
    fn violation(&self) -> f64 {
        self.c.iter().fold(0.0_f64, |m, v| m.max(*v))
    }
}

fn evaluate(p: &dyn Nlp, x: &[f64]) -> Eval {
    let (_, nr, nc) = p.dims();
    let mut e = Eval { r: vec![0.0; nr], c: vec![0.0; nc] };
    p.eval(x, &mut e.r, &mut e.c);
    e
}

/// Solves `p` from `x0` (clamped into the box).
pub(crate) fn solve(p: &dyn Nlp, x0: &[f64], config: &SqpConfig) -> SqpResult {
    let (n, nr, nc) = p.dims();
    let (lower, upper) = p.bounds();
    let mut x: Vec<f64> = x0.iter().zip(lower.iter().zip(upper)).map(|(v, (l, u))| v.clamp(*l, *u)).collect();
    let mut here = evaluate(p, &x);
    let merit = |e: &Eval| e.cost() + config.penalty * e.violation();
    // QP variables: the step d (n) and the elastic t (1).
    let m = n + 1;
    let solver_config = SolverConfig { time_limit: f64::INFINITY, max_iterations: 100, ..SolverConfig::default() };
    let mut qp = match QpSolver::new(m, nc, &solver_config) {
        Ok(qp) => qp,
        Err(_) => {
            return SqpResult { cost: here.cost(), violation: here.violation(), x, iterations: 0 };
        }
    };
    let mut radius = config.radius;
    let (mut jr, mut jc) = (DMatrix::zeros(nr, n), DMatrix::zeros(nc, n));
    let mut h = DMatrix::zeros(m, m);
    let mut a = DMatrix::zeros(nc.max(1), m);
    let (mut g, mut b) = (vec![0.0; m], vec![0.0; nc.max(1)]);
    let (mut lo, mut hi) = (vec![0.0; m], vec![0.0; m]);
    let mut iterations = 0;
    // Central-difference step (scaled units).
    let step = 1e-6;
    let mut xp = x.clone();
    while iterations < config.max_iterations {
        iterations += 1;
        // Central-difference Jacobians.
        for j in 0..n {
            xp.copy_from_slice(&x);
            xp[j] = x[j] + step;
            let plus = evaluate(p, &xp);
            xp[j] = x[j] - step;
            let minus = evaluate(p, &xp);
            for i in 0..nr {
                jr[(i, j)] = (plus.r[i] - minus.r[i]) / (2.0 * step);
            }
            for i in 0..nc {
                jc[(i, j)] = (plus.c[i] - minus.c[i]) / (2.0 * step);
            }
        }
        let jtj = jr.transpose() * &jr;
        let jtr = jr.transpose() * nalgebra::DVector::from_column_slice(&here.r);
        h.fill(0.0);
        for i in 0..n {
            for j in 0..n {
                h[(i, j)] = jtj[(i, j)];
            }
            h[(i, i)] += config.damping;
            g[i] = jtr[i];
        }
        h[(n, n)] = 1e-8;
        g[n] = config.penalty;
        for i in 0..nc {
            for j in 0..n {
                a[(i, j)] = jc[(i, j)];
            }
            a[(i, n)] = -1.0;
            b[i] = -here.c[i];
        }
        let mut accepted = false;
        while radius > config.step_tolerance {
            for j in 0..n {
                lo[j] = (-radius).max(lower[j] - x[j]);
                hi[j] = radius.min(upper[j] - x[j]);
            }
            lo[n] = 0.0;
            hi[n] = here.violation().max(1.0) * 10.0;
            let problem = QpProblem { h: &h, g: &g, lower: &lo, upper: &hi, a: &a, b: &b, rows: nc, solver_rows: nc };
            if qp.solve(&problem) != QpOutcome::Solved {
                radius *= 0.25;
                continue;
            }
            let d = &qp.x()[..n];
            let step = d.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let trial: Vec<f64> =
                x.iter().zip(d).zip(lower.iter().zip(upper)).map(|((v, d), (l, u))| (v + d).clamp(*l, *u)).collect();
            let there = evaluate(p, &trial);
            if merit(&there) < merit(&here) - 1e-12 {
                x = trial;
                here = there;
                if step > 0.8 * radius {
                    radius = (radius * 2.0).min(1.0);
                }
                accepted = step > config.step_tolerance;
                break;
            }
            radius = 0.25 * step.min(radius);
        }
        if !accepted {
            break;
        }
    }
    SqpResult { cost: here.cost(), violation: here.violation(), x, iterations }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock's valley as residuals, with the disc x² + y² ≤ r² as the constraint.
    struct Valley {
        r: f64,
        lower: [f64; 2],
        upper: [f64; 2],
    }

    impl Nlp for Valley {
        fn dims(&self) -> (usize, usize, usize) {
            (2, 2, 1)
        }
        fn eval(&self, x: &[f64], r: &mut [f64], c: &mut [f64]) {
            r[0] = 10.0 * (x[1] - x[0] * x[0]);
            r[1] = 1.0 - x[0];
            c[0] = x[0] * x[0] + x[1] * x[1] - self.r * self.r;
        }
        fn bounds(&self) -> (&[f64], &[f64]) {
            (&self.lower, &self.upper)
        }
    }

    /// Unconstrained (a large disc) it finds the valley's minimum at (1, 1); with the disc of radius 1 the
    /// constrained minimum on the circle near (0.786, 0.618) (the known answer of this test problem), the
    /// constraint residual at zero.
    #[test]
    fn it_finds_the_minimum_of_a_constrained_valley() {
        let free = Valley { r: 10.0, lower: [-5.0; 2], upper: [5.0; 2] };
        let out = solve(&free, &[-1.2, 1.0], &SqpConfig { max_iterations: 200, ..SqpConfig::default() });
        assert!((out.x[0] - 1.0).abs() < 1e-4 && (out.x[1] - 1.0).abs() < 1e-4, "{out:?}");
        let disc = Valley { r: 1.0, ..free };
        let out = solve(&disc, &[-1.2, 1.0], &SqpConfig { max_iterations: 200, ..SqpConfig::default() });
        assert!(out.violation < 1e-6, "{out:?}");
        assert!((out.x[0] - 0.7864).abs() < 2e-3 && (out.x[1] - 0.6177).abs() < 2e-3, "{out:?}");
    }

    /// The box holds: a minimum outside it is replaced by the nearest point of the box.
    #[test]
    fn the_box_holds() {
        let boxed = Valley { r: 10.0, lower: [-5.0, -5.0], upper: [0.5, 5.0] };
        let out = solve(&boxed, &[0.0, 0.0], &SqpConfig { max_iterations: 200, ..SqpConfig::default() });
        assert!(out.x[0] <= 0.5 + 1e-12 && (out.x[0] - 0.5).abs() < 1e-4 && (out.x[1] - 0.25).abs() < 1e-3, "{out:?}");
    }
}
