//! Configuration control (docs/method.md §1): joint angles from the 7 commanded task
//! coordinates — tool position, tool rotation, arm angle.
//!
//! Each iteration solves the augmented system by damped least squares,
//!
//! `J_a = [J_pose; ∂φ/∂q]` (7×7), `Δq = J_aᵀ (J_a J_aᵀ + λ² I)⁻¹ Δx`,
//!
//! with `Δx = [p_c − T; log(R_c Rᵀ); wrap(φ_c − φ)]` (the rotation error
//! as a world rotation vector), each part clamped to a maximum step so a
//! far target is approached along a straight task-space line.
//!
//! **Damping.** Two signals, the larger damping wins, each on Nakamura &
//! Hanafusa's schedule `λ² = λ_max² (1 − (m/ε)²)` for m < ε, else 0:
//! - m = the smallest geometric singularity measure
//!   ([`SingularityMeasures`], each a sine), ε = `damping_zone`;
//! - m = σ_min(J_a), estimated by five steps of inverse power iteration on
//!   the Cholesky factor of J_a J_aᵀ (σ_min² = 1/λ_max((J_a J_aᵀ)⁻¹)),
//!   ε = `sigma_zone`. Arms with offsets (the Panda) have augmented-Jacobian
//!   singularities no simple geometric test sees; this one sees them all.
//!
//! The scheduled λ² is then scaled by `clamp(|Δx|∞ / error_zone, f, 1)`
//! (Levenberg–Marquardt style): far from the target the full damping keeps
//! steps bounded; close to it the bias of damping fades, so a target near a
//! singularity is still reached to 1e-10, while the floor f keeps some
//! damping at a singularity itself.
//!
//! Away from singularities the steps are exact Newton steps; near them,
//! joint motion stays bounded. Where φ is undefined its row is dropped (zero row and
//! unit regularisation on its diagonal), so the pose is still tracked.
//!
//! Each joint step is bounded (∞-norm, `max_step_joint`, scaled
//! uniformly): near a singularity even a damped step can be large.
//!
//! **Limits.** Joint positions are kept in `[q_min, q_max]`; with a control
//! period `dt`, joint speeds too: every iterate stays in the box
//! `q_start ± v_max·dt`. A step is scaled uniformly to stay in the box
//! (its direction is kept). A joint already pressed against a speed bound
//! in the step's direction ends the call: the arm goes as far along the
//! Newton direction as the box allows, so when it cannot keep up it lags
//! its command along the path. (Holding that joint and iterating on with
//! the other six made the seven task coordinates a least-squares
//! compromise that moved the tool off its command: 7 cm below it under a
//! fast elbow motion over a jittery link, and at the guard's floor,
//! docs/safety.md. Re-solving the six for the tool's pose alone, the arm
//! angle free, kept the tool but cascaded in Exp. 2's wrist turn.) The
//! paper does not say what its loop does at a speed bound; this is ours.
//! A joint pressed against a position limit is held and the others move,
//! as before.

use crate::arm_angle::wrap;
use crate::kinematics::{ArmPose, forward};
use crate::model::ArmModel;
use crate::singularity::{REPORT_THRESHOLD, SingularFlags, SingularityMeasures};
use crate::{JointVector, Matrix7, N_JOINTS, Vec3};
use nalgebra::{Isometry3, Matrix3, Rotation3, SVector, UnitQuaternion};

/// The 7 task coordinates as configuration control takes them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskTarget {
    /// Tool-tip position (world, m).
    pub position: Vec3,
    /// Tool rotation R (world).
    pub rotation: Matrix3<f64>,
    /// Arm angle φ (rad).
    pub phi: f64,
}

impl TaskTarget {
    /// The task coordinates of a pose (φ with reference vector `v`).
    pub fn of(pose: &ArmPose, v: &Vec3) -> Self {
        TaskTarget { position: pose.t, rotation: pose.rotation(), phi: pose.arm_angle(v).phi }
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        self.position.iter().chain(self.rotation.iter()).all(|x| x.is_finite()) && self.phi.is_finite()
    }
}

/// The tolerance of a servo cycle (m for the position, rad for the
/// orientation and the arm angle): 1 µm, 1 µrad.
///
/// Each cycle starts from the last command, so what one cycle leaves of the
/// task error is not carried forward as a sum: the next cycle's target
/// includes it, and its first Newton step removes it with the new motion.
/// A cycle's step is small (at 5 cm/s, 0.125 mm in 2.5 ms), and one
/// damped-least-squares step from there leaves an error quadratic in it:
/// measured over `bridge demo` (diamond teleop at 5 cm/s, avoidance
/// acting), one iteration left 8·10⁻⁹ at the median and 1·10⁻⁷ at most,
/// where the default 10⁻¹⁰ took a second iteration in every moving cycle.
/// So a moving cycle now costs one iteration, not two (docs/performance.md
/// § A warm cycle); a larger step (a re-sync, a jump of the reference)
/// still takes as many as the budget allows.
pub const SERVO_TOLERANCE: f64 = 1e-6;

/// Tuning of configuration control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Iteration budget per call.
    pub max_iterations: usize,
    /// Converged when position error < tol (m) and both angle errors < tol (rad).
    pub tolerance: f64,
    /// λ_max: damping at an exact singularity.
    pub damping_max: f64,
    /// ε: damping starts when the smallest singularity measure falls below it.
    pub damping_zone: f64,
    /// ε_σ: damping starts when σ_min of the augmented Jacobian falls below it.
    pub sigma_zone: f64,
    /// Largest task-space position step per iteration (m).
    pub max_step_position: f64,
    /// Largest rotation / arm-angle step per iteration (rad).
    pub max_step_angle: f64,
    /// Largest joint step per iteration (rad, ∞-norm; the step is scaled
    /// uniformly). Near a singularity a damped step can still be large;
    /// this keeps every iterate close to the last.
    pub max_step_joint: f64,
    /// Control period (s): when set, joint speeds are limited to v_max.
    pub dt: Option<f64>,
    /// The fastest the tool may be taken toward its target in one call
    /// (m/s, rad/s; with `dt`): a task error left by a held arm (a joint
    /// at its limit, the guard, a re-sync) is closed at this speed, not at
    /// the joints' speed limits, which can swing the tool at a metre a
    /// second. The arm angle is not capped (the elbow zone's perturbation
    /// rate is its own, docs/avoidance.md). `None`: no cap.
    pub task_speed: Option<(f64, f64)>,
    /// Kept this far inside each joint limit (rad; a unit that refuses
    /// setpoints at its limits), never pushing a joint out of where it
    /// already is.
    pub limit_margin: f64,
    /// Arm-angle reference vector v̂ (unit, world frame).
    pub reference: Vec3,
}

impl Params {
    /// Defaults for `model`: its reference vector, no speed limit, 100 iterations.
    pub fn for_model(model: &ArmModel) -> Self {
        Params {
            max_iterations: 100,
            tolerance: 1e-10,
            damping_max: 0.05,
            damping_zone: 0.08,
            sigma_zone: 0.04,
            max_step_position: 0.05,
            max_step_angle: 0.2,
            max_step_joint: 0.2,
            dt: None,
            limit_margin: 0.0,
            task_speed: None,
            reference: model.arm_angle_reference,
        }
    }

    /// Servo-cycle settings: speed limits for period `dt`, a small budget,
    /// and the servo tolerance [`SERVO_TOLERANCE`].
    pub fn servo(model: &ArmModel, dt: f64, iterations: usize) -> Self {
        Params {
            dt: Some(dt),
            max_iterations: iterations,
            tolerance: SERVO_TOLERANCE,
            ..Self::for_model(model)
        }
    }
}

/// Remaining task error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Residual {
    /// |p_c − T| (m).
    pub position: f64,
    /// |log(R_c Rᵀ)| (rad).
    pub orientation: f64,
    /// |wrap(φ_c − φ)| (rad); 0 where φ is undefined.
    pub arm_angle: f64,
}

impl Residual {
    /// The largest of the three (m and rad mixed: a convergence test, not a distance).
    pub fn max(&self) -> f64 {
        self.position.max(self.orientation).max(self.arm_angle)
    }
}

/// What configuration control achieved and what held it back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// The joints reached (rad).
    pub q: JointVector,
    /// What is left of the task error there.
    pub residual: Residual,
    /// Iterations taken.
    pub iterations: usize,
    /// Whether the residual fell below the tolerance.
    pub converged: bool,
    /// A joint position limit stopped a step.
    pub position_limited: bool,
    /// The task-speed cap ([`Params::task_speed`]) shortened this call's goal.
    pub task_speed_limited: bool,
    /// The joint speed box (v_max·dt) stopped a step.
    pub velocity_limited: bool,
    /// The largest λ² used (0: plain least squares throughout).
    pub damping: f64,
    /// Singularities near the final configuration.
    pub singular: SingularFlags,
    /// φ was undefined at some iterate (its row was dropped).
    pub arm_angle_dropped: bool,
    /// Estimated smallest singular value of J_a at the last step taken
    /// (∞ when no step was needed).
    pub sigma_min: f64,
}

type Vector7 = SVector<f64, 7>;

/// One evaluation of the task error at an iterate. The Jacobian is formed
/// only when a step is taken from it ([`Step::jacobian`]).
struct Step {
    pose: ArmPose,
    dx: Vector7,
    residual: Residual,
    measures: SingularityMeasures,
    phi_defined: bool,
}

/// The target with its rotation as a unit quaternion, converted once per call.
#[derive(Clone, Copy)]
struct Goal {
    position: Vec3,
    rotation: UnitQuaternion<f64>,
    phi: f64,
}

fn evaluate(model: &ArmModel, base: &Isometry3<f64>, q: &JointVector, target: &Goal, v: &Vec3) -> Step {
    let pose = forward(model, base, q);
    let angle = pose.arm_angle(v);
    let dp = target.position - pose.t;
    // log(R_c Rᵀ) as a world rotation vector.
    let dr = (target.rotation * pose.tool.rotation.inverse()).scaled_axis();
    let dphi = if angle.defined { wrap(target.phi - angle.phi) } else { 0.0 };
    let mut dx = Vector7::zeros();
    dx.fixed_rows_mut::<3>(0).copy_from(&dp);
    dx.fixed_rows_mut::<3>(3).copy_from(&dr);
    dx[6] = dphi;
    Step {
        pose,
        dx,
        residual: Residual { position: dp.norm(), orientation: dr.norm(), arm_angle: dphi.abs() },
        measures: SingularityMeasures::of(&pose, &angle),
        phi_defined: angle.defined,
    }
}

impl Step {
    /// The augmented Jacobian `[J_pose; ∂φ/∂q]` at this iterate.
    fn jacobian(&self, model: &ArmModel, v: &Vec3) -> Matrix7 {
        let (_, row) = self.pose.arm_angle_jacobian(model, v);
        let mut jac = Matrix7::zeros();
        jac.fixed_view_mut::<6, 7>(0, 0).copy_from(&self.pose.pose_jacobian());
        jac.fixed_view_mut::<1, 7>(6, 0).copy_from(&row);
        jac
    }
}

fn clamp_norm(v: &mut Vec3, max: f64) {
    let n = v.norm();
    if n > max {
        *v *= max / n;
    }
}

/// Task error (m or rad, ∞-norm) above which damping is applied in full.
const ERROR_ZONE: f64 = 0.01;
/// The least fraction of the scheduled damping, however small the error.
const ERROR_FLOOR: f64 = 0.05;

fn schedule(m: f64, zone: f64, lambda_max: f64) -> f64 {
    if m < zone {
        let r = m / zone;
        lambda_max * lambda_max * (1.0 - r * r)
    } else {
        0.0
    }
}

/// σ_min of J from the Cholesky factor of JJᵀ: inverse power iteration.
fn sigma_min_estimate(chol: &nalgebra::Cholesky<f64, nalgebra::Const<7>>) -> f64 {
    let mut x = Vector7::repeat(1.0 / 7f64.sqrt());
    let mut mu = 0.0;
    for _ in 0..5 {
        let y = chol.solve(&x);
        mu = y.norm();
        if !(mu > 0.0 && mu.is_finite()) {
            return 0.0;
        }
        x = y / mu;
    }
    // Rayleigh quotient of A⁻¹ at the converged direction is ≈ mu.
    (1.0 / mu).sqrt()
}

/// Damped-least-squares solve `Δq = Jᵀ(JJᵀ + λ²I)⁻¹Δx`; returns Δq, λ², σ_min.
///
/// The columns of `frozen` joints are taken out of J (they are held at a
/// position limit), so that the step is the least-squares one of the
/// joints that can still move, and a held joint's share is not simply
/// cut from a step planned with it (which can turn the rest of that step
/// anywhere: a tool swung away by the base joint while the wrist sits at
/// its limit, issue 28 item 4).
fn dls(step: &Step, model: &ArmModel, p: &Params, frozen: &[bool; N_JOINTS]) -> (JointVector, f64, f64) {
    let mut j = step.jacobian(model, &p.reference);
    for (i, _) in frozen.iter().enumerate().filter(|(_, f)| **f) {
        j.column_mut(i).fill(0.0);
    }
    let j = &j;
    let mut a0 = j * j.transpose();
    if !step.phi_defined {
        a0[(6, 6)] += 1.0;
    }
    let mut probe = a0;
    for i in 0..7 {
        probe[(i, i)] += 1e-12;
    }
    let probe = probe.cholesky();
    let sigma = probe.as_ref().map_or(0.0, sigma_min_estimate);
    let near = (step.dx.amax() / ERROR_ZONE).clamp(ERROR_FLOOR, 1.0);
    let lambda2 = near
        * schedule(step.measures.min(), p.damping_zone, p.damping_max).max(schedule(
            sigma,
            p.sigma_zone,
            p.damping_max,
        ));
    let mut a = a0;
    for i in 0..7 {
        a[(i, i)] += lambda2;
    }
    let mut dx = step.dx;
    let mut dp: Vec3 = dx.fixed_rows::<3>(0).into();
    let mut dr: Vec3 = dx.fixed_rows::<3>(3).into();
    clamp_norm(&mut dp, p.max_step_position);
    clamp_norm(&mut dr, p.max_step_angle);
    dx.fixed_rows_mut::<3>(0).copy_from(&dp);
    dx.fixed_rows_mut::<3>(3).copy_from(&dr);
    dx[6] = dx[6].clamp(-p.max_step_angle, p.max_step_angle);
    // Undamped: the probe's factor (JJᵀ + 1e-12·I) serves for the solve too.
    let factor = if lambda2 == 0.0 { probe } else { a.cholesky() };
    let y = match factor {
        Some(c) => c.solve(&dx),
        None => {
            // Exactly singular with no damping scheduled: regularise minimally.
            for i in 0..7 {
                a[(i, i)] += 1e-9;
            }
            match a.cholesky() {
                Some(c) => c.solve(&dx),
                None => Vector7::zeros(),
            }
        }
    };
    (j.transpose() * y, lambda2, sigma)
}

/// The box every iterate stays in: the joint limits, narrowed to what the
/// joints' speed limits reach in `dt`, and which bound each side is.
struct Bounds {
    lo: JointVector,
    hi: JointVector,
    /// The position limits alone (within the margin).
    limit_lo: JointVector,
    limit_hi: JointVector,
    lo_is_speed: [bool; N_JOINTS],
    hi_is_speed: [bool; N_JOINTS],
}

impl Bounds {
    fn new(model: &ArmModel, q_start: &JointVector, dt: Option<f64>, margin: f64) -> Self {
        let m = if margin.is_finite() { margin.max(0.0) } else { 0.0 };
        let mut b = Bounds {
            lo: JointVector::from_fn(|i, _| (model.q_min[i] + m).min(q_start[i]).max(model.q_min[i])),
            hi: JointVector::from_fn(|i, _| (model.q_max[i] - m).max(q_start[i]).min(model.q_max[i])),
            limit_lo: JointVector::zeros(),
            limit_hi: JointVector::zeros(),
            lo_is_speed: [false; N_JOINTS],
            hi_is_speed: [false; N_JOINTS],
        };
        (b.limit_lo, b.limit_hi) = (b.lo, b.hi);
        if let Some(dt) = dt {
            for i in 0..N_JOINTS {
                let reach = model.v_max[i] * dt;
                if q_start[i] - reach > b.lo[i] {
                    b.lo[i] = q_start[i] - reach;
                    b.lo_is_speed[i] = true;
                }
                if q_start[i] + reach < b.hi[i] {
                    b.hi[i] = q_start[i] + reach;
                    b.hi_is_speed[i] = true;
                }
            }
        }
        b
    }

    /// Whether step `dq` from `q` presses a joint against a speed bound.
    fn speed_pressed(&self, q: &JointVector, dq: &JointVector) -> bool {
        (0..N_JOINTS).any(|i| {
            (dq[i] > 0.0 && q[i] >= self.hi[i] && self.hi_is_speed[i])
                || (dq[i] < 0.0 && q[i] <= self.lo[i] && self.lo_is_speed[i])
        })
    }

    /// Hold joints pressed against a bound, and the scale that keeps the
    /// rest of step `dq` from `q` inside the box; which limit bound is
    /// said in `out`.
    fn fit(&self, q: &JointVector, dq: &mut JointVector, out: &mut Outcome) -> f64 {
        let (lo, hi) = (&self.lo, &self.hi);
        let mut scale: f64 = 1.0;
        let mut binding: Option<(usize, bool)> = None;
        for i in 0..N_JOINTS {
            if dq[i] > 0.0 && q[i] >= hi[i] {
                dq[i] = 0.0;
                if self.hi_is_speed[i] { out.velocity_limited = true } else { out.position_limited = true }
            } else if dq[i] < 0.0 && q[i] <= lo[i] {
                dq[i] = 0.0;
                if self.lo_is_speed[i] { out.velocity_limited = true } else { out.position_limited = true }
            }
        }
        for i in 0..N_JOINTS {
            let room = if dq[i] > 0.0 { hi[i] - q[i] } else { lo[i] - q[i] };
            if dq[i] != 0.0 {
                let s = room / dq[i];
                if s < scale {
                    scale = s.max(0.0);
                    binding = Some((i, dq[i] > 0.0));
                }
            }
        }
        if let Some((i, up)) = binding {
            let speed = if up { self.hi_is_speed[i] } else { self.lo_is_speed[i] };
            if speed { out.velocity_limited = true } else { out.position_limited = true }
        }
        scale
    }
}

/// Configuration control from `q_start` toward `target`, within the
/// iteration budget of `params`. Never returns non-finite joints: a
/// non-finite target or start leaves `q_start` unchanged (not converged).
pub fn solve(
    model: &ArmModel,
    base: &Isometry3<f64>,
    q_start: &JointVector,
    target: &TaskTarget,
    params: &Params,
) -> Outcome {
    let v = params.reference;
    let mut out = Outcome {
        q: *q_start,
        residual: Residual { position: f64::INFINITY, orientation: f64::INFINITY, arm_angle: f64::INFINITY },
        iterations: 0,
        converged: false,
        position_limited: false,
        velocity_limited: false,
        damping: 0.0,
        singular: SingularFlags::default(),
        arm_angle_dropped: false,
        sigma_min: f64::INFINITY,
        task_speed_limited: false,
    };
    if !target.is_finite() || !q_start.iter().all(|x| x.is_finite()) || !v.iter().all(|x| x.is_finite()) {
        return out;
    }
    let bounds = Bounds::new(model, q_start, params.dt, params.limit_margin);
    let (lo, hi) = (bounds.lo, bounds.hi);
    let mut q = *q_start;
    for i in 0..N_JOINTS {
        q[i] = q[i].clamp(lo[i].min(hi[i]), hi[i].max(lo[i]));
    }
    let full = Goal {
        position: target.position,
        rotation: UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(target.rotation)),
        phi: target.phi,
    };
    let mut step = evaluate(model, base, &q, &full, &v);
    // The task-speed cap: this call's goal is the target, or the way to it
    // that the cap allows from where the iterate starts.
    let mut goal = full;
    if let (Some((lin, ang)), Some(dt)) = (params.task_speed, params.dt) {
        let dp = full.position - step.pose.t;
        if dp.norm() > lin * dt && lin * dt > 0.0 {
            goal.position = step.pose.t + dp * (lin * dt / dp.norm());
            out.task_speed_limited = true;
        }
        let dr: Vec3 = step.dx.fixed_rows::<3>(3).into();
        if dr.norm() > ang * dt && ang * dt > 0.0 {
            let now = step.pose.tool.rotation;
            goal.rotation = UnitQuaternion::from_scaled_axis(dr * (ang * dt / dr.norm())) * now;
            out.task_speed_limited = true;
        }
        if out.task_speed_limited {
            step = evaluate(model, base, &q, &goal, &v);
        }
    }
    let target = &goal;
    while out.iterations < params.max_iterations {
        if step.residual.max() < params.tolerance {
            break;
        }
        out.arm_angle_dropped |= !step.phi_defined;
        // Joints at a position limit that the step would push past it are
        // held, and the step is solved again without them (at most once
        // per joint); each iteration starts with every joint free, so that
        // one the task turns back from its limit moves again.
        let mut frozen = [false; N_JOINTS];
        let (mut dq, mut lambda2, sigma) = dls(&step, model, params, &frozen);
        for _ in 0..N_JOINTS {
            let mut more = false;
            for i in 0..N_JOINTS {
                let out_hi = dq[i] > 0.0 && q[i] >= bounds.limit_hi[i];
                let out_lo = dq[i] < 0.0 && q[i] <= bounds.limit_lo[i];
                if !frozen[i] && (out_hi || out_lo) {
                    frozen[i] = true;
                    more = true;
                }
            }
            if !more {
                break;
            }
            out.position_limited = true;
            (dq, lambda2, _) = dls(&step, model, params, &frozen);
        }
        out.damping = out.damping.max(lambda2);
        out.sigma_min = sigma;
        let big = dq.amax();
        if big > params.max_step_joint {
            dq *= params.max_step_joint / big;
        }
        if bounds.speed_pressed(&q, &dq) {
            out.velocity_limited = true;
            break;
        }
        let scale = bounds.fit(&q, &mut dq, &mut out);
        q += dq * scale;
        for i in 0..N_JOINTS {
            q[i] = q[i].clamp(lo[i], hi[i]);
        }
        out.iterations += 1;
        step = evaluate(model, base, &q, target, &v);
        if scale == 0.0 && dq.iter().all(|x| *x == 0.0) {
            break; // every joint is held: nothing more this call.
        }
    }
    if out.task_speed_limited {
        // What is left is measured against the target, not this call's goal.
        step = evaluate(model, base, &q, &full, &v);
    }
    out.q = q;
    out.residual = step.residual;
    out.converged = step.residual.max() < params.tolerance;
    out.singular = step.measures.flags(REPORT_THRESHOLD);
    out
}
