//! Link – hollow bounding box (docs/method.md §8): the arm works inside an
//! axis-aligned box of x, y, z limits; each of the six walls is an
//! obstacle. For a segment, distance to a wall is linear along it, so the
//! nearer end point is the nearest point: one subtraction per end point and
//! wall, and the nearest point on the wall is that end point with the
//! wall's coordinate substituted.
//!
//! Unlike the other queries, the distance here is **signed**: negative when
//! the end point is beyond the wall (outside the box).

use super::{Closest, LineSegment};
use crate::Vec3;

/// The six walls, in the order of [`HollowBox::wall`].
pub const WALL_NAMES: [&str; 6] = ["x_min", "x_max", "y_min", "y_max", "z_min", "z_max"];

/// An axis-aligned hollow box (the arm's allowed workspace).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HollowBox {
    /// The inner corner with the least coordinates (m).
    pub min: Vec3,
    /// The inner corner with the greatest coordinates (m).
    pub max: Vec3,
}

impl HollowBox {
    /// Nearest pair between `seg` and wall `w` (0..6, see [`WALL_NAMES`]).
    #[inline]
    pub fn wall(&self, seg: &LineSegment, w: usize) -> Closest {
        let axis = w / 2;
        let upper = w % 2 == 1;
        let limit = if upper { self.max[axis] } else { self.min[axis] };
        let gap = |p: &Vec3| if upper { limit - p[axis] } else { p[axis] - limit };
        let (ga, gb) = (gap(&seg.a), gap(&seg.b));
        let (s, p, g) = if gb < ga { (1.0, seg.b, gb) } else { (0.0, seg.a, ga) };
        let mut on_wall = p;
        on_wall[axis] = limit;
        Closest { distance: g, s, on_segment: p, on_obstacle: on_wall }
    }
}
