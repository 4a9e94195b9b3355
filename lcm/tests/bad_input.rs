//! Bad input never panics: every decoder and the datagram parser on
//! truncations, corrupted lengths, wrong fingerprints and random bytes;
//! each refusal has a reason.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use rand::{Rng, SeedableRng};
use standoff_lcm::codec::{DecodeError, LcmType};
use standoff_lcm::datagram::{self, DropReason, Reassembler};
use standoff_lcm::types::*;
use standoff_lcm::types::{Visit, visit_all};

fn samples() -> Vec<(&'static str, Vec<u8>)> {
    let status = ServoStatus {
        position: vec![0.5; 7],
        velocity: vec![0.1; 7],
        message: "fault text".into(),
        ..Default::default()
    };
    let cmd = ServoCommand { position: vec![0.2; 7], velocity: vec![0.0; 7], mode: 1, ..Default::default() };
    let mut det = DetectionReport {
        tool_tip_present: true,
        tool_tip: Proximity { object: "box".into(), ..Default::default() },
        ..Default::default()
    };
    det.within = vec![Proximity { object: "a".into(), ..Default::default() }; 3];
    vec![
        (ServoStatus::NAME, status.to_bytes()),
        (ServoCommand::NAME, cmd.to_bytes()),
        (TeleopCommand::NAME, TeleopCommand::default().to_bytes()),
        (DetectionReport::NAME, det.to_bytes()),
        (AvoidanceReport::NAME, AvoidanceReport::default().to_bytes()),
        (LoopTiming::NAME, LoopTiming::default().to_bytes()),
        (IiwaCommand::NAME, IiwaCommand { joint_position: vec![1.0; 7], ..Default::default() }.to_bytes()),
        (
            IiwaStatus::NAME,
            IiwaStatus { joint_position_measured: vec![1.0; 7], ..Default::default() }.to_bytes(),
        ),
    ]
}

/// Decode as every type; return the results (never panicking is the point).
fn decode_all(b: &[u8]) -> Vec<Result<(), DecodeError>> {
    struct All<'a>(&'a [u8], Vec<Result<(), DecodeError>>);
    impl Visit for All<'_> {
        fn visit<T: LcmType + Default + Clone + PartialEq + std::fmt::Debug>(&mut self) {
            self.1.push(standoff_lcm::decode::<T>(self.0).map(|_| ()));
        }
    }
    let mut all = All(b, Vec::new());
    visit_all(&mut all);
    assert_eq!(all.1.len(), standoff_lcm::types::COUNT);
    all.1
}

#[test]
fn every_truncation_of_every_message_is_refused_as_truncated() {
    for (name, bytes) in samples() {
        for n in 0..bytes.len() {
            let r = decode_all(&bytes[..n]);
            assert!(r.iter().all(|x| x.is_err()), "{name} cut at {n} decoded");
        }
        // The full message decodes as its own type only.
        assert_eq!(decode_all(&bytes).iter().filter(|x| x.is_ok()).count(), 1, "{name}");
    }
}

#[test]
fn wrong_fingerprints_negative_and_huge_lengths_and_bad_strings_say_so() {
    let status = ServoStatus {
        position: vec![0.5; 7],
        velocity: vec![0.1; 7],
        message: "m".into(),
        ..Default::default()
    };
    let good = status.to_bytes();
    let mut fp = good.clone();
    fp[0] ^= 1;
    assert!(matches!(standoff_lcm::decode::<ServoStatus>(&fp), Err(DecodeError::Fingerprint { .. })));
    // num_joints sits after utime, sequence, command_sequence (24), state (1), faults (4): body offset 29.
    let at = 8 + 29;
    for (v, want) in [(-1i32, "negative"), (i32::MAX, "exceeds")] {
        let mut b = good.clone();
        b[at..at + 4].copy_from_slice(&v.to_be_bytes());
        let e = standoff_lcm::decode::<ServoStatus>(&b).unwrap_err().to_string();
        assert!(e.contains(want), "{e}");
    }
    // The string: replace its NUL.
    let mut b = good.clone();
    let last = b.len() - 1;
    b[last] = b'x';
    assert_eq!(standoff_lcm::decode::<ServoStatus>(&b), Err(DecodeError::StringWithoutNul));
    // Trailing garbage.
    let mut b = good.clone();
    b.push(0);
    assert_eq!(standoff_lcm::decode::<ServoStatus>(&b), Err(DecodeError::Trailing(1)));
}

#[test]
fn a_million_random_and_mutated_inputs_never_panic() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let samples = samples();
    let mut frags = Vec::new();
    datagram::build(3, "BIG", &vec![7u8; 150_000], &mut frags).unwrap();
    let mut short = Vec::new();
    datagram::build(4, "A_LONGER_CHANNEL_NAME", b"payload", &mut short).unwrap();
    frags.extend(short);
    let mut r = Reassembler::default();
    let from = std::net::SocketAddr::from(([127, 0, 0, 1], 1));
    let mut reasons = std::collections::HashSet::new();
    for i in 0..1_000_000u32 {
        let mut b: Vec<u8> = if i % 3 == 0 {
            (0..rng.random_range(0..300)).map(|_| rng.random()).collect()
        } else if i % 3 == 1 {
            samples[i as usize % samples.len()].1.clone()
        } else {
            frags[i as usize % frags.len()].clone()
        };
        // Mutate a few bytes (keeping magic and fingerprint most of the time).
        for _ in 0..rng.random_range(0..4) {
            if !b.is_empty() {
                let k = rng.random_range(0..b.len());
                b[k] = rng.random();
            }
        }
        if rng.random_range(0..4) == 0 && !b.is_empty() {
            b.truncate(rng.random_range(0..b.len()));
        }
        let _ = decode_all(&b);
        if let Err(e) = datagram::parse(&b) {
            reasons.insert(format!("{e:?}"));
        }
        let _ = r.push(from, &b);
    }
    let c = r.counts;
    assert!(c.dropped() > 100_000, "{c:?}");
    // After all that, a clean fragmented message still gets through.
    let mut clean = Vec::new();
    datagram::build(1_000, "CLEAN", &vec![9u8; 150_000], &mut clean).unwrap();
    let got = clean.iter().filter_map(|d| r.push(from, d)).next().expect("the clean message");
    assert_eq!((got.channel.as_str(), got.data.len()), ("CLEAN", 150_000));
    for want in
        [DropReason::Truncated, DropReason::BadMagic, DropReason::BadChannel, DropReason::FragmentOutOfRange]
    {
        assert!(reasons.contains(&format!("{want:?}")), "never saw {want:?}: {reasons:?}");
    }
}

#[test]
fn a_unicast_link_carries_messages_both_ways_including_fragments() {
    use standoff_lcm::socket::LcmSocket;
    use standoff_lcm::transport::LcmUrl;
    use std::time::Duration;
    // Bind both ends to fixed ports on loopback, each the other's peer.
    let a_url = LcmUrl::parse("udp://127.0.0.1:17931?peer=127.0.0.1:17932").unwrap();
    let b_url = LcmUrl::parse("udp://127.0.0.1:17932?peer=127.0.0.1:17931").unwrap();
    let mut a = LcmSocket::open(&a_url).unwrap();
    let mut b = LcmSocket::open(&b_url).unwrap();
    let status = ServoStatus {
        position: vec![0.25; 7],
        velocity: vec![0.0; 7],
        message: "unicast".into(),
        ..Default::default()
    };
    a.publish("STATUS", &status.to_bytes()).unwrap();
    let m = b.recv_within(Duration::from_secs(2)).unwrap();
    assert_eq!(m.channel, "STATUS");
    assert_eq!(standoff_lcm::decode::<ServoStatus>(m.data).unwrap(), status);
    let big = vec![3u8; 150_000];
    b.publish("BIG", &big).unwrap();
    let m = a.recv_within(Duration::from_secs(2)).unwrap();
    assert_eq!((m.channel, m.data.len()), ("BIG", 150_000));
    assert_eq!((a.send_errors, b.send_errors), (0, 0));
}
