//! Task descriptions: what the arm is asked to do, as plain data in the world frame (the robot's base pose, the
//! target, the tunnel or the object), independent of any scenario file, physics engine or loop.
//!
//! A tunnel is used through a [`TunnelFrame`], which owns the one definition of "depth along the tunnel" that the
//! explore plan commands and a run measures.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use wholearm_core::kinematics::Shape;
use wholearm_core::world::{GraspObject, Obstacle, ObstacleShape, Tunnel};

use crate::planner::CannotDo;

/// Bring the tip to a position and, if given, an orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct ReachTask {
    /// Pose of the robot's base frame in the world.
    pub base: Isometry3<f64>,
    /// Target tip position, world frame, m.
    pub position: Vector3<f64>,
    /// Target tip orientation, world frame; `None`: position only.
    pub rotation: Option<UnitQuaternion<f64>>,
    /// The target moves (position targets only); `None`: it stays.
    pub motion: Option<TargetMotion>,
}

/// A target moving back and forth about its position: p(t) = p + a sin(2π (t − t₀) / T) from t₀ on (a moving
/// object to follow, a tracking test).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetMotion {
    /// Amplitude a, world frame, m.
    pub amplitude: Vector3<f64>,
    /// Period T, s.
    pub period: f64,
    /// Start t₀, s.
    pub from: f64,
}

impl TargetMotion {
    /// The target's offset from its position and its velocity at time `t`, world frame.
    pub fn at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        if t < self.from {
            return (Vector3::zeros(), Vector3::zeros());
        }
        let w = std::f64::consts::TAU / self.period;
        let phase = w * (t - self.from);
        (self.amplitude * phase.sin(), self.amplitude * (w * phase.cos()))
    }
}

/// Align the tip with a tunnel's entrance, follow its centreline to a depth with the tip's z axis along it, dwell,
/// retract.
#[derive(Clone, Debug, PartialEq)]
pub struct ExploreTask {
    /// Pose of the robot's base frame in the world.
    pub base: Isometry3<f64>,
    /// The tunnel, world frame (its shape must be [`ObstacleShape::Tunnel`]).
    pub tunnel: Obstacle,
    /// Depth to reach along the centreline from the entrance, m.
    pub depth: f64,
    /// Insertion and retraction speed along the centreline, m/s.
    pub speed: f64,
    /// Distance before the entrance at which to align, m.
    pub standoff: f64,
    /// The arm's shape when the exploration begins (base first); `None`: the robot's home shape. The planner
    /// checks the approach from it to the align shape and, where the straight move is blocked (a hole in a
    /// block's underside, the start above it), routes it through other shapes or refuses it.
    pub start: Option<Vec<Shape>>,
}

/// Wrap distal sections around an object, lift it, hold it and, if asked, set it down somewhere else and let go.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspTask {
    /// Pose of the robot's base frame in the world.
    pub base: Isometry3<f64>,
    /// The object at its initial pose, world frame.
    pub object: GraspObject,
    /// The other obstacles the arm must keep clear of (the object's support among them), world frame.
    pub obstacles: Vec<Obstacle>,
    /// Number of distal sections that wrap (at least one section must stay to lift); `None`: the planner chooses.
    pub sections: Option<usize>,
    /// The arm's shape when the grasp begins (base first); `None`: the robot's home shape. The planner checks the
    /// approach from it.
    pub start: Option<Vec<Shape>>,
    /// How much tighter than conforming the wrap curvature is (fraction).
    pub squeeze: f64,
    /// Commanded lift, m.
    pub lift: f64,
    /// Time to hold after lifting, s.
    pub hold: f64,
    /// Where to set the object down after the hold: its centre, world frame, m (it keeps the orientation the wrap
    /// holds it in); `None`: hold, and the task ends holding it.
    pub place: Option<Vector3<f64>>,
}

/// A tunnel placed in the world, with its entrance: the centreline by depth from the entrance and back.
#[derive(Clone, Debug, PartialEq)]
pub struct TunnelFrame {
    tunnel: Tunnel,
    pose: Isometry3<f64>,
    inverse: Isometry3<f64>,
    entrance: f64,
}

impl TunnelFrame {
    /// The frame of `obstacle`, or why it is no tunnel the arm can explore.
    pub fn new(obstacle: &Obstacle) -> Result<TunnelFrame, CannotDo> {
        let ObstacleShape::Tunnel(tunnel) = &obstacle.shape else {
            return Err(CannotDo::new(format!("obstacle \"{}\" is not a tunnel", obstacle.name)));
        };
        if tunnel.centreline.len() < 2 || tunnel.length() <= 0.0 || !tunnel.length().is_finite() {
            return Err(CannotDo::new(format!("tunnel \"{}\" has no centreline to follow", obstacle.name)));
        }
        Ok(TunnelFrame {
            tunnel: tunnel.clone(),
            pose: obstacle.pose,
            inverse: obstacle.pose.inverse(),
            // A centreline that never enters its block: depths count from its first point.
            entrance: tunnel.entrance_arc_length().unwrap_or(0.0),
        })
    }

    /// The tunnel, in its own frame.
    pub fn tunnel(&self) -> &Tunnel {
        &self.tunnel
    }

    /// The tunnel's pose in the world.
    pub fn pose(&self) -> &Isometry3<f64> {
        &self.pose
    }

    /// Its inverse: world to tunnel frame.
    pub fn inverse(&self) -> &Isometry3<f64> {
        &self.inverse
    }

    /// Arc length of the centreline before the entrance, m.
    pub fn entrance(&self) -> f64 {
        self.entrance
    }

    /// The passage's radius, m.
    pub fn radius(&self) -> f64 {
        self.tunnel.radius
    }

    /// How deep the centreline goes from the entrance to its end, m.
    pub fn deepest(&self) -> f64 {
        self.tunnel.length() - self.entrance
    }

    /// Depth of a world point along the centreline, from the entrance (negative before it), m.
    pub fn depth_of(&self, world: &Vector3<f64>) -> f64 {
        let local = (self.inverse * Point3::from(*world)).coords;
        self.tunnel.depth_along(&local) - self.entrance
    }

    /// The centreline point and unit tangent at `depth` from the entrance, tunnel frame.
    pub fn point_at(&self, depth: f64) -> (Vector3<f64>, Vector3<f64>) {
        self.tunnel.point_at(self.entrance + depth)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tilted() -> Obstacle {
        let tunnel = Tunnel {
            block_half_extents: Vector3::new(0.2, 0.2, 0.08),
            centreline: vec![Vector3::new(0.0, 0.0, -0.15), Vector3::new(0.0, 0.0, 0.15)],
            radius: 0.055,
        };
        let pose = Isometry3::new(Vector3::new(0.484, 0.0, 0.994), Vector3::new(0.0, 0.643, 0.0));
        Obstacle { name: "tilted".into(), shape: ObstacleShape::Tunnel(tunnel), pose }
    }

    /// Depth counts from the entrance (where the centreline enters the block) along the centreline: the depth of
    /// the centreline point at depth d is d, before the entrance too.
    #[test]
    fn depth_counts_from_the_entrance_along_the_centreline() {
        let frame = TunnelFrame::new(&tilted()).unwrap();
        assert!((frame.entrance() - 0.07).abs() < 1e-12);
        assert!((frame.deepest() - 0.23).abs() < 1e-12);
        for d in [-0.03, 0.0, 0.05, 0.2] {
            let (p, _) = frame.point_at(d);
            let world = (frame.pose() * Point3::from(p)).coords;
            assert!((frame.depth_of(&world) - d).abs() < 1e-12, "{d}");
        }
    }

    #[test]
    fn only_a_tunnel_has_a_frame() {
        let ball = Obstacle { shape: ObstacleShape::Sphere { radius: 0.1 }, ..tilted() };
        assert_eq!(TunnelFrame::new(&ball).unwrap_err().to_string(), "cannot do: obstacle \"tilted\" is not a tunnel");
    }
}
