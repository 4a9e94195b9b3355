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
//! A status is answered only if no newer one is already waiting on the
//! socket (a non-blocking peek): after the bridge was held up, it answers
//! the newest status, not each stale one in turn (which would send the unit
//! a burst of old commands); the skipped ones count as `stale`.
//!
//! The cycle's clock is the loop's timeline of whole microseconds, the
//! same stamps `--record` writes, so a recording replays to the same
//! commands (`bridge replay`, [`crate::replay`]).

use crate::cycle::{Cycle, ParameterRefused, TrajectoryRefused};
use crate::lcm::codec::LcmType;
use crate::lcm::datagram::{self, Datagram, Reassembler};
use crate::lcm::log::LogWriter;
use crate::lcm::transport::{LcmUrl, sender, std_socket};
use crate::lcm::types::{
    AvoidanceReport, DetectionReport, LoopTiming, ParameterCommand, ParameterState, Proximity, ServoStatus,
    TeleopCommand, TrajectoryCommand,
};
use crate::protocol::{ArmStatus, UnitProtocol};
use crate::trust::{AllowList, Source, SourceLock};
use controller::detection::{Category, Zone};
use hdrhistogram::Histogram;
use std::io::BufWriter;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Channels and rates of a run.
#[derive(Debug, Clone)]
pub struct ServoConfig {
    pub url: LcmUrl,
    pub status_channel: String,
    pub command_channel: String,
    pub teleop_channel: String,
    /// Operator parameter commands (answered on `PREFIX_PARAMETERS`).
    pub parameter_channel: String,
    /// Trajectory commands.
    pub trajectory_channel: String,
    /// Reports go to `PREFIX_DETECTION`, `PREFIX_AVOIDANCE`, `PREFIX_TIMING`,
    /// `PREFIX_PARAMETERS`.
    pub report_prefix: String,
    /// Publish reports every this many cycles.
    pub report_every: u64,
    pub duration: Option<Duration>,
    pub record: Option<std::path::PathBuf>,
    /// Other arms to follow: (status channel, arm index in the scene). Their
    /// capsules move with their measured joints (moving obstacles).
    pub other_arms: Vec<(String, usize)>,
    /// Where teleop, trajectory and parameter commands are taken from.
    pub allow: AllowList,
    /// The arm unit's protocol (`crate::protocol::UNITS`).
    pub unit: String,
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
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

/// What a run measured and counted.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ServoStats {
    pub cycles: u64,
    pub missed: u64,
    pub overruns: u64,
    pub compute_us: Percentiles,
    pub response_us: Percentiles,
    pub period_us: Percentiles,
    pub bad_status: u64,
    pub bad_teleop: u64,
    pub bad_datagrams: u64,
    pub teleop_messages: u64,
    /// Parameter commands that did not decode.
    pub bad_parameters: u64,
    /// Parameter commands that decoded but were refused (out of range).
    pub parameters_refused: u64,
    pub parameters_applied: u64,
    pub bad_trajectory: u64,
    pub trajectories_refused: u64,
    pub trajectories_accepted: u64,
    /// Messages on channels the bridge does not read (its own reports too).
    pub other_messages: u64,
    /// Statuses left unanswered because a newer one had come in by the time
    /// the socket was drained (after the bridge was held up).
    pub stale: u64,
    /// Cycles that re-seeded from the measured pose (first status, a gap
    /// longer than the status timeout, a unit fault or idle).
    pub reseeds: u64,
    pub min_clearance_m: Option<f64>,
    /// Cycles in which the hard guard cut the commanded step.
    pub guard_cycles: u64,
    /// Cycles whose step started at or below a floor (only backing out allowed).
    pub guard_inside: u64,
    /// The least margin d − d_f the guard saw at a command (m).
    pub guard_min_margin_m: Option<f64>,
    /// Cycles whose teleop motion was dropped at the leash.
    pub leashed: u64,
    /// Statuses from a second source while the locked unit was alive (not
    /// answered; the arm is held while they last), and how often the lock
    /// moved to a new source after the unit fell silent.
    pub foreign_status: u64,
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
    pub record_errors: u64,
}

/// One object's record over a run, for the end-of-run report.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ObjectClearance {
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

fn pct(h: &Histogram<u64>) -> Percentiles {
    let us = |ns: u64| ns as f64 / 1e3;
    if h.is_empty() {
        return Percentiles::default();
    }
    Percentiles {
        p50: us(h.value_at_quantile(0.5)),
        p99: us(h.value_at_quantile(0.99)),
        p999: us(h.value_at_quantile(0.999)),
        max: us(h.max()),
    }
}

fn utime() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_micros() as i64)
}

fn new_hist() -> anyhow::Result<Histogram<u64>> {
    Ok(Histogram::new_with_bounds(1, 60_000_000_000, 3)?)
}

/// Run until `stop` is set or the duration elapses.
pub fn run(cfg: &ServoConfig, cycle: &mut Cycle, stop: &Arc<AtomicBool>) -> anyhow::Result<ServoStats> {
    run_with_clearances(cfg, cycle, stop).map(|(s, _)| s)
}

/// [`run`], also returning each object's least clearance.
pub fn run_with_clearances(
    cfg: &ServoConfig,
    cycle: &mut Cycle,
    stop: &Arc<AtomicBool>,
) -> anyhow::Result<(ServoStats, Clearances)> {
    // Per object: (least clearance, largest intrusion).
    let mut per_object = vec![(f64::INFINITY, f64::NEG_INFINITY); cycle.db.objects.len()];
    let (socket, dest, _) = std_socket(&cfg.url)?;
    socket.set_nonblocking(true)?;
    // Sent from a port of our own: the unit locks onto it (`crate::trust`).
    let tx = match sender(&cfg.url)? {
        Some(t) => t,
        None => socket.try_clone()?,
    };
    let timeline = Timeline::new();
    let rec = match &cfg.record {
        Some(p) => Some(Recorder::create(p, timeline)?),
        None => None,
    };
    let mut buf = vec![0u8; 65_536];
    let mut reassembler = Reassembler::default();
    let unit = crate::protocol::by_name(&cfg.unit, &cycle.db.arms[cycle.config.arm].model)?;
    let mut inputs = Inputs::new(unit);
    let mut param_state = ParameterState { command_sequence: -1, accepted: true, ..Default::default() };
    let param_channel = format!("{}_PARAMETERS", cfg.report_prefix);
    let mut payload = Vec::with_capacity(2048);
    let mut out = Vec::with_capacity(2048);
    let mut frags = Vec::new();
    let (mut compute, mut response, mut period) = (new_hist()?, new_hist()?, new_hist()?);
    let mut stats = ServoStats::default();
    let epoch = timeline.epoch;
    let mut first_us: Option<i64> = None;
    let mut last_status_at: Option<Instant> = None;
    let mut last_period_ns: u64 = u64::MAX;
    // The sequence of the last status answered, or waiting to be.
    let mut newest_seq: Option<i64> = None;
    let mut newest_utime = i64::MIN;
    let mut old_run = 0u32;
    let mut last_answered: Option<i64> = None;
    let mut send_seq: u32 = 0;
    let mut min_clear = f64::INFINITY;
    let mut guard_margin = f64::INFINITY;
    let mut lock = SourceLock::new(LOCK_SILENCE);
    // The newest valid status not yet answered: (arrival, cycle time).
    let mut pending: Option<(Instant, f64)> = None;
    let end = cfg.duration.map(|d| epoch + d);
    let mut io = Io { socket: &tx, dest, rec, stats: IoCounts::default() };
    while !stop.load(Ordering::Relaxed) && end.is_none_or(|e| Instant::now() < e) {
        let (n, from) = match socket.recv_from(&mut buf) {
            Ok(got) => got,
            Err(_) => {
                // Nothing waiting: every datagram that came in is handled, so
                // answer the newest status (one command after a stall, never
                // a burst), or wait for the next datagram.
                let Some((at, t)) = pending.take() else {
                    wait_readable(&socket, 50);
                    continue;
                };
                if let Some(p) = last_status_at {
                    last_period_ns = (at - p).as_nanos() as u64;
                    let _ = period.record(last_period_ns);
                }
                last_status_at = Some(at);
                let s = inputs.status.sequence;
                if let Some(l) = last_answered
                    && let Some(d) = s.checked_sub(l)
                    && d > 1
                    && d <= MAX_MISSED_RUN
                {
                    stats.missed += (d - 1) as u64;
                }
                last_answered = Some(s);
                cycle.set_link_hold(lock.contested(t, CONTESTED_HOLD));
                let Ok(cmd) = cycle.on_status(&inputs.status, t) else {
                    stats.bad_status += 1;
                    continue;
                };
                let speak = inputs.unit.write(&inputs.status, cmd, &mut payload);
                let computed = Instant::now();
                if speak {
                    send_seq = send_seq.wrapping_add(1);
                    if datagram::build_short_into(send_seq, &cfg.command_channel, &payload, &mut out)
                        .is_some()
                    {
                        io.send(&out);
                    }
                } else {
                    stats.unsent += 1;
                }
                let sent = Instant::now();
                let c_ns = (computed - at).as_nanos() as u64;
                let _ = compute.record(c_ns);
                if speak {
                    let _ = response.record((sent - at).as_nanos() as u64);
                    io.outgoing(send_seq, &cfg.command_channel, &payload);
                }
                // An overrun: the cycle took longer than the status period it is in.
                if c_ns > last_period_ns {
                    stats.overruns += 1;
                }
                stats.cycles += 1;
                if cycle.outcome.reseeded {
                    stats.reseeds += 1;
                }
                let g = cycle.outcome.guard;
                stats.guard_cycles += u64::from(g.acted);
                stats.guard_inside += u64::from(g.inside);
                stats.leashed += u64::from(cycle.outcome.leashed);
                if g.margin.is_finite() {
                    guard_margin = guard_margin.min(g.margin);
                }
                for p in &cycle.detection().within {
                    if p.category != Category::SelfCollision {
                        min_clear = min_clear.min(p.distance);
                    }
                    let e = cycle.stand_off_for(p) - p.distance;
                    if let Some((d, i)) = per_object.get_mut(p.object) {
                        *d = d.min(p.distance);
                        *i = i.max(e);
                    }
                }
                if stats.cycles.is_multiple_of(cfg.report_every.max(1)) {
                    stats.foreign_status = lock.foreign;
                    stats.relocks = lock.relocks;
                    publish_reports(
                        cfg,
                        cycle,
                        &stats,
                        [&compute, &response, &period],
                        &mut io,
                        &mut frags,
                        &mut send_seq,
                    );
                    let bytes = parameter_state(cycle, &mut param_state);
                    io.report(&param_channel, &bytes, &mut frags, &mut send_seq);
                }
                continue;
            }
        };
        let at = Instant::now();
        // Short datagrams in place; fragments through the reassembler.
        let owned;
        let (seq, channel, data): (Option<u32>, &str, &[u8]) = match datagram::parse(&buf[..n]) {
            Ok(Datagram::Short { seq, channel, payload }) => (Some(seq), channel, payload),
            Ok(Datagram::Fragment { .. }) => match reassembler.push(from, &buf[..n]) {
                Some(m) => {
                    owned = m;
                    (None, owned.channel.as_str(), owned.data.as_slice())
                }
                None => continue,
            },
            Err(r) => {
                reassembler.counts.count(r);
                continue;
            }
        };
        let ts = timeline.stamp(at);
        io.incoming(ts, seq, channel, data);
        let t = (ts - *first_us.get_or_insert(ts)) as f64 * 1e-6;
        // Who sent it: one unit on the status channel, operator inputs
        // from the allow-list only.
        if channel == cfg.status_channel && lock.check(from, t) == Source::Foreign {
            lock.foreign_seen(t);
            continue;
        }
        let operator = channel == cfg.teleop_channel
            || channel == cfg.parameter_channel
            || channel == cfg.trajectory_channel;
        if operator && !cfg.allow.allows(from.ip()) {
            stats.not_allowed += 1;
            continue;
        }
        match inputs.apply(cfg, cycle, channel, data, t) {
            Applied::Status { valid: true } => {
                lock.accept(from, t);
                // Not newer than what was answered or waits (a duplicate, a
                // reordered datagram: its sequence and its time are both
                // old): not answered. A unit whose count starts over (a
                // restart behind a relay keeping the port) has an older
                // sequence but a newer time, and is taken at once; without
                // a clock, after a few.
                let s = inputs.status.sequence;
                let u = inputs.status.utime.unwrap_or(i64::MIN);
                let later = u > newest_utime;
                let restarted = later && newest_utime > 0;
                if newest_seq.is_some_and(|n| s <= n) && !restarted && old_run < OLD_RUN_RESTART {
                    old_run += 1;
                    stats.old_status += 1;
                    inputs.restore_previous_status();
                    continue;
                }
                old_run = 0;
                newest_seq = Some(s);
                newest_utime = newest_utime.max(u);
                if pending.is_some() {
                    stats.stale += 1;
                }
                pending = Some((at, t));
            }
            Applied::Status { valid: false } | Applied::OtherArm { valid: false } => {
                stats.bad_status += 1;
            }
            Applied::OtherArm { valid: true } => {}
            Applied::Teleop { valid } => {
                stats.teleop_messages += 1;
                stats.bad_teleop += u64::from(!valid);
            }
            Applied::Parameters(None) => stats.bad_parameters += 1,
            Applied::Parameters(Some(verdict)) => {
                match &verdict {
                    Ok(()) => stats.parameters_applied += 1,
                    Err(_) => stats.parameters_refused += 1,
                }
                // Rare (an operator's key press): the answer may allocate.
                param_state.command_sequence = inputs.parameters.sequence;
                param_state.accepted = verdict.is_ok();
                param_state.reason = verdict.err().map(|e| e.to_string()).unwrap_or_default();
                let bytes = parameter_state(cycle, &mut param_state);
                io.report(&param_channel, &bytes, &mut frags, &mut send_seq);
            }
            Applied::Trajectory(verdict) => match verdict {
                None => stats.bad_trajectory += 1,
                Some(Ok(())) => stats.trajectories_accepted += 1,
                Some(Err(_)) => stats.trajectories_refused += 1,
            },
            Applied::Other => stats.other_messages += 1,
        }
    }
    stats.foreign_status = lock.foreign;
    stats.relocks = lock.relocks;
    stats.unit = inputs.unit.counts();
    stats.send_errors = io.stats.send_errors;
    stats.record_errors = io.stats.record_errors;
    stats.compute_us = pct(&compute);
    stats.response_us = pct(&response);
    stats.period_us = pct(&period);
    stats.bad_datagrams = reassembler.counts.dropped();
    stats.min_clearance_m = min_clear.is_finite().then_some(min_clear);
    stats.guard_min_margin_m = guard_margin.is_finite().then_some(guard_margin);
    if let Some(w) = io.rec.as_mut()
        && let Err(e) = w.log.flush()
    {
        stats.record_errors += 1;
        eprintln!("bridge: --record: {e}");
    }
    let clear = Clearances(
        cycle
            .db
            .objects
            .iter()
            .zip(&per_object)
            .filter(|(_, (d, _))| d.is_finite())
            .map(|(o, &(d, i))| ObjectClearance {
                name: o.name.clone(),
                min_clearance_m: d,
                max_intrusion_m: i,
            })
            .collect(),
    );
    Ok((stats, clear))
}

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
}

/// What one input message did to the cycle.
#[derive(Debug)]
pub(crate) enum Applied {
    /// A status of the active arm: decoded and checked (`valid`); the
    /// caller decides whether to answer it.
    Status {
        valid: bool,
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
        }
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
            let valid = self.unit.read(data, t, &mut self.previous).is_ok()
                && cycle.check_status(&self.previous).is_ok();
            if valid {
                std::mem::swap(&mut self.status, &mut self.previous);
            }
            return Applied::Status { valid };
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

/// The loop's timeline: whole microseconds, anchored to the wall clock at
/// the start and monotonic after it. Each datagram's stamp is its time in
/// the log, and the cycle's time is its stamp less the first datagram's, so
/// a recorded run replays with the very same times (`crate::replay`).
#[derive(Debug, Clone, Copy)]
struct Timeline {
    epoch: Instant,
    start_us: i64,
}

impl Timeline {
    fn new() -> Self {
        Timeline { epoch: Instant::now(), start_us: utime() }
    }

    fn stamp(&self, at: Instant) -> i64 {
        self.start_us + at.saturating_duration_since(self.epoch).as_micros() as i64
    }
}

/// How many of its own recent sends the recorder remembers, to know their
/// copies when multicast loops them back.
const ECHOES: usize = 64;

/// `--record`: an LCM event log of every message the loop received and
/// every message it sent (written as sent), each once, on the loop's
/// timeline. On a multicast URL the loop also hears its own messages come
/// back; those copies (the same sequence number, channel and bytes as a
/// recent send) are not written again.
struct Recorder {
    log: LogWriter<BufWriter<std::fs::File>>,
    timeline: Timeline,
    /// Recent sends: (LCM sequence number, length, hash of channel and data).
    sent: [(u32, usize, u64); ECHOES],
    next: usize,
}

/// FNV-1a over the channel and the data (cheap; a filter, not a checksum).
fn fingerprint(channel: &str, data: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in channel.as_bytes().iter().chain([0u8].iter()).chain(data) {
        h = (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
    }
    h
}

impl Recorder {
    fn create(path: &std::path::Path, timeline: Timeline) -> std::io::Result<Self> {
        Ok(Recorder {
            log: LogWriter::new(BufWriter::new(std::fs::File::create(path)?)),
            timeline,
            sent: [(0, usize::MAX, 0); ECHOES],
            next: 0,
        })
    }

    /// A received message (`seq`: its LCM sequence number, when it came in
    /// one datagram), stamped `utime`.
    fn incoming(&mut self, utime: i64, seq: Option<u32>, channel: &str, data: &[u8]) -> std::io::Result<()> {
        let h = fingerprint(channel, data);
        let echo = self.sent.iter().any(|&(s, n, f)| n == data.len() && f == h && seq.is_none_or(|q| q == s));
        if echo { Ok(()) } else { self.log.write(utime, channel, data) }
    }

    /// A message this loop sent with LCM sequence number `seq`.
    fn outgoing(&mut self, seq: u32, channel: &str, data: &[u8]) -> std::io::Result<()> {
        self.sent[self.next] = (seq, data.len(), fingerprint(channel, data));
        self.next = (self.next + 1) % ECHOES;
        self.log.write(self.timeline.stamp(Instant::now()), channel, data)
    }
}

/// Wait until `socket` has a datagram, at most `ms` milliseconds.
fn wait_readable(socket: &std::net::UdpSocket, ms: i32) {
    use std::os::fd::AsRawFd;
    let mut fds = libc::pollfd { fd: socket.as_raw_fd(), events: libc::POLLIN, revents: 0 };
    // SAFETY: one valid pollfd for the duration of the call.
    let _ = unsafe { libc::poll(&mut fds, 1, ms) };
}

/// Send and record failures, counted (a lost report or log entry must
/// not go unnoticed, nor stop the loop).
#[derive(Debug, Clone, Copy, Default)]
struct IoCounts {
    send_errors: u64,
    record_errors: u64,
}

/// Where the loop's output goes: the send socket and the recording.
struct Io<'a> {
    socket: &'a std::net::UdpSocket,
    dest: std::net::SocketAddr,
    rec: Option<Recorder>,
    stats: IoCounts,
}

impl Io<'_> {
    fn send(&mut self, bytes: &[u8]) {
        if self.socket.send_to(bytes, self.dest).is_err() {
            self.stats.send_errors += 1;
        }
    }

    fn record_error(&mut self, e: &std::io::Error) {
        if self.stats.record_errors == 0 {
            eprintln!("bridge: --record: {e} (counted as record_errors; the run goes on)");
        }
        self.stats.record_errors += 1;
    }

    fn incoming(&mut self, utime: i64, seq: Option<u32>, channel: &str, data: &[u8]) {
        if let Some(Err(e)) = self.rec.as_mut().map(|w| w.incoming(utime, seq, channel, data)) {
            self.record_error(&e);
        }
    }

    fn outgoing(&mut self, seq: u32, channel: &str, data: &[u8]) {
        if let Some(Err(e)) = self.rec.as_mut().map(|w| w.outgoing(seq, channel, data)) {
            self.record_error(&e);
        }
    }

    /// Send one report (fragmented if large) and record it.
    fn report(&mut self, channel: &str, bytes: &[u8], frags: &mut Vec<Vec<u8>>, seq: &mut u32) {
        *seq = seq.wrapping_add(1);
        if datagram::build(*seq, channel, bytes, frags).is_ok() {
            for f in frags.iter() {
                self.send(f);
            }
        }
        self.outgoing(*seq, channel, bytes);
    }
}

/// The parameters in force (and the verdict on the last command).
fn parameter_state(cycle: &Cycle, state: &mut ParameterState) -> Vec<u8> {
    state.utime = utime();
    state.avoidance_enabled = cycle.avoidance().params().enabled;
    state.stand_off = cycle.stand_off();
    state.detection_threshold = cycle.db.threshold;
    state.max_detection_threshold = cycle.max_threshold();
    state.floor = if cycle.guard().params().enabled { cycle.guard().max_floor() } else { 0.0 };
    state.remote_avoidance_off_allowed = cycle.config.allow_remote_avoidance_off;
    state.to_bytes()
}

fn proximity(db: &controller::detection::Database, p: &controller::detection::Proximity) -> Proximity {
    Proximity {
        object: db.objects.get(p.object).map_or_else(|| "sensor".to_owned(), |o| o.name.clone()),
        category: match p.category {
            Category::ArmArm => 0,
            Category::ArmVehicle => 1,
            Category::ArmBoundingBox => 2,
            Category::SelfCollision => 3,
            Category::Sensor => 4,
        },
        zone: match p.zone {
            Zone::ToolTip => 0,
            Zone::Wrist => 1,
            Zone::Elbow => 2,
        },
        segment: match p.segment {
            controller::kinematics::Segment::UpperArm => 0,
            controller::kinematics::Segment::Forearm => 1,
            controller::kinematics::Segment::Tool => 2,
        },
        s: p.s,
        distance: p.distance,
        p: [p.p.x, p.p.y, p.p.z],
        q: [p.q.x, p.q.y, p.q.z],
        stand_off: p.stand_off,
    }
}

fn task7(t: &controller::config_control::TaskTarget) -> [f64; 7] {
    let rpy = controller::so3::to_rpy(&t.rotation);
    [t.position.x, t.position.y, t.position.z, rpy[0], rpy[1], rpy[2], t.phi]
}

/// The decimated reports (they allocate; they run every `report_every` cycles).
fn publish_reports(
    cfg: &ServoConfig,
    cycle: &Cycle,
    stats: &ServoStats,
    h: [&Histogram<u64>; 3],
    io: &mut Io<'_>,
    frags: &mut Vec<Vec<u8>>,
    seq: &mut u32,
) {
    let db = &cycle.db;
    let d = cycle.detection();
    let mut det = DetectionReport {
        utime: utime(),
        cycle: stats.cycles as i64,
        within: d.within.iter().map(|p| proximity(db, p)).collect(),
        detection_threshold: db.threshold,
        ..Default::default()
    };
    for (i, z) in [d.zones.tool_tip, d.zones.wrist, d.zones.elbow].iter().enumerate() {
        det.set_zone(i, z.as_ref().map(|p| proximity(db, p)));
    }
    let st = cycle.avoidance().status();
    let a = &db.arms[cycle.config.arm];
    let achieved =
        controller::config_control::TaskTarget::of(&a.pose, &(a.base.rotation * a.model.arm_angle_reference));
    let av = AvoidanceReport {
        utime: utime(),
        cycle: stats.cycles as i64,
        enabled: cycle.avoidance().params().enabled,
        applying: st.applying,
        reference: cycle.outcome.reference.as_ref().map_or([0.0; 7], task7),
        commanded: cycle.outcome.commanded.as_ref().map_or([0.0; 7], task7),
        achieved: task7(&achieved),
        intrusion: st.zones.map(|z| if z.intrusion.is_finite() { z.intrusion } else { -1.0 }),
        spring: st.zones.map(|z| z.spring),
        damper: st.zones.map(|z| z.damper),
        guard_enabled: cycle.guard().params().enabled,
        guard_acting: cycle.outcome.guard.acted,
        guard_scale: cycle.outcome.guard.scale,
        guard_margin: if cycle.outcome.guard.margin.is_finite() { cycle.outcome.guard.margin } else { -1.0 },
        guard_cycles: stats.guard_cycles as i64,
    };
    let timing = LoopTiming {
        utime: utime(),
        cycles: stats.cycles as i64,
        missed: stats.missed as i64,
        overruns: stats.overruns as i64,
        compute_us: {
            let p = pct(h[0]);
            [p.p50, p.p99, p.p999, p.max]
        },
        response_us: {
            let p = pct(h[1]);
            [p.p50, p.p99, p.p999, p.max]
        },
        period_us: {
            let p = pct(h[2]);
            [p.p50, p.p99, p.p999, p.max]
        },
        stale: stats.stale as i64,
        old_status: stats.old_status as i64,
        foreign_status: stats.foreign_status as i64,
        not_allowed: stats.not_allowed as i64,
        bad_inputs: (stats.bad_status
            + stats.bad_teleop
            + stats.bad_parameters
            + stats.parameters_refused
            + stats.bad_trajectory
            + stats.trajectories_refused) as i64,
        send_errors: stats.send_errors as i64,
    };
    let msgs: [(String, Vec<u8>); 3] = [
        (format!("{}_DETECTION", cfg.report_prefix), det.to_bytes()),
        (format!("{}_AVOIDANCE", cfg.report_prefix), av.to_bytes()),
        (format!("{}_TIMING", cfg.report_prefix), timing.to_bytes()),
    ];
    for (ch, bytes) in &msgs {
        io.report(ch, bytes, frags, seq);
    }
}
