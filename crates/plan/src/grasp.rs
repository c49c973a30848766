//! Grasp: *approach* (the start of the wrapping sections to the point where their arc will be tangent to the
//! object, the object still an obstacle); *wrap* (curvature targets κᵢ = (1 + squeeze)/(R + rᵢ) for the wrapping
//! sections, R the object's wrap radius and rᵢ the section's body radius, bending toward the object, which stops
//! being an obstacle); *settle*; *lift* (raise the wrap's start); *hold*; *done*.
//!
//! Holding the ring's orientation while lifting: the wrapped sections are a ring whose pose is the backbone frame
//! at the wrap's start, and raising only that point leaves the sections below free to turn it (the tip end drops,
//! the object rises less). The lift's point target therefore also carries the frame's orientation at the lift's
//! start ([`PointTarget::rotation`]), weighted by the number of sections below the wrap:
//!
//! - **Two or more** ([`GraspConfig::lift_orientation_weight`], default 0.1): six or more shape parameters for the
//!   frame's six pose values, so it can rise without turning. On octarm4 (wrap on the distal two sections,
//!   `scenarios/grasp-cylinder-octarm4.toml`) the ring's largest tilt over lift and hold is 0.4° and the can rises
//!   57.4 mm of 60 (96 %); off to the side (`grasp-side-octarm4.toml`, the proximal sections bent sideways) 1.2°
//!   and 52.6 mm (88 %). Without the hold: 8.2° and 89 %, 8.7° and 77 %. Weights from 0.02 to 0.2 give the same
//!   figures; heavier ones take rise from the position rows (side: 0.5 → 85 %, 1 → 78 %, 3 → 4 %), lighter ones
//!   start to let the ring go (0.01 → 0.5° beside the arm), so 0.1 sits in the middle of the flat part.
//! - **One** ([`GraspConfig::lift_orientation_weight_one_below`], default 0: free): **the ring cannot be held
//!   level.** That frame is the end of the base section alone, three shape parameters for six pose values, and
//!   raising the end of one arc that starts horizontally by h with its orientation fixed is impossible (fixed
//!   orientation fixes the bend, and extending the arc then moves its end along the chord); the least turn for a
//!   rise h is about 2h/s, s the arc's length (≈ 14° for 5.2 cm with OctArm's 0.45 m base section). The plan still
//!   lifts, with tilt, and says so ([`GraspPlan::note`]). A weight only trades rise for tilt: on grasp-cylinder
//!   (3-section octarm), 0 gives the wrap frame 19.6° of tilt (almost all of it about the horizontal axis toward
//!   the object) and 41.7 mm of object rise of the commanded 60 (69 %), 0.1 gives 17.6° and 37.3 mm, 0.3 gives
//!   1.5° and no rise.
//!
//! (Measured with `cargo run --release --example ring_tilt -- SCENARIO [ring_weight]`.)

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use wholearm_core::control::{Command, PointTarget, PositionTarget, ShapeTarget, TipCommand};
use wholearm_core::kinematics::BackbonePoint;
use wholearm_core::robot::Robot;

use crate::planner::{CannotDo, Observation, Phase, Plan, Planner, Stage, Step, not_negative, positive};
use crate::task::GraspTask;

/// Settings of the grasp planner: the wrap's geometry and when phases end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspConfig {
    /// Largest speed of the commanded points, m/s. Default 0.05.
    pub max_speed: f64,
    /// Gap between the arm and the object before the wrap closes, m. Default 0.02.
    pub wrap_gap: f64,
    /// Approach ends when the wrap's start is this close to its target, m … Default 0.005.
    pub approach_tolerance: f64,
    /// … and the approach has lasted at least this long, s. Default 0.5.
    pub approach_min: f64,
    /// Approach ends after this long in any case, s. Default 5.
    pub approach_timeout: f64,
    /// Weight of the tip target during the approach (it stretches the wrapping sections along the tangent).
    /// Default 0.3.
    pub approach_tip_weight: f64,
    /// Gain of the wrap's curvature targets. Default 2.
    pub wrap_gain: f64,
    /// Wrap ends when every wrapping section's curvature is within this fraction of its target … Default 0.05.
    pub wrap_tolerance: f64,
    /// … or after this long, s. Default 6.
    pub wrap_timeout: f64,
    /// How long the closed wrap settles before lifting, s. Default 0.5.
    pub settle: f64,
    /// How fast the wrap's start rises while lifting, m/s. Default 0.02.
    pub lift_speed: f64,
    /// How far beyond the task's lift the wrap's start goes, m. Default 0.005.
    pub lift_margin: f64,
    /// Lift ends this long after the lift target has arrived, s. Default 0.5.
    pub lift_overtime: f64,
    /// Weight of the wrap frame's orientation, held from the lift's start while lifting and holding (per rad/s,
    /// against 1 per m/s for its position), where at least two sections lie below the wrap; 0 leaves it free.
    /// Default 0.1 (see the module doc for the measurements).
    pub lift_orientation_weight: f64,
    /// The same where one section alone lies below the wrap: it cannot raise the wrap's frame without turning it,
    /// and any weight trades rise for tilt. Default 0 (free: the ring tilts, the object rises).
    pub lift_orientation_weight_one_below: f64,
    /// Smallest angle the wrapping sections must be able to go around the object, rad: an object that needs
    /// more arm than there is to enclose it is too large to wrap. Default π (half way round).
    pub min_wrap_angle: f64,
}

impl Default for GraspConfig {
    fn default() -> Self {
        GraspConfig {
            max_speed: 0.05,
            wrap_gap: 0.02,
            approach_tolerance: 0.005,
            approach_min: 0.5,
            approach_timeout: 5.0,
            approach_tip_weight: 0.3,
            wrap_gain: 2.0,
            wrap_tolerance: 0.05,
            wrap_timeout: 6.0,
            settle: 0.5,
            lift_speed: 0.02,
            lift_margin: 0.005,
            lift_overtime: 0.5,
            lift_orientation_weight: 0.1,
            lift_orientation_weight_one_below: 0.0,
            min_wrap_angle: std::f64::consts::PI,
        }
    }
}

/// Plans grasps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GraspPlanner {
    /// Its settings.
    pub config: GraspConfig,
}

/// A grasp in progress.
#[derive(Clone, Debug)]
pub struct GraspPlan {
    config: GraspConfig,
    task: GraspTask,
    world_to_base: Isometry3<f64>,
    stage: Stage,
    /// The first wrapping section.
    first: usize,
    /// Body radius per section, m.
    radii: Vec<f64>,
    /// The object's wrap radius, m.
    object_radius: f64,
    /// The wrap geometry, fixed at the first update.
    wrap: Option<Wrap>,
    /// Orientation of the wrap's frame (base frame) when the lift began: held from then on.
    ring: Option<UnitQuaternion<f64>>,
    /// Weight of that orientation (0: free), for the number of sections below the wrap.
    ring_weight: f64,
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

impl Planner for GraspPlanner {
    type Task = GraspTask;
    type Plan = GraspPlan;

    fn plan(&self, task: &GraspTask, robot: &Robot) -> Result<GraspPlan, CannotDo> {
        let c = self.config;
        positive(&[("max_speed", c.max_speed), ("the lift", task.lift), ("the hold time", task.hold)])?;
        not_negative("lift_orientation_weight", c.lift_orientation_weight, "")?;
        not_negative("lift_orientation_weight_one_below", c.lift_orientation_weight_one_below, "")?;
        not_negative("the squeeze", task.squeeze, "")?;
        let n = robot.section_count();
        let sections = task.sections.unwrap_or(n.saturating_sub(1));
        if sections == 0 || sections >= n {
            return Err(CannotDo::new(format!(
                "{} wrapping sections: between 1 and {} of the {n} sections can wrap (one must stay to lift)",
                sections,
                n.saturating_sub(1)
            )));
        }
        let radius = task.object.wrap_radius();
        if !(radius.is_finite() && radius > 0.0) {
            return Err(CannotDo::new(format!("object \"{}\" has no shape to wrap around", task.object.body.name)));
        }
        let first = n - sections;
        let radii = robot.body_radii();
        let mut angle = 0.0;
        for (i, section) in robot.sections.iter().enumerate().skip(first) {
            let kappa = (1.0 + task.squeeze) / (radius + radii[i]);
            if kappa > section.max_curvature {
                return Err(CannotDo::new(format!(
                    "object \"{}\" is too small to wrap: section {i} would bend to {kappa:.3} 1/m, beyond its \
                     {:.3} 1/m",
                    task.object.body.name, section.max_curvature
                )));
            }
            angle += kappa * section.length.max;
        }
        if angle < c.min_wrap_angle {
            return Err(CannotDo::new(format!(
                "object \"{}\" is too large to wrap: the wrapping sections go {:.0}° around it, less than {:.0}°",
                task.object.body.name,
                angle.to_degrees(),
                c.min_wrap_angle.to_degrees()
            )));
        }
        Ok(GraspPlan {
            config: c,
            task: task.clone(),
            world_to_base: task.base.inverse(),
            stage: Stage::new(Phase::Approach),
            first,
            radii,
            object_radius: radius,
            wrap: None,
            ring: None,
            ring_weight: if first >= 2 { c.lift_orientation_weight } else { c.lift_orientation_weight_one_below },
        })
    }
}

impl GraspPlan {
    /// Its settings.
    pub fn config(&self) -> &GraspConfig {
        &self.config
    }

    /// Weight of the wrap frame's orientation while lifting and holding (0: free), chosen by the number of
    /// sections below the wrap.
    pub fn ring_weight(&self) -> f64 {
        self.ring_weight
    }
}

impl Plan for GraspPlan {
    /// With one section below the wrap, the lift tilts the ring (see the module doc).
    fn note(&self) -> Option<&'static str> {
        (self.first < 2).then_some(
            "one section below the wrap: its end cannot rise without turning, so the lift tilts the wrapped ring \
             (about 2h/s for a rise h, s the section's length) and the object rises less than commanded",
        )
    }

    fn update(&mut self, o: &Observation, command: &mut Command) -> Step {
        crate::clear(command);
        let c = self.config;
        let (t, state) = (o.t, o.state);
        let GraspTask { squeeze, lift, hold, .. } = self.task;
        let world_to_base = self.world_to_base;
        let in_phase = t - self.stage.since;
        let speed = c.max_speed;
        let first = self.first;
        let centre_world = o.object.unwrap_or(self.task.object.body.pose).translation.vector;
        let centre = (world_to_base * Point3::from(centre_world)).coords;
        let start_point = BackbonePoint { section: first, fraction: 0.0 };
        let start_pose = state.chain().frame(first);
        let wrap = match self.wrap {
            Some(wrap) => wrap,
            None => {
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
                let start = centre_world + out * (radius + body + c.wrap_gap);
                let wrap = Wrap { radius, centre: centre_world, start, tangent, phi: None };
                self.wrap = Some(wrap);
                wrap
            }
        };
        let start_base = (world_to_base * Point3::from(wrap.start)).coords;
        let tangent_base = world_to_base.rotation * wrap.tangent;
        let wrap_length: f64 = state.shapes()[first..].iter().map(|s| s.s).sum();
        let mut objects_are_obstacles = false;
        // While wrapping, the wrap's start closes the gap: onto the circle the wrap curvature describes around the
        // object's centre (its initial one; the object is held relative to it from then on).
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
                if (err < c.approach_tolerance && in_phase > c.approach_min) || in_phase > c.approach_timeout {
                    self.stage.enter(Phase::Wrap, t);
                }
                command.points.push(PointTarget { max_speed: speed, ..PointTarget::new(start_point, start_base) });
                let tip_target = start_base + tangent_base * wrap_length;
                command.tip = TipCommand::Position(PositionTarget {
                    weight: c.approach_tip_weight,
                    max_speed: speed,
                    ..PositionTarget::new(tip_target)
                });
            }
            _ => {
                // Bend toward the object: its centre seen from the first wrapping section's base, fixed when the
                // wrap begins (all wrapping sections then bend in the same plane).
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
                    command.shapes.push(ShapeTarget { gain: c.wrap_gain, ..ShapeTarget::new(i).curvature(kappa, phi) });
                }
                command.tip = TipCommand::None;
                let top = lift + c.lift_margin;
                let lift_target = match self.stage.phase {
                    Phase::Lift => (c.lift_speed * in_phase).min(top),
                    Phase::Hold | Phase::Done => top,
                    _ => 0.0,
                };
                let mut target =
                    PointTarget { max_speed: speed, ..PointTarget::new(start_point, hold_start(lift_target)) };
                if self.ring_weight > 0.0 && matches!(self.stage.phase, Phase::Lift | Phase::Hold | Phase::Done) {
                    let ring =
                        *self.ring.get_or_insert_with(|| UnitQuaternion::from_rotation_matrix(&start_pose.rotation));
                    target = PointTarget { orientation_weight: self.ring_weight, ..target.with_rotation(ring) };
                }
                command.points.push(target);
                match self.stage.phase {
                    Phase::Wrap if worst < c.wrap_tolerance || in_phase > c.wrap_timeout => {
                        self.stage.enter(Phase::Settle, t)
                    }
                    Phase::Settle if in_phase > c.settle => self.stage.enter(Phase::Lift, t),
                    Phase::Lift if in_phase > top / c.lift_speed + c.lift_overtime => self.stage.enter(Phase::Hold, t),
                    Phase::Hold if in_phase > hold => self.stage.enter(Phase::Done, t),
                    _ => {}
                }
            }
        }
        Step { phase: self.stage.phase, objects_are_obstacles }
    }

    fn phase(&self) -> Phase {
        self.stage.phase
    }

    fn wrapping(&self) -> Option<std::ops::Range<usize>> {
        Some(self.first..self.radii.len())
    }

    fn reserve(&self, command: &mut Command) {
        command.points.reserve(1usize.saturating_sub(command.points.len()));
        command.shapes.reserve(self.radii.len().saturating_sub(self.first).saturating_sub(command.shapes.len()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wholearm_core::kinematics::Shape;
    use wholearm_core::robot::ArmState;
    use wholearm_core::world::{GraspObject, Obstacle, ObstacleShape};

    fn octarm() -> Robot {
        Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap()
    }

    fn task() -> GraspTask {
        let can = Obstacle {
            name: "can".into(),
            shape: ObstacleShape::Cylinder { radius: 0.09, half_length: 0.1 },
            pose: Isometry3::translation(0.375, 0.165, 0.3),
        };
        GraspTask {
            base: Isometry3::new(Vector3::new(0.0, 0.0, 0.3), Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0)),
            object: GraspObject { body: can, mass: 0.3, friction: 0.9 },
            obstacles: Vec::new(),
            sections: Some(2),
            squeeze: 0.05,
            lift: 0.06,
            hold: 2.0,
            place: None,
        }
    }

    /// The lift's point target (the wrap's start) with `weight`, at two states: entering the lift with the base
    /// section bent one way, then with it bent another.
    fn lift_targets(weight: f64) -> (PointTarget, PointTarget, [UnitQuaternion<f64>; 2]) {
        let robot = octarm();
        let config = GraspConfig { lift_orientation_weight_one_below: weight, ..GraspConfig::default() };
        let mut plan = GraspPlanner { config }.plan(&task(), &robot).unwrap();
        let mut state = ArmState::new(&robot).unwrap();
        let mut command = Command::default();
        plan.update(&Observation { t: 0.0, state: &state, object: None }, &mut command);
        plan.stage.enter(Phase::Lift, 1.0);
        let mut out = Vec::new();
        let mut frames = Vec::new();
        for (t, phi) in [(1.0, 0.3), (1.5, 1.4)] {
            let mut shapes = robot.home_shapes();
            shapes[0] = Shape::from_polar(0.4, 0.8, phi);
            state.set_shapes(&robot, &shapes).unwrap();
            frames.push(UnitQuaternion::from_rotation_matrix(&state.chain().frame(1).rotation));
            plan.update(&Observation { t, state: &state, object: None }, &mut command);
            assert_eq!(command.points.len(), 1);
            out.push(command.points[0].clone());
        }
        (out[0].clone(), out[1].clone(), [frames[0], frames[1]])
    }

    /// With a weight, the lift holds the wrap frame's orientation at the lift's start (not the current one); without,
    /// the orientation is free, as the lift was before the option.
    #[test]
    fn the_lift_holds_the_wrap_frame_orientation_from_its_start() {
        let (first, later, frames) = lift_targets(0.3);
        assert!(frames[0].angle_to(&frames[1]) > 0.1, "the two states must differ");
        for target in [&first, &later] {
            let held = target.rotation.expect("an orientation while lifting");
            assert!(held.angle_to(&frames[0]) < 1e-12, "{held:?} is not the frame at the lift's start {:?}", frames[0]);
            assert_eq!(target.orientation_weight, 0.3);
        }
        let (first, later, _) = lift_targets(0.0);
        assert_eq!((first.rotation, later.rotation), (None, None));
    }

    /// With one section below the wrap (octarm) the ring is free by default and the plan says it cannot hold it
    /// level; with two (octarm4, wrap on the distal two) it holds the ring by default and has nothing to say.
    #[test]
    fn the_ring_is_held_by_default_only_with_two_sections_below_the_wrap() {
        let plan = GraspPlanner::default().plan(&task(), &octarm()).unwrap();
        assert_eq!(plan.ring_weight(), 0.0);
        assert!(plan.note().is_some_and(|n| n.contains("cannot rise without turning")), "{:?}", plan.note());
        let octarm4 =
            Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm4.toml")).unwrap();
        let plan = GraspPlanner::default().plan(&task(), &octarm4).unwrap();
        assert_eq!(plan.ring_weight(), GraspConfig::default().lift_orientation_weight);
        assert!(plan.ring_weight() > 0.0);
        assert_eq!(plan.note(), None);
    }

    #[test]
    fn a_negative_lift_orientation_weight_is_refused() {
        let config = GraspConfig { lift_orientation_weight: -0.1, ..GraspConfig::default() };
        let e = GraspPlanner { config }.plan(&task(), &octarm()).unwrap_err();
        assert!(e.to_string().contains("lift_orientation_weight -0.1"), "{e}");
    }
}
