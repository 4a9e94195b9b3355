//! The intrusion PI loop with its smoothing nonlinear gain (docs/method.md §3,
//! eq. 1–3), shared by the three zones.
//!
//! - intrusion `e = d_r − d_m` (stand-off less measured distance); e ≤ 0 is
//!   no intrusion;
//! - nonlinear gain (eq. 3): `k = 0` for e ≤ 0, `e/d_k` for 0 < e < d_k,
//!   `1` for e ≥ d_k (d_k = 0: a step to 1 for any intrusion);
//! - virtual force (eq. 1): `F = k_i·e + k_p·ė`, with ė from the measured
//!   distance through the filter below (reported, not fed back: the
//!   perturbation of eq. 2 is F's integral, which needs no derivative);
//! - perturbation (eq. 2, vector form): `x⃗_f = k·(K_p e⃗ + K_i ∫e⃗ dt)`,
//!   e⃗ = e·unit(Q − P), gains applied per world component; its **spring
//!   part** `k·K_i ∫e⃗` and **damper part** `k·K_p e⃗` are kept for plots.
//!
//! ## The derivative filter
//! ė is the backward difference of e, low-passed at time constant τ_d:
//! `ė ← ė + (Δt/(τ_d + Δt))·((e − e_prev)/Δt − ė)` (τ_d = 10 ms default:
//! a 16 Hz corner, well above the arm's bandwidth and below the 200 Hz
//! Nyquist rate of a 400 Hz loop, so one quantised distance step does not
//! swing the force).
//!
//! ## The integrator's reset rule (chosen and tested)
//! While e > 0 the integral accumulates. When the intrusion ends (e ≤ 0)
//! it is **not** zeroed: it decays exponentially with time constant
//! τ_reset (default 0.5 s). Zeroing it at the boundary would make an arm
//! held against a surface chatter — leave, lose the integral, fall back in —
//! while holding it forever would kick the arm when it next enters. The
//! perturbation itself needs no reset for continuity: k → 0 as e → 0, so it
//! fades to zero as the arm leaves, and the rate limit bounds every step.
//! ## Anti-windup: a cap on the local gain
//! With k = e/d_k multiplying the integral, the spring part `k·k_i·∫e`
//! has, at a held intrusion, the local gain ∂x_f/∂e = k_i·|∫e|/d_k ≈ D/e
//! (D the perturbation needed). The integral keeps growing while e > 0, so
//! left alone this gain grows without bound: past ≈ 40 the loop through the
//! inner loop's lag and one sample of delay oscillates, e crosses zero, k
//! drops to 0 and the perturbation collapses (seen in Sim 2 before this
//! cap). So the integral is capped at `k_i·|∫e| ≤ G_max·d_k`
//! (`max_local_gain`, default 30): the equilibrium intrusion is then
//! `e = D/G_max` and the largest spring part is `G_max·d_k`. It is also
//! capped at the value whose spring part alone equals `max_perturbation`.
//!
//! ## Rate limit
//! The perturbation changes by at most `rate_limit` per iteration (the
//! paper's Ranger runs: 0.04 cm), in length of its change vector.

use crate::Vec3;

/// Settings of one zone's loop, shared by the three zones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopParams {
    /// d_k (m): the intrusion at which the nonlinear gain reaches 1.
    pub d_k: f64,
    /// Largest change of the perturbation per iteration (m).
    pub rate_limit: f64,
    /// Cap on the perturbation (m) and, through it, on the integral.
    pub max_perturbation: f64,
    /// τ_d (s) of the derivative filter.
    pub derivative_tau: f64,
    /// τ_reset (s): how fast the integral decays once the intrusion ends.
    pub reset_tau: f64,
    /// G_max: cap on the spring part's local gain k_i·|∫e|/d_k (see above).
    pub max_local_gain: f64,
}

impl Default for LoopParams {
    fn default() -> Self {
        LoopParams {
            d_k: 0.005,
            rate_limit: 0.0004,
            max_perturbation: 0.5,
            derivative_tau: 0.01,
            reset_tau: 0.5,
            max_local_gain: 30.0,
        }
    }
}

impl LoopParams {
    /// Whether every setting is finite and in range.
    pub fn is_valid(&self) -> bool {
        [
            self.d_k,
            self.rate_limit,
            self.max_perturbation,
            self.derivative_tau,
            self.reset_tau,
            self.max_local_gain,
        ]
        .iter()
        .all(|x| x.is_finite() && *x >= 0.0)
            && self.rate_limit > 0.0
            && self.reset_tau > 0.0
            && self.max_local_gain > 0.0
    }
}

/// The nonlinear gain k(e) of eq. 3.
#[inline]
pub fn nonlinear_gain(e: f64, d_k: f64) -> f64 {
    if !(e > 0.0) {
        0.0
    } else if e >= d_k {
        1.0
    } else {
        e / d_k
    }
}

/// The state of one zone's PI loop: a vector integral of e⃗, the filtered
/// ė, and the last (rate-limited) output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IntrusionLoop {
    /// ∫e⃗ dt (m·s), world frame.
    pub integral: Vec3,
    /// The filtered ė (m/s).
    pub e_dot: f64,
    e_prev: Option<f64>,
    /// The last intrusion e (m; ≤ 0 when clear).
    pub e: f64,
    /// The last nonlinear gain k.
    pub k: f64,
    /// The last virtual force F = k_i·e + k_p·ė (scalar, m/s units of the gains).
    pub force: f64,
}

/// One update's unlimited output: spring and damper parts (vectors).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PiOutput {
    /// The spring part k·K_i·∫e (m).
    pub spring: Vec3,
    /// The damper part k·K_p·e (m).
    pub damper: Vec3,
}

impl IntrusionLoop {
    /// Advance by `dt` with intrusion `e` along `dir` (unit, P → Q) and
    /// per-component gains; `cap_ki` is the k_i the anti-windup cap is
    /// computed for (callers that apply their gains after this loop pass
    /// unit `kp`, `ki` and their real k_i here). `None` if any input is not
    /// finite (the state is left untouched). When `e ≤ 0` the direction may
    /// be anything finite.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        dt: f64,
        e: f64,
        dir: &Vec3,
        kp: &Vec3,
        ki: &Vec3,
        cap_ki: f64,
        p: &LoopParams,
    ) -> Option<PiOutput> {
        if !(dt > 0.0 && dt.is_finite() && e.is_finite() && dir.iter().all(|x| x.is_finite())) {
            return None;
        }
        // Filtered derivative of e (from the measured distance).
        let raw = self.e_prev.map_or(0.0, |prev| (e - prev) / dt);
        let alpha = dt / (p.derivative_tau + dt);
        self.e_dot += alpha * (raw - self.e_dot);
        self.e_prev = Some(e);
        self.e = e;
        self.k = nonlinear_gain(e, p.d_k);
        let kimax = cap_ki;
        if e > 0.0 {
            self.integral += dir * (e * dt);
            // Anti-windup: the local gain and the spring part stay bounded.
            if kimax > 0.0 {
                let cap = p.max_perturbation.min(p.max_local_gain * p.d_k.max(1e-6)) / kimax;
                let n = self.integral.norm();
                if n > cap {
                    self.integral *= cap / n;
                }
            }
        } else {
            self.integral *= (-dt / p.reset_tau).exp();
        }
        let ev = dir * e.max(0.0);
        self.force = ki.mean() * e.max(0.0) + kp.mean() * self.e_dot;
        Some(PiOutput {
            spring: ki.component_mul(&self.integral) * self.k,
            damper: kp.component_mul(&ev) * self.k,
        })
    }

    /// Forget everything (a new run).
    pub fn reset(&mut self) {
        *self = IntrusionLoop::default();
    }
}

/// Move `current` toward `target` by at most `limit` (vector length).
#[inline]
pub fn rate_limit(current: &Vec3, target: &Vec3, limit: f64) -> Vec3 {
    let d = target - current;
    let n = d.norm();
    if n > limit { current + d * (limit / n) } else { *target }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nonlinear_gain_is_eq_3() {
        assert_eq!(nonlinear_gain(-0.01, 0.005), 0.0);
        assert_eq!(nonlinear_gain(0.0, 0.005), 0.0);
        assert!((nonlinear_gain(0.002, 0.005) - 0.4).abs() < 1e-15);
        assert_eq!(nonlinear_gain(0.005, 0.005), 1.0);
        assert_eq!(nonlinear_gain(0.5, 0.005), 1.0);
        assert_eq!(nonlinear_gain(f64::NAN, 0.005), 0.0);
        assert_eq!(nonlinear_gain(1e-9, 0.0), 1.0);
    }

    #[test]
    fn rate_limit_caps_the_step_length() {
        let a = Vec3::zeros();
        let b = Vec3::new(3.0, 4.0, 0.0);
        assert!((rate_limit(&a, &b, 1.0).norm() - 1.0).abs() < 1e-15);
        assert_eq!(rate_limit(&a, &b, 10.0), b);
    }
}
