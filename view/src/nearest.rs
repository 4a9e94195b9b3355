//! Each zone's nearest obstacle at any distance. The loop looks only within
//! the detection threshold (docs/method.md §6), so a zone it reports clear
//! has no line; the view asks this wider query for those zones, off the
//! servo thread, to draw the clear zone's line in green.

use crate::frame::{Frame, ZoneLine};
use controller::JointVector;
use controller::detection::{Database, Detector, Zone};

/// How far the wide query looks (m): farther than any shipped scene spans.
pub const WIDE: f64 = 100.0;

/// A copy of the loop's database with the threshold opened to [`WIDE`].
#[derive(Debug, Clone)]
pub struct Nearest {
    db: Database,
    detector: Detector,
}

impl Nearest {
    /// From the loop's database (its current joints, rules and stand-offs).
    pub fn new(db: &Database) -> Self {
        let mut db = db.clone();
        db.threshold = WIDE;
        db.build_lists();
        let detector = Detector::new(&db);
        Nearest { db, detector }
    }

    /// The database it queries.
    pub fn database(&self) -> &Database {
        &self.db
    }

    /// Each zone's nearest obstacle with the frame's joints: the loop's own
    /// line where it has one, else the wide query's. Joints a model refuses
    /// leave that arm where it was.
    pub fn zones(&mut self, f: &Frame) -> [Option<ZoneLine>; 3] {
        let n = f.arm_count.min(self.db.arms.len());
        for (i, q) in f.arms.iter().take(n).enumerate() {
            if self.db.arms[i].pose.q.as_slice() != q.as_slice() {
                let _ = self.db.set_joints(i, &JointVector::from(*q));
            }
        }
        if f.active >= self.db.arms.len() {
            return f.zones;
        }
        let report = self.detector.detect(&self.db, f.active);
        std::array::from_fn(|k| {
            f.zones[k].or_else(|| {
                report.zones.get(Zone::ALL[k]).map(|p| ZoneLine {
                    object: p.object,
                    obstacle_point: p.p.into(),
                    axis_point: p.q.into(),
                    link_radius: p.link_radius,
                    distance: p.distance,
                    stand_off: p.stand_off,
                })
            })
        })
    }
}
