//! Rotation helpers on SO(3), all allocation-free.
//!
//! Conventions used across standoff:
//! - a *rotation vector* (axis·angle) is expressed in the world frame;
//! - roll/pitch/yaw are fixed-axis X-Y-Z angles: `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.

use crate::Vec3;
use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion};

/// Rotation by `angle` about the unit vector `axis` (Rodrigues' formula
/// `R = I + sin θ [ω]× + (1 − cos θ) [ω]×²`).
#[inline]
pub fn rodrigues(axis: &Vec3, angle: f64) -> Matrix3<f64> {
    let k = axis.cross_matrix();
    let (s, c) = angle.sin_cos();
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// The log map: the rotation vector ω with `exp([ω]×) = R`, |ω| ∈ [0, π].
/// Computed through the unit quaternion, which stays accurate near θ = π
/// where the skew-part formula loses precision.
#[inline]
pub fn log(r: &Matrix3<f64>) -> Vec3 {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    q.scaled_axis()
}

/// The exponential map: rotation matrix of the rotation vector `w`.
#[inline]
pub fn exp(w: &Vec3) -> Matrix3<f64> {
    let angle = w.norm();
    if angle < 1e-300 {
        return Matrix3::identity();
    }
    rodrigues(&(w / angle), angle)
}

/// Rotation from fixed-axis roll/pitch/yaw: `Rz(yaw)·Ry(pitch)·Rx(roll)`.
#[inline]
pub fn from_rpy(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    *Rotation3::from_euler_angles(roll, pitch, yaw).matrix()
}

/// Roll/pitch/yaw of `R = Rz(yaw)·Ry(pitch)·Rx(roll)`, pitch in [−π/2, π/2].
/// At pitch = ±π/2 (gimbal lock) roll is set to 0 and yaw carries the rest.
#[inline]
pub fn to_rpy(r: &Matrix3<f64>) -> [f64; 3] {
    let (roll, pitch, yaw) = Rotation3::from_matrix_unchecked(*r).euler_angles();
    [roll, pitch, yaw]
}

/// A unit vector, or `None` for a (near-)zero or non-finite input.
#[inline]
pub fn unit(v: &Vec3) -> Option<Unit<Vec3>> {
    if !v.iter().all(|x| x.is_finite()) {
        return None;
    }
    Unit::try_new(*v, 1e-300)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_inverts_exp_including_near_pi() {
        for w in [
            Vec3::new(0.1, -0.2, 0.3),
            Vec3::new(0.0, 0.0, 3.0),
            Vec3::new(1.0, 1.0, 1.0).normalize() * (std::f64::consts::PI - 1e-9),
        ] {
            let back = log(&exp(&w));
            assert!((back - w).norm() < 1e-7, "{w:?} -> {back:?}");
        }
    }

    #[test]
    fn rpy_matches_the_stated_product_of_elementary_rotations() {
        let (r, p, y) = (0.3, -0.4, 1.1);
        let rx = rodrigues(&Vec3::x(), r);
        let ry = rodrigues(&Vec3::y(), p);
        let rz = rodrigues(&Vec3::z(), y);
        let m = from_rpy(r, p, y);
        assert!((m - rz * ry * rx).norm() < 1e-14);
        let back = to_rpy(&m);
        assert!((back[0] - r).abs() < 1e-12 && (back[1] - p).abs() < 1e-12 && (back[2] - y).abs() < 1e-12);
    }
}
