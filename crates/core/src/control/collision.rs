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
//! The obstacles are read through [`ObstacleSource`] (an [`crate::world::ObstacleSet`] prunes them by bounding boxes,
//! a broad phase or a point cloud may do better) before the exact query; if more pairs are near than the solver
//! picked has rows left, the closest are kept ([`RowCapacity::Budgeted`]).

use nalgebra::{Matrix6xX, Vector3};

use super::MAX_ACTUATORS;
use super::config::CollisionConfig;
use super::ingredient::{Clearance, Constraint, ConstraintKind, RowCapacity, Rows, TickContext, damper_bound};
use crate::kinematics::{BackbonePoint, Capsule, backbone};
use crate::robot::{ArmState, Robot};
use crate::world::{Aabb3, ObstacleEntry, ObstacleSet, ObstacleSource, ProximityQuery};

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
}

/// The collision constraint ingredient: buffers and scratch for the collision stage, allocated once.
pub struct Collisions {
    radii: Vec<f64>,
    capsules: Vec<Capsule>,
    pairs: Vec<NearPair>,
    capacity: usize,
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
}

impl Collisions {
    /// Buffers for `robot` (its sections and body radii) and at most `capacity` pairs and rows.
    pub fn new(robot: &Robot, cfg: &CollisionConfig, capacity: usize) -> Self {
        let sections = robot.section_count();
        Collisions {
            radii: robot.body_radii(),
            capsules: Vec::with_capacity(sections * cfg.capsules_per_section),
            pairs: Vec::with_capacity(capacity),
            capacity,
            query: ProximityQuery::new(),
            jacobian: Matrix6xX::zeros(3 * sections),
            min_clearance: f64::INFINITY,
            near: 0,
            queries: 0,
            max_approach: 0.0,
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

    /// Finds the nearby pairs at the current state, keeping the `capacity` closest.
    pub fn gather(&mut self, state: &ArmState, obstacles: &dyn ObstacleSource, cfg: &CollisionConfig) {
        backbone::capsules(state.chain(), &self.radii, cfg.capsules_per_section, &mut self.capsules);
        self.pairs.clear();
        self.min_clearance = f64::INFINITY;
        self.near = 0;
        self.queries = 0;
        self.max_approach = 0.0;
        if obstacles.is_empty() {
            return;
        }
        // An obstacle set's bounding-box test runs inline; any other source is asked through its trait object.
        match obstacles.as_set() {
            Some(set) => self.query_candidates(set, cfg),
            None => self.query_candidates(obstacles, cfg),
        }
    }

    /// The exact query of every candidate the source reports near each capsule.
    fn query_candidates<C: Candidates + ?Sized>(&mut self, obstacles: &C, cfg: &CollisionConfig) {
        let Collisions { capsules, pairs, capacity, query, min_clearance, near, queries, max_approach, .. } = self;
        for cap in capsules.iter() {
            let box_ = (cap.a.inf(&cap.b).add_scalar(-cap.radius), cap.a.sup(&cap.b).add_scalar(cap.radius));
            obstacles.each(&box_, cfg.influence_distance, |index, entry| {
                *queries += 1;
                let Some(p) = query.capsule(&cap.a, &cap.b, cap.radius, entry, cfg.influence_distance) else {
                    return;
                };
                *near += 1;
                *min_clearance = min_clearance.min(p.distance);
                let fraction = cap.start.fraction + p.t * (cap.end.fraction - cap.start.fraction);
                let pair = NearPair {
                    distance: p.distance,
                    at: BackbonePoint { section: cap.section, fraction },
                    point: p.arm_point,
                    normal: p.normal,
                    obstacle: index,
                    approach: p.normal.dot(&entry.velocity),
                };
                *max_approach = max_approach.max(pair.approach);
                if pairs.len() < *capacity {
                    pairs.push(pair);
                } else if let Some((worst, far)) =
                    pairs.iter().enumerate().max_by(|a, b| a.1.distance.total_cmp(&b.1.distance))
                    && pair.distance < far.distance
                {
                    pairs[worst] = pair;
                }
            });
        }
    }

    /// Writes the rows of the kept pairs that can bind, closest first, until `rows` is full.
    pub fn rows(&mut self, state: &mut ArmState, scale: &[f64], dt: f64, cfg: &CollisionConfig, rows: &mut Rows) {
        let m = scale.len();
        self.pairs.sort_unstable_by(|a, b| a.distance.total_cmp(&b.distance));
        for pair in &self.pairs {
            if rows.is_full() {
                break;
            }
            state.point_jacobian(pair.at, &mut self.jacobian);
            let mut a = [0.0; MAX_ACTUATORS];
            for (j, v) in a.iter_mut().enumerate().take(m) {
                let col = self.jacobian.fixed_view::<3, 1>(0, j);
                *v = -pair.normal.dot(&col) * scale[j];
            }
            let gap = pair.distance - cfg.safe_distance;
            let margin = cfg.influence_distance - cfg.safe_distance;
            // A moving obstacle closes the gap at nᵀv_o by itself: the arm must make up for it.
            let approach = pair.approach;
            rows.push(&a[..m], |reach| {
                damper_bound(gap, reach, margin, cfg.gain, dt, cfg.max_recovery_speed) - approach
            });
        }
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
        self.gather(ctx.state, ctx.obstacles, &ctx.config.collision);
    }

    fn clearance(&self) -> Option<Clearance> {
        Some(Clearance {
            min_clearance: self.min_clearance,
            near: self.near,
            queries: self.queries,
            max_approach: self.max_approach,
        })
    }

    fn write(&mut self, ctx: &mut TickContext, rows: &mut Rows) {
        self.rows(ctx.state, ctx.scale, ctx.dt, &ctx.config.collision, rows);
    }
}
