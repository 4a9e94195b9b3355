//! What Drake's arm drivers share, whatever the arm: a status stream with
//! the driver's clock in `utime` and no numbering of its own, an echo of
//! the position the driver holds, and a driver that applies the newest
//! command it has each period. [`DrakeStream`] derives the numbering, the
//! stream's restarts, the command applied and the reordering seen; the
//! iiwa's adapter (`drake_iiwa`, 5 ms) and the Panda's (`drake_panda`,
//! 1 ms) read their messages into it.
//!
//! ## A new stream
//! The driver restarted, or a new one came up, when the statuses resume
//! after [`SILENCE`], when `utime` falls back to −1, or when it runs
//! backwards for [`RESTART_RUN`] statuses in a row that go forward among
//! themselves (a single backward one is refused as reordered). The derived
//! numbering then jumps by [`RESTART_JUMP`], which the cycle reads as a
//! restart.
//!
//! ## The echo
//! The held position a status echoes is believed only while it is one of
//! our recent commands (within the adapter's match tolerance) and lies
//! within `v_max · echo lag` of the measured joints; otherwise no command
//! is said to be applied (the arm is commanded from its measured pose)
//! and, unless the echo is the driver's own hold where the arm stands, it
//! is counted (`echo_untrusted`). No step is ever based on it.
//!
//! ## Reordering
//! A status older than one taken (by its periods) and an echo of an older
//! command of ours after a newer one (`late_echoes`) are reordering seen;
//! the deepest seen goes with every status as `late_commands` for
//! [`LATE_MEMORY`], and a new stream starts at [`LATE_AT_START`]
//! (docs/safety.md § One period of motion per driver period).

use super::{AdapterCounts, ArmStatus, JointCommand, StatusRefused, UnitState};
use controller::{JointVector, N_JOINTS};

/// Statuses resuming after this much silence (s) are a new stream.
pub const SILENCE: f64 = 0.1;
/// Backward-in-time statuses in a row (forward among themselves) that make
/// a restarted driver rather than reordered datagrams.
pub const RESTART_RUN: u32 = 20;
/// A status whose `utime` runs ahead of its arrival by more than this
/// (µs) is a clock fault.
pub const CLOCK_LEAP_US: i64 = 1_000_000;
/// How far the derived numbering jumps at a new stream.
pub const RESTART_JUMP: i64 = 1 << 22;
/// Our recent commands remembered, to know the one a status echoes.
pub const RING: usize = 32;
/// How long (s) a sighting of reordering keeps the bridge's commands
/// within one period of motion of the older commands the link may still
/// deliver ([`ArmStatus::late_commands`]).
pub const LATE_MEMORY: f64 = 2.0;
/// The reordering a new stream is assumed to have (commands) until it has
/// run [`LATE_MEMORY`] without showing any: the first sighting comes only
/// after an old command was applied late, so a link is not trusted to
/// keep order before it has shown that it does.
pub const LATE_AT_START: i64 = 2;

/// One driver's status stream, as far as the bridge knows it.
#[derive(Debug, Clone)]
pub struct DrakeStream {
    /// The driver's status period (µs).
    period_us: i64,
    v_max: JointVector,
    /// An echo farther than `v_max · echo_lag` from the measured joints is
    /// not believed (s).
    echo_lag: f64,
    /// The last status's clock (µs) and arrival (s), when taken.
    last_utime: Option<i64>,
    last_t: Option<f64>,
    /// The derived numbering.
    pub sequence: i64,
    /// The arrival of the current stream's first status.
    pub stream_start: f64,
    started: bool,
    backwards_run: u32,
    backwards_last: i64,
    /// Statuses in a row whose clock leapt ahead of their arrival, and the
    /// last of them.
    ahead_run: u32,
    ahead_last: i64,
    /// The sequence of ours the last status echoed, when believed.
    pub echoed_seq: Option<i64>,
    /// The newest of ours any status of this stream echoed (−1: none).
    echo_high: i64,
    /// The reordering seen lately, and when it was last seen (arrival, s).
    late_depth: i64,
    late_seen: f64,
    sent: [(i64, JointVector); RING],
    /// What the adapter refused or changed, by cause.
    pub counts: AdapterCounts,
}

impl DrakeStream {
    /// A stream of statuses every `period_us` µs, for an arm with speed
    /// limits `v_max`; the bridge's lag bound plus two periods is how far
    /// a believed echo may lie from the measured joints.
    pub fn new(period_us: i64, v_max: JointVector) -> Self {
        DrakeStream {
            period_us,
            v_max,
            echo_lag: super::MAX_LAG + 2.0 * period_us as f64 * 1e-6,
            last_utime: None,
            last_t: None,
            sequence: 0,
            stream_start: 0.0,
            started: false,
            backwards_run: 0,
            backwards_last: 0,
            ahead_run: 0,
            ahead_last: 0,
            echoed_seq: None,
            echo_high: -1,
            late_depth: 0,
            late_seen: f64::NEG_INFINITY,
            sent: [(-1, JointVector::zeros()); RING],
            counts: AdapterCounts::default(),
        }
    }

    /// How far (s) a believed echo may lie from the measured joints, at
    /// the speed limits.
    pub fn echo_lag(&self) -> f64 {
        self.echo_lag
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
        self.echo_high = -1;
        self.late_depth = LATE_AT_START;
        self.late_seen = t;
    }

    /// Reordering seen at arrival `t`: `depth` commands (or status
    /// periods) arrived behind a newer one.
    fn saw_late(&mut self, depth: i64, t: f64) {
        self.late_depth = self.late_depth.max(depth.clamp(1, RING as i64));
        self.late_seen = t;
    }

    /// The status clocked `u` (µs; −1: none) arrived at `t`: the numbering
    /// moves on by the periods it says elapsed; a status back in time or
    /// with its clock leapt ahead is refused (a run of them is a restart).
    pub fn clock(&mut self, u: i64, t: f64) -> Result<(), StatusRefused> {
        let per = self.period_us;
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
                    // A link that reorders statuses reorders commands
                    // too, as likely as not: by about as many periods.
                    let behind = l.saturating_sub(u).saturating_add(per - 1) / per;
                    self.saw_late(behind, t);
                    return Err(StatusRefused::Backwards);
                }
                fresh = true;
                1
            }
            // The same time again: the same status (a duplicate).
            (Some(l), true) if u == l => 0,
            (Some(l), true)
                if self.last_t.is_some_and(|p| {
                    // Arrival time elapsed (µs; the float is bounded by SILENCE here).
                    #[allow(clippy::cast_possible_truncation)]
                    let arrived = ((t - p) * 1e6) as i64;
                    u.saturating_sub(l) > arrived.saturating_add(CLOCK_LEAP_US)
                }) && !fresh =>
            {
                // Ahead of its arrival by more than a second: refused, the
                // last good clock kept, until a run of them (forward among
                // themselves) shows the unit's clock really moved.
                self.ahead_run =
                    if self.ahead_run > 0 && u > self.ahead_last { self.ahead_run + 1 } else { 1 };
                self.ahead_last = u;
                if self.ahead_run == 1 {
                    self.counts.clock_leaps += 1;
                }
                if self.ahead_run < RESTART_RUN {
                    return Err(StatusRefused::ClockLeap(u.saturating_sub(l) / 1000));
                }
                fresh = true;
                1
            }
            (Some(l), true) => {
                self.backwards_run = 0;
                self.ahead_run = 0;
                // Periods elapsed, rounded to the nearest (integer µs: no cast can truncate).
                (u.saturating_sub(l).saturating_add(per / 2) / per).clamp(1, 1 << 20)
            }
        };
        if fresh {
            self.new_stream(t);
        }
        self.sequence += if fresh { 1 } else { steps };
        self.last_utime = (u >= 0).then_some(u);
        self.last_t = Some(t);
        Ok(())
    }

    /// The held position `commanded` a status arriving at `t` echoes, with
    /// the arm measured at `position`: believed as the newest of our recent
    /// commands within `tolerance` (rad, every joint) of it, if it lies
    /// within `v_max · echo lag` of the measured joints (see the module's
    /// docs). Returns whether it is near the measured joints.
    pub fn echo(
        &mut self,
        commanded: Option<JointVector>,
        position: &JointVector,
        t: f64,
        tolerance: f64,
    ) -> bool {
        let ours = commanded.and_then(|c| {
            let mut best: Option<i64> = None;
            for (n, q) in &self.sent {
                if *n >= 0 && (q - c).amax() <= tolerance && best.is_none_or(|b| *n > b) {
                    best = Some(*n);
                }
            }
            best
        });
        let near = commanded.is_some_and(|c| {
            (0..N_JOINTS).all(|i| (c[i] - position[i]).abs() <= self.v_max[i] * self.echo_lag)
        });
        self.echoed_seq = ours.filter(|_| near);
        // An older command of ours applied after a newer one: the link
        // delivered it late.
        if let Some(e) = self.echoed_seq {
            if e < self.echo_high {
                self.counts.late_echoes += 1;
                self.saw_late(self.echo_high - e, t);
            }
            self.echo_high = self.echo_high.max(e);
        }
        if t - self.late_seen > LATE_MEMORY {
            self.late_depth = 0;
        }
        // Not believed, and not the driver's own hold where the arm stands.
        if !near {
            self.counts.echo_untrusted += 1;
        }
        near
    }

    /// The status in the cycle's terms, in `state`.
    pub fn status(
        &self,
        state: UnitState,
        position: JointVector,
        velocity: Option<JointVector>,
    ) -> ArmStatus {
        ArmStatus {
            utime: self.last_utime,
            sequence: self.sequence,
            state,
            position,
            velocity,
            command_sequence: self.echoed_seq,
            late_commands: self.late_depth,
        }
    }

    /// Whether a status of this stream has echoed one of our commands:
    /// the driver then holds ours (a new stream forgets it).
    pub fn has_echoed_ours(&self) -> bool {
        self.echo_high >= 0
    }

    /// A command as the driver takes it: `false` for a HOLD (said by
    /// silence: the driver holds its last command) or a non-finite one;
    /// otherwise every joint clamped into `[q_min, q_max]`, the driver's
    /// own margin inside the joint limits (the cycle keeps its commands
    /// there already; this is for a start outside it), counted when it
    /// changed anything. No step is scaled here: the cycle's own step is
    /// what the guard checked.
    ///
    /// READY once a status of this stream echoed ours (the echo lost or
    /// not believed, while the driver still holds a command of ours) is
    /// silence too, counted (`ready_silent`): a command from the measured
    /// pose would step the driver's setpoint back by the servo's lag, and
    /// without a fresh command the driver holds the one it has. READY
    /// before any echo of ours (the driver's own hold at the start) is
    /// commanded from the measured pose, as the cycle does.
    pub fn position_to_send(
        &mut self,
        status: &ArmStatus,
        cmd: &mut JointCommand,
        q_min: &JointVector,
        q_max: &JointVector,
    ) -> bool {
        if cmd.hold || !cmd.position.iter().all(|x| x.is_finite()) {
            return false;
        }
        if status.state == UnitState::Ready && self.has_echoed_ours() {
            self.counts.ready_silent += 1;
            return false;
        }
        let before = cmd.position;
        for i in 0..N_JOINTS {
            cmd.position[i] = cmd.position[i].clamp(q_min[i], q_max[i]);
        }
        if cmd.position != before {
            self.counts.limit_clamped += 1;
        }
        true
    }

    /// A Drake driver's command as sent: it names the status it answers
    /// by `utime` alone (the driver's commands carry no numbering).
    pub fn sent_command(utime: i64, joint_position: &[f64]) -> super::SentCommand {
        super::SentCommand { status_sequence: None, utime, position: super::joints(joint_position).ok() }
    }

    /// The clock the statuses are numbered by changed (a Panda status
    /// with libfranka's time after one without): the next status is one
    /// step on, whatever its clock says next to the last one's.
    pub fn forget_clock(&mut self) {
        self.last_utime = None;
    }

    /// Our command number `seq`, sent as `q`.
    pub fn remember(&mut self, seq: i64, q: JointVector) {
        self.sent[usize::try_from(seq.rem_euclid(RING as i64)).unwrap_or(0)] = (seq, q);
    }
}
