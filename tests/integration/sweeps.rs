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

    // A family instance's directory counts too: "fam#0" writes fam_0, as a stand-alone scenario "fam_0" would.
    std::fs::remove_dir_all(t.path("in")).unwrap();
    reach(&t, "in/a.toml", "fam", Some(2));
    reach(&t, "in/b.toml", "fam_1", None);
    let (code, _, err) = wholearm_in(&t.path("cwd"), &["sweep", &t.str("in"), "--out", &t.str("o/sweep")]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("\"fam#1\"") && err.contains("\"fam_1\""), "{err}");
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
    for run in ["fam_0", "fam_1", "single"] {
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
