//! `sim-arm` as a user runs it: the real binary over real multicast.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use standoff_lcm::codec::LcmType;
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::{ServoCommand, ServoStatus};
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn help_explains_every_option_and_bad_input_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_sim-arm")).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for opt in [
        "--arm",
        "--q0",
        "--rate",
        "--lcm-url",
        "--status-channel",
        "--command-channel",
        "--omega",
        "--zeta",
        "--watchdog-periods",
        "--jump-periods",
        "--start-idle",
        "--sweep",
        "--duration",
        "--stats-json",
    ] {
        assert!(help.contains(opt), "{opt} missing from --help");
    }
    for (args, needle) in [
        (vec!["--arm", "nope"], "unknown arm model"),
        (vec!["--rate", "0"], "--rate"),
        (vec!["--arm", "iiwa14", "--q0", "0,3,0,0,0,0,0"], "joint 2"),
        (vec!["--sweep", "9:0.1:2"], "--sweep"),
        (vec!["--lcm-url", "tcp://x:1"], "udpm"),
        (vec!["--rate", "1e-300"], "--rate"),
        (vec!["--duration", "1e300"], "--duration"),
        (vec!["--duration", "1e19"], "--duration"),
    ] {
        // Errors are one line of causes, never a panic or a backtrace.
        let out = Command::new(env!("CARGO_BIN_EXE_sim-arm"))
            .args(&args)
            .env("RUST_BACKTRACE", "1")
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked") && !err.contains("stack backtrace"), "{args:?}: {err}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(needle),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

fn next(lcm: &mut LcmSocket) -> ServoStatus {
    loop {
        let m = lcm.recv_within(Duration::from_secs(2)).expect("status stream");
        if m.channel == "STANDOFF_STATUS" {
            return standoff_lcm::decode::<ServoStatus>(m.data).unwrap();
        }
    }
}

#[test]
fn it_streams_status_at_rate_tracks_commands_refuses_jumps_and_counts_garbage() {
    let url = "udpm://239.255.76.67:17901?ttl=0";
    let dir = std::env::temp_dir().join(format!("standoff-simarm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stats_path = dir.join("stats.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_sim-arm"))
        .args(["--arm", "iiwa14", "--lcm-url", url, "--duration", "9", "--stats-json"])
        .arg(&stats_path)
        .env_remove("RUST_LOG")
        .stderr(std::fs::File::create(dir.join("stderr")).unwrap())
        .spawn()
        .unwrap();
    {
        let mut lcm = LcmSocket::open(&LcmUrl::parse(url).unwrap()).unwrap();
        // 1. It is the clock: count statuses over one second.
        let first = next(&mut lcm);
        assert_eq!(first.state, ServoStatus::STATE_READY);
        let t0 = Instant::now();
        let mut n = 0;
        let mut last = first.clone();
        while t0.elapsed() < Duration::from_secs(1) {
            let s = next(&mut lcm);
            assert_eq!(s.sequence, last.sequence + 1, "a status went missing");
            last = s;
            n += 1;
        }
        // The rate itself is measured, not asserted (a loaded machine skips
        // periods, and the unit counts them): here only that it streams.
        assert!(n > 100, "{n} statuses in 1 s");
    }
    {
        let mut lcm = LcmSocket::open(&LcmUrl::parse(url).unwrap()).unwrap();
        let mut status = ServoStatus::default();
        // 2. Commands answered per status: move joint 1 by 0.1 rad over 0.5 s.
        let mut q0: Vec<f64> = Vec::new();
        let mut seq0 = 0;
        let mut seq = 0;
        let start = Instant::now();
        let mut jumped = false;
        let mut garbage_sent = false;
        // Until the refused jump shows as FAULT (bounded: a loaded machine reads
        // the queued statuses late, so wall-clock budgets here are generous).
        while start.elapsed() < Duration::from_secs(7) {
            let m = lcm.recv_within(Duration::from_secs(2)).unwrap();
            if m.channel != "STANDOFF_STATUS" {
                continue;
            }
            status.decode_into(m.data).unwrap();
            if q0.is_empty() {
                q0 = status.position.clone();
                seq0 = status.sequence;
            }
            // Time on the unit's clock (its status sequence), not the wall:
            // a test process stalled by a loaded machine must not itself
            // command a jump.
            let t = (status.sequence - seq0) as f64 / 400.0;
            let mut sp = q0.clone();
            sp[0] += 0.1 * (t / 0.5).min(1.0);
            if t > 1.5 && !jumped {
                // 3. A jump: refused with a fault, and the arm holds.
                sp[0] += 0.5;
                jumped = true;
            }
            if t > 1.0 && !garbage_sent {
                // 4. Garbage on the command channel and raw junk datagrams.
                lcm.publish("STANDOFF_COMMAND", b"not an lcm message").unwrap();
                let mut wrong = ServoStatus::default().to_bytes();
                wrong.truncate(12);
                lcm.publish("STANDOFF_COMMAND", &wrong).unwrap();
                garbage_sent = true;
            }
            if status.state == ServoStatus::STATE_FAULT {
                break;
            }
            seq += 1;
            let c = ServoCommand {
                sequence: seq,
                status_sequence: status.sequence,
                mode: 1,
                position: sp,
                velocity: vec![0.0; 7],
                ..Default::default()
            };
            lcm.publish("STANDOFF_COMMAND", &c.to_bytes()).unwrap();
        }
        assert!(jumped, "stopped before the jump: {}", status.message);
        assert_eq!(status.state, ServoStatus::STATE_FAULT, "{}", status.message);
        assert!(status.faults & ServoStatus::FAULT_JUMP != 0);
        assert!(status.message.contains("jump"), "{}", status.message);
        assert!(
            (status.position[0] - (q0[0] + 0.1)).abs() < 0.01,
            "tracked to {} (wanted {})",
            status.position[0],
            q0[0] + 0.1
        );
    }
    let ok = child.wait().unwrap();
    assert!(ok.success());
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats_path).unwrap()).unwrap();
    assert!(stats["commands_accepted"].as_u64().unwrap() > 300, "{stats}");
    assert!(stats["commands_refused"].as_u64().unwrap() >= 1, "{stats}");
    assert!(stats["bad_messages"].as_u64().unwrap() >= 2, "{stats}");
    // The log (default level) says who commands it, the jump it refused
    // and the garbage: the two bad messages in one line (a second apart at
    // most), the first said, the second held back.
    let log = std::fs::read_to_string(dir.join("stderr")).unwrap();
    assert!(log.contains("INFO") && log.contains("iiwa14 at 400 Hz (standoff protocol)"), "{log}");
    assert!(log.contains("commanded by "), "{log}");
    assert!(log.lines().any(|l| l.contains("WARN") && l.contains("refused") && l.contains("jump")), "{log}");
    assert_eq!(log.matches("did not decode").count(), 1, "{log}");
    // Every period of the 9 s run is either served or counted as skipped.
    let periods = stats["cycles"].as_u64().unwrap() + stats["skipped_periods"].as_u64().unwrap();
    assert!((3580..=3610).contains(&periods), "{stats}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn it_simulates_an_arm_given_as_urdf() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../arms/iiwa14.urdf");
    let out = Command::new(env!("CARGO_BIN_EXE_sim-arm"))
        .args(["--arm", urdf, "--lcm-url", "udpm://239.255.76.67:17902?ttl=0", "--duration", "0.3"])
        .env_remove("RUST_LOG")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("iiwa14-urdf at 400 Hz"), "{err}");
    let bad = Command::new(env!("CARGO_BIN_EXE_sim-arm"))
        .args(["--arm", "/nonexistent/arm.urdf"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2));
    assert!(err.contains("/nonexistent/arm.urdf: cannot read"), "{err}");
}
