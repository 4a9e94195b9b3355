//! Detection benchmarks, parry3d on the same inputs in the same run.
//! Run: `cargo bench -p controller --bench detection`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // benchmark code

use controller::Vec3;
use controller::detection::Detector;
use controller::geometry::LineSegment;
use controller::geometry::mesh::TriangleMesh;
use controller::geometry::segment::segment_segment;
use controller::scene::Scene;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use parry3d_f64::na as pna;
use std::hint::black_box;

mod shapes;

fn pairs() -> Vec<(LineSegment, LineSegment)> {
    // A fixed spread of generic pairs (deterministic LCG).
    let mut x: u64 = 12345;
    let mut r = || {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    (0..64)
        .map(|_| {
            let mut p = || Vec3::new(r(), r(), r());
            (LineSegment::new(p(), p()), LineSegment::new(p(), p()))
        })
        .collect()
}

fn pt(v: &Vec3) -> pna::Point3<f64> {
    pna::Point3::new(v.x, v.y, v.z)
}

fn segment_pairs(c: &mut Criterion) {
    let ps = pairs();
    let id = pna::Isometry3::identity();
    let parry_segs: Vec<_> = ps
        .iter()
        .map(|(a, b)| {
            (
                parry3d_f64::shape::Segment::new(pt(&a.a), pt(&a.b)),
                parry3d_f64::shape::Segment::new(pt(&b.a), pt(&b.b)),
            )
        })
        .collect();
    let parry_caps: Vec<_> = ps
        .iter()
        .map(|(a, b)| {
            (
                parry3d_f64::shape::Capsule::new(pt(&a.a), pt(&a.b), 0.05),
                parry3d_f64::shape::Capsule::new(pt(&b.a), pt(&b.b), 0.07),
            )
        })
        .collect();
    let mut g = c.benchmark_group("segment_segment (64 pairs)");
    g.bench_function("standoff", |b| {
        b.iter(|| ps.iter().map(|(p, q)| segment_segment(black_box(p), black_box(q)).distance).sum::<f64>())
    });
    g.bench_function("parry3d query::distance", |b| {
        b.iter(|| {
            parry_segs
                .iter()
                .map(|(p, q)| parry3d_f64::query::distance(&id, black_box(p), &id, black_box(q)).unwrap())
                .sum::<f64>()
        })
    });
    g.finish();
    let mut g = c.benchmark_group("capsule_capsule (64 pairs)");
    g.bench_function("standoff", |b| {
        b.iter(|| {
            ps.iter()
                .map(|(p, q)| segment_segment(black_box(p), black_box(q)).distance - 0.05 - 0.07)
                .sum::<f64>()
        })
    });
    g.bench_function("parry3d query::distance (GJK)", |b| {
        b.iter(|| {
            parry_caps
                .iter()
                .map(|(p, q)| parry3d_f64::query::distance(&id, black_box(p), &id, black_box(q)).unwrap())
                .sum::<f64>()
        })
    });
    g.finish();
}

fn whole_detection(c: &mut Criterion) {
    let mut db = Scene::load("ranger").unwrap().database;
    let arm = db.arm_index("left").unwrap();
    let mut det = Detector::new(&db);
    // Home pose, and the busiest of 2 000 seeded random configurations
    // (the most objects within the threshold).
    let home = db.arms[arm].pose.q;
    let model = db.arms[arm].model.clone();
    let mut x: u64 = 99;
    let mut busiest = (0, home);
    for _ in 0..2_000 {
        let q = controller::JointVector::from_fn(|i, _| {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let u = (x >> 11) as f64 / (1u64 << 53) as f64;
            model.q_min[i] + u * (model.q_max[i] - model.q_min[i])
        });
        db.set_joints(arm, &q).unwrap();
        let n = det.detect(&db, arm).within.len();
        if n > busiest.0 {
            busiest = (n, q);
        }
    }
    // Each query afresh (the same pose again would otherwise be answered
    // from the bounds carried over: `moving_detection` measures that).
    det.set_coherent(false);
    for (name, q) in [("home", home), ("busiest", busiest.1)] {
        db.set_joints(arm, &q).unwrap();
        let n = det.detect(&db, arm).within.len();
        c.bench_function(&format!("ranger left arm detection, {name} ({n} objects within threshold)"), |b| {
            b.iter(|| black_box(det.detect(black_box(&db), arm).zones.nearest().map(|p| p.distance)))
        });
    }
}

/// A slowly moving arm: 4 000 cycles (10 s at 400 Hz) of a smooth joint
/// path (each joint ≤ 0.25 rad/s) through the busiest stretch, detection
/// carrying bounds from cycle to cycle against detection afresh.
fn moving_detection(c: &mut Criterion) {
    let mut db = Scene::load("ranger").unwrap().database;
    let arm = db.arm_index("left").unwrap();
    let home = db.arms[arm].pose.q;
    let model = db.arms[arm].model.clone();
    let poses: Vec<_> = (0..4_000)
        .map(|n| {
            let t = n as f64 * 0.0025;
            let q = controller::JointVector::from_fn(|i, _| {
                let k = i as f64;
                (home[i] + 0.5 * (0.5 * t + k).sin()).clamp(model.q_min[i], model.q_max[i])
            });
            db.set_joints(arm, &q).unwrap();
            db.arms[arm].pose
        })
        .collect();
    let mut fresh = Detector::new(&db);
    fresh.set_coherent(false);
    let within: usize = poses
        .iter()
        .map(|p| {
            db.arms[arm].pose = *p;
            fresh.detect(&db, arm).within.len()
        })
        .sum();
    let mut g = c.benchmark_group(format!(
        "ranger left arm, moving (4 000 cycles, {:.1} objects within threshold on average)",
        within as f64 / poses.len() as f64
    ));
    for (name, coherent) in [("coherent", true), ("fresh", false)] {
        let mut det = Detector::new(&db);
        det.set_coherent(coherent);
        let mut i = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                db.arms[arm].pose = poses[i];
                i = (i + 1) % poses.len();
                black_box(det.detect(black_box(&db), arm).zones.nearest().map(|p| p.distance))
            })
        });
    }
    // The pose copy alone, to subtract.
    let mut i = 0;
    g.bench_function("pose copy only", |b| {
        b.iter(|| {
            db.arms[arm].pose = poses[i];
            i = (i + 1) % poses.len();
            black_box(db.arms[arm].pose.t)
        })
    });
    g.finish();
}

/// A 0.6 m segment sweeping past a 10 000-triangle sphere (radius 0.5),
/// 0.2 m off its surface, within the 0.4 m cut-off throughout, at two
/// speeds (its ends move ≈ 1 mm and ≈ 0.25 mm per query: 0.4 and 0.1 m/s
/// at 400 Hz): the plain search, the search seeded with the last nearest
/// triangle, and the carried near set.
fn moving_mesh(c: &mut Criterion) {
    use controller::geometry::mesh::NearSet;
    let m = uv_sphere(10_000);
    let mut g = c.benchmark_group(format!("segment–mesh, moving ({} triangles)", m.len()));
    for (speed, step) in [("1 mm", 0.001), ("0.25 mm", 0.00025)] {
        let segs: Vec<_> = (0..4_000)
            .map(|n| {
                let a = n as f64 * step;
                let (s, co) = a.sin_cos();
                let p = Vec3::new(0.7 * co, 0.7 * s, 0.1 * (3.0 * a).sin());
                let along = Vec3::new(-s, co, 0.4).normalize() * 0.3;
                LineSegment::new(p - along, p + along)
            })
            .collect();
        let cutoff = 0.4;
        let mut i = 0;
        g.bench_function(format!("{speed} per query, plain"), |b| {
            b.iter(|| {
                i = (i + 1) % segs.len();
                black_box(m.segment_distance(black_box(&segs[i]), cutoff).distance)
            })
        });
        let (mut i, mut hint) = (0, u32::MAX);
        g.bench_function(format!("{speed} per query, seeded"), |b| {
            b.iter(|| {
                i = (i + 1) % segs.len();
                black_box(m.segment_distance_hinted(black_box(&segs[i]), cutoff, &mut hint).distance)
            })
        });
        let (mut i, mut set) = (0, NearSet::default());
        g.bench_function(format!("{speed} per query, near set"), |b| {
            b.iter(|| {
                i = (i + 1) % segs.len();
                black_box(m.segment_distance_near(black_box(&segs[i]), cutoff, &mut set).distance)
            })
        });
    }
    g.finish();
}

/// A UV sphere of radius 0.5 with about `n` triangles.
fn uv_sphere(n: usize) -> TriangleMesh {
    let (v, t) = shapes::uv_sphere(n, Vec3::zeros(), 0.5);
    TriangleMesh::new(&v, &t).unwrap()
}

fn mesh_scaling(c: &mut Criterion) {
    let seg = LineSegment::new(Vec3::new(0.7, -0.2, 0.1), Vec3::new(0.75, 0.3, 0.2));
    let mut g = c.benchmark_group("segment–mesh");
    for n in [10, 100, 1_000, 10_000] {
        let m = uv_sphere(n);
        let tris = m.len();
        g.bench_with_input(BenchmarkId::new("bvh", tris), &m, |b, m| {
            b.iter(|| black_box(m.segment_distance(black_box(&seg), f64::INFINITY).distance))
        });
        g.bench_with_input(BenchmarkId::new("bvh, 0.4 m cut-off", tris), &m, |b, m| {
            b.iter(|| black_box(m.segment_distance(black_box(&seg), 0.4).distance))
        });
        if tris <= 1_000 {
            g.bench_with_input(BenchmarkId::new("every triangle", tris), &m, |b, m| {
                b.iter(|| black_box(m.segment_distance_brute(black_box(&seg)).distance))
            });
        }
    }
    g.finish();
}

/// 4 000 poses (10 s at 400 Hz) of arm `arm` wandering 0.2 rad about its
/// pose in `db` (each joint ≤ 0.1 rad/s); `db` is left at the last.
fn wander(db: &mut controller::detection::Database, arm: usize) -> Vec<controller::kinematics::ArmPose> {
    let home = db.arms[arm].pose.q;
    (0..4_000)
        .map(|i| {
            let t = i as f64 * 0.0025;
            let q = controller::JointVector::from_fn(|j, _| home[j] + 0.2 * (0.5 * t + j as f64).sin());
            db.set_joints(arm, &q).unwrap();
            db.arms[arm].pose
        })
        .collect()
}

/// The demo scene (rrc-lab, arm0 moving) with 0 and 8 proximity sensors
/// on the arm (docs/sensing.md), each holding a sensed obstacle 15 cm off
/// its cone's axis: coherent detection per cycle, and the sensing stage
/// itself (8 readings judged, 8 obstacles written).
fn sensed_detection(c: &mut Criterion) {
    use controller::sensing::{Reading, Sensing, SensingParams};
    let base = controller::scene::builtin_text("rrc-lab").unwrap();
    let mut text = base.to_owned();
    for k in 0..8 {
        let (segment, at) = [("upper_arm", 0.5), ("forearm", 0.5), ("tool", 0.5), ("tool", 1.0)][k % 4];
        let a = k as f64 * std::f64::consts::FRAC_PI_4;
        text += &format!(
            "[[sensor]]\nname = \"s{k}\"\narm = \"arm0\"\nsegment = \"{segment}\"\nat = {at}\ntoward = [{}, {}, 0.3]\nhalf_angle = 12.5\nrange = [0.02, 0.6]\n",
            a.cos(),
            a.sin()
        );
    }
    let mut g = c.benchmark_group("rrc-lab arm0, moving, coherent detection");
    for n in [0usize, 8] {
        let src = if n == 0 { base.to_owned() } else { text.clone() };
        let mut db = Scene::from_toml_str(&src, "bench", None).unwrap().database;
        let arm = 0;
        let poses = wander(&mut db, arm);
        let mut sensing = Sensing::new(&db, SensingParams::default());
        let mut det = Detector::new(&db);
        let mut i = 0usize;
        let mut stamp = 0;
        g.bench_function(
            format!("{n} proximity sensors (readings judged, obstacles written, detection)"),
            |b| {
                b.iter(|| {
                    db.arms[arm].pose = poses[i];
                    i = (i + 1) % poses.len();
                    stamp += 1;
                    for k in 0..n {
                        let range = 0.15 + 0.001 * (stamp % 7) as f64;
                        let _ = sensing.on_reading(
                            &db,
                            k,
                            &Reading { stamp, range: Some(range) },
                            stamp as f64 * 0.0025,
                        );
                    }
                    sensing.update(&mut db, stamp as f64 * 0.0025);
                    black_box(det.detect(black_box(&db), arm).zones.nearest().map(|p| p.distance))
                })
            },
        );
    }
    g.finish();
}

/// A depth camera's cloud under and around the demo arm's tool (a table
/// plane 20 cm under the tool tip and a box standing on it): building it
/// (one frame, off the servo thread) and a cycle's coherent detection with
/// it, for 0, 10³, 10⁴ and 10⁵ points (docs/sensing.md § Point clouds).
fn cloud_detection(c: &mut Criterion) {
    use controller::geometry::cloud::PointCloud;
    let base = controller::scene::builtin_text("rrc-lab").unwrap();
    let text = format!("{base}\n[[camera]]\nname = \"cell\"\n");
    let frame = |n: usize, t: Vec3| -> Vec<Vec3> {
        let side = (n as f64 * 0.8).sqrt().max(1.0) as usize;
        let mut v = Vec::with_capacity(n);
        for i in 0..n {
            if i < side * side {
                // The table: 1.2 × 1.2 m.
                let (a, b) = ((i % side) as f64 / side as f64, (i / side) as f64 / side as f64);
                v.push(Vec3::new(t.x - 0.6 + 1.2 * a, t.y - 0.6 + 1.2 * b, t.z - 0.2));
            } else {
                // A 20 cm box's volume beside the tool.
                let k = (i - side * side) as f64;
                v.push(Vec3::new(
                    t.x + 0.25 + 0.2 * (k * 0.618).fract(),
                    t.y + 0.2 * (k * 0.382).fract(),
                    t.z - 0.2 + 0.2 * (k * 0.7213).fract(),
                ));
            }
        }
        v
    };
    let mut g = c.benchmark_group("point cloud");
    for n in [1_000usize, 10_000, 100_000] {
        let pts = frame(n, Vec3::new(1.0, 0.0, 1.0));
        let mut cloud = PointCloud::new();
        g.bench_function(format!("build, {n} points"), |b| {
            b.iter(|| cloud.rebuild(black_box(&pts).iter().copied()))
        });
    }
    for n in [0usize, 1_000, 10_000, 100_000] {
        let mut db = Scene::from_toml_str(&text, "bench", None).unwrap().database;
        let arm = 0;
        let t = db.arms[arm].pose.t;
        let mut cloud = PointCloud::new();
        cloud.rebuild(frame(n, t));
        db.swap_cloud(0, &mut cloud, 0.0, 1);
        let poses = wander(&mut db, arm);
        let mut det = Detector::new(&db);
        let mut i = 0usize;
        g.bench_function(format!("rrc-lab arm0 moving, coherent detection with {n} cloud points"), |b| {
            b.iter(|| {
                db.arms[arm].pose = poses[i];
                i = (i + 1) % poses.len();
                black_box(det.detect(black_box(&db), arm).zones.nearest().map(|p| p.distance))
            })
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    segment_pairs,
    whole_detection,
    moving_detection,
    moving_mesh,
    mesh_scaling,
    sensed_detection,
    cloud_detection
);
criterion_main!(benches);
