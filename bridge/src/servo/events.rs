//! What the loop says in the log (`standoff_runtime::log`): refusals,
//! faults of the link, re-syncs and guard actions, each kind through its
//! own throttle (the first said at once, then at most one line a second
//! with the count held back), so nothing is formatted on a cycle where
//! nothing happened and a flood of bad input prints one line a second.
//! `RUST_LOG=bridge=debug` adds one line per event.
//!
//! The times are the loop's cycle time (s), so a replay logs alike.

use crate::protocol::UnitState;
use standoff_runtime::log::{Throttle, more};
use std::net::SocketAddr;
use tracing::{debug, info, warn};

/// The throttle's interval (s).
const EVERY: f64 = 1.0;

/// One throttle per kind of event.
#[derive(Debug)]
pub(super) struct Events {
    bad_status: Throttle,
    bad_teleop: Throttle,
    bad_parameters: Throttle,
    parameters: Throttle,
    bad_trajectory: Throttle,
    trajectory: Throttle,
    bad_range: Throttle,
    not_allowed: Throttle,
    foreign: Throttle,
    old_status: Throttle,
    stale: Throttle,
    reseed: Throttle,
    guard: Throttle,
    inside: Throttle,
    leash: Throttle,
    unsent: Throttle,
    echo: Throttle,
    send: Throttle,
    overrun: Throttle,
    state: Throttle,
}

impl Events {
    pub(super) fn new() -> Self {
        let t = Throttle::new(EVERY);
        Events {
            bad_status: t,
            bad_teleop: t,
            bad_parameters: t,
            parameters: t,
            bad_trajectory: t,
            trajectory: t,
            bad_range: t,
            not_allowed: t,
            foreign: t,
            old_status: t,
            stale: t,
            reseed: t,
            guard: t,
            inside: t,
            leash: t,
            unsent: t,
            echo: t,
            send: t,
            overrun: t,
            state: t,
        }
    }

    /// A status (ours or another arm's) that did not decode or was refused.
    pub(super) fn bad_status(&mut self, t: f64, from: SocketAddr, why: Option<&dyn std::fmt::Display>) {
        debug!(t, %from, "status refused");
        if let Some(n) = self.bad_status.hit(t) {
            match why {
                Some(why) => warn!("status from {from} refused: {why}; not answered{}", more(n, EVERY)),
                None => warn!(
                    "status from {from} refused: undecodable, or joints not finite or outside the limits; not answered{}",
                    more(n, EVERY)
                ),
            }
        }
    }

    /// A teleop command that did not decode or was refused.
    pub(super) fn bad_teleop(&mut self, t: f64, from: SocketAddr) {
        debug!(t, %from, "teleop command refused");
        if let Some(n) = self.bad_teleop.hit(t) {
            warn!("teleop command from {from} refused: undecodable or out of range{}", more(n, EVERY));
        }
    }

    /// A proximity reading refused (docs/sensing.md).
    pub(super) fn bad_range(&mut self, t: f64, from: SocketAddr, why: &dyn std::fmt::Display) {
        debug!(t, %from, %why, "proximity reading refused");
        if let Some(n) = self.bad_range.hit(t) {
            warn!("proximity reading from {from} refused: {why}{}", more(n, EVERY));
        }
    }

    /// A parameter command: did not decode (`None`), applied or refused.
    pub(super) fn parameters<E: std::fmt::Display>(
        &mut self,
        t: f64,
        from: SocketAddr,
        verdict: Option<&Result<(), E>>,
    ) {
        let kind = Verdicts { what: "parameter", taken: "applied" };
        kind.say(&mut self.bad_parameters, &mut self.parameters, t, from, verdict);
    }

    /// A trajectory command: did not decode (`None`), taken or refused.
    pub(super) fn trajectory<E: std::fmt::Display>(
        &mut self,
        t: f64,
        from: SocketAddr,
        verdict: Option<&Result<(), E>>,
    ) {
        let kind = Verdicts { what: "trajectory", taken: "taken" };
        kind.say(&mut self.bad_trajectory, &mut self.trajectory, t, from, verdict);
    }

    /// An operator input from an address not on the allow-list.
    pub(super) fn not_allowed(&mut self, t: f64, from: SocketAddr, channel: &str) {
        debug!(t, %from, channel, "not on the allow-list");
        if let Some(n) = self.not_allowed.hit(t) {
            warn!("{channel} from {from} ignored: not on the allow-list (--allow){}", more(n, EVERY));
        }
    }

    /// A status from a second source while the locked unit is alive.
    pub(super) fn foreign(&mut self, t: f64, from: SocketAddr) {
        debug!(t, %from, "status from a second source");
        if let Some(n) = self.foreign.hit(t) {
            warn!(
                "status from a second source {from} while the unit is alive: not answered, the arm is held while they last{}",
                more(n, EVERY)
            );
        }
    }

    /// The lock moved to a new source after the unit fell silent.
    pub(super) fn relocked(&mut self, t: f64, from: SocketAddr) {
        info!(t, "the unit fell silent; statuses now taken from {from}");
    }

    /// A status not newer than the last one taken.
    pub(super) fn old_status(&mut self, t: f64, seq: i64) {
        debug!(t, seq, "old status dropped");
        if let Some(n) = self.old_status.hit(t) {
            info!(
                "status {seq} is not newer than the last one taken (a duplicate or reordered): dropped{}",
                more(n, EVERY)
            );
        }
    }

    /// A status left unanswered: a newer one came before the socket drained.
    pub(super) fn stale(&mut self, t: f64) {
        debug!(t, "stale status skipped");
        if let Some(n) = self.stale.hit(t) {
            warn!("the loop was held up: a status was skipped for a newer one{}", more(n, EVERY));
        }
    }

    /// The cycle re-seeded from the measured pose.
    pub(super) fn reseeded(&mut self, t: f64, seq: i64) {
        debug!(t, seq, "re-seeded");
        if let Some(n) = self.reseed.hit(t) {
            info!(
                "re-synced at status {seq}: the reference starts again from the measured pose (first status, a gap, a unit fault or hold){}",
                more(n, EVERY)
            );
        }
    }

    /// The guard cut this cycle's step (`inside`: the step started at or
    /// below a floor); `margin` is d − d_f (m); `limit`: the part of the
    /// arm and the object whose floor it is.
    pub(super) fn guard(&mut self, t: f64, inside: bool, margin: f64, limit: Option<(&str, &str)>) {
        debug!(t, inside, margin, "guard cut the step");
        let (link, object) = limit.unwrap_or(("arm", "an obstacle"));
        if inside {
            if let Some(n) = self.inside.hit(t) {
                warn!(
                    "held by the guard: {link}, {object}, margin {:.2} cm (at or below the hard floor: only backing out is allowed){}",
                    margin * 100.0,
                    more(n, EVERY)
                );
            }
        } else if let Some(n) = self.guard.hit(t) {
            info!("held by the guard: {link}, {object}, margin {:.2} cm{}", margin * 100.0, more(n, EVERY));
        }
    }

    /// A stall: the operator has asked for motion for `secs` and the arm
    /// has not moved, the fence acting.
    pub(super) fn stall(&mut self, t: f64, secs: f64, limit: Option<(&str, &str)>) {
        debug!(t, secs, "stall");
        let why = limit
            .map_or_else(|| "held by the guard".to_owned(), |(l, o)| format!("held by the guard: {l}, {o}"));
        warn!("stalled: the operator has asked for motion for {secs:.1} s and the arm has not moved ({why})");
    }

    /// Teleop motion dropped at the leash.
    pub(super) fn leashed(&mut self, t: f64) {
        debug!(t, "teleop held at the leash");
        if let Some(n) = self.leash.hit(t) {
            info!("teleop held: the reference is as far from the arm as the leash allows{}", more(n, EVERY));
        }
    }

    /// The last check refused what was to be sent: a HOLD went instead.
    pub(super) fn unsent(&mut self, t: f64, why: &crate::cycle::SentRefused) {
        debug!(t, %why, "command refused by the last check");
        if let Some(n) = self.unsent.hit(t) {
            warn!(
                "command not sent, the arm held where it stands: {why} (the unit's setpoint or echo is not what the bridge believed){}",
                more(n, EVERY)
            );
        }
    }

    /// The unit's applied-command echo was not believed (`n` so far).
    pub(super) fn echo_untrusted(&mut self, t: f64, n: u64) {
        debug!(t, n, "echo not believed");
        if let Some(k) = self.echo.hit(t) {
            warn!(
                "the unit's applied-command echo is none of our recent commands and not where the arm stands: not believed, the arm is commanded from its measured pose ({n} statuses so far){}",
                more(k, EVERY)
            );
        }
    }

    /// A datagram the socket would not send (or could not frame).
    pub(super) fn send_failed(&mut self, t: f64, channel: &str, why: &dyn std::fmt::Display) {
        debug!(t, channel, %why, "send failed");
        if let Some(n) = self.send.hit(t) {
            warn!("could not send on {channel}: {why}{}", more(n, EVERY));
        }
    }

    /// The unit's state changed (`None`: its first status).
    pub(super) fn unit_state(&mut self, t: f64, from: Option<UnitState>, to: UnitState) {
        // The first status is said apart from the throttle, so that the
        // first change (READY → SERVOING a moment later) is said too.
        let Some(from) = from else {
            info!("first status: the unit is {to:?}");
            return;
        };
        // Rare by nature (a unit changes state on a watchdog, a fault, a
        // restart), but a forged stream could flip it every status.
        if let Some(n) = self.state.hit(t) {
            match (from, to) {
                (_, UnitState::Fault) => {
                    warn!("the unit reports a fault: the bridge holds the arm{}", more(n, EVERY))
                }
                (f, _) => info!("the unit went {f:?} → {to:?}{}", more(n, EVERY)),
            }
        }
    }

    /// A compute longer than the status period.
    pub(super) fn overrun(&mut self, t: f64, compute_us: f64, period_us: f64) {
        debug!(t, compute_us, period_us, "overrun");
        if let Some(n) = self.overrun.hit(t) {
            warn!(
                "overrun: the cycle took {compute_us:.0} µs in a {period_us:.0} µs period{}",
                more(n, EVERY)
            );
        }
    }
}

/// How an operator command's verdict is said: what it is and the word for
/// taking it.
struct Verdicts {
    what: &'static str,
    taken: &'static str,
}

impl Verdicts {
    /// Undecodable (`None`), taken or refused, each kind through its throttle.
    fn say<E: std::fmt::Display>(
        &self,
        bad: &mut Throttle,
        decoded: &mut Throttle,
        t: f64,
        from: SocketAddr,
        verdict: Option<&Result<(), E>>,
    ) {
        let (what, taken) = (self.what, self.taken);
        match verdict {
            None => {
                debug!(t, %from, what, "command undecodable");
                if let Some(n) = bad.hit(t) {
                    warn!("{what} command from {from} did not decode{}", more(n, EVERY));
                }
            }
            Some(v) => {
                debug!(t, %from, what, ok = v.is_ok(), "command");
                if let Some(n) = decoded.hit(t) {
                    match v {
                        Ok(()) => info!("{what} command from {from} {taken}{}", more(n, EVERY)),
                        Err(why) => warn!("{what} command from {from} refused: {why}{}", more(n, EVERY)),
                    }
                }
            }
        }
    }
}
