//! The loop itself, on any [`Link`] and any [`Clock`]: receive and
//! dispatch every datagram that came in, answer the newest status, report
//! every `report_every` cycles.

use super::events::Events;
use super::inputs::{Applied, Inputs};
use super::record::{Out, Recorder, Timeline};
use super::reports::{parameter_state, pct, reports};
use super::{
    CONTESTED_HOLD, Clearances, LOCK_SILENCE, MAX_MISSED_RUN, OLD_RUN_RESTART, ObjectClearance, PREWARM_LEAD,
    ServoConfig, ServoStats,
};
use crate::cycle::{Cycle, ParameterRefused, TrajectoryRefused};
use controller::detection::Category;
use hdrhistogram::Histogram;
use standoff_lcm::socket::{LcmSocket, Link};
use standoff_lcm::trust::{Source, SourceLock};
use standoff_lcm::types::ParameterState;
use standoff_runtime::clock::Clock;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How long the loop waits for a datagram before it looks at `stop` again.
const IDLE_WAIT: Duration = Duration::from_millis(50);

/// With no status this long after the start, the loop says where it is
/// listening and what to start (once).
pub const SILENCE_WARNING: Duration = Duration::from_secs(2);

/// Run on `socket`, reading time from `clock`, until `stop` is set or
/// `cfg.duration` of the clock's time has passed.
pub fn serve<L: Link, C: Clock>(
    cfg: &ServoConfig,
    cycle: &mut Cycle,
    stop: &AtomicBool,
    socket: &mut LcmSocket<L>,
    clock: &C,
) -> anyhow::Result<(ServoStats, Clearances)> {
    let mut lp = Loop::new(cfg, cycle, socket, clock)?;
    // The cycle keeps its commands where the unit would not change them.
    cycle.config.limit_margin = lp.inputs.unit.limit_margin();
    cycle.config.step_from_every_held = lp.inputs.unit.step_from_every_held();
    while !stop.load(Ordering::Relaxed) && cfg.duration.is_none_or(|e| lp.clock.now() < e) {
        if lp.receive(cycle) {
            continue;
        }
        // Nothing waiting: every datagram that came in is handled, so
        // answer the newest status (one command after a stall, never a
        // burst), or wait for the next datagram.
        match lp.pending.take() {
            Some((at, t)) => lp.answer(cycle, at, t),
            None => {
                lp.warn_if_silent();
                lp.idle(cycle);
            }
        }
    }
    Ok(lp.finish(cycle))
}

/// How long the commanded joints may stand still while the operator asks
/// for motion, the fence acting, before it is a stall (s).
pub const STALL_TIME: f64 = 0.5;

/// Commanded motion below this (rad, every joint) is standing still.
pub const STALL_MOTION: f64 = 1e-4;

/// A possible stall being watched.
#[derive(Debug, Clone, Copy)]
struct Stall {
    /// The command where the arm stands still.
    q: controller::JointVector,
    /// Since when (cycle time, s).
    since: f64,
    /// The guard cut a step, or the last check held the arm, meanwhile.
    fenced: bool,
    /// Already counted.
    counted: bool,
}

fn new_hist() -> anyhow::Result<Histogram<u64>> {
    Ok(Histogram::new_with_bounds(1, 60_000_000_000, 3)?)
}

fn ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// Timing histograms (ns): compute (status received → command encoded),
/// response (→ command sent), status period.
struct Hists {
    compute: Histogram<u64>,
    response: Histogram<u64>,
    period: Histogram<u64>,
}

/// The loop's state between datagrams.
struct Loop<'a, L: Link, C: Clock> {
    cfg: &'a ServoConfig,
    socket: &'a mut LcmSocket<L>,
    clock: &'a C,
    timeline: Timeline,
    out: Out,
    inputs: Inputs,
    param_state: ParameterState,
    param_channel: String,
    report_channels: [String; 3],
    payload: Vec<u8>,
    hist: Hists,
    stats: ServoStats,
    /// The socket's send errors before the run (it may be reused).
    send_errors_before: u64,
    /// Messages that could not be framed (a bad channel name, too large).
    unframed: u64,
    /// The stamp of the first datagram: the cycle's time 0.
    first_us: Option<i64>,
    last_status_at: Option<Duration>,
    last_period_ns: u64,
    /// The sequence of the last status answered, or waiting to be.
    newest_seq: Option<i64>,
    newest_utime: i64,
    old_run: u32,
    last_answered: Option<i64>,
    min_clear: f64,
    guard_margin: f64,
    /// Per object: (least clearance, largest intrusion).
    per_object: Vec<(f64, f64)>,
    lock: SourceLock,
    /// The newest valid status not yet answered: (arrival, cycle time).
    pending: Option<(Duration, f64)>,
    /// The silence warning has been given.
    warned: bool,
    /// What the log says, each kind throttled.
    events: Events,
    /// The socket's send errors at the last look (a rise is logged).
    send_errors_seen: u64,
    /// The adapter's `echo_untrusted` count last logged.
    echo_untrusted_seen: u64,
    /// The operator's motion since the commanded joints last moved.
    stall: Option<Stall>,
    /// The unit's state in the last status answered.
    unit_state: Option<crate::protocol::UnitState>,
    /// The pre-warm pass of this period has run.
    warmed: bool,
}

impl<'a, L: Link, C: Clock> Loop<'a, L, C> {
    fn new(
        cfg: &'a ServoConfig,
        cycle: &Cycle,
        socket: &'a mut LcmSocket<L>,
        clock: &'a C,
    ) -> anyhow::Result<Self> {
        let rec = match &cfg.record {
            Some(p) => Some(Recorder::create(p)?),
            None => None,
        };
        let unit = crate::protocol::by_name(&cfg.unit, &cycle.db.arms[cycle.config.arm].model)?;
        let prefix = &cfg.report_prefix;
        Ok(Loop {
            cfg,
            send_errors_before: socket.send_errors,
            send_errors_seen: socket.send_errors,
            echo_untrusted_seen: 0,
            stall: None,
            unframed: 0,
            socket,
            clock,
            timeline: Timeline::of(clock),
            out: Out { rec, record_errors: 0 },
            inputs: Inputs::new(unit),
            param_state: ParameterState { command_sequence: -1, accepted: true, ..Default::default() },
            param_channel: format!("{prefix}_PARAMETERS"),
            report_channels: [
                format!("{prefix}_DETECTION"),
                format!("{prefix}_AVOIDANCE"),
                format!("{prefix}_TIMING"),
            ],
            payload: Vec::with_capacity(2048),
            hist: Hists { compute: new_hist()?, response: new_hist()?, period: new_hist()? },
            stats: ServoStats::default(),
            first_us: None,
            last_status_at: None,
            last_period_ns: u64::MAX,
            newest_seq: None,
            newest_utime: i64::MIN,
            old_run: 0,
            last_answered: None,
            min_clear: f64::INFINITY,
            guard_margin: f64::INFINITY,
            per_object: vec![(f64::INFINITY, f64::NEG_INFINITY); cycle.db.objects.len()],
            lock: SourceLock::new(LOCK_SILENCE),
            pending: None,
            warned: false,
            events: Events::new(),
            unit_state: None,
            warmed: false,
        })
    }

    /// Idle, and no status yet [`SILENCE_WARNING`] after the start: say on
    /// which URL and channel the loop listens and what would answer there.
    /// Once, and only while idle (never on the cycle's path).
    fn warn_if_silent(&mut self) {
        if self.warned || self.last_status_at.is_some() || self.clock.now() < SILENCE_WARNING {
            return;
        }
        self.warned = true;
        let url = &self.cfg.url;
        use crate::protocol::UnitKind;
        let start = match UnitKind::parse(&self.cfg.unit) {
            Ok(UnitKind::DrakeIiwa) => {
                format!("the iiwa driver, or `sim-arm --protocol drake-iiwa --lcm-url '{url}'`")
            }
            Ok(UnitKind::DrakePanda) => {
                format!(
                    "the Panda driver (franka_driver_v4 or _v5 --control_mode=position), or `sim-arm --protocol drake-panda --lcm-url '{url}'`"
                )
            }
            Ok(UnitKind::Standoff) | Err(_) => format!("the arm unit, e.g. `sim-arm --lcm-url '{url}'`"),
        };
        tracing::warn!(
            "no status on {} at {url} after {} s: start {start} (or check --lcm-url and --status-channel)",
            self.cfg.status_channel,
            SILENCE_WARNING.as_secs()
        );
    }

    /// Nothing waiting: wait for the next datagram, but first, when the
    /// next status is due within [`PREWARM_LEAD`], run the throwaway pass
    /// once (the last status decoded again, then [`Cycle::prewarm`]),
    /// waking for it if need be.
    /// With `busy_poll`, while statuses come in, do not sleep at all: one
    /// busy-poll step ([`LcmSocket::spin`]) and back to the socket.
    fn idle(&mut self, cycle: &mut Cycle) {
        let period = Duration::from_nanos(self.last_period_ns);
        let Some(last) = self.last_status_at.filter(|_| period < IDLE_WAIT) else {
            self.socket.wait(IDLE_WAIT);
            return;
        };
        let due = last + period;
        let now = self.clock.now();
        let flowing = now < last + IDLE_WAIT;
        if self.cfg.prewarm && !self.warmed && now + PREWARM_LEAD >= due {
            self.inputs.warm(cycle);
            cycle.prewarm();
            self.warmed = true;
            self.stats.prewarms += 1;
            return;
        }
        if self.cfg.busy_poll && flowing {
            self.socket.spin();
            self.stats.spins += 1;
        } else if self.cfg.prewarm && !self.warmed {
            self.socket.wait(due - PREWARM_LEAD - now);
        } else {
            self.socket.wait(IDLE_WAIT);
        }
    }

    fn stamp_now(&self) -> i64 {
        self.timeline.stamp(self.clock.now())
    }

    /// Now on the cycle's clock (s since the first datagram), the time
    /// base of the cycle and of the log's throttles.
    fn cycle_time(&self) -> f64 {
        let ts = self.stamp_now();
        (ts - self.first_us.unwrap_or(ts)) as f64 * 1e-6
    }

    /// Take in one message if one is waiting: record it, check who sent
    /// it, hand it to the cycle. Whether there was one.
    fn receive(&mut self, cycle: &mut Cycle) -> bool {
        let Some(m) = self.socket.try_recv() else { return false };
        let (at, from) = (self.clock.now(), m.from);
        let ts = self.timeline.stamp(at);
        self.out.incoming(ts, m.seq, m.channel, m.data);
        let t = (ts - *self.first_us.get_or_insert(ts)) as f64 * 1e-6;
        let cfg = self.cfg;
        // Who sent it: one unit on the status channel, operator inputs
        // from the allow-list only.
        if m.channel == cfg.status_channel && self.lock.check(from, t) == Source::Foreign {
            self.lock.foreign_seen(t);
            self.events.foreign(t, from);
            return true;
        }
        let operator = m.channel == cfg.teleop_channel
            || m.channel == cfg.parameter_channel
            || m.channel == cfg.trajectory_channel
            || m.channel == cfg.proximity_channel;
        if operator && !cfg.allow.allows(from.ip()) {
            self.stats.not_allowed += 1;
            self.events.not_allowed(t, from, m.channel);
            return true;
        }
        let applied = self.inputs.apply(cfg, cycle, m.channel, m.data, t);
        self.dispatch(cycle, applied, from, at, t);
        true
    }

    /// Count what one input did; a status becomes the one to answer.
    fn dispatch(&mut self, cycle: &Cycle, applied: Applied, from: SocketAddr, at: Duration, t: f64) {
        let stats = &mut self.stats;
        match applied {
            Applied::Status { valid: true, .. } => self.take_status(from, at, t),
            Applied::Status { valid: false, why } => {
                stats.bad_status += 1;
                self.events.bad_status(t, from, why.as_ref().map(|w| w as &dyn std::fmt::Display));
            }
            Applied::OtherArm { valid: false } => {
                stats.bad_status += 1;
                self.events.bad_status(t, from, None);
            }
            Applied::OtherArm { valid: true } => {}
            Applied::Teleop { valid } => {
                stats.teleop_messages += 1;
                stats.bad_teleop += u64::from(!valid);
                if !valid {
                    self.events.bad_teleop(t, from);
                }
            }
            Applied::Parameters(None) => {
                stats.bad_parameters += 1;
                self.events.parameters::<ParameterRefused>(t, from, None);
            }
            Applied::Parameters(Some(verdict)) => {
                self.events.parameters(t, from, Some(&verdict));
                match &verdict {
                    Ok(()) => stats.parameters_applied += 1,
                    Err(_) => stats.parameters_refused += 1,
                }
                // Rare (an operator's key press): the answer may allocate.
                self.param_state.command_sequence = self.inputs.parameters.sequence;
                self.param_state.accepted = verdict.is_ok();
                self.param_state.reason = verdict.err().map(|e| e.to_string()).unwrap_or_default();
                self.publish_parameters(cycle);
            }
            Applied::Trajectory(verdict) => match verdict {
                None => {
                    stats.bad_trajectory += 1;
                    self.events.trajectory::<TrajectoryRefused>(t, from, None);
                }
                Some(v) => {
                    self.events.trajectory(t, from, Some(&v));
                    match v {
                        Ok(()) => stats.trajectories_accepted += 1,
                        Err(_) => stats.trajectories_refused += 1,
                    }
                }
            },
            Applied::Range { decoded, verdict } => {
                stats.range_messages += 1;
                stats.bad_range_messages += u64::from(!decoded);
                if let Some(Err(e)) = verdict {
                    self.events.bad_range(t, from, &e);
                }
            }
            Applied::Other => stats.other_messages += 1,
        }
    }

    /// A valid status of the unit: the one to answer next, unless it is
    /// not newer than what was answered or waits (a duplicate, a reordered
    /// datagram: its sequence and its time are both old). A unit whose
    /// count starts over (a restart behind a relay keeping the port) has
    /// an older sequence but a newer time, and is taken at once; without a
    /// clock, after a few.
    fn take_status(&mut self, from: SocketAddr, at: Duration, t: f64) {
        let relocks = self.lock.relocks;
        self.lock.accept(from, t);
        if self.lock.relocks > relocks {
            self.events.relocked(t, from);
        }
        let s = self.inputs.status.sequence;
        let u = self.inputs.status.utime.unwrap_or(i64::MIN);
        let restarted = u > self.newest_utime && self.newest_utime > 0;
        if self.newest_seq.is_some_and(|n| s <= n) && !restarted && self.old_run < OLD_RUN_RESTART {
            self.old_run += 1;
            self.stats.old_status += 1;
            self.events.old_status(t, s);
            self.inputs.restore_previous_status();
            return;
        }
        self.old_run = 0;
        self.newest_seq = Some(s);
        self.newest_utime = self.newest_utime.max(u);
        if self.pending.is_some() {
            self.stats.stale += 1;
            self.events.stale(t);
        }
        self.pending = Some((at, t));
    }

    /// Answer the status that came in at `at` (cycle time `t`): the
    /// command, its timing, then the cycle's record and the reports.
    fn answer(&mut self, cycle: &mut Cycle, at: Duration, t: f64) {
        if let Some(p) = self.last_status_at {
            self.last_period_ns = ns(at.saturating_sub(p));
            let _ = self.hist.period.record(self.last_period_ns);
        }
        self.last_status_at = Some(at);
        self.warmed = false;
        let s = self.inputs.status.sequence;
        if let Some(l) = self.last_answered
            && let Some(d) = s.checked_sub(l)
            && d > 1
            && d <= MAX_MISSED_RUN
        {
            self.stats.missed += (d - 1) as u64;
        }
        self.last_answered = Some(s);
        let state = self.inputs.status.state;
        if self.unit_state != Some(state) {
            self.events.unit_state(t, self.unit_state, state);
            self.unit_state = Some(state);
        }
        cycle.set_link_hold(self.lock.contested(t, CONTESTED_HOLD));
        if let Some(c) = &self.cfg.clouds {
            c.joints.publish(&self.inputs.status.position);
            c.take(&mut cycle.db, t);
        }
        let speak = match cycle.answer(self.inputs.unit.as_mut(), &self.inputs.status, t, &mut self.payload) {
            Ok(speak) => speak,
            Err(e) => {
                self.stats.bad_status += 1;
                tracing::debug!(t, "status refused by the cycle: {e}");
                return;
            }
        };
        let computed = self.clock.now();
        let seq = if speak {
            match self.socket.publish(&self.cfg.command_channel, &self.payload) {
                Ok(seq) => Some(seq),
                Err(e) => {
                    self.unframed += 1;
                    self.events.send_failed(t, &self.cfg.command_channel, &e);
                    None
                }
            }
        } else {
            self.stats.unsent += 1;
            None
        };
        let sent = self.clock.now();
        let c_ns = ns(computed.saturating_sub(at));
        let _ = self.hist.compute.record(c_ns);
        if let Some(seq) = seq {
            let _ = self.hist.response.record(ns(sent.saturating_sub(at)));
            self.out.outgoing(self.timeline.stamp(sent), seq, &self.cfg.command_channel, &self.payload);
        }
        // An overrun: the cycle took longer than the status period it is in.
        if c_ns > self.last_period_ns {
            self.stats.overruns += 1;
            self.events.overrun(t, c_ns as f64 * 1e-3, self.last_period_ns as f64 * 1e-3);
        }
        if self.socket.send_errors > self.send_errors_seen {
            self.send_errors_seen = self.socket.send_errors;
            self.events.send_failed(t, &self.cfg.command_channel, &"the kernel refused the datagram");
        }
        self.stats.cycles += 1;
        self.tally(cycle, t);
        self.watch_stall(cycle, t);
        if let Some(tap) = &self.cfg.view {
            // µs for display: u64 ns to f64 is exact below 2⁵³ ns.
            #[allow(clippy::cast_precision_loss)]
            tap.send(&crate::view::frame(cycle, t, c_ns as f64 * 1e-3));
        }
        if let Some(p) = &self.cfg.progress {
            p.cycles.store(self.stats.cycles, Ordering::Relaxed);
            p.missed.store(self.stats.missed, Ordering::Relaxed);
            p.guard_cycles.store(self.stats.guard_cycles, Ordering::Relaxed);
            p.min_clearance_bits.store(self.min_clear.to_bits(), Ordering::Relaxed);
        }
        if self.stats.cycles.is_multiple_of(self.cfg.report_every.max(1)) {
            self.report(cycle);
        }
    }

    /// The cycle's outcome into the run's counts and clearances.
    fn tally(&mut self, cycle: &Cycle, t: f64) {
        let stats = &mut self.stats;
        stats.reseeds += u64::from(cycle.outcome.reseeded);
        let g = cycle.outcome.guard;
        stats.guard_cycles += u64::from(g.acted);
        stats.guard_inside += u64::from(g.inside);
        stats.leashed += u64::from(cycle.outcome.leashed);
        if cycle.outcome.reseeded {
            self.events.reseeded(t, self.inputs.status.sequence);
        }
        if g.acted || g.inside {
            self.events.guard(t, g.inside, g.margin, super::reports::guard_limit(cycle));
        }
        if cycle.outcome.leashed {
            self.events.leashed(t);
        }
        if let Some(why) = &cycle.outcome.unsent {
            stats.sent_refused += 1;
            self.events.unsent(t, why);
        }
        let untrusted = self.inputs.unit.counts().echo_untrusted;
        if untrusted > self.echo_untrusted_seen {
            self.echo_untrusted_seen = untrusted;
            self.events.echo_untrusted(t, untrusted);
        }
        if g.margin.is_finite() {
            self.guard_margin = self.guard_margin.min(g.margin);
        }
        for p in &cycle.detection().within {
            if p.category != Category::SelfCollision {
                self.min_clear = self.min_clear.min(p.distance);
            }
            let e = cycle.stand_off_for(p) - p.distance;
            if let Some((d, i)) = self.per_object.get_mut(p.object) {
                *d = d.min(p.distance);
                *i = i.max(e);
            }
        }
    }

    /// A stall: the operator asks for motion, the commanded joints do not
    /// move (by more than [`STALL_MOTION`] on any joint) for more than
    /// [`STALL_TIME`], and the fence acted meanwhile. Counted and logged
    /// once per stall.
    fn watch_stall(&mut self, cycle: &Cycle, t: f64) {
        let asking = cycle.outcome.teleop_asked || cycle.trajectory_active();
        let q = cycle.last_command().position;
        let fenced = cycle.outcome.guard.acted || cycle.outcome.unsent.is_some();
        match &mut self.stall {
            Some(s) if asking && (q - s.q).amax() <= STALL_MOTION => {
                s.fenced |= fenced;
                if !s.counted && s.fenced && t - s.since > STALL_TIME {
                    s.counted = true;
                    self.stats.stalls += 1;
                    self.events.stall(t, t - s.since, super::reports::guard_limit(cycle));
                }
            }
            _ => self.stall = asking.then_some(Stall { q, since: t, fenced, counted: false }),
        }
    }

    /// The counts that live in the loop's parts, into `stats`.
    fn gather(&mut self) {
        self.stats.foreign_status = self.lock.foreign;
        self.stats.relocks = self.lock.relocks;
        self.stats.record_errors = self.out.record_errors;
        self.stats.send_errors = self.unframed + (self.socket.send_errors - self.send_errors_before);
    }

    /// The decimated reports and the parameters in force.
    fn report(&mut self, cycle: &Cycle) {
        self.gather();
        let h = [&self.hist.compute, &self.hist.response, &self.hist.period];
        let msgs = reports(cycle, &self.stats, h, self.stamp_now());
        for (i, bytes) in msgs.iter().enumerate() {
            let channel = std::mem::take(&mut self.report_channels[i]);
            self.publish(&channel, bytes);
            self.report_channels[i] = channel;
        }
        self.publish_parameters(cycle);
    }

    fn publish_parameters(&mut self, cycle: &Cycle) {
        let utime = self.stamp_now();
        let bytes = parameter_state(cycle, &mut self.param_state, utime);
        let channel = std::mem::take(&mut self.param_channel);
        self.publish(&channel, &bytes);
        self.param_channel = channel;
    }

    /// Send one report (fragmented if large) and record it.
    fn publish(&mut self, channel: &str, bytes: &[u8]) {
        match self.socket.publish(channel, bytes) {
            Ok(seq) => {
                let at = self.stamp_now();
                self.out.outgoing(at, seq, channel, bytes);
            }
            Err(e) => {
                self.unframed += 1;
                let t = self.cycle_time();
                self.events.send_failed(t, channel, &e);
            }
        }
    }

    /// The run's figures and each object's record.
    fn finish(mut self, cycle: &Cycle) -> (ServoStats, Clearances) {
        self.out.flush();
        self.gather();
        let stats = &mut self.stats;
        stats.unit = self.inputs.unit.counts();
        stats.sensing = cycle.sensing.counters;
        if let Some(c) = &self.cfg.clouds {
            let n = &c.counters;
            let get = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
            stats.clouds_built = get(&n.built);
            stats.clouds_refused = get(&n.refused);
            stats.clouds_dropped = get(&n.dropped);
            stats.cloud_self_points = get(&n.self_points);
            stats.cloud_max_build_us = get(&n.max_build_us);
        }
        stats.compute_us = pct(&self.hist.compute);
        stats.response_us = pct(&self.hist.response);
        stats.period_us = pct(&self.hist.period);
        stats.bad_datagrams = self.socket.counts().dropped();
        stats.min_clearance_m = self.min_clear.is_finite().then_some(self.min_clear);
        stats.guard_min_margin_m = self.guard_margin.is_finite().then_some(self.guard_margin);
        let clear = Clearances(
            cycle
                .db
                .objects
                .iter()
                .zip(&self.per_object)
                .filter(|(_, (d, _))| d.is_finite())
                .map(|(o, &(d, i))| ObjectClearance {
                    name: o.name.clone(),
                    min_clearance_m: d,
                    max_intrusion_m: i,
                })
                .collect(),
        );
        (self.stats, clear)
    }
}
