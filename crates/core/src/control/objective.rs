//! The objective the task ingredients ([`super::task`]) accumulate into: each adds weighted least-squares rows
//! ½ w² (a·x − v)² in the normalised rates x, the tip tasks' rows also feed the singularity damping, and a tiny
//! regularisation keeps H positive definite.
//!
//! ```text
//! minimise ½ Σ_k w_k² (a_k·x − v_k)²  +  ½ (λ² + ε) ‖x‖²
//! ```
//!
//! a_k is a row of a task Jacobian with column j scaled by the rate limit r_j; v_k the desired task velocity.
//! [`Objective::damp`] adds λ² (from the tip rows) and ε, [`Objective::normalise`] scales H and g to a unit largest
//! diagonal.

// Index loops over several parallel arrays (rows, columns, scales) read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, Matrix2, Matrix3, Matrix4, Matrix5, Matrix6, Matrix6xX, Vector3};

use super::MAX_ACTUATORS;
use super::config::DampingConfig;

/// Most weighted tip rows the singularity damping looks at (a full tip pose).
pub const MAX_TIP_ROWS: usize = 6;

/// H and g of ½ xᵀ H x + gᵀ x, accumulated row by row.
pub struct Objective {
    /// H (upper triangle accumulated; mirrored by [`Objective::damp`]).
    pub h: DMatrix<f64>,
    /// g.
    pub g: Vec<f64>,
    /// Weighted tip rows (for σ_min), and how many there are (at most [`MAX_TIP_ROWS`]; later ones are not kept).
    tip_rows: [[f64; MAX_ACTUATORS]; MAX_TIP_ROWS],
    tip_count: usize,
}

/// Task errors found while building the objective (for diagnostics).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TaskErrors {
    /// Tip position error, m.
    pub position: f64,
    /// Tip orientation error, rad.
    pub orientation: f64,
    /// Largest arc-length error over shape targets, m.
    pub length: f64,
    /// Largest curvature-vector error over shape targets, 1/m.
    pub curvature: f64,
    /// Largest point-target position error, m.
    pub point: f64,
    /// Angle between the tip's camera axis and the pointing direction, rad ([`super::task::pointing`]).
    pub pointing: f64,
}

/// Scales a desired velocity down to a maximum norm.
pub fn saturate(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max { v * (max / n) } else { v }
}

impl Objective {
    /// Buffers for `m` variables.
    pub fn new(m: usize) -> Self {
        Objective {
            h: DMatrix::zeros(m, m),
            g: vec![0.0; m],
            tip_rows: [[0.0; MAX_ACTUATORS]; MAX_TIP_ROWS],
            tip_count: 0,
        }
    }

    /// Starts a tick's objective: H = 0, g = 0, no tip rows.
    pub fn clear(&mut self) {
        self.h.as_mut_slice().fill(0.0);
        self.g.fill(0.0);
        self.tip_count = 0;
    }

    /// Adds ½ w² (a·x − v)² for the row `a` (already scaled by the rate limits).
    pub fn add_row(&mut self, a: &[f64], w: f64, v: f64) {
        if w == 0.0 {
            return;
        }
        let w2 = w * w;
        let stride = self.h.nrows();
        // H is column-major: column j's upper part, rows 0..=j, is one contiguous run of the storage.
        let h = self.h.as_mut_slice();
        for j in 0..a.len() {
            if a[j] == 0.0 {
                continue;
            }
            let wa = w2 * a[j];
            for (h_ij, a_i) in h[j * stride..=j * stride + j].iter_mut().zip(&a[..=j]) {
                *h_ij += wa * a_i;
            }
            self.g[j] -= wa * v;
        }
    }

    /// Adds the rows `rows` of a 6 × m point Jacobian (over actuator rates; scaled here by `scale`) with weight `w`
    /// and desired velocities `v`; `tip` records them for the singularity damping.
    pub fn add_jacobian_rows(
        &mut self,
        jacobian: &Matrix6xX<f64>,
        rows: std::ops::Range<usize>,
        scale: &[f64],
        w: f64,
        v: &Vector3<f64>,
        tip: bool,
    ) {
        let m = scale.len();
        for (k, r) in rows.enumerate() {
            let mut a = [0.0; MAX_ACTUATORS];
            for j in 0..m {
                a[j] = jacobian[(r, j)] * scale[j];
            }
            self.add_scaled_row(&a[..m], w, v[k], tip);
        }
    }

    /// Adds ½ w² (a·x − v)² for a row `a` already scaled by the rate limits; `tip` records it for the damping.
    pub fn add_scaled_row(&mut self, a: &[f64], w: f64, v: f64, tip: bool) {
        if tip && self.tip_count < MAX_TIP_ROWS {
            for j in 0..a.len() {
                self.tip_rows[self.tip_count][j] = w * a[j];
            }
            self.tip_count += 1;
        }
        self.add_row(a, w, v);
    }

    /// Smallest singular value of the weighted tip rows (0 rows: none, returns `None`).
    pub fn tip_sigma_min(&self) -> Option<f64> {
        let rows = &self.tip_rows[..self.tip_count];
        let gram = |i: usize, j: usize| rows[i].iter().zip(&rows[j]).map(|(a, b)| a * b).sum::<f64>();
        let smallest = match self.tip_count {
            0 => return None,
            1 => gram(0, 0),
            2 => Matrix2::from_fn(gram).symmetric_eigenvalues().min(),
            3 => Matrix3::from_fn(gram).symmetric_eigenvalues().min(),
            4 => Matrix4::from_fn(gram).symmetric_eigenvalues().min(),
            5 => Matrix5::from_fn(gram).symmetric_eigenvalues().min(),
            _ => Matrix6::from_fn(gram).symmetric_eigenvalues().min(),
        };
        Some(smallest.max(0.0).sqrt())
    }

    /// Adds the adaptive damping λ² and the regularisation ε to the diagonal; returns (σ_min, λ²).
    pub fn damp(&mut self, cfg: &DampingConfig) -> (f64, f64) {
        let sigma = self.tip_sigma_min();
        let lambda2 = match sigma {
            Some(s) if s < cfg.sigma_threshold => {
                (1.0 - (s / cfg.sigma_threshold).powi(2)) * cfg.max_damping * cfg.max_damping
            }
            _ => 0.0,
        };
        for i in 0..self.g.len() {
            self.h[(i, i)] += lambda2 + cfg.regularisation;
        }
        // Mirror the upper triangle so that H is usable as a full symmetric matrix.
        let m = self.g.len();
        for j in 0..m {
            for i in 0..j {
                self.h[(j, i)] = self.h[(i, j)];
            }
        }
        (sigma.unwrap_or(f64::INFINITY), lambda2)
    }

    /// Scales H and g so that H's largest diagonal entry is 1: the solution is unchanged, the solver's tolerances
    /// are then relative to a well-scaled problem.
    pub fn normalise(&mut self) {
        let m = self.g.len();
        let h_scale = 1.0 / (0..m).map(|i| self.h[(i, i)]).fold(f64::MIN_POSITIVE, f64::max);
        // Element by element over the storage (the same products as `scale_mut`, without its strided iteration).
        self.h.as_mut_slice().iter_mut().for_each(|v| *v *= h_scale);
        self.g.iter_mut().for_each(|v| *v *= h_scale);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_accumulate_into_h_and_g() {
        let mut o = Objective::new(2);
        o.add_row(&[1.0, 2.0], 2.0, 3.0);
        // w² a aᵀ upper triangle and −w² a v.
        assert_eq!((o.h[(0, 0)], o.h[(0, 1)], o.h[(1, 1)]), (4.0, 8.0, 16.0));
        assert_eq!(o.g, vec![-12.0, -24.0]);
        let (_, l) = o.damp(&DampingConfig::default());
        assert_eq!(l, 0.0);
        assert_eq!(o.h[(1, 0)], 8.0);
    }

    #[test]
    fn damping_law() {
        let cfg = DampingConfig { sigma_threshold: 0.1, max_damping: 0.2, regularisation: 1e-9 };
        let mut o = Objective::new(3);
        o.tip_count = 3;
        for k in 0..3 {
            o.tip_rows[k][k] = [0.5, 0.3, 0.05][k];
        }
        let (sigma, l2) = o.damp(&cfg);
        assert!((sigma - 0.05).abs() < 1e-12);
        assert!((l2 - (1.0 - 0.25) * 0.04).abs() < 1e-12);
    }
}
