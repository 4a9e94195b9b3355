//! # bridge — standoff's servo-loop host and command-line tools
//!
//! The binary `bridge` is a thin wrapper over [`fn@cli::run`]; each subcommand
//! lives in its own module under [`cli`]. [`cycle`] is one servo cycle
//! (pure), [`servo`] the loop on the wire, [`mod@unit`] the reference model of
//! an arm unit behind the servo-level protocol (pure; `sim-arm` serves it on
//! the wire, [`scenario`] runs it in process), [`mod@replay`] re-runs a
//! recorded log through a fresh cycle.

pub mod cli;
pub mod cycle;
pub mod lcm;
pub mod parse;
pub mod protocol;
pub mod replay;
pub mod rt;
pub mod scenario;
pub mod servo;
pub mod trust;
pub mod unit;
