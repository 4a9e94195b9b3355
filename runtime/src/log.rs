//! Logging: `tracing` events on stderr, levels from `RUST_LOG`.
//!
//! Every binary calls [`init`] first. Without `RUST_LOG` the level is
//! `info`: start-up (what runs where), re-syncs, refusals, faults and guard
//! actions, each kind at most once a second ([`Throttle`]); `RUST_LOG=warn`
//! keeps refusals and faults only, `RUST_LOG=debug` adds one line per
//! refused input, `RUST_LOG=bridge=debug,sim_arm=warn` sets them per
//! program (the targets are the crates: `bridge`, `sim_arm`,
//! `hand_controller`, `standoff_runtime`).
//!
//! What a program prints as its *output* (the run's statistics, the status
//! line, an error exit) is not a log event and does not depend on
//! `RUST_LOG`.
//!
//! ## On the servo thread
//! A disabled event costs a load and a branch (`tracing`'s callsite cache),
//! so per-input `debug!` lines cost nothing unless asked for. The events on
//! by default come through a [`Throttle`]: the first of its kind is said,
//! then at most one line a second with how many more there were, so a flood
//! of bad packets at 10 kHz prints one line a second, not 10 000. No event
//! is formatted on a cycle where nothing happened.

use std::io::IsTerminal;

/// The level when `RUST_LOG` is not set.
pub const DEFAULT_FILTER: &str = "info";

/// Install the stderr subscriber with the filter from `RUST_LOG`, else
/// `default` ([`DEFAULT_FILTER`] for every binary but a full-screen one,
/// whose terminal the log would scribble over: it passes `"off"`). A
/// `RUST_LOG` that does not parse is said and the default used. Calling it
/// twice is harmless (the second does nothing).
pub fn init(default: &str) {
    use tracing_subscriber::EnvFilter;
    let (filter, bad) = match std::env::var("RUST_LOG") {
        Ok(v) if !v.trim().is_empty() => match EnvFilter::try_new(&v) {
            Ok(f) => (f, None),
            Err(e) => (EnvFilter::new(default), Some((v, e))),
        },
        _ => (EnvFilter::new(default), None),
    };
    let installed = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(true)
        .try_init()
        .is_ok();
    if installed && let Some((v, e)) = bad {
        tracing::warn!("RUST_LOG={v:?} is not a filter ({e}); logging at `{default}`");
    }
}

/// Lets one event of a kind through per interval of the caller's clock and
/// counts the ones held back: the first is let through at once, the next
/// only once `every` seconds have passed since the last one let through,
/// and it carries the count of those held in between.
///
/// No allocation, no clock of its own: the caller passes its time (the
/// servo loop's cycle time), so a replay throttles the same way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Throttle {
    every: f64,
    last: Option<f64>,
    held: u64,
}

impl Throttle {
    /// One event per `every` seconds.
    pub const fn new(every: f64) -> Self {
        Throttle { every, last: None, held: 0 }
    }

    /// One a second, the rate of the events on by default.
    pub const fn per_second() -> Self {
        Throttle::new(1.0)
    }

    /// An event at time `t` (s): `Some(n)` when it is to be said, with `n`
    /// the events held back since the last one said; `None` when it is held
    /// back (and counted). A time that goes backwards (a new run's clock)
    /// lets the event through.
    pub fn hit(&mut self, t: f64) -> Option<u64> {
        let due = match self.last {
            None => true,
            Some(l) => t < l || !(t - l < self.every),
        };
        if due {
            self.last = Some(t);
            Some(std::mem::take(&mut self.held))
        } else {
            self.held += 1;
            None
        }
    }

    /// Events held back and not yet said.
    pub fn held(&self) -> u64 {
        self.held
    }
}

/// `""` for none, else `"; N more in the last S s"`: the tail of a throttled
/// line that says what [`Throttle::hit`] held back.
pub fn more(held: u64, every: f64) -> String {
    if held == 0 { String::new() } else { format!(" ({held} more since, at most one line per {every} s)") }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flood_is_said_once_a_second_with_its_count() {
        let mut th = Throttle::per_second();
        // 10 kHz for 2.5 s: said at 0, 1, 2 s.
        let said: Vec<(u32, u64)> =
            (0..25_000u32).filter_map(|i| th.hit(f64::from(i) * 1e-4).map(|n| (i, n))).collect();
        assert_eq!(said, vec![(0, 0), (10_000, 9_999), (20_000, 9_999)]);
        assert_eq!(th.held(), 4_999);
    }

    #[test]
    fn rare_events_are_each_said_and_a_clock_going_back_lets_one_through() {
        let mut th = Throttle::new(0.5);
        assert_eq!(th.hit(0.0), Some(0));
        assert_eq!(th.hit(0.6), Some(0));
        assert_eq!(th.hit(0.7), None);
        assert_eq!(th.hit(0.1), Some(1), "a new run's clock");
        assert_eq!(th.hit(f64::NAN), Some(0), "NaN is never held back");
    }

    #[test]
    fn the_tail_says_the_count() {
        assert_eq!(more(0, 1.0), "");
        assert_eq!(more(523, 1.0), " (523 more since, at most one line per 1 s)");
    }
}
