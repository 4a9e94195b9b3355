//! Drake's Franka Panda driver protocol: `drake.lcmt_panda_status` in
//! (channel `PANDA_STATUS`, one each libfranka tick: 1 ms),
//! `drake.lcmt_panda_command` out (`PANDA_COMMAND`, position mode), as
//! RobotLocomotion's `drake-franka-driver` (`franka_driver_v4`, `_v5` for
//! the FR3) speaks it with `--control_mode=position`, and as Drake's own
//! `PandaCommandReceiver` / `PandaStatusSender` do in simulation.
//!
//! ## What the driver gives, and what is derived
//! - **Clock:** `robot_utime`, libfranka's robot time (its ticks, 1 ms
//!   apart), where it is given (> 0), else `utime`, the driver host's
//!   clock when the status was published. The numbering is derived from
//!   it, 1 ms a period, as for the iiwa (`drake_stream`: restarts,
//!   duplicates, clock leaps, reordering). Numbered by the host's clock,
//!   a status published more than half a tick late looked like a tick
//!   missed: 84 "missed" in ten minutes at 1 kHz where the stand-in had
//!   skipped one period (docs/real-arms.md). `utime` is still what a
//!   command echoes. A switch between the two clocks (libfranka's time at
//!   0 on the first status, as the stand-in's) is one step, not a step
//!   back.
//! - **State:** from `robot_mode` (libfranka's RobotMode) and the echo:
//!   MOVE is the driver in its control loop, SERVOING when
//!   `joint_position_desired` echoes one of our recent commands, READY
//!   otherwise (it holds a setpoint of its own); IDLE is not commandable;
//!   REFLEX, USER_STOPPED, AUTOMATIC_ERROR_RECOVERY, GUIDING and OTHER are
//!   FAULT (the arm holds; counted once per entry as `mode_faults`). MOVE
//!   with `control_command_success_rate` below [`SUCCESS_RATE_LOW`] is READY
//!   too (the link loses commands; counted once per entry as
//!   `success_rate_low`), the echo not believed: nothing is sent while it
//!   lasts (`drake_stream`: READY after the driver held ours is silence).
//! - **Command applied:** derived: the newest of our commands within
//!   [`ECHO_TOLERANCE`] of `joint_position_desired` (libfranka's q_d: the
//!   driver low-passes the commanded position at 30 Hz, so the echo lags
//!   our command by up to v_max · 5.3 ms; Drake's simulation echoes it
//!   exactly).
//!
//! ## Commands
//! `utime` echoes the status answered: the driver drops a command whose
//! `utime` is more than `--expire_sec` from its clock (then it holds the
//! last command it took), so a command answers a fresh status or is not
//! taken. Only `joint_position` is given and `control_mode_expected` is
//! position: the driver throws (and leaves its control loop) on a command
//! with velocities or torques or of another mode. The cycle keeps every
//! command [`LIMIT_MARGIN`] inside the joint limits and within one period's
//! motion of every command the driver may still hold (it takes the newest
//! each tick). A HOLD is sent as nothing: without a fresh command the
//! driver holds the last one it took.
//!
//! ## Not yet
//! The command stream is kept within the speed limits, not yet within the
//! acceleration and jerk limits that `arms/panda.toml` now carries
//! (`max_acceleration`, `max_jerk`, Franka's figures): the driver runs
//! libfranka with its rate limiter on and low-passes the commanded
//! position at 30 Hz, which reshapes a stream beyond them rather than
//! refusing it, so the setpoint the arm follows can differ from the one
//! the guard checked. A stream shaped within them needs a look-ahead (a
//! jerk-limited generator that brakes before the commanded point); until
//! it exists the drake-panda unit is for trials at low speed.

use super::drake_stream::DrakeStream;
use super::{
    AdapterCounts, ArmStatus, JointCommand, Provides, Source, StatusRefused, UnitProtocol, UnitState, joints,
};
use controller::model::ArmModel;
use controller::{JointVector, N_JOINTS};
use standoff_lcm::LcmType;
use standoff_lcm::types::{PandaCommand, PandaStatus};

/// The driver's status period (s): libfranka's control loop, 1 kHz.
pub const STATUS_PERIOD: f64 = 0.001;
/// [`STATUS_PERIOD`] in the statuses' `utime` unit (µs).
const STATUS_PERIOD_US: i64 = 1_000;
/// Commands stay this far inside the joint limits (rad: 1°).
pub const LIMIT_MARGIN: f64 = std::f64::consts::PI / 180.0;
/// How far (rad, every joint) the echoed `joint_position_desired` may lie
/// from the command it echoes: the driver's 30 Hz low-pass lags a command
/// moving at the Panda's top speed (2.61 rad/s) by 2.61 · 5.3 ms, plus one
/// period.
pub const ECHO_TOLERANCE: f64 = 2.61 * (0.0053 + STATUS_PERIOD);
/// Below this `control_command_success_rate` (the share of the last 100
/// commands libfranka received in time) the arm is commanded from its
/// measured pose; libfranka stops the robot itself when it falls further.
pub const SUCCESS_RATE_LOW: f64 = 0.9;

/// The adapter.
#[derive(Debug, Clone)]
pub struct DrakePanda {
    status: PandaStatus,
    command: PandaCommand,
    /// The decode buffer of a command as sent.
    sent: PandaCommand,
    q_min: JointVector,
    q_max: JointVector,
    /// The stream: its numbering, restarts, echo and reordering.
    pub stream: DrakeStream,
    /// The last status's state was a fault mode, or a low success rate
    /// (each counted once per entry).
    in_fault_mode: bool,
    in_low_rate: bool,
    /// Recent statuses' (clock, `utime`): a command answering the status
    /// of clock `c` is stamped with its `utime`, and one sent is matched
    /// back to its status's clock (replay).
    stamps: [(i64, i64); STAMPS],
    next_stamp: usize,
    /// The last status was numbered by `robot_utime` (else by `utime`).
    robot_clock: bool,
}

/// How many recent statuses' stamps are kept.
const STAMPS: usize = 64;

impl DrakePanda {
    /// For an arm of `model` (its joint limits are enforced on every
    /// command).
    pub fn new(model: &ArmModel) -> Self {
        let m = JointVector::repeat(LIMIT_MARGIN);
        DrakePanda {
            status: PandaStatus::default(),
            command: PandaCommand {
                joint_position: Vec::with_capacity(N_JOINTS),
                control_mode_expected: PandaStatus::CONTROL_MODE_POSITION,
                ..Default::default()
            },
            sent: PandaCommand::default(),
            q_min: model.q_min + m,
            q_max: model.q_max - m,
            stream: DrakeStream::new(STATUS_PERIOD_US, model.v_max),
            in_fault_mode: false,
            in_low_rate: false,
            stamps: [(i64::MIN, i64::MIN); STAMPS],
            next_stamp: 0,
            robot_clock: false,
        }
    }

    /// The `utime` of the status whose clock was `clock` (itself when
    /// not among the recent ones, or when the clock is `utime`).
    fn host_utime(&self, clock: i64) -> i64 {
        self.stamps.iter().find(|(c, _)| *c == clock).map_or(clock, |(_, u)| *u)
    }

    /// The clock of the newest recent status stamped `utime` (itself when
    /// none is).
    fn clock_of(&self, utime: i64) -> i64 {
        (1..=STAMPS)
            .map(|k| self.stamps[(self.next_stamp + STAMPS - k) % STAMPS])
            .find(|(_, u)| *u == utime)
            .map_or(utime, |(c, _)| c)
    }
}

impl UnitProtocol for DrakePanda {
    fn name(&self) -> &'static str {
        "drake-panda"
    }

    fn provides(&self) -> Provides {
        Provides {
            clock: Source::Given,
            sequence: Source::Derived("status periods elapsed by utime, 1 ms each"),
            state: Source::Derived("robot_mode, the success rate and the desired position it echoes"),
            applied: Source::Derived(
                "the command its desired position echoes (within the driver's filter lag)",
            ),
            velocity: Source::Given,
        }
    }

    /// The decode buffer is overwritten by every `read` before it is
    /// looked at (the stream's state is not touched).
    fn warm(&mut self, payload: &[u8]) {
        if self.status.decode_into(payload).is_ok() {
            let _ = std::hint::black_box(joints(&self.status.joint_position));
        }
    }

    fn read(&mut self, payload: &[u8], t: f64, out: &mut ArmStatus) -> Result<(), StatusRefused> {
        self.status.decode_into(payload).map_err(|_| StatusRefused::Decode)?;
        let s = &self.status;
        let position = joints(&s.joint_position)?;
        let velocity = joints(&s.joint_velocity).ok();
        let desired = joints(&s.joint_position_desired).ok();
        let (mode, rate) = (s.robot_mode, s.control_command_success_rate);
        // libfranka's time starts at 0 (the stand-in's first status): a
        // switch between the two clocks is not a leap or a step back.
        let robot = s.robot_utime > 0;
        if robot != self.robot_clock {
            self.stream.forget_clock();
            self.robot_clock = robot;
        }
        let clock = if robot { s.robot_utime } else { s.utime };
        self.stream.clock(clock, t)?;
        self.stamps[self.next_stamp] = (clock, s.utime);
        self.next_stamp = (self.next_stamp + 1) % STAMPS;
        self.stream.echo(desired, &position, t, ECHO_TOLERANCE);
        let fault_mode = !matches!(mode, PandaStatus::MODE_MOVE | PandaStatus::MODE_IDLE);
        if fault_mode && !self.in_fault_mode {
            self.stream.counts.mode_faults += 1;
            tracing::warn!("the Panda is in robot mode {mode} (not MOVE): holding, not commanding");
        }
        self.in_fault_mode = fault_mode;
        let low_rate = mode == PandaStatus::MODE_MOVE && !(rate >= SUCCESS_RATE_LOW);
        if low_rate && !self.in_low_rate {
            self.stream.counts.success_rate_low += 1;
            tracing::warn!(
                "the Panda's command success rate is {rate:.2} (below {SUCCESS_RATE_LOW}): commanding from where the arm stands"
            );
        }
        self.in_low_rate = low_rate;
        let state = match mode {
            PandaStatus::MODE_IDLE => UnitState::Idle,
            PandaStatus::MODE_MOVE if !low_rate && self.stream.echoed_seq.is_some() => UnitState::Servoing,
            PandaStatus::MODE_MOVE => UnitState::Ready,
            _ => UnitState::Fault,
        };
        let mut status = self.stream.status(state, position, velocity);
        if low_rate {
            // Not believed while the link loses commands.
            status.command_sequence = None;
        }
        *out = status;
        Ok(())
    }

    fn counts(&self) -> AdapterCounts {
        self.stream.counts
    }

    fn limit_margin(&self) -> f64 {
        LIMIT_MARGIN
    }

    /// One period: the driver takes the newest command it has each tick.
    fn step_from_every_held(&self) -> Option<f64> {
        Some(1.0)
    }

    /// A HOLD as silence (without a fresh command the driver holds the
    /// last it took), and every joint inside the limits' margin (the cycle
    /// keeps its commands there already; this is for a start outside it).
    fn shape(&mut self, status: &ArmStatus, cmd: &mut JointCommand) -> bool {
        if matches!(status.state, UnitState::Idle | UnitState::Fault) {
            return false;
        }
        self.stream.position_to_send(status, cmd, &self.q_min, &self.q_max)
    }

    fn decode_sent(&mut self, payload: &[u8]) -> Option<super::SentCommand> {
        self.sent.decode_into(payload).ok()?;
        Some(DrakeStream::sent_command(self.clock_of(self.sent.utime), &self.sent.joint_position))
    }

    fn encode(&mut self, status: &ArmStatus, cmd: &JointCommand, payload: &mut Vec<u8>) {
        let q = cmd.position;
        self.stream.remember(cmd.sequence, q);
        self.command.utime = status.utime.map_or(0, |c| self.host_utime(c));
        self.command.joint_position.clear();
        self.command.joint_position.extend(q.iter());
        self.command.joint_velocity.clear();
        self.command.joint_torque.clear();
        self.command.control_mode_expected = PandaStatus::CONTROL_MODE_POSITION;
        payload.clear();
        self.command.encode(payload);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)] // test code
    use super::*;

    fn model() -> ArmModel {
        ArmModel::load("panda").unwrap() // ok: unit test
    }

    /// A status at `utime` (µs), the arm at `q`, desired `desired`.
    fn status(utime: i64, q: &JointVector, desired: &JointVector, mode: i8, rate: f64) -> Vec<u8> {
        let v = |x: &JointVector| x.iter().copied().collect::<Vec<_>>();
        let z = vec![0.0; 7];
        let s = PandaStatus {
            utime,
            joint_position: v(q),
            joint_position_desired: v(desired),
            joint_velocity: z.clone(),
            joint_velocity_desired: z.clone(),
            joint_acceleration_desired: z.clone(),
            joint_torque: z.clone(),
            joint_torque_desired: z.clone(),
            joint_torque_external: z,
            control_command_success_rate: rate,
            robot_mode: mode,
            robot_utime: utime,
            control_mode: PandaStatus::CONTROL_MODE_POSITION,
        };
        let mut b = Vec::new();
        s.encode(&mut b);
        b
    }

    fn sent(payload: &[u8]) -> PandaCommand {
        let mut c = PandaCommand::default();
        c.decode_into(payload).unwrap(); // ok: unit test
        c
    }

    /// libfranka's ticks number the statuses, whatever the host's clock
    /// says: statuses published up to 0.9 ms late (a loaded host) are
    /// numbered one a tick, where the host's clock made every late one a
    /// tick missed; a command answering one echoes that status's `utime`,
    /// and a command sent is matched back to the status it answered.
    #[test]
    fn robot_time_numbers_the_statuses_and_utime_stamps_the_commands() {
        let m = model();
        let q = m.home_q;
        let mut st = ArmStatus::default();
        for by_robot_time in [true, false] {
            let mut a = DrakePanda::new(&m);
            let (mut gaps, mut last) = (0, None);
            for k in 0..200i64 {
                let late = if k % 3 == 1 { 900 } else { 0 };
                let mut s = PandaStatus::default();
                s.decode_into(&status(1_000_000 + k * 1000 + late, &q, &q, PandaStatus::MODE_MOVE, 1.0))
                    .unwrap(); // ok: unit test
                // libfranka's time from 0, as the stand-in's.
                s.robot_utime = if by_robot_time { k * 1000 } else { 0 };
                let mut b = Vec::new();
                s.encode(&mut b);
                a.read(&b, k as f64 * 0.001, &mut st).unwrap(); // ok: unit test
                if let Some(l) = last
                    && st.sequence != l + 1
                {
                    gaps += 1;
                }
                last = Some(st.sequence);
                let mut out = Vec::new();
                let cmd = JointCommand { position: q, sequence: k + 1, ..Default::default() };
                a.encode(&st, &cmd, &mut out);
                assert_eq!(sent(&out).utime, s.utime, "status {k}: the command echoes its utime");
                let back = a.decode_sent(&out).unwrap(); // ok: unit test
                assert_eq!(Some(back.utime), st.utime, "status {k}: matched back to its status");
            }
            if by_robot_time {
                assert_eq!(gaps, 0, "numbered by libfranka's ticks");
            } else {
                // Without robot time the host's clock numbers them: the
                // late ones look like ticks missed.
                assert!(gaps > 60, "{gaps} gaps by the host's clock");
            }
        }
    }

    /// The states, the echo within the filter's lag, the command as the
    /// driver requires it, and the fault modes and a low success rate
    /// counted once per entry.
    #[test]
    fn mode_echo_and_success_rate_make_the_state_and_commands_are_what_the_driver_takes() {
        let m = model();
        let mut a = DrakePanda::new(&m);
        let q = m.home_q;
        let mut st = ArmStatus::default();
        let mut k = 0i64;
        let mut read =
            |a: &mut DrakePanda, desired: &JointVector, mode: i8, rate: f64, st: &mut ArmStatus| {
                k += 1;
                a.read(&status(1_000_000 + k * 1000, &q, desired, mode, rate), k as f64 * 0.001, st).unwrap(); // ok: unit test
            };
        read(&mut a, &q, PandaStatus::MODE_IDLE, 1.0, &mut st);
        assert_eq!(st.state, UnitState::Idle);
        read(&mut a, &q, PandaStatus::MODE_MOVE, 1.0, &mut st);
        assert_eq!((st.state, st.command_sequence, st.sequence), (UnitState::Ready, None, 2));
        // Our command, sent as the driver takes it.
        let mut q1 = q;
        q1[1] += 0.002;
        let mut cmd = JointCommand { sequence: 7, position: q1, ..Default::default() };
        let mut out = Vec::new();
        assert!(a.shape(&st, &mut cmd));
        a.encode(&st, &cmd, &mut out);
        let c = sent(&out);
        assert_eq!(c.utime, st.utime.unwrap()); // ok: unit test
        assert_eq!(c.joint_position, q1.iter().copied().collect::<Vec<_>>());
        assert_eq!((c.joint_velocity.len(), c.joint_torque.len()), (0, 0));
        assert_eq!(c.control_mode_expected, PandaStatus::CONTROL_MODE_POSITION);
        // Echoed through the driver's filter (lagging by 1 mrad): ours.
        let mut lagging = q1;
        lagging[1] -= 0.001;
        read(&mut a, &lagging, PandaStatus::MODE_MOVE, 1.0, &mut st);
        assert_eq!((st.state, st.command_sequence), (UnitState::Servoing, Some(7)));
        // Farther than the filter can lag: not ours.
        let mut off = q1;
        off[1] += 0.05;
        read(&mut a, &off, PandaStatus::MODE_MOVE, 1.0, &mut st);
        assert_eq!((st.state, st.command_sequence), (UnitState::Ready, None));
        // A reflex: FAULT, nothing sent, counted once however long it lasts.
        for _ in 0..3 {
            read(&mut a, &q1, PandaStatus::MODE_REFLEX, 1.0, &mut st);
            assert_eq!(st.state, UnitState::Fault);
            assert!(!a.shape(&st, &mut cmd));
        }
        read(&mut a, &q1, PandaStatus::MODE_USER_STOPPED, 1.0, &mut st);
        assert_eq!((st.state, a.stream.counts.mode_faults), (UnitState::Fault, 1));
        read(&mut a, &q1, PandaStatus::MODE_MOVE, 1.0, &mut st);
        assert_eq!(st.state, UnitState::Servoing);
        read(&mut a, &q1, PandaStatus::MODE_GUIDING, 1.0, &mut st);
        assert_eq!(a.stream.counts.mode_faults, 2);
        // A low success rate: READY, the echo not believed, counted once;
        // NaN is low too.
        for rate in [0.85, 0.5, f64::NAN] {
            read(&mut a, &q1, PandaStatus::MODE_MOVE, rate, &mut st);
            assert_eq!((st.state, st.command_sequence), (UnitState::Ready, None));
        }
        assert_eq!(a.stream.counts.success_rate_low, 1);
        read(&mut a, &q1, PandaStatus::MODE_MOVE, 0.99, &mut st);
        assert_eq!(st.state, UnitState::Servoing);
    }

    #[test]
    fn bad_statuses_are_refused_and_change_nothing() {
        let m = model();
        let mut a = DrakePanda::new(&m);
        let q = m.home_q;
        let mut st = ArmStatus::default();
        a.read(&status(1_000_000, &q, &q, PandaStatus::MODE_MOVE, 1.0), 0.0, &mut st).unwrap(); // ok: unit test
        let before = st;
        let mut nan = q;
        nan[3] = f64::NAN;
        assert_eq!(
            a.read(&status(1_001_000, &nan, &q, PandaStatus::MODE_MOVE, 1.0), 0.001, &mut st),
            Err(StatusRefused::NotFinite(4))
        );
        assert_eq!(a.read(b"not a status", 0.002, &mut st), Err(StatusRefused::Decode));
        assert_eq!(st, before);
    }
}
