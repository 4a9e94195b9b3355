//! Distance queries against two independent oracles: parry3d (f64) and a
//! brute-force line search (the distance from a point sliding along the
//! arm segment to a convex obstacle is convex in the slide parameter: dense
//! sampling, then golden-section refinement around the best sample).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)] // test code: a panic is a failed test; exact zeros are asserted on purpose

mod common;

use controller::Vec3;
use controller::geometry::obb::{Obb, segment_box};
use controller::geometry::polygon::{ConvexPolygon, segment_polygon};
use controller::geometry::segment::{
    PreparedSegment, point_segment, prepared_segment_segment, prepared_segment_segment_params,
    segment_segment, segment_segment_params,
};
use controller::geometry::sphere::{Sphere, segment_sphere};
use controller::geometry::{Closest, LineSegment};
use parry3d_f64::na as pna;
use proptest::prelude::*;
use rand::Rng;

fn pp(v: &Vec3) -> pna::Point3<f64> {
    pna::Point3::new(v.x, v.y, v.z)
}

fn parry_segment_distance(p: &LineSegment, q: &LineSegment) -> f64 {
    let id = pna::Isometry3::identity();
    let a = parry3d_f64::shape::Segment::new(pp(&p.a), pp(&p.b));
    let b = parry3d_f64::shape::Segment::new(pp(&q.a), pp(&q.b));
    parry3d_f64::query::distance(&id, &a, &id, &b).unwrap()
}

/// min over s ∈ [0, 1] of `g(s)` for convex g: 2001 samples, then
/// golden-section search in the bracket around the best.
fn convex_min(g: impl Fn(f64) -> f64) -> f64 {
    let n = 2000;
    let (mut best_i, mut best) = (0, f64::INFINITY);
    for i in 0..=n {
        let v = g(i as f64 / n as f64);
        if v < best {
            best = v;
            best_i = i;
        }
    }
    let (mut lo, mut hi) = ((best_i.max(1) - 1) as f64 / n as f64, ((best_i + 1).min(n)) as f64 / n as f64);
    let r = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..200 {
        let m1 = hi - r * (hi - lo);
        let m2 = lo + r * (hi - lo);
        if g(m1) < g(m2) { hi = m2 } else { lo = m1 }
    }
    best.min(g((lo + hi) / 2.0)).min(g(0.0)).min(g(1.0))
}

fn random_point(rng: &mut impl Rng, scale: f64) -> Vec3 {
    Vec3::new(
        rng.random_range(-scale..scale),
        rng.random_range(-scale..scale),
        rng.random_range(-scale..scale),
    )
}

/// A random pair drawn from the awkward families as often as from the generic one.
fn random_pair(rng: &mut impl Rng) -> (LineSegment, LineSegment) {
    let a = random_point(rng, 1.0);
    let b = random_point(rng, 1.0);
    let p = LineSegment::new(a, b);
    let d = b - a;
    let q = match rng.random_range(0..8) {
        // parallel, offset
        0 => {
            let o = random_point(rng, 0.5);
            LineSegment::new(a + o + d * rng.random_range(-1.0..1.0), a + o + d * rng.random_range(-1.0..2.0))
        }
        // collinear, overlapping or not
        1 => LineSegment::new(a + d * rng.random_range(-1.5..1.5), a + d * rng.random_range(-1.5..1.5)),
        // intersecting: through a point of p
        2 => {
            let x = p.at(rng.random_range(0.0..1.0));
            let u = random_point(rng, 1.0);
            LineSegment::new(x - u * rng.random_range(0.0..1.0), x + u * rng.random_range(0.0..1.0))
        }
        // zero-length q
        3 => {
            let x = random_point(rng, 1.0);
            LineSegment::new(x, x)
        }
        // nearly parallel
        4 => {
            let o = random_point(rng, 0.3);
            let tilt = random_point(rng, 1e-7);
            LineSegment::new(a + o, b + o + tilt)
        }
        // touching at an end point
        5 => LineSegment::new(b, random_point(rng, 1.0)),
        _ => LineSegment::new(random_point(rng, 1.0), random_point(rng, 1.0)),
    };
    if rng.random_range(0..10) == 0 {
        // zero-length p too, sometimes
        return (LineSegment::new(a, a), q);
    }
    (p, q)
}

fn check_pair_realises(c: &Closest, p: &LineSegment, on_obstacle_dist: f64) {
    assert!((c.distance - (c.on_segment - c.on_obstacle).norm()).abs() < 1e-12);
    assert!((c.on_segment - p.at(c.s)).norm() < 1e-12);
    assert!(on_obstacle_dist < 1e-9, "obstacle point off the obstacle by {on_obstacle_dist}");
}

/// ≥ 100 000 random pairs, a third of them parallel, collinear, crossing,
/// zero-length, nearly parallel or touching. Against the brute force the
/// distance agrees to 1e-9 everywhere. Against parry it agrees to 1e-9
/// except on nearly parallel pairs where parry's answer is *larger* than a
/// pair of points we exhibit (so parry is the inexact one): those are
/// counted, and each is confirmed by the brute force.
#[test]
fn segment_segment_agrees_with_parry_and_brute_force_on_100k_pairs() {
    let mut rng = common::rng(10);
    let mut worst_parry = 0.0f64;
    let mut worst_brute = 0.0f64;
    let mut parry_worse = 0;
    for i in 0..100_000 {
        let (p, q) = random_pair(&mut rng);
        let c = segment_segment(&p, &q);
        check_pair_realises(&c, &p, point_segment(&q, &c.on_obstacle).distance);
        let parry = parry_segment_distance(&p, &q);
        let off = (c.distance - parry).abs();
        if off > 1e-9 {
            // Ours is a real pair of points, so parry can only be right if ours is larger.
            assert!(c.distance < parry, "ours {} > parry {parry} for {p:?} {q:?}", c.distance);
            let brute = convex_min(|s| point_segment(&q, &p.at(s)).distance);
            assert!((c.distance - brute).abs() <= 1e-9, "ours {} brute {brute}", c.distance);
            parry_worse += 1;
        } else {
            worst_parry = worst_parry.max(off);
        }
        // Brute force on a tenth of the rest (it is slow).
        if i % 10 == 0 {
            let brute = convex_min(|s| point_segment(&q, &p.at(s)).distance);
            worst_brute = worst_brute.max((c.distance - brute).abs());
        }
    }
    eprintln!(
        "worst vs parry {worst_parry:e}; vs brute force {worst_brute:e}; parry inexact on {parry_worse} pairs"
    );
    assert!(worst_brute <= 1e-9, "brute force disagrees by {worst_brute:e}");
    assert!(parry_worse < 2_000, "{parry_worse} disagreements with parry");
}

/// The prepared form on the same awkward families: the same answer as
/// the bare one to rounding (a reciprocal multiplies where the bare one
/// divides), a real pair of points, and the same parameters as its own
/// `_params` routine. Its special cases (points, nearly parallel) take
/// the bare one's path, so there they agree bit for bit.
#[test]
fn prepared_segment_segment_is_the_bare_routine_to_rounding() {
    let mut rng = common::rng(12);
    let (mut worst, mut identical, mut special) = (0.0f64, 0, 0);
    for _ in 0..100_000 {
        let (p, q) = random_pair(&mut rng);
        let (pp, qp) = (PreparedSegment::new(&p), PreparedSegment::new(&q));
        let (bare, prep) = (segment_segment(&p, &q), prepared_segment_segment(&pp, &qp));
        check_pair_realises(&prep, &p, point_segment(&q, &prep.on_obstacle).distance);
        let (s, t) = prepared_segment_segment_params(&pp, &qp);
        assert_eq!((s, qp.at(t)), (prep.s, prep.on_obstacle));
        let off = (bare.distance - prep.distance).abs();
        assert!(off <= 1e-12, "{p:?} {q:?}: bare {} prepared {}", bare.distance, prep.distance);
        worst = worst.max(off);
        if bare == prep {
            identical += 1;
        }
        let (a, e) = ((p.b - p.a).norm_squared(), (q.b - q.a).norm_squared());
        let b = (p.b - p.a).dot(&(q.b - q.a));
        if a <= 1e-300 || e <= 1e-300 || a * e - b * b < 1e-6 * a * e {
            special += 1;
            assert_eq!(bare, prep, "special case {p:?} {q:?}");
            assert_eq!(segment_segment_params(&p, &q), prepared_segment_segment_params(&pp, &qp));
        }
    }
    eprintln!("prepared vs bare: worst {worst:e}, identical {identical} of 100 000, {special} special cases");
    assert!(special > 10_000, "the awkward families are drawn: {special}");
}

#[test]
fn capsule_capsule_agrees_with_parry() {
    let mut rng = common::rng(11);
    let id = pna::Isometry3::identity();
    let mut worst = 0.0f64;
    for _ in 0..20_000 {
        let (p, q) = random_pair(&mut rng);
        let (r1, r2) = (rng.random_range(0.0..0.2), rng.random_range(0.0..0.2));
        let ours = segment_segment(&p, &q).distance - r1 - r2;
        let a = parry3d_f64::shape::Capsule::new(pp(&p.a), pp(&p.b), r1);
        let b = parry3d_f64::shape::Capsule::new(pp(&q.a), pp(&q.b), r2);
        let theirs = parry3d_f64::query::distance(&id, &a, &id, &b).unwrap();
        // parry reports 0 for overlapping shapes; ours goes negative (down to −r1 − r2).
        if theirs > 0.0 {
            // Ours comes from a real pair of points: never above parry's. GJK
            // stops short of the truth by up to ~1e-5 here: parry's accuracy.
            assert!(ours <= theirs + 1e-9, "ours {ours}, parry {theirs}");
            assert!(theirs - ours < 1e-4, "ours {ours}, parry {theirs}");
            worst = worst.max(theirs - ours);
        } else {
            assert!(ours <= 1e-6, "parry says overlap, ours {ours}");
        }
    }
    eprintln!("capsule–capsule: parry's GJK above ours by at most {worst:e}");
}

fn random_polygon(rng: &mut impl Rng) -> ConvexPolygon {
    // A convex polygon: points on an ellipse at increasing angles, in a random plane.
    let n = rng.random_range(3..9);
    let mut angles: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..std::f64::consts::TAU)).collect();
    angles.sort_by(f64::total_cmp);
    angles.dedup_by(|a, b| (*a - *b).abs() < 0.05);
    if angles.len() < 3 {
        angles = vec![0.0, 2.0, 4.0];
    }
    let (rx, ry) = (rng.random_range(0.1..1.0), rng.random_range(0.1..1.0));
    let rot = controller::so3::exp(&random_point(rng, 3.0));
    let c = random_point(rng, 0.5);
    let verts = angles.iter().map(|t| c + rot * Vec3::new(rx * t.cos(), ry * t.sin(), 0.0)).collect();
    ConvexPolygon::new(verts).unwrap()
}

fn point_polygon(p: &Vec3, poly: &ConvexPolygon) -> f64 {
    let d = poly.plane_distance(p);
    let q = p - poly.normal() * d;
    if poly.contains_projection(&q) {
        return d.abs();
    }
    poly.edges().map(|e| point_segment(&e, p).distance).fold(f64::INFINITY, f64::min)
}

#[test]
fn segment_polygon_agrees_with_brute_force() {
    let mut rng = common::rng(12);
    let mut worst = 0.0f64;
    for _ in 0..5_000 {
        let poly = random_polygon(&mut rng);
        let (p, _) = random_pair(&mut rng);
        let c = segment_polygon(&p, &poly);
        let brute = convex_min(|s| point_polygon(&p.at(s), &poly));
        worst = worst.max((c.distance - brute).abs());
        check_pair_realises(&c, &p, point_polygon(&c.on_obstacle, &poly));
    }
    assert!(worst <= 1e-9, "worst {worst:e}");
}

fn random_box(rng: &mut impl Rng) -> Obb {
    Obb {
        center: random_point(rng, 0.5),
        rotation: controller::so3::exp(&random_point(rng, 3.0)),
        half: Vec3::new(
            rng.random_range(0.01..0.6),
            rng.random_range(0.01..0.6),
            rng.random_range(0.01..0.6),
        ),
    }
}

fn point_box(p: &Vec3, b: &Obb) -> f64 {
    let l = b.rotation.tr_mul(&(p - b.center));
    let h = b.half;
    let q = Vec3::new(l.x.clamp(-h.x, h.x), l.y.clamp(-h.y, h.y), l.z.clamp(-h.z, h.z));
    (l - q).norm()
}

#[test]
fn segment_box_agrees_with_brute_force() {
    let mut rng = common::rng(13);
    let mut worst = 0.0f64;
    for _ in 0..5_000 {
        let b = random_box(&mut rng);
        let (p, _) = random_pair(&mut rng);
        let c = segment_box(&p, &b);
        let brute = convex_min(|s| point_box(&p.at(s), &b));
        worst = worst.max((c.distance - brute).abs());
        check_pair_realises(&c, &p, point_box(&c.on_obstacle, &b));
    }
    assert!(worst <= 1e-9, "worst {worst:e}");
}

#[test]
fn segment_sphere_is_the_centre_distance_less_the_radius() {
    let mut rng = common::rng(14);
    for _ in 0..10_000 {
        let (p, _) = random_pair(&mut rng);
        let s = Sphere { center: random_point(&mut rng, 1.0), radius: rng.random_range(0.0..0.5) };
        let c = segment_sphere(&p, &s);
        let brute = convex_min(|t| ((p.at(t) - s.center).norm() - s.radius).max(0.0));
        assert!((c.distance - brute).abs() < 1e-9);
        if c.distance > 0.0 {
            assert!(((c.on_obstacle - s.center).norm() - s.radius).abs() < 1e-12);
        }
    }
}

proptest! {
    #[test]
    fn segment_distance_is_symmetric_translation_invariant_and_nonnegative(
        a in prop::array::uniform3(-2.0f64..2.0), b in prop::array::uniform3(-2.0f64..2.0),
        c in prop::array::uniform3(-2.0f64..2.0), d in prop::array::uniform3(-2.0f64..2.0),
        shift in prop::array::uniform3(-100.0f64..100.0),
    ) {
        let v = |x: [f64; 3]| Vec3::new(x[0], x[1], x[2]);
        let p = LineSegment::new(v(a), v(b));
        let q = LineSegment::new(v(c), v(d));
        let pq = segment_segment(&p, &q).distance;
        let qp = segment_segment(&q, &p).distance;
        prop_assert!(pq >= 0.0);
        prop_assert!((pq - qp).abs() < 1e-12);
        let t = v(shift);
        let moved = segment_segment(&LineSegment::new(p.a + t, p.b + t), &LineSegment::new(q.a + t, q.b + t)).distance;
        prop_assert!((moved - pq).abs() < 1e-9);
    }

    #[test]
    fn a_segment_through_a_box_or_face_is_at_distance_zero(
        t in 0.05f64..0.95, dir in prop::array::uniform3(-1.0f64..1.0), len in 0.1f64..2.0,
    ) {
        let u = Vec3::new(dir[0], dir[1], dir[2]);
        prop_assume!(u.norm() > 0.1);
        let u = u.normalize();
        let b = Obb { center: Vec3::zeros(), rotation: nalgebra::Matrix3::identity(), half: Vec3::new(0.3, 0.2, 0.1) };
        // A segment whose point at parameter t is the box centre.
        let seg = LineSegment::new(-u * len * t, u * len * (1.0 - t));
        prop_assert_eq!(segment_box(&seg, &b).distance, 0.0);
        let square = ConvexPolygon::new(vec![
            Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(-1.0, 1.0, 0.0),
        ]).unwrap();
        if u.z.abs() > 0.2 {
            prop_assert_eq!(segment_polygon(&seg, &square).distance, 0.0);
        }
    }
}

#[test]
fn the_mesh_bvh_finds_the_same_nearest_triangle_as_testing_every_one() {
    use controller::geometry::mesh::TriangleMesh;
    let mut rng = common::rng(15);
    // A bumpy closed surface: a UV sphere with random radial noise (triangles stay valid).
    let (rings, sectors) = (20, 30);
    let mut v = Vec::new();
    for i in 0..=rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..sectors {
            let ph = std::f64::consts::TAU * j as f64 / sectors as f64;
            let r = 0.5 + rng.random_range(-0.02..0.02);
            v.push(Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()) * r);
        }
    }
    let mut t = Vec::new();
    for i in 0..rings {
        for j in 0..sectors {
            let (a, b) = (i * sectors + j, i * sectors + (j + 1) % sectors);
            let (c, d) = ((i + 1) * sectors + j, (i + 1) * sectors + (j + 1) % sectors);
            if i > 0 {
                t.push([a, c, b]);
            }
            if i + 1 < rings {
                t.push([b, c, d]);
            }
        }
    }
    let mesh = TriangleMesh::new(&v, &t).unwrap();
    for _ in 0..2_000 {
        let seg = LineSegment::new(random_point(&mut rng, 1.2), random_point(&mut rng, 1.2));
        let brute = mesh.segment_distance_brute(&seg);
        let bvh = mesh.segment_distance(&seg, f64::INFINITY);
        assert!((bvh.distance - brute.distance).abs() < 1e-12, "{} vs {}", bvh.distance, brute.distance);
        // With a cut-off: the same answer when within it, nothing when not.
        let cut = mesh.segment_distance(&seg, 0.1);
        if brute.distance < 0.1 {
            assert!((cut.distance - brute.distance).abs() < 1e-12);
        } else {
            assert!(cut.distance.is_infinite());
        }
    }
}

/// A random convex prism or frustum: an n-gon at z = −h scaled by 1 and at
/// z = +h scaled by `taper`, rotated and moved at random.
fn random_polyhedron(rng: &mut impl Rng) -> (controller::geometry::polyhedron::ConvexPolyhedron, Vec<Vec3>) {
    let n = rng.random_range(3..10);
    let (r, h, taper) = (rng.random_range(0.1..0.8), rng.random_range(0.05..0.6), rng.random_range(0.3..1.0));
    let rot = controller::so3::exp(&random_point(rng, 3.0));
    let c = random_point(rng, 0.5);
    let mut v = Vec::new();
    for (z, k) in [(-h, 1.0), (h, taper)] {
        for i in 0..n {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            v.push(c + rot * Vec3::new(r * k * a.cos(), r * k * a.sin(), z));
        }
    }
    let mut faces = vec![(0..n).rev().collect::<Vec<_>>(), (n..2 * n).collect()];
    for i in 0..n {
        faces.push(vec![i, (i + 1) % n, n + (i + 1) % n, n + i]);
    }
    (controller::geometry::polyhedron::ConvexPolyhedron::new(&v, &faces).unwrap(), v)
}

fn point_polyhedron(p: &Vec3, poly: &controller::geometry::polyhedron::ConvexPolyhedron) -> f64 {
    if poly.faces().iter().all(|f| f.plane_distance(p) <= 0.0) {
        return 0.0;
    }
    poly.faces().iter().map(|f| point_polygon(p, f)).fold(f64::INFINITY, f64::min)
}

#[test]
fn segment_polyhedron_agrees_with_brute_force_and_with_the_box_query() {
    use controller::geometry::polyhedron::segment_polyhedron;
    let mut rng = common::rng(16);
    let mut worst = 0.0f64;
    for _ in 0..5_000 {
        let (poly, _) = random_polyhedron(&mut rng);
        let (p, _) = random_pair(&mut rng);
        let c = segment_polyhedron(&p, &poly);
        let brute = convex_min(|s| point_polyhedron(&p.at(s), &poly));
        worst = worst.max((c.distance - brute).abs());
        check_pair_realises(&c, &p, point_polyhedron(&c.on_obstacle, &poly));
    }
    assert!(worst <= 1e-9, "worst {worst:e}");
    // A box as a polyhedron gives what the box query gives.
    for _ in 0..2_000 {
        let b = random_box(&mut rng);
        let k = b.corners();
        // corners(): bit 0 → x, bit 1 → y, bit 2 → z.
        let faces = vec![
            vec![0, 2, 3, 1],
            vec![4, 5, 7, 6],
            vec![0, 1, 5, 4],
            vec![2, 6, 7, 3],
            vec![0, 4, 6, 2],
            vec![1, 3, 7, 5],
        ];
        let poly = controller::geometry::polyhedron::ConvexPolyhedron::new(&k, &faces).unwrap();
        let (p, _) = random_pair(&mut rng);
        let a = segment_polyhedron(&p, &poly).distance;
        let bb = segment_box(&p, &b).distance;
        assert!((a - bb).abs() < 1e-9, "{a} vs {bb}");
    }
}
