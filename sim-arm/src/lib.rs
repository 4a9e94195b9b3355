//! # sim-arm — a simulated RRC arm control unit
//!
//! It speaks standoff's servo-level protocol (`docs/servo-protocol.md`):
//! it is the clock, streaming `servo_status_t` every period (400 Hz by
//! default) and taking the latest `servo_command_t` each period.
//!
//! | module | what |
//! |---|---|
//! | [`unit`] | the unit itself, pure: dynamics, states, watchdog, refusals |
//! | [`pacer`] | absolute-deadline pacing on `clock_nanosleep` |
//! | [`server`] | the unit on the wire: receiver thread + servo thread |

pub mod pacer;
pub mod server;
pub mod unit;
