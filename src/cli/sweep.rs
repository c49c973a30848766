//! `wholearm sweep` and `wholearm merge`: many scenarios on all cores, shards of a sweep for a cluster, and
//! the merge of shards' reports.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use wholearm::sweep::{self, Report};

use super::run::default_out;

/// Arguments of `wholearm sweep`.
#[derive(clap::Args)]
pub struct SweepArgs {
    /// Directory of scenario files (its subdirectories are not read).
    pub dir: PathBuf,
    /// Run only the K-th of N disjoint slices of the sweep ("K/N", 1 ≤ K ≤ N).
    #[arg(long)]
    pub shard: Option<String>,
    /// Report path without extension (default: results/sweep, or results/sweep-K-of-N for a shard).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Arguments of `wholearm merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Shard reports (`.json`) written by `wholearm sweep --shard`.
    #[arg(required = true)]
    pub reports: Vec<PathBuf>,
    /// Report path without extension (default: results/sweep).
    #[arg(long, default_value = "results/sweep")]
    pub out: PathBuf,
}

fn parse_shard(text: &str) -> anyhow::Result<(usize, usize)> {
    let (k, n) = text.split_once('/').with_context(|| format!("--shard {text:?}: expected K/N"))?;
    let (k, n): (usize, usize) = (
        k.trim().parse().with_context(|| format!("--shard {text:?}: K is not a number"))?,
        n.trim().parse().with_context(|| format!("--shard {text:?}: N is not a number"))?,
    );
    if n == 0 || k == 0 || k > n {
        bail!("--shard {text:?}: needs 1 ≤ K ≤ N");
    }
    Ok((k, n))
}

/// Writes the report as JSON and its rendered markdown `md` beside it.
fn write(report: &Report, out: &Path, md: &str) -> anyhow::Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let json = out.with_extension("json");
    std::fs::write(&json, serde_json::to_string_pretty(report)?)
        .with_context(|| format!("writing {}", json.display()))?;
    let md_path = out.with_extension("md");
    std::fs::write(&md_path, md).with_context(|| format!("writing {}", md_path.display()))?;
    super::emit(&format!("wrote {} and {}", md_path.display(), json.display()))
}

fn header(what: &str) -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!(
        "# Sweep\n\n{what}. Machine: {cores} cores (`std::thread::available_parallelism`); every run at its scenario's \
         control rate with the physics check, no solver time limit (runs are reproducible). Per-run summaries: \
         `results/runs/<scenario>/summary.json`."
    )
}

/// Runs the sweep until its end or `cancel`.
pub fn sweep(args: &SweepArgs, cancel: &wholearm::run::Cancel) -> anyhow::Result<bool> {
    let mut jobs = sweep::jobs(&args.dir)?;
    let shard = match &args.shard {
        Some(s) => {
            let (k, n) = parse_shard(s)?;
            jobs = sweep::shard(jobs, k, n);
            Some((k, n))
        }
        None => None,
    };
    if let Some(t) = args.threads {
        rayon::ThreadPoolBuilder::new().num_threads(t.max(1)).build_global().context("setting up the thread pool")?;
    }
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenarios {elapsed_precise}").expect("valid template"),
    );
    for job in &jobs {
        let dir = default_out(&job.scenario.name);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let log = |job: &sweep::Job| default_out(&job.scenario.name).join("log.mcap");
    let results = sweep::run_all(&jobs, log, cancel, || bar.inc(1));
    bar.finish_and_clear();
    for r in results.iter().flatten() {
        let dir = default_out(&r.scenario);
        std::fs::write(dir.join("summary.json"), serde_json::to_string_pretty(r)?)?;
        // One overview plot per scenario: beside its log, and for stand-alone scenarios also in results/plots/.
        let overview = dir.join("overview.png");
        wholearm::review::overview(&dir.join("log.mcap"), &overview)?;
        if !r.scenario.contains('#') {
            let plots = Path::new("results/plots");
            std::fs::create_dir_all(plots).with_context(|| format!("creating {}", plots.display()))?;
            let copy = plots.join(format!("{}.png", r.scenario));
            std::fs::copy(&overview, &copy).with_context(|| format!("writing {}", copy.display()))?;
        }
    }
    let (label, out) = match shard {
        Some((k, n)) => {
            (format!("{k}/{n}"), args.out.clone().unwrap_or_else(|| format!("results/sweep-{k}-of-{n}").into()))
        }
        None => ("1/1".to_string(), args.out.clone().unwrap_or_else(|| "results/sweep".into())),
    };
    let report = sweep::report(label.clone(), &jobs, &results);
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let md = sweep::markdown(&report, &header(&format!("`{command}` (shard {label})")));
    super::emit(md.trim_end())?;
    write(&report, &out, &md)?;
    Ok(report.unexpected == 0)
}

pub fn merge(args: &MergeArgs) -> anyhow::Result<bool> {
    let mut reports = Vec::new();
    for path in &args.reports {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let r: Report =
            serde_json::from_str(&text).with_context(|| format!("{}: not a sweep report", path.display()))?;
        reports.push(r);
    }
    let merged = sweep::merge(reports);
    let names: Vec<String> = args.reports.iter().map(|p| p.display().to_string()).collect();
    let md = sweep::markdown(&merged, &header(&format!("Merged from {}", names.join(", "))));
    super::emit(md.trim_end())?;
    write(&merged, &args.out, &md)?;
    Ok(merged.unexpected == 0)
}
