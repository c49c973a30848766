//! Claims: `wholearm fk` and `wholearm ik` print the documented JSON, agree with the library and with each other,
//! list violated limits, and reject wrong input with a non-zero exit and a one-line error.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

use crate::common::ROBOTS;

fn wholearm(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_wholearm")).args(args).output().expect("run wholearm");
    (out.status.code().unwrap_or(-1), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
}

fn json(args: &[&str]) -> Value {
    let (code, out, err) = wholearm(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

#[test]
fn fk_of_a_shape_has_the_documented_fields() {
    let v = json(&["fk", "--robot", ROBOTS[0], "--shape", "0.35,2,0;0.3,3,1.5", "--samples", "4"]);
    let sections = v["sections"].as_array().unwrap();
    assert_eq!(sections.len(), 2);
    assert!((sections[1]["kappa"].as_f64().unwrap() - 3.0).abs() < 1e-12);
    assert!((sections[1]["phi"].as_f64().unwrap() - 1.5).abs() < 1e-12);
    assert_eq!(numbers(&v["tip"]["position"]).len(), 3);
    let rot = v["tip"]["rotation"].as_array().unwrap();
    assert_eq!(rot.len(), 3);
    assert_eq!(v["backbone"].as_array().unwrap().len(), 9);
    assert_eq!(v["kind"], "lengths");
    assert_eq!(v["limits_violated"].as_array().unwrap().len(), 0);
    // The backbone ends at the tip.
    let last = numbers(&v["backbone"].as_array().unwrap()[8]);
    assert_eq!(last, numbers(&v["tip"]["position"]));
}

#[test]
fn ik_then_fk_returns_the_shape() {
    for (path, shape, flag) in
        [(ROBOTS[0], "0.3,4,-1;0.4,2,2.5", "--lengths"), (ROBOTS[1], "0.38,2,0.5;0.3,0,0;0.3,4,-2", "--pressures")]
    {
        let ik = json(&["ik", "--robot", path, "--shape", shape]);
        let q: Vec<String> = numbers(&ik["actuators"]).iter().map(|x| format!("{x:e}")).collect();
        let fk = json(&["fk", "--robot", path, flag, &q.join(",")]);
        let expected: Vec<Vec<f64>> =
            shape.split(';').map(|s| s.split(',').map(|x| x.parse().unwrap()).collect()).collect();
        for (sec, want) in fk["sections"].as_array().unwrap().iter().zip(expected) {
            assert!((sec["s"].as_f64().unwrap() - want[0]).abs() < 1e-9, "{sec} vs {want:?}");
            assert!((sec["kappa"].as_f64().unwrap() - want[1]).abs() < 1e-7, "{sec} vs {want:?}");
            if want[1] > 0.0 {
                assert!((sec["phi"].as_f64().unwrap() - want[2]).abs() < 1e-7, "{sec} vs {want:?}");
            }
        }
    }
}

#[test]
fn shapes_outside_limits_are_computed_and_listed() {
    let v = json(&["ik", "--robot", ROBOTS[0], "--shape", "0.5,0,0;0.3,7,0"]);
    assert_eq!(numbers(&v["actuators"]).len(), 6);
    let limits: Vec<String> =
        v["limits_violated"].as_array().unwrap().iter().map(|l| l["limit"].as_str().unwrap().to_string()).collect();
    assert!(limits.contains(&"section_length".to_string()) && limits.contains(&"curvature".to_string()), "{v}");
}

#[test]
fn wrong_input_is_a_one_line_error() {
    let cases: [&[&str]; 14] = [
        &["fk", "--robot", ROBOTS[1], "--lengths", "1,2,3"],
        &["fk", "--robot", ROBOTS[0], "--lengths", "0.3,0.3,NaN,0.6,0.6,0.6"],
        &["run", "no/such/scenario.toml"],
        &["run", ROBOTS[0]],
        &["sweep", "scenarios", "--shard", "3/2"],
        &["sweep", "scenarios", "--shard", "0/2"],
        &["soak", "--ticks", "0"],
        &["review", ROBOTS[0]],
        &["fk", "--robot", ROBOTS[0], "--lengths", "0.3,0.3"],
        &["fk", "--robot", ROBOTS[0], "--lengths", "0.3,0.3,x,0.6,0.6,0.6"],
        &["fk", "--robot", "no/such/robot.toml", "--shape", "0.3,0,0"],
        &["ik", "--robot", ROBOTS[0], "--shape", "0.35,30,0;0.3,0,0"],
        &["ik", "--robot", ROBOTS[0], "--shape", "0.35,3"],
        &["fk", "--robot", ROBOTS[1], "--pressures", "1e5,1e5,1e5,1e5,1e5,1e5,1e5,1e5,9e5"],
    ];
    for args in cases {
        let (code, out, err) = wholearm(args);
        assert_eq!(code, 1, "{args:?}: {out}{err}");
        assert!(out.is_empty(), "{args:?} printed {out}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{err}");
    }
    // Usage errors come from clap with exit code 2.
    for args in [&["fk", "--robot", ROBOTS[0]][..], &["soak", "--ticks", "many"], &["run"], &["frobnicate"]] {
        let (code, _, _) = wholearm(args);
        assert_eq!(code, 2, "{args:?}");
    }
}

#[test]
fn a_short_soak_keeps_every_guarantee() {
    let (code, out, err) = wholearm(&["soak", "--ticks", "20000", "--seed", "7"]);
    assert_eq!(code, 0, "{out}{err}");
    for line in [
        "limit violations          0",
        "non-finite rates          0",
        "panics                    0",
        "verdict                   clean",
    ] {
        assert!(out.contains(line), "{line}\n{out}");
    }
    // The soak reaches the bad paths it is there for.
    assert!(out.contains("non_finite_measurement") && out.contains("outside_travel"), "{out}");
}

/// A task the planner refuses ends the run before the arm moves, with the reason said once on one line and exit 1.
#[test]
fn a_task_that_cannot_be_done_is_refused_once_with_its_reason() {
    let root = std::env::current_dir().unwrap();
    let text = std::fs::read_to_string("scenarios/hole-straight.toml").unwrap();
    let robots = root.join("scenarios/robots/");
    let text = text.replace("robots/", robots.to_str().unwrap()).replace("depth = 0.08", "depth = 5.0");
    assert!(text.contains("depth = 5.0"), "the shipped hole's depth line changed");
    let dir = std::env::temp_dir().join(format!("wholearm-cannot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("too-deep.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let (code, _, err) = wholearm(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.matches("cannot do:").count(), 1, "{err}");
    assert!(err.contains("beyond the end of tunnel") && err.trim_end().lines().count() == 1, "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Every command's help ends with the exit codes, the signals included.
#[test]
fn every_help_lists_the_exit_codes() {
    for cmd in [&[][..], &["run"], &["sweep"], &["merge"], &["bench"], &["soak"], &["review"], &["fk"], &["ik"]] {
        let mut args = cmd.to_vec();
        args.push("--help");
        let (code, out, err) = wholearm(&args);
        assert_eq!(code, 0, "{args:?}: {err}");
        for needle in ["Exit codes:", "  3 ", "  130 ", "SIGTERM", "SIGHUP"] {
            assert!(out.contains(needle), "{args:?} --help lacks {needle:?}:\n{out}");
        }
    }
    // merge --out says its default once (clap's "[default: ...]"), not again in its text.
    let (_, out, _) = wholearm(&["merge", "--help"]);
    assert_eq!(out.matches("results/sweep").count(), 1, "{out}");
    // sweep's help says where the runs go.
    let (_, out, _) = wholearm(&["sweep", "--help"]);
    assert!(out.contains("runs/<scenario>/"), "{out}");
}

/// Outside the repository, `bench` and `soak` still find the shipped robots (the path baked in at build time).
#[test]
fn bench_and_soak_find_the_shipped_robots_outside_the_repository() {
    let t = crate::common::TempDir::new("robots-elsewhere");
    let (code, out, err) = crate::common::wholearm_in(&t.0, &["soak", "--ticks", "2000", "--seed", "3"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("verdict                   clean"), "{out}");
    let (code, out, err) = crate::common::wholearm_in(&t.0, &["bench", "--ticks", "20", "--only", "/0"]);
    assert_eq!(code, 0, "{out}{err}");
    let v: Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert!(!v["rows"].as_array().unwrap().is_empty(), "{out}");
    // A directory that does not exist is named in the error.
    let (code, _, err) = crate::common::wholearm_in(&t.0, &["soak", "--ticks", "1000", "--robots", "nowhere"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("--robots") && err.contains("nowhere"), "{err}");
}

/// A family file runs one instance at a time: without --instance it is an error that says how to choose; with it
/// the run says which instance ran and the values it drew.
#[test]
fn a_family_instance_runs_alone_and_says_which() {
    let t = crate::common::TempDir::new("instance");
    let file = t.path("fam.toml");
    crate::common::scenario_copy(
        "reach-pillar.toml",
        &file,
        &[("name = \"reach-pillar\"", "name = \"fam\""), ("duration = 16.0", "duration = 0.2\nexpect = \"fail\"")],
    );
    let mut text = std::fs::read_to_string(&file).unwrap();
    text.push_str("\n[family]\ncount = 4\nseed = 3\n\n[family.vary]\n\"task.position[0]\" = [0.42, 0.44]\n");
    std::fs::write(&file, text).unwrap();
    let f = file.to_str().unwrap();
    let out_dir = t.str("out");

    let (code, out, err) = wholearm(&["run", f, "--out", &out_dir]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains("family of 4 instances") && err.contains("--instance K"), "{err}");
    assert!(!t.path("out/summary.json").exists(), "nothing ran");

    let (code, out, err) = wholearm(&["run", f, "--instance", "2", "--out", &out_dir]);
    assert_eq!(code, 0, "{out}{err}");
    let drawn = wholearm::scenario::instance(&file, 2).unwrap();
    let (k, values) = drawn.instance.clone().unwrap();
    assert_eq!((k, values.len()), (2, 1));
    let line = format!("instance 2 of family fam ({f}): task.position[0] = {:.6}", values[0].1);
    assert!(out.lines().next() == Some(line.as_str()), "expected {line:?} first in\n{out}");
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(t.path("out/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["scenario"], "fam#2");
    // The instance's target is the drawn one, not the base file's.
    match drawn.task {
        wholearm::scenario::Task::Reach { position, .. } => assert_eq!(position.x, values[0].1),
        ref other => panic!("{other:?}"),
    }
    assert_ne!(values[0].1, 0.432);

    for (k, says) in [("4", "instances 0 to 3"), ("0", "")] {
        let plain = t.str("plain.toml");
        if k == "0" {
            crate::common::scenario_copy("reach-pillar.toml", Path::new(&plain), &[]);
        }
        let target = if k == "0" { plain.as_str() } else { f };
        let (code, _, err) = wholearm(&["run", target, "--instance", k, "--no-log", "--out", &out_dir]);
        assert_eq!(code, 1, "{err}");
        assert!(err.contains(&format!("--instance {k}")) && err.contains(says), "{err}");
        if k == "0" {
            assert!(err.contains("declares no [family]"), "{err}");
        }
    }
}
