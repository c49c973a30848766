//! `wholearm fk` and `wholearm ik`: the kinematics pipeline on one state, printed as JSON.

use anyhow::{Context, bail};
use serde::Serialize;
use wholearm::actuation::{Actuation, ActuatorKind};
use wholearm::kinematics::{Shape, backbone};
use wholearm::robot::{ArmState, LimitViolation, Robot};

use super::parse;
use super::{FkArgs, IkArgs};

#[derive(Serialize)]
struct SectionOut {
    s: f64,
    kappa: f64,
    phi: f64,
}

#[derive(Serialize)]
struct TipOut {
    position: [f64; 3],
    rotation: [[f64; 3]; 3],
}

#[derive(Serialize)]
struct ViolationOut {
    limit: &'static str,
    section: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    actuator: Option<usize>,
    value: f64,
    min: f64,
    max: f64,
}

impl From<&LimitViolation> for ViolationOut {
    fn from(v: &LimitViolation) -> Self {
        ViolationOut {
            limit: v.kind.name(),
            section: v.section,
            actuator: v.actuator,
            value: v.value,
            min: v.allowed.min,
            max: v.allowed.max,
        }
    }
}

#[derive(Serialize)]
struct FkOut {
    sections: Vec<SectionOut>,
    tip: TipOut,
    backbone: Vec<[f64; 3]>,
    actuators: Vec<f64>,
    kind: &'static str,
    limits_violated: Vec<ViolationOut>,
}

#[derive(Serialize)]
struct IkOut {
    actuators: Vec<f64>,
    kind: &'static str,
    limits_violated: Vec<ViolationOut>,
}

fn load(path: &std::path::Path) -> anyhow::Result<Robot> {
    Ok(Robot::from_file(path)?)
}

fn check_count<T>(robot: &Robot, given: &[T], per_section: usize, what: &str) -> anyhow::Result<()> {
    let expected = per_section * robot.section_count();
    if given.len() != expected {
        bail!(
            "{what}: robot {:?} has {} sections, so {expected} values are needed, got {}",
            robot.name,
            robot.section_count(),
            given.len()
        );
    }
    Ok(())
}

fn violations(robot: &Robot, state: &ArmState) -> Vec<ViolationOut> {
    robot.limit_violations(state.actuators(), state.shapes()).iter().map(ViolationOut::from).collect()
}

/// Sets `state` from a `--shape` argument.
fn set_shapes(robot: &Robot, state: &mut ArmState, text: &str) -> anyhow::Result<()> {
    let shapes = parse::shapes(text, "--shape")?;
    if shapes.len() != robot.section_count() {
        bail!("--shape: robot {:?} has {} sections, got {}", robot.name, robot.section_count(), shapes.len());
    }
    state.set_shapes(robot, &shapes).context("--shape: the robot cannot take this shape")
}

pub fn fk(args: &FkArgs) -> anyhow::Result<()> {
    let robot = load(&args.robot)?;
    let mut state = ArmState::new(&robot)?;
    let kind = robot.kind();
    let (values, flag, wanted) = match (&args.input.lengths, &args.input.pressures, &args.input.shape) {
        (Some(l), _, _) => (Some(l), "--lengths", ActuatorKind::Lengths),
        (_, Some(p), _) => (Some(p), "--pressures", ActuatorKind::Pressures),
        (_, _, Some(s)) => {
            set_shapes(&robot, &mut state, s)?;
            (None, "--shape", kind)
        }
        _ => bail!("give one of --lengths, --pressures or --shape"),
    };
    if let Some(text) = values {
        if wanted != kind {
            bail!("{flag}: robot {:?} is driven by {}, not {}", robot.name, kind.name(), wanted.name());
        }
        let q = parse::numbers(text, flag)?;
        check_count(&robot, &q, 3, flag)?;
        state.set_actuators(&robot, &q).with_context(|| format!("{flag}: no physical shape"))?;
    }
    let chain = state.chain();
    let mut points = Vec::new();
    backbone::sample_points(chain, args.samples, &mut points);
    let tip = chain.tip();
    let r = tip.rotation.matrix();
    let out = FkOut {
        sections: state
            .shapes()
            .iter()
            .map(|sh: &Shape| {
                let p = sh.to_polar();
                SectionOut { s: p.s, kappa: p.kappa, phi: p.phi }
            })
            .collect(),
        tip: TipOut {
            position: tip.translation.vector.into(),
            rotation: std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)])),
        },
        backbone: points.iter().map(|(_, p)| [p.x, p.y, p.z]).collect(),
        actuators: state.actuators().to_vec(),
        kind: kind.name(),
        limits_violated: violations(&robot, &state),
    };
    super::emit(&serde_json::to_string_pretty(&out)?)?;
    Ok(())
}

pub fn ik(args: &IkArgs) -> anyhow::Result<()> {
    let robot = load(&args.robot)?;
    let mut state = ArmState::new(&robot)?;
    set_shapes(&robot, &mut state, &args.shape)?;
    let out = IkOut {
        actuators: state.actuators().to_vec(),
        kind: robot.drive.kind().name(),
        limits_violated: violations(&robot, &state),
    };
    super::emit(&serde_json::to_string_pretty(&out)?)?;
    Ok(())
}
