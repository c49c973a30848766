//! Kinematics of constant-curvature sections and of the chain they form (the paper's f1 and its D-H chain).
//!
//! Owns the geometry from shape coordinates to poses: [`section`] for one arc, [`chain`] for the composed arm and
//! its Jacobians, [`backbone`] for sampling the body into points and capsules. It knows nothing of actuators; the
//! [`crate::actuation`] module maps actuator values to the [`Shape`]s used here.

pub mod arc;
pub mod backbone;
pub mod body;
pub mod chain;
pub mod rotation;
pub mod section;

pub use backbone::Capsule;
pub use body::Body;
pub use chain::{BackbonePoint, ChainState, point_pose};
pub use section::{PolarShape, SectionPartials, Shape};
