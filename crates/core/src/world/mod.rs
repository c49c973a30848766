//! The world the arm moves in: obstacles and the geometry queries between them and the arm.
//!
//! One description ([`Obstacle`]; a [`GraspObject`] is one with mass and friction) feeds the controller's collision constraints (through [`ProximityQuery`]) and,
//! later in the pipeline, the physics scene. An [`ObstacleSet`] finds the obstacles near the arm through its broad
//! phase ([`broad`]); a sensor's points or voxels come as a [`PointCloud`] ([`cloud`]), a frame at a time. This module is also the only place where parry's glam types meet
//! wholearm's nalgebra types ([`convert`]).

pub mod broad;
pub mod cloud;
pub mod convert;
pub mod epa;
pub mod mesh;
pub mod object;
pub mod obstacle;
pub mod points_file;
pub mod proximity;
pub mod sample;
pub mod set;
pub mod tunnel;

pub use cloud::{CloudError, CloudId, CloudSettings, PointCloud, VoxelGrid};
pub use object::GraspObject;
pub use obstacle::{Aabb3, ContactBound, Obstacle, ObstacleEntry, ObstacleError, ObstacleId, ObstacleShape};
pub use proximity::{Proximity, ProximityQuery};
pub use set::{ObstacleSet, ObstacleSource};
pub use tunnel::{Bend, Tunnel};
