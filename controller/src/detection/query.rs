//! The per-cycle detection query (see the module docs of [`super`]).

use super::Category;
use super::database::{Database, FaceMethod, FeatureShape, ZoneRule, sphere_lower_bound};
use crate::Vec3;
use crate::geometry::mesh::NearSet;
use crate::geometry::obb::segment_box;
use crate::geometry::polygon::{paper_endpoint_projection, segment_polygon};
use crate::geometry::polyhedron::segment_polyhedron_within;
use crate::geometry::segment::{PreparedSegment, prepared_segment_segment};
use crate::geometry::sphere::{Sphere, segment_sphere};
use crate::geometry::{Closest, LineSegment};
use crate::kinematics::Segment;

/// The paper's three obstacle zones (docs/method.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Zone {
    /// Q on W–T within D of T: perturb the tool position.
    ToolTip,
    /// Q on W–T farther than D from T: perturb the tool orientation.
    Wrist,
    /// Q on S–E or E–W: perturb the arm angle.
    Elbow,
}

impl Zone {
    /// The three zones, in report order.
    pub const ALL: [Zone; 3] = [Zone::ToolTip, Zone::Wrist, Zone::Elbow];

    /// The zone's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Zone::ToolTip => "tool_tip",
            Zone::Wrist => "wrist",
            Zone::Elbow => "elbow",
        }
    }
}

/// One obstacle's nearest approach to the active arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proximity {
    /// Index into `Database::objects` (`usize::MAX` for a sensor reading).
    pub object: usize,
    /// Index into `Database::features` (or the sensor's index).
    pub feature: usize,
    /// The obstacle's category.
    pub category: Category,
    /// The arm segment Q lies on.
    pub segment: Segment,
    /// Q's parameter along that segment, 0..1.
    pub s: f64,
    /// d_m: surface-to-surface distance (m); negative when overlapping.
    pub distance: f64,
    /// P: the nearest point on the obstacle's surface (world).
    pub p: Vec3,
    /// Q: the nearest point on the arm segment's centre line (world).
    pub q: Vec3,
    /// The radius of the arm segment (d_t of docs/method.md §5): |Q − P| = d_m + d_t.
    pub link_radius: f64,
    /// The obstacle's stand-off distance d_r (m).
    pub stand_off: f64,
    /// The zone Q falls in.
    pub zone: Zone,
}

/// The most distinct obstacles a zone reports ([`Zones`]).
pub const OBJECTS_PER_ZONE: usize = 3;

/// The nearest obstacle in each zone, within the detection threshold, and
/// the next nearest distinct obstacles of the same zone (up to
/// [`Database::objects_per_zone`](super::Database::objects_per_zone) in
/// all): a tool in a corner is near two or three objects at once, and a
/// zone that answered only the nearest would push it off one face into
/// the next (docs/avoidance.md § Corners).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Zones {
    /// The nearest obstacle of the tool-tip zone.
    pub tool_tip: Option<Proximity>,
    /// The nearest obstacle of the wrist zone.
    pub wrist: Option<Proximity>,
    /// The nearest obstacle of the elbow zone.
    pub elbow: Option<Proximity>,
    /// Per zone (tool tip, wrist, elbow): the next nearest distinct
    /// obstacles, nearest first, `None` after the last.
    pub others: [[Option<Proximity>; OBJECTS_PER_ZONE - 1]; 3],
}

/// Whether two proximities are of one obstacle (an object, or one sensor reading).
pub fn same_obstacle(a: &Proximity, b: &Proximity) -> bool {
    a.object == b.object && (a.object != usize::MAX || a.feature == b.feature)
}

impl Zones {
    /// The nearest obstacle of zone `z`.
    pub fn get(&self, z: Zone) -> Option<&Proximity> {
        match z {
            Zone::ToolTip => self.tool_tip.as_ref(),
            Zone::Wrist => self.wrist.as_ref(),
            Zone::Elbow => self.elbow.as_ref(),
        }
    }

    /// Every obstacle of zone `z`, nearest first (at most [`OBJECTS_PER_ZONE`]).
    pub fn all(&self, z: Zone) -> impl Iterator<Item = &Proximity> {
        self.get(z).into_iter().chain(self.others[z as usize].iter().flatten())
    }

    fn slot(&mut self, z: Zone) -> &mut Option<Proximity> {
        match z {
            Zone::ToolTip => &mut self.tool_tip,
            Zone::Wrist => &mut self.wrist,
            Zone::Elbow => &mut self.elbow,
        }
    }

    /// Take `p` into its zone if it is nearer than what the zone holds for
    /// its obstacle, or than the farthest of the `keep` obstacles held.
    fn offer(&mut self, p: Proximity, keep: usize) {
        let zi = p.zone as usize;
        let keep = keep.clamp(1, OBJECTS_PER_ZONE);
        let mut held = [*self.slot(p.zone), self.others[zi][0], self.others[zi][1]];
        let at = match held.iter().position(|h| h.is_some_and(|h| same_obstacle(&h, &p))) {
            Some(i) if held[i].is_some_and(|h| p.distance < h.distance) => i,
            Some(_) => return,
            // A new obstacle: the first free place, or the farthest held.
            None => match held[..keep].iter().position(Option::is_none) {
                Some(i) => i,
                None if held[keep - 1].is_some_and(|h| p.distance < h.distance) => keep - 1,
                None => return,
            },
        };
        held[at] = Some(p);
        // Nearest first, empty places last (a NaN distance sorts last too).
        held[..keep].sort_by(|a, b| match (a, b) {
            (Some(a), Some(b)) => a.distance.total_cmp(&b.distance),
            (Some(_), None) => std::cmp::Ordering::Less,
            (None, Some(_)) => std::cmp::Ordering::Greater,
            (None, None) => std::cmp::Ordering::Equal,
        });
        *self.slot(p.zone) = held[0];
        self.others[zi] = [held[1], held[2]];
    }

    /// The nearest of the three.
    pub fn nearest(&self) -> Option<&Proximity> {
        Zone::ALL.iter().filter_map(|z| self.get(*z)).min_by(|a, b| a.distance.total_cmp(&b.distance))
    }
}

/// What one query found.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DetectionReport {
    /// The nearest obstacle per zone.
    pub zones: Zones,
    /// Each object (sensed ones too) within the threshold, once, at its nearest.
    pub within: Vec<Proximity>,
}

/// Runs queries against a [`Database`], with all scratch space allocated
/// once ([`Detector::new`]).
///
/// ## Temporal coherence
/// Between two 2.5 ms cycles the arm moves millimetres, and almost every
/// feature stays far beyond the threshold (or behind a nearer one). The
/// detector therefore keeps, per obstacle-list entry and arm portion, a
/// **lower bound** on their surface distance from the last time it was
/// measured: the distance itself, or the bounding-sphere bound or the
/// cut-off that let the query skip it. Every point of a portion moves at
/// most as far as the farther of its two end points (a segment's points
/// are affine in its ends), so a portion that has travelled δ since can be
/// no nearer than `bound − δ`; the pair is measured again only when that
/// could beat the threshold or the zone's best so far. The bound is
/// conservative, so the report is the one a fresh query gives (tests
/// compare the two on moving sequences). A mesh also keeps, per portion,
/// the set of triangles that can hold the nearest point while the portion
/// stays within a few millimetres of where the set was taken, and measures
/// only those meanwhile ([`crate::geometry::mesh::NearSet`]).
///
/// Arm links (another arm's, or the arm's own upper arm against its tool
/// link) move too: their bound is lowered by both sides' travel, the
/// link's counted like a portion's. Not carried over: faces under the
/// paper's face test (it answers for some poses only, so its answer bounds
/// nothing). The bounds are dropped when the arm changes, when the
/// database's [`Database::revision`] changes, or on [`Detector::forget`].
#[derive(Debug, Clone)]
pub struct Detector {
    per_object: Vec<Option<Proximity>>,
    report: DetectionReport,
    coherence: Coherence,
    /// Per point cloud (by slot) and arm portion: the point last found
    /// nearest, where the next search starts
    /// ([`crate::geometry::cloud::PointCloud::nearest_hinted`]).
    cloud_hints: Vec<[u32; 4]>,
}

/// What the detector carries from one query to the next.
#[derive(Debug, Clone)]
struct Coherence {
    /// Whether bounds are used at all ([`Detector::set_coherent`]).
    enabled: bool,
    /// Whether `bound` and `near` hold anything (for `arm`, `revision`).
    valid: bool,
    arm: usize,
    revision: u64,
    /// Each portion's end points at the last query.
    ends: [Option<(Vec3, Vec3)>; 4],
    /// How far each portion has travelled since the bounds were reset (m):
    /// the sum of the larger end-point displacement per query.
    travel: [f64; 4],
    /// Every arm's three links: their end points at the last query, and
    /// their travel since the reset, likewise.
    link_ends: Vec<[(Vec3, Vec3); 3]>,
    link_travel: Vec<[f64; 3]>,
    /// Per list entry and portion: a lower bound on the surface distance,
    /// plus the portion's `travel` (and for an arm link, the link's) when
    /// it was taken (so that the bound now is `bound − travel`).
    bound: Vec<[f64; 4]>,
    /// Per mesh among the list's entries, per portion: its near set.
    near: Vec<[NearSet; 4]>,
    /// Per list entry: its index in `near` (`u32::MAX`: not a mesh).
    near_of: Vec<u32>,
    /// Per list entry: what the skip test needs of its feature, so that
    /// an entry still bounded beyond the threshold is passed over without
    /// touching the feature itself (a cycle reads a few bytes per entry,
    /// not a feature's cache lines: docs/performance.md § Cost against the
    /// size of the scene).
    kind: Vec<EntryKind>,
}

/// What the skip test needs of a list entry's feature ([`Coherence::kind`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum EntryKind {
    /// A fixed obstacle whose answers always bound (not a face).
    Fixed,
    /// A face: bounded only under the exact face test.
    Face,
    /// An arm's link (arm, segment index): its own travel counts.
    Link(u32, u8),
    /// A sensed obstacle: measured afresh every query.
    Sensed,
}

/// Rounding allowance of a carried bound (m): a pair is skipped only when
/// its bound beats the limit by more than this.
const BOUND_SLACK: f64 = 1e-9;

impl Coherence {
    /// Line the bounds up with `db`'s lists for `arm`, and advance each
    /// portion's travel to `portions`. Allocates only when the lists grew.
    fn advance(&mut self, db: &Database, arm: usize, portions: &[Option<Portion>; 4]) {
        let n = db.lists.get(arm).map_or(0, |l| l.features.len());
        let same = self.valid
            && self.arm == arm
            && self.revision == db.revision()
            && self.bound.len() == n
            && self.link_ends.len() == db.arms.len();
        let mut moved = [0.0; 4];
        let mut ok = same;
        for (i, p) in portions.iter().enumerate() {
            let now = p.map(|(_, s, _, _)| (s.a, s.b));
            match (self.ends[i], now) {
                (Some((a0, b0)), Some((a1, b1))) => moved[i] = (a1 - a0).norm().max((b1 - b0).norm()),
                (None, None) => {}
                _ => ok = false,
            }
            self.ends[i] = now;
        }
        ok &= moved.iter().all(|m| m.is_finite());
        if ok {
            for (t, m) in self.travel.iter_mut().zip(moved) {
                *t += m;
            }
        }
        // Every arm's links (the lists hold no more arms than these).
        self.link_ends.resize(db.arms.len(), [(Vec3::zeros(), Vec3::zeros()); 3]);
        self.link_travel.resize(db.arms.len(), [0.0; 3]);
        for ((a, ends), travel) in db.arms.iter().zip(&mut self.link_ends).zip(&mut self.link_travel) {
            for (k, seg) in Segment::ALL.iter().enumerate() {
                let c = a.pose.capsule(*seg, &a.model);
                let (a0, b0) = ends[k];
                let m = (c.a - a0).norm().max((c.b - b0).norm());
                if m.is_finite() {
                    travel[k] += m;
                } else {
                    ok = false;
                }
                ends[k] = (c.a, c.b);
            }
        }
        if ok {
            return;
        }
        // Start afresh: no bound known.
        self.valid = self.enabled;
        self.arm = arm;
        self.revision = db.revision();
        self.travel = [0.0; 4];
        self.link_travel.iter_mut().for_each(|t| *t = [0.0; 3]);
        self.bound.clear();
        self.bound.resize(n, [f64::NEG_INFINITY; 4]);
        self.near_of.clear();
        self.near.clear();
        self.kind.clear();
        if let Some(lists) = db.lists.get(arm) {
            for &(f, _) in &lists.features {
                let shape = db.features.get(f as usize).map(|x| &x.shape);
                self.kind.push(match shape {
                    Some(FeatureShape::Face(_)) => EntryKind::Face,
                    Some(FeatureShape::ArmLink { arm, segment }) => EntryKind::Link(
                        u32::try_from(*arm).unwrap_or(u32::MAX),
                        u8::try_from(*segment as usize).unwrap_or(u8::MAX),
                    ),
                    Some(FeatureShape::Sensed { .. } | FeatureShape::Cloud { .. }) => EntryKind::Sensed,
                    _ => EntryKind::Fixed,
                });
                let mesh = matches!(shape, Some(FeatureShape::Mesh(_)));
                self.near_of.push(if mesh {
                    u32::try_from(self.near.len()).unwrap_or(u32::MAX)
                } else {
                    u32::MAX
                });
                if mesh {
                    self.near.push([NearSet::default(); 4]);
                }
            }
        }
    }
}

/// Room for sensor readings in the report beyond the objects.
pub const MAX_SENSORS: usize = 32;

impl Detector {
    /// A detector with scratch space for `db`'s objects (the one allocation).
    pub fn new(db: &Database) -> Self {
        let n = db.lists.iter().map(|l| l.features.len()).max().unwrap_or(0);
        let meshes = db
            .lists
            .iter()
            .map(|l| {
                let mesh = |f: &&(u32, u8)| {
                    matches!(db.features.get(f.0 as usize).map(|x| &x.shape), Some(FeatureShape::Mesh(_)))
                };
                l.features.iter().filter(mesh).count()
            })
            .max()
            .unwrap_or(0);
        Detector {
            per_object: vec![None; db.objects.len()],
            cloud_hints: vec![[u32::MAX; 4]; db.clouds.len()],
            report: DetectionReport {
                zones: Zones::default(),
                within: Vec::with_capacity(db.objects.len() + MAX_SENSORS),
            },
            coherence: Coherence {
                enabled: true,
                valid: false,
                arm: usize::MAX,
                revision: 0,
                ends: [None; 4],
                travel: [0.0; 4],
                link_ends: Vec::with_capacity(db.arms.len()),
                link_travel: Vec::with_capacity(db.arms.len()),
                bound: Vec::with_capacity(n),
                near: Vec::with_capacity(meshes),
                near_of: Vec::with_capacity(n),
                kind: Vec::with_capacity(n),
            },
        }
    }

    /// Use the bounds carried from earlier queries (the default), or
    /// measure every pair afresh each query (`false`: the reference the
    /// tests and benchmarks compare against). Either way the report is
    /// the same.
    pub fn set_coherent(&mut self, on: bool) {
        self.coherence.enabled = on;
        self.forget();
    }

    /// Drop the bounds carried from earlier queries: call it after editing
    /// a [`Database`]'s features, objects or lists directly rather than
    /// through its methods.
    pub fn forget(&mut self) {
        self.coherence.valid = false;
    }

    /// The last report.
    pub fn report(&self) -> &DetectionReport {
        &self.report
    }

    /// Detect for arm `arm` (its pose as last set in `db`, sensed
    /// obstacles as last set there: `crate::sensing`). Allocation-free.
    pub fn detect(&mut self, db: &Database, arm: usize) -> &DetectionReport {
        if self.per_object.len() != db.objects.len() {
            // The database grew since `new`: resize once (not a per-cycle path).
            self.per_object.resize(db.objects.len(), None);
        }
        self.per_object.iter_mut().for_each(|p| *p = None);
        if self.cloud_hints.len() < db.clouds.len() {
            // Cameras added since `new`: once, not per cycle.
            self.cloud_hints.resize(db.clouds.len(), [u32::MAX; 4]);
        }
        let report = &mut self.report;
        report.zones = Zones::default();
        report.within.clear();
        let a = &db.arms[arm];
        let Some(lists) = db.lists.get(arm) else { return &self.report };
        let caps = a.pose.capsules(&a.model);
        let portions = portions(&caps, db.tool_zone);
        let co = &mut self.coherence;
        if co.enabled {
            co.advance(db, arm, &portions);
        }
        let exact_faces = db.face_method == FaceMethod::Exact;
        for (i, &(f, mask)) in lists.features.iter().enumerate() {
            let kind = co.kind.get(i).copied().unwrap_or(EntryKind::Fixed);
            // An arm link moves on its own: its travel counts too.
            let link = match kind {
                EntryKind::Link(a, k) => co
                    .link_travel
                    .get(a as usize)
                    .and_then(|t| t.get(k as usize))
                    .copied()
                    .unwrap_or(f64::NAN),
                _ => 0.0,
            };
            // Most entries, most cycles: every portion it is listed for is
            // still bounded beyond the threshold. Tested first on the
            // detector's own compact arrays (the kind stands in for
            // `bounded`, without reading the feature).
            if co.enabled
                && co.valid
                && let Some(bound) = co.bound.get(i)
                && (kind != EntryKind::Face || exact_faces)
                && kind != EntryKind::Sensed
                && portions.iter().enumerate().all(|(pi, p)| match p {
                    Some((k, _, _, _)) if mask & (1 << k) != 0 => {
                        bound[pi] - co.travel[pi] - link > db.threshold + BOUND_SLACK
                    }
                    _ => true,
                })
            {
                continue;
            }
            let feat = &db.features[f as usize];
            let near = co.near_of.get(i).and_then(|&k| co.near.get_mut(k as usize));
            let carried = match (co.enabled && co.valid && kind != EntryKind::Sensed, co.bound.get_mut(i)) {
                (true, Some(bound)) => Some(Carried { bound, near, travel: &co.travel, link }),
                _ => None,
            };
            // Hints are carried only when bounds are (`set_coherent`).
            let hints = match feat.shape {
                FeatureShape::Cloud { slot } if co.enabled => self.cloud_hints.get_mut(slot),
                _ => None,
            };
            let mut best = nearest_per_zone(db, feat, mask, &caps, &portions, carried, hints);
            if db.zone_rule == ZoneRule::NearestPoint {
                keep_nearest_zone(&mut best);
            }
            for (zi, b) in best.iter().enumerate() {
                let Some(b) = *b else { continue };
                if !(b.0 <= db.threshold) {
                    continue;
                }
                let prox = proximity_of(db, arm, f as usize, &caps, Zone::ALL[zi], b);
                report.zones.offer(prox, db.objects_per_zone);
                let slot = &mut self.per_object[feat.object];
                if slot.is_none_or(|s| prox.distance < s.distance) {
                    *slot = Some(prox);
                }
            }
        }
        for p in self.per_object.iter().flatten() {
            report.within.push(*p);
        }
        &self.report
    }
}

/// One feature's nearest approach to one zone's part of the arm:
/// (d_m, the closest pair, capsule index, the feature's extra radius).
type Best = (f64, Closest, usize, f64);

/// Whether a carried bound holds for this feature's answers: not for a
/// face under the paper's test, which answers for some poses only.
fn bounded(db: &Database, feat: &super::Feature) -> bool {
    !matches!(feat.shape, FeatureShape::Face(_)) || db.face_method == FaceMethod::Exact
}

/// One list entry's bounds carried between queries ([`Coherence`]).
struct Carried<'a> {
    bound: &'a mut [f64; 4],
    /// A mesh's near sets, one per portion.
    near: Option<&'a mut [NearSet; 4]>,
    /// Each portion's travel.
    travel: &'a [f64; 4],
    /// The feature's own travel (an arm link's; 0 for a fixed obstacle).
    link: f64,
}

/// Per zone, feature `feat`'s nearest approach to the zone's part of the
/// arm (only the capsules in `mask`; docs/method.md §2), skipping a portion
/// whose carried bound shows it cannot matter, and updating the bounds.
fn nearest_per_zone(
    db: &Database,
    feat: &super::Feature,
    mask: u8,
    caps: &[crate::kinematics::Capsule; 3],
    portions: &[Option<Portion>; 4],
    mut carried: Option<Carried<'_>>,
    mut hints: Option<&mut [u32; 4]>,
) -> [Option<Best>; 3] {
    let mut best: [Option<Best>; 3] = [None; 3];
    let bounded = bounded(db, feat);
    for (pi, portion) in portions.iter().enumerate() {
        let Some((k, seg, prepared, zone)) = portion else { continue };
        let (k, zi) = (*k, *zone as usize);
        if mask & (1 << k) == 0 {
            continue;
        }
        // Only an answer nearer than the best so far can matter: for this
        // zone under the portion rule, for any zone under the paper's.
        let so_far = match db.zone_rule {
            ZoneRule::Portions => best[zi].map(|b| b.0),
            ZoneRule::NearestPoint => best.iter().flatten().map(|b| b.0).reduce(f64::min),
        };
        let limit = so_far.map_or(db.threshold, |b| b.min(db.threshold));
        if let Some(c) = carried.as_ref()
            && bounded
            && c.bound[pi] - c.travel[pi] - c.link > limit + BOUND_SLACK
        {
            continue;
        }
        let near = carried.as_mut().and_then(|c| c.near.as_mut()).map(|n| &mut n[pi]);
        // A point cloud from where the last search found its nearest point.
        let found = match (&feat.shape, hints.as_mut()) {
            (FeatureShape::Cloud { slot }, Some(h)) => {
                cloud_nearest(db, *slot, seg, caps[k].radius, limit, &mut h[pi])
            }
            _ => nearest(
                db,
                db.face_method,
                &feat.shape,
                seg,
                prepared,
                caps[k].radius,
                limit,
                &feat.center,
                feat.radius,
                None,
                near,
            ),
        };
        let lower = match found {
            Ok((c, extra)) => {
                let d = c.distance - caps[k].radius - extra;
                if best[zi].is_none_or(|b| d < b.0) {
                    best[zi] = Some((d, c, k, extra));
                }
                d
            }
            Err(lower) => lower,
        };
        if let Some(c) = carried.as_mut() {
            let key = lower + c.travel[pi] + c.link;
            c.bound[pi] = if bounded && key.is_finite() { key } else { f64::NEG_INFINITY };
        }
    }
    best
}

/// The paper's rule: a feature belongs to the zone of its nearest point only.
fn keep_nearest_zone(best: &mut [Option<Best>; 3]) {
    let mut nearest_zone = None;
    for (zi, b) in best.iter().enumerate() {
        if let Some(b) = b
            && nearest_zone.is_none_or(|(_, d)| b.0 < d)
        {
            nearest_zone = Some((zi, b.0));
        }
    }
    for (zi, b) in best.iter_mut().enumerate() {
        if nearest_zone.is_none_or(|(z, _)| z != zi) {
            *b = None;
        }
    }
}

/// The proximity of feature `f` to arm `arm` in `zone`: P on the
/// obstacle's surface, Q on the link's centre line, s along the link.
fn proximity_of(
    db: &Database,
    arm: usize,
    f: usize,
    caps: &[crate::kinematics::Capsule; 3],
    zone: Zone,
    (d, c, k, extra): Best,
) -> Proximity {
    let feat = &db.features[f];
    let obj = &db.objects[feat.object];
    // P on the obstacle's surface: move out by the obstacle's own radius.
    let mut p = c.on_obstacle;
    if extra > 0.0 {
        let dir = c.on_segment - c.on_obstacle;
        let n = dir.norm();
        if n > 0.0 {
            p += dir * (extra.min(n) / n);
        }
    }
    let category = match obj.arm {
        Some(x) if x == arm => Category::SelfCollision,
        _ => obj.category,
    };
    // Where Q lies along the whole segment (a portion's own parameter differs).
    let (a0, b0) = (caps[k].a, caps[k].b);
    let ab = b0 - a0;
    let len2 = ab.norm_squared();
    let s = if len2 > 0.0 { ((c.on_segment - a0).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    Proximity {
        object: feat.object,
        feature: f,
        category,
        segment: Segment::ALL[k],
        s,
        distance: d,
        p,
        q: c.on_segment,
        link_radius: caps[k].radius,
        stand_off: obj.stand_off,
        zone,
    }
}

/// One part of the arm a zone watches: (capsule index, centre-line
/// piece, the piece prepared for segment–segment queries, zone).
type Portion = (usize, LineSegment, PreparedSegment, Zone);

/// The parts of the arm each zone watches (docs/method.md §2): the upper arm and the
/// forearm (elbow zone), and the tool link W–T split at D from T into the
/// wrist part and the tool-tip part (the whole tool link is tool tip when it
/// is no longer than D). Each piece is prepared once here, for every
/// feature's segment–segment queries in this detection.
fn portions(caps: &[crate::kinematics::Capsule; 3], d: f64) -> [Option<Portion>; 4] {
    let tool = &caps[2];
    let wt = tool.b - tool.a;
    let len = wt.norm();
    let part = |k: usize, a: Vec3, b: Vec3, zone: Zone| {
        let seg = LineSegment::new(a, b);
        (k, seg, PreparedSegment::new(&seg), zone)
    };
    let (wrist, tip) = if len > d {
        let split = tool.b - wt * (d / len);
        (Some(part(2, tool.a, split, Zone::Wrist)), part(2, split, tool.b, Zone::ToolTip))
    } else {
        (None, part(2, tool.a, tool.b, Zone::ToolTip))
    };
    [
        Some(part(0, caps[0].a, caps[0].b, Zone::Elbow)),
        Some(part(1, caps[1].a, caps[1].b, Zone::Elbow)),
        wrist,
        Some(tip),
    ]
}

/// The nearest pair between `seg` and a feature, with the feature's own
/// radius (bars, other capsules). `Err(lower)` when it cannot be within
/// `threshold` (surface distance; the caller passes the feature's best so
/// far when that is smaller): `lower` bounds the surface distance from
/// below (the bounding-sphere bound, or the threshold itself when an exact
/// search stopped at it), or is −∞ for the paper's face test when the face
/// does not apply. `near`: a mesh's near set for this segment, carried.
/// `prepared` is `seg` prepared ([`PreparedSegment`]), for the edges and
/// other arms' links.
#[allow(clippy::too_many_arguments)]
fn nearest(
    db: &Database,
    face_method: FaceMethod,
    shape: &FeatureShape,
    seg: &LineSegment,
    prepared: &PreparedSegment,
    r: f64,
    threshold: f64,
    center: &Vec3,
    bound: f64,
    own: Option<(usize, &[crate::kinematics::Capsule; 3])>,
    near: Option<&mut NearSet>,
) -> Result<(Closest, f64), f64> {
    let cutoff = threshold + r;
    // The bounding sphere's bound on the surface distance, when it rules
    // the feature out.
    let culled = |extra: f64| {
        let lower = sphere_lower_bound(seg, center, bound);
        if lower > cutoff + extra { Err(lower - r - extra) } else { Ok(()) }
    };
    match shape {
        FeatureShape::Edge { segment, radius } => {
            culled(*radius)?;
            Ok((prepared_segment_segment(prepared, &PreparedSegment::new(segment)), *radius))
        }
        FeatureShape::Face(poly) => {
            culled(0.0)?;
            match face_method {
                FaceMethod::Exact => Ok((segment_polygon(seg, poly), 0.0)),
                FaceMethod::PaperEndpoint => {
                    paper_endpoint_projection(seg, poly).map(|c| (c, 0.0)).ok_or(f64::NEG_INFINITY)
                }
            }
        }
        FeatureShape::Polyhedron(p) => {
            culled(0.0)?;
            let c = segment_polyhedron_within(seg, p, cutoff);
            if c.distance.is_finite() { Ok((c, 0.0)) } else { Err(threshold) }
        }
        FeatureShape::Sphere(s) => culled(0.0).map(|()| (segment_sphere(seg, s), 0.0)),
        FeatureShape::Box(b) => culled(0.0).map(|()| (segment_box(seg, b), 0.0)),
        FeatureShape::Mesh(m) => {
            culled(0.0)?;
            let c = match near {
                Some(set) => m.segment_distance_near(seg, cutoff, set),
                None => m.segment_distance(seg, cutoff),
            };
            if c.distance.is_finite() { Ok((c, 0.0)) } else { Err(threshold) }
        }
        FeatureShape::Wall { bounds, wall } => Ok((bounds.wall(seg, *wall), 0.0)),
        FeatureShape::Cloud { slot } => {
            let mut unhinted = u32::MAX;
            cloud_nearest(db, *slot, seg, r, threshold, &mut unhinted)
        }
        FeatureShape::Sensed { slot } => match db.sensed.get(*slot) {
            Some(b) if b.present => {
                Ok((segment_sphere(seg, &Sphere { center: b.center, radius: b.radius }), 0.0))
            }
            _ => Err(f64::INFINITY),
        },
        FeatureShape::ArmLink { arm, segment } => {
            let o = &db.arms[*arm];
            // The querying arm's own links are where its query puts them.
            let cap = match own {
                Some((a, caps)) if a == *arm => caps[*segment as usize],
                _ => o.pose.capsule(*segment, &o.model),
            };
            let other = PreparedSegment::new(&LineSegment::new(cap.a, cap.b));
            Ok((prepared_segment_segment(prepared, &other), cap.radius))
        }
    }
}

/// [`nearest`] for point cloud `slot`, its search started from point
/// `hint` and leaving there the point found (`PointCloud::nearest_hinted`):
/// the nearest point within `threshold` of the capsule of radius `r`
/// about `seg`, and the cloud's point radius; `Err` as [`nearest`]'s.
fn cloud_nearest(
    db: &Database,
    slot: usize,
    seg: &LineSegment,
    r: f64,
    threshold: f64,
    hint: &mut u32,
) -> Result<(Closest, f64), f64> {
    let Some(c) = db.clouds.get(slot) else { return Err(f64::INFINITY) };
    let extra = c.camera.point_radius;
    c.cloud.nearest_hinted(seg, threshold + r + extra, hint).map(|n| (n, extra)).ok_or(threshold)
}

/// The surface distance between object `object` and a ball of `radius` at
/// `p` (m; negative when they overlap; +∞ for an object without features):
/// every feature measured exactly (faces too, whatever the database's face
/// method), other arms where the database last put them. For plots and
/// tests, not the servo cycle: nothing is culled.
pub fn point_distance(db: &Database, object: usize, p: &Vec3, radius: f64) -> f64 {
    let Some(o) = db.objects.get(object) else { return f64::INFINITY };
    let seg = LineSegment::new(*p, *p);
    let prepared = PreparedSegment::new(&seg);
    let mut d = f64::INFINITY;
    for f in o.features.clone() {
        let feat = &db.features[f];
        let near = nearest(
            db,
            FaceMethod::Exact,
            &feat.shape,
            &seg,
            &prepared,
            radius,
            f64::INFINITY,
            &feat.center,
            f64::INFINITY,
            None,
            None,
        );
        if let Ok((c, r)) = near {
            d = d.min(c.distance - r - radius);
        }
    }
    d
}

/// The clearance margins of one arm configuration, for the hard guard
/// ([`crate::guard`]): per segment (upper arm, forearm, tool), the least
/// `d − floor(object)` over the features in that segment's obstacle list,
/// with `d` the exact surface distance (faces always exact, whatever the
/// database's face method). Self pairs (the tool link against its own
/// upper arm) are kept apart in `self_pair`, since both sides move;
/// other arms' links in `moving` per segment, since they move on their own.
/// A margin above `horizon` is reported as `horizon` (a lower bound).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// Per segment (upper arm, forearm, tool): the least margin to static obstacles (m).
    pub segment: [f64; 3],
    /// Per segment: the least margin to other arms' links (m).
    pub moving: [f64; 3],
    /// The tool link against its own upper arm (m).
    pub self_pair: f64,
    /// The object each margin is to, by pair kind: `segment` 0–2, `moving`
    /// 3–5, `self_pair` 6 (index into the database's objects; `u32::MAX`
    /// where nothing is within the horizon).
    pub object: [u32; 7],
    /// Where along each pair kind's arm capsule (0 at its proximal end, 1
    /// at its distal end) the nearest point lies, and the unit normal from
    /// the obstacle to it (zero where they touch or nothing is near): the
    /// margin's gradient over the joints is nᵀ·J_p there.
    pub witness: [(f64, Vec3); 7],
}

impl Margins {
    /// Everything at the horizon.
    pub fn far(horizon: f64) -> Self {
        Margins {
            segment: [horizon; 3],
            moving: [horizon; 3],
            self_pair: horizon,
            object: [u32::MAX; 7],
            witness: [(0.0, Vec3::zeros()); 7],
        }
    }

    /// The pair kind (0–6, as [`Margins::object`]) with the least margin,
    /// other arms' links taken `moving` nearer, and that margin.
    pub fn least(&self, moving: f64) -> (usize, f64) {
        let v = [
            self.segment[0],
            self.segment[1],
            self.segment[2],
            self.moving[0] - moving,
            self.moving[1] - moving,
            self.moving[2] - moving,
            self.self_pair,
        ];
        let mut best = (0, v[0]);
        for (i, x) in v.iter().enumerate().skip(1) {
            if *x < best.1 {
                best = (i, *x);
            }
        }
        best
    }
}

/// [`Margins`] of `arm` with its capsules at `caps` (which need not be
/// the pose the database holds), each object's floor from `floors`
/// (indexed by object). Allocation-free.
pub fn margins(
    db: &Database,
    arm: usize,
    caps: &[crate::kinematics::Capsule; 3],
    floors: &[f64],
    horizon: f64,
) -> Margins {
    margins_hinted(db, arm, caps, floors, horizon, &mut [])
}

/// [`margins`], with each point cloud's search started from the point
/// `hints[slot][capsule]` found last (and left at the one found now;
/// slots beyond `hints` go unhinted): the same answer, faster.
pub fn margins_hinted(
    db: &Database,
    arm: usize,
    caps: &[crate::kinematics::Capsule; 3],
    floors: &[f64],
    horizon: f64,
    hints: &mut [[u32; 3]],
) -> Margins {
    let mut m = Margins::far(horizon);
    let Some(lists) = db.lists.get(arm) else { return m };
    let segs = caps.map(|c| LineSegment::new(c.a, c.b));
    let prepared = segs.map(|s| PreparedSegment::new(&s));
    for &(f, mask) in &lists.features {
        let feat = &db.features[f as usize];
        let floor = floors.get(feat.object).copied().unwrap_or(0.0);
        // Other arms' links and sensed obstacles move on their own.
        let (own, other) = match feat.shape {
            FeatureShape::ArmLink { arm: a, .. } => (a == arm, a != arm),
            FeatureShape::Sensed { .. } | FeatureShape::Cloud { .. } => (false, true),
            _ => (false, false),
        };
        for (k, cap) in caps.iter().enumerate() {
            if mask & (1 << k) == 0 {
                continue;
            }
            let (slot, which) = if own {
                (&mut m.self_pair, 6)
            } else if other {
                (&mut m.moving[k], 3 + k)
            } else {
                (&mut m.segment[k], k)
            };
            // Only a margin below the best so far matters.
            let limit = *slot + floor;
            let hint = match feat.shape {
                FeatureShape::Cloud { slot } => hints.get_mut(slot).map(|h| (slot, &mut h[k])),
                _ => None,
            };
            let found = match hint {
                Some((cs, h)) => cloud_nearest(db, cs, &segs[k], cap.radius, limit, h),
                None => nearest(
                    db,
                    FaceMethod::Exact,
                    &feat.shape,
                    &segs[k],
                    &prepared[k],
                    cap.radius,
                    limit,
                    &feat.center,
                    feat.radius,
                    Some((arm, caps)),
                    None,
                ),
            };
            let Ok((c, extra)) = found else { continue };
            let d = c.distance - cap.radius - extra;
            let margin = d - floor;
            if margin < *slot {
                *slot = margin;
                m.object[which] = u32::try_from(feat.object).unwrap_or(u32::MAX);
                let n = c.on_segment - c.on_obstacle;
                let len = n.norm();
                m.witness[which] = (c.s, if len > 0.0 { n / len } else { Vec3::zeros() });
            }
        }
    }
    m
}
