//! Claims about scenarios and offline runs: every shipped scenario loads and, run with the physics check, meets its
//! criteria (the expected failure fails safely and is reported as such); the physics check catches a plan that
//! collides; families expand into reproducible instances inside their ranges; shards partition a sweep; bad files
//! name the file, line, field and value; `wholearm run` writes its summary and exits by verdict.

use std::path::Path;

use wholearm::outcome::Summary;
use wholearm::run::{Cancel, run};
use wholearm::scenario::{Expect, START_OVERLAP, Scenario, instance, instances};
use wholearm::sweep;

fn run_file(path: &str) -> Summary {
    let s = Scenario::from_file(path).unwrap_or_else(|e| panic!("{e}"));
    run(&s, &Cancel::new()).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn check(path: &str) -> Summary {
    let summary = run_file(path);
    let failed: Vec<_> = summary.criteria.iter().filter(|c| !c.pass).map(|c| (c.name, c.value, c.limit)).collect();
    assert!(!summary.unexpected, "{path}: {} with {failed:?}", summary.verdict);
    // Whatever the goal, a run is always safe.
    for c in summary.criteria.iter().filter(|c| c.kind != "goal") {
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
    // The wrap squeezes the can, which is then no obstacle to keep clear of: the true clearance (the physics
    // check's, on the table and on the can while approaching) stays positive.
    assert!(s.max_object_force > 0.0 && s.min_true_clearance.unwrap() > 0.005, "{s:?}");
    // The push during the wrap is measured and judged against the file's `max_push`, and is in the JSON summary;
    // without a place target there is no place error.
    let push = s.criteria.iter().find(|c| c.name == "push").unwrap();
    assert_eq!((s.push, push.limit, push.kind), (Some(push.value), 0.01, "goal"));
    assert!(push.value.is_finite() && push.detail.is_some(), "{push:?}");
    assert!(s.place_error.is_none() && s.released.is_none() && s.criteria.iter().all(|c| c.name != "place_error"));
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!((json["push"].as_f64(), json["place_error"].is_null()), (s.push, true));
}

#[test]
fn grasp_cylinder_octarm4() {
    for path in ["scenarios/grasp-cylinder-octarm4.toml", "scenarios/grasp-side-octarm4.toml"] {
        let s = check(path);
        assert!(s.object_rise.unwrap() >= 0.048 && s.held_for.unwrap() >= 1.5, "{path}: {s:?}");
    }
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

/// A hole whose entrance faces down just above the arm's base is within the arm's length, but no shape turns the
/// tip down there: the planned insertion refuses it before the arm moves. The shipped hole on an arm whose valves
/// are too slow for the plan's speed (a 75th of octarm's pressure rate): the align, given the time its way
/// takes at the plan's speed and 8 s more, runs out of time more than half the passage's room from the point in
/// front of the entrance, and the plan aborts before the tip goes in. The timeout is in the summary (phase, shortfall, decision) and its criterion fails the run; the
/// log's `/log` carries it as an event, and the log's review lists it.
#[test]
fn an_align_that_runs_out_of_time_far_off_aborts_and_is_reported() {
    let t = crate::common::TempDir::new("align-timeout");
    let file = t.path("hole-unalignable.toml");
    crate::common::scenario_copy(
        "hole-straight.toml",
        &file,
        &[
            ("name = \"hole-straight\"", "name = \"hole-unalignable\""),
            ("position = [0.484, 0.0, 0.994]", "position = [0.25, 0.0, 0.95]"),
            ("rotation_deg = [0.0, 36.84, 0.0]", "rotation_deg = [180.0, 0.0, 0.0]"),
        ],
    );
    let s = Scenario::from_file(&file).unwrap();
    let err = run(&s, &Cancel::new()).unwrap_err().to_string();
    assert!(err.contains("cannot reach depth 0.08 m in tunnel \"tilted block\": at -0.030 m no shape"), "{err}");
    let robots = std::env::current_dir().unwrap().join("scenarios/robots/");
    let slow_robot = t.path("octarm-slow-valves.toml");
    let octarm = std::fs::read_to_string(robots.join("octarm.toml")).unwrap();
    assert_eq!(octarm.matches("pressure_rate = 3.0e5").count(), 3);
    std::fs::write(&slow_robot, octarm.replace("pressure_rate = 3.0e5", "pressure_rate = 4.0e3")).unwrap();
    let file = t.path("hole-slow.toml");
    let shipped_robot = format!("{}octarm.toml", robots.display());
    crate::common::scenario_copy(
        "hole-straight.toml",
        &file,
        &[("name = \"hole-straight\"", "name = \"hole-slow\""), (&shipped_robot, slow_robot.to_str().unwrap())],
    );
    let s = Scenario::from_file(&file).unwrap();
    let log = t.path("log.mcap");
    let (summary, _) = wholearm::run::run_logged(&s, &log, &Cancel::new()).unwrap();
    assert_eq!(summary.timeouts.len(), 1, "{:?}", summary.timeouts);
    let x = &summary.timeouts[0];
    assert_eq!((x.phase, x.decision, x.unit), ("align", "aborted", "m"));
    assert!(x.value > 0.01 && x.after >= 8.0, "{x:?}");
    let names: Vec<_> = summary.phases.iter().map(|p| p.name).collect();
    assert_eq!(names, ["align", "done"], "never inserted");
    let aborted = summary.criteria.iter().find(|c| c.name == "aborted").expect("an aborted criterion");
    assert!(!aborted.pass && aborted.detail.as_deref().unwrap().contains("phase align timed out"), "{aborted:?}");
    assert_eq!(summary.outcome, "fail");
    let json = serde_json::to_value(&summary).unwrap();
    assert_eq!(json["timeouts"][0]["decision"], "aborted");
    let read = wholearm::log::read::read(&log).unwrap();
    let events: Vec<String> =
        read.topic(wholearm::log::messages::topic::LOG).filter_map(|m| m.str("message")).collect();
    assert!(events.iter().any(|e| e.contains("phase align timed out") && e.ends_with("aborted")), "{events:?}");
    // The review, from the log alone, lists it as the run printed it.
    let review = wholearm::review::review(&read);
    assert_eq!(review.timeouts, [x.to_string()]);
    assert!(wholearm::review::text(&review).contains("phase timed out"), "{}", wholearm::review::text(&review));
    // The shipped hole aligns in time: nothing timed out.
    assert!(run_file("scenarios/hole-straight.toml").timeouts.is_empty());
}

#[test]
fn hole_narrow() {
    check("scenarios/hole-narrow.toml");
}

#[test]
fn tunnel_bent() {
    check("scenarios/tunnel-bent.toml");
}

/// A tight bent tunnel (`tunnel-tight-family` instance 1: a 49° bend on a 0.30 m radius with 16.6 mm of room
/// around the distal body, the entrance 1.50 m up where the 1.52 m arm has little length to spare), where the tick
/// alone stalled 6 cm short with the distal section at the end of its travel: the planned insertion shares the
/// advance, and the tip reaches the depth without touching the wall.
/// A hole in a block's underside that the straight arm's tip stands above (`probe-hole.toml`'s instances 10, 17
/// and 28: tilted 7–17°, 0.41–0.59 m out): the align's own way would take the body into the block, where the
/// tick stalls (before the approach was planned, each aligned for 8 s against the block and aborted). The plan
/// comes round the block through other shapes, then aligns and explores to the depth, and the body keeps clear
/// of the block throughout.
#[test]
fn a_hole_in_a_blocks_underside_is_approached_round_the_block() {
    for k in [10, 17, 28] {
        let s = instance("scenarios/probes/probe-hole.toml", k).unwrap();
        let summary = run(&s, &Cancel::new()).unwrap();
        let phases: Vec<&str> = summary.phases.iter().map(|p| p.name).take(3).collect();
        assert_eq!(phases, ["approach", "align", "insert"], "#{k}");
        let depth = summary.criteria.iter().find(|c| c.name == "max_depth").unwrap();
        assert!(depth.pass, "#{k}: {depth:?}");
        assert!(summary.timeouts.is_empty(), "#{k}: {:?}", summary.timeouts);
        assert!(summary.min_true_clearance.unwrap() > 0.005 && summary.max_penetration == 0.0, "#{k}");
    }
}

#[test]
fn a_tight_bent_tunnel_is_explored_to_its_depth() {
    let s = instance("scenarios/tunnel-tight-family.toml", 1).unwrap();
    let summary = run(&s, &Cancel::new()).unwrap();
    let depth = summary.criteria.iter().find(|c| c.name == "max_depth").unwrap();
    assert!(depth.pass && depth.value >= 0.155, "{depth:?}");
    assert!(summary.timeouts.is_empty(), "{:?}", summary.timeouts);
    assert!(!summary.unexpected && summary.max_penetration == 0.0, "{}", summary.verdict);
    // The planner's search is in the summary: its iterations, its time, and a residual within the keyframes'
    // tolerance (0.05: half a millimetre).
    let search = summary.plan_search.expect("an insertion is planned by a search");
    assert!(search.iterations > 0 && search.time > 0.0 && search.violation <= 0.05, "{search:?}");
}

#[test]
fn reach_pillar() {
    let s = check("scenarios/reach-pillar.toml");
    assert!(s.final_tip_error.unwrap() < 0.005);
    assert_eq!(s.plan_search, None, "a reach is planned without a search");
    // The pillar constrained the motion: the arm came within the influence distance of it.
    assert!(s.min_clearance.unwrap() < 0.02);
    // On the ideal plant the true body is the model's: the physics check's clearance is the controller's, which
    // measures capsules a chord's sagitta fatter (so never more), to within a millimetre.
    let (truth, model) = (s.min_true_clearance.unwrap(), s.min_clearance.unwrap());
    assert!(truth >= model - 1e-4 && truth <= model + 1e-3, "true {truth} m, controller's {model} m");
    assert_eq!(s.min_true_clearance_of.as_deref(), Some("pillar"));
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
            let summary = run(s, &Cancel::new()).unwrap();
            assert!(summary.criteria.iter().filter(|c| c.kind == "safety").all(|c| c.pass), "{}", s.name);
        }
    }
}

/// Each fault scenario: safe, as expected, and the fault it injects is reported (ticks and first time).
#[test]
fn fault_scenarios_stay_safe_and_report_their_faults() {
    for (path, fault, after) in [
        ("scenarios/fault-noisy-reach.toml", "measurement_inconsistent", 0.0),
        ("scenarios/fault-stuck-cable.toml", "actuator_stalled", 1.0),
        ("scenarios/fault-late-ticks.toml", "late_tick", 0.0),
        ("scenarios/fault-moving-obstacle.toml", "obstacle_approaching", 0.5),
        ("scenarios/fault-slip.toml", "object_slipped", 21.0),
        ("scenarios/fault-tracker-dropout.toml", "sensor_silent", 4.05),
    ] {
        let s = check(path);
        let tally = s.faults.get(fault).unwrap_or_else(|| panic!("{path}: {fault} not reported: {:?}", s.faults));
        assert!(tally.ticks > 0 && tally.first >= after, "{path}: {fault} {tally:?}");
        assert!(s.max_travel_excursion <= 0.01, "{path}: {}", s.max_travel_excursion);
    }
    // Without faults, nothing is reported but the contact the task itself makes.
    let quiet = check("scenarios/reach-pillar.toml");
    assert!(quiet.faults.keys().all(|k| *k == "inside_safe_distance"), "{:?}", quiet.faults);
}

/// The moving ball of fault-moving-obstacle, with the controller blind to it, hits the arm: the physics scene
/// moves the obstacle and reports the penetration.
#[test]
fn physics_check_catches_a_moving_obstacle() {
    let text = std::fs::read_to_string("scenarios/fault-moving-obstacle.toml").unwrap();
    let text = text.replace("max_speed = 0.05", "max_speed = 0.05\nignore_obstacles = true");
    let s = Scenario::from_toml(&text, "scenarios/fault-moving-obstacle-blind.toml").unwrap();
    let summary = run(&s, &Cancel::new()).unwrap();
    assert!(summary.max_penetration > 0.02, "{summary:?}");
    assert_eq!(summary.penetrated.as_deref(), Some("ball"));
}

/// The same plan with the controller blind to the pillar drives the arm through it: the physics scene reports
/// the penetration (so the check can fail), and names the obstacle.
#[test]
fn physics_check_catches_a_colliding_plan() {
    let s = run_file("tests/fixtures/collide-blind.toml");
    assert_caught(&s, "pillar", 0.02);
    // The controller saw no obstacle; the physics check's true clearance does, inside the pillar.
    assert_eq!(s.min_clearance, None);
}

/// A blind run that went more than `depth` into `obstacle`: the penetration criterion failed and names it, the
/// run is unexpected, and the true clearance is inside it.
fn assert_caught(s: &Summary, obstacle: &str, depth: f64) {
    let pen = s.criteria.iter().find(|c| c.name == "max_penetration").unwrap();
    assert!(!pen.pass && s.max_penetration > depth, "{s:?}");
    assert_eq!(s.penetrated.as_deref(), Some(obstacle));
    assert!(s.unexpected, "an unsafe run is never an expected failure");
    assert!(s.min_true_clearance.unwrap() < -0.01, "{:?}", s.min_true_clearance);
    assert_eq!(s.min_true_clearance_of.as_deref(), Some(obstacle));
}

/// The same for a passage: blind to a hole's block, the controller sends the tip from inside the hole to a point in
/// the block beside it, bending the distal section through the wall; the physics check (the tunnel as its exact
/// shape, `scene/solid.rs`) reports the penetration and names the block.
#[test]
fn physics_check_catches_a_plan_through_a_passage_wall() {
    assert_caught(&run_file("tests/fixtures/collide-blind-tunnel.toml"), "ceiling block", 0.01);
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

/// `[family.link]`: a support follows the object it carries (drawn values), and a ball rests on its post (its
/// height follows its drawn radius); the linked values follow the drawn ones in the instance's list.
#[test]
fn linked_family_fields_follow_their_sources() {
    let pose = |o: &wholearm::world::Obstacle| o.pose.translation.vector;
    let radius = |s: &Scenario| match &s.objects[0].body.shape {
        wholearm::world::ObstacleShape::Cylinder { radius, .. } => *radius,
        other => panic!("{other:?}"),
    };
    let cans = instances("scenarios/grasp-family-octarm4.toml").unwrap();
    for s in &cans {
        let (can, table) = (pose(&s.objects[0].body), pose(&s.obstacles[0]));
        assert_eq!((table.x, table.y, table.z), (can.x, can.y, 0.10), "{}", s.name);
        let wholearm::world::ObstacleShape::Box { half_extents } = s.obstacles[0].shape else { panic!() };
        assert!((half_extents.x - (radius(s) - 0.02)).abs() < 1e-12 && half_extents.y == half_extents.x, "{}", s.name);
        let (_, drawn) = s.instance.as_ref().unwrap();
        let linked: Vec<&str> = drawn[5..].iter().map(|(f, _)| f.as_str()).collect();
        assert!(linked.len() == 4 && linked.iter().all(|f| f.starts_with("obstacles[0].")), "{drawn:?}");
    }
    assert!(cans.windows(2).all(|w| pose(&w[0].obstacles[0]) != pose(&w[1].obstacles[0])));
    for s in &instances("scenarios/grasp-family-hanging.toml").unwrap() {
        let (ball, post) = (pose(&s.objects[0].body), pose(&s.obstacles[0]));
        let wholearm::world::ObstacleShape::Sphere { radius } = s.objects[0].body.shape else { panic!() };
        assert!((ball.z - (radius + 0.60)).abs() < 1e-12, "{}: rests on the post", s.name);
        assert_eq!((post.x, post.y, post.z), (ball.x, ball.y, 0.30), "{}", s.name);
    }
}

/// A bad link is named by file, field and value: to a field the scenario does not have, of a field that is also
/// varied, from a field that is itself linked, or not a `{ from, offset }` table.
#[test]
fn bad_family_links_name_file_field_and_value() {
    let text = std::fs::read_to_string("scenarios/grasp-family-octarm4.toml").unwrap();
    let dir = std::env::temp_dir().join(format!("wholearm-link-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("robots")).unwrap();
    std::fs::copy("scenarios/robots/octarm4.toml", dir.join("robots/octarm4.toml")).unwrap();
    let from = "\"obstacles[0].position[0]\" = { from = \"objects[0].position[0]\", offset = 0.0 }";
    assert!(text.contains(from));
    let cases = [
        (
            "\"obstacles[0].position[0]\" = { from = \"objects[3].position[0]\", offset = 0.0 }",
            "family.link.\"obstacles[0].position[0]\".from = \"objects[3].position[0]\": names no number",
        ),
        (
            "\"obstacles[4].position[0]\" = { from = \"objects[0].position[0]\" }",
            "family.link.\"obstacles[4].position[0]\" = \"obstacles[4].position[0]\": names no number",
        ),
        (
            "\"objects[0].mass\" = { from = \"objects[0].radius\" }",
            "family.link.\"objects[0].mass\" = { from = \"objects[0].radius\" }: is also in [family.vary]",
        ),
        (
            "\"obstacles[0].position[2]\" = { from = \"obstacles[0].position[1]\" }",
            "family.link.\"obstacles[0].position[2]\".from = \"obstacles[0].position[1]\": is itself linked",
        ),
        (
            "\"obstacles[0].position[0]\" = { from = \"objects[0].position[0]\", offset = \"2 cm\" }",
            "family.link.\"obstacles[0].position[0]\".offset = \"2 cm\": must be a finite number",
        ),
        (
            "\"obstacles[0].position[0]\" = { offset = 0.1 }",
            "family.link.\"obstacles[0].position[0]\".from: is missing",
        ),
        ("\"obstacles[0].position[0]\" = 0.5", "family.link.\"obstacles[0].position[0]\" = 0.5: must be { from"),
    ];
    for (to, expected) in cases {
        let path = dir.join("bad.toml");
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
        let e = Scenario::from_file(&path).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}:", path.display())) && e.contains(expected), "{e}\nexpected {expected}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn shards_partition_the_sweep() {
    let whole = || sweep::Sweep::of(&[Path::new("scenarios")]).unwrap();
    let all: Vec<String> = whole().jobs.into_iter().map(|j| j.name).collect();
    let mut seen = Vec::new();
    for k in 1..=3 {
        let part = whole().shard(k, 3);
        seen.extend(part.jobs.into_iter().map(|j| j.name));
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
        ("duration = 40.0", "duration = -1.0", "duration = -1.0"),
        ("squeeze = 0.05", "ring_weight = -0.3\nsqueeze = 0.05", "task.ring_weight = -0.3"),
        (
            "max_penetration = 0.001",
            "max_penetration = 0.001\nmax_contact_force = -2.0",
            "criteria.max_contact_force = -2.0",
        ),
        (
            "max_penetration = 0.001",
            "max_penetration = 0.001\nmax_contact_force = 20.0\npushable = [\"table\", \"sofa\"]",
            "criteria.pushable[1] = \"sofa\"",
        ),
        (
            "max_penetration = 0.001",
            "max_penetration = 0.001\nmin_true_clearance = -0.5",
            "criteria.min_true_clearance = -0.5",
        ),
        (
            "max_penetration = 0.001",
            "max_penetration = 0.001\ncontact_force_tolerance = -1.0",
            "criteria.contact_force_tolerance = -1.0",
        ),
        ("name = \"table\"", "name = \"table\"\nmax_contact_force = -1.0", "obstacles[0].max_contact_force = -1.0"),
        ("name = \"table\"", "name = \"table\"\ncontact_stiffness = 100.0", "obstacles[0].contact_stiffness = 100.0"),
        (
            "name = \"table\"",
            "name = \"table\"\nmax_contact_force = 2.0\ncontact_stiffness = 0.0",
            "obstacles[0].contact_stiffness = 0.0",
        ),
        ("name = \"can\"", "name = \"can\"\nmax_contact_force = 2.0", "objects[0].max_contact_force = 2.0"),
        ("object = \"can\"", "object = \"can\"\nmax_contact_force = 0.0", "task.max_contact_force = 0.0"),
        ("object = \"can\"", "object = \"can\"\nplace = [0.3, 0.2, nan]", "task.place = [0.3, 0.2, nan]"),
        ("object = \"can\"", "object = \"can\"\nplace = [0.3, 0.2]", "task.place = [0.3, 0.2]"),
        ("object = \"can\"", "object = \"can\"\nplace = true", "task.place = true"),
        ("max_push = 0.01", "max_push = -0.01", "criteria.max_push = -0.01"),
        ("max_penetration = 0.001", "max_penetration = 0.001\nplace_tolerance = 0.0", "criteria.place_tolerance = 0.0"),
    ];
    for (from, to, expected) in cases {
        assert!(text.contains(from), "{from}");
        let path = dir.join("bad.toml");
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
        let e = Scenario::from_file(&path).unwrap_err().to_string();
        // The line of the field in error: the last line of `to` that is not `from`.
        let field = to.lines().rev().find(|l| *l != from).unwrap_or(from);
        let written = text.replacen(from, to, 1);
        let line = written.lines().position(|l| l.starts_with(field.trim())).unwrap() + 1;
        let prefix = format!("{}:{line}: ", path.display());
        assert!(e.starts_with(&prefix) && e.contains(expected), "{e}\nexpected {prefix}… {expected}");
    }
    // Faults, and the run settings.
    let with_faults = |faults: &str| format!("{text}\n[faults]\n{faults}\n");
    let cases = [
        ("noise = -1.0", "faults.noise = -1.0"),
        ("stuck = [{ actuator = 99, from = 1.0 }]", "faults.stuck[0].actuator = 99"),
        ("stuck = [{ actuator = 1, from = 5.0, until = 2.0 }]", "faults.stuck[0].until = 2.0"),
        ("late_ticks = { probability = 0.1, delay = 1.5 }", "faults.late_ticks.delay = 1.5"),
        ("dropped_ticks = { probability = 2.0 }", "faults.dropped_ticks.probability = 2.0"),
        (
            "moving_obstacles = [{ obstacle = \"sofa\", velocity = [0.0, 0.0, 0.0], from = 0.0, until = 1.0 }]",
            "faults.moving_obstacles[0].obstacle = \"sofa\"",
        ),
        ("slip = { object = \"can\", at = 99.0, friction = 0.0 }", "faults.slip.at = 99.0"),
        ("expect_reported = [\"gremlins\"]", "faults.expect_reported[0] = \"gremlins\""),
    ];
    for (faults, expected) in cases {
        std::fs::write(dir.join("bad.toml"), with_faults(faults)).unwrap();
        let e = Scenario::from_file(dir.join("bad.toml")).unwrap_err().to_string();
        assert!(e.contains("bad.toml:") && e.contains(expected), "{e}\nexpected {expected}");
    }
    for (from, to, expected) in [
        ("rate = 500.0", "rate = 0.0", "rate = 0.0"),
        ("physics_rate = 250.0", "physics_rate = 333.0", "physics_rate = 333.0"),
        ("duration = 40.0", "duration = 1e9", "duration = 1000000000.0"),
    ] {
        assert!(text.contains(from), "{from}");
        std::fs::write(dir.join("bad.toml"), text.replacen(from, to, 1)).unwrap();
        let e = Scenario::from_file(dir.join("bad.toml")).unwrap_err().to_string();
        assert!(e.contains(expected), "{e}\nexpected {expected}");
    }
    std::fs::write(dir.join("bad.toml"), text.replace("[task]", "[task]\nspeed = 0.1")).unwrap();
    let e = Scenario::from_file(dir.join("bad.toml")).unwrap_err().to_string();
    assert!(e.contains("task.speed") && e.contains("does not apply"), "{e}");
    std::fs::write(dir.join("bad.toml"), text.replace("mass = 0.3", "mass = \"heavy\"")).unwrap();
    let e = Scenario::from_file(dir.join("bad.toml")).unwrap_err().to_string();
    assert!(e.contains("bad.toml:") && !e.contains('\n'), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A tunnel given by its bend is the tunnel of `world::Tunnel::bent` with the file's values (degrees turned to
/// radians, the straight runs defaulted), and a family draws its fields; a bend that cannot be (angle, radius,
/// runs), or one given with a centreline too, is refused naming the file, line, field and value.
#[test]
fn a_tunnel_given_by_its_bend_loads_and_bad_bends_are_refused() {
    use wholearm::world::{Bend, ObstacleShape, Tunnel};
    let s = instance("scenarios/tunnel-family.toml", 3).unwrap();
    let ObstacleShape::Tunnel(t) = &s.obstacles[0].shape else { panic!("a tunnel") };
    let drawn = |field: &str| s.instance.as_ref().unwrap().1.iter().find(|(f, _)| f == field).unwrap().1;
    let bend = Bend {
        angle: drawn("obstacles[0].bend.angle_deg").to_radians(),
        radius: drawn("obstacles[0].bend.radius"),
        direction: drawn("obstacles[0].bend.direction_deg").to_radians(),
        before: 0.02,
        after: 0.4,
    };
    assert_eq!(*t, Tunnel::bent(t.block_half_extents, drawn("obstacles[0].radius"), &bend));
    let t = crate::common::TempDir::new("bad-bend");
    let file = t.path("bad.toml");
    let bend = "bend = { angle_deg = 50.0, radius = 0.3, direction_deg = 0.0, before = 0.02, after = 0.4 }";
    for (to, expected) in [
        ("bend = { angle_deg = 190.0, radius = 0.3 }", "obstacles[0].bend.angle_deg = 190.0"),
        ("bend = { angle_deg = 50.0, radius = 0.05 }", "obstacles[0].bend.radius = 0.05"),
        ("bend = { angle_deg = 50.0, radius = 0.3, before = -0.1 }", "obstacles[0].bend.before = -0.1"),
        ("bend = { angle_deg = 50.0, radius = 0.3, after = inf }", "obstacles[0].bend.after = inf"),
        (
            "centreline = [[0.0, 0.0, -0.2], [0.0, 0.0, 0.2]]\nbend = { angle_deg = 50.0, radius = 0.3 }",
            "obstacles[0].bend",
        ),
        ("bend = { angle_deg = 50.0, radius = 0.3, turns = 2 }", "turns"),
    ] {
        crate::common::scenario_copy("tunnel-family.toml", &file, &[(bend, to)]);
        let e = Scenario::from_file(&file).unwrap_err().to_string();
        let line = std::fs::read_to_string(&file).unwrap().lines().position(|l| l.starts_with("bend")).unwrap() + 1;
        assert!(e.starts_with(&format!("{}:", file.display())) && e.contains(expected), "{e}\nexpected {expected}");
        assert!(e.contains(&format!(":{line}:")) || expected == "turns", "{e}: line {line}");
    }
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

/// A cancel token stops a run at the tick after it is set: the run ends "interrupted" (unexpected) with the ticks
/// it ran; a clone of the token cancels the same runs, and a sweep's jobs started after it stop at once.
#[test]
fn a_cancel_token_stops_runs_at_their_next_tick() {
    let s = Scenario::from_file("scenarios/reach-pillar.toml").unwrap();
    let cancel = Cancel::new();
    let handle = cancel.clone();
    let mut seen = 0;
    let summary = wholearm::run::run_with(&s, &cancel, |_| {
        seen += 1;
        if seen == 100 {
            handle.cancel();
        }
    })
    .unwrap();
    assert_eq!((summary.ticks, summary.verdict, summary.unexpected), (100, "interrupted", true));
    assert!(cancel.is_cancelled());
    // Others are not affected: a new token runs to the end.
    let mut short = s.clone();
    short.duration = 0.2;
    let whole = run(&short, &Cancel::new()).unwrap();
    assert_eq!(whole.ticks, (0.2 * s.rate).round() as usize);
    assert_ne!(whole.verdict, "interrupted");
    let again = run(&short, &cancel).unwrap();
    assert_eq!((again.ticks, again.verdict), (0, "interrupted"));
}

/// A task the planner cannot do is an error of the run, found before the arm moves, with its reason: here an
/// exploration deeper than its tunnel goes.
#[test]
fn a_task_the_planner_cannot_do_is_refused_before_the_run() {
    let mut s = Scenario::from_file("scenarios/hole-straight.toml").unwrap();
    let wholearm::scenario::Task::Explore { depth, .. } = &mut s.task else { panic!("not an exploration") };
    *depth = 0.5;
    let e = run(&s, &Cancel::new()).unwrap_err();
    assert!(matches!(e, wholearm::run::RunError::CannotDo(_)), "{e:?}");
    let text = e.to_string();
    assert!(text.starts_with("cannot do: the depth 0.5 m is beyond the end of tunnel \"tilted block\""), "{text}");
}

/// `family.count` is bounded by the documented maximum; the error names the file, the field, the value and the
/// bound. The bound itself loads (without expanding anything).
#[test]
fn a_family_count_beyond_the_maximum_is_refused() {
    let t = crate::common::TempDir::new("family-count");
    let file = t.path("fam.toml");
    for count in [wholearm::scenario::MAX_FAMILY_COUNT + 1, 1_000_000_000, 0] {
        crate::common::scenario_copy("hole-family.toml", &file, &[("count = 20", &format!("count = {count}"))]);
        let e = Scenario::from_file(&file).err().unwrap_or_else(|| panic!("count {count} accepted")).to_string();
        assert!(e.contains("fam.toml") && e.contains(&format!("family.count = {count}")), "{e}");
        assert!(e.contains("10000"), "the error says the maximum: {e}");
    }
    let max = wholearm::scenario::MAX_FAMILY_COUNT;
    assert_eq!(max, 10_000, "scenarios/README.md documents this maximum");
    crate::common::scenario_copy("hole-family.toml", &file, &[("count = 20", &format!("count = {max}"))]);
    assert_eq!(Scenario::from_file(&file).unwrap().family.unwrap().count, max);
    // One instance of the largest family, drawn alone, is the same as the sweep's.
    let one = wholearm::scenario::instance(&file, max - 1).unwrap();
    assert_eq!(one.name, format!("hole-family#{}", max - 1));
}

/// A scenario's name names its run directory, so it must be one plain path component.
#[test]
fn scenario_names_are_one_path_component() {
    use wholearm::scenario::check_name;
    for bad in ["", " ", ".", "..", "../x", "a/b", "a\\b", ".hidden", "a#1", "tab\there", &"n".repeat(101)] {
        assert!(check_name(bad).is_err(), "{bad:?} accepted");
    }
    for good in ["reach-pillar", "grasp family 2", "a.b", "Ω-arm", &"n".repeat(100)] {
        assert_eq!(check_name(good), Ok(()), "{good:?}");
    }
    let t = crate::common::TempDir::new("bad-name");
    let file = t.path("x.toml");
    crate::common::scenario_copy("reach-pillar.toml", &file, &[("name = \"reach-pillar\"", "name = \"..\"")]);
    let e = Scenario::from_file(&file).expect_err("name \"..\" accepted").to_string();
    assert!(e.contains("x.toml:4") && e.contains("name = \"..\""), "{e}");
}

/// `[plant]`: the kind is ideal or compliant, a compliant plant needs a robot with mechanics and a segment count in
/// range, and `segments` does not apply to the ideal plant; each error names the file, the field and the value.
#[test]
fn plant_table_errors_name_the_field_and_value() {
    use crate::common::{TempDir, scenario_copy};
    use wholearm::scenario::PlantKind;
    let dir = TempDir::new("plant-table");
    let file = dir.path("p.toml");
    scenario_copy("reach-pillar.toml", &file, &[("[task]", "[plant]\nkind = \"compliant\"\nsegments = 7\n\n[task]")]);
    let s = Scenario::from_file(&file).unwrap();
    assert_eq!(s.plant, PlantKind::Compliant { segments: 7 });
    // Without a physics_rate a compliant plant steps at about 100 Hz (reach-pillar ticks at 500 Hz), the ideal one
    // every tick.
    assert_eq!((s.rate, s.ticks_per_step), (500.0, 5));
    assert_eq!(Scenario::from_file("scenarios/reach-pillar.toml").unwrap().ticks_per_step, 1);
    for (plant, expected) in [
        ("kind = \"stiff\"", "plant.kind = \"stiff\": must be \"ideal\" or \"compliant\""),
        ("kind = \"compliant\"\nsegments = 1", "plant.segments = 1: must be between 2 and 32"),
        ("kind = \"compliant\"\nsegments = 33", "plant.segments = 33"),
        ("kind = \"ideal\"\nsegments = 8", "plant.segments = 8: applies to kind = \"compliant\" only"),
        ("kind = \"compliant\"\nstiffness = 3.0", "stiffness"),
    ] {
        scenario_copy("reach-pillar.toml", &file, &[("[task]", &format!("[plant]\n{plant}\n\n[task]"))]);
        let e = Scenario::from_file(&file).unwrap_err().to_string();
        assert!(e.contains("p.toml") && e.contains(expected), "{e}\nexpected {expected}");
    }
    // A robot without [sections.mechanics] runs on the ideal plant only.
    let robot = std::fs::read_to_string("scenarios/robots/air-octor.toml").unwrap();
    let bare: Vec<&str> = robot.lines().filter(|l| !is_mechanics_line(l)).collect();
    std::fs::write(dir.path("bare.toml"), bare.join("\n")).unwrap();
    let octarm = std::env::current_dir().unwrap().join("scenarios/robots/air-octor.toml").display().to_string();
    scenario_copy("reach-pillar.toml", &file, &[("[task]", "[plant]\nkind = \"compliant\"\n\n[task]")]);
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(text.contains(&octarm), "reach-pillar must use air-octor");
    std::fs::write(&file, text.replacen(&octarm, &dir.str("bare.toml"), 1)).unwrap();
    let e = Scenario::from_file(&file).unwrap_err().to_string();
    assert!(e.contains("plant.kind") && e.contains("sections[0]") && e.contains("mechanics"), "{e}");
    // The same scenario on the ideal plant loads.
    std::fs::write(
        &file,
        std::fs::read_to_string(&file).unwrap().replacen("kind = \"compliant\"", "kind = \"ideal\"", 1),
    )
    .unwrap();
    assert_eq!(Scenario::from_file(&file).unwrap().plant, PlantKind::Ideal);
}

/// A line of a robot file's `[sections.mechanics]` table (its header or one of its fields).
fn is_mechanics_line(line: &str) -> bool {
    let fields = [
        "bending_stiffness",
        "axial_stiffness",
        "mass_per_length",
        "damping",
        "rest_length",
        "max_tension",
        "cable_stiffness",
        "effective_area",
    ];
    line.starts_with("[sections.mechanics]") || fields.iter().any(|f| line.starts_with(&format!("{f} =")))
}

/// `max_contact_force` is judged on the figures the summary reports: its value is the summary's largest obstacle
/// force, unless the obstacle pushed hardest is exempt (`pushable`), and it holds exactly when that is within the
/// limit. (The ideal kinematic arm measures no force against a fixed obstacle; with a compliant arm the same
/// assertions hold on real forces.)
#[test]
fn the_contact_force_criterion_is_judged_on_the_summary_figures() {
    let mut s = Scenario::from_file("scenarios/reach-pillar.toml").unwrap();
    s.duration = 1.0;
    s.criteria.max_contact_force = Some(20.0);
    let summary = run(&s, &Cancel::new()).unwrap();
    let c = summary.criteria.iter().find(|c| c.name == "max_contact_force").expect("the criterion");
    assert_eq!((c.kind, c.limit), ("safety", 20.0));
    assert_eq!(c.value, summary.max_contact_force.unwrap_or(0.0));
    assert_eq!(c.pass, c.value <= 20.0);
    assert_eq!(c.detail.is_some(), summary.pushed_hardest.is_some(), "{c:?}");
    if let Some(name) = &summary.pushed_hardest {
        assert!(c.detail.as_deref().unwrap().contains(&format!("'{name}'")), "{c:?}");
    }
    assert_eq!(summary.pushed_hardest.is_some(), summary.pushed_hardest_at.is_some());
    // The only obstacle exempt: nothing is limited.
    s.criteria.pushable = vec![0];
    let exempt = run(&s, &Cancel::new()).unwrap();
    let c = exempt.criteria.iter().find(|c| c.name == "max_contact_force").unwrap();
    assert_eq!((c.value, c.pass, c.detail.as_deref()), (0.0, true, None));
    assert_eq!(exempt.max_contact_force, summary.max_contact_force, "the summary reports every obstacle");
}

/// A physical arm cannot begin inside a solid: a start that overlaps an obstacle or an object by more than a
/// millimetre is refused before the run, naming the file, the start's field and the solid; a touch is not.
#[test]
fn a_start_inside_a_solid_is_refused_naming_file_field_and_solid() {
    let path = "scenarios/reach-pillar.toml";
    let text = std::fs::read_to_string(path).unwrap();
    let s = Scenario::from_toml(&text, path).unwrap();
    // The tendon arm stands straight up from the origin: the pillar (z 0.50–0.95 m) beside its distal section,
    // `gap` from its body.
    let body = s.robot.body_radii()[1];
    let beside = |gap: f64| {
        let x = body + 0.025 + gap;
        let moved = text.replacen("position = [0.22, 0.015, 0.725]", &format!("position = [{x}, 0.0, 0.725]"), 1);
        Scenario::from_toml(&moved, path).unwrap()
    };
    for gap in [-0.03, -0.002] {
        let e = run(&beside(gap), &Cancel::new()).unwrap_err();
        assert!(matches!(e, wholearm::run::RunError::StartInside(_)), "{e:?}");
        let e = e.to_string();
        assert!(e.starts_with("scenarios/reach-pillar.toml:"), "{e}");
        assert!(e.contains("start.shapes = [[0.35, 0.0, 0.0], [0.35, 0.0, 0.0]]"), "{e}");
        assert!(e.contains(&format!("lies {:.1} mm inside obstacle \"pillar\"", -gap * 1e3)), "{e}");
    }
    assert!(beside(-0.0005).start_clear().is_ok(), "a touch of half a millimetre is a start");
    // An object the arm starts in: the can moved onto the horizontal arm.
    let path = "scenarios/grasp-cylinder.toml";
    let text = std::fs::read_to_string(path).unwrap();
    let mut s = Scenario::from_toml(&text, path).unwrap();
    s.objects[0].body.pose.translation.vector = nalgebra::Vector3::new(0.3, 0.0, 0.3);
    let e = s.start_clear().unwrap_err().to_string();
    assert!(e.contains("inside object \"can\"") && e.contains("start.shapes"), "{e}");
}

/// Every shipped scenario, each family instance included, starts the arm outside every solid.
#[test]
fn no_shipped_scenario_starts_inside_a_solid() {
    let mut files: Vec<_> = std::fs::read_dir("scenarios")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() > 20, "{files:?}");
    let mut inside = Vec::new();
    for f in &files {
        for s in instances(f).unwrap_or_else(|e| panic!("{e}")) {
            if let Err(e) = s.start_clear() {
                inside.push(format!("{}: {e}", s.name));
            }
        }
    }
    assert!(inside.is_empty(), "{inside:#?}");
}

/// A family's ranges are of physical setups: a draw that starts the arm inside a solid is drawn again from that
/// instance's own stream, so every instance starts clear and the other instances are as first drawn; where every
/// draw would be inside, the instance is the first draw and its run refuses it, naming the solid.
#[test]
fn family_draws_that_start_inside_a_solid_are_drawn_again() {
    let path = "scenarios/reach-pillar.toml";
    let text = std::fs::read_to_string(path).unwrap();
    let body = Scenario::from_toml(&text, path).unwrap().robot.body_radii()[1];
    // The pillar (0.015 m off the arm's plane) drawn across the straight arm's distal section: about half the
    // draws overlap it.
    let family = |range: [f64; 2]| {
        format!(
            "{text}\n[family]\ncount = 12\nseed = 5\nmin_success = 0.0\n\n[family.vary]\n\"obstacles[0].position[0]\" \
             = [{}, {}]\n",
            range[0], range[1]
        )
    };
    let dir = crate::common::TempDir::new("redraws");
    let file = dir.path("pillar-family.toml");
    std::fs::copy("scenarios/robots/air-octor.toml", dir.path("air-octor.toml")).unwrap();
    let write =
        |range| std::fs::write(&file, family(range).replace("robots/air-octor.toml", "air-octor.toml")).unwrap();
    write([-0.15, 0.15]);
    let all = instances(&file).unwrap();
    let clear = body + 0.025 - START_OVERLAP;
    for s in &all {
        s.start_clear().unwrap_or_else(|e| panic!("{}: {e}", s.name));
        let x = s.instance.as_ref().unwrap().1[0].1;
        assert!(x.hypot(0.015) >= clear - 1e-9 && x.abs() <= 0.15, "{}: pillar at {x}", s.name);
    }
    // An instance whose first draw is clear keeps it, whatever the others redrew: each draws from its own stream.
    let first_draws: Vec<f64> = (0..12).map(|k| wholearm::rng::SplitMix64::new(5, k).between(-0.15, 0.15)).collect();
    let redrawn = first_draws.iter().filter(|x| x.hypot(0.015) < clear).count();
    assert!((3..=10).contains(&redrawn), "{first_draws:?}");
    for (s, first) in all.iter().zip(&first_draws) {
        let x = s.instance.as_ref().unwrap().1[0].1;
        if first.hypot(0.015) >= clear {
            assert_eq!(x, *first, "{}", s.name);
        } else {
            assert_ne!(x, *first, "{}", s.name);
        }
    }
    // Every draw inside: the instance is the first draw, and its run refuses it.
    write([-0.001, 0.001]);
    let s = instance(&file, 0).unwrap();
    let e = run(&s, &Cancel::new()).unwrap_err().to_string();
    assert!(e.contains("inside obstacle \"pillar\""), "{e}");
}
