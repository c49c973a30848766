//! The one boundary between nalgebra (all of wholearm's math) and glam (parry's and rapier's math types).
//!
//! Conversions are plain component copies; nothing else in the crate touches glam types directly.

use nalgebra::{Isometry3, IsometryMatrix3, Quaternion, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};

/// nalgebra vector → glam vector.
pub fn to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// glam vector → nalgebra vector.
pub fn from_glam(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// nalgebra unit quaternion → glam quaternion.
pub fn rotation_to_glam(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i, q.j, q.k, q.w)
}

/// glam quaternion → nalgebra unit quaternion (renormalised).
pub fn rotation_from_glam(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z))
}

/// nalgebra isometry → parry pose.
pub fn pose_to_glam(iso: &Isometry3<f64>) -> Pose {
    Pose::from_parts(to_glam(&iso.translation.vector), rotation_to_glam(&iso.rotation))
}

/// parry pose → nalgebra isometry.
pub fn pose_from_glam(pose: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(from_glam(pose.translation).into(), rotation_from_glam(pose.rotation))
}

/// A rotation-matrix isometry (the kinematics' frames) → a quaternion isometry.
pub fn to_isometry(frame: &IsometryMatrix3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(frame.translation, UnitQuaternion::from_rotation_matrix(&frame.rotation))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let iso = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.4, 0.5, -0.6));
        let back = pose_from_glam(&pose_to_glam(&iso));
        assert!((back.to_homogeneous() - iso.to_homogeneous()).abs().max() < 1e-15);
        let p = Vector3::new(1.0, 2.0, 3.0);
        let moved = pose_to_glam(&iso).transform_point(to_glam(&p));
        assert!((from_glam(moved) - (iso * nalgebra::Point3::from(p)).coords).norm() < 1e-15);
    }
}
