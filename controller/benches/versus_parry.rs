//! Every shape pair the detector queries, standoff against parry3d-f64 on
//! the same inputs in the same run, in one criterion group: 256 random
//! segments (ends in [−1, 1]³) against each shape; each benchmark runs all
//! 256, so ns per query = the time / 256. parry's like-for-like routine is
//! benchmarked beside `query::distance` where parry has one.
//! Run: `cargo bench -p controller --bench versus_parry`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // benchmark code

use controller::Vec3;
use controller::geometry::LineSegment;
use controller::geometry::mesh::TriangleMesh;
use controller::geometry::obb::{Obb, segment_box};
use controller::geometry::polygon::{ConvexPolygon, segment_polygon};
use controller::geometry::polyhedron::{ConvexPolyhedron, segment_polyhedron};
use controller::geometry::segment::{PreparedSegment, prepared_segment_segment, segment_segment};
use controller::geometry::sphere::{Sphere, segment_sphere};
use criterion::{Criterion, criterion_group, criterion_main};
use parry3d_f64::na as pna;
use parry3d_f64::query;
use parry3d_f64::shape as ps;
use std::hint::black_box;

mod shapes;

const N: usize = 256;

fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut x = seed;
    move || {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

fn segments(seed: u64) -> Vec<LineSegment> {
    let mut r = lcg(seed);
    (0..N).map(|_| LineSegment::new(Vec3::new(r(), r(), r()), Vec3::new(r(), r(), r()))).collect()
}

fn pt(v: &Vec3) -> pna::Point3<f64> {
    pna::Point3::new(v.x, v.y, v.z)
}

fn pseg(s: &LineSegment) -> ps::Segment {
    ps::Segment::new(pt(&s.a), pt(&s.b))
}

/// A random convex hull of `n` points in a 0.3 m ball around (0.5, 0, 0):
/// parry's hull triangulation, as our polyhedron and as parry's.
pub fn hull(n: usize, seed: u64) -> (ConvexPolyhedron, ps::ConvexPolyhedron) {
    let mut r = lcg(seed);
    let pts: Vec<pna::Point3<f64>> = (0..n)
        .map(|_| {
            let v = pna::Vector3::new(r(), r(), r()).normalize() * (0.2 + 0.1 * r().abs());
            pna::Point3::new(0.5 + v.x, v.y, v.z)
        })
        .collect();
    let (v, t) = parry3d_f64::transformation::convex_hull(&pts);
    let ours = ConvexPolyhedron::new(
        &v.iter().map(|p| Vec3::new(p.x, p.y, p.z)).collect::<Vec<_>>(),
        &t.iter().map(|f| f.iter().map(|&i| i as usize).collect()).collect::<Vec<_>>(),
    )
    .unwrap();
    (ours, ps::ConvexPolyhedron::from_convex_hull(&pts).unwrap())
}

/// parry's own segment–segment routine, as its `query::distance` would
/// finish it: the distance between the two points it locates.
fn like_for_like(p: &ps::Segment, q: &ps::Segment) -> f64 {
    let (l1, l2) =
        query::details::closest_points_segment_segment_with_locations_nD((&p.a, &p.b), (&q.a, &q.b));
    (p.point_at(&l1) - q.point_at(&l2)).norm()
}

#[inline(never)]
fn ss_bare(a: &[LineSegment], b: &[LineSegment]) -> f64 {
    a.iter().zip(b).map(|(p, q)| segment_segment(black_box(p), black_box(q)).distance).sum()
}

#[inline(never)]
fn ss_prepared(a: &[PreparedSegment], b: &[PreparedSegment]) -> f64 {
    a.iter().zip(b).map(|(p, q)| prepared_segment_segment(black_box(p), black_box(q)).distance).sum()
}

/// The worst case for the prepared form: both sides prepared in every query.
#[inline(never)]
fn ss_preparing(a: &[LineSegment], b: &[LineSegment]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            let (p, q) = (PreparedSegment::new(black_box(p)), PreparedSegment::new(black_box(q)));
            prepared_segment_segment(&p, &q).distance
        })
        .sum()
}

#[inline(never)]
fn ss_parry(pp: &[(ps::Segment, ps::Segment)]) -> f64 {
    pp.iter().map(|(p, q)| like_for_like(black_box(p), black_box(q))).sum()
}

fn versus(c: &mut Criterion) {
    let segs = segments(1);
    let others = segments(2);
    let id = pna::Isometry3::identity();
    let mut g = c.benchmark_group("standoff vs parry (256 queries)");

    // Segment–segment: parry's distance, and its like-for-like routine.
    let pp: Vec<_> = segs.iter().zip(&others).map(|(a, b)| (pseg(a), pseg(b))).collect();
    // Each loop is a function of its own, the same for every contender, so
    // none is measured inlined into this long function's code.
    g.bench_function("segment–segment / standoff, two bare segments", |b| {
        b.iter(|| ss_bare(&segs, &others))
    });
    // As the detector queries: each arm piece prepared once per detection,
    // a polyhedron's edges once at load (geometry::segment::PreparedSegment).
    let (prep_a, prep_b): (Vec<_>, Vec<_>) =
        segs.iter().zip(&others).map(|(p, q)| (PreparedSegment::new(p), PreparedSegment::new(q))).unzip();
    g.bench_function("segment–segment / standoff, prepared", |b| b.iter(|| ss_prepared(&prep_a, &prep_b)));
    g.bench_function("segment–segment / standoff, preparing both in each query", |b| {
        b.iter(|| ss_preparing(&segs, &others))
    });
    g.bench_function("segment–segment / parry query::distance", |b| {
        b.iter(|| {
            pp.iter()
                .map(|(p, q)| query::distance(&id, black_box(p), &id, black_box(q)).unwrap())
                .sum::<f64>()
        })
    });
    g.bench_function("segment–segment / parry closest_points_segment_segment_with_locations_nD", |b| {
        b.iter(|| ss_parry(&pp))
    });

    // Batched: the arm's 3 segments against 64 obstacle segments (192
    // pairs), structure-of-arrays, against the scalar routine and parry's
    // like-for-like one on the same pairs.
    let arm3 = &segs[..3];
    let obstacles = &others[..64];
    let soa = controller::geometry::segment_batch::Segments::new(obstacles);
    let mut out = [0.0f64; 64];
    g.bench_function("segment–segment ×192 batched / standoff segment_batch", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for p in arm3 {
                controller::geometry::segment_batch::distances(black_box(p), &soa, &mut out);
                sum += out.iter().sum::<f64>();
            }
            sum
        })
    });
    g.bench_function("segment–segment ×192 batched / standoff scalar", |b| {
        b.iter(|| {
            arm3.iter()
                .map(|p| {
                    obstacles
                        .iter()
                        .map(|q| segment_segment(black_box(p), black_box(q)).distance)
                        .sum::<f64>()
                })
                .sum::<f64>()
        })
    });
    let parry_obs: Vec<_> = obstacles.iter().map(pseg).collect();
    let parry_arm: Vec<_> = arm3.iter().map(pseg).collect();
    g.bench_function(
        "segment–segment ×192 batched / parry closest_points_segment_segment_with_locations_nD",
        |b| {
            b.iter(|| {
                parry_arm
                    .iter()
                    .map(|p| parry_obs.iter().map(|q| like_for_like(black_box(p), black_box(q))).sum::<f64>())
                    .sum::<f64>()
            })
        },
    );

    // Capsule–capsule: ours is segment–segment less the radii.
    let caps: Vec<_> = segs
        .iter()
        .zip(&others)
        .map(|(a, b)| {
            (ps::Capsule::new(pt(&a.a), pt(&a.b), 0.05), ps::Capsule::new(pt(&b.a), pt(&b.b), 0.07))
        })
        .collect();
    g.bench_function("capsule–capsule / standoff", |b| {
        b.iter(|| {
            segs.iter()
                .zip(&others)
                .map(|(p, q)| (segment_segment(black_box(p), black_box(q)).distance - 0.12).max(0.0))
                .sum::<f64>()
        })
    });
    g.bench_function("capsule–capsule / parry query::distance", |b| {
        b.iter(|| {
            caps.iter()
                .map(|(p, q)| query::distance(&id, black_box(p), &id, black_box(q)).unwrap())
                .sum::<f64>()
        })
    });

    // Segment–box (an oriented box).
    let rot = pna::Rotation3::from_euler_angles(0.3, -0.2, 0.7);
    let obb = Obb {
        center: Vec3::new(0.4, 0.1, -0.2),
        rotation: controller::so3::from_rpy(0.3, -0.2, 0.7),
        half: Vec3::new(0.2, 0.1, 0.3),
    };
    let cub = ps::Cuboid::new(pna::Vector3::new(0.2, 0.1, 0.3));
    let box_pose = pna::Isometry3::from_parts(
        pna::Translation3::new(0.4, 0.1, -0.2),
        pna::UnitQuaternion::from_rotation_matrix(&rot),
    );
    let psegs: Vec<_> = segs.iter().map(pseg).collect();
    g.bench_function("segment–box / standoff", |b| {
        b.iter(|| segs.iter().map(|s| segment_box(black_box(s), &obb).distance).sum::<f64>())
    });
    g.bench_function("segment–box / parry query::distance", |b| {
        b.iter(|| {
            psegs.iter().map(|s| query::distance(&id, black_box(s), &box_pose, &cub).unwrap()).sum::<f64>()
        })
    });

    // Segment–triangle.
    let tri = [Vec3::new(0.6, -0.3, 0.1), Vec3::new(0.9, 0.2, -0.2), Vec3::new(0.3, 0.4, 0.5)];
    let ours_tri = ConvexPolygon::new(tri.to_vec()).unwrap();
    let ptri = ps::Triangle::new(pt(&tri[0]), pt(&tri[1]), pt(&tri[2]));
    g.bench_function("segment–triangle / standoff", |b| {
        b.iter(|| segs.iter().map(|s| segment_polygon(black_box(s), &ours_tri).distance).sum::<f64>())
    });
    g.bench_function("segment–triangle / parry query::distance", |b| {
        b.iter(|| psegs.iter().map(|s| query::distance(&id, black_box(s), &id, &ptri).unwrap()).sum::<f64>())
    });

    // Segment–sphere.
    let sphere = Sphere { center: Vec3::new(0.2, -0.4, 0.3), radius: 0.15 };
    let ball = ps::Ball::new(0.15);
    let ball_pose = pna::Isometry3::translation(0.2, -0.4, 0.3);
    g.bench_function("segment–sphere / standoff", |b| {
        b.iter(|| segs.iter().map(|s| segment_sphere(black_box(s), &sphere).distance).sum::<f64>())
    });
    g.bench_function("segment–sphere / parry query::distance", |b| {
        b.iter(|| {
            psegs.iter().map(|s| query::distance(&id, black_box(s), &ball_pose, &ball).unwrap()).sum::<f64>()
        })
    });

    // Segment–convex hull of 12 random points (≈ 20 triangles).
    let (ours_hull, parry_hull) = hull(12, 3);
    g.bench_function("segment–12-point hull / standoff", |b| {
        b.iter(|| segs.iter().map(|s| segment_polyhedron(black_box(s), &ours_hull).distance).sum::<f64>())
    });
    g.bench_function("segment–12-point hull / parry query::distance", |b| {
        b.iter(|| {
            psegs.iter().map(|s| query::distance(&id, black_box(s), &id, &parry_hull).unwrap()).sum::<f64>()
        })
    });

    // Segment–octagonal prism (10 faces, as Ranger's base module; the
    // face/edge method, below GJK_MIN_FACES).
    let oct: Vec<Vec3> = (0..16)
        .map(|i| {
            let a = std::f64::consts::TAU * ((i % 8) as f64 + 0.5) / 8.0;
            Vec3::new(0.5 + 0.3 * a.cos(), 0.3 * a.sin(), if i < 8 { -0.2 } else { 0.2 })
        })
        .collect();
    let mut faces: Vec<Vec<usize>> = vec![(0..8).rev().collect(), (8..16).collect()];
    faces.extend((0..8).map(|i| vec![i, (i + 1) % 8, 8 + (i + 1) % 8, 8 + i]));
    let ours_oct = ConvexPolyhedron::new(&oct, &faces).unwrap();
    let parry_oct = ps::ConvexPolyhedron::from_convex_hull(&oct.iter().map(pt).collect::<Vec<_>>()).unwrap();
    g.bench_function("segment–octagonal prism / standoff", |b| {
        b.iter(|| segs.iter().map(|s| segment_polyhedron(black_box(s), &ours_oct).distance).sum::<f64>())
    });
    g.bench_function("segment–octagonal prism / parry query::distance", |b| {
        b.iter(|| {
            psegs.iter().map(|s| query::distance(&id, black_box(s), &id, &parry_oct).unwrap()).sum::<f64>()
        })
    });

    // Segment–triangle mesh (a 924-triangle UV sphere, our BVH against parry's TriMesh).
    let (v, t) = shapes::uv_sphere(1_000, Vec3::new(0.5, 0.0, 0.0), 0.3);
    let ours_mesh = TriangleMesh::new(&v, &t).unwrap();
    let pmesh = ps::TriMesh::new(
        v.iter().map(pt).collect(),
        t.iter().map(|f| [f[0] as u32, f[1] as u32, f[2] as u32]).collect(),
    )
    .unwrap();
    g.bench_function("segment–924-triangle mesh / standoff", |b| {
        b.iter(|| {
            segs.iter().map(|s| ours_mesh.segment_distance(black_box(s), f64::INFINITY).distance).sum::<f64>()
        })
    });
    g.bench_function("segment–924-triangle mesh / parry query::distance", |b| {
        b.iter(|| psegs.iter().map(|s| query::distance(&id, black_box(s), &id, &pmesh).unwrap()).sum::<f64>())
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = versus
}
criterion_main!(benches);
