//! `wholearm soak`: millions of random ticks (robots, starts, obstacles, commands, periods, faults and garbage
//! input), each output checked against the controller's guarantee. Exit code 3 if any tick broke it.

use std::path::PathBuf;

use anyhow::Context;
use wholearm::control::ControllerConfig;
use wholearm::soak::{SoakConfig, soak};

/// Arguments of `wholearm soak`.
#[derive(clap::Args)]
#[command(after_help = super::ROBOTS_HELP)]
pub struct SoakArgs {
    /// Ticks in total (whole episodes of 1000).
    #[arg(long, default_value_t = 1_000_000)]
    pub ticks: u64,
    /// Seed of the episodes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Directory of the robot files to draw from (default: see below).
    #[arg(long, value_name = "DIR")]
    pub robots: Option<PathBuf>,
    /// Also write the report as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs the soak, prints the report; Ok(false) if a guarantee was broken.
pub fn soak_command(args: &SoakArgs) -> anyhow::Result<bool> {
    if args.ticks == 0 || args.ticks > 10_000_000_000 {
        anyhow::bail!("--ticks {} must be between 1 and 1e10", args.ticks);
    }
    let dir = super::robots_dir(args.robots.as_deref())?;
    let robots = SoakConfig::robots_in(&dir).map_err(anyhow::Error::msg).context("--robots")?;
    let names: Vec<_> = robots.iter().map(|r| r.name.clone()).collect();
    let config =
        SoakConfig { ticks: args.ticks, seed: args.seed, robots, dt: 0.002, controller: ControllerConfig::default() };
    let r = soak(&config);
    let mut o = String::new();
    use std::fmt::Write;
    let _ = writeln!(
        o,
        "soak: {} ticks in {} episodes on {} ({} threads, {:.1} s)",
        r.ticks,
        r.episodes,
        names.join(", "),
        r.threads,
        r.wall_time
    );
    let _ = writeln!(o, "  limit violations          {}", r.limit_violations);
    let _ = writeln!(o, "  non-finite rates          {}", r.non_finite);
    let _ = writeln!(o, "  panics                    {}", r.panics);
    let statuses: Vec<String> = r.statuses.iter().map(|(k, v)| format!("{k} {v}")).collect();
    let _ = writeln!(o, "  statuses                  {}", statuses.join(", "));
    let faults: Vec<String> = r.faults.iter().map(|(k, v)| format!("{k} {v}")).collect();
    let _ = writeln!(o, "  faults reported (ticks)   {}", faults.join(", "));
    let _ = writeln!(
        o,
        "  episodes                  {} started outside travel, {} with the arm inside an obstacle at the first tick, {} with a non-finite command",
        r.episodes_outside_travel, r.episodes_overlapping, r.episodes_bad_command
    );
    let [p50, p99, p999, max] = r.latency_us;
    let _ = writeln!(
        o,
        "  tick latency              p50 {p50:.1} µs, p99 {p99:.1} µs, p99.9 {p999:.1} µs, max {max:.1} µs"
    );
    let _ = writeln!(o, "  over the 2 ms deadline    {} ticks", r.deadline_exceeded);
    let _ = write!(o, "  verdict                   {}", if r.clean() { "clean" } else { "GUARANTEE BROKEN" });
    super::emit(&o)?;
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&r)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(r.clean())
}
