//! standoff's LCM against the real LCM (PyPI `lcm` 1.5.3: lcm-gen, the
//! Python bindings, lcm-logger, lcm-logplayer), over real multicast on
//! loopback. The venv lives under `target/lcm-venv`; it is created on
//! first use (`tools/test` creates it up front).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use serde_json::Value;
use standoff_lcm::codec::LcmType;
use standoff_lcm::log::{LogReader, LogWriter};
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::*;
use standoff_lcm::types::{Visit, visit_all};
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

struct Peer {
    python: PathBuf,
    bin: PathBuf,
    gen_dir: PathBuf,
}

fn peer() -> &'static Peer {
    static P: OnceLock<Peer> = OnceLock::new();
    P.get_or_init(|| {
        let venv = workspace().join("target/lcm-venv");
        let python = venv.join("bin/python");
        let ok = Command::new(&python).args(["-c", "import lcm"]).status().is_ok_and(|s| s.success());
        if !ok {
            let s = Command::new("python3").args(["-m", "venv"]).arg(&venv).status().unwrap();
            assert!(s.success(), "python3 -m venv failed");
            let s =
                Command::new(venv.join("bin/pip")).args(["install", "-q", "lcm==1.5.3"]).status().unwrap();
            assert!(s.success(), "pip install lcm==1.5.3 failed");
        }
        // One folder per process: test runners that run each test in its own
        // process (cargo nextest, as tools/test does) must not rewrite the
        // modules another process is importing.
        let gen_dir = std::env::temp_dir().join(format!("standoff-lcm-gen-python-{}", std::process::id()));
        std::fs::create_dir_all(&gen_dir).unwrap();
        let mut lcm_gen = Command::new(venv.join("bin/lcm-gen"));
        lcm_gen.arg("-p").arg("--ppath").arg(&gen_dir);
        for e in std::fs::read_dir(workspace().join("lcmtypes")).unwrap() {
            lcm_gen.arg(e.unwrap().path());
        }
        let s = lcm_gen.status().unwrap();
        assert!(s.success(), "lcm-gen failed on lcmtypes/");
        Peer { python, bin: venv.join("bin"), gen_dir }
    })
}

fn py(args: &[&str]) -> Command {
    let p = peer();
    let mut c = grouped(Command::new(&p.python));
    c.arg(workspace().join("lcm/tests/lcm_peer/peer.py")).args(args).env("PYTHONPATH", &p.gen_dir);
    c
}

fn py_out(args: &[&str]) -> String {
    let out = py(args).output().unwrap();
    assert!(out.status.success(), "peer.py {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
}

fn tohex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Decode `data` as the named type and re-encode it.
fn reencode(type_name: &str, data: &[u8]) -> Vec<u8> {
    struct Re<'a>(&'a str, &'a [u8], Option<Vec<u8>>);
    impl Visit for Re<'_> {
        fn visit<T: LcmType + Default + Clone + PartialEq + std::fmt::Debug>(&mut self) {
            if T::NAME == self.0 {
                let t = standoff_lcm::decode::<T>(self.1).unwrap_or_else(|e| panic!("{}: {e}", T::NAME));
                self.2 = Some(t.to_bytes());
            }
        }
    }
    let mut re = Re(type_name, data, None);
    visit_all(&mut re);
    re.2.unwrap_or_else(|| panic!("unknown type {type_name}"))
}

/// Every generated type's name and fingerprint.
fn fingerprints() -> Vec<(&'static str, u64)> {
    struct Fp(Vec<(&'static str, u64)>);
    impl Visit for Fp {
        fn visit<T: LcmType + Default + Clone + PartialEq + std::fmt::Debug>(&mut self) {
            self.0.push((T::NAME, T::fingerprint()));
        }
    }
    let mut fp = Fp(Vec::new());
    visit_all(&mut fp);
    fp.0
}

#[test]
fn every_fingerprint_equals_lcm_gens() {
    let theirs: Value = serde_json::from_str(&py_out(&["fingerprints"])).unwrap();
    // The same types (lcm-gen ran on every file of lcmtypes/)…
    let mut their_names: Vec<&str> = theirs.as_object().unwrap().keys().map(String::as_str).collect();
    let mut our_names: Vec<&str> = fingerprints().iter().map(|(n, _)| *n).collect();
    their_names.sort_unstable();
    our_names.sort_unstable();
    assert_eq!(our_names, their_names);
    // …with the same fingerprints.
    for (name, ours) in fingerprints() {
        assert_eq!(theirs[name].as_u64(), Some(ours), "{name}");
    }
}

#[test]
fn python_encodings_decode_identically_and_re_encode_byte_for_byte() {
    let samples: Value = serde_json::from_str(&py_out(&["samples"])).unwrap();
    let samples = samples.as_array().unwrap();
    assert_eq!(samples.len(), fingerprints().len());
    for s in samples {
        let t = s["type"].as_str().unwrap();
        let bytes = hex(s["hex"].as_str().unwrap());
        assert_eq!(tohex(&reencode(t, &bytes)), tohex(&bytes), "{t}");
    }
    // Spot values against Python's own view.
    let status = samples.iter().find(|s| s["type"] == "standoff.servo_status_t").unwrap();
    let ours: ServoStatus = standoff_lcm::decode(&hex(status["hex"].as_str().unwrap())).unwrap();
    assert_eq!(ours.message, status["value"]["message"].as_str().unwrap());
    assert_eq!(ours.command_sequence, -1);
    let det = samples.iter().find(|s| s["type"] == "standoff.detection_report_t").unwrap();
    let ours: DetectionReport = standoff_lcm::decode(&hex(det["hex"].as_str().unwrap())).unwrap();
    assert!(ours.zone(1).is_none() && ours.zone(0).is_some());
    assert_eq!(ours.within.len(), 4);
    assert_eq!(ours.within[2].object, det["value"]["within"][2]["object"].as_str().unwrap());
}

/// A distinct multicast port per test (they run in parallel).
fn url(port: u16) -> String {
    format!("udpm://239.255.76.67:{port}?ttl=0")
}

/// A peer process in its own process group (LCM's `bin/` entry points are
/// Python wrappers around the real binaries): dropped, the whole group gets
/// SIGINT, so lcm-logger flushes and closes its file, then SIGKILL.
struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let pg = self.0.id() as i32;
        // SAFETY: kill(2) on our own child's process group; no memory is touched.
        unsafe {
            libc::kill(-pg, libc::SIGINT);
        }
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        // SAFETY: as above.
        unsafe {
            libc::kill(-pg, libc::SIGKILL);
        }
        let _ = self.0.wait();
    }
}

fn grouped(mut c: Command) -> Command {
    use std::os::unix::process::CommandExt;
    c.process_group(0);
    c
}

#[test]
fn python_publishes_and_rust_decodes_including_a_fragmented_message() {
    let u = url(17811);
    let mut lcm = LcmSocket::open(&LcmUrl::parse(&u).unwrap()).unwrap();
    let granted = lcm.link().recv_buf_granted;
    assert!(granted >= 2 * 1024 * 1024, "receive buffer {granted}");
    let _pub = Kill(py(&["publish", &u, "PY", "40"]).stdout(Stdio::null()).spawn().unwrap());
    let mut seen = std::collections::HashMap::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    while seen.len() < fingerprints().len() + 1 && Instant::now() < deadline {
        let Some(m) = lcm.recv_within(Duration::from_secs(5)) else { break };
        let Some(rest) = m.channel.strip_prefix("PY-") else { continue };
        let (t, big) = match rest.strip_suffix("-big") {
            Some(t) => (t.to_owned(), true),
            None => (rest.to_owned(), false),
        };
        assert_eq!(reencode(&t, m.data), m.data, "{t}");
        if big {
            assert!(m.data.len() > 65_536, "the big report must cross fragmented: {}", m.data.len());
            let d: DetectionReport = standoff_lcm::decode(m.data).unwrap();
            assert_eq!(d.within.len(), 800);
        }
        seen.insert(m.channel.to_owned(), m.data.len());
    }
    assert_eq!(seen.len(), fingerprints().len() + 1, "received {seen:?}; drops {:?}", lcm.counts());
}

#[test]
fn rust_publishes_and_python_decodes_including_a_fragmented_message() {
    let u = url(17812);
    let samples: Value = serde_json::from_str(&py_out(&["samples"])).unwrap();
    let kinds_sent = samples.as_array().unwrap().len() + 1;
    // Four rounds are sent; three of them arriving is enough.
    let mut sub =
        py(&["subscribe", &u, &(3 * kinds_sent).to_string()]).stdout(Stdio::piped()).spawn().unwrap();
    let mut lines = BufReader::new(sub.stdout.take().unwrap()).lines();
    assert_eq!(lines.next().unwrap().unwrap(), "ready");
    let _guard = Kill(sub);
    // Our own encodings of Python's samples (byte-exact, tested above), plus a big report.
    let mut big = DetectionReport { detection_threshold: 0.4, ..Default::default() };
    big.within = (0..800)
        .map(|i| Proximity { object: format!("o{i}"), distance: i as f64, ..Default::default() })
        .collect();
    let mut lcm = LcmSocket::open(&LcmUrl::parse(&u).unwrap()).unwrap();
    for _ in 0..4 {
        for s in samples.as_array().unwrap() {
            let t = s["type"].as_str().unwrap();
            let bytes = reencode(t, &hex(s["hex"].as_str().unwrap()));
            lcm.publish(&format!("RS-{t}"), &bytes).unwrap();
        }
        lcm.publish("RS-big", &big.to_bytes()).unwrap();
        // Rounds spaced (not a wait for anything): a burst of four big
        // reports must not overrun the subscriber's receive buffer.
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(lcm.send_errors, 0);
    let got: Vec<Value> = lines.map_while(Result::ok).map(|l| serde_json::from_str(&l).unwrap()).collect();
    let mut kinds = std::collections::HashSet::new();
    for g in &got {
        let ch = g["channel"].as_str().unwrap();
        if ch == "RS-big" {
            assert_eq!(g["type"], "standoff.detection_report_t");
            assert!(g["len"].as_u64().unwrap() > 65_536);
            assert_eq!(g["value"]["num_within"], 800);
            assert_eq!(g["value"]["within"][799]["object"], "o799");
        } else {
            let t = ch.strip_prefix("RS-").unwrap();
            // proximity_t and detection_report_t are decoded by type; the rest must match.
            assert_eq!(g["type"].as_str().unwrap(), t, "python decoded {ch} as {}", g["type"]);
            let want = samples.as_array().unwrap().iter().find(|s| s["type"] == t).unwrap();
            assert_eq!(g["value"], want["value"], "{t}");
        }
        kinds.insert(ch.to_owned());
    }
    assert_eq!(kinds.len(), kinds_sent, "python saw {kinds:?}");
}

#[test]
fn lcm_logger_records_our_traffic_and_our_reader_reads_it() {
    let u = url(17813);
    let dir = tempdir("logger");
    let file = dir.join("run.lcmlog");
    let logger = grouped(Command::new(peer().bin.join("lcm-logger")))
        .arg(format!("--lcm-url={u}"))
        .arg("-q")
        .arg("-f")
        .arg(&file)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let logger = Kill(logger);
    let status = ServoStatus {
        utime: 1,
        sequence: 2,
        position: vec![0.5; 7],
        velocity: vec![0.0; 7],
        message: "ok".into(),
        ..Default::default()
    };
    let mut lcm = LcmSocket::open(&LcmUrl::parse(&u).unwrap()).unwrap();
    // The logger is listening once a probe shows in its file.
    let listening = || logged(&file, "PROBE") > 0;
    let deadline = Instant::now() + Duration::from_secs(15);
    while !listening() && Instant::now() < deadline {
        lcm.publish("PROBE", &status.to_bytes()).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(listening(), "lcm-logger never wrote a probe");
    for i in 0..20 {
        let mut s = status.clone();
        s.sequence = i;
        lcm.publish("LOGGED", &s.to_bytes()).unwrap();
    }
    // lcm-logger flushes its file when a message comes in 100 ms after
    // the last flush: probes keep coming until all 20 are on disk.
    let deadline = Instant::now() + Duration::from_secs(15);
    while logged(&file, "LOGGED") < 20 && Instant::now() < deadline {
        lcm.publish("PROBE", &status.to_bytes()).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(logger);
    let mut r = LogReader::new(std::fs::File::open(&file).unwrap());
    let mut seqs = Vec::new();
    while let Some(e) = r.next_event().unwrap() {
        if e.channel == "PROBE" {
            continue;
        }
        assert_eq!(e.channel, "LOGGED");
        seqs.push(standoff_lcm::decode::<ServoStatus>(&e.data).unwrap().sequence);
    }
    assert_eq!(seqs, (0..20).collect::<Vec<_>>());
}

/// How many whole events on `channel` the log at `path` holds so far (a
/// log being written may end in a partial event: counted up to it).
fn logged(path: &std::path::Path, channel: &str) -> usize {
    let Ok(f) = std::fs::File::open(path) else { return 0 };
    let mut r = LogReader::new(f);
    let mut n = 0;
    while let Ok(Some(e)) = r.next_event() {
        n += usize::from(e.channel == channel);
    }
    n
}

#[test]
fn our_logs_read_in_lcm_and_lcm_logs_read_in_ours() {
    let dir = tempdir("logs");
    // Ours → lcm.EventLog.
    let ours = dir.join("ours.lcmlog");
    let mut w = LogWriter::new(std::fs::File::create(&ours).unwrap());
    let t = TeleopCommand {
        utime: 9,
        sequence: 3,
        enable: true,
        tool: [0.1, 0.2, 0.3, 0.0, 0.0, 0.5],
        ..Default::default()
    };
    for i in 0..5 {
        w.write(1_000_000 + i, &format!("CH{i}"), &t.to_bytes()).unwrap();
    }
    w.flush().unwrap();
    let out = py_out(&["readlog", ours.to_str().unwrap()]);
    let events: Vec<Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(events.len(), 5);
    for (i, e) in events.iter().enumerate() {
        assert_eq!(e["channel"], format!("CH{i}"));
        assert_eq!(e["eventnum"], i as u64);
        assert_eq!(e["timestamp"], 1_000_000 + i as u64);
        assert_eq!(e["hex"].as_str().unwrap(), tohex(&t.to_bytes()));
    }
    // lcm.EventLog → ours.
    let theirs = dir.join("theirs.lcmlog");
    py_out(&["writelog", theirs.to_str().unwrap()]);
    let mut r = LogReader::new(std::fs::File::open(&theirs).unwrap());
    let mut n = 0;
    while let Some(e) = r.next_event().unwrap() {
        let t = e.channel.strip_prefix("LOG-").unwrap();
        assert_eq!(reencode(t, &e.data), e.data);
        assert_eq!(e.utime, 1000 + n);
        n += 1;
    }
    assert_eq!(n as usize, fingerprints().len());
}

#[test]
fn lcm_logplayer_replays_a_log_into_our_subscriber() {
    let u = url(17814);
    let dir = tempdir("player");
    let file = dir.join("play.lcmlog");
    let mut w = LogWriter::new(std::fs::File::create(&file).unwrap());
    let base = 1_765_540_000_000_000i64;
    for i in 0..30 {
        let c = ServoCommand {
            utime: i,
            sequence: i,
            position: vec![i as f64; 7],
            velocity: vec![0.0; 7],
            mode: 1,
            ..Default::default()
        };
        w.write(base + i * 10_000, "PLAYED", &c.to_bytes()).unwrap();
    }
    w.flush().unwrap();
    let mut lcm = LcmSocket::open(&LcmUrl::parse(&u).unwrap()).unwrap();
    let _player = Kill(
        grouped(Command::new(peer().bin.join("lcm-logplayer")))
            .arg(format!("--lcm-url={u}"))
            .arg(&file)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut got = Vec::new();
    while got.len() < 30 {
        let Some(m) = lcm.recv_within(Duration::from_secs(10)) else { break };
        if m.channel == "PLAYED" {
            got.push(standoff_lcm::decode::<ServoCommand>(m.data).unwrap().sequence);
        }
    }
    assert_eq!(got, (0..30).collect::<Vec<_>>());
}

fn tempdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("standoff-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}
