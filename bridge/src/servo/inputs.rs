//! Decoding the loop's inputs by channel: the one dispatch of the live
//! loop and of a replay (`crate::replay`).

use super::ServoConfig;
use crate::cycle::{Cycle, ParameterRefused, TrajectoryRefused};
use crate::protocol::{ArmStatus, UnitProtocol};
use standoff_lcm::codec::LcmType;
use standoff_lcm::types::{ParameterCommand, Range, ServoStatus, TeleopCommand, TrajectoryCommand};

/// Decode buffers for the loop's inputs, reused for every message.
#[derive(Debug)]
pub(crate) struct Inputs {
    /// The arm unit's protocol adapter.
    pub unit: Box<dyn UnitProtocol>,
    /// The active arm's last status (valid after [`Applied::Status`]).
    pub status: ArmStatus,
    /// The status before it (a status is decoded here and swapped in when valid).
    previous: ArmStatus,
    pub teleop: TeleopCommand,
    pub other: ServoStatus,
    /// The last parameter command (valid after [`Applied::Parameters`]).
    pub parameters: ParameterCommand,
    pub trajectory: TrajectoryCommand,
    pub range: Range,
    /// The last status payload, for the pre-warm pass to decode again
    /// (kept only with the pass on; its capacity is reserved once: a
    /// larger payload is not kept).
    last_status: Vec<u8>,
}

/// The largest status payload kept for the pre-warm pass (bytes): a
/// 7-joint status is a few hundred.
const WARM_PAYLOAD: usize = 4096;

/// What one input message did to the cycle.
#[derive(Debug)]
pub(crate) enum Applied {
    /// A status of the active arm: decoded and checked (`valid`); the
    /// caller decides whether to answer it.
    Status {
        valid: bool,
        /// Why it was refused, when it was.
        why: Option<crate::cycle::Refused>,
    },
    /// Another arm's status (a moving obstacle).
    OtherArm {
        valid: bool,
    },
    Teleop {
        valid: bool,
    },
    /// `None`: it did not decode.
    Parameters(Option<Result<(), ParameterRefused>>),
    Trajectory(Option<Result<(), TrajectoryRefused>>),
    /// A proximity reading: whether it decoded, and what the cycle made of it.
    Range {
        decoded: bool,
        verdict: Option<Result<(), controller::sensing::RangeRefused>>,
    },
    /// A channel the bridge does not read (its own outputs too).
    Other,
}

impl Inputs {
    pub(crate) fn new(unit: Box<dyn UnitProtocol>) -> Self {
        Inputs {
            unit,
            status: ArmStatus::default(),
            previous: ArmStatus::default(),
            teleop: TeleopCommand::default(),
            other: ServoStatus::default(),
            parameters: ParameterCommand::default(),
            trajectory: TrajectoryCommand::default(),
            range: Range::default(),
            last_status: Vec::with_capacity(WARM_PAYLOAD),
        }
    }

    /// The pre-warm pass's part: decode and check the last status payload
    /// again into scratch (the adapter's [`UnitProtocol::warm`]); nothing
    /// the loop keeps changes.
    pub(crate) fn warm(&mut self, cycle: &Cycle) {
        self.unit.warm(&self.last_status);
        let _ = std::hint::black_box(cycle.check_status(&self.status));
    }

    /// Put back the status the last valid one replaced (it is not to be taken).
    pub(crate) fn restore_previous_status(&mut self) {
        std::mem::swap(&mut self.status, &mut self.previous);
    }

    /// Hand one message received at cycle time `t` to `cycle`, by channel:
    /// the one dispatch of the live loop and of a replay.
    pub(crate) fn apply(
        &mut self,
        cfg: &ServoConfig,
        cycle: &mut Cycle,
        channel: &str,
        data: &[u8],
        t: f64,
    ) -> Applied {
        if channel == cfg.status_channel {
            if cfg.prewarm {
                self.last_status.clear();
                if data.len() <= self.last_status.capacity() {
                    self.last_status.extend_from_slice(data);
                }
            }
            let why = match self.unit.read(data, t, &mut self.previous) {
                Err(e) => Some(crate::cycle::Refused::Status(e)),
                Ok(()) => cycle.check_status(&self.previous).err(),
            };
            let valid = why.is_none();
            if valid {
                std::mem::swap(&mut self.status, &mut self.previous);
            }
            return Applied::Status { valid, why };
        }
        if channel == cfg.teleop_channel {
            let valid = self.teleop.decode_into(data).is_ok() && cycle.on_teleop(&self.teleop, t).is_ok();
            return Applied::Teleop { valid };
        }
        if channel == cfg.parameter_channel {
            return Applied::Parameters(
                self.parameters.decode_into(data).ok().map(|()| cycle.on_parameters(&self.parameters)),
            );
        }
        if channel == cfg.trajectory_channel {
            return Applied::Trajectory(
                self.trajectory.decode_into(data).ok().map(|()| cycle.on_trajectory(&self.trajectory, t)),
            );
        }
        if channel == cfg.proximity_channel {
            let decoded = self.range.decode_into(data).is_ok();
            let verdict = decoded.then(|| cycle.on_range(&self.range, t));
            return Applied::Range { decoded, verdict };
        }
        if let Some((_, arm)) = cfg.other_arms.iter().find(|(c, _)| c == channel) {
            let valid = self.other.decode_into(data).is_ok()
                && self.other.position.len() == controller::N_JOINTS
                && cycle
                    .db
                    .set_joints(
                        *arm,
                        &controller::JointVector::from_iterator(self.other.position.iter().copied()),
                    )
                    .is_ok();
            return Applied::OtherArm { valid };
        }
        Applied::Other
    }
}
