//! The hard clearance guard (beyond the paper; `docs/safety.md`): the last
//! stage before a joint command leaves, independent of the avoidance gains
//! and of where the reference came from.
//!
//! The paper's avoidance (eqs. 1–3) is a soft outer loop: a PI
//! perturbation with a bandwidth, so a reference that moves faster than
//! that (a large increment, a fast trajectory, a catch-up) can carry the
//! arm through the stand-off d_r. The guard makes a floor d_f < d_r hard
//! for every commanded step q → q′ = q + Δq:
//!
//! **Swept bound (conservative advancement).** Along the straight joint
//! path q + sΔq, s ∈ [0, 1], a point p fixed in link m moves at speed
//! `|ṗ| ≤ Σ_{j<m} |q̇_j| · r_j(p)`, with r_j(p) its distance from joint
//! j's axis. That distance is unchanged by joint j itself and by the
//! joints before it, and the joints after it move p relative to axis j by
//! at most `Σ_{i>j} |Δq_i| ρ_i(p)`, where
//! `ρ_i(p) = Σ_{l=i}^{m−2} |c_{l+1} − c_l| + |p₀ − c_{m−1}|` is the chain
//! bound of p's distance from any point of axis i (cᵢ the axis points at
//! q = 0; the same bound the obstacle lists use). So p travels at most
//! `δ(p) = Σ_{j<m} |Δq_j| (r_j(p; q) + Σ_{i>j} |Δq_i| ρ_i(p))`. Every point
//! of a capsule's centre line is a convex combination of its end points,
//! so it travels at most `δ_k = max(δ(a), δ(b))`. The clearance to the
//! union of obstacles is 1-Lipschitz in position, so with margins
//! `m = d − d_f` (each object's own floor) at both ends of the step,
//! the least margin during the step is at least
//! `min(m₀, m₁, (m₀ + m₁ − δ_k)/2) − e_servo`.
//! A self pair (tool link against its own upper arm) moves on both sides:
//! δ_tool + δ_upper. Other arms' links may themselves move by
//! `obstacle_speed·dt` in a cycle: subtracted from their margins.
//!
//! **Between the ends.** The Lipschitz bound above is tight only for a
//! point that heads straight for an obstacle and turns back; for a step
//! along an obstacle's surface it gives away δ/2, so an arm held at its
//! floor could take no step longer than twice its margin there, and a
//! slide along the floor shrank to nothing (it trapped the arm). A second
//! bound is used where it is larger. Every obstacle is a union of convex
//! pieces (faces, edges, boxes, polyhedra, capsules, triangles, the
//! bounding box's half-spaces), and the distance f to a convex set, at a
//! distance f > 0 from it, has a Hessian with eigenvalues in [0, 1/f].
//! Along the step a point p(τ), τ ∈ [0, 1], has |p′| ≤ δ and
//! |p″| ≤ κ = (Σ_{j<m} |Δq_j|)² ρ₀(p) (each ∂²p/∂q_i∂q_j is a double cross
//! product with an axis, of norm at most the distance from that axis, so
//! at most ρ₀). So g(τ) = f(p(τ)) has g″ ≤ δ²/D + κ, with D a lower bound
//! of f along the step, and lies above its chord less (δ²/D + κ)/8. The
//! chord of each piece is at least the chord of the end margins (each end
//! margin is the least over the pieces), so the least margin during the
//! step is at least `min(m₀, m₁) − (δ_k²/D + κ_k)/8 − e_servo`, with
//! D = (the Lipschitz bound) + the least floor. A segment's distance is the
//! least of its points', and a self pair's the norm of a difference
//! (convex, with Hessian ≤ 1/|r|): the same bound holds with δ and κ of
//! both sides added. For a slide of 1 mm at 5 cm the two bounds give
//! away 0.5 mm and 2.5 µm.
//!
//! **Speed and separation.** With a stopping deceleration a the arm can be
//! relied on for, a stop fits before the floor iff `v ≤ √(2 a m)`: the
//! approach per step, `m₀ − m₁`, is capped at `dt·√(2 a m₁)`.
//!
//! **Scaling.** If the whole step passes, it is taken. Otherwise the step
//! is scaled, Δq ← αΔq, with the largest α ∈ [0, 1] bisection finds to
//! pass; α = 0 holds the last command. A step that starts below the floor
//! (the floor was entered by something the guard does not command: an
//! obstacle that moved, a re-seed) may only end no nearer, on every
//! segment: the arm can back out, never go deeper.
//!
//! **Sliding.** A step that does not pass is not merely scaled: scaling
//! a step along a floor only shrinks it, and an arm at its floor would be
//! held there. Each pair kind near its floor (within twice the step's
//! sweep), at its nearest arm point p with unit normal n from the
//! obstacle, gets the gradient of its margin over the joints, g = J_pᵀn,
//! the joint motion that changes that margin with the least motion of the
//! task coordinates (tool position, rotation, arm angle), h = M⁻¹g with
//! M = J_xᵀJ_x, and a least
//! change r: an approach no deeper than [`CUSHION`] above floor + servo
//! error and no faster than a stop allows, or, at or below that, a push
//! away at [`PUSH_OUT_SPEED`]. The asked step gets motion along the h's
//! added (λ ≥ 0, Hildreth's sweeps) until g·Δq ≥ r for every near pair:
//! a step straight into a floor is taken out whole, not turned into a
//! drift sideways, and one along it is kept as asked. Only steps of at most two periods at the speed limits are
//! slid (a jump is scaled, as before); it moves no joint faster than the asked step does or than
//! one step at that joint's speed limit (scaled down whole if it would),
//! nor past a joint limit.
//! It is checked like any step, whole, else scaled; only if no fraction of
//! it passes is the asked step scaled.
//!
//! **Fast path.** From the last detection (at the measured joints q_m, any
//! obstacle within its threshold is in some zone), the least distance L is
//! a lower bound on every segment's clearance there; with the chain bounds
//! from q_m to q and on to q′ the whole step is cleared without a query
//! when `L − d_f,max − e_servo − (bounds) ≥ 0` and the speed bound holds.
//! Away from obstacles the guard costs a few dozen multiplications.
//!
//! What it assumes is written down in `docs/safety.md`: the capsules and
//! obstacle geometry cover the real arm and obstacles; the unit follows
//! the setpoints within `servo_error`; statuses report the true joints;
//! other arms move at most `obstacle_speed`.

use crate::detection::{Database, Margins, margins, margins_hinted};
use crate::kinematics::{ArmPose, forward};
use crate::{JointVector, N_JOINTS, Vec3};

/// The smallest floor the guard accepts (m): below this the capsule model's
/// accuracy is of the same order as the floor itself.
pub const MIN_FLOOR: f64 = 0.01;

/// The smallest scale the guard looks for: 2⁻¹⁶ of the step.
const MAX_HALVINGS: i32 = 16;

/// Tuning of the guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardParams {
    /// Each object's floor as a fraction of its stand-off d_r (0, 1).
    pub floor_fraction: f64,
    /// No floor below this (m, ≥ [`MIN_FLOOR`]).
    pub min_floor: f64,
    /// How far the unit may be from the setpoint path (m, at any arm point).
    pub servo_error: f64,
    /// How fast other arms' links may move toward ours (m/s).
    pub obstacle_speed: f64,
    /// The deceleration a stop can be relied on for (m/s², at any arm point).
    pub stop_deceleration: f64,
    /// Bisection steps when the whole step does not pass.
    pub bisections: u32,
    /// Off: commands pass unguarded (tests that show what the guard does).
    pub enabled: bool,
}

impl Default for GuardParams {
    fn default() -> Self {
        GuardParams {
            floor_fraction: 0.5,
            min_floor: 0.02,
            servo_error: 0.002,
            obstacle_speed: 0.25,
            stop_deceleration: 4.0,
            bisections: 10,
            enabled: true,
        }
    }
}

/// Why guard settings were refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GuardError {
    /// A floor fraction outside (0, 1).
    #[error("floor fraction {0} must lie in (0, 1)")]
    FloorFraction(f64),
    /// A minimum floor below [`MIN_FLOOR`] or not finite.
    #[error("minimum floor {0} m must be finite and at least {MIN_FLOOR} m")]
    MinFloor(f64),
    /// A named parameter that must be ≥ 0 is not.
    #[error("`{0}` must be finite and ≥ 0")]
    Negative(&'static str),
    /// A stop deceleration that is not a finite number > 0.
    #[error("stop deceleration {0} m/s² must be finite and > 0")]
    Deceleration(f64),
    /// A detection threshold that leaves no room above the floors.
    #[error("the detection threshold {threshold} m leaves less than 1 cm above the largest floor {floor} m")]
    Horizon {
        /// The detection threshold (m).
        threshold: f64,
        /// The largest floor (m).
        floor: f64,
    },
    /// An arm index the database does not have.
    #[error("arm {0} is not in the database")]
    Arm(usize),
    /// An object whose floor is not below its stand-off.
    #[error("object `{object}`: floor {floor} m is not below its stand-off {stand_off} m")]
    FloorAboveStandOff {
        /// The object (index into the database).
        object: usize,
        /// Its floor (m).
        floor: f64,
        /// Its stand-off d_r (m).
        stand_off: f64,
    },
}

impl GuardParams {
    /// Check every field; the first bad one is the error.
    pub fn validate(&self) -> Result<(), GuardError> {
        if !(self.floor_fraction > 0.0 && self.floor_fraction < 1.0) {
            return Err(GuardError::FloorFraction(self.floor_fraction));
        }
        if !(self.min_floor.is_finite() && self.min_floor >= MIN_FLOOR) {
            return Err(GuardError::MinFloor(self.min_floor));
        }
        for (v, name) in [(self.servo_error, "servo_error"), (self.obstacle_speed, "obstacle_speed")] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(GuardError::Negative(name));
            }
        }
        if !(self.stop_deceleration.is_finite() && self.stop_deceleration > 0.0) {
            return Err(GuardError::Deceleration(self.stop_deceleration));
        }
        Ok(())
    }
}

/// What the guard did to the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardOutcome {
    /// The scale α applied to the step (1: untouched).
    pub scale: f64,
    /// Whether it cut the step (α < 1).
    pub acted: bool,
    /// The step started at or below the floor (there, only backing out is allowed).
    pub inside: bool,
    /// Margin queries made (0 on the fast path).
    pub queries: u32,
    /// A lower bound of the least margin d − d_f at the commanded
    /// configuration (m; the horizon when nothing is near).
    pub margin: f64,
    /// The step was slid along the floor (its approaching part taken out)
    /// rather than only scaled; `scale` is then the fraction of the asked
    /// step that was taken, along it.
    pub slid: bool,
    /// Where the least margin at the command lies, when margins were
    /// queried: the pair kind ([`PAIR_NAMES`]) and the object (index into
    /// the database's objects).
    pub limit: Option<(usize, usize)>,
}

/// The guard's pair kinds, by index: each capsule against static
/// obstacles, each against other arms' links, and the tool against its
/// own upper arm.
pub const PAIR_NAMES: [&str; 7] =
    ["upper arm", "forearm", "tool", "upper arm", "forearm", "tool", "tool against its upper arm"];

/// The pair kind and object of the least margin of `m`, if any is within
/// the horizon.
fn limit_of(m: &Margins, moving: f64) -> Option<(usize, usize)> {
    let (k, _) = m.least(moving);
    (m.object[k] != u32::MAX).then(|| (k, m.object[k] as usize))
}

impl Default for GuardOutcome {
    fn default() -> Self {
        GuardOutcome {
            scale: 1.0,
            acted: false,
            inside: false,
            queries: 0,
            margin: f64::INFINITY,
            slid: false,
            limit: None,
        }
    }
}

/// The four points that span the capsules: S, E, W, T.
#[derive(Debug, Clone, Copy)]
struct ChainPoint {
    /// Joints 0..link move it.
    link: usize,
    /// ρ_i: chain bound of its distance from any point of axis i (m).
    rho: [f64; N_JOINTS],
}

/// The guard, with per-object floors and chain bounds computed once.
#[derive(Debug, Clone)]
pub struct Guard {
    params: GuardParams,
    arm: usize,
    floors: Vec<f64>,
    max_floor: f64,
    points: [ChainPoint; 4],
    /// Margins are looked for up to this (m).
    horizon: f64,
    /// The last accepted configuration and its margins (reused as the next
    /// step's start when the next step starts there and no sensed obstacle
    /// has moved since: [`Database::sensed_revision`]).
    last: Option<(JointVector, Margins)>,
    /// The database's sensed revision when `last` was taken.
    last_sensed: u64,
    /// Per point cloud and capsule: where its nearest-point search starts.
    cloud_hints: Vec<[u32; 3]>,
    /// What the last step did.
    pub outcome: GuardOutcome,
}

impl Guard {
    /// A guard for `arm` of `db`; each object's floor is
    /// `max(min_floor, floor_fraction · d_r)` with d_r its stand-off, or the
    /// global `stand_off` where one overrides the objects'.
    pub fn new(
        db: &Database,
        arm: usize,
        stand_off: Option<f64>,
        params: GuardParams,
    ) -> Result<Self, GuardError> {
        params.validate()?;
        let a = db.arms.get(arm).ok_or(GuardError::Arm(arm))?;
        let mut floors = Vec::with_capacity(db.objects.len());
        for (i, o) in db.objects.iter().enumerate() {
            let d_r = stand_off.unwrap_or(o.stand_off);
            let f = (params.floor_fraction * d_r).max(params.min_floor);
            if !(f < d_r) {
                return Err(GuardError::FloorAboveStandOff { object: i, floor: f, stand_off: d_r });
            }
            floors.push(f);
        }
        let max_floor = floors.iter().copied().fold(0.0, f64::max);
        let m = &a.model;
        let tool = crate::model::LinkPoint { link: N_JOINTS, home: m.tool_home.translation.vector };
        let points = [m.shoulder, m.elbow, m.wrist, tool].map(|p| {
            let c = &m.axis_points;
            let mut rho = [0.0; N_JOINTS];
            if p.link > 0 {
                // From the last moving axis back to the first.
                let mut r = (p.home - c[p.link - 1]).norm();
                rho[p.link - 1] = r;
                for i in (0..p.link - 1).rev() {
                    r += (c[i + 1] - c[i]).norm();
                    rho[i] = r;
                }
            }
            ChainPoint { link: p.link, rho }
        });
        // Margins beyond the lists' threshold are not looked for (the lists
        // hold what can come that near); a floor on top is still in the lists.
        let horizon = db.threshold - max_floor;
        if !(horizon >= 0.01) {
            return Err(GuardError::Horizon { threshold: db.threshold, floor: max_floor });
        }
        Ok(Guard {
            params,
            arm,
            floors,
            max_floor,
            points,
            horizon,
            last: None,
            last_sensed: 0,
            cloud_hints: vec![[u32::MAX; 3]; db.clouds.len()],
            outcome: GuardOutcome::default(),
        })
    }

    /// The settings in force.
    pub fn params(&self) -> &GuardParams {
        &self.params
    }

    /// The floor d_f of object `i` (m).
    pub fn floor(&self, i: usize) -> f64 {
        self.floors.get(i).copied().unwrap_or(self.max_floor)
    }

    /// Every object's floor, by object index (m).
    pub fn floors(&self) -> &[f64] {
        &self.floors
    }

    /// How far margins are looked for (m).
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// The largest floor of any object (m).
    pub fn max_floor(&self) -> f64 {
        self.max_floor
    }

    /// Forget the cached start (after the scene or the arm changed).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// δ(p) of the module docs for a point at `x` in `pose`.
    fn swept(&self, pose: &ArmPose, p: &ChainPoint, x: &Vec3, dq: &JointVector) -> f64 {
        let mut delta = 0.0;
        for j in 0..p.link {
            if dq[j] == 0.0 {
                continue;
            }
            let w = pose.axes[j];
            let r = (x - pose.axis_points[j]).cross(&w).norm();
            let growth: f64 = (j + 1..p.link).map(|i| dq[i].abs() * p.rho[i]).sum();
            delta += dq[j].abs() * (r + growth);
        }
        delta
    }

    /// δ_k for the three capsules for a step `dq` from `pose`.
    fn swept_capsules(&self, pose: &ArmPose, dq: &JointVector) -> [f64; 3] {
        let xs = [pose.s, pose.e, pose.w, pose.t];
        let d: [f64; 4] = std::array::from_fn(|i| self.swept(pose, &self.points[i], &xs[i], dq));
        [d[0].max(d[1]), d[1].max(d[2]), d[2].max(d[3])]
    }

    /// κ_k for the three capsules for a step `dq`: a bound on the second
    /// derivative |p''| of any point of capsule k along the straight joint
    /// path, (Σ_{j<m} |Δq_j|)² · ρ₀ (module docs, § Between the ends).
    fn bends(&self, dq: &JointVector) -> [f64; 3] {
        let b: [f64; 4] = std::array::from_fn(|i| {
            let p = &self.points[i];
            let turn: f64 = (0..p.link).map(|j| dq[j].abs()).sum();
            turn * turn * p.rho[0]
        });
        [b[0].max(b[1]), b[1].max(b[2]), b[2].max(b[3])]
    }

    fn margins_at(&mut self, db: &Database, pose: &ArmPose) -> Margins {
        self.outcome.queries += 1;
        let a = &db.arms[self.arm];
        margins_hinted(
            db,
            self.arm,
            &pose.capsules(&a.model),
            &self.floors,
            self.horizon,
            &mut self.cloud_hints,
        )
    }

    /// Guard the step from `q_from` (the unit's setpoint: the last command)
    /// to `q_to`, over `dt` seconds. `nearest`: the least distance the last
    /// detection found with the arm where `db` holds it (the measured
    /// joints), the database's threshold if nothing was within it; `None`
    /// if unknown (no fast path). Returns the configuration to command;
    /// [`Guard::outcome`] says what was done.
    pub fn step(
        &mut self,
        db: &Database,
        q_from: &JointVector,
        q_to: &JointVector,
        nearest: Option<f64>,
        dt: f64,
    ) -> JointVector {
        self.outcome = GuardOutcome::default();
        if !self.params.enabled {
            return *q_to;
        }
        let dq = q_to - q_from;
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let moving = self.params.obstacle_speed * dt;
        let e = self.params.servo_error;
        let a = &db.arms[self.arm];
        let start = forward(&a.model, &a.base, q_from);
        let delta = self.swept_capsules(&start, &dq);
        if let Some(lower) = self.far_from_everything(db, q_from, &delta, nearest, moving, dt) {
            self.outcome.margin = lower;
            self.last = None;
            return *q_to;
        }
        let full = Sweep { delta, bend: self.bends(&dq) };
        if db.sensed_revision() != self.last_sensed {
            self.last = None;
            self.last_sensed = db.sensed_revision();
        }
        let m0 = match self.last {
            Some((q, m)) if q == *q_from => m,
            _ => self.margins_at(db, &start),
        };
        self.outcome.inside = worst(&m0, moving) - e < 0.0;
        let trial = Trial { db, q_from, dq, start, full, m0, moving, dt };
        if let Some((q, m1, least)) = trial.at(self, 1.0) {
            self.outcome.margin = least;
            self.outcome.limit = limit_of(&m1, moving);
            self.last = Some((q, m1));
            return q;
        }
        self.outcome.acted = true;
        // Slide: the step less what approaches a floor (and, at or inside
        // one, a little away from it), whole if it passes, else scaled.
        if let Some(slid) = self.slide(&trial) {
            let start = trial.start;
            let full = Sweep { delta: self.swept_capsules(&start, &slid), bend: self.bends(&slid) };
            let t2 = Trial { dq: slid, full, ..trial };
            let found = match t2.at(self, 1.0) {
                Some(p) => Some(p),
                None => self.largest_scale(&t2).0,
            };
            if let Some((q, m1, least)) = found {
                let asked = dq.norm_squared();
                let taken = (q - q_from).dot(&dq);
                self.outcome.scale = if asked > 0.0 { (taken / asked).clamp(0.0, 1.0) } else { 1.0 };
                self.outcome.slid = true;
                self.outcome.margin = least;
                self.outcome.limit = limit_of(&m1, moving);
                self.last = Some((q, m1));
                return q;
            }
        }
        let (best, scale) = self.largest_scale(&trial);
        self.outcome.scale = scale;
        match best {
            Some((q, m1, least)) => {
                self.outcome.margin = least;
                self.outcome.limit = limit_of(&m1, moving);
                self.last = Some((q, m1));
                q
            }
            None => {
                self.outcome.margin = worst(&m0, moving) - e;
                self.outcome.limit = limit_of(&m0, moving);
                self.last = Some((*q_from, m0));
                *q_from
            }
        }
    }

    /// The step of `trial` less its part that approaches a floor, to first
    /// order (§ Sliding in the module docs). For each pair kind within
    /// reach of its floor, at its nearest point p (on capsule k, with the
    /// unit normal n from the obstacle): the margin's gradient over the
    /// joints g = J_pᵀn and the joint motion that changes it with the
    /// least task motion, h = M⁻¹g (M = J_xᵀJ_x, J_x the 7×7 task
    /// Jacobian: tool position, rotation and arm angle, the angles weighed
    /// by [`TASK_LEVER`]); and the least change r it must get — down to [`CUSHION`]
    /// above its floor plus the servo error, no faster than a stop allows,
    /// and, below that, up again at [`PUSH_OUT_SPEED`]. Then the asked step
    /// with motion along the h's added (λ ≥ 0, Hildreth's sweeps) until
    /// g·Δq ≥ r for every such pair: a step straight into the floor is
    /// taken out whole, one along it is kept as asked. `None` when no pair
    /// is near or the step is not one to slide.
    fn slide(&self, trial: &Trial<'_>) -> Option<JointVector> {
        let e = self.params.servo_error;
        let a = self.params.stop_deceleration;
        let dt = trial.dt;
        // Only a step the arm can take in a period or two is slid; a jump
        // (a hostile or lost-in-transit step) is only scaled.
        let arm = &trial.db.arms[self.arm];
        if (0..N_JOINTS).any(|i| trial.dq[i].abs() > SLIDE_PERIODS * arm.model.v_max[i] * dt) {
            return None;
        }
        let m = &trial.m0;
        let s0 = [
            m.segment[0],
            m.segment[1],
            m.segment[2],
            m.moving[0] - trial.moving,
            m.moving[1] - trial.moving,
            m.moving[2] - trial.moving,
            m.self_pair,
        ];
        let band = 2.0 * max3(&trial.full.delta) + 2.0 * CUSHION;
        // The task metric: the tool's position (m), its rotation and the
        // arm angle (rad, weighed by a lever so that they count as motion).
        let pose = &trial.start;
        let reference = arm.base.rotation * arm.model.arm_angle_reference;
        let (_, phi_row) = pose.arm_angle_jacobian(&arm.model, &reference);
        let jt = pose.pose_jacobian();
        let mut jw = nalgebra::SMatrix::<f64, N_JOINTS, N_JOINTS>::zeros();
        for c in 0..N_JOINTS {
            for r in 0..6 {
                jw[(r, c)] = jt[(r, c)] * if r < 3 { 1.0 } else { TASK_LEVER };
            }
            jw[(6, c)] = phi_row[c] * TASK_LEVER;
        }
        // Plus a little joint motion, so that a motion the task barely sees
        // (near a singularity) is not taken as free.
        let metric =
            jw.transpose() * jw + nalgebra::SMatrix::<f64, N_JOINTS, N_JOINTS>::identity() * JOINT_WEIGHT;
        let chol = metric.cholesky()?;
        let mut dirs = [(JointVector::zeros(), JointVector::zeros(), 0.0); 7];
        let mut any = false;
        for i in 0..7 {
            let (sw, n) = m.witness[i];
            if !(s0[i] - e < band) || n == Vec3::zeros() {
                continue;
            }
            // The tool's side of the self pair (its upper arm moves too).
            let k = if i == 6 { 2 } else { i % 3 };
            let jp = self.point_jacobian(&trial.start, k, sw);
            let g = jp.transpose() * n;
            let h = chol.solve(&g);
            let gh = g.dot(&h);
            if !(gh > 1e-9) {
                continue;
            }
            let room = s0[i] - e - CUSHION;
            let need = if room >= 0.0 {
                -(room.min(0.9 * dt * (2.0 * a * room).sqrt()))
            } else {
                (-room).min(PUSH_OUT_SPEED * dt)
            };
            dirs[i] = (g, h / gh, need);
            any = true;
        }
        if !any {
            return None;
        }
        // Hildreth: Δq = Δq₀ + Σ λᵢ hᵢ, λ ≥ 0, sweeping the constraints.
        let mut lambda = [0.0f64; 7];
        let mut step = trial.dq;
        for _ in 0..SLIDE_SWEEPS {
            for (i, (g, h, need)) in dirs.iter().enumerate() {
                if *h == JointVector::zeros() {
                    continue;
                }
                let d = (need - g.dot(&step)).max(-lambda[i]);
                lambda[i] += d;
                step += h * d;
            }
        }
        // No joint faster than asked, or than one step at its speed limit.
        let mut scale = 1.0f64;
        for i in 0..N_JOINTS {
            let limit = trial.dq[i].abs().max(arm.model.v_max[i] * dt);
            if step[i].abs() > limit {
                scale = scale.min(limit / step[i].abs());
            }
        }
        let mut step = step * scale;
        // Within the joint limits (the asked step is).
        for i in 0..N_JOINTS {
            let q = trial.q_from[i];
            step[i] = step[i].clamp(arm.model.q_min[i] - q, arm.model.q_max[i] - q);
        }
        step.iter().all(|x| x.is_finite()).then_some(step)
    }

    /// The Jacobian of the point a fraction `s` along capsule `k` (from its
    /// proximal chain point to its distal one) over the joints, at `pose`:
    /// each end's columns w_j × (x − c_j) for the joints that move it,
    /// blended.
    fn point_jacobian(&self, pose: &ArmPose, k: usize, s: f64) -> nalgebra::SMatrix<f64, 3, N_JOINTS> {
        let xs = [pose.s, pose.e, pose.w, pose.t];
        let mut jac = nalgebra::SMatrix::<f64, 3, N_JOINTS>::zeros();
        for (end, weight) in [(k, 1.0 - s), (k + 1, s)] {
            let x = xs[end];
            for j in 0..self.points[end].link {
                let col = pose.axes[j].cross(&(x - pose.axis_points[j])) * weight;
                for r in 0..3 {
                    jac[(r, j)] += col[r];
                }
            }
        }
        jac
    }

    /// [`Guard::step`] as a trial: the same work, then the guard's state
    /// (its cache of the last accepted step, its outcome) put back as it
    /// was, so the next real step does what it would have done.
    pub fn trial_step(
        &mut self,
        db: &Database,
        q_from: &JointVector,
        q_to: &JointVector,
        nearest: Option<f64>,
        dt: f64,
    ) -> JointVector {
        let (last, outcome) = (self.last, self.outcome);
        let q = self.step(db, q_from, q_to, nearest, dt);
        (self.last, self.outcome) = (last, outcome);
        q
    }

    /// The fast path: far enough from everything that no step of this size
    /// matters (the swept bounds from the measured pose to the last
    /// command, and from that to the new one, cover every point). The
    /// margin's lower bound if so.
    fn far_from_everything(
        &self,
        db: &Database,
        q_from: &JointVector,
        full: &[f64; 3],
        nearest: Option<f64>,
        moving: f64,
        dt: f64,
    ) -> Option<f64> {
        let a = &db.arms[self.arm];
        let near = nearest?.min(db.threshold);
        let lag = max3(&self.swept_capsules(&a.pose, &(q_from - a.pose.q)));
        let sweep = max3(full);
        let lower = near - self.max_floor - self.params.servo_error - moving - 2.0 * (lag + sweep);
        (lower >= 0.0 && sweep <= dt * (2.0 * self.params.stop_deceleration * lower).sqrt()).then_some(lower)
    }

    /// The largest passing fraction α of the step: first its power of two
    /// (a hostile step may be hundreds of times what may be taken), then
    /// bisection below it. The configuration it reaches (if any α passes)
    /// and α (0 if none).
    fn largest_scale(&mut self, trial: &Trial<'_>) -> (Option<Passed>, f64) {
        let mut best: Option<Passed> = None;
        let (mut lo, mut hi) = (0.0, 1.0);
        let (mut k_lo, mut k_hi) = (0i32, MAX_HALVINGS);
        let halvings = self.params.bisections / 2;
        for _ in 0..halvings {
            let k = (k_lo + k_hi + 1) / 2;
            match trial.at(self, (0.5f64).powi(k)) {
                Some(found) => {
                    k_hi = k;
                    best = Some(found);
                }
                None => k_lo = k,
            }
            if k_hi - k_lo <= 1 {
                break;
            }
        }
        if best.is_some() {
            lo = (0.5f64).powi(k_hi);
            hi = (2.0 * lo).min(1.0);
        }
        for _ in halvings..self.params.bisections {
            let mid = 0.5 * (lo + hi);
            match trial.at(self, mid) {
                Some(found) => {
                    lo = mid;
                    best = Some(found);
                }
                None => hi = mid,
            }
        }
        (best, lo)
    }

    /// Whether a step with end margins `m0`, `m1`, swept bounds `delta`
    /// and bends `bend` keeps every floor (see the module docs); the least
    /// margin bound if so.
    fn passes(&self, m0: &Margins, m1: &Margins, sweep: &Sweep, moving: f64, dt: f64) -> Option<f64> {
        let e = self.params.servo_error;
        let a = self.params.stop_deceleration;
        let mut least = f64::INFINITY;
        for (s, t, ell, bend) in pairs(m0, m1, sweep, moving) {
            if s - e < 0.0 {
                // At or below the floor already: back out, never deeper.
                if t < s {
                    return None;
                }
                least = least.min(t - e);
                continue;
            }
            let during = between(s, t, ell, bend, self.params.min_floor) - e;
            if during < 0.0 {
                return None;
            }
            // Speed and separation: the approach must leave room to stop.
            let approach = s - t;
            if approach > 0.0 && approach > dt * (2.0 * a * t.max(0.0)).sqrt() {
                return None;
            }
            least = least.min(during);
        }
        Some(least)
    }

    /// Whether the straight joint path from `q_from` (where the arm is: the
    /// measured joints, which `db` holds) to `q_to` (what is about to be
    /// sent) keeps every floor: the margins at both ends, and between them
    /// the bounds of § Between the ends, with no allowance for servo error
    /// (`q_from` is the arm itself). The path from a lagging arm to its
    /// command is long in joint space (0.2 rad summed over the joints at
    /// the speed limits), where one piece's bounds give away far more than
    /// the arm moves; a piece that does not pass is halved, its middle
    /// queried, down to 1/16 of the path. A path that starts inside a
    /// floor must get no deeper at any point queried. `nearest` as for
    /// [`Guard::step`]: far from everything, no query is made. The guard's
    /// own state is not changed. Always true with the guard off.
    pub fn clear_path(
        &self,
        db: &Database,
        q_from: &JointVector,
        q_to: &JointVector,
        nearest: Option<f64>,
    ) -> bool {
        if !self.params.enabled {
            return true;
        }
        let a = &db.arms[self.arm];
        let dq = q_to - q_from;
        // The database holds the arm at the measured joints already (the
        // cycle's detection pose): no second forward kinematics for it.
        let start = if a.pose.q == *q_from { a.pose } else { forward(&a.model, &a.base, q_from) };
        if let Some(near) = nearest
            && near.min(db.threshold) - self.max_floor - max3(&self.swept_capsules(&start, &dq)) >= 0.0
        {
            return true;
        }
        let m0 = margins(db, self.arm, &start.capsules(&a.model), &self.floors, self.horizon);
        let m1 = match self.last {
            Some((q, m)) if q == *q_to => m,
            _ => {
                let end = forward(&a.model, &a.base, q_to);
                margins(db, self.arm, &end.capsules(&a.model), &self.floors, self.horizon)
            }
        };
        let path = Path { db, q_from, dq };
        self.clear_piece(&path, (0.0, &m0), (1.0, &m1), 0)
    }

    /// [`Guard::clear_path`] for the piece of `path` from fraction `a` to
    /// `b` (with their margins), halved at most [`PATH_HALVINGS`] times.
    fn clear_piece(
        &self,
        path: &Path<'_>,
        (a, ma): (f64, &Margins),
        (b, mb): (f64, &Margins),
        depth: u32,
    ) -> bool {
        let arm = &path.db.arms[self.arm];
        let piece = path.dq * (b - a);
        let pose = forward(&arm.model, &arm.base, &(path.q_from + path.dq * a));
        let sweep = Sweep { delta: self.swept_capsules(&pose, &piece), bend: self.bends(&piece) };
        let clear = pairs(ma, mb, &sweep, 0.0).into_iter().all(|(s, t, ell, bend)| {
            if s < 0.0 { t >= s } else { between(s, t, ell, bend, self.params.min_floor) >= 0.0 }
        });
        if clear {
            return true;
        }
        if depth >= PATH_HALVINGS {
            return false;
        }
        let mid = 0.5 * (a + b);
        let pose = forward(&arm.model, &arm.base, &(path.q_from + path.dq * mid));
        let mm = margins(path.db, self.arm, &pose.capsules(&arm.model), &self.floors, self.horizon);
        self.clear_piece(path, (a, ma), (mid, &mm), depth + 1)
            && self.clear_piece(path, (mid, &mm), (b, mb), depth + 1)
    }
}

/// A slid step aims this far above the floor plus the servo error (m), so
/// that the next step along the floor does not start exactly at it.
pub const CUSHION: f64 = 0.0005;

/// How fast a slid step leaves a floor it starts inside (m/s of margin).
pub const PUSH_OUT_SPEED: f64 = 0.02;

/// The lever (m) by which the tool's rotation and the arm angle count as
/// task motion in the slide's metric.
const TASK_LEVER: f64 = 0.2;

/// The weight (m²/rad²) of plain joint motion in the slide's metric.
const JOINT_WEIGHT: f64 = 0.01;

/// A step is slid only if no joint moves more than this many periods at
/// its speed limit.
const SLIDE_PERIODS: f64 = 2.0;

/// Sweeps of Hildreth's method over the near pairs.
const SLIDE_SWEEPS: usize = 12;

/// How often [`Guard::clear_path`] may halve a piece of the path (16
/// pieces at most: 15 more margin queries).
const PATH_HALVINGS: u32 = 4;

/// A straight joint path being cleared: from `q_from` by fractions of `dq`.
struct Path<'a> {
    db: &'a Database,
    q_from: &'a JointVector,
    dq: JointVector,
}

/// The swept bounds δ_k and bends κ_k of the three capsules for one step.
#[derive(Debug, Clone, Copy)]
struct Sweep {
    delta: [f64; 3],
    bend: [f64; 3],
}

/// (start margin, end margin, swept bound, bend) of every pair kind: the
/// three capsules against static obstacles, against other arms (their
/// motion in the cycle, `moving`, taken off both ends), and the tool
/// against its own upper arm (both sides move).
fn pairs(m0: &Margins, m1: &Margins, sweep: &Sweep, moving: f64) -> [(f64, f64, f64, f64); 7] {
    let (d, b) = (&sweep.delta, &sweep.bend);
    let mut p = [(0.0, 0.0, 0.0, 0.0); 7];
    for k in 0..3 {
        p[k] = (m0.segment[k], m1.segment[k], d[k], b[k]);
        p[3 + k] = (m0.moving[k] - moving, m1.moving[k] - moving, d[k], b[k]);
    }
    p[6] = (m0.self_pair, m1.self_pair, d[2] + d[0], b[2] + b[0]);
    p
}

/// A lower bound of a margin along a step that starts at margin `s` and
/// ends at `t`, every point moving at most `ell` and bending at most
/// `bend` (module docs, § Between the ends): the larger of the Lipschitz
/// bound `min(s, t, (s + t − ℓ)/2)` and, where that keeps the arm `floor`
/// or more from every obstacle, the curvature bound
/// `min(s, t) − (ℓ²/D + κ)/8` with D that distance.
fn between(s: f64, t: f64, ell: f64, bend: f64, floor: f64) -> f64 {
    let lipschitz = s.min(t).min(0.5 * (s + t - ell));
    let distance = lipschitz + floor;
    if distance > 0.0 { lipschitz.max(s.min(t) - (ell * ell / distance + bend) / 8.0) } else { lipschitz }
}

/// A fraction of the step that keeps every floor: the configuration, its
/// margins, and the least margin bound over the step.
type Passed = (JointVector, Margins, f64);

/// One step under test: from `q_from` by fractions of `dq`.
struct Trial<'a> {
    db: &'a Database,
    q_from: &'a JointVector,
    dq: JointVector,
    /// The pose at `q_from`, and the swept bounds of the whole step.
    start: ArmPose,
    full: Sweep,
    /// The margins at `q_from`.
    m0: Margins,
    moving: f64,
    dt: f64,
}

impl Trial<'_> {
    /// Whether the fraction `alpha` of the step keeps every floor.
    fn at(&self, guard: &mut Guard, alpha: f64) -> Option<Passed> {
        let a = &self.db.arms[guard.arm];
        let q = self.q_from + self.dq * alpha;
        let pose = forward(&a.model, &a.base, &q);
        let m1 = guard.margins_at(self.db, &pose);
        // δ and κ for the scaled step: the same sums with every |Δq| scaled.
        let sweep = if alpha == 1.0 {
            self.full
        } else {
            let dq = self.dq * alpha;
            Sweep { delta: guard.swept_capsules(&self.start, &dq), bend: guard.bends(&dq) }
        };
        guard.passes(&self.m0, &m1, &sweep, self.moving, self.dt).map(|least| (q, m1, least))
    }
}

fn max3(v: &[f64; 3]) -> f64 {
    v[0].max(v[1]).max(v[2])
}

/// The least margin of a set, moving obstacles allowed for.
fn worst(m: &Margins, moving: f64) -> f64 {
    let mut w = m.self_pair;
    for k in 0..3 {
        w = w.min(m.segment[k]).min(m.moving[k] - moving);
    }
    w
}
