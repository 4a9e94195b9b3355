//! # bridge — standoff's servo-loop host and command-line tools
//!
//! The binary `bridge` is a thin wrapper over [`fn@cli::run`]; each subcommand
//! lives in its own module under [`cli`]. [`cycle`] is one servo cycle
//! (pure), [`protocol`] the unit seam (one adapter per arm unit protocol),
//! [`servo`] the loop on the wire, [`scenario`] the paper's runs in process
//! (with `sim-arm`'s unit model), [`mod@replay`] re-runs a recorded log
//! through a fresh cycle. The wire protocol is the `standoff-lcm` crate,
//! the binaries' shared run-time helpers `standoff-runtime`.

#![deny(missing_docs)]
// Casts that can lose digits are refused; each is a checked conversion or
// bounded where its value is made.
#![deny(clippy::cast_possible_truncation)]

pub mod cli;
pub mod cycle;
pub mod protocol;
pub mod replay;
pub mod scenario;
pub mod servo;
pub mod view;
