//! Segment – triangle distance on a triangle held by value, for the mesh's
//! per-triangle test (`super::mesh`).
//!
//! The method and the arithmetic are those of
//! [`super::polygon::segment_polygon`] (eq.
//! 29–32): the segment's end points' signed plane distances
//! `d = n̂·p − offset`; if they differ in sign, the crossing point, inside
//! the face when `m̂ᵢ·(x − vᵢ) ≤ 0` for every edge normal m̂ᵢ (distance 0);
//! else each end point's foot `p − d n̂` if inside (distance |d|); both
//! inside ends the search; otherwise the three edges by segment–segment.
//! Held by value (vertices, edge normals, normal and offset side by side)
//! it reads one cache line pair instead of chasing the polygon's vertex
//! list, and its answers are the polygon routine's bit for bit (tested).
//!
//! The body repeats the polygon routine's on purpose: one routine generic
//! over both faces measured 1.6× slower in the mesh benchmark (16.8 µs
//! against 10.8 µs, `cargo bench -p controller --bench detection --
//! "mesh, moving"`), as the compiler then no longer inlines the three
//! segment–segment tests into the triangle test. The bit-for-bit test
//! keeps the two together.

use super::polygon::ConvexPolygon;
use super::segment::segment_segment;
use super::{Closest, LineSegment};
use crate::Vec3;

/// A triangle by value: vertices, edge normals, normal and plane offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatTriangle {
    v: [Vec3; 3],
    edge_normals: [Vec3; 3],
    normal: Vec3,
    offset: f64,
}

impl FlatTriangle {
    /// The triangle of a three-vertex face (`None` for a larger polygon).
    pub fn of(poly: &ConvexPolygon) -> Option<Self> {
        let (v, m) = (poly.vertices(), poly.edge_normals());
        if v.len() != 3 || m.len() != 3 {
            return None;
        }
        Some(FlatTriangle {
            v: [v[0], v[1], v[2]],
            edge_normals: [m[0], m[1], m[2]],
            normal: poly.normal(),
            offset: poly.offset(),
        })
    }

    #[inline]
    fn plane_distance(&self, p: &Vec3) -> f64 {
        self.normal.dot(p) - self.offset
    }

    #[inline]
    fn contains_projection(&self, q: &Vec3) -> bool {
        self.v.iter().zip(&self.edge_normals).all(|(v, m)| m.dot(&(q - v)) <= 0.0)
    }
}

/// Exact nearest pair between segment `seg` and triangle `t` (the same
/// answer as [`super::polygon::segment_polygon`] on the face it was made
/// from).
pub fn segment_triangle(seg: &LineSegment, t: &FlatTriangle) -> Closest {
    let da = t.plane_distance(&seg.a);
    let db = t.plane_distance(&seg.b);
    if (da <= 0.0 && db >= 0.0) || (da >= 0.0 && db <= 0.0) {
        let den = da - db;
        let s = if den == 0.0 { 0.0 } else { da / den };
        let x = seg.at(s);
        let xq = x - t.normal * t.plane_distance(&x);
        if t.contains_projection(&xq) {
            return Closest { distance: 0.0, s, on_segment: x, on_obstacle: xq };
        }
    }
    let mut best = Closest::far();
    let mut inside = 0;
    for (s, p, d) in [(0.0, seg.a, da), (1.0, seg.b, db)] {
        let q = p - t.normal * d;
        if t.contains_projection(&q) {
            best = best.min(Closest { distance: d.abs(), s, on_segment: p, on_obstacle: q });
            inside += 1;
        }
    }
    if inside == 2 {
        return best;
    }
    for i in 0..3 {
        best = best.min(segment_segment(seg, &LineSegment::new(t.v[i], t.v[(i + 1) % 3])));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::polygon::segment_polygon;

    #[test]
    fn answers_are_the_polygon_routines_bit_for_bit() {
        let mut x: u64 = 7;
        let mut r = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut checked = 0;
        for _ in 0..20_000 {
            let mut p = || Vec3::new(r(), r(), r());
            let Ok(poly) = ConvexPolygon::new(vec![p(), p(), p()]) else { continue };
            let t = FlatTriangle::of(&poly).unwrap(); // ok: unit test
            // Some segments pierce, some lie over the face, most pass by.
            let seg = LineSegment::new(p(), p());
            let (a, b) = (segment_triangle(&seg, &t), segment_polygon(&seg, &poly));
            assert_eq!(a, b, "{seg:?} {poly:?}");
            checked += 1;
        }
        assert!(checked > 19_000);
    }

    #[test]
    fn a_larger_polygon_is_not_a_triangle() {
        let sq =
            ConvexPolygon::new(vec![Vec3::zeros(), Vec3::x(), Vec3::new(1.0, 1.0, 0.0), Vec3::y()]).unwrap(); // ok: unit test
        assert!(FlatTriangle::of(&sq).is_none());
    }
}
