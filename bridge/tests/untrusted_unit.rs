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
        for p in &detector.detect(&oracle_db, 0, &[]).within {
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
