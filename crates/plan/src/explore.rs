//! Explore a tunnel: *align* the tip in front of the entrance with its z axis (the camera axis) along the
//! centreline; *insert* by moving the tip target along the centreline at the task's speed, with follow-the-leader
//! targets that put the backbone behind the tip on the centreline too; *dwell*; *retract* the same way; *done*.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use wholearm_core::control::{Command, PointTarget, PoseTarget, TipCommand};
use wholearm_core::kinematics::BackbonePoint;
use wholearm_core::robot::Robot;
use wholearm_core::world::convert::to_isometry;

use crate::planner::{CannotDo, Observation, Phase, Plan, Planner, Stage, Step, not_negative, positive};
use crate::task::{ExploreTask, TunnelFrame};

/// Settings of the explore planner: when phases end, and how the backbone follows the tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExploreConfig {
    /// Largest tip speed commanded, m/s. Default 0.05.
    pub max_speed: f64,
    /// Align ends when the tip is this close to the point in front of the entrance, m. Default 0.003.
    pub align_position_tolerance: f64,
    /// … and its z axis this close to the centreline's direction, rad. Default 3°.
    pub align_angle_tolerance: f64,
    /// Align ends after this long in any case, s. Default 8.
    pub align_timeout: f64,
    /// Insert ends when the tip is this close to the commanded depth, m. Default 0.001.
    pub depth_tolerance: f64,
    /// … or this long after the insertion should have arrived (depth plus standoff over speed), s. Default 6.
    pub insert_overtime: f64,
    /// How long the tip dwells at depth, s. Default 0.5.
    pub dwell: f64,
    /// After the retraction target is back in front of the entrance, how long before done (at least), s.
    /// Default 0.5.
    pub retract_settle: f64,
    /// Weight of the tip orientation against its position. Default 0.3.
    pub orientation_weight: f64,
    /// Spacing of the follow-the-leader points behind the tip along the backbone, m. Default 0.05.
    pub follow_spacing: f64,
    /// No follow point nearer the base than this arc length, m. Default 0.1.
    pub follow_base_margin: f64,
    /// Weight of each follow point. Default 0.5.
    pub follow_weight: f64,
}

impl Default for ExploreConfig {
    fn default() -> Self {
        ExploreConfig {
            max_speed: 0.05,
            align_position_tolerance: 0.003,
            align_angle_tolerance: 3f64.to_radians(),
            align_timeout: 8.0,
            depth_tolerance: 0.001,
            insert_overtime: 6.0,
            dwell: 0.5,
            retract_settle: 0.5,
            orientation_weight: 0.3,
            follow_spacing: 0.05,
            follow_base_margin: 0.1,
            follow_weight: 0.5,
        }
    }
}

/// Plans explorations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExplorePlanner {
    /// Its settings.
    pub config: ExploreConfig,
}

/// An exploration in progress.
#[derive(Clone, Debug)]
pub struct ExplorePlan {
    config: ExploreConfig,
    task: ExploreTask,
    frame: TunnelFrame,
    /// Base to world (the inverse of world to base, as the tip is measured in the base frame).
    base_to_world: Isometry3<f64>,
    /// Tunnel frame to base.
    tunnel_to_base: Isometry3<f64>,
    stage: Stage,
    /// The commanded depth, m.
    depth: f64,
    /// The arm's longest total length, m.
    arm_length: f64,
}

/// The rotation that turns the tip's z axis onto `dir` by the smallest angle, applied to the tip's orientation:
/// the target orientation that aligns the camera axis and leaves the roll alone.
fn aim(tip: &UnitQuaternion<f64>, dir: &Vector3<f64>) -> UnitQuaternion<f64> {
    let z = tip * Vector3::z();
    let turn = UnitQuaternion::rotation_between(&z, dir)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&(tip * Vector3::x_axis()), std::f64::consts::PI));
    turn * tip
}

impl Planner for ExplorePlanner {
    type Task = ExploreTask;
    type Plan = ExplorePlan;

    fn plan(&self, task: &ExploreTask, robot: &Robot) -> Result<ExplorePlan, CannotDo> {
        let c = self.config;
        positive(&[
            ("max_speed", c.max_speed),
            ("follow_spacing", c.follow_spacing),
            ("the insertion speed", task.speed),
            ("the depth", task.depth),
        ])?;
        not_negative("the standoff", task.standoff, " m")?;
        let frame = TunnelFrame::new(&task.tunnel)?;
        if task.depth > frame.deepest() {
            return Err(CannotDo::new(format!(
                "the depth {} m is beyond the end of tunnel \"{}\" ({:.4} m from its entrance)",
                task.depth,
                task.tunnel.name,
                frame.deepest()
            )));
        }
        let world_to_base = task.base.inverse();
        Ok(ExplorePlan {
            config: c,
            tunnel_to_base: world_to_base * *frame.pose(),
            frame,
            base_to_world: world_to_base.inverse(),
            task: task.clone(),
            stage: Stage::new(Phase::Align),
            depth: 0.0,
            arm_length: robot.sections.iter().map(|s| s.length.max).sum(),
        })
    }
}

impl ExplorePlan {
    /// The tunnel being explored.
    pub fn tunnel(&self) -> &TunnelFrame {
        &self.frame
    }

    /// The depth the tip is commanded to now, m from the entrance.
    pub fn commanded_depth(&self) -> f64 {
        self.depth
    }

    /// Its settings.
    pub fn config(&self) -> &ExploreConfig {
        &self.config
    }

    /// Centreline point and tangent at depth δ from the entrance, base frame.
    fn at(&self, delta: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (p, d) = self.frame.point_at(delta);
        ((self.tunnel_to_base * Point3::from(p)).coords, self.tunnel_to_base.rotation * d)
    }
}

impl Plan for ExplorePlan {
    fn update(&mut self, o: &Observation, command: &mut Command) -> Step {
        crate::clear(command);
        let c = self.config;
        let (t, state) = (o.t, o.state);
        let ExploreTask { depth, speed: insert_speed, standoff, .. } = self.task;
        let tip = to_isometry(state.chain().tip());
        let in_phase = t - self.stage.since;
        let tip_depth = {
            let world = (self.base_to_world * Point3::from(tip.translation.vector)).coords;
            self.frame.depth_of(&world)
        };
        match self.stage.phase {
            Phase::Align => {
                self.depth = -standoff;
                let (p, d) = self.at(-standoff);
                let aligned = (tip.translation.vector - p).norm() < c.align_position_tolerance
                    && (tip.rotation * Vector3::z()).angle(&d) < c.align_angle_tolerance;
                if aligned || in_phase > c.align_timeout {
                    self.stage.enter(Phase::Insert, t);
                }
            }
            Phase::Insert => {
                self.depth = (-standoff + insert_speed * in_phase).min(depth);
                if tip_depth >= depth - c.depth_tolerance
                    || in_phase > (depth + standoff) / insert_speed + c.insert_overtime
                {
                    self.stage.enter(Phase::Dwell, t);
                }
            }
            Phase::Dwell if in_phase > c.dwell => self.stage.enter(Phase::Retract, t),
            Phase::Retract => {
                self.depth = (depth - insert_speed * in_phase).max(-standoff);
                if self.depth <= -standoff && in_phase > c.retract_settle {
                    self.stage.enter(Phase::Done, t);
                }
            }
            _ => {}
        }
        let (p, d) = self.at(self.depth);
        let target = Isometry3::from_parts(p.into(), aim(&tip.rotation, &d));
        command.tip = TipCommand::Pose(PoseTarget {
            max_speed: c.max_speed,
            orientation_weight: c.orientation_weight,
            ..PoseTarget::new(target)
        });
        // Follow the leader: backbone points behind the tip onto the centreline behind the tip target.
        if matches!(self.stage.phase, Phase::Insert | Phase::Dwell | Phase::Retract) {
            let length = state.chain().length();
            let mut behind = c.follow_spacing;
            while self.depth - behind > 0.0 && length - behind > c.follow_base_margin {
                if let Some(at_point) = BackbonePoint::at_arc_length(state.shapes(), length - behind) {
                    let (q, _) = self.at(self.depth - behind);
                    command.points.push(PointTarget {
                        weight: c.follow_weight,
                        max_speed: c.max_speed,
                        ..PointTarget::new(at_point, q)
                    });
                }
                behind += c.follow_spacing;
            }
        }
        Step { phase: self.stage.phase, objects_are_obstacles: true }
    }

    fn phase(&self) -> Phase {
        self.stage.phase
    }

    fn reserve(&self, command: &mut Command) {
        // One follow point per spacing along the arm's longest backbone, at most.
        let most = (self.arm_length / self.config.follow_spacing).ceil() as usize + 1;
        command.points.reserve(most.saturating_sub(command.points.len()));
    }
}
