//! Proximity sensors (`controller::sensing`, docs/sensing.md): a sensor
//! rides rigidly on its link; a reading becomes the ball that holds its
//! cone's cap, seen by detection (in the zone of the part it is near) and
//! by the guard; bad readings are refused and counted; a silent sensor
//! keeps its obstacle and slows the arm.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use controller::detection::{Category, Detector, Zone, margins};
use controller::geometry::LineSegment;
use controller::geometry::segment::point_segment;
use controller::kinematics::{Segment, forward};
use controller::scene::Scene;
use controller::sensing::{RangeRefused, Reading, Sensing, SensingParams, cap_radius};
use controller::{JointVector, Vec3};

mod common;

/// An upright RRC arm and two sensors: one on its tool tip looking along
/// the tool, one on the forearm looking along +y (across it).
fn scene() -> Scene {
    // At home the RRC's forearm runs along +y: +x is across it.
    scene_of("rrc-k1207i", "[0.0, -90.0, 0.0]", "[1.0, 0.0, 0.0]")
}

fn scene_of(model: &str, base_rpy: &str, side: &str) -> Scene {
    let sensors = r#"
[[sensor]]
name = "tip"
arm = "arm"
segment = "tool"
at = 1.0
toward = [0.0, 0.0, -1.0]
half_angle = 12.5
range = [0.02, 0.6]
noise = 0.001

[[sensor]]
name = "side"
arm = "arm"
segment = "forearm"
at = 0.5
toward = SIDE
half_angle = 10.0
range = [0.02, 0.6]
stand_off = 0.08
"#;
    let text = common::one_arm_scene("sensed", model, base_rpy) + &sensors.replace("SIDE", side);
    Scene::from_toml_str(&text, "sensed.toml", None).unwrap()
}

fn random_q(seed: &mut u64, limits: &[(f64, f64); 7]) -> JointVector {
    JointVector::from_fn(|i, _| {
        *seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        let u = (*seed >> 11) as f64 / (1u64 << 53) as f64;
        let (lo, hi) = limits[i];
        lo + (hi - lo) * (0.05 + 0.9 * u)
    })
}

#[test]
fn a_sensor_rides_rigidly_on_its_link() {
    // Whatever the joints, the forearm sensor stays on the forearm's
    // capsule surface at the same place along it, and its axis keeps its
    // angle to the forearm; the tip sensor stays at the tool tip looking
    // along W–T. Checked on the capsules forward kinematics gives, not on
    // the sensor's own transform. The iiwa's forearm E–W lies on joint 5's
    // axis, so it is rigid in link 5 (the RRC's and the Panda's are not:
    // their sensors ride on the link, off the S–E–W abstraction;
    // docs/sensing.md).
    let s = scene_of("iiwa14", "[0.0, 0.0, 0.0]", "[0.0, 1.0, 0.0]");
    let db = &s.database;
    let a = &db.arms[0];
    let limits: [(f64, f64); 7] = std::array::from_fn(|i| (a.model.q_min[i], a.model.q_max[i]));
    let side = &db.sensors[1];
    let tip = &db.sensors[0];
    let pose0 = a.pose;
    let (o0, u0) = side.ray(&pose0);
    let f0 = pose0.capsule(Segment::Forearm, &a.model);
    let axis0 = (f0.b - f0.a).normalize();
    assert!((u0 - Vec3::y()).norm() < 1e-9, "placed looking along +y: {u0}");
    assert!(axis0.dot(&Vec3::y()).abs() < 0.9, "the forearm is across +y at the scene pose");
    let angle0 = axis0.dot(&u0);
    let tip_angle = (pose0.t - pose0.w).normalize().dot(&tip.ray(&pose0).1);
    let mut seed = 7;
    for _ in 0..200 {
        let q = random_q(&mut seed, &limits);
        let pose = forward(&a.model, &a.base, &q);
        let f = pose.capsule(Segment::Forearm, &a.model);
        let (o, u) = side.ray(&pose);
        let c = point_segment(&LineSegment::new(f.a, f.b), &o);
        assert!((c.distance - f.radius).abs() < 1e-9, "off the forearm's surface: {}", c.distance - f.radius);
        assert!((c.s - 0.5).abs() < 1e-9, "moved along the forearm: s = {}", c.s);
        assert!(((f.b - f.a).normalize().dot(&u) - angle0).abs() < 1e-9);
        let (ot, ut) = tip.ray(&pose);
        let wt = (pose.t - pose.w).normalize();
        assert!((wt.dot(&ut) - tip_angle).abs() < 1e-9, "the tip sensor turns with the tool");
        assert!(((ot - pose.t).norm() - a.model.radii.tool).abs() < 1e-9, "on the tool's end cap");
    }
    // At the scene's pose the side sensor's origin is across the forearm toward +y.
    assert!((o0 - ((f0.a + f0.b) / 2.0 + Vec3::y() * f0.radius)).norm() < 1e-9);
}

#[test]
fn a_reading_is_the_ball_of_its_cap_in_the_zone_of_the_part_it_is_near() {
    let mut s = scene();
    let db = &mut s.database;
    let mut sensing = Sensing::new(db, SensingParams::default());
    let mut det = Detector::new(db);
    // The side sensor sees something 12 cm off the forearm: twice (the
    // first, a jump from nothing, waits for the second to confirm it).
    for (k, stamp) in [1_000, 11_000].into_iter().enumerate() {
        sensing.on_reading(db, 1, &Reading { stamp, range: Some(0.12) }, k as f64 * 0.01).unwrap();
        sensing.update(db, k as f64 * 0.01);
        let r = det.detect(db, 0);
        let e = r.zones.get(Zone::Elbow).filter(|p| p.category == Category::Sensor);
        assert_eq!(e.is_some(), k == 1, "a first short range waits for confirmation");
    }
    let r = det.detect(db, 0).clone();
    let e = r.zones.get(Zone::Elbow).unwrap();
    let side = &db.sensors[1];
    let (o, u) = side.ray(&db.arms[0].pose);
    let radius = cap_radius(0.12, side.half_angle, 0.0);
    // Independent: the ball's surface distance to the forearm's capsule by
    // sampling the centre line.
    let f = db.arms[0].pose.capsule(Segment::Forearm, &db.arms[0].model);
    let centre = o + u * 0.12;
    let sampled = (0..=2000)
        .map(|i| (f.a + (f.b - f.a) * (f64::from(i) / 2000.0) - centre).norm())
        .fold(f64::INFINITY, f64::min)
        - f.radius
        - radius;
    assert!((e.distance - sampled).abs() < 1e-4, "{} against {}", e.distance, sampled);
    assert_eq!(e.segment, Segment::Forearm);
    assert_eq!(db.objects[e.object].name, "sensed/side");
    assert!((e.stand_off - 0.08).abs() < 1e-12, "the sensor's own stand-off");
    // The tool-tip zone sees it farther, from its own part (zones by portions).
    assert!(r.zones.get(Zone::ToolTip).is_none_or(|p| p.object != e.object || p.distance > e.distance));
    // And the guard's margins do, as a moving obstacle.
    let a = &db.arms[0];
    let floors: Vec<f64> = db.objects.iter().map(|o| 0.5 * o.stand_off).collect();
    let m = margins(db, 0, &a.pose.capsules(&a.model), &floors, 0.3);
    assert!((m.moving[1] - (sampled - 0.04)).abs() < 1e-4, "forearm margin {} ", m.moving[1]);
    assert_eq!(m.segment[1], 0.3, "not a static obstacle");
}

#[test]
fn bad_readings_are_refused_and_counted() {
    let mut s = scene();
    let db = &mut s.database;
    let mut sensing = Sensing::new(db, SensingParams::default());
    let r = |stamp, range| Reading { stamp, range };
    assert_eq!(sensing.on_reading(db, 0, &r(10, Some(f64::NAN)), 0.0), Err(RangeRefused::NonFinite));
    assert_eq!(sensing.on_reading(db, 0, &r(10, Some(f64::INFINITY)), 0.0), Err(RangeRefused::NonFinite));
    assert!(matches!(
        sensing.on_reading(db, 0, &r(10, Some(0.01)), 0.0),
        Err(RangeRefused::OutOfRange { .. })
    ));
    assert!(matches!(
        sensing.on_reading(db, 0, &r(10, Some(0.7)), 0.0),
        Err(RangeRefused::OutOfRange { .. })
    ));
    assert!(matches!(
        sensing.on_reading(db, 0, &r(10, Some(-0.1)), 0.0),
        Err(RangeRefused::OutOfRange { .. })
    ));
    assert_eq!(sensing.on_reading(db, 9, &r(10, Some(0.2)), 0.0), Err(RangeRefused::UnknownSensor));
    sensing.on_reading(db, 0, &r(10, Some(0.3)), 0.0).unwrap();
    assert_eq!(sensing.on_reading(db, 0, &r(10, Some(0.3)), 0.0), Err(RangeRefused::OutOfOrder(10)));
    assert_eq!(sensing.on_reading(db, 0, &r(5, Some(0.3)), 0.0), Err(RangeRefused::OutOfOrder(5)));
    let c = sensing.counters;
    assert_eq!((c.non_finite, c.out_of_range, c.unknown_sensor, c.out_of_order, c.accepted), (2, 3, 1, 2, 1));
    let c = sensing.counters;
    assert_eq!(c.refused(), 8);
    // None of the refused ones put anything in the database.
    sensing.update(db, 0.0);
    assert!(!db.sensed[0].present, "0.3 m from nothing waits for confirmation");
    // A sensor whose clock began again: after ten readings in a row
    // stamped before the last taken one (the two above count), it is
    // taken afresh, not refused for ever.
    let mut refused = 0;
    for k in 0..20 {
        if sensing.on_reading(db, 0, &Reading { stamp: k, range: Some(0.3) }, 0.0).is_err() {
            refused += 1;
        }
    }
    assert_eq!(refused, 7, "the restarted stream's first readings are refused, then it is taken");
    assert_eq!(sensing.counters.restarts, 1);
    assert_eq!(sensing.counters.refused(), 15);
}

#[test]
fn a_stuck_range_is_refused_once_the_sensor_moves_along_its_axis_and_not_otherwise() {
    let mut s = scene();
    let db = &mut s.database;
    let params = SensingParams::default();
    let mut sensing = Sensing::new(db, params);
    let mut q = db.arms[0].pose.q;
    // Still: the same range for ever is a true reading.
    for k in 0..100 {
        sensing.on_reading(db, 1, &Reading { stamp: k, range: Some(0.25) }, 0.0).unwrap();
    }
    // The base turning moves the tip sensor (looking down) across its
    // axis: a slide over a surface keeps a true range. Never stuck.
    let q_start = q;
    for k in 0..300 {
        q[0] += 0.002;
        db.set_joints(0, &q).unwrap();
        let (_, u) = db.sensors[0].ray(&db.arms[0].pose);
        assert!(u.z < -0.99);
        sensing.on_reading(db, 0, &Reading { stamp: k, range: Some(0.25) }, 0.0).unwrap();
    }
    q = q_start;
    db.set_joints(0, &q).unwrap();
    // The same turn moves the side sensor (looking along +x) along its
    // axis, about 1.3 mm per reading, with the range frozen.
    let mut refused = None;
    for k in 100..400 {
        q[0] += 0.002;
        db.set_joints(0, &q).unwrap();
        if let Err(e) = sensing.on_reading(db, 1, &Reading { stamp: k, range: Some(0.25) }, 0.0) {
            refused = Some((k, e));
            break;
        }
    }
    let (k, e) = refused.expect("a frozen range on a moving sensor is found stuck");
    assert!(matches!(e, RangeRefused::Stuck(n) if n >= params.stuck_after));
    assert!(k - 100 < 60, "found after {} readings", k - 100);
    // A changing range is taken again.
    q[0] += 0.002;
    db.set_joints(0, &q).unwrap();
    sensing.on_reading(db, 1, &Reading { stamp: 1000, range: Some(0.2501) }, 0.0).unwrap();
}

#[test]
fn a_spurious_short_range_is_dropped_and_a_confirmed_one_taken() {
    let mut s = scene();
    let db = &mut s.database;
    let mut sensing = Sensing::new(db, SensingParams::default());
    let mut t = 0.0;
    let mut read = |sensing: &mut Sensing, db: &mut controller::detection::Database, stamp, range| {
        t += 0.01;
        sensing.on_reading(db, 0, &Reading { stamp, range: Some(range) }, t).unwrap();
        sensing.update(db, t);
        db.sensed[0]
    };
    // Steady at 30 cm (confirmed by the second reading).
    read(&mut sensing, db, 1, 0.30);
    let steady = read(&mut sensing, db, 2, 0.30);
    assert!(steady.present);
    // One reading at 4 cm, then 30 cm again: the short one never shows.
    let spike = read(&mut sensing, db, 3, 0.04);
    assert!((spike.center - steady.center).norm() < 1e-9, "the spike is held back");
    let after = read(&mut sensing, db, 4, 0.30);
    assert!((after.center - steady.center).norm() < 1e-9);
    assert_eq!(sensing.counters.unconfirmed, 1);
    // Two at 4 cm: the second confirms it.
    read(&mut sensing, db, 5, 0.04);
    let near = read(&mut sensing, db, 6, 0.04);
    let (o, u) = db.sensors[0].ray(&db.arms[0].pose);
    assert!((near.center - (o + u * 0.04)).norm() < 1e-9);
}

#[test]
fn a_silent_sensor_keeps_its_obstacle_stops_its_growth_and_slows_the_arm() {
    let mut s = scene();
    let db = &mut s.database;
    let p = SensingParams::default();
    let mut sensing = Sensing::new(db, p);
    // Never heard from: silent from the start.
    assert_eq!(sensing.update(db, 0.0), 2);
    assert_eq!(sensing.speed_scale(), p.silent_speed_scale);
    for (stamp, t) in [(1, 0.0), (2, 0.01)] {
        sensing.on_reading(db, 0, &Reading { stamp, range: Some(0.2) }, t).unwrap();
        sensing.on_reading(db, 1, &Reading { stamp, range: None }, t).unwrap();
    }
    assert_eq!(sensing.update(db, 0.01), 0);
    assert_eq!(sensing.speed_scale(), 1.0);
    let r0 = db.sensed[0].radius;
    // Half the age limit later: grown by the obstacle speed.
    sensing.update(db, 0.01 + p.max_age / 2.0);
    assert!((db.sensed[0].radius - r0 - p.obstacle_speed * p.max_age / 2.0).abs() < 1e-12);
    assert_eq!(sensing.silent, 0);
    // Long silent: kept, grown only by max_age's worth, and the arm slows.
    assert_eq!(sensing.update(db, 5.0), 2);
    assert!(db.sensed[0].present, "a silent sensor's obstacle is not dropped");
    assert!((db.sensed[0].radius - r0 - p.obstacle_speed * p.max_age).abs() < 1e-12);
    assert_eq!(sensing.speed_scale(), p.silent_speed_scale);
    assert!(sensing.counters.silent_cycles >= 2);
    // Sensing off: nothing sensed, no slowing.
    sensing.set_enabled(false);
    sensing.update(db, 5.0);
    assert!(!db.sensed[0].present);
    assert_eq!(sensing.speed_scale(), 1.0);
}

#[test]
fn the_arm_itself_seen_by_a_sensor_is_not_an_obstacle() {
    // The tip sensor looks away from the arm: a short range is no self hit.
    let mut s = scene();
    let db = &mut s.database;
    let mut sensing = Sensing::new(db, SensingParams::default());
    for k in 0..2 {
        sensing.on_reading(db, 0, &Reading { stamp: k, range: Some(0.05) }, 0.0).unwrap();
    }
    assert_eq!(sensing.counters.self_hits, 0);
    // A sensor on the upper arm that looks at the forearm's middle from
    // the upper arm's middle sees the arm: a reading that lands on the
    // forearm is dropped.
    let home = scene();
    let a = &home.database.arms[0];
    let (up, fore) =
        (a.pose.capsule(Segment::UpperArm, &a.model), a.pose.capsule(Segment::Forearm, &a.model));
    let toward = (fore.a + fore.b) / 2.0 - (up.a + up.b) / 2.0;
    let text = common::one_arm_scene("self", "rrc-k1207i", "[0.0, -90.0, 0.0]")
        + &format!(
            "[[sensor]]\nname = \"back\"\narm = \"arm\"\nsegment = \"upper_arm\"\nat = 0.5\n\
             toward = [{}, {}, {}]\nhalf_angle = 10.0\nrange = [0.0, 1.0]\n",
            toward.x, toward.y, toward.z
        );
    let mut s = Scene::from_toml_str(&text, "self.toml", None).unwrap();
    let db = &mut s.database;
    let mut sensing = Sensing::new(db, SensingParams::default());
    let a = &db.arms[0];
    let (o, u) = db.sensors[0].ray(&a.pose);
    // The range at which the axis meets the forearm's centre line, if it does.
    let f = a.pose.capsule(Segment::Forearm, &a.model);
    let hit = (0..1000)
        .map(|i| f64::from(i) * 0.001)
        .find(|r| point_segment(&LineSegment::new(f.a, f.b), &(o + u * *r)).distance < f.radius * 0.5);
    let r = hit.expect("the upper arm's sensor looks at the forearm in this pose");
    sensing.on_reading(db, 0, &Reading { stamp: 1, range: Some(r) }, 0.0).unwrap();
    sensing.on_reading(db, 0, &Reading { stamp: 2, range: Some(r) }, 0.0).unwrap();
    assert_eq!(sensing.counters.self_hits, 2);
    sensing.update(db, 0.0);
    assert!(!db.sensed[0].present);
}

#[test]
fn a_coherent_detector_sees_a_sensed_obstacle_the_cycle_it_appears() {
    // The detector carries bounds for fixed obstacles; a sensed one may
    // jump from nothing to 3 cm between two cycles and must be reported at
    // once (never skipped on an old bound).
    let mut s = scene();
    let db = &mut s.database;
    let mut coherent = Detector::new(db);
    let mut fresh = Detector::new(db);
    fresh.set_coherent(false);
    let mut sensing = Sensing::new(db, SensingParams::default());
    let mut q = db.arms[0].pose.q;
    for k in 0..200i32 {
        q[1] += 0.001;
        db.set_joints(0, &q).unwrap();
        let range = if (k / 20) % 2 == 0 { None } else { Some(0.03 + 0.002 * f64::from(k % 20)) };
        // Twice (a jump from nothing waits for a second reading).
        for n in 0..2 {
            let r = Reading { stamp: 2 * i64::from(k) + n, range };
            sensing.on_reading(db, 0, &r, f64::from(k) * 0.0025).unwrap();
        }
        sensing.update(db, f64::from(k) * 0.0025);
        let a = coherent.detect(db, 0).clone();
        let b = fresh.detect(db, 0).clone();
        assert_eq!(a.zones, b.zones, "cycle {k}");
        let sensed = a.within.iter().any(|p| p.category == Category::Sensor);
        assert_eq!(sensed, range.is_some(), "cycle {k}");
    }
}

#[test]
fn a_broken_sensor_table_is_refused_with_its_name_and_line() {
    let base = r#"
name = "bad"
length_unit = "m"
angle_unit = "deg"
tool_zone = 0.1
detection_threshold = 0.4
stand_off = 0.1
[[arm]]
name = "arm"
model = "rrc-k1207i"
[[sensor]]
name = "s"
arm = "arm"
segment = "tool"
at = 1.0
toward = [0.0, 0.0, -1.0]
half_angle = 10.0
range = [0.02, 0.6]
"#;
    assert!(Scene::from_toml_str(base, "bad.toml", None).is_ok());
    for (from, to, says) in [
        ("half_angle = 10.0", "half_angle = 60.0", "half_angle"),
        ("half_angle = 10.0", "half_angle = nan", "half_angle"),
        ("range = [0.02, 0.6]", "range = [0.6, 0.02]", "range"),
        ("at = 1.0", "at = 1.5", "`at`"),
        ("toward = [0.0, 0.0, -1.0]", "toward = [0.0, 0.0, 0.0]", "toward"),
        ("arm = \"arm\"\nsegment", "arm = \"other\"\nsegment", "unknown arm"),
        ("segment = \"tool\"", "segment = \"wrist\"", "segment `wrist`"),
        ("range = [0.02, 0.6]", "range = [0.02, 0.6]\nrate = 0.0", "rate"),
        ("range = [0.02, 0.6]", "range = [0.02, 0.6]\nnoise = -1.0", "noise"),
        ("range = [0.02, 0.6]", "range = [0.02, 0.6]\ncolour = 1", "unknown field"),
    ] {
        let text = base.replace(from, to);
        let e = Scene::from_toml_str(&text, "bad.toml", None).expect_err(to).to_string();
        assert!(e.contains(says), "`{to}`: {e}");
        assert!(e.contains("bad.toml"), "{e}");
    }
    // Two sensors of one name.
    let twice = format!("{base}\n{}", &base[base.find("[[sensor]]").unwrap()..]);
    let e = Scene::from_toml_str(&twice, "bad.toml", None).unwrap_err().to_string();
    assert!(e.contains("used twice"), "{e}");
}
