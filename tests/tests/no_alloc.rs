//! The per-cycle path allocates nothing: a counting global allocator
//! watches 2 000 cycles of status decode → FK → detection → avoidance →
//! configuration control → command encode → datagram build, after warm-up,
//! on the rrc-lab scene with teleop driving the arm toward obstacles.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig};
use bridge::protocol::{ArmStatus, UnitProtocol, standoff::Standoff};
use controller::scene::Scene;
use sim_arm::unit::{ArmUnit, UnitParams};
use standoff_lcm::codec::LcmType;
use standoff_lcm::datagram;
use standoff_lcm::types::{ServoCommand, ServoStatus, TeleopCommand};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

struct Counting;
static ON: AtomicBool = AtomicBool::new(false);
static COUNT: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            COUNT.fetch_add(1, Ordering::Relaxed);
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
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as ours.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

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
        let cmd = *cycle.on_status(&arm, t).unwrap();
        assert!(adapter.write(&arm, &cmd, &mut payload));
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
        let cmd = *cycle.on_status(&arm, t).unwrap();
        assert!(adapter.write(&arm, &cmd, &mut payload));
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
