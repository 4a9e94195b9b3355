//! `--record`: the loop's event log, on the loop's timeline.

use standoff_lcm::log::LogWriter;
use standoff_runtime::clock::Clock;
use std::io::BufWriter;
use std::time::Duration;

/// The loop's timeline: whole microseconds, anchored to the wall clock at
/// the clock's origin and monotonic after it. Each datagram's stamp is its time in
/// the log, and the cycle's time is its stamp less the first datagram's, so
/// a recorded run replays with the very same times (`crate::replay`).
#[derive(Debug, Clone, Copy)]
pub(super) struct Timeline {
    start_us: i64,
}

impl Timeline {
    /// Anchored at the clock's origin.
    pub(super) fn of(clock: &impl Clock) -> Self {
        Timeline { start_us: clock.wall_us() }
    }

    /// The stamp of clock time `at`.
    pub(super) fn stamp(&self, at: Duration) -> i64 {
        self.start_us.saturating_add(i64::try_from(at.as_micros()).unwrap_or(i64::MAX))
    }
}

/// How many of its own recent sends the recorder remembers, to know their
/// copies when multicast loops them back.
const ECHOES: usize = 64;

/// `--record`: an LCM event log of every message the loop received and
/// every message it sent (written as sent), each once, on the loop's
/// timeline. On a multicast URL the loop also hears its own messages come
/// back; those copies (the same sequence number, channel and bytes as a
/// recent send) are not written again.
pub(super) struct Recorder {
    pub(super) log: LogWriter<BufWriter<std::fs::File>>,
    /// Recent sends: (LCM sequence number, length, hash of channel and data).
    sent: [(u32, usize, u64); ECHOES],
    next: usize,
}

/// FNV-1a over the channel and the data (cheap; a filter, not a checksum).
fn fingerprint(channel: &str, data: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in channel.as_bytes().iter().chain([0u8].iter()).chain(data) {
        h = (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
    }
    h
}

impl Recorder {
    pub(super) fn create(path: &std::path::Path) -> std::io::Result<Self> {
        Ok(Recorder {
            log: LogWriter::new(BufWriter::new(std::fs::File::create(path)?)),
            sent: [(0, usize::MAX, 0); ECHOES],
            next: 0,
        })
    }

    /// A received message (`seq`: its LCM sequence number, when it came in
    /// one datagram), stamped `utime`.
    pub(super) fn incoming(
        &mut self,
        utime: i64,
        seq: Option<u32>,
        channel: &str,
        data: &[u8],
    ) -> std::io::Result<()> {
        let h = fingerprint(channel, data);
        let echo = self.sent.iter().any(|&(s, n, f)| n == data.len() && f == h && seq.is_none_or(|q| q == s));
        if echo { Ok(()) } else { self.log.write(utime, channel, data) }
    }

    /// A message this loop sent with LCM sequence number `seq`, stamped `utime`.
    pub(super) fn outgoing(
        &mut self,
        utime: i64,
        seq: u32,
        channel: &str,
        data: &[u8],
    ) -> std::io::Result<()> {
        self.sent[self.next] = (seq, data.len(), fingerprint(channel, data));
        self.next = (self.next + 1) % ECHOES;
        self.log.write(utime, channel, data)
    }
}

/// Where the loop's recording goes, and the failures writing it (a lost
/// log entry must not go unnoticed, nor stop the loop).
#[derive(Default)]
pub(super) struct Out {
    pub(super) rec: Option<Recorder>,
    pub(super) record_errors: u64,
}

impl Out {
    fn record_error(&mut self, e: &std::io::Error) {
        if self.record_errors == 0 {
            tracing::warn!("--record: {e} (counted as record_errors; the run goes on)");
        }
        self.record_errors += 1;
    }

    /// A message received, stamped `utime`.
    pub(super) fn incoming(&mut self, utime: i64, seq: Option<u32>, channel: &str, data: &[u8]) {
        if let Some(Err(e)) = self.rec.as_mut().map(|w| w.incoming(utime, seq, channel, data)) {
            self.record_error(&e);
        }
    }

    /// A message sent with LCM sequence number `seq`, stamped `utime`.
    pub(super) fn outgoing(&mut self, utime: i64, seq: u32, channel: &str, data: &[u8]) {
        if let Some(Err(e)) = self.rec.as_mut().map(|w| w.outgoing(utime, seq, channel, data)) {
            self.record_error(&e);
        }
    }

    /// Flush the recording at the end of a run.
    pub(super) fn flush(&mut self) {
        if let Some(w) = self.rec.as_mut()
            && let Err(e) = w.log.flush()
        {
            self.record_errors += 1;
            tracing::warn!("--record: {e}");
        }
    }
}
