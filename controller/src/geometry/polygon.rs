//! Segment – convex planar polygon distance (docs/method.md §8, eq. 29–32).
//!
//! A face is a convex planar polygon, vertices counter-clockwise seen from
//! outside, so its unit normal n̂ points out. Precomputed at load: n̂ (the
//! average of the vertex normals Âᵢ × Âᵢ₊₁, normalised), the plane offset
//! n̂·p₀, and for each edge i the outward in-plane normal
//! m̂ᵢ = Âᵢ × n̂ with Âᵢ = vᵢ₊₁ − vᵢ.
//!
//! - signed plane distance `d_f = n̂·p − n̂·p₀` (eq. 29–30), projection
//!   `Q = p − d_f·n̂` (eq. 31);
//! - inside test (eq. 32, n̂·(Âᵢ × B⃗ᵢ) > 0 with B⃗ᵢ = Q − vᵢ), written as
//!   `m̂ᵢ·(Q − vᵢ) ≤ 0` for every edge;
//! - **exact** segment–polygon distance ([`segment_polygon`]): zero if the
//!   segment pierces the face; otherwise the least of (each end point whose
//!   projection falls inside: |d_f|) and (the segment against each edge).
//!   Both sets are convex, so the nearest pair has an end point of the
//!   segment against the face, or the segment against the boundary. When
//!   both end points project inside (and the segment does not pierce), the
//!   nearer end point is the answer and the edges are skipped;
//! - **the paper's variant** ([`paper_endpoint_projection`]): only the
//!   link's distal end point is projected, and the face is ignored when the
//!   projection falls outside it.

use super::segment::segment_segment;
use super::{Closest, LineSegment};
use crate::Vec3;

/// Why a list of vertices is not a valid face.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonError {
    /// Fewer than three vertices (how many there were).
    #[error("a face needs at least 3 vertices, found {0}")]
    TooFew(usize),
    /// A vertex (its index) with a NaN or infinite coordinate.
    #[error("vertex {0} is not finite")]
    NotFinite(usize),
    /// Two consecutive vertices (their indices) at the same place.
    #[error("edge {0}–{1} has zero length (repeated vertex)")]
    DegenerateEdge(usize, usize),
    /// All vertices on one line.
    #[error("the vertices are collinear: no plane")]
    Collinear,
    /// A vertex off the plane of the others.
    #[error("not planar: vertex {vertex} lies {distance:.3e} m off the face's plane")]
    NonPlanar {
        /// The vertex off the plane.
        vertex: usize,
        /// How far off it lies (m).
        distance: f64,
    },
    /// A vertex (its index) where the boundary turns the wrong way.
    #[error("not convex (or not in order): the turn at vertex {0} goes the other way")]
    NonConvex(usize),
}

/// Tolerance (m) for planarity, relative to 1 m of face size.
const PLANAR_TOL: f64 = 1e-6;

/// A convex planar face with its precomputed plane and edge data.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPolygon {
    vertices: Vec<Vec3>,
    edge_normals: Vec<Vec3>,
    normal: Vec3,
    offset: f64,
    centroid: Vec3,
    radius: f64,
}

impl ConvexPolygon {
    /// Validate and precompute. Vertices counter-clockwise about the
    /// outward normal (the normal is derived from this order).
    pub fn new(vertices: Vec<Vec3>) -> Result<Self, PolygonError> {
        let n = vertices.len();
        if n < 3 {
            return Err(PolygonError::TooFew(n));
        }
        if let Some(i) = vertices.iter().position(|v| !v.iter().all(|x| x.is_finite())) {
            return Err(PolygonError::NotFinite(i));
        }
        let scale = vertices.iter().map(|v| (v - vertices[0]).norm()).fold(0.0, f64::max).max(1e-300);
        for i in 0..n {
            let j = (i + 1) % n;
            if (vertices[j] - vertices[i]).norm() <= 1e-9 * scale.max(1.0) {
                return Err(PolygonError::DegenerateEdge(i, j));
            }
        }
        // Average of the vertex normals Âᵢ × Âᵢ₊₁.
        let mut sum = Vec3::zeros();
        for i in 0..n {
            let a = vertices[(i + 1) % n] - vertices[i];
            let b = vertices[(i + 2) % n] - vertices[(i + 1) % n];
            sum += a.cross(&b);
        }
        let len = sum.norm();
        if len <= 1e-12 * scale * scale {
            return Err(PolygonError::Collinear);
        }
        let normal = sum / len;
        let centroid = vertices.iter().sum::<Vec3>() / n as f64;
        for (i, v) in vertices.iter().enumerate() {
            let d = normal.dot(&(v - centroid));
            if d.abs() > PLANAR_TOL * scale.max(1.0) {
                return Err(PolygonError::NonPlanar { vertex: i, distance: d.abs() });
            }
        }
        for i in 0..n {
            let a = vertices[(i + 1) % n] - vertices[i];
            let b = vertices[(i + 2) % n] - vertices[(i + 1) % n];
            if normal.dot(&a.cross(&b)) < -1e-12 * scale * scale {
                return Err(PolygonError::NonConvex((i + 1) % n));
            }
        }
        let edge_normals =
            (0..n).map(|i| (vertices[(i + 1) % n] - vertices[i]).cross(&normal).normalize()).collect();
        let offset = normal.dot(&centroid);
        let radius = vertices.iter().map(|v| (v - centroid).norm()).fold(0.0, f64::max);
        Ok(ConvexPolygon { vertices, edge_normals, normal, offset, centroid, radius })
    }

    /// The vertices, counter-clockwise about the normal.
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }

    /// The outward unit normal n̂.
    pub fn normal(&self) -> Vec3 {
        self.normal
    }

    /// The mean of the vertices (a point inside the face).
    pub fn centroid(&self) -> Vec3 {
        self.centroid
    }

    /// Radius of the sphere about the centroid that holds the face.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Each edge's outward unit normal in the face's plane (edge i runs
    /// from vertex i to vertex i + 1).
    pub fn edge_normals(&self) -> &[Vec3] {
        &self.edge_normals
    }

    /// The plane's offset: n̂·x = offset on the face's plane.
    pub fn offset(&self) -> f64 {
        self.offset
    }

    /// Signed distance of `p` from the face's plane (eq. 29–30), + outside.
    #[inline]
    pub fn plane_distance(&self, p: &Vec3) -> f64 {
        self.normal.dot(p) - self.offset
    }

    /// Whether `q` (on the plane) lies inside the face (eq. 32).
    #[inline]
    pub fn contains_projection(&self, q: &Vec3) -> bool {
        self.vertices.iter().zip(&self.edge_normals).all(|(v, m)| m.dot(&(q - v)) <= 0.0)
    }

    /// The polygon's edges as segments.
    pub fn edges(&self) -> impl Iterator<Item = LineSegment> + '_ {
        let n = self.vertices.len();
        (0..n).map(move |i| LineSegment::new(self.vertices[i], self.vertices[(i + 1) % n]))
    }
}

/// Exact nearest pair between segment `seg` and the face `poly`.
pub fn segment_polygon(seg: &LineSegment, poly: &ConvexPolygon) -> Closest {
    let da = poly.plane_distance(&seg.a);
    let db = poly.plane_distance(&seg.b);
    // Piercing: the segment crosses the plane at a point inside the face.
    if (da <= 0.0 && db >= 0.0) || (da >= 0.0 && db <= 0.0) {
        let den = da - db;
        let s = if den == 0.0 { 0.0 } else { da / den };
        let x = seg.at(s);
        let xq = x - poly.normal * poly.plane_distance(&x);
        if poly.contains_projection(&xq) {
            return Closest { distance: 0.0, s, on_segment: x, on_obstacle: xq };
        }
    }
    let mut best = Closest::far();
    let mut inside = 0;
    for (s, p, d) in [(0.0, seg.a, da), (1.0, seg.b, db)] {
        let q = p - poly.normal * d;
        if poly.contains_projection(&q) {
            best = best.min(Closest { distance: d.abs(), s, on_segment: p, on_obstacle: q });
            inside += 1;
        }
    }
    // Both ends over the face (so the whole segment is, the face being
    // convex) and on one side: the plane distance is affine along the
    // segment, so its least |d_f| is at an end point. No edge can be nearer.
    if inside == 2 {
        return best;
    }
    for edge in poly.edges() {
        best = best.min(segment_segment(seg, &edge));
    }
    best
}

/// The paper's link–face test: project only the distal end point `seg.b`
/// on the face's plane; `None` when the projection falls outside the face.
/// A distal point behind the face (d_f < 0) is reported at distance 0.
pub fn paper_endpoint_projection(seg: &LineSegment, poly: &ConvexPolygon) -> Option<Closest> {
    let d = poly.plane_distance(&seg.b);
    let q = seg.b - poly.normal * d;
    poly.contains_projection(&q).then_some(Closest {
        distance: d.max(0.0),
        s: 1.0,
        on_segment: seg.b,
        on_obstacle: q,
    })
}
