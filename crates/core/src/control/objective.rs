//! The objective ingredients: each task adds weighted least-squares rows ½ w² (a·x − v)² in the normalised rates
//! x, the tip task's rows also feed the singularity damping, and a tiny regularisation keeps H positive definite.
//!
//! ```text
//! minimise ½ Σ_k w_k² (a_k·x − v_k)²  +  ½ (λ² + ε) ‖x‖²  +  ½ w_post² ‖x − x_post‖²
//! ```
//!
//! a_k is a row of a task Jacobian with column j scaled by the rate limit r_j; v_k the desired task velocity.

// Index loops over several parallel arrays (rows, columns, scales) read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, Matrix3, Matrix6, Vector3};

use super::MAX_ACTUATORS;
use super::command::{Command, TipCommand};
use super::config::DampingConfig;
use crate::kinematics::{BackbonePoint, Shape, rotation};
use crate::robot::ArmState;

/// H and g of ½ xᵀ H x + gᵀ x, accumulated row by row.
pub struct Objective {
    /// H (upper triangle accumulated; mirrored by [`Objective::damp`]).
    pub h: DMatrix<f64>,
    /// g.
    pub g: Vec<f64>,
    /// Weighted tip rows (for σ_min), and how many there are (0, 3 or 6).
    tip_rows: [[f64; MAX_ACTUATORS]; 6],
    tip_count: usize,
    jacobian: nalgebra::Matrix6xX<f64>,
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
}

/// Scales a desired velocity down to a maximum norm.
fn saturate(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max { v * (max / n) } else { v }
}

impl Objective {
    /// Buffers for `m` variables.
    pub fn new(m: usize) -> Self {
        Objective {
            h: DMatrix::zeros(m, m),
            g: vec![0.0; m],
            tip_rows: [[0.0; MAX_ACTUATORS]; 6],
            tip_count: 0,
            jacobian: nalgebra::Matrix6xX::zeros(m),
        }
    }

    fn clear(&mut self) {
        self.h.fill(0.0);
        self.g.fill(0.0);
        self.tip_count = 0;
    }

    /// Adds ½ w² (a·x − v)² for the row `a` (already scaled by the rate limits).
    fn add_row(&mut self, a: &[f64], w: f64, v: f64) {
        if w == 0.0 {
            return;
        }
        let w2 = w * w;
        let m = a.len();
        for j in 0..m {
            if a[j] == 0.0 {
                continue;
            }
            let wa = w2 * a[j];
            for i in 0..=j {
                self.h[(i, j)] += wa * a[i];
            }
            self.g[j] -= wa * v;
        }
    }

    /// Adds the rows `rows` of `self.jacobian` with weight `w` and desired velocities `v`, optionally recording them
    /// as tip rows.
    fn add_jacobian_rows(&mut self, rows: std::ops::Range<usize>, scale: &[f64], w: f64, v: &Vector3<f64>, tip: bool) {
        let m = scale.len();
        for (k, r) in rows.enumerate() {
            let mut a = [0.0; MAX_ACTUATORS];
            for j in 0..m {
                a[j] = self.jacobian[(r, j)] * scale[j];
            }
            if tip && self.tip_count < 6 {
                for j in 0..m {
                    self.tip_rows[self.tip_count][j] = w * a[j];
                }
                self.tip_count += 1;
            }
            self.add_row(&a[..m], w, v[k]);
        }
    }

    /// Builds H and g for a command at the current state. Returns the task errors.
    pub fn build(&mut self, state: &mut ArmState, command: &Command, scale: &[f64]) -> TaskErrors {
        self.clear();
        let n = state.shapes().len();
        let mut errors = TaskErrors::default();
        let tip = BackbonePoint::tip(n);
        match &command.tip {
            TipCommand::None => {}
            TipCommand::Pose(t) => {
                let pose = state.point_jacobian(tip, &mut self.jacobian);
                let e_p = t.pose.translation.vector - pose.translation.vector;
                let target = t.pose.rotation.to_rotation_matrix();
                let e_o = rotation::log(&(target.matrix() * pose.rotation.matrix().transpose()));
                errors.position = e_p.norm();
                errors.orientation = e_o.norm();
                // One common scale for both parts, so position and orientation arrive together (a straight path in
                // pose space) instead of the faster one finishing first and leaving the other to a contorted arm.
                let (v, w) = (t.position_gain * e_p, t.orientation_gain * e_o);
                let common = 1.0_f64.min(t.max_speed / v.norm()).min(t.max_angular_speed / w.norm());
                let (v, w) = (v * common, w * common);
                self.add_jacobian_rows(0..3, scale, t.position_weight, &v, true);
                self.add_jacobian_rows(3..6, scale, t.orientation_weight, &w, true);
            }
            TipCommand::Position(t) => {
                let pose = state.point_jacobian(tip, &mut self.jacobian);
                let e_p = t.position - pose.translation.vector;
                errors.position = e_p.norm();
                let v = saturate(t.gain * e_p, t.max_speed);
                self.add_jacobian_rows(0..3, scale, t.weight, &v, true);
            }
            TipCommand::Twist(t) => {
                state.point_jacobian(tip, &mut self.jacobian);
                self.add_jacobian_rows(0..3, scale, t.linear_weight, &t.linear, true);
                if t.angular_weight > 0.0 {
                    self.add_jacobian_rows(3..6, scale, t.angular_weight, &t.angular, true);
                }
            }
        }
        for p in &command.points {
            let pose = state.point_jacobian(p.at, &mut self.jacobian);
            let e = p.position - pose.translation.vector;
            errors.point = errors.point.max(e.norm());
            let v = saturate(p.gain * e, p.max_speed);
            self.add_jacobian_rows(0..3, scale, p.weight, &v, false);
        }
        let m = scale.len();
        for t in &command.shapes {
            let Some(current) = state.shapes().get(t.section).copied() else { continue };
            let jf2 = state.shape_jacobian();
            let mut a = [0.0; MAX_ACTUATORS];
            let row = |r: usize, a: &mut [f64; MAX_ACTUATORS]| {
                for j in 0..m {
                    a[j] = jf2[(3 * t.section + r, j)] * scale[j];
                }
            };
            let mut rows: [(usize, f64, f64); 3] = [(0, 0.0, 0.0); 3];
            let mut count = 0;
            if let Some(s) = t.length {
                errors.length = errors.length.max((s - current.s).abs());
                rows[count] = (0, t.length_weight, t.gain * (s - current.s));
                count += 1;
            }
            if let Some((kappa, phi)) = t.curvature {
                let want = Shape::from_polar(current.s, kappa, phi);
                let (ex, ey) = (want.kx - current.kx, want.ky - current.ky);
                errors.curvature = errors.curvature.max(ex.hypot(ey));
                rows[count] = (1, t.curvature_weight, t.gain * ex);
                rows[count + 1] = (2, t.curvature_weight, t.gain * ey);
                count += 2;
            }
            for &(r, w, v) in &rows[..count] {
                row(r, &mut a);
                self.add_row(&a[..m], w, v);
            }
        }
        if let Some(p) = &command.posture {
            let q = state.actuators();
            for j in 0..m {
                let mut a = [0.0; MAX_ACTUATORS];
                a[j] = 1.0;
                self.add_row(&a[..m], p.weight, p.gain * (p.actuators[j] - q[j]) / scale[j]);
            }
        }
        errors
    }

    /// Smallest singular value of the weighted tip rows (0 rows: none, returns `None`).
    pub fn tip_sigma_min(&self) -> Option<f64> {
        let rows = &self.tip_rows[..self.tip_count];
        let gram = |i: usize, j: usize| rows[i].iter().zip(&rows[j]).map(|(a, b)| a * b).sum::<f64>();
        let smallest = match self.tip_count {
            0 => return None,
            3 => Matrix3::from_fn(gram).symmetric_eigenvalues().min(),
            6 => Matrix6::from_fn(gram).symmetric_eigenvalues().min(),
            k => {
                // Only 3 or 6 tip rows are ever recorded; anything else is handled conservatively.
                debug_assert!(false, "unexpected tip row count {k}");
                0.0
            }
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
