//! Segment – convex polytope distance by GJK (Gilbert–Johnson–Keerthi),
//! with a certificate: the answer is returned only when it is proven
//! within [`TOLERANCE`] of the exact distance; otherwise (the segment
//! touches or enters the solid, a degenerate simplex, no convergence in
//! [`MAX_ITERATIONS`]) `None`, and the caller takes the exact face/edge
//! method (`polyhedron::segment_polyhedron_within`).
//!
//! GJK looks for the point of the Minkowski difference D = S − P nearest
//! the origin: its norm is the distance. D's support point in a direction
//! −v is `w = s_S(−v) − s_P(v)`: the segment end point farthest along −v
//! and the polytope vertex farthest along v. With v the point of the
//! current simplex (≤ 4 points of D) nearest the origin, every step adds w
//! and keeps the smallest sub-simplex that holds the new nearest point
//! (Ericson's Voronoi-region tests for point, edge, triangle, tetrahedron).
//! The distance d* satisfies `v·w / |v| ≤ d* ≤ |v|`, so when
//! `(|v|² − v·w) / |v| ≤ ε` the gap |v| − d* is at most ε: the answer is
//! certified ([`CERTIFIED`], 1e-13 m). The nearest points are the barycentric combinations of the
//! simplex's segment and polytope points.

use super::{Closest, LineSegment};
use crate::Vec3;

/// GJK stops once `(|v|² − v·w) / |v|`, the bound on |v| − d*, is at most
/// this (m).
pub const CERTIFIED: f64 = 1e-13;

/// The absolute error the certificate allows (m).
pub const TOLERANCE: f64 = 1e-12;

/// Steps before giving up (the caller falls back).
pub const MAX_ITERATIONS: usize = 40;

/// One simplex point: w = a − b, with a on the segment (parameter s) and b
/// a polytope vertex.
#[derive(Debug, Clone, Copy)]
struct Vertex {
    w: Vec3,
    a: Vec3,
    s: f64,
    b: Vec3,
}

/// The simplex and the weights of its nearest point to the origin.
#[derive(Debug, Clone, Copy)]
struct Simplex {
    v: [Vertex; 4],
    l: [f64; 4],
    n: usize,
}

impl Simplex {
    fn point(&self) -> Vec3 {
        (0..self.n).map(|i| self.v[i].w * self.l[i]).sum()
    }

    /// Keep the points listed, with these weights.
    fn keep<const K: usize>(&mut self, idx: [usize; K], l: [f64; K]) {
        let old = self.v;
        for k in 0..K {
            self.v[k] = old[idx[k]];
            self.l[k] = l[k];
        }
        self.n = K;
    }
}

/// The certified nearest pair of `seg` and the convex hull of `vertices`
/// when the two are apart, else `None`; an infinitely far answer as soon as the
/// lower bound v·w / |v| reaches `cutoff` (nothing nearer than that).
/// `center`, a point inside the hull, aims the first step (from it toward
/// the segment's middle).
pub fn segment_hull(seg: &LineSegment, vertices: &[Vec3], center: &Vec3, cutoff: f64) -> Option<Closest> {
    let first = *vertices.first()?;
    let support = |d: &Vec3| -> Vertex {
        // The segment's end point farthest along −d, the polytope's vertex farthest along d.
        let (a, s) = if seg.a.dot(d) <= seg.b.dot(d) { (seg.a, 0.0) } else { (seg.b, 1.0) };
        let mut b = first;
        let mut best = b.dot(d);
        for p in &vertices[1..] {
            let x = p.dot(d);
            if x > best {
                best = x;
                b = *p;
            }
        }
        Vertex { w: a - b, a, s, b }
    };
    let v0 = support(&((seg.a + seg.b) * 0.5 - center));
    let mut sx = Simplex { v: [v0; 4], l: [1.0, 0.0, 0.0, 0.0], n: 1 };
    let mut v = v0.w;
    for _ in 0..MAX_ITERATIONS {
        let vv = v.norm_squared();
        if !(vv > 1e-24) {
            return None; // touching or inside (or NaN): the exact method says where
        }
        let new = support(&v);
        let vw = v.dot(&new.w);
        if vw > 0.0 && vw * vw >= cutoff * cutoff * vv {
            return Some(Closest::far());
        }
        let gap = vv - vw;
        if gap <= CERTIFIED * vv.sqrt() {
            return Some(answer(&sx));
        }
        if (0..sx.n).any(|i| sx.v[i].w == new.w) {
            // No progress: v is the simplex's own nearest point, and what is
            // left of the gap is rounding; certified at the tolerance.
            return (gap <= TOLERANCE * vv.sqrt()).then(|| answer(&sx));
        }
        sx.v[sx.n] = new;
        sx.n += 1;
        if !nearest_on_simplex(&mut sx) {
            return None;
        }
        let next = sx.point();
        if !(next.norm_squared() < vv) {
            return None; // rounding: the norm must fall every step
        }
        v = next;
    }
    None
}

fn answer(sx: &Simplex) -> Closest {
    let (mut a, mut b, mut s) = (Vec3::zeros(), Vec3::zeros(), 0.0);
    for i in 0..sx.n {
        a += sx.v[i].a * sx.l[i];
        b += sx.v[i].b * sx.l[i];
        s += sx.v[i].s * sx.l[i];
    }
    Closest { distance: (a - b).norm(), s, on_segment: a, on_obstacle: b }
}

/// Reduce the simplex to the smallest part holding its point nearest the
/// origin, with that point's weights; `false` when the origin is inside a
/// tetrahedron or the simplex is degenerate.
fn nearest_on_simplex(sx: &mut Simplex) -> bool {
    match sx.n {
        2 => {
            line(sx, [0, 1]);
            true
        }
        3 => {
            triangle(sx, [0, 1, 2]);
            true
        }
        4 => tetrahedron(sx),
        _ => false,
    }
}

fn line(sx: &mut Simplex, [i, j]: [usize; 2]) {
    let (p, q) = (sx.v[i].w, sx.v[j].w);
    let d = q - p;
    let t = -p.dot(&d) / d.norm_squared();
    if !(t > 0.0) {
        sx.keep([i], [1.0]);
    } else if t >= 1.0 {
        sx.keep([j], [1.0]);
    } else {
        sx.keep([i, j], [1.0 - t, t]);
    }
}

/// Ericson's closest point of a triangle to the origin, by Voronoi regions.
fn triangle(sx: &mut Simplex, [i, j, k]: [usize; 3]) {
    let (a, b, c) = (sx.v[i].w, sx.v[j].w, sx.v[k].w);
    let (ab, ac) = (b - a, c - a);
    let (d1, d2) = (-ab.dot(&a), -ac.dot(&a));
    if d1 <= 0.0 && d2 <= 0.0 {
        return sx.keep([i], [1.0]);
    }
    let (d3, d4) = (-ab.dot(&b), -ac.dot(&b));
    if d3 >= 0.0 && d4 <= d3 {
        return sx.keep([j], [1.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let t = d1 / (d1 - d3);
        return sx.keep([i, j], [1.0 - t, t]);
    }
    let (d5, d6) = (-ab.dot(&c), -ac.dot(&c));
    if d6 >= 0.0 && d5 <= d6 {
        return sx.keep([k], [1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let t = d2 / (d2 - d6);
        return sx.keep([i, k], [1.0 - t, t]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        let t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return sx.keep([j, k], [1.0 - t, t]);
    }
    let den = 1.0 / (va + vb + vc);
    let (v, w) = (vb * den, vc * den);
    sx.keep([i, j, k], [1.0 - v - w, v, w]);
}

/// The nearest point over the faces the origin lies outside of; `false`
/// when it is inside (the two shapes meet) or the tetrahedron is flat.
fn tetrahedron(sx: &mut Simplex) -> bool {
    let faces = [([0, 1, 2], 3), ([0, 1, 3], 2), ([0, 2, 3], 1), ([1, 2, 3], 0)];
    let mut best: Option<(f64, Simplex)> = None;
    for (f, opp) in faces {
        let (a, b, c, d) = (sx.v[f[0]].w, sx.v[f[1]].w, sx.v[f[2]].w, sx.v[opp].w);
        let n = (b - a).cross(&(c - a));
        let (side_o, side_d) = (-n.dot(&a), n.dot(&(d - a)));
        if !(side_d.abs() > 1e-30) {
            return false;
        }
        if side_o * side_d >= 0.0 {
            continue; // the origin is on the tetrahedron's side of this face
        }
        let mut t = *sx;
        triangle(&mut t, f);
        let dd = t.point().norm_squared();
        if best.as_ref().is_none_or(|(b, _)| dd < *b) {
            best = Some((dd, t));
        }
    }
    match best {
        Some((_, t)) => {
            *sx = t;
            true
        }
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::polyhedron::{ConvexPolyhedron, exact_within};
    use rand::{Rng, SeedableRng};

    /// A random hull of `n` points (parry's triangulation) around `c`.
    fn hull(rng: &mut impl Rng, n: usize, c: Vec3, r: f64) -> Option<ConvexPolyhedron> {
        let pts: Vec<parry3d_f64::na::Point3<f64>> = (0..n)
            .map(|_| {
                let v = Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                let p = c + v * r;
                parry3d_f64::na::Point3::new(p.x, p.y, p.z)
            })
            .collect();
        let (v, t) = parry3d_f64::transformation::convex_hull(&pts);
        let v: Vec<Vec3> = v.iter().map(|p| Vec3::new(p.x, p.y, p.z)).collect();
        let f: Vec<Vec<usize>> = t.iter().map(|f| f.iter().map(|&i| i as usize).collect()).collect();
        ConvexPolyhedron::new(&v, &f).ok()
    }

    #[test]
    fn gjk_agrees_with_the_exact_method_to_1e_12_and_says_when_it_cannot() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let (mut certified, mut fell_back, mut touching, mut worst) = (0, 0, 0, 0.0f64);
        for case in 0..20_000 {
            let n = [4, 6, 12, 30][case % 4];
            let Some(poly) = hull(&mut rng, n, Vec3::new(0.5, 0.0, 0.0), 0.3) else { continue };
            // Segments from far to grazing to through the solid; some
            // parallel to a face (an end point pair offset along a face's plane).
            let mut p = || {
                Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
            };
            let seg = if case % 5 == 0 {
                let f = &poly.faces()[0];
                let (a, b) = (f.vertices()[0], f.vertices()[1]);
                let off = f.normal() * 1e-3 * (case % 7) as f64;
                LineSegment::new(a + off + (a - b) * 0.5, b + off + (b - a) * 0.5)
            } else {
                LineSegment::new(p(), p())
            };
            let exact = exact_within(&seg, &poly, f64::INFINITY);
            match segment_hull(&seg, poly.vertices(), &poly.center(), f64::INFINITY) {
                Some(c) => {
                    certified += 1;
                    let e = (c.distance - exact.distance).abs();
                    worst = worst.max(e);
                    assert!(
                        e <= TOLERANCE,
                        "case {case}: gjk {} exact {} ({e:e})",
                        c.distance,
                        exact.distance
                    );
                    // A real pair: the segment point at its parameter, the
                    // obstacle point inside every face's plane.
                    assert!((seg.at(c.s) - c.on_segment).norm() < 1e-12, "case {case}");
                    assert!(
                        poly.faces().iter().all(|f| f.plane_distance(&c.on_obstacle) < 1e-12),
                        "case {case}"
                    );
                    assert!(((c.on_segment - c.on_obstacle).norm() - c.distance).abs() < 1e-15);
                }
                None if exact.distance < 1e-9 => touching += 1,
                None => fell_back += 1,
            }
        }
        eprintln!(
            "certified {certified}, left to the exact method: {touching} touching or inside, {fell_back} apart; worst difference {worst:.1e} m"
        );
        // The fallback is exact, so this is about speed: GJK answers all
        // but a few in a thousand of the apart cases.
        assert!(fell_back * 200 < certified, "{fell_back} of {certified}");
    }

    #[test]
    fn a_cutoff_is_a_certified_lower_bound() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let poly = hull(&mut rng, 12, Vec3::new(0.5, 0.0, 0.0), 0.3).unwrap_or_else(|| panic!("a hull"));
        for _ in 0..2000 {
            let mut p = || {
                Vec3::new(
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                )
            };
            let seg = LineSegment::new(p(), p());
            let exact = exact_within(&seg, &poly, f64::INFINITY).distance;
            if let Some(c) = segment_hull(&seg, poly.vertices(), &poly.center(), 0.4) {
                if c.distance.is_infinite() {
                    assert!(exact >= 0.4 - TOLERANCE, "cut off at {exact}");
                } else {
                    assert!((c.distance - exact).abs() <= TOLERANCE);
                }
            }
        }
    }
}
