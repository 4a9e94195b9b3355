//! The clock a loop reads, injected (as copper-rs does), so a test can
//! drive a loop through stalls, overruns and timeouts deterministically.
//!
//! A loop asks for [`Clock::now`], a monotonic time since the clock's own
//! origin, and [`Clock::wall_us`], the wall-clock time (µs since the Unix
//! epoch) at that origin, which anchors the loop's log stamps.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// A monotonic clock.
pub trait Clock {
    /// Time since this clock's origin.
    fn now(&self) -> Duration;
    /// The wall-clock time at the origin, µs since the Unix epoch.
    fn wall_us(&self) -> i64;
}

/// The wall-clock time now, µs since the Unix epoch (0 before 1970).
pub fn utime() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_micros()).unwrap_or(i64::MAX))
}

/// The machine's monotonic clock, from its creation.
#[derive(Debug, Clone, Copy)]
pub struct SystemClock {
    origin: Instant,
    wall_us: i64,
}

impl SystemClock {
    /// A clock whose origin is now.
    pub fn new() -> Self {
        SystemClock { origin: Instant::now(), wall_us: utime() }
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now(&self) -> Duration {
        self.origin.elapsed()
    }

    fn wall_us(&self) -> i64 {
        self.wall_us
    }
}

/// A clock that moves only when told to (shared: clones read and move the
/// same time, so a test's fake link can advance the loop's clock).
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    ns: Arc<AtomicU64>,
}

impl ManualClock {
    /// At time 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Move forward by `d`.
    pub fn advance(&self, d: Duration) {
        self.ns.fetch_add(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX), Ordering::SeqCst);
    }

    /// Move to `t` (never back).
    pub fn advance_to(&self, t: Duration) {
        self.ns.fetch_max(u64::try_from(t.as_nanos()).unwrap_or(u64::MAX), Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now(&self) -> Duration {
        Duration::from_nanos(self.ns.load(Ordering::SeqCst))
    }

    /// A fixed origin (2026-01-01T00:00:00Z), so stamps repeat run to run.
    fn wall_us(&self) -> i64 {
        1_767_225_600_000_000
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_manual_clock_moves_only_forward_and_clones_share_it() {
        let c = ManualClock::new();
        let d = c.clone();
        c.advance(Duration::from_micros(2500));
        assert_eq!(d.now(), Duration::from_micros(2500));
        d.advance_to(Duration::from_micros(1000));
        assert_eq!(c.now(), Duration::from_micros(2500), "advance_to must not go back");
        d.advance_to(Duration::from_millis(10));
        assert_eq!(c.now(), Duration::from_millis(10));
    }

    #[test]
    fn the_system_clock_is_monotonic_and_anchored_near_now() {
        let c = SystemClock::new();
        let a = c.now();
        let b = c.now();
        assert!(b >= a);
        assert!((utime() - c.wall_us()).abs() < 60_000_000);
    }
}
