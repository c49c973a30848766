//! Claims about the compliant plant in whole runs: the run's checks measure the arm's true body, which sags below
//! the controller's constant-curvature model under gravity (the model does not know its own weight); contacts on
//! the compliant arm have finite, reported force, judged by `max_contact_force`; and the ideal plant still moves
//! the arm exactly on the model. (The model-against-physics claims — beam sag, tip stiffness, the shape with
//! gravity off, the caps — are unit tests of `scene::compliant`.)

use wholearm::run::{Cancel, run_with};
use wholearm::scenario::{DEFAULT_SEGMENTS, PlantKind, Scenario, instance};

/// The first instance of the horizontal reach family, cut to `duration` seconds, on `plant`.
fn horizontal_reach(plant: PlantKind, duration: f64) -> Scenario {
    let mut s = instance("scenarios/reach-horizontal-family.toml", 0).unwrap();
    s.duration = duration;
    s.plant = plant;
    s
}

/// On the compliant plant the pneumatic arm held horizontally sags: every tick the body's tip is centimetres below
/// the model's, and the summary's tip error is the body's. On the ideal plant body and model are one.
#[test]
fn the_compliant_arm_sags_below_the_model_and_the_run_measures_the_body() {
    for plant in [PlantKind::Ideal, PlantKind::Compliant { segments: DEFAULT_SEGMENTS }] {
        let s = horizontal_reach(plant, 2.0);
        let (mut least_sag, mut most_sag, mut last_body_tip) = (f64::INFINITY, 0.0_f64, nalgebra::Point3::origin());
        let summary = run_with(&s, &Cancel::new(), |v| {
            let model = s.base * nalgebra::Point3::from(v.state.chain().tip().translation.vector);
            let body = v.body.tip_in(&s.base);
            let sag = model.z - body.z;
            least_sag = least_sag.min(sag);
            most_sag = most_sag.max(sag.abs());
            last_body_tip = body;
        })
        .unwrap();
        assert_eq!(summary.plant, plant.name());
        let wholearm::scenario::Task::Reach { position, .. } = s.task else { unreachable!() };
        let error = (last_body_tip.coords - position).norm();
        assert!((summary.final_tip_error.unwrap() - error).abs() < 1e-9, "{:?} vs {error}", summary.final_tip_error);
        match plant {
            PlantKind::Ideal => assert!(most_sag < 1e-9, "ideal body off the model by {most_sag} m"),
            PlantKind::Compliant { .. } => {
                assert!(least_sag > 0.02, "the compliant tip sags at least 2 cm every tick (least {least_sag} m)")
            }
        }
    }
}

/// A bench under the horizontal arm: the ideal arm never touches it (no force), the compliant arm sags onto it and
/// the bench carries part of its weight; `max_contact_force` below that force fails naming the bench, above it
/// passes, and the figure is the summary's.
#[test]
fn the_compliant_arm_resting_on_a_bench_reports_its_force() {
    use wholearm::world::{Obstacle, ObstacleShape};
    let bench = Obstacle {
        name: "bench".into(),
        shape: ObstacleShape::Box { half_extents: nalgebra::Vector3::new(0.6, 0.15, 0.05) },
        pose: nalgebra::Isometry3::translation(0.6, 0.0, 0.85),
    };
    let mut runs = Vec::new();
    for plant in [PlantKind::Ideal, PlantKind::Compliant { segments: DEFAULT_SEGMENTS }] {
        let mut s = horizontal_reach(plant, 1.0);
        s.obstacles.push(bench.clone());
        s.controller.collision.safe_distance = 0.005;
        s.criteria.max_contact_force = Some(1.0);
        let summary = wholearm::run::run(&s, &Cancel::new()).unwrap();
        let c = summary.criteria.iter().find(|c| c.name == "max_contact_force").unwrap().clone();
        runs.push((summary, c));
    }
    let (ideal, ideal_c) = &runs[0];
    assert_eq!(ideal.max_contact_force, None, "the ideal arm stays off the bench");
    assert!(ideal_c.pass);
    let (compliant, c) = &runs[1];
    let weight = 9.81 * 1.50;
    let force = compliant.max_contact_force.expect("the sagging arm touches the bench");
    assert!(force > 1.0 && force < 5.0 * weight, "bench force {force} N (arm weight {weight} N)");
    assert_eq!(compliant.pushed_hardest.as_deref(), Some("bench"));
    assert!(!c.pass && c.value == force && c.detail.as_deref().unwrap().contains("bench"), "{c:?}");
}

/// The shipped compliant grasp, open loop: with the plan commanding what sags into its shapes (the default on a
/// compliant plant) the arm closes on the can without pushing it, grips it and lifts it; the same run planned as if
/// the arm were its model (`[task] sag = false`) sags onto the table and never lifts it, safely.
#[test]
fn the_shipped_compliant_grasp_lifts_the_can_when_the_plan_knows_the_arm_sags() {
    let path = "scenarios/grasp-cylinder-compliant.toml";
    let s = Scenario::from_file(path).unwrap();
    assert!(matches!(s.plant, PlantKind::Compliant { .. }));
    let summary = wholearm::run::run(&s, &Cancel::new()).unwrap();
    assert_eq!(summary.verdict, "pass", "{:?}", summary.criteria);
    assert!(summary.object_rise.unwrap() > 0.03, "rise {:?}", summary.object_rise);
    assert!(summary.max_object_force > 1.0, "no grip: {} N", summary.max_object_force);
    assert!(summary.push.unwrap() < 0.01, "pushed {:?}", summary.push);
    let text =
        std::fs::read_to_string(path).unwrap().replacen("kind = \"grasp\"\n", "kind = \"grasp\"\nsag = false\n", 1);
    let rigid = Scenario::from_toml(&text, path).unwrap();
    let summary = wholearm::run::run(&rigid, &Cancel::new()).unwrap();
    assert!(summary.criteria.iter().filter(|c| c.kind != "goal").all(|c| c.pass), "{:?}", summary.criteria);
    assert!(summary.object_rise.unwrap() < 0.005, "rise {:?}", summary.object_rise);
}
