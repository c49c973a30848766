//! Claims about the per-tick QP controller on the shipped robots, each with an ideal plant (q += rate · dt):
//! it converges to reachable tip poses (< 1 mm, < 1°) from straight and bent starts; random runs never exceed a
//! rate or travel limit, never output NaN, and starts outside the travel limits move back inside; an obstacle
//! across the path is avoided with the safe clearance kept, and the target still reached; unreachable targets give
//! bounded, smooth best effort; a failed or cut-short solve still gives a safe command; ticks are deterministic;
//! obstacles read through another `ObstacleSource` (no pruning, a point cloud in a grid) give the same rates.

use nalgebra::{Isometry3, Vector3};
use proptest::prelude::*;
use wholearm::control::*;
use wholearm::kinematics::{BackbonePoint, Shape};
use wholearm::robot::{ArmState, Robot};
use wholearm::world::convert::to_isometry;
use wholearm::world::obstacle::at;
use wholearm::world::{Aabb3, Obstacle, ObstacleEntry, ObstacleSet, ObstacleShape, ObstacleSource};

use crate::common::*;

pub const DT: f64 = 0.002;

/// The default configuration without the solver's wall-clock limit: tests run in parallel and unoptimised, where a
/// 2 ms limit would trip on load rather than on the problem (and make runs depend on the machine).
pub fn config() -> ControllerConfig {
    ControllerConfig {
        solver: SolverConfig { time_limit: f64::INFINITY, ..SolverConfig::default() },
        ..ControllerConfig::default()
    }
}

/// Checks one tick's rates against the guarantee at the measured state.
pub fn assert_safe(robot: &Robot, q: &[f64], rates: &[f64]) {
    if let Err(breach) = guarantee::check(&robot.limits, q, rates, DT) {
        panic!("{breach}: rates {rates:?} at {q:?}");
    }
}

/// Runs `ticks` ticks from `q`, checking safety every tick; returns the last output and the final q.
pub fn run(
    c: &mut Controller,
    q: &mut [f64],
    command: &Command,
    obstacles: &ObstacleSet,
    ticks: usize,
    mut each: impl FnMut(&Output, &[f64]),
) -> Output {
    let mut out = c.output();
    for _ in 0..ticks {
        c.tick(&Input::new(q, DT, command, obstacles), &mut out);
        assert_safe(c.robot(), q, &out.rates);
        for (qi, ri) in q.iter_mut().zip(&out.rates) {
            *qi += ri * DT;
        }
        each(&out, q);
    }
    out
}

fn actuators_of(robot: &Robot, shapes: &[Shape]) -> Vec<f64> {
    let mut state = ArmState::new(robot).unwrap();
    state.set_shapes(robot, shapes).unwrap_or_else(|e| panic!("{e}: {shapes:?}"));
    state.actuators().to_vec()
}

fn tip_of(robot: &Robot, q: &[f64]) -> Isometry3<f64> {
    let mut state = ArmState::new(robot).unwrap();
    state.set_actuators(robot, q).unwrap();
    to_isometry(state.chain().tip())
}

/// A reachable target state strictly inside the limits: shapes for the tendon arm (whose cable box is looser than
/// its shape limits), pressures for the pneumatic arms (whose pressure box is tighter than their shape limits).
fn target_actuators(robot: &Robot, seed: usize) -> Vec<f64> {
    let m = robot.actuator_count();
    let u: Vec<f64> = (0..m).map(|i| 0.2 + 0.6 * (((i + 1) * (seed + 3) * 7919) % 1000) as f64 / 1000.0).collect();
    match robot.kind() {
        wholearm::actuation::ActuatorKind::Lengths => actuators_of(robot, &shapes_from_unit(robot, &u)),
        wholearm::actuation::ActuatorKind::Pressures => {
            robot.limits.travel.iter().zip(&u).map(|(t, v)| t.min + v * (t.max - t.min)).collect()
        }
    }
}

fn converge(path: &str, start: &[f64], target: &[f64]) {
    let robot = robot(path);
    let goal = tip_of(&robot, target);
    let mut q = start.to_vec();
    let mut c = Controller::new(robot.clone(), config()).unwrap();
    let cmd = Command::tip(TipCommand::Pose(PoseTarget::new(goal)));
    let out = run(&mut c, &mut q, &cmd, &ObstacleSet::new(), 8000, |_, _| {});
    let tip = tip_of(&robot, &q);
    let pos = (tip.translation.vector - goal.translation.vector).norm();
    let ori = (tip.rotation.inverse() * goal.rotation).angle();
    assert!(pos < 1e-3 && ori < 1f64.to_radians(), "{path}: error {pos} m, {ori} rad, status {:?}", out.status);
}

/// Reachable targets within 80° of reorientation from the start. A differential controller is local: over 40
/// random pressure targets of the 3-section arm, the 6 it did not reach all needed more than 1.9 rad of
/// reorientation and ended at curvature limits (results/controller-convergence.md); this test holds the claim
/// where it is made.
#[test]
fn converges_to_reachable_poses_from_straight_and_bent_starts() {
    for path in [ROBOTS[0], ROBOTS[1]] {
        let robot = robot(path);
        let home = actuators_of(&robot, &robot.home_shapes());
        let mut tried = 0;
        for seed in 0..40 {
            let target = target_actuators(&robot, seed);
            for start in [home.clone(), target_actuators(&robot, seed + 100)] {
                let turn = (tip_of(&robot, &start).rotation.inverse() * tip_of(&robot, &target).rotation).angle();
                if turn < 80f64.to_radians() && tried < 6 {
                    converge(path, &start, &target);
                    tried += 1;
                }
            }
        }
        assert_eq!(tried, 6, "{path}: too few targets within 80°");
    }
}

#[test]
fn unreachable_target_gives_bounded_smooth_best_effort() {
    for path in [ROBOTS[0], ROBOTS[1]] {
        let robot = robot(path);
        let mut c = Controller::new(robot.clone(), config()).unwrap();
        let mut q = actuators_of(&robot, &robot.home_shapes());
        let start = tip_of(&robot, &q).translation.vector;
        let far = Vector3::new(2.0, 0.5, 0.4);
        let cmd = Command::tip(TipCommand::Position(PositionTarget::new(far)));
        let mut previous: Option<Vec<f64>> = None;
        let mut largest_jump = 0.0_f64;
        run(&mut c, &mut q, &cmd, &ObstacleSet::new(), 4000, |out, _| {
            if let Some(p) = &previous {
                for ((a, b), r) in out.rates.iter().zip(p).zip(&robot.limits.max_rate) {
                    largest_jump = largest_jump.max((a - b).abs() / r);
                }
            }
            previous = Some(out.rates.clone());
        });
        let end = tip_of(&robot, &q).translation.vector;
        assert!((end - far).norm() < (start - far).norm() - 0.2, "{path}: did not stretch toward the target");
        assert!(largest_jump < 0.5, "{path}: rate jumped by {largest_jump} of the limit in one tick");
    }
}

/// A sphere placed across the straight path of the tip: the arm goes around it, keeping d_safe, and arrives.
#[test]
fn avoids_an_obstacle_across_the_path_and_arrives() {
    let robot = robot(ROBOTS[1]);
    let cfg = config();
    let d_safe = cfg.collision.safe_distance;
    let start_q = actuators_of(&robot, &robot.home_shapes());
    let target_shapes =
        [Shape::from_polar(0.37, 2.5, 0.0), Shape::from_polar(0.33, 3.0, 0.0), Shape::from_polar(0.30, 2.0, 0.0)];
    let goal = tip_of(&robot, &actuators_of(&robot, &target_shapes));
    let start = tip_of(&robot, &start_q).translation.vector;
    let mid = 0.5 * (start + goal.translation.vector);
    let radius = 0.06;
    let centre = mid + Vector3::new(0.0, 0.02, 0.0);
    let obstacles = ObstacleSet::from_obstacles([Obstacle {
        name: "ball".into(),
        shape: ObstacleShape::Sphere { radius },
        pose: at(centre.x, centre.y, centre.z),
    }])
    .unwrap();
    let mut c = Controller::new(robot.clone(), cfg).unwrap();
    let mut q = start_q.clone();
    let cmd = Command::tip(TipCommand::Position(PositionTarget {
        max_speed: 0.2,
        ..PositionTarget::new(goal.translation.vector)
    }));
    let mut state = ArmState::new(&robot).unwrap();
    let mut closest = f64::INFINITY;
    let mut touched = false;
    run(&mut c, &mut q, &cmd, &obstacles, 6000, |out, q| {
        // Independent clearance: the body tube (radius per section) sampled densely against the sphere.
        state.set_actuators(&robot, q).unwrap();
        for section in 0..3 {
            for k in 0..=50 {
                let p = state.chain().point(BackbonePoint { section, fraction: k as f64 / 50.0 }).translation.vector;
                let d = (p - centre).norm() - radius - robot.sections[section].body_radius;
                closest = closest.min(d);
            }
        }
        touched |= out.diagnostics.active.collision > 0;
    });
    let end = tip_of(&robot, &q).translation.vector;
    assert!(touched, "the obstacle never constrained the motion: the test geometry is wrong");
    assert!(closest >= d_safe - 2e-4, "clearance fell to {closest} m (d_safe {d_safe} m)");
    assert!(
        (end - goal.translation.vector).norm() < 1e-3,
        "did not arrive: {} m",
        (end - goal.translation.vector).norm()
    );
}

#[test]
fn failed_and_cut_short_solves_fall_back_safely() {
    let robot = robot(ROBOTS[1]);
    let goal = tip_of(&robot, &target_actuators(&robot, 1));
    let cmd = Command::tip(TipCommand::Pose(PoseTarget::new(goal)));
    for (solver, reason) in [
        (SolverConfig { max_iterations: 1, ..config().solver }, FallbackReason::IterationLimit),
        (SolverConfig { time_limit: 1e-9, ..SolverConfig::default() }, FallbackReason::TimeLimit),
    ] {
        for policy in [FallbackPolicy::Hold, FallbackPolicy::DampedLeastSquares] {
            let cfg = ControllerConfig { solver: solver.clone(), fallback: policy, ..config() };
            let mut c = Controller::new(robot.clone(), cfg).unwrap();
            let mut q = actuators_of(&robot, &robot.home_shapes());
            let out = run(&mut c, &mut q, &cmd, &ObstacleSet::new(), 200, |out, _| {
                assert_eq!(out.status, Status::Fallback(reason));
            });
            if policy == FallbackPolicy::Hold {
                assert!(out.rates.iter().all(|&r| r == 0.0));
            } else {
                assert!(out.rates.iter().any(|&r| r != 0.0), "damped least squares should still move");
            }
        }
    }
}

#[test]
fn invalid_inputs_hold_and_report() {
    let robot = robot(ROBOTS[0]);
    let mut c = Controller::new(robot.clone(), config()).unwrap();
    let mut out = c.output();
    let q = actuators_of(&robot, &robot.home_shapes());
    let cmd = Command::tip(TipCommand::Position(PositionTarget::new(Vector3::new(0.1, 0.0, 0.6))));
    let none = ObstacleSet::new();
    let mut nan = q.clone();
    nan[2] = f64::NAN;
    let bad_cmd = Command::tip(TipCommand::Position(PositionTarget::new(Vector3::new(f64::NAN, 0.0, 0.0))));
    let cases: [(&[f64], f64, &Command, InputFault); 5] = [
        (&nan, DT, &cmd, InputFault::NonFiniteMeasurement { index: 2 }),
        (&q[..4], DT, &cmd, InputFault::WrongCount),
        (&q, 0.0, &cmd, InputFault::BadPeriod),
        (&q, f64::NAN, &cmd, InputFault::BadPeriod),
        (&q, DT, &bad_cmd, InputFault::BadCommand),
    ];
    for (actuators, dt, command, fault) in cases {
        let status = c.tick(&Input::new(actuators, dt, command, &none), &mut out);
        assert_eq!(status, Status::InvalidInput(fault));
        assert!(out.rates.iter().all(|&r| r == 0.0));
    }
    // Lengths that match no physical shape: holds, and the reason is reported.
    let impossible = [0.0, 0.45, 0.45, 0.8, 0.8, 0.8];
    let status = c.tick(&Input::new(&impossible, DT, &cmd, &none), &mut out);
    assert_eq!(status, Status::InvalidInput(InputFault::NoPhysicalShape));
    assert_safe(&robot, &impossible, &out.rates);
}

#[test]
fn ticks_are_deterministic() {
    let robot = robot(ROBOTS[2]);
    let goal = tip_of(&robot, &target_actuators(&robot, 2));
    let cmd = Command::tip(TipCommand::Pose(PoseTarget::new(goal)));
    let obstacles = ObstacleSet::from_obstacles([Obstacle {
        name: "post".into(),
        shape: ObstacleShape::Cylinder { radius: 0.05, half_length: 0.5 },
        pose: at(0.15, 0.1, 0.5),
    }])
    .unwrap();
    let trace = || {
        let mut c = Controller::new(robot.clone(), config()).unwrap();
        let mut q = actuators_of(&robot, &robot.home_shapes());
        let mut rates = Vec::new();
        run(&mut c, &mut q, &cmd, &obstacles, 800, |out, _| {
            rates.extend(out.rates.iter().map(|r| r.to_bits()));
            rates.push(out.status.name().len() as u64);
        });
        rates
    };
    assert_eq!(trace(), trace());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// Random starts (a third of the actuators outside their travel), random targets, random robot.
    #[test]
    fn random_runs_respect_limits(which in 0usize..3, start in unit_samples(4), outside in unit_samples(4), target in unit_samples(4)) {
        let robot = robot(ROBOTS[which]);
        let m = robot.actuator_count();
        let mut q: Vec<f64> = (0..m).map(|i| {
            let t = robot.limits.travel[i];
            let span = t.max - t.min;
            // Outside by up to 5 % of the travel for a third of the actuators.
            let extra = if outside[i] < 0.33 { (outside[i] * 3.0 - 0.5) * 0.1 * span } else { 0.0 };
            let v = t.min + start[i] * span + extra;
            if extra > 0.0 { v.max(t.max + extra) } else if extra < 0.0 { v.min(t.min + extra) } else { v }
        }).collect();
        let goal = Vector3::new(target[0] - 0.5, target[1] - 0.5, 0.2 + target[2]);
        let cmd = Command::tip(TipCommand::Position(PositionTarget::new(goal)));
        let mut c = Controller::new(robot.clone(), config()).unwrap();
        let travel = robot.limits.travel.clone();
        let mut was_outside: Vec<bool> = q.iter().zip(&travel).map(|(v, t)| !t.contains(*v)).collect();
        run(&mut c, &mut q, &cmd, &ObstacleSet::new(), 600, |out, q| {
            for (i, v) in q.iter().enumerate() {
                if travel[i].contains(*v) {
                    was_outside[i] = false;
                }
            }
            assert!(out.rates.iter().all(|r| r.is_finite()));
        });
        prop_assert!(was_outside.iter().all(|w| !w), "some actuators never came back inside: {was_outside:?}");
    }
}

/// An obstacle source without a broad phase: every entry is a candidate for every capsule.
struct EveryEntry(Vec<ObstacleEntry>);

impl ObstacleSource for EveryEntry {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn near(&self, _aabb: &Aabb3, _margin: f64, visit: &mut dyn FnMut(usize, &ObstacleEntry)) {
        self.0.iter().enumerate().for_each(|(i, e)| visit(i, e));
    }
}

/// A point cloud as balls, bucketed once into a uniform grid: a query visits only the cells its box overlaps.
struct GridCloud {
    balls: Vec<ObstacleEntry>,
    cell: f64,
    cells: std::collections::BTreeMap<[i64; 3], Vec<usize>>,
}

impl GridCloud {
    fn new(points: &[Vector3<f64>], radius: f64, cell: f64) -> Self {
        let key = |p: &Vector3<f64>| [0, 1, 2].map(|k| (p[k] / cell).floor() as i64);
        let mut cells = std::collections::BTreeMap::<[i64; 3], Vec<usize>>::new();
        let balls = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                cells.entry(key(p)).or_default().push(i);
                let shape = ObstacleShape::Sphere { radius };
                ObstacleEntry::new(Obstacle { name: format!("point {i}"), shape, pose: at(p.x, p.y, p.z) }).unwrap()
            })
            .collect();
        // The search below is complete for cells at least a ball's radius wide.
        assert!(cell >= radius);
        GridCloud { balls, cell, cells }
    }
}

impl ObstacleSource for GridCloud {
    fn len(&self) -> usize {
        self.balls.len()
    }
    fn near(&self, aabb: &Aabb3, margin: f64, visit: &mut dyn FnMut(usize, &ObstacleEntry)) {
        // Ball centres within margin + radius of the box lie in these cells (one cell of slack covers the radius).
        let lo = (aabb.0.add_scalar(-margin) / self.cell).map(|v| v.floor() as i64 - 1);
        let hi = (aabb.1.add_scalar(margin) / self.cell).map(|v| v.floor() as i64 + 1);
        for x in lo.x..=hi.x {
            for y in lo.y..=hi.y {
                for z in lo.z..=hi.z {
                    for &i in self.cells.get(&[x, y, z]).into_iter().flatten() {
                        visit(i, &self.balls[i]);
                    }
                }
            }
        }
    }
}

/// The collision stage reads obstacles through `ObstacleSource`: a source that reports every entry (no pruning)
/// and a point cloud in a grid give the same collision rows, and so bit for bit the same rates, as an
/// `ObstacleSet` of the same obstacles; only the number of exact queries differs.
#[test]
fn other_obstacle_sources_give_the_same_rows() {
    let robot = robot(ROBOTS[1]);
    let home = ArmState::new(&robot).unwrap();
    let tip = home.chain().tip().translation.vector;
    // A curved sheet of points beside the arm, 2 cm apart, and a ball of 1 cm at each.
    let points: Vec<Vector3<f64>> = (0..8)
        .flat_map(|i| (0..6).map(move |k| (i, k)))
        .map(|(i, k)| {
            Vector3::new(0.1 + 0.01 * (i as f64 - 4.0).powi(2), 0.02 * (i as f64 - 4.0), 0.25 + 0.1 * k as f64)
        })
        .collect();
    let radius = 0.01;
    let ball = |p: &Vector3<f64>| Obstacle {
        name: "p".into(),
        shape: ObstacleShape::Sphere { radius },
        pose: at(p.x, p.y, p.z),
    };
    let set = ObstacleSet::from_obstacles(points.iter().map(ball)).unwrap();
    let every = EveryEntry(set.entries().to_vec());
    let grid = GridCloud::new(&points, radius, 0.08);
    let cmd = Command::tip(TipCommand::Position(PositionTarget::new(tip + Vector3::new(0.15, 0.05, -0.15))));
    let sources: [&dyn ObstacleSource; 3] = [&set, &every, &grid];
    let mut traces: Vec<(Vec<u64>, u32, u32)> = Vec::new();
    for source in sources {
        let mut c = Controller::new(robot.clone(), config()).unwrap();
        let mut q = home.actuators().to_vec();
        let mut out = c.output();
        let (mut bits, mut rows, mut queries) = (Vec::new(), 0, 0);
        for _ in 0..400 {
            c.tick(&Input::new(&q, DT, &cmd, source), &mut out);
            bits.extend(out.rates.iter().map(|r| r.to_bits()));
            rows += out.diagnostics.collision_rows;
            queries += out.diagnostics.proximity_queries;
            q.iter_mut().zip(&out.rates).for_each(|(q, r)| *q += r * DT);
        }
        traces.push((bits, rows, queries));
    }
    let (set_trace, rows, set_queries) = &traces[0];
    assert!(*rows > 0, "the cloud never came near: the test geometry is wrong");
    for (name, (bits, r, queries)) in ["every entry", "grid"].iter().zip(&traces[1..]) {
        assert!(bits == set_trace && r == rows, "{name}: the rates differ from the ObstacleSet's");
        eprintln!("{name}: {queries} exact queries, the set's bounding boxes {set_queries}");
    }
    assert!(traces[1].2 > *set_queries, "without pruning, more exact queries run");
}
