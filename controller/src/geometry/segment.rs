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
//!   the answer is the best of five candidates, each measured as
//!   |r + s·d₁ − t·d₂| — the (clamped) interior critical point and the minimum along
//!   each edge of the square, s = 0, s = 1, t = 0, t = 1. A convex
//!   quadratic's minimum over a square is interior or on an edge, so this
//!   is exact too, only slower.
//!
//! [`PreparedSegment`] holds d, |d|² and 1/|d|² of a segment that meets
//! many others (an arm piece in one detection, a polyhedron's edges for
//! good): [`prepared_segment_segment`] is the same minimum with a
//! multiplication where [`segment_segment`] divides by a or e.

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

/// A segment with what every segment–segment query against it needs
/// computed once: its direction `d = b − a`, `|d|²` and `1/|d|²`.
///
/// The detector queries each piece of the arm against every feature in
/// its obstacle lists, and a polyhedron's edges never move in its frame,
/// so the detector prepares each arm piece once per detection and each
/// polyhedron edge once at load; an edge feature or another arm's link is
/// prepared in its query (one division). A query between two prepared
/// segments has one division left, `1/(a·e − b²)`, where the query from
/// two bare segments has up to three (docs/performance.md gives the cost
/// of each). Faces keep the bare routine: the mesh's triangle test must
/// give the polygon routine's answer bit for bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreparedSegment {
    /// The end at s = 0.
    a: Vec3,
    /// b − a.
    d: Vec3,
    /// |d|² (m²).
    len2: f64,
    /// 1/|d|², or 0 for a point (|d|² ≤ 1e-300; never divided by).
    inv_len2: f64,
}

impl PreparedSegment {
    /// Prepare `seg`.
    #[inline(always)]
    pub fn new(seg: &LineSegment) -> Self {
        let d = seg.b - seg.a;
        let len2 = d.dot(&d);
        PreparedSegment { a: seg.a, d, len2, inv_len2: if len2 > POINT { 1.0 / len2 } else { 0.0 } }
    }

    /// The point at parameter `s`: `a + s·d`, bit for bit [`LineSegment::at`].
    #[inline]
    pub fn at(&self, s: f64) -> Vec3 {
        self.a + self.d * s
    }
}

/// Parameters (s, t) of the nearest points of two segments.
#[inline]
pub fn segment_segment_params(p: &LineSegment, q: &LineSegment) -> (f64, f64) {
    let d1 = p.b - p.a;
    let d2 = q.b - q.a;
    let r = p.a - q.a;
    let (a, e) = (d1.dot(&d1), d2.dot(&d2));
    let k = Terms::new(&r, &d1, &d2, a, e);
    if k.special(a, e) {
        return special(&r, &d1, &d2);
    }
    k.clamped(e, |x| x / a, |x| x / e)
}

/// Parameters (s, t) of the nearest points of two prepared segments.
#[inline]
pub fn prepared_segment_segment_params(p: &PreparedSegment, q: &PreparedSegment) -> (f64, f64) {
    let r = p.a - q.a;
    let k = Terms::new(&r, &p.d, &q.d, p.len2, q.len2);
    if k.special(p.len2, q.len2) {
        return special(&r, &p.d, &q.d);
    }
    k.clamped(q.len2, |x| x * p.inv_len2, |x| x * q.inv_len2)
}

/// The quadratic's cross terms b = d₁·d₂, c = d₁·r, f = d₂·r, and
/// a·e − b².
struct Terms {
    b: f64,
    c: f64,
    f: f64,
    denom: f64,
}

impl Terms {
    #[inline(always)]
    fn new(r: &Vec3, d1: &Vec3, d2: &Vec3, a: f64, e: f64) -> Self {
        let (f, c, b) = (dot(d2, r), dot(d1, r), dot(d1, d2));
        Terms { b, c, f, denom: a * e - b * b }
    }

    /// A point or nearly parallel segments: one rarely taken branch for
    /// all of them, answered by [`special`] out of line. NaN fails every
    /// test and runs through the main path, so the answer is NaN.
    #[inline(always)]
    fn special(&self, a: f64, e: f64) -> bool {
        a <= POINT || e <= POINT || self.denom < ILL_CONDITIONED * a * e
    }

    /// The clamped minimum (the module's doc); `over_a(x)` is x/a and
    /// `over_e(x)` is x/e, by division or by a prepared reciprocal.
    #[inline(always)]
    fn clamped(&self, e: f64, over_a: impl Fn(f64) -> f64, over_e: impl Fn(f64) -> f64) -> (f64, f64) {
        let Terms { b, c, f, denom } = *self;
        let mut s = ((b * f - c * e) / denom).clamp(0.0, 1.0);
        let tn = b * s + f;
        let t;
        if tn < 0.0 {
            t = 0.0;
            s = over_a(-c).clamp(0.0, 1.0);
        } else if tn > e {
            t = 1.0;
            s = over_a(b - c).clamp(0.0, 1.0);
        } else {
            t = over_e(tn);
        }
        (s, t)
    }
}

/// (s, t) for a point (a or e ≤ 1e-300) or nearly parallel segments, from
/// r, d₁ and d₂ alone, by division: prepared or not, the same bits.
#[cold]
#[inline(never)]
fn special(r: &Vec3, d1: &Vec3, d2: &Vec3) -> (f64, f64) {
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    if a <= POINT && e <= POINT {
        return (0.0, 0.0);
    }
    if a <= POINT {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(r);
    if e <= POINT {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(d2);
    nearly_parallel(r, d1, d2, a, b, c, e, f, a * e - b * b)
}

/// The answer from the bare ends of both segments, for the special cases:
/// [`segment_segment`]'s, bit for bit.
#[cold]
#[inline(never)]
fn special_closest(pa: &Vec3, d1: &Vec3, qa: &Vec3, d2: &Vec3) -> Closest {
    let (s, t) = special(&(pa - qa), d1, d2);
    let (x, y) = (pa + d1 * s, qa + d2 * t);
    Closest { distance: (x - y).norm(), s, on_segment: x, on_obstacle: y }
}

/// The five-candidate minimum for (nearly) parallel segments, each
/// candidate measured as |r + s·d₁ − t·d₂|.
#[allow(clippy::too_many_arguments)]
fn nearly_parallel(
    r: &Vec3,
    d1: &Vec3,
    d2: &Vec3,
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
        let d = (r + d1 * s - d2 * t).norm_squared();
        if d < best_d {
            best_d = d;
            best = (s, t);
        }
    }
    best
}

/// The nearest points of the arm segment `p` and the obstacle segment `q`.
///
/// Written as [`segment_segment_params`] and then the two points, the
/// shape in which a face routine's edge queries inline into it: written
/// like [`prepared_segment_segment`], the triangle test measured 3× slower
/// (docs/performance.md).
#[inline]
pub fn segment_segment(p: &LineSegment, q: &LineSegment) -> Closest {
    let (s, t) = segment_segment_params(p, q);
    let (x, y) = (p.at(s), q.at(t));
    Closest { distance: (x - y).norm(), s, on_segment: x, on_obstacle: y }
}

/// [`segment_segment`] for prepared segments: the same answer (to
/// rounding: a prepared reciprocal multiplies where the other divides; the
/// special cases are bit for bit the same).
#[inline(always)]
pub fn prepared_segment_segment(p: &PreparedSegment, q: &PreparedSegment) -> Closest {
    let r = p.a - q.a;
    let k = Terms::new(&r, &p.d, &q.d, p.len2, q.len2);
    if k.special(p.len2, q.len2) {
        return special_closest(&p.a, &p.d, &q.a, &q.d);
    }
    let (s, t) = k.clamped(q.len2, |x| x * p.inv_len2, |x| x * q.inv_len2);
    closest(&r, &p.d, &q.d, s, t, p.at(s), q.at(t))
}

/// The answer at (s, t): the distance is |r + s·d₁ − t·d₂|, taken from
/// the query's own r rather than from the two points (three operations
/// fewer, and nothing else when a caller keeps only the distance).
#[inline(always)]
fn closest(r: &Vec3, d1: &Vec3, d2: &Vec3, s: f64, t: f64, on_segment: Vec3, on_obstacle: Vec3) -> Closest {
    let w = Vec3::new(s * d1.x + (r.x - t * d2.x), s * d1.y + (r.y - t * d2.y), s * d1.z + (r.z - t * d2.z));
    Closest { distance: dot(&w, &w).sqrt(), s, on_segment, on_obstacle }
}

/// u·v written out: nalgebra's generic dot product compiles to packed
/// multiplies and shuffles here, which measured slower (docs/performance.md).
#[inline(always)]
fn dot(u: &Vec3, v: &Vec3) -> f64 {
    u.x * v.x + (u.y * v.y + u.z * v.z)
}
