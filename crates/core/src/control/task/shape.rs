//! Section shape targets ([`ShapeTargets`]): a target arc length and/or curvature (κ, φ) per section, what wrapping
//! an object or following a tunnel asks of the whole arm.
//!
//! ```text
//! ½ w_s² (J_f2[s_i] diag(r) x − K (s* − s))²  +  ½ w_κ² ‖J_f2[κx_i, κy_i] diag(r) x − K (κ*(s) − κ)‖²
//! ```
//!
//! J_f2 the shape Jacobian ∂(s, κx, κy)/∂q, κ* the target curvature vector (κ cos φ, κ sin φ).

use super::nonneg;
use super::{Command, Dims, Task};
use crate::control::MAX_ACTUATORS;
use crate::control::ingredient::TickContext;
use crate::control::objective::{Objective, TaskErrors};
use crate::kinematics::Shape;

/// A whole-arm shape target for one section: what wrapping an object or following a tunnel needs.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeTarget {
    /// Section index.
    pub section: usize,
    /// Target arc length s, m (None: free).
    pub length: Option<f64>,
    /// Target curvature κ (1/m) and bending direction φ (rad) (None: free).
    pub curvature: Option<(f64, f64)>,
    /// Gain, 1/s. Default 4.
    pub gain: f64,
    /// Weight of the length row (per m/s). Default 1.
    pub length_weight: f64,
    /// Weight of the two curvature rows (per (1/m)/s). Default 0.1.
    pub curvature_weight: f64,
}

impl ShapeTarget {
    /// A target for section `section` with the default gain and weights and nothing fixed yet.
    pub fn new(section: usize) -> Self {
        ShapeTarget { section, length: None, curvature: None, gain: 4.0, length_weight: 1.0, curvature_weight: 0.1 }
    }

    /// Sets the target curvature and direction.
    pub fn curvature(mut self, kappa: f64, phi: f64) -> Self {
        self.curvature = Some((kappa, phi));
        self
    }

    /// Sets the target length.
    pub fn length(mut self, s: f64) -> Self {
        self.length = Some(s);
        self
    }
}

/// The shape-targets task.
pub struct ShapeTargets;

impl Task for ShapeTargets {
    fn name(&self) -> &'static str {
        "shapes"
    }

    fn check(&self, command: &Command, dims: Dims) -> Result<(), &'static str> {
        let ok = |v: f64| v.is_finite();
        for s in &command.shapes {
            if s.section >= dims.sections {
                return Err("shape target names a section the robot does not have");
            }
            if s.length.is_some_and(|v| !ok(v)) || s.curvature.is_some_and(|(k, p)| !ok(k) || !ok(p)) {
                return Err("shape target is not finite");
            }
            if ![s.gain, s.length_weight, s.curvature_weight].into_iter().all(nonneg) {
                return Err("shape target gains and weights must be non-negative and finite");
            }
        }
        Ok(())
    }

    fn add(&self, ctx: &mut TickContext, command: &Command, objective: &mut Objective, errors: &mut TaskErrors) {
        let m = ctx.scale.len();
        let scale = ctx.scale;
        for t in &command.shapes {
            let Some(current) = ctx.state.shapes().get(t.section).copied() else { continue };
            let jf2 = ctx.state.shape_jacobian();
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
                objective.add_row(&a[..m], w, v);
            }
        }
    }
}
