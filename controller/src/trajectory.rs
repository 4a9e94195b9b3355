//! Trapezoidal trajectories in one or several of the 7 task coordinates
//! (the paper's Test/Demo buttons, §4).
//!
//! One coordinate: accelerate at a to the cruise speed v, cruise, decelerate
//! at a. If the distance L is too short to reach v (L < v²/a) the profile is
//! triangular with peak speed √(aL). Several coordinates move together:
//! every coordinate finishes at the slowest one's minimum time T, each with
//! its own acceleration and the cruise speed that makes its duration T:
//! `v = (aT − √(a²T² − 4aL)) / 2`.
//!
//! The task coordinates are `[x, y, z, θx, θy, θz, φ]`: tool position (m),
//! a world rotation vector relative to the start orientation (rad) and the
//! arm angle (rad); see [`TaskTrajectory::rotation`].

use crate::{Vec3, so3};
use nalgebra::{Matrix3, SVector};

/// The 7 task coordinates.
pub type TaskVector = SVector<f64, 7>;

/// Why a profile cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// A speed or acceleration limit that is not a finite number > 0.
    #[error("coordinate {index}: {what} must be finite and > 0, got {value}")]
    Limit {
        /// The coordinate (0..7).
        index: usize,
        /// Which limit.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// A start or goal that is not finite.
    #[error("coordinate {index}: start and goal must be finite")]
    NotFinite {
        /// The coordinate (0..7).
        index: usize,
    },
}

/// A one-dimensional trapezoidal (or triangular) profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trapezoid {
    start: f64,
    dir: f64,
    length: f64,
    accel: f64,
    cruise: f64,
    t_accel: f64,
    duration: f64,
}

impl Trapezoid {
    /// The time-optimal profile from `start` to `goal` under `v_max`, `a_max`.
    pub fn new(start: f64, goal: f64, v_max: f64, a_max: f64) -> Self {
        let length = (goal - start).abs();
        let cruise = v_max.min((a_max * length).sqrt());
        Self::with_cruise(start, goal, cruise, a_max)
    }

    fn with_cruise(start: f64, goal: f64, cruise: f64, accel: f64) -> Self {
        let length = (goal - start).abs();
        let dir = if goal >= start { 1.0 } else { -1.0 };
        if length == 0.0 || cruise <= 0.0 {
            return Trapezoid { start, dir, length: 0.0, accel, cruise: 0.0, t_accel: 0.0, duration: 0.0 };
        }
        let t_accel = cruise / accel;
        let duration = length / cruise + t_accel;
        Trapezoid { start, dir, length, accel, cruise, t_accel, duration }
    }

    /// A profile of exactly `duration` (≥ the minimum time) with acceleration `a`.
    fn stretched(start: f64, goal: f64, a: f64, duration: f64) -> Self {
        let length = (goal - start).abs();
        let disc = (a * a * duration * duration - 4.0 * a * length).max(0.0);
        let cruise = (a * duration - disc.sqrt()) / 2.0;
        Self::with_cruise(start, goal, cruise, a)
    }

    /// The profile's duration (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Position, velocity and acceleration at time `t` (clamped to [0, T]).
    pub fn sample(&self, t: f64) -> (f64, f64, f64) {
        if self.length == 0.0 {
            return (self.start, 0.0, 0.0);
        }
        let t = t.clamp(0.0, self.duration);
        let (a, v, ta, tt) = (self.accel, self.cruise, self.t_accel, self.duration);
        let (s, ds, dds) = if t < ta {
            (0.5 * a * t * t, a * t, a)
        } else if t <= tt - ta {
            (0.5 * a * ta * ta + v * (t - ta), v, 0.0)
        } else {
            let r = tt - t;
            (self.length - 0.5 * a * r * r, a * r, -a)
        };
        (self.start + self.dir * s, self.dir * ds, self.dir * dds)
    }
}

/// Synchronised trapezoids in the 7 task coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskTrajectory {
    axes: [Trapezoid; 7],
    duration: f64,
    start_rotation: Matrix3<f64>,
}

impl TaskTrajectory {
    /// From `start` to `goal`; coordinates with equal start and goal stay put.
    /// `start_rotation` is the orientation the rotation-vector coordinates
    /// (3–5) are measured from.
    pub fn new(
        start: &TaskVector,
        goal: &TaskVector,
        v_max: &TaskVector,
        a_max: &TaskVector,
        start_rotation: Matrix3<f64>,
    ) -> Result<Self, TrajectoryError> {
        for i in 0..7 {
            if !(start[i].is_finite() && goal[i].is_finite()) {
                return Err(TrajectoryError::NotFinite { index: i });
            }
            for (what, value) in [("max velocity", v_max[i]), ("max acceleration", a_max[i])] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(TrajectoryError::Limit { index: i, what, value });
                }
            }
        }
        let duration = (0..7)
            .map(|i| Trapezoid::new(start[i], goal[i], v_max[i], a_max[i]).duration())
            .fold(0.0, f64::max);
        let axes = std::array::from_fn(|i| Trapezoid::stretched(start[i], goal[i], a_max[i], duration));
        Ok(TaskTrajectory { axes, duration, start_rotation })
    }

    /// The trajectory's duration (s): the slowest coordinate's.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The 7 coordinates at time `t`.
    pub fn sample(&self, t: f64) -> TaskVector {
        TaskVector::from_fn(|i, _| self.axes[i].sample(t).0)
    }

    /// The 7 velocities at time `t`.
    pub fn velocity(&self, t: f64) -> TaskVector {
        TaskVector::from_fn(|i, _| self.axes[i].sample(t).1)
    }

    /// The tool rotation at `t`: `exp([θ(t)]×) · R_start`.
    pub fn rotation(&self, t: f64) -> Matrix3<f64> {
        let x = self.sample(t);
        so3::exp(&Vec3::new(x[3], x[4], x[5])) * self.start_rotation
    }
}
