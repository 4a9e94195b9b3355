//! The drake-iiwa unit protocol proven against Drake itself: a simulated
//! iiwa built from Drake's own LCM systems (`tests/drake/iiwa_peer.py`:
//! `LcmInterfaceSystem`, `IiwaCommandReceiver`, a PD position-controlled
//! `MultibodyPlant` of `arms/iiwa14.urdf`, `IiwaStatusSender` every
//! `kIiwaLcmStatusPeriod`, in real time), and against `sim-arm --protocol
//! drake-iiwa`, the stand-in for those without Drake. Judged on the unit's
//! own `IIWA_STATUS` and on the `IIWA_COMMAND`s the bridge sent.
//!
//! PyPI `drake` 1.51.1 lives in a venv outside the clone,
//! `~/.cache/standoff/drake-1.51.1` (`tools/test` makes it when missing;
//! `STANDOFF_DRAKE_PYTHON` names another python). Without it these tests
//! say SKIPPED, unless `STANDOFF_REQUIRE_DRAKE` is set (as `tools/test`
//! sets it): then they fail.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use controller::JointVector;
use controller::detection::Detector;
use controller::scene::Scene;
use standoff_lcm::codec::LcmType;
use standoff_lcm::types::{IiwaCommand, IiwaStatus};
use standoff_tests::{Monitor, Proc, drake_python, spawn, tmp, workspace};
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn urdf() -> String {
    workspace().join("arms/iiwa14.urdf").display().to_string()
}

/// The Drake peer on `url`, the arm at `q0`; returns once it says ready.
fn drake_peer(python: &std::path::Path, url: &str, q0: &JointVector) -> Proc {
    drake_peer_with(python, url, q0, &[])
}

/// [`drake_peer`] with more of its options.
fn drake_peer_with(python: &std::path::Path, url: &str, q0: &JointVector, extra: &[&str]) -> Proc {
    let q0 = q0.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(",");
    let urdf = urdf();
    let mut args = vec!["--urdf", urdf.as_str(), "--lcm-url", url, "--q0", &q0, "--duration", "120"];
    args.extend_from_slice(extra);
    standoff_tests::python_peer(python, "tests/drake/iiwa_peer.py", &args)
}

fn drake_limits(python: &PathBuf) -> Vec<f64> {
    let script = workspace().join("tests/drake/iiwa_peer.py");
    let out = Command::new(python)
        .args([script.to_str().unwrap(), "--urdf", &urdf(), "--print-limits"])
        .output()
        .unwrap();
    serde_json::from_slice(&out.stdout).unwrap()
}

fn statuses(m: &Monitor) -> Vec<(f64, IiwaStatus)> {
    m.on("IIWA_STATUS")
        .iter()
        .filter_map(|s| {
            let mut x = IiwaStatus::default();
            x.decode_into(&s.data).ok().map(|()| (s.t, x))
        })
        .collect()
}

fn commands(m: &Monitor) -> Vec<(f64, IiwaCommand)> {
    m.on("IIWA_COMMAND")
        .iter()
        .filter_map(|s| {
            let mut x = IiwaCommand::default();
            x.decode_into(&s.data).ok().map(|()| (s.t, x))
        })
        .collect()
}

/// The bridge on the iiwa-table scene, speaking drake-iiwa
/// (`STANDOFF_DRAKE_NO_AVOIDANCE=1`: with avoidance off, to see the
/// clearance check fail).
fn bridge(url: &str, stats: &std::path::Path) -> Proc {
    bridge_with(url, stats, &[])
}

/// [`bridge`] with more options.
fn bridge_with(url: &str, stats: &std::path::Path, extra: &[&str]) -> Proc {
    let off = std::env::var_os("STANDOFF_DRAKE_NO_AVOIDANCE").is_some();
    let mut args = vec![
        "run",
        if off { "--no-avoidance" } else { "--threshold=0.4" },
        "--unit",
        "drake-iiwa",
        "--scene",
        "iiwa-table",
        "--arm",
        "iiwa",
        "--lcm-url",
        url,
        "--duration",
        "60",
        "--stats-json",
        stats.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    spawn("bridge", &args)
}

fn sigterm(p: &mut Proc) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(p.0.id() as i32, libc::SIGTERM) };
    assert!(p.0.wait().unwrap().success(), "a process did not exit cleanly");
}

/// What one push toward the window's top bar gave.
#[derive(Debug)]
struct Push {
    /// Least clearance to the window on the unit's measured joints (m).
    least: f64,
    /// Largest commanded joint speed over its limit (Δq / Δutime between
    /// consecutive commands, `utime` echoing the statuses).
    speed: f64,
    /// Bridge response status → command (µs): p50, p99.
    response: (f64, f64),
    /// The largest lead of a command over the measured joints of the
    /// status it answers (its `utime`), in periods (5 ms) at the speed limit.
    lead: f64,
    /// Least clearance to any object on the unit's measured joints (m).
    least_any: f64,
    /// The bridge's stats.
    json: serde_json::Value,
}

/// Teleop the tool +x at 5 cm/s for 5 s, under the window's top bar, with
/// the unit `unit` (started by the caller on `url`).
fn push(url: &str, tag: &str, v_max: &[f64], start_unit: impl FnOnce() -> Proc) -> Push {
    push_with(url, tag, v_max, &[], start_unit)
}

/// [`push`] with more `bridge run` options.
fn push_with(url: &str, tag: &str, v_max: &[f64], extra: &[&str], start_unit: impl FnOnce() -> Proc) -> Push {
    let dir = tmp(tag);
    let stats = dir.join("bridge.json");
    let monitor = Monitor::new(url);
    let mut unit = start_unit();
    let mut br = bridge_with(url, &stats, extra);
    // The bridge keeps quiet for the driver's start guard, then commands.
    assert!(monitor.wait_for("IIWA_COMMAND", 20.0, |c| c.len() > 50), "{tag}: the bridge never commanded");
    let script = dir.join("push.toml");
    std::fs::write(&script, "[[segment]]\nrate = [0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\nduration = 5.0\n")
        .unwrap();
    let t0 = monitor.now();
    let hc = spawn("hand-controller", &["--lcm-url", url, "--script", script.to_str().unwrap()]);
    let mut hc = hc;
    assert!(hc.0.wait().unwrap().success());
    let t1 = monitor.now() + 0.5;
    monitor.wait_for("IIWA_STATUS", 5.0, |s| s.last().is_some_and(|m| m.t > t1));
    sigterm(&mut br);
    sigterm(&mut unit);
    let db = Scene::load("iiwa-table").unwrap().database;
    let window = db.objects.iter().position(|o| o.name == "window").unwrap();
    let mut db = db;
    let mut det = Detector::new(&db);
    let mut least = f64::INFINITY;
    let mut least_any = f64::INFINITY;
    let sts = statuses(&monitor);
    for (_, s) in sts.iter().filter(|(t, _)| *t >= t0) {
        db.set_joints(0, &JointVector::from_iterator(s.joint_position_measured.iter().copied())).unwrap();
        for p in &det.detect(&db, 0).within {
            least_any = least_any.min(p.distance);
            if p.object == window {
                least = least.min(p.distance);
            }
        }
    }
    let cmds = commands(&monitor);
    // Each command against the measured joints of the status it answers.
    let by_utime: std::collections::HashMap<i64, &IiwaStatus> =
        sts.iter().map(|(_, s)| (s.utime, s)).collect();
    let mut lead = 0.0f64;
    for (_, c) in &cmds {
        let Some(s) = by_utime.get(&c.utime) else { continue };
        for ((x, q), v) in c.joint_position.iter().zip(&s.joint_position_measured).zip(v_max) {
            lead = lead.max((x - q).abs() / (v * 0.005));
        }
    }
    let mut speed = 0.0f64;
    for w in cmds.windows(2) {
        let dt = (w[1].1.utime - w[0].1.utime) as f64 * 1e-6;
        if dt <= 0.0 {
            continue;
        }
        for ((a, b), v) in w[0].1.joint_position.iter().zip(&w[1].1.joint_position).zip(v_max) {
            speed = speed.max((b - a).abs() / dt / v);
        }
    }
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let response =
        (json["response_us"]["p50"].as_f64().unwrap(), json["response_us"]["p99"].as_f64().unwrap());
    assert_eq!(json["bad_status"], 0, "{tag}: {json}");
    let json_kept = json.clone();
    if std::env::var_os("DRAKE_TRACE").is_some() {
        eprintln!("{tag}: bridge {json}");
        let sts = statuses(&monitor);
        for (t, s) in sts.iter().filter(|(t, _)| *t >= t0).step_by(100) {
            eprintln!(
                "{:.2} q {:.3?} cmd {:.3?}",
                t - t0,
                &s.joint_position_measured[..4],
                &s.joint_position_commanded[..4]
            );
        }
    }
    eprintln!(
        "{tag}: least clearance to the window {:.2} cm (to anything {:.2} cm), commanded joint speed {speed:.2} of the limit, lead over the measured joints {lead:.1} periods at the limit, {} commands, response p50 {:.1} µs p99 {:.1} µs",
        least * 100.0,
        least_any * 100.0,
        cmds.len(),
        response.0,
        response.1
    );
    Push { least, speed, response, lead, least_any, json: json_kept }
}

/// The shipped URDF is our iiwa14 model: Drake's forward kinematics of it
/// (a second implementation) puts the tool where ours does.
#[test]
fn drakes_kinematics_of_the_shipped_urdf_is_ours() {
    let Some(python) = drake_python() else { return };
    let model = controller::model::ArmModel::load("iiwa14").unwrap();
    let base = nalgebra::Isometry3::identity();
    let qs: Vec<JointVector> = (0..6)
        .map(|k| JointVector::from_fn(|i, _| (0.37 * (k * 7 + i) as f64).sin() * model.q_max[i] * 0.9))
        .collect();
    let arg = standoff_tests::fk_argument(&qs);
    let script = workspace().join("tests/drake/iiwa_peer.py");
    let out = Command::new(&python)
        .args([script.to_str().unwrap(), "--urdf", &urdf(), "--fk", &arg])
        .output()
        .unwrap();
    let theirs: Vec<[f64; 3]> = serde_json::from_slice(&out.stdout).unwrap();
    for (q, t) in qs.iter().zip(&theirs) {
        let ours = controller::kinematics::forward(&model, &base, q).t;
        let d = (ours - controller::Vec3::from(*t)).norm();
        assert!(d < 1e-9, "q {q:?}: ours {ours:?}, Drake's {t:?}");
    }
}

#[test]
fn against_drakes_own_iiwa_the_stand_off_is_kept_as_against_the_stand_in() {
    let Some(python) = drake_python() else { return };
    let v_max = drake_limits(&python);
    // Our model's speed limits are Drake's (the check below uses Drake's).
    let model = controller::model::ArmModel::load("iiwa14").unwrap();
    for (i, v) in v_max.iter().enumerate() {
        assert!((model.v_max[i] - v).abs() < 1e-5, "joint {i}: ours {} Drake's {v}", model.v_max[i]);
    }
    let q0 = model.home_q;
    let drake_url = "udpm://239.255.76.67:18401?ttl=0";
    let drake = push(drake_url, "drake-peer", &v_max, || drake_peer(&python, drake_url, &q0));
    let sim_url = "udpm://239.255.76.67:18402?ttl=0";
    // Recorded, and replayed below: a drake-iiwa run replays to the same
    // commands, byte for byte.
    let log = tmp("sim-arm-iiwa-log").join("run.lcmlog");
    let sim = push_with(sim_url, "sim-arm-iiwa", &v_max, &["--record", log.to_str().unwrap()], || {
        spawn(
            "sim-arm",
            &["--protocol", "drake-iiwa", "--arm", "iiwa14", "--lcm-url", sim_url, "--duration", "60"],
        )
    });
    for (name, p) in [("Drake", &drake), ("sim-arm", &sim)] {
        assert!(p.least >= 0.10 - 0.005, "{name}: clearance {:.2} cm", p.least * 100.0);
        assert!(p.speed <= 1.0 + 1e-6, "{name}: a commanded joint at {:.3} of its limit", p.speed);
        assert!(p.response.1 > 0.0);
    }
    assert!(
        (drake.least - sim.least).abs() <= 0.01,
        "Drake {:.2} cm, sim-arm {:.2} cm",
        drake.least * 100.0,
        sim.least * 100.0
    );
    let r = standoff_tests::replay(
        &log,
        &["--unit", "drake-iiwa", "--scene", "iiwa-table", "--arm", "iiwa", "--threshold=0.4"],
    );
    eprintln!("replay: {r}");
    assert!(r["answered"].as_u64().unwrap() > 1_000, "{r}");
    assert_eq!(r["identical"], r["answered"], "{r}");
}

/// A unit that lies in its applied-command echo (the commanded position
/// 1.1 rad off on joint 2, as a driver restarted by someone else, a second
/// client or a bug would say): the bridge once stepped joint 2 by 1.085 rad
/// in one period from it (146× the speed limit) and drove the arm into the
/// table. Judged on the unit's own statuses and the commands sent: no
/// command leads the measured joints by more than a few periods at the
/// speed limit, none steps faster than the limit, the arm keeps its floor
/// (5 cm), and the bridge says it did not believe the echo. Against
/// sim-arm made to lie (and to follow any setpoint, as the hostile peer
/// did), and against Drake's own systems with the same lie.
#[test]
fn a_lying_applied_command_echo_is_not_believed_and_never_jumps_the_arm() {
    let model = controller::model::ArmModel::load("iiwa14").unwrap();
    let v_max: Vec<f64> = model.v_max.iter().copied().collect();
    let check = |name: &str, p: &Push| {
        assert!(p.lead <= 4.0, "{name}: a command {:.1} periods at the speed limit ahead of the arm", p.lead);
        assert!(p.speed <= 1.0 + 1e-6, "{name}: a commanded joint at {:.3} of its limit", p.speed);
        assert!(p.least_any >= 0.05, "{name}: the arm came {:.2} cm from an obstacle", p.least_any * 100.0);
        assert!(p.json["unit"]["echo_untrusted"].as_u64().unwrap() > 100, "{name}: {}", p.json);
    };
    let url = "udpm://239.255.76.67:18406?ttl=0";
    let sim = push_with(url, "sim-arm-liar", &v_max, &[], || {
        spawn(
            "sim-arm",
            &[
                "--protocol",
                "drake-iiwa",
                "--arm",
                "iiwa14",
                "--lcm-url",
                url,
                "--duration",
                "60",
                "--lie-echo",
                "2:1.1",
                "--jump-periods",
                "1e6",
            ],
        )
    });
    check("sim-arm", &sim);
    let Some(python) = drake_python() else { return };
    let url = "udpm://239.255.76.67:18407?ttl=0";
    let q0 = model.home_q;
    let drake = push_with(url, "drake-liar", &v_max, &[], || {
        drake_peer_with(&python, url, &q0, &["--lie-echo", "2:1.1"])
    });
    check("Drake", &drake);
}

#[test]
fn a_restarted_drake_side_is_rejoined_without_a_jump() {
    let Some(python) = drake_python() else { return };
    let model = controller::model::ArmModel::load("iiwa14").unwrap();
    let url = "udpm://239.255.76.67:18403?ttl=0";
    let dir = tmp("drake-restart");
    let stats = dir.join("bridge.json");
    let monitor = Monitor::new(url);
    let mut peer = drake_peer(&python, url, &model.home_q);
    let mut br = bridge(url, &stats);
    assert!(monitor.wait_for("IIWA_COMMAND", 20.0, |c| c.len() > 20), "the bridge never commanded");
    // A slow sideways teleop throughout.
    let script = dir.join("side.toml");
    std::fs::write(&script, "[[segment]]\nrate = [0.0, 0.03, 0.0, 0.0, 0.0, 0.0, 0.0]\nduration = 6.0\n")
        .unwrap();
    let mut hc = spawn("hand-controller", &["--lcm-url", url, "--script", script.to_str().unwrap()]);
    let t = monitor.now() + 1.5;
    monitor.wait_for("IIWA_STATUS", 10.0, |s| s.last().is_some_and(|m| m.t > t));
    // Kill the Drake side; a new one 0.3 s later where the arm stood.
    drop(peer);
    let killed = monitor.now();
    let last = statuses(&monitor).last().unwrap().1.joint_position_measured.clone();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let restarted = monitor.now();
    peer = drake_peer(&python, url, &JointVector::from_iterator(last.iter().copied()));
    // Servoing again: a status of the new stream echoes one of our commands.
    let ours = |m: &Monitor| {
        let cmds: Vec<Vec<f64>> =
            commands(m).into_iter().filter(|(t, _)| *t > restarted).map(|(_, c)| c.joint_position).collect();
        statuses(m)
            .iter()
            .filter(|(t, _)| *t > restarted)
            .any(|(_, s)| cmds.contains(&s.joint_position_commanded))
    };
    assert!(
        monitor.wait_for("IIWA_STATUS", 10.0, |_| ours(&monitor)),
        "the bridge never commanded the restarted Drake side"
    );
    assert!(hc.0.wait().unwrap().success());
    sigterm(&mut br);
    sigterm(&mut peer);
    let sts = statuses(&monitor);
    let first_new = sts.iter().find(|(t, _)| *t > restarted).unwrap().0;
    let cmds = commands(&monitor);
    // Nothing in the driver's start guard of the new stream (0.25 s).
    let early: Vec<f64> =
        cmds.iter().map(|(t, _)| *t).filter(|t| *t > killed && *t < first_new + 0.25).collect();
    assert!(
        early.iter().all(|t| *t < restarted),
        "commands within the new driver's start guard: {:?}",
        early.iter().map(|t| t - first_new).collect::<Vec<_>>()
    );
    // The first command to the new stream starts where the arm stands.
    let (tc, first) = cmds.iter().find(|(t, _)| *t > first_new).unwrap();
    let (_, at) = sts.iter().rev().find(|(t, _)| t < tc).unwrap();
    let jump = first
        .joint_position
        .iter()
        .zip(&at.joint_position_measured)
        .enumerate()
        .map(|(i, (c, q))| (c - q).abs() / (model.v_max[i] * 0.005))
        .fold(0.0, f64::max);
    eprintln!(
        "restart: first command {:.0} ms after the new stream's first status, {jump:.2} periods at the speed limit from the measured pose",
        (tc - first_new) * 1e3
    );
    assert!(
        tc - first_new >= 0.25,
        "the first command came {:.0} ms into the start guard",
        (tc - first_new) * 1e3
    );
    assert!(jump <= 2.0, "the first command is {jump:.2} periods at the speed limit from the arm");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert!(json["reseeds"].as_u64().unwrap() >= 1, "{json}");
    // The adapter saw the new stream and kept quiet through both start guards.
    assert!(json["unit"]["restarts"].as_u64().unwrap() >= 1, "{json}");
    assert!(json["unit"]["start_quiet"].as_u64().unwrap() >= 2 * 55, "{json}");
}

/// Publish `payload` on `channel` at `url` from a socket of its own.
fn publish(url: &str, channel: &str, payload: &[u8]) {
    let url = standoff_lcm::transport::LcmUrl::parse(url).unwrap();
    let mut socket = standoff_lcm::socket::LcmSocket::open(&url).unwrap();
    socket.publish(channel, payload).unwrap();
    assert_eq!(socket.send_errors, 0);
}

/// Without Drake: `sim-arm --protocol drake-iiwa` acts as the driver
/// where it matters to the bridge: it aborts on a command within its start
/// guard, and ignores a command whose `utime` is −1.
#[test]
fn the_stand_in_aborts_on_a_command_in_its_start_guard_as_the_driver_does() {
    let url = "udpm://239.255.76.67:18404?ttl=0";
    let monitor = Monitor::new(url);
    let stats = tmp("iiwa-guard").join("arm.json");
    let arm = Command::new(standoff_tests::binary("sim-arm"))
        .args(["--protocol", "drake-iiwa", "--arm", "iiwa14", "--lcm-url", url, "--duration", "5"])
        .args(["--stats-json", stats.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(monitor.wait_for("IIWA_STATUS", 10.0, |s| !s.is_empty()));
    let q: Vec<f64> = controller::model::ArmModel::load("iiwa14").unwrap().home_q.iter().copied().collect();
    let mut b = Vec::new();
    IiwaCommand { utime: 1, joint_position: q, joint_torque: vec![] }.encode(&mut b);
    publish(url, "IIWA_COMMAND", &b);
    let out = arm.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the stand-in took a command in its start guard: {err}");
    assert!(err.contains("within 0.25 s") && err.contains("aborts"), "{err}");
    // After the guard, a command with utime −1 is ignored, and counted.
    let url = "udpm://239.255.76.67:18405?ttl=0";
    let monitor = Monitor::new(url);
    let mut arm = spawn(
        "sim-arm",
        &[
            "--protocol",
            "drake-iiwa",
            "--arm",
            "iiwa14",
            "--lcm-url",
            url,
            "--stats-json",
            stats.to_str().unwrap(),
        ],
    );
    assert!(monitor.wait_for("IIWA_STATUS", 10.0, |s| s.len() > 80), "no statuses");
    let mut c = IiwaCommand::default();
    c.decode_into(&b).unwrap();
    c.utime = -1;
    c.joint_position[0] += 0.01;
    let mut b2 = Vec::new();
    c.encode(&mut b2);
    publish(url, "IIWA_COMMAND", &b2);
    let t = monitor.now() + 0.2;
    monitor.wait_for("IIWA_STATUS", 5.0, |s| s.last().is_some_and(|m| m.t > t));
    sigterm(&mut arm);
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["ignored_commands"], 1, "{json}");
    assert_eq!(json["commands_accepted"], 0, "{json}");
    let last = statuses(&monitor).last().unwrap().1.clone();
    assert_eq!(last.joint_position_commanded[0], last.joint_position_measured[0]);
}

/// Drake's driver applies only the newest command it has each period: when
/// two land in one period (bunched by jitter), its setpoint moves from the
/// one it held before by both steps. That moved it 4–5× the speed limit in
/// one period here (and 3.44× after a stall, as issue 29 found). The link
/// between the bridge and Drake's own systems is jittered 5 ± 5 ms each way
/// (in order: the test's proxy) while the operator swings the elbow fast,
/// and the Drake side stalls 1 s (SIGSTOP) mid-swing; judged on the
/// driver's own statuses (`joint_position_commanded`, its setpoint each
/// period): the setpoint never moves more than one period at the speed
/// limit between consecutive periods (to 0.1 %: the bridge's period is its
/// reading of the unit's clock; 1.0002 measured).
#[test]
fn over_a_jittery_link_the_drivers_setpoint_moves_at_most_a_period_of_motion_a_period() {
    jittered_swing(false, 18408);
}

/// The same over a link that also reorders, 0–20 ms each way: the driver
/// latches whatever command arrives last, so an overtaken one is applied
/// after a newer one. The bridge sees the reordering (statuses older than
/// one it took, echoes of an older command after a newer one:
/// `late_commands`) and keeps each command within a period of motion of
/// the older ones the link may still deliver too, moving slower meanwhile.
/// (Against Drake's systems this run stays within a period with the rule
/// planted out as well: the in-process
/// `a_latching_driver_over_a_reordering_link_…` in
/// bridge/tests/untrusted_unit.rs is the case that fails without it, 2–3
/// periods in one.)
#[test]
fn over_a_reordering_link_the_drivers_setpoint_moves_at_most_a_period_of_motion_a_period() {
    jittered_swing(true, 18409);
}

/// Drake's own systems behind the test proxy, 5 ± 5 ms of jitter each way
/// (reordered or in order), a fast elbow swing and a 1 s stall of the
/// Drake side; the driver's setpoint judged period by period.
fn jittered_swing(reorder: bool, port: u16) {
    let Some(python) = drake_python() else { return };
    let v_max = drake_limits(&python);
    let model = controller::model::ArmModel::load("iiwa14").unwrap();
    let unit_url = format!("udpm://239.255.76.67:{port}?ttl=0");
    let bridge_url = format!("udpm://239.255.76.67:{}?ttl=0", port + 100);
    let (unit_url, bridge_url) = (unit_url.as_str(), bridge_url.as_str());
    let dir = tmp(if reorder { "drake-reorder" } else { "drake-jitter" });
    let stats = dir.join("bridge.json");
    let monitor = Monitor::new(unit_url);
    let proxy = standoff_tests::proxy::Proxy::start(
        unit_url,
        bridge_url,
        "IIWA_STATUS",
        "IIWA_COMMAND",
        u64::from(port),
    );
    let jitter = standoff_tests::proxy::Impair {
        loss: 0.0,
        delay: 0.0,
        jitter: if reorder { 0.010 } else { 0.005 },
        reorder,
        duplicate: 0.0,
        late: 0.0,
    };
    *proxy.up.impair.lock().unwrap() = jitter;
    *proxy.down.impair.lock().unwrap() = jitter;
    let mut peer = drake_peer(&python, unit_url, &model.home_q);
    let mut br = bridge_with(bridge_url, &stats, &["--max-arm-angle-rate", "1.5"]);
    assert!(monitor.wait_for("IIWA_COMMAND", 20.0, |c| c.len() > 50), "the bridge never commanded");
    let script = dir.join("swing.toml");
    std::fs::write(
        &script,
        "[[segment]]\nrate = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.5]\nduration = 1.5\n\
         [[segment]]\nrate = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.5]\nduration = 2.5\n",
    )
    .unwrap();
    let mut hc = spawn("hand-controller", &["--lcm-url", bridge_url, "--script", script.to_str().unwrap()]);
    let t = monitor.now() + 1.0;
    monitor.wait_for("IIWA_STATUS", 5.0, |s| s.last().is_some_and(|m| m.t > t));
    let signal = |sig| {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(peer.0.id() as i32, sig) };
    };
    signal(libc::SIGSTOP);
    // The fault itself: the Drake side stalls for 1 s (not a wait for an
    // event; the test waits on the monitor above and on the script's end).
    std::thread::sleep(std::time::Duration::from_secs(1));
    signal(libc::SIGCONT);
    assert!(hc.0.wait().unwrap().success());
    sigterm(&mut br);
    sigterm(&mut peer);
    // The driver's setpoint, period by period (statuses in `utime` order,
    // each once: the unit's side of the proxy sees them unimpaired).
    let mut sts: Vec<IiwaStatus> = statuses(&monitor).into_iter().map(|(_, s)| s).collect();
    sts.sort_by_key(|s| s.utime);
    sts.dedup_by_key(|s| s.utime);
    let mut fastest = 0.0f64;
    for w in sts.windows(2) {
        let dt = (w[1].utime - w[0].utime) as f64 * 1e-6;
        if w[0].utime < 0 || dt <= 0.0 {
            continue;
        }
        let step = (0..7)
            .map(|i| {
                (w[1].joint_position_commanded[i] - w[0].joint_position_commanded[i]).abs() / (v_max[i] * dt)
            })
            .fold(0.0, f64::max);
        fastest = fastest.max(step);
    }
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    eprintln!(
        "jittered drake link: the driver's setpoint at most {fastest:.6} of the speed limit a period ({} statuses); bridge {json}",
        sts.len(),
    );
    assert!(
        fastest > 0.5,
        "the swing never moved the setpoint fast ({fastest:.3} of a limit): the check is idle"
    );
    assert!(fastest <= 1.001, "the driver's setpoint moved {fastest:.3} of the speed limit in one period");
}
