//! How a cycle's detection and guard cost grows with the scene (issue 34
//! item 3): 1 to 10 000 obstacles, a mesh of 10² to 10⁶ triangles, and 1
//! to 8 arms in one scene. Each benchmark iteration is one servo cycle of
//! an iiwa14 moving along a smooth joint path (each joint ≤ 0.25 rad/s at
//! 400 Hz): its pose set, detection carrying its bounds from the last
//! cycle, and the hard guard's step to the next configuration.
//! Run: `cargo bench -p controller --bench scaling`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::cast_precision_loss)] // benchmark code

use controller::detection::{Category, Database, Detector, FeatureShape};
use controller::geometry::sphere::Sphere;
use controller::guard::{Guard, GuardParams};
use controller::model::ArmModel;
use controller::{JointVector, Vec3};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3};
use std::hint::black_box;

mod shapes;

const DT: f64 = 0.0025;
const CYCLES: usize = 2_000;

/// A deterministic uniform generator in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The active arm's start and the joint path it follows.
fn path(model: &ArmModel) -> Vec<JointVector> {
    let home = JointVector::from_row_slice(&[0.0, 0.6, 0.0, -1.3, 0.0, 0.9, 0.0]);
    (0..CYCLES)
        .map(|n| {
            let t = n as f64 * DT;
            JointVector::from_fn(|i, _| {
                (home[i] + 0.4 * (0.6 * t + i as f64).sin()).clamp(model.q_min[i], model.q_max[i])
            })
        })
        .collect()
}

/// A scene of `arms` iiwa14s (the first active, the rest on a circle of
/// 1.6 m about it) and `objects` balls of 2–6 cm scattered through the
/// 4 × 4 × 2.4 m cell, none within 12 cm of the active arm's path, plus
/// `mesh` (a sphere of about that many triangles, 0.3 m, beside the
/// path) when given.
fn scene(objects: usize, mesh: Option<usize>, arms: usize) -> (Database, Vec<JointVector>) {
    let mut db = Database::new(0.10, 0.40, 0.10).unwrap();
    let model = ArmModel::load("iiwa14").unwrap();
    let qs = path(&model);
    db.add_arm("a0", model.clone(), Isometry3::identity(), qs[0], Some(0.10)).unwrap();
    for k in 1..arms {
        let a = std::f64::consts::TAU * (k as f64) / 7.0;
        let base =
            Isometry3::from_parts(Translation3::new(1.6 * a.cos(), 1.6 * a.sin(), 0.0), Default::default());
        db.add_arm(&format!("a{k}"), model.clone(), base, model.home_q, Some(0.10)).unwrap();
    }
    // The active arm's capsules along its path, to keep the balls off it.
    let caps: Vec<_> = qs
        .iter()
        .step_by(50)
        .map(|q| controller::kinematics::forward(&model, &Isometry3::identity(), q).capsules(&model))
        .collect();
    let clear = |c: &Vec3, r: f64| {
        caps.iter().flatten().all(|cap| {
            let seg = controller::geometry::LineSegment::new(cap.a, cap.b);
            controller::geometry::segment::point_segment(&seg, c).distance - cap.radius - r > 0.12
        })
    };
    let mut rng = Lcg(42);
    let mut placed = 0;
    while placed < objects {
        let c = Vec3::new(rng.next() * 4.0 - 2.0, rng.next() * 4.0 - 2.0, rng.next() * 2.4);
        let r = 0.02 + 0.04 * rng.next();
        if !clear(&c, r) {
            continue;
        }
        db.add_object(
            &format!("ball{placed}"),
            Category::ArmVehicle,
            None,
            vec![FeatureShape::Sphere(Sphere { center: c, radius: r })],
        )
        .unwrap();
        placed += 1;
    }
    if let Some(n) = mesh {
        let (v, t) = shapes::uv_sphere(n, Vec3::new(0.75, 0.45, 0.9), 0.3);
        let m = controller::geometry::mesh::TriangleMesh::new(&v, &t).unwrap();
        db.add_object("mesh", Category::ArmVehicle, None, vec![FeatureShape::Mesh(m)]).unwrap();
    }
    db.build_lists();
    (db, qs)
}

/// One benchmark: a servo cycle's detection and guard step along the path.
fn cycle_bench(c: &mut Criterion, group: &str, cases: &[(String, Database, Vec<JointVector>)]) {
    let mut g = c.benchmark_group(group);
    g.sample_size(30);
    for (name, db, qs) in cases {
        let mut db = db.clone();
        let poses: Vec<_> = qs
            .iter()
            .map(|q| {
                db.set_joints(0, q).unwrap();
                db.arms[0].pose
            })
            .collect();
        // How many objects a cycle reports within the threshold, on
        // average: work no bound can skip, as the report lists them.
        let mut fresh = Detector::new(&db);
        let within: usize = poses
            .iter()
            .map(|p| {
                db.arms[0].pose = *p;
                fresh.detect(&db, 0).within.len()
            })
            .sum();
        let name = format!("{name} ({:.1} within the threshold)", within as f64 / poses.len() as f64);
        let mut det = Detector::new(&db);
        let mut guard = Guard::new(&db, 0, None, GuardParams::default()).unwrap();
        let mut i = 0;
        g.bench_function(BenchmarkId::new("detection + guard, moving", &name), |b| {
            b.iter(|| {
                let j = (i + 1) % poses.len();
                db.arms[0].pose = poses[i];
                let near = det.detect(&db, 0).zones.nearest().map_or(db.threshold, |p| p.distance);
                let q = guard.step(&db, &qs[i], &qs[j], Some(near), DT);
                i = j;
                black_box(q)
            })
        });
        let mut det = Detector::new(&db);
        let mut i = 0;
        g.bench_function(BenchmarkId::new("detection alone, moving", &name), |b| {
            b.iter(|| {
                db.arms[0].pose = poses[i];
                i = (i + 1) % poses.len();
                black_box(det.detect(&db, 0).zones.nearest().map(|p| p.distance))
            })
        });
    }
    g.finish();
}

fn obstacles(c: &mut Criterion) {
    let cases: Vec<_> = [1, 10, 100, 1_000, 10_000]
        .into_iter()
        .map(|n| {
            let (db, qs) = scene(n, None, 1);
            (format!("{n} objects"), db, qs)
        })
        .collect();
    cycle_bench(c, "scaling: objects (balls)", &cases);
}

fn meshes(c: &mut Criterion) {
    let cases: Vec<_> = [100, 10_000, 1_000_000]
        .into_iter()
        .map(|n| {
            let (db, qs) = scene(0, Some(n), 1);
            let tris = match &db.features.last().map(|f| &f.shape) {
                Some(FeatureShape::Mesh(m)) => m.len(),
                _ => 0,
            };
            (format!("{tris} triangles"), db, qs)
        })
        .collect();
    cycle_bench(c, "scaling: one mesh", &cases);
}

fn arms(c: &mut Criterion) {
    let cases: Vec<_> = [1, 2, 4, 8]
        .into_iter()
        .map(|n| {
            let (db, qs) = scene(0, None, n);
            (format!("{n} arms"), db, qs)
        })
        .collect();
    cycle_bench(c, "scaling: arms", &cases);
}

criterion_group!(benches, obstacles, meshes, arms);
criterion_main!(benches);
