//! `bridge demo`: the embedded demo. It starts the simulated arm unit and
//! the hand-controller emulator as child processes (the binaries next to
//! this one), runs the bridge's servo loop in this process, all over real
//! UDP multicast on loopback, and teleoperates the RRC-lab arm around the
//! Experiment 1 diamond inside the truss window with avoidance on: the
//! diamond's peaks come within ~1 cm of the window's sides, the 10 cm
//! stand-off cuts them. It shows progress from the bridge's own LCM
//! reports and ends with the loop's timing and, per object, the least
//! clearance and the largest intrusion into its stand-off.

use super::run::{RunArgs, cycle_from, print_summary, servo_config};
use crate::cycle::Cycle;
use crate::servo::run_with_clearances;
use anyhow::Context;
use clap::Args;
use controller::Vec3;
use controller::config_control::{self, Params, TaskTarget};
use standoff_lcm::codec::LcmType;
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::AvoidanceReport;
use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// `bridge demo`'s options.
#[derive(Debug, Args)]
// A negative number is a value (`--size -1` is refused by its range, not
// read as an unknown flag).
#[command(allow_negative_numbers = true)]
pub struct DemoArgs {
    /// How long to run (s); default: the diamond's duration plus 3 s.
    #[arg(long, value_parser = standoff_runtime::parse::seconds_arg)]
    pub duration: Option<f64>,
    /// Write the run's summary as JSON (the `bridge run` keys plus min_clearance_m and max_intrusion_m per object).
    #[arg(long)]
    pub stats_json: Option<PathBuf>,
    /// LCM URL (default: LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0).
    #[arg(long)]
    pub lcm_url: Option<String>,
    /// Run the same commands with avoidance off (the hard guard then stops
    /// the tool at its floor, half the stand-off, from the sides).
    #[arg(long)]
    pub no_avoidance: bool,
    /// Turn the hard guard off too (with --no-avoidance the diamond then
    /// nearly touches the sides).
    #[arg(long)]
    pub no_guard: bool,
    /// No throwaway pass of the cycle before each status (see `bridge run --help`).
    #[arg(long)]
    pub no_prewarm: bool,
    /// Do not sleep between statuses: poll in a loop (one core at 100 %;
    /// see `bridge run --help`).
    #[arg(long)]
    pub busy_poll: bool,
    /// Configuration control's tolerance (see `bridge run --help`).
    #[arg(long, default_value_t = controller::config_control::SERVO_TOLERANCE)]
    pub tolerance: f64,
    /// Query every obstacle pair afresh each cycle (see `bridge run --help`).
    #[arg(long)]
    pub fresh_detection: bool,
    /// The 3-D view (`--rerun`, `--rrd FILE`).
    #[command(flatten)]
    pub view: crate::view::ViewArgs,
    /// Diamond half-diagonal (m); the window's half-width is 0.30 m.
    #[arg(long, default_value_t = 0.2)]
    pub size: f64,
    /// Teleop speed along the diamond (m/s).
    #[arg(long, default_value_t = 0.05)]
    pub speed: f64,
    /// The arm: `rrc-k1207i` (scene rrc-lab), `iiwa14` (iiwa-table),
    /// `panda` (panda-shelf), or a model file of your own (TOML or URDF:
    /// it takes the place of the first arm of `--scene`, or of the shipped
    /// scene whose arm's reach is nearest its own).
    #[arg(long, default_value = "rrc-k1207i")]
    pub arm: String,
    /// A scene of your own instead (its first arm is driven; it needs an
    /// object named `window`: the diamond is drawn in its plane).
    #[arg(long)]
    pub scene: Option<String>,
}

/// The shipped scene the demo uses for an arm model.
pub fn scene_for(arm: &str) -> &'static str {
    match arm {
        "iiwa14" => "iiwa-table",
        "panda" => "panda-shelf",
        _ => "rrc-lab",
    }
}

/// An arm's reach at its home pose: |S − E| + |E − W| + |W − T| (m).
fn reach(model: &controller::model::ArmModel) -> f64 {
    let p = controller::kinematics::forward(model, &nalgebra::Isometry3::identity(), &model.home_q);
    (p.e - p.s).norm() + (p.w - p.e).norm() + (p.t - p.w).norm()
}

/// The scene and the unit's model for `--arm` and `--scene`: a shipped
/// model runs in its scene (or `--scene`); a model file replaces the first
/// arm of `--scene`, or of the shipped scene whose arm's reach is nearest
/// its own, in a scene file written to `dir` (the file's model path made
/// absolute, its joints the model's home). Returns the scene to load, what
/// `sim-arm --arm` takes, and the scene file written (removed when it drops).
fn demo_scene(args: &DemoArgs, dir: &std::path::Path) -> anyhow::Result<(String, String, Option<Written>)> {
    use controller::model::{ArmModel, BUILTIN_NAMES};
    if BUILTIN_NAMES.contains(&args.arm.as_str()) {
        return Ok((
            args.scene.clone().unwrap_or_else(|| scene_for(&args.arm).to_owned()),
            args.arm.clone(),
            None,
        ));
    }
    let model = ArmModel::load(&args.arm).with_context(|| {
        format!("--arm {}: neither a shipped model ({}) nor a model file", args.arm, BUILTIN_NAMES.join(", "))
    })?;
    let path = std::fs::canonicalize(&args.arm).with_context(|| format!("--arm {}", args.arm))?;
    let path = path.to_str().context("--arm: the model file's path is not UTF-8")?.to_owned();
    let scene = match &args.scene {
        Some(s) => s.clone(),
        None => {
            let r = reach(&model);
            let nearest = BUILTIN_NAMES
                .iter()
                .filter_map(|n| ArmModel::load(n).ok().map(|m| ((reach(&m) - r).abs(), *n)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .context("no shipped model")?;
            scene_for(nearest.1).to_owned()
        }
    };
    let text = match controller::scene::builtin_text(&scene) {
        Some(t) => t.to_owned(),
        None => {
            controller::files::read_capped(std::path::Path::new(&scene), controller::files::MAX_TEXT_FILE)
                .with_context(|| format!("--scene {scene}"))?
        }
    };
    let mut table: toml::Table = toml::from_str(&text).with_context(|| format!("--scene {scene}"))?;
    let first = table
        .get_mut("arm")
        .and_then(|a| a.as_array_mut())
        .and_then(|a| a.first_mut())
        .and_then(|a| a.as_table_mut())
        .with_context(|| format!("--scene {scene} has no [[arm]] for the model to take the place of"))?;
    first.insert("model".into(), toml::Value::String(path.clone()));
    first.remove("q");
    let file = dir.join(format!("standoff-demo-scene-{}.toml", std::process::id()));
    std::fs::write(&file, toml::to_string(&table)?).with_context(|| format!("writing {}", file.display()))?;
    println!("  {} ({}) in place of {scene}'s first arm", model.name, args.arm);
    Ok((file.display().to_string(), path, Some(Written(file))))
}

/// A file the demo wrote, removed when the demo ends.
struct Written(std::path::PathBuf);
impl Drop for Written {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

struct Kid(Child);
impl Drop for Kid {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Start the sibling binary `name` with `args`, its output discarded.
fn spawn_child(name: &str, args: &[&str]) -> anyhow::Result<Kid> {
    Ok(Kid(Command::new(sibling(name)?)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .with_context(|| format!("starting {name}"))?))
}

/// Wait (at most 10 s, or until the loop stops) for the bridge's first timing report.
fn wait_for_report(lcm: &mut LcmSocket, stop: &AtomicBool) {
    let up = Instant::now();
    while up.elapsed() < Duration::from_secs(10) && !stop.load(Ordering::Relaxed) {
        if lcm.recv(Duration::from_millis(50)).is_some_and(|m| m.channel == "STANDOFF_TIMING") {
            return;
        }
    }
}

/// Progress lines from the bridge's own reports over LCM, twice a second,
/// until the loop stops. The socket is drained every 100 ms, not woken by
/// each datagram: a thread woken by every status and command the servo
/// thread sends preempts it inside its send (that cost the loop ≈ 30 µs of
/// response time at p50).
fn progress(lcm: &mut LcmSocket, stop: &AtomicBool, total: f64) {
    let started = Instant::now();
    let mut report = AvoidanceReport::default();
    let mut last_print = Instant::now() - Duration::from_secs(1);
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(100));
        let mut fresh = false;
        while let Some(m) = lcm.try_recv() {
            fresh |= m.channel == "STANDOFF_AVOIDANCE" && report.decode_into(m.data).is_ok();
        }
        if fresh && last_print.elapsed() >= Duration::from_millis(500) {
            last_print = Instant::now();
            print_progress(started.elapsed().as_secs_f64(), total, &report);
        }
    }
}

fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    let me = std::env::current_exe().context("locating this executable")?;
    let p = me.with_file_name(name);
    anyhow::ensure!(
        p.exists(),
        "{} not found next to {}: build all three binaries (`cargo build --release --workspace --bins`; tools/demo does)",
        name,
        me.display()
    );
    Ok(p)
}

/// The `bridge run` settings the demo runs with: the shipped channels,
/// Exp. 6's gains, reports every 10 cycles.
fn demo_run_args(args: &DemoArgs, scene: &str, url_text: &str, duration: f64) -> RunArgs {
    RunArgs {
        lcm_url: Some(url_text.to_owned()),
        unit: Some("standoff".into()),
        status_channel: None,
        command_channel: None,
        teleop_channel: "STANDOFF_TELEOP".into(),
        parameter_channel: "STANDOFF_PARAMETER_COMMAND".into(),
        trajectory_channel: "STANDOFF_TRAJECTORY".into(),
        proximity_channel: "STANDOFF_PROXIMITY".into(),
        cloud_url: "udpm://239.255.76.67:7668?ttl=0".into(),
        no_sensing: false,
        sensor_max_age: 0.1,
        report_prefix: "STANDOFF".into(),
        report_every: 10,
        scene: scene.to_owned(),
        arm: "0".into(),
        kp: 0.2,
        ki: 30.0,
        stand_off: None,
        tool_zone: None,
        zone_rule: None,
        d_k: 0.005,
        threshold: None,
        list_threshold: None,
        no_nullify: false,
        no_avoidance: args.no_avoidance,
        iterations: 3,
        tolerance: args.tolerance,
        duration: Some(duration),
        record: None,
        stats_json: None,
        realtime: false,
        cpu: None,
        quiet: true,
        no_prewarm: args.no_prewarm,
        busy_poll: args.busy_poll,
        fresh_detection: args.fresh_detection,
        follow: Vec::new(),
        safety: super::run::SafetyArgs { no_guard: args.no_guard, ..Default::default() },
        view: args.view.clone(),
    }
}

/// With `--busy-poll`, the servo thread polls one CPU at 100 %: give it the
/// last allowed CPU to itself, and keep this thread (and so the simulated
/// arm and the hand controller it starts, which inherit its mask) to the
/// others. Without a second CPU nothing is pinned. The servo thread's CPU.
fn split_cpus() -> Option<usize> {
    let cpus = match standoff_runtime::rt::allowed_cpus() {
        Ok(c) if c.len() >= 2 => c,
        Ok(_) => {
            println!("  busy polling on one CPU: nothing pinned (the arm and the hand controller share it)");
            return None;
        }
        Err(e) => {
            tracing::warn!("demo: {e}; nothing pinned");
            return None;
        }
    };
    let (last, rest) = cpus.split_last()?;
    if let Err(e) = standoff_runtime::rt::pin(rest) {
        tracing::warn!("demo: {e}; nothing pinned");
        return None;
    }
    println!(
        "  busy polling: the servo thread has CPU {last} to itself; the arm and hand controller run on {rest:?}"
    );
    Some(*last)
}

/// Run the embedded demo: sim-arm, the scripted hand controller and the servo loop on loopback.
pub fn run(args: &DemoArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.size > 0.0 && args.size < 0.3 && args.speed > 0.0 && args.speed <= 0.2,
        "--size must be in (0, 0.3) m and --speed in (0, 0.2] m/s"
    );
    let url_text = args
        .lcm_url
        .clone()
        .or_else(|| std::env::var("LCM_DEFAULT_URL").ok())
        .unwrap_or_else(|| standoff_lcm::transport::DEFAULT_URL.to_owned());
    let diamond_time = (2.0 * args.size + 4.0 * args.size * 2f64.sqrt()) / args.speed;
    let duration = args.duration.unwrap_or(diamond_time + 3.0);
    anyhow::ensure!(duration.is_finite() && duration > 1.0, "--duration must be > 1 s");
    let (scene, sim_model, _written) = demo_scene(args, &std::env::temp_dir())?;
    let run_args = demo_run_args(args, &scene, &url_text, duration);
    let mut cycle = cycle_from(&run_args)?;
    let q0 = start_pose(&cycle)?;
    let arm = cycle.config.arm;
    cycle.db.set_joints(arm, &q0)?;
    let q0_arg = q0.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(",");
    let model = cycle.db.arms[arm].model.name.clone();
    println!(
        "standoff demo: scene {}, {} ({model}), its tool in the window, Experiment 1's diamond by teleoperation (avoidance {})",
        run_args.scene,
        cycle.db.arms[arm].name,
        if args.no_avoidance { "OFF" } else { "on" }
    );
    println!("  LCM on {url_text} — any LCM tool on this host sees the traffic (lcm-spy, lcm-logger)");
    let servo_cpu = if args.busy_poll { split_cpus() } else { None };
    // The view first: a refusal comes before any process is started.
    let view = crate::view::ViewSession::open(&args.view, &cycle.db, &["live"])?;
    let _arm = spawn_child(
        "sim-arm",
        &[
            "--arm",
            &sim_model,
            "--q0",
            &q0_arg,
            "--lcm-url",
            &url_text,
            "--duration",
            &format!("{}", duration + 1.5),
        ],
    )?;
    let mut cfg = servo_config(&run_args, &cycle)?;
    cfg.view = view.as_ref().map(|v| v.tap(0, false));
    // The bridge's own reports, for the start and the progress lines.
    let mut lcm = LcmSocket::open(&LcmUrl::parse(&url_text)?)?;
    let stop = Arc::new(AtomicBool::new(false));
    let servo = {
        let stop = Arc::clone(&stop);
        std::thread::Builder::new().name("bridge-servo".into()).spawn(move || {
            if let Some(c) = servo_cpu
                && let Err(e) = standoff_runtime::rt::pin(&[c])
            {
                tracing::warn!("demo: {e}");
            }
            let r = run_with_clearances(&cfg, &mut cycle, &stop);
            stop.store(true, Ordering::Relaxed);
            r
        })?
    };
    // The operator starts once the bridge answers the unit (its first report).
    wait_for_report(&mut lcm, &stop);
    let (size, speed) = (args.size.to_string(), args.speed.to_string());
    let hand = spawn_child(
        "hand-controller",
        &["--profile", "diamond", "--size", &size, "--speed", &speed, "--lcm-url", &url_text],
    )?;
    progress(&mut lcm, &stop, duration);
    let (stats, clear) = servo.join().map_err(|_| anyhow::anyhow!("the servo thread panicked"))??;
    drop(hand);
    println!("done.");
    print_summary(&stats);
    super::run::finish_view(view)?;
    summarize(&stats, &clear, args.stats_json.as_deref())?;
    Ok(ExitCode::SUCCESS)
}

/// Per object, the least clearance and the largest intrusion; and the
/// `--stats-json` document.
fn summarize(
    stats: &crate::servo::ServoStats,
    clear: &crate::servo::Clearances,
    stats_json: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    println!("per object: least clearance d_m, largest intrusion d_r − d_m into its stand-off:");
    for o in &clear.0 {
        let (d, e) = (o.min_clearance_m * 100.0, o.max_intrusion_m * 100.0);
        let note = if e > 0.0 { "" } else { "  (stand-off never entered)" };
        println!("  {:<16} {d:6.2} cm   {:5.2} cm{note}", o.name, e.max(0.0));
    }
    if let Some(p) = stats_json {
        let mut doc = serde_json::to_value(*stats)?;
        let map = |f: fn(&crate::servo::ObjectClearance) -> f64| -> serde_json::Value {
            serde_json::Value::Object(
                clear.0.iter().map(|o| (o.name.clone(), serde_json::json!(f(o)))).collect(),
            )
        };
        doc["min_clearance_m"] = map(|o| o.min_clearance_m);
        doc["max_intrusion_m"] = map(|o| o.max_intrusion_m);
        std::fs::write(p, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

/// One progress line: the time of the run's `total`, the reference and the
/// achieved tool position, and whether avoidance is acting.
fn print_progress(t: f64, total: f64, report: &AvoidanceReport) {
    let r = &report.reference;
    let c = &report.achieved;
    let worst = report.intrusion.iter().fold(f64::NEG_INFINITY, |m, x| m.max(*x));
    println!(
        "  t {t:5.1} of {total:.0} s  reference y {:6.1} z {:6.1} cm  achieved y {:6.1} z {:6.1} cm  {}",
        r[1] * 100.0,
        r[2] * 100.0,
        c[1] * 100.0,
        c[2] * 100.0,
        if report.guard_acting && !report.guard_link.is_empty() {
            format!(
                "held by the guard: {}, {}, margin {:.2} cm",
                report.guard_link,
                report.guard_object,
                report.guard_margin.max(0.0) * 100.0
            )
        } else if report.applying {
            format!("avoiding (intrusion {:.2} cm)", worst.max(0.0) * 100.0)
        } else {
            "clear".into()
        }
    );
}

/// A demo start at least this far from every singularity (the least of
/// `controller::singularity`'s sines, 0.2 ≈ 11.5°) and from its joint
/// limits (its least room over [`LIMIT_ROOM`]) is taken as it is.
const START_CLEARANCE: f64 = 0.2;

/// Joint-limit room (rad) that counts as clear of the limits for a start.
const LIMIT_ROOM: f64 = 0.5;

/// The demo's start: Exp. 6's pose, the tool tip at the centre of the
/// scene's `window` (the mean of its bars' midpoints), the tool pointing
/// along +x turned 20° about z, solved from the model's home pose with the
/// home pose's arm angle. (The tool's pointing axis is the tool-frame axis
/// nearest W → T at home: x for the RRC arm, z for the iiwa and the Panda.)
/// In rrc-lab, straight along +x, or solved from the scene's initial pose,
/// the configuration ends on joint 5's and 7's limits near the wrist
/// singularity, and the tool misses the diamond's left peak by 4 cm even
/// with nothing in the way. Arm angles, both tool turns and three seeds
/// are tried until a start is [`START_CLEARANCE`] from every singularity
/// and [`LIMIT_ROOM`] from every joint limit. The Panda's first
/// acceptable start from the home pose had joints 1 and 3 0.46 and 0.70
/// rad from their limits: on the diamond's right side they reached them
/// and the arm was held at the leash for 1 111 cycles. The start found
/// from a seed with the base turned 0.5 rad keeps the window at 10.00 cm
/// and is never leashed. The criterion is about the start only; that this
/// start also serves the whole diamond is measured, not guaranteed.
pub fn start_pose(cycle: &Cycle) -> anyhow::Result<controller::JointVector> {
    let db = &cycle.db;
    let a = &db.arms[cycle.config.arm];
    let window = db
        .objects
        .iter()
        .find(|o| o.name == "window")
        .context("the demo needs an object named `window` in the scene (the frame the tool moves in)")?;
    let bars = &db.features[window.features.clone()];
    anyhow::ensure!(!bars.is_empty(), "the scene's `window` has no features");
    let centre = bars.iter().map(|f| f.center).sum::<Vec3>() / bars.len() as f64;
    let v = a.base.rotation * a.model.arm_angle_reference;
    let home = controller::kinematics::forward(&a.model, &a.base, &a.model.home_q);
    // The tool-frame axis that points along W → T at home.
    let along = (home.t - home.w).normalize();
    let r_home = home.tool.rotation.to_rotation_matrix();
    let axis = (0..3)
        .max_by(|&i, &j| {
            let c = |k: usize| r_home.matrix().column(k).dot(&along);
            c(i).total_cmp(&c(j))
        })
        .unwrap_or(0);
    // A rotation taking that tool axis onto world +x.
    let align = match axis {
        0 => nalgebra::Rotation3::identity(),
        1 => nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), -std::f64::consts::FRAC_PI_2),
        _ => nalgebra::Rotation3::from_axis_angle(&Vec3::y_axis(), std::f64::consts::FRAC_PI_2),
    };
    let turn = nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), (-20.0f64).to_radians());
    // The tool turned half a turn about its own axis as well, where the
    // first is out of the wrist's reach (the Panda's joint 6).
    let half = nalgebra::Rotation3::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI);
    let phi = home.arm_angle(&v).phi;
    let solve = |r: &nalgebra::Rotation3<f64>, phi: f64, seed: &controller::JointVector| {
        let target = TaskTarget { position: centre, rotation: *r.matrix(), phi };
        config_control::solve(
            &a.model,
            &a.base,
            seed,
            &target,
            &Params { max_iterations: 3000, reference: v, ..Params::for_model(&a.model) },
        )
    };
    // Seeds: the home pose, and the home pose with its base joint turned
    // a little either way (another branch of the same task coordinates
    // can lie beyond a joint limit from one seed and not from another).
    let seeds: Vec<controller::JointVector> = [0.0, 0.5, -0.5]
        .iter()
        .map(|d| {
            let mut q = a.model.home_q;
            q[0] = (q[0] + d).clamp(a.model.q_min[0], a.model.q_max[0]);
            q
        })
        .collect();
    // How far a start is from every singularity (the least of the sines:
    // `controller::singularity`) and from its joint limits (the least room,
    // over `LIMIT_ROOM`, at most 1), where it is solved exactly.
    let clear_of = |q: &controller::JointVector| {
        let pose = controller::kinematics::forward(&a.model, &a.base, q);
        let sing = controller::singularity::SingularityMeasures::of(&pose, &pose.arm_angle(&v)).min();
        let room = (0..controller::N_JOINTS)
            .map(|i| (q[i] - a.model.q_min[i]).min(a.model.q_max[i] - q[i]))
            .fold(f64::INFINITY, f64::min);
        (sing, room)
    };
    // Clear of both, each in its own measure: 1 when the start is at
    // least START_CLEARANCE from every singularity and LIMIT_ROOM from
    // every joint limit.
    let score = |(sing, room): (f64, f64)| (sing / START_CLEARANCE).min(room / LIMIT_ROOM).min(1.0);
    let mut best: Option<(config_control::Outcome, (f64, f64))> = None;
    // The home arm angle first; where that start is near a singularity
    // (the Panda's wrist, joint 6 at 0.01 rad) or a joint limit, other
    // arm angles and seeds too.
    'search: for dphi in [0.0, 0.4, -0.4, 0.8, -0.8, 1.2, -1.2] {
        for (r, seed) in
            [turn * align, turn * align * half].into_iter().flat_map(|r| seeds.iter().map(move |q| (r, q)))
        {
            let out = solve(&r, phi + dphi, seed);
            let exact = out.residual.max() < 1e-6;
            let clear = if exact { clear_of(&out.q) } else { (-1.0, -1.0) };
            let better = best.as_ref().is_none_or(|(b, c)| {
                if exact {
                    score(clear) > score(*c)
                } else {
                    c.0 < 0.0 && out.residual.max() < b.residual.max()
                }
            });
            if better {
                best = Some((out, clear));
            }
            if best.as_ref().is_some_and(|(_, c)| score(*c) >= 1.0) {
                break 'search;
            }
        }
    }
    let (solve, _) = best.context("no start solved")?;
    anyhow::ensure!(
        solve.residual.max() < 1e-6,
        "could not place the tool in the window (residual {:.3e})",
        solve.residual.max()
    );
    Ok(solve.q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cycle::CycleConfig;

    /// Each shipped demo arm starts with its tool in the window, clear of
    /// every singularity by a sine of [`START_CLEARANCE`] and of every
    /// joint limit by [`LIMIT_ROOM`]. (From the home pose alone the
    /// Panda's joints 1 and 3 started 0.46 and 0.70 rad from their limits,
    /// reached them on the diamond's right side and held the arm at the
    /// leash for 1 111 cycles.)
    #[test]
    fn every_demo_arm_starts_clear_of_singularities_and_joint_limits() {
        for scene in ["rrc-lab", "iiwa-table", "panda-shelf"] {
            let db = controller::scene::Scene::load(scene).unwrap().database; // ok: unit test
            let cycle = Cycle::new(db, CycleConfig::default()).unwrap(); // ok: unit test
            let q = start_pose(&cycle).unwrap(); // ok: unit test
            let a = &cycle.db.arms[0];
            let v = a.base.rotation * a.model.arm_angle_reference;
            let pose = controller::kinematics::forward(&a.model, &a.base, &q);
            let sing = controller::singularity::SingularityMeasures::of(&pose, &pose.arm_angle(&v)).min();
            let room = (0..controller::N_JOINTS)
                .map(|i| (q[i] - a.model.q_min[i]).min(a.model.q_max[i] - q[i]))
                .fold(f64::INFINITY, f64::min);
            assert!(sing >= START_CLEARANCE, "{scene}: a singularity's sine {sing:.3}");
            assert!(room >= LIMIT_ROOM, "{scene}: {room:.3} rad from a joint limit at {q:?}");
        }
    }
}
