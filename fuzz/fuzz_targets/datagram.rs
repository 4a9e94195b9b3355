//! Any bytes as a UDP datagram: the parser and the reassembler must never
//! panic, and a delivered message must fit what its datagrams declared.
#![no_main]

use bridge::lcm::datagram::{parse, Reassembler};
use libfuzzer_sys::fuzz_target;
use std::cell::RefCell;
use std::net::SocketAddr;

thread_local! {
    static R: RefCell<Reassembler> = RefCell::new(Reassembler::default());
}

fuzz_target!(|data: &[u8]| {
    let _ = parse(data);
    // Feed the input split into several datagrams, from two senders.
    R.with(|r| {
        let mut r = r.borrow_mut();
        for (i, chunk) in data.split(|b| *b == 0xFE).enumerate() {
            let from = SocketAddr::from(([127, 0, 0, 1], 1 + (i % 2) as u16));
            if let Some(m) = r.push(from, chunk) {
                assert!(m.channel.len() <= 63);
            }
        }
    });
});
