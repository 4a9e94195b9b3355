//! Any bytes as every message type: decoders must never panic, and what
//! decodes must re-encode to the same bytes.
#![no_main]

use bridge::lcm::codec::LcmType;
use bridge::lcm::types::*;
use libfuzzer_sys::fuzz_target;

fn check<T: LcmType + Default>(data: &[u8]) {
    let mut t = T::default();
    if t.decode_into(data).is_ok() {
        assert_eq!(t.to_bytes(), data, "{} did not round-trip", T::NAME);
    }
}

fuzz_target!(|data: &[u8]| {
    // Also try each input behind each fingerprint, so bodies get explored.
    let mut with_fp = Vec::with_capacity(data.len() + 8);
    for fp in [
        ServoStatus::fingerprint(),
        ServoCommand::fingerprint(),
        DetectionReport::fingerprint(),
        TeleopCommand::fingerprint(),
        IiwaStatus::fingerprint(),
    ] {
        with_fp.clear();
        with_fp.extend_from_slice(&fp.to_be_bytes());
        with_fp.extend_from_slice(data);
        for d in [data, &with_fp[..]] {
            check::<ServoStatus>(d);
            check::<ServoCommand>(d);
            check::<TeleopCommand>(d);
            check::<Proximity>(d);
            check::<DetectionReport>(d);
            check::<AvoidanceReport>(d);
            check::<LoopTiming>(d);
            check::<IiwaCommand>(d);
            check::<IiwaStatus>(d);
        }
    }
});
