//! Detection: zones on geometry whose answer is known by hand, obstacle
//! lists checked against an all-pairs search, moving arms, sensors, and
//! broken scene files.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)] // test code

mod common;

use controller::detection::{Category, Database, Detector, FeatureShape, Zone, ZoneRule};
use controller::geometry::LineSegment;
use controller::geometry::sphere::Sphere;
use controller::kinematics::Segment;
use controller::model::ArmModel;
use controller::scene::Scene;
use controller::{JointVector, Vec3};
use nalgebra::Isometry3;

/// An iiwa at the origin with q1 = q3 = q5 = q7 = 0: the whole arm lies in
/// the x–z plane, so an obstacle straight out along y from a point of a
/// link is nearest to that point, at a distance known by hand.
fn iiwa_db(q4: f64, tool_zone: f64) -> Database {
    let mut db = Database::new(tool_zone, 0.5, 0.1).unwrap();
    let model = ArmModel::load("iiwa14").unwrap();
    let mut q = JointVector::zeros();
    q[1] = 0.2;
    q[3] = q4;
    q[5] = 0.4;
    db.add_arm("a", model, Isometry3::identity(), q, None).unwrap();
    db
}

fn sphere(c: Vec3, r: f64) -> Vec<FeatureShape> {
    vec![FeatureShape::Sphere(Sphere { center: c, radius: r })]
}

/// The planar iiwa (D = 3 cm) with three spheres beside it, one by each
/// zone's part: "tip" 25 cm from a point 1.5 cm from T (within D: the
/// tool-tip part), "wrist" 15 cm from a point 5 cm from T (the wrist part;
/// the forearm's surface there is 0.8 cm farther: its radius is 1 cm larger
/// but its end W is 7.6 cm away), "elbow" 30 cm from mid upper arm.
/// Returns the database and those three arm points.
fn three_spheres(rule: ZoneRule) -> (Database, Vec3, Vec3, Vec3) {
    let mut db = iiwa_db(-0.3, 0.03);
    db.set_zone_rule(rule);
    let a = db.arms[0].pose;
    let (s, e, w, t) = (a.s, a.e, a.w, a.t);
    assert!(a.axes.iter().all(|ax| ax.y.abs() < 1e-12 || ax.y.abs() > 1.0 - 1e-12), "arm not planar");
    let y = Vec3::y();
    let tool_dir = (t - w).normalize();
    let q_tip = t - tool_dir * 0.015;
    let q_wrist = t - tool_dir * 0.05;
    let q_elbow = s + (e - s) * 0.5;
    db.add_object("tip", Category::ArmVehicle, None, sphere(q_tip + y * 0.25, 0.05)).unwrap();
    db.add_object("wrist", Category::ArmVehicle, None, sphere(q_wrist - y * 0.15, 0.0)).unwrap();
    db.add_object("elbow", Category::ArmVehicle, None, sphere(q_elbow + y * 0.30, 0.05)).unwrap();
    db.build_lists();
    (db, q_tip, q_wrist, q_elbow)
}

#[test]
fn under_the_papers_rule_zones_follow_where_the_nearest_arm_point_lies() {
    let (db, q_tip, q_wrist, q_elbow) = three_spheres(ZoneRule::NearestPoint);
    let y = Vec3::y();
    let mut det = Detector::new(&db);
    let r = det.detect(&db, 0).clone();
    let m = ArmModel::load("iiwa14").unwrap();
    let tip = r.zones.tool_tip.expect("tool-tip zone");
    assert_eq!(db.objects[tip.object].name, "tip");
    // By hand: centre 25 cm from the link's axis, sphere radius 5 cm, less the link radius.
    assert!((tip.distance - (0.25 - 0.05 - m.radii.tool)).abs() < 1e-9, "{}", tip.distance);
    assert!((tip.q - q_tip).norm() < 1e-9);
    assert_eq!(tip.segment, Segment::Tool);
    let wr = r.zones.wrist.expect("wrist zone");
    assert_eq!(db.objects[wr.object].name, "wrist");
    assert!((wr.distance - (0.15 - m.radii.tool)).abs() < 1e-9);
    assert!((wr.q - q_wrist).norm() < 1e-9);
    let el = r.zones.elbow.expect("elbow zone");
    assert_eq!(db.objects[el.object].name, "elbow");
    assert!((el.distance - (0.30 - 0.05 - m.radii.upper_arm)).abs() < 1e-9);
    assert!((el.s - 0.5).abs() < 1e-9);
    assert!((el.link_radius - m.radii.upper_arm).abs() < 1e-12);
    // |Q − P| = d_m + d_t (docs/method.md §5), P on the sphere's surface.
    assert!(((el.q - el.p).norm() - (el.distance + el.link_radius)).abs() < 1e-9);
    assert!(((el.p - (q_elbow + y * 0.30)).norm() - 0.05).abs() < 1e-9);
    // The three spheres plus the arm's own upper arm (self, seen from the tool link).
    let named: Vec<&str> = r.within.iter().map(|p| db.objects[p.object].name.as_str()).collect();
    for n in ["tip", "wrist", "elbow"] {
        assert!(named.contains(&n), "{named:?}");
    }
}

#[test]
fn under_the_portion_rule_each_zone_sees_the_obstacle_nearest_its_own_part() {
    // The same three spheres as above. The "wrist" sphere, 5 cm from T, is
    // also the nearest to the tool-tip part (the last 3 cm of W–T): by hand,
    // from that part's end 2 cm away along the axis, √(15² + 2²) cm less the
    // tool's radius, against the "tip" sphere's 20 cm less the radius.
    assert_eq!(iiwa_db(-0.3, 0.03).zone_rule, ZoneRule::Portions, "the default");
    let (db, ..) = three_spheres(ZoneRule::Portions);
    let a = db.arms[0].pose;
    let (w, t) = (a.w, a.t);
    let tool_dir = (t - w).normalize();
    let r = Detector::new(&db).detect(&db, 0).clone();
    let m = ArmModel::load("iiwa14").unwrap();
    let tip = r.zones.tool_tip.expect("tool-tip zone");
    assert_eq!(db.objects[tip.object].name, "wrist");
    let by_hand = (0.15f64.powi(2) + 0.02f64.powi(2)).sqrt() - m.radii.tool;
    assert!((tip.distance - by_hand).abs() < 1e-9, "{} vs {by_hand}", tip.distance);
    // Q is the tool-tip part's end, D from T, and s is along the whole W–T.
    assert!((tip.q - (t - tool_dir * 0.03)).norm() < 1e-9);
    assert!((tip.s - (1.0 - 0.03 / (t - w).norm())).abs() < 1e-9, "s = {}", tip.s);
    let wr = r.zones.wrist.expect("wrist zone");
    assert_eq!(db.objects[wr.object].name, "wrist");
    assert!((wr.distance - (0.15 - m.radii.tool)).abs() < 1e-9);
    // The forearm's end W is 7.6 cm from the "wrist" sphere's foot: nearer
    // than the "elbow" sphere is to the upper arm, so the elbow zone sees it
    // too (exact values: the random test below).
    let el = r.zones.elbow.expect("elbow zone");
    assert_eq!(db.objects[el.object].name, "wrist");
    assert_eq!(el.segment, Segment::Forearm);
    assert!(el.distance < 0.30 - 0.05 - m.radii.upper_arm);
    // Each object is listed once, at its nearest approach.
    let wrist_listed: Vec<_> = r.within.iter().filter(|p| db.objects[p.object].name == "wrist").collect();
    assert_eq!(wrist_listed.len(), 1);
    assert!((wrist_listed[0].distance - wr.distance).abs() < 1e-12);
}

#[test]
fn an_obstacle_sliding_along_the_tool_changes_each_zones_distance_continuously() {
    // A sphere 12 cm to the side of the tool slides from W to T in 1 mm
    // steps. Under the portion rule the wrist zone keeps seeing it, and each
    // zone's distance moves by at most the step (a distance to a fixed part
    // of the arm is 1-Lipschitz in the obstacle's position). Under the
    // paper's rule the wrist zone loses it as its nearest point crosses D.
    let base = iiwa_db(-0.3, 0.05);
    let a = base.arms[0].pose;
    let (w, t) = (a.w, a.t);
    let len = (t - w).norm();
    let steps = (len / 0.001) as usize;
    for rule in [ZoneRule::Portions, ZoneRule::NearestPoint] {
        let mut prev: Option<[Option<f64>; 2]> = None;
        let (mut wrist_lost, mut worst_jump) = (0, 0.0f64);
        for i in 0..=steps {
            let mut db = base.clone();
            db.set_zone_rule(rule);
            let c = w + (t - w) * (i as f64 / steps as f64) + Vec3::y() * 0.12;
            db.add_object("ball", Category::ArmVehicle, None, sphere(c, 0.02)).unwrap();
            db.build_lists();
            let r = Detector::new(&db).detect(&db, 0).clone();
            let ball = |z: Option<controller::detection::Proximity>| {
                z.filter(|p| db.objects[p.object].name == "ball").map(|p| p.distance)
            };
            let now = [ball(r.zones.tool_tip), ball(r.zones.wrist)];
            if let Some(p) = prev {
                for z in 0..2 {
                    match (p[z], now[z]) {
                        (Some(a), Some(b)) => worst_jump = worst_jump.max((a - b).abs()),
                        (Some(_), None) if z == 1 => wrist_lost += 1,
                        _ => {}
                    }
                }
            }
            prev = Some(now);
        }
        match rule {
            ZoneRule::Portions => {
                assert_eq!(wrist_lost, 0, "the wrist zone lost the ball");
                assert!(worst_jump <= 0.001 + 1e-9, "a zone's distance jumped by {worst_jump}");
            }
            ZoneRule::NearestPoint => assert_eq!(wrist_lost, 1, "the paper's rule hands the ball over once"),
        }
    }
}

#[test]
fn each_zones_distance_is_the_nearest_to_its_part_of_the_arm() {
    // Random poses of every arm in the shipped scenes: each zone's reported
    // distance equals an all-pairs search over that zone's part of the arm,
    // split at D by the test itself.
    let mut rng = common::rng(21);
    let (mut checked, mut several) = ([0usize; 3], [0usize; 3]);
    for name in controller::scene::BUILTIN_NAMES {
        let mut db = Scene::load(name).unwrap().database;
        let mut det = Detector::new(&db);
        for _ in 0..200 {
            for arm in 0..db.arms.len() {
                let q = common::random_q(&db.arms[arm].model, &mut rng, 0.0);
                db.set_joints(arm, &q).unwrap();
            }
            let arm = 0;
            let a = &db.arms[arm];
            let caps = a.pose.capsules(&a.model);
            let (wp, tp) = (caps[2].a, caps[2].b);
            let split = tp + (wp - tp).normalize() * db.tool_zone.min((tp - wp).norm());
            let parts: [Vec<(usize, LineSegment)>; 3] = [
                vec![(2, LineSegment::new(split, tp))],
                vec![(2, LineSegment::new(wp, split))],
                vec![
                    (0, LineSegment::new(caps[0].a, caps[0].b)),
                    (1, LineSegment::new(caps[1].a, caps[1].b)),
                ],
            ];
            let report = det.detect(&db, arm).clone();
            for (zi, zone) in Zone::ALL.into_iter().enumerate() {
                let pairs = all_pairs_over(&db, arm, &parts[zi]);
                let oracle = pairs.iter().map(|(_, d)| *d).fold(f64::INFINITY, f64::min);
                // Every object's nearest to this part, the nearest three
                // within the threshold: the zone's obstacles, in order.
                let mut per_object: Vec<(usize, f64)> = Vec::new();
                for (f, d) in &pairs {
                    let o = db.features[*f].object;
                    match per_object.iter_mut().find(|(x, _)| *x == o) {
                        Some(e) => e.1 = e.1.min(*d),
                        None => per_object.push((o, *d)),
                    }
                }
                per_object.retain(|(_, d)| *d <= db.threshold);
                per_object.sort_by(|a, b| a.1.total_cmp(&b.1));
                per_object.truncate(controller::detection::OBJECTS_PER_ZONE);
                let got: Vec<(usize, f64)> = report.zones.all(zone).map(|p| (p.object, p.distance)).collect();
                assert_eq!(got.len(), per_object.len(), "{name} {zone:?}: {got:?} vs {per_object:?}");
                for ((o, d), (oo, od)) in got.iter().zip(&per_object) {
                    assert!((d - od).abs() < 1e-9, "{name} {zone:?}: {got:?} vs {per_object:?}");
                    // Two objects at one distance may come in either order.
                    assert!(o == oo || per_object.iter().any(|(x, e)| x == o && (e - d).abs() < 1e-9));
                }
                several[zi] += usize::from(got.len() > 1);
                match report.zones.get(zone) {
                    Some(p) => {
                        checked[zi] += 1;
                        assert!(
                            (p.distance - oracle).abs() < 1e-9,
                            "{name} {zone:?}: {} vs {oracle}",
                            p.distance
                        );
                    }
                    None => assert!(oracle > db.threshold - 1e-9, "{name} {zone:?}: missed {oracle}"),
                }
            }
        }
    }
    assert!(checked.iter().all(|&n| n > 20), "too few zones occupied to mean anything: {checked:?}");
    assert!(several.iter().all(|&n| n > 5), "too few zones hold two obstacles to mean anything: {several:?}");
    eprintln!("zones occupied {checked:?}, with two or more obstacles {several:?}");
}

#[test]
fn beyond_the_threshold_nothing_is_reported() {
    let mut db = iiwa_db(-0.5, 0.1);
    let t = db.arms[0].pose.t;
    db.add_object("far", Category::ArmVehicle, None, sphere(t + Vec3::new(0.0, 0.0, 1.0), 0.05)).unwrap();
    db.build_lists();
    let mut det = Detector::new(&db);
    let r = det.detect(&db, 0);
    // Only the arm's own upper arm (seen by its tool link) may be within 0.5 m.
    assert!(r.within.iter().all(|p| p.category == Category::SelfCollision), "{:?}", r.within);
}

/// All-pairs oracle: every feature against every capsule of the arm with
/// the plain geometry queries, no lists, no culling.
fn all_pairs_min(db: &Database, arm: usize) -> Vec<(usize, f64)> {
    let a = &db.arms[arm];
    let caps = a.pose.capsules(&a.model);
    let pieces: Vec<(usize, LineSegment)> =
        (0..3).map(|k| (k, LineSegment::new(caps[k].a, caps[k].b))).collect();
    all_pairs_over(db, arm, &pieces)
}

/// The same oracle over given pieces of the arm's centre lines (segment
/// index k, piece): the per-feature minimum surface distance.
fn all_pairs_over(db: &Database, arm: usize, pieces: &[(usize, LineSegment)]) -> Vec<(usize, f64)> {
    use controller::geometry::segment::segment_segment;
    let a = &db.arms[arm];
    let caps = a.pose.capsules(&a.model);
    let mut out = Vec::new();
    for (fi, f) in db.features.iter().enumerate() {
        let mut best = f64::INFINITY;
        for (k, seg) in pieces.iter().copied() {
            let cap = &caps[k];
            let d = match &f.shape {
                FeatureShape::ArmLink { arm: o, segment } => {
                    if *o == arm && !(k == 2 && *segment == Segment::UpperArm) {
                        continue;
                    }
                    let oa = &db.arms[*o];
                    let oc = oa.pose.capsule(*segment, &oa.model);
                    segment_segment(&seg, &LineSegment::new(oc.a, oc.b)).distance - oc.radius
                }
                FeatureShape::Edge { segment, radius } => segment_segment(&seg, segment).distance - radius,
                FeatureShape::Face(p) => controller::geometry::polygon::segment_polygon(&seg, p).distance,
                FeatureShape::Polyhedron(p) => {
                    controller::geometry::polyhedron::segment_polyhedron(&seg, p).distance
                }
                FeatureShape::Sphere(s) => controller::geometry::sphere::segment_sphere(&seg, s).distance,
                FeatureShape::Box(b) => controller::geometry::obb::segment_box(&seg, b).distance,
                FeatureShape::Mesh(m) => m.segment_distance_brute(&seg).distance,
                FeatureShape::Wall { bounds, wall } => bounds.wall(&seg, *wall).distance,
                FeatureShape::Sensed { slot } => match db.sensed[*slot] {
                    b if b.present => {
                        controller::geometry::segment::point_segment(&seg, &b.center).distance - b.radius
                    }
                    _ => f64::INFINITY,
                },
                FeatureShape::Cloud { slot } => {
                    let c = &db.clouds[*slot];
                    c.cloud.nearest_brute(&seg, f64::INFINITY).map_or(f64::INFINITY, |n| n.distance)
                        - c.camera.point_radius
                }
            } - cap.radius;
            best = best.min(d);
        }
        out.push((fi, best));
    }
    out
}

#[test]
fn obstacle_lists_never_leave_out_anything_reachable() {
    // Random configurations of every arm in both shipped scenes: whatever the
    // all-pairs search finds within the threshold, the detector reports.
    let mut rng = common::rng(20);
    for name in controller::scene::BUILTIN_NAMES {
        let mut db = Scene::load(name).unwrap().database;
        let mut det = Detector::new(&db);
        for _ in 0..300 {
            for arm in 0..db.arms.len() {
                let q = common::random_q(&db.arms[arm].model, &mut rng, 0.0);
                db.set_joints(arm, &q).unwrap();
            }
            for arm in 0..db.arms.len() {
                let truth = all_pairs_min(&db, arm);
                let report = det.detect(&db, arm).clone();
                for (f, d) in truth {
                    if d <= db.threshold {
                        let obj = db.features[f].object;
                        let got = report.within.iter().find(|p| p.object == obj);
                        let got = got.unwrap_or_else(|| {
                            panic!("{name}: arm {arm} misses {} at {d}", db.objects[obj].name)
                        });
                        assert!(
                            got.distance <= d + 1e-9,
                            "{name}: {} reported {} > true {d}",
                            db.objects[obj].name,
                            got.distance
                        );
                    }
                }
                // And what is reported is real: the per-object minimum matches the oracle's.
                for p in &report.within {
                    let oracle = all_pairs_min(&db, arm)
                        .into_iter()
                        .filter(|(f, _)| db.features[*f].object == p.object)
                        .map(|(_, d)| d)
                        .fold(f64::INFINITY, f64::min);
                    assert!(
                        (p.distance - oracle).abs() < 1e-9,
                        "{name}: {} {} vs {oracle}",
                        db.objects[p.object].name,
                        p.distance
                    );
                }
            }
        }
    }
}

#[test]
fn the_other_arm_is_a_moving_obstacle() {
    let mut db = Scene::load("rrc-lab").unwrap().database;
    let mut det = Detector::new(&db);
    let arm1 = db.arm_index("arm1").unwrap();
    let before =
        det.detect(&db, 0).within.iter().find(|p| p.category == Category::ArmArm).map(|p| p.distance);
    // Swing arm1 toward arm0 (joint 1 turns the whole arm about the vertical).
    let mut q = db.arms[arm1].pose.q;
    let mut closest = f64::INFINITY;
    for k in 0..36 {
        q[0] = -std::f64::consts::PI + k as f64 * 0.1745;
        q[1] = 1.2;
        db.set_joints(arm1, &q).unwrap();
        if let Some(p) = det.detect(&db, 0).within.iter().find(|p| p.category == Category::ArmArm) {
            closest = closest.min(p.distance);
            // Its P follows arm1's capsules: it lies on one of them (at their surface).
            let oa = &db.arms[arm1];
            let on_some = oa.pose.capsules(&oa.model).iter().any(|c| {
                let d =
                    controller::geometry::segment::point_segment(&LineSegment::new(c.a, c.b), &p.p).distance;
                (d - c.radius).abs() < 1e-9
            });
            assert!(on_some);
        }
    }
    assert!(closest < before.unwrap_or(f64::INFINITY), "moving arm1 never came closer");
}

#[test]
fn the_papers_face_test_only_sees_a_distal_end_inside_the_face() {
    // A square face 20 cm below the tool tip: both tests see it. A square off to the
    // side (along y, out of the arm's x–z plane): within the threshold of the tool
    // link, but no link's distal end projects inside it, so the paper's test misses it.
    let mut db = iiwa_db(-1.2, 0.1);
    let t = db.arms[0].pose.t;
    let sq = |c: Vec3, h: f64| {
        vec![FeatureShape::Face(
            controller::geometry::polygon::ConvexPolygon::new(vec![
                c + Vec3::new(-h, -h, 0.0),
                c + Vec3::new(h, -h, 0.0),
                c + Vec3::new(h, h, 0.0),
                c + Vec3::new(-h, h, 0.0),
            ])
            .unwrap(),
        )]
    };
    db.add_object("under", Category::ArmVehicle, None, sq(Vec3::new(t.x, t.y, t.z - 0.2), 0.05)).unwrap();
    db.add_object("aside", Category::ArmVehicle, None, sq(Vec3::new(t.x, t.y + 0.15, t.z - 0.2), 0.05))
        .unwrap();
    db.build_lists();
    let mut det = Detector::new(&db);
    let exact: Vec<usize> = det.detect(&db, 0).within.iter().map(|p| p.object).collect();
    db.face_method = controller::detection::FaceMethod::PaperEndpoint;
    let paper = det.detect(&db, 0).clone();
    let under = db.object_index("under").unwrap();
    let aside = db.object_index("aside").unwrap();
    assert!(exact.contains(&under) && exact.contains(&aside));
    assert!(!paper.within.iter().any(|p| p.object == aside));
    let p = paper.within.iter().find(|p| p.object == under).unwrap();
    // The paper's answer: the tool tip's height above the face, less the link radius.
    assert!((p.q - t).norm() < 1e-12 && (p.distance - (0.2 - p.link_radius)).abs() < 1e-9);
}

fn scene_err(text: &str) -> String {
    match Scene::from_toml_str(text, "bad.toml", None) {
        Ok(_) => panic!("accepted a broken scene"),
        Err(e) => e.to_string(),
    }
}

const HEAD: &str = "name = \"t\"\nlength_unit = \"m\"\nangle_unit = \"deg\"\ntool_zone = 0.1\ndetection_threshold = 0.4\nstand_off = 0.1\n";

fn with_object(body: &str) -> String {
    format!("{HEAD}\n[[object]]\nname = \"thing\"\n{body}\n")
}

#[test]
fn broken_scenes_name_the_file_the_object_and_the_reason() {
    let cases = [
        (
            with_object(
                "kind = \"faces\"\nvertices = [[0,0,0],[1,0,0],[1,1,0.2],[0,1,0]]\nfaces = [[0,1,2,3]]",
            ),
            "not planar",
        ),
        (
            with_object(
                "kind = \"faces\"\nvertices = [[0,0,0],[2,0,0],[0.5,0.5,0],[0,2,0]]\nfaces = [[0,1,2,3]]",
            ),
            "not convex",
        ),
        (
            with_object(
                "kind = \"polyhedron\"\nvertices = [[0,0,0],[1,0,0],[0,1,0],[0,0,1]]\nfaces = [[0,1,2],[0,1,3],[1,2,3],[0,3,2]]",
            ),
            "clockwise",
        ),
        (with_object("kind = \"edges\"\nvertices = [[0,0,0],[1,0,0]]\nedges = [[0,0]]"), "degenerate"),
        (with_object("kind = \"edges\"\nvertices = [[0,0,0],[1,0,0]]\nedges = [[0,5]]"), "out of range"),
        (with_object("kind = \"sphere\"\ncenter = [0,nan,0]\nradius = 0.1"), "not finite"),
        (with_object("kind = \"blob\""), "not one of"),
        // A key the kind does not use: it would be ignored.
        (
            with_object("kind = \"box\"\ncenter = [0,0,0]\nhalf_extents = [1,1,1]\nradius = 0.2"),
            "kind `box` does not use `radius` (it uses center, half_extents, rpy)",
        ),
        (
            with_object("kind = \"sphere\"\ncenter = [0,0,0]\nradius = 0.2\nrpy = [0, 0, 45]"),
            "kind `sphere` does not use `rpy`",
        ),
        (format!("{HEAD}zone_rule = \"nearest\"\n"), "zone_rule"),
        (
            HEAD.replace("detection_threshold = 0.4", "detection_threshold = 40"),
            "40 m = 40.000 m is beyond 3 m",
        ),
        (
            HEAD.replace("length_unit = \"m\"", "length_unit = \"cm\"")
                .replace("stand_off = 0.1", "stand_off = -10"),
            "stand_off: -10 cm must be > 0",
        ),
        (HEAD.replace("tool_zone = 0.1", "tool_zone = 0"), "tool_zone: 0 m must be > 0"),
        (
            format!("{HEAD}\n[[obstacle_list]]\narm = \"nobody\"\nsegment = \"tool\"\nobjects = []\n"),
            "unknown arm `nobody`: the scene's arms are none",
        ),
        (
            format!(
                "{HEAD}\n[[arm]]\nname = \"a\"\nmodel = \"iiwa14\"\n[[obstacle_list]]\narm = \"a\"\nsegment = \"tool\"\nobjects = [\"ghost\"]\n"
            ),
            "unknown object `ghost`: the scene's objects are a/links",
        ),
        (format!("{HEAD}\n[[arm]]\nname = \"a\"\nmodel = \"iiwa14\"\nq = [0,0,0,0,0,0,500]\n"), "joint 7"),
        // A misspelt built-in model: the known ones listed, not a missing file.
        (
            format!("{HEAD}\n[[arm]]\nname = \"a\"\nmodel = \"pandax\"\n"),
            "unknown arm model `pandax`: use one of rrc-k1207i, iiwa14, panda",
        ),
        (
            with_object("kind = \"sphere\"\ncenter = [0,0,0]\nradius = 0.1\nstand_off = 0.9"),
            "beyond the detection threshold",
        ),
    ];
    for (text, needle) in cases {
        let e = scene_err(&text);
        assert!(e.contains("bad.toml"), "{e}");
        assert!(e.contains(needle), "expected `{needle}` in: {e}");
        if text.contains("name = \"thing\"") {
            assert!(e.contains("object `thing`"), "{e}");
        }
    }
}

#[test]
fn the_shipped_scenes_load_and_their_arms_start_clear() {
    for name in controller::scene::BUILTIN_NAMES {
        let db = Scene::load(name).unwrap().database;
        let mut det = Detector::new(&db);
        for arm in 0..db.arms.len() {
            let r = det.detect(&db, arm);
            if let Some(n) = r.zones.nearest() {
                assert!(
                    n.distance > n.stand_off,
                    "{name}: arm {arm} starts inside the safety zone of {}",
                    db.objects[n.object].name
                );
            }
        }
    }
}

#[test]
fn an_error_found_after_parsing_says_where_the_table_starts() {
    // HEAD is 6 lines, then a blank line: the `[[object]]` is on line 8.
    let e = scene_err(&with_object(
        "kind = \"faces\"\nvertices = [[0,0,0],[1,0,0],[1,1,0.2],[0,1,0]]\nfaces = [[0,1,2,3]]",
    ));
    assert!(e.contains("object `thing` (line 8, column 1)") && e.contains("not planar"), "{e}");
    // An arm after two objects: its own line.
    let text = format!(
        "{HEAD}[[object]]\nname = \"a\"\nkind = \"sphere\"\ncenter = [5, 0, 0]\nradius = 0.1\n\
         [[arm]]\nname = \"arm0\"\nmodel = \"iiwa14\"\nq = [0, 0, 0, 900, 0, 0, 0]\n"
    );
    let e = scene_err(&text);
    assert!(e.contains("arm `arm0` (line 12, column 1)") && e.contains("joint 4"), "{e}");
    // What a scenario adds to a shipped scene is located in the scenario
    // file, at its own line; its other keys are not the scene's business.
    let scenario = "name = \"s\"\nsettle = 1.0\n\n[[object]]\nname = \"late\"\nkind = \"sphere\"\ncenter = [0, 0, 0]\nradius = -1\n";
    match Scene::load_adding("rrc-lab", scenario, "my-case.toml") {
        Ok(_) => panic!("a negative radius was taken"),
        Err(e) => {
            let e = e.to_string();
            assert!(e.contains("object `late` (my-case.toml, line 4, column 1)"), "{e}");
        }
    }
    // A key the scene format does not know, or a missing one, in a
    // scenario's object: the scenario file and its line.
    for (body, says, line) in [
        ("kind = \"sphere\"\ncentre = [0, 0, 0]\nradius = 0.1\n", "unknown field `centre`", "line 6"),
        ("center = [0, 0, 0]\nradius = 0.1\n", "missing field `kind`", "line 3"),
    ] {
        let scenario = format!("name = \"s\"\n\n[[object]]\nname = \"late\"\n{body}");
        match Scene::load_adding("rrc-lab", &scenario, "my-case.toml") {
            Ok(_) => panic!("{body} was taken"),
            Err(e) => {
                let e = e.to_string();
                assert!(e.starts_with("my-case.toml") && e.contains(says) && e.contains(line), "{e}");
            }
        }
    }
}
