//! # standoff-runtime — what the binaries share at run time
//!
//! | module | what |
//! |---|---|
//! | [`rt`] | SCHED_FIFO and locked memory on request, stop on SIGINT/SIGTERM, the one error exit |
//! | [`clock`] | the loop's injected clock: the system's, or a manual one for tests |
//! | [`log`] | `tracing` on stderr with `RUST_LOG` levels, and the throttle that keeps a flood to one line a second |
//! | [`parse`] | command-line value parsers (durations, rates, joint lists) |

// The wire and run-time crates document every public item (issue 14);
// the others are to follow.
#![deny(missing_docs)]
// Casts that can lose digits are refused; each is a checked conversion or
// bounded where its value is made.
#![deny(clippy::cast_possible_truncation)]

pub mod clock;
pub mod log;
pub mod parse;
pub mod rt;
