//! A point cloud and its nearest point to a segment (docs/sensing.md §
//! Point clouds).
//!
//! **Structure.** A bounding-volume hierarchy over the points: a binary
//! tree of axis-aligned boxes, split at the median of the longest axis
//! until a leaf holds at most [`LEAF`] points, the points reordered so
//! that each node's are contiguous. Exact answers (no voxel resolution),
//! memory ∝ points (24 B a point and a 56 B node per 2 to 4 points, with
//! the vectors' growth slack under 64 B a point: 6.4 MB for 10⁵), built
//! in O(n log n), reusing its vectors ([`PointCloud::rebuild`]).
//!
//! **Query.** `min_p |p − Q(s)|` over the segment Q(s) = a + s(b − a):
//! depth first, nearer child first, a node skipped when a lower bound on
//! its points' distance to the segment (the gap between its box and the
//! segment's box, or the segment's distance to the box's ball, whichever is
//! larger) is not below the best so far or the cut-off.
//! A fixed stack of [`STACK`] entries: no allocation per query.

use super::segment::point_segment;
use super::{Closest, LineSegment};
use crate::Vec3;

/// Points per leaf, at most.
pub const LEAF: usize = 16;

/// Depth of the query stack (the tree of n points is ⌈log₂(n/LEAF)⌉ + 1 deep:
/// 2⁶⁰ points fit).
const STACK: usize = 64;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Node {
    min: Vec3,
    max: Vec3,
    /// The box's centre and half-diagonal (its ball).
    center: Vec3,
    radius: f64,
    /// A leaf: its points are `start..start + count`; an inner node:
    /// `count == 0`, its children `start` and `start + 1`.
    start: u32,
    count: u32,
}

/// A point cloud (world frame) with its hierarchy.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    points: Vec<Vec3>,
    nodes: Vec<Node>,
}

/// A segment prepared for many point queries.
struct Prepared {
    a: Vec3,
    d: Vec3,
    /// 1/|d|² (0 for a point).
    inv: f64,
    min: Vec3,
    max: Vec3,
}

impl Prepared {
    fn of(seg: &LineSegment) -> Self {
        let d = seg.b - seg.a;
        let n2 = d.norm_squared();
        Prepared {
            a: seg.a,
            d,
            inv: if n2 > 0.0 { 1.0 / n2 } else { 0.0 },
            min: seg.a.inf(&seg.b),
            max: seg.a.sup(&seg.b),
        }
    }

    /// |p − Q(s*)|², s* the nearest parameter.
    #[inline]
    fn distance2(&self, p: &Vec3) -> f64 {
        let ap = p - self.a;
        let s = (ap.dot(&self.d) * self.inv).clamp(0.0, 1.0);
        (ap - self.d * s).norm_squared()
    }

    /// A lower bound on the squared distance from the segment to any point
    /// of `node`: the larger of the gap between their boxes and the
    /// segment's distance to the box's ball, squared.
    #[inline]
    fn lower2(&self, node: &Node) -> f64 {
        let mut gap2 = 0.0;
        for k in 0..3 {
            let g = (self.min[k] - node.max[k]).max(node.min[k] - self.max[k]).max(0.0);
            gap2 += g * g;
        }
        // Only worth a square root when the ball can beat the gap.
        let c2 = self.distance2(&node.center);
        let r = node.radius;
        if c2 > r * r + gap2 + 2.0 * r * gap2.sqrt() {
            let ball = c2.sqrt() - r;
            ball * ball
        } else {
            gap2
        }
    }
}

impl PointCloud {
    /// An empty cloud.
    pub fn new() -> Self {
        Self::default()
    }

    /// Its points (in the hierarchy's order).
    pub fn points(&self) -> &[Vec3] {
        &self.points
    }

    /// How many points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Bytes its vectors hold (their capacity).
    pub fn footprint(&self) -> usize {
        self.points.capacity() * std::mem::size_of::<Vec3>()
            + self.nodes.capacity() * std::mem::size_of::<Node>()
    }

    /// Rebuild from `points` (non-finite ones are left out), reusing the
    /// vectors (allocation only if they must grow). At most `u32::MAX`
    /// points are kept.
    pub fn rebuild(&mut self, points: impl IntoIterator<Item = Vec3>) {
        self.points.clear();
        self.nodes.clear();
        let max = u32::MAX as usize;
        self.points.extend(points.into_iter().filter(|p| p.iter().all(|x| x.is_finite())).take(max));
        if self.points.is_empty() {
            return;
        }
        self.nodes.push(Node::default());
        // (node, start, end) still to split.
        let mut todo = vec![(0usize, 0usize, self.points.len())];
        while let Some((n, start, end)) = todo.pop() {
            let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
            for p in &self.points[start..end] {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
            let leaf = end - start <= LEAF;
            let first_child = self.nodes.len();
            self.nodes[n] = Node {
                min: lo,
                max: hi,
                center: (lo + hi) * 0.5,
                radius: (hi - lo).norm() * 0.5,
                start: u32::try_from(if leaf { start } else { first_child }).unwrap_or(u32::MAX),
                count: if leaf { u32::try_from(end - start).unwrap_or(0) } else { 0 },
            };
            if leaf {
                continue;
            }
            let ext = hi - lo;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            let mid = start + (end - start) / 2;
            self.points[start..end].select_nth_unstable_by(mid - start, |a, b| a[axis].total_cmp(&b[axis]));
            self.nodes.push(Node::default());
            self.nodes.push(Node::default());
            todo.push((first_child, start, mid));
            todo.push((first_child + 1, mid, end));
        }
    }

    /// The cloud's point nearest the segment, if one is nearer than
    /// `cutoff` (m): distance from the segment's centre line to the point.
    pub fn nearest(&self, seg: &LineSegment, cutoff: f64) -> Option<Closest> {
        let mut none = u32::MAX;
        self.nearest_hinted(seg, cutoff, &mut none)
    }

    /// [`PointCloud::nearest`], starting from the point `hint` (an index
    /// into [`PointCloud::points`]; any value: one out of range is no
    /// hint) and leaving there the point found. Between cycles the arm
    /// moves millimetres and the nearest point stays the same or a
    /// neighbour: its distance, known at once, prunes almost the whole
    /// tree (a dense plane otherwise ties thousands of nodes with the
    /// best). The answer is the same whatever the hint.
    pub fn nearest_hinted(&self, seg: &LineSegment, cutoff: f64, hint: &mut u32) -> Option<Closest> {
        if self.nodes.is_empty() || !(cutoff > 0.0) {
            return None;
        }
        let q = Prepared::of(seg);
        // Squared distances throughout; a bound travels with its node.
        let mut limit2 = if cutoff.is_finite() { cutoff * cutoff } else { f64::INFINITY };
        let mut best: Option<(f64, usize)> = None;
        if let Some(p) = self.points.get(*hint as usize) {
            let d2 = q.distance2(p);
            if d2 < limit2 {
                limit2 = d2;
                best = Some((d2, *hint as usize));
            }
        }
        let mut stack = [(0u32, 0.0f64); STACK];
        stack[0] = (0, q.lower2(&self.nodes[0]));
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let (i, bound2) = stack[top];
            if !(bound2 < limit2) {
                continue;
            }
            let node = &self.nodes[i as usize];
            if node.count > 0 {
                let (s, n) = (node.start as usize, node.count as usize);
                for (k, p) in self.points[s..s + n].iter().enumerate() {
                    let d2 = q.distance2(p);
                    if d2 < limit2 {
                        limit2 = d2;
                        best = Some((d2, s + k));
                    }
                }
                continue;
            }
            // Push the farther child first, so the nearer is taken next.
            let (l, r) = (node.start, node.start + 1);
            let (bl, br) = (q.lower2(&self.nodes[l as usize]), q.lower2(&self.nodes[r as usize]));
            let (near, far) = if bl <= br { ((l, bl), (r, br)) } else { ((r, br), (l, bl)) };
            if top + 2 <= STACK {
                stack[top] = far;
                stack[top + 1] = near;
                top += 2;
            }
        }
        best.map(|(_, i)| {
            *hint = u32::try_from(i).unwrap_or(u32::MAX);
            point_segment(seg, &self.points[i])
        })
    }

    /// [`PointCloud::nearest`] by looking at every point (for tests).
    pub fn nearest_brute(&self, seg: &LineSegment, cutoff: f64) -> Option<Closest> {
        self.points
            .iter()
            .map(|p| point_segment(seg, p))
            .filter(|c| c.distance < cutoff)
            .min_by(|a, b| a.distance.total_cmp(&b.distance))
    }
}
