//! The whole arm (docs/method.md §6): detection → avoidance → configuration control
//! on a real model, each zone's perturbation moving its point away.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use controller::avoidance::{ArmPoints, Avoidance, AvoidanceParams, Gains};
use controller::config_control::{self, Params, TaskTarget};
use controller::detection::{Category, Database, Detector, FeatureShape};
use controller::geometry::sphere::Sphere;
use controller::kinematics::forward;
use controller::model::ArmModel;
use controller::{JointVector, Vec3, so3};
use nalgebra::Isometry3;

fn setup(obstacle: Vec3, r: f64) -> (Database, Detector) {
    let mut db = Database::new(0.05, 0.4, 0.10).unwrap();
    let model = ArmModel::load("iiwa14").unwrap();
    let q = JointVector::from_row_slice(&[0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]);
    db.add_arm("a", model, Isometry3::identity(), q, Some(0.10)).unwrap();
    db.add_object(
        "ball",
        Category::ArmVehicle,
        None,
        vec![FeatureShape::Sphere(Sphere { center: obstacle, radius: r })],
    )
    .unwrap();
    db.build_lists();
    let det = Detector::new(&db);
    (db, det)
}

/// Run the loop for 5 s with the reference ramping from the start pose by
/// `push` (tool position), `dphi` and `drot`; returns the least distance to the ball.
fn run(avoid: bool, obstacle: Vec3, push: Vec3, dphi: f64, drot: Vec3) -> f64 {
    run_with(avoid, false, obstacle, push, dphi, drot)
}

/// [`run`], with `share`: the elbow zone shares its work with the tool
/// position (docs/avoidance.md § The elbow's authority; `false`: the
/// paper's arm angle alone).
fn run_with(avoid: bool, share: bool, obstacle: Vec3, push: Vec3, dphi: f64, drot: Vec3) -> f64 {
    let (mut db, mut det) = setup(obstacle, 0.05);
    let model = db.arms[0].model.clone();
    let v = model.arm_angle_reference;
    let start = db.arms[0].pose;
    let origin = TaskTarget::of(&start, &v);
    let params =
        AvoidanceParams { gains: Gains::uniform(0.2, 30.0), enabled: avoid, ..AvoidanceParams::default() };
    let mut av = Avoidance::new(params).unwrap();
    let cc = Params::servo(&model, 0.0025, 3);
    let mut q = start.q;
    let mut least = f64::INFINITY;
    for k in 0..2000 {
        // The reference ramps to its goal over 2 s (5 cm/s for a 10 cm push).
        let f = (k as f64 * 0.0025 / 2.0).min(1.0);
        let reference = TaskTarget {
            position: origin.position + push * f,
            rotation: so3::exp(&(drot * f)) * origin.rotation,
            phi: origin.phi + dphi * f,
        };
        let pose = db.arms[0].pose;
        let report = det.detect(&db, 0);
        if let Some(p) = report.within.iter().find(|p| p.category == Category::ArmVehicle) {
            least = least.min(p.distance);
        }
        let zones = report.zones;
        let points = if share { ArmPoints::with_reference(&pose, v) } else { ArmPoints::from(&pose) };
        let cmd = av.step(0.0025, &zones, &points, &reference).unwrap();
        q = config_control::solve(&model, &Isometry3::identity(), &q, &cmd, &cc).q;
        db.set_joints(0, &q).unwrap();
    }
    least
}

#[test]
fn each_zone_keeps_its_clearance_where_the_reference_would_intrude() {
    let model = ArmModel::load("iiwa14").unwrap();
    let q = JointVector::from_row_slice(&[0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]);
    let p = forward(&model, &Isometry3::identity(), &q);
    let y = Vec3::y();
    // Tool tip: a ball 22 cm beside T; the reference moves T 10 cm toward it.
    let tip_ball = p.t + y * 0.22;
    let off = run(false, tip_ball, y * 0.10, 0.0, Vec3::zeros());
    let on = run(true, tip_ball, y * 0.10, 0.0, Vec3::zeros());
    assert!(off < 0.05, "without avoidance it intrudes: {off}");
    assert!(on > 0.10 - 0.01, "tool tip: {on}");
    // Elbow: a ball 22 cm beside E; the reference swings φ toward it (self-motion).
    let elbow_ball = p.e + y * 0.25;
    let toward = {
        // Which way of φ brings E toward +y? Try both with avoidance off.
        let a = run(false, elbow_ball, Vec3::zeros(), 0.5, Vec3::zeros());
        let b = run(false, elbow_ball, Vec3::zeros(), -0.5, Vec3::zeros());
        if a < b { 0.5 } else { -0.5 }
    };
    let off = run(false, elbow_ball, Vec3::zeros(), toward, Vec3::zeros());
    let on = run(true, elbow_ball, Vec3::zeros(), toward, Vec3::zeros());
    assert!(off < 0.08, "elbow without avoidance: {off}");
    assert!(on > 0.10 - 0.01, "elbow: {on}");
}

#[test]
fn the_wrist_rotation_turns_the_tool_link_away_about_the_tool_tip() {
    use controller::detection::{Proximity, Zone, Zones};
    use controller::kinematics::Segment;
    // Q on W–T, 10 cm from T; P beside it. One step of the wrist loop must rotate
    // about T so that Q moves away from P, and leave T where it is.
    let t = Vec3::new(1.0, 0.0, 1.0);
    let w = Vec3::new(0.8, 0.0, 1.0);
    let q = Vec3::new(0.9, 0.0, 1.0);
    let p = Vec3::new(0.9, 0.05, 1.0);
    let prox = Proximity {
        object: 0,
        feature: 0,
        category: Category::ArmVehicle,
        segment: Segment::Tool,
        s: 0.5,
        distance: 0.05 - 0.03,
        p,
        q,
        link_radius: 0.03,
        stand_off: 0.1,
        zone: Zone::Wrist,
    };
    let mut av = Avoidance::new(AvoidanceParams::default()).unwrap();
    let reference = TaskTarget { position: t, rotation: nalgebra::Matrix3::identity(), phi: 0.0 };
    let mut cmd = reference;
    for _ in 0..50 {
        cmd = av
            .step(
                0.0025,
                &Zones { wrist: Some(prox), ..Zones::default() },
                &ArmPoints { s: Vec3::zeros(), w, t, ..ArmPoints::default() },
                &reference,
            )
            .unwrap();
    }
    assert_eq!(cmd.position, t, "the tool tip does not move");
    let moved = t + cmd.rotation * (q - t);
    assert!((moved - q).dot(&(q - p)) > 0.0, "Q moved toward P");
    // R_f = (r/r²) × Q_f with r = Q − T along −x and Q_f along −y: about +z… → rotation axis ∥ z.
    let rf = av.status().perturbation.rotation;
    assert!(rf.x.abs() < 1e-12 && rf.y.abs() < 1e-12 && rf.z.abs() > 0.0, "{rf:?}");
}

/// The elbow's point moves with the tool (the tool orientation and the arm
/// angle held) as `elbow_tool_jacobian` says: checked against the arm
/// itself, configuration control moving the tool 1 mm along each axis and
/// forward kinematics giving the new Q, on poses of the iiwa14.
#[test]
fn the_elbows_tool_jacobian_is_what_the_arm_does() {
    use controller::avoidance::elbow_tool_jacobian;
    use controller::kinematics::Segment;
    let model = ArmModel::load("iiwa14").unwrap();
    let v = model.arm_angle_reference;
    let base = Isometry3::identity();
    let cc = Params::servo(&model, 0.0025, 200);
    let mut checked = 0;
    for q in [
        [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0],
        [0.4, -0.6, 0.5, -1.6, 0.3, 0.5, 0.2],
        [-0.8, 0.9, -0.4, -0.9, -0.5, 1.1, 0.0],
    ] {
        let q = JointVector::from_row_slice(&q);
        let pose = forward(&model, &base, &q);
        let target = TaskTarget::of(&pose, &v);
        let pts = ArmPoints::with_reference(&pose, v);
        for (seg, s) in [(Segment::UpperArm, 0.7), (Segment::Forearm, 0.2), (Segment::Forearm, 0.8)] {
            let j = elbow_tool_jacobian(&pts, seg, s).unwrap();
            let q_of = |p: &controller::kinematics::ArmPose| match seg {
                Segment::UpperArm => p.s + (p.e - p.s) * s,
                _ => p.e + (p.w - p.e) * s,
            };
            for k in 0..3 {
                let h = 1e-3;
                let mut moved = target;
                moved.position[k] += h;
                let mut qq = q;
                for _ in 0..20 {
                    qq = config_control::solve(&model, &base, &qq, &moved, &cc).q;
                }
                let after = forward(&model, &base, &qq);
                assert!((after.t - moved.position).norm() < 1e-6, "the tool did not get there");
                let arm = (q_of(&after) - q_of(&pose)) / h;
                let ours = j.column(k).into_owned();
                assert!(
                    (arm - ours).norm() < 0.02 * ours.norm().max(1.0),
                    "{seg:?} s {s} axis {k}: the arm {arm:?}, ours {ours:?}"
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 27);
}

/// docs/avoidance.md § The elbow's authority: a ball straight out from the
/// S–W line beyond the elbow, and a reference that folds the arm (the tool
/// pulled 12 cm toward the shoulder), so that the elbow rises into it.
/// Turning the arm angle moves the elbow across that direction, so the
/// paper's elbow zone gains little; sharing the work with the tool
/// position keeps the stand-off.
#[test]
fn an_obstacle_the_arm_angle_cannot_turn_from_is_kept_off_by_the_tool() {
    let model = ArmModel::load("iiwa14").unwrap();
    let q = JointVector::from_row_slice(&[0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]);
    let p = forward(&model, &Isometry3::identity(), &q);
    let u = (p.w - p.s).normalize();
    let out = {
        let es = p.e - p.s;
        (es - u * es.dot(&u)).normalize()
    };
    let ball = p.e + out * 0.24;
    let pull = (p.s - p.w).normalize() * 0.25;
    let off = run_with(false, false, ball, pull, 0.0, Vec3::zeros());
    let paper = run_with(true, false, ball, pull, 0.0, Vec3::zeros());
    let shared = run_with(true, true, ball, pull, 0.0, Vec3::zeros());
    eprintln!(
        "least distance to the ball: {:.2} cm without avoidance, {:.2} cm by the arm angle alone, {:.2} cm shared",
        off * 100.0,
        paper * 100.0,
        shared * 100.0
    );
    assert!(off < 0.08, "the fold must bring the elbow in: {off}");
    assert!(shared > 0.10 - 0.005, "shared: {shared}");
    assert!(paper < 0.09, "the arm angle alone kept it too ({paper}): the case tests nothing");
}

/// The elbow zone with the arm stretched (issue 28 item 4): the elbow's
/// point on the obstacle's side, the arm straight (the iiwa14's joint 4 at
/// 0), so that neither the arm angle (no lever) nor the elbow's tool
/// Jacobian (no finite derivative) can move it. The zone's share then
/// takes the arm as one straight link from S and gives the whole distance
/// to the tool: moved by it (configuration control, the arm angle held),
/// the elbow's point gains distance from P. Almost straight (joint 4 at
/// −0.1 rad), the arm angle is asked for at most a radian and the tool
/// takes the rest.
#[test]
fn a_stretched_arms_elbow_is_moved_off_its_obstacle_by_the_tool() {
    use controller::avoidance::{ARM_ANGLE_REACH, elbow_share};
    use controller::detection::{Proximity, Zone};
    use controller::kinematics::Segment;
    let model = ArmModel::load("iiwa14").unwrap();
    let v = model.arm_angle_reference;
    let base = Isometry3::identity();
    let prox_at = |pose: &controller::kinematics::ArmPose| {
        let u = (pose.w - pose.s).normalize();
        let side = u.cross(&Vec3::z()).normalize();
        Proximity {
            object: 0,
            feature: 0,
            category: Category::ArmVehicle,
            segment: Segment::UpperArm,
            s: 1.0,
            distance: 0.02,
            p: pose.e + side * 0.08,
            q: pose.e,
            link_radius: 0.06,
            stand_off: 0.1,
            zone: Zone::Elbow,
        }
    };
    let q = JointVector::from_row_slice(&[0.3, 0.6, 0.0, 0.0, 0.0, 0.8, 0.0]);
    let pose = forward(&model, &base, &q);
    let prox = prox_at(&pose);
    let pts = ArmPoints::with_reference(&pose, v);
    let sh = elbow_share(&pts, &prox, 0.5, 0.01).expect("a stretched arm's elbow zone has a share");
    let (phi, tool) = sh.split(0.01);
    assert_eq!(phi, 0.0, "no lever: the arm angle takes nothing");
    assert!(tool.norm() > 0.005, "the tool takes the distance: {tool:?}");
    let mut target = TaskTarget::of(&pose, &v);
    target.position += tool;
    let cc = Params::servo(&model, 0.0025, 50);
    let mut qq = q;
    for _ in 0..40 {
        qq = config_control::solve(&model, &base, &qq, &target, &cc).q;
    }
    let after = forward(&model, &base, &qq);
    let gained = (after.e - prox.p).norm() - (prox.q - prox.p).norm();
    assert!(gained > 0.004, "the elbow gained {:.2} mm", gained * 1e3);

    let q = JointVector::from_row_slice(&[0.3, 0.6, 0.0, -0.1, 0.0, 0.8, 0.0]);
    let pose = forward(&model, &base, &q);
    let pts = ArmPoints::with_reference(&pose, v);
    let sh = elbow_share(&pts, &prox_at(&pose), 0.5, 0.01).unwrap();
    let (phi, tool) = sh.split(0.05);
    assert!(phi.abs() <= ARM_ANGLE_REACH + 1e-12, "φ_f {phi}");
    assert!(tool.norm() > 0.0, "the tool takes what the arm angle cannot");
}
