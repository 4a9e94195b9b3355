//! Trapezoidal trajectories: limits respected, endpoints reached,
//! coordinates synchronised, velocity the derivative of position.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)] // test code: a panic is a failed test; exact zeros are asserted on purpose

use controller::trajectory::{TaskTrajectory, TaskVector, Trapezoid};
use nalgebra::Matrix3;
use proptest::prelude::*;

proptest! {
    #[test]
    fn a_trapezoid_respects_its_limits_and_reaches_the_goal(
        start in -2.0f64..2.0, goal in -2.0f64..2.0, v in 0.01f64..2.0, a in 0.01f64..5.0,
    ) {
        let p = Trapezoid::new(start, goal, v, a);
        let t_end = p.duration();
        prop_assert!((p.sample(t_end).0 - goal).abs() < 1e-9);
        prop_assert!((p.sample(0.0).0 - start).abs() < 1e-12);
        prop_assert!((p.sample(t_end + 1.0).0 - goal).abs() < 1e-9);
        let n = 400;
        let dt = t_end.max(1e-9) / n as f64;
        let mut prev = p.sample(0.0).0;
        for k in 1..=n {
            let t = k as f64 * dt;
            let (x, xd, xdd) = p.sample(t);
            prop_assert!(xd.abs() <= v * (1.0 + 1e-9));
            prop_assert!(xdd.abs() <= a * (1.0 + 1e-9));
            // Mean speed over a step never exceeds v: no jumps.
            prop_assert!((x - prev).abs() <= v * dt * (1.0 + 1e-6) + 1e-12);
            prev = x;
        }
        // Minimum time: triangular 2√(L/a) or trapezoidal L/v + v/a.
        let l = (goal - start).abs();
        let t_min = if l < v * v / a { 2.0 * (l / a).sqrt() } else { l / v + v / a };
        prop_assert!((t_end - t_min).abs() < 1e-9 * (1.0 + t_min));
    }
}

#[test]
fn velocity_is_the_derivative_of_position() {
    let p = Trapezoid::new(0.1, 1.3, 0.5, 0.8);
    let h = 1e-6;
    for k in 1..100 {
        let t = p.duration() * k as f64 / 100.0;
        let fd = (p.sample(t + h).0 - p.sample(t - h).0) / (2.0 * h);
        assert!((fd - p.sample(t).1).abs() < 1e-6, "t={t}");
    }
}

#[test]
#[allow(clippy::float_cmp)] // exact on purpose: an unmoved coordinate must not change at all
fn several_coordinates_finish_together_and_others_stay() {
    let start = TaskVector::from_row_slice(&[0.5, 0.0, 0.3, 0.0, 0.0, 0.0, 0.2]);
    let mut goal = start;
    goal[0] += 0.4; // slow, long
    goal[6] -= 0.1; // short
    let v = TaskVector::repeat(0.1);
    let a = TaskVector::repeat(0.2);
    let traj = TaskTrajectory::new(&start, &goal, &v, &a, Matrix3::identity()).unwrap();
    // x alone would take 0.4/0.1 + 0.1/0.2 = 4.5 s; φ is stretched to the same.
    assert!((traj.duration() - 4.5).abs() < 1e-12);
    let end = traj.sample(traj.duration());
    assert!((end - goal).norm() < 1e-9);
    // φ is still moving at 90 % of the way: it was stretched, not finished early.
    assert!(traj.velocity(0.9 * traj.duration())[6].abs() > 0.0);
    for k in 0..=100 {
        let x = traj.sample(traj.duration() * k as f64 / 100.0);
        assert_eq!(x[1], start[1]);
        assert_eq!(x[3], 0.0);
    }
}

#[test]
fn bad_limits_are_refused() {
    let s = TaskVector::zeros();
    let mut v = TaskVector::repeat(0.1);
    let a = TaskVector::repeat(0.2);
    v[2] = 0.0;
    assert!(TaskTrajectory::new(&s, &s, &v, &a, Matrix3::identity()).is_err());
    v[2] = f64::NAN;
    assert!(TaskTrajectory::new(&s, &s, &v, &a, Matrix3::identity()).is_err());
    let mut g = s;
    g[0] = f64::INFINITY;
    assert!(TaskTrajectory::new(&s, &g, &TaskVector::repeat(0.1), &a, Matrix3::identity()).is_err());
}
