//! Nothing the unit says is trusted (issue 29 item 1): a property test of
//! every unit adapter together with the cycle's last check. A simulated arm
//! that follows any setpoint it is sent (no jump check of its own, as a
//! hostile peer) answers with statuses whose applied-command echo, clock,
//! numbering and state are random lies a good part of the time, and now
//! and then it sticks (takes no command for a while) while claiming that
//! it applied our latest; an operator pushes at the rate limits in random
//! directions. Every command
//! the adapter writes is decoded from its bytes and judged from the unit's
//! own measured joints:
//! - no joint leads its measured value by more than the unit can lag
//!   (`protocol::MAX_LAG` at the speed limit) plus the periods a step may
//!   span from the applied setpoint (3, and one for each of up to 16
//!   unapplied commands): the bound `Cycle::answer` enforces;
//! - the guard's check from there passes (`Guard::clear_path`, by a guard
//!   of its own on a database at the measured joints);
//! - and the arm itself, stepped through every period, never comes nearer
//!   an obstacle than its floor less the servo error.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig};
use bridge::protocol::{ArmStatus, MAX_LAG, UnitProtocol, drake_iiwa::DrakeIiwa, standoff::Standoff};
use controller::JointVector;
use controller::detection::{Database, Detector};
use controller::guard::{Guard, GuardParams};
use controller::scene::Scene;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_arm::unit::{ArmUnit, UnitParams};
use standoff_lcm::codec::LcmType;
use standoff_lcm::types::{IiwaCommand, IiwaStatus, ServoCommand, ServoStatus, TeleopCommand};

/// Which protocol the unit speaks.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Standoff,
    DrakeIiwa,
}

/// What one randomised run saw.
#[derive(Debug, Default)]
struct Seen {
    commands: usize,
    /// The largest lead over the measured joints, as a fraction of the bound.
    lead: f64,
    /// Commands whose path from the measured joints the oracle guard refused.
    off_path: usize,
    /// The least margin d − d_f of the arm itself (m).
    least_margin: f64,
    lies: usize,
    /// Stretches in which the unit took no command and claimed our latest.
    stuck: usize,
}

/// One run of `cycles` statuses of `kind` on `scene`, lying with
/// probability `lie`.
fn run(kind: Kind, scene: &str, seed: u64, cycles: usize, lie: f64) -> Seen {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let db: Database = Scene::load(scene).unwrap().database;
    let model = db.arms[0].model.clone();
    let q0 = db.arms[0].pose.q;
    let period = if kind == Kind::DrakeIiwa { 0.005 } else { 0.0025 };
    let mut unit = ArmUnit::new(
        model.clone(),
        q0,
        UnitParams { jump_periods: 1e9, watchdog: false, ..UnitParams::default() },
    );
    let mut adapter: Box<dyn UnitProtocol> = match kind {
        Kind::Standoff => Box::new(Standoff::default()),
        Kind::DrakeIiwa => Box::new(DrakeIiwa::new(&model)),
    };
    let mut cycle =
        Cycle::new(db.clone(), CycleConfig { limit_margin: adapter.limit_margin(), ..Default::default() })
            .unwrap();
    let mut oracle_db = db.clone();
    let oracle = Guard::new(&oracle_db, 0, None, GuardParams::default()).unwrap();
    let mut detector = Detector::new(&oracle_db);
    let floors: Vec<f64> = (0..oracle_db.objects.len()).map(|i| oracle.floor(i)).collect();
    let mut seen = Seen { least_margin: f64::INFINITY, ..Default::default() };
    let (mut arm, mut wire, mut out) = (ArmStatus::default(), Vec::new(), Vec::new());
    let mut sent: Vec<JointVector> = Vec::new();
    let (mut st, mut iiwa) = (ServoStatus::default(), IiwaStatus::default());
    let mut utime: i64 = 1_000_000;
    let mut seq: i64 = 0;
    let mut teleop = TeleopCommand { enable: true, ..Default::default() };
    // Our latest command (its sequence and position), and how long the unit stays stuck.
    let mut latest: Option<(i64, JointVector)> = None;
    let mut stuck = 0usize;
    for k in 0..cycles {
        if stuck == 0 && rng.random_bool(0.003) {
            stuck = rng.random_range(100..400);
            seen.stuck += 1;
        }
        stuck = stuck.saturating_sub(1);
        let t = k as f64 * period;
        // The operator: a new direction at the rate limits now and then.
        if k % 200 == 0 {
            let d: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            teleop.tool = [d[0] * 0.25, d[1] * 0.25, d[2] * 0.25, 0.0, 0.0, rng.random_range(-0.5..0.5)];
            teleop.arm_angle = rng.random_range(-0.5..0.5);
        }
        if k % 8 == 0 {
            teleop.utime = k as i64;
            cycle.on_teleop(&teleop, t).unwrap();
        }
        // The unit's clock and numbering, lying now and then.
        let lying = rng.random_bool(lie);
        seen.lies += usize::from(lying);
        // A repeated time, a step back, or one status whose clock leaps
        // 10 s ahead (the next ones are on the good clock again).
        let (step, leap) = match (lying, rng.random_range(0..6)) {
            (true, 0) => (0, 0),
            (true, 1) => (-20_000, 0),
            (true, 2) => ((period * 1e6) as i64, 10_000_000),
            _ => ((period * 1e6) as i64, 0),
        };
        utime += step;
        seq += if lying && rng.random_bool(0.3) { rng.random_range(-3..40) } else { 1 };
        wire.clear();
        match kind {
            Kind::Standoff => {
                unit.status(utime + leap, seq, &mut st);
                if lying {
                    // Claims to have applied a command it did not, any state.
                    st.command_sequence = match rng.random_range(0..3) {
                        0 => st.command_sequence + rng.random_range(1..30),
                        1 => rng.random_range(-1..(sent.len() as i64 + 5)),
                        _ => st.command_sequence,
                    };
                    if rng.random_bool(0.3) {
                        st.state = ServoStatus::STATE_SERVOING;
                    }
                }
                if let Some((n, _)) = latest.filter(|_| stuck > 0) {
                    st.command_sequence = n;
                    st.state = ServoStatus::STATE_SERVOING;
                }
                st.encode(&mut wire);
            }
            Kind::DrakeIiwa => {
                let v = |x: &JointVector| x.iter().copied().collect::<Vec<f64>>();
                let mut echo = *unit.setpoint();
                if lying {
                    match rng.random_range(0..4) {
                        0 => echo[rng.random_range(0..7)] += rng.random_range(-1.5..1.5),
                        1 if !sent.is_empty() => echo = sent[rng.random_range(0..sent.len())],
                        2 => echo = unit.q,
                        _ => echo[rng.random_range(0..7)] += rng.random_range(-0.2..0.2),
                    }
                }
                if let Some((_, q)) = latest.filter(|_| stuck > 0) {
                    echo = q;
                }
                iiwa.utime = utime + leap;
                iiwa.joint_position_measured = v(&unit.q);
                iiwa.joint_velocity_estimated = v(&unit.qd);
                iiwa.joint_position_commanded = v(&echo);
                iiwa.joint_position_ipo = v(&echo);
                iiwa.joint_torque_measured = vec![0.0; 7];
                iiwa.joint_torque_commanded = vec![0.0; 7];
                iiwa.joint_torque_external = vec![0.0; 7];
                iiwa.encode(&mut wire);
            }
        }
        let q_m = unit.q;
        if adapter.read(&wire, t, &mut arm).is_ok()
            && let Ok(true) = cycle.answer(adapter.as_mut(), &arm, t, &mut out)
        {
            let (hold, position) = match kind {
                Kind::Standoff => {
                    let mut c = ServoCommand::default();
                    c.decode_into(&out).unwrap();
                    let q = JointVector::from_iterator(c.position.iter().copied());
                    latest = Some((c.sequence, q));
                    if stuck == 0 {
                        let _ = unit.command(&c, period);
                    }
                    (c.mode == ServoCommand::MODE_HOLD, q)
                }
                Kind::DrakeIiwa => {
                    let mut c = IiwaCommand::default();
                    c.decode_into(&out).unwrap();
                    let q = JointVector::from_iterator(c.joint_position.iter().copied());
                    latest = Some((k as i64, q));
                    if stuck == 0 {
                        seq_command(&mut unit, &q, k, period);
                    }
                    (false, q)
                }
            };
            if !hold {
                seen.commands += 1;
                sent.push(position);
                for i in 0..7 {
                    let bound = model.v_max[i] * (MAX_LAG + 19.0 * period);
                    seen.lead = seen.lead.max((position[i] - q_m[i]).abs() / bound);
                }
                oracle_db.set_joints(0, &q_m).unwrap();
                if !oracle.clear_path(&oracle_db, &q_m, &position, None) {
                    seen.off_path += 1;
                }
            }
        }
        unit.step(period);
        // The arm itself against every floor.
        oracle_db.set_joints(0, &unit.q).unwrap();
        for p in &detector.detect(&oracle_db, 0).within {
            if p.category != controller::detection::Category::SelfCollision {
                seen.least_margin = seen.least_margin.min(p.distance - floors[p.object]);
            }
        }
    }
    seen
}

/// A drake-iiwa command to the simulated unit, as the driver takes it.
fn seq_command(unit: &mut ArmUnit, q: &JointVector, k: usize, dt: f64) {
    let c = ServoCommand {
        sequence: k as i64 + 1,
        mode: ServoCommand::MODE_POSITION,
        position: q.iter().copied().collect(),
        ..Default::default()
    };
    let _ = unit.command(&c, dt);
}

fn judge(kind: Kind, scene: &str) {
    let (mut commands, mut stuck) = (0, 0);
    for seed in 0..24 {
        let s = run(kind, scene, seed, 2_500, 0.3);
        eprintln!("{kind:?} on {scene}, seed {seed}: {s:?}");
        commands += s.commands;
        assert!(s.lead <= 1.0, "{kind:?} seed {seed}: a command led the arm by {:.2} of the bound", s.lead);
        assert_eq!(s.off_path, 0, "{kind:?} seed {seed}: commands whose path from the arm enters a floor");
        let e = GuardParams::default().servo_error;
        assert!(
            s.least_margin >= -e,
            "{kind:?} seed {seed}: the arm {:.4} m inside a floor",
            -s.least_margin
        );
        assert!(s.lies > 500);
        stuck += s.stuck;
    }
    assert!(commands > 10_000, "only {commands} commands were sent: the runs held the arm throughout");
    assert!(stuck > 20, "the unit stuck only {stuck} times");
}

#[test]
fn drake_iiwa_commands_never_lead_the_measured_joints_whatever_the_echo() {
    judge(Kind::DrakeIiwa, "iiwa-table");
}

#[test]
fn standoff_commands_never_lead_the_measured_joints_whatever_the_unit_claims() {
    judge(Kind::Standoff, "rrc-lab");
}

/// Drake's iiwa driver over a link that reorders both ways, in process:
/// each period the driver latches the command that *arrived* last (not
/// the newest by number) and its servo follows that setpoint; statuses
/// and commands are each delayed 0–`jitter` s at random, so they overtake
/// each other. An operator swings the elbow at 1.5 rad/s to and fro while
/// pushing the tool. Returns the largest move of the driver's setpoint in
/// one period, as a fraction of a period at the speed limits, and how many
/// commands the driver applied. With `honour_late` false the statuses'
/// `late_commands` is zeroed before the cycle reads them (the rule planted
/// out).
fn latching_driver_over_a_reordering_link(seed: u64, jitter: f64, honour_late: bool) -> (f64, usize) {
    latching_driver(seed, jitter, honour_late, false)
}

/// [`latching_driver_over_a_reordering_link`]; with `echo_dropouts`, one
/// status in 50 echoes a position that is not ours (the echo lost for a
/// moment while the driver holds our command).
fn latching_driver(seed: u64, jitter: f64, honour_late: bool, echo_dropouts: bool) -> (f64, usize) {
    use std::collections::BTreeMap;
    const T: f64 = 0.005;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let db: Database = Scene::load("iiwa-table").unwrap().database;
    let model = db.arms[0].model.clone();
    let mut unit = ArmUnit::new(
        model.clone(),
        db.arms[0].pose.q,
        UnitParams { jump_periods: 1e9, watchdog: false, ..UnitParams::default() },
    );
    let mut adapter = DrakeIiwa::new(&model);
    let config = CycleConfig {
        limit_margin: adapter.limit_margin(),
        step_from_every_held: adapter.step_from_every_held(),
        max_arm_angle_rate: 1.5,
        ..Default::default()
    };
    let mut cycle = Cycle::new(db, config).unwrap();
    // In flight, by arrival time (ns, then a tie-breaker): statuses to the
    // bridge, commands to the driver.
    let mut up: BTreeMap<(u64, u64), Vec<u8>> = BTreeMap::new();
    let mut down: BTreeMap<(u64, u64), JointVector> = BTreeMap::new();
    let (mut arm, mut out, mut iiwa) = (ArmStatus::default(), Vec::new(), IiwaStatus::default());
    let mut teleop = TeleopCommand { enable: true, ..Default::default() };
    let mut setpoint = unit.q;
    let (mut fastest, mut applied, mut n) = (0.0f64, 0usize, 0u64);
    let delay = |rng: &mut ChaCha8Rng| (rng.random_range(0.0..jitter) * 1e9) as u64;
    for k in 0..2_400u64 {
        let now = k * 5_000_000;
        // The driver's period: the last command to arrive since the last
        // period is its setpoint.
        let mut latest = None;
        while let Some((&key, _)) = down.first_key_value() {
            if key.0 > now {
                break;
            }
            latest = down.remove(&key);
        }
        if let Some(q) = latest {
            applied += 1;
            for i in 0..7 {
                let f = (q[i] - setpoint[i]).abs() / (model.v_max[i] * T);
                fastest = fastest.max(f);
            }
            setpoint = q;
            seq_command(&mut unit, &q, k as usize, T);
        }
        unit.step(T);
        // Its status, on its way.
        let v = |x: &JointVector| x.iter().copied().collect::<Vec<f64>>();
        iiwa.utime = 1_000_000 + (k as i64) * 5000;
        iiwa.joint_position_measured = v(&unit.q);
        iiwa.joint_velocity_estimated = v(&unit.qd);
        let mut echo = setpoint;
        if echo_dropouts && k % 50 == 25 {
            echo[0] += 0.3;
        }
        iiwa.joint_position_commanded = v(&echo);
        iiwa.joint_position_ipo = v(&setpoint);
        iiwa.joint_torque_measured = vec![0.0; 7];
        iiwa.joint_torque_commanded = vec![0.0; 7];
        iiwa.joint_torque_external = vec![0.0; 7];
        let mut wire = Vec::new();
        iiwa.encode(&mut wire);
        n += 1;
        up.insert((now + delay(&mut rng), n), wire);
        // The bridge, on every status that has arrived by the next period.
        while let Some((&key, _)) = up.first_key_value() {
            if key.0 > now + 5_000_000 {
                break;
            }
            let wire = up.remove(&key).unwrap();
            let t = key.0 as f64 * 1e-9;
            // The operator: the elbow to and fro, the tool pushed.
            let swing = if ((t / 1.5) as u64).is_multiple_of(2) { 1.5 } else { -1.5 };
            teleop.tool = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0];
            teleop.arm_angle = swing;
            teleop.utime = (t * 1e6) as i64;
            cycle.on_teleop(&teleop, t).unwrap();
            if adapter.read(&wire, t, &mut arm).is_err() {
                continue;
            }
            if !honour_late {
                arm.late_commands = 0;
            }
            if let Ok(true) = cycle.answer(&mut adapter, &arm, t, &mut out) {
                let mut c = IiwaCommand::default();
                c.decode_into(&out).unwrap();
                n += 1;
                down.insert(
                    (key.0 + delay(&mut rng), n),
                    JointVector::from_iterator(c.joint_position.iter().copied()),
                );
            }
        }
    }
    (fastest, applied)
}

/// Issue 29 item 2: a drake-iiwa command never moves the driver's setpoint
/// more than a period of motion, whatever arrives together or late. Over a
/// link that reorders 0–10 ms each way, the bridge sees the reordering
/// (statuses older than one taken, echoes of an older command after a
/// newer one) and keeps each command within a period of motion of the
/// older ones the link may still deliver too; with that planted out the
/// same runs move the setpoint up to about two periods' worth in one.
#[test]
fn a_latching_driver_over_a_reordering_link_never_moves_more_than_a_period_of_motion_a_period() {
    let (mut worst, mut worst_planted, mut applied) = (0.0f64, 0.0f64, 0);
    for seed in 0..6 {
        let (f, a) = latching_driver_over_a_reordering_link(seed, 0.010, true);
        let (p, _) = latching_driver_over_a_reordering_link(seed, 0.010, false);
        eprintln!(
            "seed {seed}: {f:.4} of a period's motion in one ({a} commands applied); planted out {p:.4}"
        );
        worst = worst.max(f);
        worst_planted = worst_planted.max(p);
        applied += a;
        assert!(f <= 1.0 + 1e-9, "seed {seed}: the driver's setpoint moved {f:.4} periods of motion in one");
    }
    assert!(applied > 6 * 1000, "only {applied} commands applied: the runs held the arm");
    assert!(worst > 0.5, "the setpoint never moved fast ({worst:.3}): the check is idle");
    assert!(
        worst_planted > 1.2,
        "with late_commands ignored the worst was {worst_planted:.3}: the case is too easy"
    );
}

/// The echo lost for one status in 50 while the arm swings (the driver
/// still holding our command): the status is READY, and the bridge says
/// nothing rather than command from the measured pose, which would step
/// the driver's setpoint back by the servo's lag. The setpoint still moves
/// at most a period of motion a period, over a link that reorders too.
#[test]
fn a_lost_echo_does_not_step_the_drivers_setpoint_back() {
    for seed in 0..4 {
        let (f, applied) = latching_driver(seed, 0.010, true, true);
        eprintln!(
            "seed {seed}: {f:.4} of a period's motion in one with echo dropouts ({applied} commands applied)"
        );
        assert!(applied > 1000, "seed {seed}: only {applied} commands applied");
        assert!(f <= 1.0 + 1e-9, "seed {seed}: the driver's setpoint moved {f:.4} periods of motion in one");
    }
}
