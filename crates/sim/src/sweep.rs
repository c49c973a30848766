//! Sweeps: every scenario of a directory (families expanded into their instances) run in parallel, a slice of
//! them for one shard of a cluster job, and the merge of shards' reports into one.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use wholearm_core::file::FileError;
use wholearm_outcome::Summary;

use crate::run::{Cancel, RunError, run_logged};
use crate::scenario::{Scenario, instances_of};

/// One scenario run's line in a sweep report (the full summary is in the run's `summary.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunLine {
    /// Scenario (instance) name.
    pub scenario: String,
    /// Family name, for family instances.
    pub family: Option<String>,
    /// Task kind.
    pub task: String,
    /// Robot.
    pub robot: String,
    /// Verdict ("pass", "expected failure", "UNEXPECTED …", or "error: …").
    pub verdict: String,
    /// Whether the verdict is unexpected (counts against the sweep unless the family allows it).
    pub unexpected: bool,
    /// Whether every criterion held.
    pub passed: bool,
    /// Smallest clearance, m.
    pub min_clearance: Option<f64>,
    /// Deepest penetration, m.
    pub max_penetration: f64,
    /// The task's headline measurement and its name (final tip error, depth, or rise).
    pub headline: Option<(String, f64)>,
    /// Controller tick p50 and p99, µs.
    pub tick_us: (f64, f64),
    /// Wall-clock time, s.
    pub wall_time: f64,
    /// Simulated time over wall time.
    pub speedup: f64,
}

impl RunLine {
    fn from_summary(s: &Summary, family: Option<String>) -> RunLine {
        let headline = s
            .final_tip_error
            .map(|e| ("final tip error (m)".to_string(), e))
            .or(s.max_depth.map(|d| ("depth (m)".to_string(), d)))
            .or(s.object_rise.map(|r| ("object rise (m)".to_string(), r)));
        RunLine {
            scenario: s.scenario.clone(),
            family,
            task: s.task.to_string(),
            robot: s.robot.clone(),
            verdict: s.verdict.to_string(),
            unexpected: s.unexpected,
            passed: s.outcome == "pass",
            min_clearance: s.min_clearance,
            max_penetration: s.max_penetration,
            headline,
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
    /// Which shard this is ("1/1" for a whole sweep, "merged" after a merge).
    pub shard: String,
    /// Per run, in the sweep's order.
    pub runs: Vec<RunLine>,
    /// Per family.
    pub families: Vec<FamilyLine>,
    /// Stand-alone runs with an unexpected verdict, plus families below their expected success rate.
    pub unexpected: usize,
    /// Total wall-clock time of the runs (summed over workers), s.
    pub run_time: f64,
}

/// One unit of work: a scenario instance, the expected family success rate if it belongs to one.
pub struct Job {
    /// The scenario.
    pub scenario: Scenario,
    /// The family's expected success rate.
    pub min_success: Option<f64>,
}

/// Every scenario file directly in `dir` (not its subdirectories, which hold robots), sorted by name, expanded into
/// jobs.
pub fn jobs(dir: &Path) -> Result<Vec<Job>, FileError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| FileError::Io { path: dir.display().to_string(), source })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for file in files {
        let base = Scenario::from_file(&file)?;
        let min_success = base.family.as_ref().map(|f| f.min_success);
        for scenario in instances_of(base, &file)? {
            out.push(Job { scenario, min_success });
        }
    }
    Ok(out)
}

/// The jobs of shard `k` of `n` (1-based): every n-th job starting at the k-th.
pub fn shard(jobs: Vec<Job>, k: usize, n: usize) -> Vec<Job> {
    jobs.into_iter().enumerate().filter(|(i, _)| i % n == k - 1).map(|(_, j)| j).collect()
}

/// Runs the jobs on all cores, each writing its log to `log_path(job)`; `done` is called after each (for a
/// progress bar). Returns each job's summary or error, in job order. After `cancel`, running jobs end at their next
/// tick ("interrupted") and the jobs not started yet end at once the same way.
pub fn run_all(
    jobs: &[Job],
    log_path: impl Fn(&Job) -> PathBuf + Sync,
    cancel: &Cancel,
    done: impl Fn() + Sync,
) -> Vec<Result<Summary, RunError>> {
    jobs.par_iter()
        .map(|job| {
            let r = run_logged(&job.scenario, &log_path(job), cancel).map(|(s, _)| s);
            done();
            r
        })
        .collect()
}

/// The report of a set of finished jobs.
pub fn report(shard: String, jobs: &[Job], results: &[Result<Summary, RunError>]) -> Report {
    let mut runs = Vec::new();
    let mut min_success: BTreeMap<String, f64> = BTreeMap::new();
    for (job, result) in jobs.iter().zip(results) {
        let family = job.scenario.family_name.clone();
        if let (Some(f), Some(m)) = (&family, job.min_success) {
            min_success.insert(f.clone(), m);
        }
        runs.push(match result {
            Ok(s) => RunLine::from_summary(s, family),
            Err(e) => RunLine {
                scenario: job.scenario.name.clone(),
                family,
                task: job.scenario.task.kind().to_string(),
                robot: job.scenario.robot.name.clone(),
                verdict: format!("error: {e}"),
                unexpected: true,
                passed: false,
                min_clearance: None,
                max_penetration: 0.0,
                headline: None,
                tick_us: (0.0, 0.0),
                wall_time: 0.0,
                speedup: 0.0,
            },
        });
    }
    finish(shard, runs, &min_success)
}

fn finish(shard: String, runs: Vec<RunLine>, min_success: &BTreeMap<String, f64>) -> Report {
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
            let rate = passed as f64 / runs as f64;
            FamilyLine { family, runs, passed, success_rate: rate, min_success: min, unexpected: rate < min }
        })
        .collect();
    let unexpected = runs.iter().filter(|r| r.family.is_none() && r.unexpected).count()
        + families.iter().filter(|f| f.unexpected).count();
    let run_time = runs.iter().map(|r| r.wall_time).sum();
    Report { shard, runs, families, unexpected, run_time }
}

/// Merges shard reports into one (runs in the order given; families recomputed from their instances).
pub fn merge(reports: Vec<Report>) -> Report {
    let mut min_success = BTreeMap::new();
    for r in &reports {
        for f in &r.families {
            min_success.insert(f.family.clone(), f.min_success);
        }
    }
    let runs = reports.into_iter().flat_map(|r| r.runs).collect();
    finish("merged".into(), runs, &min_success)
}

/// The report as a Markdown page.
pub fn markdown(r: &Report, header: &str) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(o, "{header}\n");
    let _ = writeln!(
        o,
        "| scenario | task | robot | verdict | headline | min clearance (m) | max penetration (m) | tick p50 / p99 (µs) | wall (s) | × real time |"
    );
    let _ = writeln!(o, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for run in &r.runs {
        let headline = run.headline.as_ref().map_or("–".into(), |(n, v)| format!("{n}: {v:.4}"));
        let clearance = run.min_clearance.map_or("–".into(), |c| format!("{c:.4}"));
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {:.5} | {:.0} / {:.0} | {:.2} | {:.1} |",
            run.scenario,
            run.task,
            run.robot,
            run.verdict,
            headline,
            clearance,
            run.max_penetration,
            run.tick_us.0,
            run.tick_us.1,
            run.wall_time,
            run.speedup
        );
    }
    if !r.families.is_empty() {
        let _ = writeln!(o, "\n| family | runs | passed | success rate | expected at least |");
        let _ = writeln!(o, "| --- | --- | --- | --- | --- |");
        for f in &r.families {
            let _ = writeln!(
                o,
                "| {} | {} | {} | {:.0} %{} | {:.0} % |",
                f.family,
                f.runs,
                f.passed,
                100.0 * f.success_rate,
                if f.unexpected { " (below)" } else { "" },
                100.0 * f.min_success
            );
        }
    }
    let _ =
        writeln!(o, "\n{} runs, {} unexpected; {:.1} s of run time in all.", r.runs.len(), r.unexpected, r.run_time);
    o
}
