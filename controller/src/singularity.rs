//! Geometric singularity measures (docs/method.md §1: report singularities, never
//! divide by zero).
//!
//! Each measure is a sine in [0, 1]; 0 is exactly singular:
//!
//! | flag | measure | meaning |
//! |---|---|---|
//! | `arm_angle_reference` | |v⊥| = sin∠(S→W, v̂) | the reference plane is undefined |
//! | `elbow_straight` | |e⊥|/|E−S| = sin∠(S→E, S→W) | arm stretched or folded: φ undefined, workspace boundary |
//! | `shoulder` | |ω̂₁ × ω̂₃| | roll axes 1 and 3 aligned: one task direction lost |
//! | `wrist` | |ω̂₅ × ω̂₇| | roll axes 5 and 7 aligned (the wrist singularity) |
//!
//! A fifth flag, `augmented_jacobian`, reports a small σ_min of the whole
//! augmented Jacobian ([`augmented_sigma_min`]); offset arms have
//! singularities that none of the four geometric tests see.
//!
//! These are cheap (a few cross products), so configuration control can
//! raise its damping from them every iteration instead of taking an SVD.

use crate::arm_angle::ArmAngle;
use crate::kinematics::ArmPose;

/// The four measures, each sin of an angle (0 = singular).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularityMeasures {
    /// sin of the angle between the reference v̂ and S–W (φ undefined at 0).
    pub arm_angle_reference: f64,
    /// sin of the angle between S→E and S→W (the arm straight at 0).
    pub elbow_straight: f64,
    /// sin of the angle between joint axes 1 and 3 (shoulder singular at 0).
    pub shoulder: f64,
    /// sin of the angle between joint axes 5 and 7 (wrist singular at 0).
    pub wrist: f64,
}

/// Flag names, in the order of [`SingularityMeasures::as_array`].
pub const NAMES: [&str; 4] = ["arm_angle_reference", "elbow_straight", "shoulder", "wrist"];

impl SingularityMeasures {
    /// The measures at `pose`, with its arm angle.
    pub fn of(pose: &ArmPose, angle: &ArmAngle) -> Self {
        SingularityMeasures {
            arm_angle_reference: angle.reference_sine,
            elbow_straight: angle.elbow_sine,
            shoulder: pose.axes[0].cross(&pose.axes[2]).norm(),
            wrist: pose.axes[4].cross(&pose.axes[6]).norm(),
        }
    }

    /// The four, in [`NAMES`]' order.
    pub fn as_array(&self) -> [f64; 4] {
        [self.arm_angle_reference, self.elbow_straight, self.shoulder, self.wrist]
    }

    /// The smallest measure.
    pub fn min(&self) -> f64 {
        self.as_array().into_iter().fold(f64::INFINITY, f64::min)
    }

    /// Bit set of the measures below `threshold` (bit i ↔ `NAMES[i]`).
    pub fn flags(&self, threshold: f64) -> SingularFlags {
        let mut bits = 0u8;
        for (i, m) in self.as_array().into_iter().enumerate() {
            if !(m >= threshold) {
                bits |= 1 << i;
            }
        }
        SingularFlags(bits)
    }
}

/// Which singularities are near (a bit set over [`NAMES`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SingularFlags(pub u8);

impl SingularFlags {
    /// No flag is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The flag named `name` is set (an unknown name is not).
    pub fn contains(self, name: &str) -> bool {
        NAMES.iter().position(|n| *n == name).is_some_and(|i| self.0 & (1 << i) != 0)
    }

    /// The names of the set flags.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        NAMES.into_iter().enumerate().filter(move |(i, _)| self.0 & (1 << i) != 0).map(|(_, n)| n)
    }
}

/// Default: a measure under sin(3°) is reported as "near singular".
pub const REPORT_THRESHOLD: f64 = 0.052;

/// σ_min of the augmented 7×7 Jacobian `[J_pose; ∂φ/∂q]` by a full SVD.
/// For reports (`bridge kin`), not the servo path: configuration control
/// estimates it far more cheaply.
pub fn augmented_sigma_min(pose: &ArmPose, model: &crate::model::ArmModel, v: &crate::Vec3) -> f64 {
    let (_, row) = pose.arm_angle_jacobian(model, v);
    let mut j = crate::Matrix7::zeros();
    j.fixed_view_mut::<6, 7>(0, 0).copy_from(&pose.pose_jacobian());
    j.fixed_view_mut::<1, 7>(6, 0).copy_from(&row);
    j.singular_values().min()
}

/// Below this σ_min the augmented Jacobian is reported as near singular.
pub const AUGMENTED_REPORT_THRESHOLD: f64 = 0.01;
