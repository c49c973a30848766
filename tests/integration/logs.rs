//! Claims about the MCAP log of a run: it opens in an independent reader (the `mcap` crate) with the documented
//! channels, schemas and encodings; every message decodes with the schema embedded in the file; its values agree
//! with the run's summary; it is finished when the run ends in a panic or on Ctrl-C, and still readable up to the
//! cut when the process is killed outright, losing at most about a second of run; a full disk is one error with
//! its OS reason; "nothing near" is logged as NaN, not as a clearance of 0; sensor readings are logged once each and
//! reviewed (readings, dropouts, model error, the true against the measured tip error).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use wholearm::control::FaultSet;
use wholearm::control::telemetry::{FAULTS, MIN_CLEARANCE, NEAR_PAIRS};
use wholearm::log::messages::{contact, result, state, topic};
use wholearm::log::read::read;
use wholearm::run::{Cancel, run_logged, run_logged_with};
use wholearm::scenario::Scenario;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wholearm-logs-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The channels a run with sensors adds, with their schemas.
const SENSOR_CHANNELS: [(&str, &str); 2] =
    [("/sensors/tip", "sensortip.SensorTip"), ("/sensors/shape", "sensorshape.SensorShape")];

#[test]
fn log_has_the_channels_and_agrees_with_the_summary() {
    let dir = temp("agree");
    let path = dir.join("log.mcap");
    let mut scenario = Scenario::from_file("scenarios/grasp-cylinder.toml").unwrap();
    scenario.duration = 12.0; // approach, wrap (the can no longer an obstacle: nothing near), settle, lift
    let (summary, stats) = run_logged(&scenario, &path, &Cancel::new()).unwrap();
    assert_eq!(stats.dropped, 0);

    // An independent reader: the mcap crate, reading the raw records and the summary section.
    let data = std::fs::read(&path).unwrap();
    let mcap_summary = mcap::Summary::read(&data).unwrap().expect("a finished file has a summary section");
    let mut channels: BTreeMap<String, (String, String, String)> = BTreeMap::new();
    for ch in mcap_summary.channels.values() {
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        channels.insert(ch.topic.clone(), (schema.name.clone(), schema.encoding.clone(), ch.message_encoding.clone()));
    }
    let expected = [
        ("/controller/state", "controllerstate.ControllerState"),
        ("/controller/command", "commandstate.CommandState"),
        ("/robot/limits", "actuatorlimits.ActuatorLimits"),
        ("/scene/obstacles", "foxglove.SceneUpdate"),
        ("/scene/objects", "foxglove.SceneUpdate"),
        ("/scene/arm", "foxglove.SceneUpdate"),
        ("/scene/targets", "foxglove.SceneUpdate"),
        ("/tf", "foxglove.FrameTransforms"),
        ("/targets", "foxglove.PosesInFrame"),
        ("/tip_path", "foxglove.PosesInFrame"),
        ("/log", "foxglove.Log"),
        ("/run/result", "runresult.RunResult"),
        ("/physics/contact", "contactforces.ContactForces"),
    ];
    // The writer's and readers' constants are these topics (the names Foxglove layouts refer to), and only these;
    // the sensors' are in logs of runs with sensors only (this run has none).
    assert_eq!(topic::ALL.to_vec(), expected.iter().chain(&SENSOR_CHANNELS).map(|(t, _)| *t).collect::<Vec<_>>());
    assert_eq!(topic::SENSORS.to_vec(), SENSOR_CHANNELS.map(|(t, _)| t).to_vec());
    assert_eq!(channels.len(), expected.len(), "{channels:?}");
    for (topic, schema) in expected {
        let got = channels.get(topic).unwrap_or_else(|| panic!("no channel {topic}: {channels:?}"));
        assert_eq!((got.0.as_str(), got.1.as_str(), got.2.as_str()), (schema, "protobuf", "protobuf"), "{topic}");
    }
    let stats_counts = mcap_summary.stats.as_ref().unwrap();
    assert!(stats_counts.message_count > 0);

    // Every message decodes with its embedded schema.
    let log = read(&path).unwrap();
    assert!(log.finished && log.truncated.is_none());
    assert_eq!(log.messages.len() as u64, stats_counts.message_count);

    // Values against the summary.
    let states: Vec<_> = log.topic(topic::STATE).collect();
    assert_eq!(states.len(), summary.ticks);
    let max_pen = states.iter().filter_map(|m| m.f64(state::PENETRATION)).fold(0.0, f64::max);
    assert_eq!(max_pen, summary.max_penetration);
    let min_clear = states
        .iter()
        .filter(|m| m.f64(NEAR_PAIRS.log_name).unwrap() > 0.0)
        .filter_map(|m| m.f64(MIN_CLEARANCE.log_name))
        .fold(f64::INFINITY, f64::min);
    assert_eq!(Some(min_clear), summary.min_clearance);
    // "Nothing within the influence distance" is NaN in the log (the old log wrote 0: "touching").
    let none_near: Vec<_> = states.iter().filter(|m| m.f64(NEAR_PAIRS.log_name).unwrap() == 0.0).collect();
    assert!(none_near.iter().all(|m| m.f64(MIN_CLEARANCE.log_name).unwrap().is_nan()));
    assert!(!none_near.is_empty(), "the approach starts with nothing near");
    let phases: Vec<String> = states.iter().filter_map(|m| m.str(state::PHASE)).fold(Vec::new(), |mut v, p| {
        if v.last() != Some(&p) {
            v.push(p);
        }
        v
    });
    let summary_phases: Vec<String> = summary.phases.iter().map(|p| p.name.to_string()).collect();
    assert_eq!(phases, summary_phases);
    let q_last = states.last().unwrap().f64s(state::ACTUATORS);
    assert_eq!(q_last.len(), 9);
    let run_result = log.topic(topic::RESULT).last().unwrap();
    assert_eq!(run_result.str(result::VERDICT).unwrap(), summary.verdict);
    let json: serde_json::Value = serde_json::from_str(&run_result.str("summary_json").unwrap()).unwrap();
    assert_eq!(json["ticks"], summary.ticks);
    let logs: Vec<String> = log.topic(topic::LOG).filter_map(|m| m.str("message")).collect();
    assert!(logs.iter().any(|l| l.contains("phase wrap")), "{logs:?}");
    assert!(logs.iter().any(|l| l.starts_with("verdict:")), "{logs:?}");
    // The contact forces, every tick, agree with the summary's figures (taken from the same per-step forces).
    let contacts: Vec<_> = log.topic(topic::CONTACT).collect();
    assert_eq!(contacts.len(), summary.ticks);
    let largest = |field: &str| contacts.iter().filter_map(|m| m.f64(field)).fold(0.0, f64::max);
    assert_eq!(largest(contact::MAX_OBSTACLE), summary.max_contact_force.unwrap_or(0.0));
    assert_eq!(largest(contact::OBJECT_TOTAL), summary.max_object_force);
    assert_eq!(largest(contact::MAX_SEGMENT), summary.max_segment_force);
    assert_eq!(contacts[0].f64s(contact::OBSTACLES).len(), scenario.obstacles.len());
    assert_eq!(contacts[0].f64s(contact::OBJECTS).len(), scenario.objects.len());
    assert_eq!(json["max_object_force"], summary.max_object_force);
    // The arm is drawn twice: its true shape (`arm`: capsules and a line) and the controller's model (`model`).
    let arm = log.topic(topic::ARM).next().unwrap();
    let entities = arm.message.get_field_by_name("entities").unwrap();
    let ids: Vec<String> = entities
        .as_list()
        .unwrap()
        .iter()
        .map(|e| e.as_message().unwrap().get_field_by_name("id").unwrap().as_str().unwrap().to_string())
        .collect();
    assert_eq!(ids, ["arm", "model"]);
    let review = wholearm::review::review(&log);
    assert_eq!(review.ticks, summary.ticks);
    assert_eq!(review.verdict, summary.verdict);
    assert_eq!(review.min_clearance.map(|c| c.0), summary.min_clearance);
    assert_eq!(wholearm::review::review_file(&path).unwrap(), review, "streaming and in-memory reviews agree");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_run_that_panics_leaves_a_finished_log() {
    let dir = temp("panic");
    let path = dir.join("log.mcap");
    let scenario = Scenario::from_file("scenarios/reach-pillar.toml").unwrap();
    let outcome = std::panic::catch_unwind(|| {
        let mut k = 0;
        run_logged_with(&scenario, &path, &Cancel::new(), |_| {
            k += 1;
            if k == 300 {
                panic!("a bug in the middle of the run");
            }
        })
    });
    assert!(outcome.is_err());
    let log = read(&path).unwrap();
    assert!(log.finished, "the log must be finished during unwinding");
    assert_eq!(log.topic(topic::STATE).count(), 300);
    assert_eq!(log.topic(topic::RESULT).last().unwrap().str("verdict").unwrap(), "interrupted");
    std::fs::remove_dir_all(&dir).ok();
}

fn spawn_run(out: &std::path::Path) -> std::process::Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .args(["run", "scenarios/tunnel-bent.toml", "--out"])
        .arg(out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

/// Waits until the log has grown past its first flush, so the run is under way.
fn wait_for_log(path: &std::path::Path) {
    for _ in 0..200 {
        if std::fs::metadata(path).map(|m| m.len() > 100_000).unwrap_or(false) {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the run never wrote its log");
}

#[test]
fn ctrl_c_ends_the_run_with_a_finished_log() {
    let dir = temp("sigint");
    let mut child = spawn_run(&dir);
    wait_for_log(&dir.join("log.mcap"));
    let pid = child.id().to_string();
    assert!(std::process::Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let log = read(&dir.join("log.mcap")).unwrap();
    assert!(log.finished);
    assert_eq!(log.topic(topic::RESULT).last().unwrap().str("verdict").unwrap(), "interrupted");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["verdict"], "interrupted");
    assert_eq!(summary["ticks"].as_u64().unwrap() as usize, log.topic(topic::STATE).count());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_killed_run_leaves_a_log_readable_up_to_the_cut() {
    let dir = temp("sigkill");
    let mut child = spawn_run(&dir);
    wait_for_log(&dir.join("log.mcap"));
    child.kill().unwrap(); // SIGKILL: nothing runs in the process after this
    child.wait().unwrap();
    let log = read(&dir.join("log.mcap")).unwrap();
    assert!(!log.finished);
    let states = log.topic(topic::STATE).count();
    assert!(states > 100, "only {states} states before the cut");
    std::fs::remove_dir_all(&dir).ok();
}

/// Faults reach the log as the summary counts them: per tick in `/controller/state` (`faults`, `fault_bits`), as
/// `/log` events, and a dropped tick (the controller did not run) is marked as such rather than repeating the last
/// tick's faults.
#[test]
fn faults_and_dropped_ticks_are_logged_as_the_summary_counts_them() {
    let dir = temp("faults");
    let path = dir.join("log.mcap");
    let mut scenario = Scenario::from_file("scenarios/fault-late-ticks.toml").unwrap();
    scenario.duration = 3.0;
    let (summary, _) = run_logged(&scenario, &path, &Cancel::new()).unwrap();
    let log = read(&path).unwrap();
    let states: Vec<_> = log.topic(topic::STATE).collect();
    assert_eq!(states.len(), summary.ticks);

    let late = states.iter().filter(|m| m.str("faults").unwrap().split(',').any(|f| f == "late_tick")).count();
    let late_bits =
        states.iter().filter(|m| m.f64(FAULTS.log_name).unwrap() as u32 & FaultSet::LATE_TICK.0 != 0).count();
    let tally = summary.faults.get("late_tick").expect("late ticks are reported");
    assert!(tally.ticks > 0);
    assert_eq!((late, late_bits), (tally.ticks, tally.ticks));

    let dropped: Vec<_> = states.iter().filter(|m| m.str("status").unwrap() == "dropped").collect();
    assert!(summary.injected.dropped_ticks > 0);
    assert_eq!(dropped.len(), summary.injected.dropped_ticks);
    assert!(dropped.iter().all(|m| m.str("faults").unwrap() == "none" && m.f64(FAULTS.log_name) == Some(0.0)));
    assert_eq!(states.iter().filter(|m| m.f64("dropped") == Some(1.0)).count(), dropped.len());

    let events: Vec<String> = log.topic(topic::LOG).filter_map(|m| m.str("message")).collect();
    assert!(events.iter().any(|e| e.contains("fault late_tick")), "{events:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A copy of reach-pillar lasting `duration` s at `rate` Hz, in `dir` (the robot file by absolute path).
fn reach_pillar_for(dir: &std::path::Path, duration: f64, rate: f64) -> PathBuf {
    let path = dir.join("long.toml");
    let (duration, rate) = (format!("duration = {duration:?}"), format!("rate = {rate:?}"));
    crate::common::scenario_copy(
        "reach-pillar.toml",
        &path,
        &[("duration = 16.0", &duration), ("rate = 500.0", &rate)],
    );
    path
}

/// Every thread of a process is stopped (after SIGSTOP).
fn stopped(pid: u32) -> bool {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return false };
    tasks.flatten().all(|t| {
        let stat = std::fs::read_to_string(t.path().join("stat")).unwrap_or_default();
        // The state follows the parenthesised command name.
        stat.rsplit_once(") ").is_some_and(|(_, rest)| rest.starts_with('T') || rest.starts_with('t'))
    })
}

fn signal(pid: u32, sig: &str) {
    assert!(std::process::Command::new("kill").args([sig, &pid.to_string()]).status().unwrap().success());
}

/// What a SIGKILL loses, bounded in run time: the process is frozen (SIGSTOP: every thread stops, so the file is
/// exactly what a SIGKILL at that instant would leave, and the tolerant reader reads it); then Ctrl-C and SIGCONT
/// let the run stop at its next tick and finish the log, which says how far the run had got. A long offline run
/// (faster than real time) could keep its 4096-record queue full, about 8 s of run at 500 Hz; now the loss is the
/// quarter-second queue plus at most a second unflushed. No wall time is asserted: the waits only let the run get
/// going.
#[cfg(target_os = "linux")]
#[test]
fn a_killed_run_loses_at_most_about_a_second_of_run() {
    let dir = temp("loss");
    // At 100 Hz the 3-D frames come every other tick, so the writer, not the run, sets the pace and the queue
    // stays full (4096 records were 41 s of run).
    // An hour of run: long enough that the run is still going when it is frozen, however fast the machine.
    let scenario = reach_pillar_for(&dir, 3600.0, 100.0);
    let out = dir.join("out");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let log = out.join("log.mcap");
    // Let the run get going: a few tens of seconds of run in the file (about 22 kB per second of run).
    for _ in 0..3000 {
        if std::fs::metadata(&log).map(|m| m.len() > 1_000_000).unwrap_or(false) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(child.try_wait().unwrap().is_none(), "the run ended before it was frozen");
    let pid = child.id();
    signal(pid, "-STOP");
    for _ in 0..500 {
        if stopped(pid) {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(stopped(pid), "the run did not stop");
    let cut = dir.join("cut.mcap");
    std::fs::copy(&log, &cut).unwrap();
    signal(pid, "-INT");
    signal(pid, "-CONT");
    assert_eq!(child.wait().unwrap().code(), Some(130));

    let last_t = |l: &wholearm::log::read::Log| l.topic(topic::STATE).last().and_then(|m| m.f64(state::T));
    let killed = read(&cut).unwrap();
    assert!(!killed.finished);
    let reached = read(&log).unwrap();
    assert!(reached.finished);
    let (kept, reached) = (last_t(&killed).expect("ticks before the cut"), last_t(&reached).unwrap());
    assert!(reached > 2.0, "the run got to t = {reached} s");
    assert!(reached - kept < 2.0, "a kill at t = {reached:.3} s leaves the log at t = {kept:.3} s");
    std::fs::remove_dir_all(&dir).ok();
}

/// A log on a full disk (its path a link to /dev/full, which answers ENOSPC) fails the run with one error that
/// names the file and the OS reason, once, instead of the MCAP writer's "attempted another write after a write
/// method failed".
#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_is_one_error_with_its_os_reason() {
    let dir = temp("full");
    let scenario = reach_pillar_for(&dir, 1.0, 500.0);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink("/dev/full", out.join("log.mcap")).unwrap();
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.matches("No space left on device").count(), 1, "{stderr}");
    assert!(stderr.contains(&format!("{}: writing the log failed", out.join("log.mcap").display())), "{stderr}");
    assert!(!stderr.contains("attempted another write"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The setup of a synthetic log of the OctArm at 500 Hz, 3-D frames every 10 ticks, at the origin, with nothing
/// around it, nothing dropped.
pub(crate) fn synthetic_setup(path: &std::path::Path, scenario: &str) -> wholearm::log::LogSetup {
    let robot = wholearm::robot::Robot::from_file("scenarios/robots/octarm.toml").unwrap();
    wholearm::log::LogSetup {
        path: Some(path.to_path_buf()),
        scenario: scenario.into(),
        queue: 64,
        backpressure: wholearm::log::Backpressure::Wait,
        ..wholearm::log::LogSetup::new(robot, 0.002)
    }
}

/// A synthetic log of `ticks` ticks at 500 Hz with contact forces on the obstacles "wall" and "curtain" and on an
/// object; the forces it logged per tick (wall, curtain, object).
fn contact_log(path: &std::path::Path, ticks: usize) -> Vec<[f64; 3]> {
    use wholearm::log::record::ContactRecord;
    use wholearm::log::{LogSetup, Recorder, TickRecord};
    use wholearm::world::{GraspObject, Obstacle, ObstacleShape};
    let ball = |name: &str| Obstacle {
        name: name.into(),
        shape: ObstacleShape::Sphere { radius: 0.05 },
        pose: nalgebra::Isometry3::translation(1.0, 0.0, 0.0),
    };
    let setup = LogSetup {
        obstacles: vec![ball("wall"), ball("curtain")],
        objects: vec![GraspObject { body: ball("can"), mass: 0.2, friction: 0.8 }],
        ..synthetic_setup(path, "contact")
    };
    let robot = setup.robot.clone();
    let recorder = Recorder::start(setup).unwrap();
    let mut logged = Vec::new();
    for k in 0..ticks {
        // The wall is touched in the second half, hardest at tick 3/4; the curtain all along; the object lightly.
        let wall = if k < ticks / 2 { 0.0 } else { 10.0 - (k as f64 - 0.75 * ticks as f64).abs() * 0.01 };
        let curtain = 1.0 + (k % 100) as f64 * 0.05;
        let object = 0.2 + (k % 10) as f64 * 0.01;
        let mut contact =
            ContactRecord { obstacles_len: 2, objects_len: 1, segments_len: 2, ..ContactRecord::default() };
        contact.obstacles[..2].copy_from_slice(&[wall, curtain]);
        contact.objects[0] = object;
        contact.segments[..2].copy_from_slice(&[curtain, wall + object]);
        contact.max_obstacle = Some(if wall > curtain { (0, wall) } else { (1, curtain) });
        (contact.object_total, contact.max_segment) = (object, (wall + object).max(curtain));
        let shapes = robot.home_shapes();
        let mut record =
            TickRecord { t: 0.002 * (k + 1) as f64, phase: "reach", contact, n: shapes.len(), ..TickRecord::default() };
        record.shapes[..shapes.len()].copy_from_slice(&shapes);
        recorder.record(&record);
        logged.push([wall, curtain, object]);
    }
    recorder.finish(None).unwrap();
    logged
}

/// `from` rewritten without its `/physics/contact` channel: a log as written before the channel existed.
fn without_contact(from: &std::path::Path, to: &std::path::Path) {
    let data = std::fs::read(from).unwrap();
    let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(to).unwrap())).unwrap();
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != topic::CONTACT {
            w.write(&m).unwrap();
        }
    }
    w.finish().unwrap();
}

/// `wholearm review` reports the contact forces a log carries: max (and when) and p99 per obstacle and for the
/// objects, the obstacle pushed hardest, a `contact.csv` and a `contact.png`; a log written before the channel
/// existed still reviews, saying it has none.
#[test]
fn review_reports_contact_forces_and_old_logs_still_review() {
    use wholearm::review;
    let dir = temp("contact-review");
    let (path, old) = (dir.join("log.mcap"), dir.join("old.mcap"));
    let ticks = 2_000;
    let logged = contact_log(&path, ticks);
    let r = review::review_file(&path).unwrap();
    let c = r.contact.as_ref().expect("contact figures");
    let names: Vec<&str> = c.obstacles.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["wall", "curtain"]);
    for (f, i) in [(&c.obstacles[0], 0), (&c.obstacles[1], 1), (&c.objects, 2)] {
        let mut values: Vec<f64> = logged.iter().map(|v| v[i]).collect();
        let k = values.iter().position(|&v| v == values.iter().copied().fold(0.0, f64::max)).unwrap();
        let exact = wholearm::stats::percentiles(&mut values);
        assert_eq!((f.max, f.at), (exact[3], 0.002 * (k + 1) as f64), "{}", f.name);
        assert!(f.p99 >= exact[1] && f.p99 <= exact[1] * 1.01, "{}: p99 {} against {}", f.name, f.p99, exact[1]);
    }
    assert_eq!(c.pushed_hardest, Some(("wall".to_string(), 10.0, 0.002 * (0.75 * ticks as f64 + 1.0))));
    let text = review::text(&r);
    assert!(text.contains("wall") && text.contains("max 10.000 N (t = 3.002 s)"), "{text}");
    assert!(text.contains("pushed hardest          wall, 10.000 N at t = 3.002 s"), "{text}");
    let csv = review::write_csv(&path, &dir.join("csv")).unwrap();
    assert!(csv.iter().any(|p| p.ends_with("contact.csv")), "{csv:?}");
    let rows = std::fs::read_to_string(dir.join("csv/contact.csv")).unwrap();
    let header: Vec<&str> = rows.lines().next().unwrap().split(',').collect();
    assert!(header.contains(&"obstacles[1]") && header.contains(&"pushed"), "{header:?}");
    assert!(!header.iter().any(|h| h.contains("names")), "{header:?}");
    assert_eq!(rows.lines().count(), ticks + 1);
    let col = header.iter().position(|h| *h == "obstacles[0]").unwrap();
    let wall: Vec<f64> = rows.lines().skip(1).map(|l| l.split(',').nth(col).unwrap().parse().unwrap()).collect();
    assert_eq!(wall, logged.iter().map(|v| v[0]).collect::<Vec<_>>());
    let plots = review::plot(&review::figures(&path).unwrap(), &dir.join("plots")).unwrap();
    assert!(plots.iter().any(|p| p.ends_with("contact.png")) && dir.join("plots/contact.png").exists());

    // The same log without the channel.
    without_contact(&path, &old);
    let r = review::review_file(&old).unwrap();
    assert_eq!((r.contact.as_ref(), r.ticks), (None, ticks));
    assert!(review::text(&r).contains("no contact forces in this log"));
    let csv = review::write_csv(&old, &dir.join("old-csv")).unwrap();
    assert!(!csv.iter().any(|p| p.ends_with("contact.csv")), "{csv:?}");
    let plots = review::plot(&review::figures(&old).unwrap(), &dir.join("old-plots")).unwrap();
    assert_eq!(plots.len(), 4, "{plots:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// What [`sensor_log`] gave the log, per tick: the true tip error (world), the measured error the controller
/// reported, and the new tip reading's time and model error, if one came.
struct SensorTick {
    true_error: f64,
    /// The same for the model's tip (the log must not draw the error from it).
    model_tip_error: f64,
    measured: f64,
    tip: Option<(f64, f64)>,
}

/// A synthetic run of `ticks` ticks at 500 Hz toward a fixed tip target, the true arm sagging from its model more
/// each tick, through `TickRecord::new` as the run logs it. With `sensors`: a tracker at 100 Hz, 2 ms late, that
/// drops out from t = 1.0 to 1.5 s (its last reading handed on meanwhile), and a shape sensor at 25 Hz; the
/// controller's estimated model error grows to its largest at t = 2.5 s and then shrinks.
fn sensor_log(path: &std::path::Path, ticks: usize, sensors: bool) -> Vec<SensorTick> {
    use nalgebra::{Isometry3, Vector3};
    use wholearm::control::objective::TaskErrors;
    use wholearm::control::{
        Command, Diagnostics, Output, PositionTarget, SensedPoint, SensingReport, Sensors, ShapeReading, Status,
        TipCommand, TipReading,
    };
    use wholearm::kinematics::{BackbonePoint, Body};
    use wholearm::log::{LogSetup, Recorder, TickRecord};
    use wholearm::outcome::{ContactForces, TickView};
    use wholearm::robot::ArmState;
    let base = Isometry3::translation(0.1, 0.0, 0.5);
    let setup = LogSetup { base, ..synthetic_setup(path, "sensors") };
    let robot = setup.robot.clone();
    let recorder = Recorder::start(setup).unwrap();
    let state = ArmState::new(&robot).unwrap();
    let model = Body::of_chain(state.chain(), 4);
    let target = Vector3::new(0.2, 0.1, 0.6);
    let command = Command::tip(TipCommand::Position(PositionTarget::new(target)));
    let model_error = |t: f64| 0.03 - (t - 2.5).abs() * 0.01;
    let mut logged = Vec::new();
    let mut last_tip = None;
    for k in 0..ticks {
        let t = 0.002 * (k + 1) as f64;
        let mut body = model.clone();
        for (i, p) in body.points.iter_mut().enumerate() {
            p.z -= 1e-6 * (i * k) as f64;
        }
        body.tip.translation.vector = *body.points.last().unwrap();
        let tip_reading = |j: usize| TipReading { pose: body.tip, time: 0.01 * j as f64 - 0.002 };
        let j = (t / 0.01 + 1e-9).floor() as usize;
        let tip = (sensors && j > 0).then(|| tip_reading(if (100..150).contains(&j) { 99 } else { j }));
        let jj = (t / 0.04 + 1e-9).floor() as usize;
        let points: Vec<SensedPoint> = body
            .points
            .iter()
            .step_by(4)
            .map(|p| SensedPoint { at: BackbonePoint { section: 0, fraction: 0.5 }, position: *p })
            .collect();
        let shape = (sensors && jj > 0).then(|| ShapeReading { points: &points, time: 0.04 * jj as f64 - 0.005 });
        let measured = 0.05 / (1.0 + t);
        let sensing = SensingReport {
            tip_offset: Vector3::new(0.0, 0.0, -model_error(t)),
            shape_offset: 0.5 * model_error(t),
            tip_age: if tip.is_some() { 0.002 } else { f64::INFINITY },
            ..SensingReport::default()
        };
        let output = Output {
            rates: vec![0.0; robot.actuator_count()],
            status: Status::default(),
            diagnostics: Diagnostics {
                errors: TaskErrors { position: measured, ..TaskErrors::default() },
                sensing,
                ..Diagnostics::default()
            },
        };
        let view = TickView {
            t,
            phase: "reach",
            output: &output,
            state: &state,
            body: &body,
            contact: &ContactForces::default(),
            objects: &[],
            command: &command,
            penetration: 0.0,
            moving: &[],
            object_slipped: false,
            timed_out: None,
            dropped: false,
            sensors: Sensors { tip, shape },
        };
        recorder.record(&TickRecord::new(&view, &base));
        let new = tip.filter(|r| last_tip.is_none_or(|l| r.time > l));
        if let Some(r) = new {
            last_tip = Some(r.time);
        }
        let true_tip = base * nalgebra::Point3::from(body.tip.translation.vector);
        let world_target = (base * nalgebra::Point3::from(target)).coords;
        let true_error = (true_tip.coords - world_target).norm();
        let model_tip = base * nalgebra::Point3::from(model.tip.translation.vector);
        let model_tip_error = (model_tip.coords - world_target).norm();
        logged.push(SensorTick { true_error, model_tip_error, measured, tip: new.map(|r| (r.time, model_error(t))) });
    }
    recorder.finish(None).unwrap();
    logged
}

/// A run with sensors: the independent reader (the `mcap` crate) finds the sensor channels with their schemas and
/// one message per new reading (not per tick); `review` reports the readings per sensor, the dropout as the
/// longest gap, the largest model error, and writes the sensors figure (`sensors.csv`: the true tip error at the
/// 3-D frames, the measured one every tick, the model error at each reading; `sensors.png`). The same run without
/// sensors has no sensor channel, no sensor lines in the review and no sensors figure.
#[test]
fn sensor_readings_are_logged_once_and_reviewed() {
    use wholearm::review;
    let dir = temp("sensors");
    let (path, bare) = (dir.join("log.mcap"), dir.join("bare.mcap"));
    let ticks = 2_000;
    let logged = sensor_log(&path, ticks, true);
    let readings: Vec<(f64, f64)> = logged.iter().filter_map(|s| s.tip).collect();
    // 400 tracker readings in 4 s at 100 Hz, less the 50 of the dropout.
    assert_eq!(readings.len(), 350);

    // The independent reader.
    let data = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&data).unwrap().expect("a finished file");
    let counts = &summary.stats.as_ref().unwrap().channel_message_counts;
    for (topic, schema) in SENSOR_CHANNELS {
        let (id, ch) = summary.channels.iter().find(|(_, c)| c.topic == topic).unwrap_or_else(|| panic!("{topic}"));
        let s = ch.schema.as_ref().unwrap();
        assert_eq!(
            (s.name.as_str(), s.encoding.as_str(), ch.message_encoding.as_str()),
            (schema, "protobuf", "protobuf")
        );
        let expected = if topic == topic::SENSOR_TIP { readings.len() } else { 100 };
        assert_eq!(counts[id], expected as u64, "{topic}: one message a reading");
    }
    let log = read(&path).unwrap();
    assert!(log.finished);
    let times: Vec<f64> = log.topic(topic::SENSOR_TIP).map(|m| m.f64("time").unwrap()).collect();
    assert_eq!(times, readings.iter().map(|r| r.0).collect::<Vec<_>>());

    // The review.
    let r = review::review_file(&path).unwrap();
    let s = r.sensors.as_ref().expect("sensor figures");
    let tip = s.tip.as_ref().unwrap();
    assert_eq!(tip.readings, readings.len());
    assert!((tip.longest_gap - 0.51).abs() < 1e-9 && (tip.gap_after - 0.988).abs() < 1e-9, "{tip:?}");
    assert!((tip.max_age - 0.002).abs() < 1e-9, "2 ms old at the tick it first came: {tip:?}");
    assert_eq!(s.shape.as_ref().unwrap().readings, 100);
    // The largest model error the controller estimated, from the state's telemetry every tick.
    let (largest, at) = r.sensing.as_ref().expect("the controller's sensing figures").max_tip_model_error;
    let most = readings.iter().map(|r| r.1).fold(0.0, f64::max);
    assert!((largest - most).abs() < 1e-12, "{largest} vs {most}");
    assert!((at - 2.5).abs() < 0.011, "{at}");
    let text = review::text(&r);
    assert!(text.contains("tip tracker               350 readings"), "{text}");
    assert!(text.contains("longest gap 0.510 s after t = 0.988 s"), "{text}");
    assert!(text.contains(&format!("model error at the tip  max {most:.4} m at t = {at:.3} s")), "{text}");

    // The figure as CSV and PNG.
    let csv = review::write_csv(&path, &dir.join("csv")).unwrap();
    for name in ["sensors.csv", "sensor_tip.csv", "sensor_shape.csv"] {
        assert!(csv.iter().any(|p| p.ends_with(name)), "{name}: {csv:?}");
    }
    let rows = std::fs::read_to_string(dir.join("csv/sensors.csv")).unwrap();
    let mut lines = rows.lines();
    assert_eq!(lines.next().unwrap(), "t,true_tip_error,measured_tip_error,tip_model_error,shape_model_error");
    let value = |c: &str| (!c.is_empty()).then(|| c.parse::<f64>().unwrap());
    let mut rows_seen = 0;
    for (k, (line, tick)) in lines.zip(&logged).enumerate() {
        let cells: Vec<Option<f64>> = line.split(',').map(value).collect();
        assert_eq!(cells[0], Some(0.002 * (k + 1) as f64), "{line}");
        match cells[1] {
            Some(e) => {
                assert!(k % 10 == 0 && (e - tick.true_error).abs() < 1e-12, "tick {k}: {e} against {}", tick.true_error)
            }
            None => assert!(k % 10 != 0, "tick {k}: a 3-D frame has the true error"),
        }
        assert_eq!(cells[2], Some(tick.measured), "tick {k}");
        assert_eq!(cells[3], tick.tip.map(|t| t.1), "tick {k}");
        rows_seen += 1;
    }
    assert_eq!(rows_seen, ticks);
    let end = &logged[ticks - 1];
    assert!((end.true_error - end.model_tip_error).abs() > 0.005, "the sag shows in the true error");
    let plots = review::plot(&review::figures(&path).unwrap(), &dir.join("plots")).unwrap();
    assert!(plots.iter().any(|p| p.ends_with("sensors.png")) && dir.join("plots/sensors.png").exists(), "{plots:?}");

    // Without sensors.
    sensor_log(&bare, ticks, false);
    let data = std::fs::read(&bare).unwrap();
    let summary = mcap::Summary::read(&data).unwrap().unwrap();
    assert!(summary.channels.values().all(|c| !topic::SENSORS.contains(&c.topic.as_str())), "no sensor channel");
    let arm = read(&bare).unwrap();
    let arm = arm.topic(topic::ARM).last().unwrap();
    assert_eq!(arm.message.get_field_by_name("entities").unwrap().as_list().unwrap().len(), 2, "arm and model only");
    let r = review::review_file(&bare).unwrap();
    assert_eq!((r.sensors.as_ref(), r.ticks), (None, ticks));
    let text = review::text(&r);
    assert!(!text.contains("tip tracker") && !text.contains("model error"), "{text}");
    let csv = review::write_csv(&bare, &dir.join("bare-csv")).unwrap();
    let names: Vec<_> = csv.iter().map(|p| p.file_name().unwrap().to_str().unwrap().to_string()).collect();
    assert_eq!(names, ["state.csv", "command.csv", "contact.csv"]);
    let plots = review::plot(&review::figures(&bare).unwrap(), &dir.join("bare-plots")).unwrap();
    let names: Vec<_> = plots.iter().map(|p| p.file_name().unwrap().to_str().unwrap().to_string()).collect();
    assert_eq!(names, ["tip_error.png", "clearance.png", "actuators.png", "tick_latency.png", "contact.png"]);
    std::fs::remove_dir_all(&dir).ok();
}

/// A topic read as columns has, for every message in file order, each numeric field's value as the message
/// itself decodes it (flags as 0 or 1), each repeated field whole, and each string; the topic list counts every
/// message once.
#[test]
fn a_topic_reads_as_columns_of_every_message() {
    use wholearm::log::read::{columns, topics};
    let dir = temp("columns");
    let path = dir.join("log.mcap");
    let mut scenario = Scenario::from_file("scenarios/reach-pillar.toml").unwrap();
    scenario.duration = 1.0;
    let (summary, _) = run_logged(&scenario, &path, &Cancel::new()).unwrap();
    let log = read(&path).unwrap();
    let c = columns(&path, topic::STATE).unwrap();
    let messages: Vec<_> = log.topic(topic::STATE).collect();
    assert_eq!((c.log_time.len(), messages.len()), (summary.ticks, summary.ticks));
    assert!(c.ending.finished && c.ending.truncated.is_none());
    assert!(c.numbers.contains_key(MIN_CLEARANCE.log_name) && !c.lists.is_empty());
    for (i, m) in messages.iter().enumerate() {
        assert_eq!(c.log_time[i], m.log_time);
        for (name, values) in &c.numbers {
            let expected = m.f64(name).unwrap();
            assert!(values[i] == expected || (values[i].is_nan() && expected.is_nan()), "{name} at {i}");
        }
        for (name, rows) in &c.lists {
            assert_eq!(rows[i], m.f64s(name), "{name} at {i}");
        }
        for (name, texts) in &c.strings {
            if let Some(s) = m.str(name) {
                assert_eq!(texts[i], s, "{name} at {i}");
            }
        }
    }
    let (counts, ending) = topics(&path).unwrap();
    assert!(ending.finished);
    assert_eq!(counts.values().map(|(_, n)| n).sum::<usize>(), log.messages.len());
    assert_eq!(counts[topic::STATE], ("controllerstate.ControllerState".to_string(), summary.ticks));
    assert!(columns(&path, "/no/such/topic").unwrap().log_time.is_empty());
    // Every topic's every column has one entry per message (repeated fields of any kind, empty lists included).
    for topic in counts.keys() {
        let c = columns(&path, topic).unwrap();
        let n = c.log_time.len();
        let lens = c.numbers.values().map(Vec::len).chain(c.lists.values().map(Vec::len));
        let lens = lens.chain(c.strings.values().map(Vec::len)).chain(c.string_lists.values().map(Vec::len));
        for len in lens {
            assert_eq!(len, n, "{topic}");
        }
    }
    // A record whose length field is corrupt (here the header's, 2⁶⁰ bytes) ends the reading with a reason; it
    // does not make the reader try to allocate that much.
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[9..17].copy_from_slice(&(1u64 << 60).to_le_bytes());
    let corrupt = dir.join("corrupt.mcap");
    std::fs::write(&corrupt, &bytes).unwrap();
    let c = columns(&corrupt, topic::STATE).unwrap();
    assert!(c.log_time.is_empty() && c.ending.truncated.is_some(), "{:?}", c.ending);
    let contact = columns(&path, topic::CONTACT).unwrap();
    assert!(contact.string_lists.contains_key(contact::OBSTACLE_NAMES), "{:?}", contact.string_lists.keys());
    let _ = std::fs::remove_dir_all(&dir);
}
