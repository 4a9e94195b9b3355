//! Segment – solid box (oriented) distance.
//!
//! In the box frame the box is `[−h, h]` and the segment is
//! `x(s) = a + s·d`, s ∈ [0, 1]. The squared distance from x(s) to the box,
//! `g(s) = Σₖ excessₖ(s)²` with `excessₖ = max(0, |xₖ(s)| − hₖ)` (signed
//! toward the violated face), is convex and piecewise quadratic: its pieces
//! change only where xₖ(s) = ±hₖ, at most six breakpoints. On each piece
//! every excess is affine, `αₖ + βₖ·s`, so the piece's minimum is at
//! `s* = −Σαβ / Σβ²` clamped to the piece. The least over the pieces is the
//! exact distance — zero when the segment enters the box.
use super::{Closest, LineSegment};
use crate::Vec3;
use nalgebra::Matrix3;

/// A solid oriented box: centre, rotation (columns are the box axes in the
/// world) and half extents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    /// The box's centre (world, m).
    pub center: Vec3,
    /// Its axes as the columns of a rotation (world).
    pub rotation: Matrix3<f64>,
    /// Half its extent along each axis (m, ≥ 0).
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

/// Exact nearest pair between `seg` and the solid box `b`.
pub fn segment_box(seg: &LineSegment, b: &Obb) -> Closest {
    let la = b.local_of(&seg.a);
    let lb = b.local_of(&seg.b);
    let h = b.half;
    let d = lb - la;
    // Breakpoints in (0, 1), sorted (insertion sort on a fixed array).
    let mut cuts = [0.0f64; 8];
    let mut n = 1;
    for k in 0..3 {
        if d[k] != 0.0 {
            for plane in [-h[k], h[k]] {
                let t = (plane - la[k]) / d[k];
                if t > 0.0 && t < 1.0 {
                    let mut i = n;
                    while i > 1 && cuts[i - 1] > t {
                        cuts[i] = cuts[i - 1];
                        i -= 1;
                    }
                    cuts[i] = t;
                    n += 1;
                }
            }
        }
    }
    cuts[n] = 1.0;
    let (mut best_s, mut best_g) = (0.0, f64::INFINITY);
    for i in 0..n {
        let (lo, hi) = (cuts[i], cuts[i + 1]);
        let mid = 0.5 * (lo + hi);
        // Affine excess on this piece: α + β·s per violated axis.
        let (mut sab, mut sbb) = (0.0, 0.0);
        let mut violated = false;
        for k in 0..3 {
            let xm = la[k] + d[k] * mid;
            let (alpha, beta) = if xm > h[k] {
                (la[k] - h[k], d[k])
            } else if xm < -h[k] {
                (la[k] + h[k], d[k])
            } else {
                continue;
            };
            sab += alpha * beta;
            sbb += beta * beta;
            violated = true;
        }
        if !violated {
            // This piece runs inside the box: the segment enters it.
            let x = seg.at(mid);
            return Closest { distance: 0.0, s: mid, on_segment: x, on_obstacle: x };
        }
        let s = if sbb > 0.0 { (-sab / sbb).clamp(lo, hi) } else { lo };
        let x = la + d * s;
        let excess = Vec3::new(excess(x.x, h.x), excess(x.y, h.y), excess(x.z, h.z));
        let g = excess.norm_squared();
        if g < best_g {
            best_g = g;
            best_s = s;
        }
    }
    let x = la + d * best_s;
    let q = Vec3::new(x.x.clamp(-h.x, h.x), x.y.clamp(-h.y, h.y), x.z.clamp(-h.z, h.z));
    Closest { distance: best_g.sqrt(), s: best_s, on_segment: seg.at(best_s), on_obstacle: b.world_of(&q) }
}

#[inline]
fn excess(x: f64, h: f64) -> f64 {
    if x > h {
        x - h
    } else if x < -h {
        x + h
    } else {
        0.0
    }
}
