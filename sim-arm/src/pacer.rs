//! A period pacer on `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`:
//! each wake-up is scheduled on an absolute deadline, so lateness does not
//! accumulate. A wake-up that finds the next deadline already past counts
//! an overrun and skips the missed periods instead of bursting.

use std::time::Duration;

fn now() -> libc::timespec {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec into the pointer we own.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts
}

fn to_ns(ts: &libc::timespec) -> i128 {
    ts.tv_sec as i128 * 1_000_000_000 + ts.tv_nsec as i128
}

fn from_ns(ns: i128) -> libc::timespec {
    libc::timespec {
        // A monotonic time in range: seconds since boot fit `time_t`, and
        // the remainder is below 10⁹.
        tv_sec: libc::time_t::try_from(ns.div_euclid(1_000_000_000)).unwrap_or(libc::time_t::MAX),
        tv_nsec: libc::c_long::try_from(ns.rem_euclid(1_000_000_000)).unwrap_or(0),
    }
}

/// Wakes every `period` on the monotonic clock.
#[derive(Debug)]
pub struct Pacer {
    period_ns: i128,
    next_ns: i128,
    /// Wake-ups that found a deadline already missed.
    pub overruns: u64,
    /// Periods skipped because of them.
    pub skipped: u64,
}

impl Pacer {
    /// A pacer whose first deadline is one period from now.
    pub fn new(period: Duration) -> Self {
        let p = period.as_nanos() as i128;
        Pacer { period_ns: p.max(1), next_ns: to_ns(&now()) + p.max(1), overruns: 0, skipped: 0 }
    }

    /// Sleep until the next deadline; returns the monotonic time of the
    /// deadline (ns) and how late the wake-up was (ns).
    pub fn wait(&mut self) -> (i128, i128) {
        let t = now();
        if to_ns(&t) > self.next_ns {
            // Already late for this deadline: count it and realign.
            self.overruns += 1;
            let behind = (to_ns(&t) - self.next_ns) / self.period_ns;
            self.skipped = self.skipped.saturating_add(u64::try_from(behind).unwrap_or(u64::MAX));
            self.next_ns += behind * self.period_ns;
        }
        let deadline = from_ns(self.next_ns);
        loop {
            // SAFETY: clock_nanosleep reads one timespec we own; no remainder is requested.
            let r = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &deadline,
                    std::ptr::null_mut(),
                )
            };
            if r != libc::EINTR {
                break;
            }
        }
        let late = to_ns(&now()) - self.next_ns;
        let d = self.next_ns;
        self.next_ns += self.period_ns;
        (d, late)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_wake_up_is_at_or_after_its_absolute_deadline_one_period_on() {
        let mut p = Pacer::new(Duration::from_micros(2500));
        let mut last = None;
        for _ in 0..40 {
            let (d, late) = p.wait();
            // An early return (a relative or no sleep) would be before d.
            assert!(to_ns(&now()) >= d, "woke before the deadline");
            assert!(late >= 0);
            if let Some(l) = last
                && p.overruns == 0
            {
                assert_eq!(d - l, 2_500_000, "deadlines one period apart");
            }
            last = Some(d);
        }
    }

    #[test]
    fn a_stall_is_one_overrun_and_skipped_periods_never_a_burst() {
        let period = 10_000_000i128;
        let mut p = Pacer::new(Duration::from_millis(10));
        p.wait();
        // The caller stalls for three and a half periods (or more, on a busy host).
        std::thread::sleep(Duration::from_millis(35));
        let called = to_ns(&now());
        let (d, _) = p.wait();
        // The two deadlines wholly inside the stall are skipped; the one of
        // the period in progress is served, late.
        assert_eq!(p.overruns, 1);
        assert!(p.skipped >= 2, "skipped {}", p.skipped);
        // Realigned: the deadline it slept to is the next one after the
        // stall, not one of the missed ones …
        assert!(d >= called - period && d <= called + period, "deadline {} ns from the call", d - called);
        // … so the next wait sleeps a period instead of returning at once.
        let (d2, _) = p.wait();
        assert_eq!(d2 - d, period);
        assert!(d2 > called && to_ns(&now()) >= d2);
    }
}
