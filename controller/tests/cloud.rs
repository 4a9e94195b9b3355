//! Point clouds (`controller::geometry::cloud`, docs/sensing.md § Point
//! clouds): the hierarchy's nearest point against looking at every point,
//! a camera's cloud in detection's zones and the guard's margins, and
//! `[[camera]]` tables.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use controller::Vec3;
use controller::detection::{Category, Detector, Zone, margins};
use controller::geometry::LineSegment;
use controller::geometry::cloud::PointCloud;
use controller::scene::Scene;

mod common;

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn v(&mut self, s: f64) -> Vec3 {
        Vec3::new(self.next() * 2.0 - 1.0, self.next() * 2.0 - 1.0, self.next() * 2.0 - 1.0) * s
    }
}

#[test]
fn the_hierarchys_nearest_point_is_the_brute_force_one() {
    let mut r = Lcg(5);
    let mut cloud = PointCloud::new();
    for n in [1usize, 7, 8, 9, 100, 5_000] {
        // Clustered and spread points: a plane patch and a blob.
        let pts: Vec<Vec3> = (0..n)
            .map(|i| {
                if i % 2 == 0 {
                    Vec3::new(r.next(), r.next(), 0.0)
                } else {
                    r.v(0.3) + Vec3::new(0.5, 0.5, 0.4)
                }
            })
            .collect();
        cloud.rebuild(pts.iter().copied());
        assert_eq!(cloud.len(), n);
        for _ in 0..400 {
            let seg =
                LineSegment::new(r.v(1.0) + Vec3::new(0.5, 0.5, 0.5), r.v(1.0) + Vec3::new(0.5, 0.5, 0.5));
            for cutoff in [0.05, 0.4, f64::INFINITY] {
                let b = cloud.nearest_brute(&seg, cutoff);
                // Unhinted, and hinted with any point (or none): one answer.
                let mut hint = (r.next() * 1.2 * n as f64) as u32;
                for a in [cloud.nearest(&seg, cutoff), cloud.nearest_hinted(&seg, cutoff, &mut hint)] {
                    match (a, b) {
                        (Some(a), Some(b)) => assert!((a.distance - b.distance).abs() < 1e-12, "{n} points"),
                        (None, None) => {}
                        (a, b) => panic!("{n} points, cutoff {cutoff}: {a:?} against {b:?}"),
                    }
                }
                if let Some(b) = b {
                    let p = cloud.points()[hint as usize];
                    assert!(
                        ((p - b.on_segment).norm() - b.distance).abs() < 1e-12,
                        "the hint is left at the nearest point"
                    );
                }
            }
        }
    }
    // Non-finite points are left out.
    cloud.rebuild([
        Vec3::new(f64::NAN, 0.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(f64::INFINITY, 0.0, 0.0),
    ]);
    assert_eq!(cloud.len(), 1);
    // An empty cloud answers nothing.
    cloud.rebuild(std::iter::empty());
    assert!(cloud.nearest(&LineSegment::new(Vec3::zeros(), Vec3::x()), f64::INFINITY).is_none());
}

#[test]
fn a_rebuild_of_the_same_size_reuses_its_memory() {
    let mut r = Lcg(9);
    let mut cloud = PointCloud::new();
    cloud.rebuild((0..10_000).map(|_| r.v(1.0)));
    let bytes = cloud.footprint();
    for _ in 0..5 {
        cloud.rebuild((0..10_000).map(|_| r.v(1.0)));
        assert_eq!(cloud.footprint(), bytes);
    }
    // 24 B a point and a 56 B node per 2–4 points, with the vectors'
    // growth slack: under 64 B a point (docs/sensing.md).
    assert!(bytes < 10_000 * 64, "{bytes} B for 10 000 points");
}

fn camera_scene(extra: &str) -> Result<Scene, controller::scene::SceneError> {
    let text = common::one_arm_scene("camera", "rrc-k1207i", "[0.0, -90.0, 0.0]")
        + &format!("[[camera]]\nname = \"cell\"\npoint_radius = 0.01\n{extra}\n");
    Scene::from_toml_str(&text, "camera.toml", None)
}

#[test]
fn a_cameras_cloud_is_in_the_zones_and_the_guards_margins() {
    let mut s = camera_scene("").unwrap();
    let db = &mut s.database;
    let t = db.arms[0].pose.t;
    // A 40 × 40 cm patch of points 20 cm under the tool tip, 1 cm apart.
    let mut cloud = PointCloud::new();
    cloud.rebuild((0..1681).map(|i| {
        Vec3::new(t.x - 0.2 + 0.01 * f64::from(i % 41), t.y - 0.2 + 0.01 * f64::from(i / 41), t.z - 0.2)
    }));
    let mut spare = cloud.clone();
    assert!(db.swap_cloud(0, &mut spare, 0.0, 1));
    assert!(spare.is_empty(), "the slot's empty cloud came back");
    let mut det = Detector::new(db);
    let r = det.detect(db, 0).clone();
    let tip = r.zones.get(Zone::ToolTip).expect("the tool tip sees the cloud");
    assert_eq!(tip.category, Category::Sensor);
    assert_eq!(db.objects[tip.object].name, "cloud/cell");
    // Independent: every point against the tool's centre line, less the radii.
    let a = &db.arms[0];
    let tool = a.pose.capsule(controller::kinematics::Segment::Tool, &a.model);
    let brute = cloud
        .points()
        .iter()
        .map(|p| controller::geometry::segment::point_segment(&LineSegment::new(tool.a, tool.b), p).distance)
        .fold(f64::INFINITY, f64::min)
        - tool.radius
        - 0.01;
    assert!((tip.distance - brute).abs() < 1e-9, "{} against {brute}", tip.distance);
    let floors: Vec<f64> = db.objects.iter().map(|o| 0.5 * o.stand_off).collect();
    let m = margins(db, 0, &a.pose.capsules(&a.model), &floors, 0.3);
    assert!((m.moving[2] - (brute - 0.05)).abs() < 1e-9, "tool margin {}", m.moving[2]);
}

#[test]
fn coherent_detection_with_a_cloud_is_fresh_detection() {
    // The arm moving over a cloud, frames replaced now and then: the
    // carried hints never change an answer.
    let mut s = camera_scene("").unwrap();
    let db = &mut s.database;
    let t = db.arms[0].pose.t;
    let mut r = Lcg(3);
    let mut coherent = Detector::new(db);
    let mut fresh = Detector::new(db);
    fresh.set_coherent(false);
    let mut q = db.arms[0].pose.q;
    let mut spare = PointCloud::new();
    for k in 0..600 {
        if k % 13 == 0 {
            let shift = r.v(0.05);
            spare.rebuild((0..3000).map(|i| {
                let (a, b) = (f64::from(i % 60) / 60.0, f64::from(i / 60) / 50.0);
                Vec3::new(t.x - 0.3 + 0.6 * a, t.y - 0.3 + 0.6 * b, t.z - 0.25) + shift + r.v(0.003)
            }));
            db.swap_cloud(0, &mut spare, f64::from(k) * 0.0025, i64::from(k));
        }
        q[1] += 0.0015 * (f64::from(k) * 0.01).cos();
        q[3] -= 0.001;
        db.set_joints(0, &q).unwrap();
        let a = coherent.detect(db, 0).clone();
        let b = fresh.detect(db, 0);
        assert_eq!(a.zones, b.zones, "cycle {k}");
    }
}

#[test]
fn broken_camera_tables_are_refused() {
    assert!(camera_scene("").is_ok());
    for (extra, says) in [
        ("max_age = 0.0", "max_age"),
        ("max_age = nan", "max_age"),
        ("pose_xyz = [0.0, 0.0, nan]", "pose_xyz"),
        ("colour = 1", "unknown field"),
    ] {
        let e = camera_scene(extra).expect_err(extra).to_string();
        assert!(
            e.contains(says) && e.contains("camera `cell`") || e.contains("unknown field"),
            "{extra}: {e}"
        );
    }
    let e = camera_scene("[[camera]]\nname = \"cell\"").unwrap_err().to_string();
    assert!(e.contains("used twice"), "{e}");
    let e = camera_scene("").map(|_| ()).and_then(|()| {
        Scene::from_toml_str(
            "name = \"c\"\nlength_unit = \"m\"\nangle_unit = \"deg\"\ntool_zone = 0.1\ndetection_threshold = 0.4\nstand_off = 0.1\n[[camera]]\nname = \"x\"\npoint_radius = 0.5\n",
            "c.toml",
            None,
        )
        .map(|_| ())
    });
    assert!(e.unwrap_err().to_string().contains("point_radius"));
}
