//! What the decoders promise for any bytes at all, as functions the fuzz
//! targets (`fuzz/`) and the regression test (every input the fuzzers once
//! found, in `fuzz/regressions/`) both call: a decoder returns an error or
//! a value, never panics, and what decodes re-encodes to bytes that decode
//! to the same value.

use super::codec::LcmType;
use super::types::{COUNT, Visit, visit_all};

/// `data` as a message of type `T`: if it decodes, its encoding decodes
/// too and encodes to the same bytes; at the input's length only boolean
/// bytes may differ (any non-zero byte reads as true, as in LCM's own
/// decoders, and is written as 1).
pub fn round_trip<T: LcmType + Default>(data: &[u8]) -> Result<(), String> {
    let mut t = T::default();
    if t.decode_into(data).is_err() {
        return Ok(());
    }
    let again = t.to_bytes();
    let mut u = T::default();
    if u.decode_into(&again).is_err() {
        return Err(format!("{}: its own encoding does not decode", T::NAME));
    }
    if u.to_bytes() != again {
        return Err(format!("{} did not round-trip", T::NAME));
    }
    if data.len() == again.len()
        && let Some((a, b)) = data.iter().zip(&again).find(|(a, b)| a != b && !(**b == 1 && **a != 0))
    {
        return Err(format!("{}: byte {a} became {b}", T::NAME));
    }
    Ok(())
}

/// `data` as every message type, bare and behind each type's fingerprint
/// (so that bodies get explored, not only fingerprint checks).
pub fn every_type(data: &[u8]) -> Result<(), String> {
    struct Fingerprints(Vec<u64>);
    impl Visit for Fingerprints {
        fn visit<T: LcmType + Default + Clone + PartialEq + std::fmt::Debug>(&mut self) {
            self.0.push(T::fingerprint());
        }
    }
    struct Each<'a>(&'a [u8], Result<(), String>);
    impl Visit for Each<'_> {
        fn visit<T: LcmType + Default + Clone + PartialEq + std::fmt::Debug>(&mut self) {
            if self.1.is_ok() {
                self.1 = round_trip::<T>(self.0);
            }
        }
    }
    let mut fps = Fingerprints(Vec::with_capacity(COUNT));
    visit_all(&mut fps);
    let mut with_fp = Vec::with_capacity(data.len() + 8);
    for fp in fps.0 {
        with_fp.clear();
        with_fp.extend_from_slice(&fp.to_be_bytes());
        with_fp.extend_from_slice(data);
        for d in [data, &with_fp[..]] {
            let mut each = Each(d, Ok(()));
            visit_all(&mut each);
            each.1?;
        }
    }
    Ok(())
}

/// `data` as one datagram, and split at every 0xFE byte into datagrams
/// from two senders fed to `r`: parsing and reassembly never panic, and a
/// message delivered has a channel name LCM allows (≤ 63 bytes).
pub fn datagrams(data: &[u8], r: &mut super::datagram::Reassembler) -> Result<(), String> {
    let _ = super::datagram::parse(data);
    for (i, chunk) in data.split(|b| *b == 0xFE).enumerate() {
        let from = std::net::SocketAddr::from(([127, 0, 0, 1], 1 + u16::from(i % 2 == 1)));
        if let Some(m) = r.push(from, chunk)
            && m.channel.len() > 63
        {
            return Err(format!("delivered a message on a {}-byte channel", m.channel.len()));
        }
    }
    Ok(())
}
