//! Any bytes as every message type: decoders must never panic, and what
//! decodes must re-encode to bytes that decode to the same value
//! (`standoff_lcm::contract`, which the regression test runs too).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Err(e) = standoff_lcm::contract::every_type(data) {
        panic!("{e}");
    }
});
