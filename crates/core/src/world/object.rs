//! Graspable objects: bodies the arm may touch and lift. The controller sees one as an obstacle until a plan lets
//! the arm wrap it; the physics scene makes it a dynamic body with mass and friction.

use super::{Obstacle, ObstacleShape};

/// A graspable object: a dynamic body in the physics scene.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspObject {
    /// Shape and initial pose (world frame).
    pub body: Obstacle,
    /// Mass, kg.
    pub mass: f64,
    /// Friction coefficient.
    pub friction: f64,
}

impl GraspObject {
    /// Radius of the horizontal circle that encloses the object around its vertical axis, m.
    pub fn wrap_radius(&self) -> f64 {
        match &self.body.shape {
            ObstacleShape::Sphere { radius } | ObstacleShape::Cylinder { radius, .. } => *radius,
            ObstacleShape::Capsule { radius, .. } => *radius,
            ObstacleShape::Box { half_extents } => half_extents.x.hypot(half_extents.y),
            ObstacleShape::ConvexMesh { points } => points.iter().map(|p| p.x.hypot(p.y)).fold(0.0, f64::max),
            ObstacleShape::TriMesh { .. } | ObstacleShape::Tunnel(_) => 0.0,
        }
    }
}
