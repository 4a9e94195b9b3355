//! LCM's UDP datagrams, pure (no sockets): parsing, building, and the
//! reassembly of fragmented messages.
//!
//! - **short** (magic `LC02`): u32 magic, u32 sequence, channel, NUL,
//!   payload — when channel + NUL + payload ≤ 65 499 bytes;
//! - **fragment** (magic `LC03`, 20-byte header): u32 magic, u32 sequence,
//!   u32 message size, u32 fragment offset, u16 fragment number, u16
//!   fragment count; the first fragment carries channel + NUL before its
//!   data; each fragment carries at most 65 487 bytes after the header.
//!
//! All integers big-endian. Channel names are at most 63 bytes.

use std::collections::VecDeque;
use std::net::SocketAddr;

/// The first 4 bytes of a short datagram (a whole message), "LC02".
pub const MAGIC_SHORT: u32 = 0x4c43_3032; // "LC02"
/// The first 4 bytes of a fragment of a large message, "LC03".
pub const MAGIC_FRAGMENT: u32 = 0x4c43_3033; // "LC03"
/// Largest channel + NUL + payload sent as one short datagram.
pub const SHORT_MAX: usize = 65_499;
/// Largest payload of a fragment (after its 20-byte header).
pub const FRAGMENT_MAX_PAYLOAD: usize = 65_487;
/// The longest channel name LCM allows (bytes).
pub const MAX_CHANNEL: usize = 63;
/// Largest message we reassemble (LCM's own sender never exceeds this order).
pub const MAX_MESSAGE: usize = 64 * 1024 * 1024;

/// Why a datagram was dropped. Each has a counter in [`DropCounts`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DropReason {
    #[error("datagram too short for its header")]
    /// Shorter than its header.
    Truncated,
    #[error("unknown magic")]
    /// Neither LC02 nor LC03.
    BadMagic,
    #[error("channel without NUL, longer than 63 bytes or not UTF-8")]
    /// A channel name too long, without its NUL, or not UTF-8.
    BadChannel,
    #[error("fragment fields out of range")]
    /// A fragment whose index, offset or size does not fit its message.
    FragmentOutOfRange,
    #[error("fragment inconsistent with earlier ones of its message")]
    /// A fragment that disagrees with the others of its message.
    FragmentInconsistent,
    #[error("partial message discarded as stale")]
    /// A partial message given up (a newer one from its sender, or too old).
    Stale,
}

/// Drops per reason, and what got through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DropCounts {
    /// Datagrams shorter than their header.
    pub truncated: u64,
    /// Datagrams that are not LCM.
    pub bad_magic: u64,
    /// Bad channel names.
    pub bad_channel: u64,
    /// Fragments outside their message.
    pub fragment_out_of_range: u64,
    /// Fragments that disagree with their message.
    pub fragment_inconsistent: u64,
    /// Partial messages given up.
    pub stale: u64,
    /// Complete messages delivered.
    pub messages: u64,
}

impl DropCounts {
    /// Count one drop for `r`.
    pub fn count(&mut self, r: DropReason) {
        match r {
            DropReason::Truncated => self.truncated += 1,
            DropReason::BadMagic => self.bad_magic += 1,
            DropReason::BadChannel => self.bad_channel += 1,
            DropReason::FragmentOutOfRange => self.fragment_out_of_range += 1,
            DropReason::FragmentInconsistent => self.fragment_inconsistent += 1,
            DropReason::Stale => self.stale += 1,
        }
    }

    /// All drops.
    pub fn dropped(&self) -> u64 {
        self.truncated
            + self.bad_magic
            + self.bad_channel
            + self.fragment_out_of_range
            + self.fragment_inconsistent
            + self.stale
    }
}

/// A parsed datagram, borrowing the receive buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Datagram<'a> {
    /// A whole message (LC02).
    Short {
        /// The sender's message number.
        seq: u32,
        /// The channel.
        channel: &'a str,
        /// The message.
        payload: &'a [u8],
    },
    /// One piece of a large message (LC03).
    Fragment {
        /// The sender's message number.
        seq: u32,
        /// The whole message's size (bytes).
        msg_size: u32,
        /// Where this piece goes in it.
        offset: u32,
        /// This piece's number, from 0.
        index: u16,
        /// How many pieces the message has.
        count: u16,
        /// The channel (in the first piece only).
        channel: Option<&'a str>,
        /// This piece's bytes.
        data: &'a [u8],
    },
}

fn be32(b: &[u8], i: usize) -> u32 {
    u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

fn be16(b: &[u8], i: usize) -> u16 {
    u16::from_be_bytes([b[i], b[i + 1]])
}

fn channel(b: &[u8]) -> Result<(&str, &[u8]), DropReason> {
    let n = b.iter().take(MAX_CHANNEL + 1).position(|c| *c == 0).ok_or(DropReason::BadChannel)?;
    let ch = std::str::from_utf8(&b[..n]).map_err(|_| DropReason::BadChannel)?;
    Ok((ch, &b[n + 1..]))
}

/// Parse one datagram; never panics, whatever the bytes.
pub fn parse(b: &[u8]) -> Result<Datagram<'_>, DropReason> {
    if b.len() < 8 {
        return Err(DropReason::Truncated);
    }
    match be32(b, 0) {
        MAGIC_SHORT => {
            let (channel, payload) = channel(&b[8..])?;
            Ok(Datagram::Short { seq: be32(b, 4), channel, payload })
        }
        MAGIC_FRAGMENT => {
            if b.len() < 20 {
                return Err(DropReason::Truncated);
            }
            let (seq, msg_size, offset) = (be32(b, 4), be32(b, 8), be32(b, 12));
            let (index, count) = (be16(b, 16), be16(b, 18));
            // No datagram carries more than FRAGMENT_MAX_PAYLOAD bytes after
            // its header, so `count` fragments cannot make a larger message:
            // a forged first fragment must not make the reassembler set
            // aside megabytes it could never fill.
            let most = u64::from(count) * FRAGMENT_MAX_PAYLOAD as u64;
            if count == 0 || index >= count || msg_size as usize > MAX_MESSAGE || u64::from(msg_size) > most {
                return Err(DropReason::FragmentOutOfRange);
            }
            let (ch, data) = if index == 0 {
                let (c, d) = channel(&b[20..])?;
                (Some(c), d)
            } else {
                (None, &b[20..])
            };
            if (offset as u64) + (data.len() as u64) > msg_size as u64 {
                return Err(DropReason::FragmentOutOfRange);
            }
            Ok(Datagram::Fragment { seq, msg_size, offset, index, count, channel: ch, data })
        }
        _ => Err(DropReason::BadMagic),
    }
}

/// Why a message cannot be sent.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SendError {
    #[error("channel `{0}` is longer than 63 bytes or holds a NUL")]
    /// The channel name cannot be sent.
    BadChannel(String),
    #[error("message of {0} bytes is too large for LCM's fragment count")]
    /// More fragments than LCM can number.
    TooLarge(usize),
}

/// Build a short (LC02) datagram into `out` (cleared; its capacity reused,
/// so the servo loop allocates nothing). `None` if the message needs
/// fragments or the channel is bad: use [`build`].
pub fn build_short_into(seq: u32, channel: &str, payload: &[u8], out: &mut Vec<u8>) -> Option<()> {
    if channel.len() > MAX_CHANNEL
        || channel.as_bytes().contains(&0)
        || channel.len() + 1 + payload.len() > SHORT_MAX
    {
        return None;
    }
    out.clear();
    out.extend_from_slice(&MAGIC_SHORT.to_be_bytes());
    out.extend_from_slice(&seq.to_be_bytes());
    out.extend_from_slice(channel.as_bytes());
    out.push(0);
    out.extend_from_slice(payload);
    Some(())
}

/// Build the datagrams of one message into `out` (cleared; reused).
pub fn build(seq: u32, channel: &str, payload: &[u8], out: &mut Vec<Vec<u8>>) -> Result<(), SendError> {
    if channel.len() > MAX_CHANNEL || channel.as_bytes().contains(&0) {
        return Err(SendError::BadChannel(channel.to_owned()));
    }
    let ch = channel.len() + 1;
    out.clear();
    if ch + payload.len() <= SHORT_MAX {
        let mut d = Vec::with_capacity(8 + ch + payload.len());
        d.extend_from_slice(&MAGIC_SHORT.to_be_bytes());
        d.extend_from_slice(&seq.to_be_bytes());
        d.extend_from_slice(channel.as_bytes());
        d.push(0);
        d.extend_from_slice(payload);
        out.push(d);
        return Ok(());
    }
    let total = ch + payload.len();
    let count = total.div_ceil(FRAGMENT_MAX_PAYLOAD);
    let too_large = || SendError::TooLarge(payload.len());
    let count16 = u16::try_from(count).map_err(|_| too_large())?;
    let size32 = u32::try_from(payload.len()).map_err(|_| too_large())?;
    let mut offset = 0usize;
    for index in 0..count16 {
        let room = if index == 0 { FRAGMENT_MAX_PAYLOAD - ch } else { FRAGMENT_MAX_PAYLOAD };
        // Within the message, whose size fits 32 bits.
        let offset32 = u32::try_from(offset).map_err(|_| too_large())?;
        let n = room.min(payload.len() - offset);
        let mut d = Vec::with_capacity(20 + FRAGMENT_MAX_PAYLOAD);
        d.extend_from_slice(&MAGIC_FRAGMENT.to_be_bytes());
        d.extend_from_slice(&seq.to_be_bytes());
        d.extend_from_slice(&size32.to_be_bytes());
        d.extend_from_slice(&offset32.to_be_bytes());
        d.extend_from_slice(&index.to_be_bytes());
        d.extend_from_slice(&count16.to_be_bytes());
        if index == 0 {
            d.extend_from_slice(channel.as_bytes());
            d.push(0);
        }
        d.extend_from_slice(&payload[offset..offset + n]);
        offset += n;
        out.push(d);
    }
    Ok(())
}

#[derive(Debug)]
struct Partial {
    from: SocketAddr,
    seq: u32,
    channel: Option<String>,
    /// The declared message size (nothing of it is allocated until the
    /// fragments arrive: a forged header costs only what was received).
    size: usize,
    /// The fragments received: (offset, bytes).
    pieces: Vec<(usize, Vec<u8>)>,
    /// Bytes held in `pieces`.
    held: usize,
    /// What the partial costs in memory: its bytes, and the bookkeeping of
    /// each piece ([`PIECE_COST`]) and of `seen` (what the cap counts).
    cost: usize,
    count: u16,
    seen: Vec<bool>,
    received: u16,
    age: u64,
}

/// A complete message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    /// The channel.
    pub channel: String,
    /// The message.
    pub data: Vec<u8>,
    /// Its sender.
    pub from: SocketAddr,
}

/// Reassembles fragmented messages, keyed by sender and sequence. At most
/// `MAX_PARTIALS` messages are in flight; a newer message from the same
/// sender, or too many in flight, discards the oldest partial (counted
/// stale), as does a partial untouched for `STALE_AFTER` datagrams.
#[derive(Debug, Default)]
pub struct Reassembler {
    partials: VecDeque<Partial>,
    clock: u64,
    /// Datagrams dropped, by reason.
    pub counts: DropCounts,
}

const MAX_PARTIALS: usize = 16;

/// The most bytes all partial messages together may hold, with their
/// bookkeeping; beyond it the oldest are dropped (counted as stale).
pub const MAX_HELD_BYTES: usize = 16 * 1024 * 1024;

/// What one received fragment costs besides its bytes: its entry in the
/// pieces list (offset and a vector), twice for the list's growth by
/// doubling, and the allocator's overhead for its bytes (a 1-byte fragment
/// still takes a minimum-size block of 32 bytes).
pub const PIECE_COST: usize = 2 * std::mem::size_of::<(usize, Vec<u8>)>() + 32;
const STALE_AFTER: u64 = 4096;

impl Reassembler {
    /// Feed one datagram; a complete message comes out when it completes one.
    pub fn push(&mut self, from: SocketAddr, bytes: &[u8]) -> Option<Message> {
        self.clock += 1;
        let d = match parse(bytes) {
            Ok(d) => d,
            Err(r) => {
                self.counts.count(r);
                return None;
            }
        };
        match d {
            Datagram::Short { channel, payload, .. } => {
                self.counts.messages += 1;
                Some(Message { channel: channel.to_owned(), data: payload.to_vec(), from })
            }
            Datagram::Fragment { seq, msg_size, offset, index, count, channel, data } => {
                let i = self.partial(from, seq, msg_size, count);
                let p = &mut self.partials[i];
                if p.count != count || p.size != msg_size as usize || p.seen[index as usize] {
                    self.counts.fragment_inconsistent += 1;
                    if p.count != count || p.size != msg_size as usize {
                        self.partials.remove(i);
                    }
                    return None;
                }
                p.seen[index as usize] = true;
                p.received += 1;
                p.age = self.clock;
                if let Some(c) = channel {
                    p.channel = Some(c.to_owned());
                }
                p.pieces.push((offset as usize, data.to_vec()));
                p.held += data.len();
                p.cost += data.len() + PIECE_COST;
                if p.received == p.count {
                    let p = self.partials.remove(i)?;
                    self.complete(p)
                } else {
                    self.cap_memory();
                    None
                }
            }
        }
    }

    /// The index of the partial message `seq` from `from`, started if new:
    /// old partials expire first (untouched too long, or older than this
    /// one from the same sender), and the oldest goes when too many are
    /// in flight.
    fn partial(&mut self, from: SocketAddr, seq: u32, msg_size: u32, count: u16) -> usize {
        let clock = self.clock;
        let before = self.partials.len();
        self.partials
            .retain(|p| clock - p.age <= STALE_AFTER && !(p.from == from && p.seq != seq && p.seq < seq));
        self.counts.stale += (before - self.partials.len()) as u64;
        if let Some(i) = self.partials.iter().position(|p| p.from == from && p.seq == seq) {
            return i;
        }
        if self.partials.len() >= MAX_PARTIALS {
            self.partials.pop_front();
            self.counts.stale += 1;
        }
        self.partials.push_back(Partial {
            from,
            seq,
            channel: None,
            size: msg_size as usize,
            pieces: Vec::new(),
            held: 0,
            cost: count as usize + std::mem::size_of::<Partial>(),
            count,
            seen: vec![false; count as usize],
            received: 0,
            age: clock,
        });
        self.partials.len() - 1
    }

    /// A partial message with every fragment in: the message, if its
    /// pieces cover it exactly and the first named its channel.
    fn complete(&mut self, p: Partial) -> Option<Message> {
        // Every byte of the message, once.
        if p.held != p.size {
            self.counts.fragment_inconsistent += 1;
            return None;
        }
        let mut whole = vec![0u8; p.size];
        for (at, bytes) in &p.pieces {
            whole[*at..*at + bytes.len()].copy_from_slice(bytes);
        }
        match p.channel {
            Some(channel) => {
                self.counts.messages += 1;
                Some(Message { channel, data: whole, from: p.from })
            }
            None => {
                self.counts.fragment_inconsistent += 1;
                None
            }
        }
    }

    /// The memory cap over every partial message, bookkeeping included:
    /// oldest first, then (a single partial over the cap alone, of tiny
    /// fragments) that one too.
    fn cap_memory(&mut self) {
        let mut total: usize = self.partials.iter().map(|p| p.cost).sum();
        while total > MAX_HELD_BYTES {
            let Some(old) = self.partials.pop_front() else { break };
            total -= old.cost;
            self.counts.stale += 1;
        }
    }

    /// Bytes all partial messages hold now, bookkeeping included (what the
    /// cap, [`MAX_HELD_BYTES`], counts).
    pub fn held_bytes(&self) -> usize {
        self.partials.iter().map(|p| p.cost).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr() -> SocketAddr {
        "127.0.0.1:9".parse().unwrap_or_else(|_| SocketAddr::from(([127, 0, 0, 1], 9)))
    }

    #[test]
    fn a_short_message_round_trips() {
        let mut out = Vec::new();
        build(7, "CHAN", b"hello", &mut out).unwrap(); // ok: unit test
        assert_eq!(out.len(), 1);
        assert_eq!(&out[0][..4], b"LC02");
        let mut r = Reassembler::default();
        let m = r.push(addr(), &out[0]).unwrap(); // ok: unit test
        assert_eq!((m.channel.as_str(), m.data.as_slice()), ("CHAN", &b"hello"[..]));
    }

    #[test]
    fn a_200_kb_message_fragments_and_reassembles_in_any_order() {
        let payload: Vec<u8> = (0..200_000u32).map(|i| (i * 7 % 251) as u8).collect();
        let mut out = Vec::new();
        build(9, "BIG", &payload, &mut out).unwrap(); // ok: unit test
        assert_eq!(out.len(), 4);
        assert!(out.iter().all(|d| d.len() <= 20 + FRAGMENT_MAX_PAYLOAD && &d[..4] == b"LC03"));
        let mut r = Reassembler::default();
        for i in [2, 0, 3] {
            assert!(r.push(addr(), &out[i]).is_none());
        }
        let m = r.push(addr(), &out[1]).unwrap(); // ok: unit test
        assert_eq!(m.channel, "BIG");
        assert_eq!(m.data, payload);
    }

    #[test]
    fn a_fragment_declaring_more_than_its_count_could_carry_is_dropped() {
        // LC03 header: seq 1, msg_size 10 MB, offset 0, index 0 of 1, then "F\0" and 3 bytes.
        let mut d = b"LC03".to_vec();
        for v in [1u32, 10_000_000, 0] {
            d.extend_from_slice(&v.to_be_bytes());
        }
        d.extend_from_slice(&[0, 0, 0, 1]);
        d.extend_from_slice(b"F\0abc");
        assert_eq!(parse(&d), Err(DropReason::FragmentOutOfRange));
        // 153 fragments could carry it: then it is a (partial) message.
        d[18..20].copy_from_slice(&153u16.to_be_bytes());
        assert!(matches!(parse(&d), Ok(Datagram::Fragment { count: 153, .. })));
        // The largest real message of that count still fits.
        let mut out = Vec::new();
        build(2, "F", &vec![5u8; 3 * FRAGMENT_MAX_PAYLOAD - 2], &mut out).unwrap(); // ok: unit test
        assert_eq!(out.len(), 3);
        let mut r = Reassembler::default();
        let got = out.iter().filter_map(|x| r.push(addr(), x)).next().unwrap(); // ok: unit test
        assert_eq!(got.data.len(), 3 * FRAGMENT_MAX_PAYLOAD - 2);
    }

    #[test]
    fn partial_messages_cost_the_bytes_received_not_the_bytes_declared() {
        // The first fragment of a 4 MB message from 16 senders: each holds
        // one fragment's bytes, not 4 MB.
        let big = vec![7u8; 4 * 1024 * 1024];
        let mut frags = Vec::new();
        build(1, "BIG", &big, &mut frags).unwrap_or_else(|e| panic!("{e}"));
        let mut r = Reassembler::default();
        for k in 0..16u16 {
            let from = SocketAddr::from(([127, 0, 0, 1], 9000 + k));
            assert!(r.push(from, &frags[0]).is_none());
        }
        // One fragment's bytes and its bookkeeping (the seen-list of its
        // message's fragments, the partial's own header) each.
        let one = frags[0].len() + PIECE_COST + frags.len() + std::mem::size_of::<Partial>();
        assert!(r.held_bytes() <= 16 * one, "{} bytes held", r.held_bytes());
        // All of one sender's fragments still make the message.
        let from = SocketAddr::from(([127, 0, 0, 1], 9000));
        let mut got = None;
        for f in &frags[1..] {
            got = got.or(r.push(from, f));
        }
        assert_eq!(got.map(|m| m.data.len()), Some(big.len()));
    }

    #[test]
    fn bad_datagrams_are_counted_by_reason() {
        let mut r = Reassembler::default();
        r.push(addr(), b"LC0");
        r.push(addr(), b"XXXXXXXXXXXX");
        r.push(addr(), b"LC02\0\0\0\x01no-nul-here");
        let mut frag = Vec::new();
        build(1, "F", &vec![1u8; 70_000], &mut frag).unwrap(); // ok: unit test
        let mut bad = frag[1].clone();
        bad[17] = 9; // index 9 of 2
        r.push(addr(), &bad);
        r.push(addr(), &frag[0]);
        r.push(addr(), &frag[0]); // duplicate
        let c = r.counts;
        assert_eq!(
            (c.truncated, c.bad_magic, c.bad_channel, c.fragment_out_of_range, c.fragment_inconsistent),
            (1, 1, 1, 1, 1)
        );
        assert_eq!(c.messages, 0);
    }

    #[test]
    fn long_channels_are_refused_on_both_sides() {
        let mut out = Vec::new();
        assert!(build(1, &"x".repeat(64), b"", &mut out).is_err());
        let mut d = b"LC02\0\0\0\x01".to_vec();
        d.extend_from_slice(&[b'x'; 64]);
        d.push(0);
        assert_eq!(parse(&d), Err(DropReason::BadChannel));
    }
}
