//! The unit's servo period, learnt from its status stream
//! (`docs/servo-protocol.md` § Time).
//!
//! Every joint step's allowance is a number of periods at the speed
//! limits, so the estimate must never run long: a unit allows a step of
//! `jump_periods` of *its* periods, and a bridge that thinks the period is
//! longer sends steps the unit refuses as jumps. A status step stamped by
//! the unit's clock gives one sample, `Δutime / Δsequence`. A host that
//! stalls the unit stamps one long step (30 ms at 400 Hz on a loaded CI
//! machine), never a short one; an average takes that in (an exponential
//! average with α = 0.3 over the first statuses went from 2.5 ms to 11 ms on
//! one stall, and the unit refused the next command). So:
//!
//! - until [`SAMPLES`] samples are in, the **least** of them and of the
//!   nominal period the estimate started from (a stall makes a sample
//!   longer, so the least is the one nearest the true period, and a stall
//!   on the very first step is not believed; a short one from clock jitter,
//!   or a slower unit than the nominal, makes the first steps smaller,
//!   never larger);
//! - from then on the **median** of the last [`SAMPLES`]: stalls in under
//!   half the steps do not move it, and a real change of rate comes
//!   through after half the window.
//!
//! Without the unit's clock the period is the arrival time over at least
//! [`ARRIVAL_SPAN`] statuses by their sequence count (the long-run mean of
//! the intervals, unbiased under symmetric jitter).

/// The samples the period is taken over.
pub const SAMPLES: usize = 15;

/// The statuses the arrival estimate spans at the least.
pub const ARRIVAL_SPAN: i64 = 20;

/// The estimate: allocation-free, a few hundred nanoseconds a status.
#[derive(Debug, Clone)]
pub struct UnitPeriod {
    samples: [f64; SAMPLES],
    /// Samples taken since the last restart (saturating).
    taken: usize,
    /// Arrival time and sequence of a status some way back (no clock).
    anchor: Option<(f64, i64)>,
    period: f64,
    /// The period assumed before any sample (s).
    nominal: f64,
}

impl UnitPeriod {
    /// The estimate before any status: `initial` (s).
    pub fn new(initial: f64) -> Self {
        UnitPeriod { samples: [initial; SAMPLES], taken: 0, anchor: None, period: initial, nominal: initial }
    }

    /// The period (s).
    pub fn get(&self) -> f64 {
        self.period
    }

    /// A new unit, maybe at another rate: its period is learnt afresh
    /// (from the nominal one).
    pub fn restart(&mut self) {
        self.taken = 0;
        self.anchor = None;
        self.period = self.nominal;
    }

    /// One status step: `per` the unit-clock period it spans (s; `None`
    /// when the unit has no plausible clock), received at `t` with
    /// `sequence`; `reanchor` after a gap or a break in the numbering.
    pub fn take(&mut self, t: f64, sequence: i64, reanchor: bool, per: Option<f64>) {
        if reanchor || self.anchor.is_none() {
            self.anchor = Some((t, sequence));
        }
        match per {
            Some(p) if p.is_finite() && p > 0.0 => {
                self.samples[self.taken % SAMPLES] = p;
                self.taken = self.taken.saturating_add(1);
                self.period = if self.taken < SAMPLES {
                    self.samples[..self.taken].iter().copied().fold(self.nominal, f64::min)
                } else {
                    let mut s = self.samples;
                    let (_, median, _) = s.select_nth_unstable_by(SAMPLES / 2, f64::total_cmp);
                    *median
                };
            }
            _ => {
                if let Some((t0, n0)) = self.anchor
                    && sequence - n0 >= ARRIVAL_SPAN
                    && t > t0
                {
                    self.period = ((t - t0) / (sequence - n0) as f64).clamp(1e-4, 0.1);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 400 Hz with every seventh step a 30 ms stall, from the first.
    #[test]
    fn stalls_never_lengthen_the_period() {
        let mut p = UnitPeriod::new(0.0025);
        for k in 0..200 {
            let per = if k % 7 == 0 { 0.030 } else { 0.0025 };
            p.take(k as f64 * 0.0025, k, false, Some(per));
            assert!((p.get() - 0.0025).abs() < 1e-12, "step {k}: {}", p.get());
        }
    }

    #[test]
    fn a_new_rate_comes_through_in_half_the_window() {
        let mut p = UnitPeriod::new(0.0025);
        for k in 0..40 {
            p.take(k as f64 * 0.0025, k, false, Some(0.0025));
        }
        let mut at = None;
        for k in 0..SAMPLES as i64 {
            p.take(0.1 + k as f64 * 0.001, 40 + k, false, Some(0.001));
            if at.is_none() && (p.get() - 0.001).abs() < 1e-12 {
                at = Some(k + 1);
            }
        }
        assert_eq!(at, Some(SAMPLES as i64 / 2 + 1));
        // Slower, too (a shorter estimate than the truth only slows steps).
        for k in 0..SAMPLES as i64 {
            p.take(0.2 + k as f64 * 0.004, 60 + k, false, Some(0.004));
        }
        assert!((p.get() - 0.004).abs() < 1e-12);
    }

    #[test]
    fn a_restart_learns_a_faster_unit_at_once_and_a_slower_one_in_a_window() {
        let mut p = UnitPeriod::new(0.0025);
        for k in 0..40 {
            p.take(k as f64 * 0.0025, k, false, Some(0.0025));
        }
        p.restart();
        p.take(1.0, 0, true, Some(0.001));
        assert_eq!(p.get(), 0.001);
        p.restart();
        for k in 0..SAMPLES as i64 {
            // Slower than the nominal: the nominal until the window is full.
            assert_eq!(p.get(), 0.0025, "status {k}");
            p.take(2.0 + k as f64 * 0.005, k, false, Some(0.005));
        }
        assert_eq!(p.get(), 0.005);
    }

    /// Without a clock: the mean arrival interval over 20 statuses or
    /// more, under ±1 ms of jitter.
    #[test]
    fn without_a_clock_the_period_is_the_mean_arrival_interval() {
        let mut p = UnitPeriod::new(0.01);
        for k in 0..100i64 {
            let jitter = if k % 2 == 0 { 0.001 } else { -0.001 };
            p.take(k as f64 * 0.0025 + jitter, k, false, None);
        }
        assert!((p.get() - 0.0025).abs() < 3e-5, "{}", p.get());
    }

    #[test]
    fn samples_that_are_not_periods_are_not_taken() {
        let mut p = UnitPeriod::new(0.0025);
        for bad in [f64::NAN, f64::INFINITY, 0.0, -0.001] {
            p.take(0.0, 0, false, Some(bad));
        }
        assert_eq!(p.get(), 0.0025);
    }
}
