//! Reviewing a run from its log alone: a summary, the per-tick channels as CSV, and plots (PNG).
//!
//! Everything here comes from [`crate::read`], which decodes the file with its embedded schemas: reviewing
//! needs the log and nothing else (not the scenario, not the robot file).
//!
//! Everything streams ([`crate::read::stream`]): a review keeps its figures ([`Reviewer`]), the plots their
//! per-tick series of a few f64s ([`Figures`]), the CSV nothing but its columns; no decoded message is kept, so
//! memory does not grow with the size of the messages or the log, only (by a few f64s a tick) with its length.

use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde::Serialize;

use prost_reflect::ReflectMessage;
use wholearm_core::stats::{RateBin, percentiles};

use wholearm_core::control::telemetry::{
    CONTACT_FORCE, MIN_CLEARANCE, NEAR_PAIRS, POINT_ERROR, POSITION_ERROR, SENSING_HOLD, SHAPE_MODEL_ERROR,
    SHAPE_SENSOR_AGE, TICK_TIME, TIP_MODEL_ERROR, TIP_SENSOR_AGE,
};

use crate::messages::{command, contact, limits, result, sensor, state, topic};
use crate::read::{Decoded, Ending, Log, ReadError, stream};
use crate::scene;

/// What a log says about its run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Review {
    /// Scenario name (from the result message; empty if the run did not finish).
    pub scenario: String,
    /// Verdict ("interrupted" if the log has no result).
    pub verdict: String,
    /// Simulated time covered, s.
    pub duration: f64,
    /// Control ticks logged.
    pub ticks: usize,
    /// Phases: name, start, end (s).
    pub phases: Vec<(String, f64, f64)>,
    /// The phases that ran out of time, as the run's summary (in the result message) lists them, each as text.
    pub timeouts: Vec<String>,
    /// Smallest clearance within the influence distance and when (m, s).
    pub min_clearance: Option<(f64, f64)>,
    /// Deepest penetration and when (m, s).
    pub max_penetration: (f64, f64),
    /// Tick time p50, p99, max (µs).
    pub tick_us: [f64; 3],
    /// Ticks with a fallback status.
    pub fallbacks: usize,
    /// Ticks with rejected input.
    pub rejected: usize,
    /// Records the writer dropped.
    pub dropped: u64,
    /// The file had its summary section.
    pub finished: bool,
    /// Why reading stopped early, for a truncated file.
    pub truncated: Option<String>,
    /// File size, bytes.
    pub bytes: u64,
    /// Contact forces (`None`: the log has no `/physics/contact`, as logs written before it do not).
    pub contact: Option<ContactReview>,
    /// Sensor readings (`None`: the run had no sensor, so the log has no `/sensors/*` channel).
    pub sensors: Option<SensorReview>,
    /// What the sensors in the loop told the controller (`None`: no sensor reading was used).
    pub sensing: Option<SensingReview>,
    /// The largest contact force the controller's model predicted on an obstacle the arm may touch, N, and when
    /// (`None`: none was touched in the model).
    pub model_contact_force: Option<(f64, f64)>,
}

/// The sensor readings of a log (the `/sensors/*` channels), per sensor.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SensorReview {
    /// The tip tracker's readings (`None`: no tracker).
    pub tip: Option<ReadingFigures>,
    /// The shape sensor's readings (`None`: no shape sensor).
    pub shape: Option<ReadingFigures>,
}

/// One sensor's readings in a log.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ReadingFigures {
    /// Readings logged (each once).
    pub readings: usize,
    /// The first and the last reading's measurement times, s.
    pub first: f64,
    /// See `first`.
    pub last: f64,
    /// The longest time between consecutive readings' measurement times, or from the last reading to the end of
    /// the log, s: a dropout.
    pub longest_gap: f64,
    /// The measurement time of the reading the longest gap follows, s.
    pub gap_after: f64,
    /// The largest age of a reading at the tick it was first given to the controller, s.
    pub max_age: f64,
}

/// One sensor's readings, gathered one message at a time.
#[derive(Clone, Debug, Default)]
struct ReadingSeries {
    readings: usize,
    first: f64,
    last: f64,
    longest_gap: f64,
    gap_after: f64,
    max_age: f64,
}

impl ReadingSeries {
    fn add(&mut self, time: f64, age: f64) {
        self.max_age = self.max_age.max(age);
        if !time.is_finite() {
            // Not from this writer (it logs finite times only): counted, out of the gaps.
            self.readings += 1;
            return;
        }
        if self.readings == 0 {
            self.first = time;
        } else if time - self.last > self.longest_gap {
            (self.longest_gap, self.gap_after) = (time - self.last, self.last);
        }
        self.last = time;
        self.readings += 1;
    }

    /// The figures, the log ending at `end` (s).
    fn finish(&self, end: f64) -> ReadingFigures {
        let (mut longest_gap, mut gap_after) = (self.longest_gap, self.gap_after);
        if end - self.last > longest_gap {
            (longest_gap, gap_after) = (end - self.last, self.last);
        }
        ReadingFigures {
            readings: self.readings,
            first: self.first,
            last: self.last,
            longest_gap,
            gap_after,
            max_age: self.max_age,
        }
    }
}

/// The sensor figures gathered from `/sensors/*` (and the state's model-error telemetry, where it has it).
#[derive(Clone, Debug, Default)]
struct SensorSeries {
    tip: Option<ReadingSeries>,
    shape: Option<ReadingSeries>,
}

impl SensorSeries {
    fn add(&mut self, m: &Decoded) {
        let series = if m.topic == topic::SENSOR_TIP { &mut self.tip } else { &mut self.shape };
        let (time, age) = (m.f64(sensor::TIME).unwrap_or(f64::NAN), m.f64(sensor::AGE).unwrap_or(f64::NAN));
        series.get_or_insert_with(ReadingSeries::default).add(time, age);
    }

    fn finish(&self, end: f64) -> SensorReview {
        SensorReview {
            tip: self.tip.as_ref().map(|s| s.finish(end)),
            shape: self.shape.as_ref().map(|s| s.finish(end)),
        }
    }
}

/// The controller's view of its sensors over a log (`/controller/state`'s sensing telemetry).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SensingReview {
    /// Ticks after a sensor's first reading was used.
    pub ticks: usize,
    /// Largest distance of the sensed tip from the model's, m, and when.
    pub max_tip_model_error: (f64, f64),
    /// Largest offset of a sensed backbone point from the model, m, and when.
    pub max_shape_model_error: (f64, f64),
    /// The oldest latest reading a tick used, s (a sensor going silent shows here).
    pub max_age: f64,
    /// Ticks the tasks held because a sensor was silent.
    pub held: usize,
}

/// The contact-force figures of a log, N, over its ticks.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ContactReview {
    /// Per obstacle the log carries forces of (scenario order).
    pub obstacles: Vec<ForceFigures>,
    /// The objects' total force (the squeeze), named "objects".
    pub objects: ForceFigures,
    /// The largest force on any one arm segment, named "segments".
    pub segments: ForceFigures,
    /// The obstacle pushed hardest among all (those beyond the log's per-obstacle capacity too): name, force, when.
    pub pushed_hardest: Option<(String, f64, f64)>,
}

/// One force series' figures.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ForceFigures {
    /// What it is the force on.
    pub name: String,
    /// The largest force, N (a NaN logged counts as infinite).
    pub max: f64,
    /// When it was first reached, s.
    pub at: f64,
    /// The 99th percentile over the ticks, N, from bins 1 % wide: at most 1 % above the exact one, and never above
    /// `max`.
    pub p99: f64,
}

/// Width of [`ForceSeries`]' bins: each 1 % wider than the one below.
const FORCE_BIN: f64 = 1.01;
/// The lower edge of the lowest bin of [`ForceSeries`], N (smaller forces above 0 share it).
const FORCE_FLOOR: f64 = 1e-6;

/// A force series gathered one value at a time: its largest value and when, and a histogram of 1 % bins for the
/// percentiles. Its memory is bounded by the forces' range (about 2 300 bins from a µN to 10 kN), not by the log's
/// length.
#[derive(Clone, Debug, Default)]
struct ForceSeries {
    max: f64,
    at: f64,
    count: u64,
    /// Counts of values above 0 per bin (`i32::MAX`: infinite).
    bins: std::collections::BTreeMap<i32, u64>,
}

impl ForceSeries {
    fn add(&mut self, f: f64, t: f64) {
        let f = if f.is_nan() { f64::INFINITY } else { f };
        if f > self.max {
            (self.max, self.at) = (f, t);
        }
        self.count += 1;
        if f > 0.0 {
            let bin = if f.is_finite() {
                ((f / FORCE_FLOOR).ln() / FORCE_BIN.ln()).floor().max(0.0) as i32
            } else {
                i32::MAX
            };
            *self.bins.entry(bin).or_insert(0) += 1;
        }
    }

    /// The value at fraction `p` of the sorted series (the rank `percentiles` takes), as its bin's upper edge.
    fn percentile(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((self.count - 1) as f64 * p).round() as u64;
        let mut seen = self.count - self.bins.values().sum::<u64>();
        if rank < seen {
            return 0.0;
        }
        for (&bin, &n) in &self.bins {
            seen += n;
            if rank < seen {
                let edge = if bin == i32::MAX { f64::INFINITY } else { FORCE_FLOOR * FORCE_BIN.powi(bin + 1) };
                return edge.min(self.max);
            }
        }
        self.max
    }

    fn figures(&self, name: String) -> ForceFigures {
        ForceFigures { name, max: self.max, at: self.at, p99: self.percentile(0.99) }
    }
}

/// The contact figures gathered from `/physics/contact`.
#[derive(Clone, Debug, Default)]
struct ContactSeries {
    obstacle_names: Vec<String>,
    obstacles: Vec<ForceSeries>,
    objects: ForceSeries,
    segments: ForceSeries,
    pushed_hardest: Option<(String, f64, f64)>,
}

impl ContactSeries {
    fn add(&mut self, m: &Decoded) {
        let t = m.f64(contact::T).unwrap_or(0.0);
        if self.obstacle_names.is_empty()
            && let Some(names) = m.message.get_field_by_name(contact::OBSTACLE_NAMES)
            && let Some(list) = names.as_list()
        {
            self.obstacle_names = list.iter().filter_map(|v| v.as_str().map(str::to_string)).collect();
        }
        let forces = m.f64s(contact::OBSTACLES);
        if self.obstacles.len() < forces.len() {
            self.obstacles.resize_with(forces.len(), ForceSeries::default);
        }
        for (series, &f) in self.obstacles.iter_mut().zip(&forces) {
            series.add(f, t);
        }
        self.objects.add(m.f64(contact::OBJECT_TOTAL).unwrap_or(0.0), t);
        self.segments.add(m.f64(contact::MAX_SEGMENT).unwrap_or(0.0), t);
        let most = m.f64(contact::MAX_OBSTACLE).map(|f| if f.is_nan() { f64::INFINITY } else { f }).unwrap_or(0.0);
        if most > 0.0 && self.pushed_hardest.as_ref().is_none_or(|(_, f, _)| most > *f) {
            self.pushed_hardest = Some((m.str(contact::PUSHED).unwrap_or_default(), most, t));
        }
    }

    fn finish(self) -> ContactReview {
        let names = &self.obstacle_names;
        ContactReview {
            obstacles: self
                .obstacles
                .iter()
                .enumerate()
                .map(|(i, s)| s.figures(names.get(i).cloned().unwrap_or_else(|| format!("obstacle {i}"))))
                .collect(),
            objects: self.objects.figures("objects".into()),
            segments: self.segments.figures("segments".into()),
            pushed_hardest: self.pushed_hardest,
        }
    }
}

/// Why a review, its CSV or its plots could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReviewError {
    /// The log could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// An output file could not be written.
    #[error("{path}: cannot write: {error}")]
    Write {
        /// The file or directory.
        path: String,
        /// The OS error (in the message, not a separate cause, so that it is said once).
        error: std::io::Error,
    },
    /// A plot could not be drawn.
    #[error("{path}: cannot draw the plot: {message}")]
    Plot {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
}

fn write_err(path: &Path) -> impl Fn(std::io::Error) -> ReviewError + '_ {
    move |error| ReviewError::Write { path: path.display().to_string(), error }
}

/// The clearance a state message reports, if something was within the influence distance: `None` for "none near"
/// (logged as NaN; older logs logged 0 with `near_pairs` = 0).
fn clearance_of(m: &Decoded) -> Option<f64> {
    let near = m.f64(NEAR_PAIRS.log_name).unwrap_or(0.0) > 0.0;
    m.f64(MIN_CLEARANCE.log_name).filter(|c| near && c.is_finite())
}

/// The phases of a run, gathered from its states one tick at a time: each phase's name with the time of its first
/// and its last tick, s, in the order they ran (a phase entered again is a new entry).
#[derive(Clone, Debug, Default)]
struct Phases(Vec<(String, f64, f64)>);

impl Phases {
    fn add(&mut self, phase: String, t: f64) {
        match self.0.last_mut() {
            Some(p) if p.0 == phase => p.2 = t,
            _ => self.0.push((phase, t, t)),
        }
    }
}

/// A review built one message at a time ([`Reviewer::add`]), keeping only its figures: the phases, the extremes,
/// the counts, one f64 per tick (the tick times, for their exact percentiles), and per contact-force series a
/// histogram bounded by the forces' range (for their p99) — never the messages.
#[derive(Clone, Debug, Default)]
pub struct Reviewer {
    phases: Phases,
    min_clearance: Option<(f64, f64)>,
    max_penetration: (f64, f64),
    fallbacks: usize,
    rejected: usize,
    tick_us: Vec<f64>,
    duration: f64,
    result: Option<(String, String, u64)>,
    timeouts: Vec<String>,
    contact: Option<ContactSeries>,
    sensors: SensorSeries,
    sensing: Option<SensingReview>,
    model_contact_force: Option<(f64, f64)>,
}

impl Reviewer {
    /// Takes one message into account (messages of other topics than the state, the contact forces, the sensors
    /// and the result are ignored).
    pub fn add(&mut self, m: &Decoded) {
        if topic::SENSORS.contains(&m.topic.as_str()) {
            self.sensors.add(m);
            return;
        }
        if m.topic == topic::CONTACT {
            self.contact.get_or_insert_with(ContactSeries::default).add(m);
            return;
        }
        if m.topic == topic::RESULT {
            self.timeouts = m.str(result::SUMMARY_JSON).map_or_else(Vec::new, |json| timeouts(&json));
            self.result = Some((
                m.str(result::SCENARIO).unwrap_or_default(),
                m.str(result::VERDICT).unwrap_or_default(),
                m.f64(result::DROPPED).unwrap_or(0.0) as u64,
            ));
            return;
        }
        if m.topic != topic::STATE {
            return;
        }
        let t = m.f64(state::T).unwrap_or(0.0);
        self.duration = t;
        self.phases.add(m.str(state::PHASE).unwrap_or_default(), t);
        if let Some(c) = clearance_of(m)
            && self.min_clearance.is_none_or(|(min, _)| c < min)
        {
            self.min_clearance = Some((c, t));
        }
        let pen = m.f64(state::PENETRATION).unwrap_or(0.0);
        if pen > self.max_penetration.0 {
            self.max_penetration = (pen, t);
        }
        let status = m.str(state::STATUS).unwrap_or_default();
        self.fallbacks += usize::from(status.starts_with("fallback"));
        self.rejected += usize::from(status == "invalid_input");
        self.tick_us.push(m.f64(TICK_TIME.log_name).unwrap_or(0.0));
        // A sensor never used has no age (NaN in the log); logs from before sensors have none of these fields.
        let ages = [TIP_SENSOR_AGE, SHAPE_SENSOR_AGE].map(|f| m.f64(f.log_name).filter(|a| a.is_finite()));
        if ages.iter().any(Option::is_some) {
            let s = self.sensing.get_or_insert(SensingReview {
                ticks: 0,
                max_tip_model_error: (0.0, t),
                max_shape_model_error: (0.0, t),
                max_age: 0.0,
                held: 0,
            });
            s.ticks += 1;
            let larger = |v: Option<f64>, max: &mut (f64, f64)| {
                if let Some(v) = v.filter(|v| *v > max.0) {
                    *max = (v, t);
                }
            };
            larger(m.f64(TIP_MODEL_ERROR.log_name), &mut s.max_tip_model_error);
            larger(m.f64(SHAPE_MODEL_ERROR.log_name), &mut s.max_shape_model_error);
            s.max_age = ages.iter().flatten().fold(s.max_age, |a, &b| a.max(b));
            s.held += usize::from(m.f64(SENSING_HOLD.log_name).unwrap_or(0.0) > 0.0);
        }
        if let Some(f) = m.f64(CONTACT_FORCE.log_name).filter(|f| *f > 0.0)
            && self.model_contact_force.is_none_or(|(max, _)| f > max)
        {
            self.model_contact_force = Some((f, t));
        }
    }

    /// The review, given how reading ended.
    pub fn finish(mut self, end: &Ending) -> Review {
        let ticks = self.tick_us.len();
        let [p50, p99, _, max] = percentiles(&mut self.tick_us);
        let (scenario, verdict, dropped) = self.result.unwrap_or_else(|| (String::new(), "interrupted".into(), 0));
        Review {
            scenario,
            verdict,
            duration: self.duration,
            ticks,
            phases: self.phases.0,
            timeouts: self.timeouts,
            min_clearance: self.min_clearance,
            max_penetration: self.max_penetration,
            tick_us: [p50, p99, max].map(|v| if v.is_finite() { v } else { 0.0 }),
            fallbacks: self.fallbacks,
            rejected: self.rejected,
            dropped,
            finished: end.finished,
            truncated: end.truncated.clone(),
            bytes: end.bytes,
            contact: self.contact.map(ContactSeries::finish),
            sensors: (self.sensors.tip.is_some() || self.sensors.shape.is_some())
                .then(|| self.sensors.finish(self.duration)),
            sensing: self.sensing,
            model_contact_force: self.model_contact_force,
        }
    }
}

/// Reads a log, streaming, and reviews it.
pub fn review_file(path: &Path) -> Result<Review, ReadError> {
    let mut r = Reviewer::default();
    let end = stream(path, |m| r.add(&m))?;
    Ok(r.finish(&end))
}

/// Reviews a log already decoded in memory.
pub fn review(log: &Log) -> Review {
    let mut r = Reviewer::default();
    log.messages.iter().for_each(|m| r.add(m));
    r.finish(&Ending { finished: log.finished, truncated: log.truncated.clone(), bytes: log.bytes })
}

/// The phase timeouts a run's summary JSON lists, as text (none if it lists none, or is not a summary).
fn timeouts(json: &str) -> Vec<String> {
    let Ok(summary) = serde_json::from_str::<serde_json::Value>(json) else { return Vec::new() };
    let Some(list) = summary.get("timeouts").and_then(|v| v.as_array()) else { return Vec::new() };
    list.iter()
        .map(|x| {
            let s = |k: &str| x.get(k).and_then(|v| v.as_str()).unwrap_or("?");
            let f = |k: &str| x.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            wholearm_outcome::timeout_text(
                s("phase"),
                f("t"),
                f("after"),
                s("quantity"),
                f("value"),
                f("tolerance"),
                s("unit"),
                s("decision"),
            )
        })
        .collect()
}

/// The review as text.
pub fn text(r: &Review) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(o, "{}: {}", if r.scenario.is_empty() { "run" } else { &r.scenario }, r.verdict);
    let _ = writeln!(o, "  duration                  {:.3} s, {} ticks", r.duration, r.ticks);
    let phases: Vec<String> = r.phases.iter().map(|(n, a, b)| format!("{n} {a:.2}–{b:.2} s")).collect();
    let _ = writeln!(o, "  phases                    {}", phases.join(", "));
    for timeout in &r.timeouts {
        let _ = writeln!(o, "  phase timed out           {timeout}");
    }
    match r.min_clearance {
        Some((c, t)) => _ = writeln!(o, "  smallest clearance        {c:.4} m at t = {t:.3} s"),
        None => _ = writeln!(o, "  smallest clearance        no obstacle within the influence distance"),
    }
    let _ = writeln!(o, "  deepest penetration       {:.5} m at t = {:.3} s", r.max_penetration.0, r.max_penetration.1);
    let _ = writeln!(
        o,
        "  tick time                 p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        r.tick_us[0], r.tick_us[1], r.tick_us[2]
    );
    match &r.contact {
        None => _ = writeln!(o, "  contact forces            no contact forces in this log"),
        Some(c) => {
            let _ = writeln!(o, "  contact forces            max (when), p99 over the ticks");
            for f in c.obstacles.iter().chain([&c.objects, &c.segments]) {
                let _ = writeln!(o, "    {:<24}{}", f.name, force_text(f));
            }
            match &c.pushed_hardest {
                Some((name, f, t)) => _ = writeln!(o, "    pushed hardest          {name}, {f:.3} N at t = {t:.3} s"),
                None => _ = writeln!(o, "    pushed hardest          no obstacle touched with a force"),
            }
        }
    }
    if let Some(s) = &r.sensors {
        for (name, f) in [("tip tracker", &s.tip), ("shape sensor", &s.shape)] {
            match f {
                Some(f) => _ = writeln!(o, "  {name:<26}{}", readings_text(f)),
                None => _ = writeln!(o, "  {name:<26}none"),
            }
        }
    }
    if let Some((f, t)) = r.model_contact_force {
        _ = writeln!(o, "  model contact force       {f:.3} N at t = {t:.3} s (the controller's estimate)");
    }
    if let Some(s) = &r.sensing {
        {
            let (tip, tip_t) = s.max_tip_model_error;
            let (shape, shape_t) = s.max_shape_model_error;
            let _ = writeln!(
                o,
                "  sensors                   used on {} ticks, oldest reading {:.1} ms",
                s.ticks,
                1e3 * s.max_age
            );
            let _ = writeln!(o, "    model error at the tip  max {tip:.4} m at t = {tip_t:.3} s");
            let _ = writeln!(o, "    model error, backbone   max {shape:.4} m at t = {shape_t:.3} s");
            let _ = writeln!(o, "    held (sensor silent)    {} ticks", s.held);
        }
    }
    let _ = writeln!(o, "  fallbacks                 {} ticks ({} with rejected input)", r.fallbacks, r.rejected);
    let _ = writeln!(
        o,
        "  log                       {} bytes, {} records dropped, {}",
        r.bytes,
        r.dropped,
        if r.finished {
            "finished".to_string()
        } else {
            format!("not finished ({})", r.truncated.as_deref().unwrap_or("no summary section"))
        }
    );
    o
}

/// One sensor's readings as text.
fn readings_text(f: &ReadingFigures) -> String {
    format!(
        "{} readings (t = {:.3}–{:.3} s), longest gap {:.3} s after t = {:.3} s, age up to {:.1} ms",
        f.readings,
        f.first,
        f.last,
        f.longest_gap,
        f.gap_after,
        f.max_age * 1e3
    )
}

/// One force series' figures as text.
fn force_text(f: &ForceFigures) -> String {
    if f.max > 0.0 {
        format!("max {:.3} N (t = {:.3} s), p99 {:.3} N", f.max, f.at, f.p99)
    } else {
        "no force".to_string()
    }
}

/// One CSV cell: numbers as they are (an absent value, NaN — e.g. `min_clearance` with nothing near, or a free
/// shape target — as an empty cell), strings quoted when they hold a comma or a quote.
fn cell(v: Option<f64>, s: impl FnOnce() -> Option<String>) -> String {
    match v {
        Some(x) if x.is_nan() => String::new(),
        Some(x) => x.to_string(),
        None => match s() {
            Some(s) if s.contains([',', '"', '\n']) => format!("\"{}\"", s.replace('"', "\"\"")),
            Some(s) => s,
            None => String::new(),
        },
    }
}

/// Writes `state.csv` (every `/controller/state` field, arrays as `name[i]` columns), `command.csv`, when the log
/// has contact forces `contact.csv` (`/physics/contact`; the names, a list of strings, are not columns), and when
/// it has sensor readings `sensor_tip.csv` and `sensor_shape.csv` (a row a reading) and `sensors.csv` (the sensors
/// figure: a row a tick, see [`sensors_csv`]) to `dir`, streaming: one pass over the log finds the columns
/// (repeated fields widened to their longest length), a second writes the rows as they are read (and, with
/// sensors, a third gathers the figure's series).
pub fn write_csv(log: &Path, dir: &Path) -> Result<Vec<PathBuf>, ReviewError> {
    let files = [
        (topic::STATE, "state.csv"),
        (topic::COMMAND, "command.csv"),
        (topic::CONTACT, "contact.csv"),
        (topic::SENSOR_TIP, "sensor_tip.csv"),
        (topic::SENSOR_SHAPE, "sensor_shape.csv"),
    ];
    // Per file: the schema's fields (name, repeated) and each repeated field's longest length.
    let mut fields: [Option<Vec<(String, bool, usize)>>; 5] = Default::default();
    stream(log, |m| {
        let Some(k) = files.iter().position(|(t, _)| *t == m.topic) else { return };
        let f = fields[k].get_or_insert_with(|| {
            m.message.descriptor().fields().map(|f| (f.name().to_string(), f.is_list(), 0)).collect()
        });
        for (name, _, len) in f.iter_mut().filter(|f| f.1) {
            *len = (*len).max(m.f64s(name).len());
        }
    })?;
    std::fs::create_dir_all(dir).map_err(write_err(dir))?;
    let mut out = Vec::new();
    let mut writers: [Option<std::io::BufWriter<std::fs::File>>; 5] = Default::default();
    let mut columns: [Vec<(String, Option<usize>)>; 5] = Default::default();
    for (k, f) in fields.iter().enumerate() {
        let Some(f) = f else { continue };
        let mut header = Vec::new();
        for (name, list, len) in f {
            if *list {
                for i in 0..*len {
                    header.push(format!("{name}[{i}]"));
                    columns[k].push((name.clone(), Some(i)));
                }
            } else {
                header.push(name.clone());
                columns[k].push((name.clone(), None));
            }
        }
        let path = dir.join(files[k].1);
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path).map_err(write_err(&path))?);
        writeln!(w, "{}", header.join(",")).map_err(write_err(&path))?;
        writers[k] = Some(w);
        out.push(path);
    }
    let mut failed: Option<ReviewError> = None;
    stream(log, |m| {
        let Some(k) = files.iter().position(|(t, _)| *t == m.topic) else { return };
        let Some(w) = writers[k].as_mut().filter(|_| failed.is_none()) else { return };
        let cells: Vec<String> = columns[k]
            .iter()
            .map(|(field, index)| match index {
                Some(i) => cell(m.f64s(field).get(*i).copied(), || None),
                None => cell(m.f64(field), || m.str(field)),
            })
            .collect();
        if let Err(e) = writeln!(w, "{}", cells.join(",")) {
            failed = Some(write_err(&dir.join(files[k].1))(e));
        }
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    for (k, w) in writers.iter_mut().enumerate() {
        if let Some(w) = w {
            w.flush().map_err(write_err(&dir.join(files[k].1)))?;
        }
    }
    if fields[3..].iter().any(Option::is_some) {
        let path = dir.join("sensors.csv");
        sensors_csv(&figures(log)?, &path)?;
        out.push(path);
    }
    Ok(out)
}

/// Writes the sensors figure as CSV, a row a tick: `t`, `true_tip_error` (at the 3-D frames: the arm's true tip,
/// from `/tf`, against the tip target), `measured_tip_error` (the error the controller saw, its `position_error`),
/// `tip_model_error` and `shape_model_error` (the controller's estimated model error, at the ticks a new tip or
/// shape reading came); m, an empty cell where a series has no sample that tick.
pub fn sensors_csv(f: &Figures, path: &Path) -> Result<(), ReviewError> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path).map_err(write_err(path))?);
    writeln!(w, "t,true_tip_error,measured_tip_error,tip_model_error,shape_model_error").map_err(write_err(path))?;
    let mut cursors = [0usize; 3];
    let indexed = [&f.true_tip_error, &f.tip_model_error, &f.shape_model_error];
    for (k, (&t, &measured)) in f.t.iter().zip(&f.position_error).enumerate() {
        let mut at = [None; 3];
        for ((c, s), v) in cursors.iter_mut().zip(indexed).zip(&mut at) {
            while let Some(&(i, x)) = s.get(*c).filter(|(i, _)| *i <= k) {
                (*c, *v) = (*c + 1, (i == k).then_some(x));
            }
        }
        let cells = [Some(t), at[0], Some(measured), at[1], at[2]].map(|v| cell(v, || None));
        writeln!(w, "{}", cells.join(",")).map_err(write_err(path))?;
    }
    w.flush().map_err(write_err(path))
}

/// Loads a system font for plot labels, once; plots lose their text if none is found.
pub(crate) fn font() -> bool {
    static LOADED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *LOADED.get_or_init(|| {
        let candidates = std::env::var("WHOLEARM_FONT").into_iter().chain(
            [
                "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/TTF/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu/DejaVuSans.ttf",
                "/System/Library/Fonts/Supplemental/Arial.ttf",
                "C:\\Windows\\Fonts\\arial.ttf",
            ]
            .map(String::from),
        );
        for path in candidates {
            if let Ok(bytes) = std::fs::read(&path) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// The per-tick series the plots draw, gathered one message at a time ([`Figures::add`]): a few f64s per tick
/// (time, two task errors, clearance, penetration, tick time, and each actuator's fraction of travel; with contact
/// forces, their time, each obstacle's force, the objects' total and the largest segment force; with a tip target,
/// the true tip error at each 3-D frame, with sensors the model error at each reading, 16 bytes a sample, and with
/// objects their heights at each 3-D frame; and the phases' times), so O(ticks) but small — about 8 × (6 + actuators + 3 + obstacles) bytes a tick, 50 MB for 300 000 ticks of a
/// nine-actuator arm among three obstacles — and never the messages.
#[derive(Clone, Debug, Default)]
pub struct Figures {
    travel: Option<(Vec<f64>, Vec<f64>)>,
    t: Vec<f64>,
    position_error: Vec<f64>,
    point_error: Vec<f64>,
    /// NaN where nothing is within the influence distance.
    clearance: Vec<f64>,
    penetration: Vec<f64>,
    tick_us: Vec<f64>,
    /// Per actuator, its value as a fraction of its travel (0 = min, 1 = max); empty without `/robot/limits`.
    actuators: Vec<Vec<f64>>,
    /// The contact forces' series, N (empty without `/physics/contact`): their times, per obstacle, the objects'
    /// total and the largest segment force; and the obstacles' names.
    contact_t: Vec<f64>,
    obstacle_forces: Vec<Vec<f64>>,
    object_force: Vec<f64>,
    segment_force: Vec<f64>,
    obstacle_names: Vec<String>,
    /// The sensors figure's series: the latest command's tip target (world frame), and per sample the index of its
    /// tick in `t` and the value, m — the true tip error at each 3-D frame (`/tf`'s tip against the target), and
    /// the controller's estimated model error at each tip and each shape reading (`/sensors/*`).
    tip_target: Option<Vector3<f64>>,
    true_tip_error: Vec<(usize, f64)>,
    tip_model_error: Vec<(usize, f64)>,
    shape_model_error: Vec<(usize, f64)>,
    /// The phases (their bands on the plots).
    phases: Phases,
    /// The objects' rise (empty without objects): the time of each `/scene/objects` message (its tick's), and per
    /// object, in the order first seen, its name, its first height (its position's z, m) and its height above that
    /// at each of those times (NaN where the message does not have it).
    object_t: Vec<f64>,
    objects: Vec<(String, f64, Vec<f64>)>,
}

impl Figures {
    /// Takes one message into account (the limits, the states, the commands, the contact forces, the frames and
    /// the sensors; others are ignored).
    pub fn add(&mut self, m: &Decoded) {
        if m.topic == topic::CONTACT {
            self.contact(m);
            return;
        }
        if m.topic == topic::OBJECTS {
            self.object_heights(m);
            return;
        }
        // A tick's messages follow its state: the sensors and the frames belong to the last state's tick.
        let tick = self.t.len().checked_sub(1);
        if m.topic == topic::COMMAND {
            let tip = m.f64s(command::TIP_POSITION);
            let has_target = matches!(m.str(command::TIP).as_deref(), Some("position" | "pose")) && tip.len() == 3;
            self.tip_target = has_target.then(|| Vector3::new(tip[0], tip[1], tip[2]));
            return;
        }
        if m.topic == topic::TF {
            if let (Some(k), Some(target), Some(tip)) = (tick, self.tip_target, world_tip(m)) {
                self.true_tip_error.push((k, (tip - target).norm()));
            }
            return;
        }
        if topic::SENSORS.contains(&m.topic.as_str()) {
            let series =
                if m.topic == topic::SENSOR_TIP { &mut self.tip_model_error } else { &mut self.shape_model_error };
            if let Some(k) = tick {
                series.push((k, m.f64(sensor::MODEL_ERROR).unwrap_or(f64::NAN)));
            }
            return;
        }
        if m.topic == topic::LIMITS && self.travel.is_none() {
            let (min, max) = (m.f64s(limits::MIN), m.f64s(limits::MAX));
            self.actuators = vec![Vec::new(); min.len()];
            self.travel = Some((min, max));
            return;
        }
        if m.topic != topic::STATE {
            return;
        }
        let Some(t) = m.f64(state::T) else { return };
        let nan = f64::NAN;
        self.t.push(t);
        self.phases.add(m.str(state::PHASE).unwrap_or_default(), t);
        self.position_error.push(m.f64(POSITION_ERROR.log_name).unwrap_or(nan));
        self.point_error.push(m.f64(POINT_ERROR.log_name).unwrap_or(nan));
        self.clearance.push(clearance_of(m).unwrap_or(nan));
        self.penetration.push(m.f64(state::PENETRATION).unwrap_or(nan));
        self.tick_us.push(m.f64(TICK_TIME.log_name).unwrap_or(nan));
        if let Some((min, max)) = &self.travel {
            let q = m.f64s(state::ACTUATORS);
            for (i, s) in self.actuators.iter_mut().enumerate() {
                s.push(q.get(i).map_or(nan, |q| (q - min[i]) / (max[i] - min[i])));
            }
        }
    }

    /// Ticks gathered.
    pub fn ticks(&self) -> usize {
        self.t.len()
    }

    /// Sensor readings gathered, tip and shape (0 for a log without sensors: no sensors figure).
    pub fn sensor_readings(&self) -> usize {
        self.tip_model_error.len() + self.shape_model_error.len()
    }

    /// The sensors figure's series, each over its own ticks (times, values): the true tip error, the measured one
    /// (the controller's `position_error`) and the model errors at the tip and shape readings.
    fn sensor_series(&self) -> Vec<(&'static str, Vec<f64>, Vec<f64>)> {
        let at = |s: &[(usize, f64)]| -> (Vec<f64>, Vec<f64>) { s.iter().map(|&(k, v)| (self.t[k], v)).unzip() };
        let mut out = Vec::new();
        let (x, y) = at(&self.true_tip_error);
        out.push(("true tip error (m)", x, y));
        out.push(("measured tip error, the controller's (m)", self.t.clone(), self.position_error.clone()));
        for (name, s) in [
            ("model error at the tip (m)", &self.tip_model_error),
            ("model error along the shape (m)", &self.shape_model_error),
        ] {
            if !s.is_empty() {
                let (x, y) = at(s);
                out.push((name, x, y));
            }
        }
        out
    }

    /// Contact-force samples gathered (0 for a log without them).
    pub fn contact_ticks(&self) -> usize {
        self.contact_t.len()
    }

    /// The objects' heights from a `/scene/objects` message, at its tick's time (a message that does not read as a
    /// `foxglove.SceneUpdate`, or has no object, adds nothing).
    fn object_heights(&mut self, m: &Decoded) {
        let Ok(update) = m.decode::<foxglove::messages::SceneUpdate>() else { return };
        let heights: Vec<(&str, f64)> =
            update.entities.iter().filter_map(|e| Some((e.id.as_str(), scene::entity_position(e)?.z))).collect();
        if heights.is_empty() {
            return;
        }
        for (id, z) in &heights {
            if !self.objects.iter().any(|(name, _, _)| name == id) {
                self.objects.push((id.to_string(), *z, vec![f64::NAN; self.object_t.len()]));
            }
        }
        self.object_t.push(self.t.last().copied().unwrap_or(0.0));
        for (name, start, rise) in &mut self.objects {
            rise.push(heights.iter().find(|(id, _)| id == name).map_or(f64::NAN, |(_, z)| z - *start));
        }
    }

    /// Objects seen (0 for a log without: no object figure).
    pub fn objects_seen(&self) -> usize {
        self.objects.len()
    }

    fn contact(&mut self, m: &Decoded) {
        let Some(t) = m.f64(contact::T) else { return };
        if self.contact_t.is_empty()
            && let Some(names) = m.message.get_field_by_name(contact::OBSTACLE_NAMES)
            && let Some(list) = names.as_list()
        {
            self.obstacle_names = list.iter().filter_map(|v| v.as_str().map(str::to_string)).collect();
        }
        let forces = m.f64s(contact::OBSTACLES);
        if self.obstacle_forces.len() < forces.len() {
            // An obstacle first seen now had no force logged before.
            self.obstacle_forces.resize(forces.len(), vec![f64::NAN; self.contact_t.len()]);
        }
        for (i, s) in self.obstacle_forces.iter_mut().enumerate() {
            s.push(forces.get(i).copied().unwrap_or(f64::NAN));
        }
        self.contact_t.push(t);
        self.object_force.push(m.f64(contact::OBJECT_TOTAL).unwrap_or(f64::NAN));
        self.segment_force.push(m.f64(contact::MAX_SEGMENT).unwrap_or(f64::NAN));
    }
}

/// The arm's tip in the world frame from a `/tf` message: world → base, then base → tip.
fn world_tip(m: &Decoded) -> Option<Vector3<f64>> {
    let list = m.message.get_field_by_name("transforms")?;
    let (mut base, mut tip) = (None, None);
    for t in list.as_list()? {
        let t = t.as_message()?;
        let name = |f: &str| t.get_field_by_name(f).and_then(|v| v.as_str().map(str::to_string));
        let xyzw = |f: &str, c: &[&str]| -> Option<Vec<f64>> {
            let v = t.get_field_by_name(f)?;
            let v = v.as_message()?;
            c.iter().map(|c| v.get_field_by_name(c).and_then(|x| x.as_f64())).collect()
        };
        let translation = || xyzw("translation", &["x", "y", "z"]).map(|v| Vector3::new(v[0], v[1], v[2]));
        match (name("parent_frame_id").as_deref(), name("child_frame_id").as_deref()) {
            (Some(scene::WORLD), Some(scene::BASE)) => {
                let q = xyzw("rotation", &["x", "y", "z", "w"])?;
                base = Some((translation()?, UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2]))));
            }
            (Some(scene::BASE), Some(scene::TIP)) => tip = translation(),
            _ => {}
        }
    }
    let ((origin, rotation), tip) = (base?, tip?);
    Some(origin + rotation * tip)
}

/// Reads a log, streaming, into the plots' series.
pub fn figures(log: &Path) -> Result<Figures, ReadError> {
    let mut f = Figures::default();
    stream(log, |m| f.add(&m))?;
    Ok(f)
}

/// Named series over a shared time axis.
type Series<'a> = Vec<(String, &'a [f64])>;

/// Named series, each over its own time axis (times, values).
type Lines<'a> = Vec<(String, &'a [f64], &'a [f64])>;

/// The maximal runs of finite points of a series (a gap — NaN, "none near" — breaks the line).
fn segments<'a>(x: &'a [f64], y: &'a [f64]) -> impl Iterator<Item = Vec<(f64, f64)>> + 'a {
    let finite = move |i: usize| x[i].is_finite() && y[i].is_finite();
    let n = x.len().min(y.len());
    let mut i = 0;
    std::iter::from_fn(move || {
        while i < n && !finite(i) {
            i += 1;
        }
        if i == n {
            return None;
        }
        let start = i;
        while i < n && finite(i) {
            i += 1;
        }
        Some((start..i).map(|k| (x[k], y[k])).collect())
    })
}

/// A line chart of series over a shared time axis `x`, on the bands of `phases`.
fn line_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    y_label: &str,
    x: &[f64],
    data: &Series,
    bounds: Option<(f64, f64)>,
    phases: &[(String, f64, f64)],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let lines: Lines = data.iter().map(|(name, s)| (name.clone(), x, *s)).collect();
    lines_chart(area, title, y_label, &lines, bounds, phases)
}

/// The colours of the phases' bands on the time-series plots, alternating.
const PHASE_BANDS: [RGBColor; 2] = [RGBColor(226, 234, 250), RGBColor(250, 240, 220)];

/// Each phase's band over the time axis `x0..x1`: from its first tick to the next phase's first tick (the last to
/// its own last tick), clipped to the axis; empty bands left out.
fn bands(phases: &[(String, f64, f64)], (x0, x1): (f64, f64)) -> Vec<(&str, f64, f64)> {
    let ends = phases.iter().skip(1).map(|p| p.1).chain(phases.last().map(|p| p.2));
    phases
        .iter()
        .zip(ends)
        .map(|((name, start, _), end)| (name.as_str(), start.max(x0), end.min(x1)))
        .filter(|(_, a, b)| a.is_finite() && b.is_finite() && b > a)
        .collect()
}

/// Draws `bands` on `chart` over its height `y` (bottom, top), alternating colours, each named at its top (with
/// `text`) where it is wide enough.
fn draw_bands<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    bands: &[(&str, f64, f64)],
    y: (f64, f64),
    text: bool,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let band = |(i, (_, a, b)): (usize, &(&str, f64, f64))| {
        Rectangle::new([(*a, y.0), (*b, y.1)], PHASE_BANDS[i % 2].filled())
    };
    chart.draw_series(bands.iter().enumerate().map(band)).map_err(|e| e.to_string())?;
    if !text {
        return Ok(());
    }
    let style = ("sans-serif", 11).into_font().color(&RGBColor(90, 90, 90));
    let wide: Vec<&(&str, f64, f64)> = bands
        .iter()
        .filter(|(name, a, b)| {
            let width = chart.backend_coord(&(*b, y.1)).0 - chart.backend_coord(&(*a, y.1)).0;
            width > 7 * name.chars().count() as i32 + 8
        })
        .collect();
    let label = |(name, a, _): &(&str, f64, f64)| {
        EmptyElement::at((*a, y.1)) + Text::new(name.to_string(), (4, 3), style.clone())
    };
    chart.draw_series(wide.into_iter().map(label)).map_err(|e| e.to_string())?;
    Ok(())
}

/// A line chart of series, each over its own time axis, on the bands of `phases` (alternating colours, each named
/// at its top where it is wide enough); `bounds` drawn as horizontal lines.
fn lines_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    y_label: &str,
    data: &Lines,
    bounds: Option<(f64, f64)>,
    phases: &[(String, f64, f64)],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let text = font();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (_, x, s) in data {
        for (&x, &y) in x.iter().zip(s.iter()) {
            if x.is_finite() && y.is_finite() {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
        }
    }
    if let Some((a, b)) = bounds {
        (y0, y1) = (y0.min(a), y1.max(b));
    }
    if !x0.is_finite() {
        // No data: the phases' time, if any.
        let span = phases.first().zip(phases.last()).map(|(a, b)| (a.1, b.2)).filter(|(a, b)| b > a);
        let (a, b) = span.unwrap_or((0.0, 1.0));
        (x0, x1, y0, y1) = (a, b, 0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.05).max(1e-9);
    let mut builder = ChartBuilder::on(area);
    builder.margin(10).x_label_area_size(if text { 30 } else { 5 }).y_label_area_size(if text { 60 } else { 5 });
    if text {
        builder.caption(title, ("sans-serif", 18));
    }
    let mut chart =
        builder.build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad)).map_err(|e| e.to_string())?;
    draw_bands(&mut chart, &bands(phases, (x0, x1.max(x0 + 1e-9))), (y0 - pad, y1 + pad), text)?;
    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(TRANSPARENT);
    if text {
        mesh.x_desc("t (s)").y_desc(y_label);
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw().map_err(|e| e.to_string())?;
    for (i, (name, x, s)) in data.iter().enumerate() {
        let c = Palette99::pick(i).to_rgba();
        let mut labelled = false;
        for seg in segments(x, s) {
            let drawn = chart.draw_series(LineSeries::new(seg, c.stroke_width(2))).map_err(|e| e.to_string())?;
            if text && !labelled {
                drawn.label(name.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c));
                labelled = true;
            }
        }
    }
    if let Some((a, b)) = bounds {
        for v in [a, b] {
            chart
                .draw_series(LineSeries::new([(x0, v), (x1, v)], BLACK.mix(0.6).stroke_width(1)))
                .map_err(|e| e.to_string())?;
        }
    }
    if text && data.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The contact forces: per obstacle, the objects' total and the largest segment force.
fn contact_forces(f: &Figures) -> Series<'_> {
    let mut out: Series = f
        .obstacle_forces
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let name = f.obstacle_names.get(i).cloned().unwrap_or_else(|| format!("obstacle {i}"));
            (format!("on {name} (N)"), s.as_slice())
        })
        .collect();
    out.push(("on the objects, total (N)".into(), &f.object_force));
    out.push(("on one arm segment, largest (N)".into(), &f.segment_force));
    out
}

fn errors(f: &Figures) -> Series<'_> {
    vec![("tip position error (m)".into(), &f.position_error), ("point target error (m)".into(), &f.point_error)]
}

fn clearance(f: &Figures) -> Series<'_> {
    vec![("clearance (m)".into(), &f.clearance), ("penetration (m)".into(), &f.penetration)]
}

/// Actuator values normalised to their travel (0 = min, 1 = max), from `/robot/limits`.
fn actuators(f: &Figures) -> Series<'_> {
    f.actuators.iter().enumerate().map(|(i, s)| (format!("actuator {i}"), s.as_slice())).collect()
}

fn latency<DB: DrawingBackend>(area: &DrawingArea<DB, plotters::coord::Shift>, f: &Figures) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let text = font();
    let values = || f.tick_us.iter().copied().filter(|v| v.is_finite());
    let mut sorted: Vec<f64> = values().collect();
    let top = percentiles(&mut sorted)[2].max(1.0) * 1.2;
    drop(sorted);
    let bins = 60usize;
    let width = top / bins as f64;
    let mut counts = vec![0u32; bins];
    for v in values() {
        counts[((v / width) as usize).min(bins - 1)] += 1;
    }
    let peak = counts.iter().copied().max().unwrap_or(1).max(1);
    let mut builder = ChartBuilder::on(area);
    builder.margin(10).x_label_area_size(if text { 30 } else { 5 }).y_label_area_size(if text { 60 } else { 5 });
    if text {
        builder.caption("tick latency (up to p99.9 × 1.2)", ("sans-serif", 18));
    }
    let mut chart = builder.build_cartesian_2d(0.0..top, 0u32..peak + peak / 10 + 1).map_err(|e| e.to_string())?;
    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(TRANSPARENT);
    if text {
        mesh.x_desc("tick time (µs)").y_desc("ticks");
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw().map_err(|e| e.to_string())?;
    chart
        .draw_series(counts.iter().enumerate().map(|(i, &c)| {
            Rectangle::new([(i as f64 * width, 0), ((i + 1) as f64 * width, c)], BLUE.mix(0.6).filled())
        }))
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// Draws a PNG of `size` at `path` with `f`, on white.
pub(crate) fn draw(
    path: &Path,
    size: (u32, u32),
    f: impl FnOnce(&DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<(), String>,
) -> Result<(), ReviewError> {
    let err = |message: String| ReviewError::Plot { path: path.display().to_string(), message };
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    f(&root).map_err(err)?;
    root.present().map_err(|e| err(e.to_string()))
}

/// A success rate over a varied field: one bar per bin (its rate, green), its Wilson 95 % interval as a black
/// error bar, and its run count above it; an empty bin has no bar. For a sweep's family (`wholearm sweep` draws
/// one per drawn field).
pub fn rate_plot(path: &Path, title: &str, field: &str, bins: &[RateBin]) -> Result<(), ReviewError> {
    draw(path, (800, 450), |area| {
        let text = font();
        let (lo, hi) = match (bins.first(), bins.last()) {
            (Some(a), Some(b)) => (a.range.0, b.range.1),
            _ => (0.0, 1.0),
        };
        let mut builder = ChartBuilder::on(area);
        builder.margin(12).x_label_area_size(if text { 40 } else { 5 }).y_label_area_size(if text { 55 } else { 5 });
        if text {
            builder.caption(title, ("sans-serif", 18));
        }
        let mut chart = builder.build_cartesian_2d(lo..hi, 0.0..1.12).map_err(|e| e.to_string())?;
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(TRANSPARENT);
        if text {
            mesh.x_desc(field).y_desc("success rate");
        } else {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw().map_err(|e| e.to_string())?;
        let filled = bins.iter().filter(|b| b.runs > 0);
        chart
            .draw_series(filled.clone().map(|b| {
                let pad = (b.range.1 - b.range.0) * 0.08;
                Rectangle::new([(b.range.0 + pad, 0.0), (b.range.1 - pad, b.rate())], GREEN.mix(0.55).filled())
            }))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(filled.clone().map(|b| {
                let x = 0.5 * (b.range.0 + b.range.1);
                PathElement::new(vec![(x, b.interval.0), (x, b.interval.1)], BLACK.stroke_width(2))
            }))
            .map_err(|e| e.to_string())?;
        if text {
            chart
                .draw_series(filled.map(|b| {
                    let x = 0.5 * (b.range.0 + b.range.1);
                    Text::new(format!("{}/{}", b.passed, b.runs), (x, 1.06), ("sans-serif", 12).into_font())
                }))
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}

/// A success rate over a pair of varied fields: a grid of cells coloured from red (0) to green (1) by their rate,
/// grey when empty, each labelled passed/runs. `grid[i][j]` = (runs, passed) of the i-th bin of `a` (x) and the j-th
/// of `b` (y); `ra`, `rb` their ranges.
pub fn rate_grid_plot(
    path: &Path,
    title: &str,
    (a, ra): (&str, (f64, f64)),
    (b, rb): (&str, (f64, f64)),
    grid: &[Vec<(usize, usize)>],
) -> Result<(), ReviewError> {
    draw(path, (700, 600), |area| {
        let text = font();
        let n = grid.len().max(1);
        let mut builder = ChartBuilder::on(area);
        builder.margin(12).x_label_area_size(if text { 40 } else { 5 }).y_label_area_size(if text { 60 } else { 5 });
        if text {
            builder.caption(title, ("sans-serif", 18));
        }
        let mut chart = builder.build_cartesian_2d(ra.0..ra.1, rb.0..rb.1).map_err(|e| e.to_string())?;
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh();
        if text {
            mesh.x_desc(a).y_desc(b);
        } else {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw().map_err(|e| e.to_string())?;
        let (wa, wb) = ((ra.1 - ra.0) / n as f64, (rb.1 - rb.0) / n as f64);
        let cells = grid.iter().enumerate().flat_map(|(i, row)| row.iter().enumerate().map(move |(j, c)| (i, j, *c)));
        chart
            .draw_series(cells.clone().map(|(i, j, (runs, passed))| {
                let colour = if runs == 0 {
                    RGBColor(225, 225, 225)
                } else {
                    let r = passed as f64 / runs as f64;
                    RGBColor((230.0 * (1.0 - r)) as u8 + 20, (190.0 * r) as u8 + 30, 60)
                };
                let x0 = ra.0 + i as f64 * wa;
                let y0 = rb.0 + j as f64 * wb;
                Rectangle::new([(x0, y0), (x0 + wa, y0 + wb)], colour.filled())
            }))
            .map_err(|e| e.to_string())?;
        if text {
            chart
                .draw_series(cells.filter(|c| c.2.0 > 0).map(|(i, j, (runs, passed))| {
                    let at = (ra.0 + (i as f64 + 0.3) * wa, rb.0 + (j as f64 + 0.6) * wb);
                    Text::new(format!("{passed}/{runs}"), at, ("sans-serif", 12).into_font())
                }))
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}

/// Renders `tip_error.png`, `clearance.png`, `actuators.png`, `tick_latency.png`, when the log has contact
/// forces `contact.png`, when it has sensor readings `sensors.png` (the true tip error, the controller's measured
/// one and its estimated model errors), and when it has objects `object.png` (their rise and the contact force on
/// them) into `dir`; the time series on bands of the run's phases.
pub fn plot(f: &Figures, dir: &Path) -> Result<Vec<PathBuf>, ReviewError> {
    std::fs::create_dir_all(dir).map_err(write_err(dir))?;
    let size = (900, 500);
    let files = ["tip_error.png", "clearance.png", "actuators.png", "tick_latency.png"].map(|n| dir.join(n));
    let (t, phases) = (&f.t, &f.phases.0[..]);
    draw(&files[0], size, |a| line_chart(a, "task errors", "m", t, &errors(f), None, phases))?;
    draw(&files[1], size, |a| line_chart(a, "clearance and penetration", "m", t, &clearance(f), None, phases))?;
    draw(&files[2], size, |a| {
        let title = "actuators against their travel";
        line_chart(a, title, "fraction of travel", t, &actuators(f), Some((0.0, 1.0)), phases)
    })?;
    draw(&files[3], size, |a| latency(a, f))?;
    let mut files = files.to_vec();
    if f.contact_ticks() > 0 {
        let path = dir.join("contact.png");
        draw(&path, size, |a| line_chart(a, "contact forces", "N", &f.contact_t, &contact_forces(f), None, phases))?;
        files.push(path);
    }
    if f.sensor_readings() > 0 {
        let path = dir.join("sensors.png");
        let series = f.sensor_series();
        let lines: Lines = series.iter().map(|(name, x, y)| (name.to_string(), &x[..], &y[..])).collect();
        draw(&path, size, |a| lines_chart(a, "tip errors with sensors", "m", &lines, None, phases))?;
        files.push(path);
    }
    if f.objects_seen() > 0 {
        let path = dir.join("object.png");
        draw(&path, (900, 700), |a| object_chart(a, f))?;
        files.push(path);
    }
    Ok(files)
}

/// The objects' figure: each object's rise (its height above where it started) and, where the log has contact
/// forces, the total contact force on the objects (the squeeze) under it, on one time axis.
fn object_chart<DB: DrawingBackend>(area: &DrawingArea<DB, plotters::coord::Shift>, f: &Figures) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let phases = &f.phases.0[..];
    let rise: Lines = f
        .objects
        .iter()
        .map(|(name, _, rise)| (format!("{name}: height above its start (m)"), &f.object_t[..], &rise[..]))
        .collect();
    if f.contact_ticks() == 0 {
        return lines_chart(area, "object rise", "m", &rise, None, phases);
    }
    let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 / 2);
    lines_chart(&top, "object rise", "m", &rise, None, phases)?;
    let force: Series = vec![("on the objects, total (N)".into(), &f.object_force)];
    line_chart(&bottom, "contact force on the objects", "N", &f.contact_t, &force, None, phases)
}

/// One overview figure of a run, from its plots' series: the task errors, the clearance, the actuators and the
/// tick latency in a 2 × 2 grid, the line charts on the phases' bands.
pub fn overview_plot(f: &Figures, path: &Path) -> Result<(), ReviewError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(write_err(dir))?;
    }
    let (t, phases) = (&f.t, &f.phases.0[..]);
    draw(path, (1000, 640), |root| {
        let areas = root.split_evenly((2, 2));
        line_chart(&areas[0], "task errors", "m", t, &errors(f), None, phases)?;
        line_chart(&areas[1], "clearance and penetration", "m", t, &clearance(f), None, phases)?;
        let title = "actuators against their travel";
        line_chart(&areas[2], title, "fraction of travel", t, &actuators(f), Some((0.0, 1.0)), phases)?;
        latency(&areas[3], f)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sensor's longest gap is the longest time between readings, or from the last one to the end of the log (a
    /// sensor that went silent for good), with the reading it follows.
    #[test]
    fn the_longest_gap_between_readings_counts_a_silent_end() {
        let mut s = ReadingSeries::default();
        for (time, age) in [(0.1, 0.002), (0.2, 0.004), (0.45, 0.003), (0.5, 0.002)] {
            s.add(time, age);
        }
        let f = s.finish(0.6);
        assert_eq!((f.readings, f.first, f.last, f.max_age), (4, 0.1, 0.5, 0.004));
        assert!((f.longest_gap - 0.25).abs() < 1e-12 && f.gap_after == 0.2, "{f:?}");
        let f = s.finish(1.5);
        assert!((f.longest_gap - 1.0).abs() < 1e-12 && f.gap_after == 0.5, "silent from 0.5 s: {f:?}");
    }

    /// The histogram's p99 is the exact one (the rank `percentiles` takes) to within a bin: never below it, at most
    /// 1 % above, never above the largest; zeros count as ticks without force.
    #[test]
    fn force_percentiles_are_within_a_bin_of_the_exact_ones() {
        for (n, zeros) in [(1usize, 0usize), (7, 3), (1000, 0), (1000, 995), (20_000, 5_000)] {
            let mut series = ForceSeries::default();
            let mut values = Vec::new();
            for k in 0..n {
                let f = if k % 4 == 0 && k < 4 * zeros { 0.0 } else { 0.01 + ((k * 7919) % 1013) as f64 * 0.731 };
                series.add(f, k as f64);
                values.push(f);
            }
            let exact = percentiles(&mut values)[1];
            let p99 = series.percentile(0.99);
            assert!(p99 >= exact && p99 <= (exact * FORCE_BIN).min(series.max), "{n}, {zeros}: {p99} against {exact}");
            assert_eq!(series.max, values[n - 1]);
        }
        let mut nan = ForceSeries::default();
        nan.add(f64::NAN, 1.0);
        assert!(nan.max.is_infinite() && nan.percentile(0.99).is_infinite() && nan.at == 1.0);
        assert_eq!(ForceSeries::default().figures("x".into()).p99, 0.0);
    }

    /// A `/controller/state` message with the telemetry of `d` at `t`.
    fn state(t: f64, d: &wholearm_core::control::Diagnostics) -> Decoded {
        let record = crate::record::TickRecord { t, phase: "reach", diagnostics: *d, ..Default::default() };
        crate::read::decoded(topic::STATE, (t * 1e9) as u64, &crate::writer::controller_state(&record))
    }

    /// A state at `t` in `phase` with a tip error.
    fn phase_state(t: f64, phase: &'static str) -> Decoded {
        let mut record = crate::record::TickRecord { t, phase, ..Default::default() };
        record.diagnostics.errors.position = 0.01 * t;
        crate::read::decoded(topic::STATE, (t * 1e9) as u64, &crate::writer::controller_state(&record))
    }

    /// The colours of a row of a PNG: how many pixels have each band's colour.
    fn band_pixels(path: &Path, row: u32) -> [usize; 2] {
        let png = image::open(path).unwrap().to_rgb8();
        PHASE_BANDS.map(|RGBColor(r, g, b)| (0..png.width()).filter(|&x| png.get_pixel(x, row).0 == [r, g, b]).count())
    }

    /// The time-series plots shade each phase in a band of alternating colour over its time: two phases of equal
    /// length, two bands of equal width; one phase, one colour.
    #[test]
    fn the_plots_shade_the_phases() {
        let dir = std::env::temp_dir().join(format!("wholearm-bands-{}", std::process::id()));
        for (name, phases) in [("two", ["approach", "wrap"]), ("one", ["approach", "approach"])] {
            let mut f = Figures::default();
            for k in 0..=1000 {
                let t = 0.01 * k as f64;
                f.add(&phase_state(t, if t < 5.0 { phases[0] } else { phases[1] }));
            }
            let files = plot(&f, &dir.join(name)).unwrap();
            for file in files.iter().filter(|p| !p.ends_with("tick_latency.png")) {
                let [first, second] = band_pixels(file, 400);
                if name == "two" {
                    let share = first as f64 / (first + second) as f64;
                    assert!(first > 200 && (share - 0.5).abs() < 0.03, "{file:?}: {first} and {second} pixels");
                } else {
                    assert!(first > 400 && second == 0, "{file:?}: {first} and {second} pixels");
                }
            }
            assert_eq!(band_pixels(&files[3], 400), [0, 0], "no bands on the latency histogram");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    /// An object's rise is its height above where it was first logged, at the times of its tick; a log with
    /// objects gets the object figure.
    #[test]
    fn the_figures_follow_the_objects_rise() {
        use wholearm_core::world::ObstacleShape;
        let mut f = Figures::default();
        let can = ObstacleShape::Cylinder { radius: 0.04, half_length: 0.06 };
        for (k, z) in [0.1, 0.1, 0.12, 0.16].into_iter().enumerate() {
            let t = 0.02 * k as f64;
            f.add(&phase_state(t, "lift"));
            let pose = nalgebra::Isometry3::translation(0.4, 0.1, z);
            let entity = scene::shape_entity("can", &can, &pose, scene::color(0.2, 0.6, 0.9, 0.9), 0);
            let update = foxglove::messages::SceneUpdate { deletions: vec![], entities: vec![entity] };
            f.add(&crate::read::decoded(topic::OBJECTS, 0, &update));
        }
        assert_eq!((f.objects_seen(), &f.object_t[..]), (1, &[0.0, 0.02, 0.04, 0.06][..]));
        let rise = &f.objects[0].2;
        assert!(rise.iter().zip([0.0, 0.0, 0.02, 0.06]).all(|(a, b)| (a - b).abs() < 1e-12), "{rise:?}");
        let dir = std::env::temp_dir().join(format!("wholearm-rise-{}", std::process::id()));
        let files = plot(&f, &dir).unwrap();
        assert!(files.last().unwrap().ends_with("object.png"), "{files:?}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The review's sensing figures come from the ticks a sensor was used on: the largest model errors and when,
    /// the oldest reading, the ticks held; the model's contact force its largest; a log without sensors has none.
    #[test]
    fn the_review_reports_the_sensors_and_the_model_contact_force() {
        use wholearm_core::control::Diagnostics;
        let end = Ending { finished: true, truncated: None, bytes: 0 };
        let mut r = Reviewer::default();
        r.add(&state(0.0, &Diagnostics::default()));
        let none = r.clone().finish(&end);
        assert_eq!((none.sensing, none.model_contact_force), (None, None));
        for (k, (tip, shape, age, hold, force)) in
            [(0.01, 0.0, 0.004, false, 0.0), (0.03, 0.02, 0.012, false, 4.0), (0.02, 0.05, 0.2, true, 2.0)]
                .into_iter()
                .enumerate()
        {
            let mut d = Diagnostics { contact_force: force, ..Diagnostics::default() };
            d.sensing.tip_offset = nalgebra::Vector3::new(0.0, tip, 0.0);
            d.sensing.shape_offset = shape;
            d.sensing.tip_age = age;
            d.sensing.holding = hold;
            r.add(&state(1.0 + k as f64, &d));
        }
        let review = r.finish(&end);
        let s = review.sensing.as_ref().expect("sensors were used");
        assert_eq!((s.ticks, s.held, s.max_age), (3, 1, 0.2));
        assert_eq!((s.max_tip_model_error, s.max_shape_model_error), ((0.03, 2.0), (0.05, 3.0)));
        assert_eq!(review.model_contact_force, Some((4.0, 2.0)));
        let t = text(&review);
        assert!(t.contains("used on 3 ticks") && t.contains("max 0.0300 m at t = 2.000 s"), "{t}");
    }
}
