//! The sensors of a scenario (`[sensors.tracker]`, `[sensors.shape]`) and the controller's use of them
//! (`[controller.sensing]`), validated. What the sensors measure and how they err is `crate::sensors`; this is
//! only what a file may ask of them.

use std::f64::consts::PI;

use wholearm_core::control::sensing::MAX_SHAPE_POINTS;
use wholearm_core::control::{SensingConfig, SilentPolicy};
use wholearm_core::file::FileError;

use super::Validator;
use super::raw::{RawOutage, RawSensing, RawSensors};

/// Slowest and fastest sensor rate a file may give, Hz.
pub const RATES: (f64, f64) = (1.0, 1000.0);

/// Default σ of a tracker's position noise per axis, m.
pub const POSITION_NOISE: f64 = 0.001;
/// Default σ of a tracker's orientation noise per axis of a rotation vector, rad (0.5°).
pub const ANGLE_NOISE: f64 = 0.5 * PI / 180.0;
/// Default length of one dropout, s.
pub const DROPOUT_DURATION: f64 = 0.05;
/// Default density of a shape sensor's strain noise, rad/√m.
pub const STRAIN_NOISE: f64 = 0.005;

/// A time span during which a sensor produces nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outage {
    /// From, s.
    pub from: f64,
    /// Until, s.
    pub until: f64,
}

/// What every sensor has: when it samples, how late its readings arrive, when it is silent, and its seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Timing {
    /// Samples per second, Hz: sample times are k / rate on the run's clock.
    pub rate: f64,
    /// A sample is available this long after it was taken, s.
    pub latency: f64,
    /// Mean number of random dropouts per second (a Poisson process of their starts).
    pub dropout_rate: f64,
    /// Length of each random dropout, s.
    pub dropout_duration: f64,
    /// Scripted silences.
    pub outages: Vec<Outage>,
    /// Seed of the sensor's own random stream.
    pub seed: u64,
}

/// An electromagnetic tracker's coil at the tip: the tip pose with Gaussian noise.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerSpec {
    /// Sampling, latency, dropouts.
    pub timing: Timing,
    /// σ of the position noise per axis, m.
    pub position_noise: f64,
    /// σ of the orientation noise per axis of a rotation vector, rad.
    pub angle_noise: f64,
}

/// A fibre-Bragg shape sensor: points along the backbone, their error the integral of the strain noise.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeSpec {
    /// Sampling, latency, outages.
    pub timing: Timing,
    /// Number of sensed points, evenly spaced in σ = section + fraction, the tip the last, the base excluded.
    pub points: usize,
    /// Density of the angle random walk of the integrated strain error, rad/√m.
    pub strain_noise: f64,
    /// σ of the fixed curvature bias drawn once per run, rad/m.
    pub strain_bias: f64,
}

/// The sensors a run's plant carries.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SensorSpecs {
    /// The tip tracker.
    pub tracker: Option<TrackerSpec>,
    /// The shape sensor.
    pub shape: Option<ShapeSpec>,
}

impl SensorSpecs {
    /// True if the plant has no sensor.
    pub fn is_empty(&self) -> bool {
        self.tracker.is_none() && self.shape.is_none()
    }
}

/// A non-negative finite value at most `max`.
fn at_least_zero(v: &Validator, field: &str, x: f64, max: f64) -> Result<f64, FileError> {
    if x.is_finite() && (0.0..=max).contains(&x) {
        Ok(x)
    } else {
        Err(v.invalid(field, x, format!("must be between 0 and {max}")))
    }
}

/// `[controller.sensing]` on top of `config`'s defaults.
pub(super) fn sensing(v: &Validator, raw: Option<&RawSensing>, config: &mut SensingConfig) -> Result<(), FileError> {
    let Some(r) = raw else { return Ok(()) };
    let f = |name: &str| format!("controller.sensing.{name}");
    if let Some(x) = r.filter_time {
        config.filter_time = at_least_zero(v, &f("filter_time"), x, 10.0)?;
    }
    if let Some(x) = r.max_latency {
        config.max_latency = v.positive(&f("max_latency"), x, 1.0)?;
    }
    if let Some(x) = r.silent_after {
        config.silent_after = v.positive(&f("silent_after"), x, 60.0)?;
    }
    if let Some(p) = &r.on_silent {
        config.on_silent = match p.as_str() {
            "hold" => SilentPolicy::Hold,
            "model" => SilentPolicy::Model,
            other => return Err(v.invalid(&f("on_silent"), other, "must be \"hold\" or \"model\"")),
        };
    }
    if let Some(x) = r.disagreement {
        config.disagreement = v.positive(&f("disagreement"), x, 10.0)?;
    }
    if let Some(x) = r.margin {
        config.margin = at_least_zero(v, &f("margin"), x, 1.0)?;
    }
    Ok(())
}

/// `[sensors]`, checked against the controller's `sensing` (a latency it would reject) and the run's `duration`.
pub(super) fn validate(
    v: &Validator,
    raw: Option<&RawSensors>,
    sensing: &SensingConfig,
    duration: f64,
) -> Result<SensorSpecs, FileError> {
    let Some(r) = raw else { return Ok(SensorSpecs::default()) };
    let tracker = match &r.tracker {
        None => None,
        Some(t) => {
            let timing = timing(
                v,
                "sensors.tracker",
                Raw { rate: t.rate, latency: t.latency, seed: t.seed, outages: &t.outages },
                (t.dropout_rate, t.dropout_duration),
                sensing,
                duration,
            )?;
            let position_noise =
                at_least_zero(v, "sensors.tracker.position_noise", t.position_noise.unwrap_or(POSITION_NOISE), 0.1)?;
            let angle_noise =
                at_least_zero(v, "sensors.tracker.angle_noise", t.angle_noise.unwrap_or(ANGLE_NOISE), 0.5)?;
            Some(TrackerSpec { timing, position_noise, angle_noise })
        }
    };
    let shape = match &r.shape {
        None => None,
        Some(s) => {
            let timing = timing(
                v,
                "sensors.shape",
                Raw { rate: s.rate, latency: s.latency, seed: s.seed, outages: &s.outages },
                (None, None),
                sensing,
                duration,
            )?;
            if s.points == 0 || s.points > MAX_SHAPE_POINTS {
                return Err(v.invalid(
                    "sensors.shape.points",
                    s.points,
                    format!("must be between 1 and {MAX_SHAPE_POINTS} (the controller's most points per reading)"),
                ));
            }
            let strain_noise =
                at_least_zero(v, "sensors.shape.strain_noise", s.strain_noise.unwrap_or(STRAIN_NOISE), 1.0)?;
            let strain_bias = at_least_zero(v, "sensors.shape.strain_bias", s.strain_bias.unwrap_or(0.0), 10.0)?;
            Some(ShapeSpec { timing, points: s.points, strain_noise, strain_bias })
        }
    };
    Ok(SensorSpecs { tracker, shape })
}

/// The fields every sensor table has.
struct Raw<'a> {
    rate: f64,
    latency: Option<f64>,
    seed: Option<u64>,
    outages: &'a [RawOutage],
}

fn timing(
    v: &Validator,
    prefix: &str,
    r: Raw,
    (dropout_rate, dropout_duration): (Option<f64>, Option<f64>),
    sensing: &SensingConfig,
    duration: f64,
) -> Result<Timing, FileError> {
    let f = |name: &str| format!("{prefix}.{name}");
    let (lo, hi) = RATES;
    if !(r.rate.is_finite() && (lo..=hi).contains(&r.rate)) {
        return Err(v.invalid(&f("rate"), r.rate, format!("must be between {lo} and {hi} Hz")));
    }
    let latency = r.latency.unwrap_or(0.0);
    if !(latency.is_finite() && latency >= 0.0 && latency < sensing.max_latency) {
        return Err(v.invalid(
            &f("latency"),
            latency,
            format!(
                "must be at least 0 and below controller.sensing.max_latency = {} s (older readings are rejected)",
                sensing.max_latency
            ),
        ));
    }
    let dropout_rate = at_least_zero(v, &f("dropout_rate"), dropout_rate.unwrap_or(0.0), 100.0)?;
    let dropout_duration = match dropout_duration {
        None => DROPOUT_DURATION,
        Some(d) => v.positive(&f("dropout_duration"), d, duration.max(1.0))?,
    };
    let mut outages = Vec::with_capacity(r.outages.len());
    for (i, o) in r.outages.iter().enumerate() {
        let g = |name: &str| format!("{prefix}.outages[{i}].{name}");
        let from = at_least_zero(v, &g("from"), o.from, duration)?;
        let until = at_least_zero(v, &g("until"), o.until, duration)?;
        if until <= from {
            return Err(v.invalid(&g("until"), until, format!("must be after from = {from}")));
        }
        outages.push(Outage { from, until });
    }
    Ok(Timing { rate: r.rate, latency, dropout_rate, dropout_duration, outages, seed: r.seed.unwrap_or(1) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    const PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/reach-horizontal-tracker.toml");

    /// The shipped tracker scenario with `from` replaced by `to` (once), and a shape sensor and a sensing table.
    fn load(from: &str, to: &str) -> (String, Result<Scenario, FileError>) {
        let text = std::fs::read_to_string(PATH).unwrap();
        let text = text.replace(
            "[family]",
            "[sensors.shape]\nrate = 50.0\npoints = 6\nstrain_bias = 0.01\n\n[[sensors.shape.outages]]\nfrom = 1.0\n\
             until = 2.0\n\n[family]",
        );
        let text =
            text.replace("[controller.sensing]\n", "[controller.sensing]\nmax_latency = 0.05\non_silent = \"model\"\n");
        assert!(text.contains(from), "{from}");
        let text = text.replacen(from, to, 1);
        let s = Scenario::from_toml(&text, PATH);
        (text, s)
    }

    #[test]
    fn sensors_and_sensing_are_read() {
        let (_, s) = load("seed = 7", "seed = 9");
        let s = s.unwrap();
        let t = s.sensors.tracker.unwrap();
        assert_eq!((t.timing.rate, t.timing.latency, t.timing.seed, t.position_noise), (100.0, 0.004, 9, 0.001));
        assert_eq!((t.timing.dropout_rate, t.timing.dropout_duration), (0.2, 0.05));
        let shape = s.sensors.shape.unwrap();
        assert_eq!((shape.points, shape.strain_noise, shape.strain_bias), (6, STRAIN_NOISE, 0.01));
        assert_eq!(shape.timing.outages, vec![Outage { from: 1.0, until: 2.0 }]);
        let sensing = &s.controller.sensing;
        assert_eq!((sensing.max_latency, sensing.on_silent, sensing.disagreement), (0.05, SilentPolicy::Model, 1.0));
        assert_eq!(s.tip_gain, 1.0);
    }

    /// A bad sensor field is refused naming the file, the line, the field and the value.
    #[test]
    fn bad_sensor_fields_name_file_line_field_value() {
        for (from, to, field, value) in [
            ("rate = 100.0", "rate = 5000.0", "sensors.tracker.rate", "5000.0"),
            ("rate = 100.0", "rate = 0.5", "sensors.tracker.rate", "0.5"),
            ("latency = 0.004", "latency = 0.07", "sensors.tracker.latency", "0.07"),
            ("latency = 0.004", "latency = -0.001", "sensors.tracker.latency", "-0.001"),
            ("position_noise = 0.001", "position_noise = nan", "sensors.tracker.position_noise", "nan"),
            ("dropout_rate = 0.2", "dropout_rate = -1.0", "sensors.tracker.dropout_rate", "-1.0"),
            ("dropout_duration = 0.05", "dropout_duration = 0.0", "sensors.tracker.dropout_duration", "0.0"),
            ("points = 6", "points = 65", "sensors.shape.points", "65"),
            ("points = 6", "points = 0", "sensors.shape.points", "0"),
            ("strain_bias = 0.01", "strain_bias = -0.01", "sensors.shape.strain_bias", "-0.01"),
            ("until = 2.0", "until = 0.5", "sensors.shape.outages[0].until", "0.5"),
            ("until = 2.0", "until = 99.0", "sensors.shape.outages[0].until", "99.0"),
            ("on_silent = \"model\"", "on_silent = \"panic\"", "controller.sensing.on_silent", "\"panic\""),
            ("max_latency = 0.05", "max_latency = 0.0", "controller.sensing.max_latency", "0.0"),
            ("disagreement = 1.0", "disagreement = inf", "controller.sensing.disagreement", "inf"),
            ("tip_gain = 1.0", "tip_gain = -1.0", "controller.tip_gain", "-1.0"),
        ] {
            let (text, s) = load(from, to);
            let e = s.unwrap_err().to_string();
            let line = text.lines().position(|l| l.starts_with(to)).unwrap() + 1;
            let at = format!("reach-horizontal-tracker.toml:{line}: ");
            assert!(e.contains(&at) && e.contains(&format!("{field} = {value}")), "{to}: {e}");
        }
    }
}
