//! Any bytes as UDP datagrams: the parser and the reassembler must never
//! panic, and a delivered message must fit what LCM allows
//! (`standoff_lcm::contract`, which the regression test runs too). The
//! reassembler lives across inputs, so partial messages meet later ones.
#![no_main]

use standoff_lcm::datagram::Reassembler;
use libfuzzer_sys::fuzz_target;
use std::cell::RefCell;

thread_local! {
    static R: RefCell<Reassembler> = RefCell::new(Reassembler::default());
}

fuzz_target!(|data: &[u8]| {
    R.with(|r| {
        if let Err(e) = standoff_lcm::contract::datagrams(data, &mut r.borrow_mut()) {
            panic!("{e}");
        }
    });
});
