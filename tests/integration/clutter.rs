//! Claim family: clutter at sensor scale. The broad phase changes what a tick costs, never what it commands; a
//! point cloud or voxel grid is kept clear of like the shapes it samples; frames swap without changing anything
//! else; capacities are refused with their numbers.

use nalgebra::Vector3;
use wholearm::control::*;
use wholearm::rng::SplitMix64;
use wholearm::robot::{ArmState, Robot};
use wholearm::world::obstacle::at;
use wholearm::world::{
    CloudSettings, Obstacle, ObstacleId, ObstacleSet, ObstacleShape, ObstacleSource, PointCloud, VoxelGrid,
};

use super::common::robot;

use wholearm::bench::EveryEntry;

fn config() -> ControllerConfig {
    ControllerConfig {
        solver: SolverConfig { time_limit: f64::INFINITY, ..SolverConfig::default() },
        ..ControllerConfig::default()
    }
}

/// Random obstacles of four kinds around the arm (some near, most not), for seed `k`.
fn clutter(rng: &mut SplitMix64, n: usize, around: &Vector3<f64>) -> Vec<Obstacle> {
    (0..n)
        .map(|i| {
            let spread = if i % 4 == 0 { 0.25 } else { 1.5 };
            let p = around
                + Vector3::new(
                    rng.between(-spread, spread),
                    rng.between(-spread, spread),
                    rng.between(-spread, spread),
                );
            let shape = match i % 4 {
                0 => ObstacleShape::Sphere { radius: rng.between(0.01, 0.05) },
                1 => ObstacleShape::Box { half_extents: Vector3::new(0.02, 0.03, rng.between(0.01, 0.2)) },
                2 => ObstacleShape::Capsule { radius: 0.02, half_length: rng.between(0.01, 0.2) },
                _ => ObstacleShape::Cylinder { radius: 0.02, half_length: rng.between(0.01, 0.2) },
            };
            Obstacle { name: format!("o{i}"), shape, pose: at(p.x, p.y, p.z) }
        })
        .collect()
}

/// Over random clutter of 10–3000 obstacles, some moving every tick (the broad phase refitted) and the tree
/// rebuilt midway, a closed loop through the broad phase commands bit for bit what the same loop commands testing
/// every obstacle.
#[test]
fn the_broad_phase_commands_what_testing_every_obstacle_commands() {
    let robot = robot("scenarios/robots/octarm.toml");
    let home = ArmState::new(&robot).unwrap();
    let mid = home.chain().point(wholearm::kinematics::BackbonePoint { section: 1, fraction: 0.5 }).translation.vector;
    let tip = home.chain().tip().translation.vector;
    let mut rng = SplitMix64::new(41, 0);
    let mut near_seen = 0;
    for n in [10, 200, 3000] {
        let mut set = ObstacleSet::from_obstacles(clutter(&mut rng, n, &mid)).unwrap();
        let mut loops: Vec<(Controller, Output, Vec<f64>)> = (0..2)
            .map(|_| {
                let c = Controller::new(robot.clone(), config()).unwrap();
                let out = c.output();
                (c, out, home.actuators().to_vec())
            })
            .collect();
        let command = Command::tip(TipCommand::Position(PositionTarget::new(tip + Vector3::new(0.15, 0.1, -0.1))));
        for k in 0..150 {
            for j in (0..n).step_by(7) {
                let p = set.entries()[j].obstacle().pose.translation.vector + Vector3::new(0.0, 0.001, 0.0);
                set.set_pose(ObstacleId(j), at(p.x, p.y, p.z)).unwrap();
            }
            if k == 75 {
                set.reindex();
            }
            let every = EveryEntry(&set);
            let sources: [&dyn ObstacleSource; 2] = [&set, &every];
            for ((c, out, q), source) in loops.iter_mut().zip(sources) {
                c.tick(&Input::new(q, 0.002, &command, source), out);
                for (qi, r) in q.iter_mut().zip(&out.rates) {
                    *qi += r * 0.002;
                }
            }
            let (a, b) = (&loops[0].1, &loops[1].1);
            assert_eq!(a.rates, b.rates, "n {n} tick {k}");
            assert_eq!(a.diagnostics.near_pairs, b.diagnostics.near_pairs, "n {n} tick {k}");
            assert_eq!(a.diagnostics.min_clearance, b.diagnostics.min_clearance, "n {n} tick {k}");
            near_seen += a.diagnostics.near_pairs;
        }
    }
    assert!(near_seen > 100, "the clutter never came near the arm ({near_seen} pairs)");
}

/// Points sampled on a box's faces facing `from` (a grid `step` apart) plus Gaussian noise of `noise` m.
fn sampled_box(
    centre: Vector3<f64>,
    half: Vector3<f64>,
    step: f64,
    noise: f64,
    rng: &mut SplitMix64,
) -> Vec<Vector3<f64>> {
    let mut points = Vec::new();
    for axis in 0..3 {
        for side in [-1.0, 1.0] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let (nu, nv) = ((2.0 * half[u] / step) as usize, (2.0 * half[v] / step) as usize);
            for i in 0..=nu {
                for j in 0..=nv {
                    let mut p = centre;
                    p[axis] += side * half[axis];
                    p[u] += -half[u] + i as f64 * step;
                    p[v] += -half[v] + j as f64 * step;
                    points.push(p + noise * Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()));
                }
            }
        }
    }
    points
}

/// The least distance between the arm's body (its capsules at `q`) and a box, exactly.
fn clearance_to_box(robot: &Robot, q: &[f64], centre: Vector3<f64>, half: Vector3<f64>) -> f64 {
    let set = ObstacleSet::from_obstacles([Obstacle {
        name: "box".into(),
        shape: ObstacleShape::Box { half_extents: half },
        pose: at(centre.x, centre.y, centre.z),
    }])
    .unwrap();
    let mut c = Controller::new(robot.clone(), config()).unwrap();
    let mut out = c.output();
    c.tick(&Input::new(q, 0.002, &Command::default(), &set), &mut out);
    let mut state = ArmState::new(robot).unwrap();
    state.set_actuators(robot, q).unwrap();
    let mut caps = Vec::new();
    wholearm::kinematics::backbone::capsules(state.chain(), &robot.body_radii(), 16, &mut caps);
    let mut query = wholearm::world::ProximityQuery::new();
    caps.iter()
        .filter_map(|cap| query.capsule(&cap.a, &cap.b, cap.radius, &set.entries()[0], 1.0))
        .map(|p| p.distance)
        .fold(f64::INFINITY, f64::min)
}

/// The arm is sent through a box it must go around; the controller sees only points sampled on the box with 2 mm
/// of noise (a cloud), or the box's voxels (a grid): the true body keeps within a few millimetres of the safe
/// distance from the true box in both, as it does when it is given the box itself, and all three reach about
/// the same place.
#[test]
fn a_cloud_or_a_voxel_grid_is_kept_clear_of_like_the_shape_it_samples() {
    let robot = robot("scenarios/robots/octarm.toml");
    let home = ArmState::new(&robot).unwrap();
    let tip = home.chain().tip().translation.vector;
    // A box beside the distal section, in the way of a target on its other side.
    let (centre, half) = (tip + Vector3::new(0.16, 0.0, -0.15), Vector3::new(0.05, 0.15, 0.12));
    let target = tip + Vector3::new(0.35, 0.0, -0.2);
    let mut rng = SplitMix64::new(43, 0);
    let points = sampled_box(centre, half, 0.01, 0.002, &mut rng);
    let settings = CloudSettings { point_radius: 0.006, ..CloudSettings::default() };

    let shape = ObstacleSet::from_obstacles([Obstacle {
        name: "box".into(),
        shape: ObstacleShape::Box { half_extents: half },
        pose: at(centre.x, centre.y, centre.z),
    }])
    .unwrap();
    let mut cloud = ObstacleSet::new();
    let mut c = PointCloud::with_capacity("scan", points.len(), settings).unwrap();
    c.set_points(&points).unwrap();
    cloud.add_cloud(c).unwrap();
    let voxel = 0.02;
    let dims = [7usize, 17, 14];
    let origin = centre - Vector3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64) * voxel * 0.5;
    let occupied: Vec<u8> = (0..dims.iter().product::<usize>())
        .map(|i| {
            let (x, y, z) = (i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1]));
            let c = origin + voxel * Vector3::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5) - centre;
            u8::from(c.x.abs() < half.x && c.y.abs() < half.y && c.z.abs() < half.z)
        })
        .collect();
    let mut grid = ObstacleSet::new();
    let mut g = PointCloud::with_capacity("map", 4000, CloudSettings::default()).unwrap();
    g.set_voxels(&VoxelGrid { origin, size: voxel, dims, occupied: &occupied }).unwrap();
    grid.add_cloud(g).unwrap();

    let command = Command::tip(TipCommand::Position(PositionTarget::new(target)));
    let mut finals = Vec::new();
    for (name, set) in [("shape", &shape), ("cloud", &cloud), ("voxels", &grid)] {
        let mut ctrl = Controller::new(robot.clone(), config()).unwrap();
        let mut out = ctrl.output();
        let mut q = home.actuators().to_vec();
        let mut least = f64::INFINITY;
        let mut rows = 0;
        for k in 0..1500 {
            ctrl.tick(&Input::new(&q, 0.002, &command, set), &mut out);
            assert!(out.rates.iter().all(|r| r.is_finite()), "{name} tick {k}");
            rows += out.diagnostics.collision_rows;
            for (qi, r) in q.iter_mut().zip(&out.rates) {
                *qi += r * 0.002;
            }
            if k % 50 == 0 {
                least = least.min(clearance_to_box(&robot, &q, centre, half));
            }
        }
        least = least.min(clearance_to_box(&robot, &q, centre, half));
        assert!(rows > 0, "{name}: the box never constrained the arm");
        assert!(least > 0.005, "{name}: the body came within {least} m of the box (safe distance 0.01)");
        let mut state = ArmState::new(&robot).unwrap();
        state.set_actuators(&robot, &q).unwrap();
        finals.push((name, state.chain().tip().translation.vector));
    }
    for (name, p) in &finals[1..] {
        assert!(
            (p - finals[0].1).norm() < 0.05,
            "{name} ended {} m from the shape run's tip",
            (p - finals[0].1).norm()
        );
    }
}

/// Frames are swapped in whole and in O(1): after a swap the controller sees the new frame (a point in the arm's
/// way appears in its pairs) and the caller holds the old one; a frame over the capacity is refused with both
/// numbers and the cloud keeps its last frame; the set refuses a ninth cloud and an unknown handle.
#[test]
fn frames_swap_whole_and_capacities_are_refused_with_their_numbers() {
    let robot = robot("scenarios/robots/octarm.toml");
    let home = ArmState::new(&robot).unwrap();
    let tip = home.chain().tip().translation.vector;
    let mut set = ObstacleSet::new();
    let id = set.add_cloud(PointCloud::with_capacity("depth", 100, CloudSettings::default()).unwrap()).unwrap();
    let mut frame = PointCloud::with_capacity("depth", 100, CloudSettings::default()).unwrap();
    frame.set_points(&[tip + Vector3::new(0.09, 0.0, -0.02)]).unwrap();
    let mut ctrl = Controller::new(robot.clone(), config()).unwrap();
    let mut out = ctrl.output();
    let q = home.actuators().to_vec();
    let command = Command::default();
    ctrl.tick(&Input::new(&q, 0.002, &command, &set), &mut out);
    assert_eq!(out.diagnostics.near_pairs, 0);
    set.swap_cloud(id, &mut frame).unwrap();
    assert_eq!((set.clouds()[0].len(), frame.len()), (1, 0));
    ctrl.tick(&Input::new(&q, 0.002, &command, &set), &mut out);
    assert!(out.diagnostics.near_pairs > 0 && out.diagnostics.min_clearance < 0.06, "{:?}", out.diagnostics);
    let e = frame.set_points(&vec![Vector3::zeros(); 101]).unwrap_err().to_string();
    assert_eq!(e, "point cloud \"depth\": a frame of 101 points exceeds the cloud's capacity of 100");
    for _ in 1..8 {
        set.add_cloud(PointCloud::with_capacity("more", 1, CloudSettings::default()).unwrap()).unwrap();
    }
    let e = set.add_cloud(PointCloud::with_capacity("ninth", 1, CloudSettings::default()).unwrap()).unwrap_err();
    assert_eq!(e.to_string(), "point cloud \"ninth\": a set holds at most 8 point clouds");
    let e = set.swap_cloud(wholearm::world::CloudId(9), &mut frame).unwrap_err();
    assert!(e.to_string().contains("no cloud #9 (the set has 8)"), "{e}");
}

const DEPTH: &str = "sample_spacing = 0.008                           # m between samples on the pipes' surfaces
noise = 0.002                                    # m, σ per axis
seed = 3
rate = 10                                        # frames per second (a spinning lidar's), each a new sample of the pipes
";

/// The shipped reach among pipes the controller sees only as a depth sensor's noisy points, 10 new frames a
/// second: it passes, the rows came from the points (the controller's clearance is to them), and the physics
/// check, which holds the true pipes, finds the true body kept clear of them by about the safe distance. The same
/// run with the first frame alone passes too, and differs (the frames changed what the controller saw). The first
/// frame written to a PLY file and read back gives that single-frame run again.
#[test]
fn a_reach_among_pipes_seen_as_points_keeps_clear_of_the_true_pipes() {
    use wholearm::run::{Cancel, run};
    use wholearm::scenario::Scenario;
    let s = Scenario::from_file("scenarios/reach-pipes-depth.toml").unwrap();
    let depth = s.depth.as_ref().expect("a depth sensor");
    assert!(depth.points.len() > 5000, "{} points", depth.points.len());
    let set = s.obstacle_set(true).unwrap();
    assert_eq!((set.len(), set.clouds().len()), (0, 1), "the controller sees points only");
    let summary = run(&s, &Cancel::new()).unwrap();
    assert_eq!(summary.verdict, "pass", "{:?}", summary.criteria);
    let (truth, model) = (summary.min_true_clearance.unwrap(), summary.min_clearance.unwrap());
    assert!(model < 0.02, "the points never constrained the arm ({model} m)");
    assert!(truth > 0.007, "the true body came within {truth} m of the true pipes");

    let single =
        Scenario { depth: Some(wholearm::scenario::depth::DepthCloud { rate: None, ..depth.clone() }), ..s.clone() };
    let once = run(&single, &Cancel::new()).unwrap();
    assert_eq!(once.verdict, "pass");
    assert_ne!(once.min_clearance, summary.min_clearance, "the frames did not change what the controller saw");

    let dir = super::common::TempDir::new("depth-ply");
    let mut ply = format!("ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nend_header\n", depth.points.len()).into_bytes();
    for p in &depth.points {
        for c in p.iter() {
            ply.extend_from_slice(&c.to_le_bytes());
        }
    }
    std::fs::write(dir.path("scan.ply"), ply).unwrap();
    let file = dir.path("from-file.toml");
    super::common::scenario_copy("reach-pipes-depth.toml", &file, &[(DEPTH, "file = \"scan.ply\"\n")]);
    let from_file = Scenario::from_file(&file).unwrap();
    assert_eq!(from_file.depth.as_ref().unwrap().points, depth.points);
    let again = run(&from_file, &Cancel::new()).unwrap();
    assert_eq!((again.verdict, again.min_true_clearance), ("pass", once.min_true_clearance));
}

/// Bad `[sensors.depth]` sections are refused naming the file, the field and the value.
#[test]
fn bad_depth_sensors_name_the_field() {
    use wholearm::scenario::Scenario;
    let dir = super::common::TempDir::new("depth-bad");
    let cases = [
        (
            DEPTH,
            "sample_spacing = 0.008\nfile = \"scan.ply\"\n",
            "sensors.depth.file = \"scan.ply\": either a file (one frame) or sample_spacing/noise/seed/rate, not both",
        ),
        (DEPTH, "file = \"missing.xyz\"\n", "sensors.depth.file = \"missing.xyz\""),
        (DEPTH, "per_capsule = 0\n", "per_capsule = 0 must be between 1 and 8"),
        ("noise = 0.002  ", "noise = -0.5  ", "sensors.depth.noise = -0.5: must be between 0 and 0.1 m"),
        ("rate = 10", "rate = 500.5", "sensors.depth.rate = 500.5: must be between 1 and 100 Hz"),
        ("point_radius = 0.006", "point_radius = 0.006\nfov = 60", "fov"),
    ];
    for (i, (from, to, expect)) in cases.iter().enumerate() {
        let file = dir.path(&format!("bad{i}.toml"));
        super::common::scenario_copy("reach-pipes-depth.toml", &file, &[(from, to)]);
        let e = Scenario::from_file(&file).unwrap_err().to_string();
        assert!(e.contains(&file.display().to_string()) && e.contains(expect), "case {i}: {e}");
    }
    // A grasp or an exploration plans against shapes: a depth sensor is refused there.
    let file = dir.path("grasp-depth.toml");
    let mut text = std::fs::read_to_string("scenarios/grasp-cylinder.toml").unwrap();
    text = text.replace("\"robots/", &format!("\"{}/scenarios/robots/", std::env::current_dir().unwrap().display()));
    text.push_str("\n[sensors.depth]\nsample_spacing = 0.01\n");
    std::fs::write(&file, text).unwrap();
    let e = Scenario::from_file(&file).unwrap_err().to_string();
    assert!(e.contains("sensors.depth") && e.contains("for reach tasks"), "{e}");
    std::fs::write(dir.path("bad.xyz"), "0 0 0\n1 nan? 2\n").unwrap();
    let file = dir.path("badpoints.toml");
    super::common::scenario_copy("reach-pipes-depth.toml", &file, &[(DEPTH, "file = \"bad.xyz\"\n")]);
    let e = Scenario::from_file(&file).unwrap_err().to_string();
    assert!(e.contains("bad.xyz:2: y = nan?: is not a number"), "{e}");
}
