//! Claim: after construction (and the output buffer), `Controller::tick` performs no heap allocation: checked with
//! a counting global allocator over ticks that exercise every stage (a pose, shape and pointing target, obstacles
//! of every kind near the arm and one penetrating it, three of every kind penetrating it at once and moving through
//! it, the QP with collision rows, a relaxed re-solve, and the fallback path), on the Rust and the C path.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector3;
use wholearm::control::*;
use wholearm::robot::{ArmState, Robot};
use wholearm::world::convert::to_isometry;
use wholearm::world::obstacle::at;
use wholearm::world::{Obstacle, ObstacleSet, ObstacleShape, Tunnel};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Only the test thread's allocations between the two marks count (the harness has threads of its own).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    COUNTING.try_with(|c| c.get()).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The default configuration without the solver's wall-clock limit: an unoptimised test build under load would
/// otherwise fall back on time.
fn unlimited() -> ControllerConfig {
    ControllerConfig {
        solver: SolverConfig { time_limit: f64::INFINITY, ..SolverConfig::default() },
        ..ControllerConfig::default()
    }
}

fn obstacles_around(tip: Vector3<f64>) -> ObstacleSet {
    let o = |name: &str, shape, pose| Obstacle { name: name.into(), shape, pose };
    ObstacleSet::from_obstacles([
        o("sphere", ObstacleShape::Sphere { radius: 0.05 }, at(tip.x + 0.09, tip.y, tip.z)),
        o("box", ObstacleShape::Box { half_extents: Vector3::new(0.05, 0.05, 0.3) }, at(-0.12, 0.0, 0.5)),
        o("cylinder", ObstacleShape::Cylinder { radius: 0.03, half_length: 0.3 }, at(0.0, 0.1, 0.4)),
        o("capsule", ObstacleShape::Capsule { radius: 0.03, half_length: 0.2 }, at(0.0, -0.1, 0.7)),
        o(
            "hull",
            ObstacleShape::ConvexMesh {
                points: vec![
                    Vector3::new(0.1, 0.0, 0.2),
                    Vector3::new(0.2, 0.1, 0.2),
                    Vector3::new(0.2, -0.1, 0.2),
                    Vector3::new(0.15, 0.0, 0.35),
                ],
            },
            at(0.0, 0.0, 0.0),
        ),
        o(
            "wall",
            ObstacleShape::TriMesh {
                vertices: vec![
                    Vector3::new(-0.1, -0.5, 0.0),
                    Vector3::new(-0.1, 0.5, 0.0),
                    Vector3::new(-0.1, 0.0, 1.2),
                ],
                triangles: vec![[0, 1, 2]],
            },
            at(0.0, 0.0, 0.0),
        ),
        o(
            "tunnel",
            ObstacleShape::Tunnel(Tunnel {
                block_half_extents: Vector3::new(0.2, 0.2, 0.05),
                centreline: vec![Vector3::new(0.0, 0.0, -0.1), Vector3::new(0.0, 0.0, 0.1)],
                radius: 0.08,
            }),
            at(0.0, 0.0, 0.15),
        ),
        // Overlaps the base section: a penetrating query (EPA) every tick.
        o("inside", ObstacleShape::Box { half_extents: Vector3::new(0.04, 0.04, 0.04) }, at(0.03, 0.0, 0.1)),
    ])
    .unwrap()
}

#[test]
fn tick_does_not_allocate() {
    for path in ["scenarios/robots/octarm.toml", "scenarios/robots/air-octor.toml"] {
        let robot = Robot::from_file(path).unwrap();
        let home = ArmState::new(&robot).unwrap();
        let mut q = home.actuators().to_vec();
        let tip = home.chain().tip().translation.vector;
        let obstacles = obstacles_around(tip);
        let target = to_isometry(home.chain().tip()) * nalgebra::Isometry3::translation(0.1, 0.05, -0.1);
        let command = Command {
            tip: TipCommand::Pose(PoseTarget::new(target)),
            shapes: vec![ShapeTarget::new(0).curvature(1.0, 0.5)],
            points: vec![],
            posture: None,
            pointing: Some(PointingTarget::point(tip + Vector3::new(0.2, 0.1, 0.3))),
        };
        let config = unlimited();
        let mut controller = Controller::new(robot.clone(), config).unwrap();
        let mut out = controller.output();
        let mut statuses = std::collections::BTreeSet::new();
        let mut total_rows = 0;
        let mut outside = q.clone();
        outside[0] = robot.limits.travel[0].max * 1.5;
        for k in 0..400 {
            // Every 50th tick: a measurement outside the travel, and one that is not finite.
            let measured = match k % 50 {
                10 => outside.as_slice(),
                20 => &[f64::NAN; 1][..],
                _ => q.as_slice(),
            };
            ALLOCATIONS.store(0, Ordering::Relaxed);
            COUNTING.with(|c| c.set(true));
            let status = controller.tick(&Input::new(measured, 0.002, &command, &obstacles), &mut out);
            COUNTING.with(|c| c.set(false));
            let n = ALLOCATIONS.load(Ordering::Relaxed);
            assert_eq!(n, 0, "{path}: tick {k} ({status:?}) allocated {n} times");
            statuses.insert(status.name());
            total_rows += out.diagnostics.collision_rows;
            if measured.len() == q.len() && measured[0] == q[0] {
                for (qi, r) in q.iter_mut().zip(&out.rates) {
                    *qi += r * 0.002;
                }
            }
        }
        assert!(total_rows > 0, "{path}: no collision rows were exercised");
        assert!(statuses.contains("invalid_input"), "{path}: {statuses:?}");
    }
}

/// Three obstacles of every kind at once, each overlapping the arm's backbone (centred on a backbone point, offset
/// a little, turned), that move a little every tick: every tick runs many penetrating queries (EPA for boxes,
/// cylinders, hulls and triangles), from ever new starting simplices.
fn overlapping(home: &ArmState) -> ObstacleSet {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    let mut points = Vec::new();
    wholearm::kinematics::backbone::sample_points(home.chain(), 8, &mut points);
    let mut obstacles = Vec::new();
    let kinds = ["sphere", "box", "cylinder", "capsule", "hull", "wall", "tunnel"];
    for (k, kind) in kinds.iter().enumerate() {
        for j in 0..3 {
            let n = k * 3 + j;
            let p = points[(n * 5 + 2) % points.len()].1;
            let offset = Vector3::new(0.004 * (j as f64 - 1.0), 0.003 * ((n % 3) as f64 - 1.0), 0.0);
            let turn = UnitQuaternion::from_euler_angles(0.3 * n as f64, 0.2 * j as f64, 0.1 * k as f64);
            let pose = Isometry3::from_parts(Translation3::from(p + offset), turn);
            let shape = match *kind {
                "sphere" => ObstacleShape::Sphere { radius: 0.03 },
                "box" => ObstacleShape::Box { half_extents: Vector3::new(0.03, 0.04, 0.05) },
                "cylinder" => ObstacleShape::Cylinder { radius: 0.03, half_length: 0.05 },
                "capsule" => ObstacleShape::Capsule { radius: 0.02, half_length: 0.04 },
                "hull" => ObstacleShape::ConvexMesh {
                    points: vec![
                        Vector3::new(0.04, 0.0, -0.03),
                        Vector3::new(-0.03, 0.04, -0.03),
                        Vector3::new(-0.03, -0.04, -0.03),
                        Vector3::new(0.01, 0.01, 0.05),
                        Vector3::new(0.0, -0.02, 0.04),
                    ],
                },
                "wall" => ObstacleShape::TriMesh {
                    vertices: vec![
                        Vector3::new(-0.1, -0.1, 0.0),
                        Vector3::new(0.1, -0.1, 0.0),
                        Vector3::new(0.0, 0.1, 0.0),
                        Vector3::new(0.0, 0.0, 0.08),
                    ],
                    triangles: vec![[0, 1, 2], [0, 1, 3], [1, 2, 3], [2, 0, 3]],
                },
                _ => ObstacleShape::Tunnel(Tunnel {
                    block_half_extents: Vector3::new(0.1, 0.1, 0.03),
                    centreline: vec![Vector3::new(0.02, 0.0, -0.05), Vector3::new(0.02, 0.0, 0.05)],
                    radius: 0.03,
                }),
            };
            obstacles.push(Obstacle { name: format!("{kind}{j}"), shape, pose });
        }
    }
    ObstacleSet::from_obstacles(obstacles).unwrap()
}

/// The tester's case (issue 11): several obstacles overlapping the arm at once, of every kind, after warm-up. No
/// tick allocates, on either robot, while the obstacles move through the arm.
#[test]
fn tick_does_not_allocate_with_many_obstacles_overlapping_the_arm() {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    for path in ["scenarios/robots/octarm.toml", "scenarios/robots/air-octor.toml"] {
        let robot = Robot::from_file(path).unwrap();
        let home = ArmState::new(&robot).unwrap();
        let mut q = home.actuators().to_vec();
        let mut obstacles = overlapping(&home);
        let poses: Vec<Isometry3<f64>> = obstacles.entries().iter().map(|e| e.obstacle().pose).collect();
        let command = Command {
            tip: TipCommand::Position(PositionTarget::new(home.chain().tip().translation.vector + Vector3::x() * 0.1)),
            ..Command::default()
        };
        let config = unlimited();
        let mut controller = Controller::new(robot.clone(), config).unwrap();
        let mut out = controller.output();
        let (mut penetrating_ticks, mut most_near) = (0, 0);
        for k in 0..300 {
            // Every obstacle drifts and turns a little each tick (within a few millimetres of its start).
            for (i, start) in poses.iter().enumerate() {
                let phase = 0.37 * k as f64 + i as f64;
                let shift = Translation3::new(0.003 * phase.sin(), 0.003 * phase.cos(), 0.002 * (2.0 * phase).sin());
                let turn = UnitQuaternion::from_euler_angles(0.05 * phase.sin(), 0.04 * phase.cos(), 0.03 * phase);
                let pose = Isometry3::from_parts(shift * start.translation, turn * start.rotation);
                obstacles.set_pose(wholearm::world::ObstacleId(i), pose).unwrap();
            }
            ALLOCATIONS.store(0, Ordering::Relaxed);
            COUNTING.with(|c| c.set(true));
            let status = controller.tick(&Input::new(&q, 0.002, &command, &obstacles), &mut out);
            COUNTING.with(|c| c.set(false));
            let n = ALLOCATIONS.load(Ordering::Relaxed);
            assert_eq!(n, 0, "{path}: tick {k} ({status:?}) allocated {n} times");
            if out.diagnostics.faults.contains(FaultSet::PENETRATION) {
                penetrating_ticks += 1;
            }
            most_near = most_near.max(out.diagnostics.near_pairs);
            for (qi, r) in q.iter_mut().zip(&out.rates) {
                *qi += r * 0.002;
            }
        }
        assert!(penetrating_ticks > 250, "{path}: only {penetrating_ticks} ticks penetrated");
        assert!(most_near >= 21, "{path}: at most {most_near} near pairs");
    }
}

/// Clutter at sensor scale: 20 000 obstacles (the broad phase) of which some move every tick (refits, and a
/// rebuild of the tree in place), 5 000 tiny balls packed beside the tip, and a point cloud whose next frame is prepared and swapped in every tick, and a voxel grid: no
/// move, frame, swap or tick allocates.
#[test]
fn clutter_moves_frames_and_swaps_do_not_allocate() {
    use wholearm::world::{CloudSettings, ObstacleId, PointCloud, VoxelGrid};
    let robot = Robot::from_file("scenarios/robots/octarm.toml").unwrap();
    let home = ArmState::new(&robot).unwrap();
    let mut q = home.actuators().to_vec();
    let tip = home.chain().tip().translation.vector;
    let far = (0..20_000).map(|i| {
        let a = i as f64 * 0.618;
        let p = Vector3::new(3.0 * a.cos(), 3.0 * a.sin(), (i % 100) as f64 * 0.05);
        Obstacle { name: format!("far {i}"), shape: ObstacleShape::Sphere { radius: 0.01 }, pose: at(p.x, p.y, p.z) }
    });
    // 5000 tiny balls in a cube around the tip: more than the candidate list holds when the arm is among them.
    let near = (0..5000).map(|i| {
        let p = tip
            + 0.004 * Vector3::new((i % 17) as f64 - 8.0, ((i / 17) % 17) as f64 - 8.0, (i / 289) as f64 - 8.0)
            + Vector3::new(0.12, 0.0, 0.0);
        Obstacle { name: format!("near {i}"), shape: ObstacleShape::Sphere { radius: 0.001 }, pose: at(p.x, p.y, p.z) }
    });
    let mut obstacles = ObstacleSet::from_obstacles(far.chain(near)).unwrap();
    let frame_points = |k: usize| -> Vec<Vector3<f64>> {
        (0..3000)
            .map(|i| tip + Vector3::new(-0.1 - 0.0001 * k as f64, 0.0002 * i as f64 - 0.3, 0.0001 * (i % 50) as f64))
            .collect()
    };
    let frames: Vec<Vec<Vector3<f64>>> = (0..4).map(frame_points).collect();
    let settings = CloudSettings::default();
    let mut held = PointCloud::with_capacity("depth", 4000, settings).unwrap();
    held.set_points(&frames[0]).unwrap();
    let cloud = obstacles.add_cloud(held).unwrap();
    let mut next = PointCloud::with_capacity("depth", 4000, settings).unwrap();
    let occupied = vec![1u8; 8 * 8 * 8];
    let grid_origin = tip + Vector3::new(0.0, 0.12, -0.05);
    let mut map = PointCloud::with_capacity("map", 1000, settings).unwrap();
    map.set_voxels(&VoxelGrid { origin: grid_origin, size: 0.01, dims: [8, 8, 8], occupied: &occupied }).unwrap();
    let map_id = obstacles.add_cloud(map).unwrap();
    let mut next_map = PointCloud::with_capacity("map", 1000, settings).unwrap();
    let command = Command {
        tip: TipCommand::Position(PositionTarget::new(tip + Vector3::new(0.15, 0.0, -0.05))),
        ..Command::default()
    };
    let config = unlimited();
    let mut controller = Controller::new(robot.clone(), config).unwrap();
    let mut out = controller.output();
    let mut most_near = 0;
    for k in 0..200 {
        ALLOCATIONS.store(0, Ordering::Relaxed);
        COUNTING.with(|c| c.set(true));
        for j in (k % 7..20_000).step_by(97) {
            let a = j as f64 * 0.618 + 0.001 * k as f64;
            obstacles.set_pose(ObstacleId(j), at(3.0 * a.cos(), 3.0 * a.sin(), (j % 100) as f64 * 0.05)).unwrap();
        }
        if k == 100 {
            obstacles.reindex();
        }
        next.set_points(&frames[k % frames.len()]).unwrap();
        obstacles.swap_cloud(cloud, &mut next).unwrap();
        let grid = VoxelGrid {
            origin: grid_origin + Vector3::new(0.0, 0.0001 * k as f64, 0.0),
            size: 0.01,
            dims: [8, 8, 8],
            occupied: &occupied,
        };
        next_map.set_voxels(&grid).unwrap();
        obstacles.swap_cloud(map_id, &mut next_map).unwrap();
        let status = controller.tick(&Input::new(&q, 0.002, &command, &obstacles), &mut out);
        COUNTING.with(|c| c.set(false));
        let n = ALLOCATIONS.load(Ordering::Relaxed);
        assert_eq!(n, 0, "tick {k} ({status:?}) allocated {n} times");
        most_near = most_near.max(out.diagnostics.near_pairs);
        for (qi, r) in q.iter_mut().zip(&out.rates) {
            *qi += r * 0.002;
        }
    }
    assert!(most_near > 20, "at most {most_near} near pairs");
}

/// Queueing a tick's record for the log (the real-time policy: drop when full) allocates nothing either.
#[test]
fn queueing_a_log_record_does_not_allocate() {
    use wholearm::log::{Backpressure, LogSetup, Recorder, TickRecord};
    use wholearm::run::{Cancel, run_with};
    use wholearm::scenario::Scenario;
    let mut s = Scenario::from_file("scenarios/reach-pillar.toml").unwrap();
    s.duration = 0.1;
    let mut records = Vec::new();
    run_with(&s, &Cancel::new(), |v| records.push(TickRecord::new(v, &s.base))).unwrap();
    let path = std::env::temp_dir().join(format!("wholearm-noalloc-{}.mcap", std::process::id()));
    let recorder = Recorder::start(LogSetup {
        queue: 64,
        backpressure: Backpressure::Drop,
        provenance: None,
        ..wholearm::run::log_setup(&s, &path)
    })
    .unwrap();
    for r in records.iter().cycle().take(2000) {
        ALLOCATIONS.store(0, Ordering::Relaxed);
        COUNTING.with(|c| c.set(true));
        recorder.record(r);
        COUNTING.with(|c| c.set(false));
        assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), 0);
    }
    let stats = recorder.finish(None).unwrap();
    assert_eq!(stats.ticks + stats.dropped, 2000);
    std::fs::remove_file(path).ok();
}

/// An octarm controller made through the C ABI, with no solver time limit (reproducible ticks).
fn c_controller() -> *mut wholearm::ffi::WaController {
    use wholearm::ffi::*;
    let path = std::ffi::CString::new("scenarios/robots/octarm.toml").unwrap();
    let mut config = WaConfig::default();
    assert_eq!(unsafe { wa_config_default(&mut config) }, WA_OK);
    config.solver_time_limit = f64::INFINITY;
    let mut c = std::ptr::null_mut();
    assert_eq!(unsafe { wa_controller_new(WA_ABI_VERSION, path.as_ptr(), &config, &mut c) }, WA_OK);
    c
}

/// Through the C ABI: `wa_tick` (valid ticks, late ones, rejected input with its error text, stalled actuators,
/// a tip and a shape reading every tick, rejected readings and structurally bad ones with their texts),
/// `wa_set_obstacle_pose`, `wa_set_obstacle_contact`, `wa_set_tip_position`, `wa_set_shape_target` and
/// `wa_tip_pose` allocate nothing.
#[test]
fn the_c_abi_real_time_calls_do_not_allocate() {
    use wholearm::ffi::*;
    let c = c_controller();
    let m = unsafe { wa_actuator_count(c) } as usize;
    let mut q = vec![0.0; m];
    unsafe { wa_home_actuators(c, q.as_mut_ptr(), m) };
    let ball = WaObstacle {
        kind: WA_SPHERE,
        dims: [0.05, 0.0, 0.0],
        pose: WaPose { position: [0.12, 0.0, 0.6], quaternion: [0.0, 0.0, 0.0, 1.0] },
        ..WaObstacle::default()
    };
    assert_eq!(unsafe { wa_set_obstacles(c, &ball, 1) }, WA_OK);
    let target = [0.1, 0.05, 0.9];
    let mut rates = vec![0.0; m];
    let mut d = WaDiagnostics::default();
    let mut tip = WaPose::default();
    let mut codes = std::collections::BTreeSet::new();
    let mut faults = 0;
    let mut shape = [WaShapePoint::default(); 4];
    for k in 0..300 {
        // A tracker 2 ms late, 1 cm below the model's tip; a shape reading of four points on the middle section;
        // every 30th tick a NaN pose, every 70th a count over the maximum.
        let t = 0.002 * k as f64;
        unsafe { wa_tip_pose(c, q.as_ptr(), m, &mut tip) };
        let mut sensors = WaSensors { has_tip: 1, tip, tip_time: t - 0.002, ..WaSensors::default() };
        sensors.tip.position[2] -= 0.01;
        if k % 30 == 29 {
            sensors.tip.position[0] = f64::NAN;
        }
        for (i, p) in shape.iter_mut().enumerate() {
            *p = WaShapePoint { section: 1, fraction: 0.25 * (i + 1) as f64, position: tip.position };
        }
        (sensors.shape, sensors.shape_count, sensors.shape_time) = (shape.as_ptr(), shape.len(), t - 0.004);
        if k % 70 == 69 {
            sensors.shape_count = WA_MAX_SHAPE_POINTS as usize + 1;
        }
        let mut measured = q.clone();
        if k % 50 == 20 {
            measured[2] = f64::NAN;
        }
        let elapsed = if k % 40 == 39 { 0.008 } else { 0.002 };
        let mut pose = ball.pose;
        pose.position[1] = 0.001 * k as f64;
        let velocity = [0.0, 0.5, 0.0];
        ALLOCATIONS.store(0, Ordering::Relaxed);
        COUNTING.with(|c| c.set(true));
        unsafe {
            wa_set_obstacle_pose(c, 0, &pose, velocity.as_ptr());
            wa_set_tip_position(c, target.as_ptr());
            wa_set_shape_target(c, 1, f64::NAN, 1.0, 0.3);
            wa_set_obstacle_contact(c, 0, if k % 2 == 0 { 5.0 } else { 0.0 }, 0.0);
        }
        let code =
            unsafe { wa_tick(c, measured.as_ptr(), m, t, 0.002, elapsed, &sensors, rates.as_mut_ptr(), m, &mut d) };
        unsafe { wa_tip_pose(c, q.as_ptr(), m, &mut tip) };
        COUNTING.with(|c| c.set(false));
        let n = ALLOCATIONS.load(Ordering::Relaxed);
        assert_eq!(n, 0, "tick {k} (code {code}) allocated {n} times");
        codes.insert(code);
        faults |= d.faults;
        // Actuator 4 is stuck.
        for (i, (qi, r)) in q.iter_mut().zip(&rates).enumerate() {
            if i != 4 {
                *qi += r * 0.002;
            }
        }
    }
    assert!(codes.contains(&WA_ERR_INPUT) && codes.contains(&WA_ERR_SIZE), "{codes:?}");
    assert!(faults & WA_FAULT_SENSOR_REJECTED != 0, "{faults:#b}");
    unsafe { wa_controller_free(c) };
}

/// Through the C ABI with a live view attached (`wa_live_start`, no viewer): a tick that queues its record for the
/// view allocates nothing either.
#[test]
fn the_c_abi_tick_with_a_live_view_does_not_allocate() {
    use wholearm::ffi::*;
    let c = c_controller();
    let m = unsafe { wa_actuator_count(c) } as usize;
    let mut q = vec![0.0; m];
    unsafe { wa_home_actuators(c, q.as_mut_ptr(), m) };
    let addr = std::ffi::CString::new("127.0.0.1:0").unwrap();
    assert_eq!(unsafe { wa_live_start(c, addr.as_ptr(), 0.002, std::ptr::null_mut()) }, WA_OK);
    let target = [0.1, 0.05, 0.9];
    assert_eq!(unsafe { wa_set_tip_position(c, target.as_ptr()) }, WA_OK);
    let mut rates = vec![0.0; m];
    for k in 0..600 {
        ALLOCATIONS.store(0, Ordering::Relaxed);
        COUNTING.with(|c| c.set(true));
        let code = unsafe {
            wa_tick(c, q.as_ptr(), m, 0.0, 0.002, 0.002, std::ptr::null(), rates.as_mut_ptr(), m, std::ptr::null_mut())
        };
        COUNTING.with(|c| c.set(false));
        let n = ALLOCATIONS.load(Ordering::Relaxed);
        assert_eq!(n, 0, "tick {k} (code {code}) allocated {n} times");
        for (qi, r) in q.iter_mut().zip(&rates) {
            *qi += r * 0.002;
        }
    }
    let mut dropped = 0;
    assert_eq!(unsafe { wa_live_stop(c, &mut dropped) }, WA_OK);
    unsafe { wa_controller_free(c) };
}

/// Through the C ABI: three obstacles of each C kind overlapping the arm at once, moved through it every tick with
/// `wa_set_obstacle_pose`; no `wa_tick` allocates.
#[test]
fn the_c_abi_tick_does_not_allocate_with_many_obstacles_overlapping_the_arm() {
    use wholearm::ffi::*;
    let c = c_controller();
    let m = unsafe { wa_actuator_count(c) } as usize;
    let mut q = vec![0.0; m];
    unsafe { wa_home_actuators(c, q.as_mut_ptr(), m) };
    let robot = Robot::from_file("scenarios/robots/octarm.toml").unwrap();
    let home = ArmState::new(&robot).unwrap();
    let mut points = Vec::new();
    wholearm::kinematics::backbone::sample_points(home.chain(), 8, &mut points);
    let kinds = [(WA_SPHERE, [0.03, 0.0, 0.0]), (WA_BOX, [0.03, 0.04, 0.05]), (WA_CYLINDER, [0.03, 0.05, 0.0])];
    let kinds = [kinds[0], kinds[1], kinds[2], (WA_CAPSULE, [0.02, 0.04, 0.0])];
    let mut obstacles = Vec::new();
    for (k, (kind, dims)) in kinds.iter().enumerate() {
        for j in 0..3 {
            let n = k * 3 + j;
            let p = points[(n * 5 + 2) % points.len()].1;
            let half = 0.15 * n as f64;
            obstacles.push(WaObstacle {
                kind: *kind,
                dims: *dims,
                pose: WaPose {
                    position: [p.x + 0.004 * (j as f64 - 1.0), p.y, p.z],
                    quaternion: [half.sin(), 0.0, 0.0, half.cos()],
                },
                ..WaObstacle::default()
            });
        }
    }
    assert_eq!(unsafe { wa_set_obstacles(c, obstacles.as_ptr(), obstacles.len()) }, WA_OK);
    let target = [home.chain().tip().translation.vector.x + 0.1, 0.0, home.chain().tip().translation.vector.z];
    let (mut rates, mut d) = (vec![0.0; m], WaDiagnostics::default());
    let mut penetrating = 0;
    for k in 0..300 {
        ALLOCATIONS.store(0, Ordering::Relaxed);
        COUNTING.with(|c| c.set(true));
        for (i, o) in obstacles.iter().enumerate() {
            let phase = 0.37 * k as f64 + i as f64;
            let mut pose = o.pose;
            pose.position[0] += 0.003 * phase.sin();
            pose.position[1] += 0.003 * phase.cos();
            pose.quaternion = [(0.5 * phase).sin() * 0.2, 0.0, 0.0, 1.0];
            unsafe { wa_set_obstacle_pose(c, i, &pose, std::ptr::null()) };
        }
        unsafe { wa_set_tip_position(c, target.as_ptr()) };
        let code =
            unsafe { wa_tick(c, q.as_ptr(), m, 0.0, 0.002, 0.002, std::ptr::null(), rates.as_mut_ptr(), m, &mut d) };
        COUNTING.with(|c| c.set(false));
        let n = ALLOCATIONS.load(Ordering::Relaxed);
        assert_eq!(n, 0, "tick {k} (code {code}) allocated {n} times");
        assert!(code >= 0, "tick {k}: code {code}");
        if d.faults & WA_FAULT_PENETRATION != 0 {
            penetrating += 1;
        }
        for (qi, r) in q.iter_mut().zip(&rates) {
            *qi += r * 0.002;
        }
    }
    assert!(penetrating > 250, "only {penetrating} ticks penetrated");
    unsafe { wa_controller_free(c) };
}

/// Through the C ABI, a planner's per-tick call allocates nothing either: `wa_planner_update` then `wa_tick`, over
/// an exploration from the alignment through the insertion (the planned backbone points and lengths), the dwell and the
/// retraction, and over a grasp's approach and wrap (point and shape targets).
#[test]
fn the_c_abi_planner_update_does_not_allocate() {
    use wholearm::ffi::*;
    let identity = WaPose { position: [0.0; 3], quaternion: [0.0, 0.0, 0.0, 1.0] };
    let tilt = 36.84f64.to_radians();
    let centreline = [0.0, 0.0, -0.15, 0.0, 0.0, 0.15];
    let explore = WaExploreTask {
        size: std::mem::size_of::<WaExploreTask>() as u32,
        base: identity,
        tunnel_pose: WaPose {
            position: [0.484, 0.0, 0.994],
            quaternion: [0.0, (tilt / 2.0).sin(), 0.0, (tilt / 2.0).cos()],
        },
        centreline: centreline.as_ptr(),
        centreline_points: 2,
        radius: 0.055,
        block_half_extents: [0.2, 0.2, 0.08],
        depth: 0.08,
        speed: 0.02,
        standoff: 0.03,
        max_speed: 0.06,
        ..WaExploreTask::default()
    };
    let can = WaObstacle {
        size: std::mem::size_of::<WaObstacle>() as u32,
        kind: WA_CYLINDER,
        dims: [0.09, 0.1, 0.0],
        pose: WaPose { position: [0.375, 0.18, 0.3], ..identity },
    };
    let grasp = WaGraspTask {
        size: std::mem::size_of::<WaGraspTask>() as u32,
        base: WaPose {
            position: [0.0, 0.0, 0.3],
            quaternion: [0.0, std::f64::consts::FRAC_1_SQRT_2, 0.0, std::f64::consts::FRAC_1_SQRT_2],
        },
        object: can,
        sections: 2,
        squeeze: 0.05,
        lift: 0.06,
        hold: 2.0,
        max_speed: 0.05,
        ..WaGraspTask::default()
    };
    for (name, ticks, until) in [("explore", 12_000, WA_PHASE_RETRACT), ("grasp", 4_000, WA_PHASE_WRAP)] {
        let c = c_controller();
        let mut p = std::ptr::null_mut();
        let code = match name {
            "explore" => unsafe { wa_planner_explore(c, &explore, &mut p) },
            _ => unsafe { wa_planner_grasp(c, &grasp, &mut p) },
        };
        assert_eq!(code, WA_OK, "{name}");
        let m = unsafe { wa_actuator_count(c) } as usize;
        let mut q = vec![0.0; m];
        unsafe { wa_home_actuators(c, q.as_mut_ptr(), m) };
        let (mut rates, mut d, mut step) = (vec![0.0; m], WaDiagnostics::default(), WaPlanStep::default());
        let mut phases = std::collections::BTreeSet::new();
        for k in 0..ticks {
            ALLOCATIONS.store(0, Ordering::Relaxed);
            COUNTING.with(|c| c.set(true));
            let planned = unsafe { wa_planner_update(p, c, k as f64 * 0.002, q.as_ptr(), m, &can.pose, &mut step) };
            let code = unsafe {
                wa_tick(c, q.as_ptr(), m, 0.0, 0.002, 0.002, std::ptr::null(), rates.as_mut_ptr(), m, &mut d)
            };
            COUNTING.with(|c| c.set(false));
            let n = ALLOCATIONS.load(Ordering::Relaxed);
            assert_eq!(
                (planned, n),
                (WA_OK, 0),
                "{name}: tick {k} (code {code}, phase {}) allocated {n} times",
                step.phase
            );
            phases.insert(step.phase);
            if step.phase == until {
                break;
            }
            for (qi, r) in q.iter_mut().zip(&rates) {
                *qi += r * 0.002;
            }
        }
        assert!(phases.contains(&until), "{name}: phases {phases:?}");
        unsafe { wa_planner_free(p) };
        unsafe { wa_controller_free(c) };
    }
}
