#![deny(clippy::cast_possible_truncation)]

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    bridge::cli::restore_sigpipe();
    let cli = bridge::cli::Cli::parse();
    standoff_runtime::log::init(standoff_runtime::log::DEFAULT_FILTER);
    match bridge::cli::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", standoff_runtime::rt::causes(&e));
            ExitCode::from(2)
        }
    }
}
