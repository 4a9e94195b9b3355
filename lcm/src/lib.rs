//! # standoff-lcm — standoff's wire protocol
//!
//! LCM, byte-exact with the real library: the codec, the message types,
//! UDP transport and event logs. No maintained Rust LCM crate gets nested
//! fingerprints right, so this is ours; every part is tested against the
//! real LCM (the PyPI `lcm` package: lcm-gen, lcm-logger, lcm-logplayer).
//!
//! | module | what |
//! |---|---|
//! | [`schema`] | the `.lcm` language and lcm-gen's fingerprint algorithm |
//! | [`codec`] | big-endian encoding, decode errors by reason |
//! | [`types`] | standoff's messages and Drake's iiwa pair, generated from `lcmtypes/*.lcm` by `build.rs` (constants and fingerprints too) |
//! | [`datagram`] | LC02 / LC03 datagrams and fragment reassembly (pure) |
//! | [`transport`] | URLs, the kernel sockets they name, subscriptions |
//! | [`socket`] | the one receive loop: a blocking, allocation-free `LcmSocket` on a `Link` (UDP, or a test's script) |
//! | [`log`] | lcm-logger event logs: writer and reader |
//! | [`contract`] | what the decoders promise for any bytes (fuzz targets, regression test) |
//! | [`trust`] | who may speak: one unit and one bridge locked by source, operator allow-lists |
//! | [`units`] | the arm units by protocol: names, default channels, status rates (one table for the bridge and `sim-arm`) |

// The wire and run-time crates document every public item (issue 14);
// the others are to follow.
#![deny(missing_docs)]
// Lengths on the wire: a cast that could truncate one would corrupt a
// message, so every narrowing is checked.
#![deny(clippy::cast_possible_truncation)]

pub mod codec;
pub mod contract;
pub mod datagram;
pub mod log;
pub mod schema;
pub mod socket;
pub mod transport;
pub mod trust;
pub mod types;
pub mod units;

pub use codec::{DecodeError, LcmType, decode};
