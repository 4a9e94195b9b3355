//! Any bytes as every message type: decoders must never panic, and what
//! decodes must re-encode to bytes that decode to the same value. (Not to
//! the same bytes: a boolean is any non-zero byte on the way in, as LCM's
//! own decoders read it, and 1 on the way out.)
#![no_main]

use bridge::lcm::codec::LcmType;
use bridge::lcm::types::*;
use libfuzzer_sys::fuzz_target;

fn check<T: LcmType + Default>(data: &[u8]) {
    let mut t = T::default();
    if t.decode_into(data).is_ok() {
        let again = t.to_bytes();
        let mut u = T::default();
        assert!(u.decode_into(&again).is_ok(), "{}: its own encoding does not decode", T::NAME);
        assert_eq!(u.to_bytes(), again, "{} did not round-trip", T::NAME);
        if data.len() == again.len() {
            // Same length: only boolean bytes may differ, and only from non-zero to 1.
            for (a, b) in data.iter().zip(&again) {
                assert!(a == b || (*b == 1 && *a != 0), "{}: byte {a} became {b}", T::NAME);
            }
        }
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
        ParameterCommand::fingerprint(),
        ParameterState::fingerprint(),
        TrajectoryCommand::fingerprint(),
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
            check::<ParameterCommand>(d);
            check::<ParameterState>(d);
            check::<TrajectoryCommand>(d);
        }
    }
});
