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
//! ## The echo
//! `joint_position_commanded` is believed only while it is one of our
//! recent commands and lies within `v_max · ECHO_LAG` of the measured
//! joints; otherwise the status is READY (the arm is commanded from its
//! measured pose) and, unless the echo is the driver's own hold where the
//! arm stands, counted (`echo_untrusted`). No step is ever based on it.
//!
//! ## Commands
//! `utime` echoes the status answered (0 while it has no clock: the
//! driver ignores only −1). The cycle keeps every command
//! [`LIMIT_MARGIN`] inside the arm's joint limits (the driver clamps there
//! too, so what it echoes is what was sent) and within the speed limits of
//! the setpoint it trusts, and within one period's motion of every command
//! the driver may still hold (it applies only the newest each period:
//! [`UnitProtocol::step_from_every_held`]); the adapter only clamps into that margin a
//! start outside it, before the cycle's last check
//! (`Cycle::answer`). A HOLD is sent as nothing: in position mode the
//! driver has no command timeout and holds the last command it had.

use super::drake_stream::DrakeStream;
use super::{
    AdapterCounts, ArmStatus, JointCommand, Provides, Source, StatusRefused, UnitProtocol, UnitState, joints,
};
use controller::model::ArmModel;
use controller::{JointVector, N_JOINTS};
use standoff_lcm::LcmType;
use standoff_lcm::types::{IiwaCommand, IiwaStatus};

/// The driver's status period (s; Drake's `kIiwaLcmStatusPeriod`).
pub const STATUS_PERIOD: f64 = 0.005;

/// [`STATUS_PERIOD`] in the statuses' `utime` unit (µs).
const STATUS_PERIOD_US: i64 = 5_000;
/// Quiet after the first status of a stream (s): the driver aborts on a
/// command within its first 0.25 s.
pub const START_QUIET: f64 = 0.3;
pub use super::drake_stream::{
    CLOCK_LEAP_US, LATE_AT_START, LATE_MEMORY, RESTART_JUMP, RESTART_RUN, SILENCE,
};
/// Commands stay this far inside the joint limits (rad; the driver's 1°).
pub const LIMIT_MARGIN: f64 = std::f64::consts::PI / 180.0;
/// An echo farther than `v_max · ECHO_LAG` from the measured joints is not
/// believed (s: the bridge's [`super::MAX_LAG`], and two status periods for
/// the commands still on their way).
pub const ECHO_LAG: f64 = super::MAX_LAG + 2.0 * STATUS_PERIOD;

/// The adapter.
#[derive(Debug, Clone)]
pub struct DrakeIiwa {
    status: IiwaStatus,
    command: IiwaCommand,
    /// The decode buffer of a command as sent.
    sent: IiwaCommand,
    q_min: JointVector,
    q_max: JointVector,
    /// The stream: its numbering, restarts, echo and reordering.
    pub stream: DrakeStream,
}

impl DrakeIiwa {
    /// For an arm of `model` (its joint and speed limits are enforced on
    /// every command).
    pub fn new(model: &ArmModel) -> Self {
        let m = JointVector::repeat(LIMIT_MARGIN);
        DrakeIiwa {
            status: IiwaStatus::default(),
            command: IiwaCommand { joint_position: Vec::with_capacity(N_JOINTS), ..Default::default() },
            sent: IiwaCommand::default(),
            q_min: model.q_min + m,
            q_max: model.q_max - m,
            stream: DrakeStream::new(STATUS_PERIOD_US, model.v_max),
        }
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

    /// The decode buffer is overwritten by every `read` before it is
    /// looked at: decoding into it again leaves nothing behind (the
    /// stream's state is not touched).
    fn warm(&mut self, payload: &[u8]) {
        if self.status.decode_into(payload).is_ok() {
            let _ = std::hint::black_box(joints(&self.status.joint_position_measured));
        }
    }

    fn read(&mut self, payload: &[u8], t: f64, out: &mut ArmStatus) -> Result<(), StatusRefused> {
        self.status.decode_into(payload).map_err(|_| StatusRefused::Decode)?;
        let s = &self.status;
        let position = joints(&s.joint_position_measured)?;
        let velocity = joints(&s.joint_velocity_estimated).ok();
        let commanded = joints(&s.joint_position_commanded).ok();
        self.stream.clock(s.utime, t)?;
        // The echo must be one of ours exactly: the driver clamps into its
        // margin, where the cycle keeps its commands already.
        self.stream.echo(commanded, &position, t, 1e-12);
        let state = if t - self.stream.stream_start < START_QUIET {
            UnitState::Idle
        } else if self.stream.echoed_seq.is_some() {
            UnitState::Servoing
        } else {
            UnitState::Ready
        };
        *out = self.stream.status(state, position, velocity);
        Ok(())
    }

    fn counts(&self) -> AdapterCounts {
        self.stream.counts
    }

    fn limit_margin(&self) -> f64 {
        LIMIT_MARGIN
    }

    /// One period: the driver applies the newest command it has each
    /// period, so a command that lands with another (or after a late one)
    /// moves the setpoint from whichever it held before.
    fn step_from_every_held(&self) -> Option<f64> {
        Some(1.0)
    }

    /// Nothing in the start guard, a HOLD as silence (in position mode the
    /// driver holds the last command it had), and every joint inside the
    /// limits' margin, as the driver clamps (the cycle keeps its commands
    /// there already: `CycleConfig::limit_margin`; this is for a start
    /// outside it). No step is scaled here: the cycle's own step, from the
    /// setpoint it trusts, is what the guard checked.
    fn shape(&mut self, status: &ArmStatus, cmd: &mut JointCommand) -> bool {
        if status.state == UnitState::Idle {
            self.stream.counts.start_quiet += 1;
            return false;
        }
        self.stream.position_to_send(status, cmd, &self.q_min, &self.q_max)
    }

    fn decode_sent(&mut self, payload: &[u8]) -> Option<super::SentCommand> {
        self.sent.decode_into(payload).ok()?;
        Some(DrakeStream::sent_command(self.sent.utime, &self.sent.joint_position))
    }

    fn encode(&mut self, status: &ArmStatus, cmd: &JointCommand, payload: &mut Vec<u8>) {
        let q = cmd.position;
        self.stream.remember(cmd.sequence, q);
        self.command.utime = status.utime.unwrap_or(0);
        self.command.joint_position.clear();
        self.command.joint_position.extend(q.iter());
        self.command.joint_torque.clear();
        payload.clear();
        self.command.encode(payload);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)] // test code
    use super::*;

    fn model() -> ArmModel {
        ArmModel::load("iiwa14").unwrap() // ok: unit test
    }

    /// A status at `utime` (µs) with the arm at `q`, holding `commanded`.
    fn status(utime: i64, q: &JointVector, commanded: &JointVector) -> Vec<u8> {
        let v = |x: &JointVector| x.iter().copied().collect::<Vec<_>>();
        let s = IiwaStatus {
            utime,
            joint_position_measured: v(q),
            joint_velocity_estimated: vec![0.0; 7],
            joint_position_commanded: v(commanded),
            joint_position_ipo: vec![f64::NAN; 7],
            joint_torque_measured: vec![0.0; 7],
            joint_torque_commanded: vec![0.0; 7],
            joint_torque_external: vec![0.0; 7],
        };
        let mut b = Vec::new();
        s.encode(&mut b);
        b
    }

    /// The adapter's part of an answer: shaped, then encoded as shaped.
    fn write(a: &mut DrakeIiwa, st: &ArmStatus, cmd: &JointCommand, out: &mut Vec<u8>) -> bool {
        let mut c = *cmd;
        if !a.shape(st, &mut c) {
            return false;
        }
        a.encode(st, &c, out);
        true
    }

    fn command(q: JointVector, sequence: i64) -> JointCommand {
        JointCommand { sequence, position: q, ..Default::default() }
    }

    fn sent(payload: &[u8]) -> IiwaCommand {
        let mut c = IiwaCommand::default();
        c.decode_into(payload).unwrap(); // ok: unit test
        c
    }

    /// Through the start guard: statuses every 5 ms from t = 0 for 0.4 s.
    fn started(a: &mut DrakeIiwa, q: &JointVector) -> (ArmStatus, f64) {
        let mut st = ArmStatus::default();
        let mut t = 0.0;
        for k in 0..80 {
            t = k as f64 * STATUS_PERIOD;
            a.read(&status(1_000_000 + k * 5000, q, q), t, &mut st).unwrap(); // ok: unit test
        }
        (st, t)
    }

    #[test]
    fn quiet_in_the_drivers_start_guard_then_ready_then_servoing_on_our_echo() {
        let m = model();
        let mut a = DrakeIiwa::new(&m);
        let q = m.home_q;
        let mut st = ArmStatus::default();
        let mut out = Vec::new();
        // The first 0.3 s: IDLE, and nothing is sent whatever is asked.
        for k in 0..60 {
            a.read(&status(1_000_000 + k * 5000, &q, &q), k as f64 * STATUS_PERIOD, &mut st).unwrap(); // ok: unit test
            assert_eq!(st.state, UnitState::Idle, "status {k}");
            assert!(!write(&mut a, &st, &command(q, k + 1), &mut out));
        }
        assert_eq!(a.stream.counts.start_quiet, 60);
        // After it: READY (the driver holds its own setpoint), and answered.
        a.read(&status(1_000_000 + 60 * 5000, &q, &q), 0.3, &mut st).unwrap(); // ok: unit test
        assert_eq!((st.state, st.command_sequence, st.sequence), (UnitState::Ready, None, 61));
        let mut q1 = q;
        q1[0] += 0.001;
        assert!(write(&mut a, &st, &command(q1, 100), &mut out));
        let c = sent(&out);
        assert_eq!(c.utime, 1_300_000, "the command echoes the status's utime");
        assert_eq!(c.joint_position, q1.iter().copied().collect::<Vec<_>>());
        assert!(c.joint_torque.is_empty(), "position mode: num_torques = 0");
        // The driver echoes it: SERVOING, and it is ours, number 100.
        a.read(&status(1_305_000, &q, &q1), 0.305, &mut st).unwrap(); // ok: unit test
        assert_eq!((st.state, st.command_sequence), (UnitState::Servoing, Some(100)));
        // A HOLD is said by silence.
        let hold = JointCommand { hold: true, ..command(q, 101) };
        assert!(!write(&mut a, &st, &hold, &mut out));
    }

    /// The pre-warm pass decodes the last payload again between reads: an
    /// adapter warmed so (with the last payload, another one, and bytes
    /// that do not decode) reads and writes exactly as one never warmed,
    /// through the start guard, servoing and a lost status.
    #[test]
    fn warming_between_reads_changes_no_status_and_no_command() {
        let m = model();
        let (mut cold, mut warm) = (DrakeIiwa::new(&m), DrakeIiwa::new(&m));
        let (mut st_c, mut st_w) = (ArmStatus::default(), ArmStatus::default());
        let (mut out_c, mut out_w) = (Vec::new(), Vec::new());
        let mut q = m.home_q;
        let other = status(7, &m.q_max, &m.q_min);
        let mut states = std::collections::BTreeSet::new();
        for k in 0..200_i64 {
            let lost = k == 150;
            let p = status(1_000_000 + k * 5000, &q, &q);
            let t = k as f64 * STATUS_PERIOD;
            if !lost {
                assert_eq!(cold.read(&p, t, &mut st_c), warm.read(&p, t, &mut st_w));
            }
            warm.warm(&p);
            warm.warm(&other);
            warm.warm(&[1, 2, 3]);
            assert_eq!(st_c, st_w, "status {k}");
            states.insert(format!("{:?}", st_c.state));
            q[0] += 1e-4;
            let cmd = command(q, k + 1);
            assert_eq!(write(&mut cold, &st_c, &cmd, &mut out_c), write(&mut warm, &st_w, &cmd, &mut out_w));
            assert_eq!(out_c, out_w, "command {k}");
        }
        assert_eq!(cold.counts(), warm.counts());
        // The run went through the start guard into servoing.
        assert!(states.len() >= 3, "{states:?}");
    }

    #[test]
    fn numbering_follows_the_drivers_clock_and_duplicates_are_the_same_status() {
        let m = model();
        let mut a = DrakeIiwa::new(&m);
        let q = m.home_q;
        let (mut st, t) = started(&mut a, &q);
        let n = st.sequence;
        // Two periods' statuses lost: the numbering says so.
        a.read(&status(1_000_000 + 81 * 5000, &q, &q), t + 0.01, &mut st).unwrap(); // ok: unit test
        assert_eq!(st.sequence, n + 2);
        // The same utime again (a duplicate datagram): the same number.
        a.read(&status(1_000_000 + 81 * 5000, &q, &q), t + 0.011, &mut st).unwrap(); // ok: unit test
        assert_eq!(st.sequence, n + 2);
        // Without a clock (−1, as the driver sends until its sync settles)
        // after having one: a restarted driver.
        a.read(&status(-1, &q, &q), t + 0.015, &mut st).unwrap(); // ok: unit test
        assert_eq!(a.stream.counts.restarts, 1);
        assert_eq!(st.utime, None);
        assert!(st.sequence > n + RESTART_JUMP, "the cycle must read a restart");
        assert_eq!(st.state, UnitState::Idle, "a new stream's start guard");
        // Clockless statuses count one each.
        let m2 = st.sequence;
        a.read(&status(-1, &q, &q), t + 0.02, &mut st).unwrap(); // ok: unit test
        assert_eq!(st.sequence, m2 + 1);
        // The command's utime is then 0, never the driver's "no command" −1.
        for k in 1..80 {
            a.read(&status(-1, &q, &q), t + 0.02 + k as f64 * STATUS_PERIOD, &mut st).unwrap(); // ok: unit test
        }
        assert_eq!(st.state, UnitState::Ready);
        let mut out = Vec::new();
        assert!(write(&mut a, &st, &command(q, 7), &mut out));
        assert_eq!(sent(&out).utime, 0);
    }

    #[test]
    fn a_status_back_in_time_is_refused_until_a_run_of_them_shows_a_restart() {
        let m = model();
        let mut a = DrakeIiwa::new(&m);
        let q = m.home_q;
        let (mut st, t) = started(&mut a, &q);
        let before = st;
        // One reordered status: refused, the last status stands.
        assert_eq!(a.read(&status(1_000_000, &q, &q), t + 0.005, &mut st), Err(StatusRefused::Backwards));
        assert_eq!(st, before);
        // A restarted simulation's clock from 0: refused RESTART_RUN − 1 times, then a new stream.
        let mut taken = None;
        for k in 0..40i64 {
            if a.read(&status(k * 5000, &q, &q), t + 0.01 + k as f64 * 0.005, &mut st).is_ok() {
                taken = Some(k);
                break;
            }
        }
        assert_eq!(taken, Some(i64::from(RESTART_RUN) - 1));
        assert_eq!(a.stream.counts.restarts, 1);
        assert_eq!(st.state, UnitState::Idle);
        // Silence longer than SILENCE, then statuses: a new stream too.
        let t3 = t + 1.0;
        a.read(&status(10_000_000, &q, &q), t3, &mut st).unwrap(); // ok: unit test
        assert_eq!(a.stream.counts.restarts, 2);
    }

    #[test]
    fn bad_statuses_are_refused_and_change_nothing() {
        let m = model();
        let mut a = DrakeIiwa::new(&m);
        let q = m.home_q;
        let (mut st, t) = started(&mut a, &q);
        let before = st;
        let mut nan = q;
        nan[3] = f64::NAN; // joint 4
        assert_eq!(
            a.read(&status(2_000_000, &nan, &q), t + 0.005, &mut st),
            Err(StatusRefused::NotFinite(4))
        );
        let six = IiwaStatus {
            utime: 2_000_000,
            joint_position_measured: vec![0.0; 6],
            joint_velocity_estimated: vec![0.0; 6],
            joint_position_commanded: vec![0.0; 6],
            joint_position_ipo: vec![0.0; 6],
            joint_torque_measured: vec![0.0; 6],
            joint_torque_commanded: vec![0.0; 6],
            joint_torque_external: vec![0.0; 6],
        };
        let mut b = Vec::new();
        six.encode(&mut b);
        assert_eq!(a.read(&b, t + 0.005, &mut st), Err(StatusRefused::JointCount(6)));
        assert_eq!(a.read(&b[..b.len() - 3], t + 0.005, &mut st), Err(StatusRefused::Decode));
        assert_eq!(a.read(b"garbage", t + 0.005, &mut st), Err(StatusRefused::Decode));
        assert_eq!(st, before);
        // A command with a NaN is never sent.
        let mut out = Vec::new();
        assert!(!write(&mut a, &st, &command(nan, 9), &mut out));
    }

    #[test]
    fn a_step_is_sent_as_the_cycle_made_it_and_only_a_start_outside_the_margin_is_clamped() {
        let m = model();
        let mut a = DrakeIiwa::new(&m);
        let q = m.home_q;
        let (st, _) = started(&mut a, &q);
        let mut out = Vec::new();
        // Whatever the step, the adapter sends it unchanged: the cycle's
        // step is what its checks passed (the old scaling from the echo
        // was what let a lying echo jump the arm).
        let mut far = q;
        far[0] += 0.5;
        far[1] += 0.1;
        assert!(write(&mut a, &st, &command(far, 1), &mut out));
        assert_eq!(sent(&out).joint_position, far.iter().copied().collect::<Vec<_>>());
        // Past a joint limit: clamped LIMIT_MARGIN inside it, as the driver does.
        let mut at_limit = q;
        at_limit[1] = m.q_max[1] - 0.2 * LIMIT_MARGIN;
        let mut b = DrakeIiwa::new(&m);
        let (st, _) = started(&mut b, &at_limit);
        let mut past = at_limit;
        past[1] = m.q_max[1];
        assert!(write(&mut b, &st, &command(past, 1), &mut out));
        assert!((sent(&out).joint_position[1] - (m.q_max[1] - LIMIT_MARGIN)).abs() < 1e-12);
        assert_eq!(b.stream.counts.limit_clamped, 1);
    }

    /// The echo is believed only when it is ours and near the measured
    /// joints: a lie is READY (commanded from the measured pose) and
    /// counted; the driver's own hold where the arm stands is READY and
    /// not counted.
    #[test]
    fn an_echo_is_believed_only_when_it_is_ours_and_near_the_measured_joints() {
        let m = model();
        let mut a = DrakeIiwa::new(&m);
        let q = m.home_q;
        let (mut st, t) = started(&mut a, &q);
        assert_eq!((st.state, a.stream.counts.echo_untrusted), (UnitState::Ready, 0), "its own hold");
        let mut out = Vec::new();
        let mut q1 = q;
        q1[1] += 0.002;
        assert!(write(&mut a, &st, &command(q1, 50), &mut out));
        let mut k = 81;
        let mut next = |a: &mut DrakeIiwa, measured: &JointVector, echo: &JointVector, st: &mut ArmStatus| {
            k += 1;
            a.read(&status(1_000_000 + k * 5000, measured, echo), t + (k - 80) as f64 * STATUS_PERIOD, st)
                .unwrap(); // ok: unit test
        };
        // Ours, and the arm near it: believed.
        next(&mut a, &q, &q1, &mut st);
        assert_eq!((st.state, st.command_sequence), (UnitState::Servoing, Some(50)));
        // Held + 1.1 rad on joint 2 (the lying unit of issue 29): not ours.
        let mut lie = q;
        lie[1] += 1.1;
        next(&mut a, &q, &lie, &mut st);
        assert_eq!((st.state, st.command_sequence), (UnitState::Ready, None));
        assert_eq!(a.stream.counts.echo_untrusted, 1);
        // READY after the driver held ours: nothing is sent (it holds what
        // it has; a command from the measured pose would step it back).
        let mut q2 = q;
        q2[1] += 0.3;
        assert!(!write(&mut a, &st, &command(q2, 51), &mut out));
        assert_eq!(a.stream.counts.ready_silent, 1);
        // Servoing again, a command of ours 0.3 rad from the arm, echoed:
        // more than the arm can lag, so not believed.
        next(&mut a, &q, &q1, &mut st);
        assert_eq!(st.state, UnitState::Servoing);
        assert!(write(&mut a, &st, &command(q2, 51), &mut out));
        next(&mut a, &q, &q2, &mut st);
        assert_eq!((st.state, st.command_sequence), (UnitState::Ready, None));
        assert_eq!(a.stream.counts.echo_untrusted, 2);
        // A lag within v_max · ECHO_LAG: believed again.
        let mut lagging = q2;
        lagging[1] -= 0.9 * m.v_max[1] * ECHO_LAG;
        next(&mut a, &lagging, &q2, &mut st);
        assert_eq!((st.state, st.command_sequence), (UnitState::Servoing, Some(51)));
        // NaN in the echo: no echo at all, counted.
        let mut nan = q;
        nan[4] = f64::NAN;
        next(&mut a, &q, &nan, &mut st);
        assert_eq!((st.state, a.stream.counts.echo_untrusted), (UnitState::Ready, 3));
    }

    /// One status with its clock 10 s ahead (issue 29): refused as a clock
    /// fault, counted once; the statuses after it, on the good clock, are
    /// taken with their numbering intact (they were refused as "backwards"
    /// and a restart followed, and a lasting step added 2 000 missed). A
    /// lasting step is a new stream after RESTART_RUN statuses.
    #[test]
    fn a_clock_leap_is_refused_as_a_clock_fault_and_a_lasting_one_is_a_restart() {
        let m = model();
        let mut a = DrakeIiwa::new(&m);
        let q = m.home_q;
        let (mut st, t) = started(&mut a, &q);
        let n = st.sequence;
        let u0 = 1_000_000 + 79 * 5000;
        let leap = a.read(&status(u0 + 5000 + 10_000_000, &q, &q), t + 0.005, &mut st);
        assert_eq!(leap, Err(StatusRefused::ClockLeap(10_005)));
        assert_eq!(st.sequence, n, "a refused status changes nothing");
        for k in 2..30i64 {
            a.read(&status(u0 + k * 5000, &q, &q), t + k as f64 * 0.005, &mut st).unwrap(); // ok: unit test
        }
        assert_eq!(st.sequence, n + 29, "one period per status: nothing missed, no restart");
        assert_eq!(
            (a.stream.counts.clock_leaps, a.stream.counts.restarts, a.stream.counts.backwards),
            (1, 0, 0)
        );
        // A lasting step: refused RESTART_RUN − 1 times, then a new stream.
        let (u1, t1) = (u0 + 29 * 5000 + 10_000_000, t + 30.0 * 0.005);
        let mut taken = None;
        for k in 0..40i64 {
            if a.read(&status(u1 + k * 5000, &q, &q), t1 + k as f64 * 0.005, &mut st).is_ok() {
                taken = Some(k);
                break;
            }
        }
        assert_eq!(taken, Some(i64::from(RESTART_RUN) - 1));
        assert_eq!((a.stream.counts.clock_leaps, a.stream.counts.restarts), (2, 1));
        assert_eq!(st.state, UnitState::Idle, "a new stream's start guard");
    }

    /// Reordering is seen two ways: an echo of an older command of ours
    /// after a newer one (the link delivered it late, the driver applied
    /// it), and a status older than one taken. Either makes
    /// `late_commands` the depth seen, for LATE_MEMORY after the last
    /// sighting. A new stream is assumed to reorder by LATE_AT_START for
    /// LATE_MEMORY; in order after that, it is 0.
    #[test]
    fn reordering_seen_in_the_echoes_or_the_statuses_is_said_for_a_while_as_late_commands() {
        let m = model();
        let mut a = DrakeIiwa::new(&m);
        let q = m.home_q;
        let (mut st, _) = started(&mut a, &q);
        assert_eq!(st.late_commands, LATE_AT_START, "a new stream is not trusted to keep order");
        // LATE_MEMORY of statuses in order.
        let mut k = 80i64;
        while (k as f64) * STATUS_PERIOD <= LATE_MEMORY + 0.01 {
            a.read(&status(1_000_000 + k * 5000, &q, &q), k as f64 * STATUS_PERIOD, &mut st).unwrap(); // ok: unit test
            k += 1;
        }
        assert_eq!(st.late_commands, 0);
        let t0 = (k - 1) as f64 * STATUS_PERIOD;
        let k0 = k - 1;
        let mut out = Vec::new();
        let step = |k: i64| {
            let mut c = q;
            c[0] += 0.001 * k as f64;
            c
        };
        for n in 1..=6 {
            assert!(write(&mut a, &st, &command(step(n), n), &mut out));
        }
        let mut read = |a: &mut DrakeIiwa, echo: &JointVector, st: &mut ArmStatus, dt: f64| {
            k += 1;
            a.read(&status(1_000_000 + k * 5000, &q, echo), t0 + (k - k0) as f64 * STATUS_PERIOD + dt, st)
        };
        // In order: 1, 2, 3, 5 (4 was overtaken, not yet late).
        for n in [1, 2, 3, 5] {
            read(&mut a, &step(n), &mut st, 0.0).unwrap(); // ok: unit test
            assert_eq!((st.command_sequence, st.late_commands), (Some(n), 0));
        }
        // 4 applied after 5: one command late.
        read(&mut a, &step(4), &mut st, 0.0).unwrap(); // ok: unit test
        assert_eq!((st.command_sequence, st.late_commands, a.stream.counts.late_echoes), (Some(4), 1, 1));
        // 2 after 5: three late; the deepest seen is kept.
        read(&mut a, &step(2), &mut st, 0.0).unwrap(); // ok: unit test
        assert_eq!((st.late_commands, a.stream.counts.late_echoes), (3, 2));
        read(&mut a, &step(6), &mut st, 0.0).unwrap(); // ok: unit test
        assert_eq!((st.command_sequence, st.late_commands), (Some(6), 3));
        // Forgotten LATE_MEMORY after the last sighting.
        let mut dt = 0.0;
        while dt <= LATE_MEMORY + 0.01 {
            read(&mut a, &step(6), &mut st, 0.0).unwrap(); // ok: unit test
            dt += STATUS_PERIOD;
        }
        assert_eq!(st.late_commands, 0);
        // A status three periods older than the last taken: refused, and
        // the statuses after it say three commands may come late.
        let mut b = DrakeIiwa::new(&m);
        let (mut st, t) = started(&mut b, &q);
        let u = 1_000_000 + 79 * 5000;
        assert_eq!(b.read(&status(u - 15_000, &q, &q), t + 0.001, &mut st), Err(StatusRefused::Backwards));
        b.read(&status(u + 5000, &q, &q), t + 0.005, &mut st).unwrap(); // ok: unit test
        assert_eq!(st.late_commands, 3);
        let mut c = DrakeIiwa::new(&m);
        let (_, t) = started(&mut c, &q);
        assert_eq!(c.read(&status(u - 5_000, &q, &q), t + 0.001, &mut st), Err(StatusRefused::Backwards));
        c.read(&status(u + 5000, &q, &q), t + 0.005, &mut st).unwrap(); // ok: unit test
        assert_eq!(st.late_commands, LATE_AT_START, "one period behind: the start's depth is kept");
        // A restart (the driver's clock gone) starts again from LATE_AT_START.
        b.read(&status(-1, &q, &q), t + 0.010, &mut st).unwrap(); // ok: unit test
        assert_eq!(st.late_commands, LATE_AT_START);
    }
}
