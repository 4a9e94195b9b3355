//! Model-based obstacle detection (docs/method.md §8, §2): the collision detection
//! database and the per-cycle query that finds, for the active arm, the
//! nearest obstacle in each of the three zones (and the next nearest
//! distinct ones, for corners: [`Zones`]).
//!
//! ## The database
//! Obstacles are **objects** (a name, a category, a stand-off distance
//! d_r) made of **features**, the primitives the paper's database holds:
//! edges (vertex pairs, optionally with a radius: a bar), convex planar
//! faces, convex polyhedra, spheres, boxes, triangle meshes (with a BVH),
//! the six walls of the hollow bounding box, and the capsules of every
//! arm's three segments (other arms: manipulator–manipulator; the active
//! arm's own upper arm against its tool link: self-collision).
//!
//! ## Obstacle lists
//! Each arm segment has a list of the features it can reach, built at load
//! from a conservative reach bound: joint k's rotation preserves distances
//! from any point on its axis, so a point X fixed in link k stays within
//! `R(X) = |S − c₁| + Σᵢ₌₁^{k−1} |cᵢ − cᵢ₊₁| + |c_k − X|` of S for every q
//! (cᵢ the joint-axis points at q = 0; S is fixed in the base). A segment's
//! points stay within the larger of its end points' bounds. A feature
//! enters the list when its bounding sphere can come within the detection
//! threshold of that ball. Adjacent segments never collide with each other
//! (they share a joint), so the only self pair is tool link – upper arm.
//! A scene can replace any list by hand.
//!
//! ## A query (allocation-free)
//! For each feature in any of the active arm's lists, the nearest pair over
//! the segments whose lists hold it: Q on the arm segment's centre line,
//! P on the obstacle's surface, `d_m = |Q − P| − r_link` (surface to
//! surface; bounding-box walls are signed: negative beyond the wall).
//! Each zone watches a part of the arm (docs/method.md §2): the tool-tip zone the
//! last D of W–T, the wrist zone the rest of W–T, the elbow zone S–E and
//! E–W. Under [`ZoneRule::Portions`] (default) each zone keeps the feature
//! nearest to its own part, so one feature can be in two zones and a
//! zone's distance is continuous in the pose; under
//! [`ZoneRule::NearestPoint`] (the paper's) a feature belongs only to the
//! zone where its nearest Q lies, and jumps zone as Q crosses D or W (why
//! the default departs: `docs/avoidance.md`). Each zone keeps its nearest
//! feature **within the detection threshold**, and the nearest of each of
//! up to [`Database::objects_per_zone`] distinct objects (default 3; the
//! paper's is 1); every object within the threshold is listed too, once,
//! at its nearest.
//! Features whose bounding sphere is beyond the threshold are skipped, and
//! that cut-off is passed down to the mesh BVH.
//!
//! ## From cycle to cycle
//! A [`Detector`] carries a lower bound per list entry and arm portion from
//! one query to the next, lowered by how far the portion (and an arm link)
//! has moved since, and measures a pair again only when it could matter;
//! the report is the fresh query's ([`Detector`]'s docs, docs/performance.md).

mod database;
mod query;

pub use database::{
    ArmInstance, Database, DatabaseError, FaceMethod, Feature, FeatureShape, Object, ObstacleLists, ZoneRule,
};
pub use query::{
    DetectionReport, Detector, Margins, OBJECTS_PER_ZONE, Proximity, Zone, Zones, margins, margins_hinted,
    point_distance, same_obstacle,
};

/// What an obstacle is to the active arm (the paper's three categories,
/// plus self-collision and external sensors).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Category {
    /// Another arm's link.
    ArmArm,
    /// The vehicle or workspace structure.
    ArmVehicle,
    /// A wall of the hollow bounding box.
    ArmBoundingBox,
    /// The active arm's own upper arm, against its tool link.
    SelfCollision,
    /// A reading from an external proximity sensor.
    Sensor,
}

impl Category {
    /// The category's name in reports (as the paper's names them).
    pub fn name(self) -> &'static str {
        match self {
            Category::ArmArm => "manipulator-manipulator",
            Category::ArmVehicle => "manipulator-vehicle",
            Category::ArmBoundingBox => "manipulator-bounding-box",
            Category::SelfCollision => "self",
            Category::Sensor => "sensor",
        }
    }
}
