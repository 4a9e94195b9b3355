//! The bridge's cycle against the simulated unit, in process and in
//! simulated time (deterministic): teleoperation into a wall stops at the
//! stand-off distance with avoidance on and goes through it with
//! avoidance off; the dead-man holds the reference.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig};
use controller::Vec3;
use controller::avoidance::{AvoidanceParams, Gains};
use controller::detection::{Category, Database};
use sim_arm::unit::{ArmUnit, UnitParams};
use standoff_lcm::types::{ServoStatus, TeleopCommand};

const DT: f64 = 0.0025;

/// The floor of `standoff_tests::rrc_over_box` (its box named "wall") and
/// the direction down onto it.
fn scene() -> (Database, Vec3) {
    (standoff_tests::rrc_over_box("wall"), Vec3::new(0.0, 0.0, -1.0))
}

/// A teleop rate command (m/s along the tool's base-frame axes).
fn rate(enable: bool, v: Vec3) -> TeleopCommand {
    TeleopCommand {
        enable,
        mode: TeleopCommand::MODE_RATE,
        tool: [v.x, v.y, v.z, 0.0, 0.0, 0.0],
        ..Default::default()
    }
}

/// Teleop at 5 cm/s toward the wall for `secs`; returns the least tool–wall
/// distance seen and the cycle.
/// (Avoidance off runs without the hard guard too: the paper's arm.)
fn drive(avoid: bool, secs: f64, release_after: Option<f64>) -> (f64, Cycle, ArmUnit) {
    drive_guarded(avoid, avoid, secs, release_after, None)
}

fn drive_dir(avoid: bool, secs: f64, release_after: Option<f64>, dir: Option<Vec3>) -> (f64, Cycle, ArmUnit) {
    drive_guarded(avoid, avoid, secs, release_after, dir)
}

fn drive_guarded(
    avoid: bool,
    guard: bool,
    secs: f64,
    release_after: Option<f64>,
    dir: Option<Vec3>,
) -> (f64, Cycle, ArmUnit) {
    let (db, down) = scene();
    let dir = dir.unwrap_or(down);
    let model = db.arms[0].model.clone();
    let q0 = db.arms[0].pose.q;
    let params =
        AvoidanceParams { gains: Gains::uniform(0.2, 30.0), enabled: avoid, ..AvoidanceParams::default() };
    let guard = controller::guard::GuardParams { enabled: guard, ..Default::default() };
    let config = CycleConfig { avoidance: params, guard, ..CycleConfig::default() };
    let mut cycle = Cycle::new(db, config).unwrap();
    let mut unit = ArmUnit::new(model, q0, UnitParams::default());
    let mut status = ServoStatus::default();
    let mut least = f64::INFINITY;
    let steps = (secs / DT) as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let held = release_after.is_none_or(|r| t < r);
        if k % 8 == 0 && held {
            cycle.on_teleop(&rate(true, dir * 0.05), t).unwrap();
        }
        unit.status(k as i64, k as i64, &mut status);
        let cmd = standoff_tests::answer(&mut cycle, &status, t).unwrap().clone();
        unit.command(&cmd, DT).unwrap_or_else(|e| panic!("unit refused at t = {t}: {e}"));
        unit.step(DT);
        if let Some(p) = cycle.detection().within.iter().find(|p| p.category == Category::ArmVehicle) {
            least = least.min(p.distance);
        }
    }
    (least, cycle, unit)
}

#[test]
fn teleoperation_into_a_wall_stops_at_the_stand_off_and_without_avoidance_goes_in() {
    let (on, _, _) = drive(true, 7.0, None);
    let (off, _, _) = drive(false, 7.0, None);
    // 30 cm of clearance, 35 cm of commanded travel.
    assert!(off < 0.0, "without avoidance the tool reaches the wall: {off}");
    assert!(on > 0.10 - 0.01, "with avoidance the clearance stays near d_r = 10 cm: {on}");
    eprintln!("least clearance: {:.2} cm with avoidance, {:.2} cm without", on * 100.0, off * 100.0);
}

#[test]
fn without_avoidance_the_hard_guard_stops_the_tool_at_the_floor() {
    // The same 35 cm push with avoidance off: the guard alone holds the
    // floor (half the 10 cm stand-off), measured on the unit's own joints.
    let (_, cycle, unit) = drive_guarded(false, true, 9.0, None, None);
    let a = &cycle.db.arms[0];
    let t = controller::kinematics::forward(&a.model, &a.base, &unit.q).t;
    let (db0, _) = scene();
    let top = db0.arms[0].pose.t.z - 0.30;
    let clearance = t.z - top - a.model.radii.tool;
    let floor = cycle.guard().floor(1);
    eprintln!("guard alone: tool {:.2} cm above the box, floor {:.1} cm", clearance * 100.0, floor * 100.0);
    assert!(clearance > floor - 0.002, "clearance {clearance}");
    assert!(clearance < floor + 0.01, "the guard should let the tool come near the floor: {clearance}");
}

#[test]
fn a_diagonal_command_slides_along_the_surface() {
    // Down and along +x at 45°: the downward part is nullified near the box,
    // the +x part goes on.
    let dir = Vec3::new(1.0, 0.0, -1.0).normalize();
    let (least, cycle, unit) = drive_dir(true, 7.0, None, Some(dir));
    assert!(least > 0.09, "clearance {least}");
    let a = &cycle.db.arms[0];
    let t_end = controller::kinematics::forward(&a.model, &a.base, &unit.q).t;
    let (db0, _) = scene();
    let t0 = db0.arms[0].pose.t;
    // 7 s at 5 cm/s · cos 45° = 24.7 cm of +x asked; most of it done.
    assert!(t_end.x - t0.x > 0.20, "slid only {:.3} m along x", t_end.x - t0.x);
    assert!(t0.z - t_end.z < 0.30 - 0.09 + 0.01, "went down {:.3} m", t0.z - t_end.z);
}

#[test]
fn releasing_the_dead_man_holds_the_reference() {
    // Drive 1 s, release: the tool must stop within the teleop timeout and stay.
    let (_, cycle, unit) = drive(false, 3.0, Some(1.0));
    let r = cycle.outcome.reference.unwrap();
    let a = &cycle.db.arms[0];
    let t_end = controller::kinematics::forward(&a.model, &a.base, &unit.q).t;
    // The reference moved 5 cm/s for 1.1 s at most (1 s + 100 ms timeout).
    let (db0, _) = scene();
    let moved = (r.position - db0.arms[0].pose.t).norm();
    assert!((0.05 * 0.99..=0.05 * 1.1 + 1e-9).contains(&moved), "reference moved {moved}");
    assert!((t_end - r.position).norm() < 0.002, "the arm settles on the held reference");
}

/// Step the loop from cycle `k0` for `n` cycles, calling `each(t, cycle)`
/// before every status; returns the least tool–wall distance.
fn run_for(
    cycle: &mut Cycle,
    unit: &mut ArmUnit,
    k0: usize,
    n: usize,
    mut each: impl FnMut(f64, &mut Cycle),
) -> f64 {
    let mut status = ServoStatus::default();
    let mut least = f64::INFINITY;
    for k in k0..k0 + n {
        let t = k as f64 * DT;
        each(t, cycle);
        unit.status(k as i64, k as i64, &mut status);
        let cmd = standoff_tests::answer(cycle, &status, t).unwrap().clone();
        unit.command(&cmd, DT).unwrap_or_else(|e| panic!("unit refused at t = {t}: {e}"));
        unit.step(DT);
        if let Some(p) = cycle.detection().within.iter().find(|p| p.category == Category::ArmVehicle) {
            least = least.min(p.distance);
        }
    }
    least
}

fn fresh(avoid: bool) -> (Cycle, ArmUnit) {
    let (db, _) = scene();
    let model = db.arms[0].model.clone();
    let q0 = db.arms[0].pose.q;
    let params =
        AvoidanceParams { gains: Gains::uniform(0.2, 30.0), enabled: avoid, ..AvoidanceParams::default() };
    let cycle = Cycle::new(db, CycleConfig { avoidance: params, ..CycleConfig::default() }).unwrap();
    (cycle, ArmUnit::new(model, q0, UnitParams::default()))
}

fn tool(cycle: &Cycle, unit: &ArmUnit) -> controller::kinematics::ArmPose {
    let a = &cycle.db.arms[0];
    controller::kinematics::forward(&a.model, &a.base, &unit.q)
}

/// A trajectory command to `target` at half speed.
fn goto(target: [f64; 7]) -> standoff_lcm::types::TrajectoryCommand {
    use standoff_lcm::types::TrajectoryCommand;
    TrajectoryCommand { mode: TrajectoryCommand::MODE_GOTO, target, speed: 0.5, ..Default::default() }
}

#[test]
fn a_trajectory_command_brings_tool_and_arm_angle_to_the_goal_and_teleop_cancels_it() {
    let (mut cycle, mut unit) = fresh(true);
    run_for(&mut cycle, &mut unit, 0, 10, |_, _| {});
    let start = tool(&cycle, &unit);
    let r0 = cycle.outcome.reference.unwrap();
    let rpy = controller::so3::to_rpy(&r0.rotation);
    // 15 cm sideways, 10 cm in and 8 cm up, yaw +0.3 rad, arm angle +0.4 rad, at half speed.
    let goal =
        [start.t.x + 0.15, start.t.y - 0.10, start.t.z + 0.08, rpy[0], rpy[1], rpy[2] + 0.3, r0.phi + 0.4];
    let c = goto(goal);
    cycle.on_trajectory(&c, 10.0 * DT).unwrap();
    assert!(cycle.trajectory_active());
    run_for(&mut cycle, &mut unit, 10, 1600, |_, _| {});
    assert!(!cycle.trajectory_active(), "the profile ends");
    let end = tool(&cycle, &unit);
    let want = Vec3::new(goal[0], goal[1], goal[2]);
    assert!((end.t - want).norm() < 1e-3, "tool {:?}, goal {want:?}", end.t);
    let r_goal = controller::so3::from_rpy(goal[3], goal[4], goal[5]);
    let r_err = controller::so3::log(&(end.rotation() * r_goal.transpose())).norm();
    assert!(r_err < 2e-3, "orientation error {r_err} rad");
    let a = &cycle.db.arms[0];
    let phi = end.arm_angle(&(a.base.rotation * a.model.arm_angle_reference)).phi;
    assert!(controller::arm_angle::wrap(phi - goal[6]).abs() < 2e-3, "arm angle {phi}, goal {}", goal[6]);

    // A new goal, then teleop: the operator takes over where the reference is.
    let back = [start.t.x, start.t.y, start.t.z, rpy[0], rpy[1], rpy[2], r0.phi];
    let c = goto(back);
    cycle.on_trajectory(&c, 1610.0 * DT).unwrap();
    run_for(&mut cycle, &mut unit, 1610, 100, |_, _| {});
    assert!(cycle.trajectory_active());
    let tc = TeleopCommand { enable: true, tool: [0.0, 0.0, 0.01, 0.0, 0.0, 0.0], ..Default::default() };
    run_for(&mut cycle, &mut unit, 1710, 400, |t, c| c.on_teleop(&tc, t).unwrap());
    assert!(!cycle.trajectory_active(), "teleop cancels the trajectory");
    let after = tool(&cycle, &unit);
    assert!((after.t - start.t).norm() > 0.05, "it did not go back: {:?}", after.t);
}

#[test]
fn bad_trajectory_commands_are_refused_and_change_nothing() {
    use bridge::cycle::TrajectoryRefused;
    use standoff_lcm::types::TrajectoryCommand;
    let (mut cycle, mut unit) = fresh(true);
    let early = TrajectoryCommand { speed: 1.0, ..Default::default() };
    assert_eq!(cycle.on_trajectory(&early, 0.0), Err(TrajectoryRefused::NoReference));
    run_for(&mut cycle, &mut unit, 0, 10, |_, _| {});
    let p = tool(&cycle, &unit).t;
    let ok = [p.x, p.y, p.z, 0.0, 0.0, 0.0, 0.0];
    let cases = [
        (TrajectoryCommand { mode: 7, target: ok, speed: 1.0, ..Default::default() }, "mode"),
        (
            TrajectoryCommand {
                target: [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                speed: 1.0,
                ..Default::default()
            },
            "nan",
        ),
        (TrajectoryCommand { target: ok, speed: 0.0, ..Default::default() }, "speed 0"),
        (TrajectoryCommand { target: ok, speed: 1.5, ..Default::default() }, "speed 1.5"),
        (
            TrajectoryCommand {
                target: [p.x + 5.0, p.y, p.z, 0.0, 0.0, 0.0, 0.0],
                speed: 1.0,
                ..Default::default()
            },
            "reach",
        ),
    ];
    for (c, what) in cases {
        assert!(cycle.on_trajectory(&c, 0.03).is_err(), "{what} accepted");
        assert!(!cycle.trajectory_active(), "{what}");
    }
    run_for(&mut cycle, &mut unit, 10, 200, |_, _| {});
    assert!((tool(&cycle, &unit).t - p).norm() < 1e-4, "the arm moved");
}

#[test]
fn raising_the_stand_off_on_line_moves_the_arm_back_and_bad_values_change_nothing() {
    use bridge::cycle::ParameterRefused;
    use standoff_lcm::types::ParameterCommand;
    let (mut cycle, mut unit) = fresh(true);
    let down = TeleopCommand { enable: true, tool: [0.0, 0.0, -0.05, 0.0, 0.0, 0.0], ..Default::default() };
    // 7 s down at 5 cm/s: against the 10 cm stand-off.
    let at_10 = run_for(&mut cycle, &mut unit, 0, 2800, |t, c| c.on_teleop(&down, t).unwrap());
    assert!((0.09..0.105).contains(&at_10), "{at_10}");
    let set = |set, enabled, d, th| ParameterCommand {
        set,
        avoidance_enabled: enabled,
        stand_off: d,
        detection_threshold: th,
        ..Default::default()
    };
    let (so, th) = (ParameterCommand::SET_STAND_OFF, ParameterCommand::SET_THRESHOLD);
    // Refused, each leaving everything as it was.
    let bad = [
        (set(0, true, 0.2, 0.3), "nothing"),
        (set(so, true, f64::NAN, 0.0), "NaN"),
        (set(so, true, -0.1, 0.0), "negative"),
        (set(so, true, 0.5, 0.0), "beyond threshold 0.4"),
        (set(th, true, 0.0, 0.6), "threshold above the lists'"),
        (set(th, true, 0.0, 0.05), "threshold below the stand-off"),
        (set(so | th, true, 0.2, f64::INFINITY), "infinite threshold"),
    ];
    for (c, what) in bad {
        let e = cycle.on_parameters(&c);
        assert!(e.is_err(), "{what} accepted");
        assert_eq!((cycle.stand_off(), cycle.db.threshold), (0.10, 0.4), "{what}: {e:?}");
    }
    assert!(matches!(
        cycle.on_parameters(&set(th, true, 0.0, 0.6)),
        Err(ParameterRefused::ThresholdAboveLists { .. })
    ));
    // 15 cm: the arm backs off to it while the operator keeps pushing down.
    cycle.on_parameters(&set(so, true, 0.15, 0.0)).unwrap();
    assert_eq!(cycle.stand_off(), 0.15);
    let mut last = 0.0;
    run_for(&mut cycle, &mut unit, 2800, 1600, |t, c| {
        c.on_teleop(&down, t).unwrap();
        if let Some(p) = c.detection().zones.tool_tip {
            last = p.distance;
        }
    });
    assert!((0.14..0.155).contains(&last), "clearance {last} after raising d_r to 15 cm");
    // Avoidance off on line is refused unless the bridge was started to
    // allow it; allowed, the same push goes on to the hard floor (5 cm), no
    // nearer.
    let off = set(ParameterCommand::SET_AVOIDANCE, false, 0.0, 0.0);
    assert!(matches!(cycle.on_parameters(&off), Err(ParameterRefused::AvoidanceOff)));
    cycle.config.allow_remote_avoidance_off = true;
    cycle.on_parameters(&off).unwrap();
    let least = run_for(&mut cycle, &mut unit, 4400, 2800, |t, c| c.on_teleop(&down, t).unwrap());
    let floor = cycle.guard().floor(1);
    assert!(least < 0.10 && least > floor - 0.002, "with avoidance off the guard holds the floor: {least}");
}

#[test]
fn late_statuses_resume_a_trajectory_and_a_unit_restart_cancels_it() {
    use standoff_lcm::types::TrajectoryCommand;
    // (how the stream resumes, whether it is a restart)
    for (case, restart) in [("late", false), ("unanswered", false), ("restart", true)] {
        let (mut cycle, mut unit) = fresh(true);
        run_for(&mut cycle, &mut unit, 0, 10, |_, _| {});
        let p = tool(&cycle, &unit);
        let r0 = cycle.outcome.reference.unwrap();
        let rpy = controller::so3::to_rpy(&r0.rotation);
        let goal = [p.t.x + 0.10, p.t.y, p.t.z, rpy[0], rpy[1], rpy[2], r0.phi];
        let c = TrajectoryCommand { target: goal, speed: 0.5, ..Default::default() };
        cycle.on_trajectory(&c, 10.0 * DT).unwrap();
        run_for(&mut cycle, &mut unit, 10, 200, |_, _| {});
        // A 300 ms stall: the next status comes late, numbered on (late: the
        // unit stalled), numbered on by the 120 statuses the stalled bridge
        // left unanswered (unanswered), or from a restarted unit's count.
        let mut status = ServoStatus::default();
        let k = 210 + 120;
        let seq = match case {
            "late" => 210,
            "unanswered" => 210 + 119,
            _ => 0,
        };
        unit.status(seq, seq, &mut status);
        let cmd = standoff_tests::answer(&mut cycle, &status, k as f64 * DT).unwrap().clone();
        assert!(cycle.outcome.reseeded);
        unit.command(&cmd, DT).unwrap();
        unit.step(DT);
        assert_eq!(cycle.trajectory_active(), !restart, "{case}");
        let mut s2 = ServoStatus::default();
        for j in 1..1200 {
            let k = k + j;
            unit.status(seq + j as i64, seq + j as i64, &mut s2);
            let cmd = standoff_tests::answer(&mut cycle, &s2, k as f64 * DT).unwrap().clone();
            unit.command(&cmd, DT).unwrap_or_else(|e| panic!("unit refused: {e}"));
            unit.step(DT);
        }
        let end = tool(&cycle, &unit).t;
        let to_goal = (end - Vec3::new(goal[0], goal[1], goal[2])).norm();
        if restart {
            assert!(to_goal > 0.03, "a restarted unit's arm went on to the goal");
        } else {
            assert!(to_goal < 1e-3, "{case}: the trajectory ended {to_goal} m from its goal");
        }
    }
}

#[test]
fn statuses_the_bridge_was_too_busy_to_answer_cost_no_teleop_motion() {
    // The unit runs every period; the bridge answers only some statuses (a
    // busy host: it answers the newest and skips the ones that queued up),
    // 0–5 skipped at a time after the period estimate has settled. A +y rate
    // of 5 cm/s for 1 s (away from the wall) must move the tool 5 cm, and
    // no joint step may be one the unit refuses.
    let (mut cycle, mut unit) = fresh(true);
    let start = tool(&cycle, &unit).t;
    let skips = [0usize, 3, 0, 1, 5, 0, 2, 4];
    let mut status = ServoStatus::default();
    let (mut answered, mut skipped, mut next) = (0usize, 0usize, 0usize);
    let (on, off) = (0.5, 1.5);
    for k in 0..(3.0 / DT) as usize {
        let t = k as f64 * DT;
        if k % 8 == 0 {
            let held = (on..off).contains(&t);
            let v = if held { 0.05 } else { 0.0 };
            cycle.on_teleop(&rate(held, Vec3::new(0.0, v, 0.0)), t).unwrap();
        }
        unit.status(k as i64, k as i64, &mut status);
        if t < 0.3 || k >= next {
            let cmd = standoff_tests::answer(&mut cycle, &status, t).unwrap().clone();
            unit.command(&cmd, DT).unwrap_or_else(|e| panic!("unit refused at t = {t}: {e}"));
            let s = skips[answered % skips.len()];
            next = k + 1 + s;
            if t >= 0.3 {
                skipped += s;
            }
            answered += 1;
        }
        unit.step(DT);
    }
    let moved = tool(&cycle, &unit).t - start;
    eprintln!("answered {answered} statuses, skipped {skipped}; the tool moved {moved:?}");
    assert!(skipped > 400, "the pattern skipped only {skipped}");
    assert!((moved.y - 0.05).abs() < 0.0005, "moved {:.5} m along y, asked 0.05", moved.y);
    assert!(moved.x.abs() < 0.0005 && moved.z.abs() < 0.0005, "off-axis: {moved:?}");
}

#[test]
fn a_longer_stall_of_the_bridge_is_not_made_up_in_one_lurch() {
    // Teleop at the largest rate (25 cm/s); the bridge then misses 24
    // statuses (60 ms) while the teleop stream goes on. The next cycle's
    // reference moves by at most TELEOP_CATCH_UP periods of the rate, not by
    // the 60 ms (15 mm) of the stall.
    let (mut cycle, mut unit) = fresh(false);
    let mut status = ServoStatus::default();
    let v = cycle.config.max_linear_rate;
    let mut last: Option<Vec3> = None;
    let mut jump_after_stall = None;
    for k in 0..400usize {
        let t = k as f64 * DT;
        if k % 4 == 0 {
            cycle.on_teleop(&rate(true, Vec3::new(0.0, v, 0.0)), t).unwrap();
        }
        unit.status(k as i64, k as i64, &mut status);
        let stalled = (200..224).contains(&k);
        if !stalled {
            let cmd = standoff_tests::answer(&mut cycle, &status, t).unwrap().clone();
            unit.command(&cmd, DT).unwrap_or_else(|e| panic!("unit refused at t = {t}: {e}"));
            let r = cycle.outcome.reference.unwrap().position;
            if k == 224 {
                jump_after_stall = Some((r - last.unwrap()).norm());
            }
            last = Some(r);
        }
        unit.step(DT);
    }
    let step = jump_after_stall.unwrap();
    let bound = bridge::cycle::TELEOP_CATCH_UP * DT * v;
    eprintln!("after a 60 ms stall the reference moved {:.2} mm (bound {:.2} mm)", step * 1e3, bound * 1e3);
    assert!(step <= bound * 1.01 && step >= bound * 0.9, "{step} vs {bound}");
}

#[test]
fn a_holding_unit_far_from_the_last_command_is_started_again_from_its_pose() {
    // Numbering on, READY, but the arm holds 0.2 rad away from our last
    // command (say a unit restarted with a count that happens to fit):
    // going on from the old reference would drive the arm back there at the
    // speed limits, so the cycle starts again from the measured pose (a
    // running trajectory is cancelled). Near the last command it is the
    // same unit holding: the trajectory goes on. Either way the reference
    // follows the held arm (nothing it did not do is made up later).
    use standoff_lcm::types::TrajectoryCommand;
    for (offset, reseeded) in [(0.01, false), (0.2, true)] {
        let (mut cycle, mut unit) = fresh(true);
        run_for(&mut cycle, &mut unit, 0, 100, |_, _| {});
        let r0 = cycle.outcome.reference.unwrap();
        let rpy = controller::so3::to_rpy(&r0.rotation);
        let p = r0.position;
        let goal = [p.x + 0.10, p.y, p.z, rpy[0], rpy[1], rpy[2], r0.phi];
        cycle
            .on_trajectory(&TrajectoryCommand { target: goal, speed: 0.5, ..Default::default() }, 100.0 * DT)
            .unwrap();
        let mut status = ServoStatus::default();
        unit.status(100, 100, &mut status);
        status.state = ServoStatus::STATE_READY;
        status.position[0] += offset;
        standoff_tests::answer(&mut cycle, &status, 100.0 * DT).unwrap();
        let after = cycle.outcome.reference.unwrap().position;
        let measured = cycle.db.arms[0].pose.t;
        assert!((after - measured).norm() < 1e-3, "the reference does not follow the held arm");
        assert_eq!(cycle.trajectory_active(), !reseeded, "offset {offset}");
    }
}

#[test]
fn a_watchdog_hold_resyncs_the_reference_to_the_held_arm() {
    // Commands stop reaching the unit for 0.3 s while teleop goes on: the
    // unit's watchdog holds it (READY); the reference follows the held arm,
    // position and orientation alike, and motion resumes from there.
    let (mut cycle, mut unit) = fresh(true);
    let mut status = ServoStatus::default();
    for k in 0..400 {
        let t = k as f64 * DT;
        cycle.on_teleop(&rate(true, Vec3::new(0.0, 0.0, -0.05)), t).unwrap();
        unit.status((t * 1e6) as i64, k as i64, &mut status);
        let cmd = standoff_tests::answer(&mut cycle, &status, t).unwrap().clone();
        let lost = (200..320).contains(&k);
        if !lost {
            unit.command(&cmd, DT).unwrap_or_else(|e| panic!("refused at {t}: {e}"));
        }
        unit.step(DT);
        if status.state == ServoStatus::STATE_READY && k > 250 {
            let r = cycle.outcome.reference.unwrap();
            let a = &cycle.db.arms[0];
            let err = controller::so3::log(&(r.rotation * a.pose.rotation().transpose())).norm();
            assert!(err < 1e-6, "k {k}: the held reference is turned {err} rad from the held arm");
            assert!((r.position - a.pose.t).norm() < 1e-6, "k {k}");
        }
    }
    assert!(unit.counts.watchdog_trips >= 1);
}

/// Teleop turning the arm angle (or the tool about x) far past what the
/// arm can reach, for `secs`: the largest gap between the command and the
/// achieved value (rad), and whether the cycle said it held.
fn turn_past_reach(angle_leash: f64, roll: bool, secs: f64, brake: bool) -> (f64, bool) {
    let (db, _) = scene();
    let model = db.arms[0].model.clone();
    let q0 = db.arms[0].pose.q;
    // `brake` off: the arm angle's swing brings the elbow toward the box,
    // where the arm-angle brake stops the command before the leash is
    // needed; off, the leash alone is measured.
    let config = CycleConfig { angle_leash, nullify_teleop: brake, ..CycleConfig::default() };
    let mut cycle = Cycle::new(db, config).unwrap();
    let mut unit = ArmUnit::new(model, q0, UnitParams::default());
    let tc = TeleopCommand {
        enable: true,
        mode: TeleopCommand::MODE_RATE,
        tool: [0.0, 0.0, 0.0, if roll { 1.0 } else { 0.0 }, 0.0, 0.0],
        arm_angle: if roll { 0.0 } else { 0.5 },
        ..Default::default()
    };
    let (mut gap, mut held) = (0.0f64, false);
    let n = (secs / DT) as usize;
    let mut k = 0usize;
    run_for(&mut cycle, &mut unit, 0, n, |t, c| {
        if k.is_multiple_of(8) {
            c.on_teleop(&tc, t).unwrap();
        }
        k += 1;
        if let Some(cmd) = c.outcome.commanded {
            let a = &c.db.arms[0];
            let now = controller::config_control::TaskTarget::of(
                &a.pose,
                &(a.base.rotation * a.model.arm_angle_reference),
            );
            let g = if roll {
                controller::so3::log(&(cmd.rotation * now.rotation.transpose())).norm()
            } else {
                controller::arm_angle::wrap(cmd.phi - now.phi).abs()
            };
            gap = gap.max(g);
        }
        held |= c.outcome.leashed;
    });
    (gap, held)
}

#[test]
fn a_teleop_turn_the_arm_cannot_follow_holds_at_the_leash_instead_of_winding_away() {
    // 0.5 rad/s of arm angle for 8 s (4 rad; this arm's φ stops at π) and
    // 1 rad/s of roll for 10 s (the tool cannot roll about world x here):
    // the command stays within the 0.3 rad leash of the arm, give or take
    // the servo's lag when the arm stops short, and the cycle says it held.
    // Teleop braking off, so that the leash alone acts.
    for roll in [false, true] {
        let (gap, held) = turn_past_reach(0.3, roll, if roll { 10.0 } else { 8.0 }, false);
        assert!(held, "roll {roll}: never held");
        assert!(gap < 0.35, "roll {roll}: the command ran {gap} rad ahead of the arm");
    }
    // Without the leash (π) the arm angle's command winds on ahead.
    let (gap, _) = turn_past_reach(std::f64::consts::PI, false, 8.0, false);
    assert!(gap > 0.6, "without the leash the gap stayed at {gap} rad");
    // With braking (the default) the elbow's approach to the box stops the
    // swing first: the command does not wind away either.
    let (gap, _) = turn_past_reach(0.3, false, 8.0, true);
    assert!(gap < 0.35, "braked: the command ran {gap} rad ahead of the arm");
}

/// The floor box of [`scene`] and a side wall 25 cm along +x of the tool,
/// rising 18 cm from the box (its top 12 cm below the tool): a corner. Teleop at 5 cm/s diagonally down and
/// along +x into it for 9 s; `objects` is how many obstacles each zone
/// answers. Returns the least distance of the arm to the box and to the
/// side wall (m), and the cycles the guard acted.
fn corner_push(objects: usize) -> (f64, f64, u64) {
    use controller::detection::FeatureShape;
    let (mut db, _) = scene();
    let t = db.arms[0].pose.t;
    let side = controller::geometry::obb::Obb {
        center: Vec3::new(t.x + 0.25 + 0.05, t.y, t.z - 0.21),
        rotation: nalgebra::Matrix3::identity(),
        half: Vec3::new(0.05, 0.4, 0.09),
    };
    db.add_object("side", Category::ArmVehicle, None, vec![FeatureShape::Box(side)]).unwrap();
    db.build_lists();
    db.objects_per_zone = objects;
    let model = db.arms[0].model.clone();
    let q0 = db.arms[0].pose.q;
    let params = AvoidanceParams { gains: Gains::uniform(0.2, 30.0), ..AvoidanceParams::default() };
    let mut cycle = Cycle::new(db, CycleConfig { avoidance: params, ..CycleConfig::default() }).unwrap();
    let mut unit = ArmUnit::new(model, q0, UnitParams::default());
    let mut status = ServoStatus::default();
    let dir = Vec3::new(1.0, 0.0, -1.0).normalize();
    let (mut floor, mut wall, mut guard) = (f64::INFINITY, f64::INFINITY, 0u64);
    for k in 0..(9.0 / DT) as usize {
        let t = k as f64 * DT;
        if k % 8 == 0 {
            cycle.on_teleop(&rate(true, dir * 0.05), t).unwrap();
        }
        unit.status(k as i64, k as i64, &mut status);
        let cmd = standoff_tests::answer(&mut cycle, &status, t).unwrap().clone();
        unit.command(&cmd, DT).unwrap_or_else(|e| panic!("unit refused at t = {t}: {e}"));
        unit.step(DT);
        guard += u64::from(cycle.outcome.guard.acted);
        for p in &cycle.detection().within {
            match cycle.db.objects[p.object].name.as_str() {
                "wall" => floor = floor.min(p.distance),
                "side" => wall = wall.min(p.distance),
                _ => {}
            }
        }
    }
    (floor, wall, guard)
}

/// docs/avoidance.md § Corners: pushed into the corner of the box and a
/// side wall, the arm keeps both stand-offs (10 cm) by avoidance, the
/// guard never acting. With each zone answering its nearest obstacle only
/// (the paper's), the push goes into a stand-off and meets the guard.
#[test]
fn a_push_into_a_corner_keeps_both_stand_offs_without_the_guard() {
    let (floor, wall, guard) = corner_push(3);
    let (floor1, wall1, guard1) = corner_push(1);
    eprintln!(
        "corner: box {:.2} cm, side {:.2} cm, guard {guard} cycles; nearest only: {:.2} cm, {:.2} cm, guard {guard1}",
        floor * 100.0,
        wall * 100.0,
        floor1 * 100.0,
        wall1 * 100.0
    );
    assert!(floor > 0.095 && wall > 0.095, "box {floor}, side {wall}");
    assert_eq!(guard, 0);
    assert!(floor1.min(wall1) < 0.09 || guard1 > 0, "the nearest alone kept the corner too");
}
