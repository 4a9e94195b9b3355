//! standoff's message types (and Drake's iiwa pair), generated at build
//! time from `lcmtypes/*.lcm` by `lcm/build.rs` with this crate's own
//! schema parser ([`crate::schema`]): the `.lcm` files are the one list of
//! types, their constants are the types' associated constants, and the
//! fingerprints are computed from them (a test holds them to lcm-gen's
//! own numbers).
//!
//! How a `.lcm` struct becomes Rust:
//! - `int8_t`…`int64_t`, `byte`, `float`, `double`, `boolean`, `string` are
//!   `i8`…`i64`, `u8`, `f32`, `f64`, `bool`, `String`; a nested struct
//!   `proximity_t` is [`Proximity`], Drake's `lcmt_iiwa_status` is
//!   [`IiwaStatus`].
//! - `T a[N]` is `[T; N]`. `T a[n]` is `Vec<T>`, and its length member `n`
//!   is not a field: it is written as the length of the first array that
//!   names it; later arrays naming it are written to that length (missing
//!   elements as their default). So `servo_status_t.num_joints` is
//!   `position.len()`, and `velocity` follows it.
//! - `decode_into` reuses every buffer (no allocation once they have grown)
//!   and checks each length against what the rest of the message can hold
//!   before it reserves anything.

use super::codec::{DecodeError, Decoder, Encoder, LcmType};
use super::schema::Registry;
use std::sync::OnceLock;

include!(concat!(env!("OUT_DIR"), "/types.rs"));

/// Something done once per message type ([`visit_all`]): the fuzz
/// contract, the interop tests' re-encoding, the samples of the bad-input
/// tests.
pub trait Visit {
    /// Called with each type.
    fn visit<T: LcmType + Default + Clone + PartialEq + std::fmt::Debug>(&mut self);
}

/// The registry of every shipped type (parsed at first use), for tools
/// that look types up by name.
pub fn registry() -> &'static Registry {
    static REG: OnceLock<Registry> = OnceLock::new();
    REG.get_or_init(|| {
        let mut r = Registry::default();
        for (file, src) in SOURCES {
            // The build parsed these very sources: a failure here is impossible
            // short of a defect in the build script, which it would show.
            if let Err(e) = r.add_source(src, file) {
                panic!("shipped LCM type {file} does not parse: {e}");
            }
        }
        r
    })
}

impl DetectionReport {
    /// Zone 0 tool tip, 1 wrist, 2 elbow: the proximity if present.
    pub fn zone(&self, z: usize) -> Option<&Proximity> {
        match z {
            0 => self.tool_tip_present.then_some(&self.tool_tip),
            1 => self.wrist_present.then_some(&self.wrist),
            2 => self.elbow_present.then_some(&self.elbow),
            _ => None,
        }
    }

    /// Set zone `z` from an `Option`.
    pub fn set_zone(&mut self, z: usize, p: Option<Proximity>) {
        let (flag, slot) = match z {
            0 => (&mut self.tool_tip_present, &mut self.tool_tip),
            1 => (&mut self.wrist_present, &mut self.wrist),
            _ => (&mut self.elbow_present, &mut self.elbow),
        };
        *flag = p.is_some();
        *slot = p.unwrap_or_default();
    }
}
