//! What the controller is asked to do this tick: a [`Command`], any combination of the task ingredients'
//! targets ([`super::task`], where each is defined with the rows it adds).
//!
//! Every task asks for a velocity v_k of some quantity with Jacobian J_k and adds ½ w_k² ‖J_k u − v_k‖² to the
//! objective. For targets, v_k = K e saturated to a maximum speed, e the error. Weights set priorities (tip ≫ shape
//! ≫ posture with ratios of 10²–10³ approximates a strict hierarchy well at these sizes).

pub use super::task::{
    Aim, Command, PointTarget, PointingTarget, PoseTarget, PositionTarget, Posture, ShapeTarget, TipCommand,
    TwistCommand,
};
