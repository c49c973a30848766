//! `wholearm sweep` and `wholearm merge`: many scenarios on all cores, shards of a sweep for a cluster, and
//! the merge of shards' reports.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use wholearm::sweep::{self, Report};

/// Arguments of `wholearm sweep`.
#[derive(clap::Args)]
#[command(after_help = super::SWEEP_HELP)]
pub struct SweepArgs {
    /// Scenario files, or directories of them (a directory's *.toml files, not its subdirectories); files in the
    /// order given, a directory's sorted by name.
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Run only the K-th of N disjoint slices of the sweep ("K/N", 1 ≤ K ≤ N).
    #[arg(long)]
    pub shard: Option<String>,
    /// Report path without extension (default: results/sweep, or results/sweep-K-of-N for a shard). Everything
    /// else the sweep writes goes beside it: each run in runs/<scenario>/ and the overview plots in plots/ of the
    /// report's directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Arguments of `wholearm merge`.
#[derive(clap::Args)]
#[command(after_help = super::MERGE_HELP)]
pub struct MergeArgs {
    /// Shard reports (`.json`) written by `wholearm sweep --shard K/N`: all N shards of one sweep, each once.
    #[arg(required = true)]
    pub reports: Vec<PathBuf>,
    /// Report path without extension.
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
         `runs/<scenario>/summary.json` beside this report."
    )
}

/// Runs the sweep until its end or `cancel`. On `cancel` (a signal) the running runs end at their next tick with
/// their logs finished and their summaries written ("interrupted"), the jobs not started are listed in the report,
/// and the overview plots are skipped so that the process ends quickly.
pub fn sweep(args: &SweepArgs, cancel: &wholearm::run::Cancel) -> anyhow::Result<bool> {
    let mut plan = sweep::Sweep::of(&args.paths)?;
    if let Some(s) = &args.shard {
        let (k, n) = parse_shard(s)?;
        plan = plan.shard(k, n);
    }
    let (k, n) = plan.slice;
    let out = match (&args.out, args.shard.is_some()) {
        (Some(o), _) => o.clone(),
        (None, true) => format!("results/sweep-{k}-of-{n}").into(),
        (None, false) => "results/sweep".into(),
    };
    let root = out.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
    let runs = root.join("runs");
    if let Some(t) = args.threads {
        rayon::ThreadPoolBuilder::new().num_threads(t.max(1)).build_global().context("setting up the thread pool")?;
    }
    let bar = ProgressBar::new(plan.jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenarios {elapsed_precise}").expect("valid template"),
    );
    for job in &plan.jobs {
        let dir = sweep::run_dir(&runs, &job.scenario.name);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let log = |job: &sweep::Job| sweep::run_dir(&runs, &job.scenario.name).join("log.mcap");
    // Each summary is written as soon as its run ends, so that a sweep killed later still has it.
    let write_errors = std::sync::Mutex::new(Vec::new());
    let done = |job: &sweep::Job, r: &Result<wholearm::outcome::Summary, wholearm::run::RunError>| {
        if let Ok(s) = r {
            let path = sweep::run_dir(&runs, &job.scenario.name).join("summary.json");
            let written = serde_json::to_string_pretty(s)
                .map_err(anyhow::Error::from)
                .and_then(|text| Ok(std::fs::write(&path, text)?))
                .with_context(|| format!("writing {}", path.display()));
            if let Err(e) = written {
                write_errors.lock().unwrap_or_else(|p| p.into_inner()).push(e);
            }
        }
        bar.inc(1);
    };
    let results = sweep::run_all(&plan.jobs, log, cancel, done);
    bar.finish_and_clear();
    if let Some(e) = write_errors.into_inner().unwrap_or_else(|p| p.into_inner()).into_iter().next() {
        return Err(e);
    }
    let label = format!("{k}/{n}");
    let report = sweep::report(&plan, &results);
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let md = sweep::markdown(&report, &header(&format!("`{command}` (shard {label})")));
    super::emit(md.trim_end())?;
    write(&report, &out, &md)?;
    if cancel.is_cancelled() {
        return Ok(false);
    }
    // One overview plot per scenario: beside its log, and for stand-alone scenarios also in plots/.
    let plots = root.join("plots");
    for (job, r) in plan.jobs.iter().zip(&results) {
        if cancel.is_cancelled() {
            break;
        }
        if !matches!(r, Some(Ok(_))) {
            continue;
        }
        let dir = sweep::run_dir(&runs, &job.scenario.name);
        let overview = dir.join("overview.png");
        wholearm::review::overview(&dir.join("log.mcap"), &overview)?;
        if job.scenario.family_name.is_none() {
            std::fs::create_dir_all(&plots).with_context(|| format!("creating {}", plots.display()))?;
            let copy = plots.join(format!("{}.png", job.scenario.name));
            std::fs::copy(&overview, &copy).with_context(|| format!("writing {}", copy.display()))?;
        }
    }
    Ok(report.unexpected == 0)
}

/// Most bytes of one report `merge` reads: a sweep's report is some hundreds of bytes a run, so this holds
/// hundreds of thousands of runs and refuses an endless file.
const MAX_REPORT_BYTES: u64 = 256 * 1024 * 1024;

pub fn merge(args: &MergeArgs) -> anyhow::Result<bool> {
    let mut reports = Vec::new();
    for path in &args.reports {
        let text = wholearm::file::read_limited(path, MAX_REPORT_BYTES)?;
        let r: Report = serde_json::from_str(&text).with_context(|| {
            format!("{}: not a sweep report of this version of wholearm (run the sweep again)", path.display())
        })?;
        reports.push((path.display().to_string(), r));
    }
    let merged = sweep::merge(reports)?;
    let names: Vec<String> = args.reports.iter().map(|p| p.display().to_string()).collect();
    let md = sweep::markdown(&merged, &header(&format!("Merged from {}", names.join(", "))));
    super::emit(md.trim_end())?;
    write(&merged, &args.out, &md)?;
    Ok(merged.unexpected == 0)
}
