//! `hand-controller`: publishes scripted teleoperation as LCM `teleop_command_t`.

#![deny(clippy::cast_possible_truncation)]

use anyhow::Context;
use clap::{Parser, ValueEnum};
use hand_controller::profile::Profile;
use standoff_lcm::codec::LcmType;
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::TeleopCommand;
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Kind {
    /// Experiment 1's diamond in the y–z plane (--size, --speed).
    Diamond,
    /// Out and back along one task coordinate (--axis, --size, --speed).
    Sweep,
}

/// The hand controller: publishes teleoperation commands on LCM at a fixed
/// rate — scripted (the emulator: a profile or a TOML script, dead-man held,
/// released at the end), or live from the keyboard with the operator's
/// panel (--keyboard).
#[derive(Debug, Parser)]
#[command(name = "hand-controller", version)]
struct Cli {
    /// A built-in profile (ignored with --script).
    #[arg(long, value_enum, default_value = "diamond")]
    profile: Kind,
    /// A TOML script of segments instead (see the README).
    #[arg(long)]
    script: Option<std::path::PathBuf>,
    /// Diamond half-diagonal, or sweep amplitude (m or rad).
    #[arg(long, default_value_t = 0.2)]
    size: f64,
    /// Speed along the profile (m/s or rad/s).
    #[arg(long, default_value_t = 0.05)]
    speed: f64,
    /// Sweep coordinate: 0–6 for x, y, z, roll, pitch, yaw (world rotation vector), arm angle.
    #[arg(long, default_value_t = 0)]
    axis: usize,
    /// Commands per second.
    #[arg(long, default_value_t = 50.0, value_parser = standoff_runtime::parse::command_rate_arg)]
    rate: f64,
    /// LCM URL (default: LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0).
    #[arg(long)]
    lcm_url: Option<String>,
    /// Channel the teleop commands go to.
    #[arg(long, default_value = "STANDOFF_TELEOP")]
    channel: String,
    /// Print the profile and exit without publishing.
    #[arg(long)]
    dry_run: bool,
    /// Live keyboard teleoperation with the operator's panel (needs a terminal; keys are listed on screen and in the README).
    #[arg(long, conflicts_with_all = ["script", "dry_run"])]
    keyboard: bool,
    /// Gamepad teleoperation (built with `--features gamepad`; right bumper is the dead-man).
    #[arg(long, conflicts_with_all = ["script", "dry_run", "keyboard"])]
    gamepad: bool,
    /// Keyboard mode: seconds a motion key keeps moving after its last press or auto-repeat.
    #[arg(long, default_value_t = 0.6)]
    key_hold: f64,
    /// Keyboard mode: channel of parameter commands to the bridge.
    #[arg(long, default_value = "STANDOFF_PARAMETER_COMMAND")]
    parameter_channel: String,
    /// Keyboard mode: the bridge's report prefix (PREFIX_DETECTION, …).
    #[arg(long, default_value = "STANDOFF")]
    report_prefix: String,
}

/// The largest script file read (1 MiB: over 20 000 segments).
const MAX_SCRIPT_BYTES: u64 = 1024 * 1024;

/// Errors print as one line of causes, never a backtrace (whatever
/// `RUST_BACKTRACE` says): they are the user's to act on.
fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    // The keyboard panel owns the terminal: no log there unless asked for.
    standoff_runtime::log::init(if cli.keyboard { "off" } else { standoff_runtime::log::DEFAULT_FILTER });
    standoff_runtime::rt::finish("hand-controller", run(cli))
}

/// The keyboard mode (the panel in this terminal).
fn keyboard(cli: &Cli) -> anyhow::Result<()> {
    anyhow::ensure!(
        cli.key_hold.is_finite() && (0.05..=2.0).contains(&cli.key_hold),
        "--key-hold must be in [0.05, 2] s"
    );
    anyhow::ensure!(
        cli.speed.is_finite() && cli.speed > 0.0 && cli.speed <= 0.2,
        "--speed must be in (0, 0.2] m/s"
    );
    let cfg = hand_controller::live::LiveConfig {
        url: LcmUrl::resolve(cli.lcm_url.as_deref())?,
        teleop_channel: cli.channel.clone(),
        parameter_channel: cli.parameter_channel.clone(),
        report_prefix: cli.report_prefix.clone(),
        rate: cli.rate,
        speed: cli.speed,
        hold: cli.key_hold,
    };
    hand_controller::live::run(&cfg)?;
    Ok(())
}

/// Play `profile` as teleop commands at the configured rate, then release
/// the dead-man.
fn play(cli: &Cli, profile: &Profile) -> anyhow::Result<()> {
    let url = LcmUrl::resolve(cli.lcm_url.as_deref())?;
    let mut socket = LcmSocket::open(&url)?;
    tracing::info!(
        "playing {} segments ({:.1} s) on {} at {url}, {} Hz",
        profile.segments.len(),
        profile.segments.iter().map(|s| s.duration).sum::<f64>(),
        cli.channel,
        cli.rate
    );
    let period = Duration::from_secs_f64(1.0 / cli.rate);
    let start = Instant::now();
    let mut seq = 0i64;
    let mut bytes = Vec::new();
    let mut send = |c: &TeleopCommand| -> anyhow::Result<()> {
        bytes.clear();
        c.encode(&mut bytes);
        socket.publish(&cli.channel, &bytes).context("channel name")?;
        anyhow::ensure!(socket.send_errors == 0, "the socket refused to send");
        Ok(())
    };
    loop {
        let t = start.elapsed().as_secs_f64();
        let Some(seg) = profile.at(t) else { break };
        seq += 1;
        let utime = standoff_runtime::clock::utime();
        let c = TeleopCommand {
            utime,
            sequence: seq,
            enable: seg.enable,
            mode: TeleopCommand::MODE_RATE,
            tool: [seg.rate[0], seg.rate[1], seg.rate[2], seg.rate[3], seg.rate[4], seg.rate[5]],
            arm_angle: seg.rate[6],
            buttons: 0,
        };
        send(&c)?;
        // Deadline of the next command: start + seq periods (seq ≥ 1 here).
        let next = start + period.saturating_mul(u32::try_from(seq).unwrap_or(u32::MAX));
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    // Release the dead-man a few times so the bridge holds at once.
    for _ in 0..3 {
        seq += 1;
        send(&TeleopCommand { sequence: seq, enable: false, ..Default::default() })?;
    }
    println!("done: {seq} commands");
    Ok(())
}

fn run(cli: Cli) -> anyhow::Result<()> {
    anyhow::ensure!(
        cli.rate.is_finite() && cli.rate > 0.0 && cli.rate <= 1000.0,
        "--rate must be in (0, 1000] Hz"
    );
    if cli.gamepad {
        return gamepad(&cli);
    }
    if cli.keyboard {
        return keyboard(&cli);
    }
    let profile = match &cli.script {
        Some(p) => {
            // A script is parsed whole: its size bounds what the parse takes.
            let mut text = String::new();
            std::fs::File::open(p)
                .and_then(|f| {
                    std::io::Read::read_to_string(
                        &mut std::io::Read::take(f, MAX_SCRIPT_BYTES + 1),
                        &mut text,
                    )
                })
                .with_context(|| format!("reading {}", p.display()))?;
            anyhow::ensure!(
                text.len() as u64 <= MAX_SCRIPT_BYTES,
                "{}: more than the {MAX_SCRIPT_BYTES} bytes a script may be",
                p.display()
            );
            Profile::from_toml(&text, &p.display().to_string())?
        }
        None => match cli.profile {
            Kind::Diamond => Profile::diamond(cli.size, cli.speed)?,
            Kind::Sweep => Profile::sweep(cli.axis, cli.size, cli.speed)?,
        },
    };
    for (i, s) in profile.segments.iter().enumerate() {
        println!(
            "segment {i}: rate {:?} for {:.2} s{}",
            s.rate,
            s.duration,
            if s.enable { "" } else { " (released)" }
        );
    }
    println!(
        "{} segments, {:.1} s at {} Hz on {}",
        profile.segments.len(),
        profile.duration(),
        cli.rate,
        cli.channel
    );
    if cli.dry_run {
        return Ok(());
    }
    play(&cli, &profile)
}

#[cfg(feature = "gamepad")]
fn gamepad(cli: &Cli) -> anyhow::Result<()> {
    anyhow::ensure!(
        cli.speed.is_finite() && cli.speed > 0.0 && cli.speed <= 0.2,
        "--speed must be in (0, 0.2] m/s"
    );
    let url = LcmUrl::resolve(cli.lcm_url.as_deref())?;
    hand_controller::gamepad::run(&url, &cli.channel, cli.rate, cli.speed)?;
    Ok(())
}

#[cfg(not(feature = "gamepad"))]
fn gamepad(_: &Cli) -> anyhow::Result<()> {
    anyhow::bail!(
        "this hand-controller was built without gamepad support: rebuild with \
         `cargo build --release -p hand-controller --features gamepad` (needs libudev-dev)"
    )
}
