//! # standoff-runtime — what the binaries share at run time
//!
//! | module | what |
//! |---|---|
//! | [`rt`] | SCHED_FIFO and locked memory on request, stop on SIGINT/SIGTERM, the one error exit |
//! | [`parse`] | command-line value parsers (durations, rates, joint lists) |

pub mod parse;
pub mod rt;
