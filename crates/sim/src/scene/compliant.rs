//! The compliant arm: a pseudo-rigid-body model of the continuum arm in rapier, each section a chain of rigid
//! segments in reduced-coordinate multibodies, moved by springs and actuator forces rather than placed.
//!
//! **Topology.** The arm's segments (N per section) meet at *nodes*: node 0 at the base, one between every two
//! segments (one at each junction between sections, so that a junction is a single joint), and one at the tip,
//! whose child is a small tip *plate* that carries the tip frame. A node is two multibody joints through a small
//! *gimbal* link, because rapier 0.36 has no multibody joint with exactly two free angular DOFs (`todo!()`): joint A
//! (parent → gimbal) frees the parent segment's extension (LinZ; none at node 0) and a rotation about the parent's
//! x; joint B (gimbal → child) a rotation about the gimbal's y. Torsion is locked by construction (two such nodes
//! in series with nothing between them would not lock it: X Y X Y rotations compose a twist, a soft mode found
//! the hard way). A segment's frame sits at its proximal node with z along the segment; its length is its rest
//! length l_rest = rest_length / N plus the LinZ coordinate of its distal node, and its capsule follows that
//! length.
//!
//! **Targets.** For a commanded constant-curvature chain, every segment is the *chord* between consecutive points
//! at fractions k/N of its section, and the tip plate's z is the tip's tangent: the joint coordinates are
//! solved node by node from the base (β = asin d_x, α = atan2(−d_y, d_z) of the next direction d in the current
//! frame; the extension is the chord length minus l_rest), so the segment axes pass exactly through the chord
//! points whatever twist the universal joints give the frames (a twist only spins a capsule about its axis).
//!
//! **Passive elasticity.** A node inside a section carries one segment of beam, k_b = EI / l_rest on each bend
//! DOF; the base and tip nodes half a segment, 2 EI / l_rest (so the chord angles θ/2, θ, …, θ, θ/2 of a uniform
//! bend κ all hold the same moment EI κ); a junction half a segment of each section in series,
//! 1 / (l_a / 2EI_a + l_b / 2EI_b); the axial spring is k_a = EA / l_rest toward the unstressed extension 0.
//! Kelvin–Voigt dampers `damping · k` are rapier's per-DOF joint damping; both are integrated implicitly by
//! rapier's multibody.
//!
//! **Actuators.** The hold wrench of section i is what cancels the passive springs at the commanded shape: axial
//! force F = EA (s_c / s_rest − 1), moment M = EI (−κy, κx, 0) (section base frame; the same along the section).
//! With actuator j at r u_j, u_j = (cos ψ_j, sin ψ_j, 0) (ψ_j the drive's line angles), pushing the distal plate by
//! F_j along z, F = Σ F_j and M = r Σ F_j (sin ψ_j, −cos ψ_j, 0); three actuators determine
//! F_j = F/3 + (2 / 3r) (M_x sin ψ_j − M_y cos ψ_j). Each F_j is clamped into what the actuator can do (McKibben:
//! 0 ≤ F_j ≤ p_max A; cable: −T_max ≤ F_j ≤ 0, a cable only pulls) and the capped wrench (F', M') recomputed. The
//! per-joint actuator force is the hold force plus the capped wrench's change projected on the joint's axes (exact
//! zero change when nothing is capped; a junction takes the mean of its two sections' changes). Passive spring
//! −k (q − q_rest) and actuator force τ_a are two elements but one implicit rapier spring: −k (q − q_rest) + τ_a = −k (q − (q_rest + τ_a / k)), the same force at every q, so
//! the spring's rest moves by τ_a / k (an explicit constant force would work too, the implicit one is as stable
//! as the spring alone). With gravity off and nothing touching the equilibrium is exactly the commanded chain
//! whenever nothing is capped; a bend beyond the actuators' moment holds only as far as the cap allows, and
//! holding a bend costs moment (less is left to squeeze with). Pneumatic sections are pressure-regulated (a force,
//! not a position): under load they yield by the body's stiffness alone. Tendon sections also hold by their
//! position-held cables: a force-based rapier motor on each bend DOF toward the commanded angle, stiffness
//! (3/4) EA_c r² / l_rest (three cables of EA_c over the segment length at radius r, about half of them stretched
//! by a given bend; compliances added like the body's at the half and junction nodes), its torque capped by the
//! moment left after the hold (T_max r − |M'|, the smaller of a junction's two sections). Cables' resistance to axial load is left out (one-sided, and rapier's motor caps are
//! symmetric).
//!
//! **Mass.** Each segment is `mass_per_length · l_rest` as a solid cylinder of the body radius about its current
//! midpoint (updated as it extends), of which the gimbal at its distal node carries 1 % (a zero mass would leave
//! the LinZ DOF of the arm's last node without inertia), and a plate after it (at the tip, or where one multibody
//! ends and the next begins) another 1 %. The total is exact; the tip of the shipped OctArm under gravity is
//! sensitive to it (a plate of 10 % of a segment at each junction moved it by 3.8 mm).
//!
//! **Contacts.** One capsule per segment of the body radius from node to node: consecutive capsules share the end
//! ball at their node, so the body is closed at every extension and bend (no gap a rod could pass). Arm colliders
//! are in their own collision group and never collide with each other (no self-contact; adjacent ones would
//! overlap anyway); obstacles fixed or kinematic and objects push the dynamic segments through rapier's contacts
//! (finite, soft). Forces are the solver's impulses over the step's dt.
//!
//! **Multibodies.** rapier's multibody mass matrix is dense (its cost grows with links × DOFs²), so by default
//! ([`CompliantConfig::multibodies`]) each section is its own multibody: the first is rooted at a fixed base
//! body, each next one at its first segment (a free root) held on the previous section's end plate by a fixed
//! impulse joint. One multibody for the whole arm is the alternative; both are measured in
//! `results/compliant-arm.md`.
//!
//! **Tip frame.** The true body's tip frame is the parallel transport of the base frame along the segments'
//! axes to the tip plate's z (torsion-free like the constant-curvature chain's, whatever the universal joints'
//! twist).

use nalgebra::{Isometry3, Rotation3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use wholearm_core::kinematics::{BackbonePoint, Body, ChainState};
use wholearm_core::robot::{ArmState, Drive, Holding, Robot, Strength};
use wholearm_core::world::convert::{pose_from_glam, pose_to_glam};
use wholearm_core::world::{GraspObject, Obstacle};

use super::{ARM_FRICTION, Scene, SceneError};

/// How finely the compliant arm is cut, and how it is stepped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompliantConfig {
    /// Rigid segments per section.
    pub segments: usize,
    /// Physics steps per scene step (each of dt / substeps).
    pub substeps: usize,
    /// How the arm is cut into rapier multibodies (joined by fixed impulse joints): rapier's multibody mass
    /// matrix is dense, its cost grows with links × DOFs² of each multibody.
    pub multibodies: Multibodies,
    /// rapier's solver iterations (its substeps) per physics step; `None`: [`default_solver_iterations`]. rapier
    /// rebuilds every multibody's mass matrix at each one, so a step's cost is nearly proportional to this.
    pub solver_iterations: Option<usize>,
}

/// How the compliant arm is cut into multibodies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Multibodies {
    /// One multibody for the whole arm, rooted at the base.
    WholeArm,
    /// One per section.
    PerSection,
    /// A new one every this many segments within a section, and at every section.
    Segments(usize),
}

impl Multibodies {
    /// Whether a new multibody starts with segment `index` (`within`: its index in its section; `new_section`:
    /// the first of a section).
    fn splits(self, within: usize, new_section: bool) -> bool {
        match self {
            Multibodies::WholeArm => false,
            Multibodies::PerSection => new_section,
            Multibodies::Segments(k) => new_section || (k > 0 && within > 0 && within.is_multiple_of(k)),
        }
    }
}

pub use crate::scenario::DEFAULT_SEGMENTS;

/// rapier solver iterations per step of a compliant `robot` by default: 2 for an arm of pneumatic sections, whose
/// springs rapier integrates implicitly (the settled tip of a bent OctArm moves 0.13 mm between 4 and 2
/// iterations, for half the cost of a step), rapier's own 4 where tendon sections hold by cable motors, which its
/// iterations solve (2 leave them softer: the Air-OCTOR's sagging tip moves 1.7 mm of 23). results/compliant-arm.md.
pub fn default_solver_iterations(robot: &Robot) -> usize {
    match robot.drive {
        Drive::Tendon(_) => 4,
        Drive::Pneumatic(_) => 2,
    }
}

impl Default for CompliantConfig {
    /// 6 segments per section, one physics step per scene step, one multibody per section: a cantilever's sag
    /// under its own weight is within 3.0 % of the beam formula at 6 (1.7 % at 8, 0.7 % at 12, converging as
    /// 1/N²); with rapier's 4 solver iterations the step of the three-section OctArm cost 0.64 ms against 1.15 ms
    /// at 8 and 4–6× that for one multibody, whose settled tip it matches within 0.3 mm; solver iterations by
    /// [`default_solver_iterations`] (0.33 ms for the OctArm at 2; `results/compliant-arm.md`).
    fn default() -> Self {
        CompliantConfig {
            segments: DEFAULT_SEGMENTS,
            substeps: 1,
            multibodies: Multibodies::PerSection,
            solver_iterations: None,
        }
    }
}

/// Drag rate of the arm's links while [`Scene::settle`] runs, 1/s.
pub const SETTLE_DRAG: f64 = 8.0;

/// Share of a segment's mass on each gimbal and plate link.
const SMALL_MASS: f64 = 0.01;

/// What one section is made of, as the model uses it.
#[derive(Clone, Debug)]
pub(super) struct SectionModel {
    segments: usize,
    radius: f64,
    damping: f64,
    mass_per_length: f64,
    /// Tendon sections: per-joint bending stiffness of the position-held cables (interior node) and the largest
    /// moment of one cable, N·m.
    cable: Option<(f64, f64)>,
    /// The body's rest length and stiffnesses, and how the actuators hold a shape (the robot's).
    holding: Holding,
}

/// The wrench a section's actuators apply: what holds the commanded shape, capped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Hold {
    /// Uncapped axial force and moment (section base frame).
    pub force: f64,
    /// Uncapped moment, N·m.
    pub moment: Vector3<f64>,
    /// Capped axial force, N.
    pub capped_force: f64,
    /// Capped moment, N·m.
    pub capped_moment: Vector3<f64>,
    /// Whether any actuator hit its limit.
    pub capped: bool,
}

impl SectionModel {
    fn l_rest(&self) -> f64 {
        self.holding.rest_length / self.segments as f64
    }

    /// The hold wrench of shape (s, κx, κy), capped actuator by actuator.
    pub(super) fn hold(&self, s: f64, kx: f64, ky: f64) -> Hold {
        let (force, moment) = self.holding.wrench(s, kx, ky);
        let h = &self.holding;
        let r = h.radius;
        let (mut f2, mut m2) = (0.0, Vector3::zeros());
        let mut capped = false;
        for (fj, &(c, sn)) in h.forces(force, &moment).into_iter().zip(&h.lines) {
            let clamped = fj.clamp(h.force_range.0, h.force_range.1);
            capped |= (clamped - fj).abs() > 1e-9 * (1.0 + fj.abs());
            f2 += clamped;
            m2 += r * clamped * Vector3::new(sn, -c, 0.0);
        }
        Hold { force, moment, capped_force: f2, capped_moment: m2, capped }
    }
}

/// One node: its two joints (handles of the gimbal and of the child body) and its stiffnesses.
#[derive(Clone, Debug)]
struct Node {
    /// The section of its proximal segment and of its distal one (different at a junction between sections).
    sections: [usize; 2],
    gimbal: RigidBodyHandle,
    child: RigidBodyHandle,
    /// Whether joint A frees the parent segment's extension (not at node 0).
    extends: bool,
    /// Whether this is its section's end node.
    last: bool,
    /// Bending stiffness on each bend DOF, N·m/rad.
    k_bend: f64,
    /// Axial stiffness, N/m (0 without extension).
    k_axial: f64,
    /// Cable motor stiffness on each bend DOF (tendon), N·m/rad.
    k_cable: f64,
}

/// One rigid segment and its capsule.
#[derive(Clone, Debug)]
struct Segment {
    body: RigidBodyHandle,
    collider: ColliderHandle,
    l_rest: f64,
    radius: f64,
    mass: f64,
    half_length: f64,
}

/// Joint coordinates of one node: rotation about the parent's x, about the gimbal's y, extension of the parent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Coords {
    alpha: f64,
    beta: f64,
    extension: f64,
}

/// The compliant arm inside a [`Scene`].
pub(super) struct Arm {
    sections: Vec<SectionModel>,
    nodes: Vec<Node>,
    segments: Vec<Segment>,
    /// The tip plate first, then the plates that end every multibody but the last.
    plates: Vec<RigidBodyHandle>,
    substeps: usize,
    targets: Vec<Coords>,
    /// Per segment: its chord direction (base frame) and extension at the last targets.
    chords: Vec<(Vector3<f64>, f64)>,
    /// Node frames (base frame) at the targets, before each node's rotation: the parent's.
    parent_frames: Vec<Rotation3<f64>>,
    gimbal_frames: Vec<Rotation3<f64>>,
}

/// The robot's sections as the model needs them.
pub(super) fn section_models(robot: &Robot, segments: usize) -> Result<Vec<SectionModel>, SceneError> {
    let fail = |reason: String| SceneError { name: robot.name.clone(), reason };
    let mech = robot.mechanics().map_err(|i| fail(format!("section {i} has no [sections.mechanics]")))?;
    if segments == 0 {
        return Err(fail("a compliant arm needs at least one segment per section".into()));
    }
    let mut out = Vec::new();
    for (i, (spec, m)) in robot.sections.iter().zip(&mech).enumerate() {
        let l_rest = m.rest_length / segments as f64;
        let mismatch = || fail(format!("section {i}: the mechanics' actuator strength does not match the drive"));
        let holding = robot.holding(i).ok_or_else(mismatch)?;
        let cable = match m.strength {
            Strength::Tendon { max_tension, cable_stiffness } => {
                let r = holding.radius;
                Some((0.75 * cable_stiffness * r * r / l_rest, max_tension * r))
            }
            Strength::Pneumatic { .. } => None,
        };
        if !(m.rest_length > 0.0 && m.bending_stiffness > 0.0 && m.axial_stiffness > 0.0 && holding.radius > 0.0) {
            return Err(fail(format!("section {i}: rest length, stiffnesses and actuator radius must be positive")));
        }
        out.push(SectionModel {
            segments,
            radius: spec.body_radius,
            damping: m.damping.max(0.0),
            mass_per_length: m.mass_per_length.max(0.0),
            cable,
            holding,
        });
    }
    Ok(out)
}

/// Rotation taking z to `d` through x then y: `Rx(α) Ry(β) z = d` (d a unit vector).
fn gimbal_angles(d: &Vector3<f64>) -> (f64, f64) {
    let beta = d.x.clamp(-1.0, 1.0).asin();
    let alpha = (-d.y).atan2(d.z);
    (alpha, beta)
}

fn rx(a: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), a)
}

fn ry(b: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::y_axis(), b)
}

/// Mass properties of a solid cylinder of `mass`, `radius` and `length` along z from the origin.
fn cylinder(mass: f64, radius: f64, length: f64) -> MassProperties {
    let across = mass * (3.0 * radius * radius + length * length) / 12.0;
    MassProperties::new(
        Vector::new(0.0, 0.0, 0.5 * length),
        mass,
        Vector::new(across, across, 0.5 * mass * radius * radius),
    )
}

fn small(mass: f64, radius: f64) -> MassProperties {
    let m = SMALL_MASS * mass;
    let i = 0.4 * m * radius * radius;
    MassProperties::new(Vector::ZERO, m, Vector::new(i, i, i))
}

impl Arm {
    /// Solves the node coordinates that put the segments on the chords of `chain` (base frame).
    fn solve_targets(&mut self, chain: &ChainState) {
        // Chord directions and lengths of every segment, then the tip's tangent.
        self.chords.clear();
        for (i, sec) in self.sections.iter().enumerate() {
            let segs = sec.segments;
            for k in 0..segs {
                let a = chain.point(BackbonePoint { section: i, fraction: k as f64 / segs as f64 });
                let b = chain.point(BackbonePoint { section: i, fraction: (k + 1) as f64 / segs as f64 });
                let chord = b.translation.vector - a.translation.vector;
                let len = chord.norm();
                let d = if len > 0.0 { chord / len } else { a.rotation * Vector3::z() };
                self.chords.push((d, len - sec.l_rest()));
            }
        }
        let tip = chain.tip().rotation * Vector3::z();
        let mut r = Rotation3::identity();
        for n in 0..self.nodes.len() {
            let d = self.chords.get(n).map(|c| c.0).unwrap_or(tip);
            let extension = if n == 0 { 0.0 } else { self.chords[n - 1].1 };
            let (alpha, beta) = gimbal_angles(&(r.inverse() * d));
            self.parent_frames[n] = r;
            self.gimbal_frames[n] = r * rx(alpha);
            r = r * rx(alpha) * ry(beta);
            self.targets[n] = Coords { alpha, beta, extension };
        }
    }

    /// Sets every node's spring rests (passive + actuators) and cable motors for the chain `chain`. A chain of
    /// another number of sections or with a non-finite shape is not a command: the arm keeps the last one.
    fn command(&mut self, world: &mut PhysicsWorld, chain: &ChainState) {
        if chain.sections() != self.sections.len() || !chain.shapes().iter().all(|s| s.is_finite()) {
            return;
        }
        self.solve_targets(chain);
        let holds: Vec<Hold> =
            chain.shapes().iter().zip(&self.sections).map(|(sh, sec)| sec.hold(sh.s, sh.kx, sh.ky)).collect();
        for (n, node) in self.nodes.iter().enumerate() {
            let [first, second] = node.sections;
            let hold = &holds[first];
            let sec = &self.sections[first];
            let t = self.targets[n];
            // A junction's moment is both sections' backbone moment: it takes the mean of their caps' changes.
            let change = |i: usize| chain.frame(i).rotation * (holds[i].capped_moment - holds[i].moment);
            let dm = 0.5 * (change(first) + change(second));
            let x_axis = self.parent_frames[n] * Vector3::x();
            let y_axis = self.gimbal_frames[n] * Vector3::y();
            let tau_alpha = node.k_bend * t.alpha + dm.dot(&x_axis);
            let tau_beta = node.k_bend * t.beta + dm.dot(&y_axis);
            let tau_axial = node.k_axial * t.extension + (hold.capped_force - hold.force);
            let headroom = |i: usize| {
                self.sections[i].cable.map(|(_, m)| (m - holds[i].capped_moment.norm()).max(0.0)).unwrap_or(0.0)
            };
            let headroom = headroom(first).min(headroom(second));
            if let Some((mb, id)) = world.multibody_joints.get_mut(MultibodyJointHandle(node.gimbal.0))
                && let Some(link) = mb.link_mut(id)
            {
                link.joint.set_spring(3, node.k_bend, tau_alpha / node.k_bend);
                if node.extends {
                    link.joint.set_spring(2, node.k_axial, tau_axial / node.k_axial);
                }
                if node.k_cable > 0.0 {
                    set_cable_motor(
                        &mut link.joint.data,
                        JointAxis::AngX,
                        t.alpha,
                        node.k_cable,
                        sec.damping,
                        headroom,
                    );
                }
            }
            if let Some((mb, id)) = world.multibody_joints.get_mut(MultibodyJointHandle(node.child.0))
                && let Some(link) = mb.link_mut(id)
            {
                link.joint.set_spring(4, node.k_bend, tau_beta / node.k_bend);
                if node.k_cable > 0.0 {
                    set_cable_motor(&mut link.joint.data, JointAxis::AngY, t.beta, node.k_cable, sec.damping, headroom);
                }
            }
        }
    }

    /// The current extension of every segment (the LinZ coordinate of its distal node).
    fn segment_lengths(&self, world: &PhysicsWorld, out: &mut Vec<f64>) {
        out.clear();
        for node in &self.nodes {
            if !node.extends {
                continue;
            }
            let e = world
                .multibody_joints
                .get(MultibodyJointHandle(node.gimbal.0))
                .and_then(|(mb, id)| mb.link(id))
                .map(|l| l.joint.coords()[2])
                .unwrap_or(0.0);
            out.push(e);
        }
    }

    /// Resizes each segment's capsule and mass to its current length.
    fn fit_segments(&mut self, world: &mut PhysicsWorld) {
        let mut ext = Vec::with_capacity(self.segments.len());
        self.segment_lengths(world, &mut ext);
        for (seg, e) in self.segments.iter_mut().zip(ext) {
            let half = 0.5 * (seg.l_rest + e).max(1e-6);
            if (half - seg.half_length).abs() > 1e-7 {
                seg.half_length = half;
                if let Some(c) = world.colliders.get_mut(seg.collider) {
                    c.set_shape(SharedShape::capsule_z(half, seg.radius));
                    c.set_position_wrt_parent(Pose::from_translation(Vector::new(0.0, 0.0, half)));
                }
                if let Some(b) = world.bodies.get_mut(seg.body) {
                    b.set_additional_mass_properties(cylinder(seg.mass, seg.radius, 2.0 * half), true);
                }
            }
        }
    }

    /// The true shape (base frame): nodes as the polyline, the tip frame parallel-transported along it.
    fn read_body(&self, world: &PhysicsWorld, base: &Isometry3<f64>, body: &mut Body) {
        let inverse = base.inverse();
        let local = |h: RigidBodyHandle| {
            world.bodies.get(h).map(|b| inverse * pose_from_glam(b.position())).unwrap_or_else(Isometry3::identity)
        };
        body.points.clear();
        body.section_ends.clear();
        body.points.push(Vector3::zeros());
        for node in &self.nodes {
            if node.extends {
                body.points.push(local(node.gimbal).translation.vector);
                if node.last {
                    body.section_ends.push(body.points.len() - 1);
                }
            }
        }
        let mut frame = UnitQuaternion::identity();
        let mut previous = Vector3::z();
        let directions = self
            .segments
            .iter()
            .map(|s| local(s.body).rotation * Vector3::z())
            .chain(self.plates.first().map(|&p| local(p).rotation * Vector3::z()));
        for d in directions {
            if let Some(turn) = UnitQuaternion::rotation_between(&previous, &d) {
                frame = turn * frame;
            }
            previous = d;
        }
        let tip = body.points.last().copied().unwrap_or_else(Vector3::zeros);
        body.tip = Isometry3::from_parts(tip.into(), frame);
    }

    /// Colliders of the arm's segments, base first.
    pub(super) fn colliders(&self) -> impl Iterator<Item = ColliderHandle> + '_ {
        self.segments.iter().map(|s| s.collider)
    }

    /// Largest generalized velocity of the arm's multibody.
    fn max_speed(&self, world: &PhysicsWorld) -> f64 {
        world.multibody_joints.multibodies().map(|mb| mb.generalized_velocity().amax()).fold(0.0, f64::max)
    }
}

fn set_cable_motor(data: &mut GenericJoint, axis: JointAxis, target: f64, k: f64, damping: f64, max: f64) {
    data.set_motor(axis, target, 0.0, k, damping * k);
    data.set_motor_model(axis, MotorModel::ForceBased);
    data.set_motor_max_force(axis, max);
}

impl Scene {
    /// The scene with a compliant arm at `start`'s shape (base frame), stepping every `dt`.
    #[allow(clippy::too_many_arguments)]
    pub fn compliant(
        obstacles: &[Obstacle],
        moving: &[usize],
        objects: &[GraspObject],
        base: Isometry3<f64>,
        robot: &Robot,
        start: &ArmState,
        dt: f64,
        config: &CompliantConfig,
    ) -> Result<Scene, SceneError> {
        let sections = section_models(robot, config.segments)?;
        if start.chain().sections() != sections.len() {
            return Err(SceneError {
                name: robot.name.clone(),
                reason: format!(
                    "the start state has {} sections, the robot {}",
                    start.chain().sections(),
                    sections.len()
                ),
            });
        }
        let substeps = config.substeps.max(1);
        let mut scene = Scene::bare(obstacles, moving, objects, base, dt / substeps as f64, config.segments)?;
        // Contact clustering merges a pair's manifolds into solver clusters whose impulses the manifolds then do
        // not carry: off, so that the contact forces read from the manifolds are the solver's (a tunnel's mesh).
        scene.world.integration_parameters.contact_clustering = false;
        scene.world.integration_parameters.num_solver_iterations =
            config.solver_iterations.unwrap_or_else(|| default_solver_iterations(robot)).max(1);
        scene.radii = robot.body_radii();
        let world = &mut scene.world;
        let root = world.bodies.insert(RigidBodyBuilder::fixed().pose(pose_to_glam(&base)));
        let mut nodes = Vec::new();
        let mut segments = Vec::new();
        let mut plates = Vec::new();
        let dynamic = |m: MassProperties| {
            RigidBodyBuilder::dynamic().pose(pose_to_glam(&base)).can_sleep(false).additional_mass_properties(m)
        };
        let mut roots = vec![root];
        let mut split_plates = Vec::new();
        let mut node_group = Vec::new();
        // Node n is the distal node of segment n − 1 (node 0: the base); its child is segment n, or the tip plate.
        let mut seg_section = Vec::new();
        let mut seg_within = Vec::new();
        for (i, sec) in sections.iter().enumerate() {
            let l = sec.l_rest();
            for k in 0..sec.segments {
                seg_within.push(k);
                // The gimbal at the segment's distal node carries SMALL_MASS of it.
                let mass = (1.0 - SMALL_MASS) * sec.mass_per_length * l;
                let body = world.bodies.insert(dynamic(cylinder(mass, sec.radius, l)));
                let collider = ColliderBuilder::capsule_z(0.5 * l, sec.radius)
                    .position(Pose::from_translation(Vector::new(0.0, 0.0, 0.5 * l)))
                    .density(0.0)
                    .friction(ARM_FRICTION)
                    .collision_groups(super::groups::arm());
                let collider = world.colliders.insert_with_parent(collider, body, &mut world.bodies);
                segments.push(Segment { body, collider, l_rest: l, radius: sec.radius, mass, half_length: 0.5 * l });
                seg_section.push(i);
            }
        }
        let fail = |what: String| SceneError { name: robot.name.clone(), reason: what };
        for n in 0..=segments.len() {
            let first = if n == 0 { 0 } else { seg_section[n - 1] };
            let second = seg_section.get(n).copied().unwrap_or(first);
            let (sa, sb) = (&sections[first], &sections[second]);
            let (la, lb) = (sa.l_rest(), sb.l_rest());
            // Compliance of the beam the node stands for: a segment inside a section, half a segment at the base and
            // tip, half of each at a junction.
            let last = n == segments.len() || second != first;
            let (compliance, cable_compliance) = if n == 0 || n == segments.len() {
                (0.5 * la / sa.holding.bending_stiffness, sa.cable.map(|(k, _)| 0.5 / k))
            } else if second != first {
                let cable = sa.cable.zip(sb.cable).map(|((ka, _), (kb, _))| 0.5 / ka + 0.5 / kb);
                (0.5 * la / sa.holding.bending_stiffness + 0.5 * lb / sb.holding.bending_stiffness, cable)
            } else {
                (la / sa.holding.bending_stiffness, sa.cable.map(|(k, _)| 1.0 / k))
            };
            let parent = if n == 0 { root } else { segments[n - 1].body };
            let parent_length = if n == 0 { 0.0 } else { la };
            let gimbal = world.bodies.insert(dynamic(small(sa.mass_per_length * la, sa.radius)));
            let split = n > 0 && n < segments.len() && config.multibodies.splits(seg_within[n], second != first);
            let child = if n == segments.len() || split {
                // A plate carries SMALL_MASS of the segment before it, which gives it up (the total stays exact).
                let plate = world.bodies.insert(dynamic(small(sa.mass_per_length * la, sa.radius)));
                let before = &mut segments[n - 1];
                before.mass -= SMALL_MASS * sa.mass_per_length * la;
                world.bodies[before.body].set_additional_mass_properties(
                    cylinder(before.mass, before.radius, 2.0 * before.half_length),
                    true,
                );
                if split {
                    split_plates.push(plate);
                } else {
                    plates.push(plate);
                }
                plate
            } else {
                segments[n].body
            };
            node_group.push(roots.len() - 1);
            if split {
                // The next multibody: its first segment is the free root, held on the plate by a fixed impulse
                // joint.
                let fixed = FixedJointBuilder::new().contacts_enabled(false).build();
                world.impulse_joints.insert(child, segments[n].body, fixed, true);
                roots.push(segments[n].body);
            }
            let extends = n > 0;
            let locked_a = if extends {
                JointAxesMask::LIN_X | JointAxesMask::LIN_Y | JointAxesMask::ANG_Y | JointAxesMask::ANG_Z
            } else {
                JointAxesMask::LIN_AXES | JointAxesMask::ANG_Y | JointAxesMask::ANG_Z
            };
            let a = GenericJointBuilder::new(locked_a)
                .local_frame1(Pose::from_translation(Vector::new(0.0, 0.0, parent_length)))
                .contacts_enabled(false)
                .build();
            let b = GenericJointBuilder::new(JointAxesMask::LIN_AXES | JointAxesMask::ANG_X | JointAxesMask::ANG_Z)
                .contacts_enabled(false)
                .build();
            world.multibody_joints.insert(parent, gimbal, a, true).ok_or_else(|| fail(format!("node {n}: joint A")))?;
            world.multibody_joints.insert(gimbal, child, b, true).ok_or_else(|| fail(format!("node {n}: joint B")))?;
            nodes.push(Node {
                sections: [first, second],
                gimbal,
                child,
                extends,
                last,
                k_bend: 1.0 / compliance,
                k_axial: if extends { sa.holding.axial_stiffness / la } else { 0.0 },
                k_cable: cable_compliance.map(|c| 1.0 / c).unwrap_or(0.0),
            });
        }
        let count = nodes.len();
        let mut arm = Arm {
            sections,
            nodes,
            segments,
            plates,
            substeps,
            targets: vec![Coords::default(); count],
            chords: Vec::new(),
            parent_frames: vec![Rotation3::identity(); count],
            gimbal_frames: vec![Rotation3::identity(); count],
        };
        // Damping per DOF (Kelvin–Voigt), and the start shape as the joints' coordinates.
        arm.solve_targets(start.chain());
        let mut per_dof = Vec::new();
        for (n, node) in arm.nodes.iter().enumerate() {
            let tau = arm.sections[node.sections[0]].damping;
            let t = arm.targets[n];
            let bend = tau * (node.k_bend + node.k_cable);
            let mut a = vec![(bend, t.alpha)];
            if node.extends {
                a.insert(0, (tau * node.k_axial, t.extension));
            }
            for (handle, values) in [(node.gimbal, a), (node.child, vec![(bend, t.beta)])] {
                let id = world.multibody_joints.rigid_body_link(handle).map(|l| l.id);
                per_dof.push((id, values));
            }
        }
        for (g, &group_root) in roots.iter().enumerate() {
            if g > 0 {
                let at = world.bodies.get(split_plates[g - 1]).map(|b| *b.position());
                if let (Some(at), Some(r)) = (at, world.bodies.get_mut(group_root)) {
                    r.set_position(at, true);
                }
            }
            let Some(first_node) = node_group.iter().position(|&x| x == g) else { continue };
            let handle = MultibodyJointHandle(arm.nodes[first_node].gimbal.0);
            let Some((mb, _)) = world.multibody_joints.get_mut(handle) else { continue };
            let mut disp = vec![0.0; mb.ndofs()];
            for (n, (id, values)) in per_dof.iter().enumerate() {
                if node_group[n / 2] != g {
                    continue;
                }
                if let Some(first) = id.and_then(|id| mb.link(id)).map(|l| l.assembly_id()) {
                    for (j, &(d, q)) in values.iter().enumerate() {
                        mb.damping_mut()[first + j] = d;
                        disp[first + j] = q;
                    }
                }
            }
            mb.apply_displacements(&disp);
            mb.forward_kinematics(&world.bodies, true);
            mb.update_rigid_bodies(&mut world.bodies, true);
        }
        arm.plates.extend(split_plates);
        arm.command(world, start.chain());
        arm.fit_segments(world);
        arm.read_body(world, &base, &mut scene.body);
        scene.forces.segments = vec![0.0; arm.segments.len()];
        scene.arm = Some(arm);
        Ok(scene)
    }

    /// Whether the arm is the compliant one (segments moved by springs and actuators, not placed).
    pub fn is_compliant(&self) -> bool {
        self.arm.is_some()
    }

    /// Lets the compliant arm settle under gravity toward `chain` (objects held where they are) for at most
    /// `seconds`; returns the time taken (0 for the kinematic arm, which is always where it is put).
    ///
    /// The body's own Kelvin–Voigt damping is proportional to stiffness, so its slowest bending mode is the least
    /// damped (ζ = ω τ / 2, a few % for a metre of soft arm): settling on it alone takes tens of seconds. While
    /// settling, every arm link also feels a drag −m c v with c = [`SETTLE_DRAG`], which damps the slow modes
    /// near critically and leaves the equilibrium (where v = 0) unchanged. It stops when the arm's largest joint
    /// speed has stayed below 10⁻⁵ (rad/s, m/s) for 25 steps.
    pub fn settle(&mut self, chain: &ChainState, seconds: f64) -> f64 {
        let Some(arm) = self.arm.as_ref() else { return 0.0 };
        let mut links: Vec<RigidBodyHandle> =
            arm.segments.iter().map(|s| s.body).chain(arm.nodes.iter().map(|n| n.gimbal)).collect();
        for p in &arm.plates {
            if !links.contains(p) {
                links.push(*p);
            }
        }
        let held: Vec<_> = self
            .objects
            .iter()
            .filter_map(|(b, _)| self.world.bodies.get(*b).map(|body| (*b, *body.position())))
            .collect();
        let dt = self.world.integration_parameters.dt * arm.substeps as f64;
        let mut drag = vec![Vector::ZERO; links.len()];
        let mut t = 0.0;
        let mut calm = 0;
        while t < seconds {
            for (h, old) in links.iter().zip(drag.iter_mut()) {
                if let Some(body) = self.world.bodies.get_mut(*h) {
                    let new = -SETTLE_DRAG * body.mass() * body.linvel();
                    body.add_force(new - *old, true);
                    *old = new;
                }
            }
            self.step(chain);
            for (b, pose) in &held {
                if let Some(body) = self.world.bodies.get_mut(*b) {
                    body.set_position(*pose, true);
                    body.set_linvel(Vector::ZERO, true);
                    body.set_angvel(Vector::ZERO, true);
                }
            }
            t += dt;
            let speed = self.arm.as_ref().map(|a| a.max_speed(&self.world)).unwrap_or(0.0);
            calm = if speed < 1e-5 { calm + 1 } else { 0 };
            if calm >= 25 {
                break;
            }
        }
        for (h, old) in links.iter().zip(&drag) {
            if let Some(body) = self.world.bodies.get_mut(*h) {
                body.add_force(-*old, true);
            }
        }
        t
    }

    /// One step of the compliant arm toward `chain`.
    pub(super) fn step_compliant(&mut self, chain: &ChainState) {
        let Some(arm) = self.arm.as_mut() else { return };
        arm.command(&mut self.world, chain);
        for _ in 0..arm.substeps {
            arm.fit_segments(&mut self.world);
            super::physics_step(&mut self.world, &self.cull, self.culling);
        }
        arm.read_body(&self.world, &self.base, &mut self.body);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use wholearm_core::kinematics::Shape;

    fn shipped(name: &str) -> Robot {
        Robot::from_file(format!("{}/../../scenarios/robots/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
    }

    fn no_gravity(scene: &mut Scene) {
        scene.world.gravity = Vector::ZERO;
    }

    /// Largest distance between the body's section ends and tip and the chain's.
    fn shape_error(scene: &Scene, chain: &ChainState) -> f64 {
        let body = scene.body();
        let mut worst = 0.0_f64;
        for s in 0..chain.sections() {
            let want = chain.point(BackbonePoint::section_end(s)).translation.vector;
            worst = worst.max((body.points[body.section_ends[s]] - want).norm());
        }
        worst.max((body.tip.translation.vector - chain.tip().translation.vector).norm())
    }

    /// With gravity off and nothing touching, the compliant arm started straight settles onto the commanded
    /// constant-curvature chain (section ends and tip within 0.1 mm, tip direction within 1 mrad), for bent and
    /// extended states in every direction of both shipped drives, as long as no actuator is at its limit.
    #[test]
    fn without_load_the_arm_takes_the_commanded_shape() {
        let config = CompliantConfig::default();
        let cases: Vec<(Robot, Vec<Vec<Shape>>)> = vec![
            (
                shipped("octarm"),
                (0..3)
                    .map(|k| {
                        let phi = k as f64 * 2.1 - 2.8;
                        vec![
                            Shape::from_polar(0.36, 1.5 + 0.6 * k as f64, phi),
                            Shape::from_polar(0.33, 2.5, -phi),
                            Shape::from_polar(0.30 + 0.02 * k as f64, 3.0, phi + 1.0),
                        ]
                    })
                    .collect(),
            ),
            (
                shipped("air-octor"),
                (0..3)
                    .map(|k| {
                        let phi = k as f64 * 2.1 - 2.8;
                        vec![
                            Shape::from_polar(0.40 - 0.02 * k as f64, 0.5 + 0.2 * k as f64, phi),
                            Shape::from_polar(0.36, 1.5, -phi),
                        ]
                    })
                    .collect(),
            ),
        ];
        for (robot, states) in cases {
            let models = section_models(&robot, config.segments).unwrap();
            for shapes in states {
                let mut state = ArmState::new(&robot).unwrap();
                state.set_shapes(&robot, &shapes).unwrap();
                for (sh, m) in state.chain().shapes().iter().zip(&models) {
                    assert!(!m.hold(sh.s, sh.kx, sh.ky).capped, "{}: {sh:?} is beyond the actuators", robot.name);
                }
                let straight: Vec<_> = robot.sections.iter().map(|s| Shape::straight(s.length.mid())).collect();
                let mut start = ArmState::new(&robot).unwrap();
                start.set_shapes(&robot, &straight).unwrap();
                let mut scene =
                    Scene::compliant(&[], &[], &[], Isometry3::identity(), &robot, &start, 0.004, &config).unwrap();
                no_gravity(&mut scene);
                let t = scene.settle(state.chain(), 8.0);
                let err = shape_error(&scene, state.chain());
                let dz = scene.body().tip.rotation * Vector3::z();
                let angle = dz.angle(&(state.chain().tip().rotation * Vector3::z()));
                assert!(err < 1e-4 && angle < 1e-3, "{}: {shapes:?}: {err} m, {angle} rad after {t} s", robot.name);
            }
        }
    }

    /// A one-section pneumatic robot with bending stiffness `ei`, N·m², 0.3 m long at rest.
    fn beam(ei: f64) -> Robot {
        let text = format!(
            "name = \"beam\"\nactuation = \"pneumatic\"\n[[sections]]\nlength = [0.30, 0.45]\nmax_curvature = 6.0\n\
             body_radius = 0.03\nactuator_radius = 0.02\npressure = [0.0, 5.5e5]\npressure_rate = 3.0e5\n\
             length_polynomial = [0.30, 4.363636e-07, -4.462810e-13, 2.704733e-19]\npolynomial_range = [0.0, 6.0e5]\n\
             [sections.mechanics]\nbending_stiffness = {ei}\naxial_stiffness = 4000\nmass_per_length = 1.5\n\
             damping = 0.05\neffective_area = 0.001\n"
        );
        Robot::from_toml(&text, "beam.toml").unwrap()
    }

    /// The beam held straight at its rest length, its base turned so that it points along world x.
    fn cantilever(robot: &Robot, segments: usize) -> (Scene, ArmState) {
        let mut state = ArmState::new(robot).unwrap();
        state.set_shapes(robot, &[Shape::straight(0.30)]).unwrap();
        let base = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
        );
        let config = CompliantConfig { segments, ..CompliantConfig::default() };
        (Scene::compliant(&[], &[], &[], base, robot, &state, 0.002, &config).unwrap(), state)
    }

    /// Tip sag (world −z) of the cantilever after settling.
    fn sag(segments: usize, ei: f64) -> f64 {
        let robot = beam(ei);
        let (mut scene, state) = cantilever(&robot, segments);
        scene.settle(state.chain(), 4.0);
        let tip = scene.body().tip_in(&scene.base);
        1.0 - tip.z
    }

    /// Cantilevered straight and horizontal under its own weight, the tip sags by w L⁴ / (8 EI) within 5 % with
    /// the default 6 segments (3.0 % measured; the table in `results/compliant-arm.md` converges as 1/N²), closer
    /// than with 4, and by half with twice the stiffness.
    #[test]
    fn a_cantilever_sags_by_the_beam_formula() {
        let ei = 1.5;
        let exact = 1.5 * 9.81 * 0.3_f64.powi(4) / (8.0 * ei);
        let coarse = sag(4, ei);
        let fine = sag(CompliantConfig::default().segments, ei);
        assert!((fine / exact - 1.0).abs() < 0.05, "sag {fine} m, beam {exact} m");
        assert!(
            (fine - exact).abs() < (coarse - exact).abs(),
            "default segments {fine} m no closer than 4 ({coarse} m)"
        );
        let stiffer = sag(CompliantConfig::default().segments, 2.0 * ei);
        assert!((stiffer / fine - 0.5).abs() < 0.02, "doubling EI: sag {stiffer} m against {fine} m");
    }

    /// The statics of the core (`Robot::sagged`, `Robot::sag_compensated`, `Robot::sag_fitted`) against the
    /// settled arm: the shipped four-section arm hanging from its base, its distal sections curled sideways (a bend
    /// gravity pulls back down). Measured (default segments, dt 4 ms, 8 s settle), at the section ends: the arm
    /// sags 15, 80, 218 and 342 mm from the commanded chain; the statics place the ends within 1, 2, 7 and 15 mm;
    /// the first-order compensated command settles within 1, 1, 12 and 14 mm of the wanted ends, the fitted one
    /// within 0, 1, 2 and 2 mm. Asserted at every end: prediction and first order within 10 % of the sag plus
    /// 5 mm, the fit within 2 % plus 3 mm.
    #[test]
    fn the_statics_predict_the_settled_sag() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm4.toml");
        let robot = Robot::from_file(path).unwrap();
        let base = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 1.45),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        let gravity = base.inverse().rotation * Vector3::new(0.0, 0.0, -9.81);
        let shapes = [
            Shape::straight(0.375),
            Shape { s: 0.335, kx: 1.0, ky: 0.0 },
            Shape { s: 0.30, kx: 4.0, ky: 0.0 },
            Shape { s: 0.26, kx: 4.0, ky: 0.0 },
        ];
        let settled = |command: &[Shape]| {
            let mut state = ArmState::new(&robot).unwrap();
            state.set_shapes(&robot, command).unwrap();
            let config = CompliantConfig::default();
            let mut scene = Scene::compliant(&[], &[], &[], base, &robot, &state, 0.004, &config).unwrap();
            scene.settle(state.chain(), 8.0);
            let body = scene.body();
            (0..4).map(|i| body.point(i, 1.0)).collect::<Vec<_>>()
        };
        let ends = |shapes: &[Shape]| {
            let chain = ChainState::new(shapes);
            (0..4).map(|i| chain.frame(i + 1).translation.vector).collect::<Vec<_>>()
        };
        let truth = settled(&shapes);
        let mut predicted = Vec::new();
        robot.sagged(&shapes, &gravity, None, &mut predicted).unwrap();
        let (commanded, predicted) = (ends(&shapes), ends(&predicted));
        for i in 0..4 {
            let sag = (truth[i] - commanded[i]).norm();
            let error = (truth[i] - predicted[i]).norm();
            assert!(error < 0.1 * sag + 0.005, "section {i}: sag {sag:.3} m, predicted within {error:.3} m");
        }
        assert!((truth[3] - commanded[3]).norm() > 0.15, "the test's bend should sag");
        let mut command = Vec::new();
        robot.sag_compensated(&shapes, &gravity, None, &mut command).unwrap();
        let compensated = settled(&command);
        robot.sag_fitted(&shapes, &gravity, None, &mut command).unwrap();
        let fitted = settled(&command);
        for i in 0..4 {
            let sag = (truth[i] - commanded[i]).norm();
            let error = (compensated[i] - commanded[i]).norm();
            assert!(error < 0.1 * sag + 0.005, "section {i}: sag {sag:.3} m, compensated within {error:.3} m");
            let error = (fitted[i] - commanded[i]).norm();
            assert!(error < 0.02 * sag + 0.003, "section {i}: sag {sag:.3} m, fitted within {error:.3} m");
        }
    }

    /// A force F down at the tip of the horizontal cantilever (gravity off) deflects it by F L³ / (3 EI).
    #[test]
    fn a_tip_force_deflects_by_the_stiffness() {
        let ei = 1.5;
        let robot = beam(ei);
        let (mut scene, state) = cantilever(&robot, CompliantConfig::default().segments);
        no_gravity(&mut scene);
        let plate = *scene.arm.as_ref().unwrap().plates.first().unwrap();
        let force = 1.0;
        scene.world.bodies[plate].add_force(Vector::new(0.0, 0.0, -force), true);
        scene.settle(state.chain(), 4.0);
        let sag = 1.0 - scene.body().tip_in(&scene.base).z;
        let exact = force * 0.3_f64.powi(3) / (3.0 * ei);
        assert!((sag / exact - 1.0).abs() < 0.03, "deflection {sag} m, beam {exact} m");
    }

    /// The cantilever's tip resting on a fixed box at the height of the unloaded beam (a propped cantilever): the
    /// box carries part of the weight, between beam theory's 3 w L / 8 for a frictionless prop and the whole
    /// weight (measured: normal 1.97 N against 1.66 N, because friction at the prop holds the tip from sliding
    /// back as the beam sags, 1.68 N of axial force whose moment about the axis adds to the prop's load; see the
    /// results file), and the force the scene reports on the box is the one on the arm's segments.
    #[test]
    fn an_arm_resting_on_a_box_reports_the_weight_it_carries() {
        let robot = beam(1.5);
        let r = 0.03;
        let top = 1.0 - r;
        let support = Obstacle {
            name: "prop".into(),
            shape: wholearm_core::world::ObstacleShape::Box { half_extents: Vector3::new(0.03, 0.1, 0.05) },
            pose: Isometry3::translation(0.3 + 0.025, 0.0, top - 0.05),
        };
        let mut state = ArmState::new(&robot).unwrap();
        state.set_shapes(&robot, &[Shape::straight(0.30)]).unwrap();
        let base = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
        );
        let mut scene =
            Scene::compliant(&[support], &[], &[], base, &robot, &state, 0.002, &CompliantConfig::default()).unwrap();
        scene.settle(state.chain(), 4.0);
        scene.step(state.chain());
        let expected = 3.0 * 1.5 * 9.81 * 0.3 / 8.0;
        let on_box = scene.contact_forces().obstacles[0];
        let weight = 1.5 * 9.81 * 0.3;
        assert!(on_box > expected && on_box < weight, "force on the box {on_box} N (beam {expected} N)");
        assert_eq!(scene.contact_forces().max_obstacle(), Some((0, on_box)));
        let segments: f64 = scene.contact_forces().segments.iter().sum();
        assert!((segments / on_box - 1.0).abs() < 0.05, "segments {segments} N against the box's {on_box} N");
    }

    /// The segments' capsules close the body at every extension and bend: a thin rod (2 mm radius) crossing the
    /// backbone anywhere (at each node between two segments and halfway along each segment, in every direction
    /// across it) lies inside some capsule, so it cannot pass between two segments without touching. Checked at
    /// the shortest and longest lengths (straight) and bent at mid length.
    #[test]
    fn no_rod_passes_between_segments() {
        let robot = shipped("octarm");
        let rod = 0.002;
        for (s, kappa) in [(0.0, 0.0), (1.0, 0.0), (0.5, 4.0)] {
            let shapes: Vec<_> = robot
                .sections
                .iter()
                .map(|sec| Shape::from_polar(sec.length.min + s * (sec.length.max - sec.length.min), kappa, 0.7))
                .collect();
            let mut state = ArmState::new(&robot).unwrap();
            state.set_shapes(&robot, &shapes).unwrap();
            let mut scene = Scene::compliant(
                &[],
                &[],
                &[],
                Isometry3::identity(),
                &robot,
                &state,
                0.002,
                &CompliantConfig::default(),
            )
            .unwrap();
            no_gravity(&mut scene);
            scene.step(state.chain());
            let colliders: Vec<_> = scene.arm.as_ref().unwrap().colliders().collect();
            let body = scene.body().clone();
            let mut section = 0;
            for (k, w) in body.points.windows(2).enumerate() {
                if body.section_ends.get(section).is_some_and(|&e| e <= k) {
                    section += 1;
                }
                let r = robot.sections[section.min(robot.sections.len() - 1)].body_radius;
                let axis = (w[1] - w[0]).normalize();
                let across = axis.cross(&Vector3::new(0.3, -0.5, 0.8)).normalize();
                for p in [w[0], 0.5 * (w[0] + w[1]), w[1]] {
                    for j in 0..12 {
                        let n = UnitQuaternion::from_axis_angle(
                            &nalgebra::Unit::new_normalize(axis),
                            j as f64 * std::f64::consts::FRAC_PI_6,
                        ) * across;
                        let q = p + n * (r - rod);
                        let inside = colliders.iter().any(|&c| {
                            let c = &scene.world.colliders[c];
                            c.shape().contains_point(c.position(), Vector::new(q.x, q.y, q.z))
                        });
                        assert!(inside, "s {s}, κ {kappa}: a rod at {q:?} (segment {k}) passes the body");
                    }
                }
            }
        }
    }

    /// A one-section tendon robot, 0.3 m at rest (its longest), EI 1.5 N·m², cables of 20 N at 2 cm.
    fn tendon_beam() -> Robot {
        let text = "name = \"tendon-beam\"\nactuation = \"tendon\"\n[[sections]]\nlength = [0.2, 0.3]\n\
             max_curvature = 6.0\nbody_radius = 0.03\ncable_radius = 0.02\nguides = 8\ncable_offset_deg = 0.0\n\
             cable_length = [0.1, 0.4]\ncable_rate = 0.1\n[sections.mechanics]\nbending_stiffness = 1.5\n\
             axial_stiffness = 300\nmass_per_length = 1.5\ndamping = 0.05\nmax_tension = 20.0\n\
             cable_stiffness = 5.0e4\n";
        Robot::from_toml(text, "tendon-beam.toml").unwrap()
    }

    /// Sideways deflection of the straight tendon section's tip under a force `force` across it (gravity off).
    fn tendon_deflection(force: f64) -> f64 {
        let robot = tendon_beam();
        let mut state = ArmState::new(&robot).unwrap();
        state.set_shapes(&robot, &[Shape::straight(0.3)]).unwrap();
        let mut scene =
            Scene::compliant(&[], &[], &[], Isometry3::identity(), &robot, &state, 0.002, &CompliantConfig::default())
                .unwrap();
        no_gravity(&mut scene);
        let plate = *scene.arm.as_ref().unwrap().plates.first().unwrap();
        scene.world.bodies[plate].add_force(Vector::new(force, 0.0, 0.0), true);
        scene.settle(state.chain(), 6.0);
        scene.body().tip.translation.x
    }

    /// A tendon section holds its shape by its position-held cables as well as by its body, up to what the cables
    /// can pull: below that cap a force across the tip deflects it by the combined stiffness (linearly, far less
    /// than the body alone would), beyond it the cables give way and the section yields by the body's stiffness.
    #[test]
    fn a_tendon_section_yields_beyond_its_cables_strength() {
        let robot = tendon_beam();
        let cap = robot.actuator_strength(0).unwrap().max_moment / 0.3;
        let body_only = |f: f64| f * 0.3_f64.powi(3) / (3.0 * 1.5);
        let (small, double) = (0.2 * cap, 0.4 * cap);
        let (d1, d2) = (tendon_deflection(small), tendon_deflection(double));
        assert!(d1 > 0.0 && d1 < 0.3 * body_only(small), "below the cap: {d1} m (body alone {} m)", body_only(small));
        assert!((d2 / d1 - 2.0).abs() < 0.2, "below the cap the deflection is linear: {d1} m, then {d2} m");
        let large = 4.0 * cap;
        let d3 = tendon_deflection(large);
        assert!(d3 / large > 3.0 * d1 / small, "beyond the cap: {d3} m at {large} N against {d1} m at {small} N");
    }

    /// A pneumatic section commanded to a bend its actuators can hold reaches it; commanded beyond what they can
    /// push (one actuator at full pressure), it stops short, and the farther the command the larger the shortfall.
    #[test]
    fn a_pneumatic_bend_beyond_the_actuators_stops_short() {
        let robot = beam(1.5);
        let models = section_models(&robot, CompliantConfig::default().segments).unwrap();
        let reached = |kappa: f64| {
            let mut start = ArmState::new(&robot).unwrap();
            start.set_shapes(&robot, &[Shape::straight(0.33)]).unwrap();
            let mut target = ArmState::new(&robot).unwrap();
            target.set_shapes(&robot, &[Shape::from_polar(0.33, kappa, 0.0)]).unwrap();
            let mut scene = Scene::compliant(
                &[],
                &[],
                &[],
                Isometry3::identity(),
                &robot,
                &start,
                0.002,
                &CompliantConfig::default(),
            )
            .unwrap();
            no_gravity(&mut scene);
            scene.settle(target.chain(), 6.0);
            let capped = models[0].hold(0.33, kappa, 0.0).capped;
            ((scene.body().tip.translation.vector - target.chain().tip().translation.vector).norm(), capped)
        };
        let (held, capped) = reached(2.5);
        assert!(!capped, "κ 2.5 should be within the actuators");
        assert!(held < 1e-4, "κ 2.5 is within the actuators: {held} m off");
        let (short, capped) = reached(3.5);
        assert!(capped, "κ 3.5 should be beyond the actuators");
        assert!(short > 1e-3, "κ 3.5 is beyond them: {short} m off");
        let (shorter, _) = reached(4.0);
        assert!(shorter > short, "κ 4: {shorter} m off, κ 3.5: {short} m");
    }

    /// A moving (kinematic) obstacle pushes the dynamic arm: a block driven into the straight section's tip from
    /// the side bends it away, the scene reports the push on that obstacle, and the arm does not sink into it.
    #[test]
    fn a_moving_obstacle_pushes_the_arm_aside() {
        let robot = beam(1.5);
        let mut state = ArmState::new(&robot).unwrap();
        state.set_shapes(&robot, &[Shape::straight(0.30)]).unwrap();
        let start = Isometry3::translation(0.03 + 0.02 + 0.005, 0.0, 0.28);
        let block = Obstacle {
            name: "block".into(),
            shape: wholearm_core::world::ObstacleShape::Box { half_extents: Vector3::new(0.02, 0.1, 0.02) },
            pose: start,
        };
        let mut scene = Scene::compliant(
            &[block],
            &[0],
            &[],
            Isometry3::identity(),
            &robot,
            &state,
            0.002,
            &CompliantConfig::default(),
        )
        .unwrap();
        no_gravity(&mut scene);
        let mut deepest = 0.0_f64;
        for k in 1..=250 {
            // 25 mm toward the arm (−x) over 0.5 s.
            let at = Isometry3::translation(start.translation.x - 0.1 * 0.002 * k as f64, 0.0, 0.28);
            scene.set_obstacle_pose(0, &at);
            deepest = deepest.max(scene.step(state.chain()).penetration);
        }
        let tip_x = scene.body().tip.translation.x;
        assert!(tip_x < -0.015, "the tip moved to x = {tip_x} m only");
        assert_eq!(scene.contact_forces().max_obstacle().map(|(i, _)| i), Some(0));
        assert!(scene.contact_forces().obstacles[0] > 0.1, "push {:?}", scene.contact_forces());
        assert!(deepest < 3e-3, "the block sank {deepest} m into the arm");
    }

    /// A thin rod (2 mm) pushed across the arm where two segments meet, at the shortest and the longest length,
    /// never passes through: it meets the body there (a contact force on it from the first millimetres) and
    /// carries the arm before it, so that when the rod has crossed the backbone's line the node is still beyond it.
    #[test]
    fn a_thin_rod_pushed_between_segments_does_not_pass() {
        let robot = beam(1.5);
        for length in [0.30, 0.45] {
            let mut state = ArmState::new(&robot).unwrap();
            state.set_shapes(&robot, &[Shape::straight(length)]).unwrap();
            let n = CompliantConfig::default().segments;
            for node in 1..n {
                let z = length * node as f64 / n as f64;
                let rod = Obstacle {
                    name: "rod".into(),
                    shape: wholearm_core::world::ObstacleShape::Capsule { radius: 0.002, half_length: 0.1 },
                    // Axis along y (across the backbone), 2 cm in front of the body.
                    pose: Isometry3::from_parts(
                        Translation3::new(0.03 + 0.02, 0.0, z),
                        UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0),
                    ),
                };
                let start = rod.pose;
                let mut scene = Scene::compliant(
                    &[rod],
                    &[0],
                    &[],
                    Isometry3::identity(),
                    &robot,
                    &state,
                    0.002,
                    &CompliantConfig::default(),
                )
                .unwrap();
                no_gravity(&mut scene);
                let mut touched = false;
                // 8 cm toward −x at 0.1 m/s: from 2 cm in front of the body to 3 cm past the backbone's line.
                let mut x = start.translation.x;
                for _ in 0..400 {
                    x -= 0.1 * 0.002;
                    scene.set_obstacle_pose(0, &Isometry3::from_parts(Translation3::new(x, 0.0, z), start.rotation));
                    scene.step(state.chain());
                    touched |= scene.contact_forces().max_obstacle().map(|(i, _)| i) == Some(0);
                }
                let at = scene.body().points[node];
                assert!(touched, "length {length}, node {node}: the rod met no body");
                assert!(at.x < x, "length {length}, node {node}: the rod at x = {x} passed the node at {at:?}");
            }
        }
    }

    /// A pneumatic bend commanded far beyond the actuators squeezes with exactly their largest moment
    /// (`ActuatorStrength::max_moment`, one muscle's full push at its radius) about the commanded bend's axis, at
    /// every length, when one muscle or two are squarely on the bend's outside (`examples/hold_mass.rs` rests its
    /// prediction on this); in between (a muscle on the neutral axis keeps its axial share) it squeezes with no more.
    #[test]
    fn a_bend_beyond_the_actuators_squeezes_with_their_largest_moment() {
        let robot = shipped("octarm");
        let models = section_models(&robot, CompliantConfig::default().segments).unwrap();
        for (i, m) in models.iter().enumerate() {
            let max = robot.actuator_strength(i).unwrap().max_moment;
            let (c0, s0) = m.holding.lines[0];
            let outside = s0.atan2(c0) + std::f64::consts::PI;
            for k in 0..12 {
                let phi = outside + k as f64 * std::f64::consts::TAU / 12.0;
                for s in [m.holding.rest_length, 1.2 * m.holding.rest_length, 1.5 * m.holding.rest_length] {
                    let kappa = 10.0 * max / m.holding.bending_stiffness;
                    let hold = m.hold(s, kappa * phi.cos(), kappa * phi.sin());
                    assert!(hold.capped, "section {i}, φ {phi}: κ {kappa} should be capped");
                    let got = hold.capped_moment.norm();
                    let at = format!("section {i}, φ {phi:.3}, s {s:.3}: {got} N·m, max {max}");
                    if k % 2 == 0 {
                        assert!((got - max).abs() < 1e-9 * max, "{at}");
                        let along = hold.capped_moment.dot(&hold.moment) / (got * hold.moment.norm());
                        assert!(along > 1.0 - 1e-9, "{at}: off the bend's axis ({along})");
                    } else {
                        assert!(got < max * (1.0 + 1e-9) && got > 0.5 * max, "{at}");
                    }
                }
            }
        }
    }
}
