//! Absolute stability of the avoidance loop by the Popov criterion
//! (docs/method.md §7, corrected).
//!
//! Inner loop per axis `G(s) = b/(s² + a·s + b)` (a = 2ξω, b = ω²), outer
//! PI `K(s) = k_p + k_i/s`, in series with the nonlinear gain k ∈ [0, 1]:
//!
//! - `W(s) = G(s)K(s) = b(k_p·s + k_i) / (s·(s² + a·s + b))` (eq. 16);
//! - `Re W(jω) = b·[k_p(b − ω²) − a·k_i] / (a²ω² + (b − ω²)²)` (eq. 17);
//! - `ω·Im W(jω) = −b·[ω²(a·k_p − k_i) + b·k_i] / (a²ω² + (b − ω²)²)` (eq. 18);
//! - k_i ≤ a·k_p: the Popov plot never crosses the real axis, any k ∈ (0, ∞);
//! - k_i > a·k_p: it crosses at `ω_o² = b·k_i/(k_i − a·k_p)` (eq. 19), where
//!   `Re W = (a·k_p − k_i)/a` (eq. 20), so `k_max = a/(k_i − a·k_p)` (eq. 21).
//!
//! The nonlinear gain's range [0, 1] is safe when 1 < k_max.

/// The inner loop the gains of `bridge run` and of scenario files are
/// checked against (a = 2ξω, b = ω²; ξ = 1, ω = 20 rad/s,
/// docs/avoidance.md).
pub const INNER_A: f64 = 40.0;
/// The inner loop's stiffness b (s⁻²); see [`INNER_A`].
pub const INNER_B: f64 = 400.0;

/// Bad arguments.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StabilityError {
    /// A parameter that must be positive is not.
    #[error("{name} = {value}: must be a finite number > 0")]
    Positive {
        /// The parameter's name.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A parameter that must be non-negative is not.
    #[error("{name} = {value}: must be a finite number ≥ 0")]
    NonNegative {
        /// The parameter's name.
        name: &'static str,
        /// The value given.
        value: f64,
    },
}

/// The loop's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Loop {
    /// The inner loop's damping a (s⁻¹), of `ẍ + a·ẋ + b·x = b·u`.
    pub a: f64,
    /// The inner loop's stiffness b (s⁻²).
    pub b: f64,
    /// The proportional gain k_p.
    pub kp: f64,
    /// The integral gain k_i (s⁻¹).
    pub ki: f64,
}

/// The result of the analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Popov {
    /// Whether the Popov plot crosses the real axis (eq. 19).
    pub crosses: bool,
    /// ω_o (rad/s), when the plot crosses the real axis.
    pub omega_o: Option<f64>,
    /// Re W(jω_o), when it crosses.
    pub re_w_at_crossing: Option<f64>,
    /// k_max; `None` = unbounded.
    pub k_max: Option<f64>,
    /// [0, 1] ⊂ (0, k_max).
    pub gain_range_stable: bool,
}

impl Loop {
    /// a, b and k_i must be > 0 (k_i = 0 has no integral: nothing holds the
    /// arm out); k_p ≥ 0 (the paper's worked example has k_p = 0).
    pub fn new(a: f64, b: f64, kp: f64, ki: f64) -> Result<Self, StabilityError> {
        for (name, value) in [("a", a), ("b", b), ("ki", ki)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(StabilityError::Positive { name, value });
            }
        }
        if !(kp.is_finite() && kp >= 0.0) {
            return Err(StabilityError::NonNegative { name: "kp", value: kp });
        }
        Ok(Loop { a, b, kp, ki })
    }

    /// Re W(jω), eq. 17.
    pub fn re_w(&self, w: f64) -> f64 {
        let Loop { a, b, kp, ki } = *self;
        b * (kp * (b - w * w) - a * ki) / (a * a * w * w + (b - w * w).powi(2))
    }

    /// ω·Im W(jω), eq. 18.
    pub fn omega_im_w(&self, w: f64) -> f64 {
        let Loop { a, b, kp, ki } = *self;
        -b * (w * w * (a * kp - ki) + b * ki) / (a * a * w * w + (b - w * w).powi(2))
    }

    /// The Popov analysis (eq. 19–21).
    pub fn popov(&self) -> Popov {
        let Loop { a, b, kp, ki } = *self;
        if ki <= a * kp {
            return Popov {
                crosses: false,
                omega_o: None,
                re_w_at_crossing: None,
                k_max: None,
                gain_range_stable: true,
            };
        }
        let omega_o = (b * ki / (ki - a * kp)).sqrt();
        let re = (a * kp - ki) / a;
        let k_max = a / (ki - a * kp);
        Popov {
            crosses: true,
            omega_o: Some(omega_o),
            re_w_at_crossing: Some(re),
            k_max: Some(k_max),
            gain_range_stable: k_max > 1.0,
        }
    }
}

/// a from a measured settling time of the inner loop's step response:
/// t_s ≈ 10/a (docs/method.md §7).
pub fn a_from_settling_time(t_s: f64) -> Result<f64, StabilityError> {
    if !(t_s.is_finite() && t_s > 0.0) {
        return Err(StabilityError::Positive { name: "settling-time", value: t_s });
    }
    Ok(10.0 / t_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_worked_example() {
        // G = 25/(s² + 10s + 25), k_i = 2.
        let p = Loop::new(10.0, 25.0, 0.0, 2.0).unwrap().popov();
        assert!(p.crosses);
        assert!((p.k_max.unwrap() - 5.0).abs() < 1e-12);
        assert!((p.re_w_at_crossing.unwrap() + 0.2).abs() < 1e-12);
        assert!(p.gain_range_stable);
        let q = Loop::new(10.0, 25.0, 2.0, 2.0).unwrap().popov();
        assert!(!q.crosses && q.k_max.is_none() && q.gain_range_stable);
    }

    #[test]
    fn eq_20_is_eq_17_at_the_crossing_and_eq_18_vanishes_there() {
        for (a, b, kp, ki) in [(10.0, 25.0, 0.0, 2.0), (40.0, 400.0, 0.2, 20.0), (3.0, 7.0, 0.1, 9.0)] {
            let l = Loop::new(a, b, kp, ki).unwrap();
            let p = l.popov();
            let w = p.omega_o.unwrap();
            assert!((l.re_w(w) - p.re_w_at_crossing.unwrap()).abs() < 1e-12);
            assert!(l.omega_im_w(w).abs() < 1e-12);
        }
    }

    #[test]
    fn eq_17_and_18_are_the_real_and_imaginary_parts_of_w() {
        // Independent: evaluate W(jω) with complex arithmetic.
        let l = Loop::new(10.0, 25.0, 0.7, 2.0).unwrap();
        for w in [0.1, 1.0, 3.0, 7.0, 40.0] {
            let (re_num, im_num) = (l.b * l.ki, l.b * l.kp * w); // b(kp jω + ki)
            // s(s² + a s + b) at s = jω: −a ω² + j(bω − ω³)
            let (re_den, im_den) = (-l.a * w * w, l.b * w - w * w * w);
            let d = re_den * re_den + im_den * im_den;
            let re = (re_num * re_den + im_num * im_den) / d;
            let im = (im_num * re_den - re_num * im_den) / d;
            assert!((l.re_w(w) - re).abs() < 1e-12);
            assert!((l.omega_im_w(w) - w * im).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_arguments_are_refused() {
        assert!(Loop::new(0.0, 25.0, 0.0, 2.0).is_err());
        assert!(Loop::new(10.0, -1.0, 0.0, 2.0).is_err());
        assert!(Loop::new(10.0, 25.0, f64::NAN, 2.0).is_err());
        assert!(Loop::new(10.0, 25.0, 0.0, 0.0).is_err());
        assert!(a_from_settling_time(0.0).is_err());
        assert!((a_from_settling_time(2.0).unwrap() - 5.0).abs() < 1e-15);
    }
}
