//! The per-tick QP as Clarabel sees it: minimise ½ xᵀ H x + gᵀ x subject to A x ≤ b, set up once with a fixed
//! sparsity pattern and updated in place every tick.
//!
//! Rows, all in one nonnegative cone (A x + s = b, s ≥ 0):
//!
//! ```text
//! 0 .. m        x_i ≤ upper_i        (box, one entry per row, coefficient +1)
//! m .. 2m      −x_i ≤ −lower_i       (box, coefficient −1)
//! 2m .. 2m+D    dense rows: shape limits, then collision rows (D = 3n + capacity)
//! ```
//!
//! The pattern is built explicitly (P dense upper triangle, A as above) with presolve and zero-dropping off, so
//! that `update_P/q/A/b` are always accepted and no setup is repeated. Rows that are not in use are zero with
//! bound 1 (a finite bound: an infinite one fails through updates, clarabel.rs #218).

// Index loops over several parallel arrays (rows, columns, scales) read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

use super::config::SolverConfig;

/// Bound of an unused dense row (its coefficients are zero, so any non-negative bound is slack).
pub const UNUSED_ROW_BOUND: f64 = 1.0;

/// The QP of the last tick, as it was given to the solver (objective scaled; relaxed bounds if it was relaxed):
/// minimise ½ xᵀ H x + gᵀ x over normalised rates x, subject to lower ≤ x ≤ upper and A x ≤ b for the first
/// `rows` rows of A and b.
#[derive(Clone, Copy, Debug)]
pub struct QpProblem<'a> {
    /// H, m × m symmetric.
    pub h: &'a DMatrix<f64>,
    /// g.
    pub g: &'a [f64],
    /// Box lower bounds.
    pub lower: &'a [f64],
    /// Box upper bounds.
    pub upper: &'a [f64],
    /// Inequality rows (only the first `rows` are in use).
    pub a: &'a DMatrix<f64>,
    /// Their bounds.
    pub b: &'a [f64],
    /// Rows in use.
    pub rows: usize,
    /// Rows of the solver that solved it (the rest were zero).
    pub solver_rows: usize,
}

/// How one solve ended, from the controller's point of view.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpOutcome {
    /// Solved to tolerance (or to Clarabel's reduced tolerance).
    Solved,
    /// The constraints cannot all hold.
    Infeasible,
    /// The iteration cap was reached.
    IterationLimit,
    /// The time limit was reached.
    TimeLimit,
    /// Numerical trouble or lack of progress.
    Failed,
}

/// One Clarabel solver for a fixed number of dense rows.
pub struct QpSolver {
    m: usize,
    dense: usize,
    solver: DefaultSolver<f64>,
    p_values: Vec<f64>,
    a_values: Vec<f64>,
    b: Vec<f64>,
    q: Vec<f64>,
    /// Time limit of one solve, ns (u64::MAX: none), and the clock the termination callback reads.
    limit_ns: u64,
    clock: Instant,
    deadline_ns: Arc<AtomicU64>,
}

fn settings(config: &SolverConfig) -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        // wholearm scales the problem itself (unit rates, rows normalised to unit ∞-norm).
        equilibrate_enable: false,
        tol_gap_abs: config.tolerance,
        tol_gap_rel: config.tolerance,
        tol_feas: config.tolerance,
        tol_ktratio: config.tolerance,
        max_iter: config.max_iterations,
        // Clarabel's own clock reads the solver's timers, which wholearm keeps nested (see `QpSolver::new`); the
        // time limit is enforced by a termination callback instead.
        time_limit: f64::INFINITY,
        iterative_refinement_enable: config.iterative_refinement,
        max_threads: 1,
        ..DefaultSettings::default()
    }
}

impl QpSolver {
    /// Sets up a solver for `m` variables and `dense` dense rows after the 2m box rows.
    pub fn new(m: usize, dense: usize, config: &SolverConfig) -> Result<Self, String> {
        // P: dense upper triangle, column j holds rows 0..=j.
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        for j in 0..m {
            rowval.extend(0..=j);
            colptr.push(rowval.len());
        }
        let p_values: Vec<f64> = (0..m).flat_map(|j| (0..=j).map(move |i| if i == j { 1.0 } else { 0.0 })).collect();
        let p = CscMatrix::new(m, m, colptr, rowval, p_values.clone());
        // A: per column j, rows j (+1), m + j (−1), then every dense row.
        let rows = 2 * m + dense;
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut a_values = Vec::new();
        for j in 0..m {
            rowval.extend([j, m + j]);
            a_values.extend([1.0, -1.0]);
            rowval.extend(2 * m..rows);
            a_values.extend(std::iter::repeat_n(0.0, dense));
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(rows, m, colptr, rowval, a_values.clone());
        let b = vec![UNUSED_ROW_BOUND; rows];
        let q = vec![0.0; m];
        let cones = [SupportedConeT::NonnegativeConeT(rows)];
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings(config))
            .map_err(|e| format!("clarabel setup failed: {e:?}"))?;
        if !solver.is_data_update_allowed() {
            return Err("clarabel does not accept data updates with these settings".into());
        }
        // Clarabel times every solve with nested timer maps, and each solve resets its root "solve" timer, which
        // drops the nested maps and makes the next solve allocate them again. With an outer timer left running, the
        // solve timers nest under it instead and persist: after the warm-up solve below, solving allocates nothing.
        // (Clarabel's own solve_time then reads 0; wholearm times the QP stage itself, see clarabel.rs #233.)
        if let Some(timers) = solver.timers.as_mut() {
            timers.start_as_current("wholearm");
        }
        let clock = Instant::now();
        let deadline_ns = Arc::new(AtomicU64::new(u64::MAX));
        let deadline = Arc::clone(&deadline_ns);
        // Without a time limit the deadline stays u64::MAX and the clock is not read (every iteration calls this).
        solver.set_termination_callback(move |_info: &clarabel::solver::DefaultInfo<f64>| {
            let deadline = deadline.load(Ordering::Relaxed);
            deadline != u64::MAX && clock.elapsed().as_nanos() as u64 > deadline
        });
        solver.solve();
        let limit_ns = if config.time_limit.is_finite() { (config.time_limit * 1e9) as u64 } else { u64::MAX };
        Ok(QpSolver { m, dense, solver, p_values, a_values, b, q, limit_ns, clock, deadline_ns })
    }

    /// Number of dense rows.
    pub fn dense_rows(&self) -> usize {
        self.dense
    }

    /// Loads the problem and solves it. `p.h` is read in its upper triangle; rows of this solver beyond `p.rows`
    /// are zeroed.
    pub fn solve(&mut self, p: &QpProblem) -> QpOutcome {
        let (m, d) = (self.m, self.dense);
        let mut k = 0;
        for j in 0..m {
            for i in 0..=j {
                self.p_values[k] = p.h[(i, j)];
                k += 1;
            }
        }
        let mut k = 0;
        for j in 0..m {
            k += 2; // box coefficients never change
            for r in 0..d {
                self.a_values[k] = if r < p.rows { p.a[(r, j)] } else { 0.0 };
                k += 1;
            }
        }
        for i in 0..m {
            self.b[i] = p.upper[i];
            self.b[m + i] = -p.lower[i];
        }
        for r in 0..d {
            self.b[2 * m + r] = if r < p.rows { p.b[r] } else { UNUSED_ROW_BOUND };
        }
        self.q.copy_from_slice(p.g);
        let solver = &mut self.solver;
        let updated = solver
            .update_P(&self.p_values)
            .and_then(|_| solver.update_q(&self.q))
            .and_then(|_| solver.update_A(&self.a_values))
            .and_then(|_| solver.update_b(&self.b));
        if updated.is_err() {
            return QpOutcome::Failed;
        }
        let deadline = match self.limit_ns {
            u64::MAX => u64::MAX,
            limit => (self.clock.elapsed().as_nanos() as u64).saturating_add(limit).min(u64::MAX - 1),
        };
        self.deadline_ns.store(deadline, Ordering::Relaxed);
        self.solver.solve();
        match self.solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => QpOutcome::Solved,
            SolverStatus::PrimalInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostDualInfeasible => QpOutcome::Infeasible,
            SolverStatus::MaxIterations => QpOutcome::IterationLimit,
            SolverStatus::MaxTime | SolverStatus::CallbackTerminated => QpOutcome::TimeLimit,
            _ => QpOutcome::Failed,
        }
    }

    /// The primal solution of the last solve.
    pub fn x(&self) -> &[f64] {
        &self.solver.solution.x
    }

    /// Slack b − A x of every row of the last solve.
    pub fn slack(&self) -> &[f64] {
        &self.solver.solution.s
    }

    /// Interior-point iterations of the last solve.
    pub fn iterations(&self) -> u32 {
        self.solver.solution.iterations
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min ½‖x − (2, −3)‖² over the box [−1, 1]² and x0 + x1 ≤ 0.5: solution (1, −1), with the box active.
    #[test]
    fn solves_a_small_qp_and_accepts_updates() {
        let mut qp = QpSolver::new(2, 3, &SolverConfig::default()).unwrap();
        let h = DMatrix::identity(2, 2);
        let mut a = DMatrix::zeros(3, 2);
        a[(0, 0)] = 1.0;
        a[(0, 1)] = 1.0;
        let problem = |g: &'static [f64], lower: &'static [f64], b: &'static [f64]| QpProblem {
            h: &h,
            g,
            lower,
            upper: &[1.0, 1.0],
            a: &a,
            b,
            rows: 1,
            solver_rows: 3,
        };
        let out = qp.solve(&problem(&[-2.0, 3.0], &[-1.0, -1.0], &[0.5, 0.0, 0.0]));
        assert_eq!(out, QpOutcome::Solved);
        assert!((qp.x()[0] - 1.0).abs() < 1e-5 && (qp.x()[1] + 1.0).abs() < 1e-5, "{:?}", qp.x());
        // Now the coupling row binds: x0 + x1 ≤ −0.5 with target (2, −1), and x1 ≥ −1 with it: (0.5, −1).
        let out = qp.solve(&problem(&[-2.0, 1.0], &[-1.0, -1.0], &[-0.5, 0.0, 0.0]));
        assert_eq!(out, QpOutcome::Solved);
        assert!((qp.x()[0] - 0.5).abs() < 1e-5 && (qp.x()[1] + 1.0).abs() < 1e-5, "{:?}", qp.x());
        // Contradictory rows: x0 ≥ 0.5 (through the box) and x0 + x1 ≤ −3.
        let out = qp.solve(&problem(&[0.0, 0.0], &[0.5, -1.0], &[-3.0, 0.0, 0.0]));
        assert_eq!(out, QpOutcome::Infeasible);
    }
}
