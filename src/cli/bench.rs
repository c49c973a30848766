//! `wholearm bench`: tick-latency percentiles of the controller on the benchmark workloads, with the paper's
//! pipeline and (with the `reference-qp` feature) a dense active-set solver on the same QPs, all in one run; the
//! sensor workloads (`octarm/8+tracker`, `octarm/8+tracker+shape16`) with their full tick's median over the same
//! workload's without sensors (`sensor_tick_ratio`).

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;
use wholearm::bench::{self, HAS_ACTIVE_SET_REFERENCE, PaperPipeline, Run, clutter_workloads, workloads};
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
    /// Shape obstacles and cloud points the controller is given.
    obstacles: usize,
    cloud_points: usize,
    /// Capsule–obstacle pairs within the influence distance, mean.
    near_pairs_mean: f64,
    /// For a clutter workload: the workload with only its near obstacles, and this one's tick p50 and p99 over
    /// that one's (measured in this run).
    baseline: Option<String>,
    tick_p50_over_baseline: Option<f64>,
    tick_p99_over_baseline: Option<f64>,
}

/// What preparing obstacles costs off the tick: building a set (validation and broad phase), moving one obstacle
/// (refit), preparing a cloud frame, swapping it in.
#[derive(Serialize)]
struct Prepare {
    what: String,
    count: usize,
    /// Repetitions timed.
    samples: usize,
    median_us: f64,
    max_us: f64,
}

#[derive(Serialize)]
struct Report {
    command: String,
    ticks_per_workload: usize,
    control_period_s: f64,
    active_set_reference: bool,
    rows: Vec<Row>,
    prepare: Vec<Prepare>,
    before_after: Vec<BeforeAfter>,
}

/// One far-clutter workload ticked through the broad phase and through [`bench::EveryEntry`] (every obstacle
/// tested: how the set was read before it), alternating tick by tick in one process.
#[derive(Serialize)]
struct BeforeAfter {
    workload: String,
    ticks: usize,
    broad_phase_us: Latency,
    every_entry_us: Latency,
    /// Every-entry p50 over broad-phase p50.
    speedup_p50: f64,
}

/// [`BeforeAfter`] of `octarm/walls+far10000` and `+far100000`: 300 ticks each way after 100 warm-up ticks.
fn before_after(robots: &std::path::Path) -> anyhow::Result<Vec<BeforeAfter>> {
    let mut out = Vec::new();
    for n in [10_000usize, 100_000] {
        let name = format!("octarm/walls+far{n}");
        let w = clutter_workloads(robots, &|w: &str| w == name).map_err(anyhow::Error::msg)?;
        let w = w.first().context("the far-clutter workload")?;
        let (mut tree, mut every) =
            (Run::new(w, ControllerConfig::default())?, Run::new(w, ControllerConfig::default())?);
        let (mut t_tree, mut t_every) = (Vec::new(), Vec::new());
        for k in 0..400 {
            let (_, a) = bench::time(|| tree.tick().rates.len());
            let (_, b) = bench::time(|| every.tick_via(|s| Box::new(bench::EveryEntry(s))).rates.len());
            if k >= 100 {
                t_tree.push(a);
                t_every.push(b);
            }
            anyhow::ensure!(tree.q == every.q, "{name} tick {k}: the two ways commanded different rates");
        }
        let (a, b) = (Latency::of(&mut t_tree).context("ticks")?, Latency::of(&mut t_every).context("ticks")?);
        out.push(BeforeAfter {
            workload: name,
            ticks: 300,
            speedup_p50: b.p50 / a.p50,
            broad_phase_us: a,
            every_entry_us: b,
        });
    }
    Ok(out)
}

/// Median and largest of `samples` timings of `f`, µs.
fn timed(what: &str, count: usize, samples: usize, mut f: impl FnMut()) -> Prepare {
    let mut t: Vec<f64> = (0..samples).map(|_| bench::time(&mut f).1).collect();
    let [p50, _, _, max] = percentiles(&mut t).map(|v| v * 1e6);
    Prepare { what: what.into(), count, samples, median_us: p50, max_us: max }
}

/// The costs off the tick, each on the same kind of data as the clutter workloads.
fn prepare_costs() -> anyhow::Result<Vec<Prepare>> {
    use wholearm::world::obstacle::at;
    use wholearm::world::{CloudSettings, Obstacle, ObstacleId, ObstacleSet, ObstacleShape, PointCloud};
    let mut out = Vec::new();
    let mut rng = wholearm::rng::SplitMix64::new(31, 0);
    let mut point = || nalgebra::Vector3::new(rng.between(-5.0, 5.0), rng.between(-5.0, 5.0), rng.between(0.0, 5.0));
    for n in bench::FAR_COUNTS {
        let balls: Vec<Obstacle> = (0..n)
            .map(|i| {
                let p = point();
                Obstacle {
                    name: format!("b{i}"),
                    shape: ObstacleShape::Sphere { radius: 0.02 },
                    pose: at(p.x, p.y, p.z),
                }
            })
            .collect();
        let samples = if n >= 100_000 { 3 } else { 20 };
        let mut set = ObstacleSet::new();
        out.push(timed("obstacle set: build (validate, broad phase)", n, samples, || {
            set = ObstacleSet::from_obstacles(balls.iter().cloned()).expect("valid balls");
        }));
        let moves: Vec<_> = (0..10_000).map(|_| point()).collect();
        let mut k = 0;
        out.push(timed("obstacle set: move one obstacle (refit)", n, 10_000, || {
            let p = moves[k % moves.len()];
            let _ = set.set_pose(ObstacleId(k * 7919 % n), at(p.x, p.y, p.z));
            k += 1;
        }));
        out.push(timed("obstacle set: rebuild the broad phase in place", n, samples, || set.reindex()));
    }
    for n in [10_000usize, 100_000, 1_000_000] {
        let xyz: Vec<f64> = (0..n).flat_map(|_| point().as_slice().to_vec()).collect();
        let settings = CloudSettings::default();
        let mut frame = PointCloud::with_capacity("frame", n, settings)?;
        let mut held = PointCloud::with_capacity("held", n, settings)?;
        held.set_xyz(&xyz)?;
        let mut set = ObstacleSet::new();
        let id = set.add_cloud(held)?;
        let samples = if n >= 1_000_000 { 10 } else { 50 };
        out.push(timed("cloud: prepare a frame (set_xyz)", n, samples, || frame.set_xyz(&xyz).expect("fits")));
        out.push(timed("cloud: swap a frame in", n, 10_000, || set.swap_cloud(id, &mut frame).expect("exists")));
    }
    Ok(out)
}

pub fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    let robots = super::robots_dir(args.robots.as_deref())?;
    let wanted = |name: &str| args.only.as_ref().is_none_or(|o| name.contains(o.as_str()));
    let mut all =
        workloads(&robots).with_context(|| format!("loading the benchmark robots from {}", robots.display()))?;
    all.extend(clutter_workloads(&robots, &wanted).map_err(anyhow::Error::msg)?);
    let mut rows = Vec::new();
    for w in all.iter().filter(|w| wanted(&w.name)) {
        eprintln!("bench: {} ({} ticks)", w.name, args.ticks);
        let mut run = Run::new(w, ControllerConfig::default())?;
        for _ in 0..1000 {
            run.sense();
            run.tick();
        }
        let mut paper = PaperPipeline::new(&w.robot)?;
        let (mut full, mut qp, mut pinv, mut active) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut solver_rows, mut used, mut active_rows, mut iterations, mut fallbacks) = (0.0, 0.0, 0.0, 0.0, 0);
        let mut near = 0.0;
        let mut fallback_statuses = std::collections::BTreeMap::new();
        for _ in 0..args.ticks {
            // The readings are the plant's (untimed); the tick takes them in.
            run.sense();
            let (out, t) = bench::time(|| run.tick().clone());
            full.push(t);
            qp.push(out.diagnostics.solve_time);
            iterations += f64::from(out.diagnostics.iterations);
            active_rows += f64::from(out.diagnostics.active.collision);
            near += out.diagnostics.near_pairs as f64;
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
        let baseline = w.baseline.as_ref().and_then(|b| rows.iter().find(|r: &&Row| &r.workload == b));
        let over_baseline = baseline.map(|b| (full_lat.p50 / b.full_tick_us.p50, full_lat.p99 / b.full_tick_us.p99));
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
            obstacles: w.obstacles.len(),
            cloud_points: w.obstacles.clouds().iter().map(|c| c.len()).sum(),
            near_pairs_mean: near / n,
            baseline: w.baseline.clone(),
            tick_p50_over_baseline: over_baseline.map(|r| r.0),
            tick_p99_over_baseline: over_baseline.map(|r| r.1),
        });
    }
    let prepare = if wanted("prepare") {
        eprintln!("bench: prepare (sets, refits, cloud frames, swaps)");
        prepare_costs()?
    } else {
        Vec::new()
    };
    let before_after = if wanted("before-after") {
        eprintln!("bench: before-after (the broad phase against testing every obstacle)");
        before_after(&robots)?
    } else {
        Vec::new()
    };
    let report = Report {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        ticks_per_workload: args.ticks,
        control_period_s: bench::DT,
        active_set_reference: HAS_ACTIVE_SET_REFERENCE,
        rows,
        prepare,
        before_after,
    };
    super::emit(&serde_json::to_string_pretty(&report)?)?;
    Ok(())
}
