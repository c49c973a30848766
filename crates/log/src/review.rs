//! Reviewing a run from its log alone: a summary, the per-tick channels as CSV, and plots (PNG).
//!
//! Everything here comes from [`crate::read`], which decodes the file with its embedded schemas: reviewing
//! needs the log and nothing else (not the scenario, not the robot file).

use std::io::Write;
use std::path::{Path, PathBuf};

use plotters::prelude::*;
use serde::Serialize;

use prost_reflect::ReflectMessage;
use wholearm_core::stats::percentiles;

use wholearm_core::control::telemetry::{MIN_CLEARANCE, NEAR_PAIRS, POINT_ERROR, POSITION_ERROR, TICK_TIME};

use crate::messages::{limits, result, state, topic};
use crate::read::{Decoded, Log, ReadError, read};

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
}

/// Reads a log and reviews it.
pub fn review_file(path: &Path) -> Result<(Review, Log), ReadError> {
    let log = read(path)?;
    Ok((review(&log), log))
}

/// Reviews a decoded log.
pub fn review(log: &Log) -> Review {
    let states: Vec<&Decoded> = log.topic(topic::STATE).collect();
    let mut phases: Vec<(String, f64, f64)> = Vec::new();
    let (mut min_clearance, mut max_penetration) = (None::<(f64, f64)>, (0.0, 0.0));
    let (mut fallbacks, mut rejected) = (0, 0);
    let mut ticks_us = Vec::with_capacity(states.len());
    for s in &states {
        let t = s.f64(state::T).unwrap_or(0.0);
        let phase = s.str(state::PHASE).unwrap_or_default();
        match phases.last_mut() {
            Some(p) if p.0 == phase => p.2 = t,
            _ => phases.push((phase, t, t)),
        }
        if s.f64(NEAR_PAIRS.log_name).unwrap_or(0.0) > 0.0 {
            let c = s.f64(MIN_CLEARANCE.log_name).unwrap_or(f64::INFINITY);
            if min_clearance.is_none_or(|(m, _)| c < m) {
                min_clearance = Some((c, t));
            }
        }
        let pen = s.f64(state::PENETRATION).unwrap_or(0.0);
        if pen > max_penetration.0 {
            max_penetration = (pen, t);
        }
        let status = s.str(state::STATUS).unwrap_or_default();
        fallbacks += usize::from(status.starts_with("fallback"));
        rejected += usize::from(status == "invalid_input");
        ticks_us.push(s.f64(TICK_TIME.log_name).unwrap_or(0.0));
    }
    let [p50, p99, _, max] = percentiles(&mut ticks_us);
    let result = log.topic(topic::RESULT).last();
    Review {
        scenario: result.and_then(|r| r.str(result::SCENARIO)).unwrap_or_default(),
        verdict: result.and_then(|r| r.str(result::VERDICT)).unwrap_or_else(|| "interrupted".into()),
        duration: states.last().and_then(|s| s.f64(state::T)).unwrap_or(0.0),
        ticks: states.len(),
        phases,
        min_clearance,
        max_penetration,
        tick_us: [p50, p99, max].map(|v| if v.is_finite() { v } else { 0.0 }),
        fallbacks,
        rejected,
        dropped: result.and_then(|r| r.f64(result::DROPPED)).unwrap_or(0.0) as u64,
        finished: log.finished,
        truncated: log.truncated.clone(),
        bytes: log.bytes,
    }
}

/// The review as text.
pub fn text(r: &Review) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(o, "{}: {}", if r.scenario.is_empty() { "run" } else { &r.scenario }, r.verdict);
    let _ = writeln!(o, "  duration                  {:.3} s, {} ticks", r.duration, r.ticks);
    let phases: Vec<String> = r.phases.iter().map(|(n, a, b)| format!("{n} {a:.2}–{b:.2} s")).collect();
    let _ = writeln!(o, "  phases                    {}", phases.join(", "));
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

/// Writes `state.csv` (every `/controller/state` field, arrays as `name[i]` columns) and `command.csv` to `dir`.
pub fn write_csv(log: &Log, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut out = Vec::new();
    for (topic, name) in [(topic::STATE, "state.csv"), (topic::COMMAND, "command.csv")] {
        let msgs: Vec<&Decoded> = log.topic(topic).collect();
        let Some(first) = msgs.first() else { continue };
        // Columns from the schema's fields; repeated fields widened to their longest length.
        let fields: Vec<_> = first.message.descriptor().fields().collect();
        let mut columns: Vec<(String, String, Option<usize>)> = Vec::new();
        for f in &fields {
            if f.is_list() {
                let len = msgs.iter().map(|m| m.f64s(f.name()).len()).max().unwrap_or(0);
                for i in 0..len {
                    columns.push((format!("{}[{i}]", f.name()), f.name().to_string(), Some(i)));
                }
            } else {
                columns.push((f.name().to_string(), f.name().to_string(), None));
            }
        }
        let path = dir.join(name);
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path)?);
        writeln!(w, "{}", columns.iter().map(|c| c.0.as_str()).collect::<Vec<_>>().join(","))?;
        for m in msgs {
            let cells: Vec<String> = columns
                .iter()
                .map(|(_, field, index)| match index {
                    Some(i) => m.f64s(field).get(*i).map(|v| v.to_string()).unwrap_or_default(),
                    None => m.f64(field).map(|v| v.to_string()).or_else(|| m.str(field)).unwrap_or_default(),
                })
                .collect();
            writeln!(w, "{}", cells.join(","))?;
        }
        w.flush()?;
        out.push(path);
    }
    Ok(out)
}

/// Loads a system font for plot labels, once; plots lose their text if none is found.
fn font() -> bool {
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

type Series = Vec<(String, Vec<(f64, f64)>)>;

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot draw the plot: {message}")]
pub struct PlotError {
    /// The file.
    pub path: String,
    /// What failed.
    pub message: String,
}

fn series(log: &Log, field: &str, keep: impl Fn(&Decoded) -> bool) -> Vec<(f64, f64)> {
    log.topic(topic::STATE).filter(|m| keep(m)).filter_map(|m| Some((m.f64(state::T)?, m.f64(field)?))).collect()
}

fn line_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    y_label: &str,
    data: &Series,
    bounds: Option<(f64, f64)>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let text = font();
    let points = data.iter().flat_map(|(_, s)| s.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in points.clone() {
        if x.is_finite() && y.is_finite() {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
    }
    if let Some((a, b)) = bounds {
        (y0, y1) = (y0.min(a), y1.max(b));
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.05).max(1e-9);
    let mut builder = ChartBuilder::on(area);
    builder.margin(10).x_label_area_size(if text { 30 } else { 5 }).y_label_area_size(if text { 60 } else { 5 });
    if text {
        builder.caption(title, ("sans-serif", 18));
    }
    let mut chart =
        builder.build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad)).map_err(|e| e.to_string())?;
    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(TRANSPARENT);
    if text {
        mesh.x_desc("t (s)").y_desc(y_label);
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw().map_err(|e| e.to_string())?;
    for (i, (name, s)) in data.iter().enumerate() {
        let c = Palette99::pick(i).to_rgba();
        let drawn = chart
            .draw_series(LineSeries::new(
                s.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()),
                c.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
        if text {
            drawn.label(name.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c));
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

fn errors(log: &Log) -> Series {
    vec![
        ("tip position error (m)".into(), series(log, POSITION_ERROR.log_name, |_| true)),
        ("point target error (m)".into(), series(log, POINT_ERROR.log_name, |_| true)),
    ]
}

fn clearance(log: &Log) -> Series {
    vec![
        (
            "clearance (m)".into(),
            series(log, MIN_CLEARANCE.log_name, |m| m.f64(NEAR_PAIRS.log_name).unwrap_or(0.0) > 0.0),
        ),
        ("penetration (m)".into(), series(log, state::PENETRATION, |_| true)),
    ]
}

/// Actuator values normalised to their travel (0 = min, 1 = max), from `/robot/limits`.
fn actuators(log: &Log) -> Series {
    let Some(travel) = log.topic(topic::LIMITS).next() else { return vec![] };
    let (min, max) = (travel.f64s(limits::MIN), travel.f64s(limits::MAX));
    (0..min.len())
        .map(|i| {
            let s = log
                .topic(topic::STATE)
                .filter_map(|m| {
                    let q = *m.f64s(state::ACTUATORS).get(i)?;
                    Some((m.f64(state::T)?, (q - min[i]) / (max[i] - min[i])))
                })
                .collect();
            (format!("actuator {i}"), s)
        })
        .collect()
}

fn latency<DB: DrawingBackend>(area: &DrawingArea<DB, plotters::coord::Shift>, log: &Log) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let text = font();
    let values: Vec<f64> = log.topic(topic::STATE).filter_map(|m| m.f64(TICK_TIME.log_name)).collect();
    let mut sorted = values.clone();
    let top = percentiles(&mut sorted)[2].max(1.0) * 1.2;
    let bins = 60usize;
    let width = top / bins as f64;
    let mut counts = vec![0u32; bins];
    for v in &values {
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

fn draw(
    path: &Path,
    size: (u32, u32),
    f: impl FnOnce(&DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<(), String>,
) -> Result<(), PlotError> {
    let err = |message: String| PlotError { path: path.display().to_string(), message };
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    f(&root).map_err(err)?;
    root.present().map_err(|e| err(e.to_string()))
}

/// Renders `tip_error.png`, `clearance.png`, `actuators.png` and `tick_latency.png` into `dir`.
pub fn plot(log: &Log, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|e| PlotError { path: dir.display().to_string(), message: e.to_string() })?;
    let size = (900, 500);
    let files = ["tip_error.png", "clearance.png", "actuators.png", "tick_latency.png"].map(|f| dir.join(f));
    draw(&files[0], size, |a| line_chart(a, "task errors", "m", &errors(log), None))?;
    draw(&files[1], size, |a| line_chart(a, "clearance and penetration", "m", &clearance(log), None))?;
    draw(&files[2], size, |a| {
        line_chart(a, "actuators against their travel", "fraction of travel", &actuators(log), Some((0.0, 1.0)))
    })?;
    draw(&files[3], size, |a| latency(a, log))?;
    Ok(files.to_vec())
}

/// One overview figure of a run: the four plots in a 2 × 2 grid.
pub fn overview(log: &Log, path: &Path) -> Result<(), PlotError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| PlotError { path: dir.display().to_string(), message: e.to_string() })?;
    }
    draw(path, (1000, 640), |root| {
        let areas = root.split_evenly((2, 2));
        line_chart(&areas[0], "task errors", "m", &errors(log), None)?;
        line_chart(&areas[1], "clearance and penetration", "m", &clearance(log), None)?;
        line_chart(
            &areas[2],
            "actuators against their travel",
            "fraction of travel",
            &actuators(log),
            Some((0.0, 1.0)),
        )?;
        latency(&areas[3], log)
    })
}
