//! The one receive loop: a blocking, allocation-free LCM socket.
//!
//! [`LcmSocket`] turns datagrams into whole messages by channel and
//! publishes messages as datagrams. Short (LC02) datagrams are handed out
//! in place from one reused receive buffer and built into one reused send
//! buffer, so a servo loop whose messages fit one datagram allocates
//! nothing; fragmented (LC03) messages go through the [`Reassembler`]
//! (they are the large, decimated reports). Bad datagrams are counted by
//! reason ([`DropCounts`]) and skipped, never handed out.
//!
//! The datagrams themselves come from a [`Link`]: the kernel's UDP sockets
//! ([`Udp`], for every binary) or a test's script (a fake link with a mock
//! clock, so a loop's stale-skip, missed and overrun logic can be driven
//! deterministically, as mini-redis runs its server on any listener).

use super::datagram::{self, Datagram, DropCounts, Reassembler, SendError};
use super::transport::{LcmUrl, TransportError, sender, std_socket};
use std::net::SocketAddr;
use std::time::Duration;

/// Largest datagram LCM sends (and so the receive buffer).
pub const MAX_DATAGRAM: usize = 65_536;

/// Where datagrams come from and go.
pub trait Link {
    /// One datagram into `buf` if one is waiting, without blocking: its
    /// length and sender. `None` when nothing is waiting (or the receive
    /// failed; the link counts that).
    fn try_recv(&mut self, buf: &mut [u8]) -> Option<(usize, SocketAddr)>;
    /// Block until a datagram may be waiting, at most `timeout`.
    fn wait(&mut self, timeout: Duration);
    /// One step of a busy poll: return at once, without sleeping (a
    /// simulated link lets its clock move on, so that a loop polling it
    /// makes progress). The default is the CPU's spin-loop hint.
    fn spin(&mut self) {
        std::hint::spin_loop();
    }
    /// Send one datagram to the link's destination.
    fn send(&mut self, datagram: &[u8]) -> std::io::Result<()>;
}

/// The kernel's sockets for an LCM URL: one receiving (for multicast,
/// bound to the group) and one sending from a port of its own, so that a
/// peer can lock onto this process's datagrams (`crate::trust`).
#[derive(Debug)]
pub struct Udp {
    rx: std::net::UdpSocket,
    tx: std::net::UdpSocket,
    dest: SocketAddr,
    /// The receive buffer the kernel granted (bytes).
    pub recv_buf_granted: usize,
    /// Receives that failed other than for want of a datagram.
    pub recv_errors: u64,
}

impl Udp {
    /// Open the sockets of `url`.
    pub fn open(url: &LcmUrl) -> Result<Self, TransportError> {
        let (rx, dest, granted) = std_socket(url)?;
        rx.set_nonblocking(true)?;
        let tx = match sender(url)? {
            Some(t) => t,
            None => rx.try_clone()?,
        };
        Ok(Udp { rx, tx, dest, recv_buf_granted: granted, recv_errors: 0 })
    }

    /// The same sockets again, for a second thread: one thread receives,
    /// the other publishes (from the same port, so a peer's lock holds).
    pub fn try_clone(&self) -> std::io::Result<Self> {
        Ok(Udp {
            rx: self.rx.try_clone()?,
            tx: self.tx.try_clone()?,
            dest: self.dest,
            recv_buf_granted: self.recv_buf_granted,
            recv_errors: 0,
        })
    }
}

impl Link for Udp {
    fn try_recv(&mut self, buf: &mut [u8]) -> Option<(usize, SocketAddr)> {
        match self.rx.recv_from(buf) {
            Ok(got) => Some(got),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => None,
            Err(_) => {
                self.recv_errors += 1;
                None
            }
        }
    }

    /// `ppoll` with the timeout to the microsecond (`poll`'s milliseconds
    /// would wake a 400 Hz loop's pre-warm up to 1 ms late).
    fn wait(&mut self, timeout: Duration) {
        use std::os::fd::AsRawFd;
        let ts = libc::timespec {
            tv_sec: libc::time_t::try_from(timeout.as_secs()).unwrap_or(libc::time_t::MAX),
            tv_nsec: libc::c_long::from(timeout.subsec_nanos()),
        };
        let mut fds = libc::pollfd { fd: self.rx.as_raw_fd(), events: libc::POLLIN, revents: 0 };
        // SAFETY: one valid pollfd and one timespec, owned by this frame for
        // the duration of the call; no signal mask (null).
        let _ = unsafe { libc::ppoll(&mut fds, 1, &ts, std::ptr::null()) };
    }

    fn send(&mut self, datagram: &[u8]) -> std::io::Result<()> {
        self.tx.send_to(datagram, self.dest).map(|_| ())
    }
}

/// One received message, borrowed from the socket until its next call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received<'a> {
    /// The channel.
    pub channel: &'a str,
    /// The message.
    pub data: &'a [u8],
    /// Its sender.
    pub from: SocketAddr,
    /// Its LCM sequence number when it came in one datagram.
    pub seq: Option<u32>,
}

impl Received<'_> {
    /// A copy to keep (allocates; for tools and tests, not loops).
    pub fn to_message(&self) -> datagram::Message {
        datagram::Message { channel: self.channel.to_owned(), data: self.data.to_vec(), from: self.from }
    }
}

/// Where the last message handed out lives.
#[derive(Debug, Clone, Copy)]
enum Last {
    /// In the receive buffer, `n` bytes, from a peer.
    Short(usize, SocketAddr),
    /// Reassembled, in `whole`.
    Whole,
}

/// An LCM endpoint on a [`Link`]: whole messages in, messages out.
#[derive(Debug)]
pub struct LcmSocket<L: Link = Udp> {
    link: L,
    buf: Vec<u8>,
    reassembler: Reassembler,
    whole: Option<datagram::Message>,
    out: Vec<u8>,
    frags: Vec<Vec<u8>>,
    seq: u32,
    /// Datagrams the link refused to send.
    pub send_errors: u64,
}

impl LcmSocket<Udp> {
    /// The kernel's sockets for `url`.
    pub fn open(url: &LcmUrl) -> Result<Self, TransportError> {
        Ok(Self::new(Udp::open(url)?))
    }
}

impl<L: Link> LcmSocket<L> {
    /// An endpoint on `link` (the buffers are allocated here, once).
    pub fn new(link: L) -> Self {
        LcmSocket {
            link,
            buf: vec![0; MAX_DATAGRAM],
            reassembler: Reassembler::default(),
            whole: None,
            out: Vec::with_capacity(MAX_DATAGRAM),
            frags: Vec::new(),
            seq: 0,
            send_errors: 0,
        }
    }

    /// The link underneath.
    pub fn link(&self) -> &L {
        &self.link
    }

    /// The link underneath, mutably (a test's script).
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }

    /// Bad datagrams so far, by reason.
    pub fn counts(&self) -> DropCounts {
        self.reassembler.counts
    }

    /// The next whole message if one is waiting, without blocking.
    /// Datagrams that are bad, or fragments of a message not yet whole,
    /// are taken in and not handed out.
    pub fn try_recv(&mut self) -> Option<Received<'_>> {
        let last = self.next()?;
        self.view(last)
    }

    /// Block until a datagram may be waiting, at most `timeout`.
    pub fn wait(&mut self, timeout: Duration) {
        self.link.wait(timeout);
    }

    /// One step of a busy poll ([`Link::spin`]): no sleep.
    pub fn spin(&mut self) {
        self.link.spin();
    }

    /// The next whole message, waiting for one at most about `timeout`
    /// (one wait: `None` if nothing whole came in by then).
    pub fn recv(&mut self, timeout: Duration) -> Option<Received<'_>> {
        let last = match self.next() {
            Some(l) => l,
            None => {
                self.link.wait(timeout);
                self.next()?
            }
        };
        self.view(last)
    }

    /// The next whole message within `timeout` of wall-clock time, waiting
    /// as often as needed (for a real link: a scripted one moves its own
    /// clock, not the wall's).
    pub fn recv_within(&mut self, timeout: Duration) -> Option<Received<'_>> {
        let end = std::time::Instant::now() + timeout;
        let last = loop {
            if let Some(l) = self.next() {
                break l;
            }
            let now = std::time::Instant::now();
            if now >= end {
                return None;
            }
            self.link.wait(end - now);
        };
        self.view(last)
    }

    /// Take datagrams in until one completes a message (or none is waiting).
    fn next(&mut self) -> Option<Last> {
        loop {
            let (n, from) = self.link.try_recv(&mut self.buf)?;
            let bytes = self.buf.get(..n)?;
            match datagram::parse(bytes) {
                Ok(Datagram::Short { .. }) => return Some(Last::Short(n, from)),
                Ok(Datagram::Fragment { .. }) => {
                    if let Some(m) = self.reassembler.push(from, bytes) {
                        self.whole = Some(m);
                        return Some(Last::Whole);
                    }
                }
                Err(r) => self.reassembler.counts.count(r),
            }
        }
    }

    /// The message `last` says was taken in (a short one is parsed again
    /// in place: a header, cheaper than a copy).
    fn view(&self, last: Last) -> Option<Received<'_>> {
        match last {
            Last::Short(n, from) => match datagram::parse(self.buf.get(..n)?) {
                Ok(Datagram::Short { seq, channel, payload }) => {
                    Some(Received { channel, data: payload, from, seq: Some(seq) })
                }
                _ => None,
            },
            Last::Whole => self.whole.as_ref().map(|m| Received {
                channel: &m.channel,
                data: &m.data,
                from: m.from,
                seq: None,
            }),
        }
    }

    /// Publish `payload` on `channel` (fragmented when large); the LCM
    /// sequence number it went out with. A short message is built in the
    /// reused send buffer; a refused send is counted in `send_errors`.
    pub fn publish(&mut self, channel: &str, payload: &[u8]) -> Result<u32, SendError> {
        let seq = self.seq;
        if datagram::build_short_into(seq, channel, payload, &mut self.out).is_some() {
            if self.link.send(&self.out).is_err() {
                self.send_errors += 1;
            }
        } else {
            datagram::build(seq, channel, payload, &mut self.frags)?;
            for f in &self.frags {
                if self.link.send(f).is_err() {
                    self.send_errors += 1;
                }
            }
        }
        self.seq = self.seq.wrapping_add(1);
        Ok(seq)
    }
}
