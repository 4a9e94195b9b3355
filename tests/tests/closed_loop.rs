//! The bridge's cycle against the simulated unit, in process and in
//! simulated time (deterministic): teleoperation into a wall stops at the
//! stand-off distance with avoidance on and goes through it with
//! avoidance off; the dead-man holds the reference.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig};
use bridge::lcm::types::{ServoStatus, TeleopCommand};
use controller::Vec3;
use controller::avoidance::{AvoidanceParams, Gains};
use controller::detection::{Category, Database, FeatureShape};
use controller::geometry::obb::Obb;
use controller::model::ArmModel;
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion};
use sim_arm::unit::{ArmUnit, UnitParams};

const DT: f64 = 0.0025;

/// An RRC arm upright at the origin and a floor-like box whose top is 30 cm
/// below the tool tip (the home pose can reach 40 cm down with its
/// orientation and arm angle held; the tool tip is the arm's lowest point,
/// so the tool-tip zone meets the box first).
fn scene() -> (Database, Vec3) {
    let mut db = Database::new(0.1, 0.4, 0.10).unwrap();
    let model = ArmModel::load("rrc-k1207i").unwrap();
    let base = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.0),
        UnitQuaternion::rotation_between(&Vec3::x(), &Vec3::z()).unwrap(),
    );
    let q = model.home_q;
    db.add_arm("arm", model, base, q, None).unwrap();
    let t = db.arms[0].pose.t;
    let top = t.z - 0.30;
    let b = Obb {
        center: Vec3::new(t.x, t.y, top - 0.1),
        rotation: Matrix3::identity(),
        half: Vec3::new(0.4, 0.4, 0.1),
    };
    db.add_object("wall", Category::ArmVehicle, None, vec![FeatureShape::Box(b)]).unwrap();
    db.build_lists();
    (db, Vec3::new(0.0, 0.0, -1.0))
}

/// Teleop at 5 cm/s toward the wall for `secs`; returns the least tool–wall
/// distance seen and the cycle.
fn drive(avoid: bool, secs: f64, release_after: Option<f64>) -> (f64, Cycle, ArmUnit) {
    drive_dir(avoid, secs, release_after, None)
}

fn drive_dir(avoid: bool, secs: f64, release_after: Option<f64>, dir: Option<Vec3>) -> (f64, Cycle, ArmUnit) {
    let (db, down) = scene();
    let dir = dir.unwrap_or(down);
    let model = db.arms[0].model.clone();
    let q0 = db.arms[0].pose.q;
    let params =
        AvoidanceParams { gains: Gains::uniform(0.2, 30.0), enabled: avoid, ..AvoidanceParams::default() };
    let mut cycle = Cycle::new(db, CycleConfig { avoidance: params, ..CycleConfig::default() }).unwrap();
    let mut unit = ArmUnit::new(model, q0, UnitParams::default());
    let mut status = ServoStatus::default();
    let mut least = f64::INFINITY;
    let steps = (secs / DT) as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let held = release_after.is_none_or(|r| t < r);
        if k % 8 == 0 && held {
            let tc = TeleopCommand {
                enable: true,
                mode: TeleopCommand::MODE_RATE,
                tool: [dir.x * 0.05, dir.y * 0.05, dir.z * 0.05, 0.0, 0.0, 0.0],
                ..Default::default()
            };
            cycle.on_teleop(&tc, t).unwrap();
        }
        unit.status(k as i64, k as i64, &mut status);
        let cmd = cycle.on_status(&status, t).unwrap().clone();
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
