//! Actuator travel and rate limits as a box on the normalised rates, and section shape limits as linearised rows.
//!
//! Rates are normalised per actuator, x_i = u_i / r_i with r_i its rate limit, so every box is within [−1, 1].
//! With q_i the measured value, [q_min, q_max] the travel, δ_i = influence_fraction · (q_max − q_min) and γ the
//! limit gain:
//!
//! ```text
//! upper_i = min(1, (q_max − q)/δ_i, γ (q_max − q)/(r_i dt))      inside the travel
//! upper_i = max(−1, (q_max − q)/δ_i − ρ)                         above q_max: a demand to come back
//! ```
//!
//! (ρ = 0.1, so that the return crosses back inside in finite time instead of approaching the bound forever)
//!
//! and symmetrically for lower_i. Inside the margin δ the allowed speed toward a bound falls linearly to zero (as
//! Drake's velocity limit with an influence margin); the γ term keeps the next state inside. A start outside the
//! travel turns the violated side into a bounded demand to move back, and lower ≤ upper always holds, so the box is
//! never infeasible (the failure mode of pink #206).
//!
//! Shape limits g(q) ≤ g_max (κ² ≤ κ_max², s ≤ s_max, −s ≤ −s_min) are linearised like collision rows:
//! ∇g J_f2 diag(r) x ≤ [`damper_bound`] of the margin g_max − g, with the same influence fraction as the travel: the
//! [`ShapeLimits`] constraint ingredient. The box is not an ingredient: it is the solver's fixed first 2m rows, and
//! the projection every answer goes through.

use nalgebra::DMatrix;

use super::config::LimitConfig;
use super::ingredient::{Constraint, ConstraintKind, RowCapacity, Rows, TickContext};
pub use super::ingredient::{damper_bound, write_row};
use crate::robot::Robot;

/// Smallest return speed, as a fraction of the rate limit, demanded of an actuator outside its travel.
pub const RETURN_FLOOR: f64 = 0.1;

/// Computes the box for normalised rates. `scale[i]` is r_i.
pub fn rate_box(robot: &Robot, q: &[f64], dt: f64, cfg: &LimitConfig, lower: &mut [f64], upper: &mut [f64]) {
    for i in 0..q.len() {
        let range = robot.limits.travel[i];
        let r = robot.limits.max_rate[i];
        let margin = cfg.influence_fraction * (range.max - range.min);
        let (to_max, to_min) = (range.max - q[i], q[i] - range.min);
        let up = if to_max >= 0.0 {
            1.0_f64.min(to_max / margin).min(cfg.gain * to_max / (r * dt))
        } else {
            (to_max / margin - RETURN_FLOOR).max(-1.0)
        };
        let lo = if to_min >= 0.0 {
            (-1.0_f64).max(-to_min / margin).max(-cfg.gain * to_min / (r * dt))
        } else {
            (-to_min / margin + RETURN_FLOOR).min(1.0)
        };
        if lo <= up {
            (lower[i], upper[i]) = (lo, up);
        } else {
            let mid = 0.5 * (lo + up);
            (lower[i], upper[i]) = (mid, mid);
        }
    }
}

/// Clips `x` into the box.
pub fn project(x: &mut [f64], lower: &[f64], upper: &[f64]) {
    for ((v, lo), up) in x.iter_mut().zip(lower).zip(upper) {
        *v = v.clamp(*lo, *up);
    }
}

/// The shape-limit constraint ingredient: three rows per section (curvature, longest, shortest), every one that
/// can bind written (a [`RowCapacity::Kept`] capacity of 3n).
pub struct ShapeLimits {
    sections: usize,
}

impl ShapeLimits {
    /// The shape limits of `robot`'s sections.
    pub fn new(robot: &Robot) -> Self {
        ShapeLimits { sections: robot.section_count() }
    }
}

impl Constraint for ShapeLimits {
    fn name(&self) -> &'static str {
        "shape_limits"
    }

    fn capacity(&self) -> RowCapacity {
        RowCapacity::Kept(3 * self.sections)
    }

    fn kind(&self) -> ConstraintKind {
        ConstraintKind::Shape
    }

    /// Writes the rows that can bind, in section order.
    fn write(&mut self, ctx: &mut TickContext, rows: &mut Rows) {
        let state = &*ctx.state;
        shape_rows(ctx.robot, state.shapes(), state.shape_jacobian(), ctx.scale, ctx.dt, &ctx.config.limits, rows);
    }
}

/// The shape-limit rows of every section that can bind. `shape_jacobian` is J_f2 (3n × m), `scale` the rate limits.
/// (Explicit arguments rather than the context: references passed as arguments let the compiler keep the Jacobian
/// out of the rows' way.)
fn shape_rows(
    robot: &Robot,
    shapes: &[crate::kinematics::Shape],
    shape_jacobian: &DMatrix<f64>,
    scale: &[f64],
    dt: f64,
    cfg: &LimitConfig,
    rows: &mut Rows,
) {
    let m = scale.len();
    let mut a = [0.0; super::MAX_ACTUATORS];
    let a = &mut a[..m];
    let mut push = |a: &[f64], gap: f64, margin: f64, recovery: f64| {
        rows.push(a, |reach| damper_bound(gap, reach, margin, cfg.gain, dt, recovery));
    };
    for (i, (spec, sh)) in robot.sections.iter().zip(shapes).enumerate() {
        let kmax = spec.max_curvature;
        // κ² ≤ κ_max², divided by 2 κ_max: (κx κ̇x + κy κ̇y)/κ_max ≤ γ (κ_max² − κ²)/(2 κ_max dt).
        for (j, v) in a.iter_mut().enumerate() {
            *v = (sh.kx * shape_jacobian[(3 * i + 1, j)] + sh.ky * shape_jacobian[(3 * i + 2, j)]) / kmax * scale[j];
        }
        let margin = cfg.influence_fraction * kmax;
        let gap = (kmax * kmax - sh.kappa() * sh.kappa()) / (2.0 * kmax);
        push(a, gap, margin, cfg.curvature_recovery);
        // s ≤ s_max.
        for (j, v) in a.iter_mut().enumerate() {
            *v = shape_jacobian[(3 * i, j)] * scale[j];
        }
        let margin = cfg.influence_fraction * (spec.length.max - spec.length.min);
        push(a, spec.length.max - sh.s, margin, cfg.length_recovery);
        // −s ≤ −s_min.
        for v in a.iter_mut() {
            *v = -*v;
        }
        push(a, sh.s - spec.length.min, margin, cfg.length_recovery);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> Robot {
        Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/air-octor.toml")).unwrap()
    }

    #[test]
    fn box_is_full_rate_in_the_middle_and_closes_at_the_bounds() {
        let r = robot();
        let cfg = LimitConfig::default();
        let (mut lo, mut up) = (vec![0.0; 6], vec![0.0; 6]);
        let mid: Vec<f64> = r.limits.travel.iter().map(|t| t.mid()).collect();
        rate_box(&r, &mid, 0.002, &cfg, &mut lo, &mut up);
        assert!(lo.iter().all(|&v| v == -1.0) && up.iter().all(|&v| v == 1.0));
        let at_max: Vec<f64> = r.limits.travel.iter().map(|t| t.max).collect();
        rate_box(&r, &at_max, 0.002, &cfg, &mut lo, &mut up);
        assert!(up.iter().all(|&v| v == 0.0) && lo.iter().all(|&v| v == -1.0));
    }

    #[test]
    fn start_outside_demands_return_and_stays_feasible() {
        let r = robot();
        let cfg = LimitConfig::default();
        let (mut lo, mut up) = (vec![0.0; 6], vec![0.0; 6]);
        let mut q: Vec<f64> = r.limits.travel.iter().map(|t| t.mid()).collect();
        q[0] = r.limits.travel[0].max + 0.01;
        q[1] = r.limits.travel[1].min - 1.0;
        rate_box(&r, &q, 0.002, &cfg, &mut lo, &mut up);
        assert!(up[0] < 0.0 && lo[0] == -1.0, "{} {}", lo[0], up[0]);
        assert!(lo[1] == 1.0 && up[1] == 1.0);
        assert!(lo.iter().zip(&up).all(|(a, b)| a <= b));
    }

    #[test]
    fn redundant_rows_are_dropped() {
        let mut a = DMatrix::zeros(2, 2);
        let mut b = vec![0.0; 2];
        assert!(!write_row(&mut a, &mut b, 0, &[0.5, 0.5], |_| 2.0));
        assert!(write_row(&mut a, &mut b, 1, &[0.5, -0.25], |reach| reach / 7.5));
        assert_eq!((a[(1, 0)], a[(1, 1)], b[1]), (1.0, -0.5, 0.2));
        assert!(!write_row(&mut a, &mut b, 1, &[0.0, 0.0], |_| -1.0));
    }

    #[test]
    fn damper_ramps_and_recovers() {
        // Far from the limit: the ramp allows the full reach at the margin's edge.
        assert_eq!(damper_bound(0.1, 2.0, 0.1, 0.5, 0.002, 1.0), 2.0);
        assert_eq!(damper_bound(0.05, 2.0, 0.1, 0.5, 0.002, 1.0), 1.0);
        // Very close: the one-tick term binds.
        assert!((damper_bound(1e-4, 2.0, 0.1, 0.5, 0.002, 1.0) - 0.002).abs() < 1e-12);
        // Violated: a capped return.
        assert_eq!(damper_bound(-0.5, 2.0, 0.1, 0.5, 0.002, 0.3), -0.3);
    }
}
