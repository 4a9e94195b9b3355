//! Helpers shared by the controller's integration tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use controller::kinematics::forward;
use controller::model::ArmModel;
use controller::singularity::SingularityMeasures;
use controller::{JointVector, N_JOINTS};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn models() -> Vec<ArmModel> {
    controller::model::BUILTIN_NAMES
        .iter()
        .map(|n| ArmModel::load(n).unwrap_or_else(|e| panic!("{n}: {e}")))
        .collect()
}

/// A uniformly random configuration inside the limits shrunk by `margin` (fraction of the range).
pub fn random_q(model: &ArmModel, rng: &mut impl Rng, margin: f64) -> JointVector {
    JointVector::from_fn(|i, _| {
        let (lo, hi) = (model.q_min[i], model.q_max[i]);
        let m = (hi - lo) * margin;
        rng.random_range(lo + m..=hi - m)
    })
}

/// σ_min of the augmented Jacobian, by a full SVD (the test oracle for
/// the controller's cheap estimate).
pub fn sigma_min(model: &ArmModel, q: &JointVector) -> f64 {
    let p = forward(model, &Isometry3::identity(), q);
    let (_, row) = p.arm_angle_jacobian(model, &model.arm_angle_reference);
    let mut j = controller::Matrix7::zeros();
    j.fixed_view_mut::<6, 7>(0, 0).copy_from(&p.pose_jacobian());
    j.fixed_view_mut::<1, 7>(6, 0).copy_from(&row);
    j.singular_values().min()
}

/// A random configuration whose geometric singularity measures all exceed
/// `min_measure` and whose augmented Jacobian has σ_min > `min_measure / 2`.
pub fn random_regular_q(model: &ArmModel, rng: &mut impl Rng, margin: f64, min_measure: f64) -> JointVector {
    loop {
        let q = random_q(model, rng, margin);
        let pose = forward(model, &Isometry3::identity(), &q);
        let angle = pose.arm_angle(&model.arm_angle_reference);
        if SingularityMeasures::of(&pose, &angle).min() > min_measure
            && sigma_min(model, &q) > min_measure / 2.0
        {
            return q;
        }
    }
}

pub fn unit(i: usize) -> JointVector {
    let mut e = JointVector::zeros();
    e[i] = 1.0;
    e
}

pub const _N: usize = N_JOINTS;

/// The top of a scene file in metres and degrees (D 10 cm, threshold
/// 40 cm, d_r 10 cm) with one arm `arm` of `model` at the origin, base
/// rotated by `base_rpy` (degrees): the sensing tests' cells.
pub fn one_arm_scene(name: &str, model: &str, base_rpy: &str) -> String {
    format!(
        "name = \"{name}\"\nlength_unit = \"m\"\nangle_unit = \"deg\"\ntool_zone = 0.1\n\
         detection_threshold = 0.4\nstand_off = 0.1\n\
         [[arm]]\nname = \"arm\"\nmodel = \"{model}\"\nbase_rpy = {base_rpy}\n"
    )
}
