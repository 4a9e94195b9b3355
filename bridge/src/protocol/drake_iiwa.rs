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
//! driver ignores only −1). A step from the setpoint the driver holds is
//! scaled back, along the step (so it stays on the path the guard
//! checked), to stay [`LIMIT_MARGIN`] inside the arm's joint limits (the
//! driver clamps there too, so what it echoes is what was sent) and within
//! the arm's speed limits over the periods it may span. A HOLD is sent as nothing: in position mode the driver has
//! no command timeout and holds the last command it had.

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
    /// What this adapter refused or changed, by cause.
    pub counts: AdapterCounts,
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
            counts: AdapterCounts::default(),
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
                // Periods elapsed, rounded to the nearest (integer µs: no cast can truncate).
                let half = STATUS_PERIOD_US / 2;
                (u.saturating_sub(l).saturating_add(half) / STATUS_PERIOD_US).clamp(1, 1 << 20)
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

    fn counts(&self) -> AdapterCounts {
        self.counts
    }

    fn write(&mut self, status: &ArmStatus, cmd: &JointCommand, payload: &mut Vec<u8>) -> bool {
        if status.state == UnitState::Idle {
            self.counts.start_quiet += 1;
            return false;
        }
        if cmd.hold || !cmd.position.iter().all(|x| x.is_finite()) {
            return false;
        }
        // Within the speed limits of the setpoint the driver holds: one
        // period for this command, one more, and one for each of ours still
        // on its way; and inside the joint limits' margin. Both by scaling
        // the step back along itself, so the command stays on the path the
        // guard checked.
        let base = self.echoed.unwrap_or(status.position);
        let in_flight = self.echoed_seq.map_or(0, |n| (cmd.sequence - n - 1).clamp(0, 14));
        let periods = 2.0 + in_flight as f64;
        let mut q = cmd.position;
        let (mut speed, mut limit) = (1.0f64, 1.0f64);
        for i in 0..N_JOINTS {
            let step = q[i] - base[i];
            let allow = self.v_max[i] * STATUS_PERIOD * periods;
            if step.abs() > allow {
                speed = speed.min(allow / step.abs());
            }
            let room = if step > 0.0 { self.q_max[i] - base[i] } else { base[i] - self.q_min[i] };
            if step.abs() > room.max(0.0) {
                limit = limit.min(room.max(0.0) / step.abs());
            }
        }
        if speed < 1.0 {
            self.counts.speed_scaled += 1;
        }
        if limit < 1.0 {
            self.counts.limit_clamped += 1;
        }
        let scale = speed.min(limit);
        if scale < 1.0 {
            q = base + (q - base) * scale;
        }
        // A base outside the margin (the driver's own hold): clamp as it would.
        for i in 0..N_JOINTS {
            q[i] = q[i].clamp(self.q_min[i], self.q_max[i]);
        }
        self.sent[usize::try_from(cmd.sequence.rem_euclid(RING as i64)).unwrap_or(0)] = (cmd.sequence, q);
        self.command.utime = status.utime.unwrap_or(0);
        self.command.joint_position.clear();
        self.command.joint_position.extend(q.iter());
        self.command.joint_torque.clear();
        payload.clear();
        self.command.encode(payload);
        true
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
            assert!(!a.write(&st, &command(q, k + 1), &mut out));
        }
        assert_eq!(a.counts.start_quiet, 60);
        // After it: READY (the driver holds its own setpoint), and answered.
        a.read(&status(1_000_000 + 60 * 5000, &q, &q), 0.3, &mut st).unwrap(); // ok: unit test
        assert_eq!((st.state, st.command_sequence, st.sequence), (UnitState::Ready, None, 61));
        let mut q1 = q;
        q1[0] += 0.001;
        assert!(a.write(&st, &command(q1, 100), &mut out));
        let c = sent(&out);
        assert_eq!(c.utime, 1_300_000, "the command echoes the status's utime");
        assert_eq!(c.joint_position, q1.iter().copied().collect::<Vec<_>>());
        assert!(c.joint_torque.is_empty(), "position mode: num_torques = 0");
        // The driver echoes it: SERVOING, and it is ours, number 100.
        a.read(&status(1_305_000, &q, &q1), 0.305, &mut st).unwrap(); // ok: unit test
        assert_eq!((st.state, st.command_sequence), (UnitState::Servoing, Some(100)));
        // A HOLD is said by silence.
        let hold = JointCommand { hold: true, ..command(q, 101) };
        assert!(!a.write(&st, &hold, &mut out));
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
            assert_eq!(cold.write(&st_c, &cmd, &mut out_c), warm.write(&st_w, &cmd, &mut out_w));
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
        assert_eq!(a.counts.restarts, 1);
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
        assert!(a.write(&st, &command(q, 7), &mut out));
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
        assert_eq!(a.counts.restarts, 1);
        assert_eq!(st.state, UnitState::Idle);
        // Silence longer than SILENCE, then statuses: a new stream too.
        let t3 = t + 1.0;
        a.read(&status(10_000_000, &q, &q), t3, &mut st).unwrap(); // ok: unit test
        assert_eq!(a.counts.restarts, 2);
    }

    #[test]
    fn bad_statuses_are_refused_and_change_nothing() {
        let m = model();
        let mut a = DrakeIiwa::new(&m);
        let q = m.home_q;
        let (mut st, t) = started(&mut a, &q);
        let before = st;
        let mut nan = q;
        nan[3] = f64::NAN;
        assert_eq!(
            a.read(&status(2_000_000, &nan, &q), t + 0.005, &mut st),
            Err(StatusRefused::NotFinite(3))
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
        assert!(!a.write(&st, &command(nan, 9), &mut out));
    }

    #[test]
    fn a_step_is_scaled_back_along_itself_to_the_speed_and_joint_limits() {
        let m = model();
        let mut a = DrakeIiwa::new(&m);
        let q = m.home_q;
        let (st, _) = started(&mut a, &q);
        let mut out = Vec::new();
        // 0.5 rad on joint 1 and 0.1 on joint 2 in one period: scaled to
        // joint 1's 2 periods at its limit, joint 2 in proportion.
        let mut far = q;
        far[0] += 0.5;
        far[1] += 0.1;
        assert!(a.write(&st, &command(far, 1), &mut out));
        let c = sent(&out);
        let d0 = c.joint_position[0] - q[0];
        let d1 = c.joint_position[1] - q[1];
        assert!((d0 - m.v_max[0] * STATUS_PERIOD * 2.0).abs() < 1e-12, "{d0}");
        assert!((d1 / d0 - 0.2).abs() < 1e-9, "along the step: {d1} / {d0}");
        assert_eq!(a.counts.speed_scaled, 1);
        // Past a joint limit: stopped LIMIT_MARGIN inside it.
        let mut at_limit = q;
        at_limit[1] = m.q_max[1] - 0.2 * LIMIT_MARGIN;
        let mut b = DrakeIiwa::new(&m);
        let (st, _) = started(&mut b, &at_limit);
        let mut past = at_limit;
        past[1] = m.q_max[1];
        assert!(b.write(&st, &command(past, 1), &mut out));
        assert!((sent(&out).joint_position[1] - (m.q_max[1] - LIMIT_MARGIN)).abs() < 1e-12);
    }
}
