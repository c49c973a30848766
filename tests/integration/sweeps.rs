//! Claims about `wholearm sweep` and `wholearm merge` (the binary, run in a temp directory): a sweep takes files as
//! well as directories and writes every run beside its report; two scenarios that would share a run directory, and
//! a name that is a path, are refused before anything runs; a report carries its shard, its files' hashes and its
//! jobs, and `merge` refuses missing, duplicated and mismatched shards with exit 1, naming them.

use serde_json::Value;

use crate::common::{TempDir, scenario_copy, wholearm_in};

/// A short reach (0.2 s, expected to fail its goal, safely) named `name` at `dir/file`; a family of `count`
/// instances if given.
fn reach(dir: &TempDir, file: &str, name: &str, family: Option<usize>) {
    let path = dir.path(file);
    let name_line = format!("name = \"{name}\"");
    let edits =
        [("name = \"reach-pillar\"", name_line.as_str()), ("duration = 16.0", "duration = 0.2\nexpect = \"fail\"")];
    scenario_copy("reach-pillar.toml", &path, &edits);
    if let Some(count) = family {
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str(&format!(
            "\n[family]\ncount = {count}\nseed = 3\nmin_success = 0.0\n\n[family.vary]\n\"task.position[0]\" = [0.42, 0.44]\n"
        ));
        std::fs::write(&path, text).unwrap();
    }
}

fn report(path: &std::path::Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

#[test]
fn two_files_with_one_name_are_refused_before_anything_runs() {
    let t = TempDir::new("same-name");
    reach(&t, "in/a.toml", "reach-twice", None);
    reach(&t, "in/b.toml", "reach-twice", None);
    std::fs::create_dir_all(t.path("cwd")).unwrap();
    let (code, out, err) =
        wholearm_in(&t.path("cwd"), &["sweep", &t.str("in"), "--threads", "2", "--out", &t.str("o/sweep")]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains("a.toml") && err.contains("b.toml") && err.contains("reach-twice"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    // Nothing ran: no run directory, no report, here or in the working directory.
    assert!(!t.path("o").exists() && !t.path("cwd/results").exists());

    // A family's directory counts too: family "fam" writes runs/fam/, as a stand-alone scenario "fam" would.
    std::fs::remove_dir_all(t.path("in")).unwrap();
    reach(&t, "in/a.toml", "fam", Some(2));
    reach(&t, "in/b.toml", "FAM", None);
    let (code, _, err) = wholearm_in(&t.path("cwd"), &["sweep", &t.str("in"), "--out", &t.str("o/sweep")]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("a.toml") && err.contains("b.toml") && err.contains("\"FAM\""), "{err}");
}

#[test]
fn a_name_that_is_a_path_is_refused() {
    let t = TempDir::new("name-path");
    std::fs::create_dir_all(t.path("cwd/results/runs")).unwrap();
    for name in ["..", "../../escaped", "a/b", "."] {
        reach(&t, "in/x.toml", name, None);
        for args in [vec!["run", "--no-log"], vec!["sweep"]] {
            let mut args: Vec<String> = args.into_iter().map(String::from).collect();
            args.push(t.str("in/x.toml"));
            let argv: Vec<&str> = args.iter().map(String::as_str).collect();
            let (code, out, err) = wholearm_in(&t.path("cwd"), &argv);
            assert_eq!(code, 1, "{name:?} {argv:?}: {out}{err}");
            assert!(err.contains("x.toml") && err.contains(&format!("name = {name:?}")), "{err}");
        }
    }
    // Nothing was written anywhere under the working directory.
    let written: Vec<_> = walk(&t.path("cwd")).into_iter().filter(|p| p.is_file()).collect();
    assert!(written.is_empty(), "{written:?}");
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut all = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            all.extend(walk(&p));
        }
        all.push(p);
    }
    all
}

#[test]
fn a_sweep_takes_files_and_writes_its_runs_beside_its_report() {
    let t = TempDir::new("sweep-files");
    reach(&t, "in/single.toml", "single", None);
    reach(&t, "in/fam.toml", "fam", Some(2));
    reach(&t, "in/other.toml", "not-given", None);
    std::fs::create_dir_all(t.path("cwd")).unwrap();
    let (code, out, err) = wholearm_in(
        &t.path("cwd"),
        &["sweep", &t.str("in/fam.toml"), &t.str("in/single.toml"), "--out", &t.str("o/sweep")],
    );
    assert_eq!(code, 0, "{out}{err}");
    let r = report(&t.path("o/sweep.json"));
    let names: Vec<&str> = r["runs"].as_array().unwrap().iter().map(|l| l["scenario"].as_str().unwrap()).collect();
    assert_eq!(names, ["fam#0", "fam#1", "single"], "files in the order given, the directory's other file not");
    assert_eq!(r["jobs"], 3);
    assert_eq!(r["inputs"].as_array().unwrap().len(), 2);
    assert_eq!(r["families"][0]["instances"], 2);
    for run in ["fam/0000-0099/0", "fam/0000-0099/1", "single"] {
        let summary = report(&t.path(&format!("o/runs/{run}/summary.json")));
        assert_eq!(summary["verdict"], "expected failure", "{run}");
        assert!(t.path(&format!("o/runs/{run}/log.mcap")).is_file());
    }
    assert!(t.path("o/plots/single.png").is_file());
    assert!(!t.path("cwd/results").exists(), "a sweep with --out writes nothing in the working directory");
    assert!(t.path("o/sweep.md").is_file());
}

#[test]
fn merge_refuses_missing_duplicated_and_mismatched_shards() {
    let t = TempDir::new("merge");
    reach(&t, "in/a.toml", "a", None);
    reach(&t, "in/fam.toml", "fam", Some(3));
    std::fs::create_dir_all(t.path("cwd")).unwrap();
    let cwd = t.path("cwd");
    let sweep = |shard: &str, out: &str| {
        let (code, o, e) = wholearm_in(&cwd, &["sweep", &t.str("in"), "--shard", shard, "--out", &t.str(out)]);
        assert_eq!(code, 0, "{shard}: {o}{e}");
        t.str(&format!("{out}.json"))
    };
    let (s12, s22, s13) = (sweep("1/2", "s/1-of-2"), sweep("2/2", "s/2-of-2"), sweep("1/3", "s/1-of-3"));
    let merge = |reports: &[&str]| {
        let mut args = vec!["merge"];
        args.extend_from_slice(reports);
        let out = t.str("m/merged");
        args.extend_from_slice(&["--out", &out]);
        wholearm_in(&cwd, &args)
    };

    let (code, out, err) = merge(&[&s22, &s12]);
    assert_eq!(code, 0, "{out}{err}");
    let m = report(&t.path("m/merged.json"));
    let names: Vec<&str> = m["runs"].as_array().unwrap().iter().map(|l| l["scenario"].as_str().unwrap()).collect();
    assert_eq!(names, ["a", "fam#0", "fam#1", "fam#2"], "the sweep's order, whatever the order of the shards");
    assert_eq!((m["families"][0]["runs"].as_u64(), m["families"][0]["instances"].as_u64()), (Some(3), Some(3)));
    let merged = t.str("m/merged.json");
    let kept = std::fs::read_to_string(&merged).unwrap();

    let refused = |reports: &[&str], says: &[&str]| {
        let (code, out, err) = merge(reports);
        assert_eq!(code, 1, "{reports:?}: {out}{err}");
        for s in says {
            assert!(err.contains(s), "{reports:?}: expected {s:?} in {err}");
        }
        assert_eq!(std::fs::read_to_string(&merged).unwrap(), kept, "a refused merge writes nothing");
    };
    refused(&[&s12], &["missing shard 2/2", &s12]);
    refused(&[&s12, &s12], &["given twice", &s12]);
    refused(&[&s12, &s13], &["shard of 3", &s12, &s13]);
    refused(&[&merged, &merged], &["given twice", &merged]);
    // Not a report at all, and one without end: refused by name, read only up to a bound.
    refused(&[&s12, "/dev/zero"], &["/dev/zero", "larger than"]);

    // The same split of other file contents.
    let text = std::fs::read_to_string(t.path("in/a.toml")).unwrap();
    std::fs::write(t.path("in/a.toml"), text.replace("duration = 0.2", "duration = 0.3")).unwrap();
    let changed = sweep("2/2", "s/2-of-2-changed");
    refused(&[&s12, &changed], &["different sweeps", "a.toml", &changed]);
}

/// A family of 0.2 s reaches that pass when their drawn tolerance is loose (about a third of them) and fail
/// otherwise, at `dir/file`.
fn tolerance_family(dir: &TempDir, file: &str, count: usize) {
    let path = dir.path(file);
    scenario_copy(
        "reach-pillar.toml",
        &path,
        &[("name = \"reach-pillar\"", "name = \"tol\""), ("duration = 16.0", "duration = 0.2")],
    );
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str(&format!(
        "\n[family]\ncount = {count}\nseed = 3\nmin_success = 0.0\n\n[family.vary]\n\"criteria.position_tolerance\" = \
         [0.001, 1.0]\n\"task.position[0]\" = [0.42, 0.44]\n"
    ));
    std::fs::write(&path, text).unwrap();
}

/// The index's rows as maps of its header's columns.
fn index(path: &std::path::Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines.map(|l| header.iter().map(|h| h.to_string()).zip(l.split(',').map(String::from)).collect()).collect()
}

#[test]
fn logs_are_kept_as_asked_and_the_index_lists_every_run() {
    let t = TempDir::new("sweep-logs");
    tolerance_family(&t, "in/tol.toml", 12);
    let cwd = t.path("");
    let (code, out, err) = wholearm_in(&cwd, &["sweep", &t.str("in"), "--logs", "failed", "--out", &t.str("f/sweep")]);
    assert_eq!(code, 0, "{out}{err}");
    let rows = index(&t.path("f/sweep.csv"));
    assert_eq!(rows.len(), 12);
    let passed = rows.iter().filter(|r| r["passed"] == "true").count();
    assert!(passed > 0 && passed < 12, "the family mixes passes and failures: {passed} of 12");
    // Not on a terminal (a cluster job's output file), the sweep says how far it is, every twentieth of its runs.
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("sweep: ")).collect();
    assert_eq!(lines.len(), 12, "{err}");
    assert!(lines[11].starts_with(&format!("sweep: 12/12 runs done, {} not passed, ", 12 - passed)), "{err}");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r["dir"], format!("runs/tol/0000-0099/{k}"));
        let dir = t.path(&format!("f/{}", r["dir"]));
        assert!(dir.join("summary.json").is_file(), "{r:?}");
        let failed = r["passed"] == "false";
        assert_eq!(r["log"], failed.to_string(), "{r:?}");
        assert_eq!(dir.join("log.mcap").is_file(), failed, "{r:?}");
        assert_eq!(dir.join("overview.png").is_file(), failed, "{r:?}");
        assert_eq!(r["failed"].is_empty(), !failed, "{r:?}");
        assert!(r["drawn"].starts_with("criteria.position_tolerance="), "{r:?}");
    }
    // The contact sheet: a tile per run in the report's order, row by row (4 to a row), framed green for a pass and
    // red for a failure; a passed run kept no log, so its tile is grey inside.
    let sheet = image::open(t.path("f/plots/contact-sheet.png")).unwrap().to_rgb8();
    let (cell, tile) = (wholearm::render::SHEET_CELL, wholearm::render::TILE);
    assert_eq!(sheet.dimensions(), (4 * cell.0, 3 * cell.1));
    for (k, r) in rows.iter().enumerate() {
        let (x, y) = ((k % 4) as u32 * cell.0, (k / 4) as u32 * cell.1);
        let frame = if r["passed"] == "true" { [40, 160, 60] } else { [210, 40, 40] };
        assert_eq!(sheet.get_pixel(x + 1, y + tile.1 / 2).0, frame, "tile {k}: {r:?}");
        let inside = sheet.get_pixel(x + cell.0 / 2 + 25, y + tile.1 / 2 - 30).0;
        assert_eq!(inside == [225, 225, 225], r["log"] == "false", "tile {k}: {inside:?}, {r:?}");
    }
    // The family's rate against each drawn field and the pair, and its interval and failures in the report.
    for plot in [
        "rate-criteria-position_tolerance.png",
        "rate-task-position-0.png",
        "rate-criteria-position_tolerance-task-position-0.png",
    ] {
        assert!(t.path(&format!("f/plots/tol/{plot}")).is_file(), "{plot}");
    }
    let r = report(&t.path("f/sweep.json"));
    let fam = &r["families"][0];
    let (lo, hi) = (fam["interval"][0].as_f64().unwrap(), fam["interval"][1].as_f64().unwrap());
    let rate = fam["success_rate"].as_f64().unwrap();
    assert!(lo < rate && rate < hi, "{fam}");
    assert_eq!(fam["failures"][0][0], "final_position_error", "{fam}");
    assert_eq!(fam["failures"][0][1].as_u64(), Some(12 - passed as u64));
    assert!(r["build"].as_str().unwrap().contains(wholearm::outcome::BUILD_COMMIT), "{}", r["build"]);

    let (code, out, err) = wholearm_in(&cwd, &["sweep", &t.str("in"), "--logs", "none", "--out", &t.str("n/sweep")]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(index(&t.path("n/sweep.csv")).iter().all(|r| r["log"] == "false"));
    assert!(t.path("n/plots/contact-sheet.png").is_file(), "a sheet of runs without logs");
    let logs: Vec<_> = walk(&t.path("n"))
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "mcap" || e == "png") && !p.starts_with(t.path("n/plots")))
        .collect();
    assert!(logs.is_empty(), "{logs:?}");

    // The two sweeps agree run for run (logs or not), and a changed run is named.
    let (code, out, err) = wholearm_in(&cwd, &["compare", &t.str("f/sweep.json"), &t.str("n/sweep.json"), "--same"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("12 runs in both; 0 changed verdict, 0 changed measurements only."), "{out}");
    let mut edited = report(&t.path("n/sweep.json"));
    let flipped = edited["runs"][3]["passed"].as_bool().unwrap();
    edited["runs"][3]["passed"] = Value::Bool(!flipped);
    edited["runs"][3]["verdict"] = Value::String("edited".into());
    edited["runs"][5]["max_penetration"] = Value::from(0.5);
    std::fs::write(t.path("e.json"), edited.to_string()).unwrap();
    let (code, out, err) = wholearm_in(
        &cwd,
        &[
            "compare",
            &t.str("f/sweep.json"),
            &t.path("e.json").display().to_string(),
            "--same",
            "--out",
            &t.str("c/cmp"),
        ],
    );
    assert_eq!(code, 3, "{out}{err}");
    assert!(
        out.contains("| tol#3 |")
            && out.contains("| edited |")
            && out.contains("| tol#5 |")
            && out.contains("max_penetration"),
        "{out}"
    );
    assert!(t.path("c/cmp.md").is_file() && t.path("c/cmp.json").is_file());
    let (code, _, _) = wholearm_in(&cwd, &["compare", &t.str("f/sweep.json"), &t.path("e.json").display().to_string()]);
    assert_eq!(code, 0, "without --same a comparison is a report, not a check");
}
