//! LCM event logs (lcm-logger's format), to record and replay any run.
//!
//! Each event: u32 sync word 0xEDA1DA01, i64 event number, i64 timestamp
//! (µs since the epoch), i32 channel length, i32 data length, the channel
//! bytes, the data bytes; all big-endian. The reader skips forward to the
//! next sync word after garbage, counting the bytes it skipped.

use std::io::{self, Read, Write};

/// The word each event of a log starts with.
pub const SYNC: u32 = 0xEDA1_DA01;

/// One logged event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Event {
    /// The event's number in the log.
    pub number: i64,
    /// When it was received (µs since the Unix epoch).
    pub utime: i64,
    /// Its channel.
    pub channel: String,
    /// The message.
    pub data: Vec<u8>,
}

/// Why a log could not be read.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("log I/O: {0}")]
    /// Reading failed.
    Io(#[from] io::Error),
    #[error("event {number}: bad lengths (channel {channel}, data {data})")]
    /// An event whose channel or data length is negative or absurd.
    BadLengths {
        /// The event's number.
        number: i64,
        /// Its channel length.
        channel: i32,
        /// Its data length.
        data: i32,
    },
    #[error("event {0}: channel is not UTF-8")]
    /// An event whose channel is not UTF-8 (its number).
    BadChannel(i64),
    #[error("log ends inside an event")]
    /// The log ends inside an event.
    Truncated,
    #[error("no event sync word in {0} bytes: not an LCM log")]
    /// No sync word where an event should start (the offset).
    NoSync(u64),
}

/// Writes events, numbering them from 0.
#[derive(Debug)]
pub struct LogWriter<W: Write> {
    out: W,
    next: i64,
}

impl<W: Write> LogWriter<W> {
    /// A log written to `out`, numbering events from 0.
    pub fn new(out: W) -> Self {
        LogWriter { out, next: 0 }
    }

    /// Append one event (refused, as `InvalidInput`, if the channel or the
    /// data is longer than a log's 32-bit length fields hold).
    pub fn write(&mut self, utime: i64, channel: &str, data: &[u8]) -> io::Result<()> {
        let len = |n: usize| {
            i32::try_from(n)
                .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "too long for an LCM log event"))
        };
        let (channel_len, data_len) = (len(channel.len())?, len(data.len())?);
        let mut head = [0u8; 28];
        head[0..4].copy_from_slice(&SYNC.to_be_bytes());
        head[4..12].copy_from_slice(&self.next.to_be_bytes());
        head[12..20].copy_from_slice(&utime.to_be_bytes());
        head[20..24].copy_from_slice(&channel_len.to_be_bytes());
        head[24..28].copy_from_slice(&data_len.to_be_bytes());
        self.out.write_all(&head)?;
        self.out.write_all(channel.as_bytes())?;
        self.out.write_all(data)?;
        self.next += 1;
        Ok(())
    }

    /// Flush what was written.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// The writer back.
    pub fn into_inner(self) -> W {
        self.out
    }
}

/// Reads events.
#[derive(Debug)]
pub struct LogReader<R: Read> {
    input: R,
    /// Bytes skipped looking for a sync word.
    pub skipped: u64,
    /// Events skipped because their header was corrupt (impossible
    /// lengths, a channel that is not UTF-8): reading goes on at the next
    /// sync word.
    pub corrupt: u64,
}

/// Largest event data accepted (the largest LCM message standoff
/// reassembles is 64 MB).
const MAX_DATA: i32 = 64 * 1024 * 1024;

/// Bytes searched for a sync word before the input is judged not a log
/// (`/dev/zero` and other endless inputs stop here).
pub const MAX_SYNC_SEARCH: u64 = 64 * 1024 * 1024;

impl<R: Read> LogReader<R> {
    /// Read the log in `input` from its start.
    pub fn new(input: R) -> Self {
        LogReader { input, skipped: 0, corrupt: 0 }
    }

    fn read_exact_or_eof(&mut self, buf: &mut [u8]) -> Result<bool, LogError> {
        let mut got = 0;
        while got < buf.len() {
            match self.input.read(&mut buf[got..]) {
                Ok(0) if got == 0 => return Ok(false),
                Ok(0) => return Err(LogError::Truncated),
                Ok(n) => got += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        }
        Ok(true)
    }

    /// The next event, or `None` at the end of the log.
    pub fn next_event(&mut self) -> Result<Option<Event>, LogError> {
        loop {
            // Find the sync word.
            let mut w = [0u8; 4];
            if !self.read_exact_or_eof(&mut w)? {
                return Ok(None);
            }
            let mut searched = 0u64;
            while u32::from_be_bytes(w) != SYNC {
                let mut b = [0u8; 1];
                if !self.read_exact_or_eof(&mut b)? {
                    self.skipped += 4;
                    return Ok(None);
                }
                w = [w[1], w[2], w[3], b[0]];
                self.skipped += 1;
                searched += 1;
                if searched > MAX_SYNC_SEARCH {
                    return Err(LogError::NoSync(searched));
                }
            }
            let mut head = [0u8; 24];
            if !self.read_exact_or_eof(&mut head)? {
                return Err(LogError::Truncated);
            }
            let number = i64::from_be_bytes(head[0..8].try_into().unwrap_or([0; 8]));
            let utime = i64::from_be_bytes(head[8..16].try_into().unwrap_or([0; 8]));
            let clen = i32::from_be_bytes(head[16..20].try_into().unwrap_or([0; 4]));
            let dlen = i32::from_be_bytes(head[20..24].try_into().unwrap_or([0; 4]));
            if !(0..=4096).contains(&clen) || !(0..=MAX_DATA).contains(&dlen) {
                // A corrupt header (or a sync word inside some data): go on
                // at the next sync word.
                self.corrupt += 1;
                continue;
            }
            let mut channel = vec![0u8; clen as usize];
            let mut data = vec![0u8; dlen as usize];
            if !(self.read_exact_or_eof(&mut channel)? || clen == 0) {
                return Err(LogError::Truncated);
            }
            if !(self.read_exact_or_eof(&mut data)? || dlen == 0) {
                return Err(LogError::Truncated);
            }
            match String::from_utf8(channel) {
                Ok(channel) => return Ok(Some(Event { number, utime, channel, data })),
                Err(_) => self.corrupt += 1,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_round_trip_and_garbage_is_skipped() {
        let mut w = LogWriter::new(Vec::new());
        w.write(1_000, "A", b"xyz").unwrap(); // ok: unit test
        w.write(2_000, "BB", b"").unwrap(); // ok: unit test
        let mut bytes = w.into_inner();
        bytes.splice(0..0, [1u8, 2, 3]);
        let mut r = LogReader::new(bytes.as_slice());
        let a = r.next_event().unwrap().unwrap(); // ok: unit test
        assert_eq!((a.number, a.utime, a.channel.as_str(), a.data.as_slice()), (0, 1_000, "A", &b"xyz"[..]));
        let b = r.next_event().unwrap().unwrap(); // ok: unit test
        assert_eq!((b.number, b.channel.as_str(), b.data.len()), (1, "BB", 0));
        assert!(r.next_event().unwrap().is_none()); // ok: unit test
        assert_eq!(r.skipped, 3);
    }

    #[test]
    fn a_corrupt_event_is_skipped_and_an_endless_input_is_refused() {
        let mut w = LogWriter::new(Vec::new());
        w.write(1, "A", b"one").unwrap(); // ok: unit test
        w.write(2, "B", b"two").unwrap(); // ok: unit test
        w.write(3, "C", b"three").unwrap(); // ok: unit test
        let mut bytes = w.into_inner();
        // Event 1's data length becomes -1.
        let second = 28 + 1 + 3;
        bytes[second + 24..second + 28].copy_from_slice(&(-1i32).to_be_bytes());
        let mut r = LogReader::new(bytes.as_slice());
        let names: Vec<String> =
            std::iter::from_fn(|| r.next_event().ok().flatten()).map(|e| e.channel).collect();
        assert_eq!(names, ["A", "C"]);
        assert_eq!(r.corrupt, 1);
        // An input of zeros that never ends.
        let mut zeros = LogReader::new(io::repeat(0));
        assert!(matches!(zeros.next_event(), Err(LogError::NoSync(_))));
    }

    #[test]
    fn a_truncated_log_says_so() {
        let mut w = LogWriter::new(Vec::new());
        w.write(1, "A", b"0123456789").unwrap(); // ok: unit test
        let bytes = w.into_inner();
        let mut r = LogReader::new(&bytes[..bytes.len() - 3]);
        assert!(matches!(r.next_event(), Err(LogError::Truncated)));
    }
}
