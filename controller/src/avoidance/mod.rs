//! The collision-avoidance controller (docs/method.md §3–6): one PI loop per zone
//! (and per obstacle of a zone, for corners: [`Avoidance`]), perturbing
//! the reference task coordinates so the virtual force of each zone's
//! nearest obstacle is nullified.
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
use crate::detection::{OBJECTS_PER_ZONE, Proximity, Zone, Zones};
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
    /// The arm angle's authority α (0..1: what a metre of the elbow's
    /// travel gains its point Q) below which the tool position takes a
    /// share of the elbow zone's work (§ The elbow's authority in the
    /// elbow zone's docs, docs/avoidance.md); 0: never, the paper's elbow
    /// zone, the arm angle alone.
    pub elbow_tool_below: f64,
}

/// k_p of the outer PI loop (eq. 5): the paper's 0.2.
pub const DEFAULT_KP: f64 = 0.2;

/// k_i of the outer PI loop (s⁻¹). The paper's 0.2 is a sum per
/// iteration; at our 400 Hz that is ≈ 80 s⁻¹, and 0.2 s⁻¹ taken as a rate
/// would take minutes to null an intrusion. 30 s⁻¹ keeps Popov's
/// condition (k_max = 1.82 with the inner loop a = 40, b = 400:
/// `bridge stability`). The one default of `bridge run`, the scenarios and
/// the in-process cycle (docs/avoidance.md, the departures table).
pub const DEFAULT_KI: f64 = 30.0;

impl Default for AvoidanceParams {
    fn default() -> Self {
        AvoidanceParams {
            gains: Gains::uniform(DEFAULT_KP, DEFAULT_KI),
            loops: LoopParams::default(),
            stand_off: None,
            min_lever: 0.01,
            enabled: true,
            elbow_tool_below: DEFAULT_ELBOW_TOOL_BELOW,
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
    #[error("the elbow's tool share threshold must be in 0..=1 (0: the arm angle alone)")]
    /// An elbow tool share threshold outside 0..=1 (or NaN).
    ElbowToolBelow,
}

/// The arm points the perturbations need: S and W (the arm-angle axis),
/// the tool tip T (the wrist rotation's centre), world frame; and, for
/// the elbow zone's share of the tool position (§ The elbow's authority,
/// docs/avoidance.md), the elbow E and the arm angle's reference vector
/// v̂ (zero: the paper's elbow zone, the arm angle alone).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmPoints {
    /// The shoulder S.
    pub s: Vec3,
    /// The elbow E.
    pub e: Vec3,
    /// The wrist W.
    pub w: Vec3,
    /// The tool tip T.
    pub t: Vec3,
    /// The arm angle's reference vector v̂ (world, unit), or zero.
    pub v: Vec3,
}

impl ArmPoints {
    /// The points of `pose`, with the arm angle's reference vector `v`
    /// (world, unit: `base.rotation · model.arm_angle_reference`).
    pub fn with_reference(pose: &ArmPose, v: Vec3) -> Self {
        ArmPoints { s: pose.s, e: pose.e, w: pose.w, t: pose.t, v }
    }
}

impl From<&ArmPose> for ArmPoints {
    /// The points of a pose without a reference vector: the elbow zone
    /// perturbs the arm angle only (the paper's).
    fn from(p: &ArmPose) -> Self {
        ArmPoints { s: p.s, e: p.e, w: p.w, t: p.t, v: Vec3::zeros() }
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

/// One obstacle's loop in a zone.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct ZoneState {
    lp: IntrusionLoop,
    /// The last rate-limited output (position: x⃗_f; wrist: R⃗_f; elbow: (φ_f, 0, 0)).
    out: Vec3,
    /// The elbow zone's share of the tool position (m, rate-limited; zero
    /// in the other zones).
    tool_out: Vec3,
    /// Its target this cycle, before the rate limit.
    tool_target: Vec3,
    /// The obstacle this loop answers ([`obstacle_key`]); `None`: free.
    key: Option<(usize, usize)>,
}

/// Which obstacle a proximity is of: its object, and for a sensor reading
/// (no object) the reading's index.
fn obstacle_key(p: &Proximity) -> (usize, usize) {
    (p.object, if p.object == usize::MAX { p.feature } else { 0 })
}

/// The whole-arm avoidance controller (docs/method.md §6). `Copy`: its
/// state is a few numbers, so a trial step can be taken on a copy.
///
/// **Corners (docs/avoidance.md § Corners).** Each zone runs one PI loop
/// per obstacle it reports (up to [`OBJECTS_PER_ZONE`]; the paper's one
/// when the database keeps one), each nullifying its own obstacle's
/// force along its own P → Q, and the zone's perturbation is their sum. A
/// loop stays with its obstacle while the obstacle stays in the zone, so
/// the nearest changing from one face of a corner to the other hands no
/// integral from one direction to the other; a loop whose obstacle left
/// decays and ramps to zero as a clear zone's does.
#[derive(Debug, Clone, Copy)]
pub struct Avoidance {
    params: AvoidanceParams,
    zones: [[ZoneState; OBJECTS_PER_ZONE]; 3],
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
        if !(0.0..=1.0).contains(&p.elbow_tool_below) {
            return Err(AvoidanceError::ElbowToolBelow);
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
            // This zone's obstacles, nearest first, and the loop each is given.
            let mut present: [Option<Proximity>; OBJECTS_PER_ZONE] = [None; OBJECTS_PER_ZONE];
            if on {
                for (slot, p) in present.iter_mut().zip(zones.all(zone)) {
                    *slot = Some(*p);
                }
            }
            let loops = &mut self.zones[zi];
            let owner = assign(loops, &present);
            let zone_st = &mut self.status.zones[zi];
            *zone_st = ZoneStatus { intrusion: f64::NEG_INFINITY, ..ZoneStatus::default() };
            for (li, state) in loops.iter_mut().enumerate() {
                let prox = owner[li].and_then(|i| present[i]);
                // A free loop at rest stays at rest: clearing it would change
                // nothing (its integral and outputs are zero).
                if prox.is_none()
                    && state.key.is_none()
                    && state.out == Vec3::zeros()
                    && state.tool_out == Vec3::zeros()
                    && state.lp.integral == Vec3::zeros()
                {
                    continue;
                }
                let mut st = ZoneStatus { present: prox.is_some(), ..ZoneStatus::default() };
                // The target output of this loop, before the rate limit; `None` = hold.
                let target = match prox {
                    None => Some(clear(state, &mut st, dt, &self.params.loops)),
                    Some(p) => {
                        let e = self.params.stand_off.unwrap_or(p.stand_off) - p.distance;
                        let finite = e.is_finite() && finite3(&p.p) && finite3(&p.q) && finite3(&pose.t);
                        let z = ZoneInput { dt, e, p: &p, pose, params: &self.params };
                        if !finite {
                            None
                        } else {
                            match zone {
                                Zone::ToolTip => tool_tip(state, &mut st, &z),
                                Zone::Wrist => wrist(state, &mut st, &z),
                                Zone::Elbow => elbow(state, &mut st, &z),
                            }
                        }
                    }
                };
                match target {
                    Some((t, limit)) => {
                        apply(state, &mut st, zi, prox.is_some(), t, limit, &self.params.loops)
                    }
                    None => st.held = true,
                }
                // The zone reports its nearest obstacle's loop, and a hold of any.
                let held = zone_st.held || st.held;
                if owner[li] == Some(0) {
                    *zone_st = st;
                }
                zone_st.held = held;
            }
        }
        self.compose(reference)
    }

    /// The zones' outputs applied to `reference` (docs/method.md §3–5):
    /// position, rotation about T, arm angle.
    fn compose(&mut self, reference: &TaskTarget) -> Option<TaskTarget> {
        let sum = |z: &[ZoneState; OBJECTS_PER_ZONE]| z.iter().fold(Vec3::zeros(), |a, l| a + l.out);
        let elbow_tool = self.zones[2].iter().fold(Vec3::zeros(), |a, l| a + l.tool_out);
        let pert = Perturbation {
            position: sum(&self.zones[0]) + elbow_tool,
            rotation: sum(&self.zones[1]),
            arm_angle: sum(&self.zones[2]).x,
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

/// Which loop answers each of `present`'s obstacles (`owner[loop]` = its
/// index in `present`): the loop that answered it last cycle, else a free
/// loop, else the one with the smallest output; a loop left without an
/// obstacle is freed.
fn assign(
    loops: &mut [ZoneState; OBJECTS_PER_ZONE],
    present: &[Option<Proximity>; OBJECTS_PER_ZONE],
) -> [Option<usize>; OBJECTS_PER_ZONE] {
    let mut owner = [None; OBJECTS_PER_ZONE];
    let mut placed = [false; OBJECTS_PER_ZONE];
    for (i, p) in present.iter().enumerate() {
        let Some(p) = p else { continue };
        if let Some(li) = loops.iter().position(|l| l.key == Some(obstacle_key(p))) {
            owner[li] = Some(i);
            placed[i] = true;
        }
    }
    for (i, p) in present.iter().enumerate() {
        let Some(p) = p.filter(|_| !placed[i]) else { continue };
        let free = (0..OBJECTS_PER_ZONE).filter(|li| owner[*li].is_none()).min_by(|a, b| {
            let rank = |l: &ZoneState| (l.key.is_some(), l.out.norm());
            let (ra, rb) = (rank(&loops[*a]), rank(&loops[*b]));
            ra.0.cmp(&rb.0).then(ra.1.total_cmp(&rb.1))
        });
        if let Some(li) = free {
            owner[li] = Some(i);
            loops[li].key = Some(obstacle_key(&p));
        }
    }
    for (l, o) in loops.iter_mut().zip(owner) {
        if o.is_none() {
            l.key = None;
        }
    }
    owner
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

/// The default [`AvoidanceParams::elbow_tool_below`]: the tool takes a
/// share once the arm angle moves Q away by less than half its travel.
pub const DEFAULT_ELBOW_TOOL_BELOW: f64 = 0.5;

/// The least |b|² the tool's share divides by: where the tool cannot move
/// Q away either, its output stays bounded.
const ELBOW_TOOL_FLOOR: f64 = 0.02;

/// ∂Q/∂T: how the elbow zone's point Q (on segment `seg` at `s`) moves
/// with the tool position, the tool orientation and the arm angle held
/// (W moves with T; E where [`crate::arm_angle::elbow_at`] places it).
/// Central differences of 0.1 mm. `None` without a reference vector or
/// where φ is undefined.
pub fn elbow_tool_jacobian(
    pose: &ArmPoints,
    seg: crate::kinematics::Segment,
    s: f64,
) -> Option<nalgebra::Matrix3<f64>> {
    use crate::arm_angle::{arm_angle, elbow_at};
    use crate::kinematics::Segment;
    if pose.v.norm() == 0.0 {
        return None;
    }
    let a = arm_angle(&pose.s, &pose.e, &pose.w, &pose.v);
    if !a.defined {
        return None;
    }
    let (l1, l2) = ((pose.e - pose.s).norm(), (pose.w - pose.e).norm());
    let q_at = |dw: Vec3| -> Option<Vec3> {
        let w = pose.w + dw;
        let e = elbow_at(&pose.s, &w, a.phi, &pose.v, l1, l2)?;
        Some(match seg {
            Segment::UpperArm => pose.s + (e - pose.s) * s,
            Segment::Forearm => e + (w - e) * s,
            Segment::Tool => w,
        })
    };
    let h = 1e-4;
    let mut j = nalgebra::Matrix3::zeros();
    for k in 0..3 {
        let mut d = Vec3::zeros();
        d[k] = h;
        let col = (q_at(d)? - q_at(-d)?) / (2.0 * h);
        j.set_column(k, &col);
    }
    j.iter().all(|x| x.is_finite()).then_some(j)
}

/// The elbow zone (eq. 10–13): the arm-angle perturbation
/// φ_f = (k/r)(k_p ė_m + k_i ∫e_m), r the distance of Q from the S–W
/// line, e_m signed so that positive φ moves Q away from P
/// (docs/method.md §5). Held with no lever or a degenerate S–W.
///
/// **The elbow's authority (docs/avoidance.md).** Turning φ moves Q along
/// t̂ = unit(u × (Q − H)) by r per radian, so it moves Q away from P only
/// by a = t̂·n̂ (n̂ = unit(Q − P)) per unit of Q's travel: an obstacle out
/// from the S–W line in the elbow's own direction is passed tangentially,
/// and one near W (r small) needs the elbow to swing far (ρ per radian,
/// ρ the elbow's distance from S–W) for little; the paper's loop then
/// winds φ without gaining distance. A metre of the elbow's travel moves
/// Q away by α = a·min(r/ρ, 1). With the reference vector known
/// ([`ArmPoints::v`]) and α below α₀ = [`AvoidanceParams::elbow_tool_below`],
/// the zone's loop output D (the distance Q must gain, m) is shared with
/// the tool position, whose metre moves Q away by b = (∂Q/∂T)ᵀn̂
/// ([`elbow_tool_jacobian`]): with w = min(|α|/α₀, 1), the arm angle
/// takes D_φ = clamp(w·D, ±φ₁·r) ([`ElbowShare::split`]), so
/// `φ_f = sign(a)·D_φ/r` (the paper's φ_f where D_φ = D) and
/// `x⃗_e = (D − D_φ)·b/max(|b|², 0.02)`. Where the arm angle has the
/// authority (w = 1, and D within φ₁·r) this is exactly the paper's elbow
/// zone; where it has none (w = 0) the tool gains Q the distance D, as
/// the paper's loop assumes (docs/method.md §7: its gain stays within the
/// sector [0, 1]).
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
    let share = elbow_share(z.pose, z.p, z.params.elbow_tool_below, z.params.min_lever);
    state.tool_target = Vec3::zeros();
    let Some(sh) = share else {
        // The paper's elbow zone: the arm angle alone.
        if r < z.params.min_lever || swn == 0.0 {
            return None;
        }
        let sign = if u.cross(&qh).dot(&qp) >= 0.0 { 1.0 } else { -1.0 };
        let d = Vec3::new(sign, 0.0, 0.0);
        let one = Vec3::new(1.0, 0.0, 0.0);
        return state.lp.update(z.dt, z.e, &d, &one, &one, g.ki[6], lp).map(|o| {
            let spring = g.k[6] * g.ki[6] * o.spring.x;
            let damper = g.k[6] * g.kp[6] * o.damper.x;
            st.spring = spring;
            st.damper = damper;
            (Vec3::new((spring + damper) / r, 0.0, 0.0), lp.rate_limit / r)
        });
    };
    let one = Vec3::new(1.0, 0.0, 0.0);
    state.lp.update(z.dt, z.e, &one, &one, &one, g.ki[6], lp).map(|o| {
        let spring = g.k[6] * g.ki[6] * o.spring.x;
        let damper = g.k[6] * g.kp[6] * o.damper.x;
        st.spring = spring;
        st.damper = damper;
        let (phi, tool) = sh.split(spring + damper);
        state.tool_target = tool;
        if sh.phi != 0.0 {
            (Vec3::new(phi, 0.0, 0.0), lp.rate_limit / r)
        } else {
            (Vec3::zeros(), lp.rate_limit)
        }
    })
}

/// How the elbow zone shares the distance its point Q must gain between
/// the arm angle and the tool position (§ The elbow's authority).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowShare {
    /// α: what a metre of the elbow's travel ρφ gains Q (−1..1).
    pub alpha: f64,
    /// b = (∂Q/∂T)ᵀn̂: what a metre of the tool's travel along each axis gains Q.
    pub b: Vec3,
    /// w = min(|α|/α₀, 1): the arm angle's part.
    pub w: f64,
    /// φ_f per metre of the arm angle's part: sign(a)/r (rad/m; 0 with no lever).
    pub phi: f64,
    /// The most of D the arm angle takes: φ₁·r (m; 0 with no lever), so
    /// that an elbow near the S–W line (ρ, r small: the arm almost
    /// stretched) is not asked to turn farther than φ₁ = [`ARM_ANGLE_REACH`].
    pub reach: f64,
    /// The tool position per metre of the tool's part: b/max(|b|², 0.02).
    pub tool: Vec3,
}

/// φ₁: the largest arm-angle perturbation the elbow zone's split asks for
/// (rad). Turning φ by φ₁ moves Q along a circle of radius r; beyond a
/// radian the chord gains less and less, and an almost stretched arm
/// (r of a few cm) could not gain Q a stand-off that way at all.
pub const ARM_ANGLE_REACH: f64 = 1.0;

impl ElbowShare {
    /// The split of D (m, the distance Q must gain): the arm angle takes
    /// D_φ = clamp(w·D, ±φ₁·r) and the tool the rest, as
    /// (φ_f, x⃗_e) = (sign(a)·D_φ/r, (D − D_φ)·b/max(|b|², 0.02)).
    pub fn split(&self, d: f64) -> (f64, Vec3) {
        let d_phi = (self.w * d).clamp(-self.reach, self.reach);
        (self.phi * d_phi, self.tool * (d - d_phi))
    }
}

/// The elbow zone's split for proximity `p` (its Q on the upper arm or
/// forearm), the tool taking a share below authority `below` (α₀); `None`
/// for the paper's elbow zone (`below` 0, no reference vector, or Q on
/// P). Where the elbow's
/// tool Jacobian has no finite value (the arm stretched, φ undefined),
/// the arm is taken as one straight link from S.
pub fn elbow_share(pose: &ArmPoints, p: &Proximity, below: f64, min_lever: f64) -> Option<ElbowShare> {
    if !(below > 0.0 && pose.v.norm() > 0.0) {
        return None;
    }
    let qp = p.q - p.p;
    let qpn = qp.norm();
    let sw = pose.w - pose.s;
    let swn = sw.norm();
    if !(qpn > 0.0 && swn > 0.0) {
        return None;
    }
    let (n, u) = (qp / qpn, sw / swn);
    // With the arm stretched (W at the reach of S, or φ undefined) the
    // elbow's dependence on the tool has no finite derivative; the arm is
    // then one straight link from S, and Q, at its fraction f of S–W,
    // moves with W as f·δW (issue 28 item 4: an elbow touching an
    // obstacle with the arm stretched is moved off it by the tool).
    let jt = elbow_tool_jacobian(pose, p.segment, p.s).unwrap_or_else(|| {
        let f = ((p.q - pose.s).dot(&u) / swn).clamp(0.0, 1.0);
        nalgebra::Matrix3::identity() * f
    });
    let qs = p.q - pose.s;
    let qh = qs - u * qs.dot(&u);
    let r = qh.norm();
    let es = pose.e - pose.s;
    let rho = (es - u * es.dot(&u)).norm();
    let lever = r >= min_lever && rho >= min_lever;
    let a = if lever { u.cross(&(qh / r)).dot(&n) } else { 0.0 };
    let alpha = a * if lever { (r / rho).min(1.0) } else { 0.0 };
    let w = (alpha.abs() / below).min(1.0);
    let b = jt.transpose() * n;
    let share = ElbowShare {
        alpha,
        b,
        w,
        phi: if lever { a.signum() / r } else { 0.0 },
        reach: if lever { ARM_ANGLE_REACH * r } else { 0.0 },
        tool: b / b.norm_squared().max(ELBOW_TOOL_FLOOR),
    };
    (share.phi.is_finite() && share.tool.iter().all(|x| x.is_finite())).then_some(share)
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
    // The elbow zone's share of the tool position (zero elsewhere, and
    // ramped out once its obstacle has left).
    if !near {
        state.tool_target = Vec3::zeros();
    }
    state.tool_out = pi::rate_limit(&state.tool_out, &state.tool_target, lp.rate_limit);
    state.lp.behind = (t - state.out).norm() > 1e-12 || (state.tool_target - state.tool_out).norm() > 1e-12;
    if near {
        st.intrusion = state.lp.e;
        st.gain = state.lp.k;
        st.force = state.lp.force;
    }
}
