//! Randomised episodes: the bridge's cycle and the simulated unit in
//! process, seeded. Each episode takes a shipped scene and one of its arms,
//! a random start clear of every floor, avoidance on or off, jittered
//! status arrivals, and a hostile operator who changes every quarter
//! second between rate teleop up to absurd rates, increments up to 1 m,
//! arm-angle rates, and trajectory goals anywhere in reach (inside
//! obstacles too). Judged on the unit's joints: no point of the arm nearer
//! any object than its floor − 2 mm, no refused command, no joint past its
//! limits.
//!
//! The ordinary suite runs `EPISODES_CI` (1 000); the full run is
//! `STANDOFF_EPISODES=10000 cargo test --release -p standoff-tests --test episodes -- --nocapture`
//! (figures in `docs/safety.md`). `STANDOFF_EPISODES_NO_GUARD=1` runs them
//! without the guard and the command shaping: the check then fails.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig};
use controller::N_JOINTS;
use controller::detection::Detector;
use controller::scene::Scene;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_arm::unit::{ArmUnit, UnitParams};
use standoff_lcm::types::{ServoStatus, TeleopCommand, TrajectoryCommand};

const DT: f64 = 0.0025;
const EPISODES_CI: u64 = 1000;
/// Each episode's length (s).
const SECONDS: f64 = 1.5;

#[derive(Debug, Default, Clone, Copy)]
struct Episode {
    /// The least margin to a floor on the unit's joints (m).
    least: f64,
    refusals: u64,
    limit_violations: u64,
    guard_cycles: u64,
    /// False when no clear start was found (skipped).
    ran: bool,
}

fn episode(seed: u64) -> Episode {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let scene = ["rrc-lab", "ranger", "rrc-cell", "iiwa-table", "panda-shelf"][rng.random_range(0..5)];
    let db = Scene::load(scene).unwrap().database;
    let arm = rng.random_range(0..db.arms.len());
    let mut config = CycleConfig { arm, ..CycleConfig::default() };
    config.avoidance.enabled = rng.random_bool(0.5);
    config.nullify_teleop = rng.random_bool(0.5);
    // `STANDOFF_EPISODES_NO_GUARD=1`: the same episodes unguarded and
    // unshaped, to see the check fail.
    if std::env::var_os("STANDOFF_EPISODES_NO_GUARD").is_some() {
        config.guard.enabled = false;
        config.max_increment = 10.0; // the most CycleConfig::validate takes: no limit at the arm's reach
        config.leash = 10.0;
    }
    let mut cycle = Cycle::new(db.clone(), config).unwrap();
    let model = db.arms[arm].model.clone();
    let mut oracle = db;
    let mut det = Detector::new(&oracle);
    let margin = |oracle: &controller::detection::Database, det: &mut Detector, cycle: &Cycle| {
        det.detect(oracle, arm)
            .within
            .iter()
            .map(|p| p.distance - cycle.guard().floor(p.object))
            .fold(f64::INFINITY, f64::min)
    };
    // A start clear of every floor by 1 cm.
    let q0 = standoff_tests::random_start(&mut rng, &model, 0.05, 200, |q| {
        oracle.set_joints(arm, q).unwrap();
        margin(&oracle, &mut det, &cycle) > 0.01
    });
    let Some(q0) = q0 else { return Episode::default() };
    cycle.db.set_joints(arm, &q0).unwrap();
    let mut unit = ArmUnit::new(model.clone(), q0, UnitParams::default());
    let mut out = Episode { least: f64::INFINITY, ran: true, ..Episode::default() };
    let mut status = ServoStatus::default();
    let steps = (SECONDS / DT) as usize;
    let mut teleop = TeleopCommand::default();
    for k in 0..steps {
        let t_true = k as f64 * DT;
        // Arrivals jittered by up to 2 ms, in order.
        let t = t_true + rng.random_range(0.0..0.002);
        if k % 100 == 0 {
            let dir: [f64; 7] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            match rng.random_range(0..4) {
                0 => {
                    let scale = [0.05, 0.25, 1.0, 1e3][rng.random_range(0..4)];
                    teleop = TeleopCommand {
                        enable: true,
                        mode: TeleopCommand::MODE_RATE,
                        tool: std::array::from_fn(|i| dir[i] * scale),
                        arm_angle: dir[6] * scale,
                        ..Default::default()
                    };
                }
                1 => {
                    let size = rng.random_range(0.0..1.0);
                    teleop = TeleopCommand {
                        enable: true,
                        mode: TeleopCommand::MODE_INCREMENT,
                        tool: std::array::from_fn(|i| dir[i] * size),
                        arm_angle: dir[6] * size,
                        ..Default::default()
                    };
                    cycle.on_teleop(&teleop, t).unwrap();
                    // Then held with no further increment.
                    teleop.tool = [0.0; 6];
                    teleop.arm_angle = 0.0;
                }
                2 => {
                    teleop = TeleopCommand::default();
                    if let Some(r) = cycle.outcome.reference {
                        let s = cycle.db.arms[arm].shoulder;
                        let goal = s + nalgebra::Vector3::new(dir[0], dir[1], dir[2]) * 1.2;
                        let rpy = controller::so3::to_rpy(&r.rotation);
                        let target = [goal.x, goal.y, goal.z, rpy[0], rpy[1], rpy[2], r.phi + dir[6]];
                        let c = TrajectoryCommand {
                            target,
                            speed: rng.random_range(0.1..=1.0),
                            ..Default::default()
                        };
                        let _ = cycle.on_trajectory(&c, t);
                    }
                }
                _ => {
                    teleop = TeleopCommand {
                        enable: true,
                        mode: TeleopCommand::MODE_RATE,
                        arm_angle: dir[6] * 2.0,
                        ..Default::default()
                    };
                }
            }
        }
        if teleop.enable && k % 4 == 0 {
            cycle.on_teleop(&teleop, t).unwrap();
        }
        unit.status((t_true * 1e6) as i64, k as i64, &mut status);
        let cmd = standoff_tests::answer(&mut cycle, &status, t).unwrap().clone();
        out.guard_cycles += u64::from(cycle.outcome.guard.acted);
        let _ = unit.command(&cmd, DT);
        unit.step(DT);
        for i in 0..N_JOINTS {
            if unit.q[i] < model.q_min[i] - 1e-9
                || unit.q[i] > model.q_max[i] + 1e-9
                || unit.qd[i].abs() > model.v_max[i] + 1e-9
            {
                out.limit_violations += 1;
            }
        }
        oracle.set_joints(arm, &unit.q).unwrap();
        out.least = out.least.min(margin(&oracle, &mut det, &cycle));
    }
    out.refusals = unit.counts.refused;
    out
}

#[test]
fn hostile_random_episodes_never_break_a_floor() {
    let n = std::env::var("STANDOFF_EPISODES").ok().and_then(|s| s.parse().ok()).unwrap_or(EPISODES_CI);
    let (mut ran, mut worst, mut worst_seed, mut guard) = (0u64, f64::INFINITY, 0u64, 0u64);
    let (mut refusals, mut limits, mut broken) = (0u64, 0u64, Vec::new());
    for seed in 0..n {
        let e = episode(seed);
        if !e.ran {
            continue;
        }
        ran += 1;
        guard += e.guard_cycles;
        refusals += e.refusals;
        limits += e.limit_violations;
        if e.least < worst {
            worst = e.least;
            worst_seed = seed;
        }
        if e.least < -0.002 {
            broken.push((seed, e.least));
        }
    }
    eprintln!(
        "{ran} episodes of {n} ran ({SECONDS} s each): worst margin to a floor {:+.2} cm (seed {worst_seed}); floors broken {}; refusals {refusals}; limit violations {limits}; guard cut {guard} cycles",
        worst * 100.0,
        broken.len()
    );
    assert!(ran * 2 > n, "too few clear starts: {ran} of {n}");
    assert!(broken.is_empty(), "floors broken (seed, margin): {broken:?}");
    assert_eq!(refusals, 0);
    assert_eq!(limits, 0);
}
