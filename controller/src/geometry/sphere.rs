//! Segment – sphere distance: the point–segment distance to the centre,
//! less the sphere's radius (0 when the segment passes through it).

use super::segment::point_segment;
use super::{Closest, LineSegment};
use crate::Vec3;

/// A solid sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// The centre (world, m).
    pub center: Vec3,
    /// The radius (m, ≥ 0).
    pub radius: f64,
}

/// Nearest pair between `seg` and the surface of `sphere`.
#[inline]
pub fn segment_sphere(seg: &LineSegment, sphere: &Sphere) -> Closest {
    let c = point_segment(seg, &sphere.center);
    let away = c.on_segment - sphere.center;
    let n = away.norm();
    if n <= sphere.radius {
        return Closest { distance: 0.0, s: c.s, on_segment: c.on_segment, on_obstacle: c.on_segment };
    }
    Closest {
        distance: n - sphere.radius,
        s: c.s,
        on_segment: c.on_segment,
        on_obstacle: sphere.center + away * (sphere.radius / n),
    }
}
