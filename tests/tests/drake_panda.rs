//! The drake-panda unit protocol (issue 31): Drake's own message
//! definitions (PyPI `drake`'s `lcmt_panda_status` / `lcmt_panda_command`)
//! against ours, byte for byte, and the bridge against `sim-arm --protocol
//! drake-panda`, the stand-in for Drake's Franka driver at its 1 kHz,
//! judged on the unit's own `PANDA_STATUS` and the `PANDA_COMMAND`s sent.
//!
//! The Drake venv is as for `drake_iiwa.rs` (`tools/test` makes it);
//! without it the message test says SKIPPED unless
//! `STANDOFF_REQUIRE_DRAKE` is set.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use controller::JointVector;
use controller::detection::Detector;
use controller::scene::Scene;
use standoff_lcm::codec::LcmType;
use standoff_lcm::types::{PandaCommand, PandaStatus};
use standoff_tests::{Monitor, Proc, drake_python, spawn, tmp};
use std::process::Command;

/// A status and a command with every field set, encoded by Drake's Python
/// and by us: the same fingerprints and the same bytes, and each decodes
/// the other's.
#[test]
fn drakes_panda_messages_are_ours_byte_for_byte() {
    let Some(python) = drake_python() else { return };
    let script = r#"
import json
from drake import lcmt_panda_status as S, lcmt_panda_command as C
s = S()
s.utime = 1234567890123; s.num_joints = 7
for i, f in enumerate(["joint_position", "joint_position_desired", "joint_velocity",
        "joint_velocity_desired", "joint_acceleration_desired", "joint_torque",
        "joint_torque_desired", "joint_torque_external"]):
    setattr(s, f, [0.125 * (i + 1) + 0.01 * k for k in range(7)])
s.control_command_success_rate = 0.97; s.robot_mode = 4; s.robot_utime = 987654; s.control_mode = 1
c = C()
c.utime = -5; c.num_joint_position = 7; c.joint_position = [0.5 - 0.1 * k for k in range(7)]
c.num_joint_velocity = 0; c.joint_velocity = []; c.num_joint_torque = 2; c.joint_torque = [1.5, -2.25]
c.control_mode_expected = 1
print(json.dumps({"status": s.encode().hex(), "command": c.encode().hex()}))
"#;
    let out = Command::new(&python).args(["-c", script]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let theirs: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02x}")).collect::<String>();
    let row = |i: usize| (0..7).map(|k| 0.125 * (i + 1) as f64 + 0.01 * k as f64).collect::<Vec<f64>>();
    let s = PandaStatus {
        utime: 1_234_567_890_123,
        joint_position: row(0),
        joint_position_desired: row(1),
        joint_velocity: row(2),
        joint_velocity_desired: row(3),
        joint_acceleration_desired: row(4),
        joint_torque: row(5),
        joint_torque_desired: row(6),
        joint_torque_external: row(7),
        control_command_success_rate: 0.97,
        robot_mode: PandaStatus::MODE_REFLEX,
        robot_utime: 987_654,
        control_mode: PandaStatus::CONTROL_MODE_POSITION,
    };
    let c = PandaCommand {
        utime: -5,
        joint_position: (0..7).map(|k| 0.5 - 0.1 * k as f64).collect(),
        joint_velocity: vec![],
        joint_torque: vec![1.5, -2.25],
        control_mode_expected: PandaStatus::CONTROL_MODE_POSITION,
    };
    let (mut sb, mut cb) = (Vec::new(), Vec::new());
    s.encode(&mut sb);
    c.encode(&mut cb);
    // The whole encoding (its first 8 bytes are the fingerprint).
    assert_eq!(hex(&sb), theirs["status"].as_str().unwrap(), "lcmt_panda_status");
    assert_eq!(hex(&cb), theirs["command"].as_str().unwrap(), "lcmt_panda_command");
    let mut back = PandaStatus::default();
    back.decode_into(&sb).unwrap();
    assert_eq!(back, s);
}

/// What one push of the Panda's tool down onto the table gave.
#[derive(Debug)]
struct Push {
    /// Least clearance to the table on the unit's measured joints (m).
    table: f64,
    /// Largest commanded joint speed over its limit (Δq between
    /// consecutive commands over the robot time between the statuses they
    /// answer).
    speed: f64,
    /// The driver's desired position (its setpoint) per 1 ms tick: the
    /// largest acceleration and jerk over the model's limits.
    accel: f64,
    jerk: f64,
    commands: usize,
    bridge: serde_json::Value,
    /// sim-arm's counts (`null` for the Drake peer).
    unit: serde_json::Value,
}

/// The stand-in on `url`, writing its counts to `stats`.
fn stand_in(url: &str, stats: &std::path::Path) -> Proc {
    spawn(
        "sim-arm",
        &[
            "--protocol",
            "drake-panda",
            "--arm",
            "panda",
            "--lcm-url",
            url,
            "--duration",
            "40",
            "--stats-json",
            stats.to_str().unwrap(),
        ],
    )
}

/// pybullet's Panda URDF (`tools/test` installs pybullet in target/lcm-venv).
fn panda_urdf() -> std::path::PathBuf {
    let lib = standoff_tests::workspace().join("target/lcm-venv/lib");
    let py = std::fs::read_dir(&lib)
        .unwrap()
        .filter_map(Result::ok)
        .find(|e| e.file_name().to_string_lossy().starts_with("python"));
    py.unwrap().path().join("site-packages/pybullet_data/franka_panda/panda.urdf")
}

/// The Drake peer (tests/drake/panda_peer.py) on `url`, the arm at the
/// Panda's home; returns once it says ready.
fn drake_peer(python: &std::path::Path, url: &str) -> Proc {
    let q0 = controller::model::ArmModel::load("panda").unwrap().home_q;
    let q0 = q0.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(",");
    let urdf = panda_urdf();
    standoff_tests::python_peer(
        python,
        "tests/drake/panda_peer.py",
        &["--urdf", urdf.to_str().unwrap(), "--lcm-url", url, "--q0", &q0, "--duration", "60"],
    )
}

/// Teleop the tool down (−z) at 5 cm/s for 11 s, from the Panda's home
/// pose, toward the table 59 cm below it, through the unit `start_unit`
/// starts on `port` (given the URL and where to write its counts).
fn push(
    port: u16,
    tag: &str,
    extra: &[&str],
    start_unit: impl FnOnce(&str, &std::path::Path) -> Proc,
) -> Push {
    let url = format!("udpm://239.255.76.67:{port}?ttl=0");
    let dir = tmp(tag);
    let (bridge_stats, unit_stats) = (dir.join("bridge.json"), dir.join("unit.json"));
    let monitor = Monitor::new(&url);
    let mut unit = start_unit(&url, &unit_stats);
    let mut args = vec![
        "run",
        "--unit",
        "drake-panda",
        "--scene",
        "panda-shelf",
        "--arm",
        "panda",
        "--lcm-url",
        &url,
        "--duration",
        "40",
        "--stats-json",
        bridge_stats.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let mut bridge = spawn("bridge", &args);
    assert!(monitor.wait_for("PANDA_COMMAND", 20.0, |c| c.len() > 200), "{tag}: the bridge never commanded");
    let script = dir.join("push.toml");
    std::fs::write(&script, "[[segment]]\nrate = [0.0, 0.0, -0.05, 0.0, 0.0, 0.0, 0.0]\nduration = 11.0\n")
        .unwrap();
    let t0 = monitor.now();
    let mut hc = spawn("hand-controller", &["--lcm-url", &url, "--script", script.to_str().unwrap()]);
    assert!(hc.0.wait().unwrap().success());
    let t1 = monitor.now() + 0.5;
    monitor.wait_for("PANDA_STATUS", 5.0, |s| s.last().is_some_and(|m| m.t > t1));
    let stop = |p: &mut Proc| {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(p.0.id() as i32, libc::SIGTERM) };
        assert!(p.0.wait().unwrap().success(), "{tag}: a process did not exit cleanly");
    };
    stop(&mut bridge);
    stop(&mut unit);
    let model = controller::model::ArmModel::load("panda").unwrap();
    let limits = model.motion_limits.unwrap();
    let mut db = Scene::load("panda-shelf").unwrap().database;
    let table = db.objects.iter().position(|o| o.name == "table").unwrap();
    let mut det = Detector::new(&db);
    let sts: Vec<PandaStatus> = monitor
        .on("PANDA_STATUS")
        .iter()
        .filter(|s| s.t >= t0)
        .filter_map(|s| {
            let mut x = PandaStatus::default();
            x.decode_into(&s.data).ok().map(|()| x)
        })
        .collect();
    let mut least = f64::INFINITY;
    for s in sts.iter().step_by(5) {
        db.set_joints(0, &JointVector::from_iterator(s.joint_position.iter().copied())).unwrap();
        for p in &det.detect(&db, 0).within {
            if p.object == table {
                least = least.min(p.distance);
            }
        }
    }
    // The driver's setpoint per tick: acceleration and jerk by finite
    // differences over consecutive ticks (1 ms by utime).
    let (mut accel, mut jerk) = (0.0f64, 0.0f64);
    for w in sts.windows(4) {
        let dts: Vec<f64> =
            w.windows(2).map(|p| (p[1].robot_utime - p[0].robot_utime) as f64 * 1e-6).collect();
        if dts.iter().any(|d| !(0.0005..0.0015).contains(d)) {
            continue;
        }
        for i in 0..7 {
            let v: Vec<f64> = (0..3)
                .map(|k| (w[k + 1].joint_position_desired[i] - w[k].joint_position_desired[i]) / dts[k])
                .collect();
            let (a0, a1) = ((v[1] - v[0]) / dts[1], (v[2] - v[1]) / dts[2]);
            accel = accel.max(a1.abs() / limits.a_max[i]);
            jerk = jerk.max(((a1 - a0) / dts[2]).abs() / limits.j_max[i]);
        }
    }
    let cmds: Vec<PandaCommand> = monitor
        .on("PANDA_COMMAND")
        .iter()
        .filter_map(|s| {
            let mut x = PandaCommand::default();
            x.decode_into(&s.data).ok().map(|()| x)
        })
        .collect();
    // Consecutive commands against the robot's time (libfranka's ticks,
    // `robot_utime`) of the statuses they answer: `utime` is the host's
    // clock at publication, which jitters with the host (two statuses of
    // consecutive ticks can go out 42 µs apart).
    let robot: std::collections::HashMap<i64, i64> = sts.iter().map(|s| (s.utime, s.robot_utime)).collect();
    let mut speed = 0.0f64;
    for w in cmds.windows(2) {
        let (Some(r0), Some(r1)) = (robot.get(&w[0].utime), robot.get(&w[1].utime)) else { continue };
        let dt = (r1 - r0) as f64 * 1e-6;
        if dt <= 0.0 {
            continue;
        }
        for i in 0..7 {
            let r = (w[1].joint_position[i] - w[0].joint_position[i]).abs() / dt / model.v_max[i];
            if r > 1.0 && std::env::var_os("PANDA_TRACE").is_some() {
                eprintln!(
                    "{tag}: commands at utime {} and {} (dt {dt}): joint {i} at {r:.2} of its limit",
                    w[0].utime, w[1].utime
                );
            }
            speed = speed.max(r);
        }
    }
    for c in &cmds {
        assert_eq!(c.control_mode_expected, PandaStatus::CONTROL_MODE_POSITION, "{tag}");
        assert!(c.joint_velocity.is_empty() && c.joint_torque.is_empty(), "{tag}: not a position command");
    }
    let read = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let bridge = read(&bridge_stats);
    let unit = if unit_stats.exists() { read(&unit_stats) } else { serde_json::Value::Null };
    eprintln!(
        "{tag}: least clearance to the table {:.2} cm, commanded speed {speed:.3} of the limit, the driver's setpoint at {accel:.2} of the acceleration limit and {jerk:.2} of the jerk limit, {} commands; bridge response {} ; unit {unit}",
        least * 100.0,
        cmds.len(),
        bridge["response_us"]
    );
    Push { table: least, speed, accel, jerk, commands: cmds.len(), bridge, unit }
}

/// With avoidance the push onto the table keeps the 10 cm stand-off (to
/// 0.5 cm) with no guard cut and no command refused by the unit, at 1 kHz,
/// and its recording replays to the same commands, byte for byte,
/// every command a position command within the speed limits; with
/// avoidance and the guard off (the negative control) the same push comes
/// within 5 cm of the table. The setpoint's acceleration and jerk are
/// printed, not held: the cycle does not yet shape its stream within them
/// (bridge::protocol::drake_panda § Not yet).
#[test]
fn against_the_panda_stand_in_a_push_onto_the_table_keeps_the_stand_off() {
    let log = tmp("panda-push-log").join("run.lcmlog");
    let on = push(18611, "panda-push", &["--record", log.to_str().unwrap()], stand_in);
    let r =
        standoff_tests::replay(&log, &["--unit", "drake-panda", "--scene", "panda-shelf", "--arm", "panda"]);
    eprintln!("replay: {r}");
    assert!(r["answered"].as_u64().unwrap() > 8_000, "{r}");
    assert_eq!(r["identical"], r["answered"], "{r}");
    assert_eq!(r["differing"], 0, "{r}");
    assert!(on.table >= 0.10 - 0.005, "clearance to the table {:.2} cm", on.table * 100.0);
    assert_eq!(on.bridge["guard_cycles"], 0, "{}", on.bridge);
    assert_eq!(on.unit["commands_refused"], 0, "{}", on.unit);
    assert_eq!(on.bridge["bad_status"], 0, "{}", on.bridge);
    assert!(on.speed <= 1.0 + 1e-6, "a commanded joint at {:.3} of its limit", on.speed);
    // 1 kHz: about a command a status over the 11 s push and the rest.
    assert!(on.commands > 8_000, "only {} commands", on.commands);
    let off = push(18612, "panda-push-off", &["--no-avoidance", "--no-guard"], stand_in);
    assert!(
        off.table < 0.05,
        "without avoidance the tool stopped {:.2} cm from the table",
        off.table * 100.0
    );
    eprintln!(
        "acceleration {:.2} / {:.2}, jerk {:.2} / {:.2} of the limits (with / without avoidance)",
        on.accel, off.accel, on.jerk, off.jerk
    );
}

/// Against a Panda made of Drake's own systems (PandaCommandReceiver,
/// PandaStatusSender, a MultibodyPlant of pybullet's Panda URDF with the
/// fingers welded; tests/drake/panda_peer.py), the same push keeps the
/// stand-off as against the stand-in (within 1 cm), with no guard cut and
/// the commanded speed within the limits; with avoidance off it does not.
/// The URDF's flange is where our Panda model puts it (Drake's kinematics
/// as the oracle), so the scene's geometry holds for the peer's arm.
#[test]
fn against_drakes_own_panda_the_stand_off_is_kept_as_against_the_stand_in() {
    let Some(python) = drake_python() else { return };
    let model = controller::model::ArmModel::load("panda").unwrap();
    let qs: Vec<JointVector> = (0..5)
        .map(|k| {
            JointVector::from_fn(|i, _| {
                let (lo, hi) = (model.q_min[i], model.q_max[i]);
                lo + (hi - lo) * (0.5 + 0.4 * (0.37 * (k * 7 + i) as f64).sin())
            })
        })
        .collect();
    let arg = standoff_tests::fk_argument(&qs);
    let script = standoff_tests::workspace().join("tests/drake/panda_peer.py");
    let out = Command::new(&python)
        .args([script.to_str().unwrap(), "--urdf", panda_urdf().to_str().unwrap(), "--fk", &arg])
        .stderr(std::process::Stdio::null())
        .output()
        .unwrap();
    let theirs: Vec<[f64; 3]> = serde_json::from_slice(&out.stdout).unwrap();
    for (q, t) in qs.iter().zip(&theirs) {
        let ours = controller::kinematics::forward(&model, &nalgebra::Isometry3::identity(), q).t;
        assert!((ours - controller::Vec3::from(*t)).norm() < 1e-9, "q {q:?}: ours {ours:?}, Drake's {t:?}");
    }
    let drake = push(18613, "panda-drake", &[], |url, _| drake_peer(&python, url));
    let sim = push(18614, "panda-drake-sim", &[], stand_in);
    assert!(drake.table >= 0.10 - 0.005, "Drake: clearance to the table {:.2} cm", drake.table * 100.0);
    assert_eq!(drake.bridge["guard_cycles"], 0, "{}", drake.bridge);
    assert!(drake.speed <= 1.0 + 1e-6, "Drake: a commanded joint at {:.3} of its limit", drake.speed);
    assert!(
        (drake.table - sim.table).abs() <= 0.01,
        "Drake {:.2} cm, sim-arm {:.2} cm",
        drake.table * 100.0,
        sim.table * 100.0
    );
    let off =
        push(18615, "panda-drake-off", &["--no-avoidance", "--no-guard"], |url, _| drake_peer(&python, url));
    assert!(off.table < 0.05, "Drake, avoidance off: {:.2} cm from the table", off.table * 100.0);
}
