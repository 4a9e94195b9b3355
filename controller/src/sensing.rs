//! Sensed obstacles: proximity sensors on the arm, whose readings become
//! obstacles of the detection database for as long as they hold
//! (docs/sensing.md).
//!
//! The paper says its avoidance "is equally applicable to both model-based
//! and sensor-based collision avoidance": the on-line distance computation
//! is replaced by the readings of proximity sensors mounted on the arm.
//! Here a reading is turned into the obstacle it proves, and that obstacle
//! is handed to the same detection, zones, perturbations (eqs. 1–3) and
//! hard guard as every modelled one:
//!
//! - A sensor rides on link `link` of its arm: its origin o and axis u are
//!   `link[m]` of forward kinematics applied to their q = 0 values
//!   ([`ProximitySensor::ray`]).
//! - A range r within the sensor's cone of half-angle α says that
//!   something lies on the cone's cap at range r, we do not know where. The
//!   ball about `o + r·u` of radius `2 r sin(α/2)` holds the whole cap, and
//!   `3σ` of range noise more: the sensed obstacle is that ball
//!   ([`cap_radius`]). It is placed in the world at the pose the reading
//!   arrived at, and stays there: it does not ride with the arm.
//! - It may move: until the next reading its radius grows by
//!   `obstacle_speed · age` (the guard's own assumption about moving
//!   obstacles), and the guard treats it as a moving obstacle.
//! - A reading that is not finite, outside `[min_range, max_range]`, older
//!   than the last one (by the sender's stamp) or from an unknown sensor is
//!   refused and counted ([`RangeRefused`]; [`RESTART_AFTER`] in a row
//!   stamped before it are a restarted sensor, taken afresh); so is a range that has not
//!   changed by a bit in [`SensingParams::stuck_after`] readings while the
//!   sensor moved more than [`STUCK_TRAVEL`] along its axis (a stuck sensor). A range
//!   that jumps nearer than the last by more than
//!   [`SensingParams::confirm_jump`] waits for the next reading to confirm
//!   it (a spurious short range is dropped and counted). A ball that lies
//!   within the arm's own capsules (plus [`SensingParams::self_margin`]) is
//!   the arm itself, and is dropped (counted).
//! - A sensor is **silent** once its last reading is older than
//!   [`SensingParams::max_age`]: its last obstacle is kept where it was
//!   (its growth stops at `obstacle_speed · max_age`), and while any sensor
//!   is silent the bridge moves the arm at
//!   [`SensingParams::silent_speed_scale`] of its rate limits
//!   (unseen space is not free).
//!
//! Everything per reading and per cycle is allocation-free.

use crate::Vec3;
use crate::detection::Database;
use crate::kinematics::{ArmPose, Segment};

/// A proximity sensor mounted on an arm (a time-of-flight or capacitive
/// sensor: one range within a cone).
#[derive(Debug, Clone, PartialEq)]
pub struct ProximitySensor {
    /// Its name (readings name it; unique in the scene).
    pub name: String,
    /// The arm it rides on (index into the database's arms).
    pub arm: usize,
    /// The link it is fixed in (0 = the base, 7 = the last link).
    pub link: usize,
    /// Its origin at q = 0, in the arm's base frame placed in the world
    /// (the value `ArmPose::link[link]` maps to its world place; m).
    pub origin: Vec3,
    /// Its axis at q = 0 (unit, same frame).
    pub direction: Vec3,
    /// The cone's half-angle α (rad, in (0, π/4]).
    pub half_angle: f64,
    /// Nearer than this it cannot measure (m).
    pub min_range: f64,
    /// Farther than this it sees nothing (m).
    pub max_range: f64,
    /// How often it reads (Hz; what a simulated world publishes at).
    pub rate: f64,
    /// Its range noise, one standard deviation (m).
    pub noise: f64,
    /// The sensed object it feeds (index into the database's objects).
    pub object: usize,
    /// Its slot in [`Database::sensed`].
    pub slot: usize,
}

impl ProximitySensor {
    /// The sensor's origin o and unit axis u in the world, at `pose` (the
    /// pose of its arm).
    pub fn ray(&self, pose: &ArmPose) -> (Vec3, Vec3) {
        let g = &pose.link[self.link.min(crate::N_JOINTS)];
        ((g * nalgebra::Point3::from(self.origin)).coords, g.rotation * self.direction)
    }
}

/// Where a sensor sits, as a scene writes it ([`place`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mount {
    /// The segment it is on.
    pub segment: Segment,
    /// Where along the segment's centre line (0 proximal end, 1 distal end).
    pub at: f64,
    /// Where it looks, in the world, with the arm at the scene's pose
    /// (need not be unit; along the segment for a sensor on its end).
    pub toward: Vec3,
    /// The link it is fixed in, if not the segment's usual one
    /// ([`default_link`]).
    pub link: Option<usize>,
}

/// The link a segment's body is fixed in on a spherical-shoulder,
/// spherical-wrist 7-DOF arm (joints 1–3 the shoulder, 4 the elbow, 5–7 the
/// wrist): the upper arm rolls with joint 3, the forearm with joint 5, the
/// tool with joint 7.
pub fn default_link(segment: Segment) -> usize {
    match segment {
        Segment::UpperArm => 3,
        Segment::Forearm => 5,
        Segment::Tool => 7,
    }
}

/// Why a mount cannot be placed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MountError {
    /// `at` outside [0, 1] or not finite.
    #[error("`at` = {0} must be within [0, 1]")]
    At(f64),
    /// `toward` zero or not finite.
    #[error("`toward` must be a finite non-zero direction")]
    Toward,
    /// A link beyond the arm's.
    #[error("`link` = {0} must be within 0..=7")]
    Link(usize),
}

/// A mount at the arm's `pose` into link-fixed values: (link, origin at
/// q = 0, axis at q = 0). The origin is on the segment's capsule surface:
/// out from the centre line along the part of `toward` across the segment,
/// or, for a sensor looking along it, along `toward` itself.
pub fn place(
    mount: &Mount,
    pose: &ArmPose,
    model: &crate::model::ArmModel,
) -> Result<(usize, Vec3, Vec3), MountError> {
    if !(mount.at.is_finite() && (0.0..=1.0).contains(&mount.at)) {
        return Err(MountError::At(mount.at));
    }
    let n = mount.toward.norm();
    if !(n.is_finite() && n > 1e-9) {
        return Err(MountError::Toward);
    }
    let u = mount.toward / n;
    let link = mount.link.unwrap_or(default_link(mount.segment));
    if link > crate::N_JOINTS {
        return Err(MountError::Link(link));
    }
    let cap = pose.capsule(mount.segment, model);
    let c = cap.a + (cap.b - cap.a) * mount.at;
    let axis = (cap.b - cap.a).try_normalize(1e-12).unwrap_or(u);
    let across = u - axis * axis.dot(&u);
    let out = if across.norm() > 0.1 { across.normalize() } else { u };
    let o = c + out * cap.radius;
    let g = pose.link[link].inverse();
    Ok((link, (g * nalgebra::Point3::from(o)).coords, g.rotation * u))
}

/// The radius of the ball that holds a cone's cap at range `r`, with
/// `3σ` of range noise: `2 r sin(α/2) + 3σ`.
pub fn cap_radius(r: f64, half_angle: f64, noise: f64) -> f64 {
    2.0 * r * (half_angle / 2.0).sin() + 3.0 * noise
}

/// A sensed obstacle as the database holds it ([`Database::sensed`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensedBall {
    /// Whether there is one (a sensor that sees nothing holds none).
    pub present: bool,
    /// Its centre (world, m).
    pub center: Vec3,
    /// Its radius (m).
    pub radius: f64,
}

/// A depth camera of the cell (docs/sensing.md § Point clouds).
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// Its name (clouds name it; unique).
    pub name: String,
    /// Each point is grown by this (m): the camera's depth noise and
    /// pixel footprint.
    pub point_radius: f64,
    /// A cloud older than this (s) is stale: the camera is silent.
    pub max_age: f64,
    /// Where the camera is mounted (world), if the scene says: a cloud
    /// whose pose is farther than [`POSE_TOLERANCE`] from it is refused.
    pub pose: Option<nalgebra::Isometry3<f64>>,
}

/// How far a cloud's camera pose may be from the declared one: 2 cm, 2°.
pub const POSE_TOLERANCE: (f64, f64) = (0.02, 2.0 * std::f64::consts::PI / 180.0);

/// A camera and its last cloud, as the database holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct SensedCloud {
    /// The camera.
    pub camera: Camera,
    /// Its object in the database.
    pub object: usize,
    /// Its last cloud (world frame, the arm's own points filtered out).
    pub cloud: crate::geometry::cloud::PointCloud,
    /// When it arrived (the cycle's clock, s).
    pub arrived: Option<f64>,
    /// The sender's stamp (µs).
    pub stamp: Option<i64>,
}

/// How readings are judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensingParams {
    /// Readings are used (off: every reading is ignored, every sensed
    /// obstacle cleared; the negative control).
    pub enabled: bool,
    /// A sensor whose last reading arrived longer ago than this is silent (s).
    pub max_age: f64,
    /// How fast a sensed obstacle may move toward the arm (m/s): its ball
    /// grows by this times its age.
    pub obstacle_speed: f64,
    /// This many bit-identical ranges in a row, while the sensor moved more
    /// than [`STUCK_TRAVEL`] along its axis, make a stuck sensor.
    pub stuck_after: u32,
    /// A ball within the arm's own capsules grown by this is the arm itself (m).
    pub self_margin: f64,
    /// A range nearer than the last by more than this waits for the next
    /// reading to confirm it (m).
    pub confirm_jump: f64,
    /// While any sensor is silent, the arm moves at this fraction of its
    /// rate limits (0..=1).
    pub silent_speed_scale: f64,
}

impl Default for SensingParams {
    fn default() -> Self {
        SensingParams {
            enabled: true,
            max_age: 0.1,
            obstacle_speed: 0.25,
            stuck_after: 10,
            self_margin: 0.01,
            confirm_jump: 0.05,
            silent_speed_scale: 0.25,
        }
    }
}

/// How far a sensor must move along its own axis, with its range
/// bit-identical, to be found stuck (m): toward or away from what it
/// sees, a true range changes (a slide across a surface may keep it).
pub const STUCK_TRAVEL: f64 = 0.01;

/// One reading of one sensor, as it arrives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The sender's stamp (µs; must increase).
    pub stamp: i64,
    /// The range (m), when it saw something.
    pub range: Option<f64>,
}

/// Why a reading was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RangeRefused {
    /// No sensor of that name is declared.
    #[error("no sensor of that name is declared")]
    UnknownSensor,
    /// A NaN or infinite range.
    #[error("the range is not finite")]
    NonFinite,
    /// Outside the sensor's range.
    #[error("range {range} m is outside [{min}, {max}] m")]
    OutOfRange {
        /// The range (m).
        range: f64,
        /// The sensor's least range (m).
        min: f64,
        /// The sensor's greatest range (m).
        max: f64,
    },
    /// A stamp not after the last taken.
    #[error("stamp {0} µs is not after the last reading's")]
    OutOfOrder(i64),
    /// The same range, to the bit, while the sensor moved.
    #[error("the range has not changed in {0} readings while the sensor moved: stuck")]
    Stuck(u32),
}

/// What became of readings, by kind (counted since the start).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct SensingCounters {
    /// Readings taken.
    pub accepted: u64,
    /// Refused: unknown sensor.
    pub unknown_sensor: u64,
    /// Refused: NaN or infinite.
    pub non_finite: u64,
    /// Refused: outside the sensor's range.
    pub out_of_range: u64,
    /// Refused: a stamp not after the last.
    pub out_of_order: u64,
    /// Refused: a stuck sensor.
    pub stuck: u64,
    /// Short ranges the next reading did not confirm (dropped).
    pub unconfirmed: u64,
    /// Balls that were the arm itself (dropped).
    pub self_hits: u64,
    /// Cycles in which some sensor was silent.
    pub silent_cycles: u64,
    /// Sensors taken as restarted: [`RESTART_AFTER`] readings in a row
    /// stamped before the last taken one.
    pub restarts: u64,
}

/// A sensor whose stamps run this many readings in a row before its last
/// taken one has restarted (its clock began again): it is taken afresh,
/// not refused for ever.
pub const RESTART_AFTER: u32 = 10;

impl SensingCounters {
    /// Every refused reading.
    pub fn refused(&self) -> u64 {
        self.unknown_sensor + self.non_finite + self.out_of_range + self.out_of_order + self.stuck
    }
}

/// One sensor's state.
#[derive(Debug, Clone, Copy, Default)]
struct Track {
    /// The last taken reading's stamp.
    stamp: Option<i64>,
    /// When it arrived (the cycle's clock, s).
    arrived: Option<f64>,
    /// Its obstacle: centre and radius before growth, and its range.
    ball: Option<(Vec3, f64, f64)>,
    /// A short range waiting to be confirmed: (its ball, range).
    pending: Option<(Vec3, f64, f64)>,
    /// The last range's bits, how many in a row, and the origin and axis at the first.
    same: Option<(u64, u32, Vec3, Vec3)>,
    /// Readings in a row stamped before the last taken one.
    behind: u32,
}

/// The readings of a scene's sensors, judged and turned into the
/// database's sensed obstacles.
#[derive(Debug, Clone)]
pub struct Sensing {
    params: SensingParams,
    tracks: Vec<Track>,
    /// What became of readings.
    pub counters: SensingCounters,
    /// How many sensors were silent at the last [`Sensing::update`].
    pub silent: usize,
}

impl Sensing {
    /// Tracks for every sensor of `db` (allocates once).
    pub fn new(db: &Database, params: SensingParams) -> Self {
        Sensing {
            params,
            tracks: vec![Track::default(); db.sensors.len()],
            counters: SensingCounters::default(),
            silent: 0,
        }
    }

    /// The settings in force.
    pub fn params(&self) -> &SensingParams {
        &self.params
    }

    /// Turn readings on or off (off clears every sensed obstacle at the next update).
    pub fn set_enabled(&mut self, on: bool) {
        self.params.enabled = on;
    }

    /// The index of the sensor named `name`.
    pub fn sensor_index(db: &Database, name: &str) -> Option<usize> {
        db.sensors.iter().position(|s| s.name == name)
    }

    /// Take one reading of sensor `i` (index into the database's sensors),
    /// arrived at `t` (the cycle's clock, s), with its arm where `db` holds
    /// it. Allocation-free.
    pub fn on_reading(&mut self, db: &Database, i: usize, r: &Reading, t: f64) -> Result<(), RangeRefused> {
        let (Some(s), Some(track)) = (db.sensors.get(i), self.tracks.get_mut(i)) else {
            self.counters.unknown_sensor += 1;
            return Err(RangeRefused::UnknownSensor);
        };
        let c = &mut self.counters;
        if track.stamp.is_some_and(|last| r.stamp <= last) {
            track.behind += 1;
            if track.behind < RESTART_AFTER {
                c.out_of_order += 1;
                return Err(RangeRefused::OutOfOrder(r.stamp));
            }
            // Its clock began again: forget the old stream.
            c.restarts += 1;
            *track = Track::default();
        }
        track.behind = 0;
        let Some(a) = db.arms.get(s.arm) else {
            c.unknown_sensor += 1;
            return Err(RangeRefused::UnknownSensor);
        };
        let (o, u) = s.ray(&a.pose);
        if let Some(range) = r.range {
            if !range.is_finite() {
                c.non_finite += 1;
                return Err(RangeRefused::NonFinite);
            }
            if !(s.min_range..=s.max_range).contains(&range) {
                c.out_of_range += 1;
                return Err(RangeRefused::OutOfRange { range, min: s.min_range, max: s.max_range });
            }
            let bits = range.to_bits();
            let same = match track.same {
                Some((b, n, at, axis)) if b == bits => (b, n.saturating_add(1), at, axis),
                _ => (bits, 1, o, u),
            };
            track.same = Some(same);
            // Along its own axis: toward or away from what it sees (a
            // slide across keeps a true range the same).
            if same.1 >= self.params.stuck_after && (o - same.2).dot(&same.3).abs() > STUCK_TRAVEL {
                c.stuck += 1;
                return Err(RangeRefused::Stuck(same.1));
            }
        } else {
            track.same = None;
        }
        track.stamp = Some(r.stamp);
        track.arrived = Some(t);
        c.accepted += 1;
        let Some(range) = r.range else {
            track.ball = None;
            track.pending = None;
            return Ok(());
        };
        let centre = o + u * range;
        let radius = cap_radius(range, s.half_angle, s.noise);
        // The arm itself (the cone grazing its own links).
        let own = a.pose.capsules(&a.model).iter().any(|k| k.holds(&centre, self.params.self_margin));
        if own {
            c.self_hits += 1;
            track.ball = None;
            track.pending = None;
            return Ok(());
        }
        let last = track.ball.map_or(f64::INFINITY, |(_, _, r0)| r0);
        let jump = range < last - self.params.confirm_jump;
        match track.pending.take() {
            // Confirmed by this one: near where the pending one was.
            Some((p, _, _)) if (p - centre).norm() <= self.params.confirm_jump + radius => {
                track.ball = Some((centre, radius, range));
            }
            Some(_) if jump => {
                c.unconfirmed += 1;
                track.pending = Some((centre, radius, range));
            }
            Some(_) => {
                c.unconfirmed += 1;
                track.ball = Some((centre, radius, range));
            }
            None if jump => track.pending = Some((centre, radius, range)),
            None => track.ball = Some((centre, radius, range)),
        }
        Ok(())
    }

    /// Write every sensor's obstacle into `db` for the cycle at `t` (the
    /// cycle's clock, s): grown by `obstacle_speed · age`, the growth
    /// stopped at `max_age` for a silent sensor. Returns how many sensors
    /// are silent. Allocation-free.
    pub fn update(&mut self, db: &mut Database, t: f64) -> usize {
        let p = self.params;
        let mut silent = 0;
        for (i, track) in self.tracks.iter().enumerate() {
            let Some(slot) = db.sensors.get(i).map(|s| s.slot) else { continue };
            let ball = match (p.enabled, track.arrived) {
                (true, Some(at)) => {
                    let age = (t - at).max(0.0);
                    if age > p.max_age {
                        silent += 1;
                    }
                    track.ball.map(|(c, r, _)| SensedBall {
                        present: true,
                        center: c,
                        radius: r + p.obstacle_speed * age.min(p.max_age),
                    })
                }
                // Declared but never heard from: silent.
                (true, None) => {
                    silent += 1;
                    None
                }
                (false, _) => None,
            };
            db.set_sensed(slot, ball.unwrap_or_default());
        }
        // A camera whose last cloud is stale: its cloud is kept, and counts silent.
        for c in &db.clouds {
            match c.arrived {
                Some(at) if t - at <= c.camera.max_age => {}
                _ if p.enabled => silent += 1,
                _ => {}
            }
        }
        if silent > 0 {
            self.counters.silent_cycles += 1;
        }
        self.silent = silent;
        silent
    }

    /// The fraction of the rate limits the arm may move at now
    /// ([`SensingParams::silent_speed_scale`] while a sensor is silent).
    pub fn speed_scale(&self) -> f64 {
        if self.params.enabled && self.silent > 0 { self.params.silent_speed_scale } else { 1.0 }
    }

    /// Forget every reading (a new run, or the scene changed).
    pub fn reset(&mut self) {
        self.tracks.iter_mut().for_each(|t| *t = Track::default());
        self.silent = 0;
    }
}
