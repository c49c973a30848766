//! Kinematics benchmarks: pose and 6 × 9 tip Jacobian of a 3-section arm, in shape coordinates (the chain alone)
//! and in actuator coordinates (forward actuation, chain, J_f2 and the product), for the shipped robots.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Matrix6xX;
use wholearm::kinematics::{BackbonePoint, ChainState, Shape};
use wholearm::robot::{ArmState, Robot};

fn bent(n: usize) -> Vec<Shape> {
    (0..n).map(|i| Shape::from_polar(0.3 + 0.02 * i as f64, 2.0 + i as f64, 0.7 * i as f64 - 1.0)).collect()
}

fn kinematics(c: &mut Criterion) {
    let shapes = bent(3);
    let mut chain = ChainState::new(&shapes);
    let mut j = Matrix6xX::zeros(9);
    c.bench_function("shape: pose + 6x9 tip Jacobian, 3 sections", |b| {
        b.iter(|| {
            chain.update(black_box(&shapes));
            black_box(chain.point_jacobian(BackbonePoint::tip(3), &mut j))
        })
    });
    c.bench_function("shape: 6x9 Jacobian of one interior point (chain evaluated)", |b| {
        b.iter(|| black_box(chain.point_jacobian(black_box(BackbonePoint { section: 1, fraction: 0.4 }), &mut j)))
    });

    let robot = Robot::from_file("scenarios/robots/octarm.toml").unwrap();
    let mut state = ArmState::new(&robot).unwrap();
    state
        .set_shapes(
            &robot,
            &[Shape::from_polar(0.38, 2.0, 0.3), Shape::from_polar(0.33, 3.0, -1.0), Shape::from_polar(0.3, 4.0, 2.0)],
        )
        .unwrap();
    let q = state.actuators().to_vec();
    c.bench_function("pressures: forward + pose + 6x9 tip Jacobian, octarm (3 sections)", |b| {
        b.iter(|| {
            state.set_actuators(&robot, black_box(&q)).unwrap();
            black_box(state.point_jacobian(BackbonePoint::tip(3), &mut j))
        })
    });

    let robot = Robot::from_file("scenarios/robots/air-octor.toml").unwrap();
    let mut state = ArmState::new(&robot).unwrap();
    state.set_shapes(&robot, &[Shape::from_polar(0.35, 2.0, 0.3), Shape::from_polar(0.33, 3.0, -1.0)]).unwrap();
    let q = state.actuators().to_vec();
    let mut j6 = Matrix6xX::zeros(6);
    c.bench_function("lengths: forward + pose + 6x6 tip Jacobian, air-octor (2 sections)", |b| {
        b.iter(|| {
            state.set_actuators(&robot, black_box(&q)).unwrap();
            black_box(state.point_jacobian(BackbonePoint::tip(2), &mut j6))
        })
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
