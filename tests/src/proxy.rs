//! A fault-injection proxy on real sockets: an arm unit on one LCM URL, a
//! bridge on another, and between them this, forwarding the unit's status
//! channel to the bridge and the bridge's command channel to the unit, each
//! direction with its own seeded impairments (loss, fixed delay, jitter
//! with or without reordering, duplicates immediate or late, blackouts
//! switched on and off by the test), counting what it did. Our own code:
//! `tc netem` is not available on these machines.
//!
//! Each direction is a receiving thread (it decides each datagram's fate
//! and release time) and a sending thread (it releases datagrams at their
//! times from a queue), so a delayed datagram never holds up the receiver.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use standoff_lcm::datagram::{self, Datagram};
use standoff_lcm::socket::{Link, Udp};
use standoff_lcm::transport::LcmUrl;
use std::collections::BinaryHeap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// One direction's impairments.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Impair {
    /// Probability a datagram is dropped.
    pub loss: f64,
    /// Fixed delay (s).
    pub delay: f64,
    /// Extra delay uniform in [0, 2·jitter] (s; mean `jitter`).
    pub jitter: f64,
    /// Whether jittered datagrams may overtake each other.
    pub reorder: bool,
    /// Probability a datagram is sent twice.
    pub duplicate: f64,
    /// How long after the original its copy comes (s).
    pub late: f64,
}

/// What one direction did.
#[derive(Debug, Default)]
pub struct Counts {
    /// Datagrams passed on.
    pub forwarded: AtomicU64,
    /// Datagrams dropped by the loss probability.
    pub dropped: AtomicU64,
    /// Datagrams dropped during a blackout.
    pub blacked_out: AtomicU64,
    /// Datagrams sent twice.
    pub duplicated: AtomicU64,
}

/// One direction: its impairments, its blackout switch, its counters.
#[derive(Debug, Default)]
pub struct Direction {
    /// The impairments in force (changed while running).
    pub impair: Mutex<Impair>,
    /// While set, nothing passes.
    pub blackout: AtomicBool,
    /// What this direction did.
    pub counts: Counts,
}

/// A running proxy; stopped when dropped.
#[derive(Debug)]
pub struct Proxy {
    /// Unit → bridge: the statuses.
    pub up: Arc<Direction>,
    /// Bridge → unit: the commands.
    pub down: Arc<Direction>,
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

/// Datagrams waiting for their release time, earliest first.
#[derive(Debug)]
struct Held {
    at: Instant,
    n: u64,
    bytes: Vec<u8>,
}

impl PartialEq for Held {
    fn eq(&self, o: &Self) -> bool {
        (self.at, self.n) == (o.at, o.n)
    }
}
impl Eq for Held {}
impl PartialOrd for Held {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Held {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        // A max-heap: reversed for earliest first.
        (o.at, o.n).cmp(&(self.at, self.n))
    }
}

type Queue = Arc<(Mutex<BinaryHeap<Held>>, Condvar)>;

impl Proxy {
    /// Forward `status` from `unit_url` to `bridge_url` and `command` back.
    pub fn start(unit_url: &str, bridge_url: &str, status: &str, command: &str, seed: u64) -> Proxy {
        let (unit, bridge) = (LcmUrl::parse(unit_url).unwrap(), LcmUrl::parse(bridge_url).unwrap());
        let up = Arc::new(Direction::default());
        let down = Arc::new(Direction::default());
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        for (from, to, channel, dir, seed) in
            [(&unit, &bridge, status, &up, seed), (&bridge, &unit, command, &down, seed ^ 0x5eed)]
        {
            // Datagrams as they are (the link, not whole messages): the
            // proxy forwards bytes, impaired.
            let rx = Udp::open(from).unwrap();
            let tx = Udp::open(to).unwrap();
            let queue: Queue = Arc::new((Mutex::new(BinaryHeap::new()), Condvar::new()));
            threads.push(receive(
                rx,
                channel.to_owned(),
                Arc::clone(dir),
                Arc::clone(&queue),
                Arc::clone(&stop),
                seed,
            ));
            threads.push(release(tx, queue, Arc::clone(&stop)));
        }
        Proxy { up, down, stop, threads }
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

fn receive(
    mut rx: Udp,
    channel: String,
    dir: Arc<Direction>,
    queue: Queue,
    stop: Arc<AtomicBool>,
    seed: u64,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut buf = vec![0u8; 65_536];
        let mut last_release = Instant::now();
        let mut n = 0u64;
        while !stop.load(Ordering::Relaxed) {
            let Some((len, _from)) = rx.try_recv(&mut buf) else {
                rx.wait(Duration::from_millis(20));
                continue;
            };
            // Only the one channel, in one datagram (statuses and commands are short).
            let ours = matches!(datagram::parse(&buf[..len]), Ok(Datagram::Short { channel: c, .. }) if c == channel);
            if !ours {
                continue;
            }
            if dir.blackout.load(Ordering::Relaxed) {
                dir.counts.blacked_out.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            let imp = *dir.impair.lock().unwrap();
            if rng.random_bool(imp.loss.clamp(0.0, 1.0)) {
                dir.counts.dropped.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            let now = Instant::now();
            let extra = if imp.jitter > 0.0 { rng.random_range(0.0..2.0 * imp.jitter) } else { 0.0 };
            let mut at = now + Duration::from_secs_f64(imp.delay + extra);
            if !imp.reorder {
                at = at.max(last_release);
            }
            last_release = at;
            let mut copies = vec![at];
            if rng.random_bool(imp.duplicate.clamp(0.0, 1.0)) {
                copies.push(at + Duration::from_secs_f64(imp.late));
                dir.counts.duplicated.fetch_add(1, Ordering::Relaxed);
            }
            let (lock, cv) = &*queue;
            let mut q = lock.lock().unwrap();
            for at in copies {
                n += 1;
                q.push(Held { at, n, bytes: buf[..len].to_vec() });
            }
            dir.counts.forwarded.fetch_add(1, Ordering::Relaxed);
            cv.notify_one();
        }
    })
}

fn release(mut tx: Udp, queue: Queue, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let (lock, cv) = &*queue;
        let mut q = lock.lock().unwrap();
        while !stop.load(Ordering::Relaxed) {
            let now = Instant::now();
            match q.peek().map(|h| h.at) {
                Some(at) if at <= now => {
                    let h = q.pop().unwrap();
                    let _ = tx.send(&h.bytes);
                }
                Some(at) => q = cv.wait_timeout(q, (at - now).min(Duration::from_millis(20))).unwrap().0,
                None => q = cv.wait_timeout(q, Duration::from_millis(20)).unwrap().0,
            }
        }
    })
}
