//! Point–segment and segment–segment distance (docs/method.md §8, eq. 22–28).
//!
//! Segment–segment minimises the convex quadratic
//! `f(s, t) = |P(s) − Q(t)|²` over the unit square, with
//! `P(s) = p₀ + s·d₁`, `Q(t) = q₀ + t·d₂`, `r = p₀ − q₀`,
//! `a = d₁·d₁`, `e = d₂·d₂`, `b = d₁·d₂`, `c = d₁·r`, `f = d₂·r`:
//!
//! - lines' closest points (the paper's eq. 22–28 in this notation):
//!   `s = (b·f − c·e)/(a·e − b²)`, `t = (b·s + f)/e`;
//! - clamp s to [0, 1], then t = clamp((b·s + f)/e); if t was clamped,
//!   s = clamp((b·t − c)/a). Each step satisfies the box-constrained
//!   optimality (KKT) conditions of the step before, so the result is the
//!   exact minimum, not a heuristic;
//! - zero-length segments (a or e ≈ 0) are point–segment queries;
//! - nearly parallel segments (sin²∠ = (a·e − b²)/(a·e) < 1e-6) are where
//!   the division above loses digits and the minimum valley is flat: there
//!   the answer is the best of five candidates, each measured from real
//!   points — the (clamped) interior critical point and the minimum along
//!   each edge of the square, s = 0, s = 1, t = 0, t = 1. A convex
//!   quadratic's minimum over a square is interior or on an edge, so this
//!   is exact too, only slower.

use super::{Closest, LineSegment};
use crate::Vec3;

/// sin² of the angle below which the five-candidate branch is used.
const ILL_CONDITIONED: f64 = 1e-6;
/// Squared length below which a segment is a point.
const POINT: f64 = 1e-300;

/// Parameter in [0, 1] of the point of `seg` nearest to `p`.
#[inline]
pub fn project(seg: &LineSegment, p: &Vec3) -> f64 {
    let d = seg.b - seg.a;
    let dd = d.dot(&d);
    if dd <= POINT { 0.0 } else { ((p - seg.a).dot(&d) / dd).clamp(0.0, 1.0) }
}

/// The nearest point of `seg` to the point `p` (`on_obstacle` = `p`).
#[inline]
pub fn point_segment(seg: &LineSegment, p: &Vec3) -> Closest {
    let s = project(seg, p);
    let q = seg.at(s);
    Closest { distance: (q - p).norm(), s, on_segment: q, on_obstacle: *p }
}

/// Parameters (s, t) of the nearest points of two segments.
#[inline]
pub fn segment_segment_params(p: &LineSegment, q: &LineSegment) -> (f64, f64) {
    let d1 = p.b - p.a;
    let d2 = q.b - q.a;
    let r = p.a - q.a;
    let a = d1.dot(&d1);
    let e = d2.dot(&d2);
    let f = d2.dot(&r);
    if a <= POINT && e <= POINT {
        return (0.0, 0.0);
    }
    if a <= POINT {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= POINT {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    if denom < ILL_CONDITIONED * a * e {
        return nearly_parallel(p, q, a, b, c, e, f, denom);
    }
    let mut s = ((b * f - c * e) / denom).clamp(0.0, 1.0);
    let tn = b * s + f;
    let t;
    if tn < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if tn > e {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    } else {
        t = tn / e;
    }
    (s, t)
}

/// The five-candidate minimum for (nearly) parallel segments.
#[allow(clippy::too_many_arguments)]
#[cold]
fn nearly_parallel(
    p: &LineSegment,
    q: &LineSegment,
    a: f64,
    b: f64,
    c: f64,
    e: f64,
    f: f64,
    denom: f64,
) -> (f64, f64) {
    let tt = |s: f64| ((b * s + f) / e).clamp(0.0, 1.0);
    let ss = |t: f64| ((b * t - c) / a).clamp(0.0, 1.0);
    let mut cands = [(0.0, tt(0.0)), (1.0, tt(1.0)), (ss(0.0), 0.0), (ss(1.0), 1.0), (0.0, tt(0.0))];
    if denom > 0.0 {
        let s = ((b * f - c * e) / denom).clamp(0.0, 1.0);
        cands[4] = (s, tt(s));
    }
    let mut best = (0.0, 0.0);
    let mut best_d = f64::INFINITY;
    for (s, t) in cands {
        let d = (p.at(s) - q.at(t)).norm_squared();
        if d < best_d {
            best_d = d;
            best = (s, t);
        }
    }
    best
}

/// The nearest points of the arm segment `p` and the obstacle segment `q`.
#[inline]
pub fn segment_segment(p: &LineSegment, q: &LineSegment) -> Closest {
    let (s, t) = segment_segment_params(p, q);
    let x = p.at(s);
    let y = q.at(t);
    Closest { distance: (x - y).norm(), s, on_segment: x, on_obstacle: y }
}
