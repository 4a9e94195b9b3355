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
//! - perturbation (eq. 2, vector form): the paper's
//!   `x⃗_f = k·(K_p e⃗ + K_i ∫e⃗ dt)`, e⃗ = e·unit(Q − P), taken here as
//!   `x⃗_f = K_p·k(e)e⃗ + K_i ∫k(e)e⃗ dt` — the nonlinear gain inside the
//!   integral (§ Anti-windup) —, gains applied per world component; its
//!   **spring part** `K_i ∫k(e)e⃗` and **damper part** `K_p·k(e)e⃗` are kept
//!   for plots.
//!
//! ## The derivative filter
//! ė is the backward difference of e, low-passed at time constant τ_d:
//! `ė ← ė + (Δt/(τ_d + Δt))·((e − e_prev)/Δt − ė)` (τ_d = 10 ms default:
//! a 16 Hz corner, well above the arm's bandwidth and below the 200 Hz
//! Nyquist rate of a 400 Hz loop, so one quantised distance step does not
//! swing the force).
//!
//! ## Anti-windup: the perturbation is what holds the arm at d_r
//! Written as the paper writes it, k(e) multiplies the integral. A held
//! intrusion then has the local gain ∂x_f/∂e = k_i·|∫e|/d_k ≈ D/e (D the
//! perturbation needed), and the integral keeps growing while e > 0, so e
//! drifts to 0 while that gain grows without bound: past ≈ 40 the loop
//! oscillates through the inner loop's lag (seen in Sim 2). Our first cure
//! capped the integral at `k_i·|∫e| ≤ G_max·d_k` (30 · 5 mm = 15 cm): a push
//! that needed more than 15 cm of perturbation was not countered at all,
//! and the arm went on to the hard guard's floor and stayed there (Exp. 6
//! held 8 s: 5.2 cm of a 10 cm stand-off, the guard cutting 5 812 cycles).
//!
//! Now the nonlinear gain is **inside** the integral: the integrand is the
//! smoothed intrusion φ(e) = k(e)·e. That is exactly the loop of the
//! paper's stability analysis (docs/method.md §7): one sector nonlinearity
//! φ ∈ [0, 1]·e ahead of K(s) = k_p + k_i/s and the inner loop, so Popov's
//! k_max > 1 is the condition, and no gain grows with D: any perturbation
//! is reached, the intrusion settling to 0 (k(e)·e → 0). While intruded
//! (e > 0) the integral grows; outside the stand-off (e ≤ 0, the obstacle
//! still in the zone) it **unwinds** at |e| per second (the spring part at
//! k_i·|e|: a PI loop's own negative error, never past zero), so the
//! perturbation shrinks to what holds the arm at d_r — when the reference
//! backs off, the arm stays at the stand-off until the reference is out,
//! then follows it. While the zone's output is held back by its rate
//! limit the integral does not grow (conditional integration: it would
//! otherwise wind up past what the output can deliver, and overshoot).
//! The only bound is a size cap, `max_perturbation`
//! (2 m: beyond any arm's reach). A zone with nothing in it lets its
//! integral decay with τ_reset (0.5 s), and the damper part is k(e)·e
//! for e > 0 only, so nothing pulls the arm toward an obstacle.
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
    /// Cap on the perturbation's size (m) and, through it, on the integral.
    pub max_perturbation: f64,
    /// τ_d (s) of the derivative filter.
    pub derivative_tau: f64,
    /// τ_reset (s): how fast the integral decays once the zone is empty.
    pub reset_tau: f64,
}

impl Default for LoopParams {
    fn default() -> Self {
        LoopParams {
            d_k: 0.005,
            rate_limit: 0.0004,
            max_perturbation: 2.0,
            derivative_tau: 0.01,
            reset_tau: 0.5,
        }
    }
}

impl LoopParams {
    /// Whether every setting is finite and in range.
    pub fn is_valid(&self) -> bool {
        [self.d_k, self.rate_limit, self.max_perturbation, self.derivative_tau, self.reset_tau]
            .iter()
            .all(|x| x.is_finite() && *x >= 0.0)
            && self.rate_limit > 0.0
            && self.reset_tau > 0.0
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
    /// The zone's output is behind this loop's (its rate limit cut the
    /// last step): the integral does not grow meanwhile (§ Anti-windup).
    pub behind: bool,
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
            // The smoothed intrusion k(e)·e is integrated (the gain inside
            // the integral: see the module docs, § Anti-windup), unless
            // the output could not follow the last step.
            if !self.behind {
                self.integral += dir * (self.k * e * dt);
            }
        } else {
            // Outside the stand-off: the spring part unwinds toward what
            // holds the arm at it, at k_i·|e| (a PI's own negative error),
            // never past zero.
            let n = self.integral.norm();
            if n > 0.0 {
                self.integral *= (n + e * dt).max(0.0) / n;
            }
        }
        if kimax > 0.0 {
            let cap = p.max_perturbation / kimax;
            let n = self.integral.norm();
            if n > cap {
                self.integral *= cap / n;
            }
        }
        let ev = dir * e.max(0.0);
        self.force = ki.mean() * e.max(0.0) + kp.mean() * self.e_dot;
        Some(PiOutput { spring: ki.component_mul(&self.integral), damper: kp.component_mul(&ev) * self.k })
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

    /// One coordinate against a wall at 0 (stand-off 10 cm): the arm's
    /// position follows the command (reference + perturbation, rate
    /// limited) through a critically damped second-order servo at 20 rad/s
    /// (the simulations' inner loop), 400 Hz. The reference is pushed
    /// toward the wall at `v` for `push` s, held, then backed off past the
    /// stand-off, and held there a second. Returns the largest intrusion, the largest |e| while the
    /// reference is still inside the stand-off after the push (how well
    /// the arm stays at d_r as the perturbation unwinds), and the tracking
    /// error at the end.
    fn push_run(v: f64, push: f64) -> (f64, f64, f64) {
        let p = LoopParams::default();
        let (kp, ki) = (Vec3::repeat(0.2), Vec3::repeat(30.0));
        let dt = 0.0025;
        let d_r = 0.10;
        let (mut lp, mut out) = (IntrusionLoop::default(), Vec3::zeros());
        let (mut x, mut xd) = (0.20f64, 0.0f64);
        let mut reference = 0.20f64;
        let (mut worst, mut hold_err) = (0.0f64, 0.0f64);
        let t_back = push + 2.0 + (push * v + 0.3) / 0.05;
        let t_end = t_back + 1.0;
        let mut t = 0.0;
        while t < t_end {
            reference += if t < push {
                -v * dt
            } else if t < push + 2.0 || t >= t_back {
                0.0
            } else {
                0.05 * dt
            };
            let e = d_r - x;
            // Direction P → Q: toward the wall (−x), so the perturbation is +x.
            let o = lp.update(dt, e, &Vec3::new(-1.0, 0.0, 0.0), &kp, &ki, 30.0, &p).unwrap();
            let target = -(o.spring + o.damper);
            out = rate_limit(&out, &target, p.rate_limit);
            lp.behind = (target - out).norm() > 1e-12;
            let cmd = reference + out.x;
            let w = 20.0;
            let a = w * w * (cmd - x) - 2.0 * w * xd;
            xd += a * dt;
            x += xd * dt;
            worst = worst.max(e);
            if t > push + 0.5 && reference < d_r - 0.01 {
                hold_err = hold_err.max(e.abs());
            }
            t += dt;
        }
        (worst, hold_err, (x - reference).abs())
    }

    /// The anti-windup (module docs): a push of any depth is countered, the
    /// arm held at d_r while the perturbation unwinds, and followed again
    /// once the reference is out. With the integral capped at G_max·d_k
    /// (the loop before), the 8 s push at 5 cm/s went 5 cm into the
    /// stand-off; here every push stays within 5 mm of it.
    #[test]
    fn a_push_of_any_depth_is_countered_and_the_arm_follows_when_it_backs_off() {
        // At 5 cm/s the servo's lag (2/ω · v = 5 mm) is the most it can
        // enter by; faster, it enters by about its lag (2 cm at 15 cm/s).
        for (v, push) in [(0.05, 4.6), (0.05, 8.0), (0.05, 15.0), (0.05, 30.0), (0.01, 60.0)] {
            let (worst, hold, end) = push_run(v, push);
            assert!(worst < 0.005, "{v} m/s for {push} s: {:.2} mm into the stand-off", worst * 1e3);
            assert!(hold < 0.005, "{v} m/s for {push} s: {:.2} mm off d_r while backing off", hold * 1e3);
            assert!(end < 1e-3, "{v} m/s for {push} s: {:.2} mm from the reference at the end", end * 1e3);
        }
    }
}
