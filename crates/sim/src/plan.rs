//! A scenario's task as a task description of wholearm-plan ([`ReachTask`], [`ExploreTask`], [`GraspTask`]) and
//! the plan for it, with the planner settings a scenario run uses. The planners themselves live in
//! [`wholearm_plan`]: they know nothing of scenario files, so that a user's own loop (Rust or C) runs the same plans.

use wholearm_plan::{
    CannotDo, ExploreConfig, ExplorePlanner, ExploreTask, GraspConfig, GraspPlanner, GraspTask, OutOfReach, Plan,
    Planner, ReachConfig, ReachPlanner, ReachTask, TunnelFrame,
};

use crate::scenario::{PlantKind, Scenario, Task};

/// A scenario's task, described for a planner.
#[derive(Clone, Debug, PartialEq)]
pub enum TaskSpec {
    /// Reach a tip target.
    Reach(ReachTask),
    /// Explore a tunnel.
    Explore(ExploreTask),
    /// Grasp an object (its index among the scenario's objects, whose poses the run tracks), with the scenario's
    /// ring weight if it sets one, and whether the plan commands what sags into its shapes (by default when the
    /// plant is compliant: a soft arm sags).
    Grasp(GraspTask, usize, Option<f64>, bool),
}

impl TaskSpec {
    /// The description of `s`'s task.
    pub fn of(s: &Scenario) -> TaskSpec {
        let base = s.base;
        match s.task {
            Task::Reach { position, rotation, motion } => {
                TaskSpec::Reach(ReachTask { base, position, rotation, motion })
            }
            Task::Explore { tunnel, depth, speed, standoff } => TaskSpec::Explore(ExploreTask {
                base,
                tunnel: s.obstacles[tunnel].clone(),
                depth,
                speed,
                standoff,
                start: s.start_shapes(),
            }),
            Task::Grasp { object, sections, place, squeeze, lift, hold, ring_weight, sag } => TaskSpec::Grasp(
                GraspTask {
                    base,
                    object: s.objects[object].clone(),
                    obstacles: s.obstacles.clone(),
                    sections,
                    start: s.start_shapes(),
                    squeeze,
                    lift,
                    hold,
                    place,
                },
                object,
                ring_weight,
                sag.unwrap_or(matches!(s.plant, PlantKind::Compliant { .. })),
            ),
        }
    }

    /// Explore: the tunnel's frame (or why it is none).
    pub fn tunnel(&self) -> Option<Result<TunnelFrame, CannotDo>> {
        match self {
            TaskSpec::Explore(task) => Some(TunnelFrame::new(&task.tunnel)),
            _ => None,
        }
    }

    /// The plan for it on `s`'s robot, with `s`'s commanded speed. A reach toward a target beyond the arm's length
    /// stretches toward it (a scenario's criteria judge how far it got), rather than being refused.
    pub fn plan(&self, s: &Scenario) -> Result<Box<dyn Plan>, CannotDo> {
        let max_speed = s.max_speed;
        Ok(match self {
            TaskSpec::Reach(task) => {
                let config = ReachConfig { max_speed, gain: s.tip_gain, out_of_reach: OutOfReach::Stretch };
                Box::new(ReachPlanner { config }.plan(task, &s.robot)?)
            }
            TaskSpec::Explore(task) => {
                let sensed = !s.sensors.is_empty();
                // A soft arm sags: without sensors the plan commands what sags into its shapes (the controller's
                // model goes to the command); with them the tasks are measured on the sensed arm, which is to be
                // at the planned shapes themselves.
                let sag = matches!(s.plant, PlantKind::Compliant { .. }) && !sensed;
                let config =
                    ExploreConfig { max_speed, sag, ..ExploreConfig::default() }.keeping(&s.controller, sensed);
                Box::new(ExplorePlanner { config }.plan(task, &s.robot)?)
            }
            TaskSpec::Grasp(task, _, ring_weight, sag) => {
                let mut config = GraspConfig { max_speed, sag: *sag, ..GraspConfig::default() };
                if let Some(w) = *ring_weight {
                    config.lift_orientation_weight = w;
                    config.lift_orientation_weight_one_below = w;
                }
                Box::new(GraspPlanner { config }.plan(task, &s.robot)?)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grasp's wrapping sections (or none: the planner chooses), its place target and its obstacles go to the
    /// planner's task as the scenario gives them.
    #[test]
    fn a_grasp_task_carries_sections_place_and_obstacles() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/grasp-cylinder.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let placed = text.replacen("[task]\n", "[task]\nplace = [0.3, -0.2, 0.31]\n", 1);
        let free = text.replacen("sections = 2 ", "# sections ", 1);
        for (text, sections, place) in
            [(&placed, Some(2), Some(nalgebra::Vector3::new(0.3, -0.2, 0.31))), (&free, None, None)]
        {
            let s = Scenario::from_toml(text, path).unwrap();
            let TaskSpec::Grasp(task, object, _, _) = TaskSpec::of(&s) else { panic!("{:?}", s.task) };
            assert_eq!((task.sections, task.place, object), (sections, place, 0));
            assert_eq!(task.obstacles, s.obstacles);
        }
    }
}
