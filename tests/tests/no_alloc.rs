//! The per-cycle path allocates nothing: a counting global allocator
//! watches 2 000 cycles of status decode → FK → detection → avoidance →
//! configuration control → command encode → datagram build, after warm-up,
//! on the rrc-lab scene with teleop driving the arm toward obstacles; and
//! 2 000 cycles of the servo loop itself (`bridge::servo::serve`: receive,
//! dispatch, answer, timing), on a link that plays the simulated unit and
//! a manual clock. Only the thread under test is counted.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig};
use bridge::protocol::{ArmStatus, UnitProtocol, standoff::Standoff};
use controller::scene::Scene;
use sim_arm::unit::{ArmUnit, UnitParams};
use standoff_lcm::codec::LcmType;
use standoff_lcm::datagram;
use standoff_lcm::types::{ServoCommand, ServoStatus, TeleopCommand};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::Ordering;

struct Counting;

thread_local! {
    /// Whether this thread's allocations are counted, and how many were
    /// (const-initialised: using them never allocates). Per thread, so the
    /// tests of this file can run in parallel.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNTED: Cell<u64> = const { Cell::new(0) };
}

/// This thread's count, named as the old global counter was.
struct Count;
impl Count {
    fn load(&self, _: Ordering) -> u64 {
        COUNTED.with(Cell::get)
    }
    fn store(&self, n: u64, _: Ordering) {
        COUNTED.with(|c| c.set(n));
    }
    fn bump(&self) {
        COUNTED.with(|c| c.set(c.get() + 1));
    }
}
static COUNT: Count = Count;

/// The per-thread switch, named as the old global one was.
struct On;
impl On {
    fn store(&self, on: bool, _: Ordering) {
        COUNTING.with(|c| c.set(on));
    }
    fn load(&self, _: Ordering) -> bool {
        COUNTING.with(Cell::get)
    }
}
static ON: On = On;

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            COUNT.bump();
        }
        // SAFETY: same contract as ours.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            COUNT.bump();
        }
        // SAFETY: same contract as ours.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn sensed_obstacles_allocate_nothing_per_cycle() {
    // rrc-lab with 8 proximity sensors and a depth camera: every cycle a
    // reading of each sensor decoded from the wire and judged, the sensed
    // obstacles written, a frame swapped in every 13th cycle (built before,
    // as the cloud thread does; each 1 mm off the last), detection,
    // avoidance and the guard.
    let mut text = controller::scene::builtin_text("rrc-lab").unwrap().to_owned();
    for k in 0..8 {
        let (segment, at) = [("upper_arm", 0.5), ("forearm", 0.5), ("tool", 0.5), ("tool", 1.0)][k % 4];
        let a = k as f64 * std::f64::consts::FRAC_PI_4;
        text += &format!(
            "[[sensor]]\nname = \"s{k}\"\narm = \"arm0\"\nsegment = \"{segment}\"\nat = {at}\ntoward = [{}, {}, 0.3]\nhalf_angle = 12.5\nrange = [0.02, 0.6]\n",
            a.cos(),
            a.sin()
        );
    }
    text += "[[camera]]\nname = \"cell\"\n";
    let mut db = Scene::from_toml_str(&text, "sensed", None).unwrap().database;
    let t0 = db.arms[0].pose.t;
    let frames: Vec<controller::geometry::cloud::PointCloud> = (0..3)
        .map(|f| {
            let mut c = controller::geometry::cloud::PointCloud::new();
            c.rebuild((0..20_000).map(|i| {
                let (a, b) = (f64::from(i % 200) / 200.0, f64::from(i / 200) / 100.0);
                controller::Vec3::new(t0.x - 0.5 + a, t0.y - 0.5 + b, t0.z - 0.25 - 0.001 * f64::from(f))
            }));
            c
        })
        .collect();
    let mut spare = frames[0].clone();
    db.swap_cloud(0, &mut spare, 0.0, 0);
    let mut frames = frames.into_iter().cycle();
    let model = db.arms[0].model.clone();
    let q0 = db.arms[0].pose.q;
    let mut cycle = Cycle::new(db, CycleConfig::default()).unwrap();
    let mut unit = ArmUnit::new(model, q0, UnitParams::default());
    let mut status = ServoStatus::default();
    let mut adapter = Standoff::default();
    let mut arm = ArmStatus::default();
    let mut to_unit = ServoCommand::default();
    let (mut wire, mut payload) = (Vec::with_capacity(1024), Vec::with_capacity(1024));
    // The unit's status text changes as it changes state ("ready (hold)"):
    // its buffer grows once to the longest; grow it before counting.
    let long = ServoStatus { message: "x".repeat(256), ..ServoStatus::default() };
    let _ = adapter.read(&long.to_bytes(), 0.0, &mut arm);
    let mut range = standoff_lcm::types::Range::default();
    let readings: Vec<Vec<u8>> = (0..8)
        .map(|k| {
            standoff_lcm::types::Range { sensor: format!("s{k}"), range: 0.2, status: 0, utime: 0 }.to_bytes()
        })
        .collect();
    // The same bytes with a fresh stamp each cycle: patch the utime in place.
    let mut readings = readings;
    let teleop =
        TeleopCommand { enable: true, tool: [0.03, 0.02, -0.04, 0.0, 0.0, 0.0], ..Default::default() };
    let dt = 0.0025;
    let mut n = 0;
    let mut next_frame = frames.next().unwrap();
    for k in 0..2500usize {
        let t = k as f64 * dt;
        let counted = k >= 500;
        ON.store(counted, Ordering::Relaxed);
        let before = COUNT.load(Ordering::Relaxed);
        if k.is_multiple_of(8) {
            cycle.on_teleop(&teleop, t).unwrap();
        }
        for r in &mut readings {
            // utime is the first field after the 8-byte fingerprint.
            r[8..16].copy_from_slice(&(k as i64 + 1).to_be_bytes());
            range.decode_into(r).unwrap();
            range.range = 0.2 + 0.001 * (k % 5) as f64;
            let _ = cycle.on_range(&range, t);
        }
        if k.is_multiple_of(13) {
            cycle.db.swap_cloud(0, &mut next_frame, t, k as i64);
        }
        ON.store(false, Ordering::Relaxed);
        if k.is_multiple_of(13) {
            // The cloud thread's part: the old frame back, a new one built (not counted).
            next_frame = frames.next().unwrap();
        }
        unit.status(k as i64, k as i64, &mut status);
        wire.clear();
        status.encode(&mut wire);
        ON.store(counted, Ordering::Relaxed);
        adapter.read(&wire, t, &mut arm).unwrap();
        assert!(cycle.answer(&mut adapter, &arm, t, &mut payload).unwrap());
        n += COUNT.load(Ordering::Relaxed) - before;
        ON.store(false, Ordering::Relaxed);
        to_unit.decode_into(&payload).unwrap();
        unit.command(&to_unit, dt).unwrap();
        unit.step(dt);
    }
    assert!(cycle.sensing.counters.accepted > 15_000, "{:?}", cycle.sensing.counters);
    assert!(
        cycle.detection().within.iter().any(|p| cycle.db.objects[p.object].name == "cloud/cell"),
        "the cloud is within the threshold"
    );
    assert_eq!(n, 0, "{n} allocations in 2 000 sensed cycles");
}

#[test]
fn two_thousand_cycles_allocate_nothing() {
    let db = Scene::load("rrc-lab").unwrap().database;
    let model = db.arms[0].model.clone();
    let q0 = db.arms[0].pose.q;
    let mut cycle = Cycle::new(db, CycleConfig::default()).unwrap();
    let mut unit = ArmUnit::new(model, q0, UnitParams::default());
    let mut status = ServoStatus::default();
    // The loop's own adapter between the wire and the cycle.
    let mut adapter = Standoff::default();
    let mut arm = ArmStatus::default();
    let mut to_unit = ServoCommand::default();
    let mut wire = Vec::with_capacity(1024);
    let mut payload = Vec::with_capacity(1024);
    let mut out = Vec::with_capacity(1024);
    let teleop = TeleopCommand {
        enable: true,
        tool: [0.03, 0.02, -0.04, 0.0, 0.0, 0.1],
        arm_angle: 0.05,
        ..Default::default()
    };
    let dt = 0.0025;
    let mut step = |k: usize, cycle: &mut Cycle, unit: &mut ArmUnit| {
        let t = k as f64 * dt;
        if k.is_multiple_of(8) {
            cycle.on_teleop(&teleop, t).unwrap();
        }
        // The unit's status over the wire format and back, as the loop sees it.
        unit.status(k as i64, k as i64, &mut status);
        wire.clear();
        status.encode(&mut wire);
        adapter.read(&wire, t, &mut arm).unwrap();
        assert!(cycle.answer(&mut adapter, &arm, t, &mut payload).unwrap());
        datagram::build_short_into(k as u32, "STANDOFF_COMMAND", &payload, &mut out).unwrap();
        to_unit.decode_into(&payload).unwrap();
        let _ = unit.command(&to_unit, dt);
        unit.step(dt);
    };
    for k in 0..500 {
        step(k, &mut cycle, &mut unit);
    }
    COUNT.store(0, Ordering::Relaxed);
    ON.store(true, Ordering::Relaxed);
    let mut n = 0;
    for k in 500..2500usize {
        // The clone handed to the simulated unit allocates; count only the bridge's path.
        ON.store(true, Ordering::Relaxed);
        let before = COUNT.load(Ordering::Relaxed);
        let t = k as f64 * dt;
        if k.is_multiple_of(8) {
            cycle.on_teleop(&teleop, t).unwrap();
        }
        ON.store(false, Ordering::Relaxed);
        unit.status(k as i64, k as i64, &mut status);
        wire.clear();
        status.encode(&mut wire);
        ON.store(true, Ordering::Relaxed);
        adapter.read(&wire, t, &mut arm).unwrap();
        assert!(cycle.answer(&mut adapter, &arm, t, &mut payload).unwrap());
        datagram::build_short_into(k as u32, "STANDOFF_COMMAND", &payload, &mut out).unwrap();
        n += COUNT.load(Ordering::Relaxed) - before;
        ON.store(false, Ordering::Relaxed);
        to_unit.decode_into(&payload).unwrap();
        let _ = unit.command(&to_unit, dt);
        unit.step(dt);
    }
    ON.store(false, Ordering::Relaxed);
    // The counter is live: an allocation while on is seen.
    let before = COUNT.load(Ordering::Relaxed);
    ON.store(true, Ordering::Relaxed);
    let v = std::hint::black_box(vec![1u8; 64]);
    ON.store(false, Ordering::Relaxed);
    drop(v);
    assert_eq!(COUNT.load(Ordering::Relaxed), before + 1);
    assert!(cycle.detection().within.len() <= cycle.db.objects.len());
    assert_eq!(n, 0, "{n} allocations in 2 000 cycles of the bridge's per-cycle path");
}

mod serve_loop {
    use super::{COUNT, ON};
    use bridge::cycle::{Cycle, CycleConfig};
    use bridge::servo::{ServoConfig, serve};
    use controller::scene::Scene;
    use sim_arm::unit::{ArmUnit, UnitParams};
    use standoff_lcm::codec::LcmType;
    use standoff_lcm::datagram::{self, Datagram};
    use standoff_lcm::socket::{LcmSocket, Link};
    use standoff_lcm::transport::LcmUrl;
    use standoff_lcm::types::{ServoCommand, ServoStatus, TeleopCommand};
    use standoff_runtime::clock::{Clock, ManualClock};
    use std::net::SocketAddr;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::Duration;

    const PERIOD: Duration = Duration::from_micros(2500);
    /// Statuses counted: the 500th to the 2 500th.
    const WINDOW: (i64, i64) = (500, 2500);

    /// The simulated unit behind a link that allocates nothing itself once
    /// warm; the unit's own work is not counted (the switch is off inside).
    struct Quiet {
        clock: ManualClock,
        unit: ArmUnit,
        status: ServoStatus,
        cmd: ServoCommand,
        wire: Vec<u8>,
        dgram: Vec<u8>,
        teleop: Vec<u8>,
        next_at: Duration,
        seq: i64,
        teleop_due: bool,
        unit_addr: SocketAddr,
        operator_addr: SocketAddr,
    }

    impl Quiet {
        fn counting(&self) -> bool {
            (WINDOW.0..WINDOW.1).contains(&self.seq)
        }
    }

    impl Link for Quiet {
        fn try_recv(&mut self, buf: &mut [u8]) -> Option<(usize, SocketAddr)> {
            ON.store(false, Ordering::Relaxed);
            let got = if self.teleop_due {
                self.teleop_due = false;
                buf[..self.teleop.len()].copy_from_slice(&self.teleop);
                Some((self.teleop.len(), self.operator_addr))
            } else if self.clock.now() >= self.next_at {
                self.unit.step(PERIOD.as_secs_f64());
                let utime = i64::try_from(self.next_at.as_micros()).unwrap_or(0);
                self.unit.status(utime, self.seq, &mut self.status);
                self.wire.clear();
                self.status.encode(&mut self.wire);
                datagram::build_short_into(self.seq as u32, "STATUS", &self.wire, &mut self.dgram).unwrap();
                buf[..self.dgram.len()].copy_from_slice(&self.dgram);
                self.seq += 1;
                self.next_at += PERIOD;
                self.teleop_due = self.seq % 8 == 0;
                Some((self.dgram.len(), self.unit_addr))
            } else {
                None
            };
            ON.store(self.counting(), Ordering::Relaxed);
            got
        }

        fn wait(&mut self, timeout: Duration) {
            ON.store(false, Ordering::Relaxed);
            let now = self.clock.now();
            self.clock.advance_to(self.next_at.min(now + timeout));
            ON.store(self.counting(), Ordering::Relaxed);
        }

        /// A busy-poll step takes 10 µs of the clock (never past the next status).
        fn spin(&mut self) {
            ON.store(false, Ordering::Relaxed);
            let now = self.clock.now();
            self.clock.advance_to(self.next_at.min(now + Duration::from_micros(10)).max(now));
            ON.store(self.counting(), Ordering::Relaxed);
        }

        fn send(&mut self, d: &[u8]) -> std::io::Result<()> {
            ON.store(false, Ordering::Relaxed);
            if let Ok(Datagram::Short { channel: "COMMAND", payload, .. }) = datagram::parse(d)
                && self.cmd.decode_into(payload).is_ok()
            {
                let _ = self.unit.command(&self.cmd, PERIOD.as_secs_f64());
            }
            ON.store(self.counting(), Ordering::Relaxed);
            Ok(())
        }
    }

    #[test]
    fn two_thousand_cycles_of_the_servo_loop_allocate_nothing() {
        // Sleeping between statuses (the default), then busy polling.
        for busy_poll in [false, true] {
            window(busy_poll);
        }
    }

    fn window(busy_poll: bool) {
        let db = Scene::load("rrc-lab").unwrap().database;
        let unit = ArmUnit::new(db.arms[0].model.clone(), db.arms[0].pose.q, UnitParams::default());
        let mut cycle = Cycle::new(db, CycleConfig::default()).unwrap();
        let teleop = TeleopCommand {
            enable: true,
            tool: [0.03, 0.02, -0.04, 0.0, 0.0, 0.1],
            arm_angle: 0.05,
            ..Default::default()
        };
        let mut teleop_dgram = Vec::new();
        datagram::build_short_into(0, "TELEOP", &teleop.to_bytes(), &mut teleop_dgram).unwrap();
        let clock = ManualClock::new();
        let link = Quiet {
            clock: clock.clone(),
            unit,
            status: ServoStatus::default(),
            cmd: ServoCommand::default(),
            wire: Vec::with_capacity(1024),
            dgram: Vec::with_capacity(1024),
            teleop: teleop_dgram,
            next_at: PERIOD,
            seq: 0,
            teleop_due: false,
            unit_addr: "127.0.0.1:7001".parse().unwrap(),
            operator_addr: "127.0.0.1:7002".parse().unwrap(),
        };
        let mut socket = LcmSocket::new(link);
        // With a 3-D view attached: the frame copied out each cycle and
        // handed to the view's thread (which is not counted) allocates
        // nothing on the loop's side. The queue is made before the window.
        let (tap, frames) = standoff_view::Tap::new(standoff_view::tap::CAPACITY);
        let drain = std::thread::spawn(move || frames.iter().count());
        let cfg = ServoConfig {
            url: LcmUrl::parse("udpm://239.255.76.67:7667?ttl=0").unwrap(),
            status_channel: "STATUS".into(),
            command_channel: "COMMAND".into(),
            teleop_channel: "TELEOP".into(),
            parameter_channel: "PARAMS".into(),
            trajectory_channel: "TRAJECTORY".into(),
            proximity_channel: "PROXIMITY".into(),
            clouds: None,
            report_prefix: "R".into(),
            // Reports are decimated and allocate by design: none in the window.
            report_every: 1_000_000,
            duration: Some(PERIOD * 2600),
            record: None,
            other_arms: Vec::new(),
            allow: standoff_lcm::trust::AllowList::local(),
            unit: "standoff".into(),
            // With the progress counters on: their stores allocate nothing either.
            progress: Some(std::sync::Arc::new(bridge::servo::Progress::new())),
            // The pre-warm pass runs in the window too: it allocates nothing.
            prewarm: true,
            busy_poll,
            view: Some(tap.for_run(0, false)),
        };
        // With the log on at its default level, as the binaries run: the
        // loop says its first status and re-sync before the window and
        // nothing per cycle, so the log costs the window no allocation.
        let log = tracing_subscriber::fmt()
            .with_env_filter(tracing_subscriber::EnvFilter::new(standoff_runtime::log::DEFAULT_FILTER))
            .with_writer(std::io::sink)
            .finish();
        let before = COUNT.load(Ordering::Relaxed);
        let (stats, _) = tracing::subscriber::with_default(log, || {
            serve(&cfg, &mut cycle, &AtomicBool::new(false), &mut socket, &clock)
        })
        .unwrap();
        ON.store(false, Ordering::Relaxed);
        let n = COUNT.load(Ordering::Relaxed) - before;
        assert!(stats.cycles >= 2590, "{stats:?}");
        assert!(stats.teleop_messages > 300 && stats.bad_teleop == 0, "{stats:?}");
        assert_eq!(stats.spins > 0, busy_poll, "{stats:?}");
        assert_eq!(n, 0, "{n} allocations in 2 000 cycles of the servo loop (busy polling: {busy_poll})");
        let handed = tap.stats().sent.load(Ordering::Relaxed);
        drop((cfg, tap));
        let drawn = drain.join().unwrap();
        assert!(handed >= 2590 && drawn as u64 == handed, "{handed} frames handed over, {drawn} received");
    }
}
