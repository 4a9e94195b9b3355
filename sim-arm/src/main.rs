//! `sim-arm`: the simulated RRC arm control unit.
//!
//! This stage loads and describes the arm model the unit will simulate; the
//! 400 Hz servo-level protocol arrives with the loop issue (see README,
//! "Status").

use anyhow::Context;
use clap::Parser;
use controller::model::ArmModel;

/// A simulated RRC arm control unit (servo-level protocol: not yet served;
/// today it loads and describes the arm model it will simulate).
#[derive(Debug, Parser)]
#[command(name = "sim-arm", version)]
struct Cli {
    /// Arm model to simulate: `rrc-k1207i`, `iiwa14`, `panda`, or a model TOML file.
    #[arg(long, default_value = "rrc-k1207i")]
    arm: String,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let model = ArmModel::load(&cli.arm).context("loading the arm model")?;
    println!("sim-arm: model {} — {}", model.name, model.description);
    for i in 0..7 {
        println!(
            "  joint {}: axis [{:5.2}, {:5.2}, {:5.2}]  limits [{:8.2}°, {:8.2}°]  speed {:6.1}°/s",
            i + 1,
            model.axes[i].x,
            model.axes[i].y,
            model.axes[i].z,
            model.q_min[i].to_degrees(),
            model.q_max[i].to_degrees(),
            model.v_max[i].to_degrees()
        );
    }
    println!("sim-arm: the servo-level protocol is not served yet (it arrives with the loop issue); exiting");
    Ok(())
}
