//! Record and replay: `bridge run --record` writes what the real LCM's
//! lcm-logger records of the same run (each message once), and `bridge
//! replay` re-runs the recording through a fresh cycle, offline, to the
//! same commands byte for byte, while an edited recording or other options
//! give other commands. Real binaries over real multicast on loopback.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use standoff_lcm::codec::LcmType;
use standoff_lcm::log::{Event, LogReader, LogWriter};
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::{ParameterCommand, ServoCommand};
use standoff_tests::{binary, floor_scene, spawn, tmp, workspace};
use std::collections::HashMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// lcm-logger (a Python wrapper around the C program) in its own process
/// group: dropped, the group gets SIGINT so the log is closed, then SIGKILL.
struct Logger(Child);

impl Logger {
    fn start(url: &str, file: &Path) -> Self {
        use std::os::unix::process::CommandExt;
        let bin = workspace().join("target/lcm-venv/bin/lcm-logger");
        assert!(bin.exists(), "{} is missing: tools/test installs PyPI lcm there", bin.display());
        let child = Command::new(bin)
            .arg(format!("--lcm-url={url}"))
            .arg("-q")
            .arg("-f")
            .arg(file)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()
            .unwrap();
        Logger(child)
    }
}

impl Drop for Logger {
    fn drop(&mut self) {
        let pg = self.0.id() as i32;
        // SAFETY: kill(2) on our own child's process group; no memory is touched.
        unsafe { libc::kill(-pg, libc::SIGINT) };
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline && !matches!(self.0.try_wait(), Ok(Some(_))) {
            std::thread::sleep(Duration::from_millis(20));
        }
        // SAFETY: as above.
        unsafe { libc::kill(-pg, libc::SIGKILL) };
        let _ = self.0.wait();
    }
}

fn read_log(path: &Path) -> Vec<Event> {
    let mut r = LogReader::new(std::fs::File::open(path).unwrap());
    let mut v = Vec::new();
    while let Some(e) = r.next_event().unwrap() {
        v.push(e);
    }
    v
}

fn replay(log: &Path, scene: &Path, extra: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(binary("bridge"))
        .args(["replay"])
        .arg(log)
        .args(["--scene", scene.to_str().unwrap(), "--json"])
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

#[test]
fn a_recorded_run_is_what_lcm_logger_saw_and_replays_to_the_same_commands() {
    let dir = tmp("record");
    let url = "udpm://239.255.76.67:17979?ttl=0";
    let scene = floor_scene(&dir);
    let (ours, theirs, stats) = (dir.join("ours.lcmlog"), dir.join("theirs.lcmlog"), dir.join("s.json"));
    // Teleop down onto the floor box (30 cm under the tool) and along x:
    // avoidance is active for most of the run, the stateful case.
    let script = dir.join("down.toml");
    std::fs::write(&script, "[[segment]]\nrate = [0.02, 0.0, -0.05, 0.0, 0.0, 0.0, 0.0]\nduration = 6.0\n")
        .unwrap();
    let logger = Logger::start(url, &theirs);
    // lcm-logger has subscribed once it has made its file.
    let up = Instant::now() + Duration::from_secs(10);
    while !theirs.exists() && Instant::now() < up {
        std::thread::yield_now();
    }
    assert!(theirs.exists(), "lcm-logger never started");
    let monitor = standoff_tests::Monitor::new(url);
    let _arm = spawn("sim-arm", &["--lcm-url", url, "--duration", "10"]);
    assert!(monitor.wait_for("STANDOFF_STATUS", 10.0, |s| !s.is_empty()), "the unit never reported");
    let scene_arg = scene.to_str().unwrap();
    let bridge = Command::new(binary("bridge"))
        .args(["run", "--lcm-url", url, "--scene", scene_arg, "--duration", "8", "--record"])
        .arg(&ours)
        .arg("--stats-json")
        .arg(&stats)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    assert!(monitor.wait_for("STANDOFF_COMMAND", 10.0, |s| !s.is_empty()), "the bridge never commanded");
    let _hand = spawn("hand-controller", &["--lcm-url", url, "--script", script.to_str().unwrap()]);
    // Half-way, once the arm is in the stand-off (avoidance reports it
    // applying), an operator raises the stand-off to 12 cm (the replay must
    // apply it at the same cycle).
    let applying = |m: &standoff_tests::Seen| {
        let mut r = standoff_lcm::types::AvoidanceReport::default();
        r.decode_into(&m.data).is_ok() && r.applying
    };
    assert!(
        monitor.wait_for("STANDOFF_AVOIDANCE", 10.0, |s| s.iter().filter(|m| applying(m)).count() > 10),
        "avoidance never acted"
    );
    let mut socket = LcmSocket::open(&LcmUrl::parse(url).unwrap()).unwrap();
    let cmd = ParameterCommand {
        sequence: 1,
        set: ParameterCommand::SET_STAND_OFF,
        stand_off: 0.12,
        ..Default::default()
    };
    socket.publish("STANDOFF_PARAMETER_COMMAND", &cmd.to_bytes()).unwrap();
    let out = bridge.wait_with_output().unwrap();
    assert!(out.status.success());
    std::thread::sleep(Duration::from_millis(300));
    drop(logger);

    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let cycles = s["cycles"].as_u64().unwrap();
    assert!(cycles > 2000, "{s}");
    assert_eq!(s["parameters_applied"], 1, "{s}");

    // Ours: every command once (a multicast loop hears its own sends come
    // back; recording those and the sends too wrote each message twice).
    let log = read_log(&ours);
    let commands: Vec<&Event> = log.iter().filter(|e| e.channel == "STANDOFF_COMMAND").collect();
    let mut by_status = HashMap::new();
    for e in &commands {
        let c: ServoCommand = standoff_lcm::decode(&e.data).unwrap();
        *by_status.entry((c.status_sequence, c.utime)).or_insert(0) += 1;
    }
    assert!(by_status.values().all(|&n| n == 1), "a status answered by more than one recorded command");
    assert_eq!(commands.len() as u64, cycles, "recorded commands against the bridge's own cycle count");
    let param_events = log.iter().filter(|e| e.channel == "STANDOFF_PARAMETER_COMMAND").count();
    assert_eq!(param_events, 1);

    // Theirs (the real LCM's logger, listening all along): the same
    // commands, byte for byte (it may drop a datagram on a loaded host).
    let theirs = read_log(&theirs);
    let mut mine: HashMap<&[u8], i32> = HashMap::new();
    for e in &commands {
        *mine.entry(e.data.as_slice()).or_insert(0) += 1;
    }
    let logged: Vec<&Event> = theirs.iter().filter(|e| e.channel == "STANDOFF_COMMAND").collect();
    let found = logged.iter().filter(|e| mine.contains_key(e.data.as_slice())).count();
    assert!(
        logged.len() as f64 >= 0.99 * commands.len() as f64,
        "lcm-logger {} / ours {}",
        logged.len(),
        commands.len()
    );
    assert_eq!(found, logged.len(), "lcm-logger recorded commands that are not in ours");
    for ch in ["STANDOFF_DETECTION", "STANDOFF_AVOIDANCE", "STANDOFF_TELEOP"] {
        let (a, b) = (
            log.iter().filter(|e| e.channel == ch).count(),
            theirs.iter().filter(|e| e.channel == ch).count(),
        );
        assert!(
            a > 0 && b as f64 >= 0.98 * a as f64 && b as f64 <= 1.05 * a as f64 + 5.0,
            "{ch}: ours {a}, lcm-logger {b}"
        );
    }

    // The replay: every answered status, the same command.
    let (code, text) = replay(&ours, &scene, &[]);
    assert_eq!(code, Some(0), "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["answered"].as_u64(), Some(cycles), "{v}");
    assert_eq!(v["identical"].as_u64(), Some(cycles), "{v}");
    assert_eq!(v["bad_inputs"], 0, "{v}");

    // The same log with junk after it (issue 29): the events before the
    // junk are replayed, and the output says what the tail was; junk alone
    // is still no log.
    let junk = dir.join("junk.lcmlog");
    let mut bytes = std::fs::read(&ours).unwrap();
    // More than the reader searches for a sync word (64 MiB): no event follows.
    let n = usize::try_from(standoff_lcm::log::MAX_SYNC_SEARCH).unwrap() + 1024;
    bytes.extend(std::iter::repeat_n(0x5au8, n));
    std::fs::write(&junk, &bytes).unwrap();
    let (code, text) = replay(&junk, &scene, &[]);
    assert_eq!(code, Some(0), "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["identical"].as_u64(), Some(cycles), "{v}");
    assert!(v["junk_tail"].as_str().is_some_and(|w| w.contains("no event sync word")), "{v}");
    let only = dir.join("only-junk.lcmlog");
    std::fs::write(&only, &bytes[bytes.len() - n..]).unwrap();
    let (code, text) = replay(&only, &scene, &[]);
    assert_eq!(code, Some(2), "junk alone is not a log: {text}");

    // Other options: avoidance was acting, so without it the commands differ.
    let (code, text) = replay(&ours, &scene, &["--no-avoidance"]);
    assert_eq!(code, Some(1), "{text}");

    // An edited recording: the operator's stand-off change taken out. (One
    // teleop message less would change nothing: the next repeats the rate
    // well within the dead-man's 100 ms.)
    let teleops = log.iter().filter(|e| e.channel == "STANDOFF_TELEOP").count();
    assert!(teleops > 100, "{teleops} teleop messages");
    let cut = log.iter().position(|e| e.channel == "STANDOFF_PARAMETER_COMMAND").unwrap();
    let edited = dir.join("edited.lcmlog");
    let mut w = LogWriter::new(std::fs::File::create(&edited).unwrap());
    for (i, e) in log.iter().enumerate() {
        if i != cut {
            w.write(e.utime, &e.channel, &e.data).unwrap();
        }
    }
    w.flush().unwrap();
    drop(w);
    let (code, text) = replay(&edited, &scene, &[]);
    assert_eq!(code, Some(1), "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let first = v["first_difference"].as_i64().unwrap();
    // The first command to differ was sent after the removed message came
    // in. (It may answer a status from just before it: a message that
    // arrives between a status and its answer is taken in that cycle, as
    // the loop reads everything waiting before it answers.)
    let removed_at = log[cut].utime;
    let first_sent = log
        .iter()
        .filter(|e| e.channel == "STANDOFF_COMMAND")
        .filter_map(|e| standoff_lcm::decode::<ServoCommand>(&e.data).ok().map(|c| (e.utime, c)))
        .find(|(_, c)| c.status_sequence == first)
        .map(|(t, _)| t)
        .unwrap();
    assert!(
        first_sent > removed_at,
        "the first differing command was sent at {first_sent} µs, the message removed came in at {removed_at} µs"
    );
}
