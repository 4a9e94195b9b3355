//! Segment – triangle mesh distance with a bounding-volume hierarchy, for
//! obstacles with many faces.
//!
//! The BVH is an axis-aligned box tree built once at load (median split of
//! triangle centroids along the longest axis, leaves of ≤ 4 triangles).
//! A query is branch and bound: a node is opened only if a lower bound on
//! the distance from the segment to anything inside — the larger of the
//! gap between the segment's box and the node's box and the segment's
//! distance to the node's centre less its half diagonal — is below the
//! best distance found so far (or the caller's cut-off), nearer child
//! first, on a fixed-size stack.
//! Cost therefore grows with the number of triangles *near* the segment,
//! roughly logarithmically in the mesh size.

use super::polygon::{ConvexPolygon, PolygonError, segment_polygon};
use super::segment::point_segment;
use super::triangle::{FlatTriangle, segment_triangle};
use super::{Closest, LineSegment};
use crate::Vec3;

const LEAF: usize = 4;

/// The most triangles a mesh takes: its BVH stores triangle and node
/// indices as `u32`, and a tree over n triangles has fewer than 2n nodes.
pub const MAX_TRIANGLES: usize = (u32::MAX / 2) as usize;

/// A triangle or node index of the BVH (below 2·[`MAX_TRIANGLES`]).
fn index(i: usize) -> u32 {
    u32::try_from(i).unwrap_or(u32::MAX)
}
/// Stack depth of a query; a median-split tree of 2^40 triangles fits.
const STACK: usize = 64;

/// How many triangles a [`NearSet`] holds.
pub const NEAR_SET: usize = 64;

/// The margins a [`NearSet`] is tried with, widest first (m).
const NEAR_MARGINS: [f64; 3] = [0.005, 0.0025, 0.0005];

/// Room for the candidates a refresh gathers before it picks a margin.
const NEAR_GATHER: usize = 256;

/// The triangles that can hold a moving segment's nearest point, carried
/// from one query to the next ([`TriangleMesh::segment_distance_near`]).
///
/// Taken with the segment at `at`, nearest distance d*, it holds every
/// triangle within d* + 2m. While the segment stays within m of `at`
/// (each end point), every point of it has moved at most m, so a triangle
/// outside the set is still farther than d* + 2m − m = d* + m, while the
/// old nearest triangle is within d* + m: the nearest is in the set.
///
/// A refresh gathers the triangles within d* + 2m of the widest margin m
/// it may try, its **tier** (an index into the margins). On a fine mesh
/// passing along a segment, thousands of triangles lie within a centimetre
/// of it: gathering them every cycle cost as much as the whole mesh (a
/// 10⁶-triangle sphere took 5.4 ms a cycle, docs/performance.md § Cost
/// against the size of the scene). So a refresh that finds too many moves
/// the next one a tier narrower, and past the narrowest it gathers nothing
/// for [`NEAR_REST`] queries (each a plain search seeded with the last
/// nearest triangle) before it tries the narrowest again; a set that fits
/// at its tier lets the next refresh try one wider.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearSet {
    at: LineSegment,
    /// m (m); negative: no set.
    margin: f64,
    len: usize,
    tris: [u32; NEAR_SET],
    /// The widest margin a refresh may gather for (index into the margins;
    /// their count: none, resting).
    tier: usize,
    /// Queries left to rest before gathering again.
    rest: u32,
}

/// Queries a [`NearSet`] rests (gathers nothing) after its narrowest
/// margin held too many triangles.
const NEAR_REST: u32 = 32;

impl Default for NearSet {
    fn default() -> Self {
        NearSet {
            at: LineSegment::new(Vec3::zeros(), Vec3::zeros()),
            margin: -1.0,
            len: 0,
            tris: [0; NEAR_SET],
            tier: 0,
            rest: 0,
        }
    }
}

impl NearSet {
    /// How many triangles it holds (0: none taken, or the last query
    /// found nothing within its cut-off, or too many were near).
    pub fn len(&self) -> usize {
        if self.margin >= 0.0 { self.len } else { 0 }
    }

    /// Whether it holds nothing.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// From the triangles a search gathered (index, distance: every one
    /// within d* + 2m of the tier's margin m), the set of the widest
    /// margin from the tier on whose triangles fit, the nearest first (so
    /// that a tie keeps the search's choice); none (false) if no margin's
    /// do.
    fn fill(&mut self, gathered: &[(u32, f64)], nearest: u32, d: f64, seg: &LineSegment) -> bool {
        for (k, m) in NEAR_MARGINS.iter().copied().enumerate().skip(self.tier) {
            let within = |(_, di): &&(u32, f64)| *di <= d + 2.0 * m;
            if gathered.iter().filter(within).count() > NEAR_SET {
                continue;
            }
            // Fitted at its tier: the next refresh may try one wider.
            self.tier = if k == self.tier { k.saturating_sub(1) } else { k };
            self.tris[0] = nearest;
            self.len = 1;
            for (i, _) in gathered.iter().filter(within) {
                if *i != nearest && self.len < NEAR_SET {
                    self.tris[self.len] = *i;
                    self.len += 1;
                }
            }
            self.margin = m;
            self.at = *seg;
            return true;
        }
        false
    }

    /// A refresh found too many triangles near: narrow the next one, or
    /// rest past the narrowest margin.
    fn narrow(&mut self) {
        self.tier += 1;
        if self.tier >= NEAR_MARGINS.len() {
            self.tier = NEAR_MARGINS.len() - 1;
            self.rest = NEAR_REST;
        }
    }
}

/// Why a triangle list is not a valid mesh.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// A triangle names a vertex that does not exist.
    #[error("triangle {triangle}: vertex index {index} is out of range (there are {count} vertices)")]
    UnknownVertex {
        /// The triangle (0-based).
        triangle: usize,
        /// The index it gave.
        index: usize,
        /// How many vertices there are.
        count: usize,
    },
    /// A triangle is not a valid face.
    #[error("triangle {triangle}: {source}")]
    Triangle {
        /// The triangle (0-based).
        triangle: usize,
        /// Why it is not.
        #[source]
        source: PolygonError,
    },
    /// No triangles at all.
    #[error("a mesh needs at least one triangle")]
    Empty,
    /// More triangles (how many) than [`MAX_TRIANGLES`].
    #[error("{0} triangles: a mesh holds at most {MAX_TRIANGLES}")]
    TooLarge(usize),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Aabb {
    min: Vec3,
    max: Vec3,
}

impl Aabb {
    fn empty() -> Self {
        Aabb { min: Vec3::repeat(f64::INFINITY), max: Vec3::repeat(f64::NEG_INFINITY) }
    }

    fn grow(&mut self, p: &Vec3) {
        self.min = self.min.inf(p);
        self.max = self.max.sup(p);
    }

    /// Distance between two boxes (0 if they overlap).
    #[inline]
    fn distance(&self, o: &Aabb) -> f64 {
        let gap = (o.min - self.max).sup(&(self.min - o.max)).sup(&Vec3::zeros());
        gap.norm()
    }

    /// A lower bound on the distance from `seg` (whose box is `sb`) to
    /// anything in this box: the larger of the gap between the boxes and
    /// `|seg − c| − h` (c the box's centre, h its half diagonal: every
    /// point of the box lies within h of c). The first is tight for a
    /// short segment, the second for a long one passing a small box
    /// diagonally, where the boxes overlap and the gap says nothing.
    #[inline]
    fn segment_bound(&self, seg: &LineSegment, sb: &Aabb) -> f64 {
        let gap = self.distance(sb);
        let c = (self.min + self.max) * 0.5;
        let h = (self.max - self.min).norm() * 0.5;
        gap.max(point_segment(seg, &c).distance - h)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    bounds: Aabb,
    /// Leaf: first triangle and count (count > 0). Inner: left child at
    /// `first`, right child at `first + 1`, count = 0.
    first: u32,
    count: u32,
}

/// A triangle mesh with its BVH.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleMesh {
    triangles: Vec<ConvexPolygon>,
    /// Per triangle (same order): a bounding sphere, centre and radius,
    /// kept contiguous so that a leaf rules out a triangle without
    /// touching its vertices.
    spheres: Vec<(Vec3, f64)>,
    /// Per triangle (same order): the triangle by value, for the exact test.
    flat: Vec<FlatTriangle>,
    nodes: Vec<Node>,
}

impl TriangleMesh {
    /// From vertices and triangles (vertex indices, counter-clockwise seen
    /// from outside).
    pub fn new(vertices: &[Vec3], triangles: &[[usize; 3]]) -> Result<Self, MeshError> {
        if triangles.is_empty() {
            return Err(MeshError::Empty);
        }
        if triangles.len() > MAX_TRIANGLES {
            return Err(MeshError::TooLarge(triangles.len()));
        }
        let mut tris = Vec::with_capacity(triangles.len());
        for (t, idx) in triangles.iter().enumerate() {
            let mut vs = Vec::with_capacity(3);
            for &i in idx {
                vs.push(*vertices.get(i).ok_or(MeshError::UnknownVertex {
                    triangle: t,
                    index: i,
                    count: vertices.len(),
                })?);
            }
            tris.push(ConvexPolygon::new(vs).map_err(|source| MeshError::Triangle { triangle: t, source })?);
        }
        let mut mesh =
            TriangleMesh { triangles: tris, spheres: Vec::new(), flat: Vec::new(), nodes: Vec::new() };
        mesh.build();
        mesh.spheres = mesh.triangles.iter().map(|t| (t.centroid(), t.radius())).collect();
        for (i, t) in mesh.triangles.iter().enumerate() {
            mesh.flat.push(
                FlatTriangle::of(t)
                    .ok_or(MeshError::Triangle { triangle: i, source: PolygonError::TooFew(3) })?,
            );
        }
        Ok(mesh)
    }

    /// The number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether it has no triangles (never, once built).
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The triangles, in the order given.
    pub fn triangles(&self) -> &[ConvexPolygon] {
        &self.triangles
    }

    fn build(&mut self) {
        let n = self.triangles.len();
        self.nodes.clear();
        self.nodes.push(Node { bounds: Aabb::empty(), first: 0, count: index(n) });
        // Iterative build: (node index, first, count).
        let mut work = vec![(0usize, 0usize, n)];
        while let Some((ni, first, count)) = work.pop() {
            let mut bounds = Aabb::empty();
            let mut cbounds = Aabb::empty();
            for t in &self.triangles[first..first + count] {
                for v in t.vertices() {
                    bounds.grow(v);
                }
                cbounds.grow(&t.centroid());
            }
            self.nodes[ni].bounds = bounds;
            if count <= LEAF {
                self.nodes[ni].first = index(first);
                self.nodes[ni].count = index(count);
                continue;
            }
            let ext = cbounds.max - cbounds.min;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            let mid = count / 2;
            self.triangles[first..first + count]
                .select_nth_unstable_by(mid, |a, b| a.centroid()[axis].total_cmp(&b.centroid()[axis]));
            let left = self.nodes.len();
            self.nodes.push(Node { bounds: Aabb::empty(), first: 0, count: 0 });
            self.nodes.push(Node { bounds: Aabb::empty(), first: 0, count: 0 });
            self.nodes[ni].first = index(left);
            self.nodes[ni].count = 0;
            work.push((left, first, mid));
            work.push((left + 1, first + mid, count - mid));
        }
    }

    /// Nearest pair between `seg` and the mesh surface, considering only
    /// triangles closer than `cutoff` (use ∞ for the exact nearest).
    /// Returns distance ∞ when nothing is within the cut-off.
    pub fn segment_distance(&self, seg: &LineSegment, cutoff: f64) -> Closest {
        let mut no_hint = u32::MAX;
        self.segment_distance_hinted(seg, cutoff, &mut no_hint)
    }

    /// [`Self::segment_distance`] seeded with a triangle: `hint` (a
    /// triangle index, or anything out of range for none) is measured
    /// first, so that when it is still the nearest or nearly so — as
    /// last cycle's nearest triangle usually is, 2.5 ms later — the bound
    /// it gives prunes almost the whole tree. On return `hint` holds the
    /// nearest triangle's index (unchanged when nothing is within the
    /// cut-off). The answer is the same as without a hint: the hint only
    /// tightens the bound a node must beat, and a node is still opened
    /// whenever its box could hold something nearer.
    pub fn segment_distance_hinted(&self, seg: &LineSegment, cutoff: f64, hint: &mut u32) -> Closest {
        let (best, found) = self.search(seg, cutoff, *hint, None);
        if let Some(i) = found {
            *hint = i;
        }
        best
    }

    /// [`Self::segment_distance`] for a segment that moves a little
    /// between queries: while it stays within the set's margin of where
    /// `set` was taken, only the set's triangles are measured (the nearest
    /// is among them: [`NearSet`]); else the tree is searched and the set
    /// taken again, with the widest margin whose triangles fit. The answer
    /// is the tree search's (the same distance; where two triangles tie,
    /// either's pair).
    pub fn segment_distance_near(&self, seg: &LineSegment, cutoff: f64, set: &mut NearSet) -> Closest {
        let moved = (seg.a - set.at.a).norm().max((seg.b - set.at.b).norm());
        if moved <= set.margin {
            let mut best = Closest::far();
            for &i in &set.tris[..set.len] {
                if let Some(t) = self.flat.get(i as usize) {
                    let r = segment_triangle(seg, t);
                    if r.distance < best.distance {
                        best = r;
                    }
                }
            }
            return if best.distance < cutoff { best } else { Closest::far() };
        }
        set.margin = -1.0;
        let hint = if set.len > 0 { set.tris[0] } else { u32::MAX };
        if set.rest > 0 {
            set.rest -= 1;
            let (best, found) = self.search(seg, cutoff, hint, None);
            // Keep the seed for the next query.
            if let Some(i) = found {
                (set.tris[0], set.len) = (i, 1);
            }
            return best;
        }
        self.search(seg, cutoff, hint, Some(set)).0
    }

    /// The tree search (branch and bound, nearer child first), seeded
    /// with triangle `hint`. With `gather`, it also opens every node and
    /// measures every triangle that could lie within
    /// `best + 2·NEAR_MARGINS[0]` of the segment (best: the nearest so
    /// far), keeps those that do, and then makes the set the triangles
    /// within `d* + 2m` for the widest margin m whose triangles fit. The
    /// nearest comes out the same either way: the wider bound only opens
    /// more. Returns the nearest pair (distance ∞ when nothing is within
    /// the cut-off) and its triangle.
    fn search(
        &self,
        seg: &LineSegment,
        cutoff: f64,
        hint: u32,
        gather: Option<&mut NearSet>,
    ) -> (Closest, Option<u32>) {
        let w = gather.as_ref().map_or(0.0, |set| 2.0 * NEAR_MARGINS[set.tier.min(NEAR_MARGINS.len() - 1)]);
        let mut sb = Aabb::empty();
        sb.grow(&seg.a);
        sb.grow(&seg.b);
        let mut best = Closest::far();
        best.distance = cutoff;
        let mut found = None;
        let mut gathered = [(0u32, 0.0f64); NEAR_GATHER];
        let (mut n, mut overflow) = (0usize, false);
        let mut measure = |i: u32, t: &FlatTriangle, best: &mut Closest, found: &mut Option<u32>| {
            let r = segment_triangle(seg, t);
            if w > 0.0 && r.distance <= best.distance + w {
                if n < NEAR_GATHER {
                    gathered[n] = (i, r.distance);
                    n += 1;
                } else {
                    overflow = true;
                }
            }
            if r.distance < best.distance {
                *best = r;
                *found = Some(i);
            }
        };
        if let Some(t) = self.flat.get(hint as usize) {
            measure(hint, t, &mut best, &mut found);
        }
        // A bound that rules a node or triangle out: nothing in it can be
        // nearer than the best (or, gathering, within w of it).
        let beyond = |lower: f64, best: f64| if w > 0.0 { lower > best + w } else { lower >= best };
        let mut stack = [(0u32, 0.0f64); STACK];
        let mut top = 1usize;
        let mut dropped = false;
        while top > 0 {
            top -= 1;
            let (ni, lower) = stack[top];
            if beyond(lower, best.distance) {
                continue;
            }
            let node = &self.nodes[ni as usize];
            if node.count > 0 {
                let (f, c) = (node.first as usize, node.count as usize);
                for (i, (t, (sc, sr))) in self.flat[f..f + c].iter().zip(&self.spheres[f..f + c]).enumerate()
                {
                    let i = index(f + i);
                    if i == hint || beyond(point_segment(seg, sc).distance - sr, best.distance) {
                        continue;
                    }
                    measure(i, t, &mut best, &mut found);
                }
            } else {
                let (l, r) = (node.first, node.first + 1);
                let dl = self.nodes[l as usize].bounds.segment_bound(seg, &sb);
                let dr = self.nodes[r as usize].bounds.segment_bound(seg, &sb);
                // Push the farther first so the nearer is opened first.
                let (far, near) = if dl < dr { ((r, dr), (l, dl)) } else { ((l, dl), (r, dr)) };
                if top + 2 <= STACK {
                    stack[top] = far;
                    stack[top + 1] = near;
                    top += 2;
                } else {
                    dropped = true;
                }
            }
        }
        let Some(nearest) = found else { return (Closest::far(), None) };
        if let Some(set) = gather
            && !dropped
            && (overflow || !set.fill(&gathered[..n], nearest, best.distance, seg))
        {
            set.narrow();
        }
        (best, found)
    }

    /// The same answer by testing every triangle (for tests and benchmarks).
    pub fn segment_distance_brute(&self, seg: &LineSegment) -> Closest {
        self.triangles.iter().fold(Closest::far(), |b, t| b.min(segment_polygon(seg, t)))
    }
}
