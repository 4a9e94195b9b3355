//! One servo cycle of the bridge, pure: no sockets, no clock (times are
//! passed in, in seconds on any monotonic base), so a recorded run replays
//! exactly.
//!
//! On each arm status: validate the measured joints, move the active arm in
//! the detection database (FK), detect, integrate the teleop reference,
//! perturb it by the avoidance controller, and turn the commanded task
//! coordinates into joint setpoints by configuration control (speed-limited
//! to one period). Allocation-free after the first cycle.
//!
//! ## Watchdogs
//! - **Teleop dead-man:** the reference moves only while the latest teleop
//!   command is enabled and younger than `teleop_timeout` (100 ms); else it
//!   holds.
//! - **Stale status:** a status arriving more than `status_timeout` after
//!   the previous one, or a READY status (the unit holds its measured
//!   position: a fresh start, or its command watchdog tripped), is a re-sync.
//!   Holding, the unit's setpoint is its measured pose, so the joint command
//!   restarts from there; still SERVOING, its setpoint is our last command,
//!   so the joint command goes on from that (either way the next command
//!   cannot jump).
//!   If the status numbering follows on (the same unit, merely late, or
//!   statuses a stalled bridge left unanswered) and a holding unit's pose is
//!   near our last command, the reference, the avoidance state and a
//!   running trajectory are kept; after
//!   a restart of the unit (numbering starts over), a first status, IDLE or
//!   FAULT, the reference is re-seeded from the measured pose as well and
//!   the avoidance state cleared.
//! - **Teleop into an obstacle is nullified** (the paper's Experiment 6):
//!   while the tool-tip zone is intruded, the component of a teleop motion
//!   toward each of its obstacles (along P → Q reversed; a corner has two
//!   or three) is removed before it enters the reference. Otherwise a held stick winds the reference ever deeper
//!   into the obstacle: the perturbation needed grows past what the spring
//!   part can hold, and the operator must back out of the wound-up
//!   reference before the arm moves away. With avoidance off, nothing is
//!   nullified: the same commands then go where they point.
//! - A status that is not SERVOING/READY (IDLE, FAULT) is answered with
//!   HOLD, which also acknowledges a fault; motion resumes from the
//!   measured pose.
//!
//! ## Trajectory commands
//! A trajectory command moves the reference to a task-space goal on
//! synchronised trapezoids ([`TaskTrajectory`]) at a fraction of the task
//! speed limits; avoidance perturbs it like any reference. An enabled
//! teleop motion, a `STOP`, a unit fault or restart (a status sequence that
//! does not follow on) cancels it: the reference then stays where the
//! trajectory had brought it. After statuses that are merely late (a stall
//! longer than the status timeout, no status lost) the trajectory is
//! re-planned from the reference to the same goal.
//!
//! ## Parameters on line
//! [`Cycle::on_parameters`] applies avoidance on/off, a global stand-off
//! d_r and the detection threshold, all or nothing, after validation:
//! 0 < d_r ≤ threshold, and the threshold no larger than the one the
//! obstacle lists were built for (raising it further would need new lists,
//! which would allocate in the loop).

mod period;

use crate::protocol::{ArmStatus, JointCommand, StatusRefused, UnitProtocol, UnitState};
use controller::avoidance::{self, ArmPoints, Avoidance, AvoidanceParams};
use controller::config_control::{self, Params, TaskTarget};
use controller::detection::{Database, DetectionReport, Detector, Zone};
use controller::guard::{Guard, GuardOutcome, GuardParams};
use controller::kinematics::Capsule;
use controller::sensing::{RangeRefused, Reading, Sensing, SensingParams};
use controller::trajectory::{TaskTrajectory, TaskVector};
use controller::{JointVector, N_JOINTS, Vec3, so3};
use period::UnitPeriod;
use standoff_lcm::types::{ParameterCommand, Range, TeleopCommand, TrajectoryCommand};

/// The most unit periods one cycle's teleop motion covers: skipped
/// statuses are made up, a stall beyond this is not (20 ms at 400 Hz).
pub const TELEOP_CATCH_UP: f64 = 8.0;

/// The most unit periods of motion at the speed limits one joint step
/// covers (10 ms at 400 Hz); what the reference moved beyond it is caught
/// up over the next cycles. No more than a unit's jump allowance (4
/// periods for sim-arm): a link that reorders can deliver a command just
/// after the one before it, so one command's motion is all the unit sees.
/// At 8 (the teleop cap, which it was), the fast push over a link
/// jittered 10 ± 10 ms both ways kept 8.86 cm of the 10 cm stand-off;
/// at 4, 9.06 cm (`tests/tests/link.rs`, 40 seeds).
pub const STEP_PERIODS: f64 = 4.0;

/// How many recent commands the cycle remembers (by sequence).
pub const SENT_RING: usize = 32;

/// The ring slot of command number `seq` (`seq` mod [`SENT_RING`], ≥ 0).
fn sent_slot(seq: i64) -> usize {
    usize::try_from(seq.rem_euclid(SENT_RING as i64)).unwrap_or(0)
}

/// A new joint command stays within this many unit periods at the speed
/// limits of the setpoint the unit last applied (it refuses a jump beyond
/// a few periods): a lost command never makes the next one a jump.
pub const APPLIED_ALLOWANCE: f64 = 3.0;

/// Commands the unit has not applied, in a row, after which teleop motion
/// is not integrated (40 ms at 400 Hz: a round trip of 5 ± 5 ms each way
/// leaves up to 8 in flight).
pub const UNAPPLIED_HOLD: i64 = 16;

/// A holding unit's pose must lie this close to the last joint command
/// (rad, every joint) for a late status stream to be re-synced rather than
/// re-seeded.
pub const RESYNC_POSE_TOLERANCE: f64 = 0.05;

/// A stand-off set over the wire must lie this far above the largest
/// hard floor (m).
pub const STAND_OFF_ABOVE_FLOOR: f64 = 0.01;

/// Settings of the cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleConfig {
    /// The active arm (index into the database's arms).
    pub arm: usize,
    /// The avoidance controller's gains and loops (docs/method.md §6).
    pub avoidance: AvoidanceParams,
    /// Configuration-control iterations per cycle (at most).
    pub iterations: usize,
    /// Configuration control stops when the task error is below this (m;
    /// rad for the orientation and arm angle):
    /// `controller::config_control::SERVO_TOLERANCE` by default, one
    /// iteration per moving cycle.
    pub tolerance: f64,
    /// A teleop command older than this (s) moves nothing (the dead-man).
    pub teleop_timeout: f64,
    /// A gap between statuses longer than this (s) re-syncs the cycle.
    pub status_timeout: f64,
    /// Largest teleop rates accepted (m/s, rad/s); larger ones are clamped.
    /// Increments are fed into the reference no faster than these either.
    pub max_linear_rate: f64,
    /// See `max_linear_rate`.
    pub max_angular_rate: f64,
    /// Largest arm-angle rate (rad/s): the elbow swings on a circle of up
    /// to the upper arm's length, so this is kept below the tool's.
    pub max_arm_angle_rate: f64,
    /// Largest increment one teleop message may ask for (m; rad for the
    /// rotation and the arm angle), and the most that may wait to be fed in.
    pub max_increment: f64,
    /// The leash (m): teleop may not take the commanded tool position more
    /// than this from the achieved one (a held or cut arm does not let the
    /// command run ahead; `docs/safety.md`).
    pub leash: f64,
    /// The same leash for the tool's orientation and the arm angle (rad):
    /// teleop may not turn either more than this from where the arm is (an
    /// orientation or arm angle the arm cannot reach holds at the boundary
    /// instead of winding away).
    pub angle_leash: f64,
    /// Teleop toward the tool tip's nearest obstacle slows as if braking at
    /// this (m/s²) to stop at the stand-off (with nullification on).
    pub teleop_deceleration: f64,
    /// Remove the part of a teleop motion that points into an intruded
    /// tool-tip zone (Experiment 6). Off, teleop is a planned reference that
    /// avoidance alone keeps off the obstacle (Experiments 1–5).
    pub nullify_teleop: bool,
    /// The hard clearance guard (`controller::guard`, `docs/safety.md`).
    pub guard: GuardParams,
    /// Whether a parameter command may turn avoidance off (the bridge's
    /// `--allow-remote-avoidance-off`; refused by default).
    pub allow_remote_avoidance_off: bool,
    /// Detection carries bounds from cycle to cycle (the default; the same
    /// report, less work: `controller::detection::Detector`), or queries
    /// every pair afresh (`--fresh-detection`, for comparison).
    pub coherent_detection: bool,
    /// How long (s) the unit's measured joints may lag its setpoint
    /// ([`crate::protocol::MAX_LAG`] by default): no command is sent that
    /// leads the measured joints by more than `v_max · max_lag` plus the
    /// periods a step may span (the last check, [`Cycle::answer`]).
    pub max_lag: f64,
    /// Commands stay this far inside the joint limits (rad; the unit's
    /// own margin, where it clamps: 1° for Drake's iiwa driver, 0 for
    /// standoff's protocol).
    pub limit_margin: f64,
    /// The most a command may move the unit's setpoint from every command
    /// it may still hold (periods at the speed limits; `None`: from the one
    /// it applied, by `3 + n` periods): the unit protocol's
    /// [`crate::protocol::UnitProtocol::step_from_every_held`].
    pub step_from_every_held: Option<f64>,
    /// How proximity readings are judged (`controller::sensing`,
    /// docs/sensing.md); the guard's `obstacle_speed` is used for their growth.
    pub sensing: SensingParams,
}

impl Default for CycleConfig {
    fn default() -> Self {
        CycleConfig {
            arm: 0,
            avoidance: AvoidanceParams::default(),
            iterations: 3,
            tolerance: controller::config_control::SERVO_TOLERANCE,
            teleop_timeout: 0.1,
            status_timeout: 0.1,
            max_linear_rate: 0.25,
            max_angular_rate: 1.0,
            max_arm_angle_rate: 0.5,
            max_increment: 0.05,
            leash: 0.05,
            angle_leash: 0.3,
            teleop_deceleration: 0.5,
            nullify_teleop: true,
            guard: GuardParams::default(),
            allow_remote_avoidance_off: false,
            sensing: SensingParams::default(),
            coherent_detection: true,
            max_lag: crate::protocol::MAX_LAG,
            limit_margin: 0.0,
            step_from_every_held: None,
        }
    }
}

/// Why a cycle could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CycleError {
    /// The avoidance settings are refused.
    #[error("avoidance: {0}")]
    Avoidance(#[from] controller::avoidance::AvoidanceError),
    /// The guard's settings are refused.
    #[error("guard: {0}")]
    Guard(#[from] controller::guard::GuardError),
    /// An operator limit out of its range.
    #[error("{name} must be finite and in {range}, got {value}")]
    Limit {
        /// Which limit.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        range: &'static str,
    },
}

impl CycleConfig {
    /// The operator limits are finite and positive; the rate limits are at
    /// most what a person could mean (10 m/s, 10 rad/s), the leash and the
    /// largest increment at most 10 m (no limit within an arm's reach).
    pub fn validate(&self) -> Result<(), CycleError> {
        if let Some(b) = self.step_from_every_held
            && !(b > 0.0 && b <= 16.0)
        {
            return Err(CycleError::Limit {
                name: "the step from every held setpoint",
                value: b,
                range: "(0, 16] periods",
            });
        }
        if !(self.limit_margin >= 0.0 && self.limit_margin <= 0.1) {
            return Err(CycleError::Limit {
                name: "the joint-limit margin",
                value: self.limit_margin,
                range: "[0, 0.1] rad",
            });
        }
        let checks: [(&'static str, f64, f64, &'static str); 10] = [
            ("the unit's largest lag", self.max_lag, 10.0, "(0, 10] s"),
            ("the configuration-control tolerance", self.tolerance, 1e-3, "(0, 1e-3] m"),
            ("the tool speed limit", self.max_linear_rate, 10.0, "(0, 10] m/s"),
            ("the tool turn-rate limit", self.max_angular_rate, 10.0, "(0, 10] rad/s"),
            ("the arm-angle rate limit", self.max_arm_angle_rate, 10.0, "(0, 10] rad/s"),
            ("the largest increment", self.max_increment, 10.0, "(0, 10] m"),
            ("the leash", self.leash, 10.0, "(0, 10] m"),
            ("the angle leash", self.angle_leash, std::f64::consts::PI, "(0, π] rad"),
            ("the teleop deceleration", self.teleop_deceleration, 100.0, "(0, 100] m/s²"),
            ("the teleop timeout", self.teleop_timeout, 10.0, "(0, 10] s"),
        ];
        for (name, value, max, range) in checks {
            if !(value > 0.0 && value <= max) {
                return Err(CycleError::Limit { name, value, range });
            }
        }
        Ok(())
    }
}

/// Why a message was refused (counted by the caller).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    /// The unit's adapter refused the status.
    #[error("{0}")]
    Status(StatusRefused),
    /// A joint (from 1) the arm cannot be at.
    #[error("status joint {0} is not finite or outside its limits")]
    BadJoint(usize),
    /// A NaN or infinite rate or increment.
    #[error("teleop command has non-finite values")]
    BadTeleop,
    /// An unknown teleop mode.
    #[error("teleop mode {0} is neither rate (0) nor increment (1)")]
    TeleopMode(i8),
}

/// Why a parameter command was refused (nothing of it was applied).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ParameterRefused {
    /// No known bit of `set` is on.
    #[error("nothing to set (set = {0:#x})")]
    NothingToSet(i32),
    /// A stand-off that is not a positive length.
    #[error("stand-off {0} m must be finite and > 0")]
    StandOff(f64),
    /// A stand-off too near the hard floor.
    #[error(
        "stand-off {stand_off} m is below {min} m: 1 cm above the hard floor {floor} m (the floors are set at start)"
    )]
    StandOffNearFloor {
        /// The stand-off asked for (m).
        stand_off: f64,
        /// The least allowed (m).
        min: f64,
        /// The largest floor (m).
        floor: f64,
    },
    /// Avoidance off from the wire, not allowed at start.
    #[error(
        "turning avoidance off over the wire is refused (start the bridge with --allow-remote-avoidance-off)"
    )]
    AvoidanceOff,
    /// A threshold that is not a positive length.
    #[error("detection threshold {0} m must be finite and > 0")]
    Threshold(f64),
    /// A threshold beyond what the obstacle lists cover.
    #[error("detection threshold {threshold} m is above {max} m, what the obstacle lists were built for")]
    ThresholdAboveLists {
        /// The threshold asked for (m).
        threshold: f64,
        /// What the lists were built for (m).
        max: f64,
    },
    /// A stand-off the detection would never see entered.
    #[error("stand-off {stand_off} m is beyond the detection threshold {threshold} m")]
    StandOffBeyondThreshold {
        /// The stand-off (m).
        stand_off: f64,
        /// The threshold (m).
        threshold: f64,
    },
}

/// Why a trajectory command was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryRefused {
    /// Neither GOTO nor STOP.
    #[error("unknown trajectory mode {0}")]
    Mode(i8),
    /// A NaN or infinite target coordinate (0–6).
    #[error("target coordinate {0} is not finite")]
    NotFinite(usize),
    /// A speed fraction out of (0, 1].
    #[error("speed {0} must be in (0, 1]")]
    Speed(f64),
    /// A target the arm cannot reach.
    #[error("target is {distance:.3} m from the shoulder, beyond the arm's reach {reach:.3} m")]
    OutOfReach {
        /// Its distance from the shoulder (m).
        distance: f64,
        /// The arm's reach (m).
        reach: f64,
    },
    /// No status yet: nothing to plan from.
    #[error("no reference yet (no arm status received)")]
    NoReference,
    /// A path through an obstacle's hard floor.
    #[error("the tool's straight path to the target passes {depth:.3} m inside the hard floor of `{object}`")]
    IntoObstacle {
        /// The obstacle.
        object: String,
        /// How far inside its floor (m).
        depth: f64,
    },
}

/// A trajectory's goal, kept so the profile can be re-planned.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Goal {
    position: Vec3,
    rotation: nalgebra::Matrix3<f64>,
    /// Arm angle as commanded (wrapped to the reference's turn at planning).
    phi: f64,
    speed: f64,
}

/// A running trajectory: the profile, when it started, and its goal.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Running {
    profile: TaskTrajectory,
    start: f64,
    goal: Goal,
}

/// What one cycle decided, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleOutcome {
    /// The reference task coordinates (before avoidance).
    pub reference: Option<TaskTarget>,
    /// The commanded task coordinates (after avoidance).
    pub commanded: Option<TaskTarget>,
    /// Whether teleop moved the reference this cycle.
    pub teleop_active: bool,
    /// The cycle re-seeded from the measured pose (first status, gap, fault).
    pub reseeded: bool,
    /// What the hard guard did to this cycle's joint step.
    pub guard: GuardOutcome,
    /// Teleop motion was dropped at the leash this cycle.
    pub leashed: bool,
    /// The operator asked for motion this cycle (a fresh, enabled teleop
    /// command with a rate or an increment waiting), whatever became of it.
    pub teleop_asked: bool,
    /// The command to be sent failed the last check from the measured
    /// joints, and a HOLD at the measured pose went instead.
    pub unsent: Option<SentRefused>,
    /// What configuration control reached this cycle and what held it
    /// back (before the reach, limit and guard stages).
    pub solve: Option<config_control::Outcome>,
}

/// Why the last check refused what was to be sent ([`Cycle::answer`]).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SentRefused {
    /// A joint would lead the measured one by more than the unit can lag.
    #[error(
        "joint {joint} would lead the measured joint by {lead:.4} rad, more than the {allowed:.4} rad the unit can lag"
    )]
    Lead {
        /// The joint (from 1).
        joint: usize,
        /// How far ahead (rad).
        lead: f64,
        /// How far ahead it may be (rad).
        allowed: f64,
    },
    /// The path from the measured joints to it enters a floor.
    #[error("the path from the measured joints to it enters an obstacle's hard floor")]
    Floor,
}

/// The bridge's per-cycle state.
#[derive(Debug)]
pub struct Cycle {
    /// The settings it runs with.
    pub config: CycleConfig,
    /// The arms and obstacles (the active arm at the last status).
    pub db: Database,
    detector: Detector,
    avoidance: Avoidance,
    guard: Guard,
    reference: Option<TaskTarget>,
    q_cmd: JointVector,
    last_status_t: Option<f64>,
    teleop: TeleopCommand,
    teleop_t: Option<f64>,
    /// Increments received and not yet fed into the reference (linear m,
    /// rotation vector rad, arm angle rad).
    pending: (Vec3, Vec3, f64),
    command: JointCommand,
    seq: i64,
    trajectory: Option<Running>,
    last_sequence: Option<i64>,
    /// The last status's `utime` (the unit's clock, µs).
    last_utime: Option<i64>,
    /// Whether the last status's Δt came from the unit's clock.
    pub unit_clock: bool,
    /// Our recent commands by sequence: the setpoint the unit holds is the
    /// one its status says it applied.
    sent: [(i64, JointVector); SENT_RING],
    /// The unit's servo period, learnt from its statuses; 2.5 ms until
    /// measured.
    period: UnitPeriod,
    /// The threshold the obstacle lists were built for (m).
    max_threshold: f64,
    /// What the last cycle did.
    pub outcome: CycleOutcome,
    /// The last cycle's reference and commanded task coordinates.
    outcome_last: Option<(TaskTarget, TaskTarget)>,
    /// The link is at fault (a second status stream): answer with HOLD.
    link_hold: bool,
    /// Our commands the unit had not applied at the last status.
    unapplied: i64,
    /// Commands older than the applied one the link may still deliver
    /// (the status's [`ArmStatus::late_commands`]).
    late: i64,
    /// While the unit holds (READY): the first of our commands sent since
    /// it began to (the ones it may still latch).
    ready_from: Option<i64>,
    /// The last joint setpoint sent since the last re-seed.
    last_sent: Option<JointVector>,
    /// The proximity sensors' readings, judged (docs/sensing.md).
    pub sensing: Sensing,
}

/// `v` shortened to at most `max` (NaN-safe: a non-finite `v` is zero; a
/// finite one too large to square is scaled down first).
fn cap(v: Vec3, max: f64) -> Vec3 {
    let big = v.amax();
    let v = if big.is_finite() && big > 1.0 { v / big } else { v };
    let n = v.norm();
    if !n.is_finite() {
        Vec3::zeros()
    } else if n > max {
        v * (max / n)
    } else {
        v
    }
}

impl Cycle {
    /// A cycle on `db` (validated settings; nothing commanded before the first status).
    pub fn new(db: Database, mut config: CycleConfig) -> Result<Self, CycleError> {
        config.validate()?;
        // The paper's zone rule runs the paper's elbow zone too: the arm
        // angle alone (docs/avoidance.md § The elbow's authority).
        if db.zone_rule == controller::detection::ZoneRule::NearestPoint {
            config.avoidance.elbow_tool_below = 0.0;
        }
        let mut detector = Detector::new(&db);
        detector.set_coherent(config.coherent_detection);
        let avoidance = Avoidance::new(config.avoidance)?;
        let guard = Guard::new(&db, config.arm, config.avoidance.stand_off, config.guard)?;
        let q = db.arms[config.arm].pose.q;
        let max_threshold = db.threshold;
        config.sensing.obstacle_speed = config.guard.obstacle_speed;
        let sensing = Sensing::new(&db, config.sensing);
        Ok(Cycle {
            config,
            db,
            detector,
            avoidance,
            guard,
            reference: None,
            q_cmd: q,
            last_status_t: None,
            teleop: TeleopCommand::default(),
            teleop_t: None,
            pending: (Vec3::zeros(), Vec3::zeros(), 0.0),
            command: JointCommand { hold: true, position: q, ..Default::default() },
            seq: 0,
            trajectory: None,
            period: UnitPeriod::new(0.0025),
            last_sequence: None,
            last_utime: None,
            unit_clock: false,
            sent: [(-1, q); SENT_RING],
            max_threshold,
            outcome: CycleOutcome::default(),
            outcome_last: None,
            link_hold: false,
            unapplied: 0,
            late: 0,
            ready_from: None,
            last_sent: None,
            sensing,
        })
    }

    /// Take one proximity reading received at `t` (docs/sensing.md): the
    /// sensor by name, the reading judged against the arm where the last
    /// status put it. Allocation-free.
    pub fn on_range(&mut self, r: &Range, t: f64) -> Result<(), RangeRefused> {
        let Some(i) = Sensing::sensor_index(&self.db, &r.sensor) else {
            self.sensing.counters.unknown_sensor += 1;
            return Err(RangeRefused::UnknownSensor);
        };
        let range = match r.status {
            Range::STATUS_HIT => Some(r.range),
            Range::STATUS_NO_RETURN => None,
            // The sensor says its reading is bad: not a reading.
            _ => Some(f64::NAN),
        };
        self.sensing.on_reading(&self.db, i, &Reading { stamp: r.utime, range }, t)
    }

    /// The stand-off distance in force: the global override, else the
    /// database's default (objects may carry their own).
    pub fn stand_off(&self) -> f64 {
        self.config.avoidance.stand_off.unwrap_or(self.db.stand_off)
    }

    /// The stand-off d_r in force for this proximity's object: the global
    /// override, else the object's own (the `e = d_r − d_m` of eq. 1).
    pub fn stand_off_for(&self, p: &controller::detection::Proximity) -> f64 {
        self.config.avoidance.stand_off.unwrap_or(p.stand_off)
    }

    /// The largest detection threshold [`Cycle::on_parameters`] accepts.
    pub fn max_threshold(&self) -> f64 {
        self.max_threshold
    }

    /// Whether a trajectory command is being followed.
    pub fn trajectory_active(&self) -> bool {
        self.trajectory.is_some()
    }

    /// Apply an operator's parameter command: validated as a whole, then
    /// applied as a whole (a refusal changes nothing).
    pub fn on_parameters(&mut self, c: &ParameterCommand) -> Result<(), ParameterRefused> {
        let known = ParameterCommand::SET_AVOIDANCE
            | ParameterCommand::SET_STAND_OFF
            | ParameterCommand::SET_THRESHOLD;
        if c.set & known == 0 {
            return Err(ParameterRefused::NothingToSet(c.set));
        }
        let mut threshold = self.db.threshold;
        if c.set & ParameterCommand::SET_THRESHOLD != 0 {
            let t = c.detection_threshold;
            if !(t.is_finite() && t > 0.0) {
                return Err(ParameterRefused::Threshold(t));
            }
            if t > self.max_threshold {
                return Err(ParameterRefused::ThresholdAboveLists { threshold: t, max: self.max_threshold });
            }
            threshold = t;
        }
        let mut params = self.config.avoidance;
        if c.set & ParameterCommand::SET_STAND_OFF != 0 {
            let d = c.stand_off;
            if !(d.is_finite() && d > 0.0) {
                return Err(ParameterRefused::StandOff(d));
            }
            // The guard's floors are fixed at start; a stand-off at or under
            // them would leave the PI loop nothing to work in.
            let floor = self.guard.max_floor();
            let min = floor + STAND_OFF_ABOVE_FLOOR;
            // 1 nm of slack: 0.05 + 0.01 is 0.060000000000000005 in binary,
            // and 0.06 is what the docs say is the least.
            if self.guard.params().enabled && d < min - 1e-9 {
                return Err(ParameterRefused::StandOffNearFloor { stand_off: d, min, floor });
            }
            params.stand_off = Some(d);
        }
        // Every stand-off that will be in force must lie within the threshold.
        let largest = match params.stand_off {
            Some(d) => d,
            None => self.db.objects.iter().map(|o| o.stand_off).fold(self.db.stand_off, f64::max),
        };
        if largest > threshold {
            return Err(ParameterRefused::StandOffBeyondThreshold { stand_off: largest, threshold });
        }
        if c.set & ParameterCommand::SET_AVOIDANCE != 0 {
            if !c.avoidance_enabled && params.enabled && !self.config.allow_remote_avoidance_off {
                return Err(ParameterRefused::AvoidanceOff);
            }
            params.enabled = c.avoidance_enabled;
        }
        // Validated above; set_params checks the same ranges again.
        if self.avoidance.set_params(params).is_err() {
            return Err(ParameterRefused::StandOff(c.stand_off));
        }
        self.config.avoidance = params;
        self.db.threshold = threshold;
        Ok(())
    }

    /// Take a trajectory command received at time `t`.
    pub fn on_trajectory(&mut self, c: &TrajectoryCommand, t: f64) -> Result<(), TrajectoryRefused> {
        match c.mode {
            TrajectoryCommand::MODE_STOP => {
                self.trajectory = None;
                return Ok(());
            }
            TrajectoryCommand::MODE_GOTO => {}
            m => return Err(TrajectoryRefused::Mode(m)),
        }
        if let Some(i) = c.target.iter().position(|x| !x.is_finite()) {
            return Err(TrajectoryRefused::NotFinite(i));
        }
        if !(c.speed > 0.0 && c.speed <= 1.0) {
            return Err(TrajectoryRefused::Speed(c.speed));
        }
        let a = &self.db.arms[self.config.arm];
        let goal_p = Vec3::new(c.target[0], c.target[1], c.target[2]);
        let distance = (goal_p - a.shoulder).norm();
        let reach = a.reach[2];
        if distance > reach {
            return Err(TrajectoryRefused::OutOfReach { distance, reach });
        }
        // The tool tip's straight path (a capsule of the tool's radius) must
        // keep every floor; the guard would stop it there anyway, but a goal
        // it cannot reach is refused with the reason rather than followed.
        if let Some(r) = self.reference {
            let path = Capsule { a: r.position, b: goal_p, radius: a.model.radii.tool };
            if let Some((object, depth)) = self.path_into_floor(&path) {
                return Err(TrajectoryRefused::IntoObstacle { object, depth });
            }
        }
        let goal = Goal {
            position: goal_p,
            rotation: so3::from_rpy(c.target[3], c.target[4], c.target[5]),
            phi: c.target[6],
            speed: c.speed,
        };
        self.plan(goal, t)
    }

    /// The object whose floor a tool-sized capsule enters, and how deep.
    fn path_into_floor(&self, path: &Capsule) -> Option<(String, f64)> {
        let arm = self.config.arm;
        let g = &self.guard;
        let m = controller::detection::margins(&self.db, arm, &[*path; 3], g.floors(), g.horizon());
        let worst = m.segment[2].min(m.moving[2]);
        if worst >= 0.0 {
            return None;
        }
        // Which object: the one with the least margin (rare: refusals only).
        let mut name = String::from("an obstacle");
        let mut least = f64::INFINITY;
        for (i, o) in self.db.objects.iter().enumerate() {
            if o.arm == Some(arm) {
                continue;
            }
            let mut floors = vec![f64::NEG_INFINITY; self.db.objects.len()];
            floors[i] = g.floor(i);
            let mi = controller::detection::margins(&self.db, arm, &[*path; 3], &floors, g.horizon());
            let v = mi.segment[2].min(mi.moving[2]);
            if v < least {
                least = v;
                name.clone_from(&o.name);
            }
        }
        Some((name, -worst))
    }

    /// Start a profile from the reference to `goal` at time `t`.
    fn plan(&mut self, goal: Goal, t: f64) -> Result<(), TrajectoryRefused> {
        let Some(r) = self.reference else { return Err(TrajectoryRefused::NoReference) };
        let rot = so3::log(&(goal.rotation * r.rotation.transpose()));
        let phi = r.phi + controller::arm_angle::wrap(goal.phi - r.phi);
        let p = goal.position;
        let start =
            TaskVector::from_column_slice(&[r.position.x, r.position.y, r.position.z, 0.0, 0.0, 0.0, r.phi]);
        let end = TaskVector::from_column_slice(&[p.x, p.y, p.z, rot.x, rot.y, rot.z, phi]);
        let (v, w) = (self.config.max_linear_rate * goal.speed, self.config.max_angular_rate * goal.speed);
        let v_max = TaskVector::from_column_slice(&[v, v, v, w, w, w, w]);
        // Reach full speed in half a second.
        let a_max = v_max * 2.0;
        match TaskTrajectory::new(&start, &end, &v_max, &a_max, r.rotation) {
            Ok(profile) => {
                self.trajectory = Some(Running { profile, start: t, goal });
                Ok(())
            }
            Err(_) => Err(TrajectoryRefused::NotFinite(0)),
        }
    }

    /// The last command, as checked (and, through [`Cycle::answer`], as sent).
    pub fn last_command(&self) -> &JointCommand {
        &self.command
    }

    /// The last detection.
    pub fn detection(&self) -> &DetectionReport {
        self.detector.report()
    }

    /// The avoidance controller.
    pub fn avoidance(&self) -> &Avoidance {
        &self.avoidance
    }

    /// The avoidance controller, to change its parameters.
    pub fn avoidance_mut(&mut self) -> &mut Avoidance {
        &mut self.avoidance
    }

    /// Hold the arm while the link is at fault (the loop sees a second
    /// status stream and cannot tell which is the unit): statuses are
    /// answered with HOLD, as for a unit that is not servoing.
    pub fn set_link_hold(&mut self, hold: bool) {
        self.link_hold = hold;
    }

    /// The hard clearance guard (its floors and tuning).
    pub fn guard(&self) -> &Guard {
        &self.guard
    }

    /// Take a teleop command received at time `t`.
    pub fn on_teleop(&mut self, c: &TeleopCommand, t: f64) -> Result<(), Refused> {
        if !(c.tool.iter().all(|x| x.is_finite()) && c.arm_angle.is_finite()) {
            return Err(Refused::BadTeleop);
        }
        if c.mode != TeleopCommand::MODE_RATE && c.mode != TeleopCommand::MODE_INCREMENT {
            return Err(Refused::TeleopMode(c.mode));
        }
        self.teleop.clone_from(c);
        self.teleop_t = Some(t);
        if c.mode == TeleopCommand::MODE_INCREMENT {
            if c.enable {
                // Each increment is capped, and so is what waits: a 1 m step
                // is 5 cm, fed in at the rate limits.
                let m = self.config.max_increment;
                let (p, r, phi) = &mut self.pending;
                *p = cap(*p + cap(Vec3::new(c.tool[0], c.tool[1], c.tool[2]), m), m);
                *r = cap(*r + cap(Vec3::new(c.tool[3], c.tool[4], c.tool[5]), m * 4.0), m * 4.0);
                *phi = (*phi + c.arm_angle.clamp(-m * 4.0, m * 4.0)).clamp(-m * 4.0, m * 4.0);
            } else {
                self.pending = (Vec3::zeros(), Vec3::zeros(), 0.0);
            }
        }
        Ok(())
    }

    /// Replace the reference (a trajectory generator's target).
    pub fn set_reference(&mut self, r: TaskTarget) {
        if r.is_finite() {
            self.reference = Some(r);
        }
    }

    /// The unit holds where it stands: move the reference so that, with the
    /// perturbation last applied, it commands the achieved pose — motion
    /// the held arm did not make is not made up later in a lurch.
    fn resync_reference(&mut self) {
        let a = &self.db.arms[self.config.arm];
        let x = TaskTarget::of(&a.pose, &(a.base.rotation * a.model.arm_angle_reference));
        let Some(r) = self.reference.as_mut() else { return };
        match self.outcome_last {
            Some((r0, c0)) => {
                r.position = x.position - (c0.position - r0.position);
                // The perturbation as a rotation, made exactly orthonormal
                // again: otherwise rounding compounds from one held status
                // to the next (R ← R·Rᵀ·x squares any scale error).
                let p = so3::exp(&so3::log(&(c0.rotation * r0.rotation.transpose())));
                r.rotation = p.transpose() * x.rotation;
                r.phi = x.phi - controller::arm_angle::wrap(c0.phi - r0.phi);
            }
            None => *r = x,
        }
        self.pending = (Vec3::zeros(), Vec3::zeros(), 0.0);
    }

    fn reseed(&mut self, q: &JointVector) {
        self.q_cmd = *q;
        // Maybe a new unit, at another rate: its period is learnt afresh.
        self.period.restart();
        self.last_sent = None;
        self.outcome_last = None;
        self.pending = (Vec3::zeros(), Vec3::zeros(), 0.0);
        self.guard.reset();
        let a = &self.db.arms[self.config.arm];
        self.reference = Some(TaskTarget::of(&a.pose, &(a.base.rotation * a.model.arm_angle_reference)));
        self.avoidance.reset();
        self.trajectory = None;
        self.outcome.reseeded = true;
    }

    /// Whether a status is fit to answer (joints within limits), without
    /// acting on it; [`Cycle::on_status`] checks the same.
    pub fn check_status(&self, s: &ArmStatus) -> Result<(), Refused> {
        self.db.arms[self.config.arm].model.check_joints(&s.position).map_err(|e| Refused::BadJoint(e.joint))
    }

    /// Answer a status received at time `t`; the command is returned by reference.
    pub fn on_status(&mut self, s: &ArmStatus, t: f64) -> Result<&JointCommand, Refused> {
        self.outcome = CycleOutcome::default();
        let q = s.position;
        let arm = self.config.arm;
        if let Err(e) = self.db.set_joints(arm, &q) {
            let j = match e {
                controller::detection::DatabaseError::Joints { source, .. } => source.joint,
                _ => 0,
            };
            return Err(Refused::BadJoint(j));
        }
        let gap = self.last_status_t.is_none_or(|p| t - p > self.config.status_timeout);
        // Time from the unit's clock, not from arrivals (`docs/servo-protocol.md`
        // § Time): the statuses taken since the last one, and the unit time
        // that spans when its `utime` is plausible (0.1–100 ms a period).
        let steps =
            self.last_sequence.and_then(|n| s.sequence.checked_sub(n)).filter(|d| (1..=1 << 20).contains(d));
        let by_clock = self.unit_time(s, steps);
        let follows_on = self.follows_on(s, t);
        self.last_status_t = Some(t);
        self.last_sequence = Some(s.sequence);
        self.last_utime = s.utime;
        // The setpoint the unit holds: the command its status says it applied.
        let applied = s.command_sequence.and_then(|c| {
            let (n, q) = self.sent[sent_slot(c)];
            (n == c && n >= 0).then_some(q)
        });
        // None of ours applied: as if none since the first.
        let unapplied = self.seq - s.command_sequence.unwrap_or(0);
        self.unapplied = unapplied;
        self.late = s.late_commands.clamp(0, UNAPPLIED_HOLD);
        self.seq += 1;
        self.command.utime = s.utime.unwrap_or(0);
        self.command.sequence = self.seq;
        self.command.status_sequence = s.sequence;
        let servoing = (s.state == UnitState::Servoing || s.state == UnitState::Ready) && !self.link_hold;
        // READY: the unit holds its measured position (it has not taken a
        // command yet, or its watchdog tripped): commanding on from where
        // we were would jump, so the joint command restarts from the
        // measured pose.
        let holding = s.state == UnitState::Ready;
        self.ready_from = if holding { Some(self.ready_from.unwrap_or(self.seq)) } else { None };
        if gap || !servoing || holding {
            self.resync(&q, t, gap, follows_on && servoing, holding);
        }
        self.sensing.update(&mut self.db, t);
        self.detector.detect(&self.db, arm);
        if !servoing {
            return Ok(self.hold(q));
        }
        let (dt, teleop_dt) = self.timing(s.sequence, t, gap, steps, by_clock);
        self.advance_trajectory(t, dt);
        self.advance_teleop(t, teleop_dt, holding, unapplied);
        self.command(q, dt, applied, unapplied, holding)
    }

    /// The unit time that the statuses taken since the last one span, and
    /// its period, when its `utime` is plausible (0.1–100 ms a period):
    /// time from the unit's clock, not from arrivals (`docs/servo-protocol.md`
    /// § Time).
    fn unit_time(&self, s: &ArmStatus, steps: Option<i64>) -> Option<(f64, f64)> {
        match (self.last_utime, s.utime, steps) {
            (Some(u0), Some(u), Some(d)) if u > u0 => {
                let e = (u - u0) as f64 * 1e-6;
                let per = e / d as f64;
                (1e-4..=0.1).contains(&per).then_some((e, per))
            }
            _ => None,
        }
    }

    /// The same unit, numbering on: after a gap or a hold it is re-synced,
    /// not re-seeded. Numbering on means one more than the last status
    /// answered, or as many more as the unit can have sent since (statuses
    /// a stalled bridge left unanswered — it answers the newest); a
    /// restarted unit counts from 0 again. Holding, the unit must also hold
    /// near our last command: a pose far from it is not one to go on from,
    /// whoever the unit is.
    fn follows_on(&self, s: &ArmStatus, t: f64) -> bool {
        let numbering_on = match (self.last_sequence, self.last_status_t) {
            (Some(n), Some(p)) => s.sequence.checked_sub(n).is_some_and(|d| {
                let sent = ((t - p) / self.period.get()).max(0.0);
                d >= 1 && (d as f64) <= 2.0 * sent + 2.0
            }),
            _ => false,
        };
        numbering_on
            && (s.state != UnitState::Ready || (s.position - self.q_cmd).amax() < RESYNC_POSE_TOLERANCE)
    }

    /// After a gap, a hold or a stop: the same unit (`same`), merely late or
    /// holding, keeps the reference, the avoidance state and a running
    /// trajectory (re-planned from the reference, so it does not leap ahead
    /// by the gap). Still SERVOING, the unit's setpoint is our last command,
    /// so the joint command goes on from there; holding (READY), its
    /// setpoint is the measured pose, so it restarts from that. Anything
    /// else (a first status, a restart, IDLE or FAULT) starts again from
    /// the measured pose `q`.
    fn resync(&mut self, q: &JointVector, t: f64, gap: bool, same: bool, holding: bool) {
        if !(same && self.reference.is_some()) {
            self.reseed(q);
            return;
        }
        if holding {
            self.q_cmd = *q;
            self.resync_reference();
        }
        self.outcome.reseeded = true;
        // A trajectory does not run on while the unit holds or the statuses
        // stall: it goes on from where the reference is.
        if (gap || holding)
            && let Some(run) = self.trajectory
        {
            let _ = self.plan(run.goal, t);
        }
    }

    /// The unit's period and this cycle's Δt (for the joint step and for
    /// the operator's rates), from the unit's clock where it has one.
    fn timing(
        &mut self,
        sequence: i64,
        t: f64,
        gap: bool,
        steps: Option<i64>,
        by_clock: Option<(f64, f64)>,
    ) -> (f64, f64) {
        // The period: from the unit's clock where it has one, else from
        // arrivals over many statuses (`period.rs`). A cycle's Δt is the
        // unit time since the last status taken (or the periods its
        // numbering says passed), never an arrival interval, so jitter on
        // the link does not change the motion a cycle commands.
        self.unit_clock = by_clock.is_some();
        self.period.take(t, sequence, gap || steps.is_none(), by_clock.map(|(_, per)| per));
        let period = self.period.get();
        let elapsed = by_clock.map(|(e, _)| e).or(steps.map(|d| d as f64 * period));
        // The joint step and the operator's rates are both per second of
        // the unit's time: a cycle moves by what the time
        // since the last answered status allows, so the statuses a busy
        // bridge skips (it answers the newest; a link that reorders has it
        // skip about half) cost no motion. The unit allows a step that far
        // (its jump check credits the periods its numbering moved on,
        // docs/servo-protocol.md). A longer stall is not made up —
        // catching up would be a lurch at the joint speed limits the
        // operator did not ask for — so the rates are bounded by
        // `TELEOP_CATCH_UP` periods and the joint step by `STEP_PERIODS`;
        // after a gap, one.
        let (dt, teleop_dt) = match elapsed {
            Some(e) if !gap => (e.min(STEP_PERIODS * period), e.min(TELEOP_CATCH_UP * period)),
            _ => (period, period),
        };
        (dt, teleop_dt)
    }

    /// A running trajectory moves the reference to its sample at `t`.
    fn advance_trajectory(&mut self, t: f64, dt: f64) {
        // A trajectory drives the reference, unless teleop takes over below.
        // Near an obstacle it slows, as teleop brakes (`teleop_deceleration`):
        // its clock runs at the fraction of its speed that could stop at the
        // stand-off, never under a fifth (so it passes at a crawl while the
        // perturbation works; the guard keeps the floor).
        // A silent sensor slows it as it slows teleop (docs/sensing.md):
        // the lesser of the two speeds.
        let silent = self.sensing.speed_scale();
        if let Some(run) = self.trajectory.as_mut() {
            let near = self.detector.report().zones.nearest().filter(|_| self.avoidance.params().enabled);
            let f = near.map_or(1.0, |near| {
                let d_r = self.config.avoidance.stand_off.unwrap_or(near.stand_off);
                let v = self.config.max_linear_rate * run.goal.speed;
                let allowed = (2.0 * self.config.teleop_deceleration * (near.distance - d_r).max(0.0)).sqrt();
                (allowed / v).clamp(0.2, 1.0)
            });
            run.start += dt * (1.0 - f.min(silent));
        }
        if let (Some(run), Some(r)) = (self.trajectory, self.reference.as_mut()) {
            let tau = t - run.start;
            let x = run.profile.sample(tau);
            r.position = Vec3::new(x[0], x[1], x[2]);
            r.rotation = run.profile.rotation(tau);
            r.phi = x[6];
            if tau >= run.profile.duration() {
                self.trajectory = None;
            }
        }
    }

    /// Teleop moves the reference by what `teleop_dt` of its rates (or its
    /// pending increments) allow, shaped: nullified toward the tool tip's
    /// obstacle, braked, leashed.
    fn advance_teleop(&mut self, t: f64, teleop_dt: f64, holding: bool, unapplied: i64) {
        // Teleop into the reference. Not while the unit holds (READY): a
        // held arm would fall behind a moving command.
        let fresh = self.teleop_t.is_some_and(|tt| t - tt <= self.config.teleop_timeout);
        if !(fresh && self.teleop.enable) {
            self.pending = (Vec3::zeros(), Vec3::zeros(), 0.0);
        }
        let c = &self.teleop;
        let (p, w, f) = &self.pending;
        self.outcome.teleop_asked = fresh
            && c.enable
            && if c.mode == TeleopCommand::MODE_INCREMENT {
                p.norm() > 0.0 || w.norm() > 0.0 || *f != 0.0
            } else {
                c.tool.iter().any(|x| *x != 0.0) || c.arm_angle != 0.0
            };
        // Nor while commands are not being applied (lost on the way).
        let applying = unapplied <= UNAPPLIED_HOLD;
        let Some(position) = self.reference.as_ref().map(|r| r.position) else { return };
        if !(fresh && self.teleop.enable && !holding && applying) {
            return;
        }
        let (lin, ang, phi) = self.teleop_motion(teleop_dt);
        let lin = self.brake_teleop(lin, teleop_dt);
        let phi = self.brake_arm_angle(phi, teleop_dt);
        let lin = self.leash(position, lin);
        let (ang, phi) = self.leash_angles(ang, phi);
        if lin.norm() > 0.0 || ang.norm() > 0.0 || phi != 0.0 {
            // The operator takes over from a trajectory.
            self.trajectory = None;
        }
        if let Some(r) = self.reference.as_mut() {
            r.position += lin;
            r.rotation = so3::exp(&ang) * r.rotation;
            r.phi += phi;
        }
        self.outcome.teleop_active = true;
    }

    /// This cycle's teleop motion before shaping: tool translation (m),
    /// rotation vector (rad) and arm-angle step (rad), within the rate
    /// limits; increments are fed in no faster than those limits allow.
    fn teleop_motion(&mut self, teleop_dt: f64) -> (Vec3, Vec3, f64) {
        let c = &self.teleop;
        // A silent sensor: slower (docs/sensing.md).
        let k = self.sensing.speed_scale();
        let (v_max, w_max, phi_max) = (
            self.config.max_linear_rate * k,
            self.config.max_angular_rate * k,
            self.config.max_arm_angle_rate * k,
        );
        if c.mode == TeleopCommand::MODE_INCREMENT {
            let (p, w, f) = &mut self.pending;
            let lin = cap(*p, v_max * teleop_dt);
            let ang = cap(*w, w_max * teleop_dt);
            let phi = f.clamp(-phi_max * teleop_dt, phi_max * teleop_dt);
            *p -= lin;
            *w -= ang;
            *f -= phi;
            (lin, ang, phi)
        } else {
            let v = cap(Vec3::new(c.tool[0], c.tool[1], c.tool[2]), v_max);
            let w = cap(Vec3::new(c.tool[3], c.tool[4], c.tool[5]), w_max);
            (v * teleop_dt, w * teleop_dt, c.arm_angle.clamp(-phi_max, phi_max) * teleop_dt)
        }
    }

    /// Toward each obstacle of every zone, teleop slows so that the arm
    /// point nearest it could stop at the stand-off (√(2·a·(d − d_r)), a =
    /// `teleop_deceleration`) and stops inside it: the paper's Experiment 6
    /// for the tool tip, and the same for the wrist's and the elbow's
    /// obstacles, the approach taken as what the operator's tool motion
    /// does to that point (the tool link moves with the tool; the elbow's
    /// point as ∂Q/∂T says, docs/avoidance.md § The elbow's authority).
    /// The zones' own perturbations go on meanwhile (the elbow swings, the
    /// tool turns), which opens the way again. d is measured at the
    /// commanded tool position (the arm lags its command by the servo's
    /// following error). In a corner the motion is taken off each
    /// obstacle's normal in turn, twice over, so that what one face gives
    /// back is not a push into another. Only with avoidance on and
    /// `nullify_teleop`.
    fn brake_teleop(&self, mut lin: Vec3, teleop_dt: f64) -> Vec3 {
        let nullify = self.avoidance.params().enabled && self.config.nullify_teleop;
        if !nullify {
            return lin;
        }
        let achieved = self.db.arms[self.config.arm].pose.t;
        let lead = self.outcome_last.map_or(Vec3::zeros(), |(_, c0)| c0.position - achieved);
        let zones = &self.detector.report().zones;
        let points = self.arm_points();
        let params = self.avoidance.params();
        let (decel, below) = (self.config.teleop_deceleration, params.elbow_tool_below);
        // Slow the approach of an arm point Q, which a metre of tool motion
        // moves by b (m/m) toward its obstacle, so that it could stop at
        // the stand-off.
        let brake = |lin: Vec3, b: Vec3, distance: f64, stand_off: f64| -> Vec3 {
            let bn = b.norm();
            if !(bn > 1e-6) {
                return lin;
            }
            let d_r = self.config.avoidance.stand_off.unwrap_or(stand_off);
            let d = distance + b.dot(&lead).min(0.0);
            let allowed = (2.0 * decel * (d - d_r).max(0.0)).sqrt() * teleop_dt;
            let into = -lin.dot(&b);
            if into > allowed { lin + b / bn * ((into - allowed) / bn) } else { lin }
        };
        let unit = |p: &controller::detection::Proximity| {
            let away = p.q - p.p;
            let n = away.norm();
            if n > 0.0 { away / n } else { Vec3::zeros() }
        };
        for _ in 0..2 {
            // The tool tip's obstacles: the tool's motion is the tip's.
            for p in zones.all(Zone::ToolTip) {
                lin = brake(lin, unit(p), p.distance, p.stand_off);
            }
            // The wrist's: Q on the tool link moves with the tool.
            for p in zones.all(Zone::Wrist) {
                lin = brake(lin, unit(p), p.distance, p.stand_off);
            }
            // The elbow's: Q moves by (∂Q/∂T)·(the tool's motion), the tool
            // orientation and the arm angle held (docs/avoidance.md § The
            // elbow's authority); the paper's elbow zone (no tool share)
            // brakes nothing.
            for p in zones.all(Zone::Elbow) {
                if let Some(sh) = avoidance::elbow_share(&points, p, below, params.min_lever) {
                    lin = brake(lin, sh.b, p.distance, p.stand_off);
                }
            }
        }
        lin
    }

    /// The same brake for the operator's arm-angle motion: an elbow-zone
    /// point Q swings with φ about S→W, `∂Q/∂φ = u × (Q − S)` (the
    /// right-hand rule of the arm angle, docs/method.md §1), so a φ step
    /// that carries Q toward its obstacle faster than it could stop at the
    /// stand-off is cut to what could, and to nothing inside the stand-off.
    /// The elbow zone's own perturbation meanwhile swings the elbow away.
    /// Only with avoidance on and `nullify_teleop`.
    fn brake_arm_angle(&self, mut phi: f64, teleop_dt: f64) -> f64 {
        let nullify = self.avoidance.params().enabled && self.config.nullify_teleop;
        if !nullify || phi == 0.0 {
            return phi;
        }
        let a = &self.db.arms[self.config.arm];
        let sw = a.pose.w - a.pose.s;
        let Some(u) = sw.try_normalize(1e-9) else { return phi };
        let decel = self.config.teleop_deceleration;
        for p in self.detector.report().zones.all(Zone::Elbow) {
            let Some(n) = (p.q - p.p).try_normalize(1e-12) else { continue };
            // m of approach per rad of φ.
            let rate = -(u.cross(&(p.q - a.pose.s))).dot(&n);
            let into = rate * phi;
            if !(into > 0.0) {
                continue;
            }
            let d_r = self.config.avoidance.stand_off.unwrap_or(p.stand_off);
            let allowed = (2.0 * decel * (p.distance - d_r).max(0.0)).sqrt() * teleop_dt;
            if into > allowed {
                phi *= allowed / into;
            }
        }
        phi
    }

    /// The leash for the angles: a teleop turn that would take the
    /// commanded orientation or arm angle (the last command, perturbation
    /// included) farther than `angle_leash` from the achieved one, and
    /// farther than it already is, is dropped. Near the arm angle's
    /// singularity (φ undefined) only the orientation is held.
    fn leash_angles(&mut self, ang: Vec3, phi: f64) -> (Vec3, f64) {
        let Some((_, c0)) = self.outcome_last else { return (ang, phi) };
        let a = &self.db.arms[self.config.arm];
        let limit = self.config.angle_leash;
        let r_a = a.pose.rotation();
        let ahead = so3::log(&(c0.rotation * r_a.transpose())).norm();
        let after = so3::log(&(so3::exp(&ang) * c0.rotation * r_a.transpose())).norm();
        let ang = if after > limit && after > ahead {
            self.outcome.leashed = true;
            Vec3::zeros()
        } else {
            ang
        };
        let angle = a.pose.arm_angle(&(a.base.rotation * a.model.arm_angle_reference));
        let ahead = controller::arm_angle::wrap(c0.phi - angle.phi).abs();
        let after = controller::arm_angle::wrap(c0.phi + phi - angle.phi).abs();
        let phi = if angle.defined && after > limit && after > ahead {
            self.outcome.leashed = true;
            0.0
        } else {
            phi
        };
        (ang, phi)
    }

    /// The leash: the commanded tool position (the reference at `position`
    /// plus the perturbation last applied) may not be taken farther than
    /// `leash` from where the arm is: motion outward from the arm is
    /// dropped, motion across is kept on the leash's sphere, motion back
    /// toward the arm is taken whole.
    fn leash(&mut self, position: Vec3, mut lin: Vec3) -> Vec3 {
        let achieved = self.db.arms[self.config.arm].pose.t;
        let perturbation = self.outcome_last.map_or(Vec3::zeros(), |(r0, c0)| c0.position - r0.position);
        let ahead = position + perturbation - achieved;
        let after = ahead + lin;
        if after.norm() > self.config.leash && after.norm() > ahead.norm() {
            let n = ahead.norm();
            if n > 0.0 {
                let u = ahead / n;
                let out = lin.dot(&u);
                if out > 0.0 {
                    lin -= u * out;
                }
            }
            // What is left may still lengthen the lead (a slide across it,
            // to second order): kept, but on the leash's sphere, so that a
            // held command still follows the operator across (it never
            // pins the reference).
            let r = self.config.leash.max(ahead.norm());
            let to = ahead + lin;
            if to.norm() > r {
                lin = to * (r / to.norm()) - ahead;
            }
            self.outcome.leashed = true;
        }
        lin
    }

    /// The joint command for the reference: avoidance perturbs it,
    /// configuration control solves it, it is kept within reach of the
    /// setpoint the unit applied, and the hard guard has the last word.
    fn command(
        &mut self,
        q: JointVector,
        dt: f64,
        applied: Option<JointVector>,
        unapplied: i64,
        holding: bool,
    ) -> Result<&JointCommand, Refused> {
        let arm = self.config.arm;
        let a = &self.db.arms[arm];
        let points = self.arm_points();
        let Some(reference) = self.reference else {
            return Ok(self.hold(q));
        };
        let zones = self.detector.report().zones;
        let cmd = self.avoidance.step(dt, &zones, &points, &reference);
        self.outcome.reference = Some(reference);
        self.outcome.commanded = cmd;
        self.outcome_last = cmd.map(|c| (reference, c));
        let Some(cmd) = cmd else {
            return Ok(self.hold(q));
        };
        let params = self.solve_params(dt);
        let mut out = config_control::solve(&a.model, &a.base, &self.q_cmd, &cmd, &params);
        self.outcome.solve = Some(out);
        // Within reach of the setpoint the unit last applied, so that a
        // command lost on the way never makes this one a jump.
        if let (Some(qa), false) = (applied, holding) {
            // Each command still on its way will have moved the unit's
            // setpoint on (or, lost, given it one more period's allowance).
            let periods = APPLIED_ALLOWANCE + (unapplied.clamp(0, UNAPPLIED_HOLD)) as f64;
            for i in 0..N_JOINTS {
                let allow = a.model.v_max[i] * self.period.get() * periods;
                out.q[i] = out.q[i].clamp(qa[i] - allow, qa[i] + allow);
            }
            // A unit that applies only its newest command moves from any it
            // may hold: within `b` periods of each.
            if let Some(b) = self.config.step_from_every_held {
                let oldest = self.seq - 1 - (unapplied.max(0) + self.late);
                self.within_every_held(&mut out.q, None, oldest, b);
            }
        }
        // Holding, such a unit stands at its own setpoint (where the arm
        // is) and may still latch any command sent since it began to.
        if let (Some(b), true) = (self.config.step_from_every_held, holding) {
            let oldest = self.ready_from.unwrap_or(self.seq);
            self.within_every_held(&mut out.q, Some(&q), oldest, b);
        }
        // Inside the unit's own margin at its joint limits (never pushed
        // out of where the last command already was). Configuration
        // control solved within it; the reach stages above may not leave it.
        let m = self.config.limit_margin;
        if m > 0.0 {
            for i in 0..N_JOINTS {
                let lo = (a.model.q_min[i] + m).min(self.q_cmd[i]);
                let hi = (a.model.q_max[i] - m).max(self.q_cmd[i]);
                out.q[i] = out.q[i].clamp(lo, hi);
            }
        }
        // The guard: whatever asked for this step, it may not carry any
        // part of the arm nearer an obstacle than its floor.
        let nearest = self.nearest_distance(&zones);
        self.q_cmd = self.guard.step(&self.db, &self.q_cmd, &out.q, Some(nearest), dt);
        self.outcome.guard = self.guard.outcome;
        // The last word: checked again from where the arm is.
        if let Err(why) = self.check_sent(&q, &self.q_cmd) {
            return Ok(self.refuse_sent(&q, why));
        }
        self.command.hold = false;
        self.command.position = self.q_cmd;
        self.sent[sent_slot(self.seq)] = (self.seq, self.q_cmd);
        Ok(&self.command)
    }

    /// Keep `q` within `b` periods at the speed limits of every command
    /// the unit may still hold or apply next, our commands from number
    /// `oldest` on (servoing: the one it applied, the ones sent since, and
    /// the [`Self::late`] ones before it that a reordering link may still
    /// deliver; holding: those sent since it began to), and of `base` when
    /// given (a holding unit's own setpoint) (each joint into the
    /// intersection of their intervals;
    /// where they do not meet, the middle of the gap, which misses each by
    /// the least). Commands the ring no longer holds are skipped; there are
    /// at most [`UNAPPLIED_HOLD`] + 1, as beyond that no motion is made.
    fn within_every_held(&self, q: &mut JointVector, base: Option<&JointVector>, oldest: i64, b: f64) {
        let v_max = &self.db.arms[self.config.arm].model.v_max;
        let newest = self.seq - 1;
        let oldest = oldest.max(newest - UNAPPLIED_HOLD);
        let mut lo = JointVector::repeat(f64::NEG_INFINITY);
        let mut hi = JointVector::repeat(f64::INFINITY);
        let ours = (oldest..=newest).filter_map(|n| {
            let (m, held) = self.sent[sent_slot(n)];
            (m == n && n >= 0).then_some(held)
        });
        for held in base.copied().into_iter().chain(ours) {
            for i in 0..N_JOINTS {
                let allow = v_max[i] * self.period.get() * b;
                lo[i] = lo[i].max(held[i] - allow);
                hi[i] = hi[i].min(held[i] + allow);
            }
        }
        for i in 0..N_JOINTS {
            if lo[i] <= hi[i] {
                q[i] = q[i].clamp(lo[i], hi[i]);
            } else if lo[i].is_finite() && hi[i].is_finite() {
                q[i] = 0.5 * (lo[i] + hi[i]);
            }
        }
    }

    /// The last check on a joint setpoint about to be sent, from the
    /// measured joints `q` (where the arm is, whatever the unit echoed):
    /// no joint leads its measured value by more than the unit can lag at
    /// its speed limit (`max_lag`) plus the periods a step may span from
    /// the setpoint it applied, and the straight path from `q` keeps every
    /// floor ([`Guard::clear_path`]).
    fn check_sent(&self, q: &JointVector, position: &JointVector) -> Result<(), SentRefused> {
        let a = &self.db.arms[self.config.arm];
        let periods = APPLIED_ALLOWANCE + (self.unapplied.clamp(0, UNAPPLIED_HOLD)) as f64;
        for i in 0..N_JOINTS {
            let lead = (position[i] - q[i]).abs();
            let allowed = a.model.v_max[i] * (self.config.max_lag + periods * self.period.get());
            if !(lead <= allowed) {
                return Err(SentRefused::Lead { joint: i + 1, lead, allowed });
            }
        }
        let nearest = self.nearest_distance(&self.detector.report().zones);
        if !self.guard.clear_path(&self.db, q, position, Some(nearest)) {
            return Err(SentRefused::Floor);
        }
        Ok(())
    }

    /// What was to be sent failed the last check: a HOLD at the measured
    /// pose `q` goes instead, and the cycle goes on from there (the
    /// reference re-synced to where the arm is, as for a holding unit).
    fn refuse_sent(&mut self, q: &JointVector, why: SentRefused) -> &JointCommand {
        self.outcome.unsent = Some(why);
        self.q_cmd = *q;
        self.guard.reset();
        self.resync_reference();
        self.hold(*q)
    }

    /// Answer a status received at `t` through the unit's adapter: the
    /// cycle's command ([`Cycle::on_status`], checked from the measured
    /// joints as its last stage), the adapter's last change to it
    /// ([`UnitProtocol::shape`]), checked again if that changed it, then
    /// encoded into `payload` exactly as checked. `Ok(false)`: nothing is
    /// to be sent.
    pub fn answer(
        &mut self,
        unit: &mut dyn UnitProtocol,
        s: &ArmStatus,
        t: f64,
        payload: &mut Vec<u8>,
    ) -> Result<bool, Refused> {
        let mut cmd = *self.on_status(s, t)?;
        if !unit.shape(s, &mut cmd) {
            self.unsent(s, &cmd);
            return Ok(false);
        }
        if cmd.position != self.command.position && !cmd.hold {
            match self.check_sent(&s.position, &cmd.position) {
                Ok(()) => {
                    // The unit's setpoint is what it was sent.
                    self.q_cmd = cmd.position;
                    self.command.position = cmd.position;
                    self.sent[sent_slot(cmd.sequence)] = (cmd.sequence, cmd.position);
                }
                Err(why) => {
                    cmd = *self.refuse_sent(&s.position, why);
                    if !unit.shape(s, &mut cmd) {
                        self.unsent(s, &cmd);
                        return Ok(false);
                    }
                }
            }
        }
        if !cmd.hold {
            self.last_sent = Some(cmd.position);
        }
        unit.encode(s, &cmd, payload);
        Ok(true)
    }

    /// The unit said nothing this cycle (`UnitProtocol::shape`): the
    /// command was not sent, so no unit holds it; and a READY unit that
    /// had taken ours still holds the last one sent (Drake's drivers), so
    /// the next command goes on from there, not from the measured pose
    /// the re-sync took.
    fn unsent(&mut self, s: &ArmStatus, cmd: &JointCommand) {
        let slot = &mut self.sent[sent_slot(cmd.sequence)];
        if slot.0 == cmd.sequence {
            slot.0 = -1;
        }
        if s.state == UnitState::Ready
            && let Some(q) = self.last_sent
        {
            self.q_cmd = q;
        }
    }

    /// A throwaway pass over the cycle's hot path, to be run shortly before
    /// the next status is due so that it finds code and data in cache
    /// (after a 2.5 ms idle gap the first pass runs several times slower
    /// than the next: docs/performance.md). Nothing it computes is kept or
    /// sent: forward kinematics and detection at the joints the database
    /// already holds (the same results again), an avoidance step on a copy
    /// of the controller, configuration control into a scratch result, and
    /// the guard's trial step (its state put back).
    pub fn prewarm(&mut self) {
        let arm = self.config.arm;
        let q = self.db.arms[arm].pose.q;
        if self.db.set_joints(arm, &q).is_err() {
            return;
        }
        self.detector.detect(&self.db, arm);
        let Some(reference) = self.reference else { return };
        let zones = self.detector.report().zones;
        let a = &self.db.arms[arm];
        let mut avoidance = self.avoidance;
        let points = self.arm_points();
        let Some(cmd) = avoidance.step(self.period.get(), &zones, &points, &reference) else {
            return;
        };
        let params = self.solve_params(self.period.get());
        let out = config_control::solve(&a.model, &a.base, &self.q_cmd, &cmd, &params);
        let nearest = self.nearest_distance(&zones);
        std::hint::black_box(self.guard.trial_step(
            &self.db,
            &self.q_cmd,
            &out.q,
            Some(nearest),
            self.period.get(),
        ));
    }

    /// Configuration control's parameters for a step of `dt` (the arm
    /// angle's reference vector turned into the world by the arm's base).
    /// The active arm's points for avoidance, with its arm angle's
    /// reference vector (the elbow zone's share needs it).
    fn arm_points(&self) -> ArmPoints {
        let a = &self.db.arms[self.config.arm];
        ArmPoints::with_reference(&a.pose, a.base.rotation * a.model.arm_angle_reference)
    }

    fn solve_params(&self, dt: f64) -> Params {
        let a = &self.db.arms[self.config.arm];
        Params {
            reference: a.base.rotation * a.model.arm_angle_reference,
            tolerance: self.config.tolerance,
            limit_margin: self.config.limit_margin,
            // Twice the operator's rates: the reference and the
            // perturbation together move slower than that.
            task_speed: Some((2.0 * self.config.max_linear_rate, 2.0 * self.config.max_angular_rate)),
            ..Params::servo(&a.model, dt, self.config.iterations)
        }
    }

    /// The least distance detection found (the threshold when nothing was
    /// within it): the guard's fast-path bound.
    fn nearest_distance(&self, zones: &controller::detection::Zones) -> f64 {
        zones.nearest().map_or(self.db.threshold, |p| p.distance)
    }

    /// A HOLD at the measured pose `q` (it makes the unit's setpoint where
    /// it stands).
    fn hold(&mut self, q: JointVector) -> &JointCommand {
        self.command.hold = true;
        self.command.position = q;
        self.sent[sent_slot(self.seq)] = (self.seq, q);
        &self.command
    }
}
