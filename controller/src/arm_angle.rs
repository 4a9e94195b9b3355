//! The arm angle φ (docs/method.md §1) and its analytic 1×7 Jacobian.
//!
//! With u = (W − S)/|W − S| and v̂ the user reference vector,
//! v⊥ = v̂ − (v̂·u)u and e⊥ = (E − S) − ((E − S)·u)u, and
//!
//! `φ = atan2(u·(v⊥ × e⊥), v⊥·e⊥)`,
//!
//! the angle from the reference plane (S, W, v̂) to the arm plane (S, E, W),
//! signed by the right-hand rule about S→W.
//!
//! Writing x = v⊥·e⊥ and y = u·(v⊥ × e⊥), `dφ = (x·dy − y·dx)/(x² + y²)`
//! with, for each joint's column (dS, dE, dW from the point Jacobians):
//! - dw = dW − dS, du = (I − uuᵀ)·dw/|w|;
//! - dv⊥ = −(v̂·du)u − (v̂·u)du;
//! - de⊥ = de − (de·u + e·du)u − (e·u)du, de = dE − dS;
//! - dx = dv⊥·e⊥ + v⊥·de⊥; dy = du·(v⊥×e⊥) + u·(dv⊥×e⊥) + u·(v⊥×de⊥).
//!
//! The angle is undefined when u ∥ v̂ (v⊥ = 0) and when the arm is
//! stretched straight or folded (e⊥ = 0); both are reported instead of
//! dividing by zero.

use crate::kinematics::ArmPose;
use crate::model::ArmModel;
use crate::{ArmAngleJacobian, N_JOINTS, Vec3};

/// Below this, |v⊥| (a sine) or |e⊥|/|E − S| counts as zero: φ is undefined.
pub const UNDEFINED_BELOW: f64 = 1e-9;

/// The arm angle and how well defined it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmAngle {
    /// φ in (−π, π] (rad); 0 when undefined.
    pub phi: f64,
    /// |v⊥| = sin of the angle between S→W and v̂ (0 = singular).
    pub reference_sine: f64,
    /// |e⊥|/|E − S| = sin of the angle between S→E and S→W (0 = arm straight).
    pub elbow_sine: f64,
    /// Whether φ is defined here.
    pub defined: bool,
}

struct Geometry {
    u: Vec3,
    n: f64,
    e: Vec3,
    v_perp: Vec3,
    e_perp: Vec3,
}

fn geometry(s: &Vec3, e: &Vec3, w: &Vec3, v: &Vec3) -> Option<Geometry> {
    let sw = w - s;
    let n = sw.norm();
    if !(n > 1e-12) {
        return None;
    }
    let u = sw / n;
    let es = e - s;
    let v_perp = v - u * v.dot(&u);
    let e_perp = es - u * es.dot(&u);
    Some(Geometry { u, n, e: es, v_perp, e_perp })
}

/// φ of the points S, E, W with reference vector `v` (unit).
pub fn arm_angle(s: &Vec3, e: &Vec3, w: &Vec3, v: &Vec3) -> ArmAngle {
    let Some(g) = geometry(s, e, w, v) else {
        return ArmAngle { phi: 0.0, reference_sine: 0.0, elbow_sine: 0.0, defined: false };
    };
    let es_norm = g.e.norm().max(1e-300);
    let reference_sine = g.v_perp.norm();
    let elbow_sine = g.e_perp.norm() / es_norm;
    let defined = reference_sine > UNDEFINED_BELOW && elbow_sine > UNDEFINED_BELOW;
    let phi = if defined {
        let x = g.v_perp.dot(&g.e_perp);
        let y = g.u.dot(&g.v_perp.cross(&g.e_perp));
        y.atan2(x)
    } else {
        0.0
    };
    ArmAngle { phi, reference_sine, elbow_sine, defined }
}

impl ArmPose {
    /// φ of this pose with reference vector `v` (unit, world frame).
    pub fn arm_angle(&self, v: &Vec3) -> ArmAngle {
        arm_angle(&self.s, &self.e, &self.w, v)
    }

    /// φ and ∂φ/∂q (analytic, see the module docs). The row is zero where φ
    /// is undefined.
    pub fn arm_angle_jacobian(&self, model: &ArmModel, v: &Vec3) -> (ArmAngle, ArmAngleJacobian) {
        let angle = self.arm_angle(v);
        let mut row = ArmAngleJacobian::zeros();
        if !angle.defined {
            return (angle, row);
        }
        let Some(g) = geometry(&self.s, &self.e, &self.w, v) else {
            return (angle, row);
        };
        let js = self.point_jacobian(&self.s, model.shoulder.link);
        let je = self.point_jacobian(&self.e, model.elbow.link);
        let jw = self.point_jacobian(&self.w, model.wrist.link);
        let (u, ve, vp, ep) = (g.u, g.e, g.v_perp, g.e_perp);
        let x = vp.dot(&ep);
        let vxe = vp.cross(&ep);
        let y = u.dot(&vxe);
        let den = x * x + y * y;
        let vu = v.dot(&u);
        let eu = ve.dot(&u);
        for i in 0..N_JOINTS {
            let ds: Vec3 = js.column(i).into();
            let dwv = Vec3::from(jw.column(i)) - ds;
            let de = Vec3::from(je.column(i)) - ds;
            let du = (dwv - u * u.dot(&dwv)) / g.n;
            let dvp = -(u * v.dot(&du) + du * vu);
            let dep = de - u * (de.dot(&u) + ve.dot(&du)) - du * eu;
            let dx = dvp.dot(&ep) + vp.dot(&dep);
            let dy = du.dot(&vxe) + u.dot(&dvp.cross(&ep)) + u.dot(&vp.cross(&dep));
            row[i] = (x * dy - y * dx) / den;
        }
        (angle, row)
    }
}

/// The elbow E that S and W and the arm angle φ place (the inverse of
/// [`arm_angle`] for fixed upper-arm and forearm lengths `l_se`, `l_ew`):
/// E lies on the circle where the spheres |E − S| = l_se and
/// |E − W| = l_ew meet, centre `C = S + a·u` with
/// `a = (l_se² − l_ew² + |W − S|²)/(2|W − S|)`, radius `ρ = √(l_se² − a²)`,
/// at `E = C + ρ(cos φ·v̂⊥ + sin φ·u × v̂⊥)`. `None` where φ is undefined
/// (u ∥ v̂) or W is out of reach (the spheres do not meet).
pub fn elbow_at(s: &Vec3, w: &Vec3, phi: f64, v: &Vec3, l_se: f64, l_ew: f64) -> Option<Vec3> {
    let sw = w - s;
    let n = sw.norm();
    if !(n > 1e-12) {
        return None;
    }
    let u = sw / n;
    let v_perp = v - u * v.dot(&u);
    let vn = v_perp.norm();
    if !(vn > UNDEFINED_BELOW) {
        return None;
    }
    let a = (l_se * l_se - l_ew * l_ew + n * n) / (2.0 * n);
    let rho2 = l_se * l_se - a * a;
    if !(rho2 >= 0.0) {
        return None;
    }
    let vp = v_perp / vn;
    Some(s + u * a + (vp * phi.cos() + u.cross(&vp) * phi.sin()) * rho2.sqrt())
}

/// Wrap an angle difference to (−π, π].
#[inline]
pub fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI { r - two_pi } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phi_is_the_signed_angle_about_s_to_w() {
        // S at the origin, W along +x, v = z. An elbow out along +z gives
        // φ = 0. Turning v̂ = z by +90° about +x (right-hand rule) gives −y,
        // so an elbow along −y is at φ = +π/2 and one along +y at −π/2.
        let s = Vec3::zeros();
        let w = Vec3::new(1.0, 0.0, 0.0);
        let v = Vec3::z();
        let at = |e: Vec3| arm_angle(&s, &e, &w, &v).phi;
        assert!(at(Vec3::new(0.5, 0.0, 0.3)).abs() < 1e-15);
        assert!((at(Vec3::new(0.5, -0.3, 0.0)) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((at(Vec3::new(0.5, 0.3, 0.0)) + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn undefined_cases_are_reported_not_divided() {
        let s = Vec3::zeros();
        let v = Vec3::z();
        // S–W along v.
        let a = arm_angle(&s, &Vec3::new(0.1, 0.0, 0.5), &Vec3::new(0.0, 0.0, 1.0), &v);
        assert!(!a.defined && a.phi == 0.0 && a.reference_sine < 1e-12);
        // E on the S–W line (stretched).
        let b = arm_angle(&s, &Vec3::new(0.5, 0.0, 0.0), &Vec3::new(1.0, 0.0, 0.0), &v);
        assert!(!b.defined && b.elbow_sine < 1e-12);
        // S = W.
        assert!(!arm_angle(&s, &Vec3::x(), &s, &v).defined);
    }

    /// `elbow_at` inverts `arm_angle`: from random S, E, W, v the elbow
    /// it places at φ(S, E, W) is E, and it keeps both link lengths at any
    /// other φ, which `arm_angle` reads back.
    #[test]
    fn elbow_at_places_the_elbow_that_arm_angle_reads() {
        let mut x = 0x9e37_79b9_7f4a_7c15_u64;
        let mut r = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut checked = 0;
        for _ in 0..1000 {
            let s = Vec3::new(r(), r(), r());
            let e = s + Vec3::new(r(), r(), r()) * 0.5;
            let w = e + Vec3::new(r(), r(), r()) * 0.5;
            let v = Vec3::new(r(), r(), r()).normalize();
            let a = arm_angle(&s, &e, &w, &v);
            if !(a.defined && a.reference_sine > 1e-3 && a.elbow_sine > 1e-3) {
                continue;
            }
            let (l1, l2) = ((e - s).norm(), (w - e).norm());
            let back = elbow_at(&s, &w, a.phi, &v, l1, l2).unwrap();
            assert!((back - e).norm() < 1e-9, "{back:?} vs {e:?}");
            let phi = a.phi + r() * 3.0;
            let other = elbow_at(&s, &w, phi, &v, l1, l2).unwrap();
            assert!(((other - s).norm() - l1).abs() < 1e-9 && ((other - w).norm() - l2).abs() < 1e-9);
            assert!(wrap(arm_angle(&s, &other, &w, &v).phi - phi).abs() < 1e-9);
            checked += 1;
        }
        assert!(checked > 500, "{checked}");
        // Out of reach, and u ∥ v̂.
        assert!(elbow_at(&Vec3::zeros(), &Vec3::x(), 0.0, &Vec3::z(), 0.3, 0.3).is_none());
        assert!(elbow_at(&Vec3::zeros(), &Vec3::z(), 0.0, &Vec3::z(), 0.8, 0.8).is_none());
    }

    #[test]
    fn wrap_is_in_half_open_interval() {
        use std::f64::consts::PI;
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap(-PI) - PI).abs() < 1e-12);
        assert!((wrap(0.5 - 4.0 * PI) - 0.5).abs() < 1e-12);
    }
}
