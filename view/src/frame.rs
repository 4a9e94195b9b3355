//! One cycle as the view sees it: plain `Copy` data, so the loop hands it
//! over by value (no allocation, no reference into the cycle).

use controller::Vec3;

/// Arms a frame carries joints for (the active arm and the others the scene
/// follows); further arms are not drawn.
pub const MAX_ARMS: usize = 4;

/// One zone's nearest obstacle as the loop's detection found it (docs/method.md §2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneLine {
    /// Index into the database's objects.
    pub object: usize,
    /// P: the nearest point on the obstacle's surface (world, m).
    pub obstacle_point: [f64; 3],
    /// Q: the nearest point on the arm segment's axis (world, m).
    pub axis_point: [f64; 3],
    /// The arm segment's radius (m): |Q − P| = distance + link_radius.
    pub link_radius: f64,
    /// d_m: surface-to-surface distance (m).
    pub distance: f64,
    /// The stand-off distance d_r in force for it (m).
    pub stand_off: f64,
}

impl ZoneLine {
    /// The nearest point on the arm's surface: Q moved its link radius
    /// toward P (Q itself when P is on the axis).
    pub fn surface_point(&self) -> [f64; 3] {
        let p = Vec3::from(self.obstacle_point);
        let q = Vec3::from(self.axis_point);
        let d = p - q;
        let n = d.norm();
        if n > 0.0 && n.is_finite() {
            (q + d * (self.link_radius.min(n) / n)).into()
        } else {
            self.axis_point
        }
    }
}

/// One cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// The cycle's time (s, the loop's clock).
    pub t: f64,
    /// Each arm's measured joints (rad), in the database's order.
    pub arms: [[f64; 7]; MAX_ARMS],
    /// How many of `arms` hold an arm.
    pub arm_count: usize,
    /// The active arm's index.
    pub active: usize,
    /// Per zone (tool tip, wrist, elbow): the loop's nearest obstacle within
    /// the threshold, if any.
    pub zones: [Option<ZoneLine>; 3],
    /// The detection threshold in force (m).
    pub threshold: f64,
    /// The reference task coordinates (x, y, z m; roll, pitch, yaw rad; φ
    /// rad), NaN when there is none.
    pub reference: [f64; 7],
    /// The commanded task coordinates (reference plus the perturbations).
    pub commanded: [f64; 7],
    /// The achieved task coordinates (from the measured joints).
    pub achieved: [f64; 7],
    /// Per zone: the spring and damper parts of the virtual force (m).
    pub spring: [f64; 3],
    /// Per zone: the damper part.
    pub damper: [f64; 3],
    /// Whether the hard guard cut this cycle's step.
    pub guard_acted: bool,
    /// Status received → command encoded (µs), NaN where not timed.
    pub compute_us: f64,
}

impl Default for Frame {
    fn default() -> Self {
        Frame {
            t: 0.0,
            arms: [[0.0; 7]; MAX_ARMS],
            arm_count: 0,
            active: 0,
            zones: [None; 3],
            threshold: 0.0,
            reference: [f64::NAN; 7],
            commanded: [f64::NAN; 7],
            achieved: [f64::NAN; 7],
            spring: [0.0; 3],
            damper: [0.0; 3],
            guard_acted: false,
            compute_us: f64::NAN,
        }
    }
}

impl Frame {
    /// The perturbations: commanded less reference, per task coordinate.
    pub fn perturbation(&self) -> [f64; 7] {
        std::array::from_fn(|i| self.commanded[i] - self.reference[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_surface_point_is_the_link_radius_from_the_axis_toward_the_obstacle() {
        let z = ZoneLine {
            object: 0,
            obstacle_point: [0.0, 0.3, 0.0],
            axis_point: [0.0, 0.0, 0.0],
            link_radius: 0.1,
            distance: 0.2,
            stand_off: 0.05,
        };
        let s = z.surface_point();
        assert!((s[1] - 0.1).abs() < 1e-15 && s[0] == 0.0 && s[2] == 0.0, "{s:?}");
        // Its length to P is the clearance.
        assert!(((z.obstacle_point[1] - s[1]) - z.distance).abs() < 1e-15);
        // P on the axis: Q itself.
        let on = ZoneLine { obstacle_point: [0.0; 3], ..z };
        assert_eq!(on.surface_point(), [0.0; 3]);
    }
}
