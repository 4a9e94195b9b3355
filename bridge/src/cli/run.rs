//! `bridge run`: the bridge in the servo loop of a real or simulated arm unit.

use crate::cycle::{Cycle, CycleConfig};
use crate::servo::{Progress, ServoConfig, ServoStats, run as serve};
use anyhow::Context;
use clap::Args;
use controller::avoidance::{AvoidanceParams, Gains};
use controller::scene::Scene;
use controller::sensing::SensingParams;
use standoff_lcm::transport::LcmUrl;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// `bridge run`'s options.
#[derive(Debug, Args, Clone)]
// A negative number is a value (`--size -1` is refused by its range, not
// read as an unknown flag).
#[command(allow_negative_numbers = true)]
pub struct RunArgs {
    /// LCM URL (default: LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0).
    #[arg(long)]
    pub lcm_url: Option<String>,
    /// The arm unit's protocol: `standoff` (sim-arm, an RRC unit),
    /// `drake-iiwa` (Drake's iiwa driver) or `drake-panda` (Drake's Franka
    /// driver, position mode): `docs/real-arms.md`; default: the scene's
    /// `unit` for the arm, else standoff.
    #[arg(long, value_parser = unit_arg)]
    pub unit: Option<String>,
    /// Channel of the arm unit's status, the loop's clock (default:
    /// STANDOFF_STATUS, IIWA_STATUS for drake-iiwa, PANDA_STATUS for
    /// drake-panda).
    #[arg(long)]
    pub status_channel: Option<String>,
    /// Channel the servo commands go to (default: STANDOFF_COMMAND,
    /// IIWA_COMMAND for drake-iiwa, PANDA_COMMAND for drake-panda).
    #[arg(long)]
    pub command_channel: Option<String>,
    /// Channel of teleoperation commands (hand controller).
    #[arg(long, default_value = "STANDOFF_TELEOP")]
    pub teleop_channel: String,
    /// Channel of operator parameter commands (avoidance on/off, d_r, threshold).
    #[arg(long, default_value = "STANDOFF_PARAMETER_COMMAND")]
    pub parameter_channel: String,
    /// Channel of trajectory commands (task-space goals).
    #[arg(long, default_value = "STANDOFF_TRAJECTORY")]
    pub trajectory_channel: String,
    /// Channel of the proximity sensors' readings (`standoff_range_t`; the
    /// scene's `[[sensor]]` tables say what they are: docs/sensing.md).
    #[arg(long, default_value = "STANDOFF_PROXIMITY")]
    pub proximity_channel: String,
    /// Where depth-camera clouds come in (`standoff_point_cloud_t` on
    /// STANDOFF_CLOUD; a URL of their own, so that their fragments never
    /// reach the servo loop's socket). Used when the scene declares a
    /// `[[camera]]`.
    #[arg(long, default_value = "udpm://239.255.76.67:7668?ttl=0")]
    pub cloud_url: String,
    /// Ignore the proximity sensors and cameras (the scene's sensed obstacles stay empty).
    #[arg(long)]
    pub no_sensing: bool,
    /// A sensor whose last reading is older than this is silent (s): its
    /// last obstacle is held and the arm slows (docs/sensing.md).
    #[arg(long, default_value_t = 0.1)]
    pub sensor_max_age: f64,
    /// Reports go to PREFIX_DETECTION, PREFIX_AVOIDANCE, PREFIX_TIMING, PREFIX_PARAMETERS.
    #[arg(long, default_value = "STANDOFF")]
    pub report_prefix: String,
    /// Publish the reports every N cycles (10: 40 Hz at 400 Hz).
    #[arg(long, default_value_t = 10)]
    pub report_every: u64,
    /// Scene: a shipped scene (`rrc-lab`, `rrc-cell`, `ranger`, `iiwa-table`, `panda-shelf`) or a scene TOML file.
    #[arg(long, default_value = "rrc-lab")]
    pub scene: String,
    /// The active arm: index or name in the scene.
    #[arg(long, default_value = "0")]
    pub arm: String,
    /// Proportional gain k_p of every coordinate.
    #[arg(long, default_value_t = controller::avoidance::DEFAULT_KP)]
    pub kp: f64,
    /// Integral gain k_i (1/s) of every coordinate.
    #[arg(long, default_value_t = controller::avoidance::DEFAULT_KI)]
    pub ki: f64,
    /// A global stand-off distance d_r (m) instead of each object's.
    #[arg(long)]
    pub stand_off: Option<f64>,
    /// D (m): the tool-tip zone's length from T (default: the scene's).
    #[arg(long)]
    pub tool_zone: Option<f64>,
    /// Which obstacles each zone sees: `portions`, the obstacle nearest to
    /// the zone's own part of the arm (continuous across zone borders), or
    /// `paper`, each obstacle only in the zone of its nearest arm point
    /// (default: the scene's, which defaults to portions).
    #[arg(long, value_parser = zone_rule_arg)]
    pub zone_rule: Option<controller::detection::ZoneRule>,
    /// d_k (m): the intrusion at which the nonlinear gain reaches 1.
    #[arg(long, default_value_t = 0.005)]
    pub d_k: f64,
    /// Detection threshold (m) (default: the scene's).
    #[arg(long)]
    pub threshold: Option<f64>,
    /// Build the obstacle lists for this threshold (m), so an operator can
    /// raise the detection threshold up to it while running (default: the threshold).
    #[arg(long)]
    pub list_threshold: Option<f64>,
    /// Turn avoidance off (the same commands run without it).
    #[arg(long)]
    pub no_avoidance: bool,
    /// Follow teleop as a planned reference: do not nullify motion into an
    /// intruded tool-tip zone (avoidance alone keeps the arm off).
    #[arg(long)]
    pub no_nullify: bool,
    /// Configuration-control iterations per cycle (at most).
    #[arg(long, default_value_t = 3)]
    pub iterations: usize,
    /// Configuration control stops at this task error (m; rad for the
    /// orientation and arm angle). The default, 1e-6, takes one iteration
    /// in a moving cycle (its error there: ≈ 1e-8); 1e-10 takes two
    /// (docs/performance.md § A warm cycle).
    #[arg(long, default_value_t = controller::config_control::SERVO_TOLERANCE)]
    pub tolerance: f64,
    /// Stop after this many seconds (default: run until Ctrl-C).
    #[arg(long, value_parser = standoff_runtime::parse::seconds_arg)]
    pub duration: Option<f64>,
    /// Record every message in and out as an LCM event log.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Write the timing summary as JSON (cycles, missed, compute_us, response_us, period_us).
    #[arg(long)]
    pub stats_json: Option<PathBuf>,
    /// Follow another arm of the scene as a moving obstacle: NAME=STATUS_CHANNEL (repeatable).
    #[arg(long = "follow", value_name = "NAME=CHANNEL")]
    pub follow: Vec<String>,
    /// Opt in to SCHED_FIFO (priority 80) for the servo thread and locked memory; warns when not permitted.
    #[arg(long)]
    pub realtime: bool,
    /// Keep the servo thread to this CPU (with `--busy-poll`, give it one
    /// to itself: the other threads and processes stay off it only if they
    /// are pinned elsewhere too, e.g. with `taskset`).
    #[arg(long)]
    pub cpu: Option<usize>,
    /// No status line every second on stderr (cycles, missed, least clearance, guard, time left).
    #[arg(long, short)]
    pub quiet: bool,
    /// No throwaway pass of the cycle before each status is due. With it
    /// (the default) the status finds caches warm: about one cycle's compute
    /// more CPU per period, a shorter compute after it (docs/performance.md).
    #[arg(long)]
    pub no_prewarm: bool,
    /// Do not sleep between statuses: poll the socket in a loop, keeping
    /// one core at 100 % for a shorter, steadier compute (the CPU never
    /// idles, so caches stay warm; docs/performance.md § A warm cycle).
    #[arg(long)]
    pub busy_poll: bool,
    /// Query every obstacle pair afresh each cycle instead of carrying
    /// bounds from the last cycle (the same report either way; for timing
    /// the difference: docs/performance.md).
    #[arg(long)]
    pub fresh_detection: bool,
    /// The hard clearance guard's settings.
    #[command(flatten)]
    pub safety: SafetyArgs,
    /// The 3-D view (`--rerun`, `--rrd FILE`).
    #[command(flatten)]
    pub view: crate::view::ViewArgs,
}

/// The hard clearance guard and what may be changed over the wire
/// (`docs/safety.md`).
#[derive(Debug, Args, Clone, PartialEq)]
pub struct SafetyArgs {
    /// Each object's hard floor as a fraction of its stand-off d_r: no
    /// command brings any part of the arm nearer (the guard cuts the step).
    #[arg(long, default_value_t = 0.5)]
    pub floor_fraction: f64,
    /// No floor below this (m; at least 0.01).
    #[arg(long, default_value_t = 0.02)]
    pub min_floor: f64,
    /// How far the unit may lag off the commanded path (m, any arm point).
    #[arg(long, default_value_t = 0.002)]
    pub servo_error: f64,
    /// How fast other arms' links and sensed obstacles may move (m/s), for
    /// the guard's margins and the growth of a sensed obstacle (docs/sensing.md).
    #[arg(long, default_value_t = 0.25)]
    pub obstacle_speed: f64,
    /// The deceleration (m/s², at any arm point) a stop can be relied on for:
    /// approach speed is capped at √(2·a·(d − floor)).
    #[arg(long, default_value_t = 4.0)]
    pub stop_deceleration: f64,
    /// Turn the hard guard off. For simulation studies only: with avoidance
    /// off as well, commands then go where they point, into obstacles too.
    #[arg(long)]
    pub no_guard: bool,
    /// Accept parameter commands that turn avoidance off (refused by default:
    /// anyone on the network could send one).
    #[arg(long)]
    pub allow_remote_avoidance_off: bool,
    /// Accept gains outside the Popov-stable range for the stated inner
    /// loop (a = 40, b = 400: `docs/avoidance.md`; check with `bridge stability`).
    #[arg(long)]
    pub allow_unstable_gains: bool,
    /// Take teleop, trajectory and parameter commands from these sources:
    /// ADDRESS, ADDRESS/BITS, `local` (this host) or `any` (repeatable;
    /// default: this host only).
    #[arg(long = "allow-from", value_name = "SOURCE")]
    pub allow_from: Vec<String>,
    /// The operator's limits: tool speed (m/s) teleop and trajectories may ask for.
    #[arg(long, default_value_t = 0.25)]
    pub max_tool_speed: f64,
    /// Tool turn rate (rad/s) teleop and trajectories may ask for.
    #[arg(long, default_value_t = 1.0)]
    pub max_tool_turn_rate: f64,
    /// Arm-angle rate (rad/s, the elbow's self-motion) teleop may ask for.
    #[arg(long, default_value_t = 0.5)]
    pub max_arm_angle_rate: f64,
    /// The leash (m): teleop may not take the commanded tool position farther
    /// than this from where the arm is.
    #[arg(long, default_value_t = 0.05)]
    pub leash: f64,
}

impl Default for SafetyArgs {
    fn default() -> Self {
        let g = controller::guard::GuardParams::default();
        let c = CycleConfig::default();
        SafetyArgs {
            floor_fraction: g.floor_fraction,
            min_floor: g.min_floor,
            servo_error: g.servo_error,
            obstacle_speed: g.obstacle_speed,
            stop_deceleration: g.stop_deceleration,
            no_guard: false,
            allow_remote_avoidance_off: false,
            allow_unstable_gains: false,
            allow_from: Vec::new(),
            max_tool_speed: c.max_linear_rate,
            max_tool_turn_rate: c.max_angular_rate,
            max_arm_angle_rate: c.max_arm_angle_rate,
            leash: c.leash,
        }
    }
}

impl SafetyArgs {
    /// The guard's parameters, validated.
    pub fn guard(&self) -> anyhow::Result<controller::guard::GuardParams> {
        let g = controller::guard::GuardParams {
            floor_fraction: self.floor_fraction,
            min_floor: self.min_floor,
            servo_error: self.servo_error,
            obstacle_speed: self.obstacle_speed,
            stop_deceleration: self.stop_deceleration,
            enabled: !self.no_guard,
            ..controller::guard::GuardParams::default()
        };
        g.validate().context("the hard guard's settings")?;
        Ok(g)
    }
}

pub use controller::avoidance::stability::{INNER_A, INNER_B};

/// One of [`crate::protocol::UNITS`] (for `--unit`).
pub fn unit_arg(s: &str) -> Result<String, String> {
    if crate::protocol::UnitKind::parse(s).is_ok() {
        Ok(s.to_owned())
    } else {
        Err(crate::protocol::UnknownUnit(s.to_owned()).to_string())
    }
}

impl RunArgs {
    /// The unit protocol: `--unit`, else the scene's for the arm, else standoff.
    pub fn unit(&self, cycle: &Cycle) -> anyhow::Result<String> {
        if let Some(u) = &self.unit {
            return Ok(u.clone());
        }
        let scene = Scene::load(&self.scene)?;
        match scene.units.get(cycle.config.arm).cloned().flatten() {
            Some(u) => {
                unit_arg(&u).map_err(|e| anyhow::anyhow!("{}: arm {}: {e}", self.scene, cycle.config.arm))
            }
            None => Ok("standoff".to_owned()),
        }
    }

    /// The status and command channels: as given, else the unit's defaults.
    pub fn channels(&self, unit: &str) -> (String, String) {
        use crate::protocol::UnitKind;
        let (s, c) = UnitKind::parse(unit).unwrap_or(UnitKind::Standoff).channels();
        (
            self.status_channel.clone().unwrap_or_else(|| s.to_owned()),
            self.command_channel.clone().unwrap_or_else(|| c.to_owned()),
        )
    }
}

/// `portions` | `paper` (for `--zone-rule`).
pub fn zone_rule_arg(s: &str) -> Result<controller::detection::ZoneRule, String> {
    use controller::detection::ZoneRule;
    match s {
        "portions" => Ok(ZoneRule::Portions),
        "paper" => Ok(ZoneRule::NearestPoint),
        other => Err(format!("`{other}` is not one of portions, paper")),
    }
}

fn positive(name: &str, x: f64) -> anyhow::Result<f64> {
    anyhow::ensure!(x.is_finite() && x >= 0.0, "{name} must be a finite number ≥ 0, got {x}");
    Ok(x)
}

/// Build the cycle from the arguments (shared with `bridge demo`).
pub fn cycle_from(args: &RunArgs) -> anyhow::Result<Cycle> {
    let scene = Scene::load(&args.scene)?;
    let mut db = scene.database;
    let arm = match args.arm.parse::<usize>() {
        Ok(i) if i < db.arms.len() => i,
        Ok(i) => anyhow::bail!("--arm {i}: the scene has {} arms", db.arms.len()),
        Err(_) => db.arm_index(&args.arm)?,
    };
    if let Some(d) = args.tool_zone {
        db.tool_zone = positive("--tool-zone", d)?;
    }
    if let Some(t) = args.threshold {
        db.threshold = positive("--threshold", t)?;
    }
    if let Some(r) = args.zone_rule {
        db.set_zone_rule(r);
    }
    let threshold = db.threshold;
    if let Some(l) = args.list_threshold {
        let l = positive("--list-threshold", l)?;
        anyhow::ensure!(
            l >= threshold,
            "--list-threshold {l} m is below the detection threshold {threshold} m"
        );
        db.threshold = l;
    }
    if args.threshold.is_some() || args.list_threshold.is_some() {
        db.build_lists();
    }
    let avoidance = avoidance_params(args)?;
    if let (Some(d), t) = (avoidance.stand_off, db.threshold) {
        anyhow::ensure!(d <= t, "--stand-off {d} m is beyond the detection threshold {t} m");
    }
    anyhow::ensure!(args.iterations > 0, "--iterations must be ≥ 1");
    anyhow::ensure!(
        args.sensor_max_age.is_finite() && (0.001..=10.0).contains(&args.sensor_max_age),
        "--sensor-max-age {} s must be within [0.001, 10]",
        args.sensor_max_age
    );
    let mut cycle = Cycle::new(
        db,
        CycleConfig {
            arm,
            avoidance,
            iterations: args.iterations,
            tolerance: args.tolerance,
            nullify_teleop: !args.no_nullify,
            guard: args.safety.guard()?,
            allow_remote_avoidance_off: args.safety.allow_remote_avoidance_off,
            max_linear_rate: args.safety.max_tool_speed,
            max_angular_rate: args.safety.max_tool_turn_rate,
            max_arm_angle_rate: args.safety.max_arm_angle_rate,
            leash: args.safety.leash,
            coherent_detection: !args.fresh_detection,
            sensing: SensingParams {
                enabled: !args.no_sensing,
                max_age: args.sensor_max_age,
                ..SensingParams::default()
            },
            ..CycleConfig::default()
        },
    )?;
    // The lists cover `--list-threshold`; detection uses the threshold.
    cycle.db.threshold = threshold;
    Ok(cycle)
}

/// The avoidance settings of `bridge run`'s options, with gains that must
/// keep the outer loop Popov-stable (eqs. 19–21) unless the operator says
/// otherwise.
fn avoidance_params(args: &RunArgs) -> anyhow::Result<AvoidanceParams> {
    let mut avoidance = AvoidanceParams {
        gains: Gains::uniform(positive("--kp", args.kp)?, positive("--ki", args.ki)?),
        enabled: !args.no_avoidance,
        stand_off: args
            .stand_off
            .map(|d| {
                anyhow::ensure!(d.is_finite() && d > 0.0, "--stand-off must be a finite number > 0, got {d}");
                Ok(d)
            })
            .transpose()?,
        ..AvoidanceParams::default()
    };
    avoidance.loops.d_k = positive("--d-k", args.d_k)?;
    // The PI gains must keep the loop Popov-stable (eqs. 19–21) with the
    // inner loop we state (a = 2ξω = 40, b = ω² = 400: `docs/avoidance.md`).
    let popov = controller::avoidance::stability::Loop::new(INNER_A, INNER_B, args.kp, args.ki)
        .map_err(|e| anyhow::anyhow!("--kp/--ki: {e}"))?
        .popov();
    anyhow::ensure!(
        popov.gain_range_stable || args.safety.allow_unstable_gains,
        "--kp {} --ki {}: k_max = {:.3} ≤ 1, outside the Popov-stable range for the inner loop a = {INNER_A}, b = {INNER_B} \
         (`bridge stability --a {INNER_A} --b {INNER_B} --kp {} --ki {}`); --allow-unstable-gains to run anyway",
        args.kp,
        args.ki,
        popov.k_max.unwrap_or(f64::INFINITY),
        args.kp,
        args.ki
    );
    Ok(avoidance)
}

/// The servo loop's configuration from the command line (channels, timing, recording).
pub fn servo_config(args: &RunArgs, cycle: &Cycle) -> anyhow::Result<ServoConfig> {
    let unit = args.unit(cycle)?;
    let (status_channel, command_channel) = args.channels(&unit);
    let mut other_arms = Vec::new();
    for f in &args.follow {
        let (name, channel) =
            f.split_once('=').with_context(|| format!("--follow {f}: expected NAME=CHANNEL"))?;
        let arm = cycle.db.arm_index(name).with_context(|| format!("--follow {f}"))?;
        anyhow::ensure!(arm != cycle.config.arm, "--follow {f}: that is the active arm");
        anyhow::ensure!(channel != status_channel, "--follow {f}: that is the active arm's status channel");
        other_arms.push((channel.to_owned(), arm));
    }
    // LCM channel names are at most 63 bytes: refuse a longer one now
    // rather than never sending on it.
    let prefix_longest = format!("{}_PARAMETERS", args.report_prefix);
    for (flag, name) in [
        ("--status-channel", status_channel.as_str()),
        ("--command-channel", &command_channel),
        ("--teleop-channel", &args.teleop_channel),
        ("--parameter-channel", &args.parameter_channel),
        ("--trajectory-channel", &args.trajectory_channel),
        ("--proximity-channel", &args.proximity_channel),
        ("--report-prefix (with _PARAMETERS)", &prefix_longest),
    ] {
        anyhow::ensure!(
            !name.is_empty() && name.len() <= standoff_lcm::datagram::MAX_CHANNEL && !name.contains('\0'),
            "{flag} `{name}`: an LCM channel name is 1 to {} bytes without NUL",
            standoff_lcm::datagram::MAX_CHANNEL
        );
    }
    for (c, _) in &other_arms {
        anyhow::ensure!(
            c.len() <= standoff_lcm::datagram::MAX_CHANNEL,
            "--follow channel `{c}` is longer than {} bytes",
            standoff_lcm::datagram::MAX_CHANNEL
        );
    }
    let allow = if args.safety.allow_from.is_empty() {
        standoff_lcm::trust::AllowList::local()
    } else {
        standoff_lcm::trust::AllowList::parse(&args.safety.allow_from).context("--allow-from")?
    };
    Ok(ServoConfig {
        allow,
        other_arms,
        url: LcmUrl::resolve(args.lcm_url.as_deref())?,
        status_channel,
        command_channel,
        unit,
        teleop_channel: args.teleop_channel.clone(),
        parameter_channel: args.parameter_channel.clone(),
        trajectory_channel: args.trajectory_channel.clone(),
        proximity_channel: args.proximity_channel.clone(),
        clouds: None,
        report_prefix: args.report_prefix.clone(),
        report_every: args.report_every,
        duration: match args.duration {
            Some(d) => Some(
                Duration::try_from_secs_f64(d)
                    .map_err(|_| anyhow::anyhow!("--duration {d} s is out of range"))?,
            ),
            None => None,
        },
        record: args.record.clone(),
        progress: None,
        prewarm: !args.no_prewarm,
        busy_poll: args.busy_poll,
        view: None,
    })
}

/// The once-a-second status line: read from the loop's counters on this
/// thread, never formatted on the servo thread.
fn status_line(p: &Progress, t: f64, duration: Option<f64>) -> String {
    let clear = p.min_clearance();
    let clear = if clear.is_finite() { format!("{:.1} cm", clear * 100.0) } else { "—".to_owned() };
    let left = match duration {
        Some(d) => format!("{t:.0}/{d:.0} s, {:.0} s left", (d - t).max(0.0)),
        None => format!("{t:.0} s"),
    };
    format!(
        "bridge: {left}  cycles {}  missed {}  least clearance {clear}  guard {}",
        p.cycles.load(Ordering::Relaxed),
        p.missed.load(Ordering::Relaxed),
        p.guard_cycles.load(Ordering::Relaxed),
    )
}

/// Print the summary a user sees at exit.
pub fn print_summary(s: &ServoStats) {
    println!(
        "cycles {}  missed {}  overruns {}  bad status {}  bad teleop {}  bad datagrams {}",
        s.cycles, s.missed, s.overruns, s.bad_status, s.bad_teleop, s.bad_datagrams
    );
    println!(
        "parameters: {} applied, {} refused, {} bad  trajectories: {} accepted, {} refused, {} bad",
        s.parameters_applied,
        s.parameters_refused,
        s.bad_parameters,
        s.trajectories_accepted,
        s.trajectories_refused,
        s.bad_trajectory
    );
    for (name, p) in [("compute", s.compute_us), ("response", s.response_us), ("period", s.period_us)] {
        println!(
            "{name:>9} µs: p50 {:8.1}  p99 {:8.1}  p99.9 {:8.1}  max {:8.1}",
            p.p50, p.p99, p.p999, p.max
        );
    }
    if let Some(c) = s.min_clearance_m {
        println!("minimum clearance: {:.1} cm", c * 100.0);
    }
    if s.guard_cycles > 0 || s.guard_inside > 0 {
        println!(
            "hard guard: cut the step in {} cycles ({} started at a floor); least margin to a floor {:.1} cm",
            s.guard_cycles,
            s.guard_inside,
            s.guard_min_margin_m.unwrap_or(0.0) * 100.0
        );
    }
    if s.stalls > 0 || s.sent_refused > 0 {
        println!(
            "stalls (the operator asked for motion, the fence held the arm over 0.5 s): {}  commands held by the last check: {}",
            s.stalls, s.sent_refused
        );
    }
    if s.unit.echo_untrusted > 0 {
        println!("the unit's applied-command echo was not believed in {} statuses", s.unit.echo_untrusted);
    }
}

/// Close the view (if any) and say what it drew.
pub(crate) fn finish_view(view: Option<crate::view::ViewSession>) -> anyhow::Result<()> {
    if let Some(v) = view {
        let what = v.what().to_owned();
        let s = v.finish()?;
        if s.dropped == 0 {
            eprintln!("3-D view: {} frames to {what}", s.frames);
        } else {
            eprintln!(
                "3-D view: {} frames to {what}; {} cycles not drawn (the view fell behind the loop)",
                s.frames, s.dropped
            );
        }
    }
    Ok(())
}

/// Run the bridge until `--duration` passes or a signal stops it.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let mut cycle = cycle_from(args)?;
    let mut cfg = servo_config(args, &cycle)?;
    let view = crate::view::ViewSession::open(&args.view, &cycle.db, &["live"])?;
    cfg.view = view.as_ref().map(|v| v.tap(0, false));
    let progress = std::sync::Arc::new(Progress::new());
    cfg.progress = Some(progress.clone());
    let (stop, watcher) = standoff_runtime::rt::stop_on_signals();
    // Depth cameras: their clouds on a thread and a URL of their own.
    let clouds = if cycle.db.clouds.is_empty() || args.no_sensing {
        None
    } else {
        let url = LcmUrl::parse(&args.cloud_url).context("--cloud-url")?;
        let a = &cycle.db.arms[cycle.config.arm];
        let cameras = crate::servo::cloud::Cameras {
            cameras: cycle.db.clouds.iter().map(|c| c.camera.clone()).collect(),
            model: a.model.clone(),
            base: a.base,
        };
        let cloud_stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (link, handle) = crate::servo::cloud::spawn(&url, cameras, std::sync::Arc::clone(&cloud_stop))?;
        tracing::info!(
            "{} depth cameras: clouds on {} at {url}",
            cycle.db.clouds.len(),
            crate::servo::cloud::CLOUD_CHANNEL
        );
        cfg.clouds = Some(link);
        Some((cloud_stop, handle))
    };
    tracing::info!(
        "serving arm {} of {} at {}: statuses on {}, commands on {} (unit protocol {}, avoidance {}, guard {})",
        cycle.db.arms[cycle.config.arm].name,
        args.scene,
        cfg.url,
        cfg.status_channel,
        cfg.command_channel,
        cfg.unit,
        if args.no_avoidance { "off" } else { "on" },
        if cycle.config.guard.enabled { "on" } else { "off" },
    );
    tracing::info!(
        "operator inputs on {}, {}, {} from {}; reports on {}_* every {} cycles",
        cfg.teleop_channel,
        cfg.trajectory_channel,
        cfg.parameter_channel,
        cfg.allow,
        cfg.report_prefix,
        cfg.report_every
    );
    let unit = crate::protocol::by_name(&cfg.unit, &cycle.db.arms[cycle.config.arm].model)?;
    tracing::info!("{} gives: {}", unit.name(), unit.provides());
    let realtime = args.realtime;
    let cpu = args.cpu;
    if let Some(c) = cpu {
        let allowed = standoff_runtime::rt::allowed_cpus().map_err(anyhow::Error::msg)?;
        anyhow::ensure!(allowed.contains(&c), "--cpu {c}: this process may run on CPUs {allowed:?} only");
    }
    let heard_on = format!("{} at {}", cfg.status_channel, cfg.url);
    let servo = std::thread::Builder::new().name("bridge-servo".into()).spawn(move || {
        if realtime {
            standoff_runtime::rt::apply(80, "bridge");
        }
        if let Some(c) = cpu {
            match standoff_runtime::rt::pin(&[c]) {
                Ok(()) => tracing::info!("the servo thread runs on CPU {c}"),
                Err(e) => tracing::warn!("bridge: {e}; the servo thread runs where the kernel puts it"),
            }
        }
        let r = serve(&cfg, &mut cycle, &stop);
        stop.store(true, Ordering::Relaxed);
        r
    })?;
    let start = std::time::Instant::now();
    let mut next = Duration::from_secs(1);
    while !servo.is_finished() {
        std::thread::sleep(Duration::from_millis(50));
        if !args.quiet && start.elapsed() >= next {
            eprintln!("{}", status_line(&progress, start.elapsed().as_secs_f64(), args.duration));
            next += Duration::from_secs(1);
        }
    }
    let stats = servo.join().map_err(|_| anyhow::anyhow!("the servo thread panicked"))??;
    if let Some((cloud_stop, handle)) = clouds {
        cloud_stop.store(true, Ordering::Relaxed);
        let _ = handle.join();
    }
    let _ = watcher.join();
    print_summary(&stats);
    finish_view(view)?;
    if let Some(p) = &args.stats_json {
        std::fs::write(p, serde_json::to_string_pretty(&stats)?)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    if stats.cycles == 0 {
        eprintln!("bridge: no arm unit was served: no valid status came on {heard_on}");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)] // test code
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        run: RunArgs,
    }

    fn args(a: &[&str]) -> RunArgs {
        Cli::try_parse_from(std::iter::once("bridge").chain(a.iter().copied())).unwrap().run // ok: unit test
    }

    #[test]
    fn the_unit_comes_from_the_flag_else_the_scene_else_standoff() {
        let dir = std::env::temp_dir().join(format!("standoff-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap(); // ok: unit test
        let text = controller::scene::builtin_text("iiwa-table").unwrap(); // ok: unit test
        let with = dir.join("iiwa.toml");
        std::fs::write(
            &with,
            text.replacen("model = \"iiwa14\"", "model = \"iiwa14\"\nunit = \"drake-iiwa\"", 1),
        )
        .unwrap(); // ok: unit test
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, text.replacen("model = \"iiwa14\"", "model = \"iiwa14\"\nunit = \"franka\"", 1))
            .unwrap(); // ok: unit test
        let unit = |a: &RunArgs| {
            let cycle = cycle_from(a).unwrap(); // ok: unit test
            a.unit(&cycle)
        };
        let scene = with.to_str().unwrap(); // ok: unit test
        assert_eq!(unit(&args(&["--scene", scene])).unwrap(), "drake-iiwa"); // ok: unit test
        assert_eq!(args(&["--scene", scene]).channels("drake-iiwa").0, "IIWA_STATUS");
        assert_eq!(
            args(&["--scene", scene]).channels("drake-panda"),
            ("PANDA_STATUS".into(), "PANDA_COMMAND".into())
        );
        assert_eq!(unit(&args(&["--scene", scene, "--unit", "standoff"])).unwrap(), "standoff"); // ok: unit test
        assert_eq!(unit(&args(&["--scene", "iiwa-table"])).unwrap(), "standoff"); // ok: unit test
        let e = unit(&args(&["--scene", bad.to_str().unwrap()])).unwrap_err().to_string(); // ok: unit test
        assert!(e.contains("known are standoff, drake-iiwa"), "{e}");
        assert!(Cli::try_parse_from(["bridge", "--unit", "franka"]).is_err());
    }
}
