//! What the controller commands when the QP gives no usable answer: holding, or the unconstrained damped least
//! squares rates made safe by clipping to the box and scaling down until the linearised rows hold.

use nalgebra::DMatrix;

use super::limits::project;

/// Scratch for the fallback, allocated once.
pub struct Fallback {
    factor: DMatrix<f64>,
}

impl Fallback {
    /// Scratch for `m` variables.
    pub fn new(m: usize) -> Self {
        Fallback { factor: DMatrix::zeros(m, m) }
    }

    /// Solves H x = −g by an in-place Cholesky factorisation (H symmetric positive definite). False if H is not.
    pub fn least_squares(&mut self, h: &DMatrix<f64>, g: &[f64], x: &mut [f64]) -> bool {
        let m = g.len();
        let l = &mut self.factor;
        l.copy_from(h);
        for j in 0..m {
            let mut d = l[(j, j)];
            for k in 0..j {
                d -= l[(j, k)] * l[(j, k)];
            }
            if !(d > 0.0 && d.is_finite()) {
                return false;
            }
            let d = d.sqrt();
            l[(j, j)] = d;
            for i in j + 1..m {
                let mut v = l[(i, j)];
                for k in 0..j {
                    v -= l[(i, k)] * l[(j, k)];
                }
                l[(i, j)] = v / d;
            }
        }
        // L y = −g, then Lᵀ x = y.
        for i in 0..m {
            let mut v = -g[i];
            for k in 0..i {
                v -= l[(i, k)] * x[k];
            }
            x[i] = v / l[(i, i)];
        }
        for i in (0..m).rev() {
            let mut v = x[i];
            for k in i + 1..m {
                v -= l[(k, i)] * x[k];
            }
            x[i] = v / l[(i, i)];
        }
        x.iter().all(|v| v.is_finite())
    }
}

/// Makes `x` satisfy the box and, by scaling it toward the box point nearest zero, the dense rows a·x ≤ b that it
/// violates (a row that is violated even there forces the hold point).
pub fn make_safe(x: &mut [f64], lower: &[f64], upper: &[f64], dense_a: &DMatrix<f64>, dense_b: &[f64], used: usize) {
    project(x, lower, upper);
    let m = x.len();
    let hold = |i: usize| 0.0_f64.clamp(lower[i], upper[i]);
    let mut alpha = 1.0_f64;
    for r in 0..used {
        let (mut ax, mut a0) = (0.0, 0.0);
        for j in 0..m {
            ax += dense_a[(r, j)] * x[j];
            a0 += dense_a[(r, j)] * hold(j);
        }
        if ax > dense_b[r] {
            // Along hold + α (x − hold): a0 + α (ax − a0) ≤ b.
            alpha = if a0 < dense_b[r] { alpha.min((dense_b[r] - a0) / (ax - a0)) } else { 0.0 };
        }
    }
    for (j, v) in x.iter_mut().enumerate() {
        let h = hold(j);
        *v = h + alpha.clamp(0.0, 1.0) * (*v - h);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves() {
        let h = DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 3.0]);
        let mut x = [0.0; 2];
        assert!(Fallback::new(2).least_squares(&h, &[-1.0, -2.0], &mut x));
        let r = &h * nalgebra::DVector::from_row_slice(&x);
        assert!((r[0] - 1.0).abs() < 1e-14 && (r[1] - 2.0).abs() < 1e-14);
        assert!(!Fallback::new(2).least_squares(
            &DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]),
            &[0.0; 2],
            &mut x
        ));
    }

    #[test]
    fn scaling_respects_rows() {
        let a = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let mut x = [0.8, 0.4];
        make_safe(&mut x, &[-1.0; 2], &[1.0; 2], &a, &[0.2], 1);
        assert!((x[0] - 0.2).abs() < 1e-15 && (x[1] - 0.1).abs() < 1e-15);
        let mut x = [0.8, 0.4];
        make_safe(&mut x, &[-1.0; 2], &[1.0; 2], &a, &[-0.2], 1);
        assert_eq!(x, [0.0, 0.0]);
    }
}
