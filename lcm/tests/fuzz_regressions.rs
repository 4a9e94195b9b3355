//! Every input the fuzzers once found a defect with (`fuzz/regressions/`,
//! named after their target) runs through the same contract as the fuzz
//! targets (`standoff_lcm::contract`), in the ordinary test suite: the
//! decoders and the reassembler stay fixed without a nightly toolchain.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use standoff_lcm::codec::{DecodeError, Decoder, Encoder, LcmType};
use standoff_lcm::contract;
use standoff_lcm::datagram::Reassembler;
use standoff_lcm::types::ServoStatus;

#[test]
fn the_inputs_the_fuzzers_found_keep_the_decoders_contract() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/regressions");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("fuzz/regressions") {
        let path = entry.expect("a directory entry").path();
        let data = std::fs::read(&path).expect("a regression input");
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        // Both targets' contracts hold for any bytes, whichever found it.
        if let Err(e) = contract::every_type(&data) {
            panic!("{name}: {e}");
        }
        if let Err(e) = contract::datagrams(&data, &mut Reassembler::default()) {
            panic!("{name}: {e}");
        }
        names.push(name);
    }
    assert!(names.iter().filter(|n| n.starts_with("messages-")).count() >= 2, "{names:?}");
}

/// A codec with a planted defect: it reads an i32 and writes it back
/// halved, so a decoded value does not survive its own encoding.
#[derive(Debug, Default)]
struct Halving(i32);

impl LcmType for Halving {
    const NAME: &'static str = "test.halving_t";
    fn fingerprint() -> u64 {
        0x1234_5678_9abc_def0
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i32(self.0 / 2);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.0 = d.i32()?;
        Ok(())
    }
}

/// Another: it reads an i8 and writes it back with its low bit cleared
/// (stable after one pass, the same length, but a byte that is not a
/// boolean changed).
#[derive(Debug, Default)]
struct Clearing(i8);

impl LcmType for Clearing {
    const NAME: &'static str = "test.clearing_t";
    fn fingerprint() -> u64 {
        0x0fed_cba9_8765_4321
    }
    fn encode_body(&self, e: &mut Encoder<'_>) {
        e.i8(self.0 & !1);
    }
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        self.0 = d.i8()?;
        Ok(())
    }
}

#[test]
fn the_contract_fails_a_codec_that_does_not_round_trip() {
    let mut halving = Halving::fingerprint().to_be_bytes().to_vec();
    halving.extend_from_slice(&40i32.to_be_bytes());
    let e = contract::round_trip::<Halving>(&halving).unwrap_err();
    assert!(e.contains("did not round-trip"), "{e}");
    let mut clearing = Clearing::fingerprint().to_be_bytes().to_vec();
    clearing.push(3);
    let e = contract::round_trip::<Clearing>(&clearing).unwrap_err();
    assert!(e.contains("byte 3 became 2"), "{e}");
    // Bytes that do not decode are no defect; a real status passes.
    assert_eq!(contract::round_trip::<Halving>(&[1, 2, 3]), Ok(()));
    let s = ServoStatus {
        position: vec![0.1; 7],
        velocity: vec![0.0; 7],
        message: "ok".into(),
        ..Default::default()
    };
    assert_eq!(contract::every_type(&s.to_bytes()), Ok(()));
}
