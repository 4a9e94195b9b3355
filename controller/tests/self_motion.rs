//! Self-motion (docs/method.md §1): changing only φ through configuration control
//! leaves the tool pose fixed and moves E about the S–W axis.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)] // test code: a panic is a failed test; exact zeros are asserted on purpose

mod common;

use controller::config_control::{self, Params, TaskTarget};
use controller::kinematics::forward;
use controller::model::ArmModel;
use controller::so3;
use nalgebra::Isometry3;

#[test]
fn a_phi_change_keeps_the_tool_still_for_every_model() {
    let base = Isometry3::identity();
    let mut rng = common::rng(3);
    for model in common::models() {
        let v = model.arm_angle_reference;
        let mut done = 0;
        let mut tries = 0;
        while done < 50 {
            tries += 1;
            assert!(tries < 1000, "{}: too few configurations reach their φ target", model.name);
            let q0 = common::random_regular_q(&model, &mut rng, 0.15, 0.15);
            let start = forward(&model, &base, &q0);
            let mut target = TaskTarget::of(&start, &v);
            target.phi += 0.2;
            let params = Params { max_iterations: 300, ..Params::for_model(&model) };
            let out = config_control::solve(&model, &base, &q0, &target, &params);
            if !out.converged {
                // A joint limit inside the self-motion manifold: legitimate, but not this test's case.
                assert!(
                    out.position_limited || out.damping > 0.0,
                    "{}: stalled with no reason: {out:?}",
                    model.name
                );
                continue;
            }
            let end = forward(&model, &base, &out.q);
            assert!((end.t - start.t).norm() < 1e-6, "{}: T moved {}", model.name, (end.t - start.t).norm());
            let drot = so3::log(&(end.rotation() * start.rotation().transpose())).norm();
            assert!(drot < 1e-6, "{}: R moved {drot}", model.name);
            assert!(controller::arm_angle::wrap(end.arm_angle(&v).phi - target.phi).abs() < 1e-6);
            // S and W stay where they were: they ride on the base and on the tool side of joint 7.
            assert!((end.s - start.s).norm() < 1e-6 && (end.w - start.w).norm() < 1e-6);
            done += 1;
        }
    }
}

/// On the S-R-S iiwa, E moves on a circle about the S–W axis: constant
/// distance to the axis, constant foot point, and the turn angle equals Δφ.
#[test]
fn on_the_iiwa_the_elbow_moves_on_a_circle_about_sw() {
    let model = ArmModel::load("iiwa14").unwrap();
    let base = Isometry3::identity();
    let v = model.arm_angle_reference;
    let mut rng = common::rng(4);
    let mut checked = 0;
    while checked < 30 {
        let q0 = common::random_regular_q(&model, &mut rng, 0.2, 0.2);
        let start = forward(&model, &base, &q0);
        let u = (start.w - start.s).normalize();
        let foot = |e: &controller::Vec3| start.s + u * (e - start.s).dot(&u);
        let (h0, r0) = (foot(&start.e), (start.e - foot(&start.e)).norm());
        let mut q = q0;
        let mut target = TaskTarget::of(&start, &v);
        let mut ok = true;
        for _ in 0..10 {
            target.phi += 0.05;
            let out = config_control::solve(&model, &base, &q, &target, &Params::for_model(&model));
            if !out.converged {
                ok = false;
                break;
            }
            q = out.q;
            let p = forward(&model, &base, &q);
            let h = foot(&p.e);
            assert!((h - h0).norm() < 1e-6, "foot point moved {}", (h - h0).norm());
            assert!(((p.e - h).norm() - r0).abs() < 1e-6, "radius changed");
        }
        if !ok {
            continue;
        }
        // Total turn of E about u equals the total φ change (0.5 rad).
        let p = forward(&model, &base, &q);
        let a = (start.e - h0).normalize();
        let b = (p.e - h0).normalize();
        let turn = u.dot(&a.cross(&b)).atan2(a.dot(&b));
        assert!((turn - 0.5).abs() < 1e-6, "turned {turn}");
        checked += 1;
    }
}
