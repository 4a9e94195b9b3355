//! # hand-controller — teleoperation input for standoff
//!
//! [`profile`] turns a scripted profile (the Experiment 1 diamond, a sweep
//! in one of the 7 task coordinates, or a TOML script) into a timeline of
//! rate commands; the binary publishes them as `teleop_command_t` at a
//! fixed rate with the dead-man held, and releases it at the end.
//! [`keys`] is keyboard teleoperation (key map, dead-man, speeds, parameter
//! requests) and [`panel`] the operator's panel drawn from the bridge's
//! reports; [`live`] joins them to the terminal and LCM. [`pad`] maps a
//! gamepad to rates; `gamepad` (feature `gamepad`, needs libudev) reads one
//! through gilrs.

#![deny(missing_docs)]
// Casts that can lose digits are refused; each is a checked conversion or
// bounded where its value is made.
#![deny(clippy::cast_possible_truncation)]

#[cfg(feature = "gamepad")]
pub mod gamepad;
pub mod keys;
pub mod live;
pub mod pad;
pub mod panel;
pub mod profile;
