//! Where a measured error with the model's Jacobian converges, and where it does not.
//!
//! The controller with a tip tracker in the loop measures its error on the sensed tip but moves the arm with the
//! constant-curvature model's Jacobian J. On a true arm whose tip moves by J_true u instead, the error obeys
//! ė = −J_true J⁺ K e (the QP's rows solved as least squares): it shrinks wherever J_true J⁺ has eigenvalues with a
//! positive real part in the task directions, and the rate is the smallest of them. This sweeps four kinds of model
//! error on the three-section OctArm (the controller as shipped, a noise-free 100 Hz tracker with 4 ms latency,
//! the tip sent to a reachable target 0.5 m away), each with the true tip
//!
//! * `offset d`: p_true = p_model + d (a constant error: a frame offset, a rigid sag);
//! * `gain k`: p_true = p₀ + k (p_model − p₀) (the arm moves k times what the model says: wrong stiffness, scale);
//! * `turn θ`: p_true = p₀ + R_z(θ) (p_model − p₀) (the arm's motion turned by θ about the base axis: a wrong
//!   bending direction);
//! * `sag c`: p_true = p_model − c ρ² x̂, ρ the tip's distance from the base axis (a sag that grows with the reach:
//!   bending out also sags more, so the true motion outward is smaller than the model's, and for large c opposite).
//!
//! and reports, per case, whether the true tip came within 1 mm in 40 s, when, and its error at 20 s and 40 s (a
//! loop still closing is slow, one whose error stays is stalled where the true motion along the error vanishes).
//!
//! `cargo run --release --example model_error`

use nalgebra::{Isometry3, Rotation3, UnitQuaternion, Vector3};
use wholearm::control::*;
use wholearm::kinematics::{ChainState, Shape};
use wholearm::robot::{ArmState, Robot};
use wholearm::world::ObstacleSet;

const DT: f64 = 0.002;
const TICKS: usize = 20_000;

/// A model error: the true tip position from the model's chain and the start tip p₀.
#[derive(Clone, Copy)]
enum Error {
    Offset(f64),
    Gain(f64),
    Turn(f64),
    Sag(f64),
}

impl Error {
    fn label(&self) -> String {
        match self {
            Error::Offset(d) => format!("offset {:.0} mm", d * 1e3),
            Error::Gain(k) => format!("gain {k}"),
            Error::Turn(t) => format!("turn {:.0}°", t.to_degrees()),
            Error::Sag(c) => format!("sag {c} /m"),
        }
    }

    fn tip(&self, chain: &ChainState, p0: &Vector3<f64>) -> Vector3<f64> {
        let p = chain.tip().translation.vector;
        match *self {
            Error::Offset(d) => p + Vector3::new(d, 0.0, -d),
            Error::Gain(k) => p0 + (p - p0) * k,
            Error::Turn(t) => p0 + Rotation3::from_axis_angle(&Vector3::z_axis(), t) * (p - p0),
            Error::Sag(c) => p - Vector3::new(c * p.xy().norm_squared(), 0.0, 0.0),
        }
    }
}

fn main() {
    let robot = Robot::from_file("scenarios/robots/octarm.toml").expect("run from the repository root");
    let home = ArmState::new(&robot).unwrap();
    let p0 = home.chain().tip().translation.vector;
    let mut bent = ArmState::new(&robot).unwrap();
    let mut shapes = robot.home_shapes();
    shapes[0] = Shape::from_polar(shapes[0].s, 1.5, 0.3);
    shapes[1] = Shape::from_polar(shapes[1].s, 2.0, 2.0);
    bent.set_shapes(&robot, &shapes).unwrap();
    let goal = bent.chain().tip().translation.vector;
    let cases = [
        Error::Offset(0.0),
        Error::Offset(0.05),
        Error::Offset(0.3),
        Error::Gain(0.3),
        Error::Gain(0.6),
        Error::Gain(1.5),
        Error::Gain(3.0),
        Error::Gain(-0.5),
        Error::Turn(30f64.to_radians()),
        Error::Turn(60f64.to_radians()),
        Error::Turn(80f64.to_radians()),
        Error::Turn(100f64.to_radians()),
        Error::Sag(0.3),
        Error::Sag(1.0),
        Error::Sag(2.0),
        Error::Sag(4.0),
    ];
    println!("target {:.0} mm from the start tip; success: the true tip within 1 mm", (goal - p0).norm() * 1e3);
    println!();
    println!(
        "| model error | converged | time to 1 mm (s) | true error at 20 s (mm) | at 40 s (mm) | largest (mm) | binding at the end | σ_min at the end |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    let cfg = ControllerConfig {
        solver: SolverConfig { time_limit: f64::INFINITY, ..SolverConfig::default() },
        ..ControllerConfig::default()
    };
    let none = ObstacleSet::new();
    let cmd = Command::tip(TipCommand::Position(PositionTarget::new(goal)));
    for error in cases {
        let mut c = Controller::new(robot.clone(), cfg.clone()).unwrap();
        let mut state = ArmState::new(&robot).unwrap();
        let mut q = home.actuators().to_vec();
        let mut out = c.output();
        // The tracker: every 5th tick (100 Hz), delivered 2 ticks (4 ms) later.
        let mut pending: Vec<TipReading> = Vec::new();
        let mut latest = None;
        let (mut arrived, mut worst, mut last, mut half) = (None, 0.0_f64, f64::NAN, f64::NAN);
        for k in 0..TICKS {
            let t = k as f64 * DT;
            state.set_actuators(&robot, &q).unwrap();
            let truth = error.tip(state.chain(), &p0);
            if k % 5 == 0 {
                let rotation = UnitQuaternion::from_rotation_matrix(&state.chain().tip().rotation);
                pending.push(TipReading { pose: Isometry3::from_parts(truth.into(), rotation), time: t });
            }
            while pending.first().is_some_and(|r| r.time <= t - 2.0 * DT + 1e-12) {
                latest = Some(pending.remove(0));
            }
            let e = (truth - goal).norm();
            worst = worst.max(e);
            last = e;
            if k == TICKS / 2 {
                half = e;
            }
            if e < 1e-3 && arrived.is_none() {
                arrived = Some(t);
            } else if e >= 1e-3 {
                arrived = None;
            }
            let input = Input::new(&q, DT, &cmd, &none).at(t).sensors(Sensors { tip: latest, shape: None });
            c.tick(&input, &mut out);
            q.iter_mut().zip(&out.rates).for_each(|(q, r)| *q += r * DT);
        }
        let when = arrived.map_or("–".to_string(), |t| format!("{t:.2}"));
        let a = out.diagnostics.active;
        let binding = [("travel", a.travel), ("rate", a.rate), ("shape", a.shape), ("collision", a.collision)]
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(name, n)| format!("{n} {name}"))
            .collect::<Vec<_>>()
            .join(", ");
        let binding = if binding.is_empty() { "none".to_string() } else { binding };
        println!(
            "| {} | {} | {when} | {:.2} | {:.2} | {:.0} | {binding} | {:.4} |",
            error.label(),
            if arrived.is_some() { "yes" } else { "no" },
            half * 1e3,
            last * 1e3,
            worst * 1e3,
            out.diagnostics.sigma_min
        );
    }
}
