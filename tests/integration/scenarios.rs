//! Claims about scenarios and offline runs: every shipped scenario loads and, run with the physics check, meets its
//! criteria (the expected failure fails safely and is reported as such); the physics check catches a plan that
//! collides; families expand into reproducible instances inside their ranges; shards partition a sweep; bad files
//! name the file, line, field and value; `wholearm run` writes its summary and exits by verdict.

use std::path::Path;

use wholearm::run::{Summary, run};
use wholearm::scenario::{Expect, Scenario, instances};
use wholearm::sweep;

fn run_file(path: &str) -> Summary {
    let s = Scenario::from_file(path).unwrap_or_else(|e| panic!("{e}"));
    run(&s).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn check(path: &str) -> Summary {
    let summary = run_file(path);
    let failed: Vec<_> = summary.criteria.iter().filter(|c| !c.pass).map(|c| (c.name, c.value, c.limit)).collect();
    assert!(!summary.unexpected, "{path}: {} with {failed:?}", summary.verdict);
    // Whatever the goal, a run is always safe.
    for c in summary.criteria.iter().filter(|c| c.kind == "safety") {
        assert!(c.pass, "{path}: safety criterion {} = {} (limit {})", c.name, c.value, c.limit);
    }
    assert_eq!(summary.limit_violations + summary.non_finite, 0);
    summary
}

#[test]
fn grasp_cylinder() {
    let s = check("scenarios/grasp-cylinder.toml");
    assert!(s.object_rise.unwrap() >= 0.03 && s.held_for.unwrap() >= 1.5, "{s:?}");
    let names: Vec<_> = s.phases.iter().map(|p| p.name).collect();
    assert_eq!(names, ["approach", "wrap", "settle", "lift", "hold", "done"]);
}

#[test]
fn grasp_sphere() {
    check("scenarios/grasp-sphere.toml");
}

#[test]
fn grasp_box() {
    check("scenarios/grasp-box.toml");
}

#[test]
fn hole_straight() {
    let s = check("scenarios/hole-straight.toml");
    assert!(s.max_depth.unwrap() >= 0.075);
}

#[test]
fn hole_narrow() {
    check("scenarios/hole-narrow.toml");
}

#[test]
fn tunnel_bent() {
    check("scenarios/tunnel-bent.toml");
}

#[test]
fn reach_pillar() {
    let s = check("scenarios/reach-pillar.toml");
    assert!(s.final_tip_error.unwrap() < 0.005);
    // The pillar constrained the motion: the arm came within the influence distance of it.
    assert!(s.min_clearance.unwrap() < 0.02);
}

#[test]
fn unreachable_target_fails_safely_as_expected() {
    let s = check("scenarios/reach-unreachable.toml");
    assert_eq!(s.verdict, "expected failure");
    assert!(s.criteria.iter().any(|c| c.kind == "goal" && !c.pass));
}

#[test]
fn family_instances_run() {
    for path in ["scenarios/grasp-family.toml", "scenarios/hole-family.toml"] {
        let all = instances(path).unwrap();
        for s in all.iter().take(2) {
            let summary = run(s).unwrap();
            assert!(summary.criteria.iter().filter(|c| c.kind == "safety").all(|c| c.pass), "{}", s.name);
        }
    }
}

/// The same plan with the controller blind to the pillar drives the arm through it: the physics scene reports
/// the penetration (so the check can fail), and names the obstacle.
#[test]
fn physics_check_catches_a_colliding_plan() {
    let s = run_file("tests/fixtures/collide-blind.toml");
    let pen = s.criteria.iter().find(|c| c.name == "max_penetration").unwrap();
    assert!(!pen.pass && s.max_penetration > 0.02, "{s:?}");
    assert_eq!(s.penetrated.as_deref(), Some("pillar"));
    assert!(s.unexpected, "an unsafe run is never an expected failure");
}

#[test]
fn families_are_reproducible_and_inside_their_ranges() {
    let a = instances("scenarios/grasp-family.toml").unwrap();
    let b = instances("scenarios/grasp-family.toml").unwrap();
    assert_eq!(a.len(), 12);
    let radius = |s: &Scenario| match &s.objects[0].body.shape {
        wholearm::world::ObstacleShape::Cylinder { radius, .. } => *radius,
        other => panic!("{other:?}"),
    };
    let radii: Vec<f64> = a.iter().map(radius).collect();
    assert_eq!(radii, b.iter().map(radius).collect::<Vec<_>>());
    assert!(radii.iter().all(|r| (0.09..=0.105).contains(r)), "{radii:?}");
    assert!(radii.windows(2).any(|w| w[0] != w[1]));
    assert!(a.iter().all(|s| s.family_name.as_deref() == Some("grasp-family") && s.expect == Expect::Pass));
    assert_eq!(a[3].name, "grasp-family#3");
}

#[test]
fn shards_partition_the_sweep() {
    let all: Vec<String> = sweep::jobs(Path::new("scenarios")).unwrap().into_iter().map(|j| j.scenario.name).collect();
    let mut seen = Vec::new();
    for k in 1..=3 {
        let part = sweep::shard(sweep::jobs(Path::new("scenarios")).unwrap(), k, 3);
        seen.extend(part.into_iter().map(|j| j.scenario.name));
    }
    seen.sort();
    let mut expected = all.clone();
    expected.sort();
    assert_eq!(seen, expected, "shards must cover every job exactly once");
    assert!(all.len() >= 8 + 24);
}

#[test]
fn bad_scenario_files_name_file_line_field_value() {
    let text = std::fs::read_to_string("scenarios/grasp-cylinder.toml").unwrap();
    let dir = std::env::temp_dir().join(format!("wholearm-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy("scenarios/robots/octarm.toml", dir.join("octarm.toml")).unwrap();
    let text = text.replace("robots/octarm.toml", "octarm.toml");
    let cases = [
        ("radius = 0.09", "radius = -0.09", "objects[0].radius = -0.09"),
        ("mass = 0.3", "mass = 0.0", "objects[0].mass = 0.0"),
        ("object = \"can\"", "object = \"kettle\"", "task.object = \"kettle\""),
        ("sections = 2 ", "sections = 3 ", "task.sections = 3"),
        ("shape = \"cylinder\"", "shape = \"torus\"", "objects[0].shape = \"torus\""),
        ("duration = 14.0", "duration = -1.0", "duration = -1.0"),
    ];
    for (from, to, expected) in cases {
        assert!(text.contains(from), "{from}");
        let path = dir.join("bad.toml");
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
        let e = Scenario::from_file(&path).unwrap_err().to_string();
        let line = text.lines().position(|l| l.starts_with(from.trim())).unwrap() + 1;
        let prefix = format!("{}:{line}: ", path.display());
        assert!(e.starts_with(&prefix) && e.contains(expected), "{e}\nexpected {prefix}… {expected}");
    }
    std::fs::write(dir.join("bad.toml"), text.replace("[task]", "[task]\nspeed = 0.1")).unwrap();
    let e = Scenario::from_file(dir.join("bad.toml")).unwrap_err().to_string();
    assert!(e.contains("task.speed") && e.contains("does not apply"), "{e}");
    std::fs::write(dir.join("bad.toml"), text.replace("mass = 0.3", "mass = \"heavy\"")).unwrap();
    let e = Scenario::from_file(dir.join("bad.toml")).unwrap_err().to_string();
    assert!(e.contains("bad.toml:") && !e.contains('\n'), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn run_command_writes_summary_and_exits_by_verdict() {
    let out = std::env::temp_dir().join(format!("wholearm-run-{}", std::process::id()));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .args(["run", "scenarios/reach-unreachable.toml", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(status.status.code(), Some(0), "{}", String::from_utf8_lossy(&status.stderr));
    let text = String::from_utf8(status.stdout).unwrap();
    assert!(text.contains("expected failure") && text.contains("real time"), "{text}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["verdict"], "expected failure");
    assert_eq!(summary["limit_violations"], 0);
    // An unsafe run is unexpected: exit code 3.
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .args(["run", "tests/fixtures/collide-blind.toml", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(status.status.code(), Some(3));
    std::fs::remove_dir_all(&out).ok();
}
