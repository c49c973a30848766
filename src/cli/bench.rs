//! `wholearm bench`: tick-latency percentiles of the controller on the benchmark workloads, with the paper's
//! pipeline and (with the `reference-qp` feature) a dense active-set solver on the same QPs, all in one run; the
//! sensor workloads (`octarm/8+tracker`, `octarm/8+tracker+shape16`) with their full tick's median over the same
//! workload's without sensors (`sensor_tick_ratio`).

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;
use wholearm::bench::{self, HAS_ACTIVE_SET_REFERENCE, PaperPipeline, Run, workloads};
use wholearm::control::ControllerConfig;
use wholearm::stats::percentiles;

/// Arguments of `wholearm bench`.
#[derive(clap::Args)]
#[command(after_help = super::ROBOTS_HELP)]
pub struct BenchArgs {
    /// Ticks measured per workload (after 1000 warm-up ticks).
    #[arg(long, default_value_t = 100_000)]
    pub ticks: usize,
    /// Directory holding the shipped robot files (default: see below).
    #[arg(long, value_name = "DIR")]
    pub robots: Option<PathBuf>,
    /// Only the workloads whose name contains this (e.g. "octarm/", or "octarm/8" for it with and without sensors).
    #[arg(long)]
    pub only: Option<String>,
}

#[derive(Serialize)]
struct Latency {
    p50: f64,
    p99: f64,
    p999: f64,
    max: f64,
}

impl Latency {
    /// From samples in seconds, reported in µs.
    fn of(samples: &mut [f64]) -> Option<Latency> {
        let [p50, p99, p999, max] = percentiles(samples).map(|v| v * 1e6);
        p50.is_finite().then_some(Latency { p50, p99, p999, max })
    }
}

#[derive(Serialize)]
struct Row {
    workload: String,
    /// The sensors fed every tick ("" for none).
    sensors: String,
    sections: usize,
    actuators: usize,
    /// Rows of the solver the ticks used (mean).
    solver_rows_mean: f64,
    /// Occupied rows (shape-limit and collision rows that could bind), mean.
    used_rows_mean: f64,
    /// Binding collision rows, mean.
    active_collision_rows_mean: f64,
    iterations_mean: f64,
    fallbacks: usize,
    /// Status names of the fallback ticks, with counts.
    fallback_statuses: std::collections::BTreeMap<&'static str, usize>,
    full_tick_us: Latency,
    qp_stage_us: Latency,
    paper_pipeline_us: Option<Latency>,
    active_set_us: Option<Latency>,
    /// Median QP stage (Clarabel) over median active-set solve on the same problems.
    qp_over_active_set: Option<f64>,
    /// For a sensor workload: its median full tick over the median of the same workload without sensors, if that
    /// was measured in this run.
    sensor_tick_ratio: Option<f64>,
}

#[derive(Serialize)]
struct Report {
    command: String,
    ticks_per_workload: usize,
    control_period_s: f64,
    active_set_reference: bool,
    rows: Vec<Row>,
}

pub fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    let robots = super::robots_dir(args.robots.as_deref())?;
    let all = workloads(&robots).with_context(|| format!("loading the benchmark robots from {}", robots.display()))?;
    let mut rows = Vec::new();
    for w in all.iter().filter(|w| args.only.as_ref().is_none_or(|o| w.name.contains(o.as_str()))) {
        eprintln!("bench: {} ({} ticks)", w.name, args.ticks);
        let mut run = Run::new(w, ControllerConfig::default())?;
        for _ in 0..1000 {
            run.sense();
            run.tick();
        }
        let mut paper = PaperPipeline::new(&w.robot)?;
        let (mut full, mut qp, mut pinv, mut active) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut solver_rows, mut used, mut active_rows, mut iterations, mut fallbacks) = (0.0, 0.0, 0.0, 0.0, 0);
        let mut fallback_statuses = std::collections::BTreeMap::new();
        for _ in 0..args.ticks {
            // The readings are the plant's (untimed); the tick takes them in.
            run.sense();
            let (out, t) = bench::time(|| run.tick().clone());
            full.push(t);
            qp.push(out.diagnostics.solve_time);
            iterations += f64::from(out.diagnostics.iterations);
            active_rows += f64::from(out.diagnostics.active.collision);
            if matches!(out.status, wholearm::control::Status::Fallback(_)) {
                fallbacks += 1;
                *fallback_statuses.entry(out.status.name()).or_insert(0) += 1;
            }
            let problem = run.controller.last_problem();
            solver_rows += problem.solver_rows as f64;
            used += problem.rows as f64;
            if HAS_ACTIVE_SET_REFERENCE {
                let (t, ok) = bench::active_set_reference(&problem);
                if ok {
                    active.push(t);
                }
            }
            let target = run.current_target();
            let (r, t) = bench::time(|| paper.rates(&w.robot, &run.q, &target));
            if r.is_some() {
                pinv.push(t);
            }
        }
        let n = args.ticks as f64;
        let qp_lat = Latency::of(&mut qp).context("no ticks measured")?;
        let active_lat = Latency::of(&mut active);
        let full_lat = Latency::of(&mut full).context("no ticks measured")?;
        let base = w.name.strip_suffix(&w.sensors.suffix()).unwrap_or(&w.name);
        let sensor_tick_ratio = (w.sensors != bench::SensorLoad::None)
            .then(|| rows.iter().find(|r: &&Row| r.workload == base).map(|r| full_lat.p50 / r.full_tick_us.p50))
            .flatten();
        rows.push(Row {
            workload: w.name.clone(),
            sensors: w.sensors.suffix().trim_start_matches('+').to_string(),
            sections: w.robot.section_count(),
            actuators: w.robot.actuator_count(),
            solver_rows_mean: solver_rows / n,
            used_rows_mean: used / n,
            active_collision_rows_mean: active_rows / n,
            iterations_mean: iterations / n,
            fallbacks,
            fallback_statuses,
            full_tick_us: full_lat,
            sensor_tick_ratio,
            qp_over_active_set: active_lat.as_ref().map(|a| qp_lat.p50 / a.p50),
            qp_stage_us: qp_lat,
            paper_pipeline_us: Latency::of(&mut pinv),
            active_set_us: active_lat,
        });
    }
    let report = Report {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        ticks_per_workload: args.ticks,
        control_period_s: bench::DT,
        active_set_reference: HAS_ACTIVE_SET_REFERENCE,
        rows,
    };
    super::emit(&serde_json::to_string_pretty(&report)?)?;
    Ok(())
}
