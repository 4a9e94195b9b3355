//! Round trip: random q → (pose, φ) → configuration control from a
//! perturbed start recovers (pose, φ) within 1e-6.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)] // test code: a panic is a failed test; exact zeros are asserted on purpose

mod common;

use controller::config_control::{self, Params, TaskTarget};
use controller::kinematics::forward;
use controller::so3;
use nalgebra::Isometry3;
use rand::Rng;

#[test]
fn configuration_control_recovers_random_task_coordinates() {
    let base = Isometry3::identity();
    let mut rng = common::rng(5);
    for model in common::models() {
        let v = model.arm_angle_reference;
        let mut failures = Vec::new();
        for _ in 0..300 {
            let q = common::random_regular_q(&model, &mut rng, 0.1, 0.1);
            let pose = forward(&model, &base, &q);
            let target = TaskTarget::of(&pose, &v);
            let noise = controller::JointVector::from_fn(|_, _| rng.random_range(-0.1..0.1));
            let start = q + noise;
            let out = config_control::solve(&model, &base, &start, &target, &Params::for_model(&model));
            let got = forward(&model, &base, &out.q);
            let dp = (got.t - pose.t).norm();
            let dr = so3::log(&(got.rotation() * pose.rotation().transpose())).norm();
            let dphi = controller::arm_angle::wrap(got.arm_angle(&v).phi - target.phi).abs();
            if !(dp < 1e-6 && dr < 1e-6 && dphi < 1e-6) {
                failures.push((q, dp, dr, dphi, out.iterations));
            }
        }
        assert!(
            failures.is_empty(),
            "{}: {} of 300 not recovered, e.g. {:?}",
            model.name,
            failures.len(),
            failures.first()
        );
    }
}

#[test]
fn joint_limits_and_speed_limits_are_honoured_and_reported() {
    let base = Isometry3::identity();
    let mut rng = common::rng(6);
    for model in common::models() {
        let v = model.arm_angle_reference;
        for _ in 0..200 {
            let q0 = common::random_q(&model, &mut rng, 0.0);
            // A far target: 0.5 m away, rotated 1 rad.
            let pose = forward(&model, &base, &q0);
            let mut target = TaskTarget::of(&pose, &v);
            target.position += controller::Vec3::new(0.3, -0.3, 0.3);
            target.rotation = so3::exp(&controller::Vec3::new(0.0, 1.0, 0.0)) * target.rotation;
            let dt = 0.0025;
            let params = Params::servo(&model, dt, 5);
            let out = config_control::solve(&model, &base, &q0, &target, &params);
            for i in 0..7 {
                assert!(out.q[i] >= model.q_min[i] - 1e-12 && out.q[i] <= model.q_max[i] + 1e-12);
                assert!((out.q[i] - q0[i]).abs() <= model.v_max[i] * dt * (1.0 + 1e-9));
            }
            assert!(out.q.iter().all(|x| x.is_finite()));
            // One servo period cannot cover 0.5 m: something must have held it back.
            assert!(!out.converged && (out.velocity_limited || out.position_limited));
        }
    }
}

#[test]
fn non_finite_targets_leave_the_arm_where_it_is() {
    let base = Isometry3::identity();
    for model in common::models() {
        let pose = forward(&model, &base, &model.home_q);
        let mut t = TaskTarget::of(&pose, &model.arm_angle_reference);
        t.position.y = f64::NAN;
        let out = config_control::solve(&model, &base, &model.home_q, &t, &Params::for_model(&model));
        assert_eq!(out.q, model.home_q);
        assert!(!out.converged);
        let mut t2 = TaskTarget::of(&pose, &model.arm_angle_reference);
        t2.phi = f64::INFINITY;
        let out = config_control::solve(&model, &base, &model.home_q, &t2, &Params::for_model(&model));
        assert_eq!(out.q, model.home_q);
    }
}

#[test]
fn near_singular_targets_are_damped_not_exploded() {
    // iiwa almost straight up: S–W ∥ v and the elbow nearly straight.
    let model = controller::model::ArmModel::load("iiwa14").unwrap();
    let base = Isometry3::identity();
    let q = controller::JointVector::from_row_slice(&[0.0, 0.01, 0.0, -0.02, 0.0, 0.01, 0.0]);
    let pose = forward(&model, &base, &q);
    let mut target = TaskTarget::of(&pose, &model.arm_angle_reference);
    target.position.x += 0.01;
    target.phi += 1.0;
    let params = Params::servo(&model, 0.0025, 5);
    let out = config_control::solve(&model, &base, &q, &target, &params);
    assert!(out.damping > 0.0, "{out:?}");
    assert!(!out.singular.is_empty());
    assert!(out.q.iter().all(|x| x.is_finite()));
}
