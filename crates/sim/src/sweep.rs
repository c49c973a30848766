//! Sweeps: every scenario of the files and directories given (families expanded into their instances) run in
//! parallel, a slice of them for one shard of a cluster job, and the merge of shards' reports into one.
//!
//! A sweep is planned before anything runs ([`Sweep::of`]): every job gets its index in the whole sweep, and two
//! jobs that would write the same run directory ([`run_dir`]) are refused with both files named. A report records
//! what a merge needs to check it was given exactly the shards of one sweep: its shard K/N, every scenario file of
//! the whole sweep with its content hash and instance count, the total job count, and each run's job index.
//! [`merge`] refuses missing, duplicated, mismatched and interrupted shards. A sweep stopped by a signal reports
//! the runs it interrupted and lists the jobs that never started.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use wholearm_core::file::FileError;
use wholearm_outcome::Summary;

use crate::run::{Cancel, RunError, run_logged};
use crate::scenario::{Scenario, instances_of};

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
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunLine {
    /// Index of the job in the whole (unsharded) sweep.
    pub job: usize,
    /// Scenario (instance) name.
    pub scenario: String,
    /// Family name, for family instances.
    pub family: Option<String>,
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
    fn from_summary(job: usize, s: &Summary, family: Option<String>) -> RunLine {
        let headline = s
            .final_tip_error
            .map(|e| ("final tip error (m)".to_string(), e))
            .or(s.max_depth.map(|d| ("depth (m)".to_string(), d)))
            .or(s.object_rise.map(|r| ("object rise (m)".to_string(), r)));
        RunLine {
            job,
            scenario: s.scenario.clone(),
            family,
            task: s.task.to_string(),
            robot: s.robot.clone(),
            verdict: s.verdict.to_string(),
            unexpected: s.unexpected,
            passed: s.outcome == "pass",
            min_clearance: s.min_clearance,
            min_true_clearance: s.min_true_clearance,
            max_penetration: s.max_penetration,
            headline,
            push: s.push,
            place_error: s.place_error,
            tick_us: (s.tick_us.p50, s.tick_us.p99),
            wall_time: s.wall_time,
            speedup: s.speedup,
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
    /// The rate the family file expects at least.
    pub min_success: f64,
    /// Whether the rate fell below it.
    pub unexpected: bool,
}

/// A sweep's report.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Report {
    /// Which shard this is, as text ("1/1" for a whole sweep, "K/N", or "merged").
    pub shard: String,
    /// Which shard this is: the K-th of N slices (1/1 for a whole sweep and for a merge).
    pub slice: (usize, usize),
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

/// One unit of work: a scenario instance, the expected family success rate if it belongs to one.
pub struct Job {
    /// Index in the whole sweep.
    pub index: usize,
    /// The scenario.
    pub scenario: Scenario,
    /// The family's expected success rate.
    pub min_success: Option<f64>,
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
    /// expanded into jobs. Refuses two jobs that would write the same run directory.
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
        // Run directory (lower case: some file systems do not tell case apart) → (file, scenario name).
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
            for scenario in instances_of(base, &file)? {
                let dir = dir_name(&scenario.name);
                if let Some((first, first_name)) = dirs.get(&dir.to_lowercase()) {
                    return Err(SweepError::SameOutput {
                        dir,
                        first: first.clone(),
                        first_name: first_name.clone(),
                        second: origin,
                        second_name: scenario.name,
                    });
                }
                dirs.insert(dir.to_lowercase(), (origin.clone(), scenario.name.clone()));
                jobs.push(Job { index: jobs.len(), scenario, min_success });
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

/// Runs the jobs on all cores, each writing its log to `log_path(job)`; `done` is called after each with its
/// result (to write its summary at once, and for a progress bar). Returns each job's summary or error, in job
/// order, or `None` for a job that never started. After `cancel`, running jobs end at their next tick
/// ("interrupted", their logs finished) and jobs not started yet do not start.
pub fn run_all(
    jobs: &[Job],
    log_path: impl Fn(&Job) -> PathBuf + Sync,
    cancel: &Cancel,
    done: impl Fn(&Job, &Result<Summary, RunError>) + Sync,
) -> Vec<Option<Result<Summary, RunError>>> {
    jobs.par_iter()
        .map(|job| {
            if cancel.is_cancelled() {
                return None;
            }
            let r = run_logged(&job.scenario, &log_path(job), cancel).map(|(s, _)| s);
            done(job, &r);
            Some(r)
        })
        .collect()
}

/// The report of the sweep's jobs: `results` in job order, as [`run_all`] returns them.
pub fn report(sweep: &Sweep, results: &[Option<Result<Summary, RunError>>]) -> Report {
    let mut runs = Vec::new();
    let mut not_run = Vec::new();
    let mut min_success: BTreeMap<String, f64> = BTreeMap::new();
    for (job, result) in sweep.jobs.iter().zip(results) {
        let family = job.scenario.family_name.clone();
        if let (Some(f), Some(m)) = (&family, job.min_success) {
            min_success.insert(f.clone(), m);
        }
        runs.push(match result {
            None => {
                not_run.push(job.scenario.name.clone());
                continue;
            }
            Some(Ok(s)) => RunLine::from_summary(job.index, s, family),
            Some(Err(e)) => RunLine {
                job: job.index,
                scenario: job.scenario.name.clone(),
                family,
                task: job.scenario.task.kind().to_string(),
                robot: job.scenario.robot.name.clone(),
                verdict: format!("error: {e}"),
                unexpected: true,
                passed: false,
                min_clearance: None,
                min_true_clearance: None,
                max_penetration: 0.0,
                headline: None,
                push: None,
                place_error: None,
                tick_us: (0.0, 0.0),
                wall_time: 0.0,
                speedup: 0.0,
            },
        });
    }
    let interrupted = !not_run.is_empty() || runs.iter().any(|r| r.verdict == "interrupted");
    let (k, n) = sweep.slice;
    let parts = Parts { inputs: sweep.inputs.clone(), jobs: sweep.total, interrupted, not_run };
    finish(format!("{k}/{n}"), (k, n), parts, runs, &min_success)
}

/// What a report carries besides its runs.
struct Parts {
    inputs: Vec<Input>,
    jobs: usize,
    interrupted: bool,
    not_run: Vec<String>,
}

fn finish(
    shard: String,
    slice: (usize, usize),
    parts: Parts,
    runs: Vec<RunLine>,
    min_success: &BTreeMap<String, f64>,
) -> Report {
    let mut families: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for r in &runs {
        if let Some(f) = &r.family {
            let e = families.entry(f.clone()).or_insert((0, 0));
            e.0 += 1;
            e.1 += usize::from(r.passed);
        }
    }
    let families: Vec<FamilyLine> = families
        .into_iter()
        .map(|(family, (runs, passed))| {
            let min = min_success.get(&family).copied().unwrap_or(1.0);
            let instances = parts.inputs.iter().find(|i| i.family && i.name == family).map_or(runs, |i| i.instances);
            let rate = passed as f64 / runs as f64;
            FamilyLine { family, instances, runs, passed, success_rate: rate, min_success: min, unexpected: rate < min }
        })
        .collect();
    let (lone, below) = unexpected_parts(&runs, &families);
    let unexpected = lone + below;
    let run_time = runs.iter().map(|r| r.wall_time).sum();
    let Parts { inputs, jobs, interrupted, not_run } = parts;
    Report { shard, slice, inputs, jobs, runs, interrupted, not_run, families, unexpected, run_time }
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
    let inputs = first.inputs.clone();
    let jobs = first.jobs;
    let mut runs: Vec<RunLine> = reports.into_iter().flat_map(|(_, r)| r.runs).collect();
    runs.sort_by_key(|r| r.job);
    let seen: BTreeSet<usize> = runs.iter().map(|r| r.job).collect();
    debug_assert_eq!(seen.len(), jobs, "the checks above leave every job exactly once");
    let parts = Parts { inputs, jobs, interrupted: false, not_run: Vec::new() };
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
        let _ = writeln!(o, "\n| family | runs (of instances) | passed | success rate | expected at least |");
        let _ = writeln!(o, "| --- | --- | --- | --- | --- |");
        for f in &r.families {
            let _ = writeln!(
                o,
                "| {} | {} of {} | {} | {:.0} %{} | {:.0} % |",
                f.family,
                f.runs,
                f.instances,
                f.passed,
                100.0 * f.success_rate,
                if f.unexpected { " (below)" } else { "" },
                100.0 * f.min_success
            );
        }
    }
    let _ = writeln!(o, "\n{} runs, {}; {:.1} s of run time in all.", r.runs.len(), unexpected_words(r), r.run_time);
    if r.interrupted {
        let stopped = r.runs.iter().filter(|l| l.verdict == "interrupted").count();
        let _ = writeln!(
            o,
            "\nINTERRUPTED (stopped by a signal): {stopped} runs interrupted, {} did not run{}",
            r.not_run.len(),
            if r.not_run.is_empty() { ".".to_string() } else { format!(": {}.", r.not_run.join(", ")) }
        );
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
            family: None,
            task: "reach".into(),
            robot: "r".into(),
            verdict: "pass".into(),
            unexpected: false,
            passed: true,
            min_clearance: None,
            min_true_clearance: None,
            max_penetration: 0.0,
            headline: None,
            push: None,
            place_error: None,
            tick_us: (1.0, 2.0),
            wall_time: 1.0,
            speedup: 1.0,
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
        let parts = Parts { inputs, jobs, interrupted: false, not_run: Vec::new() };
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
            min_success: 0.95,
            unexpected: true,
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

    #[test]
    fn run_directories_stay_one_component_below_the_runs() {
        assert_eq!(run_dir(Path::new("r"), "fam#3"), Path::new("r/fam_3"));
        assert_eq!(run_dir(Path::new("r"), "a b"), Path::new("r/a_b"));
        assert_ne!(content_hash(b"a"), content_hash(b"b"));
        assert_eq!(content_hash(b""), "cbf29ce484222325");
    }
}
