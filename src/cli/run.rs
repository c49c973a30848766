//! `wholearm run`: one scenario, checked in the physics scene, with a human summary on stdout and `summary.json`
//! in the output directory.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use wholearm::scenario;

use anyhow::Context;
use wholearm::log::{LiveSetup, LogStats, Recorder};
use wholearm::outcome::Summary;
use wholearm::run::{Cancel, log_setup, run, run_recorded};
use wholearm::scenario::Scenario;

/// Arguments of `wholearm run`.
#[derive(clap::Args)]
#[command(after_help = super::RUN_HELP)]
pub struct RunArgs {
    /// Scenario file (TOML), e.g. scenarios/grasp-cylinder.toml.
    #[arg(required_unless_present = "from")]
    pub scenario: Option<PathBuf>,
    /// For a family file ([family]): the instance to run, 0 ≤ K < family.count (required for a family; `sweep`
    /// runs them all).
    #[arg(long, value_name = "K")]
    pub instance: Option<usize>,
    /// Run again exactly what the log LOG recorded: its scenario and robot files' text and its family instance,
    /// from the log alone (no scenario or robot file is read).
    #[arg(long, value_name = "LOG", conflicts_with_all = ["scenario", "instance"])]
    pub from: Option<PathBuf>,
    /// Output directory (default: results/runs/<scenario name>, `#` as `_` for an instance; with --from, rerun/
    /// beside the log).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write log.mcap.
    #[arg(long)]
    pub no_log: bool,
    /// Serve the run live over the Foxglove WebSocket protocol at ADDR (default 127.0.0.1:8765; port 0: any free
    /// port, printed), with the log's channels: in Foxglove, Open connection → Foxglove WebSocket → ws://ADDR. Put
    /// it after the scenario (`run SCENARIO --live`), or give ADDR.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = wholearm::log::live::DEFAULT_ADDR)]
    pub live: Option<SocketAddr>,
    /// With --live: wait at most SECONDS for a viewer to subscribe before the run starts (an offline run may
    /// otherwise be over before anyone connects).
    #[arg(long, value_name = "SECONDS", requires = "live")]
    pub wait_viewer: Option<f64>,
    /// Pace the run to real time (one second of run a second of wall time), to watch it live as the robot would
    /// move.
    #[arg(long)]
    pub realtime: bool,
}

/// The human summary of a run.
pub fn summary_text(s: &Summary) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    macro_rules! line { ($($t:tt)*) => { let _ = writeln!(o, $($t)*); } }
    line!("{} ({} task, robot {}, {} plant): {}", s.scenario, s.task, s.robot, s.plant, s.verdict);
    for c in &s.criteria {
        line!(
            "  [{}] {:<34} {:>12.6} {} {:<12.6} ({})",
            if c.pass { "pass" } else { "FAIL" },
            c.name,
            c.value,
            c.comparison,
            c.limit,
            c.kind
        );
        if let Some(d) = &c.detail {
            line!("         {d}");
        }
    }
    if let Some(note) = s.plan_note {
        line!("  plan note                 {note}");
    }
    if let Some(p) = &s.plan_search {
        line!(
            "  planner                   {:.3} s before the arm moved, {} SQP iterations, largest constraint residual {:.1e}",
            p.time,
            p.iterations,
            p.violation
        );
    }
    let clearance = s.min_clearance.map_or("none within influence".to_string(), |c| format!("{:.4} m", c));
    line!("  smallest clearance        {clearance} (the controller's, on its model)");
    let truth = match (s.min_true_clearance, &s.min_true_clearance_of, s.min_true_clearance_at) {
        (Some(c), Some(o), Some(t)) => format!("{c:.4} m (to {o} at {t:.3} s)"),
        _ => "none within influence".to_string(),
    };
    line!("  true clearance            {truth} (the physics check's, on the true body)");
    if let (Some(f), Some(b), Some(p)) =
        (s.max_bounded_contact_force, s.contact_force_bound, s.max_predicted_contact_force)
    {
        line!("  bounded contact force     {f:.3} N real, bound {b} N, the model predicted at most {p:.3} N");
    }
    let pen = match &s.penetrated {
        Some(o) => format!("{:.5} m (into {o})", s.max_penetration),
        None => format!("{:.5} m", s.max_penetration),
    };
    line!("  deepest penetration       {pen}");
    line!("  contact forces            {}", contact_text(s));
    if let Some(e) = s.final_tip_error {
        line!("  final tip error           {e:.5} m");
    }
    if let Some(t) = &s.tracking_error {
        line!("  tracking error            median {:.5} m, p95 {:.5} m, max {:.5} m", t.median, t.p95, t.max);
    }
    if let Some(d) = s.max_depth {
        line!("  deepest tip depth         {d:.4} m");
    }
    if let (Some(r), Some(h)) = (s.object_rise, s.held_for) {
        line!("  object rise               {r:.4} m, held for {h:.2} s");
    }
    if let Some(p) = s.push {
        line!("  push during the wrap      {p:.4} m");
    }
    match (s.place_error, s.released) {
        (Some(e), Some(r)) => {
            line!("  place error               {e:.4} m, {}", if r { "released" } else { "still touched" });
        }
        (None, Some(_)) => {
            line!("  place error               not placed");
        }
        _ => {}
    }
    if s.injected.dropped_ticks + s.injected.late_ticks > 0 {
        line!(
            "  injected                  {} dropped ticks, {} late ticks",
            s.injected.dropped_ticks,
            s.injected.late_ticks
        );
    }
    if let Some(r) = &s.sensors {
        line!("  sensors                   {}", sensors_text(r));
    }
    if !s.faults.is_empty() {
        let faults: Vec<String> =
            s.faults.iter().map(|(n, f)| format!("{n} ({} ticks from {:.2} s)", f.ticks, f.first)).collect();
        line!("  faults reported           {}", faults.join(", "));
    }
    let phases: Vec<String> = s.phases.iter().map(|p| format!("{} {:.2}–{:.2} s", p.name, p.start, p.end)).collect();
    line!("  phases                    {}", phases.join(", "));
    for timeout in &s.timeouts {
        line!("  phase timed out           {timeout}");
    }
    line!(
        "  tick time                 p50 {:.1} µs, p99 {:.1} µs (physics step p50 {:.1} µs)",
        s.tick_us.p50,
        s.tick_us.p99,
        s.physics_us.p50
    );
    line!(
        "  wall time                 {:.2} s for {:.1} s simulated: {:.1}× real time",
        s.wall_time,
        s.sim_time,
        s.speedup
    );
    o
}

/// The sensors' record on one line: each sensor's readings and time out, the largest model offsets the controller
/// estimated, the ticks held on a silent sensor.
fn sensors_text(r: &wholearm::outcome::SensorsSummary) -> String {
    let tally = |name: &str, t: &Option<wholearm::outcome::SensorTally>| {
        t.map(|t| format!("{name} {} readings ({} lost, {:.2} s out)", t.readings, t.lost, t.out_time))
    };
    let sensors: Vec<String> = [tally("tracker", &r.tracker), tally("shape", &r.shape)].into_iter().flatten().collect();
    format!(
        "{}; model off by at most {:.4} m at the tip, {:.4} m along the backbone; held {} ticks on a silent sensor",
        sensors.join(", "),
        r.max_tip_offset,
        r.max_shape_offset,
        r.holding_ticks
    )
}

/// The summary's contact forces on one line: the obstacle pushed hardest, the squeeze, the hardest-pressed segment.
fn contact_text(s: &Summary) -> String {
    let obstacle = match (s.max_contact_force, &s.pushed_hardest, s.pushed_hardest_at) {
        (Some(f), Some(o), Some(t)) => format!("obstacles at most {f:.3} N (on {o} at {t:.3} s)"),
        _ => "no force on an obstacle".to_string(),
    };
    let segment = match s.hardest_segment {
        Some(k) => format!("an arm segment at most {:.3} N (segment {k})", s.max_segment_force),
        None => "no force on an arm segment".to_string(),
    };
    format!("{obstacle}; objects at most {:.3} N in total; {segment}", s.max_object_force)
}

/// Runs the scenario until its end or `cancel`.
pub fn run_command(args: &RunArgs, cancel: &Cancel) -> anyhow::Result<bool> {
    let (scenario, origin, default_out) = match (&args.from, &args.scenario) {
        (Some(log), _) => {
            let s = from_log(log)?;
            let dir = log.parent().unwrap_or(Path::new(".")).join("rerun");
            (s, log.display().to_string(), dir)
        }
        (None, Some(path)) => {
            let s = load(path, args.instance)?;
            let dir = wholearm::sweep::run_dir(Path::new("results/runs"), &s.name);
            (s, path.display().to_string(), dir)
        }
        (None, None) => anyhow::bail!("give a scenario file, or --from LOG"),
    };
    let out = args.out.clone().unwrap_or(default_out);
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let context = || format!("running {origin}");
    let (summary, log) = if args.no_log && args.live.is_none() && !args.realtime {
        (run(&scenario, cancel).with_context(context)?, None)
    } else {
        let (s, stats) = run_watched(&scenario, args, &out, cancel).with_context(context)?;
        (s, Some(stats))
    };
    if let Some((k, drawn)) = &scenario.instance {
        let values: Vec<String> = drawn.iter().map(|(field, v)| format!("{field} = {v:.6}")).collect();
        super::emit(&format!(
            "instance {k} of family {} ({}): {}",
            scenario.family_name.as_deref().unwrap_or("?"),
            scenario.path.display(),
            values.join(", ")
        ))?;
    }
    super::emit(summary_text(&summary).trim_end())?;
    if let Some(stats) = log.filter(|_| !args.no_log) {
        super::emit(&format!(
            "  log                       {} ({:.0} kB, {:.1} kB per second of run, {} records dropped)",
            out.join("log.mcap").display(),
            stats.bytes as f64 / 1e3,
            stats.bytes as f64 / 1e3 / summary.sim_time.max(1e-9),
            stats.dropped
        ))?;
    }
    let path = out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", path.display()))?;
    super::emit(&format!("  summary                   {}", path.display()))?;
    Ok(!summary.unexpected)
}

/// A run into its log file, its live view or both (as `args` says), paced to real time with `--realtime`.
fn run_watched(s: &Scenario, args: &RunArgs, out: &Path, cancel: &Cancel) -> anyhow::Result<(Summary, LogStats)> {
    let mut setup = log_setup(s, &out.join("log.mcap"));
    if args.no_log {
        setup.path = None;
    }
    setup.live = args.live.map(LiveSetup::at);
    let recorder = Recorder::start(setup)?;
    if let Some(addr) = recorder.live_addr() {
        super::emit(&format!(
            "live view at ws://{addr} (Foxglove: Open connection → Foxglove WebSocket; layout: \
             results/foxglove-layout.json)"
        ))?;
    }
    if let Some(wait) = args.wait_viewer {
        let wait = Duration::try_from_secs_f64(wait)
            .map_err(|_| anyhow::anyhow!("--wait-viewer {wait}: not a number of seconds ≥ 0"))?;
        // In steps, so that a stop signal ends the wait.
        let until = Instant::now() + wait;
        let mut seen = false;
        while !seen && !cancel.is_cancelled() {
            let left = until.saturating_duration_since(Instant::now());
            seen = recorder.wait_for_viewer(left.min(Duration::from_millis(100)));
            if left.is_zero() {
                break;
            }
        }
        super::emit(if seen { "  a viewer subscribed: running" } else { "  no viewer subscribed: running anyway" })?;
    }
    let pace = args.realtime.then(Instant::now);
    let summary = run_recorded(s, &recorder, cancel, |v| {
        if let Some(start) = pace {
            pace_to(start, v.t, cancel);
        }
    })?;
    let stats = recorder.finish(Some(&summary))?;
    Ok((summary, stats))
}

/// Sleeps until `t` s of wall time after `start` (in steps, so that a cancel is seen).
fn pace_to(start: Instant, t: f64, cancel: &Cancel) {
    let due = Duration::try_from_secs_f64(t).unwrap_or_default();
    while !cancel.is_cancelled() {
        let Some(left) = due.checked_sub(start.elapsed()) else { return };
        std::thread::sleep(left.min(Duration::from_millis(50)));
    }
}

/// The scenario a log recorded ([`wholearm::log::provenance`]), and a note on stdout of what recorded it, with a
/// warning when this binary is another version or commit (the rerun may then differ).
fn from_log(log: &Path) -> anyhow::Result<Scenario> {
    let p = wholearm::log::provenance::read(log)?;
    let scenario =
        scenario::from_provenance(&p).with_context(|| format!("{}: the scenario it recorded", log.display()))?;
    let (version, commit) = (wholearm::outcome::VERSION, wholearm::outcome::BUILD_COMMIT);
    super::emit(&format!(
        "rerun of {} ({}{}), recorded by wholearm {} at commit {}",
        log.display(),
        p.scenario_file,
        p.instance.map_or(String::new(), |k| format!(" instance {k}")),
        p.version,
        p.commit
    ))?;
    if p.version != version || p.commit != commit || commit.ends_with("-dirty") {
        eprintln!(
            "warning: this is wholearm {version} at commit {commit}, the log's was {} at {}: the rerun may differ",
            p.version, p.commit
        );
    }
    Ok(scenario)
}

/// The scenario `path` describes: the file itself, or instance `instance` of the family it declares. A family
/// without `--instance`, or `--instance` on a file that is no family, is an error that says what to do.
fn load(path: &Path, instance: Option<usize>) -> anyhow::Result<Scenario> {
    let base = Scenario::from_file(path)?;
    match (&base.family, instance) {
        (None, None) => Ok(base),
        (None, Some(k)) => {
            anyhow::bail!("--instance {k}: {} declares no [family]; run it without --instance", path.display())
        }
        (Some(f), None) => anyhow::bail!(
            "{} is a family of {} instances (family.count = {}): choose one with --instance K (0 ≤ K ≤ {}), or run \
             them all with `wholearm sweep {}`",
            path.display(),
            f.count,
            f.count,
            f.count - 1,
            path.display()
        ),
        (Some(f), Some(k)) if k >= f.count => anyhow::bail!(
            "--instance {k}: {} has instances 0 to {} (family.count = {})",
            path.display(),
            f.count - 1,
            f.count
        ),
        (Some(_), Some(k)) => Ok(scenario::instance(path, k)?),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The printed summary says what the contact forces were, what the sensors delivered (only for a run with
    /// sensors) and what a criterion's detail says.
    #[test]
    fn the_summary_prints_contact_forces_and_criterion_details() {
        let mut s = Scenario::from_file("scenarios/reach-pillar.toml").unwrap();
        s.duration = 0.01;
        let mut summary = run(&s, &Cancel::new()).unwrap();
        let quiet = summary_text(&summary);
        assert!(quiet.contains("no force on an obstacle") && quiet.contains("no force on an arm segment"), "{quiet}");
        assert!(!quiet.contains("sensors "), "{quiet}");
        summary.sensors = Some(wholearm::outcome::SensorsSummary {
            tracker: Some(wholearm::outcome::SensorTally { readings: 1300, lost: 100, out_time: 1.0 }),
            shape: None,
            max_tip_offset: 0.6474,
            max_shape_offset: 0.0,
            holding_ticks: 456,
        });
        summary.max_contact_force = Some(23.25);
        summary.pushed_hardest = Some("pillar".into());
        summary.pushed_hardest_at = Some(1.5);
        summary.max_object_force = 4.5;
        (summary.max_segment_force, summary.hardest_segment) = (11.0, Some(7));
        summary.criteria.push(
            wholearm::outcome::Criterion::at_most("max_contact_force", "safety", 23.25, 20.0)
                .with_detail("obstacle 'pillar' pushed beyond the limit: 23.250 N at t = 1.500 s"),
        );
        let text = summary_text(&summary);
        for expected in [
            "obstacles at most 23.250 N (on pillar at 1.500 s)",
            "objects at most 4.500 N in total",
            "an arm segment at most 11.000 N (segment 7)",
            "[FAIL] max_contact_force",
            "obstacle 'pillar' pushed beyond the limit: 23.250 N at t = 1.500 s",
            "sensors                   tracker 1300 readings (100 lost, 1.00 s out); model off by at most 0.6474 m \
             at the tip, 0.0000 m along the backbone; held 456 ticks on a silent sensor",
        ] {
            assert!(text.contains(expected), "{expected}:\n{text}");
        }
    }
}
