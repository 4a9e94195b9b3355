//! The bridge's cycle and the simulated unit joined by a simulated link,
//! in process and simulated time (seeded, deterministic): statuses and
//! commands each cross their own impaired direction (loss, delay, jitter
//! with or without reordering, duplicates, blackouts). The bridge side
//! behaves as the servo loop does: it answers a status only if it is newer
//! than the last one answered. Every verdict is taken on the unit's own
//! joints.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig};
use controller::detection::{Category, Database, Detector};
use controller::{JointVector, N_JOINTS, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_arm::unit::{ArmUnit, UnitParams};
use standoff_lcm::types::{ServoCommand, ServoStatus, TeleopCommand};
use std::collections::BTreeMap;

const DT: f64 = 0.0025;

/// One direction of the link.
#[derive(Debug, Clone, Copy, Default)]
struct Impair {
    loss: f64,
    delay: f64,
    /// Uniform extra delay in [0, 2·jitter] (mean `jitter`).
    jitter: f64,
    /// Keep order: a datagram never arrives before one sent earlier.
    in_order: bool,
    duplicate: f64,
    /// No datagram gets through in [from, to).
    blackout: Option<(f64, f64)>,
}

/// Arrival times of one datagram sent at `t` (none if lost, two if duplicated).
fn arrivals(rng: &mut ChaCha8Rng, i: &Impair, last: &mut f64, t: f64) -> Vec<f64> {
    if i.blackout.is_some_and(|(a, b)| (a..b).contains(&t)) || rng.random_bool(i.loss) {
        return Vec::new();
    }
    let mut at = t + i.delay + if i.jitter > 0.0 { rng.random_range(0.0..2.0 * i.jitter) } else { 0.0 };
    if i.in_order {
        at = at.max(*last);
        *last = at;
    }
    let mut out = vec![at];
    if rng.random_bool(i.duplicate) {
        out.push(at + rng.random_range(0.0..0.02));
    }
    out
}

/// The RRC arm upright and a box whose top is 30 cm below the tool tip.
fn scene() -> Database {
    standoff_tests::rrc_over_box("box")
}

#[derive(Debug, Default)]
struct Outcome {
    /// The mean commanded joint velocity after 0.5 s, summed over the
    /// joints: |q_end − q_0|₁ / Δt of the commands the bridge sent (rad/s).
    commanded_speed: f64,
    /// The least box clearance on the unit's joints (m), and when.
    least: f64,
    least_at: f64,
    /// The largest joint speed over its limit.
    speed_ratio: f64,
    refusals: u64,
    watchdog_trips: u64,
    answered: u64,
    /// The tool's displacement over the run (m).
    moved: f64,
}

/// Teleop at `v` (m/s) for `secs`, through the two directions.
fn run(seed: u64, up: Impair, down: Impair, v: Vec3, secs: f64) -> Outcome {
    run_turning(seed, up, down, v, 0.0, secs, None)
}

/// [`run`], the operator turning the arm angle at `phi_rate` (rad/s) too;
/// with `stall = Some((every, length))` the unit's host stalls for
/// `length` s every `every` s from the start: the unit (arm and servo
/// together) serves no period, takes no command and sends no status, and
/// stamps its statuses with the host's clock, as a driver does.
fn run_turning(
    seed: u64,
    up: Impair,
    down: Impair,
    v: Vec3,
    phi_rate: f64,
    secs: f64,
    stall: Option<(f64, f64)>,
) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let db = scene();
    let model = db.arms[0].model.clone();
    let q0 = db.arms[0].pose.q;
    let mut oracle = db.clone();
    let mut det = Detector::new(&oracle);
    let mut config = CycleConfig::default();
    config.max_arm_angle_rate = config.max_arm_angle_rate.max(phi_rate);
    let mut cycle = Cycle::new(db, config).unwrap();
    let mut unit = ArmUnit::new(model.clone(), q0, UnitParams::default());
    // Datagrams in flight: arrival time (ns) → payload, ordered.
    let mut to_bridge: BTreeMap<(u64, u64), ServoStatus> = BTreeMap::new();
    let mut to_unit: BTreeMap<(u64, u64), ServoCommand> = BTreeMap::new();
    let (mut last_up, mut last_down, mut n) = (0.0, 0.0, 0u64);
    let ns = |t: f64| (t * 1e9).round() as u64;
    let mut status = ServoStatus::default();
    let mut answered: Option<i64> = None;
    let mut out = Outcome { least: f64::INFINITY, ..Default::default() };
    let mut last_cmd: Option<JointVector> = None;
    let mut first_cmd: Option<(f64, JointVector)> = None;
    let mut last_t = 0.0;
    let t_start = cycle.db.arms[0].pose.t;
    let steps = (secs / DT).round() as usize;
    let mut served = 0i64;
    for k in 0..steps {
        let t = k as f64 * DT;
        // The bridge: everything that arrived by now, in arrival order.
        while let Some((&key, _)) = to_bridge.first_key_value() {
            if key.0 > ns(t) {
                break;
            }
            let s = to_bridge.remove(&key).unwrap();
            let at = key.0 as f64 * 1e-9;
            if answered.is_some_and(|a| s.sequence <= a) {
                continue;
            }
            answered = Some(s.sequence);
            // The operator: a rate command every 10 ms of arrival time.
            cycle.on_teleop(&TeleopCommand { arm_angle: phi_rate, ..rate(v) }, at).unwrap();
            let cmd = standoff_tests::answer(&mut cycle, &s, at).unwrap().clone();
            out.answered += 1;
            if cmd.mode == ServoCommand::MODE_POSITION {
                let q = JointVector::from_iterator(cmd.position.iter().copied());
                // The mean commanded joint velocity after the start-up.
                if at >= 0.5 && first_cmd.is_none() {
                    first_cmd = Some((at, q));
                }
                last_cmd = Some(q);
                last_t = at;
            }
            for a in arrivals(&mut rng, &down, &mut last_down, at) {
                n += 1;
                to_unit.insert((ns(a), n), cmd.clone());
            }
        }
        if stall.is_some_and(|(every, length)| (t - 0.01) % every < length && t >= 0.01) {
            continue;
        }
        // The unit: the commands that arrived during the last period, in order.
        while let Some((&key, _)) = to_unit.first_key_value() {
            if key.0 > ns(t) {
                break;
            }
            let c = to_unit.remove(&key).unwrap();
            // A stale one (duplicate, reordered) is dropped, not refused.
            if let Err(e) = unit.command(&c, DT)
                && std::env::var_os("LINK_REFUSALS").is_some()
            {
                eprintln!("t {t:.4} seq {} refused: {e}", c.sequence);
            }
        }
        unit.step(DT);
        for i in 0..N_JOINTS {
            out.speed_ratio = out.speed_ratio.max(unit.qd[i].abs() / model.v_max[i]);
        }
        oracle.set_joints(0, &unit.q).unwrap();
        if let Some(p) = det.detect(&oracle, 0).within.iter().find(|p| p.category == Category::ArmVehicle)
            && p.distance < out.least
        {
            out.least = p.distance;
            out.least_at = t;
        }
        // `LINK_TRACE=1` prints the loop every 50 ms.
        if std::env::var_os("LINK_TRACE").is_some() && k % 20 == 0 {
            let d = det
                .report()
                .within
                .iter()
                .find(|p| p.category == Category::ArmVehicle)
                .map_or(f64::NAN, |p| p.distance);
            let o = &cycle.outcome;
            let base = oracle.arms[0].base;
            let qz = last_cmd.map_or(f64::NAN, |q| controller::kinematics::forward(&model, &base, &q).t.z);
            eprint!("qcmd z {qz:.3} ");
            eprintln!(
                "t {t:.2} d {:.3} state {:?} guard {} ref z {:.3} cmd z {:.3} tip z {:.3} maxqd {:.2} rot err {:.3} ref rot err {:.3} phi ref {:.3} phi {:.3}",
                d,
                unit.state,
                o.guard.acted,
                o.reference.map_or(f64::NAN, |r| r.position.z),
                o.commanded.map_or(f64::NAN, |r| r.position.z),
                oracle.arms[0].pose.t.z,
                (0..N_JOINTS).map(|i| unit.qd[i].abs() / model.v_max[i]).fold(0.0, f64::max),
                o.commanded.map_or(f64::NAN, |c| controller::so3::log(
                    &(c.rotation * oracle.arms[0].pose.rotation().transpose())
                )
                .norm()),
                o.reference.map_or(f64::NAN, |c| controller::so3::log(
                    &(c.rotation * oracle.arms[0].pose.rotation().transpose())
                )
                .norm()),
                o.reference.map_or(f64::NAN, |c| c.phi),
                oracle.arms[0]
                    .pose
                    .arm_angle(&(oracle.arms[0].base.rotation * model.arm_angle_reference))
                    .phi,
            );
        }
        unit.status((t * 1e6).round() as i64, served, &mut status);
        served += 1;
        for a in arrivals(&mut rng, &up, &mut last_up, t) {
            n += 1;
            to_bridge.insert((ns(a), n), status.clone());
        }
    }
    out.commanded_speed = match (first_cmd, last_cmd) {
        (Some((t0, a)), Some(b)) if last_t > t0 => (b - a).abs().sum() / (last_t - t0),
        _ => 0.0,
    };
    out.refusals = unit.counts.refused;
    out.watchdog_trips = unit.counts.watchdog_trips;
    out.moved = (oracle.arms[0].pose.t - t_start).norm();
    out
}

fn rate(v: Vec3) -> TeleopCommand {
    TeleopCommand {
        enable: true,
        mode: TeleopCommand::MODE_RATE,
        tool: [v.x, v.y, v.z, 0.0, 0.0, 0.0],
        ..Default::default()
    }
}

/// Sideways, clear of the box.
const SIDE: Vec3 = Vec3::new(0.0, 0.05, 0.0);

#[test]
fn jitter_on_the_link_does_not_change_the_motion_a_cycle_commands() {
    let clean = run(1, Impair::default(), Impair::default(), SIDE, 2.0);
    for (what, in_order) in [("5 ± 5 ms jitter, in order", true), ("5 ± 5 ms jitter, reordering", false)] {
        let j = Impair { jitter: 0.005, in_order, ..Impair::default() };
        let o = run(2, j, j, SIDE, 2.0);
        let ratio = o.commanded_speed / clean.commanded_speed;
        eprintln!(
            "{what}: commanded joint speed {:.4} vs {:.4} rad/s without ({:.3}×), tool moved {:.3} vs {:.3} m, {} answered, {} refusals",
            o.commanded_speed, clean.commanded_speed, ratio, o.moved, clean.moved, o.answered, o.refusals
        );
        assert!((0.95..=1.05).contains(&ratio), "{what}: {ratio}");
        assert_eq!(o.refusals, 0, "{what}");
    }
}

#[test]
fn loss_and_duplicates_cost_no_motion_and_no_refusal() {
    let clean = run(3, Impair::default(), Impair::default(), SIDE, 2.0);
    for (what, i) in [
        ("10 % loss", Impair { loss: 0.1, ..Impair::default() }),
        ("30 % loss", Impair { loss: 0.3, ..Impair::default() }),
        ("20 % duplicates", Impair { duplicate: 0.2, jitter: 0.001, ..Impair::default() }),
    ] {
        let o = run(4, i, i, SIDE, 2.0);
        let ratio = o.moved / clean.moved;
        eprintln!(
            "{what}: tool moved {:.3} vs {:.3} m ({ratio:.3}×), {} refusals, {} watchdog trips",
            o.moved, clean.moved, o.refusals, o.watchdog_trips
        );
        assert!((0.95..=1.05).contains(&ratio), "{what}: {ratio}");
        assert_eq!(o.refusals, 0, "{what}");
    }
}

#[test]
fn a_command_outage_while_approaching_the_box_does_not_lurch_into_it_afterwards() {
    // Down toward the box at the rate cap; commands (only) black out for
    // 0.3 s and 3 s on the way. The unit's watchdog holds the arm; when
    // commands flow again the arm must not catch up into the stand-off.
    let down = Vec3::new(0.0, 0.0, -0.25);
    let o = run(5, Impair::default(), Impair::default(), down, 6.0);
    eprintln!("no outage: least clearance {:.2} cm", o.least * 100.0);
    for blackout in [0.3, 3.0] {
        let cut = Impair { blackout: Some((0.6, 0.6 + blackout)), ..Impair::default() };
        let o = run(5, Impair::default(), cut, down, 6.0);
        eprintln!(
            "commands out {blackout} s: least clearance {:.2} cm at {:.2} s, speed {:.2} of the limit, {} refusals, {} watchdog trips",
            o.least * 100.0,
            o.least_at,
            o.speed_ratio,
            o.refusals,
            o.watchdog_trips
        );
        assert!(o.least >= 0.10 - 0.005, "{blackout} s: {:.2} cm", o.least * 100.0);
        assert_eq!(o.refusals, 0);
        assert!(o.watchdog_trips >= 1, "the outage should have tripped the watchdog");
    }
}

/// Issue 28 item 5: the fault matrix's fast push (25 cm/s down onto the
/// box, the arm angle turning at 0.55 rad/s: joint 3 at 90 % of its speed
/// limit) with the statuses jittered 10 ± 10 ms and reordered, so that
/// the bridge answers under half of them. Each answered status moves the
/// joints by the unit time since the last one answered (up to 8 periods);
/// capped at two periods, as before, the arm fell behind its command
/// (the arm angle 0.1 rad behind, the tool 7 cm below it) and reached the
/// guard's floor: 5.22 cm of the 10 cm stand-off.
#[test]
fn statuses_jittered_and_reordered_under_a_fast_push_keep_the_stand_off() {
    let j = Impair { jitter: 0.010, in_order: false, ..Impair::default() };
    let clean =
        run_turning(7, Impair::default(), Impair::default(), Vec3::new(0.0, 0.0, -0.25), 0.55, 2.4, None);
    let o = run_turning(7, j, Impair::default(), Vec3::new(0.0, 0.0, -0.25), 0.55, 2.4, None);
    eprintln!(
        "least clearance {:.2} cm ({:.2} cm on a clean link), {} of {} statuses answered, joints at {:.2} of their limits, {} refusals",
        o.least * 100.0,
        clean.least * 100.0,
        o.answered,
        clean.answered,
        o.speed_ratio,
        o.refusals
    );
    assert!(o.answered * 2 < clean.answered, "the link must cost the bridge over half its statuses");
    assert!(o.least > 0.10 - 0.005, "least clearance {:.2} cm", o.least * 100.0);
    assert_eq!(o.refusals, 0);
}

/// A unit whose host stalls (30 ms every 0.3 s, as a loaded CI host held
/// the simulated unit up) under the fast push: each stall shows the bridge
/// one status step spanning 12 periods on the unit's clock. The bridge
/// learns the unit's period from such steps; taken whole, a few stalls
/// widened its period estimate, with it every joint step's allowance,
/// past the unit's 4 periods, and the unit refused commands as jumps (1
/// and 8 refused on CI). Now no step is refused and the stand-off holds.
#[test]
fn a_unit_whose_host_stalls_refuses_no_command() {
    let push = Vec3::new(0.0, 0.0, -0.25);
    let o = run_turning(8, Impair::default(), Impair::default(), push, 0.55, 2.4, Some((0.3, 0.03)));
    eprintln!(
        "unit stalled 30 ms every 0.3 s: {} refusals, least clearance {:.2} cm, joints at {:.2} of their limits",
        o.refusals,
        o.least * 100.0,
        o.speed_ratio
    );
    assert_eq!(o.refusals, 0);
    assert!(o.least > 0.10 - 0.005, "least clearance {:.2} cm", o.least * 100.0);
    assert!(
        o.speed_ratio > 0.8 && o.speed_ratio <= 1.0 + 1e-9,
        "joints at {:.2} of their limits",
        o.speed_ratio
    );
}

/// Issue 28 item 5: the same fast push with both directions jittered
/// 10 ± 10 ms and reordered, over 40 seeds; the goal d_r − 1 cm. The
/// unit then applies older commands than the bridge last sent and the
/// bridge answers under half the statuses, so joints meet their speed
/// limits in the bridge's configuration control. There a joint pressed
/// against its speed box used to be held while the other six solved all
/// seven task coordinates in least squares: the tool drifted 7 cm below
/// its command and reached the guard's floor (5.21 cm in 3 of 13 seeds).
/// Now the solve ends at the speed box, and the arm lags along its path.
/// And with 8 periods of motion allowed in one joint step (before), 11
/// commands were refused as jumps in 4 runs of 60.
#[test]
fn both_directions_jittered_and_reordered_under_a_fast_push_keep_the_stand_off() {
    let j = Impair { jitter: 0.010, in_order: false, ..Impair::default() };
    let (mut worst, mut refusals) = (f64::INFINITY, 0);
    for seed in 0..40 {
        let o = run_turning(seed, j, j, Vec3::new(0.0, 0.0, -0.25), 0.55, 2.4, None);
        worst = worst.min(o.least);
        refusals += o.refusals;
        assert!(o.speed_ratio <= 1.0 + 1e-9, "seed {seed}: joints at {:.3} of their limits", o.speed_ratio);
    }
    eprintln!("40 seeds: least clearance {:.2} cm, {refusals} commands refused", worst * 100.0);
    assert!(worst > 0.10 - 0.01, "least clearance {:.2} cm", worst * 100.0);
    assert_eq!(refusals, 0);
}
