//! LCM's UDP providers: multicast (`udpm://GROUP:PORT?ttl=N&recv_buf_size=B`,
//! LCM's provider, shared with real LCM processes through SO_REUSEADDR)
//! and plain unicast (`udp://BIND:PORT?peer=HOST:PORT`, for a
//! point-to-point link to an arm unit): URLs and the kernel sockets they
//! name. Messages go through [`crate::socket::LcmSocket`].
//!
//! The URL comes from `--lcm-url`, else `LCM_DEFAULT_URL`, else LCM's
//! default `udpm://239.255.76.67:7667?ttl=0`.

use super::datagram::SendError;
use socket2::{Domain, Protocol, Socket, Type};
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};

/// LCM's default provider: multicast on the host (ttl 0).
pub const DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";
/// Receive buffer asked for by default: fragmented bursts need room.
pub const DEFAULT_RECV_BUF: usize = 2 * 1024 * 1024;

/// A parsed provider URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LcmUrl {
    /// Multicast or unicast, and where.
    pub kind: Kind,
    /// The receive buffer to ask for (bytes).
    pub recv_buf_size: usize,
}

#[derive(Debug, Clone, PartialEq, Eq)]
/// Which provider.
pub enum Kind {
    /// `udpm://GROUP:PORT?ttl=N`.
    Multicast {
        /// The group.
        group: Ipv4Addr,
        /// The port.
        port: u16,
        /// Hops a datagram may take (0: this host only).
        ttl: u32,
    },
    /// `udp://BIND:PORT?peer=HOST:PORT`.
    Unicast {
        /// Where to receive.
        bind: SocketAddr,
        /// Where to send.
        peer: SocketAddr,
    },
}

impl std::fmt::Display for LcmUrl {
    /// The URL in the form [`LcmUrl::parse`] takes (the receive buffer
    /// left out).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.kind {
            Kind::Multicast { group, port, ttl } => write!(f, "udpm://{group}:{port}?ttl={ttl}"),
            Kind::Unicast { bind, peer } => write!(f, "udp://{bind}?peer={peer}"),
        }
    }
}

/// Why a URL or a socket failed.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("LCM URL `{url}`: {reason}")]
    /// A URL that does not parse.
    Url {
        /// The URL.
        url: String,
        /// Why.
        reason: String,
    },
    #[error("socket: {0}")]
    /// A socket call failed.
    Io(#[from] std::io::Error),
    #[error(transparent)]
    /// A message that cannot be sent.
    Send(#[from] SendError),
}

impl LcmUrl {
    /// The URL to use: `explicit`, else `LCM_DEFAULT_URL`, else LCM's default.
    pub fn resolve(explicit: Option<&str>) -> Result<Self, TransportError> {
        let env = std::env::var("LCM_DEFAULT_URL").ok().filter(|s| !s.is_empty());
        let url = explicit.map(str::to_owned).or(env).unwrap_or_else(|| DEFAULT_URL.to_owned());
        Self::parse(&url)
    }

    /// Parse `udpm://…` or `udp://…`.
    pub fn parse(url: &str) -> Result<Self, TransportError> {
        let bad = |reason: &str| TransportError::Url { url: url.to_owned(), reason: reason.to_owned() };
        let (scheme, rest) = url.split_once("://").ok_or_else(|| bad("expected udpm://… or udp://…"))?;
        let (addr, query) = rest.split_once('?').unwrap_or((rest, ""));
        let mut ttl = 0u32;
        let mut recv_buf_size = DEFAULT_RECV_BUF;
        let mut peer = None;
        for kv in query.split('&').filter(|s| !s.is_empty()) {
            let (k, v) = kv.split_once('=').ok_or_else(|| bad("options are key=value"))?;
            match k {
                "ttl" => ttl = v.parse().map_err(|_| bad("ttl must be a number 0–255"))?,
                "recv_buf_size" => {
                    recv_buf_size = v.parse().map_err(|_| bad("recv_buf_size must be a number of bytes"))?
                }
                "peer" => peer = Some(v.parse::<SocketAddr>().map_err(|_| bad("peer must be HOST:PORT"))?),
                other => return Err(bad(&format!("unknown option `{other}`"))),
            }
        }
        if ttl > 255 {
            return Err(bad("ttl must be 0–255"));
        }
        let kind = match scheme {
            "udpm" => {
                let sa: SocketAddrV4 = addr.parse().map_err(|_| bad("expected GROUP:PORT"))?;
                if !sa.ip().is_multicast() {
                    return Err(bad("not a multicast group"));
                }
                Kind::Multicast { group: *sa.ip(), port: sa.port(), ttl }
            }
            "udp" => {
                let bind: SocketAddr = addr.parse().map_err(|_| bad("expected BIND_HOST:PORT"))?;
                Kind::Unicast { bind, peer: peer.ok_or_else(|| bad("udp:// needs ?peer=HOST:PORT"))? }
            }
            _ => return Err(bad("scheme must be udpm or udp")),
        };
        Ok(LcmUrl { kind, recv_buf_size })
    }
}

/// A blocking socket for `url` (for real-time threads that must not wait
/// on an async scheduler), its destination address, and the receive buffer
/// the kernel granted.
pub fn std_socket(url: &LcmUrl) -> Result<(std::net::UdpSocket, SocketAddr, usize), TransportError> {
    let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
    socket.set_reuse_address(true)?;
    // SO_REUSEPORT too where LCM peers set it: the kernel then shares the port.
    #[cfg(unix)]
    {
        let _ = socket.set_reuse_port(true);
    }
    let _ = socket.set_recv_buffer_size(url.recv_buf_size);
    let granted = socket.recv_buffer_size().unwrap_or(0);
    let dest = match &url.kind {
        Kind::Multicast { group, port, ttl } => {
            // Bound to the group, not 0.0.0.0: only datagrams sent to the
            // group arrive, so a host on the LAN cannot inject by unicast to
            // this host's address and port (`docs/safety.md`).
            socket.bind(&SocketAddr::from((*group, *port)).into())?;
            socket.set_multicast_loop_v4(true)?;
            socket.set_multicast_ttl_v4(*ttl)?;
            socket.join_multicast_v4(group, &Ipv4Addr::UNSPECIFIED)?;
            SocketAddr::from((*group, *port))
        }
        Kind::Unicast { bind, peer } => {
            socket.bind(&(*bind).into())?;
            *peer
        }
    };
    Ok((socket.into(), dest, granted))
}

/// Which channels a subscriber wants: LCM's exact names or regular
/// expressions matched against the whole channel name.
#[derive(Debug, Clone)]
pub enum Subscription {
    /// One channel by name.
    Exact(String),
    /// Channels whose whole name matches.
    Regex(regex::Regex),
}

impl Subscription {
    /// A regex subscription, anchored like LCM's (`^(…)$`).
    pub fn regex(pattern: &str) -> Result<Self, regex::Error> {
        Ok(Subscription::Regex(regex::Regex::new(&format!("^(?:{pattern})$"))?))
    }

    /// Whether `channel` is subscribed.
    pub fn matches(&self, channel: &str) -> bool {
        match self {
            Subscription::Exact(c) => c == channel,
            Subscription::Regex(r) => r.is_match(channel),
        }
    }
}

/// A socket to send from on its own ephemeral port (multicast URLs), so
/// that receivers can tell this process's datagrams from every other
/// process's on the host (all of which receive on the group's port): the
/// source address and port a bridge or a unit locks onto. `None` for a
/// unicast URL, whose one bound socket sends too.
pub fn sender(url: &LcmUrl) -> Result<Option<std::net::UdpSocket>, TransportError> {
    let Kind::Multicast { ttl, .. } = &url.kind else { return Ok(None) };
    let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
    socket.set_multicast_loop_v4(true)?;
    socket.set_multicast_ttl_v4(*ttl)?;
    socket.bind(&SocketAddr::from((Ipv4Addr::UNSPECIFIED, 0)).into())?;
    Ok(Some(socket.into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_parse_and_bad_ones_say_why() {
        let u = LcmUrl::parse("udpm://239.255.76.67:7667?ttl=0").unwrap(); // ok: unit test
        assert_eq!(u.kind, Kind::Multicast { group: Ipv4Addr::new(239, 255, 76, 67), port: 7667, ttl: 0 });
        assert_eq!(u.recv_buf_size, DEFAULT_RECV_BUF);
        let u = LcmUrl::parse("udpm://239.1.2.3:7000?ttl=1&recv_buf_size=4194304").unwrap(); // ok: unit test
        assert_eq!(u.recv_buf_size, 4_194_304);
        let u = LcmUrl::parse("udp://127.0.0.1:0?peer=127.0.0.1:7100").unwrap(); // ok: unit test
        assert!(matches!(u.kind, Kind::Unicast { .. }));
        // Shown as it is written, and read back the same.
        for text in ["udpm://239.255.76.67:7667?ttl=0", "udp://127.0.0.1:0?peer=127.0.0.1:7100"] {
            let u = LcmUrl::parse(text).unwrap(); // ok: unit test
            assert_eq!(u.to_string(), text);
            assert_eq!(LcmUrl::parse(&u.to_string()).unwrap(), u); // ok: unit test
        }
        for bad in [
            "tcp://x:1",
            "udpm://10.0.0.1:7667",
            "udpm://239.1.1.1",
            "udpm://239.1.1.1:1?ttl=300",
            "udp://127.0.0.1:1",
            "udpm://239.1.1.1:1?color=red",
        ] {
            let e = LcmUrl::parse(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn subscriptions_match_whole_names() {
        assert!(Subscription::Exact("A".into()).matches("A"));
        let r = Subscription::regex("STANDOFF_.*").unwrap(); // ok: unit test
        assert!(r.matches("STANDOFF_STATUS") && !r.matches("X_STANDOFF_STATUS"));
        let alt = Subscription::regex("A|B").unwrap(); // ok: unit test
        assert!(alt.matches("B") && !alt.matches("AB"));
    }
}
