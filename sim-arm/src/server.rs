//! The unit on the wire: a receiver thread reassembles and decodes
//! commands (bad ones are counted and dropped) into a small fixed queue, and
//! the servo thread, paced by [`Pacer`], applies every command that arrived
//! since the last period in order (so a refused jump is never hidden by a
//! later good command arriving in the same period), steps the dynamics and
//! publishes the status. The servo thread never waits on the
//! network, an async scheduler or the receiver (it only `try_lock`s the
//! inbox).

use crate::pacer::Pacer;
use crate::unit::{ArmUnit, UnitParams};
use controller::JointVector;
use controller::model::ArmModel;
use standoff_lcm::codec::LcmType;
use standoff_lcm::datagram::DropCounts;
use standoff_lcm::datagram::SendError;
use standoff_lcm::socket::{LcmSocket, Received, Udp};
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::trust::{Source, SourceLock};
use standoff_lcm::types::{IiwaCommand, IiwaStatus, PandaCommand, PandaStatus, ServoCommand, ServoStatus};
use standoff_runtime::clock::utime;
use standoff_runtime::log::{Throttle, more};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A scripted motion: joint `joint` (0-based) swings ±`amplitude` rad about
/// its start with `period` seconds; commands are ignored (a moving obstacle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    /// The joint (0-based).
    pub joint: usize,
    /// Half the swing (rad).
    pub amplitude: f64,
    /// One swing (s).
    pub period: f64,
}

/// The protocol the unit speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Protocol {
    /// standoff's servo protocol (`servo_status_t` / `servo_command_t`).
    #[default]
    Standoff,
    /// A stand-in for Drake's iiwa driver (`lcmt_iiwa_status` /
    /// `lcmt_iiwa_command`, position mode), with its behaviour where it
    /// matters: a status every 5 ms, the last command held for ever (no
    /// command timeout), commands clamped 1° inside the joint limits, a
    /// command whose `utime` is −1 ignored, and a command within
    /// [`IIWA_START_GUARD`] of the first status aborts the run, as the
    /// driver does.
    DrakeIiwa,
    /// A stand-in for Drake's Franka Panda driver (`lcmt_panda_status` /
    /// `lcmt_panda_command`, `--control_mode=position`), where it matters:
    /// a status each 1 ms tick with `robot_mode` MOVE (REFLEX once a
    /// command was refused, as libfranka stops the arm), the last command
    /// held and low-passed at 30 Hz (the driver's `--low_pass_freq`) before
    /// the servo; a command whose `utime` is more than [`Config::expire`] from
    /// the host's clock is dropped (held), one that is not a position
    /// command (velocities, torques, another mode) ends the run as the
    /// driver's exception does, and a setpoint that jumps further than
    /// `jump_periods` of motion is refused as libfranka's discontinuity
    /// check would (its acceleration and jerk checks are not modelled).
    DrakePanda,
}

impl Protocol {
    /// The wire crate's name for it: its `--protocol` spelling, default
    /// channels and status rate (`standoff_lcm::units`, shared with the bridge).
    pub fn kind(self) -> standoff_lcm::units::UnitKind {
        use standoff_lcm::units::UnitKind;
        match self {
            Protocol::Standoff => UnitKind::Standoff,
            Protocol::DrakeIiwa => UnitKind::DrakeIiwa,
            Protocol::DrakePanda => UnitKind::DrakePanda,
        }
    }

    /// The protocol of a unit kind.
    pub fn of(kind: standoff_lcm::units::UnitKind) -> Self {
        use standoff_lcm::units::UnitKind;
        match kind {
            UnitKind::Standoff => Protocol::Standoff,
            UnitKind::DrakeIiwa => Protocol::DrakeIiwa,
            UnitKind::DrakePanda => Protocol::DrakePanda,
        }
    }
}

/// The iiwa driver aborts on a command this soon (s) after its first status.
pub const IIWA_START_GUARD: f64 = 0.25;

/// How the unit runs.
#[derive(Debug, Clone)]
pub struct Config {
    /// Where to speak (an LCM URL).
    pub url: LcmUrl,
    /// The arm the unit drives.
    pub model: ArmModel,
    /// The joints at the start (rad).
    pub q0: JointVector,
    /// Statuses per second (400 for the RRC unit, 200 for the iiwa driver).
    pub rate_hz: f64,
    /// The servo, watchdog and jump check.
    pub params: UnitParams,
    /// The channel statuses go out on.
    pub status_channel: String,
    /// The channel commands come in on.
    pub command_channel: String,
    /// Stop after this long (else on a signal).
    pub duration: Option<Duration>,
    /// A scripted motion instead of commands (a moving obstacle).
    pub sweep: Option<Sweep>,
    /// SCHED_FIFO and locked memory for the servo thread (opt-in).
    pub realtime: bool,
    /// The protocol spoken.
    pub protocol: Protocol,
    /// A faulty or hostile unit, for tests: drake-iiwa statuses echo, as
    /// the commanded position, the setpoint with this (joint, 0-based;
    /// rad) added, as a driver restarted by someone else or a bug would.
    pub lie_echo: Option<(usize, f64)>,
    /// drake-panda: a command older (or newer) than this by its `utime`
    /// against the host's clock is dropped (s; the driver's `--expire_sec`).
    pub expire: f64,
}

/// What a run counted.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Stats {
    /// Periods served (one status each).
    pub cycles: u64,
    /// Wake-ups after their deadline.
    pub overruns: u64,
    /// Periods skipped after an overrun (never served in a burst).
    pub skipped_periods: u64,
    /// The latest wake-up (µs after its deadline).
    pub max_late_us: f64,
    /// Commands taken.
    pub commands_accepted: u64,
    /// Commands refused (jumps, limits, bad values, not accepting).
    pub commands_refused: u64,
    /// Times the watchdog held the arm.
    pub watchdog_trips: u64,
    /// Command messages that did not decode (wrong fingerprint, truncated, …).
    pub bad_messages: u64,
    /// Datagrams dropped by the transport, all reasons.
    pub bad_datagrams: u64,
    /// Messages on channels we do not serve.
    pub other_channels: u64,
    /// Commands dropped unapplied because more than [`QUEUE`] arrived within
    /// one period (the oldest go first).
    pub commands_overflowed: u64,
    /// Commands from a second source while the locked bridge was alive
    /// (never applied).
    pub foreign_commands: u64,
    /// Commands not newer than the last one taken (duplicates, reordered):
    /// dropped unapplied.
    pub stale_commands: u64,
    /// iiwa commands with `utime` −1 (the driver's "no command"), and
    /// Panda commands past their expiry: ignored.
    pub ignored_commands: u64,
    /// Status datagrams the socket refused to send.
    pub send_errors: u64,
    /// `--world`: proximity readings published, and those dropped
    /// (`--sensor-dropout`, a silent fault).
    pub proximity_published: u64,
    /// See `proximity_published`.
    pub proximity_dropped: u64,
}

/// The locked bridge must be silent this long (s) before another source's
/// commands are taken.
pub const LOCK_SILENCE: f64 = 0.25;

/// Commands held between two periods. A bridge answers each status with one
/// command; after the host stalls this process, the bridge's answers to the
/// statuses sent before the stall arrive together, and each is checked and
/// applied in order. 64 covers a 160 ms stall at 400 Hz; beyond that the
/// oldest are dropped (counted), and the next kept one may be refused as a
/// jump.
pub const QUEUE: usize = 64;

/// Commands received since the servo thread last looked, in arrival order.
/// The buffers are allocated once; decoding swaps into them.
#[derive(Debug)]
struct Queue {
    slots: Vec<ServoCommand>,
    len: usize,
}

impl Queue {
    fn new() -> Self {
        Queue { slots: (0..QUEUE).map(|_| ServoCommand::default()).collect(), len: 0 }
    }

    /// Swap `cmd` in (the caller gets a spare buffer back); when full, the
    /// oldest is dropped and `true` returned.
    fn push_swap(&mut self, cmd: &mut ServoCommand) -> bool {
        let overflow = self.len == QUEUE;
        if overflow {
            self.slots.rotate_left(1);
            self.len -= 1;
        }
        std::mem::swap(&mut self.slots[self.len], cmd);
        self.len += 1;
        overflow
    }
}

#[derive(Debug)]
struct Inbox {
    queue: Queue,
    bad_messages: u64,
    other_channels: u64,
    overflowed: u64,
    foreign_commands: u64,
    /// The lock moved to a new bridge since the servo thread last looked.
    new_peer: bool,
    drops: DropCounts,
    ignored: u64,
    /// An iiwa command came within the driver's start guard.
    guard_violation: bool,
    /// A Panda command the driver would throw on (not position mode).
    not_position: bool,
}

impl Inbox {
    fn new() -> Self {
        Inbox {
            queue: Queue::new(),
            bad_messages: 0,
            other_channels: 0,
            overflowed: 0,
            foreign_commands: 0,
            new_peer: false,
            drops: DropCounts::default(),
            ignored: 0,
            guard_violation: false,
            not_position: false,
        }
    }
}

/// Serve until `stop` is set or the duration elapses.
pub fn run(cfg: Config, stop: Arc<AtomicBool>) -> anyhow::Result<Stats> {
    run_with(cfg, None, stop)
}

/// [`run`], also publishing the proximity readings of `sensors` (the
/// world's feed and its channel: `--world`) after each period's step.
pub fn run_with(
    cfg: Config,
    mut sensors: Option<(crate::world::Feed, String)>,
    stop: Arc<AtomicBool>,
) -> anyhow::Result<Stats> {
    anyhow::ensure!(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0, "rate must be > 0 Hz");
    // Statuses go out from a port of our own, which the bridge locks onto;
    // the receiver thread has the same sockets.
    let udp = Udp::open(&cfg.url)?;
    let rx_socket = LcmSocket::new(udp.try_clone()?);
    let mut socket = LcmSocket::new(udp);
    let inbox = Arc::new(Mutex::new(Inbox::new()));
    let rx = spawn_receiver(&cfg, rx_socket, Arc::clone(&inbox), Arc::clone(&stop))?;
    if cfg.realtime {
        standoff_runtime::rt::apply(85, "sim-arm");
    }
    let dt = 1.0 / cfg.rate_hz;
    let mut unit = ArmUnit::new(cfg.model.clone(), cfg.q0, cfg.params);
    let mut pending = Queue::new();
    let mut pacer = Pacer::new(Duration::from_secs_f64(dt));
    let mut out = StatusOut::default();
    let mut stats = Stats::default();
    let mut said = Said::default();
    let end = cfg.duration.map(|d| std::time::Instant::now() + d);
    while !stop.load(Ordering::Relaxed) && end.is_none_or(|e| std::time::Instant::now() < e) {
        // Simulated time is periods served: a stall of this thread pauses
        // arm and unit together (docs/servo-protocol.md says why).
        let (_, late) = pacer.wait();
        stats.max_late_us = stats.max_late_us.max(late as f64 / 1e3);
        match take_commands(&inbox, &mut pending, &mut unit) {
            Ok(()) => {}
            Err(Abort::StartGuard) => {
                stop.store(true, Ordering::Relaxed);
                let _ = rx.join();
                anyhow::bail!(
                    "a command arrived within {IIWA_START_GUARD} s of the first status: the iiwa driver aborts"
                );
            }
            Err(Abort::NotPosition) => {
                stop.store(true, Ordering::Relaxed);
                let _ = rx.join();
                anyhow::bail!(
                    "a command that is not a position command (control_mode_expected, velocities or torques): the Panda driver throws and leaves its control loop"
                );
            }
        }
        let t = stats.cycles as f64 * dt;
        match cfg.sweep {
            Some(s) => sweep(&cfg, &mut unit, s, t, out.seq, dt),
            None => apply(&mut unit, &pending, &mut said, t, dt),
        }
        pending.len = 0;
        let trips = unit.counts.watchdog_trips;
        unit.step(dt);
        if unit.counts.watchdog_trips > trips {
            tracing::warn!(
                "watchdog: no command for {} periods, holding the measured position",
                cfg.params.watchdog_periods
            );
        }
        if pacer.skipped > said.skipped {
            said.late(stats.cycles as f64 * dt, pacer.skipped - said.skipped);
            said.skipped = pacer.skipped;
        }
        if out.publish(&cfg, &unit, &mut socket).is_err() {
            stats.send_errors += 1;
        }
        if let Some((feed, channel)) = sensors.as_mut() {
            feed.tick(t + dt, &unit.q, |bytes| {
                if socket.publish(channel, bytes).is_err() {
                    stats.send_errors += 1;
                }
            });
        }
        stats.cycles += 1;
    }
    stop.store(true, Ordering::Relaxed);
    let _ = rx.join();
    let ib = match inbox.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    };
    tally(&mut stats, &pacer, &unit, &ib, &socket);
    if let Some((feed, _)) = &sensors {
        stats.proximity_published = feed.published;
        stats.proximity_dropped = feed.dropped;
    }
    Ok(stats)
}

/// The period's commands, in arrival order (each checked by the unit).
fn apply(unit: &mut ArmUnit, pending: &Queue, said: &mut Said, t: f64, dt: f64) {
    for c in &pending.slots[..pending.len] {
        if let Err(r) = unit.command(c, dt) {
            said.refused(t, c.sequence, &r);
        }
    }
}

/// The run's counts from the pacer, the unit, the receiver and the socket.
fn tally(stats: &mut Stats, pacer: &Pacer, unit: &ArmUnit, ib: &Inbox, socket: &LcmSocket) {
    stats.overruns = pacer.overruns;
    stats.skipped_periods = pacer.skipped;
    stats.commands_accepted = unit.counts.accepted;
    stats.commands_refused = unit.counts.refused;
    stats.watchdog_trips = unit.counts.watchdog_trips;
    stats.bad_messages = ib.bad_messages;
    stats.bad_datagrams = ib.drops.dropped();
    stats.other_channels = ib.other_channels;
    stats.commands_overflowed = ib.overflowed;
    stats.foreign_commands = ib.foreign_commands;
    stats.stale_commands = unit.counts.stale;
    stats.ignored_commands = ib.ignored;
    stats.send_errors += socket.send_errors;
}

/// What the servo thread says in the log, each kind at most once a second
/// (`standoff_runtime::log`); times are simulated (periods served).
#[derive(Debug)]
struct Said {
    refused: Throttle,
    stale: Throttle,
    late: Throttle,
    /// The pacer's skipped periods at the last look.
    skipped: u64,
}

impl Default for Said {
    fn default() -> Self {
        Said {
            refused: Throttle::per_second(),
            stale: Throttle::per_second(),
            late: Throttle::per_second(),
            skipped: 0,
        }
    }
}

impl Said {
    fn refused(&mut self, t: f64, sequence: i64, why: &crate::unit::Refusal) {
        // A stale command (a duplicate, or one overtaken) is dropped as a
        // matter of course; its lines must not hide a refusal's.
        if let crate::unit::Refusal::Stale { .. } = why {
            tracing::debug!(t, sequence, %why, "command dropped");
            if let Some(n) = self.stale.hit(t) {
                tracing::info!("command {sequence} dropped: {why}{}", more(n, 1.0));
            }
            return;
        }
        tracing::debug!(t, sequence, %why, "command refused");
        if let Some(n) = self.refused.hit(t) {
            tracing::warn!("command {sequence} refused: {why}{}", more(n, 1.0));
        }
    }

    fn late(&mut self, t: f64, periods: u64) {
        if let Some(n) = self.late.hit(t) {
            tracing::warn!("this process was held up: {periods} periods skipped{}", more(n, 1.0));
        }
    }
}

/// Why the driver a unit stands in for would end the run.
#[derive(Debug)]
enum Abort {
    /// The iiwa driver's start guard was violated.
    StartGuard,
    /// The Panda driver was sent other than a position command.
    NotPosition,
}

/// The commands received since the last period (a buffer swap; never
/// waiting on the receiver: if it holds the inbox right now, the commands
/// are picked up next period).
fn take_commands(inbox: &Mutex<Inbox>, pending: &mut Queue, unit: &mut ArmUnit) -> Result<(), Abort> {
    match inbox.try_lock() {
        Ok(mut ib) => {
            if ib.guard_violation {
                return Err(Abort::StartGuard);
            }
            if ib.not_position {
                return Err(Abort::NotPosition);
            }
            std::mem::swap(&mut ib.queue, pending);
            if std::mem::take(&mut ib.new_peer) {
                unit.new_peer();
            }
        }
        Err(std::sync::TryLockError::Poisoned(p)) => std::mem::swap(&mut p.into_inner().queue, pending),
        Err(std::sync::TryLockError::WouldBlock) => {}
    }
    Ok(())
}

/// The scripted motion's setpoint at time `t` (commands are ignored).
fn sweep(cfg: &Config, unit: &mut ArmUnit, s: Sweep, t: f64, seq: i64, dt: f64) {
    let mut sp = cfg.q0;
    sp[s.joint] += s.amplitude * (std::f64::consts::TAU * t / s.period).sin();
    let c = ServoCommand {
        sequence: seq,
        mode: ServoCommand::MODE_POSITION,
        position: sp.iter().copied().collect(),
        ..Default::default()
    };
    let _ = unit.command(&c, dt);
}

/// The status message, its buffers reused, and its sequence number.
#[derive(Default)]
struct StatusOut {
    status: ServoStatus,
    iiwa: IiwaStatus,
    panda: PandaStatus,
    bytes: Vec<u8>,
    seq: i64,
    /// The wall clock at the first status (µs): the unit clock's origin.
    origin_us: Option<i64>,
}

impl StatusOut {
    /// The unit's clock for the status about to go out (µs): its origin
    /// plus the periods served before it.
    fn unit_utime(&mut self, cfg: &Config) -> i64 {
        let origin = *self.origin_us.get_or_insert_with(utime);
        let period_us = 1e6 / cfg.rate_hz;
        // Periods times µs a period, far inside i64: no truncation.
        #[allow(clippy::cast_possible_truncation)]
        let served = (self.seq as f64 * period_us).round() as i64;
        origin.saturating_add(served)
    }

    /// Publish the unit's status in the configured protocol.
    fn publish(&mut self, cfg: &Config, unit: &ArmUnit, socket: &mut LcmSocket) -> Result<(), SendError> {
        self.bytes.clear();
        match cfg.protocol {
            Protocol::Standoff => {
                // The unit's clock is the simulated one (periods served, from
                // the wall clock at the start): a stall of this process
                // pauses it with the arm, so a status a stall delayed is one
                // period on, as from a unit that never stalls.
                unit.status(self.unit_utime(cfg), self.seq, &mut self.status);
                self.status.encode(&mut self.bytes);
            }
            Protocol::DrakeIiwa => {
                iiwa_status_into(unit, utime(), cfg.lie_echo, &mut self.iiwa);
                self.iiwa.encode(&mut self.bytes);
            }
            Protocol::DrakePanda => {
                // libfranka's robot time counts its ticks; `utime` is the
                // host's clock at publication (it jitters with the host).
                // µs a tick: the rate is checked to (0, 10 kHz], so this fits.
                #[allow(clippy::cast_possible_truncation)]
                let tick_us = (1e6 / cfg.rate_hz).round() as i64;
                let robot_us = self.seq.saturating_mul(tick_us);
                panda_status_into(unit, utime(), robot_us, &mut self.panda);
                self.panda.encode(&mut self.bytes);
            }
        }
        self.seq += 1;
        socket.publish(&cfg.status_channel, &self.bytes).map(|_| ())
    }
}

/// The receiver thread: commands from one bridge, decoded into the inbox.
fn spawn_receiver(
    cfg: &Config,
    mut socket: LcmSocket,
    inbox: Arc<Mutex<Inbox>>,
    stop: Arc<AtomicBool>,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    let m = JointVector::repeat(std::f64::consts::PI / 180.0);
    let mut rx = Receiver {
        protocol: cfg.protocol,
        channel: cfg.command_channel.clone(),
        q_min: cfg.model.q_min + m,
        q_max: cfg.model.q_max - m,
        cmd: ServoCommand::default(),
        iiwa: IiwaCommand::default(),
        panda: PandaCommand::default(),
        // µs, of at most 10 s (main checks): no truncation.
        #[allow(clippy::cast_possible_truncation)]
        expire_us: (cfg.expire.clamp(0.0, 10.0) * 1e6) as i64,
        iiwa_count: 0,
        // One bridge: the first whose command decodes; another only once
        // it has been silent (a restarted bridge sends from a new port).
        lock: SourceLock::new(LOCK_SILENCE),
        said_foreign: Throttle::per_second(),
        said_bad: Throttle::per_second(),
    };
    std::thread::Builder::new().name("sim-arm-rx".into()).spawn(move || {
        let epoch = std::time::Instant::now();
        while !stop.load(Ordering::Relaxed) {
            let msg = socket.recv(Duration::from_millis(50));
            let t = epoch.elapsed().as_secs_f64();
            let mut ib = match inbox.lock() {
                Ok(g) => g,
                Err(p) => p.into_inner(),
            };
            if let Some(m) = msg {
                rx.take(&m, t, &mut ib);
            }
            ib.drops = socket.counts();
        }
    })
}

/// The receiver's decode buffers and its lock on one bridge.
struct Receiver {
    protocol: Protocol,
    channel: String,
    /// The limits less 1°, where the iiwa driver clamps its commands.
    q_min: JointVector,
    q_max: JointVector,
    cmd: ServoCommand,
    iiwa: IiwaCommand,
    panda: PandaCommand,
    /// A Panda command this far from the host's clock is dropped (µs).
    expire_us: i64,
    /// iiwa or Panda commands taken (their numbering).
    iiwa_count: i64,
    lock: SourceLock,
    said_foreign: Throttle,
    said_bad: Throttle,
}

impl Receiver {
    /// One message received at `t` (s since the receiver started).
    fn take(&mut self, m: &Received<'_>, t: f64, ib: &mut Inbox) {
        let from = m.from;
        if m.channel != self.channel {
            ib.other_channels += 1;
            return;
        }
        if self.lock.check(from, t) == Source::Foreign {
            self.lock.foreign_seen(t);
            ib.foreign_commands += 1;
            if let Some(n) = self.said_foreign.hit(t) {
                tracing::warn!(
                    "command from a second bridge {from} ignored: one bridge at a time{}",
                    more(n, 1.0)
                );
            }
            return;
        }
        let decoded = match self.protocol {
            Protocol::Standoff => self.cmd.decode_into(m.data).map(|()| true),
            Protocol::DrakeIiwa => self.iiwa.decode_into(m.data).map(|()| self.iiwa_as_command(t, ib)),
            Protocol::DrakePanda => self.panda.decode_into(m.data).map(|()| self.panda_as_command(ib)),
        };
        match decoded {
            Ok(false) => {}
            // Swap buffers with the inbox: no allocation per command.
            Ok(true) => {
                if self.lock.peer().is_some_and(|p| p != from) {
                    // A new bridge: its numbering starts over.
                    ib.new_peer = true;
                    tracing::info!("commands now taken from {from} (the bridge before it fell silent)");
                } else if self.lock.peer().is_none() {
                    tracing::info!("commanded by {from}");
                }
                self.lock.accept(from, t);
                if ib.queue.push_swap(&mut self.cmd) {
                    ib.overflowed += 1;
                }
            }
            Err(e) => {
                ib.bad_messages += 1;
                tracing::debug!(t, %from, "undecodable command: {e}");
                if let Some(n) = self.said_bad.hit(t) {
                    tracing::warn!("command from {from} did not decode: {e}{}", more(n, 1.0));
                }
            }
        }
    }

    /// The driver's command as a position command: numbered as received,
    /// clamped inside the limits as it does; `false` if it is to be ignored.
    fn iiwa_as_command(&mut self, t: f64, ib: &mut Inbox) -> bool {
        if self.iiwa.utime == -1 {
            ib.ignored += 1;
            return false;
        }
        if t < IIWA_START_GUARD {
            ib.guard_violation = true;
        }
        self.iiwa_count += 1;
        let (lo, hi) = (self.q_min, self.q_max);
        let c = &mut self.cmd;
        c.sequence = self.iiwa_count;
        c.utime = self.iiwa.utime;
        c.mode = ServoCommand::MODE_POSITION;
        c.position.clear();
        c.position.extend(
            self.iiwa
                .joint_position
                .iter()
                .enumerate()
                .map(|(i, x)| if i < controller::N_JOINTS { x.clamp(lo[i], hi[i]) } else { *x }),
        );
        true
    }
}

impl Receiver {
    /// The Panda driver's command as a position command, numbered as
    /// received; `false` if it is dropped (expired). One the driver would
    /// throw on (not position mode) ends the run.
    fn panda_as_command(&mut self, ib: &mut Inbox) -> bool {
        let p = &self.panda;
        if p.control_mode_expected != PandaStatus::CONTROL_MODE_POSITION
            || !p.joint_velocity.is_empty()
            || !p.joint_torque.is_empty()
        {
            ib.not_position = true;
            return false;
        }
        if utime().saturating_sub(p.utime).abs() > self.expire_us {
            ib.ignored += 1;
            return false;
        }
        self.iiwa_count += 1;
        let c = &mut self.cmd;
        c.sequence = self.iiwa_count;
        c.utime = p.utime;
        c.mode = ServoCommand::MODE_POSITION;
        c.position.clear();
        c.position.extend(p.joint_position.iter());
        true
    }
}

/// The Panda driver's status of the unit: measured and desired positions,
/// (q_d: the command through the driver's 30 Hz low-pass) positions,
/// velocities; MOVE while it takes commands, REFLEX once it refused one.
fn panda_status_into(unit: &ArmUnit, utime: i64, robot_utime: i64, out: &mut PandaStatus) {
    let fill = |v: &mut Vec<f64>, x: &JointVector| {
        v.clear();
        v.extend(x.iter());
    };
    out.utime = utime;
    out.robot_utime = robot_utime;
    fill(&mut out.joint_position, &unit.q);
    fill(&mut out.joint_position_desired, unit.desired());
    fill(&mut out.joint_velocity, &unit.qd);
    let zero = JointVector::zeros();
    for v in [
        &mut out.joint_velocity_desired,
        &mut out.joint_acceleration_desired,
        &mut out.joint_torque,
        &mut out.joint_torque_desired,
        &mut out.joint_torque_external,
    ] {
        fill(v, &zero);
    }
    out.control_command_success_rate = 1.0;
    out.control_mode = PandaStatus::CONTROL_MODE_POSITION;
    out.robot_mode = if unit.state == crate::unit::UnitState::Fault {
        PandaStatus::MODE_REFLEX
    } else {
        PandaStatus::MODE_MOVE
    };
}

/// The iiwa driver's status of the unit: measured and commanded positions,
/// velocities; the interpolator's position is the commanded one, torques 0.
/// `lie`: a joint's echo off by so much (a test's faulty unit).
fn iiwa_status_into(unit: &ArmUnit, utime: i64, lie: Option<(usize, f64)>, out: &mut IiwaStatus) {
    let fill = |v: &mut Vec<f64>, x: &JointVector| {
        v.clear();
        v.extend(x.iter());
    };
    out.utime = utime;
    fill(&mut out.joint_position_measured, &unit.q);
    fill(&mut out.joint_velocity_estimated, &unit.qd);
    fill(&mut out.joint_position_commanded, unit.setpoint());
    fill(&mut out.joint_position_ipo, unit.setpoint());
    if let Some((j, off)) = lie
        && let Some(x) = out.joint_position_commanded.get_mut(j)
    {
        *x += off;
    }
    let zero = JointVector::zeros();
    fill(&mut out.joint_torque_measured, &zero);
    fill(&mut out.joint_torque_commanded, &zero);
    fill(&mut out.joint_torque_external, &zero);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(seq: i64) -> ServoCommand {
        ServoCommand { sequence: seq, ..Default::default() }
    }

    #[test]
    fn the_queue_keeps_arrival_order_and_drops_the_oldest_when_full() {
        let mut q = Queue::new();
        let mut overflowed = 0;
        for seq in 1..=(QUEUE as i64 + 3) {
            let mut c = cmd(seq);
            if q.push_swap(&mut c) {
                overflowed += 1;
            }
        }
        assert_eq!(overflowed, 3);
        assert_eq!(q.len, QUEUE);
        let seqs: Vec<i64> = q.slots.iter().map(|c| c.sequence).collect();
        assert_eq!(seqs, (4..=(QUEUE as i64 + 3)).collect::<Vec<_>>());
    }
}
