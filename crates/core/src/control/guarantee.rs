//! The controller's guarantee, checked from outside, in one place: every tick's rates are finite, within the rate
//! limits, and over the period never take an actuator inside its travel outside it, nor one outside further out;
//! a measurement that is not finite gets zero rates. Runs, the soak, the C ABI and the tests check every tick with
//! [`check`], so the claim has one definition and one tolerance.

use crate::robot::ActuatorLimits;

/// Relative slack of the checks: rates may exceed their limit, and a step may cross a travel bound, by this fraction
/// of the limit or of the travel (the box is exact up to rounding: q + dt·(bound − q)/dt need not land on the bound).
pub const TOLERANCE: f64 = 1e-12;

/// How a tick's rates broke the guarantee; `index` is the actuator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Breach {
    /// A rate is NaN or infinite.
    NonFinite {
        /// Actuator.
        index: usize,
    },
    /// |rate| beyond the actuator's rate limit.
    RateLimit {
        /// Actuator.
        index: usize,
        /// The rate sent.
        rate: f64,
        /// Its limit.
        limit: f64,
    },
    /// An actuator inside its travel would leave it within the period.
    LeavesTravel {
        /// Actuator.
        index: usize,
        /// Where it is.
        from: f64,
        /// Where the rate takes it.
        to: f64,
    },
    /// An actuator outside its travel is driven further out.
    FurtherOut {
        /// Actuator.
        index: usize,
    },
    /// A measurement was not finite and the rates did not hold.
    NoHold {
        /// Actuator.
        index: usize,
    },
}

impl std::fmt::Display for Breach {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Breach::NonFinite { index } => write!(f, "actuator {index}: rate is not finite"),
            Breach::RateLimit { index, rate, limit } => {
                write!(f, "actuator {index}: rate {rate} beyond its limit {limit}")
            }
            Breach::LeavesTravel { index, from, to } => write!(f, "actuator {index}: {from} -> {to} leaves its travel"),
            Breach::FurtherOut { index } => write!(f, "actuator {index}: outside its travel and driven further out"),
            Breach::NoHold { index } => write!(f, "actuator {index}: a non-finite measurement did not hold"),
        }
    }
}

/// Checks one tick's `rates` for the measured values `q` over the period `dt` against `limits`.
pub fn check(limits: &ActuatorLimits, q: &[f64], rates: &[f64], dt: f64) -> Result<(), Breach> {
    if let Some(index) = rates.iter().position(|r| !r.is_finite()) {
        return Err(Breach::NonFinite { index });
    }
    if q.iter().any(|v| !v.is_finite()) {
        return match rates.iter().position(|&r| r != 0.0) {
            Some(index) => Err(Breach::NoHold { index }),
            None => Ok(()),
        };
    }
    for (index, (&qi, &ri)) in q.iter().zip(rates).enumerate() {
        let (travel, limit) = (limits.travel[index], limits.max_rate[index]);
        if ri.abs() > limit * (1.0 + TOLERANCE) {
            return Err(Breach::RateLimit { index, rate: ri, limit });
        }
        let tol = TOLERANCE * (travel.max - travel.min);
        let next = qi + dt * ri;
        if travel.contains(qi) && (next < travel.min - tol || next > travel.max + tol) {
            return Err(Breach::LeavesTravel { index, from: qi, to: next });
        }
        if (qi > travel.max && ri > 0.0) || (qi < travel.min && ri < 0.0) {
            return Err(Breach::FurtherOut { index });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Range;

    fn limits() -> ActuatorLimits {
        ActuatorLimits { travel: vec![Range { min: 0.0, max: 1.0 }; 2], max_rate: vec![2.0; 2] }
    }

    #[test]
    fn each_breach_is_named() {
        let l = limits();
        assert_eq!(check(&l, &[0.5, 0.5], &[1.0, -2.0], 0.1), Ok(()));
        assert_eq!(check(&l, &[0.5, 0.5], &[f64::NAN, 0.0], 0.1), Err(Breach::NonFinite { index: 0 }));
        assert_eq!(
            check(&l, &[0.5, 0.5], &[0.0, 2.1], 0.1),
            Err(Breach::RateLimit { index: 1, rate: 2.1, limit: 2.0 })
        );
        assert!(matches!(check(&l, &[0.95, 0.5], &[1.0, 0.0], 0.1), Err(Breach::LeavesTravel { index: 0, .. })));
        assert_eq!(check(&l, &[0.5, 1.5], &[0.0, 0.1], 0.1), Err(Breach::FurtherOut { index: 1 }));
        // Outside and coming back is fine, whatever the step.
        assert_eq!(check(&l, &[0.5, 1.5], &[0.0, -2.0], 0.1), Ok(()));
        assert_eq!(check(&l, &[f64::NAN, 0.5], &[0.0, 0.1], 0.1), Err(Breach::NoHold { index: 1 }));
        assert_eq!(check(&l, &[f64::NAN, 0.5], &[0.0, 0.0], 0.1), Ok(()));
    }

    #[test]
    fn a_step_onto_the_bound_is_within_tolerance() {
        let l = limits();
        // (1 − 0.3)/0.7 · 0.7 need not be exactly 0.7 in floating point.
        let (q, dt) = (0.3, 0.7);
        assert_eq!(check(&l, &[q, 0.5], &[(1.0 - q) / dt, 0.0], dt), Ok(()));
    }
}
