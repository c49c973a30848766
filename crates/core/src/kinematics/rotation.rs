//! The rotation vector (axis × angle) of a rotation matrix, accurate at every angle: what orientation errors and
//! finite differences need. nalgebra's axis–angle goes through an acos of the trace, which loses half the digits
//! near the identity.

use nalgebra::{Matrix3, Vector3};

/// log(R) as a rotation vector (unit axis times angle in [0, π]).
pub fn log(r: &Matrix3<f64>) -> Vector3<f64> {
    // sin θ · axis from the skew part, cos θ from the trace: θ = atan2 is accurate everywhere.
    let s = 0.5 * Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]);
    let sin = s.norm();
    let cos = 0.5 * (r.trace() - 1.0);
    let angle = sin.atan2(cos);
    if sin > 1e-6 || cos > 0.0 {
        // θ / sin θ → 1 as θ → 0, and sin is well above rounding when θ is not near π.
        let factor = if sin > 0.0 { angle / sin } else { 1.0 };
        return s * factor;
    }
    // θ near π: the axis from the symmetric part, R + I = 2 a aᵀ (+ O(π − θ)), sign fixed by the skew part.
    let b = (r + Matrix3::identity()) * 0.5;
    let k = (0..3).max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)])).unwrap_or(0);
    let mut axis: Vector3<f64> = b.column(k).into();
    axis /= b[(k, k)].max(f64::MIN_POSITIVE).sqrt();
    let axis = axis.normalize();
    let axis = if axis.dot(&s) < 0.0 { -axis } else { axis };
    axis * angle
}

/// Whether `r` is a proper rotation matrix: finite, orthonormal (RᵀR = I to 1e-6) and of determinant +1. What a
/// rotation given by a user (a target, a tracker's pose) must be.
pub fn is_proper(r: &Matrix3<f64>) -> bool {
    r.iter().all(|v| v.is_finite()) && (r.transpose() * r - Matrix3::identity()).norm() < 1e-6 && r.determinant() > 0.0
}

/// The orientation error from `current` to `target` (both in one frame): log(R* Rᵀ), the rotation vector, in that
/// frame, that turns `current` into `target`. What an orientation task drives to zero.
pub fn error(target: &Matrix3<f64>, current: &Matrix3<f64>) -> Vector3<f64> {
    log(&(target * current.transpose()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rotations are proper; reflections, scaled matrices and non-finite ones are not.
    #[test]
    fn proper_rotations_are_told_from_other_matrices() {
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -1.2, 2.5).into_inner();
        assert!(is_proper(&r) && is_proper(&Matrix3::identity()));
        assert!(!is_proper(&(r * 1.01)) && !is_proper(&Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0))));
        let mut bad = r;
        bad[(1, 2)] = f64::NAN;
        assert!(!is_proper(&bad));
    }
    use nalgebra::Rotation3;

    #[test]
    fn recovers_rotation_vectors() {
        for &(angle, axis) in &[
            (0.0, Vector3::x()),
            (1e-12, Vector3::new(1.0, 2.0, 3.0)),
            (1e-5, Vector3::new(0.0, 1.0, 1.0)),
            (1.0, Vector3::new(-1.0, 0.5, 0.2)),
            (3.0, Vector3::new(0.3, -0.2, 1.0)),
            (std::f64::consts::PI - 1e-9, Vector3::new(1.0, 1.0, 0.0)),
        ] {
            let v = axis.normalize() * angle;
            let r = Rotation3::new(v);
            let got = log(r.matrix());
            assert!((got - v).norm() < 1e-9 * angle.max(1e-3), "{angle}: {got} vs {v}");
            assert!(got.iter().all(|x| x.is_finite()));
        }
    }
}
