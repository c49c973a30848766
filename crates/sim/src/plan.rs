//! Task plans: each scenario task as a sequence of phases, each phase a set of controller tasks (tip, point and
//! shape targets) recomputed every tick from the current state. The plan decides *what* to ask; the QP decides how,
//! within the limits and around the obstacles.
//!
//! * reach: one phase, a tip target.
//! * explore: *align* the tip in front of the tunnel's entrance with its z axis (the camera axis) along the
//!   centreline; *insert* by moving the tip target along the centreline at a set speed, with follow-the-leader
//!   targets that put the backbone behind the tip on the centreline too; *dwell*; *retract* the same way.
//! * grasp: *approach* (the start of the wrapping sections to the point where their arc will be tangent to the
//!   object, the object still an obstacle); *wrap* (curvature targets κ = (1 + squeeze)/(R + r) for the wrapping
//!   sections, bending toward the object, which stops being an obstacle); *lift* (raise the wrap's start); *hold*.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use wholearm_core::control::{Command, PointTarget, PoseTarget, PositionTarget, ShapeTarget, TipCommand};
use wholearm_core::kinematics::BackbonePoint;
use wholearm_core::robot::ArmState;
use wholearm_core::world::{ObstacleShape, Tunnel, convert::to_isometry};

use crate::scenario::{Scenario, Task};

/// What the plan asks this tick, besides the command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanStep {
    /// Name of the current phase.
    pub phase: &'static str,
    /// Whether graspable objects are obstacles for the controller now.
    pub objects_are_obstacles: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Reach,
    Align,
    Insert,
    Dwell,
    Retract,
    Approach,
    Wrap,
    Settle,
    Lift,
    Hold,
    Done,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Phase::Reach => "reach",
            Phase::Align => "align",
            Phase::Insert => "insert",
            Phase::Dwell => "dwell",
            Phase::Retract => "retract",
            Phase::Approach => "approach",
            Phase::Wrap => "wrap",
            Phase::Settle => "settle",
            Phase::Lift => "lift",
            Phase::Hold => "hold",
            Phase::Done => "done",
        }
    }
}

/// The current phase and when it began (apart from the rest of the plan, so that a phase change does not need the
/// whole plan borrowed).
#[derive(Clone, Copy, Debug)]
struct Stage {
    phase: Phase,
    since: f64,
}

impl Stage {
    fn enter(&mut self, phase: Phase, t: f64) {
        self.phase = phase;
        self.since = t;
    }
}

/// The plan of one run.
pub struct Plan {
    task: Task,
    base_inv: Isometry3<f64>,
    max_speed: f64,
    stage: Stage,
    /// Explore: the tunnel in the world, the entrance arc length, and the commanded depth.
    tunnel: Option<(Tunnel, Isometry3<f64>, f64)>,
    depth: f64,
    /// Grasp: the wrap geometry fixed at the start of the approach.
    wrap: Option<Wrap>,
    object_radius: f64,
    radii: Vec<f64>,
}

#[derive(Clone, Copy, Debug)]
struct Wrap {
    /// Object wrap radius, m.
    radius: f64,
    /// The object's centre when the approach began (world).
    centre: Vector3<f64>,
    /// Where the wrap starts before it closes (world) and the horizontal tangent there.
    start: Vector3<f64>,
    tangent: Vector3<f64>,
    /// Bending direction of the wrapping sections in their base frames, fixed when the wrap begins.
    phi: Option<f64>,
}

/// Gap between the arm and the object before the wrap closes, m.
const WRAP_GAP: f64 = 0.02;

/// How fast the wrap's start rises while lifting, m/s, and how far beyond the commanded lift it goes, m.
const LIFT_SPEED: f64 = 0.02;
const LIFT_MARGIN: f64 = 0.005;

/// The rotation that turns the tip's z axis onto `dir` by the smallest angle, applied to the tip's orientation:
/// the target orientation that aligns the camera axis and leaves the roll alone.
fn aim(tip: &UnitQuaternion<f64>, dir: &Vector3<f64>) -> UnitQuaternion<f64> {
    let z = tip * Vector3::z();
    let turn = UnitQuaternion::rotation_between(&z, dir)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&(tip * Vector3::x_axis()), std::f64::consts::PI));
    turn * tip
}

impl Plan {
    /// The plan for a scenario.
    pub fn new(s: &Scenario) -> Plan {
        let tunnel = match &s.task {
            Task::Explore { tunnel, .. } => match &s.obstacles[*tunnel].shape {
                ObstacleShape::Tunnel(t) => {
                    Some((t.clone(), s.obstacles[*tunnel].pose, t.entrance_arc_length().unwrap_or(0.0)))
                }
                _ => None,
            },
            _ => None,
        };
        let phase = match s.task {
            Task::Reach { .. } => Phase::Reach,
            Task::Explore { .. } => Phase::Align,
            Task::Grasp { .. } => Phase::Approach,
        };
        Plan {
            task: s.task.clone(),
            base_inv: s.base.inverse(),
            max_speed: s.max_speed,
            stage: Stage { phase, since: 0.0 },
            tunnel,
            depth: 0.0,
            wrap: None,
            object_radius: match s.task {
                Task::Grasp { object, .. } => s.objects[object].wrap_radius(),
                _ => 0.0,
            },
            radii: s.robot.body_radii(),
        }
    }

    /// The current phase's name.
    pub fn phase(&self) -> &'static str {
        self.stage.phase.name()
    }

    /// Explore: the depth of a world point along the tunnel's centreline, from the entrance, m.
    pub fn tunnel_depth(&self, world: &Vector3<f64>) -> Option<f64> {
        let (t, pose, entrance) = self.tunnel.as_ref()?;
        let local = (pose.inverse() * Point3::from(*world)).coords;
        Some(t.depth_along(&local) - entrance)
    }

    /// Fills `command` for time `t`, given the arm's state (base frame) and the objects' world poses.
    pub fn update(&mut self, t: f64, state: &ArmState, objects: &[Isometry3<f64>], command: &mut Command) -> PlanStep {
        command.shapes.clear();
        command.points.clear();
        command.posture = None;
        let n = state.shapes().len();
        let tip = to_isometry(state.chain().tip());
        let world_to_base = self.base_inv;
        let in_phase = t - self.stage.since;
        let speed = self.max_speed;
        match self.task.clone() {
            Task::Reach { position, rotation } => {
                let p = (world_to_base * Point3::from(position)).coords;
                command.tip = match rotation {
                    Some(r) => {
                        let pose = Isometry3::from_parts(p.into(), world_to_base.rotation * r);
                        TipCommand::Pose(PoseTarget { max_speed: speed, ..PoseTarget::new(pose) })
                    }
                    None => TipCommand::Position(PositionTarget { max_speed: speed, ..PositionTarget::new(p) }),
                };
                PlanStep { phase: self.stage.phase.name(), objects_are_obstacles: true }
            }
            Task::Explore { depth, speed: insert_speed, standoff, .. } => {
                let Some((tunnel, pose, entrance)) = &self.tunnel else {
                    command.tip = TipCommand::None;
                    return PlanStep { phase: Phase::Done.name(), objects_are_obstacles: true };
                };
                let to_base = world_to_base * *pose;
                // Centreline point and tangent at depth δ from the entrance, base frame.
                let at = |delta: f64| {
                    let (p, d) = tunnel.point_at(entrance + delta);
                    ((to_base * Point3::from(p)).coords, to_base.rotation * d)
                };
                let tip_depth = {
                    let world = (world_to_base.inverse() * Point3::from(tip.translation.vector)).coords;
                    self.tunnel_depth(&world).unwrap_or(f64::NEG_INFINITY)
                };
                match self.stage.phase {
                    Phase::Align => {
                        self.depth = -standoff;
                        let (p, d) = at(-standoff);
                        let aligned = (tip.translation.vector - p).norm() < 0.003
                            && (tip.rotation * Vector3::z()).angle(&d) < 3f64.to_radians();
                        if aligned || in_phase > 8.0 {
                            self.stage.enter(Phase::Insert, t);
                        }
                    }
                    Phase::Insert => {
                        self.depth = (-standoff + insert_speed * in_phase).min(depth);
                        if tip_depth >= depth - 0.001 || in_phase > (depth + standoff) / insert_speed + 6.0 {
                            self.stage.enter(Phase::Dwell, t);
                        }
                    }
                    Phase::Dwell if in_phase > 0.5 => self.stage.enter(Phase::Retract, t),
                    Phase::Retract => {
                        self.depth = (depth - insert_speed * in_phase).max(-standoff);
                        if self.depth <= -standoff && in_phase > 0.5 {
                            self.stage.enter(Phase::Done, t);
                        }
                    }
                    _ => {}
                }
                let (p, d) = at(self.depth);
                let target = Isometry3::from_parts(p.into(), aim(&tip.rotation, &d));
                command.tip = TipCommand::Pose(PoseTarget {
                    max_speed: speed,
                    orientation_weight: 0.3,
                    ..PoseTarget::new(target)
                });
                // Follow the leader: backbone points behind the tip onto the centreline behind the tip target.
                if matches!(self.stage.phase, Phase::Insert | Phase::Dwell | Phase::Retract) {
                    let length = state.chain().length();
                    let mut behind = 0.05;
                    while self.depth - behind > 0.0 && length - behind > 0.1 {
                        if let Some(at_point) = BackbonePoint::at_arc_length(state.shapes(), length - behind) {
                            let (q, _) = at(self.depth - behind);
                            command.points.push(PointTarget {
                                weight: 0.5,
                                max_speed: speed,
                                ..PointTarget::new(at_point, q)
                            });
                        }
                        behind += 0.05;
                    }
                }
                PlanStep { phase: self.stage.phase.name(), objects_are_obstacles: true }
            }
            Task::Grasp { object, sections, squeeze, lift, hold } => {
                let first = n - sections;
                let centre_world = objects.get(object).map(|p| p.translation.vector).unwrap_or_default();
                let centre = (world_to_base * Point3::from(centre_world)).coords;
                let start_point = BackbonePoint { section: first, fraction: 0.0 };
                let start_pose = state.chain().frame(first);
                if self.wrap.is_none() {
                    // Fixed once: the wrap starts on the object's horizontal circle on the arm's side, tangent to it
                    // along the arm's current direction there.
                    let base_to_world = world_to_base.inverse();
                    let p = (base_to_world * Point3::from(start_pose.translation.vector)).coords;
                    let along = base_to_world.rotation * (start_pose.rotation * Vector3::z());
                    let out = Vector3::new(p.x - centre_world.x, p.y - centre_world.y, 0.0)
                        .try_normalize(1e-9)
                        .unwrap_or_else(Vector3::x);
                    let mut tangent = Vector3::z().cross(&out);
                    if tangent.dot(&along) < 0.0 {
                        tangent = -tangent;
                    }
                    let radius = self.object_radius;
                    // The gap is kept from the thicker of the two sections that meet at the wrap's start.
                    let body = self.radii[first].max(self.radii[first - 1]);
                    let start = centre_world + out * (radius + body + WRAP_GAP);
                    self.wrap = Some(Wrap { radius, centre: centre_world, start, tangent, phi: None });
                }
                let Some(wrap) = self.wrap else { unreachable!("set above") };
                let start_base = (world_to_base * Point3::from(wrap.start)).coords;
                let tangent_base = world_to_base.rotation * wrap.tangent;
                let wrap_length: f64 = state.shapes()[first..].iter().map(|s| s.s).sum();
                let mut objects_are_obstacles = false;
                // While wrapping, the wrap's start closes the gap: onto the circle the wrap curvature describes
                // around the object's centre (its initial one; the object is held relative to it from then on).
                let out = (wrap.start - wrap.centre).normalize();
                let kappa_first = (1.0 + squeeze) / (wrap.radius + self.radii[first]);
                let closed_start = wrap.centre + out / kappa_first;
                let hold_start = |lift_target: f64| {
                    (world_to_base * Point3::from(closed_start + Vector3::new(0.0, 0.0, lift_target))).coords
                };
                match self.stage.phase {
                    Phase::Approach => {
                        objects_are_obstacles = true;
                        let err = (state.chain().point(start_point).translation.vector - start_base).norm();
                        if (err < 0.005 && in_phase > 0.5) || in_phase > 5.0 {
                            self.stage.enter(Phase::Wrap, t);
                        }
                        command
                            .points
                            .push(PointTarget { max_speed: speed, ..PointTarget::new(start_point, start_base) });
                        let tip_target = start_base + tangent_base * wrap_length;
                        command.tip = TipCommand::Position(PositionTarget {
                            weight: 0.3,
                            max_speed: speed,
                            ..PositionTarget::new(tip_target)
                        });
                    }
                    Phase::Wrap | Phase::Settle | Phase::Lift | Phase::Hold | Phase::Done => {
                        // Bend toward the object: its centre seen from the first wrapping section's base, fixed when
                        // the wrap begins (all wrapping sections then bend in the same plane).
                        let phi = match wrap.phi {
                            Some(phi) => phi,
                            None => {
                                let d = start_pose.inverse() * Point3::from(centre);
                                let phi = d.y.atan2(d.x);
                                self.wrap = Some(Wrap { phi: Some(phi), ..wrap });
                                phi
                            }
                        };
                        let mut worst = 0.0_f64;
                        for (i, sh) in state.shapes().iter().enumerate().skip(first) {
                            let kappa = (1.0 + squeeze) / (wrap.radius + self.radii[i]);
                            worst = worst.max((sh.kappa() - kappa).abs() / kappa);
                            command.shapes.push(ShapeTarget { gain: 2.0, ..ShapeTarget::new(i).curvature(kappa, phi) });
                        }
                        command.tip = TipCommand::None;
                        let top = lift + LIFT_MARGIN;
                        let lift_target = match self.stage.phase {
                            Phase::Lift => (LIFT_SPEED * in_phase).min(top),
                            Phase::Hold | Phase::Done => top,
                            _ => 0.0,
                        };
                        command.points.push(PointTarget {
                            max_speed: speed,
                            ..PointTarget::new(start_point, hold_start(lift_target))
                        });
                        match self.stage.phase {
                            Phase::Wrap if worst < 0.05 || in_phase > 6.0 => self.stage.enter(Phase::Settle, t),
                            Phase::Settle if in_phase > 0.5 => self.stage.enter(Phase::Lift, t),
                            Phase::Lift if in_phase > top / LIFT_SPEED + 0.5 => self.stage.enter(Phase::Hold, t),
                            Phase::Hold if in_phase > hold => self.stage.enter(Phase::Done, t),
                            _ => {}
                        }
                    }
                    _ => {}
                }
                PlanStep { phase: self.stage.phase.name(), objects_are_obstacles }
            }
        }
    }
}
