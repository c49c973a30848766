//! Scenarios: a robot, its base pose and start state, a world of obstacles and graspable objects, a task with its
//! phases, the control rate and duration, and the criteria a run must meet. Files are TOML (format in
//! `scenarios/README.md`); loading validates everything and names the file, line, field and value of any error.
//!
//! A scenario may declare a family (`[family]`: parameter ranges, fields linked to others, a seed and a count);
//! [`instances`] expands it into seeded, reproducible scenarios named `name#k`.

pub mod depth;
mod family;
pub mod faults;
mod raw;
pub mod sensors;

pub use family::MAX_COUNT as MAX_FAMILY_COUNT;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use raw::{RawBend, RawScenario, RawShape};
use wholearm_core::actuation::Actuation;
use wholearm_core::control::{ControllerConfig, SolverConfig};
use wholearm_core::file::{self, FileError};
use wholearm_core::kinematics::{Body, ChainState, Shape};
use wholearm_core::robot::Robot;
use wholearm_core::world::obstacle::check_size;
use wholearm_core::world::{
    Bend, ContactBound, GraspObject, Obstacle, ObstacleSet, ObstacleShape, ProximityQuery, Tunnel,
};
use wholearm_outcome::Provenance;

/// Whether a scenario is meant to succeed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expect {
    /// All criteria should hold.
    Pass,
    /// The goal criteria are expected to fail (e.g. an unreachable target); the safety criteria must still hold.
    Fail,
}

/// What the arm is asked to do.
#[derive(Clone, Debug, PartialEq)]
pub enum Task {
    /// Bring the tip to a position (and, if given, an orientation) around the obstacles.
    Reach {
        /// Target tip position, world frame, m.
        position: Vector3<f64>,
        /// Target tip orientation, world frame.
        rotation: Option<UnitQuaternion<f64>>,
        /// The target's motion about `position` (`motion_amplitude`, `motion_period`, `motion_from`).
        motion: Option<wholearm_plan::TargetMotion>,
    },
    /// Align with a tunnel's entrance, follow its centreline to a depth with the tip's z axis along it, retract.
    Explore {
        /// Index of the tunnel among the obstacles.
        tunnel: usize,
        /// Depth to reach along the centreline from the entrance, m.
        depth: f64,
        /// Insertion and retraction speed along the centreline, m/s.
        speed: f64,
        /// Distance before the entrance at which to align, m.
        standoff: f64,
    },
    /// Wrap the distal sections around an object, lift it, hold it, and (with `place`) set it down and let go.
    Grasp {
        /// Index of the object.
        object: usize,
        /// Number of distal sections that wrap (`None`: the planner chooses).
        sections: Option<usize>,
        /// Where to set the object's centre down after the hold, world frame, m (`None`: the run ends holding it).
        place: Option<Vector3<f64>>,
        /// How much tighter than conforming the wrap curvature is (fraction).
        squeeze: f64,
        /// Commanded lift, m.
        lift: f64,
        /// Time to hold after lifting, s.
        hold: f64,
        /// Weight of the ring's orientation while lifting and holding; `None`: the planner's default for the
        /// robot (see `wholearm_plan::GraspConfig`).
        ring_weight: Option<f64>,
        /// Whether the plan commands what sags into its shapes (`wholearm_plan::GraspConfig::sag`); `None`: when
        /// the plant is compliant.
        sag: Option<bool>,
    },
}

impl Task {
    /// Name of the task kind.
    pub fn kind(&self) -> &'static str {
        match self {
            Task::Reach { .. } => "reach",
            Task::Explore { .. } => "explore",
            Task::Grasp { .. } => "grasp",
        }
    }
}

/// Pass/fail thresholds.
#[derive(Clone, Debug, PartialEq)]
pub struct Criteria {
    /// Deepest allowed penetration of the arm into static obstacles, m.
    pub max_penetration: f64,
    /// Reach: final tip position error, m.
    pub position_tolerance: f64,
    /// Reach of a moving target: the 95th percentile of the tip's distance from the moving target while it moves,
    /// m. Default: `position_tolerance`.
    pub tracking_tolerance: f64,
    /// Reach: final tip orientation error, rad.
    pub orientation_tolerance: f64,
    /// Explore: smallest clearance between the body and the tunnel wall, m.
    pub min_clearance: f64,
    /// Explore: how far short of the commanded depth the tip may stop, m.
    pub depth_tolerance: f64,
    /// Grasp: the object's rise that counts as lifted, m.
    pub lift: f64,
    /// Grasp: how long it must stay lifted, s.
    pub hold: f64,
    /// Largest contact force the arm may put on any obstacle not in `pushable`, N (`None`: no such criterion). A
    /// safety criterion judged on the run's per-step contact forces (those the summary and the log report).
    pub max_contact_force: Option<f64>,
    /// Indices of the obstacles `max_contact_force` does not apply to (`pushable = ["name", …]` in the file): those
    /// the arm may push.
    pub pushable: Vec<usize>,
    /// Smallest true clearance the run must keep, m (`None`: no such criterion): the arm's true body against the
    /// obstacles it must keep clear of, as the physics check measures it (the summary's `min_true_clearance`).
    pub min_true_clearance: Option<f64>,
    /// How far above its bound the real contact force on a touchable obstacle or object may go, as a fraction of
    /// the bound (criterion `contact_force_bound`, listed whenever a bound is set; default
    /// [`CONTACT_FORCE_TOLERANCE`]).
    pub contact_force_tolerance: f64,
    /// Grasp with a place target: how far the object's centre may end from it, m (criterion `place_error`).
    pub place_tolerance: f64,
    /// Grasp: how far the object's centre may move from where it stood while the arm approaches, wraps and settles
    /// (before the lift), m (criterion `push`).
    pub max_push: f64,
}

/// Default `criteria.contact_force_tolerance`: the real contact force on a touchable obstacle may exceed its bound by
/// half of it. The bound holds on the *model's* force (stiffness × commanded penetration); the physics measures the
/// real one, which differs by what the model does not know: the true contact stiffness is the arm's lateral
/// stiffness only roughly (the lumped joints of the compliant arm, where along the section it touches), gravity
/// loads or unloads the contact, and a rigid-contact engine turns the arm's momentum at impact into a spike of one
/// step (impulse / step). Measured on the shipped touching scenario (scenarios/README.md, tunnel-touch): see
/// results/contact-bound.md.
pub const CONTACT_FORCE_TOLERANCE: f64 = 0.5;

/// Largest `contact_stiffness` a file may give, N/m: a millimetre of commanded penetration making 10 kN.
pub const MAX_CONTACT_STIFFNESS: f64 = 1e7;

/// Parameter ranges of a family.
#[derive(Clone, Debug, PartialEq)]
pub struct Family {
    /// Instances.
    pub count: usize,
    /// Seed of the sampler.
    pub seed: u64,
    /// Smallest success rate expected of the family (an instance may fail; the family is unexpected below this).
    pub min_success: f64,
    /// Field paths and their [min, max] ranges.
    pub vary: Vec<(String, f64, f64)>,
    /// Linked fields (`[family.link]`): field path, the field path it follows, and the offset; set after the draws
    /// to the value of the field it follows (drawn, or the file's) plus the offset.
    pub link: Vec<(String, String, f64)>,
}

/// Most control ticks a run may have (`duration` × `rate`): an hour at 500 Hz is 1.8 million. A run keeps figures
/// per tick, so this bounds its memory.
pub const MAX_TICKS: usize = 2_000_000;

/// Fewest and most rigid segments per section of a compliant plant.
pub const MIN_SEGMENTS: usize = 2;
/// See [`MIN_SEGMENTS`].
pub const MAX_SEGMENTS: usize = 32;
/// Physics steps per second of a compliant plant when a scenario gives no `physics_rate`, Hz (at least; the
/// control rate divided by a whole number of ticks).
pub const COMPLIANT_PHYSICS_RATE: f64 = 100.0;

/// Control ticks per physics step of a compliant plant at control rate `rate` when a scenario gives no
/// `physics_rate`. The compliant arm's step costs most of a run, and its settled shape moves by under half a
/// millimetre between 2 ms and 10 ms steps (results/compliant-arm.md): it steps at about
/// [`COMPLIANT_PHYSICS_RATE`].
pub fn compliant_ticks_per_step(rate: f64) -> usize {
    (rate / COMPLIANT_PHYSICS_RATE).floor().max(1.0) as usize
}
/// Capsules per section in the physics scene (and in the body a start is checked as).
pub const SCENE_PIECES: usize = 6;

/// How far the arm at a scenario's start may overlap an obstacle or an object, m: a touch, as the penetration
/// criterion's default allows, but not a start inside a solid.
pub const START_OVERLAP: f64 = 0.001;
/// Rigid segments per section of a compliant plant when a scenario does not say (the compliant scene's default:
/// why 6, in `CompliantConfig`'s `Default` and results/compliant-arm.md).
pub const DEFAULT_SEGMENTS: usize = 6;

/// What the controller's rates drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlantKind {
    /// The actuators follow the rates exactly and the arm takes the constant-curvature shape they imply (the
    /// controller's own model); the physics scene moves an infinitely stiff arm along it.
    Ideal,
    /// The actuators follow the rates, and the arm is a pseudo-rigid-body chain in the physics scene that their
    /// forces bend against its own stiffness, gravity and contacts.
    Compliant {
        /// Rigid segments per section.
        segments: usize,
    },
}

impl PlantKind {
    /// Its name in scenario files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Ideal => "ideal",
            PlantKind::Compliant { .. } => "compliant",
        }
    }
}

/// Largest `criteria.max_contact_force` a file may give, N: above the weight of a tonne, a limit no arm of this
/// kind reaches and so no limit.
pub const MAX_CONTACT_FORCE: f64 = 1e4;

/// A validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Name (`name#k` for family instances).
    pub name: String,
    /// What it shows.
    pub description: String,
    /// The scenario file.
    pub path: PathBuf,
    /// The robot file.
    pub robot_path: PathBuf,
    /// The robot.
    pub robot: Robot,
    /// Simulated duration, s.
    pub duration: f64,
    /// Control rate, Hz.
    pub rate: f64,
    /// Control ticks per physics step (`physics_rate` = `rate` / this; default 1: a physics step every tick).
    pub ticks_per_step: usize,
    /// Expected outcome.
    pub expect: Expect,
    /// Pose of the robot's base frame in the world.
    pub base: Isometry3<f64>,
    /// Start actuator values.
    pub start: Vec<f64>,
    /// Static obstacles, world frame.
    pub obstacles: Vec<Obstacle>,
    /// Per obstacle (same order): how hard the arm may touch it (`[[obstacles]] max_contact_force`,
    /// `contact_stiffness`), `None` for one it must keep its safe distance from.
    pub obstacle_contact: Vec<Option<ContactBound>>,
    /// Grasp: how hard the arm may touch the object it wraps while it wraps, lifts and holds it (`[task]
    /// max_contact_force`, `contact_stiffness`); `None`: the object is left out of the controller's obstacles then.
    pub object_contact: Option<ContactBound>,
    /// Graspable objects, world frame.
    pub objects: Vec<GraspObject>,
    /// The task.
    pub task: Task,
    /// Pass/fail thresholds.
    pub criteria: Criteria,
    /// Controller configuration for the run (no solver time limit: offline runs are reproducible).
    pub controller: ControllerConfig,
    /// Largest tip speed the task commands, m/s.
    pub max_speed: f64,
    /// Reach: the tip position's proportional gain, 1/s (`[controller] tip_gain`, default 4).
    pub tip_gain: f64,
    /// The controller is given no obstacles (`[controller] ignore_obstacles = true`): for checking that the physics
    /// scene catches a plan that collides.
    pub ignore_obstacles: bool,
    /// Injected faults (`[faults]`).
    pub faults: faults::Faults,
    /// What the controller's rates drive (`[plant]`).
    pub plant: PlantKind,
    /// The sensors on the arm (`[sensors]`), read by the controller as `[controller.sensing]` says.
    pub sensors: sensors::SensorSpecs,
    /// A depth sensor's cloud (`[sensors.depth]`): the controller sees it instead of the obstacles and objects.
    pub depth: Option<depth::DepthCloud>,
    /// The family this scenario expands to, if any.
    pub family: Option<Family>,
    /// For a family instance: the family's name.
    pub family_name: Option<String>,
    /// For a family instance: its index and the value drawn for each varied field (field path, value), in the
    /// order of `[family.vary]`, then the value each linked field took, in the order of `[family.link]`.
    pub instance: Option<(usize, Vec<(String, f64)>)>,
    /// The texts it was made from: what a run's provenance records and `wholearm run --from LOG` reruns.
    pub source: Source,
}

/// The texts a scenario was made from.
#[derive(Clone, Debug)]
pub struct Source {
    /// The scenario file's text, as read (a family's whole file).
    pub text: Arc<str>,
    /// The scenario's `robot` field, as written.
    pub robot_file: String,
    /// The robot file's text, as read.
    pub robot_text: Arc<str>,
    /// For a family instance: the family's seed and the instance as TOML (drawn values in place, no `[family]`).
    pub instance: Option<(u64, String)>,
}

impl Scenario {
    /// Loads a single scenario (a family's base scenario, unexpanded).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scenario, FileError> {
        let path = path.as_ref();
        Scenario::from_toml(&file::read(path)?, path)
    }

    /// Loads a scenario from TOML text; `path` names it in errors and locates its robot file (relative to its
    /// directory).
    pub fn from_toml(text: &str, path: impl AsRef<Path>) -> Result<Scenario, FileError> {
        Scenario::parse(text, path.as_ref(), None)
    }

    /// Loads a scenario from its text and its robot file's text (as a run's provenance records them), reading no
    /// file; `path` names it in errors.
    pub fn from_texts(text: &str, path: impl AsRef<Path>, robot_text: &str) -> Result<Scenario, FileError> {
        Scenario::parse(text, path.as_ref(), Some(robot_text))
    }

    /// The scenario of `text`, its robot from `robot_text` if given, else from the file its `robot` names.
    fn parse(text: &str, path: &Path, robot_text: Option<&str>) -> Result<Scenario, FileError> {
        let raw: RawScenario = file::parse(text, &path.display().to_string())?;
        Validator { path, text, origin: path.display().to_string(), robot_text }.scenario(raw)
    }

    /// Whether the arm may start where the scenario puts it: a physical arm cannot begin inside a solid, so the
    /// arm at its start may overlap an obstacle or an object (at their poses at the start) by at most
    /// [`START_OVERLAP`]. The measure is the run's own true clearance ([`ObstacleSet::body_clearance`]) of the
    /// body the ideal plant begins with ([`SCENE_PIECES`] chords a section). The error names the file and the
    /// start's field (a family's instance: the family's file; the run names the instance).
    pub fn start_clear(&self) -> Result<(), FileError> {
        // A start with no shape is refused where the run sets the actuators, a world the set cannot take where the
        // run builds it.
        let (Some(shapes), Ok(set)) = (self.start_shapes(), self.world_set(true)) else { return Ok(()) };
        let body = Body::of_chain(&ChainState::new(&shapes), SCENE_PIECES);
        let mut query = ProximityQuery::new();
        let radii = self.robot.body_radii();
        let Some((d, i)) = set.body_clearance(&mut query, &body, &radii, START_OVERLAP, |_| true) else {
            return Ok(());
        };
        if d >= -START_OVERLAP {
            return Ok(());
        }
        let text = &self.source.text;
        let field = if file::written(text, "start.actuators").is_some() { "start.actuators" } else { "start.shapes" };
        let kind = if i < self.obstacles.len() { "obstacle" } else { "object" };
        let origin = self.path.display().to_string();
        Err(file::Fields { origin: &origin, text }.invalid_as_written(
            field,
            format!(
                "the arm there lies {:.1} mm inside {kind} \"{}\" (more than the {:.0} mm it may overlap): a physical \
                 arm cannot start inside a solid; move the base, the start or the {kind}",
                -d * 1e3,
                set.entries()[i].obstacle().name,
                START_OVERLAP * 1e3
            ),
        ))
    }

    /// The shapes of the start state (`None` if its actuators map to none, which loading has ruled out).
    pub fn start_shapes(&self) -> Option<Vec<Shape>> {
        let mut shapes = self.robot.home_shapes();
        self.robot.drive.shapes(&self.start, &mut shapes).ok().map(|_| shapes)
    }

    /// Every seed of the scenario by where it is written: `family.seed` (an instance's), `faults.seed` (used only
    /// by what `[faults]` injects), `sensors.tracker.seed`, `sensors.shape.seed`.
    pub fn seeds(&self) -> BTreeMap<String, u64> {
        let mut seeds = BTreeMap::new();
        if let Some((seed, _)) = &self.source.instance {
            seeds.insert("family.seed".to_string(), *seed);
        }
        seeds.insert("faults.seed".to_string(), self.faults.seed);
        if let Some(t) = &self.sensors.tracker {
            seeds.insert("sensors.tracker.seed".to_string(), t.timing.seed);
        }
        if let Some(seed) = self.depth.as_ref().and_then(|d| d.seed) {
            seeds.insert("sensors.depth.seed".to_string(), seed);
        }
        if let Some(s) = &self.sensors.shape {
            seeds.insert("sensors.shape.seed".to_string(), s.timing.seed);
        }
        seeds
    }

    /// What a run of this scenario records of where it came from ([`Provenance`]).
    pub fn provenance(&self) -> Provenance {
        let (family, instance, drawn) = match &self.instance {
            Some((k, drawn)) => (self.family_name.clone(), Some(*k), drawn.clone()),
            None => (None, None, Vec::new()),
        };
        Provenance {
            version: wholearm_outcome::VERSION.to_string(),
            commit: wholearm_outcome::BUILD_COMMIT.to_string(),
            scenario_file: self.path.display().to_string(),
            scenario_text: self.source.text.to_string(),
            robot_file: self.source.robot_file.clone(),
            robot_text: self.source.robot_text.to_string(),
            family,
            instance,
            drawn,
            seeds: self.seeds(),
            instance_toml: self.source.instance.as_ref().map(|(_, t)| t.clone()),
            controller: format!("{:?}", self.controller),
        }
    }

    /// The static obstacles (and, if `with_objects`, the objects at their initial poses) in the base frame, for the
    /// controller.
    ///
    /// With a depth sensor (`[sensors.depth]`) the controller's world is the sensor's cloud alone, in the base frame.
    pub fn obstacle_set(&self, with_objects: bool) -> Result<ObstacleSet, wholearm_core::world::ObstacleError> {
        if let Some(d) = &self.depth {
            let mut set = ObstacleSet::new();
            let inv = self.base.inverse();
            let points: Vec<_> = d.points.iter().map(|p| (inv * nalgebra::Point3::from(*p)).coords).collect();
            let reason = |e: wholearm_core::world::CloudError| wholearm_core::world::ObstacleError {
                name: "depth".into(),
                kind: "point_cloud",
                reason: e.reason,
                field: Some("sensors.depth".into()),
            };
            let mut cloud =
                wholearm_core::world::PointCloud::with_capacity("depth", d.capacity(), d.settings).map_err(reason)?;
            cloud.set_points(&points).map_err(reason)?;
            set.add_cloud(cloud).map_err(reason)?;
            return Ok(set);
        }
        if self.ignore_obstacles {
            return Ok(ObstacleSet::new());
        }
        self.world_set(with_objects)
    }

    /// True if the controller is given the obstacles as shapes (not when it ignores them, nor when a depth sensor
    /// shows them as points).
    pub fn controller_sees_shapes(&self) -> bool {
        !self.ignore_obstacles && self.depth.is_none()
    }

    /// The static obstacles (and, if `with_objects`, the objects at their initial poses) in the base frame, whether
    /// or not the controller is given them: the world the physics check measures the true clearance against.
    pub fn world_set(&self, with_objects: bool) -> Result<ObstacleSet, wholearm_core::world::ObstacleError> {
        let inv = self.base.inverse();
        let mut set = ObstacleSet::new();
        for o in &self.obstacles {
            set.add(Obstacle { pose: inv * o.pose, ..o.clone() })?;
        }
        if with_objects {
            for o in &self.objects {
                set.add(Obstacle { pose: inv * o.body.pose, ..o.body.clone() })?;
            }
        }
        Ok(set)
    }
}

/// Most obstacles and objects one scenario file lists (a file of more would pass the input-file size limit
/// anyway; the controller's set takes up to [`wholearm_core::world::set::MAX_OBSTACLES`] through the API).
pub const MAX_SCENARIO_BODIES: usize = 100_000;

/// All scenarios a file describes: itself, or its family's instances.
pub fn instances(path: impl AsRef<Path>) -> Result<Vec<Scenario>, FileError> {
    let path = path.as_ref();
    instances_of(Scenario::from_file(path)?, path)
}

/// [`instances`] of the scenario `base` already loaded from `path`.
pub fn instances_of(base: Scenario, path: &Path) -> Result<Vec<Scenario>, FileError> {
    let Some(fam) = base.family.clone() else { return Ok(vec![base]) };
    let source = FamilyFile::read(path)?;
    (0..fam.count).map(|k| source.instance(&fam, k)).collect()
}

/// Instance `k` (0-based) of the family the scenario file at `path` declares; an error naming the file if it
/// declares none, or if `k` is not below its `family.count`.
pub fn instance(path: impl AsRef<Path>, k: usize) -> Result<Scenario, FileError> {
    let path = path.as_ref();
    FamilyFile::read(path)?.checked_instance(&Scenario::from_file(path)?, k)
}

/// The scenario a run's provenance records, rebuilt from the texts it holds (no file is read): the recorded
/// scenario, or the recorded instance of the recorded family. Errors name the recorded scenario file.
pub fn from_provenance(p: &Provenance) -> Result<Scenario, FileError> {
    let path = Path::new(&p.scenario_file);
    let base = Scenario::from_texts(&p.scenario_text, path, &p.robot_text)?;
    match p.instance {
        Some(k) => FamilyFile::from_texts(&p.scenario_text, path, &p.robot_text)?.checked_instance(&base, k),
        None => Ok(base),
    }
}

/// A family's file, read and parsed once, from which instances are drawn (one at a time: a sweep of 10 000
/// instances holds this and not 10 000 scenarios).
pub struct FamilyFile {
    path: PathBuf,
    text: String,
    origin: String,
    parsed: toml::Table,
    /// The robot file's text, if the family came with it ([`FamilyFile::from_texts`]).
    robot_text: Option<String>,
}

impl FamilyFile {
    /// Reads and parses the family file at `path` (its robot file is read with each instance).
    pub fn read(path: &Path) -> Result<FamilyFile, FileError> {
        let text = file::read(path)?;
        let origin = path.display().to_string();
        let parsed: toml::Table = file::parse(&text, &origin)?;
        Ok(FamilyFile { path: path.to_path_buf(), text, origin, parsed, robot_text: None })
    }

    /// The family of `text`, with its robot file's text (as a run's provenance records them), reading no file;
    /// `path` names it in errors.
    pub fn from_texts(text: &str, path: &Path, robot_text: &str) -> Result<FamilyFile, FileError> {
        let origin = path.display().to_string();
        let parsed: toml::Table = file::parse(text, &origin)?;
        let robot_text = Some(robot_text.to_string());
        Ok(FamilyFile { path: path.to_path_buf(), text: text.to_string(), origin, parsed, robot_text })
    }

    /// Instance `k` of `base` (this file's scenario, with its `[family]`), or an error naming the file if `base`
    /// declares no family or `k` is not below its `family.count`.
    pub fn checked_instance(&self, base: &Scenario, k: usize) -> Result<Scenario, FileError> {
        let Some(fam) = &base.family else {
            return Err(FileError::Invalid {
                path: self.origin.clone(),
                line: None,
                field: "family".into(),
                value: None,
                reason: format!("instance {k} was asked for, but this scenario declares no [family]"),
            });
        };
        if k >= fam.count {
            return Err(file::invalid(
                &self.origin,
                &self.text,
                "family.count",
                fam.count,
                format!("instance {k} was asked for; the instances are 0 to {}", fam.count - 1),
            ));
        }
        self.instance(fam, k)
    }

    /// Instance `k` of `fam`: named `name#k`, with its family's name and the values it drew. A draw that puts the
    /// arm's start inside a solid ([`Scenario::start_clear`]: a start no physical arm can have, such as a yawed
    /// box whose corner reaches the straight arm) is drawn again, each time from a stream of its own
    /// ([`wholearm_core::rng::SplitMix64::redraw`]), up to [`MAX_REDRAWS`] times; the ranges a family states are
    /// of physical setups. If every draw is inside, the first is the instance (its run refuses it, naming the
    /// solid).
    pub fn instance(&self, fam: &Family, k: usize) -> Result<Scenario, FileError> {
        let first = self.draw(fam, k, 0)?;
        if first.start_clear().is_ok() {
            return Ok(first);
        }
        for redraw in 1..=MAX_REDRAWS {
            let s = self.draw(fam, k, redraw)?;
            if s.start_clear().is_ok() {
                return Ok(s);
            }
        }
        Ok(first)
    }

    /// Draw `redraw` of instance `k` of `fam` (see [`FamilyFile::instance`]).
    fn draw(&self, fam: &Family, k: usize, redraw: usize) -> Result<Scenario, FileError> {
        let (table, drawn) = family::instance(&self.parsed, &self.text, fam, (k, redraw), &self.origin)?;
        let as_run = toml::to_string(&table).unwrap_or_default();
        let raw: RawScenario = table.try_into().map_err(|e: toml::de::Error| FileError::Syntax {
            path: self.origin.clone(),
            line: 1,
            column: 1,
            message: e.message().trim().to_string(),
        })?;
        let validator = Validator {
            path: &self.path,
            text: &self.text,
            origin: self.origin.clone(),
            robot_text: self.robot_text.as_deref(),
        };
        let mut s = validator.scenario(raw)?;
        s.family_name = Some(s.name.clone());
        s.name = format!("{}#{k}", s.name);
        s.family = None;
        s.instance = Some((k, drawn));
        s.source.instance = Some((fam.seed, as_run));
        Ok(s)
    }
}

/// Most times a family instance is drawn again when its draw starts the arm inside a solid.
pub const MAX_REDRAWS: usize = 100;

/// Longest scenario name, in characters.
pub const MAX_NAME: usize = 100;

/// Why `name` cannot name a scenario, if it cannot. A name names the run's output directory (`<runs>/<name>/`), so
/// it must be one plain path component: not empty, at most [`MAX_NAME`] characters, no path separator (`/`, `\`),
/// no `#` (kept for family instances, `name#k`), no control character, and not `.` or `..` nor starting with `.`.
pub fn check_name(name: &str) -> Result<(), String> {
    if name.trim().is_empty() {
        return Err("must not be empty".into());
    }
    if name.chars().count() > MAX_NAME {
        return Err(format!("must be at most {MAX_NAME} characters"));
    }
    if let Some(c) = name.chars().find(|c| matches!(c, '/' | '\\' | '#') || c.is_control()) {
        return Err(format!(
            "must not contain {c:?}: a name is one directory name (no path separator, no control character; `#` \
             is kept for family instances)"
        ));
    }
    if name.starts_with('.') {
        return Err("must not start with '.' (it names a directory under the runs' directory)".into());
    }
    Ok(())
}

/// Rotation from roll, pitch, yaw in degrees about the fixed x, y, z axes: R = Rz(yaw) Ry(pitch) Rx(roll).
pub fn rotation_deg(r: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(r[0].to_radians(), r[1].to_radians(), r[2].to_radians())
}

fn pose(position: Option<[f64; 3]>, rotation: Option<[f64; 3]>) -> Isometry3<f64> {
    let p = position.unwrap_or([0.0; 3]);
    Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), rotation_deg(rotation.unwrap_or([0.0; 3])))
}

struct Validator<'a> {
    path: &'a Path,
    text: &'a str,
    origin: String,
    /// The robot file's text, if given (else it is read from the `robot` path).
    robot_text: Option<&'a str>,
}

fn vec3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

impl Validator<'_> {
    fn origin_str(&self) -> &str {
        &self.origin
    }

    fn fields(&self) -> file::Fields<'_> {
        file::Fields { origin: self.origin_str(), text: self.text }
    }

    fn invalid(&self, field: &str, value: impl file::Shown, reason: impl Into<String>) -> FileError {
        self.fields().invalid(field, value, reason)
    }

    fn positive(&self, field: &str, v: f64, max: f64) -> Result<f64, FileError> {
        self.fields().positive(field, v, max, "")
    }

    /// An obstacle's or object's dimension: the one size rule of every obstacle (`world::obstacle::check_size`),
    /// reported at this field's own line.
    fn size(&self, field: &str, v: f64) -> Result<f64, FileError> {
        check_size(v).map_err(|reason| self.invalid(field, v, reason))?;
        Ok(v)
    }

    fn finite3(&self, field: &str, v: Option<[f64; 3]>, bound: f64) -> Result<Option<[f64; 3]>, FileError> {
        if let Some(a) = v
            && a.iter().any(|x| !x.is_finite() || x.abs() > bound)
        {
            return Err(self.invalid(field, a, format!("components must be finite and within ±{bound}")));
        }
        Ok(v)
    }

    /// A grasp's `task.place`: the object's centre's target, three finite coordinates (m, world frame).
    fn place(&self, v: Option<&toml::Value>) -> Result<Option<Vector3<f64>>, FileError> {
        let Some(v) = v else { return Ok(None) };
        let number = |x: &toml::Value| match x {
            toml::Value::Float(f) => Some(*f),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        };
        let coords: Option<Vec<f64>> =
            v.as_array().filter(|a| a.len() == 3).and_then(|a| a.iter().map(number).collect());
        let Some(&[x, y, z]) = coords.as_deref() else {
            return Err(self.invalid("task.place", v, "must be [x, y, z]: where the object's centre is set down, m"));
        };
        Ok(self.finite3("task.place", Some([x, y, z]), 1e3)?.map(vec3))
    }

    fn required<T>(&self, field: &str, v: Option<T>, why: &str) -> Result<T, FileError> {
        self.fields().required(field, v, why)
    }

    /// A reach target's motion: `motion_amplitude` (m, world frame) with `motion_period` (s) and `motion_from` (s,
    /// default 0); none without an amplitude.
    fn motion(&self, t: &raw::RawTask) -> Result<Option<wholearm_plan::TargetMotion>, FileError> {
        let Some(amplitude) = self.finite3("task.motion_amplitude", t.motion_amplitude, 10.0)? else {
            if t.motion_period.is_some() || t.motion_from.is_some() {
                return Err(self.invalid("task.motion_period", "set", "needs task.motion_amplitude"));
            }
            return Ok(None);
        };
        if t.rotation_deg.is_some() {
            return Err(self.invalid("task.motion_amplitude", "set", "a moving target takes no task.rotation_deg"));
        }
        let period = self.required("task.motion_period", t.motion_period, "with task.motion_amplitude")?;
        let period = self.positive("task.motion_period", period, 3600.0)?;
        let from = t.motion_from.unwrap_or(0.0);
        if !(from.is_finite() && from >= 0.0) {
            return Err(self.invalid("task.motion_from", from, "must be a non-negative time, s"));
        }
        Ok(Some(wholearm_plan::TargetMotion { amplitude: vec3(amplitude), period, from }))
    }

    /// A tunnel's `bend` table: its angle (0–180°), radius (more than the passage's `radius`), direction, and
    /// straight runs before and after (≥ 0 m; 0 and 0.1 m when not given).
    fn bend(&self, prefix: &str, b: &RawBend, radius: f64) -> Result<Bend, FileError> {
        let f = |name: &str| format!("{prefix}.bend.{name}");
        if !(b.angle_deg.is_finite() && (0.0..=180.0).contains(&b.angle_deg)) {
            return Err(self.invalid(&f("angle_deg"), b.angle_deg, "must be between 0 and 180°"));
        }
        if !(b.radius.is_finite() && b.radius > radius && b.radius <= 1e3) {
            return Err(self.invalid(
                &f("radius"),
                b.radius,
                format!("must be more than the passage's radius {radius} m"),
            ));
        }
        let direction = b.direction_deg.unwrap_or(0.0);
        if !(direction.is_finite() && direction.abs() <= 1e4) {
            return Err(self.invalid(&f("direction_deg"), direction, "must be finite, °"));
        }
        let run = |name: &str, v: Option<f64>, default: f64| -> Result<f64, FileError> {
            let v = v.unwrap_or(default);
            if v.is_finite() && (0.0..=1e3).contains(&v) {
                Ok(v)
            } else {
                Err(self.invalid(&f(name), v, "must be a length ≥ 0, m"))
            }
        };
        Ok(Bend {
            angle: b.angle_deg.to_radians(),
            radius: b.radius,
            direction: direction.to_radians(),
            before: run("before", b.before, 0.0)?,
            after: run("after", b.after, 0.1)?,
        })
    }

    fn absent(&self, prefix: &str, fields: &[(&str, bool)], kind: &str) -> Result<(), FileError> {
        self.fields().absent(prefix, fields, &format!("a {kind}"))
    }

    fn shape(&self, prefix: &str, r: &RawShape, object: bool) -> Result<Obstacle, FileError> {
        let f = |name: &str| format!("{prefix}.{name}");
        if r.name.trim().is_empty() {
            return Err(self.invalid(&f("name"), &r.name, "must not be empty"));
        }
        let position = self.finite3(&f("position"), r.position, 1e3)?;
        let rotation = self.finite3(&f("rotation_deg"), r.rotation_deg, 1e4)?;
        let points = |name: &str, v: &Option<Vec<[f64; 3]>>| -> Result<Vec<Vector3<f64>>, FileError> {
            let v = self.required(&f(name), v.as_ref(), &format!("for a {}", r.shape))?;
            if let Some(i) = v.iter().position(|p| p.iter().any(|x| !x.is_finite())) {
                return Err(self.invalid(&format!("{}[{i}]", f(name)), v[i], "must be finite"));
            }
            Ok(v.iter().copied().map(vec3).collect())
        };
        let present = |names: &[&str]| -> Vec<(&'static str, bool)> {
            let all: [(&'static str, bool); 9] = [
                ("radius", r.radius.is_some()),
                ("half_extents", r.half_extents.is_some()),
                ("half_length", r.half_length.is_some()),
                ("points", r.points.is_some()),
                ("vertices", r.vertices.is_some()),
                ("triangles", r.triangles.is_some()),
                ("centreline", r.centreline.is_some()),
                ("block_half_extents", r.block_half_extents.is_some()),
                ("bend", r.bend.is_some()),
            ];
            all.into_iter().filter(|(n, _)| !names.contains(n)).collect()
        };
        let why = format!("for a {}", r.shape);
        let shape = match r.shape.as_str() {
            "sphere" => {
                self.absent(prefix, &present(&["radius"]), "sphere")?;
                ObstacleShape::Sphere { radius: self.size(&f("radius"), self.required(&f("radius"), r.radius, &why)?)? }
            }
            "box" => {
                self.absent(prefix, &present(&["half_extents"]), "box")?;
                let h = self.required(&f("half_extents"), r.half_extents, &why)?;
                for (i, v) in h.iter().enumerate() {
                    self.size(&format!("{}[{i}]", f("half_extents")), *v)?;
                }
                ObstacleShape::Box { half_extents: vec3(h) }
            }
            kind @ ("cylinder" | "capsule") => {
                self.absent(prefix, &present(&["radius", "half_length"]), kind)?;
                let radius = self.size(&f("radius"), self.required(&f("radius"), r.radius, &why)?)?;
                let half_length =
                    self.size(&f("half_length"), self.required(&f("half_length"), r.half_length, &why)?)?;
                if kind == "cylinder" {
                    ObstacleShape::Cylinder { radius, half_length }
                } else {
                    ObstacleShape::Capsule { radius, half_length }
                }
            }
            "convex_mesh" => {
                self.absent(prefix, &present(&["points"]), "convex_mesh")?;
                ObstacleShape::ConvexMesh { points: points("points", &r.points)? }
            }
            "trimesh" if !object => {
                self.absent(prefix, &present(&["vertices", "triangles"]), "trimesh")?;
                let vertices = points("vertices", &r.vertices)?;
                let triangles = self.required(&f("triangles"), r.triangles.clone(), &why)?;
                ObstacleShape::TriMesh { vertices, triangles }
            }
            "tunnel" if !object => {
                self.absent(prefix, &present(&["radius", "centreline", "block_half_extents", "bend"]), "tunnel")?;
                let radius = self.size(&f("radius"), self.required(&f("radius"), r.radius, &why)?)?;
                let block = self.required(&f("block_half_extents"), r.block_half_extents, &why)?;
                for (i, v) in block.iter().enumerate() {
                    self.size(&format!("{}[{i}]", f("block_half_extents")), *v)?;
                }
                match (&r.bend, &r.centreline) {
                    (Some(bend), None) => {
                        ObstacleShape::Tunnel(Tunnel::bent(vec3(block), radius, &self.bend(prefix, bend, radius)?))
                    }
                    (None, Some(_)) => {
                        let centreline = points("centreline", &r.centreline)?;
                        if centreline.len() < 2 {
                            return Err(self.invalid(&f("centreline"), centreline.len(), "needs at least 2 points"));
                        }
                        ObstacleShape::Tunnel(Tunnel { block_half_extents: vec3(block), centreline, radius })
                    }
                    (Some(_), Some(_)) => {
                        return Err(self.invalid(&f("bend"), "set", "a tunnel takes a centreline or a bend, not both"));
                    }
                    (None, None) => {
                        return Err(self.invalid(&f("centreline"), "missing", "a tunnel needs a centreline or a bend"));
                    }
                }
            }
            other => {
                let allowed = if object {
                    "sphere, box, cylinder, capsule, convex_mesh"
                } else {
                    "sphere, box, cylinder, capsule, convex_mesh, trimesh, tunnel"
                };
                return Err(self.invalid(&f("shape"), other, format!("must be one of {allowed}")));
            }
        };
        let obstacle = Obstacle { name: r.name.clone(), shape, pose: pose(position, rotation) };
        // Let the geometry's own checks speak (degenerate hulls, bad triangles), at the field they are about.
        ObstacleSet::new().add(obstacle.clone()).map_err(|e| match &e.field {
            Some(field) => self.fields().invalid_as_written(&f(field), e.reason),
            None => self.invalid(&f("shape"), &r.shape, e.reason),
        })?;
        Ok(obstacle)
    }

    fn scenario(&self, raw: RawScenario) -> Result<Scenario, FileError> {
        check_name(&raw.name).map_err(|reason| self.invalid("name", &raw.name, reason))?;
        let dir = self.path.parent().unwrap_or(Path::new("."));
        let robot_path = dir.join(&raw.robot);
        let robot_text: Arc<str> = match self.robot_text {
            Some(text) => text.into(),
            None => file::read(&robot_path).map_err(|e| self.invalid("robot", &raw.robot, e.to_string()))?.into(),
        };
        let robot = Robot::from_toml(&robot_text, &robot_path.display().to_string())
            .map_err(|e| self.invalid("robot", &raw.robot, e.to_string()))?;
        let duration = self.positive("duration", raw.duration, 3600.0)?;
        let rate = self.positive("rate", raw.rate, 10_000.0)?;
        if rate < 10.0 {
            return Err(self.invalid("rate", rate, "must be at least 10 Hz"));
        }
        // A run is `round(duration × rate)` ticks: at least one, and at most MAX_TICKS (the run keeps per-tick
        // figures).
        let ticks = (duration * rate).round();
        if ticks < 1.0 {
            return Err(self.invalid(
                "duration",
                duration,
                format!("is less than one tick at rate = {rate:?} Hz (at least {:?} s is needed)", 1.0 / rate),
            ));
        }
        if ticks > MAX_TICKS as f64 {
            return Err(self.invalid(
                "duration",
                duration,
                format!("× rate = {rate:?} Hz is {ticks} ticks; a run has at most {MAX_TICKS} ticks"),
            ));
        }
        let plant = self.plant(&raw, &robot)?;
        let ticks_per_step = match raw.physics_rate {
            None if plant != PlantKind::Ideal => compliant_ticks_per_step(rate),
            None => 1,
            Some(p) => {
                let p = self.positive("physics_rate", p, rate)?;
                let ratio = rate / p;
                if (ratio - ratio.round()).abs() > 1e-9 || ratio.round() > 100.0 {
                    return Err(self.invalid("physics_rate", p, format!("must divide the control rate {rate} Hz")));
                }
                ratio.round() as usize
            }
        };
        let expect = match raw.expect.as_deref() {
            None | Some("pass") => Expect::Pass,
            Some("fail") => Expect::Fail,
            Some(other) => return Err(self.invalid("expect", other, "must be \"pass\" or \"fail\"")),
        };
        let base = match &raw.base {
            Some(b) => pose(
                self.finite3("base.position", b.position, 1e3)?,
                self.finite3("base.rotation_deg", b.rotation_deg, 1e4)?,
            ),
            None => Isometry3::identity(),
        };
        let start = self.start(&raw, &robot)?;
        let mut names = std::collections::HashSet::new();
        let mut obstacles = Vec::new();
        let mut obstacle_contact = Vec::new();
        let bodies = raw.obstacles.len() + raw.objects.len();
        if bodies > MAX_SCENARIO_BODIES {
            return Err(self.invalid(
                "obstacles",
                bodies,
                format!(
                    "obstacles and objects together: at most {MAX_SCENARIO_BODIES} in a scenario file (a larger world \
                     comes as a depth sensor's point file, [sensors.depth] file)"
                ),
            ));
        }
        for (i, r) in raw.obstacles.iter().enumerate() {
            let prefix = format!("obstacles[{i}]");
            if r.mass.is_some() || r.friction.is_some() {
                let field = if r.mass.is_some() { "mass" } else { "friction" };
                return Err(self.fields().invalid_as_written(&format!("{prefix}.{field}"), "applies to objects only"));
            }
            let o = self.shape(&prefix, r, false)?;
            if !names.insert(o.name.clone()) {
                return Err(self.invalid(&format!("{prefix}.name"), &o.name, "is used twice"));
            }
            obstacles.push(o);
            obstacle_contact.push(self.contact_bound(&prefix, r.max_contact_force, r.contact_stiffness)?);
        }
        let mut objects = Vec::new();
        for (i, r) in raw.objects.iter().enumerate() {
            let prefix = format!("objects[{i}]");
            if r.max_contact_force.is_some() || r.contact_stiffness.is_some() {
                let field = if r.max_contact_force.is_some() { "max_contact_force" } else { "contact_stiffness" };
                return Err(self.fields().invalid_as_written(
                    &format!("{prefix}.{field}"),
                    "applies to obstacles only (the grasped object's is task.max_contact_force)",
                ));
            }
            let body = self.shape(&prefix, r, true)?;
            if !names.insert(body.name.clone()) {
                return Err(self.invalid(&format!("{prefix}.name"), &body.name, "is used twice"));
            }
            let mass = self.positive(
                &format!("{prefix}.mass"),
                self.required(&format!("{prefix}.mass"), r.mass, "for an object")?,
                100.0,
            )?;
            let friction = r.friction.unwrap_or(0.8);
            if !(friction.is_finite() && (0.0..=2.0).contains(&friction)) {
                return Err(self.invalid(&format!("{prefix}.friction"), friction, "must be between 0 and 2"));
            }
            objects.push(GraspObject { body, mass, friction });
        }
        let task = self.task(&raw, &robot, &obstacles, &objects)?;
        let object_contact = self.contact_bound("task", raw.task.max_contact_force, raw.task.contact_stiffness)?;
        let criteria = self.criteria(&raw, &task, &obstacles)?;
        let (controller, max_speed) = self.controller(&raw)?;
        let tip_gain = match raw.controller.as_ref().and_then(|c| c.tip_gain) {
            Some(g) => self.positive("controller.tip_gain", g, 100.0)?,
            None => wholearm_plan::ReachConfig::default().gain,
        };
        let ignore_obstacles = raw.controller.as_ref().and_then(|c| c.ignore_obstacles).unwrap_or(false);
        let faults = faults::validate(self, raw.faults.as_ref(), &robot, duration, &obstacles, &objects)?;
        let sensors = sensors::validate(self, raw.sensors.as_ref(), &controller.sensing, duration)?;
        let depth_raw = raw.sensors.as_ref().and_then(|s| s.depth.as_ref());
        let depth = depth::validate(self, depth_raw, dir, &obstacles, &objects)?;
        if depth.is_some() && !matches!(task, Task::Reach { .. }) {
            return Err(self.invalid(
                "sensors.depth",
                "set",
                "a depth sensor's cloud is for reach tasks (the grasp and exploration planners plan against shapes)",
            ));
        }
        if depth.is_some() && (!faults.moving.is_empty() || obstacle_contact.iter().any(Option::is_some)) {
            return Err(self.invalid(
                "sensors.depth",
                "set",
                "a depth sensor's scenario cannot also move obstacles or let the arm touch them (the controller sees points, not obstacles)",
            ));
        }
        let family = match &raw.family {
            Some(f) => Some(family::validate(self, f)?),
            None => None,
        };
        Ok(Scenario {
            name: raw.name.clone(),
            description: raw.description.clone().unwrap_or_default(),
            path: self.path.to_path_buf(),
            robot_path,
            robot,
            duration,
            rate,
            ticks_per_step,
            expect,
            base,
            start,
            obstacles,
            obstacle_contact,
            object_contact,
            objects,
            task,
            criteria,
            controller,
            max_speed,
            tip_gain,
            ignore_obstacles,
            faults,
            plant,
            sensors,
            depth,
            family,
            family_name: None,
            instance: None,
            source: Source { text: self.text.into(), robot_file: raw.robot.clone(), robot_text, instance: None },
        })
    }

    fn plant(&self, raw: &RawScenario, robot: &Robot) -> Result<PlantKind, FileError> {
        let Some(p) = &raw.plant else { return Ok(PlantKind::Ideal) };
        match p.kind.as_str() {
            "ideal" => {
                if p.segments.is_some() {
                    return Err(self
                        .fields()
                        .invalid_as_written("plant.segments", "applies to kind = \"compliant\" only"));
                }
                Ok(PlantKind::Ideal)
            }
            "compliant" => {
                if let Err(reason) = robot.require_mechanics() {
                    return Err(self.invalid("plant.kind", "compliant", reason));
                }
                let segments = p.segments.unwrap_or(DEFAULT_SEGMENTS);
                if !(MIN_SEGMENTS..=MAX_SEGMENTS).contains(&segments) {
                    return Err(self.invalid(
                        "plant.segments",
                        segments,
                        format!("must be between {MIN_SEGMENTS} and {MAX_SEGMENTS} (rigid segments per section)"),
                    ));
                }
                Ok(PlantKind::Compliant { segments })
            }
            other => Err(self.invalid("plant.kind", other, "must be \"ideal\" or \"compliant\"")),
        }
    }

    fn start(&self, raw: &RawScenario, robot: &Robot) -> Result<Vec<f64>, FileError> {
        let n = robot.section_count();
        let mut q = vec![0.0; robot.actuator_count()];
        match (&raw.start.shapes, &raw.start.actuators) {
            (Some(shapes), None) => {
                if shapes.len() != n {
                    return Err(self.invalid("start.shapes", shapes.len(), format!("the robot has {n} sections")));
                }
                let shapes: Vec<Shape> = shapes.iter().map(|s| Shape::from_polar(s[0], s[1], s[2])).collect();
                robot
                    .drive
                    .actuators(&shapes, &mut q)
                    .map_err(|e| self.invalid("start.shapes", &raw.start.shapes, e.to_string()))?;
            }
            (None, Some(a)) => {
                if a.len() != q.len() {
                    return Err(self.invalid(
                        "start.actuators",
                        a.len(),
                        format!("the robot has {} actuators", q.len()),
                    ));
                }
                let mut shapes = vec![Shape::default(); n];
                robot.drive.shapes(a, &mut shapes).map_err(|e| self.invalid("start.actuators", a, e.to_string()))?;
                q.copy_from_slice(a);
            }
            _ => return Err(self.invalid("start", file::Missing, "give exactly one of shapes or actuators")),
        }
        Ok(q)
    }

    fn task(
        &self,
        raw: &RawScenario,
        robot: &Robot,
        obstacles: &[Obstacle],
        objects: &[GraspObject],
    ) -> Result<Task, FileError> {
        let t = &raw.task;
        let n = robot.section_count();
        let kind = t.kind.as_str();
        let fields = [
            ("position", t.position.is_some()),
            ("rotation_deg", t.rotation_deg.is_some()),
            ("tunnel", t.tunnel.is_some()),
            ("depth", t.depth.is_some()),
            ("speed", t.speed.is_some()),
            ("standoff", t.standoff.is_some()),
            ("object", t.object.is_some()),
            ("sections", t.sections.is_some()),
            ("place", t.place.is_some()),
            ("squeeze", t.squeeze.is_some()),
            ("lift", t.lift.is_some()),
            ("hold", t.hold.is_some()),
            ("ring_weight", t.ring_weight.is_some()),
            ("sag", t.sag.is_some()),
            ("motion_amplitude", t.motion_amplitude.is_some()),
            ("motion_period", t.motion_period.is_some()),
            ("motion_from", t.motion_from.is_some()),
            ("max_contact_force", t.max_contact_force.is_some()),
            ("contact_stiffness", t.contact_stiffness.is_some()),
        ];
        let own: &[&str] = match kind {
            "reach" => &["position", "rotation_deg", "motion_amplitude", "motion_period", "motion_from"],
            "explore" => &["tunnel", "depth", "speed", "standoff"],
            "grasp" => &[
                "object",
                "sections",
                "place",
                "squeeze",
                "lift",
                "hold",
                "ring_weight",
                "sag",
                "max_contact_force",
                "contact_stiffness",
            ],
            other => return Err(self.invalid("task.kind", other, "must be reach, explore or grasp")),
        };
        let others: Vec<_> = fields.into_iter().filter(|(f, _)| !own.contains(f)).collect();
        self.absent("task", &others, &format!("{kind} task"))?;
        let why = format!("for a {kind} task");
        Ok(match kind {
            "reach" => Task::Reach {
                position: vec3(self.required(
                    "task.position",
                    self.finite3("task.position", t.position, 1e3)?,
                    &why,
                )?),
                rotation: self.finite3("task.rotation_deg", t.rotation_deg, 1e4)?.map(rotation_deg),
                motion: self.motion(t)?,
            },
            "explore" => {
                let name = self.required("task.tunnel", t.tunnel.clone(), &why)?;
                let index = obstacles
                    .iter()
                    .position(|o| o.name == name && matches!(o.shape, ObstacleShape::Tunnel(_)))
                    .ok_or_else(|| self.invalid("task.tunnel", &name, "names no tunnel among the obstacles"))?;
                let depth = self.positive("task.depth", self.required("task.depth", t.depth, &why)?, 10.0)?;
                let speed = self.positive("task.speed", t.speed.unwrap_or(0.02), 1.0)?;
                let standoff = self.positive("task.standoff", t.standoff.unwrap_or(0.03), 1.0)?;
                Task::Explore { tunnel: index, depth, speed, standoff }
            }
            _ => {
                let name = self.required("task.object", t.object.clone(), &why)?;
                let index = objects
                    .iter()
                    .position(|o| o.body.name == name)
                    .ok_or_else(|| self.invalid("task.object", &name, "names no object"))?;
                if let Some(sections) = t.sections
                    && (sections == 0 || sections >= n)
                {
                    return Err(self.invalid(
                        "task.sections",
                        sections,
                        format!("between 1 and {} sections can wrap (one must stay to lift)", n.saturating_sub(1)),
                    ));
                }
                let place = self.place(t.place.as_ref())?;
                let squeeze = t.squeeze.unwrap_or(0.03);
                if !(squeeze.is_finite() && (0.0..=0.3).contains(&squeeze)) {
                    return Err(self.invalid("task.squeeze", squeeze, "must be between 0 and 0.3"));
                }
                let lift = self.positive("task.lift", t.lift.unwrap_or(0.03), 1.0)?;
                let hold = self.positive("task.hold", t.hold.unwrap_or(2.0), 600.0)?;
                let ring_weight = match t.ring_weight {
                    Some(w) if !(w.is_finite() && (0.0..=10.0).contains(&w)) => {
                        return Err(self.invalid("task.ring_weight", w, "must be between 0 and 10"));
                    }
                    w => w,
                };
                Task::Grasp { object: index, sections: t.sections, place, squeeze, lift, hold, ring_weight, sag: t.sag }
            }
        })
    }

    fn criteria(&self, raw: &RawScenario, task: &Task, obstacles: &[Obstacle]) -> Result<Criteria, FileError> {
        let c = raw.criteria.as_ref();
        let get = |name: &str, v: Option<f64>, default: f64| -> Result<f64, FileError> {
            self.positive(&format!("criteria.{name}"), v.unwrap_or(default), 1e3)
        };
        let (lift, hold) = match task {
            Task::Grasp { lift, hold, .. } => (0.8 * lift, 0.75 * hold),
            _ => (1.0, 1.0),
        };
        Ok(Criteria {
            max_penetration: get("max_penetration", c.and_then(|c| c.max_penetration), 0.001)?,
            position_tolerance: get("position_tolerance", c.and_then(|c| c.position_tolerance), 0.005)?,
            tracking_tolerance: get(
                "tracking_tolerance",
                c.and_then(|c| c.tracking_tolerance.or(c.position_tolerance)),
                0.005,
            )?,
            orientation_tolerance: get("orientation_tolerance_deg", c.and_then(|c| c.orientation_tolerance_deg), 3.0)?
                .to_radians(),
            min_clearance: get("min_clearance", c.and_then(|c| c.min_clearance), 0.002)?,
            depth_tolerance: get("depth_tolerance", c.and_then(|c| c.depth_tolerance), 0.005)?,
            lift: get("lift", c.and_then(|c| c.lift), lift)?,
            hold: get("hold", c.and_then(|c| c.hold), hold)?,
            max_contact_force: match c.and_then(|c| c.max_contact_force) {
                Some(f) => Some(self.fields().positive("criteria.max_contact_force", f, MAX_CONTACT_FORCE, "N")?),
                None => None,
            },
            pushable: self.pushable(c, obstacles)?,
            min_true_clearance: match c.and_then(|c| c.min_true_clearance) {
                // 0 is a criterion too: no true contact with what must be kept clear of.
                Some(v) if !(v.is_finite() && (0.0..=1.0).contains(&v)) => {
                    return Err(self.invalid("criteria.min_true_clearance", v, "must be between 0 and 1 m"));
                }
                v => v,
            },
            contact_force_tolerance: match c.and_then(|c| c.contact_force_tolerance) {
                Some(v) if !(v.is_finite() && (0.0..=10.0).contains(&v)) => {
                    return Err(self.invalid(
                        "criteria.contact_force_tolerance",
                        v,
                        "must be between 0 and 10 (a fraction of the bound)",
                    ));
                }
                v => v.unwrap_or(CONTACT_FORCE_TOLERANCE),
            },
            place_tolerance: get("place_tolerance", c.and_then(|c| c.place_tolerance), 0.01)?,
            max_push: get("max_push", c.and_then(|c| c.max_push), 0.01)?,
        })
    }

    /// A contact bound at `prefix` (`max_contact_force`, N, and `contact_stiffness`, N/m, which needs it), if given.
    fn contact_bound(
        &self,
        prefix: &str,
        force: Option<f64>,
        stiffness: Option<f64>,
    ) -> Result<Option<ContactBound>, FileError> {
        let field = |name: &str| format!("{prefix}.{name}");
        let Some(force) = force else {
            return match stiffness {
                Some(k) => Err(self.invalid(&field("contact_stiffness"), k, "applies with max_contact_force only")),
                None => Ok(None),
            };
        };
        let max_force = self.fields().positive(&field("max_contact_force"), force, MAX_CONTACT_FORCE, "N")?;
        let stiffness = match stiffness {
            Some(k) => Some(self.fields().positive(&field("contact_stiffness"), k, MAX_CONTACT_STIFFNESS, "N/m")?),
            None => None,
        };
        Ok(Some(ContactBound { max_force, stiffness }))
    }

    /// `criteria.pushable`: obstacle names, each naming one obstacle once, and only with `max_contact_force`.
    fn pushable(&self, c: Option<&raw::RawCriteria>, obstacles: &[Obstacle]) -> Result<Vec<usize>, FileError> {
        let Some(names) = c.and_then(|c| c.pushable.as_ref()) else { return Ok(Vec::new()) };
        if c.is_some_and(|c| c.max_contact_force.is_none()) {
            return Err(self.invalid(
                "criteria.pushable",
                names,
                "exempts obstacles from criteria.max_contact_force, which is not given",
            ));
        }
        let mut out = Vec::new();
        for (k, name) in names.iter().enumerate() {
            let field = format!("criteria.pushable[{k}]");
            let i = obstacles
                .iter()
                .position(|o| o.name == *name)
                .ok_or_else(|| self.invalid(&field, name, "names no obstacle"))?;
            if out.contains(&i) {
                return Err(self.invalid(&field, name, "is listed twice"));
            }
            out.push(i);
        }
        Ok(out)
    }

    fn controller(&self, raw: &RawScenario) -> Result<(ControllerConfig, f64), FileError> {
        let mut config = ControllerConfig {
            solver: SolverConfig { time_limit: f64::INFINITY, ..SolverConfig::default() },
            ..ControllerConfig::default()
        };
        let mut max_speed = 0.05;
        if let Some(c) = &raw.controller {
            if let Some(v) = c.safe_distance {
                config.collision.safe_distance = self.positive("controller.safe_distance", v, 1.0)?;
            }
            if let Some(v) = c.influence_distance {
                config.collision.influence_distance = self.positive("controller.influence_distance", v, 10.0)?;
            }
            if let Some(v) = c.capsules_per_section {
                config.collision.capsules_per_section = v;
            }
            if let Some(v) = c.max_speed {
                max_speed = self.positive("controller.max_speed", v, 10.0)?;
            }
            sensors::sensing(self, c.sensing.as_ref(), &mut config.sensing)?;
        }
        config.validate().map_err(|e| self.invalid("controller", file::Missing, e))?;
        Ok((config, max_speed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// reach-pillar's text with `criteria` appended to its `[criteria]` table, loaded as if from its own path.
    fn pillar(criteria: &str) -> (String, Result<Scenario, FileError>) {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/reach-pillar.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let text = text.replace("[criteria]\n", &format!("[criteria]\n{criteria}\n"));
        let text = text.replace("[[obstacles]]", "[[obstacles]]\nname = \"wall\"\nshape = \"sphere\"\nradius = 0.05\nposition = [1.0, 1.0, 1.0]\n\n[[obstacles]]");
        let s = Scenario::from_toml(&text, path);
        (text, s)
    }

    /// A reach target's motion is read with its defaults; a period without an amplitude, a non-positive period or
    /// a moving target with a rotation are refused naming the field.
    #[test]
    fn a_moving_target_is_read_and_checked() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/reach-pillar.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let with = |fields: &str| Scenario::from_toml(&text.replace("[task]\n", &format!("[task]\n{fields}\n")), path);
        let s = with("motion_amplitude = [0.0, 0.03, 0.0]\nmotion_period = 4.0").unwrap();
        let Task::Reach { motion: Some(m), .. } = s.task else { panic!("{:?}", s.task) };
        assert_eq!((m.amplitude.y, m.period, m.from), (0.03, 4.0, 0.0));
        assert_eq!(s.criteria.tracking_tolerance, s.criteria.position_tolerance);
        for (fields, field) in [
            ("motion_period = 4.0", "task.motion_period"),
            ("motion_amplitude = [0.0, 0.03, 0.0]\nmotion_period = 0.0", "task.motion_period"),
            ("motion_amplitude = [0.0, 0.03, 0.0]", "task.motion_period"),
            ("motion_amplitude = [0.0, 0.03, 0.0]\nmotion_period = 4.0\nmotion_from = -1.0", "task.motion_from"),
            (
                "motion_amplitude = [0.0, 0.03, 0.0]\nmotion_period = 4.0\nrotation_deg = [0.0, 0.0, 0.0]",
                "task.motion_amplitude",
            ),
        ] {
            let e = with(fields).unwrap_err().to_string();
            assert!(e.contains(field) && e.contains("reach-pillar.toml"), "{fields}: {e}");
        }
    }

    #[test]
    fn max_contact_force_and_pushable_are_read() {
        let (_, s) = pillar("max_contact_force = 20.0\npushable = [\"pillar\"]");
        let c = s.unwrap().criteria;
        assert_eq!((c.max_contact_force, c.pushable), (Some(20.0), vec![1]));
        let (_, s) = pillar("");
        let c = s.unwrap().criteria;
        assert_eq!((c.max_contact_force, c.pushable), (None, vec![]));
    }

    /// A bad limit or a name that is not an obstacle is refused naming the file, the line, the field and the value.
    #[test]
    fn bad_contact_criteria_name_file_line_field_value() {
        for (criteria, field, value) in [
            ("max_contact_force = -3.0", "criteria.max_contact_force", "-3.0"),
            ("max_contact_force = 0.0", "criteria.max_contact_force", "0.0"),
            ("max_contact_force = nan", "criteria.max_contact_force", "nan"),
            ("max_contact_force = inf", "criteria.max_contact_force", "inf"),
            ("max_contact_force = 1e9", "criteria.max_contact_force", "1000000000.0"),
            ("max_contact_force = 5.0\npushable = [\"pillar\", \"sofa\"]", "criteria.pushable[1]", "\"sofa\""),
            ("max_contact_force = 5.0\npushable = [\"wall\", \"wall\"]", "criteria.pushable[1]", "\"wall\""),
            ("pushable = [\"wall\"]", "criteria.pushable", "[\"wall\"]"),
        ] {
            let (text, s) = pillar(criteria);
            let e = s.unwrap_err().to_string();
            let key = field.trim_start_matches("criteria.").split('[').next().unwrap();
            let line = text.lines().position(|l| l.starts_with(key)).unwrap() + 1;
            let at = format!("reach-pillar.toml:{line}: ");
            assert!(e.contains(&at) && e.contains(&format!("{field} = {value}")), "{criteria}: {e}");
        }
    }

    /// A grasp's `[task] place` is the object's centre's target (world frame); `sections` may be left to the
    /// planner; a place that is not three finite numbers is refused naming
    /// the file's line, `task.place` and the value; `place_tolerance` and `max_push` default to 1 cm.
    #[test]
    fn a_grasp_place_target_is_read_and_checked_and_sections_may_be_left_out() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/grasp-cylinder.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let with =
            |fields: &str| Scenario::from_toml(&text.replacen("[task]\n", &format!("[task]\n{fields}\n"), 1), path);
        let s = with("place = [0.3, -0.2, 0.31]").unwrap();
        let Task::Grasp { sections, place, .. } = s.task else { panic!("{:?}", s.task) };
        assert_eq!((sections, place), (Some(2), Some(Vector3::new(0.3, -0.2, 0.31))));
        // Without a place the run ends holding; without sections the planner chooses.
        let s = Scenario::from_toml(&text.replacen("sections = 2 ", "# no sections ", 1), path).unwrap();
        let Task::Grasp { sections, place, .. } = s.task else { panic!("{:?}", s.task) };
        assert_eq!((sections, place), (None, None));
        // Defaults; the file's own max_push.
        assert_eq!((s.criteria.place_tolerance, s.criteria.max_push), (0.01, 0.01));
        let s = Scenario::from_toml(&text.replace("max_push = 0.01", "place_tolerance = 0.004"), path).unwrap();
        assert_eq!((s.criteria.place_tolerance, s.criteria.max_push), (0.004, 0.01));
        // Refused, at the line of the field.
        let line = text.lines().position(|l| l == "[task]").unwrap() + 2;
        for (place, value) in [
            ("[0.3, nan, 0.3]", "[0.3, nan, 0.3]"),
            ("[0.3, 0.2, inf]", "[0.3, 0.2, inf]"),
            ("[0.3, 0.2, 1e9]", "[0.3, 0.2, 1000000000.0]"),
        ] {
            let e = with(&format!("place = {place}")).unwrap_err().to_string();
            let at = format!("grasp-cylinder.toml:{line}: ");
            assert!(e.contains(&at) && e.contains(&format!("task.place = {value}")), "{place}: {e}");
        }
        for place in ["[0.3, 0.2]", "\"table\"", "[0.3, \"x\", 0.2]", "[0.3, 0.2, 0.3, 0.4]"] {
            let e = with(&format!("place = {place}")).unwrap_err().to_string();
            let at = format!("grasp-cylinder.toml:{line}: task.place = {place}: must be [x, y, z]");
            assert!(e.contains(&at), "{place}: {e}");
        }
        // Not a reach's.
        let reach = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/reach-pillar.toml");
        let reach_text =
            std::fs::read_to_string(reach).unwrap().replacen("[task]\n", "[task]\nplace = [0.0, 0.0, 0.0]\n", 1);
        let e = Scenario::from_toml(&reach_text, reach).unwrap_err().to_string();
        assert!(e.contains("task.place") && e.contains("does not apply"), "{e}");
        // Integers are coordinates too.
        let s = with("place = [0, 1, 0]").unwrap();
        assert!(matches!(s.task, Task::Grasp { place: Some(p), .. } if p == Vector3::y()));
        for (criterion, field) in
            [("max_push = -0.01", "criteria.max_push"), ("place_tolerance = 0.0", "criteria.place_tolerance")]
        {
            let e = Scenario::from_toml(&text.replace("max_push = 0.01", criterion), path).unwrap_err().to_string();
            assert!(e.contains(field), "{criterion}: {e}");
        }
    }
}
