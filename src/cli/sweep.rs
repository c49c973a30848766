//! `wholearm sweep` and `wholearm merge`: many scenarios on all cores, shards of a sweep for a cluster, and
//! the merge of shards' reports.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use wholearm::render;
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
    /// Which runs keep their MCAP log: none (fastest; a log is about a third of a run's CPU and ~3 MB), failed
    /// (every run writes one, kept if the run did not pass), or all.
    #[arg(long, value_enum, default_value = "all")]
    pub logs: LogsArg,
    /// Overview plot of each run with a log (runs/.../overview.png; read back from its log, so about as long as
    /// the log took to write) and the contact sheet of every run's final state (plots/contact-sheet.png): all, or
    /// none.
    #[arg(long, value_enum, default_value = "all")]
    pub overviews: Overviews,
}

/// `--logs`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum LogsArg {
    /// No run writes a log.
    None,
    /// Logs of runs that did not pass.
    Failed,
    /// Every run's log.
    All,
}

/// `--overviews`.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Overviews {
    /// None.
    None,
    /// One per run with a log.
    All,
}

/// Arguments of `wholearm compare`.
#[derive(clap::Args)]
#[command(after_help = super::COMPARE_HELP)]
pub struct CompareArgs {
    /// The first sweep report (.json), e.g. of the older version.
    pub a: PathBuf,
    /// The second.
    pub b: PathBuf,
    /// Also write the comparison as PATH.md and PATH.json.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Exit 3 unless every run of both reports has the same verdict and the same measurements (timings aside):
    /// for checking that a sharded or a rerun sweep reproduces another.
    #[arg(long)]
    pub same: bool,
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
    let (json, md_path) = write_pair(report, out, md)?;
    let csv = out.with_extension("csv");
    std::fs::write(&csv, sweep::index_csv(report)).with_context(|| format!("writing {}", csv.display()))?;
    super::emit(&format!("wrote {}, {} and the index {}", md_path.display(), json.display(), csv.display()))
}

/// Writes `value` as `out.json` and the Markdown `md` as `out.md` (creating `out`'s directory); returns the two
/// paths.
fn write_pair(value: &impl serde::Serialize, out: &Path, md: &str) -> anyhow::Result<(PathBuf, PathBuf)> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let json = out.with_extension("json");
    std::fs::write(&json, serde_json::to_string_pretty(value)?)
        .with_context(|| format!("writing {}", json.display()))?;
    let md_path = out.with_extension("md");
    std::fs::write(&md_path, md).with_context(|| format!("writing {}", md_path.display()))?;
    Ok((json, md_path))
}

fn header(what: &str) -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!(
        "# Sweep\n\n{what}. Machine: {cores} cores (`std::thread::available_parallelism`); every run at its scenario's \
         control rate with the physics check, no solver time limit (runs are reproducible). Per-run summaries: \
         `runs/<scenario>/summary.json` beside this report."
    )
}

/// Progress lines on stderr when it is not a terminal (a cluster job's output file, where the bar does not show):
/// after every twentieth of the runs, one line with the count, the runs that did not pass and the time so far.
struct Progress {
    total: usize,
    every: usize,
    done: std::sync::atomic::AtomicUsize,
    not_passed: std::sync::atomic::AtomicUsize,
    start: std::time::Instant,
    quiet: bool,
}

impl Progress {
    fn new(total: usize) -> Progress {
        use std::io::IsTerminal;
        let quiet = std::io::stderr().is_terminal();
        Progress {
            total,
            every: total.div_ceil(20).max(1),
            done: 0.into(),
            not_passed: 0.into(),
            start: std::time::Instant::now(),
            quiet,
        }
    }

    /// One run ended (`passed`: every criterion held).
    fn one(&self, passed: bool) {
        use std::sync::atomic::Ordering::Relaxed;
        let failed = if passed { self.not_passed.load(Relaxed) } else { self.not_passed.fetch_add(1, Relaxed) + 1 };
        let done = self.done.fetch_add(1, Relaxed) + 1;
        if !self.quiet && (done.is_multiple_of(self.every) || done == self.total) {
            eprintln!(
                "sweep: {done}/{} runs done, {failed} not passed, {:.0} s",
                self.total,
                self.start.elapsed().as_secs_f64()
            );
        }
    }
}

/// Runs the sweep until its end or `cancel`. On `cancel` (a signal) the running runs end at their next tick with
/// their logs finished and their summaries written ("interrupted"), the jobs not started are listed in the report,
/// and the plots are skipped so that the process ends quickly.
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
    if let Some(t) = args.threads {
        rayon::ThreadPoolBuilder::new().num_threads(t.max(1)).build_global().context("setting up the thread pool")?;
    }
    let bar = ProgressBar::new(plan.jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenarios {elapsed_precise}").expect("valid template"),
    );
    for job in &plan.jobs {
        let dir = root.join(job.dir());
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let logs = match args.logs {
        LogsArg::None => sweep::Logs::None,
        LogsArg::Failed => sweep::Logs::Failed,
        LogsArg::All => sweep::Logs::All,
    };
    // Each summary is written as soon as its run ends, so that a sweep killed later still has it.
    let write_errors = std::sync::Mutex::new(Vec::new());
    let progress = Progress::new(plan.jobs.len());
    let done = |job: &sweep::Job, r: &Result<wholearm::outcome::Summary, sweep::SweepError>| {
        progress.one(r.as_ref().is_ok_and(|s| s.outcome == "pass"));
        if let Ok(s) = r {
            let path = root.join(job.dir()).join("summary.json");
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
    let lines = sweep::run_all(&plan.jobs, &root, logs, cancel, done);
    bar.finish_and_clear();
    if let Some(e) = write_errors.into_inner().unwrap_or_else(|p| p.into_inner()).into_iter().next() {
        return Err(e);
    }
    let label = format!("{k}/{n}");
    let report = sweep::report(&plan, lines);
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let md = sweep::markdown(&report, &header(&format!("`{command}` (shard {label})")));
    super::emit(md.trim_end())?;
    write(&report, &out, &md)?;
    if cancel.is_cancelled() {
        return Ok(false);
    }
    let plots = root.join("plots");
    family_plots(&report, &plots, cancel)?;
    if args.overviews == Overviews::All {
        overviews(&report, &root, &plots, cancel)?;
    }
    Ok(report.unexpected == 0)
}

/// Bins per drawn field in a family's rate plots: about five runs a bin, between 2 and 10 bins (a pair's grid
/// uses the square root of that many runs a side, at most 6).
fn bins_for(runs: usize) -> (usize, usize) {
    let single = (runs / 5).clamp(2, 10);
    let pair = ((runs as f64 / 5.0).sqrt().floor() as usize).clamp(2, 6);
    (single, pair)
}

/// Per family with drawn fields: its success rate against each field (`plots/<family>/rate-<field>.png`) and
/// against each pair of fields (`plots/<family>/rate-<a>-<b>.png`), so the boundary of what the arm can do shows.
fn family_plots(report: &sweep::Report, plots: &Path, cancel: &wholearm::run::Cancel) -> anyhow::Result<()> {
    // "task.position[0]" → "task-position-0".
    let file = |f: &str| {
        let dashed = f.replace(|c: char| !c.is_ascii_alphanumeric() && c != '_', "-");
        dashed.split('-').filter(|p| !p.is_empty()).collect::<Vec<_>>().join("-")
    };
    for fam in &report.families {
        let fields = sweep::drawn_fields(report, &fam.family);
        if fields.is_empty() || cancel.is_cancelled() {
            continue;
        }
        let dir = plots.join(sweep::run_dir(Path::new(""), &fam.family));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let (single, pair) = bins_for(fam.runs);
        for field in &fields {
            let bins = sweep::rate_by_field(report, &fam.family, field, single);
            let title = format!("{}: success against {field}", fam.family);
            wholearm::review::rate_plot(&dir.join(format!("rate-{}.png", file(field))), &title, field, &bins)?;
        }
        for (i, a) in fields.iter().enumerate() {
            for b in &fields[i + 1..] {
                let Some(grid) = sweep::rate_by_pair(report, &fam.family, (a, b), pair) else { continue };
                let path = dir.join(format!("rate-{}-{}.png", file(a), file(b)));
                let title = format!("{}: success over {a} × {b}", fam.family);
                wholearm::review::rate_grid_plot(&path, &title, (a, grid.a), (b, grid.b), &grid.cells)?;
            }
        }
    }
    Ok(())
}

/// One overview plot per run with a log, beside it, and the contact sheet of every run's final state
/// (`plots/contact-sheet.png`; a sweep of more than [`render::SHEET_TILES`] runs pages it, `contact-sheet-2.png`
/// and on); each log is read once, the runs of a page in parallel, so a sheet's pictures are all that is held.
fn overviews(report: &sweep::Report, root: &Path, plots: &Path, cancel: &wholearm::run::Cancel) -> anyhow::Result<()> {
    use rayon::prelude::*;
    std::fs::create_dir_all(plots).with_context(|| format!("creating {}", plots.display()))?;
    for (page, runs) in report.runs.chunks(render::SHEET_TILES).enumerate() {
        let tiles = runs.par_iter().map(|l| run_tile(l, root, plots, cancel)).collect::<anyhow::Result<Vec<_>>>()?;
        if cancel.is_cancelled() {
            return Ok(());
        }
        let name = if page == 0 { "contact-sheet.png".to_string() } else { format!("contact-sheet-{}.png", page + 1) };
        render::contact_sheet(&plots.join(name), &tiles)?;
    }
    Ok(())
}

/// A run's tile of the contact sheet; for a run with a log, its overview plot beside the log (for stand-alone
/// scenarios also in plots/), from the same pass over the log as the tile's picture.
fn run_tile(
    l: &sweep::RunLine,
    root: &Path,
    plots: &Path,
    cancel: &wholearm::run::Cancel,
) -> anyhow::Result<render::SheetTile> {
    let mut picture = None;
    if l.log && !l.dir.is_empty() && !cancel.is_cancelled() {
        let dir = root.join(&l.dir);
        let overview = dir.join("overview.png");
        picture = Some(render::overview_and_tile(&dir.join("log.mcap"), &overview)?);
        if l.family.is_none() {
            let copy = plots.join(format!("{}.png", l.scenario));
            std::fs::copy(&overview, &copy).with_context(|| format!("writing {}", copy.display()))?;
        }
    }
    let colour = render::Verdict::of(&l.verdict, l.unexpected);
    Ok(render::SheetTile { name: l.scenario.clone(), verdict: l.verdict.clone(), colour, picture })
}

/// Most bytes of one report `merge` reads: a sweep's report is some hundreds of bytes a run, so this holds
/// hundreds of thousands of runs and refuses an endless file.
const MAX_REPORT_BYTES: u64 = 256 * 1024 * 1024;

/// Reads a sweep report (.json), within [`MAX_REPORT_BYTES`].
fn read_report(path: &Path) -> anyhow::Result<Report> {
    let text = wholearm::file::read_limited(path, MAX_REPORT_BYTES)?;
    serde_json::from_str(&text).with_context(|| {
        format!("{}: not a sweep report of this version of wholearm (run the sweep again)", path.display())
    })
}

pub fn merge(args: &MergeArgs) -> anyhow::Result<bool> {
    let mut reports = Vec::new();
    for path in &args.reports {
        reports.push((path.display().to_string(), read_report(path)?));
    }
    let merged = sweep::merge(reports)?;
    let names: Vec<String> = args.reports.iter().map(|p| p.display().to_string()).collect();
    let md = sweep::markdown(&merged, &header(&format!("Merged from {}", names.join(", "))));
    super::emit(md.trim_end())?;
    write(&merged, &args.out, &md)?;
    Ok(merged.unexpected == 0)
}

/// Compares two sweep reports side by side; with `--same`, whether every run agrees (false: exit 3).
pub fn compare(args: &CompareArgs) -> anyhow::Result<bool> {
    let (a, b) = (read_report(&args.a)?, read_report(&args.b)?);
    let c = sweep::compare(&a, &b);
    let names = (args.a.display().to_string(), args.b.display().to_string());
    let md = sweep::comparison_markdown(&c, (&names.0, &names.1));
    super::emit(md.trim_end())?;
    if let Some(out) = &args.out {
        write_pair(&c, out, &md)?;
    }
    Ok(!args.same || c.same())
}
