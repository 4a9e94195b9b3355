//! Drake's iiwa driver protocol: `drake.lcmt_iiwa_status` in (channel
//! `IIWA_STATUS`, one every 5 ms), `drake.lcmt_iiwa_command` out
//! (`IIWA_COMMAND`, position mode: `num_torques = 0`), as
//! `drake-iiwa-driver` speaks it for a KUKA LBR iiwa over FRI, and as
//! Drake's own `IiwaCommandReceiver` / `IiwaStatusSender` do in simulation.
//!
//! ## What the driver gives, and what is derived
//! - **Clock:** `utime`, the iiwa's clock moved onto the host's. The driver
//!   sends −1 until its clock sync has settled (its first 200 statuses):
//!   the status then has no clock.
//! - **Sequence:** derived, the status periods the `utime` says elapsed
//!   (5 ms each, at least one), or one per status without a clock; the
//!   same `utime` again is the same status (a duplicate: not answered).
//! - **State:** derived. IDLE in the driver's start guard (it aborts on a
//!   command within 250 ms of its first status; the bridge keeps quiet for
//!   [`START_QUIET`] after the first status of every stream); SERVOING when
//!   `joint_position_commanded` echoes one of our recent commands; READY
//!   (holding a setpoint of its own: its position when commanding began)
//!   otherwise.
//! - **Command applied:** derived: the command whose position the status
//!   echoes.
//!
//! ## A new stream
//! The driver restarted, or a new one came up, when the statuses resume
//! after [`SILENCE`], when `utime` falls back to −1, or when it runs
//! backwards for [`RESTART_RUN`] statuses in a row that go forward among
//! themselves (a single backward one is refused as reordered). The derived
//! numbering then jumps by [`RESTART_JUMP`], which the cycle reads as a
//! restart: it re-seeds from the measured pose, and keeps quiet for the
//! start guard again.
//!
//! ## Commands
//! `utime` echoes the status answered (0 while it has no clock: the
//! driver ignores only −1). Positions are clamped [`LIMIT_MARGIN`] inside
//! the arm's joint limits (the driver clamps there too, so what it echoes
//! is what was sent), and a step from the setpoint the driver holds is
//! scaled back, along the step, to the arm's speed limits over the periods
//! it may span. A HOLD is sent as nothing: in position mode the driver has
//! no command timeout and holds the last command it had.

use super::{ArmStatus, JointCommand, Provides, Source, StatusRefused, UnitProtocol, UnitState, joints};
use crate::lcm::LcmType;
use crate::lcm::types::{IiwaCommand, IiwaStatus};
use controller::model::ArmModel;
use controller::{JointVector, N_JOINTS};

/// The driver's status period (s; Drake's `kIiwaLcmStatusPeriod`).
pub const STATUS_PERIOD: f64 = 0.005;
/// Quiet after the first status of a stream (s): the driver aborts on a
/// command within its first 0.25 s.
pub const START_QUIET: f64 = 0.3;
/// Statuses resuming after this much silence (s) are a new stream.
pub const SILENCE: f64 = 0.1;
/// Backward-in-time statuses in a row (forward among themselves) that make
/// a restarted driver rather than reordered datagrams.
pub const RESTART_RUN: u32 = 20;
/// How far the derived numbering jumps at a new stream.
pub const RESTART_JUMP: i64 = 1 << 22;
/// Commands stay this far inside the joint limits (rad; the driver's 1°).
pub const LIMIT_MARGIN: f64 = std::f64::consts::PI / 180.0;
/// Our recent commands remembered, to know the one a status echoes.
const RING: usize = 32;

/// What the adapter refused or changed, by cause.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct IiwaCounts {
    /// Statuses back in time (reordered or a restart being confirmed).
    pub backwards: u64,
    /// New streams after the first (driver restarts).
    pub restarts: u64,
    /// Cycles kept quiet in the driver's start guard.
    pub start_quiet: u64,
    /// Commands moved inside the joint limits' margin.
    pub limit_clamped: u64,
    /// Commands scaled back to the speed limits.
    pub speed_scaled: u64,
}

/// The adapter.
#[derive(Debug, Clone)]
pub struct DrakeIiwa {
    status: IiwaStatus,
    command: IiwaCommand,
    q_min: JointVector,
    q_max: JointVector,
    v_max: JointVector,
    /// The last status's clock (µs) and arrival (s), when taken.
    last_utime: Option<i64>,
    last_t: Option<f64>,
    sequence: i64,
    /// The arrival of the current stream's first status.
    stream_start: f64,
    started: bool,
    backwards_run: u32,
    backwards_last: i64,
    /// What the last status echoed as commanded, and the sequence of ours it is.
    echoed: Option<JointVector>,
    echoed_seq: Option<i64>,
    sent: [(i64, JointVector); RING],
    pub counts: IiwaCounts,
}

impl DrakeIiwa {
    /// For an arm of `model` (its joint and speed limits are enforced on
    /// every command).
    pub fn new(model: &ArmModel) -> Self {
        let m = JointVector::repeat(LIMIT_MARGIN);
        DrakeIiwa {
            status: IiwaStatus::default(),
            command: IiwaCommand { joint_position: Vec::with_capacity(N_JOINTS), ..Default::default() },
            q_min: model.q_min + m,
            q_max: model.q_max - m,
            v_max: model.v_max,
            last_utime: None,
            last_t: None,
            sequence: 0,
            stream_start: 0.0,
            started: false,
            backwards_run: 0,
            backwards_last: 0,
            echoed: None,
            echoed_seq: None,
            sent: [(-1, JointVector::zeros()); RING],
            counts: IiwaCounts::default(),
        }
    }

    fn new_stream(&mut self, t: f64) {
        if self.started {
            self.counts.restarts += 1;
            self.sequence += RESTART_JUMP;
        }
        self.started = true;
        self.stream_start = t;
        self.backwards_run = 0;
        // None of our commands is held by a new driver.
        self.sent.iter_mut().for_each(|s| s.0 = -1);
    }
}

impl UnitProtocol for DrakeIiwa {
    fn name(&self) -> &'static str {
        "drake-iiwa"
    }

    fn provides(&self) -> Provides {
        Provides {
            clock: Source::Given,
            sequence: Source::Derived("status periods elapsed by utime, 5 ms each"),
            state: Source::Derived("the commanded position it echoes: ours or its own"),
            applied: Source::Derived("the command whose position it echoes"),
            velocity: Source::Given,
        }
    }

    fn read(&mut self, payload: &[u8], t: f64, out: &mut ArmStatus) -> Result<(), StatusRefused> {
        self.status.decode_into(payload).map_err(|_| StatusRefused::Decode)?;
        let s = &self.status;
        let position = joints(&s.joint_position_measured)?;
        let velocity = joints(&s.joint_velocity_estimated).ok();
        let commanded = joints(&s.joint_position_commanded).ok();
        let u = s.utime;
        let silent = self.last_t.is_some_and(|p| t - p > SILENCE);
        let mut fresh = !self.started || silent;
        let steps = match (self.last_utime, u >= 0) {
            // The clock is gone: the driver restarted (it sends −1 until synced).
            (Some(_), false) => {
                fresh = true;
                1
            }
            (None, _) => 1,
            (Some(l), true) if u < l => {
                self.backwards_run = if self.backwards_run > 0 && u > self.backwards_last {
                    self.backwards_run + 1
                } else {
                    1
                };
                self.backwards_last = u;
                if self.backwards_run < RESTART_RUN && !fresh {
                    self.counts.backwards += 1;
                    return Err(StatusRefused::Backwards);
                }
                fresh = true;
                1
            }
            // The same time again: the same status (a duplicate).
            (Some(l), true) if u == l => 0,
            (Some(l), true) => {
                self.backwards_run = 0;
                (((u - l) as f64 * 1e-6 / STATUS_PERIOD).round() as i64).clamp(1, 1 << 20)
            }
        };
        if fresh {
            self.new_stream(t);
        }
        self.sequence += if fresh { 1 } else { steps };
        self.last_utime = (u >= 0).then_some(u);
        self.last_t = Some(t);
        self.echoed = commanded;
        self.echoed_seq = commanded.and_then(|c| {
            let mut best: Option<i64> = None;
            for (n, q) in &self.sent {
                if *n >= 0 && (q - c).amax() <= 1e-12 && best.is_none_or(|b| *n > b) {
                    best = Some(*n);
                }
            }
            best
        });
        let state = if t - self.stream_start < START_QUIET {
            UnitState::Idle
        } else if self.echoed_seq.is_some() {
            UnitState::Servoing
        } else {
            UnitState::Ready
        };
        *out = ArmStatus {
            utime: self.last_utime,
            sequence: self.sequence,
            state,
            position,
            velocity,
            command_sequence: self.echoed_seq,
        };
        Ok(())
    }

    fn write(&mut self, status: &ArmStatus, cmd: &JointCommand, payload: &mut Vec<u8>) -> bool {
        if status.state == UnitState::Idle {
            self.counts.start_quiet += 1;
            return false;
        }
        if cmd.hold || !cmd.position.iter().all(|x| x.is_finite()) {
            return false;
        }
        let mut q = cmd.position;
        for i in 0..N_JOINTS {
            let c = q[i].clamp(self.q_min[i], self.q_max[i]);
            if c != q[i] {
                self.counts.limit_clamped += 1;
                q[i] = c;
            }
        }
        // Within the speed limits of the setpoint the driver holds: one
        // period for this command, one more, and one for each of ours still
        // on its way.
        let base = self.echoed.unwrap_or(status.position);
        let in_flight = self.echoed_seq.map_or(0, |n| (cmd.sequence - n - 1).clamp(0, 14));
        let periods = 2.0 + in_flight as f64;
        let mut scale = 1.0f64;
        for i in 0..N_JOINTS {
            let step = (q[i] - base[i]).abs();
            let allow = self.v_max[i] * STATUS_PERIOD * periods;
            if step > allow {
                scale = scale.min(allow / step);
            }
        }
        if scale < 1.0 {
            self.counts.speed_scaled += 1;
            q = base + (q - base) * scale;
        }
        self.sent[cmd.sequence.rem_euclid(RING as i64) as usize] = (cmd.sequence, q);
        self.command.utime = status.utime.unwrap_or(0);
        self.command.joint_position.clear();
        self.command.joint_position.extend(q.iter());
        self.command.joint_torque.clear();
        payload.clear();
        self.command.encode(payload);
        true
    }
}
