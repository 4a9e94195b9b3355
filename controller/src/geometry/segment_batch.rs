//! Segment–segment distances in bulk: one arm segment against many
//! obstacle segments held as structure-of-arrays (x, y, z of each start
//! point and each direction in their own arrays), so that the inner loop
//! is straight-line arithmetic the compiler turns into SIMD.
//!
//! The same minimisation as [`super::segment`] (Ericson's clamped
//! solution, eq. 22–28 of the paper in that module's notation), written
//! with selects instead of branches. The pairs that module treats apart,
//! a point-like obstacle segment (e ≈ 0) or a nearly parallel pair
//! (sin² < 1e-6), are marked in the fast pass and answered by the scalar
//! routine after it, so every distance equals [`super::segment::segment_segment`]'s.

use super::LineSegment;
use super::segment::segment_segment;

/// sin² below which a pair is left to the scalar routine (as there).
const ILL_CONDITIONED: f64 = 1e-6;
/// Squared length below which a segment is a point.
const POINT: f64 = 1e-300;

/// Obstacle segments as structure-of-arrays: start points a and
/// directions d = b − a.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Segments {
    ax: Vec<f64>,
    ay: Vec<f64>,
    az: Vec<f64>,
    dx: Vec<f64>,
    dy: Vec<f64>,
    dz: Vec<f64>,
    /// The segments as given, for the pairs the scalar routine answers.
    segs: Vec<LineSegment>,
}

impl Segments {
    /// The segments, laid out for [`distances`] (the one allocation).
    pub fn new(segs: &[LineSegment]) -> Self {
        let col = |f: fn(&LineSegment) -> f64| segs.iter().map(f).collect();
        Segments {
            ax: col(|s| s.a.x),
            ay: col(|s| s.a.y),
            az: col(|s| s.a.z),
            dx: col(|s| s.b.x - s.a.x),
            dy: col(|s| s.b.y - s.a.y),
            dz: col(|s| s.b.z - s.a.z),
            segs: segs.to_vec(),
        }
    }

    /// How many segments.
    pub fn len(&self) -> usize {
        self.segs.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.segs.is_empty()
    }
}

/// The distance from `p` to each of `qs`, into `out[..qs.len()]` (no
/// allocation). `out` shorter than `qs` gets the first `out.len()`.
///
/// On x86-64 CPUs with AVX2 (detected at run time, once) the fast pass is
/// compiled for four f64 lanes instead of the baseline's two; the
/// arithmetic is the same.
pub fn distances(p: &LineSegment, qs: &Segments, out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        unsafe { distances_avx2(p, qs, out) };
        return;
    }
    distances_in(p, qs, out);
}

/// [`distances_in`] compiled with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn distances_avx2(p: &LineSegment, qs: &Segments, out: &mut [f64]) {
    distances_in(p, qs, out);
}

/// The fast pass, then the scalar routine for the pairs it leaves.
#[inline(always)]
fn distances_in(p: &LineSegment, qs: &Segments, out: &mut [f64]) {
    let n = qs.len().min(out.len());
    let d1 = p.b - p.a;
    let a = d1.dot(&d1);
    if a <= POINT {
        for (o, q) in out[..n].iter_mut().zip(&qs.segs) {
            *o = segment_segment(p, q).distance;
        }
        return;
    }
    let (ax, ay, az) = (&qs.ax[..n], &qs.ay[..n], &qs.az[..n]);
    let (dx, dy, dz) = (&qs.dx[..n], &qs.dy[..n], &qs.dz[..n]);
    let out = &mut out[..n];
    let inv_a = 1.0 / a;
    for j in 0..n {
        let (rx, ry, rz) = (p.a.x - ax[j], p.a.y - ay[j], p.a.z - az[j]);
        let e = dx[j] * dx[j] + dy[j] * dy[j] + dz[j] * dz[j];
        let f = dx[j] * rx + dy[j] * ry + dz[j] * rz;
        let c = d1.x * rx + d1.y * ry + d1.z * rz;
        let b = d1.x * dx[j] + d1.y * dy[j] + d1.z * dz[j];
        let denom = a * e - b * b;
        let s0 = ((b * f - c * e) / denom).clamp(0.0, 1.0);
        let tn = b * s0 + f;
        let low = tn < 0.0;
        let high = tn > e;
        let s_low = (-c * inv_a).clamp(0.0, 1.0);
        let s_high = ((b - c) * inv_a).clamp(0.0, 1.0);
        let s = if low {
            s_low
        } else if high {
            s_high
        } else {
            s0
        };
        let t = if low {
            0.0
        } else if high {
            1.0
        } else {
            tn / e
        };
        let (x, y, z) = (rx + d1.x * s - dx[j] * t, ry + d1.y * s - dy[j] * t, rz + d1.z * s - dz[j] * t);
        let d = (x * x + y * y + z * z).sqrt();
        let ok = e > POINT && denom >= ILL_CONDITIONED * a * e;
        out[j] = if ok { d } else { -1.0 };
    }
    // The pairs the fast pass left: point-like or nearly parallel.
    for (o, q) in out.iter_mut().zip(&qs.segs) {
        if *o < 0.0 {
            *o = segment_segment(p, q).distance;
        }
    }
}

/// The least of [`distances`] from `p` to `qs` and the index it is at
/// (`None` for no segments).
pub fn nearest(p: &LineSegment, qs: &Segments, scratch: &mut [f64]) -> Option<(usize, f64)> {
    let n = qs.len().min(scratch.len());
    distances(p, qs, scratch);
    scratch[..n].iter().copied().enumerate().min_by(|x, y| x.1.total_cmp(&y.1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec3;
    use rand::{Rng, SeedableRng};

    #[test]
    fn every_distance_equals_the_scalar_routines_including_parallel_and_point_pairs() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let p3 = |r: &mut rand_chacha::ChaCha8Rng| {
            Vec3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0))
        };
        let (mut worst, mut pairs) = (0.0f64, 0);
        for round in 0..2_000 {
            let p = LineSegment::new(p3(&mut rng), p3(&mut rng));
            let qs: Vec<LineSegment> = (0..37)
                .map(|k| match k % 6 {
                    // Parallel to p, offset; a point; a tiny segment; generic.
                    0 => {
                        let o = p3(&mut rng) * 0.3;
                        LineSegment::new(p.a + o, p.b + o + (p.b - p.a) * 0.5)
                    }
                    1 => {
                        let x = p3(&mut rng);
                        LineSegment::new(x, x)
                    }
                    2 => {
                        let x = p3(&mut rng);
                        LineSegment::new(x, x + Vec3::repeat(1e-9))
                    }
                    _ => LineSegment::new(p3(&mut rng), p3(&mut rng)),
                })
                .collect();
            let soa = Segments::new(&qs);
            let mut out = [0.0; 37];
            distances(&p, &soa, &mut out);
            // The baseline build of the fast pass gives the same bits as
            // the one `distances` chose for this CPU (AVX2 where it has it).
            let mut portable = [0.0; 37];
            distances_in(&p, &soa, &mut portable);
            assert_eq!(out.map(f64::to_bits), portable.map(f64::to_bits), "round {round}");
            for (q, d) in qs.iter().zip(&out) {
                let want = segment_segment(&p, q).distance;
                worst = worst.max((d - want).abs());
                pairs += 1;
                assert!((d - want).abs() <= 1e-12, "round {round}: {d} vs {want}");
            }
            if round == 0 {
                // A point-like arm segment goes the scalar way whole.
                let x = p3(&mut rng);
                distances(&LineSegment::new(x, x), &soa, &mut out);
                for (q, d) in qs.iter().zip(&out) {
                    assert_eq!(*d, segment_segment(&LineSegment::new(x, x), q).distance);
                }
            }
        }
        assert_eq!(pairs, 74_000);
        assert!(worst <= 1e-12, "{worst}");
    }

    #[test]
    fn nearest_finds_the_least_and_an_empty_set_has_none() {
        let qs = [
            LineSegment::new(Vec3::new(0.0, 2.0, 0.0), Vec3::new(1.0, 2.0, 0.0)),
            LineSegment::new(Vec3::new(0.0, 0.5, 0.0), Vec3::new(1.0, 0.5, 1.0)),
        ];
        let p = LineSegment::new(Vec3::zeros(), Vec3::x());
        let mut scratch = [0.0; 2];
        let (i, d) = nearest(&p, &Segments::new(&qs), &mut scratch).unwrap_or((9, 0.0));
        assert_eq!(i, 1);
        assert!((d - 0.5).abs() < 1e-15);
        assert_eq!(nearest(&p, &Segments::new(&[]), &mut scratch), None);
    }
}
