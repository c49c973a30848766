//! What a section is made of, for a physics check that bends it like a body rather than placing it: the
//! backbone's own stiffness toward its unstressed shape, its mass, its internal damping, and how strong its
//! actuators are. The controller never reads these (it plans on the constant-curvature model); the compliant plant
//! does, and the robots' README gives the source or the reasoning behind every shipped value.

use nalgebra::Vector3;

use super::{Drive, Robot};

/// The mechanics of one section (a robot file's `[sections.mechanics]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mechanics {
    /// Bending stiffness EI of the section's body, N·m².
    pub bending_stiffness: f64,
    /// Axial stiffness EA of the section's body, N.
    pub axial_stiffness: f64,
    /// Mass per unit length of the body at its unstressed length, kg/m (the section's mass is this times the
    /// unstressed length: extension thins the body, it does not add mass).
    pub mass_per_length: f64,
    /// Kelvin–Voigt time constant of the body's internal damping, s: each stiffness k comes with a damper
    /// `damping · k`.
    pub damping: f64,
    /// Arc length of the unstressed body (no actuator force), m.
    pub rest_length: f64,
    /// How strong the actuators are.
    pub strength: Strength,
}

/// The actuators' strength: what caps the force and moment they can put on their section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Strength {
    /// Cables pull (tension ≥ 0) up to `max_tension` each, N.
    Tendon {
        /// Largest tension of one cable (the motor's stall force at the spool), N.
        max_tension: f64,
        /// Axial stiffness EA of one cable, N: a position-held cable resists a bend that would stretch it.
        cable_stiffness: f64,
    },
    /// McKibben actuators push along their axis with pressure × `effective_area` each, N (up to the pressure
    /// travel's maximum).
    Pneumatic {
        /// Effective area of one actuator, m²: axial force per unit gauge pressure.
        effective_area: f64,
    },
}

/// The largest force and moment a section's actuators can put on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActuatorStrength {
    /// Largest bending moment, N·m: one actuator at full force at its radius (a cable at maximum tension at the
    /// cable radius, a muscle at maximum pressure at the actuator radius), the others slack.
    pub max_moment: f64,
    /// Largest axial force that extends the section, N (McKibbens push; cables cannot: 0).
    pub max_extend: f64,
    /// Largest axial force that shortens the section, N (cables pull; McKibbens cannot: 0).
    pub max_shorten: f64,
}

/// How a section's actuators hold a shape against its body's springs (gravity off, nothing touching): the axial
/// force EA (s / rest − 1) and the moment EI (−κy, κx, 0) (section base frame, the same along the section), shared
/// by the three actuators at radius r along the lines (cos ψ_j, sin ψ_j): F_j = F/3 + (2 / 3r) (M_x sin ψ_j −
/// M_y cos ψ_j), each within `force_range`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Holding {
    /// Unstressed arc length, m.
    pub rest_length: f64,
    /// EA of the body, N.
    pub axial_stiffness: f64,
    /// EI of the body, N·m².
    pub bending_stiffness: f64,
    /// Radius of the actuators' lines, m.
    pub radius: f64,
    /// (cos ψ_j, sin ψ_j) of the three lines.
    pub lines: [(f64, f64); 3],
    /// Range of one actuator's force on the distal plate along z, N (McKibbens push: [0, p_max A]; cables pull:
    /// [−T_max, 0]).
    pub force_range: (f64, f64),
}

impl Holding {
    /// The axial force and moment that hold shape (s, κx, κy).
    pub fn wrench(&self, s: f64, kx: f64, ky: f64) -> (f64, Vector3<f64>) {
        (self.axial_stiffness * (s / self.rest_length - 1.0), Vector3::new(-ky, kx, 0.0) * self.bending_stiffness)
    }

    /// Each actuator's share of the wrench (`force`, `moment`), uncapped.
    pub fn forces(&self, force: f64, moment: &Vector3<f64>) -> [f64; 3] {
        let r = self.radius;
        self.lines.map(|(c, sn)| force / 3.0 + 2.0 / (3.0 * r) * (moment.x * sn - moment.y * c))
    }

    /// The actuators' forces holding (s, κx, κy) as fractions of their range (within [0, 1] if they can).
    pub fn load(&self, s: f64, kx: f64, ky: f64) -> [f64; 3] {
        let (force, moment) = self.wrench(s, kx, ky);
        let (lo, hi) = self.force_range;
        self.forces(force, &moment).map(|f| (f - lo) / (hi - lo).max(1e-12))
    }
}

impl Robot {
    /// How section `i`'s actuators hold its shapes (`None` without mechanics, or if the mechanics' strength does
    /// not match the drive).
    pub fn holding(&self, i: usize) -> Option<Holding> {
        let m = self.sections.get(i)?.mechanics?;
        let (radius, offset, force_range) = match (&self.drive, m.strength) {
            (Drive::Tendon(d), Strength::Tendon { max_tension, .. }) => {
                let g = d.section_geometry().get(i)?;
                (g.cable_radius, g.offset, (-max_tension, 0.0))
            }
            (Drive::Pneumatic(d), Strength::Pneumatic { effective_area }) => {
                let g = d.section_geometry().get(i)?;
                let p = (0..3).filter_map(|j| self.limits.travel.get(3 * i + j)).map(|r| r.max).fold(0.0, f64::max);
                (g.actuator_radius, g.offset, (0.0, p * effective_area))
            }
            _ => return None,
        };
        Some(Holding {
            rest_length: m.rest_length,
            axial_stiffness: m.axial_stiffness,
            bending_stiffness: m.bending_stiffness,
            radius,
            lines: crate::actuation::geometry::line_directions(offset),
            force_range,
        })
    }

    /// The mechanics of every section, or the first section without them (a robot file may leave them out when the
    /// robot only runs on the ideal plant).
    pub fn mechanics(&self) -> Result<Vec<Mechanics>, usize> {
        self.sections.iter().enumerate().map(|(i, s)| s.mechanics.ok_or(i)).collect()
    }

    /// The mechanics of every section, or a message naming the robot and the first section without them, for a
    /// plant that cannot run without (the compliant plant).
    pub fn require_mechanics(&self) -> Result<Vec<Mechanics>, String> {
        self.mechanics().map_err(|i| {
            format!("robot `{}`: sections[{i}] has no [sections.mechanics] (needed for the compliant plant)", self.name)
        })
    }

    /// What section `i`'s actuators can produce (`None` without mechanics or out of range).
    pub fn actuator_strength(&self, i: usize) -> Option<ActuatorStrength> {
        let m = self.sections.get(i)?.mechanics?;
        match (&self.drive, m.strength) {
            (Drive::Tendon(d), Strength::Tendon { max_tension, .. }) => {
                let r = d.section_geometry().get(i)?.cable_radius;
                Some(ActuatorStrength { max_moment: max_tension * r, max_extend: 0.0, max_shorten: 3.0 * max_tension })
            }
            (Drive::Pneumatic(d), Strength::Pneumatic { effective_area }) => {
                let r = d.section_geometry().get(i)?.actuator_radius;
                let p = self.limits.travel.get(3 * i)?.max.max(0.0);
                let f = p * effective_area;
                Some(ActuatorStrength { max_moment: f * r, max_extend: 3.0 * f, max_shorten: 0.0 })
            }
            _ => None,
        }
    }

    /// The bending stiffness section `i` resists a bend with, N·m²: its body's EI, and for a tendon section the
    /// position-held cables' too (three cables of axial stiffness EA_c at radius r, 120° apart: 1.5 EA_c r², while
    /// they stay taut). `None` without mechanics.
    pub fn effective_bending_stiffness(&self, i: usize) -> Option<f64> {
        let m = self.sections.get(i)?.mechanics?;
        match (&self.drive, m.strength) {
            (Drive::Tendon(d), Strength::Tendon { cable_stiffness, .. }) => {
                let r = d.section_geometry().get(i)?.cable_radius;
                Some(m.bending_stiffness + 1.5 * cable_stiffness * r * r)
            }
            _ => Some(m.bending_stiffness),
        }
    }

    /// Lateral stiffness of the arm at a backbone point, N/m: a force there, across the backbone, over the
    /// deflection it makes, for the arm as a cantilever clamped at its base (Euler–Bernoulli, small deflection,
    /// straightened to its current section lengths `lengths`): 1 / Σ_i ∫ (ℓ − u)² / EI_i du over the arc u up to the
    /// point's arc length ℓ. `None` without mechanics, or at the base (infinitely stiff).
    pub fn lateral_stiffness(&self, lengths: &[f64], at: crate::kinematics::BackbonePoint) -> Option<f64> {
        let before: f64 = lengths.iter().take(at.section).sum();
        let ell = before + at.fraction.clamp(0.0, 1.0) * lengths.get(at.section)?;
        let mut compliance = 0.0;
        let mut u = 0.0;
        for (i, &len) in lengths.iter().enumerate().take(at.section + 1) {
            let end = (u + len).min(ell);
            let cube = |x: f64| x * x * x;
            compliance += (cube(ell - u) - cube(ell - end)) / (3.0 * self.effective_bending_stiffness(i)?);
            u = end;
        }
        (compliance > 0.0).then(|| 1.0 / compliance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TENDON: &str = r#"
name = "t"
actuation = "tendon"
[[sections]]
length = [0.2, 0.4]
max_curvature = 5.0
body_radius = 0.04
cable_radius = 0.03
guides = 8
cable_length = [0.15, 0.45]
cable_rate = 0.1
[sections.mechanics]
bending_stiffness = 0.5
axial_stiffness = 300.0
mass_per_length = 1.5
damping = 0.02
max_tension = 50.0
cable_stiffness = 2.0e4
[[sections]]
length = [0.2, 0.4]
max_curvature = 5.0
body_radius = 0.04
cable_radius = 0.02
guides = 8
cable_length = [0.3, 0.9]
cable_rate = 0.1
[sections.mechanics]
bending_stiffness = 0.5
axial_stiffness = 300.0
mass_per_length = 1.5
damping = 0.02
max_tension = 40.0
cable_stiffness = 2.0e4
"#;

    /// The lateral stiffness is the cantilever's: 3EI/ℓ³ at the tip of uniform sections, stiffer nearer the base,
    /// and a position-held cable adds to a tendon section's EI.
    #[test]
    fn lateral_stiffness_is_the_cantilevers() {
        use crate::kinematics::BackbonePoint;
        let robot = Robot::from_toml(TENDON, "t.toml").unwrap();
        let ei = robot.effective_bending_stiffness(0).unwrap();
        assert!((ei - (0.5 + 1.5 * 2.0e4 * 0.03 * 0.03)).abs() < 1e-9, "{ei}");
        let ei1 = robot.effective_bending_stiffness(1).unwrap();
        let lengths = [0.3, 0.3];
        let tip = robot.lateral_stiffness(&lengths, BackbonePoint::tip(2)).unwrap();
        // Two sections of EI_0 and EI_1: the closed form of the integral.
        let c = (0.6f64.powi(3) - 0.3f64.powi(3)) / (3.0 * ei) + 0.3f64.powi(3) / (3.0 * ei1);
        assert!((tip - 1.0 / c).abs() < 1e-9 * tip, "{tip} vs {}", 1.0 / c);
        let mid = robot.lateral_stiffness(&lengths, BackbonePoint { section: 0, fraction: 0.5 }).unwrap();
        assert!((mid - 3.0 * ei / 0.15f64.powi(3)).abs() < 1e-6 * mid);
        assert!(robot.lateral_stiffness(&lengths, BackbonePoint { section: 0, fraction: 0.0 }).is_none());
    }

    const PNEUMATIC: &str = r#"
name = "p"
actuation = "pneumatic"
[[sections]]
length = [0.2, 0.5]
max_curvature = 5.0
body_radius = 0.04
actuator_radius = 0.03
pressure = [0.0, 4.0e5]
pressure_rate = 1.0e5
length_polynomial = [0.2, 1.0e-6, 0.0, 0.0]
polynomial_range = [-1.0e5, 4.0e5]
[sections.mechanics]
bending_stiffness = 0.5
axial_stiffness = 300.0
mass_per_length = 1.5
damping = 0.02
effective_area = 5.0e-4
"#;

    fn robot(text: &str) -> Robot {
        Robot::from_toml(text, "x.toml").unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn tendon_strength_is_tension_at_the_cable_radius() {
        let r = robot(TENDON);
        // 50 N at 0.03 m; three cables at 50 N shorten by 150 N; cables cannot push.
        let s = r.actuator_strength(0).unwrap();
        assert!((s.max_moment - 1.5).abs() < 1e-12, "{s:?}");
        assert!((s.max_shorten - 150.0).abs() < 1e-12 && s.max_extend == 0.0, "{s:?}");
        // The second section has its own tension and radius: 40 N at 0.02 m.
        let s = r.actuator_strength(1).unwrap();
        assert!((s.max_moment - 0.8).abs() < 1e-12 && (s.max_shorten - 120.0).abs() < 1e-12, "{s:?}");
        assert_eq!(r.actuator_strength(2), None);
    }

    #[test]
    fn pneumatic_strength_is_pressure_times_area_at_the_actuator_radius() {
        let r = robot(PNEUMATIC);
        // 4e5 Pa × 5e-4 m² = 200 N per muscle; 200 N at 0.03 m = 6 N·m; three muscles push 600 N; none pull.
        let s = r.actuator_strength(0).unwrap();
        assert!((s.max_moment - 6.0).abs() < 1e-12, "{s:?}");
        assert!((s.max_extend - 600.0).abs() < 1e-9 && s.max_shorten == 0.0, "{s:?}");
        // A travel that never reaches a positive gauge pressure pushes with nothing.
        let vacuum = robot(&PNEUMATIC.replace("pressure = [0.0, 4.0e5]", "pressure = [-1.0e5, -1.0e4]"));
        let s = vacuum.actuator_strength(0).unwrap();
        assert_eq!((s.max_moment, s.max_extend), (0.0, 0.0));
        // The strength follows the travel's maximum, not the polynomial's range.
        let half = robot(&PNEUMATIC.replace("pressure = [0.0, 4.0e5]", "pressure = [0.0, 2.0e5]"));
        assert!((half.actuator_strength(0).unwrap().max_moment - 3.0).abs() < 1e-12);
    }

    #[test]
    fn a_section_without_mechanics_is_named() {
        let r = robot(TENDON);
        assert_eq!(r.mechanics().unwrap().len(), 2);
        assert_eq!(r.require_mechanics().unwrap(), r.mechanics().unwrap());
        // Drop the second section's mechanics: the robot loads, and the second section is the one named.
        let cut = TENDON.rfind("[sections.mechanics]").unwrap();
        let partial = robot(&TENDON[..cut]);
        assert_eq!(partial.mechanics(), Err(1));
        assert_eq!(partial.actuator_strength(1), None);
        assert!(partial.actuator_strength(0).is_some());
        assert_eq!(
            partial.require_mechanics().unwrap_err(),
            "robot `t`: sections[1] has no [sections.mechanics] (needed for the compliant plant)"
        );
        // No mechanics at all: the first section is named.
        let none = robot(&TENDON[..TENDON.find("[sections.mechanics]").unwrap()]);
        assert_eq!(none.mechanics(), Err(0));
        assert!(none.require_mechanics().unwrap_err().contains("sections[0] has no"));
    }
}
