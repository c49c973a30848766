//! Claim: the QP the controller assembles, and the rates it sends, are bit for bit those recorded in
//! `tests/fixtures/qp-sequence.txt`, on a deterministic closed-loop sequence of ticks of the three shipped robots
//! (ideal plant q += rate · dt) that uses every kind of command (tip pose, position and twist, shape targets, point
//! targets, posture, and combinations), obstacles near the arm (so collision rows are present, one of them moving),
//! a start outside the travel and one inside d_safe (the relaxation path), late ticks, rejected inputs, forced row
//! counts and a solver cut short (the fallback path).
//!
//! Every tick hashes (FNV-1a over `f64::to_bits`) the exact bits of `Controller::last_problem()` (H, g, the box, the
//! first `rows` rows of A and b, `rows`, `solver_rows`), of `Output::rates`, and of the deterministic diagnostics
//! (everything but the timings). The fixture was recorded by the code before the controller was split into
//! ingredients; the split keeps the order of accumulation and of the rows, so no permutation is needed.
//! `WHOLEARM_BLESS=1 cargo test --test qp_identity` rewrites it (only when a change of the QP is intended);
//! `QP_IDENTITY_DUMP=path` writes the sequence of this build to `path` as well, for a whole-file diff.
//!
//! The solver has no wall-clock limit here (`SolverConfig::time_limit = ∞`), so nothing depends on machine load.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Isometry3, Vector3};
use wholearm::control::*;
use wholearm::kinematics::BackbonePoint;
use wholearm::robot::{ArmState, Robot};
use wholearm::world::convert::to_isometry;
use wholearm::world::obstacle::at;
use wholearm::world::{Obstacle, ObstacleId, ObstacleSet, ObstacleShape};

const DT: f64 = 0.002;
const FIXTURE: &str = "tests/fixtures/qp-sequence.txt";

/// FNV-1a, 64 bits, over the little-endian bytes of each word.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn word(&mut self, v: u64) {
        for byte in v.to_le_bytes() {
            self.0 ^= u64::from(byte);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f64(&mut self, v: f64) {
        self.word(v.to_bits());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.word(v.len() as u64);
        v.iter().for_each(|&x| self.f64(x));
    }
}

fn problem_hash(p: &QpProblem) -> u64 {
    let mut h = Fnv::new();
    let m = p.g.len();
    h.word(m as u64);
    for j in 0..m {
        for i in 0..m {
            h.f64(p.h[(i, j)]);
        }
    }
    h.f64s(p.g);
    h.f64s(p.lower);
    h.f64s(p.upper);
    h.word(p.rows as u64);
    h.word(p.solver_rows as u64);
    for r in 0..p.rows {
        for j in 0..m {
            h.f64(p.a[(r, j)]);
        }
        h.f64(p.b[r]);
    }
    h.0
}

fn diagnostics_hash(out: &Output) -> u64 {
    let mut h = Fnv::new();
    let d = &out.diagnostics;
    let e = &d.errors;
    for v in [e.position, e.orientation, e.length, e.curvature, e.point, d.sigma_min, d.damping, d.min_clearance] {
        h.f64(v);
    }
    h.f64(d.planning_period);
    for v in [d.iterations, d.near_pairs, d.collision_rows, d.row_capacity, d.proximity_queries, d.stalled] {
        h.word(u64::from(v));
    }
    let a = &d.active;
    for v in [a.travel, a.rate, a.shape, a.collision, d.faults.0] {
        h.word(u64::from(v));
    }
    h.word(u64::from(d.relaxed));
    for b in out.status.name().bytes() {
        h.word(u64::from(b));
    }
    h.0
}

/// What one tick is given, besides the state.
struct Step<'a> {
    command: &'a Command,
    obstacles: &'a ObstacleSet,
    dt: f64,
    elapsed: f64,
}

/// The recording of one robot: its controller, plant and the lines written so far.
struct Recorder {
    name: String,
    robot: Robot,
    controller: Controller,
    out: Output,
    q: Vec<f64>,
    tick: usize,
    lines: String,
    statuses: BTreeSet<&'static str>,
    collision_rows: u32,
    relaxed: usize,
    rejected: usize,
}

impl Recorder {
    fn new(path: &str, config: ControllerConfig) -> Self {
        let robot = Robot::from_file(path).unwrap_or_else(|e| panic!("{e}"));
        let controller = Controller::new(robot.clone(), config).unwrap();
        let out = controller.output();
        let q = ArmState::new(&robot).unwrap().actuators().to_vec();
        Recorder {
            name: robot.name.clone(),
            robot,
            controller,
            out,
            q,
            tick: 0,
            lines: String::new(),
            statuses: BTreeSet::new(),
            collision_rows: 0,
            relaxed: 0,
            rejected: 0,
        }
    }

    /// Runs one tick on `measured` (the plant's q unless given), records it, and integrates the plant if the
    /// measurement was the plant's.
    fn tick(&mut self, segment: &str, step: &Step, measured: Option<&[f64]>) {
        let q = measured.unwrap_or(&self.q);
        let input = Input::new(q, step.dt, step.command, step.obstacles).elapsed(step.elapsed);
        let status = self.controller.tick(&input, &mut self.out);
        let p = self.controller.last_problem();
        let mut rates = Fnv::new();
        rates.f64s(&self.out.rates);
        writeln!(
            self.lines,
            "{} {:4} {segment} qp={:016x} rates={:016x} diag={:016x} rows={} solver_rows={} {}",
            self.name,
            self.tick,
            problem_hash(&p),
            rates.0,
            diagnostics_hash(&self.out),
            p.rows,
            p.solver_rows,
            status.name(),
        )
        .unwrap();
        self.tick += 1;
        self.statuses.insert(status.name());
        self.collision_rows += self.out.diagnostics.collision_rows;
        self.relaxed += usize::from(self.out.diagnostics.relaxed);
        if matches!(status, Status::InvalidInput(_)) {
            self.rejected += 1;
        }
        if measured.is_none() {
            for (qi, r) in self.q.iter_mut().zip(&self.out.rates) {
                *qi += r * step.dt;
            }
        }
    }

    /// `ticks` ticks of one command; every 17th tick arrives late (elapsed three periods).
    fn run(&mut self, segment: &str, ticks: usize, command: &Command, obstacles: &ObstacleSet) {
        for k in 0..ticks {
            let elapsed = if k % 17 == 16 { 3.0 * DT } else { DT };
            self.tick(segment, &Step { command, obstacles, dt: DT, elapsed }, None);
        }
    }

    fn tip(&self) -> Isometry3<f64> {
        let mut state = ArmState::new(&self.robot).unwrap();
        state.set_actuators(&self.robot, &self.q).unwrap();
        to_isometry(state.chain().tip())
    }

    fn point(&self, at: BackbonePoint) -> Vector3<f64> {
        let mut state = ArmState::new(&self.robot).unwrap();
        state.set_actuators(&self.robot, &self.q).unwrap();
        state.chain().point(at).translation.vector
    }
}

fn obstacle(name: &str, shape: ObstacleShape, pose: Isometry3<f64>) -> Obstacle {
    Obstacle { name: name.into(), shape, pose }
}

/// Obstacles near the home pose: a ball beside the tip, a post beside the base section, a box above, and a ball
/// that moves toward the arm (set each tick with [`ObstacleSet::set_motion`]).
fn near_obstacles(robot: &Robot, tip: Vector3<f64>) -> (ObstacleSet, ObstacleId) {
    let r0 = robot.sections[0].body_radius;
    let mut set = ObstacleSet::from_obstacles([
        obstacle("ball", ObstacleShape::Sphere { radius: 0.05 }, at(tip.x + 0.09, tip.y + 0.01, tip.z - 0.02)),
        obstacle("post", ObstacleShape::Cylinder { radius: 0.03, half_length: 0.3 }, at(0.0, r0 + 0.03 + 0.035, 0.25)),
        obstacle(
            "shelf",
            ObstacleShape::Box { half_extents: Vector3::new(0.04, 0.04, 0.02) },
            at(tip.x - 0.05, tip.y - 0.06, tip.z + 0.05),
        ),
    ])
    .unwrap();
    let mover = set
        .add(obstacle("mover", ObstacleShape::Sphere { radius: 0.03 }, at(tip.x - 0.12, tip.y, tip.z - 0.1)))
        .unwrap();
    (set, mover)
}

/// The recorded sequence of one robot.
fn record(path: &str) -> (String, Recorder) {
    let config = ControllerConfig {
        solver: SolverConfig { time_limit: f64::INFINITY, ..SolverConfig::default() },
        ..ControllerConfig::default()
    };
    let mut r = Recorder::new(path, config.clone());
    let n = r.robot.section_count();
    let m = r.robot.actuator_count();
    let home_tip = r.tip();
    let p0 = home_tip.translation.vector;
    let (mut near, mover) = near_obstacles(&r.robot, p0);
    let p1 = r.point(BackbonePoint { section: 1, fraction: 0.5 });
    let none = ObstacleSet::new();

    // Tip pose, near obstacles.
    let pose = Command::tip(TipCommand::Pose(PoseTarget::new(home_tip * Isometry3::translation(0.1, 0.05, -0.1))));
    r.run("pose", 60, &pose, &near);
    // Tip position, with the mover approaching.
    let position = Command::tip(TipCommand::Position(PositionTarget::new(p0 + Vector3::new(-0.08, 0.06, -0.05))));
    for k in 0..40 {
        let c = Vector3::new(p0.x - 0.12 + 0.001 * k as f64, p0.y, p0.z - 0.1);
        near.set_motion(mover, at(c.x, c.y, c.z), Vector3::new(0.5, 0.0, 0.0)).unwrap();
        r.tick("position", &Step { command: &position, obstacles: &near, dt: DT, elapsed: DT }, None);
    }
    near.set_motion(mover, at(p0.x - 0.3, p0.y, p0.z - 0.1), Vector3::zeros()).unwrap();
    // Rejected inputs in between: a NaN measurement, a bad command, a bad period, the wrong count.
    let mut nan = r.q.clone();
    nan[1] = f64::NAN;
    let bad = Command::tip(TipCommand::Position(PositionTarget { gain: -1.0, ..PositionTarget::new(p0) }));
    let ok = Step { command: &position, obstacles: &near, dt: DT, elapsed: DT };
    r.tick("reject-nan", &ok, Some(&nan.clone()));
    r.tick("reject-command", &Step { command: &bad, ..ok }, None);
    r.tick("reject-dt", &Step { dt: 0.0, ..ok }, None);
    let short = r.q[..m - 1].to_vec();
    r.tick("reject-count", &ok, Some(&short));
    // Twists, with and without the angular rows.
    let twist = Command::tip(TipCommand::Twist(TwistCommand::new(
        Vector3::new(0.02, -0.03, 0.01),
        Vector3::new(0.1, 0.0, 0.2),
    )));
    r.run("twist", 30, &twist, &near);
    let linear = Command::tip(TipCommand::Twist(TwistCommand {
        angular_weight: 0.0,
        ..TwistCommand::new(Vector3::new(-0.03, 0.0, -0.01), Vector3::new(1.0, 1.0, 1.0))
    }));
    r.run("twist-linear", 20, &linear, &near);
    // Shape targets: length and curvature of the base section, curvature of the last.
    let length0 = r.robot.sections[0].length.mid();
    let shapes = Command {
        shapes: vec![
            ShapeTarget::new(0).curvature(2.0, 0.5).length(length0 + 0.01),
            ShapeTarget::new(n - 1).curvature(3.0, -1.0),
        ],
        ..Command::default()
    };
    r.run("shapes", 40, &shapes, &none);
    // Point targets: the end of the base section and the middle of the second.
    let end0 = BackbonePoint::section_end(0);
    let mid1 = BackbonePoint { section: 1, fraction: 0.5 };
    let points = Command {
        points: vec![
            PointTarget::new(end0, r.point(end0) + Vector3::new(0.02, -0.01, 0.0)),
            PointTarget { weight: 0.5, ..PointTarget::new(mid1, r.point(mid1) + Vector3::new(-0.01, 0.02, -0.01)) },
        ],
        ..Command::default()
    };
    r.run("points", 40, &points, &near);
    // Posture alone, toward the middle of the travel.
    let middle: Vec<f64> = r.robot.limits.travel.iter().map(|t| t.mid()).collect();
    let posture =
        Command { posture: Some(Posture { actuators: middle.clone(), gain: 1.0, weight: 0.05 }), ..Command::default() };
    r.run("posture", 30, &posture, &none);
    // Everything at once.
    let tip_now = r.tip();
    let all = Command {
        tip: TipCommand::Pose(PoseTarget::new(tip_now * Isometry3::translation(-0.05, 0.04, -0.04))),
        shapes: vec![ShapeTarget::new(0).curvature(1.5, -0.3)],
        points: vec![PointTarget::new(end0, r.point(end0) + Vector3::new(0.0, 0.01, 0.0))],
        posture: Some(Posture { actuators: middle.clone(), gain: 1.0, weight: 1e-3 }),
        ..Command::default()
    };
    r.run("combined", 60, &all, &near);
    // The same with the row count forced (as the benchmark does), then back to the ladder.
    r.controller.force_rows(Some(32));
    r.run("forced-32", 20, &all, &near);
    r.controller.force_rows(Some(0));
    r.run("forced-0", 10, &all, &near);
    r.controller.force_rows(None);
    // A start outside the travel: the first actuator above its range by the largest of 5 %, 2 %, 1 % or 0.5 % of
    // it that still gives a physical shape (for cables, the three of the base section move together, a change of
    // its length).
    let mut state = ArmState::new(&r.robot).unwrap();
    let together = if r.robot.kind() == wholearm::actuation::ActuatorKind::Lengths { 3 } else { 1 };
    let base = r.q.clone();
    let t = r.robot.limits.travel[0];
    let outside = [0.05, 0.02, 0.01, 0.005]
        .into_iter()
        .map(|f| {
            let shift = t.max + f * (t.max - t.min) - base[0];
            let mut q = base.clone();
            q[..together].iter_mut().for_each(|v| *v += shift);
            q
        })
        .find(|q| state.set_actuators(&r.robot, q).is_ok())
        .expect("a physical start outside the travel");
    r.q = outside;
    r.run("outside-travel", 30, &position, &near);
    // A start inside d_safe: the base section pinched between two boxes that overlap it from either side (their
    // separation demands conflict: the relaxation path), and a ball just beside the second section.
    let r0 = r.robot.sections[0].body_radius;
    let z0 = 0.3 * r.robot.sections[0].length.mid();
    let plate = ObstacleShape::Box { half_extents: Vector3::new(0.01, 0.04, 0.03) };
    let inside = ObstacleSet::from_obstacles([
        obstacle("pinch +x", plate.clone(), at(r0 + 0.005, 0.0, z0)),
        obstacle("pinch -x", plate, at(-(r0 + 0.005), 0.0, z0)),
        obstacle("beside", ObstacleShape::Sphere { radius: 0.03 }, at(p1.x, p1.y + r0 + 0.04, p1.z)),
    ])
    .unwrap();
    r.run("inside-safe", 40, &all, &inside);
    // A different period.
    let slow = Step { command: &position, obstacles: &near, dt: 2.0 * DT, elapsed: 2.0 * DT };
    for _ in 0..10 {
        r.tick("period-4ms", &slow, None);
    }
    let text = r.lines.clone();

    // The fallback path: a solver cut short by its iteration cap, with each policy, near obstacles.
    let mut lines = text;
    for (policy, label) in
        [(FallbackPolicy::DampedLeastSquares, "fallback-dls"), (FallbackPolicy::Hold, "fallback-hold")]
    {
        let cfg = ControllerConfig {
            solver: SolverConfig { max_iterations: 2, ..config.solver.clone() },
            fallback: policy,
            ..config.clone()
        };
        let mut f = Recorder::new(path, cfg);
        f.tick = r.tick;
        f.q.clone_from(&r.q);
        f.run(label, 15, &all, &inside);
        r.tick = f.tick;
        lines.push_str(&f.lines);
        r.statuses.extend(f.statuses);
    }
    (lines, r)
}

#[test]
fn the_assembled_qp_is_the_recorded_one() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::env::set_current_dir(root).unwrap();
    let robots = ["scenarios/robots/octarm.toml", "scenarios/robots/air-octor.toml", "scenarios/robots/octarm4.toml"];
    let runs: Vec<_> = robots.iter().map(|path| record(path)).collect();
    let text: String = runs.iter().map(|(lines, _)| lines.as_str()).collect();
    if let Some(dump) = std::env::var_os("QP_IDENTITY_DUMP") {
        std::fs::write(dump, &text).unwrap();
    }
    // The sequence exercises what it claims to.
    for (path, (_, r)) in robots.iter().zip(&runs) {
        assert!(r.collision_rows > 0, "{path}: no collision rows");
        assert!(r.relaxed > 0, "{path}: the relaxation path never ran");
        assert_eq!(r.rejected, 4, "{path}: rejected inputs");
        for s in ["ok", "limits_active", "invalid_input", "fallback_iteration_limit"] {
            assert!(r.statuses.contains(s), "{path}: no {s} tick: {:?}", r.statuses);
        }
    }
    let fixture = root.join(FIXTURE);
    if std::env::var_os("WHOLEARM_BLESS").is_some() {
        std::fs::write(&fixture, &text).unwrap();
        return;
    }
    let recorded = std::fs::read_to_string(&fixture).unwrap_or_default();
    let (got, want): (Vec<&str>, Vec<&str>) = (text.lines().collect(), recorded.lines().collect());
    if let Some((g, w)) = got.iter().zip(&want).find(|(g, w)| g != w) {
        panic!(
            "the QP differs from the recording first at\n  got  {g}\n  want {w}\n(WHOLEARM_BLESS=1 rewrites {FIXTURE})"
        );
    }
    assert_eq!(got.len(), want.len(), "{FIXTURE} has {} ticks, the sequence {}", want.len(), got.len());
}
