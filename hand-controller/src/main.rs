//! `hand-controller`: the teleoperation emulator.
//!
//! This stage prints the scripted teleop profile it would send (the
//! Experiment 1 diamond, as tool-position increments) so a user can check
//! a profile; publishing over LCM arrives with the loop issue.

use clap::Parser;

/// Teleoperation emulator (publishing: not yet; today it prints the
/// scripted increments of a profile).
#[derive(Debug, Parser)]
#[command(name = "hand-controller", version)]
struct Cli {
    /// Command rate (Hz) of the printed profile.
    #[arg(long, default_value_t = 50.0)]
    rate: f64,
    /// Half-diagonal of the diamond profile (m).
    #[arg(long, default_value_t = 0.2)]
    size: f64,
    /// Tool speed along the diamond (m/s).
    #[arg(long, default_value_t = 0.05)]
    speed: f64,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    anyhow::ensure!(cli.rate.is_finite() && cli.rate > 0.0, "--rate must be a positive number");
    anyhow::ensure!(cli.size.is_finite() && cli.size > 0.0, "--size must be a positive number");
    anyhow::ensure!(cli.speed.is_finite() && cli.speed > 0.0, "--speed must be a positive number");
    // Diamond in the y-z plane: centre → +y → +z → −y → −z → +y ... back to centre.
    let s = cli.size;
    let corners: [(f64, f64); 7] =
        [(0.0, 0.0), (s, 0.0), (0.0, s), (-s, 0.0), (0.0, -s), (s, 0.0), (0.0, 0.0)];
    let step = cli.speed / cli.rate;
    let mut n = 0usize;
    for w in corners.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len: f64 = (b.0 - a.0).hypot(b.1 - a.1);
        let k = (len / step).ceil().max(1.0) as usize;
        println!(
            "leg ({:+.3}, {:+.3}) → ({:+.3}, {:+.3}) m: {k} increments of dy={:+.5} dz={:+.5} m",
            a.0,
            a.1,
            b.0,
            b.1,
            (b.0 - a.0) / k as f64,
            (b.1 - a.1) / k as f64
        );
        n += k;
    }
    println!("{n} commands at {} Hz = {:.1} s", cli.rate, n as f64 / cli.rate);
    Ok(())
}
