//! Sweeps: every scenario of the files and directories given (families expanded into their instances) run in
//! parallel, a slice of them for one shard of a cluster job, and the merge of shards' reports into one.
//!
//! A sweep is planned before anything runs ([`Sweep::of`]): every job gets its index in the whole sweep, and two
//! jobs that would write the same run directory ([`run_dir`]) are refused with both files named. A report records
//! what a merge needs to check it was given exactly the shards of one sweep: its shard K/N, every scenario file of
//! the whole sweep with its content hash and instance count, the total job count, and each run's job index.
//! [`merge`] refuses missing, duplicated, mismatched and interrupted shards. A sweep stopped by a signal reports
//! the runs it interrupted and lists the jobs that never started.
//!
//! Scale: a job holds its family's file and its index, not its scenario, which is drawn when it runs (the plan
//! draws and checks every instance once, then drops it), and a finished run keeps only its report line, so a
//! sweep of 10 000 runs holds 10 000 lines and no scenario or summary beyond those running. A family instance's
//! run goes under `runs/<family>/<bucket>/<k>/` (buckets of [`BUCKET`] instances), so no directory holds more
//! than a hundred runs, and [`index_csv`] lists every run with its directory, verdict, failed criteria and drawn
//! values. [`Logs`] chooses which runs keep their logs.
//!
//! Statistics: each family's success rate comes with its Wilson 95 % interval and its failures grouped by the
//! criterion that failed; [`rate_by_field`] and [`rate_by_pair`] bin the success rate over each drawn field and
//! each pair of them (what the sweep's plots show). [`compare`] sets two reports side by side.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use wholearm_core::file::FileError;
use wholearm_core::stats::{RateBin, Z95, wilson};
use wholearm_outcome::Summary;

use std::sync::Arc;

use crate::run::{Cancel, RunError, run, run_logged};
use crate::scenario::{FamilyFile, Scenario};

/// Why a sweep cannot be planned or its reports cannot be merged.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// A scenario file is not valid.
    #[error(transparent)]
    File(#[from] FileError),
    /// A path given to the sweep is neither a scenario file nor a directory.
    #[error("{path}: not a scenario file (.toml) or a directory of them")]
    NotInput {
        /// The path given.
        path: String,
    },
    /// The paths given hold no scenario file.
    #[error("{paths}: no scenario file (*.toml) to sweep")]
    Empty {
        /// The paths given.
        paths: String,
    },
    /// Two jobs would write the same run directory.
    #[error(
        "{first} (scenario {first_name:?}) and {second} (scenario {second_name:?}) would both write the run \
         directory {dir:?}: give the scenarios distinct names"
    )]
    SameOutput {
        /// The directory's name under the runs' directory.
        dir: String,
        /// The first file and its scenario name.
        first: String,
        /// The first scenario's name.
        first_name: String,
        /// The second file.
        second: String,
        /// The second scenario's name.
        second_name: String,
    },
    /// A run could not be set up or its log not written.
    #[error(transparent)]
    Run(#[from] RunError),
    /// Shard reports that are not exactly the shards of one sweep.
    #[error("merge: {0}")]
    Merge(String),
}

/// The directory of a scenario's run under `runs`: its name, with `#` (family instances) and spaces as `_`.
/// Scenario names are single path components ([`crate::scenario::check_name`]), so this stays inside `runs`.
pub fn run_dir(runs: &Path, name: &str) -> PathBuf {
    runs.join(dir_name(name))
}

fn dir_name(name: &str) -> String {
    name.replace(['#', ' '], "_")
}

/// A scenario file of a sweep, as its report records it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct Input {
    /// The file, as the sweep was given it.
    pub path: String,
    /// FNV-1a 64-bit hash of its content, hex.
    pub hash: String,
    /// The scenario's (or family's) name.
    pub name: String,
    /// Jobs it expands to: 1, or the family's `count`.
    pub instances: usize,
    /// Whether it is a family.
    pub family: bool,
}

/// FNV-1a, 64 bits: enough to tell whether two shards read the same file (not a cryptographic hash).
fn content_hash(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// One scenario run's line in a sweep report (the full summary is in the run's `summary.json`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct RunLine {
    /// Index of the job in the whole (unsharded) sweep.
    pub job: usize,
    /// Scenario (instance) name.
    pub scenario: String,
    /// Family name, for family instances.
    pub family: Option<String>,
    /// Family instance index (absent from reports written before it was recorded).
    #[serde(default)]
    pub instance: Option<usize>,
    /// Family instance: the value drawn for each varied field (field path, value), in `[family.vary]` order (the
    /// linked fields' values, which follow from these, are in the run's summary).
    #[serde(default)]
    pub drawn: Vec<(String, f64)>,
    /// The run's directory, relative to the report's directory (empty in reports written before it was recorded).
    #[serde(default)]
    pub dir: String,
    /// Whether the run's directory holds its log (`--logs`).
    #[serde(default)]
    pub log: bool,
    /// Task kind.
    pub task: String,
    /// Robot.
    pub robot: String,
    /// Verdict ("pass", "expected failure", "UNEXPECTED …", "interrupted", or "error: …").
    pub verdict: String,
    /// Whether the verdict is unexpected (counts against the sweep unless the family allows it).
    pub unexpected: bool,
    /// Whether every criterion held.
    pub passed: bool,
    /// The criteria that failed, by name (`error` for a run that could not run).
    #[serde(default)]
    pub failed: Vec<String>,
    /// Smallest clearance, m.
    pub min_clearance: Option<f64>,
    /// Smallest true clearance (the physics check's, on the arm's true body), m; absent from reports written
    /// before it was measured.
    #[serde(default)]
    pub min_true_clearance: Option<f64>,
    /// Deepest penetration, m.
    pub max_penetration: f64,
    /// The task's headline measurement and its name (final tip error, depth, or rise).
    pub headline: Option<(String, f64)>,
    /// Grasp: the push during the wrap, m (the summary's `push`); absent from reports written before it was
    /// measured.
    #[serde(default)]
    pub push: Option<f64>,
    /// Placing grasp: the place error, m (the summary's `place_error`); absent from reports written before it was
    /// measured.
    #[serde(default)]
    pub place_error: Option<f64>,
    /// Controller tick p50 and p99, µs.
    pub tick_us: (f64, f64),
    /// Wall-clock time, s.
    pub wall_time: f64,
    /// Simulated time over wall time.
    pub speedup: f64,
}

impl RunLine {
    fn from_summary(job: &Job, s: &Summary, log: bool) -> RunLine {
        let headline = s
            .final_tip_error
            .map(|e| ("final tip error (m)".to_string(), e))
            .or(s.max_depth.map(|d| ("depth (m)".to_string(), d)))
            .or(s.object_rise.map(|r| ("object rise (m)".to_string(), r)));
        RunLine {
            verdict: s.verdict.to_string(),
            unexpected: s.unexpected,
            passed: s.outcome == "pass",
            failed: s.criteria.iter().filter(|c| !c.pass).map(|c| c.name.to_string()).collect(),
            min_clearance: s.min_clearance,
            min_true_clearance: s.min_true_clearance,
            max_penetration: s.max_penetration,
            headline,
            push: s.push,
            place_error: s.place_error,
            tick_us: (s.tick_us.p50, s.tick_us.p99),
            wall_time: s.wall_time,
            speedup: s.speedup,
            log,
            drawn: s.provenance.drawn.iter().take(job.varied).cloned().collect(),
            ..RunLine::of(job)
        }
    }

    /// The line of a job that could not run: `error: …`, unexpected.
    fn from_error(job: &Job, e: &dyn std::fmt::Display) -> RunLine {
        RunLine { verdict: format!("error: {e}"), unexpected: true, failed: vec!["error".into()], ..RunLine::of(job) }
    }

    /// What the job says of itself, every measurement empty.
    fn of(job: &Job) -> RunLine {
        RunLine {
            job: job.index,
            scenario: job.name.clone(),
            family: job.family_name.clone(),
            instance: job.instance(),
            dir: job.dir(),
            task: job.task.to_string(),
            robot: job.robot.clone(),
            ..RunLine::default()
        }
    }
}

/// A family's success rate.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FamilyLine {
    /// Family name.
    pub family: String,
    /// Instances the family has (`family.count`); a shard runs some of them.
    pub instances: usize,
    /// Instances run.
    pub runs: usize,
    /// Instances whose criteria all held.
    pub passed: usize,
    /// passed / runs.
    pub success_rate: f64,
    /// The Wilson 95 % interval of the success rate (low, high); absent from reports written before it was
    /// reported.
    #[serde(default)]
    pub interval: (f64, f64),
    /// The rate the family file expects at least.
    pub min_success: f64,
    /// Whether the rate fell below it.
    pub unexpected: bool,
    /// Runs that failed, by the criterion that failed (a run failing two criteria counts under both), most first.
    #[serde(default)]
    pub failures: Vec<(String, usize)>,
}

/// A sweep's report.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Report {
    /// Which shard this is, as text ("1/1" for a whole sweep, "K/N", or "merged").
    pub shard: String,
    /// Which shard this is: the K-th of N slices (1/1 for a whole sweep and for a merge).
    pub slice: (usize, usize),
    /// The wholearm version and commit that ran the sweep (`VERSION BUILD_COMMIT`); empty in reports written before
    /// it was recorded.
    #[serde(default)]
    pub build: String,
    /// Every scenario file of the whole sweep (not only this shard's), in the sweep's order.
    pub inputs: Vec<Input>,
    /// Jobs in the whole sweep.
    pub jobs: usize,
    /// Per run, in the sweep's order.
    pub runs: Vec<RunLine>,
    /// Whether a stop (a signal) ended the sweep early: some runs are "interrupted", and `not_run` lists the jobs
    /// that never started.
    pub interrupted: bool,
    /// The jobs of this shard that did not run (the sweep was stopped first), by scenario name.
    pub not_run: Vec<String>,
    /// Per family.
    pub families: Vec<FamilyLine>,
    /// Stand-alone runs with an unexpected verdict, plus families below their expected success rate.
    pub unexpected: usize,
    /// Total wall-clock time of the runs (summed over workers), s.
    pub run_time: f64,
}

/// Instances per directory under a family's run directory.
pub const BUCKET: usize = 100;

/// Where a job's scenario comes from: loaded (a stand-alone file), or drawn from its family when it runs.
#[derive(Clone)]
enum Origin {
    Scenario(Arc<Scenario>),
    Instance { file: Arc<FamilyFile>, base: Arc<Scenario>, k: usize },
}

/// One unit of work: a scenario, or a family instance to draw when it runs.
#[derive(Clone)]
pub struct Job {
    /// Index in the whole sweep.
    pub index: usize,
    /// The scenario's name (`family#k` for an instance).
    pub name: String,
    /// The family's name, for an instance.
    pub family_name: Option<String>,
    /// The family's expected success rate.
    pub min_success: Option<f64>,
    /// Task kind.
    pub task: &'static str,
    /// Robot name.
    pub robot: String,
    /// How many fields its family varies (0 for a stand-alone scenario): the first of its drawn values.
    pub varied: usize,
    origin: Origin,
}

impl Job {
    /// The job's scenario (an instance is drawn again, as the plan drew it).
    pub fn scenario(&self) -> Result<Scenario, SweepError> {
        match &self.origin {
            Origin::Scenario(s) => Ok(Scenario::clone(s)),
            Origin::Instance { file, base, k } => Ok(file.checked_instance(base, *k)?),
        }
    }

    /// The family instance index, for an instance.
    pub fn instance(&self) -> Option<usize> {
        match &self.origin {
            Origin::Scenario(_) => None,
            Origin::Instance { k, .. } => Some(*k),
        }
    }

    /// The run's directory relative to the report's: `runs/<name>` for a stand-alone scenario,
    /// `runs/<family>/<bucket>/<k>` for instance k (bucket `0000-0099` for k < 100, ...), names with `#` and
    /// spaces as `_`.
    pub fn dir(&self) -> String {
        match (&self.origin, &self.family_name) {
            (Origin::Instance { k, .. }, Some(family)) => {
                let start = k / BUCKET * BUCKET;
                format!("runs/{}/{start:04}-{:04}/{k}", dir_name(family), start + BUCKET - 1)
            }
            _ => format!("runs/{}", dir_name(&self.name)),
        }
    }
}

/// A planned sweep: its scenario files and its jobs (all of them, or one shard's).
pub struct Sweep {
    /// Every scenario file of the whole sweep.
    pub inputs: Vec<Input>,
    /// Jobs in the whole sweep.
    pub total: usize,
    /// The jobs to run, in the sweep's order.
    pub jobs: Vec<Job>,
    /// This sweep's shard (K, N); (1, 1) for the whole sweep.
    pub slice: (usize, usize),
}

impl Sweep {
    /// Plans the sweep of `paths`: each a scenario file, or a directory whose scenario files (`*.toml` directly in
    /// it, not in its subdirectories, which hold robots) are taken sorted by name; files in the order given,
    /// expanded into jobs (every family instance is drawn and checked here, then dropped). Refuses two files that
    /// would write the same run directory.
    pub fn of(paths: &[impl AsRef<Path>]) -> Result<Sweep, SweepError> {
        let mut files = Vec::new();
        for path in paths {
            let path = path.as_ref();
            if path.is_dir() {
                let mut in_dir: Vec<PathBuf> = std::fs::read_dir(path)
                    .map_err(|source| FileError::Io { path: path.display().to_string(), source })?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "toml"))
                    .collect();
                in_dir.sort();
                files.extend(in_dir);
            } else if path.is_file() {
                files.push(path.to_path_buf());
            } else {
                return Err(SweepError::NotInput { path: path.display().to_string() });
            }
        }
        if files.is_empty() {
            let names: Vec<String> = paths.iter().map(|p| p.as_ref().display().to_string()).collect();
            return Err(SweepError::Empty { paths: names.join(", ") });
        }
        let mut inputs = Vec::new();
        let mut jobs = Vec::new();
        // A run directory's first component under runs/ (lower case: some file systems do not tell case apart) →
        // (file, scenario name).
        let mut dirs: BTreeMap<String, (String, String)> = BTreeMap::new();
        for file in files {
            let origin = file.display().to_string();
            // Read once (within the input-file bound): the hash and the scenario are of the same text.
            let text = wholearm_core::file::read(&file)?;
            let base = Scenario::from_toml(&text, &file)?;
            let min_success = base.family.as_ref().map(|f| f.min_success);
            inputs.push(Input {
                path: origin.clone(),
                hash: content_hash(text.as_bytes()),
                name: base.name.clone(),
                instances: base.family.as_ref().map_or(1, |f| f.count),
                family: base.family.is_some(),
            });
            let dir = dir_name(&base.name);
            if let Some((first, first_name)) = dirs.get(&dir.to_lowercase()) {
                return Err(SweepError::SameOutput {
                    dir,
                    first: first.clone(),
                    first_name: first_name.clone(),
                    second: origin,
                    second_name: base.name,
                });
            }
            dirs.insert(dir.to_lowercase(), (origin.clone(), base.name.clone()));
            let job = |index: usize, name: String, family_name: Option<String>, origin: Origin| Job {
                index,
                name,
                family_name,
                min_success,
                task: base.task.kind(),
                robot: base.robot.name.clone(),
                varied: base.family.as_ref().map_or(0, |f| f.vary.len()),
                origin,
            };
            match &base.family {
                None => {
                    let name = base.name.clone();
                    jobs.push(job(jobs.len(), name, None, Origin::Scenario(Arc::new(base.clone()))));
                }
                Some(fam) => {
                    let family = Arc::new(FamilyFile::read(&file)?);
                    let count = fam.count;
                    let shared = Arc::new(base.clone());
                    for k in 0..count {
                        // Drawn and checked now, so that a bad instance is refused before anything runs.
                        let s = family.instance(fam, k)?;
                        let origin = Origin::Instance { file: Arc::clone(&family), base: Arc::clone(&shared), k };
                        jobs.push(job(jobs.len(), s.name, s.family_name, origin));
                    }
                }
            }
        }
        Ok(Sweep { inputs, total: jobs.len(), jobs, slice: (1, 1) })
    }

    /// Shard `k` of `n` (1-based) of the whole sweep: every n-th job starting at the k-th.
    pub fn shard(mut self, k: usize, n: usize) -> Sweep {
        self.jobs.retain(|j| j.index % n == k - 1);
        self.slice = (k, n);
        self
    }
}

/// Which runs of a sweep keep their MCAP log (`wholearm sweep --logs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Logs {
    /// No run writes one (the fastest: a log costs about a third of a run's CPU time).
    None,
    /// Every run writes one, kept only if the run did not pass (a criterion failed, the verdict was unexpected,
    /// the run was interrupted or could not run).
    Failed,
    /// Every run keeps its log (about 3 MB a run).
    All,
}

/// Runs the jobs on all cores, each in its directory under `root` (its log there as `log.mcap`, as `logs` says);
/// `done` is called after each with its summary or error (to write its summary at once, and for a progress bar).
/// Returns each job's report line, in job order, or `None` for a job that never started; a finished run's summary
/// is dropped once `done` has seen it. After `cancel`, running jobs end at their next tick ("interrupted", their
/// logs finished) and jobs not started yet do not start.
pub fn run_all(
    jobs: &[Job],
    root: &Path,
    logs: Logs,
    cancel: &Cancel,
    done: impl Fn(&Job, &Result<Summary, SweepError>) + Sync,
) -> Vec<Option<RunLine>> {
    jobs.par_iter()
        .map(|job| {
            if cancel.is_cancelled() {
                return None;
            }
            let log = root.join(job.dir()).join("log.mcap");
            let result = job.scenario().and_then(|s| {
                Ok(match logs {
                    Logs::None => run(&s, cancel)?,
                    Logs::Failed | Logs::All => run_logged(&s, &log, cancel)?.0,
                })
            });
            done(job, &result);
            Some(match &result {
                Ok(s) => {
                    let failed = s.outcome != "pass" || s.unexpected || s.verdict == "interrupted";
                    let keep = logs == Logs::All || (logs == Logs::Failed && failed);
                    if logs == Logs::Failed && !keep {
                        // A log we could not remove is still there, and the line says so.
                        let _ = std::fs::remove_file(&log);
                    }
                    RunLine::from_summary(job, s, log.is_file() && logs != Logs::None)
                }
                Err(e) => RunLine { log: logs != Logs::None && log.is_file(), ..RunLine::from_error(job, e) },
            })
        })
        .collect()
}

/// The report of the sweep's jobs: `lines` in job order, as [`run_all`] returns them.
pub fn report(sweep: &Sweep, lines: Vec<Option<RunLine>>) -> Report {
    let mut runs = Vec::new();
    let mut not_run = Vec::new();
    let mut min_success: BTreeMap<String, f64> = BTreeMap::new();
    for (job, line) in sweep.jobs.iter().zip(lines) {
        if let (Some(f), Some(m)) = (&job.family_name, job.min_success) {
            min_success.insert(f.clone(), m);
        }
        match line {
            None => not_run.push(job.name.clone()),
            Some(line) => runs.push(line),
        }
    }
    let interrupted = !not_run.is_empty() || runs.iter().any(|r| r.verdict == "interrupted");
    let (k, n) = sweep.slice;
    let parts = Parts { build: build(), inputs: sweep.inputs.clone(), jobs: sweep.total, interrupted, not_run };
    finish(format!("{k}/{n}"), (k, n), parts, runs, &min_success)
}

/// What a report carries besides its runs.
struct Parts {
    build: String,
    inputs: Vec<Input>,
    jobs: usize,
    interrupted: bool,
    not_run: Vec<String>,
}

/// The version and commit this binary runs sweeps with.
fn build() -> String {
    format!("{} {}", wholearm_outcome::VERSION, wholearm_outcome::BUILD_COMMIT)
}

fn finish(
    shard: String,
    slice: (usize, usize),
    parts: Parts,
    runs: Vec<RunLine>,
    min_success: &BTreeMap<String, f64>,
) -> Report {
    // Family → (runs, passed, failed criterion → runs).
    let mut families: BTreeMap<String, (usize, usize, BTreeMap<String, usize>)> = BTreeMap::new();
    for r in &runs {
        if let Some(f) = &r.family {
            let e = families.entry(f.clone()).or_default();
            e.0 += 1;
            e.1 += usize::from(r.passed);
            for c in &r.failed {
                *e.2.entry(c.clone()).or_default() += 1;
            }
        }
    }
    let families: Vec<FamilyLine> = families
        .into_iter()
        .map(|(family, (runs, passed, failures))| {
            let min = min_success.get(&family).copied().unwrap_or(1.0);
            let instances = parts.inputs.iter().find(|i| i.family && i.name == family).map_or(runs, |i| i.instances);
            let rate = passed as f64 / runs as f64;
            let mut failures: Vec<(String, usize)> = failures.into_iter().collect();
            failures.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
            FamilyLine {
                family,
                instances,
                runs,
                passed,
                success_rate: rate,
                interval: wilson(passed, runs, Z95),
                min_success: min,
                unexpected: rate < min,
                failures,
            }
        })
        .collect();
    let (lone, below) = unexpected_parts(&runs, &families);
    let unexpected = lone + below;
    let run_time = runs.iter().map(|r| r.wall_time).sum();
    let Parts { build, inputs, jobs, interrupted, not_run } = parts;
    Report { shard, slice, build, inputs, jobs, runs, interrupted, not_run, families, unexpected, run_time }
}

/// Merges the shard reports of one sweep, each given with the file it was read from (for the errors), into one
/// report of the whole sweep, runs in the sweep's order. Refuses, naming the files: reports of different sweeps
/// (other scenario files or contents, another shard count), the same shard twice, a missing shard, a shard whose
/// runs are not the jobs of its slice, and an interrupted shard.
pub fn merge(reports: Vec<(String, Report)>) -> Result<Report, SweepError> {
    let err = |m: String| Err(SweepError::Merge(m));
    let Some((first_path, first)) = reports.first() else { return err("no report given".into()) };
    let n = first.slice.1;
    let mut by_k: BTreeMap<usize, &str> = BTreeMap::new();
    for (path, r) in &reports {
        if r.inputs != first.inputs || r.jobs != first.jobs {
            let what = match first.inputs.iter().zip(&r.inputs).find(|(a, b)| a != b) {
                Some((a, b)) => format!(
                    "{first_path} swept {} (hash {}, {} jobs), {path} swept {} (hash {}, {} jobs)",
                    a.path, a.hash, a.instances, b.path, b.hash, b.instances
                ),
                None => format!(
                    "{first_path} has {} scenario files and {} jobs, {path} has {} and {}",
                    first.inputs.len(),
                    first.jobs,
                    r.inputs.len(),
                    r.jobs
                ),
            };
            return err(format!("{first_path} and {path} are shards of different sweeps: {what}"));
        }
        if r.build != first.build {
            return err(format!(
                "{first_path} ran with wholearm {:?} but {path} with {:?}: the shards of one sweep run one build (run \
                 the other shards again with one binary)",
                first.build, r.build
            ));
        }
        let (k, rn) = r.slice;
        if rn != n {
            return err(format!(
                "{first_path} is a shard of {n} ({}) but {path} is a shard of {rn} ({k}/{rn}): shards of one split \
                 only",
                first.shard
            ));
        }
        if let Some(other) = by_k.insert(k, path) {
            return err(format!("shard {k}/{n} given twice: {other} and {path}"));
        }
        let expected: Vec<usize> = (0..r.jobs).filter(|i| i % n == k - 1).collect();
        let ran: Vec<usize> = r.runs.iter().map(|l| l.job).collect();
        if r.interrupted || !r.not_run.is_empty() {
            return err(format!(
                "{path} (shard {k}/{n}) was interrupted: {} of its {} jobs did not run{}; run that shard again",
                r.not_run.len(),
                expected.len(),
                if r.not_run.is_empty() { String::new() } else { format!(" ({})", r.not_run.join(", ")) }
            ));
        }
        if ran != expected {
            return err(format!(
                "{path}: its runs (jobs {ran:?}) are not the jobs of shard {k}/{n} of a {}-job sweep ({expected:?})",
                r.jobs
            ));
        }
    }
    let missing: Vec<String> = (1..=n).filter(|k| !by_k.contains_key(k)).map(|k| format!("{k}/{n}")).collect();
    if !missing.is_empty() {
        let given: Vec<String> = by_k.iter().map(|(k, p)| format!("{k}/{n} ({p})")).collect();
        return err(format!("missing shard {}; given {}", missing.join(", "), given.join(", ")));
    }
    let mut min_success = BTreeMap::new();
    for (_, r) in &reports {
        for f in &r.families {
            min_success.insert(f.family.clone(), f.min_success);
        }
    }
    let (inputs, jobs, build) = (first.inputs.clone(), first.jobs, first.build.clone());
    let mut runs: Vec<RunLine> = reports.into_iter().flat_map(|(_, r)| r.runs).collect();
    runs.sort_by_key(|r| r.job);
    let seen: BTreeSet<usize> = runs.iter().map(|r| r.job).collect();
    debug_assert_eq!(seen.len(), jobs, "the checks above leave every job exactly once");
    let parts = Parts { build, inputs, jobs, interrupted: false, not_run: Vec::new() };
    Ok(finish("merged".into(), (1, 1), parts, runs, &min_success))
}

/// The two parts of a sweep's `unexpected` count: stand-alone runs with an unexpected verdict, and families below
/// their expected success rate.
fn unexpected_parts(runs: &[RunLine], families: &[FamilyLine]) -> (usize, usize) {
    (
        runs.iter().filter(|r| r.family.is_none() && r.unexpected).count(),
        families.iter().filter(|f| f.unexpected).count(),
    )
}

/// What the sweep's `unexpected` count is made of, in words: stand-alone runs with an unexpected verdict and
/// families below their expected success rate (a family's runs are judged by its rate, not one by one).
fn unexpected_words(r: &Report) -> String {
    let (runs, families) = unexpected_parts(&r.runs, &r.families);
    let plural = |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    let mut parts = Vec::new();
    if runs > 0 {
        parts.push(plural(runs, "run unexpected", "runs unexpected"));
    }
    if families > 0 {
        parts.push(plural(families, "family below its expected rate", "families below their expected rate"));
    }
    if parts.is_empty() { "none unexpected".into() } else { parts.join(" and ") }
}

/// The report as a Markdown page.
pub fn markdown(r: &Report, header: &str) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(o, "{header}\n");
    let _ = writeln!(
        o,
        "| scenario | task | robot | verdict | headline | min clearance (m) | true clearance (m) | max penetration (m) | tick p50 / p99 (µs) | wall (s) | × real time |"
    );
    let _ = writeln!(o, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for run in &r.runs {
        let mut headline = run.headline.as_ref().map_or("–".into(), |(n, v)| format!("{n}: {v:.4}"));
        for (name, value) in [("push (m)", run.push), ("place error (m)", run.place_error)] {
            if let Some(v) = value {
                let _ = write!(headline, "; {name}: {v:.4}");
            }
        }
        let clearance = run.min_clearance.map_or("–".into(), |c| format!("{c:.4}"));
        let true_clearance = run.min_true_clearance.map_or("–".into(), |c| format!("{c:.4}"));
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | {:.5} | {:.0} / {:.0} | {:.2} | {:.1} |",
            run.scenario,
            run.task,
            run.robot,
            run.verdict,
            headline,
            clearance,
            true_clearance,
            run.max_penetration,
            run.tick_us.0,
            run.tick_us.1,
            run.wall_time,
            run.speedup
        );
    }
    if !r.families.is_empty() {
        let _ = writeln!(
            o,
            "\n| family | runs (of instances) | passed | success rate | 95 % interval (Wilson) | expected at least | failed criteria (runs) |"
        );
        let _ = writeln!(o, "| --- | --- | --- | --- | --- | --- | --- |");
        for f in &r.families {
            let failures: Vec<String> = f.failures.iter().map(|(c, n)| format!("{c} ({n})")).collect();
            let _ = writeln!(
                o,
                "| {} | {} of {} | {} | {:.0} %{} | {:.0}–{:.0} % | {:.0} % | {} |",
                f.family,
                f.runs,
                f.instances,
                f.passed,
                100.0 * f.success_rate,
                if f.unexpected { " (below)" } else { "" },
                100.0 * f.interval.0,
                100.0 * f.interval.1,
                100.0 * f.min_success,
                if failures.is_empty() { "–".to_string() } else { failures.join(", ") }
            );
        }
    }
    let _ = writeln!(o, "\n{} runs, {}; {:.1} s of run time in all.", r.runs.len(), unexpected_words(r), r.run_time);
    if r.interrupted {
        let stopped = r.runs.iter().filter(|l| l.verdict == "interrupted").count();
        let _ = writeln!(
            o,
            "\nINTERRUPTED (stopped by a signal): {stopped} {} interrupted, {} did not run{}",
            if stopped == 1 { "run" } else { "runs" },
            r.not_run.len(),
            if r.not_run.is_empty() { ".".to_string() } else { format!(": {}.", r.not_run.join(", ")) }
        );
    }
    o
}

/// The report's index: one CSV row per run (job, scenario, family, instance, verdict, passed, failed criteria
/// `;`-separated, the run's directory relative to the report's, whether it kept its log, headline name and
/// value, then the drawn values as `field=value` pairs `;`-separated), in the sweep's order. Fields holding a
/// comma, a quote or a newline are quoted.
pub fn index_csv(r: &Report) -> String {
    fn cell(text: &str) -> String {
        if text.contains([',', '"', '\n', '\r']) { format!("\"{}\"", text.replace('"', "\"\"")) } else { text.into() }
    }
    let mut o = String::from("job,scenario,family,instance,verdict,passed,failed,dir,log,headline,value,drawn\n");
    for l in &r.runs {
        let drawn: Vec<String> = l.drawn.iter().map(|(f, v)| format!("{f}={v}")).collect();
        let (headline, value) =
            l.headline.as_ref().map_or((String::new(), String::new()), |(n, v)| (n.clone(), v.to_string()));
        let row = [
            l.job.to_string(),
            cell(&l.scenario),
            cell(l.family.as_deref().unwrap_or("")),
            l.instance.map_or(String::new(), |k| k.to_string()),
            cell(&l.verdict),
            l.passed.to_string(),
            cell(&l.failed.join(";")),
            cell(&l.dir),
            l.log.to_string(),
            cell(&headline),
            value,
            cell(&drawn.join(";")),
        ];
        o.push_str(&row.join(","));
        o.push('\n');
    }
    o
}

/// The fields a family's runs drew, in their order (the first run's; every instance of a family draws the same).
pub fn drawn_fields(r: &Report, family: &str) -> Vec<String> {
    r.runs
        .iter()
        .find(|l| l.family.as_deref() == Some(family))
        .map(|l| l.drawn.iter().map(|(f, _)| f.clone()).collect())
        .unwrap_or_default()
}

/// The value a run drew for `field`, if it drew it.
fn drawn_value(l: &RunLine, field: &str) -> Option<f64> {
    l.drawn.iter().find(|(f, _)| f == field).map(|(_, v)| *v)
}

/// A family's runs as (drawn value of `field`, passed), runs that did not draw it left out.
fn samples<'r>(r: &'r Report, family: &'r str, field: &'r str) -> impl Iterator<Item = (f64, &'r RunLine)> + 'r {
    r.runs
        .iter()
        .filter(move |l| l.family.as_deref() == Some(family))
        .filter_map(move |l| drawn_value(l, field).map(|v| (v, l)))
}

/// The span of a field's drawn values: (min, max), widened to a unit span around a single value.
fn span(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return None;
    }
    Some(if hi > lo { (lo, hi) } else { (lo - 0.5, lo + 0.5) })
}

/// Which of `bins` equal bins of `(lo, hi)` holds `v` (the last includes `hi`).
fn bin_of(v: f64, (lo, hi): (f64, f64), bins: usize) -> usize {
    (((v - lo) / (hi - lo) * bins as f64).floor().max(0.0) as usize).min(bins - 1)
}

/// A family's success rate over the drawn values of `field` in `bins` equal bins spanning the values drawn (empty
/// if no run of the family drew it, or `bins` is 0).
pub fn rate_by_field(r: &Report, family: &str, field: &str, bins: usize) -> Vec<RateBin> {
    let Some(range) = span(samples(r, family, field).map(|(v, _)| v)).filter(|_| bins > 0) else { return Vec::new() };
    let width = (range.1 - range.0) / bins as f64;
    let mut counts = vec![(0, 0); bins];
    for (v, l) in samples(r, family, field) {
        let c = &mut counts[bin_of(v, range, bins)];
        c.0 += 1;
        c.1 += usize::from(l.passed);
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(i, (runs, passed))| {
            RateBin::new((range.0 + i as f64 * width, range.0 + (i + 1) as f64 * width), passed, runs)
        })
        .collect()
}

/// A success rate over a pair of drawn fields ([`rate_by_pair`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RateGrid {
    /// The first field's range (of its drawn values).
    pub a: (f64, f64),
    /// The second field's.
    pub b: (f64, f64),
    /// (runs, passed) per cell: `cells[i][j]` holds the runs with the first field in its i-th bin and the second in
    /// its j-th.
    pub cells: Vec<Vec<(usize, usize)>>,
}

/// A family's success rate over a pair of drawn fields in a `bins` × `bins` grid spanning their drawn values.
/// `None` if a field was not drawn or `bins` is 0.
pub fn rate_by_pair(r: &Report, family: &str, (a, b): (&str, &str), bins: usize) -> Option<RateGrid> {
    let pairs: Vec<(f64, f64, bool)> = r
        .runs
        .iter()
        .filter(|l| l.family.as_deref() == Some(family))
        .filter_map(|l| Some((drawn_value(l, a)?, drawn_value(l, b)?, l.passed)))
        .collect();
    let ra = span(pairs.iter().map(|p| p.0))?;
    let rb = span(pairs.iter().map(|p| p.1))?;
    if bins == 0 {
        return None;
    }
    let mut grid = vec![vec![(0, 0); bins]; bins];
    for (va, vb, passed) in pairs {
        let c = &mut grid[bin_of(va, ra, bins)][bin_of(vb, rb, bins)];
        c.0 += 1;
        c.1 += usize::from(passed);
    }
    Some(RateGrid { a: ra, b: rb, cells: grid })
}

/// How one family's rate changed between two reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FamilyChange {
    /// The family.
    pub family: String,
    /// In the first report: (passed, runs, Wilson 95 % interval); `None` if it has no such family.
    pub before: Option<(usize, usize, (f64, f64))>,
    /// In the second.
    pub after: Option<(usize, usize, (f64, f64))>,
}

impl FamilyChange {
    /// Whether the two 95 % intervals are disjoint (a change the runs show beyond chance, roughly).
    pub fn significant(&self) -> bool {
        match (self.before, self.after) {
            (Some((_, _, a)), Some((_, _, b))) => a.1 < b.0 || b.1 < a.0,
            _ => false,
        }
    }
}

/// A run whose line differs between two reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunChange {
    /// The scenario (instance) name.
    pub scenario: String,
    /// Its verdict in the first report and in the second (`None`: not in that report).
    pub verdict: (Option<String>, Option<String>),
    /// The fields that differ besides timings (verdict, measurements), by name.
    pub fields: Vec<&'static str>,
}

/// Two sweep reports side by side ([`compare`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// Each family of either report.
    pub families: Vec<FamilyChange>,
    /// The runs that changed verdict, or are in one report only.
    pub changed_verdict: Vec<RunChange>,
    /// The runs with the same verdict whose measurements differ (clearances, penetration, headline, push, place
    /// error, failed criteria).
    pub changed_measurements: Vec<RunChange>,
    /// Runs in both reports.
    pub common: usize,
}

impl Comparison {
    /// Whether the two reports agree on every run's verdict and measurement (timings aside).
    pub fn same(&self) -> bool {
        self.changed_verdict.is_empty() && self.changed_measurements.is_empty()
    }
}

/// The fields of two lines of one run that differ, timings (tick times, wall time, × real time) and where the
/// run was written aside. With `recorded` false (a report written before runs recorded their failed criteria and
/// drawn values: it has no `build`), those two fields are not compared.
fn differing(a: &RunLine, b: &RunLine, recorded: bool) -> Vec<&'static str> {
    let mut d = Vec::new();
    let mut check = |name: &'static str, same: bool| {
        if !same {
            d.push(name);
        }
    };
    check("verdict", a.verdict == b.verdict);
    check("unexpected", a.unexpected == b.unexpected);
    check("passed", a.passed == b.passed);
    check("failed", !recorded || a.failed == b.failed);
    check("drawn", !recorded || a.drawn == b.drawn);
    check("min_clearance", a.min_clearance == b.min_clearance);
    check("min_true_clearance", a.min_true_clearance == b.min_true_clearance);
    check("max_penetration", a.max_penetration == b.max_penetration);
    check("headline", a.headline == b.headline);
    check("push", a.push == b.push);
    check("place_error", a.place_error == b.place_error);
    d
}

/// Compares two sweep reports: per family the rate before and after with their intervals, and per run (matched by
/// scenario name) the verdicts that changed and the measurements that changed.
pub fn compare(a: &Report, b: &Report) -> Comparison {
    // The interval from the counts, not the stored one: a report written before intervals were stored has none.
    let stat = |r: &Report, f: &str| {
        r.families.iter().find(|l| l.family == f).map(|l| (l.passed, l.runs, wilson(l.passed, l.runs, Z95)))
    };
    let names: BTreeSet<&str> = a.families.iter().chain(&b.families).map(|f| f.family.as_str()).collect();
    let families =
        names.into_iter().map(|f| FamilyChange { family: f.into(), before: stat(a, f), after: stat(b, f) }).collect();
    fn by_name(r: &Report) -> BTreeMap<&str, &RunLine> {
        r.runs.iter().map(|l| (l.scenario.as_str(), l)).collect()
    }
    let (la, lb) = (by_name(a), by_name(b));
    let mut changed_verdict = Vec::new();
    let mut changed_measurements = Vec::new();
    let mut common = 0;
    // In the first report's order, then the runs only the second has.
    let order = a.runs.iter().chain(b.runs.iter().filter(|l| !la.contains_key(l.scenario.as_str())));
    for line in order {
        let name = &line.scenario;
        let (x, y) = (la.get(name.as_str()), lb.get(name.as_str()));
        let verdict = (x.map(|l| l.verdict.clone()), y.map(|l| l.verdict.clone()));
        match (x, y) {
            (Some(x), Some(y)) => {
                common += 1;
                let fields = differing(x, y, !a.build.is_empty() && !b.build.is_empty());
                if fields.is_empty() {
                    continue;
                }
                let change = RunChange { scenario: name.clone(), verdict, fields };
                if x.verdict != y.verdict || x.passed != y.passed {
                    changed_verdict.push(change);
                } else {
                    changed_measurements.push(change);
                }
            }
            _ => changed_verdict.push(RunChange { scenario: name.clone(), verdict, fields: vec!["verdict"] }),
        }
    }
    Comparison { families, changed_verdict, changed_measurements, common }
}

/// A comparison as a Markdown page: `names` are the two reports' files.
pub fn comparison_markdown(c: &Comparison, names: (&str, &str)) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(o, "# Sweep comparison\n\nA: `{}`\nB: `{}`\n", names.0, names.1);
    let rate = |s: Option<(usize, usize, (f64, f64))>| match s {
        Some((p, n, (lo, hi))) => {
            format!("{p}/{n} = {:.0} % ({:.0}–{:.0} %)", 100.0 * p as f64 / n.max(1) as f64, 100.0 * lo, 100.0 * hi)
        }
        None => "–".into(),
    };
    if !c.families.is_empty() {
        let _ = writeln!(o, "| family | A: rate (95 % interval) | B: rate (95 % interval) | change | intervals |");
        let _ = writeln!(o, "| --- | --- | --- | --- | --- |");
        for f in &c.families {
            let change = match (f.before, f.after) {
                (Some((pa, na, _)), Some((pb, nb, _))) => {
                    format!("{:+.0} points", 100.0 * (pb as f64 / nb.max(1) as f64 - pa as f64 / na.max(1) as f64))
                }
                _ => "–".into(),
            };
            let verdict = if f.significant() { "disjoint: a real change" } else { "overlap" };
            let _ = writeln!(o, "| {} | {} | {} | {change} | {verdict} |", f.family, rate(f.before), rate(f.after));
        }
    }
    let show = |v: &Option<String>| v.clone().unwrap_or_else(|| "(absent)".into());
    let _ = writeln!(
        o,
        "\n{} runs in both; {} changed verdict, {} changed measurements only.",
        c.common,
        c.changed_verdict.len(),
        c.changed_measurements.len()
    );
    for (title, list) in [("Changed verdict", &c.changed_verdict), ("Changed measurements", &c.changed_measurements)] {
        if list.is_empty() {
            continue;
        }
        let _ = writeln!(o, "\n## {title}\n\n| run | A | B | fields that differ |\n| --- | --- | --- | --- |");
        for r in list {
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} |",
                r.scenario,
                show(&r.verdict.0),
                show(&r.verdict.1),
                r.fields.join(", ")
            );
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(job: usize) -> RunLine {
        RunLine {
            job,
            scenario: format!("s{job}"),
            dir: format!("runs/s{job}"),
            log: true,
            task: "reach".into(),
            robot: "r".into(),
            verdict: "pass".into(),
            passed: true,
            tick_us: (1.0, 2.0),
            wall_time: 1.0,
            speedup: 1.0,
            ..RunLine::default()
        }
    }

    /// Shard k of n of a sweep of `jobs` stand-alone scenarios.
    fn shard(k: usize, n: usize, jobs: usize) -> (String, Report) {
        let inputs = (0..jobs)
            .map(|i| Input {
                path: format!("s{i}.toml"),
                hash: content_hash(&[i as u8]),
                name: format!("s{i}"),
                instances: 1,
                family: false,
            })
            .collect();
        let runs = (0..jobs).filter(|i| i % n == k - 1).map(line).collect();
        let parts = Parts { build: build(), inputs, jobs, interrupted: false, not_run: Vec::new() };
        (format!("{k}-of-{n}.json"), finish(format!("{k}/{n}"), (k, n), parts, runs, &BTreeMap::new()))
    }

    fn refused(reports: Vec<(String, Report)>) -> String {
        match merge(reports) {
            Err(SweepError::Merge(m)) => m,
            other => panic!("merged: {other:?}"),
        }
    }

    /// The report's last line says what its unexpected count is made of: stand-alone runs, and families below
    /// their rate (whose runs are not counted one by one).
    #[test]
    fn the_unexpected_count_is_told_as_runs_and_families() {
        let (_, mut report) = shard(1, 1, 3);
        assert!(markdown(&report, "# t").contains("3 runs, none unexpected;"));
        report.runs[0].unexpected = true;
        report.runs[1].family = Some("f".into());
        report.runs[1].unexpected = true;
        report.families.push(FamilyLine {
            family: "f".into(),
            instances: 1,
            runs: 1,
            passed: 0,
            success_rate: 0.0,
            interval: wilson(0, 1, Z95),
            min_success: 0.95,
            unexpected: true,
            failures: vec![("goal".into(), 1)],
        });
        let md = markdown(&report, "# t");
        assert!(md.contains("3 runs, 1 run unexpected and 1 family below its expected rate;"), "{md}");
        report.runs[0].unexpected = false;
        assert!(markdown(&report, "# t").contains("3 runs, 1 family below its expected rate;"));
    }

    /// A grasp's push and place error go into the report's headline cell after the rise, each only when measured;
    /// a report written before they were has none and still reads.
    #[test]
    fn a_grasps_push_and_place_error_are_in_the_report() {
        let (_, mut report) = shard(1, 1, 3);
        report.runs[0].headline = Some(("object rise (m)".into(), 0.045));
        report.runs[0].push = Some(0.0123);
        report.runs[1].headline = Some(("object rise (m)".into(), 0.041));
        (report.runs[1].push, report.runs[1].place_error) = (Some(0.002), Some(0.0041));
        let md = markdown(&report, "# t");
        assert!(md.contains("| object rise (m): 0.0450; push (m): 0.0123 |"), "{md}");
        assert!(md.contains("| object rise (m): 0.0410; push (m): 0.0020; place error (m): 0.0041 |"), "{md}");
        assert!(md.contains("| s2 | reach | r | pass | – |"), "{md}");
        let mut json = serde_json::to_value(&report.runs[2]).unwrap();
        let fields = json.as_object_mut().unwrap();
        assert!(fields.remove("push").is_some() && fields.remove("place_error").is_some());
        let old: RunLine = serde_json::from_value(json).unwrap();
        assert_eq!((old.push, old.place_error), (None, None));
    }

    #[test]
    fn merge_takes_exactly_the_shards_of_one_sweep() {
        let m = merge(vec![shard(3, 3, 7), shard(1, 3, 7), shard(2, 3, 7)]).unwrap();
        assert_eq!(m.runs.iter().map(|r| r.job).collect::<Vec<_>>(), (0..7).collect::<Vec<_>>());
        assert_eq!((m.slice, m.shard.as_str(), m.jobs), ((1, 1), "merged", 7));

        assert!(refused(vec![shard(1, 3, 7), shard(3, 3, 7)]).contains("missing shard 2/3"));
        assert!(refused(vec![shard(1, 2, 7), shard(1, 2, 7)]).contains("shard 1/2 given twice"));
        assert!(refused(vec![shard(1, 2, 7), shard(2, 3, 7)]).contains("shard of 3"));
        assert!(refused(vec![shard(1, 2, 7), shard(2, 2, 6)]).contains("different sweeps"));
        assert!(refused(vec![]).contains("no report"));
        // A merged report is the whole sweep (1/1): merged with itself, it is a duplicate.
        let whole = ("m.json".to_string(), m);
        assert!(refused(vec![whole.clone(), whole]).contains("given twice"));

        let (name, mut changed) = shard(2, 2, 7);
        changed.inputs[4].hash = content_hash(b"edited");
        let e = refused(vec![shard(1, 2, 7), (name, changed)]);
        assert!(e.contains("s4.toml") && e.contains("2-of-2.json"), "{e}");

        let (name, mut tampered) = shard(2, 2, 7);
        tampered.runs.pop();
        assert!(refused(vec![shard(1, 2, 7), (name, tampered)]).contains("are not the jobs of shard 2/2"));

        let (name, mut stopped) = shard(2, 2, 7);
        let last = stopped.runs.pop().unwrap();
        stopped.interrupted = true;
        stopped.not_run.push(last.scenario);
        let e = refused(vec![shard(1, 2, 7), (name, stopped)]);
        assert!(e.contains("interrupted") && e.contains("s5"), "{e}");
    }

    /// A family of `runs` instances drawing `x` uniformly over [0, 1) and `y` = 0.5, passing when x < 0.3.
    fn family_report(runs: usize) -> Report {
        let (_, mut r) = shard(1, 1, runs);
        for (i, l) in r.runs.iter_mut().enumerate() {
            let x = i as f64 / runs as f64;
            l.family = Some("f".into());
            l.instance = Some(i);
            l.drawn = vec![("x".into(), x), ("y".into(), 0.5)];
            l.passed = x < 0.3;
            if !l.passed {
                l.failed = vec!["goal".into(), if i % 2 == 0 { "clearance".into() } else { "goal_time".into() }];
            }
        }
        let parts = Parts { build: build(), inputs: r.inputs.clone(), jobs: runs, interrupted: false, not_run: vec![] };
        finish("1/1".into(), (1, 1), parts, r.runs, &BTreeMap::from([("f".to_string(), 0.9)]))
    }

    /// A family's line carries its Wilson interval and its failures by criterion, most first; the report's
    /// markdown shows both.
    #[test]
    fn a_familys_rate_has_its_interval_and_its_failures_by_criterion() {
        let r = family_report(20);
        let f = &r.families[0];
        assert_eq!((f.runs, f.passed, f.unexpected), (20, 6, true));
        assert_eq!(f.interval, wilson(6, 20, Z95));
        assert!(f.interval.0 < 0.3 && 0.3 < f.interval.1);
        assert_eq!(f.failures, vec![("goal".to_string(), 14), ("clearance".into(), 7), ("goal_time".into(), 7)]);
        let md = markdown(&r, "# t");
        let low = (100.0 * f.interval.0).round();
        let high = (100.0 * f.interval.1).round();
        let row = format!(
            "| f | 20 of 20 | 6 | 30 % (below) | {low:.0}–{high:.0} % | 90 % | goal (14), clearance (7), goal_time (7) |"
        );
        assert!(md.contains(&row), "{row}\n{md}");
    }

    /// Binned over a drawn field, the rate falls where the family's boundary is; a field drawn at one value spans
    /// a unit around it; a pair's grid counts every run once.
    #[test]
    fn rates_are_binned_over_drawn_fields_and_pairs() {
        let r = family_report(100);
        let bins = rate_by_field(&r, "f", "x", 10);
        assert_eq!(bins.len(), 10);
        assert!(bins.iter().all(|b| b.runs == 10), "{bins:?}");
        let passed: Vec<usize> = bins.iter().map(|b| b.passed).collect();
        assert_eq!(passed, [10, 10, 10, 0, 0, 0, 0, 0, 0, 0]);
        assert!((bins[0].range.0 - 0.0).abs() < 1e-12 && (bins[9].range.1 - 0.99).abs() < 1e-12);
        let flat = rate_by_field(&r, "f", "y", 4);
        assert_eq!((flat[0].range.0, flat[3].range.1), (0.0, 1.0));
        assert!(rate_by_field(&r, "f", "z", 4).is_empty() && rate_by_field(&r, "g", "x", 4).is_empty());
        let grid = rate_by_pair(&r, "f", ("x", "y"), 3).unwrap();
        assert_eq!((grid.a, grid.cells.len()), ((0.0, 0.99), 3));
        let total: usize = grid.cells.iter().flatten().map(|c| c.0).sum();
        let passed: usize = grid.cells.iter().flatten().map(|c| c.1).sum();
        assert_eq!((total, passed), (100, 30));
        assert_eq!(drawn_fields(&r, "f"), ["x", "y"]);
    }

    /// The index lists every run with its directory, verdict, failed criteria and drawn values; a cell holding
    /// a comma or a quote is quoted.
    #[test]
    fn the_index_lists_every_run() {
        let mut r = family_report(4);
        r.runs[1].verdict = "error: a, \"b\"".into();
        let csv = index_csv(&r);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 5);
        assert!(lines[0].starts_with("job,scenario,family,instance,verdict,passed,failed,dir,log"));
        assert_eq!(lines[1], "0,s0,f,0,pass,true,,runs/s0,true,,,x=0;y=0.5");
        assert_eq!(lines[2], "1,s1,f,1,\"error: a, \"\"b\"\"\",true,,runs/s1,true,,,x=0.25;y=0.5");
        assert!(lines[3].contains(",false,goal;clearance,"), "{}", lines[3]);
    }

    /// A comparison matches runs by name: a changed verdict, a changed measurement and a run in one report only
    /// are each told apart; timings are not a change; disjoint intervals are flagged.
    #[test]
    fn a_comparison_tells_verdicts_measurements_and_rates_apart() {
        let a = family_report(40);
        let mut b = a.clone();
        for l in &mut b.runs {
            l.wall_time += 1.0;
            l.tick_us = (5.0, 9.0);
        }
        let same = compare(&a, &b);
        assert!(same.same() && same.common == 40, "{same:?}");
        assert!(!same.families[0].significant());
        b.runs[0].passed = false;
        b.runs[0].verdict = "UNEXPECTED FAILURE".into();
        b.runs[1].min_clearance = Some(0.01);
        b.runs.pop();
        let c = compare(&a, &b);
        assert!(!c.same());
        let names = |l: &[RunChange]| l.iter().map(|r| r.scenario.clone()).collect::<Vec<_>>();
        assert_eq!(names(&c.changed_verdict), ["s0", "s39"]);
        assert_eq!(c.changed_verdict[1].verdict, (Some("pass".into()), None));
        assert_eq!(names(&c.changed_measurements), ["s1"]);
        assert_eq!(c.changed_measurements[0].fields, ["min_clearance"]);
        let md = comparison_markdown(&c, ("a.json", "b.json"));
        assert!(md.contains("| s0 | pass | UNEXPECTED FAILURE | verdict, passed |"), "{md}");
        // A report written before runs recorded their drawn values and failed criteria (no build) is compared on the
        // rest only.
        let mut older = a.clone();
        older.build.clear();
        for l in &mut older.runs {
            (l.drawn, l.failed) = (Vec::new(), Vec::new());
        }
        assert!(compare(&older, &a).same() && compare(&a, &older).same());
        older.runs[2].max_penetration = 0.1;
        assert_eq!(compare(&older, &a).changed_measurements[0].fields, ["max_penetration"]);
        // Every run of the second failing: the intervals no longer overlap.
        let mut worse = a.clone();
        for l in &mut worse.runs {
            l.passed = false;
        }
        let parts = Parts { build: build(), inputs: a.inputs.clone(), jobs: 40, interrupted: false, not_run: vec![] };
        let worse = finish("1/1".into(), (1, 1), parts, worse.runs, &BTreeMap::new());
        assert!(compare(&a, &worse).families[0].significant());
    }

    /// A family instance's run lives in buckets of a hundred under its family's directory.
    #[test]
    fn instances_are_bucketed_under_their_family() {
        let sweep = Sweep::of(&[Path::new("../../scenarios/reach-horizontal-family.toml")]).unwrap();
        let dirs: Vec<String> = sweep.jobs.iter().map(Job::dir).collect();
        assert_eq!(dirs[0], "runs/reach-horizontal-family/0000-0099/0");
        assert_eq!(dirs[11], "runs/reach-horizontal-family/0000-0099/11");
        let s = sweep.jobs[3].scenario().unwrap();
        assert_eq!((s.name.as_str(), sweep.jobs[3].instance()), ("reach-horizontal-family#3", Some(3)));
    }

    #[test]
    fn run_directories_stay_one_component_below_the_runs() {
        assert_eq!(run_dir(Path::new("r"), "fam#3"), Path::new("r/fam_3"));
        assert_eq!(run_dir(Path::new("r"), "a b"), Path::new("r/a_b"));
        assert_ne!(content_hash(b"a"), content_hash(b"b"));
        assert_eq!(content_hash(b""), "cbf29ce484222325");
    }
}
