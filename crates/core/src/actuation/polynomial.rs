//! The pressure → length map of a McKibben actuator: a cubic fitted to measurements, as the OctArm team did
//! (inflate all three actuators of a section to a pressure, measure the length, fit a third-order polynomial).
//!
//! A controller that works in pressures needs the map both ways, so the cubic must be strictly monotonic over the
//! range where it was fitted. [`LengthPolynomial::new`] checks that once; [`LengthPolynomial::pressure`] inverts it
//! by safeguarded Newton iteration, which on a monotonic cubic converges to the unique root.

/// Why a length polynomial cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PolynomialError {
    /// A coefficient or a range bound is NaN or infinite.
    #[error("coefficients and range must be finite")]
    NonFinite,
    /// The pressure range is empty.
    #[error("pressure range [{min}, {max}] Pa is empty (min must be below max)")]
    EmptyRange {
        /// Lower bound, Pa.
        min: f64,
        /// Upper bound, Pa.
        max: f64,
    },
    /// The slope dl/dp vanishes or changes sign inside the range.
    #[error("not monotonic over its range: slope dl/dp = {slope} m/Pa at p = {pressure} Pa")]
    NotMonotonic {
        /// Where the slope is zero or has the wrong sign, Pa.
        pressure: f64,
        /// The slope there, m/Pa.
        slope: f64,
    },
    /// The polynomial gives a length that is not positive inside the range.
    #[error("gives a non-positive length {length} m at p = {pressure} Pa")]
    NonPositiveLength {
        /// The pressure, Pa.
        pressure: f64,
        /// The length, m.
        length: f64,
    },
}

/// l(p) = c0 + c1 p + c2 p² + c3 p³ (l in m, p in Pa), strictly monotonic over [p_min, p_max].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LengthPolynomial {
    coefficients: [f64; 4],
    range: (f64, f64),
}

impl LengthPolynomial {
    /// Checks the cubic with `coefficients` (c0 … c3) over the pressure range [`min`, `max`].
    pub fn new(coefficients: [f64; 4], min: f64, max: f64) -> Result<Self, PolynomialError> {
        if coefficients.iter().chain([&min, &max]).any(|v| !v.is_finite()) {
            return Err(PolynomialError::NonFinite);
        }
        if min >= max {
            return Err(PolynomialError::EmptyRange { min, max });
        }
        let poly = LengthPolynomial { coefficients, range: (min, max) };
        // The slope is a quadratic: its extremes over the range are at the ends or at its vertex.
        let [_, _, c2, c3] = coefficients;
        let mut candidates = vec![min, max];
        if c3 != 0.0 {
            let vertex = -c2 / (3.0 * c3);
            if vertex > min && vertex < max {
                candidates.push(vertex);
            }
        }
        let sign = poly.slope(min).signum();
        for &p in &candidates {
            let slope = poly.slope(p);
            if slope == 0.0 || slope.signum() != sign {
                return Err(PolynomialError::NotMonotonic { pressure: p, slope });
            }
        }
        for p in [min, max] {
            let length = poly.length(p);
            if length <= 0.0 {
                return Err(PolynomialError::NonPositiveLength { pressure: p, length });
            }
        }
        Ok(poly)
    }

    /// The coefficients c0 … c3.
    pub fn coefficients(&self) -> [f64; 4] {
        self.coefficients
    }

    /// The pressure range (min, max) over which the polynomial holds, Pa.
    pub fn pressure_range(&self) -> (f64, f64) {
        self.range
    }

    /// The lengths reached over the pressure range, (shortest, longest), m.
    pub fn length_range(&self) -> (f64, f64) {
        let (a, b) = (self.length(self.range.0), self.length(self.range.1));
        (a.min(b), a.max(b))
    }

    /// True if the pressure lies in the range.
    pub fn contains(&self, pressure: f64) -> bool {
        pressure >= self.range.0 && pressure <= self.range.1
    }

    /// Length at pressure `p`, m.
    pub fn length(&self, p: f64) -> f64 {
        let [c0, c1, c2, c3] = self.coefficients;
        c0 + p * (c1 + p * (c2 + p * c3))
    }

    /// Slope dl/dp at pressure `p`, m/Pa.
    pub fn slope(&self, p: f64) -> f64 {
        let [_, c1, c2, c3] = self.coefficients;
        c1 + p * (2.0 * c2 + p * 3.0 * c3)
    }

    /// The pressure giving `length`, or `None` if no pressure in the range gives it.
    pub fn pressure(&self, length: f64) -> Option<f64> {
        let (shortest, longest) = self.length_range();
        if !(length >= shortest && length <= longest) {
            return None;
        }
        let (mut lo, mut hi) = self.range;
        let increasing = self.slope(lo) > 0.0;
        let residual = |p: f64| if increasing { self.length(p) - length } else { length - self.length(p) };
        let mut p = lo + (hi - lo) * (length - self.length(lo)) / (self.length(hi) - self.length(lo));
        let tol = 1e-13 * (hi - lo);
        for _ in 0..100 {
            let r = residual(p);
            if r == 0.0 {
                return Some(p);
            }
            if r > 0.0 {
                hi = p
            } else {
                lo = p
            }
            let slope = if increasing { self.slope(p) } else { -self.slope(p) };
            let newton = p - r / slope;
            let next = if newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
            if (next - p).abs() <= tol || hi - lo <= tol {
                return Some(next.clamp(self.range.0, self.range.1));
            }
            p = next;
        }
        Some(p.clamp(self.range.0, self.range.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OCTARM: [f64; 4] = [0.30, 4.0e-7, -4.0e-13, 1.0e-19];

    #[test]
    fn inverts_a_monotonic_cubic() {
        let poly = LengthPolynomial::new(OCTARM, 0.0, 5.5e5).unwrap();
        for k in 0..=50 {
            let p = 5.5e5 * f64::from(k) / 50.0;
            let back = poly.pressure(poly.length(p)).unwrap();
            assert!((back - p).abs() < 1e-6, "{p} -> {back}");
        }
        let (lo, hi) = poly.length_range();
        assert!(poly.pressure(lo - 1e-6).is_none() && poly.pressure(hi + 1e-6).is_none());
        assert!(poly.pressure(f64::NAN).is_none());
    }

    #[test]
    fn decreasing_cubic_inverts_too() {
        let poly = LengthPolynomial::new([0.4, -2.0e-7, 0.0, 0.0], 0.0, 5.0e5).unwrap();
        assert!((poly.pressure(0.35).unwrap() - 2.5e5).abs() < 1e-6);
    }

    #[test]
    fn rejects_non_monotonic_and_bad_ranges() {
        // Slope 4e-7 − 8e-13 p vanishes at p = 5e5, inside [0, 8e5].
        let e = LengthPolynomial::new([0.3, 4.0e-7, -4.0e-13, 0.0], 0.0, 8.0e5).unwrap_err();
        assert!(matches!(e, PolynomialError::NotMonotonic { .. }), "{e}");
        // A cubic whose slope dips negative between two positive ends (vertex check).
        let e = LengthPolynomial::new([0.3, 1.0e-7, -6.0e-13, 1.0e-18], 0.0, 4.0e5).unwrap_err();
        assert!(matches!(e, PolynomialError::NotMonotonic { .. }), "{e}");
        assert!(matches!(LengthPolynomial::new(OCTARM, 1.0, 1.0), Err(PolynomialError::EmptyRange { .. })));
        assert!(matches!(
            LengthPolynomial::new([-0.1, 1e-7, 0.0, 0.0], 0.0, 1e5),
            Err(PolynomialError::NonPositiveLength { .. })
        ));
        assert!(matches!(LengthPolynomial::new([f64::NAN, 0.0, 0.0, 0.0], 0.0, 1.0), Err(PolynomialError::NonFinite)));
    }
}
