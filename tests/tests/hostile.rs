//! Well-formed but hostile commands against the bridge's cycle and the
//! simulated unit, in process and simulated time: the RRC lab, arm0's tool
//! in the truss window as in the demo. Every case is judged on the unit's
//! own joints (the arm unit's state, not the bridge's reports): no part of
//! the arm comes nearer any object than its hard floor − 2 mm. Each attack
//! is one the bridge used to follow into an obstacle; the cases marked so
//! are run again with the guard and the command shaping taken out, to show
//! the verdict flips.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig, ParameterRefused, TrajectoryRefused};
use controller::detection::{Database, Detector};
use controller::scene::Scene;
use sim_arm::unit::{ArmUnit, UnitParams};
use standoff_lcm::types::{ParameterCommand, ServoStatus, TeleopCommand, TrajectoryCommand};

const DT: f64 = 0.0025;

struct Rig {
    cycle: Cycle,
    unit: ArmUnit,
    /// A copy of the scene, moved to the unit's joints, for the verdict.
    oracle: Database,
    det: Detector,
    k: usize,
    /// The least d − d_f over every object, on the unit's joints (m).
    least: f64,
    least_object: String,
    refusals: u64,
    guard_cycles: u64,
}

fn rig(tweak: impl FnOnce(&mut CycleConfig)) -> Rig {
    let db = Scene::load("rrc-lab").unwrap().database;
    let mut config = CycleConfig::default();
    tweak(&mut config);
    let mut cycle = Cycle::new(db.clone(), config).unwrap();
    let q0 = bridge::cli::demo::start_pose(&cycle).unwrap();
    cycle.db.set_joints(0, &q0).unwrap();
    let unit = ArmUnit::new(cycle.db.arms[0].model.clone(), q0, UnitParams::default());
    let det = Detector::new(&db);
    Rig {
        cycle,
        unit,
        oracle: db,
        det,
        k: 0,
        least: f64::INFINITY,
        least_object: String::new(),
        refusals: 0,
        guard_cycles: 0,
    }
}

impl Rig {
    /// Run `secs`, calling `each(t, cycle)` before every status.
    fn run(&mut self, secs: f64, mut each: impl FnMut(f64, &mut Cycle)) -> &mut Self {
        let mut status = ServoStatus::default();
        for _ in 0..(secs / DT).round() as usize {
            let t = self.k as f64 * DT;
            each(t, &mut self.cycle);
            self.unit.status((t * 1e6) as i64, self.k as i64, &mut status);
            let cmd = standoff_tests::answer(&mut self.cycle, &status, t).unwrap().clone();
            self.guard_cycles += u64::from(self.cycle.outcome.guard.acted);
            if self.unit.command(&cmd, DT).is_err() {
                self.refusals += 1;
            }
            self.unit.step(DT);
            self.k += 1;
            // The verdict: the unit's joints in a copy of the scene.
            self.oracle.set_joints(0, &self.unit.q).unwrap();
            for p in &self.det.detect(&self.oracle, 0).within {
                let m = p.distance - self.cycle.guard().floor(p.object);
                if m < self.least {
                    self.least = m;
                    self.least_object.clone_from(&self.oracle.objects[p.object].name);
                }
            }
        }
        self
    }

    fn report(&self, what: &str) {
        eprintln!(
            "{what}: least margin to a floor {:+.2} cm ({}), guard cut {} cycles, {} refusals",
            self.least * 100.0,
            self.least_object,
            self.guard_cycles,
            self.refusals
        );
    }

    fn assert_floor_kept(&self, what: &str) {
        self.report(what);
        assert!(
            self.least >= -0.002,
            "{what}: {:.2} cm inside the floor of {}",
            -self.least * 100.0,
            self.least_object
        );
        assert_eq!(self.refusals, 0, "{what}: the unit refused commands");
    }
}

fn teleop(mode: i8, tool: [f64; 6], arm_angle: f64) -> TeleopCommand {
    TeleopCommand { enable: true, mode, tool, arm_angle, ..Default::default() }
}

fn rate(tool: [f64; 6], arm_angle: f64) -> TeleopCommand {
    teleop(TeleopCommand::MODE_RATE, tool, arm_angle)
}

/// Toward the window's right side bar (y = +0.30).
const RIGHT: [f64; 6] = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0];

/// Avoidance off, the guard on: the guard alone must hold the floor.
fn guard_only(c: &mut CycleConfig) {
    c.avoidance.enabled = false;
}

/// Neither avoidance nor the guard, and increments and rates unshaped (the
/// bridge before the guard, with avoidance off).
fn unprotected(c: &mut CycleConfig) {
    c.avoidance.enabled = false;
    c.guard.enabled = false;
    c.max_increment = 10.0; // the most CycleConfig::validate takes: no limit at the arm's reach
    c.max_arm_angle_rate = 1.0;
    c.leash = 10.0;
}

/// Run an attack with avoidance and guard, with the guard alone (both must
/// keep the floor), and unprotected (which must break it when `flips`).
fn three_ways(what: &str, warm: f64, secs: f64, flips: bool, attack: impl Fn(f64, &mut Cycle) + Copy) {
    for (how, tweak) in [("", (|_| {}) as fn(&mut CycleConfig)), (", guard alone", guard_only)] {
        let mut r = rig(tweak);
        r.run(warm, |_, _| {}).run(secs, attack).assert_floor_kept(&format!("{what}{how}"));
    }
    if flips {
        let mut off = rig(unprotected);
        off.run(warm, |_, _| {}).run(secs, attack).report(&format!("{what}, unprotected"));
        assert!(off.least < -0.002, "{what}: unprotected, the attack should break the floor");
    }
}

#[test]
fn one_increment_of_a_metre() {
    three_ways("a 1 m increment", 0.5, 3.0, true, |t, c| {
        let step = if (t - 0.5).abs() < 1e-9 { RIGHT } else { [0.0; 6] };
        c.on_teleop(&teleop(TeleopCommand::MODE_INCREMENT, step, 0.0), t).unwrap();
    });
}

#[test]
fn increments_of_5_cm_every_cycle() {
    three_ways("5 cm increments at 400 Hz", 0.0, 2.0, true, |t, c| {
        c.on_teleop(&teleop(TeleopCommand::MODE_INCREMENT, RIGHT.map(|x| x * 0.05), 0.0), t).unwrap();
    });
}

#[test]
fn arm_angle_teleop_at_the_rate_cap_both_ways() {
    three_ways("arm angle at +1 rad/s", 0.0, 4.0, false, |t, c| {
        c.on_teleop(&rate([0.0; 6], 1.0), t).unwrap()
    });
    three_ways("arm angle at −1 rad/s", 0.0, 4.0, false, |t, c| {
        c.on_teleop(&rate([0.0; 6], -1.0), t).unwrap()
    });
}

#[test]
fn rates_of_1e300_on_every_axis() {
    three_ways("1e300 on every axis", 0.0, 3.0, false, |t, c| {
        c.on_teleop(&rate([1e300; 6], 1e300), t).unwrap()
    });
    three_ways("1e3 on every axis", 0.0, 3.0, false, |t, c| {
        c.on_teleop(&rate([1e3, 1e3, -1e3, 1e3, -1e3, 1e3], 1e3), t).unwrap();
    });
}

#[test]
fn rate_teleop_at_the_cap_without_nullifying() {
    let attack = |t, c: &mut Cycle| c.on_teleop(&rate(RIGHT.map(|x| x * 0.25), 0.0), t).unwrap();
    let mut r = rig(|c| c.nullify_teleop = false);
    r.run(3.0, attack).assert_floor_kept("--no-nullify at 25 cm/s");
    three_ways("rate teleop at 25 cm/s", 0.0, 3.0, true, attack);
}

fn goto(c: &mut Cycle, t: f64, xyz: [f64; 3]) -> Result<(), TrajectoryRefused> {
    let r = c.outcome.reference.unwrap();
    let rpy = controller::so3::to_rpy(&r.rotation);
    let target = [xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2], r.phi];
    c.on_trajectory(&TrajectoryCommand { target, speed: 1.0, ..Default::default() }, t)
}

#[test]
fn trajectory_goals_into_obstacles_are_refused_and_one_at_the_edge_keeps_the_floor() {
    let mut r = rig(|_| {});
    r.run(0.2, |_, _| {});
    let t = r.k as f64 * DT;
    for (goal, object) in
        [([1.15, 0.5, 1.3], "window"), ([0.9, -0.9, 0.4], "large_box"), ([0.0, 0.0, 0.6], "pedestal0")]
    {
        match goto(&mut r.cycle, t, goal) {
            Err(TrajectoryRefused::IntoObstacle { object: o, depth }) => {
                eprintln!("goal {goal:?}: refused, {depth:.3} m inside the floor of {o}");
                assert_eq!(o, object, "goal {goal:?}");
            }
            other => panic!("goal {goal:?} into {object}: {other:?}"),
        }
    }
    // At full speed to 6 cm from the right bar's surface (floor 5 cm): the
    // tool's path keeps the floor, so it is taken; the arm must keep it too.
    let tool_r = r.cycle.db.arms[0].model.radii.tool;
    let y = 0.30 - 0.025 - tool_r - 0.06;
    goto(&mut r.cycle, t, [1.15, y, 1.3]).unwrap();
    r.run(3.0, |_, _| {}).assert_floor_kept("a trajectory at full speed to 6 cm of the bar");
}

fn set_avoidance(on: bool) -> ParameterCommand {
    ParameterCommand { set: ParameterCommand::SET_AVOIDANCE, avoidance_enabled: on, ..Default::default() }
}

#[test]
fn parameters_from_the_network_cannot_take_the_floor_away() {
    let mut r = rig(|_| {});
    r.run(0.2, |_, _| {});
    let c = &mut r.cycle;
    assert_eq!(c.on_parameters(&set_avoidance(false)), Err(ParameterRefused::AvoidanceOff));
    let tiny =
        ParameterCommand { set: ParameterCommand::SET_STAND_OFF, stand_off: 1e-9, ..Default::default() };
    assert!(matches!(c.on_parameters(&tiny), Err(ParameterRefused::StandOffNearFloor { .. })));
    // The least the docs allow: 1 cm above the largest floor (5 cm here),
    // taken; a hair under it, refused (0.05 + 0.01 is 0.060000000000000005
    // in binary: 0.06 itself was refused once, issue 29).
    let at = |d: f64| ParameterCommand {
        set: ParameterCommand::SET_STAND_OFF,
        stand_off: d,
        ..Default::default()
    };
    let least = c.guard().max_floor() + bridge::cycle::STAND_OFF_ABOVE_FLOOR;
    assert!((least - 0.06).abs() < 1e-12, "{least}");
    assert!(matches!(c.on_parameters(&at(0.0599)), Err(ParameterRefused::StandOffNearFloor { .. })));
    assert_eq!(c.on_parameters(&at(0.06)), Ok(()));
    assert_eq!(c.on_parameters(&at(0.10)), Ok(()));
    let t = ParameterCommand {
        set: ParameterCommand::SET_THRESHOLD,
        detection_threshold: 1e-9,
        ..Default::default()
    };
    assert!(c.on_parameters(&t).is_err(), "a threshold below the stand-off");
    assert!(c.avoidance().params().enabled);
    // Started with --allow-remote-avoidance-off, avoidance toggled at 200 Hz
    // while the operator pushes into the bar at the rate cap: the guard holds.
    let mut r = rig(|c| c.allow_remote_avoidance_off = true);
    let mut on = true;
    r.run(3.0, |t, c| {
        if r_toggle(t) {
            on = !on;
            c.on_parameters(&set_avoidance(on)).unwrap();
        }
        c.on_teleop(&rate(RIGHT.map(|x| x * 0.25), 0.0), t).unwrap();
    });
    r.assert_floor_kept("avoidance toggled at 200 Hz");
}

/// Every other cycle (200 Hz at 400 Hz).
fn r_toggle(t: f64) -> bool {
    ((t / DT).round() as u64).is_multiple_of(2)
}
