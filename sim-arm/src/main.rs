//! `sim-arm`: a thin wrapper over [`sim_arm::server::run`].

#![deny(clippy::cast_possible_truncation)]

use anyhow::Context;
use clap::Parser;
use controller::JointVector;
use controller::model::ArmModel;
use sim_arm::server::{Config, Protocol, Sweep};
use sim_arm::unit::UnitParams;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// A simulated arm control unit: streams status at a fixed rate (it is the
/// loop's clock) and tracks the commands it receives. It speaks standoff's
/// servo protocol (an RRC unit), or stands in for Drake's iiwa driver.
#[derive(Debug, Parser)]
#[command(name = "sim-arm", version)]
struct Cli {
    /// Arm model to simulate: `rrc-k1207i`, `iiwa14`, `panda`, or a model TOML file or URDF (`.urdf`).
    #[arg(long, default_value = "rrc-k1207i")]
    arm: String,
    /// Start configuration, 7 joint angles (rad); default: the model's home pose.
    #[arg(long, value_parser = standoff_runtime::parse::floats_arg::<7>, allow_hyphen_values = true)]
    q0: Option<[f64; 7]>,
    /// The protocol: `standoff` (servo_status_t / servo_command_t),
    /// `drake-iiwa` (lcmt_iiwa_status / lcmt_iiwa_command, as Drake's iiwa
    /// driver in position mode: 200 Hz, no command timeout, its start
    /// guard) or `drake-panda` (lcmt_panda_status / lcmt_panda_command, as
    /// Drake's Franka driver with --control_mode=position: 1 kHz, commands
    /// expire after --expire-sec, a refused one is a reflex).
    #[arg(long, default_value = "standoff", value_parser = protocol_arg)]
    protocol: Protocol,
    /// Status rate (Hz; default 400 as RRC's servo-level interface, 200 for drake-iiwa, 1000 for drake-panda).
    #[arg(long, value_parser = standoff_runtime::parse::unit_rate_arg)]
    rate: Option<f64>,
    /// LCM URL (default: LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0).
    #[arg(long)]
    lcm_url: Option<String>,
    /// Channel the status is published on (default STANDOFF_STATUS, or IIWA_STATUS).
    #[arg(long)]
    status_channel: Option<String>,
    /// Channel commands are read from (default STANDOFF_COMMAND, or IIWA_COMMAND).
    #[arg(long)]
    command_channel: Option<String>,
    /// Joint servo natural frequency ω (rad/s).
    #[arg(long, default_value_t = 30.0)]
    omega: f64,
    /// Joint servo damping ratio ζ.
    #[arg(long, default_value_t = 1.0)]
    zeta: f64,
    /// Periods without a valid command before the watchdog holds position
    /// (drake-iiwa: no watchdog; this caps the jump allowance only).
    #[arg(long, default_value_t = 40)]
    watchdog_periods: u32,
    /// A setpoint may lead the position by at most this many periods at the speed limit.
    #[arg(long, default_value_t = 4.0)]
    jump_periods: f64,
    /// Start in IDLE (brakes on): a HOLD command makes it READY.
    #[arg(long)]
    start_idle: bool,
    /// Play a moving obstacle: JOINT:AMPLITUDE:PERIOD (1-based joint, rad, s); commands are ignored.
    #[arg(long)]
    sweep: Option<String>,
    /// Stop after this many seconds (default: run until Ctrl-C).
    #[arg(long, value_parser = standoff_runtime::parse::seconds_arg)]
    duration: Option<f64>,
    /// Write the run's counters as JSON here at exit.
    #[arg(long)]
    stats_json: Option<std::path::PathBuf>,
    /// For tests: a faulty drake-iiwa unit whose status echoes, as the
    /// commanded position, the setpoint with OFFSET rad added on JOINT
    /// (1-based): JOINT:OFFSET.
    #[arg(long, allow_hyphen_values = true)]
    lie_echo: Option<String>,
    /// drake-panda: a command whose utime is farther than this from the
    /// host's clock is dropped (s; the driver's --expire_sec, default 0.1).
    #[arg(long, default_value_t = 0.1)]
    expire_sec: f64,
    /// A world (a scene file or shipped scene) whose obstacles the bridge
    /// may not know: the proximity sensors its `[[sensor]]` tables declare
    /// on this arm publish what they read of it (docs/sensing.md).
    #[arg(long)]
    world: Option<String>,
    /// The world's arm that is this unit (default: its first).
    #[arg(long)]
    world_arm: Option<String>,
    /// Channel the proximity readings go to.
    #[arg(long, default_value = "STANDOFF_PROXIMITY")]
    proximity_channel: String,
    /// The chance that a reading is not sent (0..1).
    #[arg(long, default_value_t = 0.0)]
    sensor_dropout: f64,
    /// Readings without each sensor's noise σ.
    #[arg(long)]
    no_sensor_noise: bool,
    /// For tests: KIND:SENSOR:FROM:TO, KIND one of silent, nan, stuck,
    /// short (every fifth reading spuriously short); times in s of the
    /// unit's clock. May be repeated.
    #[arg(long)]
    sensor_fault: Vec<String>,
    /// For tests: OBJECT:VX:VY:VZ:FROM:TO, a world object moving at that
    /// velocity (m/s) between two times of the unit's clock (s). May be repeated.
    #[arg(long, allow_hyphen_values = true)]
    world_motion: Vec<String>,
    /// Seed of the sensors' noise and dropouts.
    #[arg(long, default_value_t = 1)]
    sensor_seed: u64,
    /// Opt in to SCHED_FIFO (priority 85) for the servo thread and locked memory; warns when not permitted.
    #[arg(long)]
    realtime: bool,
}

fn protocol_arg(s: &str) -> Result<Protocol, String> {
    standoff_lcm::units::UnitKind::parse(s).map(Protocol::of).map_err(|e| e.to_string())
}

fn parse_sweep(s: &str) -> anyhow::Result<Sweep> {
    let p: Vec<&str> = s.split(':').collect();
    anyhow::ensure!(p.len() == 3, "--sweep takes JOINT:AMPLITUDE:PERIOD");
    let joint: usize = p[0].parse().context("--sweep joint")?;
    let amplitude: f64 = p[1].parse().context("--sweep amplitude")?;
    let period: f64 = p[2].parse().context("--sweep period")?;
    anyhow::ensure!((1..=7).contains(&joint), "--sweep joint must be 1..7");
    anyhow::ensure!(
        amplitude.is_finite() && period.is_finite() && period > 0.0,
        "--sweep needs a finite amplitude and a period > 0"
    );
    Ok(Sweep { joint: joint - 1, amplitude, period })
}

fn parse_lie(s: &str) -> anyhow::Result<(usize, f64)> {
    let (j, off) = s.split_once(':').context("--lie-echo takes JOINT:OFFSET")?;
    let joint: usize = j.parse().context("--lie-echo joint")?;
    let offset: f64 = off.parse().context("--lie-echo offset")?;
    anyhow::ensure!((1..=7).contains(&joint), "--lie-echo joint must be 1..7");
    anyhow::ensure!(offset.is_finite(), "--lie-echo offset must be finite");
    Ok((joint - 1, offset))
}

/// Errors print as one line of causes, never a backtrace (whatever
/// `RUST_BACKTRACE` says): they are the user's to act on.
fn main() -> std::process::ExitCode {
    standoff_runtime::log::init(standoff_runtime::log::DEFAULT_FILTER);
    standoff_runtime::rt::finish("sim-arm", run(Cli::parse()))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let model = ArmModel::load(&cli.arm).context("loading the arm model")?;
    let q0 = match cli.q0 {
        Some(q) => {
            let q = JointVector::from(q);
            model.check_joints(&q).context("--q0")?;
            q
        }
        None => model.home_q,
    };
    let iiwa = cli.protocol == Protocol::DrakeIiwa;
    let panda = cli.protocol == Protocol::DrakePanda;
    let rate = cli.rate.unwrap_or(cli.protocol.kind().status_rate_hz());
    anyhow::ensure!(rate.is_finite() && rate > 0.0 && rate <= 10_000.0, "--rate must be in (0, 10000] Hz");
    let (status_default, command_default) = cli.protocol.kind().channels();
    anyhow::ensure!(
        cli.expire_sec.is_finite() && cli.expire_sec > 0.0 && cli.expire_sec <= 10.0,
        "--expire-sec must be in (0, 10] s"
    );
    let status_channel = cli.status_channel.clone().unwrap_or_else(|| status_default.to_owned());
    let command_channel = cli.command_channel.clone().unwrap_or_else(|| command_default.to_owned());
    anyhow::ensure!(
        cli.omega.is_finite() && cli.omega > 0.0 && cli.zeta.is_finite() && cli.zeta > 0.0,
        "--omega and --zeta must be > 0"
    );
    anyhow::ensure!(cli.jump_periods.is_finite() && cli.jump_periods > 0.0, "--jump-periods must be > 0");
    let duration = match cli.duration {
        Some(d) => Some(
            Duration::try_from_secs_f64(d)
                .map_err(|_| anyhow::anyhow!("--duration {d} s is out of range"))?,
        ),
        None => None,
    };
    let sweep = cli.sweep.as_deref().map(parse_sweep).transpose()?;
    let lie_echo = cli.lie_echo.as_deref().map(parse_lie).transpose()?;
    anyhow::ensure!(lie_echo.is_none() || iiwa, "--lie-echo is for --protocol drake-iiwa");
    let url = standoff_lcm::transport::LcmUrl::resolve(cli.lcm_url.as_deref())?;
    let (stop, watcher) = standoff_runtime::rt::stop_on_signals();
    tracing::info!(
        "{} at {} Hz ({} protocol) at {url}, status on {}, commands on {}{}",
        model.name,
        rate,
        cli.protocol.kind(),
        status_channel,
        command_channel,
        if sweep.is_some() { " (sweeping: commands ignored)" } else { "" }
    );
    let cfg = Config {
        url,
        model,
        q0,
        rate_hz: rate,
        params: UnitParams {
            omega: cli.omega,
            zeta: cli.zeta,
            watchdog_periods: cli.watchdog_periods,
            jump_periods: cli.jump_periods,
            start_idle: cli.start_idle,
            watchdog: !(iiwa || panda),
            // Drake's Franka driver low-passes the commanded position.
            setpoint_lowpass_hz: panda.then_some(30.0),
        },
        status_channel,
        command_channel,
        protocol: cli.protocol,
        duration,
        sweep,
        realtime: cli.realtime,
        lie_echo,
        expire: cli.expire_sec,
    };
    let sensors = match &cli.world {
        None => {
            anyhow::ensure!(
                cli.sensor_fault.is_empty() && cli.world_motion.is_empty(),
                "--sensor-fault and --world-motion need --world"
            );
            None
        }
        Some(file) => {
            let mut world = sim_arm::world::World::load(file, cli.world_arm.as_deref())
                .with_context(|| format!("--world {file}"))?;
            for m in &cli.world_motion {
                world.add_motion(m)?;
            }
            anyhow::ensure!(
                world.model.name == cfg.model.name,
                "--world {file}: its arm is a {}, this unit a {} (--world-arm picks another)",
                world.model.name,
                cfg.model.name
            );
            anyhow::ensure!(
                cli.sensor_dropout.is_finite() && (0.0..=1.0).contains(&cli.sensor_dropout),
                "--sensor-dropout must be within [0, 1]"
            );
            let faults =
                cli.sensor_fault.iter().map(|f| world.parse_fault(f)).collect::<Result<Vec<_>, _>>()?;
            tracing::info!(
                "world {file}: {} proximity sensors on {}",
                world.sensors.len(),
                cli.proximity_channel
            );
            let feed = sim_arm::world::Feed::new(
                world,
                faults,
                cli.sensor_dropout,
                !cli.no_sensor_noise,
                cli.sensor_seed,
            );
            Some((feed, cli.proximity_channel.clone()))
        }
    };
    let stats = sim_arm::server::run_with(cfg, sensors, Arc::clone(&stop))?;
    stop.store(true, Ordering::Relaxed);
    let _ = watcher.join();
    eprintln!("sim-arm: {}", serde_json::to_string(&stats)?);
    if let Some(path) = cli.stats_json {
        std::fs::write(&path, serde_json::to_string_pretty(&stats)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
