//! Collision constraints: which backbone capsules are near which obstacles this tick, and their velocity-damper
//! rows.
//!
//! For a capsule–obstacle pair at signed distance d < d_influence, with a the closest point on the capsule's axis,
//! n the unit direction that increases d, and J_a the linear Jacobian of the backbone point at a:
//!
//! ```text
//! −nᵀ J_a diag(r) x ≤ min(v_reach (d − d_safe)/(d_influence − d_safe), γ (d − d_safe)/dt)   when d ≥ d_safe
//! −nᵀ J_a diag(r) x ≤ −min(γ (d_safe − d)/dt, v_rec)                                        when d < d_safe
//! ```
//!
//! ([`super::ingredient::damper_bound`]): the classical velocity damper (approach speed falling linearly to zero at
//! d_safe, v_reach the fastest approach the rates allow) capped by Drake's per-tick form (the next tick closes at
//! most the fraction γ of the remaining margin, d + dt·nᵀJ_a u ≥ d_safe + (1 − γ)(d − d_safe)); inside d_safe a
//! bounded separation speed is demanded. An obstacle moving at v_o (given with
//! [`crate::world::ObstacleSet::set_motion`]) closes the gap by nᵀv_o by itself, which is subtracted from the bound.
//!
//! With sensors in the loop ([`super::sensing`]) the capsules are the *estimated* backbone's (the model's, moved by
//! the sensed offsets) and d_safe grows by the estimate's margin; the Jacobians stay the model's.
//!
//! An obstacle the arm may touch ([`crate::world::ContactBound`]: the object being wrapped, a tunnel wall) keeps
//! no clearance. Its contact force is estimated from the model, F̂ = k·max(0, −d) with d the *commanded* (model)
//! shape's signed distance and k the contact stiffness (the bound's, else the arm's lateral stiffness at the
//! point, [`crate::robot::Robot::lateral_stiffness`], else `contact_stiffness`), and bounded by the same damper
//! with d_safe = −F_max / k: the commanded penetration stays at most F_max / k.
//!
//! The obstacles are read through [`ObstacleSource`] (an [`crate::world::ObstacleSet`] finds them through its broad
//! phase) before the exact query; a point cloud gives each capsule its few nearest points, spread apart
//! ([`crate::world::PointCloud::nearest`]), each a pair like an obstacle's (index: the set's obstacles, then its
//! clouds). If more pairs are near than the solver picked has rows left, the closest are kept
//! ([`RowCapacity::Budgeted`]).

use nalgebra::{Matrix6xX, Vector3};

use super::MAX_ACTUATORS;
use super::config::CollisionConfig;
use super::ingredient::{Clearance, Constraint, ConstraintKind, RowCapacity, Rows, TickContext, damper_bound};
use super::sensing::Estimate;
use crate::kinematics::{BackbonePoint, Capsule, backbone};
use crate::robot::{ArmState, Robot};
use crate::world::obstacle::may_be_near;
use crate::world::{
    Aabb3, ContactBound, ObstacleEntry, ObstacleSet, ObstacleSource, PointCloud, Proximity, ProximityQuery,
};

/// Most obstacles of a set one walk of its broad phase lists for the whole arm; beyond, each capsule walks it.
pub const CANDIDATES: usize = 4096;

/// One nearby pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearPair {
    /// Signed distance, m.
    pub distance: f64,
    /// The backbone point closest to the obstacle.
    pub at: BackbonePoint,
    /// Its position, base frame.
    pub point: Vector3<f64>,
    /// Unit direction increasing the distance.
    pub normal: Vector3<f64>,
    /// Index of the obstacle in the set.
    pub obstacle: usize,
    /// The obstacle's approach speed along the normal, nᵀ v_o (positive: toward the arm), m/s.
    pub approach: f64,
    /// If the arm may touch the obstacle: how hard (the distance is then the model's, not the estimate's).
    pub contact: Option<ContactBound>,
    /// The least distance the pair must keep, m (set in the prepare stage): the safe distance plus the estimate's
    /// margin, or for a touchable obstacle minus the penetration its force bound allows.
    pub keep: f64,
}

impl NearPair {
    /// The pair of capsule `cap` and obstacle `obstacle` at proximity `p` (its least distance set later).
    fn new(cap: &Capsule, p: &Proximity, obstacle: usize, approach: f64, contact: Option<ContactBound>) -> Self {
        let fraction = cap.start.fraction + p.t * (cap.end.fraction - cap.start.fraction);
        NearPair {
            distance: p.distance,
            at: BackbonePoint { section: cap.section, fraction },
            point: p.arm_point,
            normal: p.normal,
            obstacle,
            approach,
            contact,
            keep: 0.0,
        }
    }
}

/// The collision constraint ingredient: buffers and scratch for the collision stage, allocated once.
pub struct Collisions {
    radii: Vec<f64>,
    /// The estimated backbone's capsules (the model's without sensors), and the model's when they differ.
    capsules: Vec<Capsule>,
    model_capsules: Vec<Capsule>,
    shifted: bool,
    /// Added to the safe distance this tick (the estimate's margin), m.
    margin: f64,
    lengths: Vec<f64>,
    pairs: Vec<NearPair>,
    capacity: usize,
    /// The obstacles of a set found near the whole arm this tick (at most [`CANDIDATES`]).
    candidates: Vec<u32>,
    query: ProximityQuery,
    jacobian: Matrix6xX<f64>,
    /// Smallest signed clearance among the pairs queried this tick (∞ if none within the influence distance).
    pub min_clearance: f64,
    /// Number of pairs within the influence distance this tick (may exceed the rows used).
    pub near: usize,
    /// Exact proximity queries run this tick.
    pub queries: usize,
    /// Fastest approach of a near obstacle toward the arm this tick, m/s (0 if none moves closer).
    pub max_approach: f64,
    /// Largest contact force the model predicts on an obstacle the arm may touch this tick, N (0 if none).
    pub contact_force: f64,
}

impl Collisions {
    /// Buffers for `robot` (its sections and body radii) and at most `capacity` pairs and rows.
    pub fn new(robot: &Robot, cfg: &CollisionConfig, capacity: usize) -> Self {
        let sections = robot.section_count();
        Collisions {
            radii: robot.body_radii(),
            capsules: Vec::with_capacity(sections * cfg.capsules_per_section),
            model_capsules: Vec::with_capacity(sections * cfg.capsules_per_section),
            shifted: false,
            margin: 0.0,
            lengths: vec![0.0; sections],
            pairs: Vec::with_capacity(capacity),
            capacity,
            candidates: Vec::with_capacity(CANDIDATES),
            query: ProximityQuery::new(),
            jacobian: Matrix6xX::zeros(3 * sections),
            min_clearance: f64::INFINITY,
            near: 0,
            queries: 0,
            max_approach: 0.0,
            contact_force: 0.0,
        }
    }

    /// The capsules of the last tick.
    pub fn capsules(&self) -> &[Capsule] {
        &self.capsules
    }

    /// The pairs kept for rows this tick, in no particular order.
    pub fn pairs(&self) -> &[NearPair] {
        &self.pairs
    }

    /// Finds the nearby pairs at the current state (the backbone as `estimate` has it), keeping the `capacity`
    /// closest.
    pub fn gather(
        &mut self,
        state: &ArmState,
        obstacles: &dyn ObstacleSource,
        cfg: &CollisionConfig,
        estimate: &Estimate,
    ) {
        backbone::capsules(state.chain(), &self.radii, cfg.capsules_per_section, &mut self.capsules);
        self.shifted = !estimate.is_model();
        self.margin = estimate.margin();
        if self.shifted {
            self.model_capsules.clone_from(&self.capsules);
            for cap in &mut self.capsules {
                cap.a += estimate.offset(cap.start.section as f64 + cap.start.fraction);
                cap.b += estimate.offset(cap.end.section as f64 + cap.end.fraction);
            }
        }
        self.pairs.clear();
        self.contact_force = 0.0;
        self.min_clearance = f64::INFINITY;
        self.near = 0;
        self.queries = 0;
        self.max_approach = 0.0;
        if obstacles.is_empty() {
            return;
        }
        // An obstacle set is walked once for the whole arm, and each capsule tests only what that walk found (a
        // dozen walks of the tree cost more than one when the set is large); if more are found than the list
        // holds, each capsule walks the tree itself. Any other source is asked through its trait object.
        match obstacles.as_set() {
            Some(set) => {
                let arm = self.capsules.iter().chain(if self.shifted { &self.model_capsules[..] } else { &[] }).fold(
                    (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
                    |(lo, hi), c| {
                        (lo.inf(&c.a.inf(&c.b).add_scalar(-c.radius)), hi.sup(&c.a.sup(&c.b).add_scalar(c.radius)))
                    },
                );
                let mut listed = std::mem::take(&mut self.candidates);
                listed.clear();
                let mut overflow = false;
                set.each_near(&arm, cfg.influence_distance, |i, _| {
                    if listed.len() < listed.capacity() {
                        listed.push(i as u32);
                    } else {
                        overflow = true;
                    }
                });
                if overflow {
                    self.query_candidates(set, cfg);
                } else {
                    self.query_candidates(&Listed { set, listed: &listed }, cfg);
                }
                self.candidates = listed;
            }
            None => self.query_candidates(obstacles, cfg),
        }
        self.query_clouds(obstacles.clouds(), obstacles.len(), cfg);
    }

    /// The nearest points of each cloud to each (estimated) capsule; cloud `c`'s pairs have obstacle index
    /// `first + c`.
    fn query_clouds(&mut self, clouds: &[PointCloud], first: usize, cfg: &CollisionConfig) {
        let Collisions { capsules, pairs, capacity, min_clearance, near, queries, .. } = self;
        for (c, cloud) in clouds.iter().enumerate() {
            for cap in capsules.iter() {
                *queries += 1;
                cloud.nearest(&cap.a, &cap.b, cap.radius, cfg.influence_distance, |_, p| {
                    *near += 1;
                    *min_clearance = min_clearance.min(p.distance);
                    let pair = NearPair::new(cap, &p, first + c, 0.0, None);
                    keep_closest(pairs, *capacity, pair);
                });
            }
        }
    }

    /// The exact query of every candidate the source reports near each capsule.
    fn query_candidates<C: Candidates + ?Sized>(&mut self, obstacles: &C, cfg: &CollisionConfig) {
        let Collisions {
            capsules, model_capsules, shifted, pairs, capacity, query, min_clearance, near, queries, ..
        } = self;
        let max_approach = &mut self.max_approach;
        for (i, estimated) in capsules.iter().enumerate() {
            let model = if *shifted { &model_capsules[i] } else { estimated };
            let bounds = |c: &Capsule| (c.a.inf(&c.b).add_scalar(-c.radius), c.a.sup(&c.b).add_scalar(c.radius));
            let (e, m) = (bounds(estimated), bounds(model));
            let box_ = (e.0.inf(&m.0), e.1.sup(&m.1));
            obstacles.each(&box_, cfg.influence_distance, |index, entry| {
                *queries += 1;
                // A touchable obstacle is measured against the commanded shape (its force is the model's).
                let contact = entry.contact();
                let cap = if contact.is_some() { model } else { estimated };
                let Some(p) = query.capsule(&cap.a, &cap.b, cap.radius, entry, cfg.influence_distance) else {
                    return;
                };
                *near += 1;
                if contact.is_none() {
                    *min_clearance = min_clearance.min(p.distance);
                }
                let pair = NearPair::new(cap, &p, index, p.normal.dot(&entry.velocity), contact);
                *max_approach = max_approach.max(pair.approach);
                keep_closest(pairs, *capacity, pair);
            });
        }
    }

    /// The contact stiffness of a touchable pair, N/m: the bound's, else the arm's lateral stiffness at the point,
    /// else the configured default.
    fn stiffness(&self, robot: &Robot, pair: &NearPair, bound: &ContactBound, cfg: &CollisionConfig) -> f64 {
        bound.stiffness.or_else(|| robot.lateral_stiffness(&self.lengths, pair.at)).unwrap_or(cfg.contact_stiffness)
    }

    /// The least distance a pair must keep, m: the safe distance and the estimate's margin, or for an obstacle the
    /// arm may touch minus the penetration its force bound allows. Also returns the contact force the model
    /// predicts for it, N.
    fn keep(&self, robot: &Robot, pair: &NearPair, cfg: &CollisionConfig) -> (f64, f64) {
        match &pair.contact {
            None => (cfg.safe_distance + self.margin, 0.0),
            Some(bound) => {
                let k = self.stiffness(robot, pair, bound, cfg);
                (-bound.max_force / k, k * (-pair.distance).max(0.0))
            }
        }
    }

    /// Each kept pair's least distance, and the contact force the model predicts on the touchable obstacles, N
    /// (their largest): at the end of the prepare stage, so that [`Constraint::clearance`], which the controller
    /// reads then, reports it.
    fn predict(&mut self, robot: &Robot, state: &ArmState, cfg: &CollisionConfig) {
        for (l, shape) in self.lengths.iter_mut().zip(state.shapes()) {
            *l = shape.s;
        }
        self.contact_force = 0.0;
        // Moved out (no copy), so that `keep` can read the rest.
        let mut pairs = std::mem::take(&mut self.pairs);
        for pair in &mut pairs {
            let (keep, force) = self.keep(robot, pair, cfg);
            pair.keep = keep;
            self.contact_force = self.contact_force.max(force);
        }
        self.pairs = pairs;
    }

    /// Writes the rows of the kept pairs that can bind, most urgent (smallest gap) first, until `rows` is full
    /// (after [`Collisions::gather`] and the prediction of the prepare stage).
    pub fn rows(&mut self, ctx: &mut TickContext, rows: &mut Rows) {
        let (scale, dt, cfg) = (ctx.scale, ctx.dt, &ctx.config.collision);
        let state = &mut *ctx.state;
        let m = scale.len();
        // Ties are broken by obstacle and backbone point, so that the rows do not depend on the order a source
        // reports its obstacles in.
        self.pairs.sort_unstable_by(|a, b| {
            (a.distance - a.keep)
                .total_cmp(&(b.distance - b.keep))
                .then(a.obstacle.cmp(&b.obstacle))
                .then(a.at.section.cmp(&b.at.section))
                .then(a.at.fraction.total_cmp(&b.at.fraction))
        });
        for pair in &self.pairs {
            if rows.is_full() {
                break;
            }
            let keep = pair.keep;
            state.point_jacobian(pair.at, &mut self.jacobian);
            let mut a = [0.0; MAX_ACTUATORS];
            for (j, v) in a.iter_mut().enumerate().take(m) {
                let col = self.jacobian.fixed_view::<3, 1>(0, j);
                *v = -pair.normal.dot(&col) * scale[j];
            }
            let gap = pair.distance - keep;
            let margin = (cfg.influence_distance - keep).max(f64::EPSILON);
            // A moving obstacle closes the gap at nᵀv_o by itself: the arm must make up for it.
            let approach = pair.approach;
            rows.push(&a[..m], |reach| {
                damper_bound(gap, reach, margin, cfg.gain, dt, cfg.max_recovery_speed) - approach
            });
        }
    }
}

/// Adds a pair, or if `pairs` holds `capacity` already, puts it in place of the farthest if it is nearer.
fn keep_closest(pairs: &mut Vec<NearPair>, capacity: usize, pair: NearPair) {
    if pairs.len() < capacity {
        pairs.push(pair);
    } else if let Some((worst, far)) = pairs.iter().enumerate().max_by(|a, b| a.1.distance.total_cmp(&b.1.distance))
        && pair.distance < far.distance
    {
        pairs[worst] = pair;
    }
}

/// How the collision stage asks for candidates: statically for an [`ObstacleSet`], through the trait object for
/// any other source.
trait Candidates {
    fn each(&self, aabb: &Aabb3, margin: f64, visit: impl FnMut(usize, &ObstacleEntry));
}

impl Candidates for ObstacleSet {
    #[inline]
    fn each(&self, aabb: &Aabb3, margin: f64, visit: impl FnMut(usize, &ObstacleEntry)) {
        self.each_near(aabb, margin, visit);
    }
}

/// The obstacles of a set that one walk of its broad phase found near the whole arm.
struct Listed<'a> {
    set: &'a ObstacleSet,
    listed: &'a [u32],
}

impl Candidates for Listed<'_> {
    #[inline]
    fn each(&self, aabb: &Aabb3, margin: f64, mut visit: impl FnMut(usize, &ObstacleEntry)) {
        let entries = self.set.entries();
        for &i in self.listed {
            let entry = &entries[i as usize];
            if may_be_near(aabb, &entry.aabb(), margin) {
                visit(i as usize, entry);
            }
        }
    }
}

impl Candidates for dyn ObstacleSource + '_ {
    fn each(&self, aabb: &Aabb3, margin: f64, mut visit: impl FnMut(usize, &ObstacleEntry)) {
        self.near(aabb, margin, &mut visit);
    }
}

impl Constraint for Collisions {
    fn name(&self) -> &'static str {
        "collisions"
    }

    fn capacity(&self) -> RowCapacity {
        RowCapacity::Budgeted(self.capacity)
    }

    fn kind(&self) -> ConstraintKind {
        ConstraintKind::Collision
    }

    fn prepare(&mut self, ctx: &mut TickContext) {
        self.gather(ctx.state, ctx.obstacles, &ctx.config.collision, ctx.estimate);
        self.predict(ctx.robot, ctx.state, &ctx.config.collision);
    }

    fn clearance(&self) -> Option<Clearance> {
        Some(Clearance {
            min_clearance: self.min_clearance,
            near: self.near,
            queries: self.queries,
            max_approach: self.max_approach,
            contact_force: self.contact_force,
        })
    }

    fn write(&mut self, ctx: &mut TickContext, rows: &mut Rows) {
        self.rows(ctx, rows);
    }
}
