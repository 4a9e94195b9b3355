//! Kinematics benchmarks (issue: FK + both Jacobians ≤ 1 µs, one
//! damped-least-squares step ≤ 2 µs). Run: `cargo bench -p controller --bench kinematics`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is a failed test

use controller::config_control::{self, Params, TaskTarget};
use controller::kinematics::forward;
use controller::model::{ArmModel, BUILTIN_NAMES};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Isometry3;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let base = Isometry3::identity();
    for name in BUILTIN_NAMES {
        let Ok(model) = ArmModel::load(name) else { continue };
        let q = model.home_q;
        let v = model.arm_angle_reference;
        c.bench_function(&format!("{name}/fk"), |b| {
            b.iter(|| black_box(forward(&model, &base, black_box(&q))))
        });
        c.bench_function(&format!("{name}/fk+pose_jacobian+arm_angle_jacobian"), |b| {
            b.iter(|| {
                let pose = forward(&model, &base, black_box(&q));
                let j = pose.pose_jacobian();
                let (a, row) = pose.arm_angle_jacobian(&model, &v);
                black_box((j, a, row))
            })
        });
        // One DLS step toward a target 1 cm / 0.01 rad away.
        let mut target = TaskTarget::of(&forward(&model, &base, &q), &v);
        target.position.x += 0.01;
        target.phi += 0.01;
        let params = Params { max_iterations: 1, tolerance: 0.0, ..Params::servo(&model, 0.0025, 1) };
        c.bench_function(&format!("{name}/config_control_one_dls_step"), |b| {
            b.iter(|| black_box(config_control::solve(&model, &base, black_box(&q), &target, &params)))
        });
    }
}

fn bench_solve(c: &mut Criterion) {
    let mut a = controller::Matrix7::from_fn(|i, j| ((i * 7 + j) as f64 * 0.37).sin());
    a = a * a.transpose() + controller::Matrix7::identity() * 0.1;
    let x = nalgebra::SVector::<f64, 7>::repeat(1.0);
    c.bench_function("7x7 cholesky + solve", |b| {
        b.iter(|| black_box(black_box(a).cholesky().map(|ch| ch.solve(&x))))
    });
}

criterion_group!(benches, bench, bench_solve);
criterion_main!(benches);
