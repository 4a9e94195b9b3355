//! Both Jacobians against central finite differences: ≥ 1000 random
//! configurations per model, agreement ≤ 1e-6 relative.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)] // test code: a panic is a failed test; exact zeros are asserted on purpose

mod common;

use controller::arm_angle::wrap;
use controller::kinematics::forward;
use controller::so3;
use nalgebra::Isometry3;

const H: f64 = 1e-6;

/// Relative error with a floor, so near-zero columns compare absolutely.
fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale.max(1.0)
}

#[test]
fn pose_jacobian_matches_central_differences() {
    let base = Isometry3::identity();
    let mut rng = common::rng(1);
    for model in common::models() {
        let mut worst = 0.0f64;
        for _ in 0..1000 {
            let q = common::random_q(&model, &mut rng, 0.0);
            let j = forward(&model, &base, &q).pose_jacobian();
            let scale = j.abs().max();
            for i in 0..7 {
                let plus = forward(&model, &base, &(q + common::unit(i) * H));
                let minus = forward(&model, &base, &(q - common::unit(i) * H));
                let dv = (plus.t - minus.t) / (2.0 * H);
                let dw = so3::log(&(plus.rotation() * minus.rotation().transpose())) / (2.0 * H);
                for r in 0..3 {
                    worst = worst.max(rel(j[(r, i)], dv[r], scale));
                    worst = worst.max(rel(j[(r + 3, i)], dw[r], scale));
                }
            }
        }
        assert!(worst <= 1e-6, "{}: worst relative error {worst:e}", model.name);
    }
}

#[test]
fn arm_angle_jacobian_matches_central_differences() {
    let base = Isometry3::identity();
    let mut rng = common::rng(2);
    for model in common::models() {
        let v = model.arm_angle_reference;
        let mut worst = 0.0f64;
        let mut n = 0;
        while n < 1000 {
            // φ must be defined with some margin for differences to mean anything.
            let q = common::random_regular_q(&model, &mut rng, 0.0, 0.02);
            let pose = forward(&model, &base, &q);
            let (angle, row) = pose.arm_angle_jacobian(&model, &v);
            assert!(angle.defined);
            let scale = row.abs().max();
            for i in 0..7 {
                let p = forward(&model, &base, &(q + common::unit(i) * H)).arm_angle(&v).phi;
                let m = forward(&model, &base, &(q - common::unit(i) * H)).arm_angle(&v).phi;
                let fd = wrap(p - m) / (2.0 * H);
                worst = worst.max(rel(row[i], fd, scale));
            }
            n += 1;
        }
        assert!(worst <= 1e-6, "{}: worst relative error {worst:e}", model.name);
    }
}

#[test]
fn arm_angle_row_is_zero_where_phi_is_undefined() {
    let model = controller::model::ArmModel::load("iiwa14").unwrap();
    // q = 0: the iiwa stands straight up, S–W ∥ v = z and the arm is straight.
    let pose = forward(&model, &Isometry3::identity(), &controller::JointVector::zeros());
    let (angle, row) = pose.arm_angle_jacobian(&model, &model.arm_angle_reference);
    assert!(!angle.defined);
    assert!(row.iter().all(|x| *x == 0.0));
}
