//! standoff's message types (and Drake's iiwa pair), matching
//! `lcmtypes/*.lcm` field for field. Fingerprints are computed once from
//! those very files, so the Rust types cannot drift from what lcm-gen
//! makes of them (a test holds both to lcm-gen's own numbers).

use super::codec::{DecodeError, Decoder, Encoder, LcmType};
use super::schema::Registry;
use std::sync::OnceLock;

/// The `.lcm` sources, as shipped in `lcmtypes/`.
pub const SOURCES: [(&str, &str); 12] = [
    ("standoff_servo_command_t.lcm", include_str!("../../lcmtypes/standoff_servo_command_t.lcm")),
    ("standoff_servo_status_t.lcm", include_str!("../../lcmtypes/standoff_servo_status_t.lcm")),
    ("standoff_teleop_command_t.lcm", include_str!("../../lcmtypes/standoff_teleop_command_t.lcm")),
    ("standoff_proximity_t.lcm", include_str!("../../lcmtypes/standoff_proximity_t.lcm")),
    ("standoff_detection_report_t.lcm", include_str!("../../lcmtypes/standoff_detection_report_t.lcm")),
    ("standoff_avoidance_report_t.lcm", include_str!("../../lcmtypes/standoff_avoidance_report_t.lcm")),
    ("standoff_loop_timing_t.lcm", include_str!("../../lcmtypes/standoff_loop_timing_t.lcm")),
    ("standoff_parameter_command_t.lcm", include_str!("../../lcmtypes/standoff_parameter_command_t.lcm")),
    ("standoff_parameter_state_t.lcm", include_str!("../../lcmtypes/standoff_parameter_state_t.lcm")),
    ("standoff_trajectory_command_t.lcm", include_str!("../../lcmtypes/standoff_trajectory_command_t.lcm")),
    ("drake_lcmt_iiwa_command.lcm", include_str!("../../lcmtypes/drake_lcmt_iiwa_command.lcm")),
    ("drake_lcmt_iiwa_status.lcm", include_str!("../../lcmtypes/drake_lcmt_iiwa_status.lcm")),
];

/// The registry of every shipped type.
pub fn registry() -> &'static Registry {
    static REG: OnceLock<Registry> = OnceLock::new();
    REG.get_or_init(|| {
        let mut r = Registry::default();
        for (file, src) in SOURCES {
            // The sources are part of the binary and tested: a failure here is a build defect.
            if let Err(e) = r.add_source(src, file) {
                panic!("shipped LCM type {file} does not parse: {e}");
            }
        }
        r
    })
}

fn fp(name: &str) -> u64 {
    match registry().fingerprint(name) {
        Ok(f) => f,
        Err(e) => panic!("shipped LCM type {name}: {e}"),
    }
}

macro_rules! fingerprint {
    ($name:literal) => {{
        static F: OnceLock<u64> = OnceLock::new();
        *F.get_or_init(|| fp($name))
    }};
}

fn joints(v: &[f64], n: usize, e: &mut Encoder<'_>) {
    for i in 0..n {
        e.f64(v.get(i).copied().unwrap_or(0.0));
    }
}

/// `standoff.servo_command_t`. `num_joints` is `position.len()`;
/// `velocity` is written to the same length (missing entries as 0).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ServoCommand {
    pub utime: i64,
    pub sequence: i64,
    pub status_sequence: i64,
    pub mode: i8,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
}

impl ServoCommand {
    pub const MODE_HOLD: i8 = 0;
    pub const MODE_POSITION: i8 = 1;
}

impl LcmType for ServoCommand {
    const NAME: &'static str = "standoff.servo_command_t";
    fn fingerprint() -> u64 {
        fingerprint!("standoff.servo_command_t")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        e.i64(self.sequence);
        e.i64(self.status_sequence);
        e.i8(self.mode);
        let n = self.position.len();
        e.i32(n as i32);
        e.f64s(&self.position);
        joints(&self.velocity, n, e);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        self.sequence = d.i64()?;
        self.status_sequence = d.i64()?;
        self.mode = d.i8()?;
        let n = d.i32()? as i64;
        let n = d.length(n, 16)?;
        d.f64s_into(n, &mut self.position)?;
        d.f64s_into(n, &mut self.velocity)
    }
}

/// `standoff.servo_status_t`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ServoStatus {
    pub utime: i64,
    pub sequence: i64,
    pub command_sequence: i64,
    pub state: i8,
    pub faults: i32,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub message: String,
}

impl ServoStatus {
    pub const STATE_IDLE: i8 = 0;
    pub const STATE_READY: i8 = 1;
    pub const STATE_SERVOING: i8 = 2;
    pub const STATE_FAULT: i8 = 3;
    pub const FAULT_WATCHDOG: i32 = 1;
    pub const FAULT_JUMP: i32 = 2;
    pub const FAULT_LIMIT: i32 = 4;
    pub const FAULT_BAD_COMMAND: i32 = 8;
}

impl LcmType for ServoStatus {
    const NAME: &'static str = "standoff.servo_status_t";
    fn fingerprint() -> u64 {
        fingerprint!("standoff.servo_status_t")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        e.i64(self.sequence);
        e.i64(self.command_sequence);
        e.i8(self.state);
        e.i32(self.faults);
        let n = self.position.len();
        e.i32(n as i32);
        e.f64s(&self.position);
        joints(&self.velocity, n, e);
        e.string(&self.message);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        self.sequence = d.i64()?;
        self.command_sequence = d.i64()?;
        self.state = d.i8()?;
        self.faults = d.i32()?;
        let n = d.i32()? as i64;
        let n = d.length(n, 16)?;
        d.f64s_into(n, &mut self.position)?;
        d.f64s_into(n, &mut self.velocity)?;
        d.string_into(&mut self.message)
    }
}

/// `standoff.teleop_command_t`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TeleopCommand {
    pub utime: i64,
    pub sequence: i64,
    pub enable: bool,
    pub mode: i8,
    pub tool: [f64; 6],
    pub arm_angle: f64,
    pub buttons: i32,
}

impl TeleopCommand {
    pub const MODE_RATE: i8 = 0;
    pub const MODE_INCREMENT: i8 = 1;
}

impl LcmType for TeleopCommand {
    const NAME: &'static str = "standoff.teleop_command_t";
    fn fingerprint() -> u64 {
        fingerprint!("standoff.teleop_command_t")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        e.i64(self.sequence);
        e.bool(self.enable);
        e.i8(self.mode);
        e.f64s(&self.tool);
        e.f64(self.arm_angle);
        e.i32(self.buttons);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        self.sequence = d.i64()?;
        self.enable = d.bool()?;
        self.mode = d.i8()?;
        self.tool = d.f64_array()?;
        self.arm_angle = d.f64()?;
        self.buttons = d.i32()?;
        Ok(())
    }
}

/// `standoff.proximity_t` (nested in the detection report).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Proximity {
    pub object: String,
    pub category: i8,
    pub zone: i8,
    pub segment: i8,
    pub s: f64,
    pub distance: f64,
    pub p: [f64; 3],
    pub q: [f64; 3],
    pub stand_off: f64,
}

impl LcmType for Proximity {
    const NAME: &'static str = "standoff.proximity_t";
    fn fingerprint() -> u64 {
        fingerprint!("standoff.proximity_t")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.string(&self.object);
        e.i8(self.category);
        e.i8(self.zone);
        e.i8(self.segment);
        e.f64(self.s);
        e.f64(self.distance);
        e.f64s(&self.p);
        e.f64s(&self.q);
        e.f64(self.stand_off);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        d.string_into(&mut self.object)?;
        self.category = d.i8()?;
        self.zone = d.i8()?;
        self.segment = d.i8()?;
        self.s = d.f64()?;
        self.distance = d.f64()?;
        self.p = d.f64_array()?;
        self.q = d.f64_array()?;
        self.stand_off = d.f64()?;
        Ok(())
    }
}

/// `standoff.detection_report_t`, field for field: each zone is a present
/// flag and a proximity (whose content LCM carries even when not present:
/// it is kept, so re-encoding is byte-exact). [`DetectionReport::zone`]
/// gives the `Option` view.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DetectionReport {
    pub utime: i64,
    pub cycle: i64,
    pub tool_tip_present: bool,
    pub tool_tip: Proximity,
    pub wrist_present: bool,
    pub wrist: Proximity,
    pub elbow_present: bool,
    pub elbow: Proximity,
    pub within: Vec<Proximity>,
    pub detection_threshold: f64,
}

impl DetectionReport {
    /// Zone 0 tool tip, 1 wrist, 2 elbow: the proximity if present.
    pub fn zone(&self, z: usize) -> Option<&Proximity> {
        match z {
            0 => self.tool_tip_present.then_some(&self.tool_tip),
            1 => self.wrist_present.then_some(&self.wrist),
            2 => self.elbow_present.then_some(&self.elbow),
            _ => None,
        }
    }

    /// Set zone `z` from an `Option`.
    pub fn set_zone(&mut self, z: usize, p: Option<Proximity>) {
        let (flag, slot) = match z {
            0 => (&mut self.tool_tip_present, &mut self.tool_tip),
            1 => (&mut self.wrist_present, &mut self.wrist),
            _ => (&mut self.elbow_present, &mut self.elbow),
        };
        *flag = p.is_some();
        *slot = p.unwrap_or_default();
    }
}

/// The smallest encoded proximity_t: an empty string (length + NUL),
/// 3 int8s, 9 doubles (s, distance, p[3], q[3], stand_off).
const PROXIMITY_MIN: usize = 5 + 3 + 72;

impl LcmType for DetectionReport {
    const NAME: &'static str = "standoff.detection_report_t";
    fn fingerprint() -> u64 {
        fingerprint!("standoff.detection_report_t")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        e.i64(self.cycle);
        for (present, z) in [
            (self.tool_tip_present, &self.tool_tip),
            (self.wrist_present, &self.wrist),
            (self.elbow_present, &self.elbow),
        ] {
            e.bool(present);
            z.encode_body(e);
        }
        e.i32(self.within.len() as i32);
        for p in &self.within {
            p.encode_body(e);
        }
        e.f64(self.detection_threshold);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        self.cycle = d.i64()?;
        for (present, z) in [
            (&mut self.tool_tip_present, &mut self.tool_tip),
            (&mut self.wrist_present, &mut self.wrist),
            (&mut self.elbow_present, &mut self.elbow),
        ] {
            *present = d.bool()?;
            z.decode_body_into(d)?;
        }
        let n = d.i32()? as i64;
        let n = d.length(n, PROXIMITY_MIN)?;
        self.within.resize_with(n, Proximity::default);
        for p in &mut self.within {
            p.decode_body_into(d)?;
        }
        self.detection_threshold = d.f64()?;
        Ok(())
    }
}

/// `standoff.avoidance_report_t`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AvoidanceReport {
    pub utime: i64,
    pub cycle: i64,
    pub enabled: bool,
    pub applying: bool,
    pub reference: [f64; 7],
    pub commanded: [f64; 7],
    pub achieved: [f64; 7],
    pub intrusion: [f64; 3],
    pub spring: [f64; 3],
    pub damper: [f64; 3],
    pub guard_enabled: bool,
    pub guard_acting: bool,
    pub guard_scale: f64,
    pub guard_margin: f64,
    pub guard_cycles: i64,
}

impl LcmType for AvoidanceReport {
    const NAME: &'static str = "standoff.avoidance_report_t";
    fn fingerprint() -> u64 {
        fingerprint!("standoff.avoidance_report_t")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        e.i64(self.cycle);
        e.bool(self.enabled);
        e.bool(self.applying);
        e.f64s(&self.reference);
        e.f64s(&self.commanded);
        e.f64s(&self.achieved);
        e.f64s(&self.intrusion);
        e.f64s(&self.spring);
        e.f64s(&self.damper);
        e.bool(self.guard_enabled);
        e.bool(self.guard_acting);
        e.f64(self.guard_scale);
        e.f64(self.guard_margin);
        e.i64(self.guard_cycles);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        self.cycle = d.i64()?;
        self.enabled = d.bool()?;
        self.applying = d.bool()?;
        self.reference = d.f64_array()?;
        self.commanded = d.f64_array()?;
        self.achieved = d.f64_array()?;
        self.intrusion = d.f64_array()?;
        self.spring = d.f64_array()?;
        self.damper = d.f64_array()?;
        self.guard_enabled = d.bool()?;
        self.guard_acting = d.bool()?;
        self.guard_scale = d.f64()?;
        self.guard_margin = d.f64()?;
        self.guard_cycles = d.i64()?;
        Ok(())
    }
}

/// `standoff.loop_timing_t`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoopTiming {
    pub utime: i64,
    pub cycles: i64,
    pub missed: i64,
    pub overruns: i64,
    pub compute_us: [f64; 4],
    pub response_us: [f64; 4],
    pub period_us: [f64; 4],
    pub stale: i64,
    pub old_status: i64,
    pub foreign_status: i64,
    pub not_allowed: i64,
    pub bad_inputs: i64,
    pub send_errors: i64,
}

impl LcmType for LoopTiming {
    const NAME: &'static str = "standoff.loop_timing_t";
    fn fingerprint() -> u64 {
        fingerprint!("standoff.loop_timing_t")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        e.i64(self.cycles);
        e.i64(self.missed);
        e.i64(self.overruns);
        e.f64s(&self.compute_us);
        e.f64s(&self.response_us);
        e.f64s(&self.period_us);
        for v in [
            self.stale,
            self.old_status,
            self.foreign_status,
            self.not_allowed,
            self.bad_inputs,
            self.send_errors,
        ] {
            e.i64(v);
        }
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        self.cycles = d.i64()?;
        self.missed = d.i64()?;
        self.overruns = d.i64()?;
        self.compute_us = d.f64_array()?;
        self.response_us = d.f64_array()?;
        self.period_us = d.f64_array()?;
        self.stale = d.i64()?;
        self.old_status = d.i64()?;
        self.foreign_status = d.i64()?;
        self.not_allowed = d.i64()?;
        self.bad_inputs = d.i64()?;
        self.send_errors = d.i64()?;
        Ok(())
    }
}

/// Drake's `lcmt_iiwa_command`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IiwaCommand {
    pub utime: i64,
    pub joint_position: Vec<f64>,
    pub joint_torque: Vec<f64>,
}

impl LcmType for IiwaCommand {
    const NAME: &'static str = "drake.lcmt_iiwa_command";
    fn fingerprint() -> u64 {
        fingerprint!("drake.lcmt_iiwa_command")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        e.i32(self.joint_position.len() as i32);
        e.f64s(&self.joint_position);
        e.i32(self.joint_torque.len() as i32);
        e.f64s(&self.joint_torque);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        let n = d.i32()? as i64;
        let n = d.length(n, 8)?;
        d.f64s_into(n, &mut self.joint_position)?;
        let m = d.i32()? as i64;
        let m = d.length(m, 8)?;
        d.f64s_into(m, &mut self.joint_torque)
    }
}

/// Drake's `lcmt_iiwa_status`. `num_joints` is `joint_position_measured.len()`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IiwaStatus {
    pub utime: i64,
    pub joint_position_measured: Vec<f64>,
    pub joint_velocity_estimated: Vec<f64>,
    pub joint_position_commanded: Vec<f64>,
    pub joint_position_ipo: Vec<f64>,
    pub joint_torque_measured: Vec<f64>,
    pub joint_torque_commanded: Vec<f64>,
    pub joint_torque_external: Vec<f64>,
}

impl LcmType for IiwaStatus {
    const NAME: &'static str = "drake.lcmt_iiwa_status";
    fn fingerprint() -> u64 {
        fingerprint!("drake.lcmt_iiwa_status")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        let n = self.joint_position_measured.len();
        e.i32(n as i32);
        for v in [
            &self.joint_position_measured,
            &self.joint_velocity_estimated,
            &self.joint_position_commanded,
            &self.joint_position_ipo,
            &self.joint_torque_measured,
            &self.joint_torque_commanded,
            &self.joint_torque_external,
        ] {
            joints(v, n, e);
        }
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        let n = d.i32()? as i64;
        let n = d.length(n, 7 * 8)?;
        for v in [
            &mut self.joint_position_measured,
            &mut self.joint_velocity_estimated,
            &mut self.joint_position_commanded,
            &mut self.joint_position_ipo,
            &mut self.joint_torque_measured,
            &mut self.joint_torque_commanded,
            &mut self.joint_torque_external,
        ] {
            d.f64s_into(n, v)?;
        }
        Ok(())
    }
}

/// `standoff.parameter_command_t`: the operator changes avoidance
/// parameters while running (validated by the bridge, all or nothing).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ParameterCommand {
    pub utime: i64,
    pub sequence: i64,
    pub set: i32,
    pub avoidance_enabled: bool,
    pub stand_off: f64,
    pub detection_threshold: f64,
}

impl ParameterCommand {
    pub const SET_AVOIDANCE: i32 = 1;
    pub const SET_STAND_OFF: i32 = 2;
    pub const SET_THRESHOLD: i32 = 4;
}

impl LcmType for ParameterCommand {
    const NAME: &'static str = "standoff.parameter_command_t";
    fn fingerprint() -> u64 {
        fingerprint!("standoff.parameter_command_t")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        e.i64(self.sequence);
        e.i32(self.set);
        e.bool(self.avoidance_enabled);
        e.f64(self.stand_off);
        e.f64(self.detection_threshold);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        self.sequence = d.i64()?;
        self.set = d.i32()?;
        self.avoidance_enabled = d.bool()?;
        self.stand_off = d.f64()?;
        self.detection_threshold = d.f64()?;
        Ok(())
    }
}

/// `standoff.parameter_state_t`: the parameters in force, and the verdict
/// on the last parameter command.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ParameterState {
    pub utime: i64,
    pub command_sequence: i64,
    pub accepted: bool,
    pub reason: String,
    pub avoidance_enabled: bool,
    pub stand_off: f64,
    pub detection_threshold: f64,
    pub max_detection_threshold: f64,
    pub floor: f64,
    pub remote_avoidance_off_allowed: bool,
}

impl LcmType for ParameterState {
    const NAME: &'static str = "standoff.parameter_state_t";
    fn fingerprint() -> u64 {
        fingerprint!("standoff.parameter_state_t")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        e.i64(self.command_sequence);
        e.bool(self.accepted);
        e.string(&self.reason);
        e.bool(self.avoidance_enabled);
        e.f64(self.stand_off);
        e.f64(self.detection_threshold);
        e.f64(self.max_detection_threshold);
        e.f64(self.floor);
        e.bool(self.remote_avoidance_off_allowed);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        self.command_sequence = d.i64()?;
        self.accepted = d.bool()?;
        d.string_into(&mut self.reason)?;
        self.avoidance_enabled = d.bool()?;
        self.stand_off = d.f64()?;
        self.detection_threshold = d.f64()?;
        self.max_detection_threshold = d.f64()?;
        self.floor = d.f64()?;
        self.remote_avoidance_off_allowed = d.bool()?;
        Ok(())
    }
}

/// `standoff.trajectory_command_t`: move the reference to a task-space goal.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrajectoryCommand {
    pub utime: i64,
    pub sequence: i64,
    pub mode: i8,
    pub target: [f64; 7],
    pub speed: f64,
}

impl TrajectoryCommand {
    pub const MODE_GOTO: i8 = 0;
    pub const MODE_STOP: i8 = 1;
}

impl LcmType for TrajectoryCommand {
    const NAME: &'static str = "standoff.trajectory_command_t";
    fn fingerprint() -> u64 {
        fingerprint!("standoff.trajectory_command_t")
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i64(self.utime);
        e.i64(self.sequence);
        e.i8(self.mode);
        e.f64s(&self.target);
        e.f64(self.speed);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.utime = d.i64()?;
        self.sequence = d.i64()?;
        self.mode = d.i8()?;
        self.target = d.f64_array()?;
        self.speed = d.f64()?;
        Ok(())
    }
}
