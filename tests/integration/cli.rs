//! Claims: `wholearm fk` and `wholearm ik` print the documented JSON, agree with the library and with each other,
//! list violated limits, and reject wrong input with a non-zero exit and a one-line error.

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
