//! Temporal coherence in detection: a detector that carries bounds from
//! cycle to cycle reports exactly what a fresh query reports, on moving
//! sequences through every shipped scene (zone hand-overs, objects
//! entering and leaving the threshold, jumps), on a 10 000-triangle mesh
//! against every-triangle search, and it goes wrong — as the check shows —
//! when the database is edited behind its back.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)] // test code

#[path = "../benches/shapes/mod.rs"]
mod shapes;

use controller::JointVector;
use controller::Vec3;
use controller::detection::{
    Category, Database, DetectionReport, Detector, FaceMethod, FeatureShape, Zone, ZoneRule,
};
use controller::geometry::LineSegment;
use controller::geometry::mesh::{NearSet, TriangleMesh};
use controller::geometry::sphere::Sphere;
use controller::scene::{BUILTIN_NAMES, Scene};

/// A smooth joint path through the middle of the limits: each joint a sum
/// of two sines (amplitude up to 45 % of its range), `t` in seconds.
fn wander(db: &Database, arm: usize, seed: f64, t: f64) -> JointVector {
    let m = &db.arms[arm].model;
    JointVector::from_fn(|i, _| {
        let (lo, hi) = (m.q_min[i].max(-3.0), m.q_max[i].min(3.0));
        let (mid, half) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
        let k = i as f64 + seed;
        mid + half * (0.3 * (1.4 * t * (1.0 + 0.13 * k) + k).sin() + 0.15 * (3.8 * t + 2.0 * k).sin())
    })
}

/// How two reports differ, if they do (distances to 1e-12 m, points to 1e-9 m).
fn differ(a: &DetectionReport, b: &DetectionReport) -> Option<String> {
    for z in Zone::ALL {
        match (a.zones.get(z), b.zones.get(z)) {
            (None, None) => {}
            (Some(x), Some(y)) => {
                let same = x.object == y.object
                    && (x.distance - y.distance).abs() <= 1e-12
                    && (x.p - y.p).norm() <= 1e-9
                    && (x.q - y.q).norm() <= 1e-9;
                if !same {
                    return Some(format!("{}: {x:?} against {y:?}", z.name()));
                }
            }
            (x, y) => return Some(format!("{}: {x:?} against {y:?}", z.name())),
        }
    }
    if a.within.len() != b.within.len() {
        return Some(format!("{} objects within against {}", a.within.len(), b.within.len()));
    }
    for (x, y) in a.within.iter().zip(&b.within) {
        if x.object != y.object || (x.distance - y.distance).abs() > 1e-12 {
            return Some(format!("within: {x:?} against {y:?}"));
        }
    }
    None
}

/// What a moving sequence went through (to show the comparison had
/// something to compare).
#[derive(Debug, Default)]
struct Seen {
    cycles: usize,
    /// Cycles where a zone's nearest feature changed (or appeared, or left).
    handovers: usize,
    /// Cycles with something within the threshold.
    busy: usize,
}

/// Run `arm` of `db` (every other arm moving too) along [`wander`] at
/// 400 Hz for `steps` cycles, with a jump every 250 cycles, comparing a
/// coherent detector against a fresh one each cycle.
fn run_sequence(db: &mut Database, arm: usize, steps: usize, seed: f64) -> Seen {
    let mut warm = Detector::new(db);
    let mut fresh = Detector::new(db);
    fresh.set_coherent(false);
    let mut seen = Seen::default();
    let mut last: [Option<usize>; 3] = [None; 3];
    for n in 0..steps {
        // A jump: a second of path skipped in one cycle.
        let t = n as f64 * 0.0025 + (n / 250) as f64;
        for a in 0..db.arms.len() {
            let q = wander(db, a, seed + a as f64 * 3.1, t);
            db.set_joints(a, &q).unwrap();
        }
        let r = warm.detect(db, arm).clone();
        let f = fresh.detect(db, arm);
        if let Some(d) = differ(&r, f) {
            panic!("cycle {n} (t = {t:.4} s): coherent and fresh reports differ: {d}");
        }
        let now = Zone::ALL.map(|z| r.zones.get(z).map(|p| p.feature));
        seen.handovers += usize::from(now != last);
        seen.busy += usize::from(!r.within.is_empty());
        last = now;
        seen.cycles += 1;
    }
    seen
}

#[test]
fn on_every_shipped_scene_a_coherent_query_reports_what_a_fresh_one_does() {
    for name in BUILTIN_NAMES {
        for (rule, faces) in [
            (ZoneRule::Portions, FaceMethod::Exact),
            (ZoneRule::NearestPoint, FaceMethod::Exact),
            (ZoneRule::Portions, FaceMethod::PaperEndpoint),
        ] {
            let mut db = Scene::load(name).unwrap().database;
            db.set_zone_rule(rule);
            db.face_method = faces;
            for arm in 0..db.arms.len() {
                let seen = run_sequence(&mut db, arm, 3_000, arm as f64);
                eprintln!("{name} arm {arm} {rule:?} {faces:?}: {seen:?}");
                assert!(seen.busy > 100, "{name} arm {arm}: the path hardly came near anything: {seen:?}");
                assert!(
                    seen.handovers > 5,
                    "{name} arm {arm}: no zone changed its nearest feature: {seen:?}"
                );
            }
        }
    }
}

#[test]
fn a_coherent_query_survives_changes_of_threshold_and_tool_zone_between_cycles() {
    let mut db = Scene::load("ranger").unwrap().database;
    let arm = db.arm_index("left").unwrap();
    let mut warm = Detector::new(&db);
    let mut fresh = Detector::new(&db);
    fresh.set_coherent(false);
    for n in 0..1_500 {
        let t = n as f64 * 0.0025;
        db.set_joints(arm, &wander(&db, arm, 0.5, t)).unwrap();
        // The threshold and D are plain fields: change them under way.
        db.threshold = 0.3 + 0.2 * (t * 3.0).sin();
        db.tool_zone = 0.02 + 0.05 * (t * 2.0).cos().abs();
        let r = warm.detect(&db, arm).clone();
        if let Some(d) = differ(&r, fresh.detect(&db, arm)) {
            panic!("cycle {n}: {d}");
        }
    }
}

/// The iiwa-table scene with a ball of radius 40 cm (a UV sphere of `n`
/// triangles) whose surface is 15 cm beyond the tool tip along S–T.
fn mesh_db(n: usize) -> (Database, usize) {
    let mut db = Scene::load("iiwa-table").unwrap().database;
    let a = &db.arms[0];
    let centre = a.pose.t + (a.pose.t - a.pose.s).normalize() * 0.55;
    let (v, t) = shapes::uv_sphere(n, centre, 0.40);
    let mesh = TriangleMesh::new(&v, &t).unwrap();
    let obj = db.add_object("ball", Category::ArmVehicle, None, vec![FeatureShape::Mesh(mesh)]).unwrap();
    db.build_lists();
    (db, obj)
}

#[test]
fn against_a_10k_triangle_mesh_the_carried_search_finds_every_triangles_nearest() {
    let (mut db, obj) = mesh_db(10_000);
    let FeatureShape::Mesh(mesh) = &db.features[db.objects[obj].features.start].shape else { panic!() };
    let mesh = mesh.clone();
    assert!(mesh.len() > 9_000, "{} triangles", mesh.len());
    let mut warm = Detector::new(&db);
    let mut fresh = Detector::new(&db);
    fresh.set_coherent(false);
    let q0 = db.arms[0].pose.q;
    let mut hint = [u32::MAX; 3];
    let (mut checked, mut near) = (0, 0);
    for n in 0..1_200 {
        let t = n as f64 * 0.0025;
        // Up to 0.15 rad/s per joint: the tool moves ≈ 0.1–0.3 mm a cycle.
        let q =
            JointVector::from_fn(|i, _| q0[i] + 0.3 * (0.5 * t + i as f64).sin() - 0.3 * (i as f64).sin());
        if db.set_joints(0, &q).is_err() {
            continue;
        }
        let r = warm.detect(&db, 0).clone();
        if let Some(d) = differ(&r, fresh.detect(&db, 0)) {
            panic!("cycle {n}: {d}");
        }
        // The mesh query alone, seeded by its own last answer, against
        // every triangle.
        for (k, cap) in db.arms[0].pose.capsules(&db.arms[0].model).iter().enumerate() {
            let seg = LineSegment::new(cap.a, cap.b);
            let seeded = mesh.segment_distance_hinted(&seg, f64::INFINITY, &mut hint[k]);
            let brute = mesh.segment_distance_brute(&seg);
            assert!(
                (seeded.distance - brute.distance).abs() <= 1e-12,
                "cycle {n} segment {k}: {seeded:?} {brute:?}"
            );
            assert!((seeded.on_segment - brute.on_segment).norm() <= 1e-9, "cycle {n} segment {k}");
            checked += 1;
        }
        near += usize::from(r.within.iter().any(|p| p.object == obj));
    }
    assert!(checked > 3_000, "{checked} mesh queries");
    assert!(near > 600, "the ball was within the threshold in only {near} cycles");
}

#[test]
fn a_database_edited_behind_the_detectors_back_gives_stale_answers_until_it_is_told() {
    // The planted defect the comparisons above would catch: move an
    // obstacle by writing its feature directly (no revision bump).
    let mut db = Scene::load("ranger").unwrap().database;
    let arm = db.arm_index("left").unwrap();
    db.set_joints(arm, &wander(&db, arm, 0.0, 0.0)).unwrap();
    let pose = db.arms[arm].pose;
    let (near, out) = (pose.e, (pose.e - pose.s).cross(&(pose.w - pose.e)).normalize());
    let obj = db
        .add_object(
            "probe",
            Category::ArmVehicle,
            None,
            vec![FeatureShape::Sphere(Sphere { center: near + out * (db.threshold + 0.2), radius: 0.01 })],
        )
        .unwrap();
    db.build_lists();
    let f = db.objects[obj].features.start;
    assert!(db.lists[arm].features.iter().any(|e| e.0 as usize == f), "the probe is in the arm's list");
    let mut warm = Detector::new(&db);
    let mut fresh = Detector::new(&db);
    fresh.set_coherent(false);
    assert!(differ(warm.detect(&db, arm), fresh.detect(&db, arm)).is_none());
    assert!(!fresh.report().within.iter().any(|p| p.object == obj), "the probe starts beyond the threshold");
    // Teleport the probe onto the elbow without telling anyone.
    db.features[f].shape = FeatureShape::Sphere(Sphere { center: near + out * 0.15, radius: 0.01 });
    db.features[f].center = near + out * 0.15;
    let stale = warm.detect(&db, arm).clone();
    let truth = fresh.detect(&db, arm).clone();
    assert!(truth.within.iter().any(|p| p.object == obj), "the fresh query sees the probe");
    assert!(differ(&stale, &truth).is_some(), "the carried bound hid the probe, and the check sees it");
    warm.forget();
    assert!(differ(warm.detect(&db, arm), &truth).is_none(), "told, it sees the probe");
}

#[test]
fn a_carried_near_set_gives_every_triangles_nearest_on_a_moving_segment() {
    // A 9 800-triangle ball; a segment sweeping past it slowly, fast, with
    // jumps and with pauses, queried with and without a cut-off.
    let (v, t) = shapes::uv_sphere(10_000, Vec3::zeros(), 0.5);
    let mesh = TriangleMesh::new(&v, &t).unwrap();
    let mut sets = [NearSet::default(); 2];
    let (mut reused, mut far) = (0, 0);
    let mut a: f64 = 0.0;
    for n in 0..4_000 {
        // 0.1–2 mm per query, a pause every 300, a jump every 500.
        a += match n % 500 {
            0 => 0.3,
            k if k % 300 < 20 => 0.0,
            k => 0.0001 + 0.002 * ((k as f64) * 0.01).sin().abs(),
        };
        let (s, c) = a.sin_cos();
        let r = 0.62 + 0.1 * (a * 2.0).sin();
        let p = Vec3::new(r * c, r * s, 0.15 * (3.0 * a).sin());
        let along = Vec3::new(-s, c, 0.4 * (a * 1.7).cos()).normalize() * 0.3;
        let seg = LineSegment::new(p - along, p + along);
        let brute = mesh.segment_distance_brute(&seg);
        for (k, cutoff) in [f64::INFINITY, 0.15].into_iter().enumerate() {
            let before = sets[k];
            let got = mesh.segment_distance_near(&seg, cutoff, &mut sets[k]);
            reused += usize::from(before == sets[k] && !before.is_empty());
            if brute.distance < cutoff {
                assert!(
                    (got.distance - brute.distance).abs() <= 1e-12,
                    "query {n} cut-off {cutoff}: {got:?} against {brute:?}"
                );
                assert!((got.on_segment - brute.on_segment).norm() <= 1e-9, "query {n} cut-off {cutoff}");
            } else {
                assert!(
                    got.distance.is_infinite(),
                    "query {n}: {got:?} beyond the cut-off {cutoff} (nearest {brute:?})"
                );
                far += 1;
            }
        }
    }
    // The set was used, and the cut-off case came up.
    assert!(reused > 2_000, "the set was reused in only {reused} queries");
    assert!(far > 200, "the cut-off ruled out only {far} queries");
}

/// A fine mesh passed closely along its surface (a 1 m square of
/// 19 602 triangles, 1 cm apart; a 0.5 m segment 2 cm above it, parallel,
/// moving across): hundreds of triangles lie within the widest margin, so
/// the set narrows and rests (plain seeded searches) between refreshes;
/// every answer is still every triangle's nearest.
#[test]
fn a_near_set_on_a_fine_mesh_narrows_and_rests_and_stays_exact() {
    let n = 100;
    let v: Vec<Vec3> = (0..n * n)
        .map(|k| Vec3::new((k % n) as f64 / (n - 1) as f64, (k / n) as f64 / (n - 1) as f64, 0.0))
        .collect();
    let mut t = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = j * n + i;
            t.push([a, a + 1, a + n + 1]);
            t.push([a, a + n + 1, a + n]);
        }
    }
    let mesh = TriangleMesh::new(&v, &t).unwrap();
    let mut set = NearSet::default();
    let mut held = 0;
    for k in 0..600 {
        let y = 0.2 + 0.001 * k as f64;
        let seg = LineSegment::new(Vec3::new(0.25, y, 0.02), Vec3::new(0.75, y + 0.01, 0.02));
        let brute = mesh.segment_distance_brute(&seg);
        let got = mesh.segment_distance_near(&seg, 0.4, &mut set);
        assert!((got.distance - brute.distance).abs() <= 1e-12, "query {k}: {got:?} against {brute:?}");
        held += usize::from(!set.is_empty());
    }
    // Too many triangles are near for a set to hold them most of the time.
    assert!(held < 300, "a set was held in {held} of 600 queries: the case does not narrow");
}

/// Another arm's links move on their own: a carried bound must be lowered
/// by their travel as well as the active arm's. Two iiwa14s 0.9 m apart,
/// the active one still, the other swinging its base joint so that its
/// links sweep in through the threshold and out again: the coherent
/// report is the fresh one every cycle, and the other arm was seen.
#[test]
fn another_arm_sweeping_in_is_seen_as_a_fresh_query_sees_it() {
    use controller::detection::Category;
    let mut db = Database::new(0.10, 0.40, 0.10).unwrap();
    let model = controller::model::ArmModel::load("iiwa14").unwrap();
    let q = controller::JointVector::from_row_slice(&[0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0]);
    db.add_arm("a", model.clone(), nalgebra::Isometry3::identity(), q, Some(0.10)).unwrap();
    let base = nalgebra::Isometry3::translation(0.0, 0.9, 0.0);
    db.add_arm("b", model, base, q, Some(0.10)).unwrap();
    db.build_lists();
    let mut warm = Detector::new(&db);
    let mut fresh = Detector::new(&db);
    fresh.set_coherent(false);
    let mut seen = 0;
    for n in 0..2_000 {
        // Joint 1 of the other arm: ±1.4 rad about −π/2 (pointing at the
        // active arm), at most 0.9 rad/s.
        let t = n as f64 * 0.0025;
        let mut qb = q;
        qb[0] = -std::f64::consts::FRAC_PI_2 + 1.4 * (0.65 * t).sin();
        db.set_joints(1, &qb).unwrap();
        let r = warm.detect(&db, 0).clone();
        let f = fresh.detect(&db, 0);
        if let Some(d) = differ(&r, f) {
            panic!("cycle {n}: coherent and fresh reports differ: {d}");
        }
        seen += usize::from(r.within.iter().any(|p| p.category == Category::ArmArm));
    }
    assert!(seen > 100 && seen < 1_900, "the other arm was within the threshold in {seen} of 2 000 cycles");
}
