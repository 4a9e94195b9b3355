//! The servo loop on a scripted link and a manual clock: stale-skip,
//! missed statuses, overruns, report decimation, teleop freshness and
//! send failures, each driven deterministically (no sockets, no sleeps:
//! the link moves the clock only when the loop waits or a stall is due).
//!
//! The unit at the other end is the simulated arm unit's model
//! (`sim_arm::unit::ArmUnit`), stepped every 2.5 ms of the manual clock and
//! commanded by what the loop sends, so the loop runs closed as on the wire.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig};
use bridge::servo::{ServoConfig, ServoStats, serve};
use controller::scene::Scene;
use sim_arm::unit::{ArmUnit, UnitParams};
use standoff_lcm::codec::{LcmType, decode};
use standoff_lcm::datagram::{self, Datagram};
use standoff_lcm::socket::{LcmSocket, Link};
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::trust::AllowList;
use standoff_lcm::types::{AvoidanceReport, LoopTiming, ServoCommand, ServoStatus, TeleopCommand};
use standoff_runtime::clock::{Clock, ManualClock};
use std::collections::{BTreeSet, VecDeque};
use std::net::SocketAddr;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

const PERIOD: Duration = Duration::from_micros(2500);
const UNIT: &str = "127.0.0.1:7001";
const OPERATOR: &str = "127.0.0.1:7002";

/// A message the loop sent: when (manual clock) and what.
#[derive(Debug, Clone)]
struct Sent {
    at: Duration,
    channel: String,
    data: Vec<u8>,
}

/// The link's script: the unit's statuses, operator messages, stalls and
/// failures, and what the loop sent.
struct Scripted {
    clock: ManualClock,
    unit: ArmUnit,
    status: ServoStatus,
    /// The next status: its number and when it is due.
    next_seq: i64,
    next_at: Duration,
    /// Statuses the link loses (by sequence number).
    lost: BTreeSet<i64>,
    /// Statuses the link delivers twice.
    doubled: BTreeSet<i64>,
    /// Datagrams due: (when, from, bytes), in time order.
    queue: VecDeque<(Duration, SocketAddr, Vec<u8>)>,
    /// When the loop next finds nothing waiting at or after each of these
    /// times, the clock jumps by the length (the bridge held up).
    stalls: Vec<(Duration, Duration)>,
    /// Sends that fail, by their index among all sends.
    fail_sends: std::ops::Range<usize>,
    sends: usize,
    /// Busy-poll steps taken on it.
    spins: u64,
    sent: Vec<Sent>,
    lcm_seq: u32,
}

impl Scripted {
    fn new(clock: ManualClock, unit: ArmUnit) -> Self {
        Scripted {
            clock,
            unit,
            status: ServoStatus::default(),
            next_seq: 0,
            next_at: PERIOD,
            lost: BTreeSet::new(),
            doubled: BTreeSet::new(),
            queue: VecDeque::new(),
            stalls: Vec::new(),
            fail_sends: 0..0,
            sends: 0,
            spins: 0,
            sent: Vec::new(),
            lcm_seq: 0,
        }
    }

    /// An operator's message due at `at`.
    fn operator(&mut self, at: Duration, channel: &str, payload: &[u8]) {
        self.from(at, OPERATOR, channel, payload);
    }

    /// A message from `from` due at `at`.
    fn from(&mut self, at: Duration, from: &str, channel: &str, payload: &[u8]) {
        let mut d = Vec::new();
        datagram::build_short_into(self.lcm_seq, channel, payload, &mut d).unwrap();
        self.lcm_seq += 1;
        let i = self.queue.partition_point(|(t, _, _)| *t <= at);
        self.queue.insert(i, (at, from.parse().unwrap(), d));
    }

    /// The unit's statuses that are due by now, stepped and queued.
    fn unit_runs(&mut self) {
        let now = self.clock.now();
        while self.next_at <= now {
            self.unit.step(PERIOD.as_secs_f64());
            let utime = i64::try_from(self.next_at.as_micros()).unwrap();
            self.unit.status(utime, self.next_seq, &mut self.status);
            let mut d = Vec::new();
            datagram::build_short_into(self.lcm_seq, "STATUS", &self.status.to_bytes(), &mut d).unwrap();
            self.lcm_seq += 1;
            let copies = if self.lost.contains(&self.next_seq) {
                0
            } else if self.doubled.contains(&self.next_seq) {
                2
            } else {
                1
            };
            for _ in 0..copies {
                let i = self.queue.partition_point(|(t, _, _)| *t <= self.next_at);
                self.queue.insert(i, (self.next_at, UNIT.parse().unwrap(), d.clone()));
            }
            self.next_seq += 1;
            self.next_at += PERIOD;
        }
    }

    fn on(&self, channel: &str) -> Vec<&Sent> {
        self.sent.iter().filter(|s| s.channel == channel).collect()
    }

    fn commands(&self) -> Vec<ServoCommand> {
        self.on("COMMAND").iter().map(|s| decode::<ServoCommand>(&s.data).unwrap()).collect()
    }
}

impl Link for Scripted {
    fn try_recv(&mut self, buf: &mut [u8]) -> Option<(usize, SocketAddr)> {
        self.unit_runs();
        let now = self.clock.now();
        if self.queue.front().is_some_and(|(t, _, _)| *t <= now) {
            let (_, from, d) = self.queue.pop_front()?;
            buf[..d.len()].copy_from_slice(&d);
            return Some((d.len(), from));
        }
        // Drained: a stall due now holds the loop before it answers.
        if let Some(i) = self.stalls.iter().position(|(t, _)| *t <= now) {
            let (_, len) = self.stalls.remove(i);
            self.clock.advance(len);
        }
        None
    }

    fn wait(&mut self, timeout: Duration) {
        let now = self.clock.now();
        let next = self.queue.front().map_or(self.next_at, |(t, _, _)| (*t).min(self.next_at));
        self.clock.advance_to(next.min(now + timeout).max(now));
    }

    /// A busy-poll step takes 1 µs of the script's time (never past what
    /// is due next).
    fn spin(&mut self) {
        let now = self.clock.now();
        let next = self.queue.front().map_or(self.next_at, |(t, _, _)| (*t).min(self.next_at));
        self.clock.advance_to((now + Duration::from_micros(1)).min(next.max(now)));
        self.spins += 1;
    }

    fn send(&mut self, d: &[u8]) -> std::io::Result<()> {
        let i = self.sends;
        self.sends += 1;
        if self.fail_sends.contains(&i) {
            return Err(std::io::Error::other("planted send failure"));
        }
        let Ok(Datagram::Short { channel, payload, .. }) = datagram::parse(d) else {
            return Ok(()); // fragmented reports: not looked at here
        };
        if channel == "COMMAND" {
            let c = decode::<ServoCommand>(payload).unwrap();
            let _ = self.unit.command(&c, PERIOD.as_secs_f64());
        }
        self.sent.push(Sent { at: self.clock.now(), channel: channel.to_owned(), data: payload.to_vec() });
        Ok(())
    }
}

fn config(seconds: f64, report_every: u64) -> ServoConfig {
    ServoConfig {
        url: LcmUrl::parse("udpm://239.255.76.67:7667?ttl=0").unwrap(),
        status_channel: "STATUS".into(),
        command_channel: "COMMAND".into(),
        teleop_channel: "TELEOP".into(),
        parameter_channel: "PARAMS".into(),
        trajectory_channel: "TRAJECTORY".into(),
        proximity_channel: "PROXIMITY".into(),
        clouds: None,
        report_prefix: "R".into(),
        report_every,
        duration: Some(Duration::from_secs_f64(seconds)),
        record: None,
        other_arms: Vec::new(),
        allow: AllowList::local(),
        unit: "standoff".into(),
        progress: None,
        prewarm: true,
        busy_poll: false,
        view: None,
    }
}

/// A loop on the rrc-lab scene with the unit at its start pose.
fn setup(cc: CycleConfig) -> (Cycle, LcmSocket<Scripted>, ManualClock) {
    let db = Scene::load("rrc-lab").unwrap().database;
    let unit = ArmUnit::new(db.arms[0].model.clone(), db.arms[0].pose.q, UnitParams::default());
    let clock = ManualClock::new();
    let cycle = Cycle::new(db, cc).unwrap();
    (cycle, LcmSocket::new(Scripted::new(clock.clone(), unit)), clock)
}

fn run(
    cfg: &ServoConfig,
    cycle: &mut Cycle,
    socket: &mut LcmSocket<Scripted>,
    clock: &ManualClock,
) -> ServoStats {
    serve(cfg, cycle, &AtomicBool::new(false), socket, clock).unwrap().0
}

#[test]
fn a_steady_link_is_answered_once_per_status_and_reported_every_nth_cycle() {
    let (mut cycle, mut socket, clock) = setup(CycleConfig::default());
    let s = run(&config(1.0, 10), &mut cycle, &mut socket, &clock);
    let link = socket.link();
    // 400 statuses due in 1 s (the last exactly at the end is not taken).
    assert!((399..=400).contains(&s.cycles), "{s:?}");
    let cmds = link.commands();
    assert_eq!(cmds.len() as u64, s.cycles);
    // Each command answers the status before it, in order, none twice.
    for (k, c) in cmds.iter().enumerate() {
        assert_eq!(c.status_sequence, k as i64, "command {k}");
    }
    assert_eq!((s.missed, s.stale, s.overruns, s.old_status, s.send_errors), (0, 0, 0, 0, 0));
    // The manual clock does not move while the loop computes.
    assert_eq!(s.compute_us.max, 0.0);
    assert!((s.period_us.p50 - 2500.0).abs() < 3.0, "{:?}", s.period_us);
    // One timing report per 10 cycles, counting the cycles up to it.
    let timing: Vec<LoopTiming> = link.on("R_TIMING").iter().map(|m| decode(&m.data).unwrap()).collect();
    assert_eq!(timing.len() as u64, s.cycles / 10);
    for (k, r) in timing.iter().enumerate() {
        assert_eq!(r.cycles, 10 * (k as i64 + 1));
    }
    assert_eq!(link.on("R_PARAMETERS").len() as u64, s.cycles / 10);
}

#[test]
fn lost_statuses_count_as_missed_and_duplicates_are_not_answered_twice() {
    let (mut cycle, mut socket, clock) = setup(CycleConfig::default());
    socket.link_mut().lost.extend([50, 51, 52, 200]);
    socket.link_mut().doubled.extend([100, 300]);
    let s = run(&config(1.0, 10), &mut cycle, &mut socket, &clock);
    assert_eq!(s.missed, 4, "{s:?}");
    assert_eq!(s.old_status, 2, "{s:?}");
    assert!((395..=396).contains(&s.cycles), "{s:?}");
    let answered: Vec<i64> = socket.link().commands().iter().map(|c| c.status_sequence).collect();
    assert!(answered.windows(2).all(|w| w[1] > w[0]), "answered in order, once each");
    for k in [50, 51, 52, 200] {
        assert!(!answered.contains(&k));
    }
}

#[test]
fn after_a_stall_the_loop_answers_only_the_newest_status_and_counts_an_overrun() {
    let (mut cycle, mut socket, clock) = setup(CycleConfig::default());
    // Held up 10 ms before answering the status of t = 0.5 s: four more
    // come in meanwhile.
    socket.link_mut().stalls.push((Duration::from_millis(500), Duration::from_millis(10)));
    let s = run(&config(1.0, 10), &mut cycle, &mut socket, &clock);
    assert_eq!(s.overruns, 1, "{s:?}");
    assert!((s.compute_us.max - 10_000.0).abs() < 20.0, "{:?}", s.compute_us);
    assert_eq!((s.stale, s.missed), (3, 3), "{s:?}");
    let cmds = socket.link().commands();
    let answered: Vec<i64> = cmds.iter().map(|c| c.status_sequence).collect();
    let k = *answered.iter().find(|&&q| q >= 199).unwrap();
    let after = answered.iter().position(|&q| q == k).unwrap() + 1;
    assert_eq!(answered[after], k + 4, "one command for the newest, no burst of stale ones");
    // Planted defect: without the stall nothing is stale, missed or overrun.
    let (mut cycle, mut socket, clock) = setup(CycleConfig::default());
    let s = run(&config(1.0, 10), &mut cycle, &mut socket, &clock);
    assert_eq!((s.stale, s.missed, s.overruns), (0, 0, 0));
}

/// The last time (s) the reference moved by more than 1 µm from one
/// avoidance report (every cycle) to the next.
fn last_reference_motion(sent: &[&Sent]) -> f64 {
    let r: Vec<(f64, [f64; 7])> = sent
        .iter()
        .map(|m| (m.at.as_secs_f64(), decode::<AvoidanceReport>(&m.data).unwrap().reference))
        .collect();
    r.windows(2)
        .filter(|w| (0..3).map(|i| (w[1].1[i] - w[0].1[i]).powi(2)).sum::<f64>().sqrt() > 1e-6)
        .map(|w| w[1].0)
        .fold(f64::NAN, f64::max)
}

fn teleop_run(timeout: f64) -> f64 {
    let cc = CycleConfig { teleop_timeout: timeout, ..CycleConfig::default() };
    let (mut cycle, mut socket, clock) = setup(cc);
    // 2 cm/s upward from 0.2 s, every 10 ms, the last at 0.6 s.
    for k in 0..=40u32 {
        let tc = TeleopCommand {
            utime: 0,
            sequence: i64::from(k),
            enable: true,
            mode: TeleopCommand::MODE_RATE,
            tool: [0.0, 0.0, 0.02, 0.0, 0.0, 0.0],
            ..Default::default()
        };
        socket.link_mut().operator(Duration::from_millis(200 + 10 * u64::from(k)), "TELEOP", &tc.to_bytes());
    }
    let s = run(&config(1.2, 1), &mut cycle, &mut socket, &clock);
    assert_eq!((s.teleop_messages, s.bad_teleop), (41, 0), "{s:?}");
    last_reference_motion(&socket.link().on("R_AVOIDANCE"))
}

#[test]
fn teleop_moves_the_reference_while_fresh_and_not_after_its_timeout() {
    // The last teleop came at 0.6 s; with the default 100 ms timeout the
    // reference stops moving between 0.69 and 0.71 s.
    let last = teleop_run(0.1);
    assert!((0.69..=0.71).contains(&last), "last motion at {last} s");
    // A longer timeout keeps it moving longer: the check can fail.
    let last = teleop_run(0.3);
    assert!((0.89..=0.91).contains(&last), "last motion at {last} s");
}

#[test]
fn failed_sends_are_counted_in_the_stats_and_the_loop_goes_on() {
    let (mut cycle, mut socket, clock) = setup(CycleConfig::default());
    socket.link_mut().fail_sends = 100..110;
    let s = run(&config(1.0, 10), &mut cycle, &mut socket, &clock);
    assert_eq!(s.send_errors, 10, "{s:?}");
    let json = serde_json::to_value(s).unwrap();
    assert_eq!(json["send_errors"], 10, "reaches --stats-json");
    assert!((399..=400).contains(&s.cycles), "{s:?}");
    // And the timing report says so too, from the next report on.
    let last: LoopTiming = decode(&socket.link().on("R_TIMING").last().unwrap().data).unwrap();
    assert_eq!(last.send_errors, 10);
}

/// The process-wide subscriber under the tests' scoped ones: it takes
/// nothing, but asks to be asked at every event. tracing caches each call
/// site's interest for all threads; without this, a test thread with no
/// subscriber could cache "never" for a call site while a logging test's
/// scoped subscriber waits for it, and that test saw no lines (6 runs in
/// 60 at 9 test threads).
struct AskEveryTime;

impl tracing::Subscriber for AskEveryTime {
    fn register_callsite(&self, _: &'static tracing::Metadata<'static>) -> tracing::subscriber::Interest {
        tracing::subscriber::Interest::sometimes()
    }
    fn enabled(&self, _: &tracing::Metadata<'_>) -> bool {
        false
    }
    fn new_span(&self, _: &tracing::span::Attributes<'_>) -> tracing::span::Id {
        tracing::span::Id::from_u64(1)
    }
    fn record(&self, _: &tracing::span::Id, _: &tracing::span::Record<'_>) {}
    fn record_follows_from(&self, _: &tracing::span::Id, _: &tracing::span::Id) {}
    fn event(&self, _: &tracing::Event<'_>) {}
    fn enter(&self, _: &tracing::span::Id) {}
    fn exit(&self, _: &tracing::span::Id) {}
}

/// What the loop logged while `f` ran, at `filter` (a `RUST_LOG` value).
fn logged<T>(filter: &str, f: impl FnOnce() -> T) -> (T, Vec<String>) {
    static GLOBAL: std::sync::Once = std::sync::Once::new();
    GLOBAL.call_once(|| {
        let _ = tracing::subscriber::set_global_default(AskEveryTime);
    });
    #[derive(Clone, Default)]
    struct Buf(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
    impl std::io::Write for Buf {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let buf = Buf::default();
    let w = buf.clone();
    let sub = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::new(filter))
        .with_ansi(false)
        .without_time()
        .with_writer(move || w.clone())
        .finish();
    let out = tracing::subscriber::with_default(sub, f);
    let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
    (out, text.lines().map(str::to_owned).collect())
}

#[test]
fn a_steady_link_logs_its_start_and_nothing_per_cycle() {
    let (mut cycle, mut socket, clock) = setup(CycleConfig::default());
    let (s, lines) = logged("info", || run(&config(2.0, 10), &mut cycle, &mut socket, &clock));
    assert!(s.cycles > 790, "{s:?}");
    // The first status, the re-sync to it, the unit taking our commands a
    // moment later (not held back by the throttle): three lines in 800
    // cycles.
    assert_eq!(lines.len(), 3, "{lines:#?}");
    assert!(lines[0].contains("INFO") && lines[0].contains("first status: the unit is Ready"), "{lines:#?}");
    assert!(lines[1].contains("re-synced at status 0"), "{lines:#?}");
    assert!(lines[2].contains("the unit went Ready → Servoing"), "{lines:#?}");
}

#[test]
fn a_flood_of_bad_statuses_is_said_once_a_second_with_its_count() {
    let flood = |filter: &str| {
        let (mut cycle, mut socket, clock) = setup(CycleConfig::default());
        // 1 kHz of undecodable statuses from the unit's own address, 0.1 to 2.6 s.
        for k in 0..2500u64 {
            socket.link_mut().from(
                Duration::from_micros(100_000 + 1000 * k),
                UNIT,
                "STATUS",
                b"not a status",
            );
        }
        logged(filter, || run(&config(3.0, 10), &mut cycle, &mut socket, &clock))
    };
    let (s, lines) = flood("info");
    assert_eq!(s.bad_status, 2500, "{s:?}");
    let refused: Vec<&String> = lines.iter().filter(|l| l.contains("refused")).collect();
    // Said at 0.1, 1.1 and 2.1 s: the first alone, the others with the
    // thousand or so held back since (999 or 1000 by the rounding of 1 ms
    // steps against the 1 s interval).
    assert_eq!(refused.len(), 3, "{refused:#?}");
    assert!(refused[0].contains("WARN") && refused[0].contains(UNIT) && !refused[0].contains("more"));
    for l in &refused[1..] {
        assert!(
            l.contains("(999 more since, at most one line per 1 s)")
                || l.contains("(1000 more since, at most one line per 1 s)"),
            "{l}"
        );
    }
    // The arm is still served meanwhile.
    assert!(s.cycles > 1190, "{s:?}");
    // At debug, one line per refused status: the throttle is what holds
    // the default log to three.
    let (_, lines) = flood("bridge=debug");
    assert_eq!(lines.iter().filter(|l| l.contains("DEBUG") && l.contains("status refused")).count(), 2500);
    // At warn, the start-up's info lines are gone and the refusals stay.
    let (_, lines) = flood("warn");
    assert_eq!(lines.len(), 3, "{lines:#?}");
}

/// A loop on iiwa-table with the arm's tool 9.7 cm from the window's
/// frame, inside its 10 cm stand-off: avoidance works from the first cycle.
fn near_the_window(cc: CycleConfig) -> (Cycle, LcmSocket<Scripted>, ManualClock) {
    let mut db = Scene::load("iiwa-table").unwrap().database;
    let q = controller::JointVector::from([0.2, 0.9, 0.0, -0.9, 0.0, 1.2, 0.0]);
    db.set_joints(0, &q).unwrap();
    let unit = ArmUnit::new(db.arms[0].model.clone(), q, UnitParams::default());
    let clock = ManualClock::new();
    let cycle = Cycle::new(db, cc).unwrap();
    (cycle, LcmSocket::new(Scripted::new(clock.clone(), unit)), clock)
}

#[test]
fn busy_polling_never_sleeps_and_changes_no_command() {
    let run_with = |busy_poll: bool| {
        let (mut cycle, mut socket, clock) = near_the_window(CycleConfig::default());
        let cfg = ServoConfig { busy_poll, ..config(2.0, 10) };
        let s = run(&cfg, &mut cycle, &mut socket, &clock);
        let cmds: Vec<Vec<u8>> = socket.link().on("COMMAND").iter().map(|m| m.data.clone()).collect();
        (s, cmds, socket.link().spins)
    };
    let (busy, with, spins) = run_with(true);
    let (asleep, without, no_spins) = run_with(false);
    // Busy: the loop polled between every two statuses, about once per µs
    // of the script's time (each step takes 1 µs of it), and still
    // pre-warmed once per status; asleep, it never polled.
    assert_eq!(spins, busy.spins);
    assert!(busy.spins > busy.cycles * 1000, "{busy:?}");
    assert_eq!((asleep.spins, no_spins), (0, 0));
    assert!(busy.prewarms + 1 >= busy.cycles && busy.prewarms <= busy.cycles, "{busy:?}");
    // The same commands, byte for byte, and every status answered.
    assert_eq!(busy.cycles, asleep.cycles);
    assert!(with == without, "busy polling changed a command");
}

#[test]
fn the_prewarm_pass_runs_once_per_status_and_changes_no_command() {
    let run_with = |prewarm: bool, avoidance: bool| {
        let mut cc = CycleConfig::default();
        cc.avoidance.enabled = avoidance;
        let (mut cycle, mut socket, clock) = near_the_window(cc);
        let cfg = ServoConfig { prewarm, ..config(2.0, 10) };
        let s = run(&cfg, &mut cycle, &mut socket, &clock);
        let cmds: Vec<Vec<u8>> = socket.link().on("COMMAND").iter().map(|m| m.data.clone()).collect();
        (s, cmds)
    };
    let (on, with) = run_with(true, true);
    let (off, without) = run_with(false, true);
    // One pass per status answered (the first status has no period yet).
    assert!(on.prewarms + 1 >= on.cycles && on.prewarms <= on.cycles, "{on:?}");
    assert_eq!(off.prewarms, 0);
    // The commands, byte for byte: the pass leaves nothing behind.
    assert_eq!(with.len(), without.len());
    assert!(with == without, "the pre-warm pass changed a command");
    // The comparison has teeth: avoidance moves the arm here (its commands
    // differ from a run without it), so a pass that stepped the real
    // controller, or leaked into the commanded configuration, would show.
    let (_, no_avoidance) = run_with(true, false);
    assert!(with != no_avoidance, "avoidance did nothing in this run");
    assert!(on.min_clearance_m.is_some_and(|d| d < 0.1), "{:?}", on.min_clearance_m);
}

/// A push at `v` (m/s, y and z) for 4 s, from the demo's start at the
/// window's centre; the loop's stats.
fn push_from_the_centre(cc: CycleConfig, v: [f64; 2]) -> ServoStats {
    let db = Scene::load("rrc-lab").unwrap().database;
    let mut cycle = Cycle::new(db, cc).unwrap();
    let q0 = bridge::cli::demo::start_pose(&cycle).unwrap();
    cycle.db.set_joints(0, &q0).unwrap();
    let unit = ArmUnit::new(cycle.db.arms[0].model.clone(), q0, UnitParams::default());
    let clock = ManualClock::new();
    let mut socket = LcmSocket::new(Scripted::new(clock.clone(), unit));
    for k in 0..=400u32 {
        let tc = TeleopCommand {
            sequence: i64::from(k),
            enable: true,
            mode: TeleopCommand::MODE_RATE,
            tool: [0.0, v[0], v[1], 0.0, 0.0, 0.0],
            ..Default::default()
        };
        socket.link_mut().operator(Duration::from_millis(200 + 10 * u64::from(k)), "TELEOP", &tc.to_bytes());
    }
    run(&config(4.5, 100), &mut cycle, &mut socket, &clock)
}

/// Issue 28 item 6: a freeze while the operator commands motion, with the
/// fence acting, is counted (`stalls`). Without avoidance the guard holds
/// the tool at its floor in the window's upper left corner (7 cm/s up and
/// to the left; a push into one side alone slides along it) while the
/// operator goes on pushing: one stall. With avoidance a push into the
/// left side stops at the stand-off, the guard never acts, and being held
/// there by avoidance is not a stall. (Into the corner, avoidance alone
/// does not hold it yet: the tool-tip zone sees one nearest obstacle point
/// at a time, and this push ends at the floor, one stall; issue 28.)
#[test]
fn a_freeze_at_the_fence_while_the_operator_pushes_is_a_stall_and_a_stop_at_the_stand_off_is_not() {
    let mut off = CycleConfig::default();
    off.avoidance.enabled = false;
    let s = push_from_the_centre(off, [-0.07, 0.07]);
    assert!(s.guard_cycles > 100, "{s:?}");
    assert_eq!(s.stalls, 1, "{s:?}");
    let s = push_from_the_centre(CycleConfig::default(), [-0.10, 0.0]);
    assert_eq!((s.guard_cycles, s.stalls), (0, 0), "{s:?}");
    assert!(s.min_clearance_m.is_some_and(|c| c > 0.095), "{s:?}");
}
