//! The collision detection database: arms, objects, features and the
//! per-segment obstacle lists (see the module docs of [`super`]).

use super::Category;
use crate::geometry::LineSegment;
use crate::geometry::bounding_box::HollowBox;
use crate::geometry::mesh::TriangleMesh;
use crate::geometry::obb::Obb;
use crate::geometry::polygon::ConvexPolygon;
use crate::geometry::polyhedron::ConvexPolyhedron;
use crate::geometry::segment::point_segment;
use crate::geometry::sphere::Sphere;
use crate::kinematics::{ArmPose, Segment, forward};
use crate::model::{ArmModel, JointLimitError, LinkPoint};
use crate::{JointVector, Vec3};
use nalgebra::Isometry3;

/// How link–face distances are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FaceMethod {
    /// The exact segment–polygon distance (default).
    #[default]
    Exact,
    /// The paper's: only the distal end point, projected on the face plane,
    /// the face ignored when the projection falls outside (docs/method.md §8).
    PaperEndpoint,
}

/// Which obstacles each zone sees (docs/method.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ZoneRule {
    /// Each zone's nearest obstacle is the one nearest to that zone's part
    /// of the arm (tool tip: W–T within D of T; wrist: the rest of W–T;
    /// elbow: S–E and E–W), so one obstacle can be in two zones at once
    /// and a zone's distance changes continuously as the arm moves
    /// (default; see `docs/avoidance.md`).
    #[default]
    Portions,
    /// The paper's: an obstacle belongs only to the zone where its nearest
    /// point on the arm lies, so it jumps between zones as that point
    /// crosses D or W.
    NearestPoint,
}

/// A primitive of the database.
#[derive(Debug, Clone, PartialEq)]
pub enum FeatureShape {
    /// An edge (vertex pair); a non-zero radius makes it a bar.
    Edge {
        /// The edge's axis.
        segment: LineSegment,
        /// Its radius (m; 0 for a plain edge).
        radius: f64,
    },
    /// A convex planar face.
    Face(ConvexPolygon),
    /// A convex polyhedron (a solid).
    Polyhedron(ConvexPolyhedron),
    /// A ball.
    Sphere(Sphere),
    /// An oriented box (a solid).
    Box(Obb),
    /// A triangle mesh (its surface), searched through its BVH.
    Mesh(TriangleMesh),
    /// One of the six walls of the hollow bounding box (0..6: x_min, x_max, y_min, …).
    Wall {
        /// The box the arm must stay inside.
        bounds: HollowBox,
        /// Which wall (0..6).
        wall: usize,
    },
    /// A sensed obstacle: the ball a proximity sensor's last reading
    /// proves ([`Database::sensed`], `crate::sensing`); it moves from
    /// reading to reading, so no bound is carried for it.
    Sensed {
        /// Its slot in [`Database::sensed`].
        slot: usize,
    },
    /// A sensed point cloud (a depth camera's, [`Database::clouds`]): its
    /// points grown by the camera's point radius; replaced frame by frame,
    /// so no bound is carried for it.
    Cloud {
        /// Its slot in [`Database::clouds`].
        slot: usize,
    },
    /// An arm's segment capsule, following that arm's joint state.
    ArmLink {
        /// The arm's index in [`Database::arms`].
        arm: usize,
        /// Which of its segments.
        segment: Segment,
    },
}

/// A feature and its bounding sphere (static features; arm links are
/// bounded by their arm's reach).
#[derive(Debug, Clone, PartialEq)]
pub struct Feature {
    /// The object it belongs to (index into [`Database::objects`]).
    pub object: usize,
    /// Its geometry.
    pub shape: FeatureShape,
    /// Centre of its bounding sphere (world).
    pub center: Vec3,
    /// Radius of its bounding sphere (m).
    pub radius: f64,
}

/// An obstacle: a name, a category and its stand-off distance d_r.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// The name the scene gave it (unique).
    pub name: String,
    /// What kind of obstacle it is (zone rules and reports use it).
    pub category: Category,
    /// d_r (m).
    pub stand_off: f64,
    /// Its features: a range of [`Database::features`].
    pub features: std::ops::Range<usize>,
    /// For arm-link objects: the arm they belong to.
    pub arm: Option<usize>,
}

/// An arm in the scene and its current state.
#[derive(Debug, Clone)]
pub struct ArmInstance {
    /// The name the scene gave it (unique).
    pub name: String,
    /// Its kinematic model.
    pub model: ArmModel,
    /// Where its base sits in the world.
    pub base: Isometry3<f64>,
    /// Its current joints and the points S, E, W, T.
    pub pose: ArmPose,
    /// The world shoulder point S (fixed: it rides on the base).
    pub shoulder: Vec3,
    /// Per segment (upper arm, forearm, tool): the radius of a ball about S
    /// that holds the capsule in every configuration.
    pub reach: [f64; 3],
}

/// One arm's obstacle lists.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObstacleLists {
    /// Per segment (upper arm, forearm, tool): the features it can reach.
    pub per_segment: [Vec<u32>; 3],
    /// The union: each feature once, with a bit mask of the segments (bit i ↔ `Segment::ALL[i]`).
    pub features: Vec<(u32, u8)>,
    /// Segments whose list the scene set by hand.
    pub overridden: [bool; 3],
}

/// Why the database refused something.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatabaseError {
    /// A distance (named) that is negative, NaN or infinite.
    #[error("`{0}`: must be a finite number ≥ 0")]
    BadDistance(&'static str),
    /// An object whose stand-off d_r exceeds the detection threshold.
    #[error(
        "object `{object}`: stand-off distance {stand_off} m is beyond the detection threshold {threshold} m (it could never act)"
    )]
    StandOffBeyondThreshold {
        /// The object's name.
        object: String,
        /// Its d_r (m).
        stand_off: f64,
        /// The database's threshold (m).
        threshold: f64,
    },
    /// An object whose geometry cannot be used.
    #[error("object `{object}`: {reason}")]
    BadObject {
        /// The object's name.
        object: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Two objects or arms of one name.
    #[error("the name `{0}` is used twice")]
    DuplicateName(String),
    /// A name that no object has.
    #[error("unknown object `{name}`: the scene's objects are {known}")]
    UnknownObject {
        /// The name asked for.
        name: String,
        /// The names there are, comma-separated.
        known: String,
    },
    /// A name that no arm has.
    #[error("unknown arm `{name}`: the scene's arms are {known}")]
    UnknownArm {
        /// The name asked for.
        name: String,
        /// The names there are, comma-separated.
        known: String,
    },
    /// Joint values the arm's model refuses.
    #[error("arm `{arm}`: {source}")]
    Joints {
        /// The arm's name.
        arm: String,
        /// Which joint, and why.
        #[source]
        source: JointLimitError,
    },
}

/// The collision detection database.
#[derive(Debug, Clone)]
pub struct Database {
    /// The arms, in the order they were added.
    pub arms: Vec<ArmInstance>,
    /// The obstacles, including each arm's links as an object.
    pub objects: Vec<Object>,
    /// Every primitive of every object.
    pub features: Vec<Feature>,
    /// Per arm.
    pub lists: Vec<ObstacleLists>,
    /// D: the tool-tip zone reaches this far from T along W–T (m).
    pub tool_zone: f64,
    /// Detection threshold (m): obstacles farther than this are not reported.
    pub threshold: f64,
    /// Default stand-off distance d_r (m).
    pub stand_off: f64,
    /// How faces are measured (the paper's vertex/edge/face method or the exact one).
    pub face_method: FaceMethod,
    /// How a proximity is assigned to a zone.
    pub zone_rule: ZoneRule,
    /// How many distinct obstacles each zone reports, nearest first
    /// (1..=[`super::OBJECTS_PER_ZONE`]; 1 is the paper's "the nearest
    /// obstacle in each zone"; the default, 3, lets a zone answer every
    /// face of a corner at once: docs/avoidance.md § Corners).
    pub objects_per_zone: usize,
    /// The proximity sensors on the arms (`crate::sensing`).
    pub sensors: Vec<crate::sensing::ProximitySensor>,
    /// The sensed obstacles, by slot: what each sensor's last reading
    /// proves ([`Database::set_sensed`]).
    pub sensed: Vec<crate::sensing::SensedBall>,
    /// The depth cameras' clouds, by slot (`crate::sensing`, [`Database::swap_cloud`]).
    pub clouds: Vec<crate::sensing::SensedCloud>,
    /// Bumped by [`Database::set_sensed`] whenever a sensed obstacle changes.
    sensed_revision: u64,
    /// Bumped by every method that changes objects, features or lists, so
    /// that a [`super::Detector`] knows its bounds from earlier cycles no
    /// longer hold ([`Database::revision`]).
    revision: u64,
}

/// Obstacle lists hold feature indices as `u32`; [`Database::add_object`]
/// refuses an object that would take the database past this many features
/// (arm links add 3 per arm, far below the margin left).
pub const MAX_FEATURES: usize = u32::MAX as usize - 1024;

/// A feature index as stored in the obstacle lists (below [`MAX_FEATURES`]).
fn feature_id(f: usize) -> u32 {
    u32::try_from(f).unwrap_or(u32::MAX)
}

fn nonneg(name: &'static str, x: f64) -> Result<f64, DatabaseError> {
    if x.is_finite() && x >= 0.0 { Ok(x) } else { Err(DatabaseError::BadDistance(name)) }
}

/// Reach bound R(X) of a point fixed in link `p.link` (see the module docs).
fn reach_of(model: &ArmModel, p: &LinkPoint, s_home: &Vec3) -> f64 {
    if p.link == 0 {
        return (p.home - s_home).norm();
    }
    let c = &model.axis_points;
    let mut r = (c[0] - s_home).norm();
    for i in 0..p.link - 1 {
        r += (c[i + 1] - c[i]).norm();
    }
    r + (p.home - c[p.link - 1]).norm()
}

impl Database {
    /// Set the zone rule and, with it, how many obstacles a zone answers:
    /// the paper's rule keeps the paper's one nearest obstacle per zone,
    /// ours [`super::OBJECTS_PER_ZONE`] (docs/avoidance.md § Corners).
    pub fn set_zone_rule(&mut self, rule: ZoneRule) {
        self.zone_rule = rule;
        self.objects_per_zone = match rule {
            ZoneRule::Portions => super::OBJECTS_PER_ZONE,
            ZoneRule::NearestPoint => 1,
        };
    }

    /// An empty database with D, the threshold and the default d_r (m); refuses negative or non-finite ones.
    pub fn new(tool_zone: f64, threshold: f64, stand_off: f64) -> Result<Self, DatabaseError> {
        let db = Database {
            arms: Vec::new(),
            objects: Vec::new(),
            features: Vec::new(),
            lists: Vec::new(),
            tool_zone: nonneg("tool_zone", tool_zone)?,
            threshold: nonneg("detection_threshold", threshold)?,
            stand_off: nonneg("stand_off", stand_off)?,
            face_method: FaceMethod::Exact,
            zone_rule: ZoneRule::Portions,
            objects_per_zone: super::OBJECTS_PER_ZONE,
            sensors: Vec::new(),
            sensed: Vec::new(),
            clouds: Vec::new(),
            sensed_revision: 0,
            revision: 0,
        };
        if db.stand_off > db.threshold {
            return Err(DatabaseError::StandOffBeyondThreshold {
                object: "(default)".into(),
                stand_off: db.stand_off,
                threshold: db.threshold,
            });
        }
        Ok(db)
    }

    fn check_name(&self, name: &str) -> Result<(), DatabaseError> {
        if self.objects.iter().any(|o| o.name == name) || self.arms.iter().any(|a| a.name == name) {
            return Err(DatabaseError::DuplicateName(name.to_owned()));
        }
        Ok(())
    }

    fn stand_off_for(&self, object: &str, d: Option<f64>) -> Result<f64, DatabaseError> {
        let d = match d {
            Some(d) => nonneg("stand_off", d)?,
            None => self.stand_off,
        };
        if d > self.threshold {
            return Err(DatabaseError::StandOffBeyondThreshold {
                object: object.to_owned(),
                stand_off: d,
                threshold: self.threshold,
            });
        }
        Ok(d)
    }

    /// Add an arm at `base` in configuration `q`; its three capsules become
    /// the object `NAME/links` (features upper arm, forearm, tool).
    pub fn add_arm(
        &mut self,
        name: &str,
        model: ArmModel,
        base: Isometry3<f64>,
        q: JointVector,
        stand_off: Option<f64>,
    ) -> Result<usize, DatabaseError> {
        self.revision += 1;
        self.check_name(name)?;
        model.check_joints(&q).map_err(|source| DatabaseError::Joints { arm: name.to_owned(), source })?;
        let pose = forward(&model, &base, &q);
        let s_home = model.shoulder.home;
        let rs = reach_of(&model, &model.shoulder, &s_home);
        let re = reach_of(&model, &model.elbow, &s_home);
        let rw = reach_of(&model, &model.wrist, &s_home);
        let t_link = LinkPoint { link: crate::N_JOINTS, home: model.tool_home.translation.vector };
        let rt = reach_of(&model, &t_link, &s_home);
        let reach = [
            rs.max(re) + model.radii.upper_arm,
            re.max(rw) + model.radii.forearm,
            rw.max(rt) + model.radii.tool,
        ];
        let arm = self.arms.len();
        self.arms.push(ArmInstance { name: name.to_owned(), model, base, pose, shoulder: pose.s, reach });
        let links = format!("{name}/links");
        let d = self.stand_off_for(&links, stand_off)?;
        let first = self.features.len();
        for (k, seg) in Segment::ALL.into_iter().enumerate() {
            self.features.push(Feature {
                object: self.objects.len(),
                shape: FeatureShape::ArmLink { arm, segment: seg },
                center: pose.s,
                radius: reach[k],
            });
        }
        self.objects.push(Object {
            name: links,
            category: Category::ArmArm,
            stand_off: d,
            features: first..self.features.len(),
            arm: Some(arm),
        });
        Ok(arm)
    }

    /// Add a static object made of `shapes`.
    pub fn add_object(
        &mut self,
        name: &str,
        category: Category,
        stand_off: Option<f64>,
        shapes: Vec<FeatureShape>,
    ) -> Result<usize, DatabaseError> {
        self.revision += 1;
        self.check_name(name)?;
        if shapes.is_empty() {
            return Err(DatabaseError::BadObject { object: name.into(), reason: "has no features".into() });
        }
        if self.features.len() + shapes.len() > MAX_FEATURES {
            return Err(DatabaseError::BadObject {
                object: name.into(),
                reason: format!("the database would hold more than {MAX_FEATURES} features"),
            });
        }
        let d = self.stand_off_for(name, stand_off)?;
        let id = self.objects.len();
        let first = self.features.len();
        for shape in shapes {
            let (center, radius) = bounding_sphere(&shape);
            let finite = center.iter().all(|x| x.is_finite()) && radius.is_finite();
            if !finite
                && !matches!(
                    shape,
                    FeatureShape::Wall { .. } | FeatureShape::Sensed { .. } | FeatureShape::Cloud { .. }
                )
            {
                return Err(DatabaseError::BadObject {
                    object: name.into(),
                    reason: "non-finite geometry".into(),
                });
            }
            self.features.push(Feature { object: id, shape, center, radius });
        }
        self.objects.push(Object {
            name: name.to_owned(),
            category,
            stand_off: d,
            features: first..self.features.len(),
            arm: None,
        });
        Ok(id)
    }

    /// Declare a proximity sensor on arm `arm` ([`crate::sensing`]): its
    /// readings become the object `sensed/NAME` (category
    /// [`Category::Sensor`]) of stand-off `stand_off` (the default d_r if
    /// `None`). Returns the sensor's index. Call before
    /// [`Database::build_lists`].
    #[allow(clippy::too_many_arguments)]
    pub fn add_sensor(
        &mut self,
        name: &str,
        arm: usize,
        mount: &crate::sensing::Mount,
        half_angle: f64,
        range: (f64, f64),
        rate: f64,
        noise: f64,
        stand_off: Option<f64>,
    ) -> Result<usize, DatabaseError> {
        let bad = |reason: String| DatabaseError::BadObject { object: format!("sensed/{name}"), reason };
        if self.sensors.iter().any(|s| s.name == name) {
            return Err(DatabaseError::DuplicateName(name.to_owned()));
        }
        let a = self.arms.get(arm).ok_or_else(|| bad(format!("no arm {arm}")))?;
        if !(half_angle.is_finite() && half_angle > 0.0 && half_angle <= std::f64::consts::FRAC_PI_4) {
            return Err(bad(format!("half_angle {half_angle} rad must be in (0, π/4]")));
        }
        let (min_range, max_range) = range;
        if !(min_range.is_finite() && max_range.is_finite() && 0.0 <= min_range && min_range < max_range) {
            return Err(bad(format!("range [{min_range}, {max_range}] m must be finite with 0 ≤ min < max")));
        }
        if !(rate.is_finite() && rate > 0.0 && rate <= 10_000.0) {
            return Err(bad(format!("rate {rate} Hz must be in (0, 10000]")));
        }
        if !(noise.is_finite() && noise >= 0.0) {
            return Err(bad(format!("noise {noise} m must be finite and ≥ 0")));
        }
        let (link, origin, direction) =
            crate::sensing::place(mount, &a.pose, &a.model).map_err(|e| bad(e.to_string()))?;
        let slot = self.sensed.len();
        let object = self.add_object(
            &format!("sensed/{name}"),
            Category::Sensor,
            stand_off,
            vec![FeatureShape::Sensed { slot }],
        )?;
        self.sensed.push(crate::sensing::SensedBall::default());
        self.sensors.push(crate::sensing::ProximitySensor {
            name: name.to_owned(),
            arm,
            link,
            origin,
            direction,
            half_angle,
            min_range,
            max_range,
            rate,
            noise,
            object,
            slot,
        });
        Ok(self.sensors.len() - 1)
    }

    /// Set sensed obstacle `slot` (allocation-free; no revision bump: no
    /// detector carries a bound for a sensed obstacle). A ball that is not
    /// finite is held as absent.
    pub fn set_sensed(&mut self, slot: usize, ball: crate::sensing::SensedBall) {
        let ok = ball.center.iter().all(|x| x.is_finite()) && ball.radius.is_finite() && ball.radius >= 0.0;
        if let Some(s) = self.sensed.get_mut(slot) {
            let new = if ok { ball } else { crate::sensing::SensedBall::default() };
            if *s != new {
                *s = new;
                self.sensed_revision += 1;
            }
        }
    }

    /// Declare a depth camera (docs/sensing.md § Point clouds): its clouds
    /// become the object `cloud/NAME` of stand-off `stand_off`, each point
    /// grown by `point_radius` (m). Returns its slot.
    pub fn add_camera(
        &mut self,
        camera: crate::sensing::Camera,
        stand_off: Option<f64>,
    ) -> Result<usize, DatabaseError> {
        let bad =
            |reason: String| DatabaseError::BadObject { object: format!("cloud/{}", camera.name), reason };
        if self.clouds.iter().any(|c| c.camera.name == camera.name) {
            return Err(DatabaseError::DuplicateName(camera.name));
        }
        if !(camera.point_radius.is_finite() && (0.0..=0.1).contains(&camera.point_radius)) {
            return Err(bad(format!("point_radius {} m must be within [0, 0.1]", camera.point_radius)));
        }
        if !(camera.max_age.is_finite() && camera.max_age > 0.0 && camera.max_age <= 10.0) {
            return Err(bad(format!("max_age {} s must be within (0, 10]", camera.max_age)));
        }
        let slot = self.clouds.len();
        let object = self.add_object(
            &format!("cloud/{}", camera.name),
            Category::Sensor,
            stand_off,
            vec![FeatureShape::Cloud { slot }],
        )?;
        self.clouds.push(crate::sensing::SensedCloud {
            camera,
            object,
            cloud: crate::geometry::cloud::PointCloud::new(),
            arrived: None,
            stamp: None,
        });
        Ok(slot)
    }

    /// Put `cloud` (built off the servo thread) in slot `slot`, arrived at
    /// `t` (the cycle's clock) with the sender's stamp `stamp`; the cloud
    /// it replaces is handed back in `cloud`, for the builder to reuse (no
    /// allocation or freeing here). False (nothing changed) for a slot that
    /// is not there.
    pub fn swap_cloud(
        &mut self,
        slot: usize,
        cloud: &mut crate::geometry::cloud::PointCloud,
        t: f64,
        stamp: i64,
    ) -> bool {
        let Some(c) = self.clouds.get_mut(slot) else { return false };
        std::mem::swap(&mut c.cloud, cloud);
        c.arrived = Some(t);
        c.stamp = Some(stamp);
        self.sensed_revision += 1;
        true
    }

    /// How many times a sensed obstacle has changed ([`Database::set_sensed`]):
    /// margins measured before are stale.
    pub fn sensed_revision(&self) -> u64 {
        self.sensed_revision
    }

    /// The hollow bounding box: an object `bounding_box` of six walls.
    pub fn set_bounding_box(
        &mut self,
        bounds: HollowBox,
        stand_off: Option<f64>,
    ) -> Result<usize, DatabaseError> {
        self.revision += 1;
        for k in 0..3 {
            if !(bounds.min[k].is_finite() && bounds.max[k].is_finite() && bounds.min[k] < bounds.max[k]) {
                return Err(DatabaseError::BadObject {
                    object: "bounding_box".into(),
                    reason: format!("limit {} must be finite with min < max", ["x", "y", "z"][k]),
                });
            }
        }
        let walls = (0..6).map(|wall| FeatureShape::Wall { bounds, wall }).collect();
        self.add_object("bounding_box", Category::ArmBoundingBox, stand_off, walls)
    }

    /// Build every arm's obstacle lists from reach (segments whose list was
    /// set by hand keep it).
    pub fn build_lists(&mut self) {
        self.revision += 1;
        let n = self.arms.len();
        self.lists.resize_with(n, ObstacleLists::default);
        for arm in 0..n {
            for k in 0..3 {
                if self.lists[arm].overridden[k] {
                    continue;
                }
                let list =
                    (0..self.features.len()).filter(|&f| self.reachable(arm, k, f)).map(feature_id).collect();
                self.lists[arm].per_segment[k] = list;
            }
            self.rebuild_union(arm);
        }
    }

    fn rebuild_union(&mut self, arm: usize) {
        let lists = &mut self.lists[arm];
        let mut union: Vec<(u32, u8)> = Vec::new();
        for (k, list) in lists.per_segment.iter().enumerate() {
            for &f in list {
                match union.iter_mut().find(|(g, _)| *g == f) {
                    Some((_, m)) => *m |= 1 << k,
                    None => union.push((f, 1 << k)),
                }
            }
        }
        union.sort_unstable_by_key(|(f, _)| *f);
        lists.features = union;
    }

    /// Whether segment `k` of `arm` can come within the threshold of feature `f`.
    pub fn reachable(&self, arm: usize, k: usize, f: usize) -> bool {
        let a = &self.arms[arm];
        let feat = &self.features[f];
        let reach = a.reach[k];
        match &feat.shape {
            FeatureShape::ArmLink { arm: other, segment } => {
                if *other == arm {
                    // Only the tool link against its own upper arm: the other pairs share a joint.
                    return Segment::ALL[k] == Segment::Tool && *segment == Segment::UpperArm;
                }
                let o = &self.arms[*other];
                let j = Segment::ALL.iter().position(|s| s == segment).unwrap_or(0);
                (a.shoulder - o.shoulder).norm() - reach - o.reach[j] <= self.threshold
            }
            FeatureShape::Wall { bounds, wall } => {
                let axis = wall / 2;
                let gap = if wall % 2 == 1 {
                    bounds.max[axis] - a.shoulder[axis]
                } else {
                    a.shoulder[axis] - bounds.min[axis]
                };
                gap - reach <= self.threshold
            }
            _ => (feat.center - a.shoulder).norm() - feat.radius - reach <= self.threshold,
        }
    }

    /// Replace the obstacle list of one segment by hand: every feature of
    /// the named objects.
    pub fn override_list(
        &mut self,
        arm: &str,
        segment: Segment,
        objects: &[String],
    ) -> Result<(), DatabaseError> {
        self.revision += 1;
        let a = self.arm_index(arm)?;
        self.lists.resize_with(self.arms.len(), ObstacleLists::default);
        let mut list = Vec::new();
        for name in objects {
            let o = self.objects.iter().find(|o| &o.name == name).ok_or_else(|| {
                DatabaseError::UnknownObject { name: name.clone(), known: self.object_names() }
            })?;
            for f in o.features.clone() {
                let self_link =
                    matches!(self.features[f].shape, FeatureShape::ArmLink { arm: x, .. } if x == a);
                if !self_link
                    || (segment == Segment::Tool
                        && matches!(
                            self.features[f].shape,
                            FeatureShape::ArmLink { segment: Segment::UpperArm, .. }
                        ))
                {
                    list.push(feature_id(f));
                }
            }
        }
        let k = Segment::ALL.iter().position(|s| *s == segment).unwrap_or(0);
        self.lists[a].per_segment[k] = list;
        self.lists[a].overridden[k] = true;
        self.rebuild_union(a);
        Ok(())
    }

    /// The index of the arm named `name`.
    pub fn arm_index(&self, name: &str) -> Result<usize, DatabaseError> {
        self.arms
            .iter()
            .position(|a| a.name == name)
            .ok_or_else(|| DatabaseError::UnknownArm { name: name.to_owned(), known: self.arm_names() })
    }

    /// The arms' names, comma-separated (for errors).
    fn arm_names(&self) -> String {
        let names: Vec<&str> = self.arms.iter().map(|a| a.name.as_str()).collect();
        if names.is_empty() { "none".into() } else { names.join(", ") }
    }

    /// The objects' names, comma-separated (for errors).
    fn object_names(&self) -> String {
        let names: Vec<&str> = self.objects.iter().map(|o| o.name.as_str()).collect();
        if names.is_empty() { "none".into() } else { names.join(", ") }
    }

    /// The index of the object named `name`, if there is one.
    pub fn object_index(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }

    /// How many times objects, features or obstacle lists have been
    /// changed through this database's methods. Edit those fields directly
    /// and a detector must be told ([`super::Detector::forget`]).
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// Move an arm (forward kinematics; allocation-free). Refuses non-finite
    /// or out-of-limit joints and leaves the arm where it was.
    pub fn set_joints(&mut self, arm: usize, q: &JointVector) -> Result<(), DatabaseError> {
        let a = &mut self.arms[arm];
        a.model.check_joints(q).map_err(|source| DatabaseError::Joints { arm: a.name.clone(), source })?;
        a.pose = forward(&a.model, &a.base, q);
        Ok(())
    }
}

/// A bounding sphere of a static feature (walls: the box's, unused).
fn bounding_sphere(shape: &FeatureShape) -> (Vec3, f64) {
    fn of_points<'a>(pts: impl Iterator<Item = &'a Vec3> + Clone) -> (Vec3, f64) {
        let n = pts.clone().count().max(1) as f64;
        let c = pts.clone().sum::<Vec3>() / n;
        let r = pts.map(|p| (p - c).norm()).fold(0.0, f64::max);
        (c, r)
    }
    match shape {
        FeatureShape::Edge { segment, radius } => {
            ((segment.a + segment.b) / 2.0, segment.length() / 2.0 + radius)
        }
        FeatureShape::Face(p) => of_points(p.vertices().iter()),
        FeatureShape::Polyhedron(p) => of_points(p.faces().iter().flat_map(|f| f.vertices().iter())),
        FeatureShape::Sphere(s) => (s.center, s.radius),
        FeatureShape::Box(b) => (b.center, b.half.norm()),
        FeatureShape::Mesh(m) => of_points(m.triangles().iter().flat_map(|t| t.vertices().iter())),
        FeatureShape::Wall { bounds, .. } => ((bounds.min + bounds.max) / 2.0, f64::INFINITY),
        FeatureShape::ArmLink { .. } | FeatureShape::Sensed { .. } | FeatureShape::Cloud { .. } => {
            (Vec3::zeros(), f64::INFINITY)
        }
    }
}

/// Lower bound of the distance from `seg` to anything in the sphere (c, r).
#[inline]
pub(crate) fn sphere_lower_bound(seg: &LineSegment, c: &Vec3, r: f64) -> f64 {
    point_segment(seg, c).distance - r
}
