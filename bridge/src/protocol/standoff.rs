//! standoff's own servo-level protocol (`standoff.servo_status_t` in,
//! `standoff.servo_command_t` out; `docs/servo-protocol.md`), as `sim-arm`
//! and an RRC unit behind it speak it. The unit gives everything the cycle
//! needs: its clock, its numbering, its state and the command it applied.

use super::{ArmStatus, JointCommand, Provides, Source, StatusRefused, UnitProtocol, UnitState, joints};
use controller::N_JOINTS;
use standoff_lcm::LcmType;
use standoff_lcm::types::{ServoCommand, ServoStatus};

/// The adapter; its buffers are reused for every message.
#[derive(Debug, Clone, Default)]
pub struct Standoff {
    status: ServoStatus,
    command: ServoCommand,
    /// The decode buffer of a command as sent ([`UnitProtocol::decode_sent`]).
    sent: ServoCommand,
}

/// The typed status of a decoded `servo_status_t`.
pub fn status_from(s: &ServoStatus, out: &mut ArmStatus) -> Result<(), StatusRefused> {
    let position = joints(&s.position)?;
    let velocity = joints(&s.velocity).ok();
    let state = match s.state {
        ServoStatus::STATE_READY => UnitState::Ready,
        ServoStatus::STATE_SERVOING => UnitState::Servoing,
        ServoStatus::STATE_FAULT => UnitState::Fault,
        // IDLE, and a state this bridge does not know: not commanded.
        _ => UnitState::Idle,
    };
    *out = ArmStatus {
        utime: Some(s.utime),
        sequence: s.sequence,
        state,
        position,
        velocity,
        command_sequence: (s.command_sequence >= 0).then_some(s.command_sequence),
        // The unit drops a command older than one it took.
        late_commands: 0,
    };
    Ok(())
}

/// The `servo_command_t` of a cycle's answer (into a reused message).
pub fn command_into(c: &JointCommand, out: &mut ServoCommand) {
    out.utime = c.utime;
    out.sequence = c.sequence;
    out.status_sequence = c.status_sequence;
    out.mode = if c.hold { ServoCommand::MODE_HOLD } else { ServoCommand::MODE_POSITION };
    out.position.clear();
    out.position.extend(c.position.iter());
    out.velocity.clear();
    out.velocity.resize(N_JOINTS, 0.0);
}

impl UnitProtocol for Standoff {
    fn name(&self) -> &'static str {
        "standoff"
    }

    fn provides(&self) -> Provides {
        Provides {
            clock: Source::Given,
            sequence: Source::Given,
            state: Source::Given,
            applied: Source::Given,
            velocity: Source::Given,
        }
    }

    fn read(&mut self, payload: &[u8], _t: f64, out: &mut ArmStatus) -> Result<(), StatusRefused> {
        self.status.decode_into(payload).map_err(|_| StatusRefused::Decode)?;
        status_from(&self.status, out)
    }

    /// The decode buffer is overwritten by every `read`: decoding into it
    /// again leaves nothing behind.
    fn warm(&mut self, payload: &[u8]) {
        if self.status.decode_into(payload).is_ok() {
            let mut scratch = ArmStatus::default();
            let _ = status_from(&self.status, std::hint::black_box(&mut scratch));
        }
    }

    fn encode(&mut self, _status: &ArmStatus, cmd: &JointCommand, payload: &mut Vec<u8>) {
        command_into(cmd, &mut self.command);
        payload.clear();
        self.command.encode(payload);
    }

    fn decode_sent(&mut self, payload: &[u8]) -> Option<super::SentCommand> {
        self.sent.decode_into(payload).ok()?;
        let c = &self.sent;
        Some(super::SentCommand {
            status_sequence: Some(c.status_sequence),
            utime: c.utime,
            position: (c.mode == ServoCommand::MODE_POSITION).then(|| joints(&c.position).ok()).flatten(),
        })
    }
}

/// A cycle driven with `servo_status_t` values and answering
/// `servo_command_t` ones, for in-process runs and tests against the
/// simulated unit (which speaks this protocol). Allocation-free after the
/// first status.
#[derive(Debug, Clone, Default)]
pub struct Session {
    /// The last status, as the cycle sees it.
    pub status: ArmStatus,
    /// The last command, as the unit receives it.
    pub command: ServoCommand,
}

impl Session {
    /// Answer `s` received at `t` through `cycle`.
    pub fn answer(
        &mut self,
        cycle: &mut crate::cycle::Cycle,
        s: &ServoStatus,
        t: f64,
    ) -> Result<&ServoCommand, crate::cycle::Refused> {
        status_from(s, &mut self.status).map_err(crate::cycle::Refused::Status)?;
        let c = cycle.on_status(&self.status, t)?;
        command_into(c, &mut self.command);
        Ok(&self.command)
    }
}
