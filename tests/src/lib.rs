//! End-to-end tests of standoff: they run the real binaries as processes
//! (see `tests/tests/*.rs`). This library holds shared helpers: binaries
//! as killable processes, scratch folders, the floor scene, the real
//! Python LCM, and a wire monitor that records every message on a URL.
//! Test support: a failing set-up panics with the reason.
#![deny(missing_docs)]
#![allow(clippy::unwrap_used, clippy::expect_used)]

pub mod proxy;

use controller::model::ArmModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A child process killed (SIGKILL) and reaped when dropped.
#[derive(Debug)]
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Start a workspace binary with its output discarded (its stderr kept,
/// for a look at what the processes logged, with `STANDOFF_CHILD_STDERR=1`).
pub fn spawn(name: &str, args: &[&str]) -> Proc {
    let bin = binary(name);
    assert!(
        bin.exists(),
        "{} is not built: run `cargo build --workspace --bins` (tools/test does)",
        bin.display()
    );
    let stderr =
        if std::env::var_os("STANDOFF_CHILD_STDERR").is_some() { Stdio::inherit() } else { Stdio::null() };
    Proc(Command::new(bin).args(args).stdout(Stdio::null()).stderr(stderr).spawn().unwrap())
}

/// Joint configurations as a peer's `--fk` argument: each joint list
/// comma-separated, the lists `;`-separated.
pub fn fk_argument(qs: &[controller::JointVector]) -> String {
    qs.iter()
        .map(|q| q.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(","))
        .collect::<Vec<_>>()
        .join(";")
}

/// A scratch folder for one test.
pub fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("standoff-e2e-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The floor scene's arm: the RRC model, base at the origin rotated −90°
/// about y (upright).
pub fn floor_arm() -> (ArmModel, Isometry3<f64>) {
    let model = ArmModel::load("rrc-k1207i").unwrap();
    let base = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.0),
        UnitQuaternion::from_euler_angles(0.0, -std::f64::consts::FRAC_PI_2, 0.0),
    );
    (model, base)
}

/// The in-process floor: an RRC arm upright at the origin in its home pose
/// and a box named `object` whose top is 30 cm below the tool tip (the home
/// pose can reach 40 cm down with its orientation and arm angle held; the
/// tool tip is the arm's lowest point, so the tool-tip zone meets the box
/// first). Stand-off 10 cm, threshold 40 cm.
pub fn rrc_over_box(object: &str) -> controller::detection::Database {
    use controller::Vec3;
    use controller::detection::{Category, Database, FeatureShape};
    let mut db = Database::new(0.1, 0.4, 0.10).unwrap();
    let model = ArmModel::load("rrc-k1207i").unwrap();
    let base = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.0),
        UnitQuaternion::rotation_between(&Vec3::x(), &Vec3::z()).unwrap(),
    );
    let q = model.home_q;
    db.add_arm("arm", model, base, q, None).unwrap();
    let t = db.arms[0].pose.t;
    let b = controller::geometry::obb::Obb {
        center: Vec3::new(t.x, t.y, t.z - 0.30 - 0.1),
        rotation: nalgebra::Matrix3::identity(),
        half: Vec3::new(0.4, 0.4, 0.1),
    };
    db.add_object(object, Category::ArmVehicle, None, vec![FeatureShape::Box(b)]).unwrap();
    db.build_lists();
    db
}

/// An RRC arm upright at the origin (home pose) and a floor-like box 30 cm
/// under its tool tip; written into `dir`, its path returned.
pub fn floor_scene(dir: &Path) -> PathBuf {
    let (model, base) = floor_arm();
    let t = controller::kinematics::forward(&model, &base, &model.home_q).t;
    let text = format!(
        "name = \"floor\"\nlength_unit = \"m\"\nangle_unit = \"deg\"\ntool_zone = 0.1\ndetection_threshold = 0.4\nstand_off = 0.1\n\
         [[arm]]\nname = \"arm\"\nmodel = \"rrc-k1207i\"\nbase_rpy = [0.0, -90.0, 0.0]\n\
         [[object]]\nname = \"floor_box\"\nkind = \"box\"\ncenter = [{}, {}, {}]\nhalf_extents = [0.4, 0.4, 0.1]\n",
        t.x,
        t.y,
        t.z - 0.30 - 0.1
    );
    let p = dir.join("floor.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// One message seen on the wire.
#[derive(Debug, Clone)]
pub struct Seen {
    /// When (s since the monitor started).
    pub t: f64,
    /// The LCM channel.
    pub channel: String,
    /// The payload (the message, reassembled).
    pub data: Vec<u8>,
    /// The sender's address and port (each process sends from its own).
    pub from: std::net::SocketAddr,
}

/// Records every message on an LCM URL from a thread of its own (a test
/// reading late never sees a stale queue: it reads the record by time).
#[derive(Debug)]
pub struct Monitor {
    /// When the monitor started.
    pub start: Instant,
    seen: Arc<Mutex<Vec<Seen>>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Monitor {
    /// Start recording every message on `url` (panics if it cannot: this is a test helper).
    pub fn new(url: &str) -> Self {
        let mut socket = LcmSocket::open(&LcmUrl::parse(url).unwrap()).unwrap();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let start = Instant::now();
        let thread = {
            let (seen, stop) = (Arc::clone(&seen), Arc::clone(&stop));
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    if let Some(m) = socket.recv(Duration::from_millis(20)) {
                        let t = start.elapsed().as_secs_f64();
                        let m = m.to_message();
                        seen.lock().unwrap().push(Seen { t, channel: m.channel, data: m.data, from: m.from });
                    }
                }
            })
        };
        Monitor { start, seen, stop, thread: Some(thread) }
    }

    /// Seconds since the monitor started.
    pub fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Wait (at most `timeout` s) until `done` holds for what was seen on
    /// `channel`; whether it did.
    pub fn wait_for(&self, channel: &str, timeout: f64, done: impl Fn(&[Seen]) -> bool) -> bool {
        let end = Instant::now() + Duration::from_secs_f64(timeout);
        loop {
            if done(&self.on(channel)) {
                return true;
            }
            if Instant::now() > end {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Wait (at most `timeout` s) until `n` messages came in on `channel`
    /// after monitor time `since`; whether they did.
    pub fn wait_count(&self, channel: &str, since: f64, n: usize, timeout: f64) -> bool {
        self.wait_for(channel, timeout, |s| s.iter().filter(|m| m.t > since).count() >= n)
    }

    /// Everything seen so far on `channel`, in order.
    pub fn on(&self, channel: &str) -> Vec<Seen> {
        self.seen.lock().unwrap().iter().filter(|s| s.channel == channel).cloned().collect()
    }
}

impl Drop for Monitor {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Path of a workspace binary built by cargo for these tests.
pub fn binary(name: &str) -> PathBuf {
    let mut dir = std::env::current_exe().unwrap_or_default();
    dir.pop();
    if dir.ends_with("deps") {
        dir.pop();
    }
    dir.join(name)
}

/// The workspace root.
pub fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The Drake venv's python (`STANDOFF_DRAKE_PYTHON`, else where
/// `tools/test` installs PyPI drake 1.51.1), or `None` (the caller says
/// SKIPPED) when it is not installed; with `STANDOFF_REQUIRE_DRAKE` set (as
/// `tools/test` sets it) a missing Drake fails instead.
pub fn drake_python() -> Option<PathBuf> {
    let p = std::env::var_os("STANDOFF_DRAKE_PYTHON").map(PathBuf::from).or_else(|| {
        std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/standoff/drake-1.51.1/bin/python"))
    })?;
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var_os("STANDOFF_REQUIRE_DRAKE").is_none(),
        "{} is missing: tools/test installs PyPI drake 1.51.1 there",
        p.display()
    );
    eprintln!("SKIPPED: no Drake at {} (tools/test installs it)", p.display());
    None
}

/// The real LCM for Python: the venv `tools/test` installs (PyPI `lcm`)
/// and lcm-gen's Python for `lcmtypes/` in a folder of this process named after `out` (under the temp folder).
/// Returns the venv's python and the PYTHONPATH to run a node with.
///
/// # Panics
/// When the venv is missing or lcm-gen fails (a test set-up defect).
pub fn python_lcm(out: &str) -> (PathBuf, PathBuf) {
    let venv = workspace().join("target/lcm-venv");
    let python = venv.join("bin/python");
    assert!(
        python.exists(),
        "{} is missing: tools/test installs PyPI lcm there (python3 -m venv target/lcm-venv && target/lcm-venv/bin/pip install lcm==1.5.3)",
        python.display()
    );
    // One folder per process (each test may be its own process under cargo
    // nextest): lcm-gen must not rewrite modules another test imports.
    let gen_dir = std::env::temp_dir().join(format!("standoff-{out}-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&gen_dir);
    let mut lcm_gen = std::process::Command::new(venv.join("bin/lcm-gen"));
    lcm_gen.arg("-p").arg("--ppath").arg(&gen_dir);
    if let Ok(dir) = std::fs::read_dir(workspace().join("lcmtypes")) {
        for e in dir.flatten() {
            lcm_gen.arg(e.path());
        }
    }
    let ok = lcm_gen.status().is_ok_and(|s| s.success());
    assert!(ok, "lcm-gen failed on lcmtypes/");
    (python, gen_dir)
}

/// Answer a `servo_status_t` through `cycle` as the loop does (the
/// standoff protocol's adapter), with the `servo_command_t` it sends.
pub fn answer(
    cycle: &mut bridge::cycle::Cycle,
    s: &standoff_lcm::types::ServoStatus,
    t: f64,
) -> Result<standoff_lcm::types::ServoCommand, bridge::cycle::Refused> {
    let mut session = bridge::protocol::standoff::Session::default();
    session.answer(cycle, s, t).cloned()
}

/// Wait (at most `timeout` s) until a message is seen on `channel` at
/// `url`: the process that publishes there has come up. Whether it did.
pub fn wait_for_channel(url: &str, channel: &str, timeout: f64) -> bool {
    Monitor::new(url).wait_for(channel, timeout, |s| !s.is_empty())
}

/// A random joint vector of `model`, each joint drawn uniformly from its
/// range less `inset` of it at either end, for which `clear` holds: the
/// first of `tries` draws that does, else `None` (the caller skips).
pub fn random_start(
    rng: &mut impl rand::Rng,
    model: &ArmModel,
    inset: f64,
    tries: usize,
    mut clear: impl FnMut(&controller::JointVector) -> bool,
) -> Option<controller::JointVector> {
    (0..tries).find_map(|_| {
        let q = controller::JointVector::from_fn(|i, _| {
            let (lo, hi) = (model.q_min[i], model.q_max[i]);
            rng.random_range(lo + inset * (hi - lo)..hi - inset * (hi - lo))
        });
        clear(&q).then_some(q)
    })
}

/// `bridge replay LOG` with `args` (the recorded run's options), its
/// `--json` outcome.
///
/// # Panics
/// If it does not run or print JSON (a failed test).
pub fn replay(log: &std::path::Path, args: &[&str]) -> serde_json::Value {
    let out = std::process::Command::new(binary("bridge"))
        .arg("replay")
        .arg(log)
        .args(args)
        .arg("--json")
        .output()
        .unwrap_or_else(|e| panic!("bridge replay: {e}"));
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("bridge replay: {e}: {}", String::from_utf8_lossy(&out.stderr)))
}

/// A Python peer (`script` under the workspace, run by `python` with
/// `args`) that prints "ready" once it is up: started, and returned once
/// it says so; its stdout is drained after that so that it never blocks
/// on a full pipe, its stderr dropped.
///
/// # Panics
/// If it does not say ready (a failed test).
pub fn python_peer(python: &std::path::Path, script: &str, args: &[&str]) -> Proc {
    use std::io::BufRead;
    let mut child = std::process::Command::new(python)
        .arg(workspace().join(script))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("{script}: {e}"));
    let mut line = String::new();
    let stdout = child.stdout.take().unwrap_or_else(|| panic!("{script}: no stdout"));
    let mut out = std::io::BufReader::new(stdout);
    let _ = out.read_line(&mut line);
    assert_eq!(line.trim(), "ready", "{script} did not start");
    std::thread::spawn(move || for _ in out.lines() {});
    Proc(child)
}
