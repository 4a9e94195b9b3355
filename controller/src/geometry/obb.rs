//! Segment – solid box (oriented) distance.
//!
//! In the box frame the box is `[−h, h]`. If the segment enters the box
//! (slab clipping) the distance is 0. Otherwise the nearest pair is either
//! an end point against the box (clamp the point to `[−h, h]`) or the
//! segment against one of the 12 edges: a nearest point inside a face with
//! an interior segment point would need the segment parallel to that face,
//! and then an end point or an edge crossing does as well.

use super::segment::segment_segment;
use super::{Closest, LineSegment};
use crate::Vec3;
use nalgebra::Matrix3;

/// A solid oriented box: centre, rotation (columns are the box axes in the
/// world) and half extents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    pub center: Vec3,
    pub rotation: Matrix3<f64>,
    pub half: Vec3,
}

impl Obb {
    #[inline]
    fn local_of(&self, p: &Vec3) -> Vec3 {
        self.rotation.tr_mul(&(p - self.center))
    }

    #[inline]
    fn world_of(&self, p: &Vec3) -> Vec3 {
        self.center + self.rotation * p
    }

    /// The 8 corners, world frame.
    pub fn corners(&self) -> [Vec3; 8] {
        std::array::from_fn(|i| {
            let s = |bit: usize| if i & (1 << bit) != 0 { 1.0 } else { -1.0 };
            self.world_of(&Vec3::new(s(0) * self.half.x, s(1) * self.half.y, s(2) * self.half.z))
        })
    }
}

/// Entry parameter of `seg` (local frame) into `[−h, h]`, if it enters.
fn clip(a: &Vec3, b: &Vec3, h: &Vec3) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let d = b - a;
    for k in 0..3 {
        if d[k].abs() < 1e-300 {
            if a[k] < -h[k] || a[k] > h[k] {
                return None;
            }
        } else {
            let (mut u, mut v) = ((-h[k] - a[k]) / d[k], (h[k] - a[k]) / d[k]);
            if u > v {
                std::mem::swap(&mut u, &mut v);
            }
            t0 = t0.max(u);
            t1 = t1.min(v);
            if t0 > t1 {
                return None;
            }
        }
    }
    Some(t0)
}

/// Exact nearest pair between `seg` and the solid box `b`.
pub fn segment_box(seg: &LineSegment, b: &Obb) -> Closest {
    let la = b.local_of(&seg.a);
    let lb = b.local_of(&seg.b);
    let h = b.half;
    if let Some(t) = clip(&la, &lb, &h) {
        let x = seg.at(t);
        return Closest { distance: 0.0, s: t, on_segment: x, on_obstacle: x };
    }
    let local = LineSegment::new(la, lb);
    let mut best = Closest::far();
    for (s, p) in [(0.0, la), (1.0, lb)] {
        let q = Vec3::new(p.x.clamp(-h.x, h.x), p.y.clamp(-h.y, h.y), p.z.clamp(-h.z, h.z));
        best = best.min(Closest { distance: (p - q).norm(), s, on_segment: p, on_obstacle: q });
    }
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        for (su, sv) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
            let mut p = Vec3::zeros();
            p[u] = su * h[u];
            p[v] = sv * h[v];
            let mut q = p;
            p[axis] = -h[axis];
            q[axis] = h[axis];
            best = best.min(segment_segment(&local, &LineSegment::new(p, q)));
        }
    }
    Closest {
        distance: best.distance,
        s: best.s,
        on_segment: b.world_of(&best.on_segment),
        on_obstacle: b.world_of(&best.on_obstacle),
    }
}
