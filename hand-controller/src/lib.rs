//! # hand-controller — teleoperation input for standoff
//!
//! [`profile`] turns a scripted profile (the Experiment 1 diamond, a sweep
//! in one of the 7 task coordinates, or a TOML script) into a timeline of
//! rate commands; the binary publishes them as `teleop_command_t` at a
//! fixed rate with the dead-man held, and releases it at the end.

pub mod profile;
