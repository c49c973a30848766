//! The physics scene that checks a run: rapier with the world's obstacles as fixed colliders, graspable objects as
//! dynamic bodies under gravity, and the arm as a chain of capsule colliders on kinematic position-based bodies
//! moved every physics step to the backbone the actuator state implies. Obstacles that a fault moves are kinematic
//! bodies instead of fixed ones (arm–obstacle contacts are then kinematic–kinematic, switched on for them).
//!
//! The arm never teleports: each step moves it by at most the rate limits times one control period (a fraction of a
//! millimetre). The check is what rapier's narrow phase reports: the deepest penetration of any arm capsule into a
//! static collider, with contact recycling off so that depths are recomputed every step (rapier otherwise reuses
//! contacts until a pair moves ~5 cm). Arm capsules are the chords of `pieces` arcs per section with the body radius
//! plus the arc's sagitta, so they contain the body tube; kinematic–fixed contact generation is switched on for them
//! (rapier skips it by default).
//!
//! A tunnel obstacle meets the arm as one exact shape, the block less the tube around its centreline, whose contacts
//! come from its signed distance ([`solid`]); graspable objects meet it as a mesh ([`TunnelModel`]).
//!
//! [`Scene::compliant`] builds the other arm: a pseudo-rigid-body chain of dynamic segments in rapier multibodies,
//! bent by the body's springs and the actuators' capped forces toward the commanded shape, under gravity, pushed
//! by what it touches (see [`compliant`]). [`Scene::body`] is the true shape of either arm and
//! [`Scene::contact_forces`] the contact forces of the last step: the solver's impulses over dt, per arm
//! segment, obstacle and object (the kinematic arm's contacts with fixed obstacles carry no impulse and report 0;
//! its forces on dynamic objects are real).

pub mod compliant;
mod cull;
mod solid;

use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, Vector3};
use rapier3d_f64::parry::query::QueryDispatcher;
use rapier3d_f64::prelude::*;

pub use compliant::{CompliantConfig, Multibodies};
use wholearm_core::kinematics::{Body, Capsule, ChainState, backbone};
use wholearm_core::world::GraspObject;
use wholearm_core::world::convert::{pose_from_glam, pose_to_glam, to_glam};
use wholearm_core::world::{Obstacle, ObstacleShape, Tunnel, mesh};
pub use wholearm_outcome::ContactForces;

/// Why a scene could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("physics scene: {name}: {reason}")]
pub struct SceneError {
    /// The obstacle or object.
    pub name: String,
    /// What went wrong.
    pub reason: String,
}

/// Friction coefficient of the arm's skin against everything (rubber-like).
pub const ARM_FRICTION: f64 = 1.0;

/// How a tunnel obstacle meets the arm in the physics check.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TunnelModel {
    /// One shape with the tunnel's exact geometry ([`solid`]): a few contacts per arm body, from the solid's
    /// distance along its axis. The default.
    #[default]
    Exact,
    /// A mesh: the block's faces as triangles and the passage's wall as thin convex pieces, 32 around each ring
    /// and rings every 3 cm ([`mesh::tunnel_parts`]), with rapier's own contacts and the far pairs culled
    /// ([`cull`]): the tunnel as it was, kept to check and measure the exact one.
    Mesh,
}

/// Collision groups: who meets a tunnel as which model.
///
/// The arm's bodies (both arms) meet everything but each other, and a tunnel as its [`TunnelModel`]; graspable
/// objects, which are not capsules or balls only, always meet the tunnel's mesh.
pub(crate) mod groups {
    use rapier3d_f64::prelude::{Group, InteractionGroups, InteractionTestMode};

    use super::TunnelModel;

    const ARM: Group = Group::GROUP_1;
    const OBJECT: Group = Group::GROUP_2;
    const EXACT_TUNNEL: Group = Group::GROUP_3;
    const TUNNEL_MESH: Group = Group::GROUP_4;

    fn groups(member: Group, filter: Group) -> InteractionGroups {
        InteractionGroups::new(member, filter, InteractionTestMode::And)
    }

    /// The arm's bodies: everything but each other.
    pub(crate) fn arm() -> InteractionGroups {
        groups(ARM, Group::ALL ^ ARM)
    }

    /// Graspable objects: everything but the exact tunnels.
    pub(crate) fn object() -> InteractionGroups {
        groups(OBJECT, Group::ALL ^ EXACT_TUNNEL)
    }

    /// A tunnel's exact solid: the arm, unless the arm meets the mesh.
    pub(crate) fn exact_tunnel(model: TunnelModel) -> InteractionGroups {
        groups(EXACT_TUNNEL, if model == TunnelModel::Exact { ARM } else { Group::NONE })
    }

    /// A tunnel's mesh (faces and wall pieces): objects, and the arm if it meets the mesh.
    pub(crate) fn tunnel_mesh(model: TunnelModel) -> InteractionGroups {
        groups(TUNNEL_MESH, if model == TunnelModel::Mesh { Group::ALL } else { Group::ALL ^ ARM })
    }
}

/// A tunnel obstacle in the scene: one exact collider, and its mesh's colliders if built.
struct TunnelColliders {
    obstacle: usize,
    name: String,
    body: RigidBodyHandle,
    moving: bool,
    tunnel: Tunnel,
    exact: ColliderHandle,
    mesh: Vec<ColliderHandle>,
}

struct Link {
    body: RigidBodyHandle,
    collider: ColliderHandle,
    half_length: f64,
    radius: f64,
}

/// What one physics step found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Deepest penetration of the arm into any static collider this step, m (0 if none).
    pub penetration: f64,
    /// The obstacle of that deepest penetration.
    pub penetrated: Option<usize>,
    /// Contact points between the arm and graspable objects.
    pub object_contacts: usize,
}

/// The buffers [`Scene::step`] sums a step's contact forces in, kept from step to step.
#[derive(Default)]
struct ForceSums {
    colliders: Vec<ColliderHandle>,
    obstacle_normal: Vec<Vector3<f64>>,
    obstacle_friction: Vec<f64>,
    object_normal: Vec<Vector3<f64>>,
    object_friction: Vec<f64>,
}

impl ForceSums {
    /// Zeroed sums for `obstacles` obstacles and `objects` objects.
    fn clear(&mut self, obstacles: usize, objects: usize) {
        self.obstacle_normal.clear();
        self.obstacle_normal.resize(obstacles, Vector3::zeros());
        self.obstacle_friction.clear();
        self.obstacle_friction.resize(obstacles, 0.0);
        self.object_normal.clear();
        self.object_normal.resize(objects, Vector3::zeros());
        self.object_friction.clear();
        self.object_friction.resize(objects, 0.0);
    }
}

/// The rapier scene of one run.
pub struct Scene {
    world: PhysicsWorld,
    base: Isometry3<f64>,
    links: Vec<Link>,
    /// Obstacle colliders → index of their obstacle.
    statics: HashMap<ColliderHandle, usize>,
    /// Per obstacle: its body (whose pose is the obstacle's).
    obstacle_bodies: Vec<RigidBodyHandle>,
    objects: Vec<(RigidBodyHandle, ColliderHandle)>,
    object_colliders: HashMap<ColliderHandle, usize>,
    pieces: usize,
    radii: Vec<f64>,
    capsules: Vec<Capsule>,
    forces: ContactForces,
    sums: ForceSums,
    body: Body,
    /// The compliant arm (`None`: the ideal kinematic arm of `links`).
    arm: Option<compliant::Arm>,
    /// The tunnel obstacles.
    tunnels: Vec<TunnelColliders>,
    /// How they meet the arm.
    tunnel_model: TunnelModel,
    /// The tunnels' wall pieces, whose far pairs skip the narrow phase.
    cull: cull::WallCull,
    /// Whether they do (on unless `WHOLEARM_WALL_CULL=off`: what the cull saves is measured with it off).
    culling: bool,
}

/// World pose and half length of the collider of an arm capsule (base frame) for a base at `base`.
fn link_pose(base: &Isometry3<f64>, cap: &Capsule) -> (Isometry3<f64>, f64) {
    backbone::segment_pose(
        &(base * nalgebra::Point3::from(cap.a)).coords,
        &(base * nalgebra::Point3::from(cap.b)).coords,
    )
}

/// The collider of a shape, placed in its body's frame: a body's pose is then its obstacle's or object's pose, in
/// both directions (what [`Scene::object_pose`] reads back is what the controller's geometry takes). Rapier's
/// cylinder has its axis along its local y, ours along z: the collider carries that rotation inside the body.
fn shape_collider(shape: &ObstacleShape) -> Result<ColliderBuilder, String> {
    Ok(match shape {
        ObstacleShape::Sphere { radius } => ColliderBuilder::ball(*radius),
        ObstacleShape::Box { half_extents: h } => ColliderBuilder::cuboid(h.x, h.y, h.z),
        ObstacleShape::Cylinder { radius, half_length } => {
            let y_to_z = Isometry3::from_parts(Translation3::identity(), wholearm_core::world::obstacle::y_to_z());
            ColliderBuilder::cylinder(*half_length, *radius).position(pose_to_glam(&y_to_z))
        }
        ObstacleShape::Capsule { radius, half_length } => ColliderBuilder::capsule_z(*half_length, *radius),
        ObstacleShape::ConvexMesh { points } => {
            let pts: Vec<_> = points.iter().map(to_glam).collect();
            ColliderBuilder::convex_hull(&pts).ok_or("degenerate convex hull")?
        }
        ObstacleShape::TriMesh { vertices, triangles } => {
            ColliderBuilder::trimesh(vertices.iter().map(to_glam).collect(), triangles.clone())
                .map_err(|e| format!("{e:?}"))?
        }
        ObstacleShape::Tunnel(_) => return Err("a tunnel is several colliders: use `tunnel_colliders`".into()),
    })
}

/// A tunnel's block faces as one triangle mesh (with [`wall_pieces`], the tunnel's mesh).
fn tunnel_faces(t: &Tunnel) -> Result<ColliderBuilder, String> {
    let faces = mesh::tunnel_parts(t).faces;
    ColliderBuilder::trimesh(faces.vertices.iter().map(to_glam).collect(), faces.triangles)
        .map_err(|e| format!("{e:?}"))
}

/// A tunnel's passage wall as thin convex pieces (see [`mesh::tunnel_parts`]), so that the broad phase pairs a body
/// only with the wall near it; each with its points (in the collider's frame), for the cull of far pairs ([`cull`]).
fn wall_pieces(t: &Tunnel) -> Result<Vec<(ColliderBuilder, Vec<Vector>)>, String> {
    let mut out = Vec::new();
    for piece in &mesh::tunnel_parts(t).wall {
        let pts: Vec<_> = piece.iter().map(to_glam).collect();
        let collider = ColliderBuilder::convex_hull(&pts).ok_or("degenerate wall piece")?;
        out.push((collider.active_hooks(ActiveHooks::FILTER_CONTACT_PAIRS), pts));
    }
    Ok(out)
}

/// Inserts an obstacle's collider on its body: the obstacles' friction, and for a moving obstacle (kinematic like
/// the arm) kinematic–kinematic contacts switched on for it alone (on the arm's own bodies they would pair the arm
/// with itself).
fn insert_obstacle_collider(
    world: &mut PhysicsWorld,
    collider: ColliderBuilder,
    body: RigidBodyHandle,
    moving: bool,
) -> ColliderHandle {
    let collider = if moving {
        collider.active_collision_types(ActiveCollisionTypes::default() | ActiveCollisionTypes::KINEMATIC_KINEMATIC)
    } else {
        collider
    };
    world.colliders.insert_with_parent(collider.friction(0.7), body, &mut world.bodies)
}

/// One rapier step, the far wall pairs culled if `culling`.
fn physics_step(world: &mut PhysicsWorld, cull: &cull::WallCull, culling: bool) {
    if culling {
        world.step_with_events(cull, &());
    } else {
        world.step();
    }
}

impl Scene {
    /// Builds the scene: `obstacles` and `objects` in the world frame, the arm at `chain` (base frame) placed by
    /// `base`, `pieces` capsules per section with body radii `radii`, stepping every `dt` seconds. Obstacles whose
    /// index is in `moving` are kinematic bodies ([`Scene::set_obstacle_pose`]), the others fixed.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        obstacles: &[Obstacle],
        moving: &[usize],
        objects: &[GraspObject],
        base: Isometry3<f64>,
        chain: &ChainState,
        radii: &[f64],
        pieces: usize,
        dt: f64,
    ) -> Result<Scene, SceneError> {
        let mut scene = Scene::bare(obstacles, moving, objects, base, dt, pieces)?;
        scene.radii = radii.to_vec();
        scene.body = Body::of_chain(chain, pieces);
        backbone::capsules(chain, &scene.radii, pieces, &mut scene.capsules);
        for cap in &scene.capsules {
            let (pose, half) = link_pose(&base, cap);
            let body = RigidBodyBuilder::kinematic_position_based().pose(pose_to_glam(&pose));
            let collider = ColliderBuilder::capsule_z(half, cap.radius)
                .friction(ARM_FRICTION)
                .collision_groups(groups::arm())
                .active_collision_types(ActiveCollisionTypes::default() | ActiveCollisionTypes::KINEMATIC_FIXED);
            let (b, c) = scene.world.insert(body, collider);
            scene.links.push(Link { body: b, collider: c, half_length: half, radius: cap.radius });
        }
        scene.forces.segments = vec![0.0; scene.links.len()];
        Ok(scene)
    }

    /// The scene without an arm: the world, its obstacles and objects.
    fn bare(
        obstacles: &[Obstacle],
        moving: &[usize],
        objects: &[GraspObject],
        base: Isometry3<f64>,
        dt: f64,
        pieces: usize,
    ) -> Result<Scene, SceneError> {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = dt;
        world.integration_parameters.contact_recycling = false;
        // The exact tunnels' contacts first; every other pair as rapier has it.
        world.narrow_phase = NarrowPhase::with_query_dispatcher(QueryDispatcher::chain(
            solid::TunnelDispatcher,
            rapier3d_f64::parry::query::DefaultQueryDispatcher,
        ));
        let mut statics = HashMap::new();
        let mut obstacle_bodies = Vec::new();
        let mut tunnels = Vec::new();
        for (i, o) in obstacles.iter().enumerate() {
            let fail = |reason| SceneError { name: o.name.clone(), reason };
            let collider = match &o.shape {
                ObstacleShape::Tunnel(t) => {
                    ColliderBuilder::new(SharedShape(Arc::new(solid::TunnelSolid::new(t.clone()))))
                        .density(0.0)
                        .collision_groups(groups::exact_tunnel(TunnelModel::Exact))
                }
                shape => shape_collider(shape).map_err(fail)?,
            };
            let moving = moving.contains(&i);
            let builder = if moving { RigidBodyBuilder::kinematic_position_based() } else { RigidBodyBuilder::fixed() };
            let body = world.bodies.insert(builder.pose(pose_to_glam(&o.pose)));
            obstacle_bodies.push(body);
            let c = insert_obstacle_collider(&mut world, collider, body, moving);
            statics.insert(c, i);
            if let ObstacleShape::Tunnel(t) = &o.shape {
                let (name, tunnel) = (o.name.clone(), t.clone());
                tunnels.push(TunnelColliders { obstacle: i, name, body, moving, tunnel, exact: c, mesh: Vec::new() });
            }
        }
        let mut objs = Vec::new();
        let mut object_colliders = HashMap::new();
        for (i, o) in objects.iter().enumerate() {
            let fail = |reason| SceneError { name: o.body.name.clone(), reason };
            let collider = shape_collider(&o.body.shape).map_err(fail)?;
            let body = RigidBodyBuilder::dynamic().pose(pose_to_glam(&o.body.pose)).can_sleep(false);
            let (b, c) =
                world.insert(body, collider.mass(o.mass).friction(o.friction).collision_groups(groups::object()));
            objs.push((b, c));
            object_colliders.insert(c, i);
        }
        let mut scene = Scene {
            world,
            base,
            links: Vec::new(),
            statics,
            obstacle_bodies,
            objects: objs,
            object_colliders,
            pieces,
            radii: Vec::new(),
            capsules: Vec::new(),
            forces: ContactForces {
                segments: Vec::new(),
                obstacles: vec![0.0; obstacles.len()],
                objects: vec![0.0; objects.len()],
            },
            sums: ForceSums::default(),
            body: Body::default(),
            arm: None,
            tunnels,
            tunnel_model: TunnelModel::Exact,
            cull: cull::WallCull::default(),
            culling: false,
        };
        // Objects meet the tunnels as meshes.
        if !objects.is_empty() {
            scene.build_tunnel_meshes()?;
        }
        Ok(scene)
    }

    /// Builds the mesh of every tunnel that has none yet, meeting the arm as the scene's tunnel model has it.
    fn build_tunnel_meshes(&mut self) -> Result<(), SceneError> {
        for w in self.tunnels.iter_mut().filter(|w| w.mesh.is_empty()) {
            let fail = |reason| SceneError { name: w.name.clone(), reason };
            let faces = tunnel_faces(&w.tunnel).map_err(fail)?;
            let pieces = wall_pieces(&w.tunnel).map_err(fail)?;
            for (collider, points) in
                std::iter::once((faces, None)).chain(pieces.into_iter().map(|(c, p)| (c, Some(p))))
            {
                let collider = collider.collision_groups(groups::tunnel_mesh(self.tunnel_model));
                let c = insert_obstacle_collider(&mut self.world, collider, w.body, w.moving);
                self.statics.insert(c, w.obstacle);
                if let Some(points) = points {
                    self.cull.add(c, &points);
                }
                w.mesh.push(c);
            }
        }
        self.culling = !self.cull.is_empty() && std::env::var("WHOLEARM_WALL_CULL").map_or(true, |v| v != "off");
        Ok(())
    }

    /// Sets how tunnel obstacles meet the arm ([`TunnelModel::Exact`] unless set), building their meshes if they
    /// are asked for and not yet built. Call it before the first step.
    pub fn set_tunnel_model(&mut self, model: TunnelModel) -> Result<(), SceneError> {
        self.tunnel_model = model;
        if model == TunnelModel::Mesh {
            self.build_tunnel_meshes()?;
        }
        for w in &self.tunnels {
            if let Some(c) = self.world.colliders.get_mut(w.exact) {
                c.set_collision_groups(groups::exact_tunnel(model));
            }
            for &p in &w.mesh {
                if let Some(c) = self.world.colliders.get_mut(p) {
                    c.set_collision_groups(groups::tunnel_mesh(model));
                }
            }
        }
        Ok(())
    }

    /// How tunnel obstacles meet the arm.
    pub fn tunnel_model(&self) -> TunnelModel {
        self.tunnel_model
    }

    /// Advances the physics one step with the arm commanded to `chain` (base frame). The ideal arm's bodies are
    /// moved onto the backbone of `chain`; the compliant arm's springs and actuators pull toward it
    /// ([`Scene::compliant`]).
    pub fn step(&mut self, chain: &ChainState) -> StepReport {
        if self.arm.is_some() {
            self.step_compliant(chain);
        } else {
            self.step_kinematic(chain);
        }
        self.report()
    }

    fn step_kinematic(&mut self, chain: &ChainState) {
        self.body.set_from_chain(chain, self.pieces);
        backbone::capsules(chain, &self.radii, self.pieces, &mut self.capsules);
        for (link, cap) in self.links.iter_mut().zip(&self.capsules) {
            let (pose, half) = link_pose(&self.base, cap);
            if let Some(body) = self.world.bodies.get_mut(link.body) {
                body.set_next_kinematic_position(pose_to_glam(&pose));
            }
            if (half - link.half_length).abs() > 1e-7 || (cap.radius - link.radius).abs() > 1e-7 {
                if let Some(c) = self.world.colliders.get_mut(link.collider) {
                    c.set_shape(SharedShape::capsule_z(half, cap.radius));
                }
                link.half_length = half;
                link.radius = cap.radius;
            }
        }
        physics_step(&mut self.world, &self.cull, self.culling);
    }

    /// Whether far pairs of an arm body and a tunnel's wall piece skip the narrow phase (on by default; see
    /// [`cull`]): off, every pair the broad phase finds is computed.
    pub fn set_wall_culling(&mut self, on: bool) {
        self.culling = on && !self.cull.is_empty();
    }

    /// The arm's colliders, base first (capsules of the ideal arm, segments of the compliant one), into `out`.
    fn arm_colliders(&self, out: &mut Vec<ColliderHandle>) {
        out.clear();
        match &self.arm {
            Some(arm) => out.extend(arm.colliders()),
            None => out.extend(self.links.iter().map(|l| l.collider)),
        }
    }

    /// Penetration and contact forces of the last step, into `self.forces` and the report. A contact's force is
    /// the solver's normal and friction impulses over the step's dt; per obstacle and object it is the magnitude
    /// of the summed normal forces with the friction forces' magnitudes added in quadrature. Contacts of the
    /// kinematic arm with fixed obstacles have no impulse (nothing dynamic in them): they report 0, while its
    /// forces on dynamic objects are real.
    fn report(&mut self) -> StepReport {
        let dt = self.world.integration_parameters.dt;
        let mut report = StepReport::default();
        let mut sums = std::mem::take(&mut self.sums);
        self.arm_colliders(&mut sums.colliders);
        sums.clear(self.forces.obstacles.len(), self.forces.objects.len());
        self.forces.segments.resize(sums.colliders.len(), 0.0);
        for (seg, &collider) in sums.colliders.iter().enumerate() {
            let mut seg_normal = Vector3::zeros();
            let mut seg_friction = 0.0;
            for pair in self.world.narrow_phase.contact_pairs_with(collider) {
                let other = if pair.collider1 == collider { pair.collider2 } else { pair.collider1 };
                let sign = if pair.collider1 == collider { 1.0 } else { -1.0 };
                let mut deepest = 0.0_f64;
                let (mut normal, mut friction) = (Vector3::zeros(), 0.0);
                for m in pair.manifolds() {
                    let n = Vector3::new(m.data.normal.x, m.data.normal.y, m.data.normal.z) * sign;
                    for p in &m.points {
                        deepest = deepest.max(-p.dist);
                        normal += n * (p.data.impulse / dt);
                        friction += p.data.tangent_impulse.norm() / dt;
                    }
                }
                seg_normal += normal;
                seg_friction += friction;
                if let Some(&index) = self.statics.get(&other) {
                    if deepest > report.penetration {
                        report.penetration = deepest;
                        report.penetrated = Some(index);
                    }
                    sums.obstacle_normal[index] += normal;
                    sums.obstacle_friction[index] += friction;
                } else if let Some(&index) = self.object_colliders.get(&other) {
                    report.object_contacts += pair.manifolds().iter().map(|m| m.points.len()).sum::<usize>();
                    sums.object_normal[index] += normal;
                    sums.object_friction[index] += friction;
                }
            }
            self.forces.segments[seg] = seg_normal.norm().hypot(seg_friction);
        }
        for (f, (n, t)) in
            self.forces.obstacles.iter_mut().zip(sums.obstacle_normal.iter().zip(&sums.obstacle_friction))
        {
            *f = n.norm().hypot(*t);
        }
        for (f, (n, t)) in self.forces.objects.iter_mut().zip(sums.object_normal.iter().zip(&sums.object_friction)) {
            *f = n.norm().hypot(*t);
        }
        self.sums = sums;
        report
    }

    /// Pose of graspable object `i` in the world: the pose it was given, moved by the physics (its body's pose).
    pub fn object_pose(&self, i: usize) -> Isometry3<f64> {
        self.objects
            .get(i)
            .and_then(|(b, _)| self.world.bodies.get(*b))
            .map(|b| pose_from_glam(b.position()))
            .unwrap_or_else(Isometry3::identity)
    }

    /// Moves obstacle `i` (a moving one) to `pose` (world) by the next step. Fixed obstacles do not move.
    pub fn set_obstacle_pose(&mut self, i: usize, pose: &Isometry3<f64>) {
        if let Some(handle) = self.obstacle_bodies.get(i)
            && let Some(body) = self.world.bodies.get_mut(*handle)
            && body.is_kinematic()
        {
            body.set_next_kinematic_position(pose_to_glam(pose));
        }
    }

    /// Sets the friction coefficient of graspable object `i`, and makes it the one that counts in its contacts
    /// (rapier otherwise averages the two colliders' coefficients).
    pub fn set_object_friction(&mut self, i: usize, friction: f64) {
        if let Some((_, c)) = self.objects.get(i)
            && let Some(collider) = self.world.colliders.get_mut(*c)
        {
            collider.set_friction(friction);
            collider.set_friction_combine_rule(CoefficientCombineRule::Min);
        }
    }

    /// The arm's true shape after the last step (base frame).
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// The contact forces of the last step.
    pub fn contact_forces(&self) -> &ContactForces {
        &self.forces
    }

    /// Number of arm capsules in the scene.
    pub fn arm_links(&self) -> usize {
        self.links.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, UnitQuaternion, Vector3};
    use wholearm_core::robot::{ArmState, Robot};
    use wholearm_core::world::{ObstacleEntry, ProximityQuery};

    fn octarm() -> Robot {
        Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/octarm.toml")).unwrap()
    }

    /// Every shape a scenario's object may have (sphere, box, cylinder, capsule, convex mesh), none of them
    /// symmetric under the rotations below (the convex mesh is off-centre).
    fn object_shapes() -> Vec<ObstacleShape> {
        let points = [[0.0, 0.0, 0.0], [0.09, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.12], [0.04, 0.03, 0.07]];
        vec![
            ObstacleShape::Sphere { radius: 0.05 },
            ObstacleShape::Box { half_extents: Vector3::new(0.03, 0.05, 0.08) },
            ObstacleShape::Cylinder { radius: 0.04, half_length: 0.09 },
            ObstacleShape::Capsule { radius: 0.03, half_length: 0.07 },
            ObstacleShape::ConvexMesh { points: points.iter().map(|p| Vector3::new(p[0], p[1], p[2])).collect() },
        ]
    }

    fn rotations() -> Vec<UnitQuaternion<f64>> {
        vec![
            UnitQuaternion::identity(),
            UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 2.0),
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(1.0, -2.0, 0.5)), 0.7),
            UnitQuaternion::from_euler_angles(0.3, -1.1, 2.6),
        ]
    }

    /// A scene with the objects and the arm 10 m away from them, stepping at `dt`.
    fn scene(objects: &[GraspObject], dt: f64) -> Scene {
        let robot = octarm();
        let state = ArmState::new(&robot).unwrap();
        let base = Isometry3::translation(10.0, 0.0, 0.0);
        Scene::new(&[], &[], objects, base, state.chain(), &robot.body_radii(), 2, dt).unwrap()
    }

    fn object(shape: ObstacleShape, pose: Isometry3<f64>) -> GraspObject {
        GraspObject { body: Obstacle { name: "o".into(), shape, pose }, mass: 0.3, friction: 0.9 }
    }

    /// A straight hole around section 1 of octarm (2 mm of room), block 0.45–0.75 m up.
    fn hole() -> Obstacle {
        let tunnel = wholearm_core::world::Tunnel {
            block_half_extents: Vector3::new(0.2, 0.2, 0.15),
            centreline: vec![Vector3::new(0.0, 0.0, -0.3), Vector3::new(0.0, 0.0, 0.3)],
            radius: 0.045,
        };
        Obstacle {
            name: "hole".into(),
            shape: ObstacleShape::Tunnel(tunnel),
            pose: Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 0.6),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3),
            ),
        }
    }

    /// The arm of [`hole`]'s tests bending into the wall, in every direction and by more each step.
    fn bends_into_the_hole(robot: &Robot) -> Vec<Vec<wholearm_core::kinematics::Shape>> {
        let state = ArmState::new(robot).unwrap();
        (0..40)
            .map(|k| {
                let a = 0.4 * k as f64;
                let kappa = 0.08 * k as f64;
                let mut shapes = state.shapes().to_vec();
                shapes[0] = wholearm_core::kinematics::Shape {
                    s: shapes[0].s,
                    kx: 0.3 * kappa * a.cos(),
                    ky: 0.3 * kappa * a.sin(),
                };
                shapes[1] =
                    wholearm_core::kinematics::Shape { s: shapes[1].s, kx: kappa * a.sin(), ky: -kappa * a.cos() };
                shapes
            })
            .collect()
    }

    /// The ideal (`soft` false) or the compliant arm of octarm at its rest shape in [`hole`], with the wall as `model`.
    fn hole_scene(soft: bool, model: TunnelModel) -> Scene {
        let robot = octarm();
        let (obstacles, base, dt) = ([hole()], Isometry3::identity(), 0.004);
        let start = ArmState::new(&robot).unwrap();
        let mut scene = if soft {
            let compliant = crate::scene::compliant::CompliantConfig::default();
            Scene::compliant(&obstacles, &[], &[], base, &robot, &start, dt, &compliant).unwrap()
        } else {
            Scene::new(&obstacles, &[], &[], base, start.chain(), &robot.body_radii(), 2, dt).unwrap()
        };
        scene.set_tunnel_model(model).unwrap();
        scene
    }

    /// The exact wall and the wall of convex pieces are the same wall: driven through the same bends into the
    /// hole's wall, the ideal arm's penetration in the two models agrees step by step to within the pieces'
    /// looseness (their 32-gon lies inside the circle by R (1 − cos(π/32)) ≈ 0.2 mm; 35 µm measured) up to 4 cm
    /// deep, deeper than thin pieces can tell, and both name the hole; the exact wall gives at most four contacts
    /// per arm body where the pieces give several times that.
    #[test]
    fn the_exact_wall_and_the_pieces_report_the_same_penetration() {
        let robot = octarm();
        let mut state = ArmState::new(&robot).unwrap();
        let (mut exact, mut pieces) = (hole_scene(false, TunnelModel::Exact), hole_scene(false, TunnelModel::Mesh));
        assert_eq!((exact.tunnel_model(), pieces.tunnel_model()), (TunnelModel::Exact, TunnelModel::Mesh));
        let mut touched = 0;
        let count = |scene: &Scene| -> usize {
            let links: Vec<_> = scene.links.iter().map(|l| l.collider).collect();
            links
                .iter()
                .flat_map(|&c| scene.world.narrow_phase.contact_pairs_with(c))
                .flat_map(|pair| pair.manifolds().iter().map(|m| m.points.len()))
                .sum()
        };
        let (mut contacts_exact, mut contacts_pieces) = (0, 0);
        for (k, shapes) in bends_into_the_hole(&robot).iter().enumerate() {
            state.set_shapes(&robot, shapes).unwrap();
            let (a, b) = (exact.step(state.chain()), pieces.step(state.chain()));
            // A piece is a few millimetres thick: past ~4.5 cm into the wall a body has gone through its pieces,
            // whose contact then measures less, while the exact wall's is the depth into the passage's solid.
            if b.penetration < 0.04 {
                assert!((a.penetration - b.penetration).abs() <= 3e-4, "step {k}: exact {a:?}, pieces {b:?}");
            } else {
                assert!(a.penetration >= b.penetration, "step {k}: exact {a:?}, pieces {b:?}");
            }
            assert_eq!(a.penetrated.is_some(), b.penetrated.is_some(), "step {k}: exact {a:?}, pieces {b:?}");
            if a.penetration > 0.0 {
                touched += 1;
                assert_eq!(a.penetrated, Some(0));
            }
            contacts_exact += count(&exact);
            contacts_pieces += count(&pieces);
        }
        assert!(touched > 10, "the arm goes into the wall ({touched} steps)");
        assert!(3 * contacts_exact < contacts_pieces, "contacts: exact {contacts_exact}, pieces {contacts_pieces}");
    }

    /// The compliant arm commanded into the exact wall, a little more each step and round every way, is pushed back
    /// by it: contacts come and go on every body (rapier's solver keeps its references to them), the wall bears a
    /// force, and no body sinks into it by more than a couple of millimetres.
    #[test]
    fn the_compliant_arm_is_held_by_the_exact_wall() {
        let robot = octarm();
        let mut state = ArmState::new(&robot).unwrap();
        let mut scene = hole_scene(true, TunnelModel::Exact);
        let (mut deepest, mut pushed) = (0.0_f64, 0);
        for shapes in bends_into_the_hole(&robot) {
            state.set_shapes(&robot, &shapes).unwrap();
            for _ in 0..25 {
                let report = scene.step(state.chain());
                deepest = deepest.max(report.penetration);
                pushed += usize::from(scene.contact_forces().obstacles[0] > 0.0);
            }
        }
        assert!(pushed > 100, "the wall pushes back ({pushed} steps)");
        assert!(deepest < 0.003, "deepest penetration {deepest} m");
    }

    /// Culling the far pairs of arm and passage wall pieces changes nothing the physics computes: with the arm of
    /// [`bends_into_the_hole`], the ideal and the compliant arm's penetration, penetrated obstacle, segment and
    /// obstacle forces are the same, step by step, with the cull on and off, while the cull skips a quarter and
    /// more of the pairs the broad phase found even in this tight hole.
    #[test]
    fn culling_far_wall_pairs_changes_nothing_the_physics_computes() {
        let robot = octarm();
        let mut state = ArmState::new(&robot).unwrap();
        let bends = bends_into_the_hole(&robot);
        for soft in [false, true] {
            let (mut on, mut off) = (hole_scene(soft, TunnelModel::Mesh), hole_scene(soft, TunnelModel::Mesh));
            assert!(on.culling, "a scene with wall pieces culls");
            off.set_wall_culling(false);
            let mut touched = 0;
            for (k, shapes) in bends.iter().enumerate() {
                state.set_shapes(&robot, shapes).unwrap();
                let (a, b) = (on.step(state.chain()), off.step(state.chain()));
                assert_eq!(a.penetrated, b.penetrated, "soft {soft}, step {k}");
                assert!((a.penetration - b.penetration).abs() <= 1e-12, "soft {soft}, step {k}: {a:?} {b:?}");
                let (fa, fb) = (on.contact_forces(), off.contact_forces());
                for (x, y) in fa.segments.iter().chain(&fa.obstacles).zip(fb.segments.iter().chain(&fb.obstacles)) {
                    assert!((x - y).abs() <= 1e-9 * (1.0 + y.abs()), "soft {soft}, step {k}: {x} {y}");
                }
                touched += usize::from(b.penetration > 0.0 || fb.obstacles[0] > 0.0);
            }
            assert!(touched > 5, "soft {soft}: the arm reaches the wall ({touched} steps)");
            let [offered, dropped] = on.cull.counts.each_ref().map(|c| c.load(std::sync::atomic::Ordering::Relaxed));
            // In this tight hole (2 mm of room) most pairs are near; a quarter is still far.
            assert!(4 * dropped > offered, "soft {soft}: {dropped} of {offered} wall pairs culled");
        }
    }

    /// What the run reads back from the scene is the pose the object was given, for every shape and rotation: before
    /// the first step, and after one step of free fall (which moves it straight down without turning it).
    #[test]
    fn object_pose_round_trips_every_shape_and_rotation() {
        for shape in object_shapes() {
            for rotation in rotations() {
                let pose = Isometry3::from_parts(Translation3::new(0.3, -0.2, 0.5), rotation);
                let mut scene = scene(&[object(shape.clone(), pose)], 0.004);
                let got = scene.object_pose(0);
                let (dp, da) =
                    ((got.translation.vector - pose.translation.vector).norm(), got.rotation.angle_to(&pose.rotation));
                assert!(
                    dp < 1e-12 && da < 1e-12,
                    "{} at {rotation:?}: read back {got:?} ({dp} m, {da} rad)",
                    shape.kind()
                );
                let robot = octarm();
                let state = ArmState::new(&robot).unwrap();
                scene.step(state.chain());
                let got = scene.object_pose(0);
                let d = got.translation.vector - pose.translation.vector;
                assert!(d.xy().norm() < 1e-9 && d.z < 0.0, "{} at {rotation:?}: fell by {d:?}", shape.kind());
                assert!(got.rotation.angle_to(&pose.rotation) < 1e-9, "{} at {rotation:?}: turned", shape.kind());
            }
        }
    }

    /// Asserts that `collider` (physics) and `seen` (the controller's geometry) are the same solid: signed
    /// distances from 40 points on a sphere of 0.15 m around the pose's origin agree.
    fn assert_same_solid(query: &mut ProximityQuery, collider: &Collider, seen: Obstacle, what: &str) {
        let centre = seen.pose.translation.vector;
        let inverse = seen.pose.inverse();
        let entry = ObstacleEntry::new(seen).unwrap();
        for k in 0..40 {
            // Spread by the golden angle.
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / 40.0;
            let a = k as f64 * 2.399_963;
            let dir = Vector3::new((1.0 - z * z).sqrt() * a.cos(), (1.0 - z * z).sqrt() * a.sin(), z);
            let p = centre + 0.15 * dir;
            let physics = collider.shape().distance_to_point(collider.position(), to_glam(&p), true);
            let core = query.capsule(&p, &p, 0.0, &entry, 1.0).map(|c| c.distance).unwrap();
            let local = (inverse * Point3::from(p)).coords;
            assert!((physics - core).abs() < 1e-6, "{what}, point {local:?}: physics {physics} m, controller {core} m");
        }
    }

    /// The object the controller is given at the scene's pose (the core's query geometry) is the physics' collider.
    #[test]
    fn the_controller_sees_the_object_where_the_physics_has_it() {
        let mut query = ProximityQuery::new();
        for shape in object_shapes() {
            for rotation in rotations() {
                let pose = Isometry3::from_parts(Translation3::new(0.3, -0.2, 0.5), rotation);
                let scene = scene(&[object(shape.clone(), pose)], 0.004);
                let seen = Obstacle { name: "o".into(), shape: shape.clone(), pose: scene.object_pose(0) };
                let collider = &scene.world.colliders[scene.objects[0].1];
                assert_same_solid(&mut query, collider, seen, &format!("{} at {rotation:?}", shape.kind()));
            }
        }
    }

    /// Obstacles too, fixed and moving (moved by [`Scene::set_obstacle_pose`]), with the tunnel-free obstacle
    /// shapes an object cannot have (a closed triangle mesh: a tetrahedron).
    #[test]
    fn fixed_and_moving_obstacles_are_where_the_controller_has_them() {
        let mut query = ProximityQuery::new();
        let tetra = ObstacleShape::TriMesh {
            vertices: vec![
                Vector3::zeros(),
                Vector3::new(0.1, 0.0, 0.0),
                Vector3::new(0.0, 0.08, 0.0),
                Vector3::new(0.0, 0.0, 0.12),
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        let robot = octarm();
        let state = ArmState::new(&robot).unwrap();
        let base = Isometry3::translation(10.0, 0.0, 0.0);
        let moved =
            Isometry3::from_parts(Translation3::new(-0.4, 0.1, 0.2), UnitQuaternion::from_euler_angles(0.5, 0.2, -1.0));
        for shape in object_shapes().into_iter().chain([tetra]) {
            for rotation in rotations() {
                let pose = Isometry3::from_parts(Translation3::new(0.3, -0.2, 0.5), rotation);
                let obstacles: Vec<_> =
                    ["fixed", "moving"].map(|name| Obstacle { name: name.into(), shape: shape.clone(), pose }).into();
                let mut scene =
                    Scene::new(&obstacles, &[1], &[], base, state.chain(), &robot.body_radii(), 2, 0.004).unwrap();
                scene.set_obstacle_pose(1, &moved);
                scene.step(state.chain());
                for (i, at) in [(0, pose), (1, moved)] {
                    let (&c, _) = scene.statics.iter().find(|(_, o)| **o == i).unwrap();
                    let seen = Obstacle { pose: at, ..obstacles[i].clone() };
                    let what = format!("{} obstacle {} at {rotation:?}", obstacles[i].name, shape.kind());
                    assert_same_solid(&mut query, &scene.world.colliders[c], seen, &what);
                }
            }
        }
    }

    /// The ideal arm's contact forces are real on dynamic objects: a ball resting on the horizontal arm reports
    /// its weight, on the object and on the arm's capsules, once it has come to rest.
    #[test]
    fn a_ball_resting_on_the_kinematic_arm_reports_its_weight() {
        let robot = octarm();
        let state = ArmState::new(&robot).unwrap();
        let base = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
        );
        let r = robot.sections[0].body_radius;
        let ball = object(ObstacleShape::Sphere { radius: 0.04 }, Isometry3::translation(0.15, 0.0, 1.0 + r + 0.041));
        let mut scene = Scene::new(&[], &[], &[ball], base, state.chain(), &robot.body_radii(), 2, 0.004).unwrap();
        for _ in 0..250 {
            scene.step(state.chain());
        }
        let weight = 0.3 * 9.81;
        let on_ball = scene.contact_forces().objects[0];
        assert!((on_ball / weight - 1.0).abs() < 0.05, "force on the ball {on_ball} N, weight {weight} N");
        assert!((scene.contact_forces().object_total() - on_ball).abs() < 1e-12);
        let on_arm: f64 = scene.contact_forces().segments.iter().sum();
        assert!((on_arm / on_ball - 1.0).abs() < 1e-9, "capsules {on_arm} N, ball {on_ball} N");
    }
}
