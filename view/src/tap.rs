//! The hand-over from the loop's thread to the view's: a bounded queue of
//! [`Frame`]s. The loop's side never waits and never allocates (the queue's
//! slots are allocated when it is made); a frame that finds the queue full
//! is dropped and counted, so a slow viewer costs frames, never the loop's
//! timing. Offline runs (scenarios, replays) wait instead, so their
//! recordings hold every cycle.

use crate::frame::Frame;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

/// Frames held between the loop and the view: 2 s at 400 Hz.
pub const CAPACITY: usize = 800;

/// What the hand-over did.
#[derive(Debug, Default)]
pub struct TapStats {
    /// Frames handed over.
    pub sent: AtomicU64,
    /// Frames dropped because the view was behind.
    pub dropped: AtomicU64,
}

/// The loop's end: which run the frames belong to, and the queue.
#[derive(Debug, Clone)]
pub struct Tap {
    tx: SyncSender<(u8, Frame)>,
    run: u8,
    wait: bool,
    stats: Arc<TapStats>,
}

impl Tap {
    /// A queue of `capacity` frames: the loop's end and the view's.
    pub fn new(capacity: usize) -> (Tap, Receiver<(u8, Frame)>) {
        let (tx, rx) = sync_channel(capacity.max(1));
        (Tap { tx, run: 0, wait: false, stats: Arc::new(TapStats::default()) }, rx)
    }

    /// The same queue, for frames of run `run` (an index the view names,
    /// e.g. avoidance off and on), waiting when the view is behind
    /// (`wait`: offline runs) or dropping (the live loop).
    pub fn for_run(&self, run: u8, wait: bool) -> Tap {
        Tap { tx: self.tx.clone(), run, wait, stats: self.stats.clone() }
    }

    /// Hand a frame over; false when the view has gone or (not waiting) is behind.
    pub fn send(&self, f: &Frame) -> bool {
        let ok = if self.wait {
            self.tx.send((self.run, *f)).is_ok()
        } else {
            match self.tx.try_send((self.run, *f)) {
                Ok(()) => true,
                Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
            }
        };
        let c = if ok { &self.stats.sent } else { &self.stats.dropped };
        c.fetch_add(1, Ordering::Relaxed);
        ok
    }

    /// The counts so far.
    pub fn stats(&self) -> &Arc<TapStats> {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_queue_drops_and_counts_and_never_blocks_the_loop() {
        let (tap, rx) = Tap::new(3);
        let live = tap.for_run(0, false);
        let mut f = Frame::default();
        for k in 0..5 {
            f.t = f64::from(k);
            live.send(&f);
        }
        assert_eq!(live.stats().sent.load(Ordering::Relaxed), 3);
        assert_eq!(live.stats().dropped.load(Ordering::Relaxed), 2);
        let got: Vec<f64> = rx.try_iter().map(|(_, f)| f.t).collect();
        assert_eq!(got, vec![0.0, 1.0, 2.0], "the oldest are kept, in order");
    }

    #[test]
    fn an_offline_run_waits_so_every_frame_arrives() {
        let (tap, rx) = Tap::new(2);
        let offline = tap.for_run(1, true);
        drop(tap);
        let reader = std::thread::spawn(move || rx.iter().map(|(run, f)| (run, f.t)).collect::<Vec<_>>());
        let mut f = Frame::default();
        for k in 0..100 {
            f.t = f64::from(k);
            assert!(offline.send(&f));
        }
        drop(offline);
        let Ok(got) = reader.join() else { panic!("reader") };
        assert_eq!(got.len(), 100);
        assert!(got.iter().enumerate().all(|(k, (run, t))| *run == 1 && *t == k as f64));
    }
}
