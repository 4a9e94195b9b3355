//! Segment – convex polyhedron distance. The solid is the intersection of
//! its faces' half-spaces (n̂·p ≤ n̂·p₀). A segment that enters it (clipped
//! against every plane, Cyrus–Beck) is at distance 0; otherwise the nearest
//! pair lies on the boundary: the least segment–face distance.

use super::polygon::{ConvexPolygon, PolygonError, segment_polygon};
use super::{Closest, LineSegment};
use crate::Vec3;

/// Why faces do not make a convex polyhedron.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolyhedronError {
    #[error("face {face}: {source}")]
    Face {
        face: usize,
        #[source]
        source: PolygonError,
    },
    #[error("face {face}: vertex index {index} is out of range (there are {count} vertices)")]
    UnknownVertex { face: usize, index: usize, count: usize },
    #[error("face {0} is wound clockwise seen from outside (its normal points inward)")]
    Clockwise(usize),
    #[error("not convex: vertex {vertex} lies {distance:.3e} m outside face {face}'s plane")]
    NonConvex { face: usize, vertex: usize, distance: f64 },
    #[error("a polyhedron needs at least 4 faces, found {0}")]
    TooFewFaces(usize),
}

/// A closed convex polyhedron.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPolyhedron {
    faces: Vec<ConvexPolygon>,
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
        Ok(ConvexPolyhedron { faces: out })
    }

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

/// Exact nearest pair between `seg` and the solid `poly`.
pub fn segment_polyhedron(seg: &LineSegment, poly: &ConvexPolyhedron) -> Closest {
    if let Some(t) = poly.clip(seg) {
        let x = seg.at(t);
        return Closest { distance: 0.0, s: t, on_segment: x, on_obstacle: x };
    }
    poly.faces.iter().fold(Closest::far(), |best, f| best.min(segment_polygon(seg, f)))
}
