//! The scalar functions of a circular arc, evaluated so that they are exact at and near a straight arc.
//!
//! Every closed form of constant-curvature kinematics (the paper's eq. (8), the cable lengths (21)–(23)) is a
//! polynomial in the curvature components times one of a handful of even functions of the bend angle θ = κ s.
//! Written naively they divide by θ or θ² and lose all accuracy (or return NaN) as the arc straightens. Here each is
//! a function of t = θ², evaluated by its Taylor series for small t and by its closed form otherwise, so that the
//! kinematics and their derivatives are smooth functions of (s, κx, κy) everywhere, straight arc included.

/// Below this value of t = θ², the series are used (θ < 1 rad). With the number of terms kept, the truncation error
/// at the threshold is below 1e-17 and the closed forms above it lose at most a few ulps to cancellation.
const SERIES_BELOW: f64 = 1.0;

/// Number of series terms kept (powers t⁰ … t¹⁰).
const TERMS: usize = 11;

/// The arc functions of t = θ² and the derivatives of the two that the Jacobians need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArcFunctions {
    /// cos θ.
    pub cos: f64,
    /// sin θ / θ (1 at θ = 0).
    pub sinc: f64,
    /// (1 − cos θ) / θ² (½ at θ = 0).
    pub cosc: f64,
    /// (θ − sin θ) / θ³ (⅙ at θ = 0).
    pub sinc3: f64,
    /// d sinc / dt (−1/6 at t = 0).
    pub dsinc: f64,
    /// d cosc / dt (−1/24 at t = 0).
    pub dcosc: f64,
}

/// Coefficient k of Σ (−t)^k / (2k + offset)!, for the series of the arc functions.
const fn series(offset: usize) -> [f64; TERMS] {
    let mut out = [0.0; TERMS];
    let mut k = 0;
    while k < TERMS {
        // (2k + offset)!
        let mut fact = 1.0;
        let mut i = 2;
        while i <= 2 * k + offset {
            fact *= i as f64;
            i += 1;
        }
        out[k] = if k % 2 == 0 { 1.0 / fact } else { -1.0 / fact };
        k += 1;
    }
    out
}

/// Derivative of the series above: coefficient k is that of t^k in d/dt Σ (−t)^j / (2j + offset)!.
const fn derivative(c: [f64; TERMS]) -> [f64; TERMS] {
    let mut out = [0.0; TERMS];
    let mut k = 0;
    while k + 1 < TERMS {
        out[k] = (k + 1) as f64 * c[k + 1];
        k += 1;
    }
    out
}

const COS: [f64; TERMS] = series(0);
const SINC: [f64; TERMS] = series(1);
const COSC: [f64; TERMS] = series(2);
const SINC3: [f64; TERMS] = series(3);
const DSINC: [f64; TERMS] = derivative(SINC);
const DCOSC: [f64; TERMS] = derivative(COSC);

fn horner(c: &[f64; TERMS], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ck| acc * t + ck)
}

impl ArcFunctions {
    /// Evaluates the arc functions at t = θ² (t ≥ 0; a negative t from rounding is treated as 0).
    pub fn new(t: f64) -> Self {
        let t = t.max(0.0);
        if t < SERIES_BELOW {
            return ArcFunctions {
                cos: horner(&COS, t),
                sinc: horner(&SINC, t),
                cosc: horner(&COSC, t),
                sinc3: horner(&SINC3, t),
                dsinc: horner(&DSINC, t),
                dcosc: horner(&DCOSC, t),
            };
        }
        let theta = t.sqrt();
        let (sin, cos) = theta.sin_cos();
        let sinc = sin / theta;
        let cosc = (1.0 - cos) / t;
        ArcFunctions {
            cos,
            sinc,
            cosc,
            sinc3: (1.0 - sinc) / t,
            dsinc: (cos - sinc) / (2.0 * t),
            dcosc: (sinc - 2.0 * cosc) / (2.0 * t),
        }
    }
}

/// sin x / x as a function of t = x², with its derivative d/dt: the chord factor of a cable segment.
pub fn sinc_with_derivative(t: f64) -> (f64, f64) {
    let t = t.max(0.0);
    if t < SERIES_BELOW {
        return (horner(&SINC, t), horner(&DSINC, t));
    }
    let x = t.sqrt();
    let (sin, cos) = x.sin_cos();
    let sinc = sin / x;
    (sinc, (cos - sinc) / (2.0 * t))
}

/// asin(y) / y for 0 ≤ y ≤ 1 (1 at y = 0). No cancellation occurs, so only y = 0 needs a special case.
pub fn asinc(y: f64) -> f64 {
    if y == 0.0 { 1.0 } else { y.asin() / y }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values from the closed forms in a range where they are well conditioned, compared with the series
    /// just below the switch, and the closed forms just above it, so that both branches are checked.
    #[test]
    fn branches_agree_with_closed_forms() {
        for &theta in &[0.3_f64, 0.6, 0.99, 1.01, 1.7, 3.0, 6.0] {
            let t = theta * theta;
            let f = ArcFunctions::new(t);
            let (s, c) = theta.sin_cos();
            assert!((f.cos - c).abs() < 1e-15, "cos at {theta}");
            assert!((f.sinc - s / theta).abs() < 1e-15, "sinc at {theta}");
            assert!((f.cosc - (1.0 - c) / t).abs() < 1e-14, "cosc at {theta}");
            assert!((f.sinc3 - (theta - s) / (t * theta)).abs() < 1e-13, "sinc3 at {theta}");
        }
    }

    #[test]
    fn limits_at_straight() {
        let f = ArcFunctions::new(0.0);
        assert_eq!(f.cos, 1.0);
        assert_eq!(f.sinc, 1.0);
        assert_eq!(f.cosc, 0.5);
        assert!((f.sinc3 - 1.0 / 6.0).abs() < 1e-17);
        assert!((f.dsinc + 1.0 / 6.0).abs() < 1e-17);
        assert!((f.dcosc + 1.0 / 24.0).abs() < 1e-17);
    }

    /// The derivatives match central differences of the values, on both sides of the switch.
    #[test]
    fn derivatives_match_differences() {
        for &t in &[1e-6_f64, 0.2, 0.9, 1.1, 4.0, 30.0] {
            let h = 1e-4 * t.max(1e-2);
            let (a, b) = (ArcFunctions::new(t + h), ArcFunctions::new(t - h));
            let f = ArcFunctions::new(t);
            assert!(((a.sinc - b.sinc) / (2.0 * h) - f.dsinc).abs() < 1e-8, "dsinc at {t}");
            assert!(((a.cosc - b.cosc) / (2.0 * h) - f.dcosc).abs() < 1e-8, "dcosc at {t}");
            let (_, d) = sinc_with_derivative(t);
            assert_eq!(d, f.dsinc);
        }
    }

    /// The functions are continuous across the switch to within a few ulps.
    #[test]
    fn continuous_at_switch() {
        let below = ArcFunctions::new(SERIES_BELOW * (1.0 - 1e-15));
        let above = ArcFunctions::new(SERIES_BELOW);
        assert!((below.dcosc - above.dcosc).abs() < 1e-14);
        assert!((below.dsinc - above.dsinc).abs() < 1e-14);
        assert!((below.sinc3 - above.sinc3).abs() < 1e-14);
    }

    #[test]
    fn asinc_values() {
        assert_eq!(asinc(0.0), 1.0);
        assert!((asinc(0.5) - 0.5_f64.asin() / 0.5).abs() < 1e-16);
        assert!((asinc(1.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-16);
    }
}
