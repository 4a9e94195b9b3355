//! `bridge demo`: the README's first command.
//!
//! At this stage of the project it is the kinematic core alone: the RRC
//! K-1207i follows a trapezoidal task trajectory (tool x and the arm angle
//! together, then the arm angle alone) through configuration control at the
//! servo rate, with joint speed limits, and reports how well the 7 task
//! coordinates were tracked and that self-motion left the tool still. The
//! simulated arm unit, hand controller and avoidance join it in later issues.

use clap::Args;
use controller::config_control::{self, Params, TaskTarget};
use controller::kinematics::forward;
use controller::model::ArmModel;
use controller::trajectory::{TaskTrajectory, TaskVector};
use controller::{Vec3, so3};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Arm model (name or file).
    #[arg(long, default_value = "rrc-k1207i")]
    pub arm: String,
    /// Servo rate (Hz) the loop is stepped at (simulated time).
    #[arg(long, default_value_t = 400.0)]
    pub rate: f64,
    /// Configuration-control iterations per servo cycle.
    #[arg(long, default_value_t = 3)]
    pub iterations: usize,
}

pub fn run(args: &DemoArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(args.rate.is_finite() && args.rate > 0.0, "--rate must be > 0");
    let model = ArmModel::load(&args.arm)?;
    // Mount joint 1 upright: base x → world z.
    let base = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.0),
        UnitQuaternion::rotation_between(&Vec3::x(), &Vec3::z()).unwrap_or_else(UnitQuaternion::identity),
    );
    let v = base.rotation * model.arm_angle_reference;
    let dt = 1.0 / args.rate;
    let params = Params { reference: v, ..Params::servo(&model, dt, args.iterations) };
    let mut q = model.home_q;
    let start = forward(&model, &base, &q);
    let phi0 = start.arm_angle(&v).phi;
    let r0 = start.rotation();
    println!(
        "standoff demo (kinematics stage): {} at {} Hz, start T = [{:.1}, {:.1}, {:.1}] cm, phi = {:.1}°",
        model.name,
        args.rate,
        start.t.x * 100.0,
        start.t.y * 100.0,
        start.t.z * 100.0,
        phi0.to_degrees()
    );
    let mut s = TaskVector::zeros();
    s.fixed_rows_mut::<3>(0).copy_from(&start.t);
    s[6] = phi0;
    let mut leg1 = s;
    leg1[0] += 0.15;
    leg1[6] += 40f64.to_radians();
    let mut leg2 = leg1;
    leg2[6] -= 80f64.to_radians();
    let vmax = TaskVector::from_row_slice(&[0.1, 0.1, 0.1, 0.5, 0.5, 0.5, 0.5]);
    let amax = TaskVector::from_row_slice(&[0.2, 0.2, 0.2, 1.0, 1.0, 1.0, 1.0]);
    let legs = [
        ("tool x +15 cm with phi +40°", TaskTrajectory::new(&s, &leg1, &vmax, &amax, r0)?),
        ("phi -80° alone (self-motion)", TaskTrajectory::new(&leg1, &leg2, &vmax, &amax, r0)?),
    ];
    let mut worst_pos = 0.0f64;
    let mut worst_phi = 0.0f64;
    for (name, traj) in &legs {
        println!("-- {name}: {:.2} s", traj.duration());
        let steps = (traj.duration() / dt).ceil() as usize + (0.5 / dt) as usize;
        let t_ref = forward(&model, &base, &q).t;
        let mut leg_tool_drift = 0.0f64;
        for k in 0..=steps {
            let t = k as f64 * dt;
            let x = traj.sample(t);
            let target =
                TaskTarget { position: Vec3::new(x[0], x[1], x[2]), rotation: traj.rotation(t), phi: x[6] };
            let out = config_control::solve(&model, &base, &q, &target, &params);
            q = out.q;
            let pose = forward(&model, &base, &q);
            let e_pos = (pose.t - target.position).norm();
            let e_phi = controller::arm_angle::wrap(pose.arm_angle(&v).phi - target.phi).abs();
            worst_pos = worst_pos.max(e_pos);
            worst_phi = worst_phi.max(e_phi);
            leg_tool_drift = leg_tool_drift.max((pose.t - t_ref).norm());
            if k % (0.25 / dt).round().max(1.0) as usize == 0 {
                println!(
                    "  t={t:5.2}s  T=[{:6.1},{:6.1},{:6.1}] cm  phi={:7.2}°  err: {:.3} mm, {:.4}°{}",
                    pose.t.x * 100.0,
                    pose.t.y * 100.0,
                    pose.t.z * 100.0,
                    pose.arm_angle(&v).phi.to_degrees(),
                    e_pos * 1e3,
                    e_phi.to_degrees(),
                    if out.velocity_limited { "  (speed-limited)" } else { "" }
                );
            }
        }
        if name.contains("self-motion") {
            println!("  tool tip moved {:.2e} m while the elbow swung (self-motion)", leg_tool_drift);
        }
    }
    let end = forward(&model, &base, &q);
    let rot_err = so3::log(&(end.rotation() * r0.transpose())).norm();
    println!(
        "done: worst tracking error {:.3} mm and {:.4}°; tool orientation drift {:.2e} rad",
        worst_pos * 1e3,
        worst_phi.to_degrees(),
        rot_err
    );
    Ok(ExitCode::SUCCESS)
}
