//! Claims about provenance: every run's summary and MCAP log record what produced it (the build, the scenario
//! and robot files' text, the family instance and its drawn values, the seeds, the resolved configuration), an
//! MCAP reader that is not ours finds them in the log, and `wholearm run --from LOG` reruns exactly what the log
//! recorded from the log alone.

use serde_json::Value;

use crate::common::{TempDir, wholearm_in};

/// A family of short reaches in `t`'s `in/`: the scenario `in/tol.toml`, its robot in `in/arm/r.toml` (relative).
fn family(t: &TempDir) -> (String, String) {
    let robot = std::fs::read_to_string("scenarios/robots/air-octor.toml").unwrap();
    let mut text = std::fs::read_to_string("scenarios/reach-pillar.toml").unwrap();
    for (from, to) in [
        ("robot = \"robots/air-octor.toml\"", "robot = \"arm/r.toml\""),
        ("duration = 16.0", "duration = 0.3"),
        ("name = \"reach-pillar\"", "name = \"tol\""),
    ] {
        assert!(text.contains(from), "reach-pillar.toml no longer has {from:?}");
        text = text.replacen(from, to, 1);
    }
    text.push_str(
        "\n[family]\ncount = 4\nseed = 11\nmin_success = 0.0\n\n[family.vary]\n\"criteria.position_tolerance\" = \
         [0.001, 1.0]\n\"task.position[0]\" = [0.42, 0.44]\n",
    );
    std::fs::create_dir_all(t.path("in/arm")).unwrap();
    std::fs::write(t.path("in/tol.toml"), &text).unwrap();
    std::fs::write(t.path("in/arm/r.toml"), &robot).unwrap();
    (text, robot)
}

fn json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// The summary without what depends on the machine's speed (timings, the planner's time).
fn untimed(mut s: Value) -> Value {
    let m = s.as_object_mut().unwrap();
    for k in ["wall_time", "speedup", "tick_us", "physics_us", "plan_search"] {
        m.remove(k);
    }
    s
}

#[test]
fn a_log_records_what_produced_it_and_reruns_it_exactly() {
    let t = TempDir::new("provenance");
    let (text, robot) = family(&t);
    let cwd = t.path("");
    let (code, out, err) = wholearm_in(&cwd, &["run", &t.str("in/tol.toml"), "--instance", "2", "--out", &t.str("a")]);
    assert!(code == 0 || code == 3, "{out}{err}");
    let summary = json(&t.path("a/summary.json"));
    let p = &summary["provenance"];
    assert_eq!(p["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(p["commit"], wholearm::outcome::BUILD_COMMIT);
    assert_ne!(p["commit"], "", "{p}");
    assert_eq!((p["scenario_text"].as_str(), p["robot_text"].as_str()), (Some(&text[..]), Some(&robot[..])));
    assert_eq!(
        (p["robot_file"].as_str(), p["family"].as_str(), p["instance"].as_u64()),
        (Some("arm/r.toml"), Some("tol"), Some(2))
    );
    let drawn = p["drawn"].as_array().unwrap();
    assert_eq!(drawn.len(), 2);
    assert_eq!(drawn[0][0], "criteria.position_tolerance");
    assert_eq!(p["seeds"]["family.seed"], 11);
    let as_run = p["instance_toml"].as_str().unwrap();
    assert!(!as_run.contains("[family]") && as_run.contains("position_tolerance"), "{as_run}");
    assert!(p["controller"].as_str().unwrap().starts_with("ControllerConfig {"), "{p}");

    // The MCAP crate's own record reader, not ours, finds the metadata and the attachments.
    let bytes = std::fs::read(t.path("a/log.mcap")).unwrap();
    let (mut metadata, mut attachments) = (None, std::collections::BTreeMap::new());
    for record in mcap::read::LinearReader::new(&bytes).unwrap() {
        match record.unwrap() {
            mcap::records::Record::Metadata(m) if m.name == "wholearm" => metadata = Some(m.metadata),
            mcap::records::Record::Attachment { header, data, .. } => {
                attachments.insert(header.name, String::from_utf8(data.into_owned()).unwrap());
            }
            _ => {}
        }
    }
    let metadata = metadata.expect("a 'wholearm' metadata record");
    assert_eq!(metadata["commit"], wholearm::outcome::BUILD_COMMIT);
    assert_eq!((metadata["instance"].as_str(), metadata["family"].as_str()), ("2", "tol"));
    assert_eq!(metadata["robot_file"], "arm/r.toml");
    assert!(metadata["drawn"].contains("criteria.position_tolerance"), "{metadata:?}");
    assert_eq!(attachments["scenario.toml"], text);
    assert_eq!(attachments["robot.toml"], robot);
    assert_eq!(attachments["instance.toml"], as_run);

    // The files gone, the log alone reruns the same instance: the same summary, timings aside.
    std::fs::remove_dir_all(t.path("in")).unwrap();
    let (code, out, err) = wholearm_in(&cwd, &["run", "--from", &t.str("a/log.mcap")]);
    assert!(code == 0 || code == 3, "{out}{err}");
    assert!(out.contains("rerun of") && out.contains("instance 2"), "{out}");
    let rerun = json(&t.path("a/rerun/summary.json"));
    assert_eq!(untimed(rerun), untimed(summary));

    // A file that is not a log, and --from with a scenario, are refused by name.
    std::fs::write(t.path("not.mcap"), "hello").unwrap();
    let (code, _, err) = wholearm_in(&cwd, &["run", "--from", &t.str("not.mcap")]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("not.mcap"), "{err}");
    let (code, _, err) = wholearm_in(&cwd, &["run", "x.toml", "--from", &t.str("a/log.mcap")]);
    assert_eq!(code, 2, "{err}");
}
