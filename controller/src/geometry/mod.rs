//! Exact distance queries between the arm's capsules and obstacle
//! primitives (docs/method.md §8), one query per module, all allocation-free.
//!
//! Every query returns a [`Closest`] pair: the point on the first argument
//! (an arm segment's centre line), the point on the obstacle, and the
//! distance between them. Radii are subtracted by the caller
//! ([`crate::detection`]), so a capsule's clearance is
//! `Closest::distance − radius`: negative when they overlap, down to
//! −radius (it is not a penetration depth).

pub mod bounding_box;
pub mod cloud;
pub mod gjk;
pub mod mesh;
pub mod obb;
pub mod polygon;
pub mod polyhedron;
pub mod segment;
pub mod segment_batch;
pub mod sphere;
pub mod triangle;

use crate::Vec3;

/// A line segment a–b (a = b is allowed: a point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSegment {
    /// One end.
    pub a: Vec3,
    /// The other end.
    pub b: Vec3,
}

impl LineSegment {
    /// The segment from `a` to `b`.
    pub fn new(a: Vec3, b: Vec3) -> Self {
        LineSegment { a, b }
    }

    /// The point at parameter s ∈ [0, 1].
    #[inline]
    pub fn at(&self, s: f64) -> Vec3 {
        self.a + (self.b - self.a) * s
    }

    /// Its length |b − a| (m).
    #[inline]
    pub fn length(&self) -> f64 {
        (self.b - self.a).norm()
    }
}

/// The nearest pair between an arm segment and an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// Distance between `on_segment` and `on_obstacle` (≥ 0; 0 when they touch or cross).
    pub distance: f64,
    /// Parameter along the arm segment, in [0, 1].
    pub s: f64,
    /// The nearest point on the arm segment's centre line.
    pub on_segment: Vec3,
    /// The nearest point on the obstacle.
    pub on_obstacle: Vec3,
}

impl Closest {
    /// Keep the nearer of two answers.
    #[inline]
    pub fn min(self, other: Closest) -> Closest {
        if other.distance < self.distance { other } else { self }
    }

    pub(crate) fn far() -> Closest {
        Closest { distance: f64::INFINITY, s: 0.0, on_segment: Vec3::zeros(), on_obstacle: Vec3::zeros() }
    }
}
