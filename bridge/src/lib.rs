//! # bridge — standoff's servo-loop host and command-line tools
//!
//! The binary `bridge` is a thin wrapper over [`cli::run`]; each subcommand
//! lives in its own module under [`cli`].

pub mod cli;
pub mod cycle;
pub mod lcm;
pub mod parse;
pub mod rt;
pub mod servo;
