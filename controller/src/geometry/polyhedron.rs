//! Segment – convex polyhedron distance. The solid is the intersection of
//! its faces' half-spaces (n̂·p ≤ n̂·p₀). A segment that enters it (clipped
//! against every plane, Cyrus–Beck) is at distance 0; otherwise the nearest
//! pair lies on the boundary: the least segment–face distance.
//!
//! Two prunings keep this cheap, both exact: a face with both segment end
//! points behind its plane cannot hold the nearest point (the nearest
//! segment point x lies in front of the nearest face, and x is a convex
//! combination of the end points); and a face whose bounding sphere is
//! farther than the best found so far (or the caller's cut-off) is skipped.
//!
//! A polyhedron of [`GJK_MIN_FACES`] faces or more (a triangulated hull) is
//! first asked of GJK ([`super::gjk`]), which answers only what it can
//! certify within 1e-13 m; the face/edge method takes the rest.

use super::polygon::{ConvexPolygon, PolygonError};
use super::segment::{PreparedSegment, point_segment, prepared_segment_segment};
use super::{Closest, LineSegment};
use crate::Vec3;

/// Why faces do not make a convex polyhedron.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolyhedronError {
    /// A face is not a valid face.
    #[error("face {face}: {source}")]
    Face {
        /// The face (0-based).
        face: usize,
        /// Why it is not.
        #[source]
        source: PolygonError,
    },
    /// A face names a vertex that does not exist.
    #[error("face {face}: vertex index {index} is out of range (there are {count} vertices)")]
    UnknownVertex {
        /// The face (0-based).
        face: usize,
        /// The index it gave.
        index: usize,
        /// How many vertices there are.
        count: usize,
    },
    /// A face (its index) whose normal points inward.
    #[error("face {0} is wound clockwise seen from outside (its normal points inward)")]
    Clockwise(usize),
    /// A vertex outside a face's plane: the solid is not convex.
    #[error("not convex: vertex {vertex} lies {distance:.3e} m outside face {face}'s plane")]
    NonConvex {
        /// The face whose plane is crossed.
        face: usize,
        /// The vertex beyond it.
        vertex: usize,
        /// How far beyond (m).
        distance: f64,
    },
    /// Fewer than four faces (how many there were).
    #[error("a polyhedron needs at least 4 faces, found {0}")]
    TooFewFaces(usize),
}

/// A closed convex polyhedron.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPolyhedron {
    faces: Vec<ConvexPolygon>,
    /// The vertices the faces use, each once (GJK's support points).
    vertices: Vec<Vec3>,
    /// Their mean: a point inside (GJK's first aim).
    center: Vec3,
    /// Each edge once, prepared for segment–segment queries, with the two
    /// faces it borders.
    edges: Vec<(PreparedSegment, [usize; 2])>,
}

impl ConvexPolyhedron {
    /// From shared vertices and faces given as vertex indices
    /// (counter-clockwise seen from outside).
    pub fn new(vertices: &[Vec3], faces: &[Vec<usize>]) -> Result<Self, PolyhedronError> {
        if faces.len() < 4 {
            return Err(PolyhedronError::TooFewFaces(faces.len()));
        }
        let mut out = Vec::with_capacity(faces.len());
        for (f, idx) in faces.iter().enumerate() {
            let mut vs = Vec::with_capacity(idx.len());
            for &i in idx {
                let v = vertices.get(i).ok_or(PolyhedronError::UnknownVertex {
                    face: f,
                    index: i,
                    count: vertices.len(),
                })?;
                vs.push(*v);
            }
            out.push(ConvexPolygon::new(vs).map_err(|source| PolyhedronError::Face { face: f, source })?);
        }
        let used: Vec<Vec3> = faces.iter().flatten().filter_map(|&i| vertices.get(i).copied()).collect();
        let centroid = used.iter().sum::<Vec3>() / used.len().max(1) as f64;
        let scale = used.iter().map(|v| (v - centroid).norm()).fold(0.0, f64::max).max(1.0);
        for (f, face) in out.iter().enumerate() {
            if face.plane_distance(&centroid) >= 0.0 {
                return Err(PolyhedronError::Clockwise(f));
            }
            for &vi in faces.iter().flatten() {
                let d = face.plane_distance(&vertices[vi]);
                if d > 1e-6 * scale {
                    return Err(PolyhedronError::NonConvex { face: f, vertex: vi, distance: d });
                }
            }
        }
        // Unique edges: a closed surface has each (i, j) once in each winding.
        let mut edges: Vec<((usize, usize), LineSegment, [usize; 2])> = Vec::new();
        for (f, idx) in faces.iter().enumerate() {
            for k in 0..idx.len() {
                let (i, j) = (idx[k], idx[(k + 1) % idx.len()]);
                let key = (i.min(j), i.max(j));
                match edges.iter_mut().find(|(e, _, _)| *e == key) {
                    Some((_, _, adj)) => adj[1] = f,
                    None => edges.push((key, LineSegment::new(vertices[i], vertices[j]), [f, f])),
                }
            }
        }
        let edges = edges.into_iter().map(|(_, s, adj)| (PreparedSegment::new(&s), adj)).collect();
        let mut idx: Vec<usize> = faces.iter().flatten().copied().collect();
        idx.sort_unstable();
        idx.dedup();
        let vertices: Vec<Vec3> = idx.into_iter().map(|i| vertices[i]).collect();
        let center = vertices.iter().sum::<Vec3>() / vertices.len().max(1) as f64;
        Ok(ConvexPolyhedron { faces: out, vertices, center, edges })
    }

    /// The vertices the faces use, each once.
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }

    /// The mean of the vertices (inside the solid).
    pub fn center(&self) -> Vec3 {
        self.center
    }

    /// The faces, each wound counter-clockwise seen from outside.
    pub fn faces(&self) -> &[ConvexPolygon] {
        &self.faces
    }

    /// Entry parameter of `seg` into the solid, if it enters.
    fn clip(&self, seg: &LineSegment) -> Option<f64> {
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for f in &self.faces {
            let da = f.plane_distance(&seg.a);
            let db = f.plane_distance(&seg.b);
            if da > 0.0 && db > 0.0 {
                return None;
            }
            if da > 0.0 {
                t0 = t0.max(da / (da - db));
            } else if db > 0.0 {
                t1 = t1.min(da / (da - db));
            }
            if t0 > t1 {
                return None;
            }
        }
        Some(t0)
    }
}

/// Polyhedra with at least this many faces are queried by GJK first
/// (a triangulated hull of 12 points has about 20).
pub const GJK_MIN_FACES: usize = 16;

/// Exact nearest pair between `seg` and the solid `poly`.
pub fn segment_polyhedron(seg: &LineSegment, poly: &ConvexPolyhedron) -> Closest {
    segment_polyhedron_within(seg, poly, f64::INFINITY)
}

/// The same, considering only answers nearer than `cutoff` (distance ∞ when none).
///
/// Outside the solid, the nearest obstacle point lies on a face that an end
/// point of the segment is in front of (a *front* face): candidates are the
/// end points over front faces and the segment against each edge that
/// borders a front face — each shared edge once.
pub fn segment_polyhedron_within(seg: &LineSegment, poly: &ConvexPolyhedron, cutoff: f64) -> Closest {
    // Inside (distance 0): the clip says so at once, and GJK could not.
    if let Some(t) = poly.clip(seg) {
        let x = seg.at(t);
        return Closest { distance: 0.0, s: t, on_segment: x, on_obstacle: x };
    }
    // Apart, many faces: GJK, when it can certify its answer (super::gjk).
    // Few faces: the face/edge method is cheaper, and with a cut-off it
    // stops sooner (Ranger's 10-face prism: 3.2 µs for the busiest
    // detection with it, 5.1 µs with GJK).
    if poly.faces.len() >= GJK_MIN_FACES
        && let Some(c) = super::gjk::segment_hull(seg, &poly.vertices, &poly.center, cutoff)
    {
        return if c.distance >= cutoff { Closest::far() } else { c };
    }
    exact_within(seg, poly, cutoff)
}

/// The face/edge method (the module's doc), exact in every case: what GJK
/// falls back to, and its oracle in the tests.
pub fn exact_within(seg: &LineSegment, poly: &ConvexPolyhedron, cutoff: f64) -> Closest {
    if let Some(t) = poly.clip(seg) {
        let x = seg.at(t);
        return Closest { distance: 0.0, s: t, on_segment: x, on_obstacle: x };
    }
    const MAX_FACES: usize = 64;
    let mut front = [false; MAX_FACES];
    let many = poly.faces.len() > MAX_FACES;
    let mut best = Closest::far();
    let mut bound = cutoff;
    let mut all_inside_some_face = false;
    for (i, f) in poly.faces.iter().enumerate() {
        let (da, db) = (f.plane_distance(&seg.a), f.plane_distance(&seg.b));
        if da <= 0.0 && db <= 0.0 {
            continue;
        }
        if i < MAX_FACES {
            front[i] = true;
        }
        if point_segment(seg, &f.centroid()).distance - f.radius() >= bound {
            continue;
        }
        let mut inside = 0;
        for (s, p, d) in [(0.0, seg.a, da), (1.0, seg.b, db)] {
            let q = p - f.normal() * d;
            if d > 0.0 && f.contains_projection(&q) {
                inside += 1;
                if d < best.distance {
                    best = Closest { distance: d, s, on_segment: p, on_obstacle: q };
                    bound = bound.min(d);
                }
            }
        }
        all_inside_some_face |= inside == 2;
    }
    // Both end points over one front face: the nearer end point is exact.
    if all_inside_some_face {
        return best;
    }
    let prepared = PreparedSegment::new(seg);
    for (e, adj) in &poly.edges {
        if !(many || front[adj[0]] || front[adj[1]]) {
            continue;
        }
        let c = prepared_segment_segment(&prepared, e);
        if c.distance < best.distance {
            best = c;
        }
    }
    if best.distance >= cutoff { Closest::far() } else { best }
}
