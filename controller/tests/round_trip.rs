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

/// The servo tolerance (`config_control::SERVO_TOLERANCE`, 1 µm / 1 µrad)
/// against the tight default (10⁻¹⁰) on a reference moving as teleop moves
/// it (5 cm/s on a 3 cm circle, 0.2 rad/s of rotation, 0.1 rad/s of arm
/// angle), each cycle starting from the last command: the loose one stays
/// within 1 µm / 1 µrad of every target (by forward kinematics, not its own
/// report) and within 2 µm of the tight one's path, and takes one iteration
/// a cycle where the tight one takes two.
#[test]
fn the_servo_tolerance_tracks_a_moving_reference_in_one_iteration() {
    let base = Isometry3::identity();
    let mut rng = common::rng(8);
    let dt = 0.0025;
    for model in common::models() {
        let v = model.arm_angle_reference;
        let q0 = common::random_regular_q(&model, &mut rng, 0.2, 0.1);
        let start = TaskTarget::of(&forward(&model, &base, &q0), &v);
        let loose = Params::servo(&model, dt, 3);
        let tight = Params { tolerance: 1e-10, ..loose };
        let (mut qa, mut qb) = (q0, q0);
        let (mut iters_a, mut iters_b, mut worst, mut apart) = (0, 0, 0.0_f64, 0.0_f64);
        let n = 1600;
        for k in 1..=n {
            let t = k as f64 * dt;
            let w = 0.05 / 0.03; // 5 cm/s on a 3 cm circle
            let target = TaskTarget {
                position: start.position
                    + controller::Vec3::new(0.03 * ((w * t).cos() - 1.0), 0.03 * (w * t).sin(), 0.0),
                rotation: so3::exp(&controller::Vec3::new(0.2 * t, 0.0, 0.0)) * start.rotation,
                phi: start.phi + 0.1 * t,
            };
            let a = config_control::solve(&model, &base, &qa, &target, &loose);
            let b = config_control::solve(&model, &base, &qb, &target, &tight);
            (qa, qb) = (a.q, b.q);
            iters_a += a.iterations;
            iters_b += b.iterations;
            let (pa, pb) = (forward(&model, &base, &qa), forward(&model, &base, &qb));
            let dp = (pa.t - target.position).norm();
            let dr = so3::log(&(pa.rotation() * target.rotation.transpose())).norm();
            let dphi = controller::arm_angle::wrap(pa.arm_angle(&v).phi - target.phi).abs();
            worst = worst.max(dp).max(dr).max(dphi);
            apart = apart.max((pa.t - pb.t).norm());
        }
        let (mean_a, mean_b) = (iters_a as f64 / n as f64, iters_b as f64 / n as f64);
        assert!(worst <= 1e-6, "{}: worst task error {worst:e}", model.name);
        assert!(apart <= 2e-6, "{}: paths {apart:e} m apart", model.name);
        assert!(mean_a <= 1.05 && mean_b >= 1.9, "{}: {mean_a} vs {mean_b} iterations a cycle", model.name);
    }
}

/// Joints at a position limit are taken out of the step (issue 28 item
/// 4): the joints that can still move take the least-squares step, so a
/// servo call never leaves the task farther than it found it. (Cutting a
/// held joint's share from a step planned with it turned the rest of the
/// step anywhere: in the polite episodes a tool was swung 60 cm off its
/// command by the base joint while the wrist sat at its limit.)
#[test]
fn a_joint_held_at_its_limit_never_turns_the_tool_away_from_its_target() {
    let base = Isometry3::identity();
    let mut rng = common::rng(9);
    for model in common::models() {
        let v = model.arm_angle_reference;
        let mut worse = Vec::new();
        for _ in 0..400 {
            let mut q = common::random_regular_q(&model, &mut rng, 0.1, 0.1);
            // One or two joints exactly at a limit.
            for _ in 0..rng.random_range(1..=2) {
                let i = rng.random_range(0..7);
                q[i] = if rng.random_bool(0.5) { model.q_min[i] } else { model.q_max[i] };
            }
            let pose = forward(&model, &base, &q);
            let mut target = TaskTarget::of(&pose, &v);
            // A teleop cycle's worth of motion and a little more: 1–5 mm.
            let dir = controller::Vec3::from_fn(|_, _| rng.random_range(-1.0..1.0)).normalize();
            target.position += dir * rng.random_range(0.001..0.005);
            let out = config_control::solve(&model, &base, &q, &target, &Params::servo(&model, 0.0025, 4));
            for i in 0..7 {
                assert!(out.q[i] >= model.q_min[i] - 1e-12 && out.q[i] <= model.q_max[i] + 1e-12);
            }
            let before = (target.position - pose.t).norm();
            let got = forward(&model, &base, &out.q);
            let after = (target.position - got.t).norm()
                + so3::log(&(got.rotation() * pose.rotation().transpose())).norm() * 0.1;
            if after > before * (1.0 + 1e-6) {
                worse.push((before, after));
            }
        }
        assert!(
            worse.is_empty(),
            "{}: {} of 400 steps left the tool farther from its target than they found it, e.g. {:?}",
            model.name,
            worse.len(),
            worse.first()
        );
    }
}

/// The task-speed cap (`Params::task_speed`): a task error left by a held
/// arm is closed no faster than the cap, where the joints' speed limits
/// alone would take the tool there at up to a metre a second.
#[test]
fn a_left_over_task_error_is_closed_at_the_task_speed_cap() {
    let base = Isometry3::identity();
    let mut rng = common::rng(11);
    let dt = 0.0025;
    for model in common::models() {
        let v = model.arm_angle_reference;
        let mut faster_uncapped = 0;
        for _ in 0..100 {
            let q = common::random_regular_q(&model, &mut rng, 0.1, 0.1);
            let pose = forward(&model, &base, &q);
            let mut target = TaskTarget::of(&pose, &v);
            let dir = controller::Vec3::from_fn(|_, _| rng.random_range(-1.0..1.0)).normalize();
            target.position += dir * 0.05;
            target.rotation = so3::exp(&(dir * 0.2)) * target.rotation;
            let capped = Params { task_speed: Some((0.1, 0.5)), ..Params::servo(&model, dt, 8) };
            let out = config_control::solve(&model, &base, &q, &target, &capped);
            let got = forward(&model, &base, &out.q);
            let moved = (got.t - pose.t).norm();
            let turned = so3::log(&(got.rotation() * pose.rotation().transpose())).norm();
            assert!(out.task_speed_limited);
            assert!(moved <= 0.1 * dt * (1.0 + 1e-3), "{}: the tool moved {moved} m in one call", model.name);
            assert!(
                turned <= 0.5 * dt * (1.0 + 1e-3),
                "{}: the tool turned {turned} rad in one call",
                model.name
            );
            // The residual is the target's, not the call's shortened goal.
            assert!(out.residual.position > 0.04);
            let free = config_control::solve(&model, &base, &q, &target, &Params::servo(&model, dt, 8));
            let free_moved = (forward(&model, &base, &free.q).t - pose.t).norm();
            faster_uncapped += usize::from(free_moved > 2.0 * moved);
        }
        assert!(faster_uncapped > 50, "{}: the cap changed nothing ({faster_uncapped} of 100)", model.name);
    }
}
