//! End to end, as operators and labs use it: restarts of the arm unit and
//! of the bridge, a third-party Python LCM node driving the arm, bad
//! packets on every channel, and the keyboard panel in a real pseudo-
//! terminal. Real binaries, real multicast on loopback, each test on its
//! own port; a [`Monitor`] records the wire.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use controller::config_control::TaskTarget;
use controller::{JointVector, Vec3};
use standoff_lcm::codec::LcmType;
use standoff_lcm::socket::{LcmSocket, Link};
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::{
    ParameterCommand, ParameterState, ServoCommand, ServoStatus, TeleopCommand, TrajectoryCommand,
};
use standoff_tests::{Monitor, Seen, binary, floor_arm, floor_scene, python_lcm, spawn, tmp, workspace};
use std::process::Command;
use std::time::Duration;

fn url(port: u16) -> String {
    format!("udpm://239.255.76.67:{port}?ttl=0")
}

fn statuses(m: &Monitor) -> Vec<(f64, ServoStatus)> {
    m.on("STANDOFF_STATUS").iter().filter_map(|s| Some((s.t, standoff_lcm::decode(&s.data).ok()?))).collect()
}

/// The status command `c` answers: the one with its sequence number and
/// time stamp (the bridge copies both). Sequence numbers start over when the
/// unit restarts, so the number alone may name another run's status when
/// the monitor missed this one (a datagram it dropped while the test
/// process was descheduled); then there is no answer to compare with.
fn answered<'a>(st: &'a [(f64, ServoStatus)], c: &ServoCommand) -> Option<&'a (f64, ServoStatus)> {
    st.iter().rev().find(|(_, s)| s.sequence == c.status_sequence && s.utime == c.utime)
}

/// Status sequence numbers the monitor did not see (within one unit's run).
fn missed(st: &[(f64, ServoStatus)]) -> i64 {
    st.windows(2).map(|w| w[1].1.sequence - w[0].1.sequence - 1).filter(|&g| g > 0).sum()
}

fn tip(s: &ServoStatus) -> Vec3 {
    let (model, base) = floor_arm();
    controller::kinematics::forward(&model, &base, &JointVector::from_iterator(s.position.iter().copied())).t
}

/// `bridge run` on `url` with `scene` for `secs`, writing its counters to `stats`.
fn bridge_run(
    url: &str,
    scene: &std::path::Path,
    secs: u32,
    stats: &std::path::Path,
) -> standoff_tests::Proc {
    let secs = secs.to_string();
    let args =
        ["run", "--lcm-url", url, "--scene", scene.to_str().unwrap(), "--duration", &secs, "--stats-json"];
    let mut all: Vec<&str> = args.to_vec();
    all.push(stats.to_str().unwrap());
    spawn("bridge", &all)
}

/// A scripted wait that is part of the stimulus (an outage's length, the
/// pace of a forged stream), not a wait for something to happen.
fn sleep(s: f64) {
    std::thread::sleep(Duration::from_secs_f64(s));
}

/// Wait until a process publishes on `channel` (it is up), at most 10 s.
fn up(monitor: &Monitor, channel: &str) {
    assert!(monitor.wait_count(channel, monitor.now(), 1, 10.0), "nothing on {channel} within 10 s");
}

/// Wait until the unit has sent `n` more statuses (n periods of 2.5 ms on
/// the unit's clock, however slow the host).
fn periods(monitor: &Monitor, n: usize) {
    let timeout = 10.0 + n as f64 * 0.01;
    assert!(
        monitor.wait_count("STANDOFF_STATUS", monitor.now(), n, timeout),
        "fewer than {n} statuses in {timeout} s"
    );
}

/// A slow back-and-forth along y for `secs` (keeps the arm moving, far from the floor).
fn sway(dir: &std::path::Path, secs: f64) -> std::path::PathBuf {
    let p = dir.join("sway.toml");
    let mut text = String::new();
    for k in 0..(secs / 2.0) as usize {
        let v = if k % 2 == 0 { 0.02 } else { -0.02 };
        text.push_str(&format!("[[segment]]\nrate = [0.0, {v}, 0.0, 0.0, 0.0, 0.0, 0.0]\nduration = 2.0\n"));
    }
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn killing_and_restarting_the_arm_unit_then_the_bridge_never_jumps_and_needs_no_reset() {
    let dir = tmp("restart");
    let u = url(17971);
    let scene = floor_scene(&dir);
    let scene = scene.to_str().unwrap();
    let monitor = Monitor::new(&u);
    let mut arm = spawn("sim-arm", &["--lcm-url", &u]);
    up(&monitor, "STANDOFF_STATUS");
    let mut bridge = spawn("bridge", &["run", "--lcm-url", &u, "--scene", scene]);
    up(&monitor, "STANDOFF_COMMAND");
    let script = sway(&dir, 14.0);
    let _hc = spawn("hand-controller", &["--lcm-url", &u, "--script", script.to_str().unwrap()]);
    periods(&monitor, 1000);
    // The arm unit dies and comes back (from its home pose, as a restarted
    // simulator does); nobody touches the bridge.
    let _ = arm.0.kill();
    let _ = arm.0.wait();
    let arm_killed = monitor.now();
    sleep(0.5); // the outage
    arm = spawn("sim-arm", &["--lcm-url", &u]);
    periods(&monitor, 1200);
    // The bridge dies and comes back; nobody touches the arm unit.
    let _ = bridge.0.kill();
    let _ = bridge.0.wait();
    let bridge_killed = monitor.now();
    sleep(0.5); // the outage
    let _bridge = spawn("bridge", &["run", "--lcm-url", &u, "--scene", scene]);
    periods(&monitor, 1600);
    let end = monitor.now();
    drop(arm);

    let st = statuses(&monitor);
    let commands: Vec<(f64, ServoCommand)> = monitor
        .on("STANDOFF_COMMAND")
        .iter()
        .filter_map(|s| Some((s.t, standoff_lcm::decode(&s.data).ok()?)))
        .collect();
    assert!(st.len() > 2000 && commands.len() > 2000, "{} statuses, {} commands", st.len(), commands.len());
    let faults: Vec<_> = st.iter().filter(|(_, s)| s.state == ServoStatus::STATE_FAULT).collect();
    assert!(faults.is_empty(), "the unit faulted: {:?}", faults.first().map(|(t, s)| (t, &s.message)));
    // No jump: the unit refuses a setpoint that jumps from the previous one
    // with a FAULT (none above). Across the restarts, the first command
    // after each lies on the pose the unit reports (the bridge re-seeds from
    // it after the gap); in between, commands lead the measured joints only
    // by the servo lag.
    let lead = |c: &ServoCommand, s: &ServoStatus| {
        c.position.iter().zip(&s.position).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
    };
    for (what, after) in [("arm unit", arm_killed + 0.2), ("bridge", bridge_killed + 0.2)] {
        let (_, c) =
            commands.iter().find(|(t, c)| *t > after && c.mode == ServoCommand::MODE_POSITION).unwrap();
        let (_, s) = answered(&st, c).expect("the monitor saw the status the first command answers");
        assert!(
            lead(c, s) < 0.003,
            "the first command after the {what}'s restart is {} rad off the pose",
            lead(c, s)
        );
    }
    // (lead, when, how long after its status, the status's state and number)
    let mut worst: (f64, f64, f64, i8, i64) = (0.0, 0.0, 0.0, 0, 0);
    for (t, c) in &commands {
        if c.mode != ServoCommand::MODE_POSITION {
            continue;
        }
        let Some((ts, s)) = answered(&st, c) else { continue };
        let d = lead(c, s);
        if d > worst.0 {
            worst = (d, *t, t - ts, s.state, s.sequence);
        }
    }
    eprintln!(
        "largest lead of a command over the status it answers: {:.5} rad at t = {:.3} s, {:.1} ms after status {} (state {}) (unit killed at {arm_killed:.2} s, bridge at {bridge_killed:.2} s); the monitor missed {} statuses",
        worst.0,
        worst.1,
        worst.2 * 1e3,
        worst.4,
        worst.3,
        missed(&st)
    );
    let worst = worst.0;
    assert!(worst < 0.03, "a command led the measured joints by {worst} rad (see above when)");
    // Servoing again, and moving, after each restart, with no one resetting anything.
    let servoing_moving = |from: f64, to: f64| {
        let w: Vec<_> = st.iter().filter(|(t, _)| (from..to).contains(t)).collect();
        let servo = w.iter().filter(|(_, s)| s.state == ServoStatus::STATE_SERVOING).count();
        let span =
            w.iter().map(|(_, s)| tip(s).y).fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(y), b.max(y)));
        (servo as f64 / w.len().max(1) as f64, span.1 - span.0)
    };
    let (s1, m1) = servoing_moving(arm_killed + 1.5, bridge_killed);
    let (s2, m2) = servoing_moving(bridge_killed + 1.5, end);
    eprintln!(
        "after the unit's restart: {:.0}% servoing, swayed {:.3} m; after the bridge's: {:.0}%, {:.3} m",
        s1 * 100.0,
        m1,
        s2 * 100.0,
        m2
    );
    assert!(s1 > 0.9 && m1 > 0.01, "after the arm unit's restart: servoing {s1}, moved {m1} m");
    assert!(s2 > 0.9 && m2 > 0.01, "after the bridge's restart: servoing {s2}, moved {m2} m");
}

#[test]
fn a_python_lcm_node_teleoperates_the_arm_and_sends_it_a_trajectory() {
    let dir = tmp("pynode");
    let u = url(17972);
    let scene = floor_scene(&dir);
    let (python, gen_dir) = python_lcm("lcm-gen-python-e2e");
    let (model, base) = floor_arm();
    let home = controller::kinematics::forward(&model, &base, &model.home_q);
    let v = base.rotation * model.arm_angle_reference;
    let home_task = TaskTarget::of(&home, &v);
    let rpy = controller::so3::to_rpy(&home_task.rotation);
    let goal = home.t + Vec3::new(0.05, 0.06, 0.0);
    let monitor = Monitor::new(&u);
    let _arm = spawn("sim-arm", &["--lcm-url", &u, "--duration", "13"]);
    up(&monitor, "STANDOFF_STATUS");
    let stats = dir.join("bridge.json");
    let mut bridge = bridge_run(&u, &scene, 10, &stats);
    up(&monitor, "STANDOFF_COMMAND");
    let args: Vec<String> = [0.02, 2.0, goal.x, goal.y, goal.z, rpy[0], rpy[1], rpy[2], home_task.phi]
        .iter()
        .map(|x| x.to_string())
        .collect();
    let t_node = monitor.now();
    let out = Command::new(&python)
        .arg(workspace().join("tests/py/lcm_node.py"))
        .arg(&u)
        .args(&args)
        .env("PYTHONPATH", &gen_dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let t_traj = monitor.now();
    periods(&monitor, 2000);
    let st = statuses(&monitor);
    let z_max = st
        .iter()
        .filter(|(t, _)| (t_node..t_traj).contains(t))
        .map(|(_, s)| tip(s).z)
        .fold(f64::MIN, f64::max);
    let rise = z_max - home.t.z;
    // 4 cm asked; a loaded machine serves fewer cycles (the bridge
    // integrates teleop over at most two unit periods per status).
    assert!((0.02..0.05).contains(&rise), "python's 2 s at 2 cm/s up raised the tool {rise:.4} m");
    let last = tip(&st.last().unwrap().1);
    assert!(bridge.0.wait().unwrap().success());
    let faults: Vec<_> = st
        .iter()
        .filter(|(_, s)| s.state == ServoStatus::STATE_FAULT)
        .map(|(t, s)| (*t, s.message.clone()))
        .collect();
    assert!(faults.is_empty(), "the unit faulted: {:?}", faults.first());
    let stats = std::fs::read_to_string(&stats).unwrap();
    assert!(
        (last - goal).norm() < 0.003,
        "python's trajectory goal {goal:?}, the tool is at {last:?}; bridge: {stats}"
    );
}

/// Send `payload` on `channel` as an LCM message, or as one raw datagram
/// when `channel` is empty.
fn send(socket: &mut LcmSocket, channel: &str, payload: &[u8]) {
    if channel.is_empty() {
        socket.link_mut().send(payload).unwrap();
    } else {
        socket.publish(channel, payload).unwrap();
    }
}

#[test]
fn bad_packets_on_every_channel_are_counted_and_change_nothing() {
    let dir = tmp("bad");
    let u = url(17973);
    let scene = floor_scene(&dir);
    let (arm_stats, bridge_stats) = (dir.join("arm.json"), dir.join("bridge.json"));
    let monitor = Monitor::new(&u);
    let mut arm =
        spawn("sim-arm", &["--lcm-url", &u, "--duration", "6", "--stats-json", arm_stats.to_str().unwrap()]);
    up(&monitor, "STANDOFF_STATUS");
    let mut br = bridge_run(&u, &scene, 5, &bridge_stats);
    up(&monitor, "STANDOFF_COMMAND");
    let before = monitor.now();
    let mut socket = LcmSocket::open(&LcmUrl::parse(&u).unwrap()).unwrap();
    let junk: &[u8] = b"\x00\x01not an lcm message at all";
    let teleop = TeleopCommand { enable: true, tool: [0.0, 0.0, -0.05, 0.0, 0.0, 0.0], ..Default::default() };
    let mut truncated = teleop.to_bytes();
    truncated.truncate(15);
    let mut nan_teleop = teleop.clone();
    nan_teleop.tool[2] = f64::NAN;
    let mut inf_teleop = teleop.clone();
    inf_teleop.arm_angle = f64::INFINITY;
    let wrong_type = ParameterState::default().to_bytes();
    let bad_status = |p: Vec<f64>| {
        ServoStatus { state: ServoStatus::STATE_SERVOING, position: p, ..Default::default() }.to_bytes()
    };
    let param = |set, d: f64, th: f64| {
        ParameterCommand {
            set,
            stand_off: d,
            detection_threshold: th,
            avoidance_enabled: false,
            ..Default::default()
        }
        .to_bytes()
    };
    let traj = |target: [f64; 7], speed| TrajectoryCommand { target, speed, ..Default::default() }.to_bytes();
    for _ in 0..2 {
        // Raw datagrams that are not LCM at all, and a fragment header lying about its size.
        send(&mut socket, "", junk);
        send(&mut socket, "", b"LC03\x00\x00\x00\x01\xff\xff\xff\xff\x00\x00\x00\x00\x00\x05\x00\x02");
        for ch in [
            "STANDOFF_STATUS",
            "STANDOFF_COMMAND",
            "STANDOFF_TELEOP",
            "STANDOFF_PARAMETER_COMMAND",
            "STANDOFF_TRAJECTORY",
        ] {
            send(&mut socket, ch, junk);
            send(&mut socket, ch, &wrong_type);
            send(&mut socket, ch, &truncated);
        }
        // Well-formed, with bad values.
        send(&mut socket, "STANDOFF_STATUS", &bad_status(vec![f64::NAN; 7]));
        send(&mut socket, "STANDOFF_STATUS", &bad_status(vec![9.0; 7]));
        send(&mut socket, "STANDOFF_STATUS", &bad_status(vec![0.0; 3]));
        send(&mut socket, "STANDOFF_TELEOP", &nan_teleop.to_bytes());
        send(&mut socket, "STANDOFF_TELEOP", &inf_teleop.to_bytes());
        send(
            &mut socket,
            "STANDOFF_PARAMETER_COMMAND",
            &param(ParameterCommand::SET_STAND_OFF, f64::NAN, 0.0),
        );
        send(&mut socket, "STANDOFF_PARAMETER_COMMAND", &param(ParameterCommand::SET_STAND_OFF, 2.0, 0.0));
        send(
            &mut socket,
            "STANDOFF_PARAMETER_COMMAND",
            &param(ParameterCommand::SET_THRESHOLD | ParameterCommand::SET_AVOIDANCE, 0.0, -1.0),
        );
        send(&mut socket, "STANDOFF_TRAJECTORY", &traj([f64::NAN; 7], 0.5));
        send(&mut socket, "STANDOFF_TRAJECTORY", &traj([0.0, 0.0, 9.0, 0.0, 0.0, 0.0, 0.0], 0.5));
        send(&mut socket, "STANDOFF_TRAJECTORY", &traj([0.0; 7], 7.0));
        // The reports' channels are the bridge's own outputs: junk there is someone else's noise.
        send(&mut socket, "STANDOFF_DETECTION", junk);
        sleep(0.3);
    }
    periods(&monitor, 600);
    let after = monitor.now();
    assert!(br.0.wait().unwrap().success());
    assert!(arm.0.wait().unwrap().success());
    let st = statuses(&monitor);
    let at = |t: f64| &st.iter().rev().find(|(ts, _)| *ts <= t).unwrap().1;
    let (a, b) = (at(before), at(after));
    let moved = a.position.iter().zip(&b.position).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(moved < 1e-4, "the arm moved {moved} rad under bad input");
    assert!(st.iter().all(|(_, s)| s.state != ServoStatus::STATE_FAULT), "the unit faulted");
    // The bridge refused the bad parameters: still avoiding, at d_r = 10 cm.
    let ps: Vec<ParameterState> =
        monitor.on("STANDOFF_PARAMETERS").iter().filter_map(|s| standoff_lcm::decode(&s.data).ok()).collect();
    let last = ps.last().unwrap();
    assert!(last.avoidance_enabled && last.stand_off == 0.1 && last.detection_threshold == 0.4, "{last:?}");
    assert!(ps.iter().any(|p| !p.accepted && p.reason.contains("stand-off")), "no refusal was explained");
    let j = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (arm, br) = (j(&arm_stats), j(&bridge_stats));
    eprintln!("sim-arm: {arm}\nbridge: {br}");
    let n = |v: &serde_json::Value, k: &str| v[k].as_u64().unwrap_or_else(|| panic!("{k} missing in {v}"));
    // Per round: 3 undecodable on each of the 5 channels, plus the bad
    // values. The test sends from a source of its own: the unit, locked onto
    // the bridge, drops its commands unread, and the bridge, locked onto the
    // unit, its statuses (`docs/safety.md`, trust model).
    assert!(n(&arm, "foreign_commands") >= 6, "{arm}");
    assert_eq!(n(&arm, "bad_messages"), 0, "{arm}");
    assert!(n(&arm, "bad_datagrams") >= 4, "{arm}");
    assert_eq!(n(&arm, "commands_refused"), 0, "{arm}");
    assert!(n(&br, "foreign_status") >= 2 * (3 + 3), "{br}");
    assert_eq!(n(&br, "bad_status"), 0, "{br}");
    assert!(n(&br, "bad_teleop") >= 2 * (3 + 2), "{br}");
    assert!(n(&br, "bad_parameters") >= 2 * 3, "{br}");
    assert!(n(&br, "parameters_refused") >= 2 * 3, "{br}");
    assert_eq!(n(&br, "parameters_applied"), 0, "{br}");
    assert!(n(&br, "bad_trajectory") >= 2 * 3, "{br}");
    assert!(n(&br, "trajectories_refused") >= 2 * 3, "{br}");
    assert_eq!(n(&br, "trajectories_accepted"), 0, "{br}");
    assert!(n(&br, "bad_datagrams") >= 4, "{br}");
}

#[test]
fn a_second_status_stream_is_a_fault_of_the_link_and_a_third_party_cannot_command_the_unit() {
    // While the bridge serves sim-arm, a forger on the same host publishes
    // READY statuses 0.3 rad off at 400 Hz (and a FAULT), and sends the
    // unit position commands 0.3 rad off. The bridge must answer neither
    // stream as a unit (it holds while the second stream lasts), the unit
    // must obey only its bridge, and the loop must servo again after.
    let dir = tmp("forged");
    let u = url(17981);
    let scene = floor_scene(&dir);
    let (arm_stats, bridge_stats) = (dir.join("arm.json"), dir.join("bridge.json"));
    let monitor = Monitor::new(&u);
    // Long enough for a loaded host; stopped by signal once the checks are in.
    let mut arm =
        spawn("sim-arm", &["--lcm-url", &u, "--duration", "60", "--stats-json", arm_stats.to_str().unwrap()]);
    let mut br = bridge_run(&u, &scene, 60, &bridge_stats);
    let servoing = |s: &[Seen]| {
        s.iter()
            .rev()
            .take(50)
            .filter_map(|m| standoff_lcm::decode::<ServoStatus>(&m.data).ok())
            .any(|st| st.state == ServoStatus::STATE_SERVOING)
    };
    assert!(monitor.wait_for("STANDOFF_STATUS", 10.0, servoing), "the loop never servoed");
    let genuine =
        |m: &Seen| standoff_lcm::decode::<ServoStatus>(&m.data).ok().filter(|s| s.message != "forged");
    let last = monitor.on("STANDOFF_STATUS").iter().rev().find_map(genuine).unwrap();
    let mut socket = LcmSocket::open(&LcmUrl::parse(&u).unwrap()).unwrap();
    let mut forged = last.clone();
    forged.state = ServoStatus::STATE_READY;
    forged.message = "forged".into();
    forged.position[0] += 0.3;
    let mut jump = ServoCommand {
        mode: ServoCommand::MODE_POSITION,
        position: forged.position.clone(),
        velocity: vec![0.0; 7],
        ..Default::default()
    };
    let t0 = monitor.now();
    for k in 0..200 {
        forged.sequence = last.sequence + 1 + k;
        if k == 100 {
            forged.state = ServoStatus::STATE_FAULT;
        }
        send(&mut socket, "STANDOFF_STATUS", &forged.to_bytes());
        jump.sequence = 1_000_000 + k;
        send(&mut socket, "STANDOFF_COMMAND", &jump.to_bytes());
        sleep(0.0025);
    }
    let t1 = monitor.now();
    // Servoing again after the second stream ends (the hold lasts 100 ms).
    let resumed = monitor.wait_for("STANDOFF_STATUS", 3.0, |s| {
        s.iter()
            .filter(|m| m.t > t1 + 0.1)
            .filter_map(genuine)
            .any(|st| st.state == ServoStatus::STATE_SERVOING)
    });
    assert!(resumed, "the loop did not servo again after the forgery");
    for p in [&mut br, &mut arm] {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(p.0.id() as i32, libc::SIGTERM) };
        assert!(p.0.wait().unwrap().success());
    }
    let st: Vec<(f64, ServoStatus)> =
        monitor.on("STANDOFF_STATUS").iter().filter_map(|m| genuine(m).map(|s| (m.t, s))).collect();
    assert!(st.iter().all(|(_, s)| s.state != ServoStatus::STATE_FAULT), "the unit faulted");
    let during: Vec<&ServoStatus> =
        st.iter().filter(|(t, _)| (t0..t1 + 0.1).contains(t)).map(|(_, s)| s).collect();
    let q0 = during.first().unwrap().position[0];
    let moved = during.iter().map(|s| (s.position[0] - q0).abs()).fold(0.0, f64::max);
    assert!(moved < 0.01, "joint 1 moved {moved} rad while forged statuses and commands came in");
    let j = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (arm, br) = (j(&arm_stats), j(&bridge_stats));
    eprintln!("sim-arm: {arm}\nbridge: {br}");
    let n = |v: &serde_json::Value, k: &str| v[k].as_u64().unwrap_or_else(|| panic!("{k} missing in {v}"));
    assert!(n(&br, "foreign_status") >= 150, "{br}");
    assert!(n(&arm, "foreign_commands") >= 150, "{arm}");
    assert_eq!(n(&arm, "commands_refused"), 0, "{arm}");
    assert_eq!(n(&br, "relocks"), 0, "{br}");
}

#[test]
fn the_keyboard_panel_in_a_terminal_moves_the_arm_and_changes_the_stand_off() {
    let dir = tmp("keys");
    let u = url(17974);
    let scene = floor_scene(&dir);
    let screen = dir.join("screen.txt");
    let monitor = Monitor::new(&u);
    let _arm = spawn("sim-arm", &["--lcm-url", &u, "--duration", "12"]);
    up(&monitor, "STANDOFF_STATUS");
    let _bridge =
        spawn("bridge", &["run", "--lcm-url", &u, "--scene", scene.to_str().unwrap(), "--duration", "11"]);
    up(&monitor, "STANDOFF_COMMAND");
    // Enable at 1.5 s, +y ('a', auto-repeating every 0.1 s) from 2.0 to 3.5 s, stop,
    // raise the stand-off by 1 cm, quit once the panel shows the bridge's answer
    // (on a loaded machine the answer may take longer than a fixed delay).
    let mut keys = vec!["1.5: ".to_owned()];
    keys.extend((0..15).map(|k| format!("{:.1}:a", 2.0 + 0.1 * k as f64)));
    keys.extend(["3.6:x", "4.0:]", "?:stand-off d_r 11.0 cm", "5.0:esc"].map(String::from));
    let (python, _) = python_lcm("lcm-gen-python-e2e");
    let out = Command::new(python)
        .arg(workspace().join("tests/py/keyboard_pty.py"))
        .arg(&screen)
        .arg(binary("hand-controller"))
        .args(["--", "--keyboard", "--lcm-url", &u, "--speed", "0.05", "--"])
        .args(&keys)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains("exit 0") && !said.contains("timed out"), "{said}");
    let st = statuses(&monitor);
    let at = |t: f64| tip(&st.iter().rev().find(|(ts, _)| *ts <= t).unwrap().1);
    // What the panel sent: +y at 5 cm/s while the key repeats (1.5 s, plus
    // up to the hold). On a loaded machine the keys, and the panel's sends,
    // come late or bunched, so the oracle is the motion the teleop messages
    // asked for: each rate held until the next message, at most the bridge's
    // 100 ms dead-man.
    let teleop: Vec<(f64, TeleopCommand)> = monitor
        .on("STANDOFF_TELEOP")
        .iter()
        .filter_map(|s| Some((s.t, standoff_lcm::decode(&s.data).ok()?)))
        .collect();
    let moving = |c: &TeleopCommand| c.enable && c.tool[1] != 0.0;
    let first_move = teleop.iter().find(|(_, c)| moving(c)).expect("the panel never sent a motion").0;
    let last_move = teleop.iter().rev().find(|(_, c)| moving(c)).unwrap().0;
    let asked: f64 = teleop
        .windows(2)
        .filter(|w| moving(&w[0].1))
        .map(|w| w[0].1.tool[1] * (w[1].0 - w[0].0).min(0.1))
        .sum();
    let (a, b) = (at(first_move - 0.02), at(last_move + 0.5));
    let d = b - a;
    eprintln!("keyboard moved the tool by {d:?}; the teleop asked for {asked:.4} m along y");
    assert!((0.03..0.11).contains(&asked), "the keys asked for {asked:.4} m along y (7.5–10 cm planned)");
    // Statuses the bridge skips are made up; a host stall beyond 20 ms is
    // not (no catch-up lurch), so on a loaded machine the arm may fall a
    // little short of what was asked, and never go beyond it.
    assert!(
        (0.85 * asked - 0.002..0.05 * asked + asked + 0.002).contains(&d.y),
        "moved {:.4} m along y, asked {asked:.4}",
        d.y
    );
    assert!(d.x.abs() < 0.005 && d.z.abs() < 0.005, "moved off-axis: {d:?}");
    let ps: Vec<ParameterState> =
        monitor.on("STANDOFF_PARAMETERS").iter().filter_map(|s| standoff_lcm::decode(&s.data).ok()).collect();
    assert!(
        ps.iter().any(|p| p.command_sequence == 1 && p.accepted && (p.stand_off - 0.11).abs() < 1e-12),
        "{:?}",
        ps.last()
    );
    // What the operator saw (pyte's screens, in order).
    let text = std::fs::read_to_string(&screen).unwrap();
    let screens: Vec<&str> = text.split('\u{c}').collect();
    let first = |needle: &str| screens.iter().position(|s| s.contains(needle));
    let old = first("stand-off d_r 10.0 cm").expect("the panel never showed the scene's stand-off");
    let new = first("stand-off d_r 11.0 cm").expect("the panel never showed the new stand-off");
    assert!(old < new);
    assert!(first("WITHIN THRESHOLD").is_some(), "no yellow light: the floor is within 40 cm");
    assert!(
        first("nearest: tool ↔ floor_box").is_some() || first("nearest: forearm ↔ floor_box").is_some(),
        "nearest pair not shown"
    );
    assert!(
        first("dead-man ENABLED").is_some() && first("motion +y").is_some(),
        "the teleop state was not shown"
    );
    // Quitting released the dead-man.
    let last_teleop: TeleopCommand =
        standoff_lcm::decode(&monitor.on("STANDOFF_TELEOP").last().unwrap().data).unwrap();
    assert!(!last_teleop.enable);
}

/// Run scenario `name` in process and through the real loop (sim-arm,
/// bridge run and hand-controller as processes over UDP on `port`): the
/// same verdict, and `object`'s clearances on and off within 1 cm.
fn real_loop_matches_in_process(name: &str, object: &str, port: u16) {
    let dir = tmp(&format!("scenario-rt-{name}"));
    let run = |realtime: bool| -> serde_json::Value {
        let mut c = Command::new(binary("bridge"));
        c.args(["scenario", name, "--json", "--no-plots", "--out"]).arg(&dir);
        if realtime {
            c.args(["--realtime", "--lcm-url", &url(port)]);
        }
        let out = c.output().unwrap();
        assert!(out.status.code().is_some_and(|c| c <= 1), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let (sim, real) = (run(false), run(true));
    assert_eq!(sim["pass"], true);
    assert_eq!(real["pass"], sim["pass"], "{name}: verdicts differ: {real}");
    let clear = |v: &serde_json::Value, k: &str| {
        v["objects"].as_array().unwrap().iter().find(|o| o["object"] == object).unwrap()[k].as_f64().unwrap()
    };
    for k in ["min_clearance_on_m", "min_clearance_off_m"] {
        let (a, b) = (clear(&sim, k), clear(&real, k));
        println!("{name} {k}: in process {a:.5} m, real loop {b:.5} m");
        assert!((a - b).abs() < 0.01, "{name} {k}: in process {a}, real loop {b}");
    }
}

#[test]
fn a_scenario_run_through_the_real_loop_gives_the_in_process_verdict() {
    // Exp. 5: its verdict needs the planned reference (a bridge that
    // nullified the teleop would keep the clearance without the detour the
    // file asks for).
    real_loop_matches_in_process("exp5", "arm0/links", 17975);
}

#[test]
fn the_wrist_scenario_through_the_real_loop_gives_the_in_process_verdict() {
    // Exp. 2: two zones share the edge; under the paper's zone rule this
    // one cycled and its real-loop verdict depended on the cycle's phase.
    real_loop_matches_in_process("exp2", "box_edge", 17977);
}

#[test]
fn the_simulations_without_an_arm_are_refused_alone_and_skipped_by_all_in_real_time() {
    let dir = tmp("scenario-rt-sims");
    let out = Command::new(binary("bridge"))
        .args(["scenario", "sim1", "--realtime", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("sim1: no arm"), "{err}");
    // `all`: the three simulations are skipped with a note, then the first arm
    // scenario meets the (deliberately) bad URL, before any process starts.
    let out = Command::new(binary("bridge"))
        .args(["scenario", "all", "--realtime", "--lcm-url", "udpm://no-group:1?ttl=0", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    for n in ["sim1", "sim2", "sim3"] {
        assert!(err.contains(&format!("{n}: no arm")) && err.contains("skipped"), "{err}");
    }
    assert!(err.contains("exp1") && err.contains("LCM URL"), "{err}");
}

#[test]
fn teleoperation_diagonally_into_a_surface_slides_along_it_at_the_stand_off() {
    // Down and along +x at 45° onto the floor box (30 cm under the tool):
    // the downward part stops at d_r = 10 cm, the +x part goes on.
    let dir = tmp("slide");
    let u = url(17976);
    let scene = floor_scene(&dir);
    let script = dir.join("diagonal.toml");
    let v = 0.05 / std::f64::consts::SQRT_2;
    std::fs::write(
        &script,
        format!("[[segment]]\nrate = [{v}, 0.0, {}, 0.0, 0.0, 0.0, 0.0]\nduration = 8.0\n", -v),
    )
    .unwrap();
    let monitor = Monitor::new(&u);
    let _arm = spawn("sim-arm", &["--lcm-url", &u, "--duration", "11"]);
    up(&monitor, "STANDOFF_STATUS");
    let _bridge =
        spawn("bridge", &["run", "--lcm-url", &u, "--scene", scene.to_str().unwrap(), "--duration", "10"]);
    up(&monitor, "STANDOFF_COMMAND");
    let t0 = monitor.now();
    let out = Command::new(binary("hand-controller"))
        .args(["--lcm-url", &u, "--script", script.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());
    periods(&monitor, 200);
    let st = statuses(&monitor);
    let start = tip(&st.iter().find(|(t, _)| *t >= t0).unwrap().1);
    let end = tip(&st.last().unwrap().1);
    let dets: Vec<standoff_lcm::types::DetectionReport> =
        monitor.on("STANDOFF_DETECTION").iter().filter_map(|s| standoff_lcm::decode(&s.data).ok()).collect();
    let least = dets
        .iter()
        .flat_map(|d| d.within.iter().filter(|p| p.object == "floor_box").map(|p| p.distance))
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "slid {:.3} m along x, went down {:.3} m; least clearance {least:.4} m",
        end.x - start.x,
        start.z - end.z
    );
    assert!(least > 0.09, "clearance {least} m (d_r 0.10)");
    // 8 s at 3.5 cm/s: 28 cm asked along x and down; x mostly done, down stopped at ~20 cm.
    assert!(end.x - start.x > 0.22, "slid only {:.3} m along x", end.x - start.x);
    assert!(
        start.z - end.z < 0.215,
        "went {:.3} m down (30 cm to the box, 10 cm stand-off)",
        start.z - end.z
    );
}
