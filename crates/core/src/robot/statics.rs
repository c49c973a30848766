//! How much the arm's own weight (and a payload's) bends it: the static sag of a body with finite stiffness, and
//! the commanded shapes that sag into a wanted one.
//!
//! **Why.** The controller plans on the constant-curvature model, where a commanded shape is the arm's shape. A
//! real continuum arm is soft: its actuators set the moment that holds a bend, and under gravity the body yields
//! by its own bending stiffness. A pneumatic arm curling a section sideways may sag tens of degrees; feedback on
//! sensed points alone then fights the shape the plan commands. A planner that knows the sag commands the shapes
//! whose sagged equilibrium is the shape it wants (see [`Robot::sag_compensated`]).
//!
//! **Model.** Each section is an Euler–Bernoulli rod whose actuators hold the moment EI κ_c of its commanded
//! curvature, uniform along it (what the compliant plant's actuators do). At arc length σ the distal part's
//! weight makes the moment G(σ) = Σ_{j beyond σ} (p_j − p(σ)) × m_j g about the backbone point p(σ) (masses at
//! the midpoints of [`PIECES`] pieces per section, each `mass_per_length · rest_length / PIECES`), which bends
//! the rod further by G / EI: the local curvature is κ(σ) = κ_c + (R(σ)ᵀ G(σ))_⊥ / EI, with the bend vector
//! (−κy, κx, 0) of a curvature (κx, κy). The axial force along the tangent, W(σ) · t(σ) with W the distal weight,
//! stretches the section by its mean over EA / rest length. A section's sag is the mean of that curvature change
//! over it (a constant-curvature shape keeps its end's direction right; the position error within a section is
//! left to feedback). Contacts and the actuators' force caps are not modelled.

use nalgebra::Vector3;

use super::Robot;
use crate::kinematics::{BackbonePoint, ChainState, Shape};

/// Mass samples per section.
pub const PIECES: usize = 12;

/// A payload the arm carries: `mass` (kg) shared evenly by the sections from `first` on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Payload {
    /// Mass, kg.
    pub mass: f64,
    /// First section bearing it.
    pub first: usize,
}

/// One section's sag: the change of its constant-curvature shape that gravity gives it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sag {
    /// Curvature change along the section's base x, 1/m.
    pub kx: f64,
    /// Curvature change along the section's base y, 1/m.
    pub ky: f64,
    /// Stretch, m.
    pub s: f64,
}

impl Robot {
    /// Each section's sag at the arm's shape `shapes` (the shape it is in, not the one commanded), under `gravity`
    /// (base frame, m/s²) with an optional payload: the mean over its pieces. `None` if a section has no mechanics
    /// or `shapes` does not fit.
    pub fn sag(&self, shapes: &[Shape], gravity: &Vector3<f64>, payload: Option<Payload>) -> Option<Vec<Sag>> {
        let n = self.section_count();
        if shapes.len() != n {
            return None;
        }
        let per_piece = self.piece_sag(&subdivide(shapes), gravity, payload)?;
        Some(
            per_piece
                .chunks(PIECES)
                .map(|c| {
                    let [kx, ky, s] = mean(c.iter().map(|p| [p.kx, p.ky, p.s]));
                    Sag { kx, ky, s }
                })
                .collect(),
        )
    }

    /// Per piece of the rod `pieces` ([`PIECES`] constant-curvature pieces per section, base to tip): the
    /// curvature change and the stretch gravity gives it there.
    fn piece_sag(&self, pieces: &[Shape], gravity: &Vector3<f64>, payload: Option<Payload>) -> Option<Vec<Sag>> {
        let n = self.section_count();
        if pieces.len() != n * PIECES {
            return None;
        }
        let mechanics = self.mechanics().ok()?;
        let stiffness: Vec<f64> = (0..n).map(|i| self.effective_bending_stiffness(i)).collect::<Option<_>>()?;
        let chain = ChainState::new(pieces);
        let middles: Vec<_> =
            (0..n * PIECES).map(|j| chain.point(BackbonePoint { section: j, fraction: 0.5 })).collect();
        let masses: Vec<f64> = (0..n * PIECES)
            .map(|j| {
                let i = j / PIECES;
                let mut m = mechanics[i].mass_per_length * mechanics[i].rest_length / PIECES as f64;
                if let Some(p) = payload
                    && i >= p.first
                    && p.first < n
                {
                    m += p.mass / ((n - p.first) * PIECES) as f64;
                }
                m
            })
            .collect();
        let mut out = Vec::with_capacity(n * PIECES);
        for (e, pose) in middles.iter().enumerate() {
            let (i, m) = (e / PIECES, &mechanics[e / PIECES]);
            let p = pose.translation.vector;
            let (mut moment, mut weight) = (Vector3::zeros(), Vector3::zeros());
            for (q, mass) in middles[e + 1..].iter().zip(&masses[e + 1..]) {
                moment += (q.translation.vector - p).cross(&(gravity * *mass));
                weight += gravity * *mass;
            }
            // Half of this piece's own mass lies beyond its midpoint, a quarter piece on.
            let tangent: Vector3<f64> = pose.rotation.matrix().column(2).into();
            let half = gravity * (0.5 * masses[e]);
            moment += (tangent * (0.25 * pieces[e].s)).cross(&half);
            weight += half;
            // The angular compliance of a piece is its unstressed length's: Δκ = M / EI · rest / s.
            let rest_over = m.rest_length / (PIECES as f64 * pieces[e].s.max(1e-9));
            let bend = pose.rotation.transpose() * moment * (rest_over / stiffness[i]);
            let stretch = weight.dot(&tangent) * m.rest_length / (PIECES as f64 * m.axial_stiffness);
            out.push(Sag { kx: bend.y, ky: -bend.x, s: stretch });
        }
        Some(out)
    }

    /// The rod the arm sags into when commanded `commanded`, into `pieces` ([`PIECES`] per section): the fixed
    /// point of every piece's commanded curvature plus its sag (each piece's curvature follows its own moment, so
    /// the rod is not constant-curvature within a section). `pieces` holds a guess on entry if it fits (a warm
    /// start), else the commanded rod. `None` as for [`Robot::sag`], or if the iteration does not settle (a load
    /// the bend cannot hold as a static equilibrium).
    fn sagged_pieces(
        &self,
        commanded: &[Shape],
        gravity: &Vector3<f64>,
        payload: Option<Payload>,
        pieces: &mut Vec<Shape>,
    ) -> Option<()> {
        let base = subdivide(commanded);
        if pieces.len() != base.len() {
            pieces.clone_from(&base);
        }
        for _ in 0..400 {
            let sag = self.piece_sag(pieces, gravity, payload)?;
            let mut change: f64 = 0.0;
            for ((o, c), d) in pieces.iter_mut().zip(&base).zip(&sag) {
                let next = Shape { s: c.s + d.s, kx: c.kx + d.kx, ky: c.ky + d.ky };
                change = change.max((next.kx - o.kx).abs()).max((next.ky - o.ky).abs());
                // Relaxed: a large sag overshoots when taken whole.
                *o = Shape { s: 0.5 * (o.s + next.s), kx: 0.5 * (o.kx + next.kx), ky: 0.5 * (o.ky + next.ky) };
            }
            if change < 1e-8 {
                return Some(());
            }
        }
        None
    }

    /// The constant-curvature shapes the arm sags into when commanded `commanded`, into `out`: each section's mean
    /// curvature and its length over the sagged rod. `None` as for the rod.
    pub fn sagged(
        &self,
        commanded: &[Shape],
        gravity: &Vector3<f64>,
        payload: Option<Payload>,
        out: &mut Vec<Shape>,
    ) -> Option<()> {
        let mut pieces = Vec::new();
        self.sagged_pieces(commanded, gravity, payload, &mut pieces)?;
        out.clear();
        out.extend(pieces.chunks(PIECES).map(|c| {
            let [kx, ky, s] = mean(c.iter().map(|p| [p.kx, p.ky, p.s]));
            Shape { s, kx, ky }
        }));
        Some(())
    }

    /// The middle and the end of every section of the rod the arm sags into when commanded `commanded` (base
    /// frame, in order), into `out`. `None` as for the rod.
    pub fn sagged_points(
        &self,
        commanded: &[Shape],
        gravity: &Vector3<f64>,
        payload: Option<Payload>,
        out: &mut Vec<Vector3<f64>>,
    ) -> Option<()> {
        let mut pieces = Vec::new();
        self.sagged_pieces(commanded, gravity, payload, &mut pieces)?;
        *out = fit_points(&pieces);
        Some(())
    }

    /// The commanded shapes whose sag each section's mean curvature and length make `wanted`, into `out`: the
    /// wanted shape less the sag it has at `wanted` (first order, cheap: what a planner's constraints evaluate).
    /// `None` as for [`Robot::sag`].
    pub fn sag_compensated(
        &self,
        wanted: &[Shape],
        gravity: &Vector3<f64>,
        payload: Option<Payload>,
        out: &mut Vec<Shape>,
    ) -> Option<()> {
        let sag = self.sag(wanted, gravity, payload)?;
        out.clear();
        out.extend(wanted.iter().zip(&sag).map(|(w, d)| Shape { s: w.s - d.s, kx: w.kx - d.kx, ky: w.ky - d.ky }));
        Some(())
    }

    /// The commanded shapes whose sagged rod passes closest to `wanted`'s backbone, into `out`: the middle and
    /// end of every section fitted in the least-squares sense (Gauss–Newton from [`Robot::sag_compensated`],
    /// finite-difference Jacobians; the within-section bend the first-order command leaves is taken up by the
    /// sections' curvatures and lengths). Returns the largest remaining distance of those points, m. `None` as
    /// for the rod.
    pub fn sag_fitted(
        &self,
        wanted: &[Shape],
        gravity: &Vector3<f64>,
        payload: Option<Payload>,
        out: &mut Vec<Shape>,
    ) -> Option<f64> {
        let n = self.section_count();
        self.sag_compensated(wanted, gravity, payload, out)?;
        let target = fit_points(&subdivide(wanted));
        let mut pieces = Vec::new();
        let residual = |command: &[Shape], pieces: &mut Vec<Shape>| -> Option<Vec<f64>> {
            self.sagged_pieces(command, gravity, payload, pieces)?;
            let at = fit_points(pieces);
            Some(
                at.iter()
                    .zip(&target)
                    .flat_map(|(a, b)| {
                        let d = a - b;
                        [d.x, d.y, d.z]
                    })
                    .collect(),
            )
        };
        let mut r = residual(out, &mut pieces)?;
        let worst =
            |r: &[f64]| r.chunks(3).map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()).fold(0.0, f64::max);
        let step = [1e-4, 1e-4, 1e-6];
        for _ in 0..6 {
            if worst(&r) < 1e-4 {
                break;
            }
            let mut jac = nalgebra::DMatrix::<f64>::zeros(r.len(), 3 * n);
            for v in 0..3 * n {
                let mut moved = out.clone();
                let h = step[v % 3];
                let sh = &mut moved[v / 3];
                match v % 3 {
                    0 => sh.kx += h,
                    1 => sh.ky += h,
                    _ => sh.s += h,
                }
                let mut warm = pieces.clone();
                let rv = residual(&moved, &mut warm)?;
                for (row, (a, b)) in rv.iter().zip(&r).enumerate() {
                    jac[(row, v)] = (a - b) / h;
                }
            }
            let jt = jac.transpose();
            let normal = &jt * &jac + nalgebra::DMatrix::<f64>::identity(3 * n, 3 * n) * 1e-9;
            let rhs = -(&jt * nalgebra::DVector::from_column_slice(&r));
            let Some(delta) = normal.cholesky().map(|c| c.solve(&rhs)) else { break };
            // Halve the step until the fit improves.
            let mut scale = 1.0;
            let mut improved = false;
            for _ in 0..6 {
                let trial: Vec<Shape> = out
                    .iter()
                    .enumerate()
                    .map(|(i, sh)| Shape {
                        kx: sh.kx + scale * delta[3 * i],
                        ky: sh.ky + scale * delta[3 * i + 1],
                        s: sh.s + scale * delta[3 * i + 2],
                    })
                    .collect();
                let mut warm = pieces.clone();
                if let Some(rt) = residual(&trial, &mut warm)
                    && norm2(&rt) < norm2(&r)
                {
                    (*out, r, pieces, improved) = (trial, rt, warm, true);
                    break;
                }
                scale *= 0.5;
            }
            if !improved {
                break;
            }
        }
        Some(worst(&r))
    }
}

/// Each section of `shapes` cut into [`PIECES`] equal constant-curvature pieces (a torsion-free arc's curvature
/// vector is the same in every piece's own base frame).
fn subdivide(shapes: &[Shape]) -> Vec<Shape> {
    shapes.iter().flat_map(|s| [Shape { s: s.s / PIECES as f64, kx: s.kx, ky: s.ky }; PIECES]).collect()
}

/// A section of pieces' [κx, κy, length] as one: the curvatures' mean and the lengths' sum.
fn mean(pieces: impl ExactSizeIterator<Item = [f64; 3]>) -> [f64; 3] {
    let k = pieces.len().max(1) as f64;
    let [kx, ky, s] = pieces.fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]]);
    [kx / k, ky / k, s]
}

/// The middle and end of every section of a rod of pieces.
fn fit_points(pieces: &[Shape]) -> Vec<Vector3<f64>> {
    let chain = ChainState::new(pieces);
    (0..pieces.len() / PIECES)
        .flat_map(|i| [PIECES / 2, PIECES].map(|k| chain.frame(i * PIECES + k).translation.vector))
        .collect()
}

fn norm2(r: &[f64]) -> f64 {
    r.iter().map(|x| x * x).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(sections: usize) -> Robot {
        let section = r#"
[[sections]]
length = [0.3, 0.45]
max_curvature = 6.0
body_radius = 0.05
actuator_radius = 0.03
pressure = [0.0, 5.5e5]
pressure_rate = 3.0e5
length_polynomial = [0.30, 4.363636e-07, -4.462810e-13, 2.704733e-19]
polynomial_range = [0.0, 6.0e5]
[sections.mechanics]
bending_stiffness = 1.2
axial_stiffness = 2090
mass_per_length = 2.1
damping = 0.02
effective_area = 0.000632
"#;
        let text = format!("name = \"p\"\nactuation = \"pneumatic\"\n{}", section.repeat(sections));
        crate::robot::file::parse(&text, "p.toml").unwrap()
    }

    /// A straight horizontal section bends down by its weight: the end's slope of a uniformly loaded cantilever,
    /// q L³ / 6 EI (Euler–Bernoulli), is the mean curvature change times L.
    #[test]
    fn a_horizontal_cantilever_droops_by_its_weight() {
        let r = robot(1);
        let len = 0.3;
        // Base z along world x: gravity (world −z) is the base frame's +x... here simply gravity along base −x.
        let g = Vector3::new(-9.81, 0.0, 0.0);
        let sag = r.sag(&[Shape::straight(len)], &g, None).unwrap();
        let q = 2.1 * 9.81;
        let slope = q * len.powi(3) / (6.0 * 1.2);
        // Toward gravity (−x), within the piecewise sum's resolution.
        assert!(sag[0].kx < 0.0 && sag[0].ky.abs() < 1e-12, "{sag:?}");
        assert!((-sag[0].kx * len - slope).abs() < 0.02 * slope, "{} vs {slope}", -sag[0].kx * len);
        // Across the section: no stretch.
        assert!(sag[0].s.abs() < 1e-12);
    }

    /// A hanging arm stretches by its weight and does not bend; a payload stretches it more.
    #[test]
    fn a_hanging_arm_stretches() {
        let r = robot(2);
        let g = Vector3::new(0.0, 0.0, 9.81);
        let shapes = [Shape::straight(0.3), Shape::straight(0.3)];
        let bare = r.sag(&shapes, &g, None).unwrap();
        let loaded = r.sag(&shapes, &g, Some(Payload { mass: 1.0, first: 1 })).unwrap();
        for (b, l) in bare.iter().zip(&loaded) {
            assert!(b.kx.abs() < 1e-12 && b.ky.abs() < 1e-12);
            assert!(b.s > 0.0 && l.s > b.s, "{b:?} {l:?}");
        }
        // The base section carries the distal one's weight too.
        assert!(bare[0].s > bare[1].s);
        // The payload's 9.81 N over EA = 2090 N stretches each 0.3 m section by about 1.4 mm.
        assert!(((loaded[0].s - bare[0].s) - 9.81 * 0.3 / 2090.0).abs() < 1e-4);
    }

    /// The first-order command sags near the wanted shape, and the fitted one nearer: its sagged rod passes the
    /// sections' middles and ends within a quarter of the first order's miss; without gravity nothing sags.
    #[test]
    fn the_compensated_command_sags_into_the_wanted_shape() {
        let r = robot(3);
        let g = Vector3::new(-2.0, 0.5, -0.3);
        let payload = Some(Payload { mass: 0.3, first: 2 });
        let wanted = [Shape { s: 0.35, kx: 1.0, ky: -0.5 }, Shape { s: 0.32, kx: 0.0, ky: 3.0 }, Shape::straight(0.4)];
        let (mut first, mut fitted) = (Vec::new(), Vec::new());
        r.sag_compensated(&wanted, &g, payload, &mut first).unwrap();
        assert!(first.iter().zip(&wanted).any(|(c, w)| (c.kx - w.kx).abs() > 0.1));
        let left = r.sag_fitted(&wanted, &g, payload, &mut fitted).unwrap();
        let miss = |command: &[Shape]| {
            let mut pieces = Vec::new();
            r.sagged_pieces(command, &g, payload, &mut pieces).unwrap();
            fit_points(&pieces)
                .iter()
                .zip(fit_points(&subdivide(&wanted)))
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max)
        };
        let (m_first, m_fitted) = (miss(&first), miss(&fitted));
        // Measured: 22 mm first order, 3.7 mm fitted.
        assert!(m_fitted < 0.25 * m_first && (m_fitted - left).abs() < 1e-9, "{m_first} {m_fitted} {left}");
        // The sagged rod's mean shapes from the fitted command are near the wanted ones.
        let mut back = Vec::new();
        r.sagged(&fitted, &g, payload, &mut back).unwrap();
        for (b, w) in back.iter().zip(&wanted) {
            assert!((b.kx - w.kx).abs() < 0.3 && (b.ky - w.ky).abs() < 0.3 && (b.s - w.s).abs() < 1e-3, "{b:?}");
        }
        r.sag_compensated(&wanted, &Vector3::zeros(), None, &mut first).unwrap();
        assert_eq!(first, wanted);
    }
}
