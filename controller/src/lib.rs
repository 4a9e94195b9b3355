//! # controller — the pure mathematics of standoff
//!
//! Seraji & Bon's whole-arm collision avoidance for 7-DOF arms
//! (the equations, in our words and numbering, are in `docs/method.md`). This crate has no sockets, no async runtime and no
//! allocation in the per-iteration path: every per-cycle type is a
//! fixed-size `nalgebra` value.
//!
//! | module | what | method.md |
//! |---|---|---|
//! | [`model`] | arm models as data (TOML), DH / modified DH converted to product of exponentials | §1 |
//! | [`so3`] | rotation helpers: Rodrigues, log map, roll/pitch/yaw | — |
//! | [`kinematics`] | forward kinematics, S/E/W/T, capsules, 6×7 pose Jacobian | §1 |
//! | [`arm_angle`] | the arm angle φ and its analytic 1×7 Jacobian | §1 |
//! | [`singularity`] | geometric singularity measures and flags | §1 |
//! | [`avoidance`] | perturbations per zone (PI + nonlinear gain), whole arm, Popov stability, simulation harness | §3–7 |
//! | [`config_control`] | configuration control: augmented 7×7 Jacobian, damped least squares | §1 |
//! | [`geometry`] | exact distances: segment–segment, –polygon, –box, –sphere, –polyhedron, –mesh (BVH), hollow bounding box | §8 |
//! | [`detection`] | the collision detection database, obstacle lists, zones | §8, §2 |
//! | [`scene`] | scene files (TOML) into a detection database | §8 |
//! | [`sensing`] | proximity sensors on the arm: readings judged and turned into sensed obstacles | §8 (sensor-based) |
//! | [`trajectory`] | trapezoidal profiles in the 7 task coordinates | §9 (Test buttons) |
//!
//! Units are SI throughout: metres, radians, seconds. Model files may be
//! written in inches or degrees; they are converted once, at load.

#![deny(missing_docs)]
// Casts that can lose digits are refused; each is a checked conversion or
// bounded where its value is made.
#![deny(clippy::cast_possible_truncation)]

pub mod arm_angle;
pub mod avoidance;
pub mod config_control;
pub mod detection;
pub mod files;
pub mod geometry;
pub mod guard;
pub mod kinematics;
pub mod model;
pub mod scene;
pub mod sensing;
pub mod singularity;
pub mod so3;
pub mod trajectory;
pub mod urdf;

/// Number of joints of every arm this crate handles.
pub const N_JOINTS: usize = 7;

/// A joint-space vector (7 joint angles, rad, or rates, rad/s).
pub type JointVector = nalgebra::SVector<f64, N_JOINTS>;
/// The 7 task coordinates' 7×7 augmented Jacobian.
pub type Matrix7 = nalgebra::SMatrix<f64, 7, 7>;
/// The 6×7 pose Jacobian (linear velocity of T on top, angular velocity below).
pub type PoseJacobian = nalgebra::SMatrix<f64, 6, N_JOINTS>;
/// The 1×7 arm-angle Jacobian ∂φ/∂q.
pub type ArmAngleJacobian = nalgebra::RowSVector<f64, N_JOINTS>;
/// A point or vector in 3-space (m).
pub type Vec3 = nalgebra::Vector3<f64>;
