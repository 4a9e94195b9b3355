//! The `bridge` command line: one module per subcommand.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

pub mod demo;
pub mod detect;
pub mod kin;
pub mod replay;
pub mod run;
pub mod scenario;
pub mod stability;

/// standoff: real-time whole-arm collision avoidance for 7-DOF arms
/// (Seraji & Bon's method), as a hardware-in-the-loop bridge.
#[derive(Debug, Parser)]
#[command(name = "bridge", version, propagate_version = true)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check an arm model: forward kinematics (--q) or configuration control (--pose/--phi).
    Kin(Box<kin::KinArgs>),
    /// One obstacle-detection query: nearest object per zone and everything within the threshold.
    Detect(Box<detect::DetectArgs>),
    /// The bridge in the servo loop: answer each arm status with a command (FK, detection, avoidance, configuration control).
    Run(Box<run::RunArgs>),
    /// Replay a log recorded by `bridge run --record` through a fresh cycle, offline: the same commands, byte for byte?
    Replay(Box<replay::ReplayArgs>),
    /// Popov stability of the avoidance loop: k_max, and whether k in [0, 1] is safe.
    Stability(Box<stability::StabilityArgs>),
    /// The embedded demo (README's first command).
    Demo(demo::DemoArgs),
    /// The paper's simulations and experiments (or your scenario file), avoidance off and on, with plots and a JSON verdict.
    Scenario(Box<scenario::ScenarioArgs>),
}

/// Run a parsed command line; the exit code says how it went.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Kin(args) => kin::run(&args),
        Command::Detect(args) => detect::run(&args),
        Command::Stability(args) => stability::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Demo(args) => demo::run(&args),
        Command::Scenario(args) => scenario::run(&args),
    }
}

/// Let `bridge kin ... | head` end quietly: Rust ignores SIGPIPE, so a
/// closed pipe would make `println!` panic; the default action ends the
/// process the way every Unix tool ends.
pub fn restore_sigpipe() {
    // SAFETY: setting a signal's disposition to SIG_DFL at start-up, before
    // any thread exists, has no memory-safety preconditions.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
