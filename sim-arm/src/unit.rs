//! The simulated arm control unit, pure: no sockets, no clock (Δt is
//! passed in), so it replays deterministically in tests.
//!
//! ## Dynamics
//! Each joint is a second-order servo tracking its setpoint:
//! `q̈ = ω²·(q_sp − q) − 2ζω·q̇` (ζ = 1, ω = 30 rad/s by default),
//! integrated semi-implicitly per period, with the joint's speed limit and
//! position limits enforced (a joint at a limit stops there).
//!
//! ## States (driven by the commands the user sends)
//! | state | the arm | leaves on |
//! |---|---|---|
//! | IDLE | brakes on, holds | a HOLD command → READY |
//! | READY | holds its position | a valid POSITION command → SERVOING |
//! | SERVOING | tracks the setpoints | the watchdog → READY; a bad command → FAULT |
//! | FAULT | holds, latched | a HOLD command → READY (acknowledge) |
//!
//! ## Refusals
//! A POSITION command is refused, and in SERVOING latches a fault, when it
//! has the wrong joint count, a non-finite value, a setpoint outside the
//! joint limits, or a setpoint that jumps further than the speed limit
//! allows in `jump_periods` periods from the last setpoint it accepted
//! (`jump_periods` plus the periods the stream has moved on since: the
//! periods since that command was accepted, or the commands its `sequence`
//! says were sent in between, whichever is more, up to the watchdog's), or,
//! while READY (holding after its watchdog, a HOLD or a start), from its
//! measured position, whichever is nearer: a command stream that resumes
//! where it left off, one that restarts from where the arm stands, and one
//! whose commands were lost or overtaken on the way are all continuous. A refused
//! command never moves the arm. The watchdog: no valid command for
//! `watchdog_periods` periods while SERVOING → hold and report it.

use controller::model::ArmModel;
use controller::{JointVector, N_JOINTS};
use standoff_lcm::types::{ServoCommand, ServoStatus};

/// Tuning of the simulated unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitParams {
    /// ω (rad/s) and ζ of each joint's servo.
    pub omega: f64,
    /// The servo's damping ratio ζ.
    pub zeta: f64,
    /// Periods without a valid command before the watchdog holds.
    pub watchdog_periods: u32,
    /// A setpoint may lead the position by at most v_max·dt·jump_periods.
    pub jump_periods: f64,
    /// Start in IDLE (brakes on) instead of READY.
    pub start_idle: bool,
    /// Hold READY after `watchdog_periods` without a command. Off, the unit
    /// holds the last command for ever (the iiwa driver in position mode).
    pub watchdog: bool,
    /// A first-order low-pass (cutoff, Hz) between the setpoint and what
    /// the servo tracks, as Drake's Franka driver filters the commanded
    /// position (`--low_pass_freq`, 30 Hz) before libfranka; `None`: the
    /// servo tracks the setpoint itself.
    pub setpoint_lowpass_hz: Option<f64>,
}

impl Default for UnitParams {
    fn default() -> Self {
        UnitParams {
            omega: 30.0,
            zeta: 1.0,
            watchdog_periods: 40,
            jump_periods: 4.0,
            start_idle: false,
            watchdog: true,
            setpoint_lowpass_hz: None,
        }
    }
}

/// The unit's state (the values of `servo_status_t.state`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnitState {
    /// Brakes on; a HOLD makes it READY.
    Idle,
    /// Holding where it stands, taking commands.
    Ready,
    /// Tracking commands.
    Servoing,
    /// A command was refused: holding until a HOLD acknowledges it.
    Fault,
}

impl UnitState {
    /// The state as `servo_status_t.state` carries it.
    pub fn code(self) -> i8 {
        match self {
            UnitState::Idle => ServoStatus::STATE_IDLE,
            UnitState::Ready => ServoStatus::STATE_READY,
            UnitState::Servoing => ServoStatus::STATE_SERVOING,
            UnitState::Fault => ServoStatus::STATE_FAULT,
        }
    }
}

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// Not seven joints.
    #[error("expected {N_JOINTS} joints, got {0}")]
    JointCount(usize),
    /// A NaN or infinite setpoint (the joint, from 1).
    #[error("joint {0}: setpoint is not finite")]
    NotFinite(usize),
    /// A setpoint outside the joint's limits.
    #[error("joint {joint}: setpoint {value:.4} rad is outside the limits")]
    Limit {
        /// The joint, from 1.
        joint: usize,
        /// The setpoint (rad).
        value: f64,
    },
    /// A setpoint further from the last accepted one than the speed limit allows.
    #[error("joint {joint}: setpoint jumps {jump:.4} rad, more than {allowed:.4} rad allows")]
    Jump {
        /// The joint, from 1.
        joint: usize,
        /// How far it jumps (rad).
        jump: f64,
        /// How far it may (rad).
        allowed: f64,
    },
    /// IDLE or FAULT: only a HOLD is taken.
    #[error("unit is {0:?}: position commands are not accepted")]
    NotAccepting(UnitState),
    /// A command not newer than the last one taken (dropped, not refused).
    #[error(
        "command {sequence} is not newer than {last}, the last one taken (a duplicate or reordered datagram): dropped"
    )]
    Stale {
        /// Its sequence number.
        sequence: i64,
        /// The last one taken.
        last: i64,
    },
}

/// Counters a user can read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UnitCounts {
    /// Commands taken.
    pub accepted: u64,
    /// Commands refused.
    pub refused: u64,
    /// Times the watchdog held the arm.
    pub watchdog_trips: u64,
    /// Commands not newer than the last one taken (dropped, not refused).
    pub stale: u64,
}

/// The simulated unit.
#[derive(Debug, Clone)]
pub struct ArmUnit {
    model: ArmModel,
    params: UnitParams,
    /// Its state.
    pub state: UnitState,
    /// The measured joints (rad).
    pub q: JointVector,
    /// The joint velocities (rad/s).
    pub qd: JointVector,
    setpoint: JointVector,
    /// What the servo tracks: the setpoint, low-passed when
    /// `setpoint_lowpass_hz` says.
    desired: JointVector,
    /// The last setpoint accepted from a command (the jump check's base).
    accepted: JointVector,
    /// Faults reported in the status (bits of `FAULT_*`).
    pub faults: i32,
    /// The sequence of the last command applied (what the status echoes).
    pub last_command: i64,
    since_command: u32,
    /// What the status says in words.
    pub message: String,
    /// Its counters.
    pub counts: UnitCounts,
    /// The sequence of the last command taken from the current peer.
    peer_last: Option<i64>,
}

impl ArmUnit {
    /// A unit at `q0`, READY (or IDLE if `params.start_idle`).
    pub fn new(model: ArmModel, q0: JointVector, params: UnitParams) -> Self {
        ArmUnit {
            model,
            params,
            state: if params.start_idle { UnitState::Idle } else { UnitState::Ready },
            q: q0,
            qd: JointVector::zeros(),
            setpoint: q0,
            desired: q0,
            accepted: q0,
            faults: 0,
            last_command: -1,
            since_command: 0,
            message: "ready".into(),
            counts: UnitCounts::default(),
            peer_last: None,
        }
    }

    /// The arm it drives.
    pub fn model(&self) -> &ArmModel {
        &self.model
    }

    /// The setpoint the unit tracks (its measured start until a command).
    pub fn setpoint(&self) -> &JointVector {
        &self.setpoint
    }

    /// What the servo tracks: the setpoint through the low-pass, if any
    /// (libfranka's q_d behind Drake's Franka driver).
    pub fn desired(&self) -> &JointVector {
        &self.desired
    }

    /// The commands the bridge sent between the last one accepted and `c`
    /// (by `sequence`, from the same peer; 0 for a new one), up to the
    /// watchdog's periods. Under reordering a command can overtake the ones
    /// before it, which then arrive stale and are dropped: the stream has
    /// moved on by them, though no period has passed.
    fn skipped(&self, c: &ServoCommand) -> u32 {
        if self.peer_last.is_none() || self.last_command < 0 {
            return 0;
        }
        let gap = c.sequence.saturating_sub(self.last_command).saturating_sub(1);
        u32::try_from(gap.clamp(0, i64::from(self.params.watchdog_periods))).unwrap_or(0)
    }

    fn validate(&self, c: &ServoCommand, dt: f64, skipped: u32) -> Result<JointVector, Refusal> {
        if c.position.len() != N_JOINTS {
            return Err(Refusal::JointCount(c.position.len()));
        }
        let mut sp = JointVector::zeros();
        for i in 0..N_JOINTS {
            let v = c.position[i];
            if !v.is_finite() {
                return Err(Refusal::NotFinite(i + 1));
            }
            if v < self.model.q_min[i] || v > self.model.q_max[i] {
                return Err(Refusal::Limit { joint: i + 1, value: v });
            }
            // A few periods, plus the periods the stream moved on since the
            // last accepted command: the periods since (a lost one leaves
            // the next further to go) or the commands skipped by number
            // (overtaken ones dropped as stale), whichever is more.
            let moved = self.since_command.min(self.params.watchdog_periods).max(skipped);
            let periods = self.params.jump_periods + f64::from(moved);
            let allowed = self.model.v_max[i] * dt * periods;
            // Against the last accepted setpoint (a servo's position lags a
            // moving setpoint); holding, also against where the arm stands.
            let mut jump = (v - self.accepted[i]).abs();
            if self.state != UnitState::Servoing {
                jump = jump.min((v - self.q[i]).abs());
            }
            if jump > allowed {
                return Err(Refusal::Jump { joint: i + 1, jump, allowed });
            }
            sp[i] = v;
        }
        Ok(sp)
    }

    /// A new commanding peer (a bridge that restarted): its numbering
    /// starts over, so the stale-command check starts over too.
    pub fn new_peer(&mut self) {
        self.peer_last = None;
    }

    /// Take one command (every command received is taken, in order; one
    /// not newer than the last taken from this peer is dropped unapplied).
    pub fn command(&mut self, c: &ServoCommand, dt: f64) -> Result<(), Refusal> {
        // Only while servoing: a unit that holds (after its watchdog, a
        // HOLD, a start) takes a new numbering, as from a bridge restarted
        // behind a relay that keeps its source port.
        if let Some(last) = self.peer_last
            && c.sequence <= last
            && self.state == UnitState::Servoing
        {
            self.counts.stale += 1;
            return Err(Refusal::Stale { sequence: c.sequence, last });
        }
        let skipped = self.skipped(c);
        self.peer_last = Some(c.sequence);
        if c.mode == ServoCommand::MODE_HOLD {
            self.setpoint = self.q;
            self.accepted = self.q;
            self.last_command = c.sequence;
            self.since_command = 0;
            match self.state {
                UnitState::Idle | UnitState::Fault => {
                    self.state = UnitState::Ready;
                    self.faults = 0;
                    self.message = "ready (hold acknowledged)".into();
                }
                UnitState::Servoing => {
                    self.state = UnitState::Ready;
                    self.message = "ready (hold)".into();
                }
                UnitState::Ready => {}
            }
            return Ok(());
        }
        if matches!(self.state, UnitState::Idle | UnitState::Fault) {
            self.counts.refused += 1;
            return Err(Refusal::NotAccepting(self.state));
        }
        match self.validate(c, dt, skipped) {
            Ok(sp) => {
                self.setpoint = sp;
                self.accepted = sp;
                self.state = UnitState::Servoing;
                // An accepted command clears what earlier refusals and the
                // watchdog reported, in every state that accepts one.
                self.faults = 0;
                self.last_command = c.sequence;
                self.since_command = 0;
                self.counts.accepted += 1;
                self.message.clear();
                self.message.push_str("servoing");
                Ok(())
            }
            Err(r) => {
                self.counts.refused += 1;
                self.faults |= match r {
                    Refusal::Jump { .. } => ServoStatus::FAULT_JUMP,
                    Refusal::Limit { .. } => ServoStatus::FAULT_LIMIT,
                    _ => ServoStatus::FAULT_BAD_COMMAND,
                };
                if self.state == UnitState::Servoing {
                    self.state = UnitState::Fault;
                    self.setpoint = self.q;
                }
                self.message = format!("refused: {r}");
                Err(r)
            }
        }
    }

    /// Advance the joints by `dt`; run the watchdog.
    pub fn step(&mut self, dt: f64) {
        if self.state == UnitState::Servoing {
            self.since_command = self.since_command.saturating_add(1);
            if self.params.watchdog && self.since_command > self.params.watchdog_periods {
                self.state = UnitState::Ready;
                self.setpoint = self.q;
                self.faults |= ServoStatus::FAULT_WATCHDOG;
                self.counts.watchdog_trips += 1;
                self.message = format!(
                    "watchdog: no valid command for {} periods, holding",
                    self.params.watchdog_periods
                );
            }
        }
        // The driver's filter: x ← x + α·(setpoint − x), α = dt/(dt + 1/(2π f_c)).
        self.desired = match self.params.setpoint_lowpass_hz {
            Some(fc) if fc > 0.0 && dt > 0.0 => {
                let alpha = dt / (dt + 1.0 / (std::f64::consts::TAU * fc));
                self.desired + (self.setpoint - self.desired) * alpha
            }
            _ => self.setpoint,
        };
        let target = self.desired;
        let (w, z) = (self.params.omega, self.params.zeta);
        for i in 0..N_JOINTS {
            if self.state == UnitState::Idle {
                self.qd[i] = 0.0;
                continue;
            }
            let acc = w * w * (target[i] - self.q[i]) - 2.0 * z * w * self.qd[i];
            let vmax = self.model.v_max[i];
            self.qd[i] = (self.qd[i] + acc * dt).clamp(-vmax, vmax);
            let q = self.q[i] + self.qd[i] * dt;
            let (lo, hi) = (self.model.q_min[i], self.model.q_max[i]);
            if q < lo || q > hi {
                self.q[i] = q.clamp(lo, hi);
                self.qd[i] = 0.0;
            } else {
                self.q[i] = q;
            }
        }
    }

    /// Fill a status message (buffers reused).
    pub fn status(&self, utime: i64, sequence: i64, out: &mut ServoStatus) {
        out.utime = utime;
        out.sequence = sequence;
        out.command_sequence = self.last_command;
        out.state = self.state.code();
        out.faults = self.faults;
        out.position.clear();
        out.position.extend(self.q.iter());
        out.velocity.clear();
        out.velocity.extend(self.qd.iter());
        out.message.clear();
        out.message.push_str(&self.message);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.0025;

    fn unit() -> ArmUnit {
        let m = ArmModel::load("iiwa14").unwrap_or_else(|e| panic!("{e}"));
        let q0 = m.home_q;
        ArmUnit::new(m, q0, UnitParams::default())
    }

    fn pos(q: &JointVector, seq: i64) -> ServoCommand {
        ServoCommand {
            sequence: seq,
            mode: ServoCommand::MODE_POSITION,
            position: q.iter().copied().collect(),
            ..Default::default()
        }
    }

    #[test]
    fn it_tracks_a_moving_setpoint_within_speed_limits() {
        let mut u = unit();
        let q0 = u.q;
        let mut sp = q0;
        for k in 0..800 {
            if k < 400 {
                sp[1] += 0.001; // 0.4 rad/s
            }
            u.command(&pos(&sp, k), DT).unwrap_or_else(|e| panic!("{e}"));
            u.step(DT);
            assert!(u.qd.iter().zip(u.model().v_max.iter()).all(|(v, m)| v.abs() <= *m + 1e-12));
        }
        assert_eq!(u.state, UnitState::Servoing);
        assert!((u.q[1] - sp[1]).abs() < 1e-3, "{} vs {}", u.q[1], sp[1]);
    }

    #[test]
    fn a_refusal_while_ready_is_reported_until_the_next_accepted_command() {
        let mut u = unit();
        let q0 = u.q;
        let mut far = q0;
        far[0] += 0.5;
        // READY: refused, reported, but not latched (nothing was servoing).
        assert!(u.command(&pos(&far, 1), DT).is_err());
        assert_eq!(u.state, UnitState::Ready);
        assert!(u.faults & ServoStatus::FAULT_JUMP != 0);
        u.command(&pos(&q0, 2), DT).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            (u.state, u.faults),
            (UnitState::Servoing, 0),
            "the fault bit outlived an accepted command"
        );
    }

    #[test]
    fn a_jump_is_refused_with_a_fault_and_the_arm_holds() {
        let mut u = unit();
        let q0 = u.q;
        u.command(&pos(&q0, 1), DT).unwrap_or_else(|e| panic!("{e}"));
        let mut far = q0;
        far[0] += 0.5;
        assert!(matches!(u.command(&pos(&far, 2), DT), Err(Refusal::Jump { joint: 1, .. })));
        assert_eq!(u.state, UnitState::Fault);
        assert!(u.faults & ServoStatus::FAULT_JUMP != 0);
        for _ in 0..100 {
            u.step(DT);
        }
        assert!((u.q - q0).norm() < 1e-9, "the arm moved after a refused command");
        // Position commands are refused until a HOLD acknowledges the fault.
        assert!(u.command(&pos(&q0, 3), DT).is_err());
        u.command(&ServoCommand { mode: ServoCommand::MODE_HOLD, sequence: 4, ..Default::default() }, DT)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(u.state, UnitState::Ready);
        assert!(u.command(&pos(&q0, 5), DT).is_ok());
    }

    #[test]
    fn a_command_that_overtook_the_ones_before_it_is_not_a_jump_and_one_that_jumps_still_is() {
        // Joint 1 at 0.9 of its speed limit, a command a period. Command 11
        // arrives one period after command 5, overtaking 6–10 (which come
        // later and are dropped as stale): 5.4 periods of motion in one.
        let v = 0.9 * unit().model.v_max[0] * DT;
        for (numbered, accepted) in [(11, true), (6, false)] {
            let mut u = unit();
            let mut sp = u.q;
            for k in 1..=5 {
                sp[0] += v;
                u.command(&pos(&sp, k), DT).unwrap_or_else(|e| panic!("{e}"));
                u.step(DT);
            }
            let mut ahead = sp;
            ahead[0] += 6.0 * v;
            let r = u.command(&pos(&ahead, numbered), DT);
            assert_eq!(r.is_ok(), accepted, "numbered {numbered}: {r:?}");
            if accepted {
                for k in 6..=10 {
                    assert!(matches!(u.command(&pos(&sp, k), DT), Err(Refusal::Stale { .. })));
                }
                assert_eq!(u.state, UnitState::Servoing);
                assert_eq!(u.counts.refused, 0);
            } else {
                // The same motion numbered as the next command is a jump.
                assert!(matches!(r, Err(Refusal::Jump { joint: 1, .. })), "{r:?}");
            }
        }
        // The skipped commands' credit is capped at the watchdog's periods:
        // a number far ahead does not excuse a far jump.
        let mut u = unit();
        let q0 = u.q;
        u.command(&pos(&q0, 1), DT).unwrap_or_else(|e| panic!("{e}"));
        let mut far = q0;
        far[0] += 50.0 * u.model.v_max[0] * DT;
        assert!(matches!(u.command(&pos(&far, 1_000_000), DT), Err(Refusal::Jump { joint: 1, .. })));
    }

    #[test]
    fn after_a_watchdog_hold_a_stream_may_resume_where_it_was_or_restart_where_the_arm_is() {
        // Ramp joint 1 at half its speed limit, then go silent until the watchdog holds.
        let ramp = |u: &mut ArmUnit, from: f64, n: usize, seq0: i64| {
            let mut sp = u.q;
            for k in 0..n {
                sp[0] = from + 0.5 * u.model.v_max[0] * DT * k as f64;
                u.command(&pos(&sp, seq0 + k as i64), DT).unwrap_or_else(|e| panic!("{e}"));
                u.step(DT);
            }
            sp[0]
        };
        for resume_at_last_setpoint in [true, false] {
            let mut u = unit();
            let start = u.q[0];
            let last = ramp(&mut u, start, 200, 1);
            for _ in 0..60 {
                u.step(DT);
            }
            assert_eq!(u.state, UnitState::Ready, "the watchdog holds");
            let from = if resume_at_last_setpoint { last } else { u.q[0] };
            ramp(&mut u, from, 20, 300);
            assert_eq!(u.state, UnitState::Servoing, "resume at last setpoint: {resume_at_last_setpoint}");
        }
        // Anything else that leaps is still refused.
        let mut u = unit();
        let q0 = u.q[0];
        ramp(&mut u, q0, 200, 1);
        for _ in 0..60 {
            u.step(DT);
        }
        let mut far = u.q;
        far[0] += 0.3;
        assert!(matches!(u.command(&pos(&far, 400), DT), Err(Refusal::Jump { .. })));
    }

    #[test]
    fn bad_commands_never_move_the_arm() {
        let mut u = unit();
        let q0 = u.q;
        let mut nan = q0;
        nan[3] = f64::NAN;
        let mut out_of_range = q0;
        out_of_range[1] = 3.0;
        let six = ServoCommand { mode: 1, sequence: 3, position: vec![0.0; 6], ..Default::default() };
        assert!(matches!(u.command(&pos(&nan, 1), DT), Err(Refusal::NotFinite(4))));
        assert!(matches!(u.command(&pos(&out_of_range, 2), DT), Err(Refusal::Limit { joint: 2, .. })));
        assert!(matches!(u.command(&six, DT), Err(Refusal::JointCount(6))));
        for _ in 0..50 {
            u.step(DT);
        }
        assert!((u.q - q0).norm() < 1e-12);
        assert_eq!(u.counts.refused, 3);
    }

    #[test]
    fn the_watchdog_holds_when_commands_stop() {
        let mut u = unit();
        let q0 = u.q;
        let mut sp = q0;
        for k in 0..100 {
            sp[0] += 0.002;
            u.command(&pos(&sp, k), DT).unwrap_or_else(|e| panic!("{e}"));
            u.step(DT);
        }
        for _ in 0..=UnitParams::default().watchdog_periods {
            u.step(DT);
        }
        assert_eq!(u.state, UnitState::Ready);
        assert!(u.faults & ServoStatus::FAULT_WATCHDOG != 0);
        let held = u.q;
        for _ in 0..400 {
            u.step(DT);
        }
        // Holding: it settles where it was (the servo decelerates, no drift).
        assert!((u.q - held).norm() < 0.01 && u.qd.norm() < 1e-6);
    }

    #[test]
    fn idle_needs_a_hold_to_become_ready() {
        let m = ArmModel::load("iiwa14").unwrap_or_else(|e| panic!("{e}"));
        let q0 = m.home_q;
        let mut u = ArmUnit::new(m, q0, UnitParams { start_idle: true, ..UnitParams::default() });
        assert!(matches!(u.command(&pos(&q0, 1), DT), Err(Refusal::NotAccepting(UnitState::Idle))));
        u.command(&ServoCommand { mode: ServoCommand::MODE_HOLD, sequence: 2, ..Default::default() }, DT)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(u.state, UnitState::Ready);
    }

    #[test]
    fn a_command_not_newer_than_the_last_is_dropped_unapplied_until_a_new_peer() {
        let mut u = unit();
        let q0 = u.q;
        let mut sp = q0;
        sp[0] += 0.001;
        u.command(&pos(&sp, 5), DT).unwrap_or_else(|e| panic!("{e}"));
        // A duplicate and a late older one: dropped, no fault, setpoint kept.
        assert!(matches!(u.command(&pos(&q0, 5), DT), Err(Refusal::Stale { sequence: 5, last: 5 })));
        assert!(matches!(u.command(&pos(&q0, 4), DT), Err(Refusal::Stale { .. })));
        assert_eq!((u.counts.stale, u.counts.refused, u.faults), (2, 0, 0));
        assert_eq!(u.state, UnitState::Servoing);
        // A restarted bridge numbers from 1 again.
        u.new_peer();
        u.command(&pos(&sp, 1), DT).unwrap_or_else(|e| panic!("{e}"));
    }
}
