//! The reassembler's memory cap counts what it really holds (issue 29 item
//! 3): 16 forged senders each sending 1-byte fragments of messages that
//! never complete held 72 MB against the documented 16 MiB cap, because
//! each fragment's bookkeeping (its list entry, the allocator's smallest
//! block) was not counted. Measured here by a global allocator that keeps
//! the live heap bytes and their peak.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use standoff_lcm::datagram::{MAGIC_FRAGMENT, MAX_HELD_BYTES, Reassembler};
use std::alloc::{GlobalAlloc, Layout, System};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

/// What the allocator really hands out for a request: at least 32 bytes
/// (glibc's smallest chunk is 32 with its header), in 16-byte steps.
fn block(size: usize) -> usize {
    (size + 8).max(32).next_multiple_of(16)
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let n = LIVE.fetch_add(block(l.size()), Ordering::Relaxed) + block(l.size());
        PEAK.fetch_max(n, Ordering::Relaxed);
        // SAFETY: the caller's layout, passed on.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(block(l.size()), Ordering::Relaxed);
        // SAFETY: p came from System.alloc with this layout.
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// A fragment datagram: message `seq` of `size` bytes in `count`
/// fragments, fragment `index` at `offset` carrying `data` (the first one
/// names the channel).
fn fragment(seq: u32, size: u32, offset: u32, index: u16, count: u16, data: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&MAGIC_FRAGMENT.to_be_bytes());
    b.extend_from_slice(&seq.to_be_bytes());
    b.extend_from_slice(&size.to_be_bytes());
    b.extend_from_slice(&offset.to_be_bytes());
    b.extend_from_slice(&index.to_be_bytes());
    b.extend_from_slice(&count.to_be_bytes());
    if index == 0 {
        b.extend_from_slice(b"FORGED\0");
    }
    b.extend_from_slice(data);
    b
}

#[test]
fn sixteen_senders_of_one_byte_fragments_stay_within_the_cap() {
    let mut r = Reassembler::default();
    let senders: Vec<SocketAddr> =
        (0..16).map(|i| format!("127.0.0.1:{}", 20_000 + i).parse().unwrap()).collect();
    // Messages of 60 000 bytes in 60 000 one-byte fragments: each sender
    // sends all but the last fragment of one, round robin.
    let count: u16 = 60_000;
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let mut d = Vec::new();
    for index in 1..count {
        for from in &senders {
            d.clear();
            d.extend_from_slice(&fragment(1, u32::from(count), u32::from(index), index, count, &[0x55]));
            assert!(r.push(*from, &d).is_none());
        }
    }
    let peak = PEAK.load(Ordering::Relaxed) - before;
    eprintln!(
        "peak {:.1} MiB above the start, cap {:.0} MiB, held {:.1} MiB, {} partials dropped as stale",
        peak as f64 / 1048576.0,
        MAX_HELD_BYTES as f64 / 1048576.0,
        r.held_bytes() as f64 / 1048576.0,
        r.counts.stale
    );
    assert!(r.held_bytes() <= MAX_HELD_BYTES);
    // The cap plus what one test datagram and the partials' own headers take.
    assert!(peak <= MAX_HELD_BYTES + MAX_HELD_BYTES / 4, "peak {peak} bytes");
    assert!(r.counts.stale > 0, "the cap never dropped a partial");
}
