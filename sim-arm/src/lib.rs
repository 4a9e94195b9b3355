//! # sim-arm — a simulated RRC arm control unit
//!
//! It speaks standoff's servo-level protocol (`docs/servo-protocol.md`):
//! it is the clock, streaming `servo_status_t` every period (400 Hz by
//! default) and taking every `servo_command_t` that arrived each period.
//!
//! | module | what |
//! |---|---|
//! | [`mod@unit`] | the unit itself, pure: dynamics, states, watchdog, refusals (`bridge scenario` runs it in process) |
//! | [`pacer`] | absolute-deadline pacing on `clock_nanosleep` |
//! | [`server`] | the unit on the wire: receiver thread + servo thread |
//! | [`world`] | `--world`: obstacles the bridge may not know, and the proximity sensors' readings of them (parry3d ray casts) |

#![deny(missing_docs)]
// Casts that can lose digits are refused; each is a checked conversion or
// bounded where its value is made.
#![deny(clippy::cast_possible_truncation)]

pub mod pacer;
pub mod server;
pub mod unit;
pub mod world;
