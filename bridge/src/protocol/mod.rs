//! The unit seam: what the cycle knows of an arm unit, whatever it speaks.
//!
//! The cycle ([`crate::cycle`]) works on two typed values of its own, an
//! [`ArmStatus`] in and a [`JointCommand`] out, never on a wire message.
//! Each arm unit's protocol is one adapter behind [`UnitProtocol`], in the
//! spirit of ros2_control's `read` / `update` / `write`: `read` turns a
//! status payload into an [`ArmStatus`] (refusing what is not sane), the
//! cycle updates, `shape` makes the adapter's last change to its
//! [`JointCommand`] (or says that nothing is to be sent), the cycle checks
//! what is then to be sent from the measured joints, and `encode` writes
//! exactly that as the unit's command payload
//! ([`crate::cycle::Cycle::answer`] runs the three).
//!
//! Everything the cycle's re-sync and watchdog logic needs is either given
//! by the unit or derived by the adapter from what it does give; each
//! adapter says which in its [`Provides`] (and `bridge run` prints it):
//!
//! | | [`standoff`] (`sim-arm`, an RRC unit) | [`drake_iiwa`] (`drake-iiwa-driver`) |
//! |---|---|---|
//! | clock (`utime`) | given | given (−1 until the driver's clock sync settles: then none) |
//! | sequence | given | derived: status periods elapsed by `utime` (5 ms each), else one per status |
//! | state | given (IDLE, READY, SERVOING, FAULT) | derived: SERVOING when the echoed commanded position is one of ours, READY when it is the driver's own, IDLE in the driver's start guard |
//! | last command applied | given (`command_sequence`) | derived: the command whose position the status echoes |
//! | velocity | given | given (`joint_velocity_estimated`) |
//!
//! `docs/real-arms.md` says how to connect each, and what the bridge then
//! guarantees.

pub mod drake_iiwa;
pub mod drake_panda;
pub mod drake_stream;
pub mod standoff;

use controller::{JointVector, N_JOINTS};

/// The unit's state, as the cycle needs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UnitState {
    /// Not taking commands (brakes on, or in a start guard): answered with HOLD.
    #[default]
    Idle,
    /// Holding a setpoint of its own (its measured position): a fresh
    /// start, a watchdog trip, a restart. Commanding restarts from the
    /// measured pose.
    Ready,
    /// Tracking our commands: its setpoint is the last command it applied.
    Servoing,
    /// Latched fault: answered with HOLD (which acknowledges it).
    Fault,
}

/// One arm status in the cycle's terms (SI units: rad, rad/s, µs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmStatus {
    /// The unit's own clock (µs), when it has one.
    pub utime: Option<i64>,
    /// The unit's numbering of its statuses: one more per status period
    /// (given, or derived by the adapter).
    pub sequence: i64,
    /// What the unit is doing.
    pub state: UnitState,
    /// Measured joint positions (rad).
    pub position: JointVector,
    /// Joint velocities (rad/s), when the unit gives them.
    pub velocity: Option<JointVector>,
    /// The sequence of the last of our commands the unit applied (given,
    /// or derived from what it echoes); `None` when it holds none of ours.
    pub command_sequence: Option<i64>,
    /// How many of our commands older than the applied one the link may
    /// still deliver and the unit apply after it: the reordering the
    /// adapter has seen lately (0 where the unit drops a command older
    /// than one it took, as standoff's does; docs/safety.md § One period
    /// of motion per driver period).
    pub late_commands: i64,
}

/// A command as it went out on the wire, decoded
/// ([`UnitProtocol::decode_sent`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SentCommand {
    /// The status sequence it answers, where the protocol carries it.
    pub status_sequence: Option<i64>,
    /// The `utime` of the status it answers.
    pub utime: i64,
    /// Its joint setpoints (rad); `None` for a HOLD or a malformed one.
    pub position: Option<JointVector>,
}

/// What the cycle commands: a HOLD (stay where the unit stands) or a
/// joint position setpoint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointCommand {
    /// The status's `utime` this answers (0 when it had none).
    pub utime: i64,
    /// Our numbering of commands.
    pub sequence: i64,
    /// The status sequence this answers.
    pub status_sequence: i64,
    /// HOLD: no motion; `position` is then the measured pose.
    pub hold: bool,
    /// Joint setpoints (rad).
    pub position: JointVector,
}

/// Where one item of an [`ArmStatus`] comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The unit says it.
    Given,
    /// The adapter works it out (how, in words).
    Derived(&'static str),
}

/// What a unit protocol provides, item by item.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Provides {
    /// The unit's clock (`ArmStatus::utime`).
    pub clock: Source,
    /// The status numbering.
    pub sequence: Source,
    /// The unit's state.
    pub state: Source,
    /// Which of our commands the unit applied.
    pub applied: Source,
    /// Joint velocities.
    pub velocity: Source,
}

impl std::fmt::Display for Provides {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = |x: &Source| match x {
            Source::Given => "given".to_owned(),
            Source::Derived(how) => format!("derived ({how})"),
        };
        write!(
            f,
            "clock {}; sequence {}; state {}; command applied {}; velocity {}",
            s(&self.clock),
            s(&self.sequence),
            s(&self.state),
            s(&self.applied),
            s(&self.velocity)
        )
    }
}

/// Why a status was refused (counted by the loop; nothing is answered).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StatusRefused {
    /// Not a status of this protocol.
    #[error("status does not decode")]
    Decode,
    /// Not seven joints.
    #[error("status has {0} joints, the arm has 7")]
    JointCount(usize),
    /// A NaN or infinite joint (from 1).
    #[error("status joint {0} is not finite")]
    NotFinite(usize),
    /// Older than the last status taken (a single one; a run of them is a restart).
    #[error("status time went backwards")]
    Backwards,
    /// The same time as the last one (a duplicate).
    #[error("status repeats the last one's time")]
    Repeated,
    /// The unit's clock leapt ahead of the time the statuses took to
    /// arrive (a clock fault: a single one is refused, a run of them is a
    /// restart).
    #[error("status time leaps {0} ms ahead of its arrival: a clock fault")]
    ClockLeap(i64),
}

/// What an adapter refused or changed, by cause (`unit` in `bridge run
/// --stats-json`; zero where the protocol has no such case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct AdapterCounts {
    /// Statuses back in time (reordered, or a restart being confirmed).
    pub backwards: u64,
    /// Clock faults: runs of statuses whose time leapt ahead of their
    /// arrival (each run counted once; its statuses are refused until a run
    /// long enough shows a restart).
    pub clock_leaps: u64,
    /// New streams after the first (unit restarts the adapter saw).
    pub restarts: u64,
    /// Cycles kept quiet in the unit's start guard.
    pub start_quiet: u64,
    /// Commands moved inside the joint limits' margin.
    pub limit_clamped: u64,
    /// Statuses whose applied-command echo was not believed: it matched
    /// none of our recent commands, or lay farther from the measured
    /// joints than the unit can lag ([`MAX_LAG`]), and was not the unit's
    /// own hold at the measured pose. The arm is then commanded from the
    /// measured pose.
    pub echo_untrusted: u64,
    /// Statuses whose echo was an older command of ours than one echoed
    /// before: the link delivered a command late and the unit applied it
    /// after a newer one (a link that reorders commands).
    pub late_echoes: u64,
    /// Entries into a robot mode in which the unit takes no command (the
    /// Panda's reflex, user stop, error recovery, guiding).
    pub mode_faults: u64,
    /// Entries into a low command success rate (the Panda's libfranka
    /// receiving too few of our commands in time).
    pub success_rate_low: u64,
    /// Answers not sent because the unit was READY after it had held a
    /// command of ours (Drake's drivers: it holds that one; a command from
    /// the measured pose would step its setpoint back).
    pub ready_silent: u64,
}

/// How long (s) a unit's measured joints may lag its setpoint: a joint
/// servo tracking at its speed limit v_max stands at most `v_max · MAX_LAG`
/// behind it (sim-arm's critically damped servo at ω = 30 rad/s lags by
/// 2ζ/ω = 67 ms; a stiff industrial position loop, by far less). An
/// applied-command echo farther than that from the measured joints is not
/// believed, and no command is sent that leads the measured joints by more
/// (`docs/safety.md` § What the bridge trusts).
pub const MAX_LAG: f64 = 0.1;

/// One arm unit protocol: the adapter between its wire messages and the
/// cycle's typed values. Allocation-free after the first message.
pub trait UnitProtocol: std::fmt::Debug + Send {
    /// The name `--unit` takes.
    fn name(&self) -> &'static str;
    /// What the unit gives and what is derived.
    fn provides(&self) -> Provides;
    /// Decode a status payload received at `t` (s, the loop's clock) into
    /// `out`; a refused status leaves `out` as it was.
    fn read(&mut self, payload: &[u8], t: f64, out: &mut ArmStatus) -> Result<(), StatusRefused>;
    /// The adapter's last change to the cycle's answer to `status`, in the
    /// cycle's terms (what the unit would change itself, such as a clamp
    /// inside its joint limits), before the cycle checks it
    /// ([`crate::cycle::Cycle::answer`]). `false`: send nothing this time
    /// (the unit must not be commanded now, or a HOLD is better said by
    /// silence). The default changes nothing.
    fn shape(&mut self, _status: &ArmStatus, _cmd: &mut JointCommand) -> bool {
        true
    }
    /// Encode exactly `cmd`, as shaped and checked, into `payload`
    /// (cleared first): no change to it is made here, so what is sent is
    /// what was checked.
    fn encode(&mut self, status: &ArmStatus, cmd: &JointCommand, payload: &mut Vec<u8>);
    /// Decode `payload` as [`UnitProtocol::read`] would, changing nothing
    /// that a later `read` or `write` depends on: the pre-warm pass's touch
    /// of the decode path (docs/performance.md § A warm cycle). The
    /// default does nothing.
    fn warm(&mut self, _payload: &[u8]) {}
    /// How far inside the arm's joint limits the unit clamps its
    /// setpoints (rad): the cycle keeps its commands there, so that the
    /// unit never changes what was checked. The default is 0.
    fn limit_margin(&self) -> f64 {
        0.0
    }
    /// The most one command may move the unit's setpoint, in periods at
    /// the speed limits, from *every* setpoint the unit may still hold when
    /// it lands (from the one its status says it applied to the newest
    /// sent), or `None` when the unit takes every command in order and
    /// checks the stream's continuity itself (standoff's protocol). A unit
    /// that applies only the newest command each period (Drake's iiwa
    /// driver) moves its setpoint from any of them, since two commands that
    /// land in one period leave the first unapplied. The default is `None`.
    fn step_from_every_held(&self) -> Option<f64> {
        None
    }
    /// A command payload of this protocol, as sent: the status it
    /// answers and its setpoints (`bridge replay` matches a recorded
    /// command to the status it answered by this). `None`: not a command
    /// of this protocol. The default knows none.
    fn decode_sent(&mut self, _payload: &[u8]) -> Option<SentCommand> {
        None
    }
    /// What it refused or changed so far.
    fn counts(&self) -> AdapterCounts {
        AdapterCounts::default()
    }
}

/// The unit protocols `--unit` knows (the wire crate's table,
/// `standoff_lcm::units`, shared with `sim-arm`).
pub const UNITS: [&str; 3] = standoff_lcm::units::NAMES;

pub use standoff_lcm::units::{UnitKind, UnknownUnit};

/// The adapter for `--unit NAME`, for an arm of `model`.
pub fn by_name(
    name: &str,
    model: &controller::model::ArmModel,
) -> Result<Box<dyn UnitProtocol>, UnknownUnit> {
    Ok(match UnitKind::parse(name)? {
        UnitKind::Standoff => Box::new(standoff::Standoff::default()),
        UnitKind::DrakeIiwa => Box::new(drake_iiwa::DrakeIiwa::new(model)),
        UnitKind::DrakePanda => Box::new(drake_panda::DrakePanda::new(model)),
    })
}

/// Copy `v` into a joint vector when it has exactly 7 finite values.
fn joints(v: &[f64]) -> Result<JointVector, StatusRefused> {
    if v.len() != N_JOINTS {
        return Err(StatusRefused::JointCount(v.len()));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(StatusRefused::NotFinite(i + 1));
    }
    Ok(JointVector::from_column_slice(v))
}
