//! Who may command the arm (`docs/safety.md`, § Trust model). LCM has no
//! authentication, so these are filters against mistakes and against
//! other hosts, not against a process on this host that forges source
//! addresses:
//! - [`SourceLock`]: a bridge answers one arm unit, a unit obeys one bridge —
//!   the first valid stream's source address and port. A second stream on
//!   the same channel is a fault of the link (counted; the bridge holds the
//!   arm while it lasts), never a second peer. The lock moves to a new
//!   source only after the locked one has been silent (a restart).
//! - [`AllowList`]: operator inputs (teleop, trajectories, parameters) are
//!   taken only from listed addresses; by default this host's own.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

/// What a datagram's source is to a [`SourceLock`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The locked peer.
    Locked,
    /// No peer yet, or the locked one has been silent long enough: this
    /// one may be taken (with [`SourceLock::accept`]) once its message is valid.
    New,
    /// Someone else while the locked peer is alive.
    Foreign,
}

/// Locks onto one peer's source address and port.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourceLock {
    locked: Option<SocketAddr>,
    last_seen: f64,
    /// How long the locked peer must be silent before another is taken (s).
    silence: f64,
    foreign_at: f64,
    /// Datagrams from foreign sources, and how often the lock moved.
    pub foreign: u64,
    /// How often the lock moved to a new source.
    pub relocks: u64,
}

impl SourceLock {
    /// A lock that moves after `silence` seconds without the locked source.
    pub fn new(silence: f64) -> Self {
        SourceLock {
            locked: None,
            last_seen: 0.0,
            silence,
            foreign_at: f64::NEG_INFINITY,
            foreign: 0,
            relocks: 0,
        }
    }

    /// The locked peer, if any.
    pub fn peer(&self) -> Option<SocketAddr> {
        self.locked
    }

    /// Judge a datagram from `from` at time `t` (s), without acting on it.
    pub fn check(&self, from: SocketAddr, t: f64) -> Source {
        match self.locked {
            None => Source::New,
            Some(a) if a == from => Source::Locked,
            Some(_) if t - self.last_seen > self.silence => Source::New,
            Some(_) => Source::Foreign,
        }
    }

    /// A valid message from `from` at `t`, judged `Locked` or `New`: lock on.
    pub fn accept(&mut self, from: SocketAddr, t: f64) {
        if self.locked.is_some_and(|a| a != from) {
            self.relocks += 1;
        }
        self.locked = Some(from);
        self.last_seen = t;
    }

    /// Count a foreign datagram at `t`.
    pub fn foreign_seen(&mut self, t: f64) {
        self.foreign += 1;
        self.foreign_at = t;
    }

    /// Whether a foreign stream was seen within `window` s before `t`.
    pub fn contested(&self, t: f64, window: f64) -> bool {
        t - self.foreign_at <= window
    }
}

/// Why an allow-list entry was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TrustError {
    #[error("`{0}` is not an address, ADDRESS/BITS, `local` or `any`")]
    /// An allow-list entry that is not an address or a CIDR block.
    Entry(String),
}

/// Addresses operator inputs are taken from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AllowList {
    nets: Vec<(IpAddr, u8)>,
    any: bool,
}

impl Default for AllowList {
    /// This host only.
    fn default() -> Self {
        AllowList::local()
    }
}

impl AllowList {
    /// Loopback and every address of this host's interfaces.
    pub fn local() -> Self {
        let mut nets = vec![
            (IpAddr::V4(Ipv4Addr::new(127, 0, 0, 0)), 8),
            (IpAddr::V6(std::net::Ipv6Addr::LOCALHOST), 128),
        ];
        for ip in local_addresses() {
            let bits = if ip.is_ipv4() { 32 } else { 128 };
            // Loopback addresses are in already.
            if !nets.iter().any(|&(n, b)| within(ip, n, b)) {
                nets.push((ip, bits));
            }
        }
        AllowList { nets, any: false }
    }

    /// From entries `ADDRESS`, `ADDRESS/BITS`, `local` (this host) or `any`.
    pub fn parse(entries: &[String]) -> Result<Self, TrustError> {
        let mut list = AllowList { nets: Vec::new(), any: false };
        for e in entries {
            match e.as_str() {
                "any" => list.any = true,
                "local" => list.nets.extend(AllowList::local().nets),
                _ => {
                    let (ip, bits) = match e.split_once('/') {
                        Some((a, b)) => (a, Some(b)),
                        None => (e.as_str(), None),
                    };
                    let ip: IpAddr = ip.parse().map_err(|_| TrustError::Entry(e.clone()))?;
                    let max = if ip.is_ipv4() { 32 } else { 128 };
                    let bits = match bits {
                        Some(b) => b
                            .parse::<u8>()
                            .ok()
                            .filter(|b| *b <= max)
                            .ok_or_else(|| TrustError::Entry(e.clone()))?,
                        None => max,
                    };
                    list.nets.push((ip, bits));
                }
            }
        }
        Ok(list)
    }

    /// Whether `ip` may send operator inputs.
    pub fn allows(&self, ip: IpAddr) -> bool {
        self.any || self.nets.iter().any(|&(net, bits)| within(ip, net, bits))
    }

    /// Whether anything is allowed from another host.
    pub fn is_any(&self) -> bool {
        self.any
    }
}

impl std::fmt::Display for AllowList {
    /// `any host`, or the networks as `ADDRESS/BITS`, comma-separated
    /// (`nothing` when empty).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.any {
            return f.write_str("any host");
        }
        if self.nets.is_empty() {
            return f.write_str("nothing");
        }
        for (i, (net, bits)) in self.nets.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{net}/{bits}")?;
        }
        Ok(())
    }
}

fn within(ip: IpAddr, net: IpAddr, bits: u8) -> bool {
    match (ip, net) {
        (IpAddr::V4(a), IpAddr::V4(n)) => {
            let mask = if bits == 0 { 0 } else { u32::MAX << (32 - u32::from(bits)) };
            u32::from(a) & mask == u32::from(n) & mask
        }
        (IpAddr::V6(a), IpAddr::V6(n)) => {
            let mask = if bits == 0 { 0 } else { u128::MAX << (128 - u32::from(bits)) };
            u128::from(a) & mask == u128::from(n) & mask
        }
        _ => false,
    }
}

/// Every address of this host's interfaces (getifaddrs; empty if it fails).
fn local_addresses() -> Vec<IpAddr> {
    let mut out = Vec::new();
    let mut head: *mut libc::ifaddrs = std::ptr::null_mut();
    // SAFETY: getifaddrs writes a list head we free with freeifaddrs below;
    // each node and its ifa_addr are valid until then, and sockaddr_in/_in6
    // are read only for the family the node says it has.
    unsafe {
        if libc::getifaddrs(&mut head) != 0 {
            return out;
        }
        let mut p = head;
        while !p.is_null() {
            let a = (*p).ifa_addr;
            if !a.is_null() {
                match i32::from((*a).sa_family) {
                    libc::AF_INET => {
                        let sin = &*(a as *const libc::sockaddr_in);
                        out.push(IpAddr::V4(Ipv4Addr::from(u32::from_be(sin.sin_addr.s_addr))));
                    }
                    libc::AF_INET6 => {
                        let sin6 = &*(a as *const libc::sockaddr_in6);
                        out.push(IpAddr::V6(std::net::Ipv6Addr::from(sin6.sin6_addr.s6_addr)));
                    }
                    _ => {}
                }
            }
            p = (*p).ifa_next;
        }
        libc::freeifaddrs(head);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(s: &str) -> SocketAddr {
        s.parse().unwrap_or_else(|_| SocketAddr::from(([0, 0, 0, 0], 0)))
    }

    #[test]
    fn a_lock_holds_one_peer_and_moves_only_after_silence() {
        let mut l = SourceLock::new(0.25);
        let (a, b) = (addr("127.0.0.1:4000"), addr("127.0.0.1:4001"));
        assert_eq!(l.check(a, 0.0), Source::New);
        l.accept(a, 0.0);
        assert_eq!(l.check(a, 0.1), Source::Locked);
        l.accept(a, 0.1);
        assert_eq!(l.check(b, 0.2), Source::Foreign);
        l.foreign_seen(0.2);
        assert!(l.contested(0.25, 0.1) && !l.contested(0.35, 0.1));
        // a silent for more than 0.25 s: b may take over (a restarted unit).
        assert_eq!(l.check(b, 0.36), Source::New);
        l.accept(b, 0.36);
        assert_eq!((l.peer(), l.relocks, l.foreign), (Some(b), 1, 1));
        assert_eq!(l.check(a, 0.4), Source::Foreign);
    }

    #[test]
    fn an_allow_list_says_what_it_lets_in() -> Result<(), TrustError> {
        let l = AllowList::parse(&["10.0.0.0/8".to_owned(), "192.168.1.7".to_owned()])?;
        assert_eq!(l.to_string(), "10.0.0.0/8, 192.168.1.7/32");
        assert_eq!(AllowList::parse(&["any".to_owned()])?.to_string(), "any host");
        assert_eq!(AllowList::parse(&[])?.to_string(), "nothing");
        Ok(())
    }

    #[test]
    fn allow_lists_match_addresses_and_networks() {
        let l =
            AllowList::parse(&["10.1.2.0/24".into(), "192.168.0.7".into()]).unwrap_or_else(|e| panic!("{e}"));
        assert!(l.allows("10.1.2.200".parse().unwrap_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED))));
        assert!(!l.allows("10.1.3.1".parse().unwrap_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED))));
        assert!(l.allows("192.168.0.7".parse().unwrap_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED))));
        assert!(!l.allows("192.168.0.8".parse().unwrap_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED))));
        assert!(!l.allows(IpAddr::V4(Ipv4Addr::LOCALHOST)), "loopback is not implied by a list");
        let local = AllowList::local();
        assert!(local.allows(IpAddr::V4(Ipv4Addr::new(127, 0, 0, 1))));
        assert!(
            !local.allows(IpAddr::V4(Ipv4Addr::new(203, 0, 113, 9))),
            "a documentation address is not this host"
        );
        assert!(
            AllowList::parse(&["any".into()])
                .is_ok_and(|l| l.allows(IpAddr::V4(Ipv4Addr::new(203, 0, 113, 9))))
        );
        for bad in ["10.0.0.0/33", "nonsense", "10.0.0.0/x"] {
            assert!(AllowList::parse(&[bad.into()]).is_err(), "{bad}");
        }
    }
}
