//! Claims about signals (the binary, run in a temp directory): SIGTERM (what Slurm sends at a time limit or on
//! `scancel`), SIGHUP, SIGUSR1 and SIGUSR2 (a scheduler's warning before a limit) and SIGXCPU stop a run like Ctrl-C: exit code 130, the log finished (a strict reader accepts it) and
//! `summary.json` written with the verdict "interrupted"; a sweep so stopped writes its report, marked
//! interrupted, listing the run it interrupted and the jobs that did not run.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common::{TempDir, scenario_copy};

/// A reach of ten simulated minutes, far longer than any test waits.
fn long_reach(dir: &TempDir, file: &str, name: &str) {
    let name_line = format!("name = \"{name}\"");
    let edits = [("name = \"reach-pillar\"", name_line.as_str()), ("duration = 16.0", "duration = 600.0")];
    scenario_copy("reach-pillar.toml", &dir.path(file), &edits);
}

fn spawn(cwd: &Path, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn wholearm")
}

/// Waits until one of `logs` exists and has grown since it first appeared (the run is ticking), and returns it.
/// Kills the child and panics after two minutes: the run never started.
fn wait_for_ticking(child: &mut Child, logs: &[std::path::PathBuf]) -> std::path::PathBuf {
    let start = Instant::now();
    let mut first: Option<(std::path::PathBuf, u64)> = None;
    while start.elapsed() < Duration::from_secs(120) {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("wholearm ended before the signal: {status}");
        }
        for log in logs {
            let Ok(meta) = std::fs::metadata(log) else { continue };
            match &first {
                None => first = Some((log.clone(), meta.len())),
                Some((p, len)) if p == log && meta.len() > *len => return log.clone(),
                _ => {}
            }
        }
        std::thread::sleep(Duration::from_millis(50));
        // A writer that buffers longer than this is still ticking; signal anyway rather than wait forever.
        if let Some((log, _)) = first.as_ref().filter(|_| start.elapsed() > Duration::from_secs(60)) {
            return log.clone();
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    panic!("no log appeared among {logs:?}");
}

fn signal(child: &Child, name: &str) {
    let status = Command::new("kill").args([&format!("-{name}"), &child.id().to_string()]).status().unwrap();
    assert!(status.success(), "kill -{name}");
}

/// Waits for the process; its exit code (None if the signal killed it) and stderr.
fn finish(child: Child) -> (Option<i32>, String) {
    let out = child.wait_with_output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn assert_finished_log(path: &Path) {
    let log = wholearm::log::read::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(log.finished, "{}: no summary section: the log was not finished", path.display());
    assert!(log.truncated.is_none(), "{}: {:?}", path.display(), log.truncated);
    assert!(!log.messages.is_empty());
}

fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

#[test]
fn the_stop_signals_end_a_run_with_its_log_finished_and_its_summary_interrupted() {
    let t = TempDir::new("signal-run");
    long_reach(&t, "in/long.toml", "long");
    std::fs::create_dir_all(t.path("cwd")).unwrap();
    // SIGTERM (scancel, a time limit), SIGHUP, a scheduler's early warning (sbatch --signal=USR1@60) and a CPU-time
    // limit (SIGXCPU): each is a stop, not a kill.
    for sig in ["TERM", "HUP", "USR1", "USR2", "XCPU"] {
        let out = t.path(&format!("out-{sig}"));
        let mut child = spawn(&t.path("cwd"), &["run", &t.str("in/long.toml"), "--out", out.to_str().unwrap()]);
        wait_for_ticking(&mut child, &[out.join("log.mcap")]);
        signal(&child, sig);
        let (code, err) = finish(child);
        assert_eq!(code, Some(130), "SIG{sig}: {err}");
        assert_finished_log(&out.join("log.mcap"));
        let summary = json(&out.join("summary.json"));
        assert_eq!(summary["verdict"], "interrupted", "SIG{sig}");
        assert!(summary["ticks"].as_u64().unwrap() < 300_000, "SIG{sig}: the run was not cut short");
    }
}

#[test]
fn sigterm_ends_a_sweep_with_a_partial_report_listing_what_did_not_run() {
    let t = TempDir::new("signal-sweep");
    let names = ["long-a", "long-b", "long-c"];
    for n in names {
        long_reach(&t, &format!("in/{n}.toml"), n);
    }
    std::fs::create_dir_all(t.path("cwd")).unwrap();
    let report = t.path("o/sweep");
    let mut child =
        spawn(&t.path("cwd"), &["sweep", &t.str("in"), "--threads", "1", "--out", report.to_str().unwrap()]);
    let logs: Vec<_> = names.iter().map(|n| t.path(&format!("o/runs/{n}/log.mcap"))).collect();
    let running = wait_for_ticking(&mut child, &logs);
    signal(&child, "TERM");
    let (code, err) = finish(child);
    assert_eq!(code, Some(130), "{err}");
    let r = json(&report.with_extension("json"));
    assert_eq!(r["interrupted"], true);
    let runs = r["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 1, "one worker: one run started: {runs:?}");
    assert_eq!(runs[0]["verdict"], "interrupted");
    let ran = runs[0]["scenario"].as_str().unwrap();
    assert_eq!(running, t.path(&format!("o/runs/{ran}/log.mcap")));
    let mut not_run: Vec<&str> = r["not_run"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    not_run.sort();
    let expected: Vec<&str> = names.iter().copied().filter(|n| *n != ran).collect();
    assert_eq!(not_run, expected);
    assert_finished_log(&running);
    assert_eq!(json(&running.with_file_name("summary.json"))["verdict"], "interrupted");
    let md = std::fs::read_to_string(report.with_extension("md")).unwrap();
    assert!(md.contains("INTERRUPTED") && expected.iter().all(|n| md.contains(n)), "{md}");
}
