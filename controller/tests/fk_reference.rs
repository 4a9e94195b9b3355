//! Forward kinematics of iiwa14 and Panda against vectors made by an
//! independent implementation (roboticstoolbox-python, from the DH tables;
//! `tests/data/make_fk_reference.py` made `tests/data/fk_reference.json`).
#![allow(clippy::unwrap_used)] // test data: a malformed fixture is a failed test

use controller::JointVector;
use controller::kinematics::forward;
use controller::model::ArmModel;
use nalgebra::{Isometry3, Matrix3};
use serde_json::Value;

fn v3(v: &Value) -> controller::Vec3 {
    let a: Vec<f64> = serde_json::from_value(v.clone()).unwrap();
    controller::Vec3::new(a[0], a[1], a[2])
}

#[test]
fn forward_kinematics_agrees_with_roboticstoolbox() {
    let doc: Value = serde_json::from_str(include_str!("data/fk_reference.json")).unwrap();
    for name in ["iiwa14", "panda"] {
        let model = ArmModel::load(name).unwrap();
        let cases = doc[name].as_array().unwrap();
        assert_eq!(cases.len(), 50);
        for c in cases {
            let q: Vec<f64> = serde_json::from_value(c["q"].clone()).unwrap();
            let pose = forward(&model, &Isometry3::identity(), &JointVector::from_row_slice(&q));
            for (key, ours) in [("S", pose.s), ("E", pose.e), ("W", pose.w), ("T", pose.t)] {
                let theirs = v3(&c[key]);
                assert!((ours - theirs).norm() < 1e-12, "{name} {key}: {ours:?} vs {theirs:?} at q={q:?}");
            }
            let rows: Vec<Vec<f64>> = serde_json::from_value(c["R"].clone()).unwrap();
            let r = Matrix3::from_fn(|i, j| rows[i][j]);
            let dr = (pose.rotation() - r).norm();
            assert!(dr < 1e-12, "{name} R differs by {dr:e} at q={q:?}");
        }
    }
}
