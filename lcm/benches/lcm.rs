//! LCM benchmarks (goals: encode and decode of a ~200-byte servo message
//! ≤ 100 ns each; reassembly of a 200 kB message; multicast round trip).
//! Run: `cargo bench -p bridge --bench lcm`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // benchmark code

use criterion::{Criterion, criterion_group, criterion_main};
use standoff_lcm::codec::LcmType;
use standoff_lcm::datagram::{self, Reassembler};
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::ServoStatus;
use std::hint::black_box;
use std::time::{Duration, Instant};

fn status() -> ServoStatus {
    ServoStatus {
        utime: 1_765_540_000_000_000,
        sequence: 12345,
        command_sequence: 12344,
        state: ServoStatus::STATE_SERVOING,
        faults: 0,
        position: (0..7).map(|i| 0.1 * i as f64).collect(),
        velocity: (0..7).map(|i| -0.01 * i as f64).collect(),
        message: "servoing at 400 Hz, all joints ok".into(),
    }
}

fn codec(c: &mut Criterion) {
    let s = status();
    let mut buf = Vec::with_capacity(512);
    s.encode(&mut buf);
    let bytes = buf.clone();
    eprintln!("servo status: {} bytes", bytes.len());
    c.bench_function("servo status encode (reused buffer)", |b| {
        b.iter(|| {
            buf.clear();
            black_box(&s).encode(&mut buf);
            black_box(buf.len())
        })
    });
    let mut out = ServoStatus::default();
    out.decode_into(&bytes).unwrap();
    c.bench_function("servo status decode (into reused struct)", |b| {
        b.iter(|| {
            out.decode_into(black_box(&bytes)).unwrap();
            black_box(out.sequence)
        })
    });
}

fn reassembly(c: &mut Criterion) {
    let payload = vec![5u8; 200_000];
    let mut frags = Vec::new();
    let from = std::net::SocketAddr::from(([127, 0, 0, 1], 1));
    c.bench_function("fragment 200 kB into datagrams", |b| {
        b.iter(|| {
            datagram::build(1, "BIG", black_box(&payload), &mut frags).unwrap();
            black_box(frags.len())
        })
    });
    let mut r = Reassembler::default();
    c.bench_function("reassemble a 200 kB message (4 fragments)", |b| {
        b.iter(|| {
            let mut done = None;
            for f in &frags {
                done = r.push(from, f).or(done);
            }
            black_box(done.map(|m| m.data.len()))
        })
    });
}

fn round_trip(c: &mut Criterion) {
    let url = LcmUrl::parse("udpm://239.255.76.67:17890?ttl=0").unwrap();
    let (mut a, mut b) = (LcmSocket::open(&url).unwrap(), LcmSocket::open(&url).unwrap());
    let bytes = status().to_bytes();
    // One message out from a, waited for at b (a also hears its own; b hears only a's).
    let mut once = || {
        let t0 = Instant::now();
        a.publish("RTT", &bytes).unwrap();
        while b.recv_within(Duration::from_secs(1)).expect("the message back").channel != "RTT" {}
        t0.elapsed()
    };
    let mut samples: Vec<Duration> = (0..20_000).map(|_| once()).collect();
    samples.sort();
    let p = |q: f64| samples[((samples.len() as f64 * q) as usize).min(samples.len() - 1)];
    eprintln!(
        "multicast loopback one-way publish→receive over 20 000 messages: p50 {:?}, p99 {:?}, p99.9 {:?}, max {:?}",
        p(0.5),
        p(0.99),
        p(0.999),
        samples[samples.len() - 1]
    );
    c.bench_function("multicast loopback publish → receive (servo status)", |bch| {
        bch.iter_custom(|n| (0..n).map(|_| once()).sum())
    });
}

criterion_group!(benches, codec, reassembly, round_trip);
criterion_main!(benches);
