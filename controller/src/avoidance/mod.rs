//! The collision-avoidance controller (docs/method.md §3–6): one PI loop per zone,
//! perturbing the reference task coordinates so the virtual force of each
//! zone's nearest obstacle is nullified.
//!
//! | zone | perturbs | equations |
//! |---|---|---|
//! | tool tip | tool position: `x_c = x_r + x⃗_f`, `x⃗_f = k(K_p e⃗ + K_i ∫e⃗)` | eq. 1–3 |
//! | wrist | tool orientation about T: `R_c = exp([R⃗_f]×)·R_r`, `R⃗_f = (r⃗/r²) × Q⃗_f` | eq. 4–9 (eq. 7 corrected) |
//! | elbow | arm angle: `φ_c = φ_r + φ_f`, `φ_f = (k/r)(k_p e_m + k_i ∫e_m)` | eq. 10–13 |
//!
//! K, K_p, K_i are the paper's 7×7 diagonals ([`Gains`]): entries 0–2 act on
//! the position perturbation's world x, y, z; 3–5 on the rotation vector's
//! world x, y, z; 6 on the arm angle. K scales the nonlinear gain per
//! coordinate (1 = the paper's; 0 switches a coordinate's avoidance off).
//!
//! **Frames (docs/method.md §4).** R⃗_f is a world-frame rotation vector, so the
//! command is `R_c = ΔR·R_r`; the tool tip T does not move. **Sign of the
//! arm-angle intrusion (docs/method.md §5).** `e_m = sign((u × (Q − H))·(Q − P))·|e⃗|`
//! with u = unit(W − S) and H the foot of Q on S–W: positive e_m means that
//! increasing φ moves Q away from P.
//!
//! Each step is allocation-free. A non-finite distance or point holds that
//! zone's last perturbation and says so in the status; a NaN never reaches
//! a command.

pub mod pi;
pub mod sim;
pub mod stability;

use crate::config_control::TaskTarget;
use crate::detection::{Zone, Zones};
use crate::kinematics::ArmPose;
use crate::{Vec3, so3};
pub use pi::{IntrusionLoop, LoopParams, nonlinear_gain};

/// The paper's diagonal gain matrices K, K_p, K_i (7 entries each).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// K: the weight of each coordinate's perturbation (x, y, z, roll, pitch, yaw, φ).
    pub k: [f64; 7],
    /// K_p: the proportional (damper) gains.
    pub kp: [f64; 7],
    /// K_i: the integral (spring) gains (s⁻¹).
    pub ki: [f64; 7],
}

impl Gains {
    /// The same k_p and k_i for all 7 coordinates, K = 1.
    pub fn uniform(kp: f64, ki: f64) -> Self {
        Gains { k: [1.0; 7], kp: [kp; 7], ki: [ki; 7] }
    }

    fn is_valid(&self) -> bool {
        self.k.iter().chain(&self.kp).chain(&self.ki).all(|x| x.is_finite() && *x >= 0.0)
    }
}

/// Everything the controller is tuned by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AvoidanceParams {
    /// K, K_p, K_i.
    pub gains: Gains,
    /// Each zone's PI loop: the nonlinear gain's d_k and G_max, rate limit, integral cap, reset.
    pub loops: LoopParams,
    /// A global stand-off distance d_r (m) overriding each object's.
    pub stand_off: Option<f64>,
    /// Below this lever arm (m) the wrist and elbow perturbations hold
    /// (r⃗ = Q − T or Q − H too short to turn into a rotation).
    pub min_lever: f64,
    /// Avoidance on; when off the perturbations ramp to zero at the rate limit.
    pub enabled: bool,
}

impl Default for AvoidanceParams {
    fn default() -> Self {
        AvoidanceParams {
            gains: Gains::uniform(0.2, 0.2),
            loops: LoopParams::default(),
            stand_off: None,
            min_lever: 0.01,
            enabled: true,
        }
    }
}

/// Why parameters were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AvoidanceError {
    #[error("gains must be finite and ≥ 0")]
    /// A gain that is negative, NaN or infinite.
    Gains,
    #[error("loop parameters must be finite, ≥ 0, with rate limit and reset time > 0")]
    /// A loop parameter out of range.
    Loop,
    #[error("stand-off distance must be finite and ≥ 0")]
    /// A stand-off that is negative, NaN or infinite.
    StandOff,
    #[error("minimum lever arm must be finite and > 0")]
    /// A minimum lever arm that is not a finite number > 0.
    Lever,
}

/// The arm points the perturbations need: S and W (the arm-angle axis)
/// and the tool tip T (the wrist rotation's centre), world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPoints {
    /// The shoulder S.
    pub s: Vec3,
    /// The wrist W.
    pub w: Vec3,
    /// The tool tip T.
    pub t: Vec3,
}

impl From<&ArmPose> for ArmPoints {
    fn from(p: &ArmPose) -> Self {
        ArmPoints { s: p.s, w: p.w, t: p.t }
    }
}

/// The perturbation applied to the reference.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Perturbation {
    /// x⃗_f (m, world).
    pub position: Vec3,
    /// R⃗_f (rad, world rotation vector).
    pub rotation: Vec3,
    /// φ_f (rad).
    pub arm_angle: f64,
}

/// One zone's view for reports and plots.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ZoneStatus {
    /// An obstacle is in this zone (within the detection threshold).
    pub present: bool,
    /// e = d_r − d_m (m; ≤ 0 when not intruding).
    pub intrusion: f64,
    /// The nonlinear gain k.
    pub gain: f64,
    /// Spring part k·K_i·∫e and damper part k·K_p·e, as the signed length
    /// along the perturbation's direction (m; for the elbow, arc length).
    pub spring: f64,
    /// The damper part, as `spring`.
    pub damper: f64,
    /// The virtual force F = k_i·e + k_p·ė.
    pub force: f64,
    /// A non-finite input was seen this step; the last perturbation is held.
    pub held: bool,
}

/// What the last step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AvoidanceStatus {
    /// What the perturbations are now.
    pub perturbation: Perturbation,
    /// Tool tip, wrist, elbow.
    pub zones: [ZoneStatus; 3],
    /// Any perturbation is non-zero.
    pub applying: bool,
    /// The reference was not finite: the last finite command was held.
    pub reference_held: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct ZoneState {
    lp: IntrusionLoop,
    /// The last rate-limited output (position: x⃗_f; wrist: R⃗_f; elbow: (φ_f, 0, 0)).
    out: Vec3,
}

/// The whole-arm avoidance controller (docs/method.md §6). `Copy`: its
/// state is a few numbers, so a trial step can be taken on a copy.
#[derive(Debug, Clone, Copy)]
pub struct Avoidance {
    params: AvoidanceParams,
    zones: [ZoneState; 3],
    status: AvoidanceStatus,
    last_command: Option<TaskTarget>,
}

fn finite3(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn sub3(a: &[f64; 7], i: usize) -> Vec3 {
    Vec3::new(a[i], a[i + 1], a[i + 2])
}

impl Avoidance {
    /// A controller with all perturbations zero; refuses invalid parameters.
    pub fn new(params: AvoidanceParams) -> Result<Self, AvoidanceError> {
        Self::validate(&params)?;
        Ok(Avoidance {
            params,
            zones: Default::default(),
            status: AvoidanceStatus::default(),
            last_command: None,
        })
    }

    fn validate(p: &AvoidanceParams) -> Result<(), AvoidanceError> {
        if !p.gains.is_valid() {
            return Err(AvoidanceError::Gains);
        }
        if !p.loops.is_valid() {
            return Err(AvoidanceError::Loop);
        }
        if p.stand_off.is_some_and(|d| !(d.is_finite() && d >= 0.0)) {
            return Err(AvoidanceError::StandOff);
        }
        if !(p.min_lever.is_finite() && p.min_lever > 0.0) {
            return Err(AvoidanceError::Lever);
        }
        Ok(())
    }

    /// The parameters in force.
    pub fn params(&self) -> &AvoidanceParams {
        &self.params
    }

    /// Change parameters on line (validated; a refused change changes nothing).
    pub fn set_params(&mut self, params: AvoidanceParams) -> Result<(), AvoidanceError> {
        Self::validate(&params)?;
        self.params = params;
        Ok(())
    }

    /// What the last step did.
    pub fn status(&self) -> &AvoidanceStatus {
        &self.status
    }

    /// Forget all state (a new run).
    pub fn reset(&mut self) {
        self.zones = Default::default();
        self.status = AvoidanceStatus::default();
        self.last_command = None;
    }

    /// One iteration: from the zones' nearest obstacles and the current pose,
    /// perturb `reference` into the command. Allocation-free. `None` only if
    /// the reference is not finite and no finite command was ever made: the
    /// caller must then hold the arm.
    pub fn step(
        &mut self,
        dt: f64,
        zones: &Zones,
        pose: &ArmPoints,
        reference: &TaskTarget,
    ) -> Option<TaskTarget> {
        let on = self.params.enabled && dt > 0.0 && dt.is_finite();
        for (zi, zone) in Zone::ALL.into_iter().enumerate() {
            let prox = if on { zones.get(zone).copied() } else { None };
            let (state, st) = (&mut self.zones[zi], &mut self.status.zones[zi]);
            st.present = prox.is_some();
            st.held = false;
            // The target output of this zone, before the rate limit; `None` = hold.
            let target = match prox {
                None => Some(clear(state, st, dt, &self.params.loops)),
                Some(p) => {
                    let e = self.params.stand_off.unwrap_or(p.stand_off) - p.distance;
                    let finite = e.is_finite() && finite3(&p.p) && finite3(&p.q) && finite3(&pose.t);
                    let z = ZoneInput { dt, e, p: &p, pose, params: &self.params };
                    if !finite {
                        None
                    } else {
                        match zone {
                            Zone::ToolTip => tool_tip(state, st, &z),
                            Zone::Wrist => wrist(state, st, &z),
                            Zone::Elbow => elbow(state, st, &z),
                        }
                    }
                }
            };
            match target {
                Some((t, limit)) => {
                    apply(state, st, zi, prox.is_some(), t, limit, &self.params.loops);
                }
                None => st.held = true,
            }
        }
        self.compose(reference)
    }

    /// The zones' outputs applied to `reference` (docs/method.md §3–5):
    /// position, rotation about T, arm angle.
    fn compose(&mut self, reference: &TaskTarget) -> Option<TaskTarget> {
        let pert = Perturbation {
            position: self.zones[0].out,
            rotation: self.zones[1].out,
            arm_angle: self.zones[2].out.x,
        };
        self.status.perturbation = pert;
        self.status.applying =
            pert.position.norm() > 0.0 || pert.rotation.norm() > 0.0 || pert.arm_angle != 0.0;
        let cmd = TaskTarget {
            position: reference.position + pert.position,
            rotation: so3::exp(&pert.rotation) * reference.rotation,
            phi: reference.phi + pert.arm_angle,
        };
        self.status.reference_held = false;
        if cmd.is_finite() {
            self.last_command = Some(cmd);
            Some(cmd)
        } else {
            self.status.reference_held = true;
            self.last_command
        }
    }
}

/// What one zone's update reads.
struct ZoneInput<'a> {
    dt: f64,
    /// The intrusion e = d_r − d_m (m).
    e: f64,
    p: &'a crate::detection::Proximity,
    pose: &'a ArmPoints,
    params: &'a AvoidanceParams,
}

impl ZoneInput<'_> {
    /// The unit direction P → Q (zero when they coincide), and Q − P.
    fn direction(&self) -> (Vec3, Vec3) {
        let qp = self.p.q - self.p.p;
        let n = qp.norm();
        (if n > 0.0 { qp / n } else { Vec3::zeros() }, qp)
    }
}

/// A zone with nothing near (or avoidance off): the integral decays, the
/// output ramps to zero at the rate limit.
fn clear(state: &mut ZoneState, st: &mut ZoneStatus, dt: f64, lp: &LoopParams) -> (Vec3, f64) {
    let clear_dt = if dt > 0.0 && dt.is_finite() { dt } else { 0.0 };
    state.lp.integral *= (-clear_dt / lp.reset_tau).exp();
    state.lp.k = 0.0;
    state.lp.e = f64::NEG_INFINITY;
    state.lp.force = 0.0;
    st.intrusion = f64::NEG_INFINITY;
    st.gain = 0.0;
    st.spring = 0.0;
    st.damper = 0.0;
    st.force = 0.0;
    (Vec3::zeros(), lp.rate_limit)
}

/// The tool-tip zone (eq. 1–3): the position perturbation
/// x⃗_f = K·k(e)·(K_p ė⃗ + K_i ∫e⃗) along P → Q, and its rate limit (m/s).
fn tool_tip(state: &mut ZoneState, st: &mut ZoneStatus, z: &ZoneInput<'_>) -> Option<(Vec3, f64)> {
    let (g, lp) = (&z.params.gains, &z.params.loops);
    let (dir, _) = z.direction();
    let (kp, ki, kk) = (sub3(&g.kp, 0), sub3(&g.ki, 0), sub3(&g.k, 0));
    state.lp.update(z.dt, z.e, &dir, &kp, &ki, ki.amax(), lp).map(|o| {
        let spring = kk.component_mul(&o.spring);
        let damper = kk.component_mul(&o.damper);
        st.spring = spring.dot(&dir);
        st.damper = damper.dot(&dir);
        (spring + damper, lp.rate_limit)
    })
}

/// The wrist zone (eq. 4–9, eq. 7 corrected): the rotation vector
/// R⃗_f = (r⃗/r²) × Q⃗_f about the tool tip T, r⃗ = Q − T; its rate limit is
/// the position rate limit over the lever r (rad/s). Held with no lever.
fn wrist(state: &mut ZoneState, st: &mut ZoneStatus, z: &ZoneInput<'_>) -> Option<(Vec3, f64)> {
    let (g, lp) = (&z.params.gains, &z.params.loops);
    let (dir, _) = z.direction();
    let r = z.p.q - z.pose.t;
    let rn = r.norm();
    if rn < z.params.min_lever {
        return None;
    }
    let (kp, ki, kk) = (sub3(&g.kp, 3), sub3(&g.ki, 3), sub3(&g.k, 3));
    let ones = Vec3::repeat(1.0);
    // The cap is on Q's displacement, as for the tool tip.
    state.lp.update(z.dt, z.e, &dir, &ones, &ones, ki.amax(), lp).map(|o| {
        let lever = r / (rn * rn);
        let spring = kk.component_mul(&ki.component_mul(&lever.cross(&o.spring)));
        let damper = kk.component_mul(&kp.component_mul(&lever.cross(&o.damper)));
        // As displacements of Q along e⃗: |R_f|·r.
        st.spring = spring.norm() * rn;
        st.damper = damper.norm() * rn;
        (spring + damper, lp.rate_limit / rn)
    })
}

/// The elbow zone (eq. 10–13): the arm-angle perturbation
/// φ_f = (k/r)(k_p ė_m + k_i ∫e_m), r the distance of Q from the S–W
/// line, e_m signed so that positive φ moves Q away from P
/// (docs/method.md §5). Held with no lever or a degenerate S–W.
fn elbow(state: &mut ZoneState, st: &mut ZoneStatus, z: &ZoneInput<'_>) -> Option<(Vec3, f64)> {
    let (g, lp) = (&z.params.gains, &z.params.loops);
    let (_, qp) = z.direction();
    let (s, w) = (z.pose.s, z.pose.w);
    let sw = w - s;
    let swn = sw.norm();
    let u = if swn > 0.0 { sw / swn } else { Vec3::zeros() };
    let h = s + u * (z.p.q - s).dot(&u);
    let qh = z.p.q - h;
    let r = qh.norm();
    if r < z.params.min_lever || swn == 0.0 {
        return None;
    }
    let sign = if u.cross(&qh).dot(&qp) >= 0.0 { 1.0 } else { -1.0 };
    let d = Vec3::new(sign, 0.0, 0.0);
    let one = Vec3::new(1.0, 0.0, 0.0);
    state.lp.update(z.dt, z.e, &d, &one, &one, g.ki[6], lp).map(|o| {
        let spring = g.k[6] * g.ki[6] * o.spring.x;
        let damper = g.k[6] * g.kp[6] * o.damper.x;
        st.spring = spring;
        st.damper = damper;
        (Vec3::new((spring + damper) / r, 0.0, 0.0), lp.rate_limit / r)
    })
}

/// Move zone `zi`'s output toward `t` (capped in size) at most `limit` per
/// second, and report its loop's state if an obstacle is near.
fn apply(
    state: &mut ZoneState,
    st: &mut ZoneStatus,
    zi: usize,
    near: bool,
    mut t: Vec3,
    limit: f64,
    lp: &LoopParams,
) {
    // Cap the perturbation's size (position: m; rotations: rad ≈ m/lever).
    let n = t.norm();
    let cap = if zi == 0 { lp.max_perturbation } else { std::f64::consts::FRAC_PI_2 };
    if n > cap {
        t *= cap / n;
    }
    let limit = if !near && zi > 0 {
        // Ramping a rotation to zero with no lever arm at hand: the rate
        // limit over a 10 cm lever.
        lp.rate_limit / 0.1
    } else {
        limit
    };
    state.out = pi::rate_limit(&state.out, &t, limit);
    state.lp.behind = (t - state.out).norm() > 1e-12;
    if near {
        st.intrusion = state.lp.e;
        st.gain = state.lp.k;
        st.force = state.lp.force;
    }
}
