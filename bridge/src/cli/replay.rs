//! `bridge replay`: a recorded run through a fresh cycle, offline (see
//! [`crate::replay`]).

use super::run::{RunArgs, cycle_from, servo_config};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// `bridge replay`'s options.
#[derive(Debug, Args)]
// A negative number is a value (`--size -1` is refused by its range, not
// read as an unknown flag).
#[command(allow_negative_numbers = true)]
pub struct ReplayArgs {
    /// The event log written by `bridge run --record FILE`.
    pub log: PathBuf,
    /// Print the outcome as JSON.
    #[arg(long)]
    pub json: bool,
    /// The recorded run's options: give the same scene, arm, gains, stand-off and channels as it had (--lcm-url, --record, --duration, --stats-json and --realtime play no part).
    #[command(flatten)]
    pub run: RunArgs,
}

/// Replay the log and compare; the exit code is 1 when a command differs.
pub fn run(args: &ReplayArgs) -> anyhow::Result<ExitCode> {
    let mut cycle = cycle_from(&args.run)?;
    let mut cfg = servo_config(&args.run, &cycle)?;
    let view = crate::view::ViewSession::open(&args.run.view, &cycle.db, &["replay"])?;
    cfg.view = view.as_ref().map(|v| v.tap(0, true));
    let o = crate::replay::replay(&args.log, &cfg, &mut cycle)?;
    drop(cfg);
    super::run::finish_view(view)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&o)?);
    } else {
        println!(
            "{}: {} events, {} statuses: {} answered by the recorded run, {} left unanswered (stale); {} bad inputs",
            args.log.display(),
            o.events,
            o.statuses,
            o.answered,
            o.unanswered,
            o.bad_inputs
        );
        if o.truncated {
            println!("the log ends inside an event (its recorder was killed?): replayed up to it");
        }
        if let Some(why) = &o.junk_tail {
            println!("the log's tail is not LCM events ({why}): the events before it were replayed");
        }
        match o.first_difference {
            None => println!("{} of {} commands replayed byte for byte", o.identical, o.answered),
            Some(s) => println!(
                "{} commands differ, the first answering status {s}; largest joint difference {:.3e} rad ({} identical)",
                o.differing, o.max_joint_difference, o.identical
            ),
        }
    }
    Ok(if o.differing == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
