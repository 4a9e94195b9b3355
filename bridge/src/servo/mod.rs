//! The bridge's servo loop on the wire: one dedicated thread, paced by the
//! arm unit's status packets (the unit is the clock), answering each status
//! with a command at once. No async scheduler and no timer in the loop;
//! short datagrams are handled in place and every buffer is reused, so the
//! per-cycle path allocates nothing (tested with a counting allocator).
//!
//! Timing goes into HDR histograms: compute (status received → command
//! encoded), response (status received → command sent), status period; a
//! status whose sequence skips numbers counts the skipped ones as missed,
//! and a compute longer than the last status period counts an overrun.
//!
//! A status is answered only once the socket is drained (no datagram
//! waiting): after the bridge was held up, it answers
//! the newest status, not each stale one in turn (which would send the unit
//! a burst of old commands); the skipped ones count as `stale`.
//!
//! The loop runs on any [`standoff_lcm::socket::Link`] and any
//! [`standoff_runtime::clock::Clock`] ([`serve`]): [`run`] gives it the
//! kernel's sockets and the system clock, the tests a scripted link and a
//! manual clock (`bridge/tests/servo_loop.rs`).
//!
//! The cycle's clock is the loop's timeline of whole microseconds, the
//! same stamps `--record` writes, so a recording replays to the same
//! commands (`bridge replay`, [`crate::replay`]).

pub mod cloud;
mod events;
mod inputs;
mod record;
mod reports;
mod serve;

pub(crate) use inputs::{Applied, Inputs};
pub use serve::serve;

use crate::cycle::Cycle;
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::trust::AllowList;
use standoff_runtime::clock::SystemClock;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Channels and rates of a run.
#[derive(Debug, Clone)]
pub struct ServoConfig {
    /// Where to speak (an LCM URL).
    pub url: LcmUrl,
    /// The unit's statuses come in here.
    pub status_channel: String,
    /// Commands to the unit go out here.
    pub command_channel: String,
    /// Teleop commands from the operator.
    pub teleop_channel: String,
    /// Operator parameter commands (answered on `PREFIX_PARAMETERS`).
    pub parameter_channel: String,
    /// Trajectory commands.
    pub trajectory_channel: String,
    /// Proximity sensors' readings (`standoff_range_t`, docs/sensing.md;
    /// taken from the allow-list only, like the operator's inputs).
    pub proximity_channel: String,
    /// Depth-camera clouds, built on a thread of their own ([`cloud`]).
    pub clouds: Option<cloud::CloudLink>,
    /// Reports go to `PREFIX_DETECTION`, `PREFIX_AVOIDANCE`, `PREFIX_TIMING`,
    /// `PREFIX_PARAMETERS`.
    pub report_prefix: String,
    /// Publish reports every this many cycles.
    pub report_every: u64,
    /// Stop after this long of the loop's clock (else when `stop` is set).
    pub duration: Option<Duration>,
    /// `--record`: the event log to write.
    pub record: Option<std::path::PathBuf>,
    /// Other arms to follow: (status channel, arm index in the scene). Their
    /// capsules move with their measured joints (moving obstacles).
    pub other_arms: Vec<(String, usize)>,
    /// Where teleop, trajectory and parameter commands are taken from.
    pub allow: AllowList,
    /// The arm unit's protocol (`crate::protocol::UNITS`).
    pub unit: String,
    /// Counters the loop keeps current for a watcher on another thread
    /// (`bridge run`'s once-a-second status line).
    pub progress: Option<std::sync::Arc<Progress>>,
    /// Run a throwaway pass of the cycle ([`Cycle::prewarm`]) shortly
    /// before each status is due, so that the status finds caches warm
    /// (`--no-prewarm` turns it off).
    pub prewarm: bool,
    /// Never sleep while statuses come in: poll the socket in a loop
    /// between them (`--busy-poll`). One core is kept at 100 %, and in
    /// exchange the CPU never idles, so the status finds caches (and, on
    /// a VM, the vCPU) as the last cycle left them (docs/performance.md
    /// § A warm cycle). Off by default: the loop sleeps in `ppoll`.
    pub busy_poll: bool,
    /// `--rerun`/`--rrd`: each answered cycle is handed to the view's
    /// thread as a frame (after the command is sent, outside the timed
    /// window; dropped and counted when the view is behind).
    pub view: Option<standoff_view::Tap>,
}

/// How long before the next status is due the pre-warm pass runs.
pub const PREWARM_LEAD: Duration = Duration::from_micros(300);

/// What a run has done so far, kept current by the servo loop (a few
/// relaxed atomic stores per cycle: no lock, no allocation, no formatting)
/// and read by whoever shows it.
#[derive(Debug, Default)]
pub struct Progress {
    /// Statuses answered.
    pub cycles: std::sync::atomic::AtomicU64,
    /// Statuses missed.
    pub missed: std::sync::atomic::AtomicU64,
    /// Cycles in which the guard cut the step.
    pub guard_cycles: std::sync::atomic::AtomicU64,
    /// The least clearance so far (m), as `f64::to_bits`; +∞ at first.
    pub min_clearance_bits: std::sync::atomic::AtomicU64,
}

impl Progress {
    /// Nothing done yet.
    pub fn new() -> Self {
        let p = Progress::default();
        p.min_clearance_bits.store(f64::INFINITY.to_bits(), std::sync::atomic::Ordering::Relaxed);
        p
    }

    /// The least clearance so far (m; +∞ when nothing was near).
    pub fn min_clearance(&self) -> f64 {
        f64::from_bits(self.min_clearance_bits.load(std::sync::atomic::Ordering::Relaxed))
    }
}

/// The locked unit must be silent this long (s) before another source's
/// statuses are taken (a restarted unit sends from a new port).
pub const LOCK_SILENCE: f64 = 0.25;

/// While a second status stream was seen within this (s), the bridge holds
/// the arm (a fault of the link: it cannot tell which stream is the unit).
pub const CONTESTED_HOLD: f64 = 0.1;

/// Statuses not newer than the last one taken are dropped, until this many
/// in a row (a unit whose count started over on the same port).
pub const OLD_RUN_RESTART: u32 = 20;

/// A sequence gap larger than this is not counted as missed statuses (a
/// forged or restarted count).
pub const MAX_MISSED_RUN: i64 = 1 << 20;

/// Percentiles of one histogram (µs).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Percentiles {
    /// The median.
    pub p50: f64,
    /// The 99th percentile.
    pub p99: f64,
    /// The 99.9th percentile.
    pub p999: f64,
    /// The largest.
    pub max: f64,
}

/// What a run measured and counted.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ServoStats {
    /// Statuses answered (a command or, where the unit wants it, silence).
    pub cycles: u64,
    /// Statuses the unit numbered but the loop never answered (lost on the
    /// way, or skipped as stale).
    pub missed: u64,
    /// Cycles whose compute took longer than the status period they were in.
    pub overruns: u64,
    /// Status received → command encoded (µs).
    pub compute_us: Percentiles,
    /// Status received → command sent (µs).
    pub response_us: Percentiles,
    /// Between statuses taken (µs).
    pub period_us: Percentiles,
    /// Statuses that did not decode or were refused (bad joints), and
    /// other arms' statuses likewise.
    pub bad_status: u64,
    /// Teleop commands that did not decode or were refused.
    pub bad_teleop: u64,
    /// Datagrams dropped by the socket, all reasons.
    pub bad_datagrams: u64,
    /// Teleop commands received (from the allow-list).
    pub teleop_messages: u64,
    /// Parameter commands that did not decode.
    pub bad_parameters: u64,
    /// Parameter commands that decoded but were refused (out of range).
    pub parameters_refused: u64,
    /// Parameter commands applied.
    pub parameters_applied: u64,
    /// Trajectory commands that did not decode.
    pub bad_trajectory: u64,
    /// Trajectory commands refused (unreachable, out of range).
    pub trajectories_refused: u64,
    /// Trajectory commands taken.
    pub trajectories_accepted: u64,
    /// Messages on channels the bridge does not read (its own reports too).
    pub other_messages: u64,
    /// Statuses left unanswered because a newer one had come in by the time
    /// the socket was drained (after the bridge was held up).
    pub stale: u64,
    /// Cycles that re-seeded from the measured pose (first status, a gap
    /// longer than the status timeout, a unit fault or idle).
    pub reseeds: u64,
    /// The least clearance to anything but the arm itself (m), if
    /// anything came within the detection threshold.
    pub min_clearance_m: Option<f64>,
    /// Cycles in which the hard guard cut the commanded step.
    pub guard_cycles: u64,
    /// Cycles whose step started at or below a floor (only backing out allowed).
    pub guard_inside: u64,
    /// The least margin d − d_f the guard saw at a command (m).
    pub guard_min_margin_m: Option<f64>,
    /// Cycles whose teleop motion was dropped at the leash.
    pub leashed: u64,
    /// Commands the last check refused (they led the measured joints by
    /// more than the unit can lag, or their path from the measured joints
    /// entered a floor): a HOLD at the measured pose went instead.
    pub sent_refused: u64,
    /// Stalls: the operator commanded motion (or a trajectory ran) for more
    /// than 0.5 s (`STALL_TIME`) while the commanded joints did not move,
    /// and the guard cut steps or the last check held the arm meanwhile:
    /// the fence, not avoidance, stopped the arm. Each counted once.
    pub stalls: u64,
    /// Statuses from a second source while the locked unit was alive (not
    /// answered; the arm is held while they last), and how often the lock
    /// moved to a new source after the unit fell silent.
    pub foreign_status: u64,
    /// See `foreign_status`.
    pub relocks: u64,
    /// Statuses not newer than the last one taken (duplicates, reordered).
    pub old_status: u64,
    /// Operator inputs from addresses not on the allow-list.
    pub not_allowed: u64,
    /// Cycles answered with silence: the unit must not be commanded now
    /// (the iiwa driver's start guard), or its HOLD is said by silence.
    pub unsent: u64,
    /// What the unit's protocol adapter refused or changed, by cause.
    pub unit: crate::protocol::AdapterCounts,
    /// Datagrams the socket refused to send; log entries not written.
    pub send_errors: u64,
    /// See `send_errors`.
    pub record_errors: u64,
    /// Pre-warm passes run (about one per status while on).
    pub prewarms: u64,
    /// Busy-poll steps taken between statuses (`busy_poll`; 0 when off).
    pub spins: u64,
    /// Proximity readings received (from the allow-list), and those that
    /// did not decode.
    pub range_messages: u64,
    /// See `range_messages`.
    pub bad_range_messages: u64,
    /// What became of the readings that decoded (docs/sensing.md).
    pub sensing: controller::sensing::SensingCounters,
    /// Depth-camera clouds: built and taken, refused, dropped behind, the
    /// arm's own points dropped, the longest build (µs).
    pub clouds_built: u64,
    /// See `clouds_built`.
    pub clouds_refused: u64,
    /// See `clouds_built`.
    pub clouds_dropped: u64,
    /// See `clouds_built`.
    pub cloud_self_points: u64,
    /// See `clouds_built`.
    pub cloud_max_build_us: u64,
}

/// One object's record over a run, for the end-of-run report.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ObjectClearance {
    /// The object.
    pub name: String,
    /// The least clearance d_m seen (m).
    pub min_clearance_m: f64,
    /// The largest intrusion e = d_r − d_m into its stand-off (m; ≤ 0 when
    /// the stand-off was never entered), with the d_r in force each cycle.
    pub max_intrusion_m: f64,
}

/// Per object within the detection threshold at some cycle.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Clearances(pub Vec<ObjectClearance>);

/// Run on the kernel's sockets for `cfg.url` and the system clock until
/// `stop` is set or the duration elapses.
pub fn run(cfg: &ServoConfig, cycle: &mut Cycle, stop: &AtomicBool) -> anyhow::Result<ServoStats> {
    run_with_clearances(cfg, cycle, stop).map(|(s, _)| s)
}

/// [`run`], also returning each object's least clearance.
pub fn run_with_clearances(
    cfg: &ServoConfig,
    cycle: &mut Cycle,
    stop: &AtomicBool,
) -> anyhow::Result<(ServoStats, Clearances)> {
    let mut socket = LcmSocket::open(&cfg.url)?;
    serve(cfg, cycle, stop, &mut socket, &SystemClock::new())
}
