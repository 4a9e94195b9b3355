//! `bridge kin`: forward kinematics and configuration control of one arm
//! model, for users checking a model file.

use anyhow::{Context, bail};
use clap::Args;
use controller::config_control::{self, Params, TaskTarget};
use controller::kinematics::forward;
use controller::model::ArmModel;
use controller::singularity::{
    AUGMENTED_REPORT_THRESHOLD, REPORT_THRESHOLD, SingularityMeasures, augmented_sigma_min,
};
use controller::{JointVector, Vec3, so3};
use nalgebra::Isometry3;
use serde_json::json;
use standoff_runtime::parse::floats_arg;
use std::process::ExitCode;

/// `bridge kin`'s options.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("mode").required(true).args(["q", "pose", "model"])))]
// A negative number is a value (`--size -1` is refused by its range, not
// read as an unknown flag).
#[command(allow_negative_numbers = true)]
pub struct KinArgs {
    /// Arm model: `rrc-k1207i`, `iiwa14`, `panda`, or a path to a model TOML file or a URDF (`.urdf`).
    #[arg(long)]
    pub arm: String,
    /// Forward kinematics of these 7 joint angles (rad), e.g. `0,0.3,0,-1.2,0,0.9,0`.
    #[arg(long, value_parser = floats_arg::<7>, allow_hyphen_values = true)]
    pub q: Option<[f64; 7]>,
    /// Configuration control to this tool pose: `x,y,z,roll,pitch,yaw` (m, rad,
    /// or degrees with --deg; R = Rz(yaw)·Ry(pitch)·Rx(roll)). Needs --phi.
    #[arg(long, value_parser = floats_arg::<6>, allow_hyphen_values = true, requires = "phi")]
    pub pose: Option<[f64; 6]>,
    /// Commanded arm angle φ (rad), with --pose.
    #[arg(long, allow_hyphen_values = true, requires = "pose")]
    pub phi: Option<f64>,
    /// Start configuration for --pose (rad); default: the model's home pose.
    #[arg(long, value_parser = floats_arg::<7>, allow_hyphen_values = true, requires = "pose")]
    pub start: Option<[f64; 7]>,
    /// Arm-angle reference vector v (world frame); default: the model's.
    #[arg(long, value_parser = floats_arg::<3>, allow_hyphen_values = true)]
    pub v: Option<[f64; 3]>,
    /// Iteration budget of configuration control for --pose.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub iterations: u32,
    /// Angles on the command line in degrees: --q, --start, --phi and the
    /// roll, pitch and yaw of --pose (lengths stay in metres).
    #[arg(long)]
    pub deg: bool,
    /// Print the model as loaded instead: joint and speed limits, the three
    /// radii, S, E, W and T at home, where the numbers come from (what a
    /// URDF gave, or what was derived from it).
    #[arg(long)]
    pub model: bool,
    /// Print JSON (keys S, E, W, T, R, rpy, phi, q, residual, singular; with
    /// --model: name, source, q_min, q_max, v_max, radii, home, S, E, W, T) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// A --pose solve that ends with a residual above this is "unreachable".
pub const REACHED: f64 = 1e-6;

/// Print forward kinematics or the configuration-control solution.
pub fn run(args: &KinArgs) -> anyhow::Result<ExitCode> {
    let model = ArmModel::load(&args.arm)?;
    if args.model {
        print_model(&model, args.json)?;
        return Ok(ExitCode::SUCCESS);
    }
    let v = match args.v {
        Some(v) => so3::unit(&Vec3::from(v)).context("--v must be a non-zero vector")?.into_inner(),
        None => model.arm_angle_reference,
    };
    let base = Isometry3::identity();
    let (q, solve) = joints(args, &model, &base, &v)?;
    let pose = forward(&model, &base, &q);
    let angle = pose.arm_angle(&v);
    let flags = SingularityMeasures::of(&pose, &angle).flags(REPORT_THRESHOLD);
    let mut singular: Vec<&str> = flags.names().collect();
    let sigma = augmented_sigma_min(&pose, &model, &v);
    if !(sigma >= AUGMENTED_REPORT_THRESHOLD) {
        singular.push("augmented_jacobian");
    }
    let reached = solve.is_none_or(|o| o.residual.max() < REACHED);
    let found = Found { model: &model, pose: &pose, angle: &angle, q: &q, solve, singular, sigma };
    if args.json {
        print_json(&found, reached)?;
    } else {
        print_text(&found);
    }
    if !reached {
        eprintln!(
            "unreachable: configuration control ended with residual {:.3e} (> {REACHED:e}); printed the best q found",
            solve.map_or(0.0, |o| o.residual.max())
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// The joints to report: `--q` as given, or `--pose`/`--phi` solved by
/// configuration control from `--start` (home by default).
fn joints(
    args: &KinArgs,
    model: &ArmModel,
    base: &Isometry3<f64>,
    v: &Vec3,
) -> anyhow::Result<(JointVector, Option<config_control::Outcome>)> {
    let a = if args.deg { std::f64::consts::PI / 180.0 } else { 1.0 };
    Ok(if let Some(q) = args.q {
        let q = JointVector::from(q) * a;
        model.check_joints(&q).context("--q")?;
        (q, None)
    } else {
        let (Some(p), Some(phi)) = (args.pose, args.phi) else {
            bail!("--pose needs --phi");
        };
        // An angle of more than a turn in radians is almost surely degrees.
        if !args.deg
            && (p[3..].iter().any(|x| x.abs() > 2.0 * std::f64::consts::PI)
                || phi.abs() > 2.0 * std::f64::consts::PI)
        {
            bail!(
                "--pose's roll, pitch, yaw ({}, {}, {}) or --phi ({phi}) exceed a turn in radians: add --deg if they are degrees",
                p[3],
                p[4],
                p[5]
            );
        }
        let (p, phi) = ([p[0], p[1], p[2], p[3] * a, p[4] * a, p[5] * a], phi * a);
        let start = match args.start {
            Some(s) => {
                let s = JointVector::from(s) * a;
                model.check_joints(&s).context("--start")?;
                s
            }
            None => model.home_q,
        };
        let target = TaskTarget {
            position: Vec3::new(p[0], p[1], p[2]),
            rotation: so3::from_rpy(p[3], p[4], p[5]),
            phi,
        };
        let params =
            Params { max_iterations: args.iterations as usize, reference: *v, ..Params::for_model(model) };
        let out = config_control::solve(model, base, &start, &target, &params);
        (out.q, Some(out))
    })
}

/// What `bridge kin` found, for printing.
struct Found<'a> {
    model: &'a ArmModel,
    pose: &'a controller::kinematics::ArmPose,
    angle: &'a controller::arm_angle::ArmAngle,
    q: &'a JointVector,
    solve: Option<config_control::Outcome>,
    singular: Vec<&'static str>,
    sigma: f64,
}

/// `--json`: one document.
fn print_json(f: &Found<'_>, reached: bool) -> anyhow::Result<()> {
    let (model, pose, angle, q, solve, singular, sigma) =
        (f.model, f.pose, f.angle, f.q, f.solve, &f.singular, f.sigma);
    let r = pose.rotation();
    let rpy = so3::to_rpy(&r);
    let v3 = |x: &Vec3| json!([x.x, x.y, x.z]);
    let mut doc = json!({
        "arm": model.name,
        "S": v3(&pose.s), "E": v3(&pose.e), "W": v3(&pose.w), "T": v3(&pose.t),
        "R": [[r[(0,0)], r[(0,1)], r[(0,2)]], [r[(1,0)], r[(1,1)], r[(1,2)]], [r[(2,0)], r[(2,1)], r[(2,2)]]],
        "rpy": rpy,
        "phi": if angle.defined { json!(angle.phi) } else { json!(null) },
        "q": q.as_slice(),
        "residual": solve.map(|o| o.residual.max()),
        "singular": singular,
        "sigma_min": sigma,
    });
    if let Some(o) = solve {
        doc["reached"] = json!(reached);
        doc["iterations"] = json!(o.iterations);
        doc["residual_position_m"] = json!(o.residual.position);
        doc["residual_orientation_rad"] = json!(o.residual.orientation);
        doc["residual_arm_angle_rad"] = json!(o.residual.arm_angle);
        doc["position_limited"] = json!(o.position_limited);
        doc["damped"] = json!(o.damping > 0.0);
    }
    println!("{}", serde_json::to_string_pretty(&doc)?);
    Ok(())
}

/// The plain report.
fn print_text(f: &Found<'_>) {
    let (model, pose, angle, q, solve, singular) = (f.model, f.pose, f.angle, f.q, f.solve, &f.singular);
    let r = pose.rotation();
    let rpy = so3::to_rpy(&r);
    let p = |name: &str, x: &Vec3| println!("{name} = [{:9.5}, {:9.5}, {:9.5}] m", x.x, x.y, x.z);
    println!("arm {} ({})", model.name, model.description);
    p("S", &pose.s);
    p("E", &pose.e);
    p("W", &pose.w);
    p("T", &pose.t);
    for i in 0..3 {
        println!("R{} = [{:9.5}, {:9.5}, {:9.5}]", i + 1, r[(i, 0)], r[(i, 1)], r[(i, 2)]);
    }
    println!(
        "roll/pitch/yaw = [{:.5}, {:.5}, {:.5}] rad  ({:.2}°, {:.2}°, {:.2}°)",
        rpy[0],
        rpy[1],
        rpy[2],
        rpy[0].to_degrees(),
        rpy[1].to_degrees(),
        rpy[2].to_degrees()
    );
    if angle.defined {
        println!("phi = {:.6} rad ({:.3}°)", angle.phi, angle.phi.to_degrees());
    } else {
        println!("phi = undefined (singular)");
    }
    println!("q = {:?}", q.as_slice());
    if let Some(o) = solve {
        println!(
            "residual: position {:.3e} m, orientation {:.3e} rad, arm angle {:.3e} rad after {} iterations{}{}",
            o.residual.position,
            o.residual.orientation,
            o.residual.arm_angle,
            o.iterations,
            if o.position_limited { "; a joint limit held it back" } else { "" },
            if o.damping > 0.0 { "; damped near a singularity" } else { "" },
        );
    }
    println!("singular: {}", if singular.is_empty() { "none".to_owned() } else { singular.join(", ") });
}

/// `--model`: the model as loaded (SI units in JSON; cm and degrees in text).
fn print_model(m: &ArmModel, as_json: bool) -> anyhow::Result<()> {
    let home = forward(m, &Isometry3::identity(), &m.home_q);
    let v = |x: &Vec3| [x.x, x.y, x.z];
    let list = |x: &JointVector| x.iter().copied().collect::<Vec<f64>>();
    if as_json {
        let j = json!({
            "name": m.name, "description": m.description, "source": m.source,
            "q_min": list(&m.q_min), "q_max": list(&m.q_max), "v_max": list(&m.v_max),
            "radii": {"upper_arm": m.radii.upper_arm, "forearm": m.radii.forearm, "tool": m.radii.tool,
                      "published": m.radii_published},
            "home": list(&m.home_q), "arm_angle_reference": v(&m.arm_angle_reference),
            "S": v(&home.s), "E": v(&home.e), "W": v(&home.w), "T": v(&home.t),
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
        return Ok(());
    }
    println!("arm {} ({})", m.name, m.description);
    println!("source: {}", m.source.trim());
    println!("joint  min (°)   max (°)   speed (°/s)   home (°)");
    for i in 0..controller::N_JOINTS {
        println!(
            "{:>5}  {:>7.1}   {:>7.1}   {:>11.1}   {:>8.1}",
            i + 1,
            m.q_min[i].to_degrees(),
            m.q_max[i].to_degrees(),
            m.v_max[i].to_degrees(),
            m.home_q[i].to_degrees()
        );
    }
    let r = &m.radii;
    println!(
        "radii: upper arm {:.1} cm, forearm {:.1} cm, tool link {:.1} cm ({})",
        r.upper_arm * 100.0,
        r.forearm * 100.0,
        r.tool * 100.0,
        if m.radii_published { "published" } else { "not published: estimates or derived" }
    );
    for (name, p) in [("S", home.s), ("E", home.e), ("W", home.w), ("T", home.t)] {
        println!("{name} at home = [{:8.4}, {:8.4}, {:8.4}] m", p.x, p.y, p.z);
    }
    Ok(())
}
