//! The broad phase of an [`super::ObstacleSet`]: a bounding-volume hierarchy over its entries' boxes, so that the
//! collision stage's question "which obstacles may be within d of this capsule?" costs the depth of the tree plus
//! the answers, not the size of the set.
//!
//! Why our own and not parry's `Bvh`: the tick must not allocate, and the tree is queried a dozen times per tick
//! from the real-time path, so the traversal runs on a fixed stack ([`MAX_DEPTH`]); and a moved obstacle refits
//! only the boxes on its leaf's path to the root (O(depth), no allocation), which is what a set whose poses are
//! updated every tick needs. A rebuild reuses the tree's buffers, so rebuilding a set of unchanged size does not
//! allocate either.
//!
//! The tree is built top-down: each node's entries are split at the median of their box centres along the axis
//! where the centres spread most, down to leaves of at most [`LEAF_SIZE`] entries. A median split keeps the depth
//! at ⌈log₂(n / LEAF_SIZE)⌉ + 1 whatever the geometry (≤ 20 for 10⁶ obstacles), so the fixed stack cannot overflow.
//! Refitting keeps every box exact but not the tree's quality: after obstacles have moved far, [`Bvh::rebuild`]
//! restores it.

use nalgebra::Vector3;

use super::obstacle::{Aabb3, may_be_near};

/// Most entries in a leaf.
pub const LEAF_SIZE: usize = 4;

/// Depth the traversal stack holds: far beyond a median-split tree's ⌈log₂(n / LEAF_SIZE)⌉ + 1 for any set the
/// obstacle set accepts.
pub const MAX_DEPTH: usize = 64;

const NONE: u32 = u32::MAX;

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    /// Leaf: first position in `order`; inner node: index of the left child (the right is the next node).
    first: u32,
    /// Leaf: number of entries (≥ 1); inner node: 0.
    count: u32,
    parent: u32,
}

/// A bounding-volume hierarchy over a list of boxes (entry `i`'s box is `boxes[i]`), built once and refitted as
/// boxes move.
#[derive(Clone, Debug, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    /// Entry indices in leaf order.
    order: Vec<u32>,
    /// Entry → the leaf that holds it.
    leaf_of: Vec<u32>,
    /// Each entry's box centre (scratch of a build, kept for the next).
    centres: Vec<Vector3<f64>>,
}

fn centre(b: &Aabb3) -> Vector3<f64> {
    0.5 * (b.0 + b.1)
}

impl Bvh {
    /// A tree over `boxes` (this allocates; see [`Bvh::rebuild`]).
    pub fn new(boxes: &[Aabb3]) -> Self {
        let mut bvh = Bvh::default();
        bvh.rebuild(boxes);
        bvh
    }

    /// Number of entries the tree holds.
    pub fn len(&self) -> usize {
        self.leaf_of.len()
    }

    /// True if it holds none.
    pub fn is_empty(&self) -> bool {
        self.leaf_of.is_empty()
    }

    /// Depth of the tree (1 for a single leaf, 0 if empty).
    pub fn depth(&self) -> usize {
        let mut deepest = 0;
        for (i, n) in self.nodes.iter().enumerate() {
            if n.count > 0 {
                let (mut d, mut k) = (1, i as u32);
                while self.nodes[k as usize].parent != NONE {
                    k = self.nodes[k as usize].parent;
                    d += 1;
                }
                deepest = deepest.max(d);
            }
        }
        deepest
    }

    /// Builds the tree again over `boxes` (a new list, or the same after large moves). Reuses the buffers: no
    /// allocation if there are no more boxes than at the last build.
    pub fn rebuild(&mut self, boxes: &[Aabb3]) {
        let n = boxes.len();
        self.nodes.clear();
        self.order.clear();
        self.order.extend(0..n as u32);
        self.leaf_of.clear();
        self.leaf_of.resize(n, NONE);
        self.centres.clear();
        self.centres.extend(boxes.iter().map(centre));
        if n == 0 {
            return;
        }
        self.nodes.reserve(2 * n.div_ceil(LEAF_SIZE));
        self.nodes.push(Node { lo: Vector3::zeros(), hi: Vector3::zeros(), first: 0, count: 0, parent: NONE });
        self.split(boxes, 0, 0, n);
    }

    /// Makes node `node` hold `order[start..end]`: a leaf, or an inner node whose children split the range at the
    /// median centre along the widest axis of the centres.
    fn split(&mut self, boxes: &[Aabb3], node: usize, start: usize, end: usize) {
        let (lo, hi) = self.order[start..end].iter().fold(
            (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), &i| {
                let b = &boxes[i as usize];
                (lo.inf(&b.0), hi.sup(&b.1))
            },
        );
        self.nodes[node].lo = lo;
        self.nodes[node].hi = hi;
        if end - start <= LEAF_SIZE {
            self.nodes[node].first = start as u32;
            self.nodes[node].count = (end - start) as u32;
            for &i in &self.order[start..end] {
                self.leaf_of[i as usize] = node as u32;
            }
            return;
        }
        let centres = &self.centres;
        let (clo, chi) =
            self.order[start..end].iter().fold((Vector3::repeat(f64::INFINITY), -Vector3::repeat(f64::INFINITY)), {
                |(lo, hi), &i| {
                    let c = &centres[i as usize];
                    (lo.inf(c), hi.sup(c))
                }
            });
        let spread = chi - clo;
        // NaN spreads (non-finite boxes cannot be entered, but be safe) split along x.
        let axis = if spread.y > spread.x && spread.y >= spread.z {
            1
        } else if spread.z > spread.x && spread.z > spread.y {
            2
        } else {
            0
        };
        let mid = start + (end - start) / 2;
        // Ties by index, so the tree is the same for the same boxes.
        self.order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
            centres[a as usize][axis].total_cmp(&centres[b as usize][axis]).then(a.cmp(&b))
        });
        let left = self.nodes.len();
        for _ in 0..2 {
            self.nodes.push(Node {
                lo: Vector3::zeros(),
                hi: Vector3::zeros(),
                first: 0,
                count: 0,
                parent: node as u32,
            });
        }
        self.nodes[node].first = left as u32;
        self.nodes[node].count = 0;
        self.split(boxes, left, start, mid);
        self.split(boxes, left + 1, mid, end);
    }

    /// Entry `i`'s box is now `boxes[i]`: refits the boxes from its leaf to the root (no allocation).
    pub fn refit(&mut self, boxes: &[Aabb3], i: usize) {
        let Some(&leaf) = self.leaf_of.get(i) else { return };
        let mut k = leaf;
        loop {
            let node = self.nodes[k as usize];
            let (lo, hi) = if node.count > 0 {
                let range = node.first as usize..(node.first + node.count) as usize;
                self.order[range]
                    .iter()
                    .fold((Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)), |(lo, hi), &e| {
                        (lo.inf(&boxes[e as usize].0), hi.sup(&boxes[e as usize].1))
                    })
            } else {
                let (l, r) = (&self.nodes[node.first as usize], &self.nodes[node.first as usize + 1]);
                (l.lo.inf(&r.lo), l.hi.sup(&r.hi))
            };
            let n = &mut self.nodes[k as usize];
            if n.lo == lo && n.hi == hi && k != leaf {
                // Nothing above changes either.
                return;
            }
            n.lo = lo;
            n.hi = hi;
            if node.parent == NONE {
                return;
            }
            k = node.parent;
        }
    }

    /// Calls `visit(i)` for every entry whose box (`boxes[i]`) is within `margin` of `query` — a NaN gap counts as
    /// within: the exact query decides. Runs on a fixed stack, no allocation.
    #[inline]
    pub fn each_near(&self, boxes: &[Aabb3], query: &Aabb3, margin: f64, mut visit: impl FnMut(usize)) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = [0u32; MAX_DEPTH + 1];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if !may_be_near(query, &(node.lo, node.hi), margin) {
                continue;
            }
            if node.count > 0 {
                for &i in &self.order[node.first as usize..(node.first + node.count) as usize] {
                    if may_be_near(query, &boxes[i as usize], margin) {
                        visit(i as usize);
                    }
                }
            } else {
                // Depth is bounded (median split), so two more fit.
                stack[top] = node.first + 1;
                stack[top + 1] = node.first;
                top += 2;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64 as Rng;
    use crate::world::obstacle::aabb_gap;

    fn random_boxes(rng: &mut Rng, n: usize, spread: f64) -> Vec<Aabb3> {
        (0..n)
            .map(|_| {
                let c = Vector3::new(rng.between(-spread, spread), rng.between(-spread, spread), rng.between(0.0, 1.0));
                let h = Vector3::new(rng.between(0.001, 0.1), rng.between(0.001, 0.1), rng.between(0.001, 0.3));
                (c - h, c + h)
            })
            .collect()
    }

    fn brute(boxes: &[Aabb3], q: &Aabb3, margin: f64) -> Vec<usize> {
        (0..boxes.len()).filter(|&i| aabb_gap(q, &boxes[i]) <= margin).collect()
    }

    fn tree(bvh: &Bvh, boxes: &[Aabb3], q: &Aabb3, margin: f64) -> Vec<usize> {
        let mut out = Vec::new();
        bvh.each_near(boxes, q, margin, |i| out.push(i));
        out.sort_unstable();
        out
    }

    /// The tree answers exactly what testing every box answers, for sets of every size, before and after boxes
    /// move (refit), and after a rebuild.
    #[test]
    fn answers_as_brute_force_before_and_after_moves() {
        let mut rng = Rng::new(11, 0);
        for n in [0, 1, 3, 4, 5, 17, 200, 3000] {
            let mut boxes = random_boxes(&mut rng, n, 2.0);
            let mut bvh = Bvh::new(&boxes);
            assert_eq!(bvh.len(), n);
            let queries = random_boxes(&mut rng, 40, 2.5);
            for q in &queries {
                for margin in [0.0, 0.05, 0.3] {
                    assert_eq!(tree(&bvh, &boxes, q, margin), brute(&boxes, q, margin), "n {n}");
                }
            }
            // Move a third of them far (a refit each), then ask again.
            for i in (0..n).step_by(3) {
                let shift = Vector3::new(rng.between(-3.0, 3.0), rng.between(-3.0, 3.0), 0.0);
                boxes[i] = (boxes[i].0 + shift, boxes[i].1 + shift);
                bvh.refit(&boxes, i);
            }
            for q in &queries {
                assert_eq!(tree(&bvh, &boxes, q, 0.05), brute(&boxes, q, 0.05), "n {n} after refits");
            }
            bvh.rebuild(&boxes);
            for q in &queries {
                assert_eq!(tree(&bvh, &boxes, q, 0.05), brute(&boxes, q, 0.05), "n {n} after rebuild");
            }
        }
    }

    /// The median split bounds the depth by ⌈log₂(n / LEAF_SIZE)⌉ + 1 even for boxes all at one point or on a line,
    /// so the fixed traversal stack cannot overflow.
    #[test]
    fn depth_is_logarithmic_whatever_the_geometry() {
        let n = 100_000;
        let same: Vec<Aabb3> = vec![(Vector3::zeros(), Vector3::repeat(0.1)); n];
        let line: Vec<Aabb3> =
            (0..n).map(|i| (Vector3::new(i as f64, 0.0, 0.0), Vector3::new(i as f64 + 0.5, 0.1, 0.1))).collect();
        let bound = ((n as f64 / LEAF_SIZE as f64).log2().ceil() as usize) + 1;
        for boxes in [same, line] {
            let bvh = Bvh::new(&boxes);
            assert!(bvh.depth() <= bound, "depth {} > {bound}", bvh.depth());
            let q = (Vector3::repeat(0.05), Vector3::repeat(0.06));
            assert_eq!(tree(&bvh, &boxes, &q, 0.0), brute(&boxes, &q, 0.0));
        }
    }

    /// A NaN query box visits everything (the exact query then decides): a broad phase must not miss an entry.
    #[test]
    fn a_nan_query_misses_nothing() {
        let mut rng = Rng::new(3, 0);
        let boxes = random_boxes(&mut rng, 50, 1.0);
        let bvh = Bvh::new(&boxes);
        let q = (Vector3::repeat(f64::NAN), Vector3::repeat(f64::NAN));
        let mut n = 0;
        bvh.each_near(&boxes, &q, 0.1, |_| n += 1);
        assert_eq!(n, 50);
    }
}
