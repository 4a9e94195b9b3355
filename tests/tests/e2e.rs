//! End to end: the three real binaries as processes over real multicast
//! on loopback, each test on its own port.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use controller::model::ArmModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use standoff_lcm::types::ServoStatus;
use standoff_tests::{Monitor, Proc, binary, floor_scene as scene, spawn, tmp};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn script(dir: &Path, secs: f64) -> PathBuf {
    let p = dir.join("down.toml");
    std::fs::write(
        &p,
        format!("[[segment]]\nrate = [0.0, 0.0, -0.05, 0.0, 0.0, 0.0, 0.0]\nduration = {secs}\n"),
    )
    .unwrap();
    p
}

/// One run: returns the bridge's stats JSON.
fn run(port: u16, mode: Mode) -> serde_json::Value {
    let dir = tmp(&format!("wall{port}"));
    let url = format!("udpm://239.255.76.67:{port}?ttl=0");
    let scene = scene(&dir);
    let stats = dir.join("stats.json");
    let _arm = spawn("sim-arm", &["--lcm-url", &url, "--duration", "10"]);
    assert!(standoff_tests::wait_for_channel(&url, "STANDOFF_STATUS", 10.0), "the unit never reported");
    let mut bridge_args = vec![
        "run",
        "--lcm-url",
        &url,
        "--scene",
        scene.to_str().unwrap(),
        "--duration",
        "8.5",
        "--stats-json",
        stats.to_str().unwrap(),
    ];
    match mode {
        Mode::On => {}
        Mode::Off => bridge_args.extend(["--no-avoidance", "--no-guard"]),
        Mode::GuardOnly => bridge_args.push("--no-avoidance"),
    }
    let mut bridge = spawn("bridge", &bridge_args);
    assert!(standoff_tests::wait_for_channel(&url, "STANDOFF_COMMAND", 10.0), "the bridge never commanded");
    let script = script(&dir, 7.0);
    let hc = Command::new(binary("hand-controller"))
        .args(["--lcm-url", &url, "--script", script.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(hc.status.success());
    let ok = bridge.0.wait().unwrap();
    assert!(ok.success());
    serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap()
}

/// Avoidance and the hard guard: both on, both off, the guard alone.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    On,
    Off,
    GuardOnly,
}

#[test]
fn teleoperation_onto_a_surface_stops_at_the_stand_off_and_penetrates_without_avoidance() {
    let on = run(17961, Mode::On);
    let off = run(17962, Mode::Off);
    let c_on = on["min_clearance_m"].as_f64().unwrap();
    let c_off = off["min_clearance_m"].as_f64().unwrap();
    eprintln!(
        "min clearance: {c_on:.4} m with avoidance, {c_off:.4} m without; cycles {} / {}",
        on["cycles"], off["cycles"]
    );
    assert!(c_on > 0.09, "with avoidance: {c_on}");
    assert!(c_off < 0.0, "without avoidance the same commands go in: {c_off}");
    assert!(on["cycles"].as_u64().unwrap() > 2500, "{on}");
    assert_eq!(on["bad_status"], 0);
    assert_eq!(on["guard_cycles"], 0, "with avoidance the guard never acts: {on}");
}

#[test]
fn without_avoidance_the_hard_guard_alone_stops_the_push_at_the_floor() {
    // Avoidance off, the guard on (its default floor: half the 10 cm
    // stand-off): the same push ends at the floor, not in the surface.
    let g = run(17963, Mode::GuardOnly);
    let c = g["min_clearance_m"].as_f64().unwrap();
    eprintln!("guard alone: min clearance {c:.4} m, guard cut {} cycles", g["guard_cycles"]);
    assert!(c > 0.05 - 0.002 && c < 0.07, "clearance {c}");
    assert!(g["guard_cycles"].as_u64().unwrap() > 0, "{g}");
}

#[test]
fn killing_the_hand_controller_stops_the_motion() {
    let dir = tmp("kill");
    let url = "udpm://239.255.76.67:17965?ttl=0";
    let _arm = spawn("sim-arm", &["--lcm-url", url, "--duration", "8"]);
    assert!(standoff_tests::wait_for_channel(url, "STANDOFF_STATUS", 10.0), "the unit never reported");
    let _bridge = spawn("bridge", &["run", "--lcm-url", url, "--duration", "7.5"]);
    assert!(standoff_tests::wait_for_channel(url, "STANDOFF_COMMAND", 10.0), "the bridge never commanded");
    let script = script(&dir, 10.0);
    let monitor = Monitor::new(url);
    let mut hc = spawn("hand-controller", &["--lcm-url", url, "--script", script.to_str().unwrap()]);
    let model = ArmModel::load("rrc-k1207i").unwrap();
    let base = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.9),
        UnitQuaternion::from_euler_angles(0.0, -std::f64::consts::FRAC_PI_2, 0.0),
    );
    let tips = |seen: &[standoff_tests::Seen]| -> Vec<(f64, controller::Vec3)> {
        seen.iter()
            .filter_map(|m| standoff_lcm::decode::<ServoStatus>(&m.data).ok().map(|s| (m.t, s)))
            .filter(|(_, s)| s.position.len() == 7)
            .map(|(t, s)| {
                let q = controller::JointVector::from_iterator(s.position.iter().copied());
                (t, controller::kinematics::forward(&model, &base, &q).t)
            })
            .collect()
    };
    // How far the tip went over the `window` s before the last status.
    let moved = |seen: &[standoff_tests::Seen], window: f64| {
        let t = tips(seen);
        let Some(&(t1, p1)) = t.last() else { return 0.0 };
        t.iter().find(|(t0, _)| *t0 >= t1 - window).map_or(0.0, |(_, p0)| (p1 - p0).norm())
    };
    assert!(
        monitor.wait_for("STANDOFF_STATUS", 10.0, |s| moved(s, 0.2) > 0.005),
        "the arm should be moving under teleop"
    );
    let _ = hc.0.kill();
    let killed = monitor.now();
    // Still: 0.7 s of statuses, from 0.3 s after the kill on, within 1 mm
    // (the teleop timeout is 0.1 s). Without it the push goes on at 5 cm/s.
    let still = |s: &[standoff_tests::Seen]| {
        let t: Vec<_> = tips(s).into_iter().filter(|(t, _)| *t >= killed + 0.3).collect();
        let (Some(first), Some(last)) = (t.first(), t.last()) else { return false };
        last.0 - first.0 >= 0.7 && t.iter().all(|(_, p)| (p - first.1).norm() < 0.001)
    };
    assert!(
        monitor.wait_for("STANDOFF_STATUS", 3.0, still),
        "still moving {:.4} m over the last 0.7 s, {:.1} s after the hand controller died",
        moved(&monitor.on("STANDOFF_STATUS"), 0.7),
        monitor.now() - killed
    );
}

/// `bridge demo` at 10 cm/s for 13 s on `port` with `extra` options: its
/// output and its `--stats-json`.
fn demo(tag: &str, port: u16, extra: &[&str]) -> (String, serde_json::Value) {
    let stats = tmp(tag).join("demo.json");
    let url = format!("udpm://239.255.76.67:{port}?ttl=0");
    let out = Command::new(binary("bridge"))
        .args(["demo", "--lcm-url", &url, "--speed", "0.1", "--duration", "13", "--stats-json"])
        .arg(&stats)
        .args(extra)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    (String::from_utf8_lossy(&out.stdout).into_owned(), v)
}

#[test]
fn the_demo_runs_the_diamond_and_keeps_the_window_clearance() {
    let (text, v) = demo("demo", 17964, &[]);
    assert!(text.contains("avoiding"), "the diamond never reached the sides' stand-off:\n{text}");
    let window = v["min_clearance_m"]["window"].as_f64().unwrap();
    assert!(window > 0.085, "window clearance {window} (stand-off 0.10)");
    // The report's intrusion is e = d_r − d_m with rrc-lab's d_r = 10 cm.
    let intrusion = v["max_intrusion_m"]["window"].as_f64().unwrap();
    assert!((intrusion - (0.10 - window)).abs() < 1e-9, "intrusion {intrusion} against clearance {window}");
    assert!(text.contains("largest intrusion"), "{text}");
    assert!(v["cycles"].as_u64().unwrap() > 3000, "{v}");
    for k in ["compute_us", "response_us", "period_us"] {
        assert!(v[k]["p50"].as_f64().unwrap() > 0.0, "{k}");
    }
}

/// `bridge demo --arm FILE`: a model file of one's own (here the iiwa's
/// URDF, read by our URDF loader) takes the place of the first arm of the
/// shipped scene whose arm's reach is nearest its own (iiwa-table), and the
/// demo keeps the window's stand-off with it; a file that is not a model is
/// refused before anything starts.
#[test]
fn the_demo_takes_an_arm_model_file() {
    let urdf = standoff_tests::workspace().join("arms/iiwa14.urdf");
    let (text, v) = demo("demo-urdf", 17967, &["--arm", urdf.to_str().unwrap()]);
    assert!(text.contains("in place of iiwa-table's first arm"), "{text}");
    assert!(text.contains("(iiwa14-urdf)"), "{text}");
    let window = v["min_clearance_m"]["window"].as_f64().unwrap();
    assert!(window > 0.095, "window clearance {window} (stand-off 0.10)");
    assert_eq!(v["guard_cycles"].as_u64(), Some(0), "{v}");
    let bad = tmp("demo-urdf").join("not-a-model.toml");
    std::fs::write(&bad, "name = \"x\"\n").unwrap();
    let out = Command::new(binary("bridge")).args(["demo", "--arm"]).arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("not-a-model.toml"), "{err}");
    assert!(!err.contains("standoff demo:"), "the demo started: {err}");
}

/// The progress lines of `bridge demo`: (reference y, z, achieved y, z) in cm.
fn demo_progress(text: &str) -> Vec<[f64; 4]> {
    text.lines()
        .filter_map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            // `t 0.1 of 34 s reference y … z … cm achieved y … z … cm …`
            if w.first() != Some(&"t") || w.get(5) != Some(&"reference") || w.get(11) != Some(&"achieved") {
                return None;
            }
            let f = |i: usize| w.get(i).and_then(|x| x.parse::<f64>().ok());
            Some([f(7)?, f(9)?, f(13)?, f(15)?])
        })
        .collect()
}

#[test]
fn without_avoidance_the_demo_tracks_the_diamond_into_the_stand_off() {
    // The demo's claim: with avoidance off the same commands come within
    // about 1 cm of the window's sides, and nothing but the obstacles makes
    // the tool leave its reference (the start pose must not sit on joint
    // limits: it once missed the left peak by 4 cm).
    let (text, v) = demo("demo-off", 17978, &["--no-avoidance", "--no-guard"]);
    let progress = demo_progress(&text);
    assert!(progress.len() > 15, "too few progress lines:\n{text}");
    let worst = progress.iter().map(|p| (p[0] - p[2]).abs().max((p[1] - p[3]).abs())).fold(0.0, f64::max);
    // 10 cm/s with the unit's servo lag: about 0.7 cm here; a host stall of
    // the bridge adds up to 20 ms of reference motion (TELEOP_CATCH_UP).
    assert!(worst < 2.0, "achieved left the reference by {worst} cm with nothing in the way:\n{text}");
    let ys: Vec<f64> = progress.iter().map(|p| p[0]).collect();
    let span = ys.iter().cloned().fold(f64::MIN, f64::max) - ys.iter().cloned().fold(f64::MAX, f64::min);
    assert!(span > 30.0, "the diamond spans only {span} cm in y:\n{text}");
    let window = v["min_clearance_m"]["window"].as_f64().unwrap();
    // 0.7-0.85 cm here; teleop lost to a loaded host shrinks the diamond a little.
    assert!((0.0..0.04).contains(&window), "window clearance {window} without avoidance (expected 0..4 cm)");
    let intrusion = v["max_intrusion_m"]["window"].as_f64().unwrap();
    assert!((intrusion - (0.10 - window)).abs() < 1e-9, "intrusion {intrusion} against clearance {window}");
}

#[test]
fn a_second_arm_swept_by_its_own_unit_moves_in_the_bridges_detection() {
    // arm1 of rrc-lab sweeps joint 2 (its shoulder pitch) ±0.6 rad every 6 s on
    // its own channels; the bridge follows it, and arm0's distance to it
    // changes with arm1's joint, not merely over time. The test watches until
    // arm1's own statuses show the sweep's both ends (a loaded host can start
    // the processes late or stall the unit, whose time is the periods served).
    let dir = tmp("follow");
    let url = "udpm://239.255.76.67:17966?ttl=0";
    let stats = dir.join("s.json");
    let q1 = "0,0,0,0.349,0,0.349,0"; // rrc-lab's arm1 pose (deg 0,0,0,20,0,20,0)
    let monitor = Monitor::new(url);
    let _arm0 = spawn("sim-arm", &["--lcm-url", url, "--duration", "30"]);
    let _arm1 = spawn(
        "sim-arm",
        &[
            "--lcm-url",
            url,
            "--duration",
            "30",
            "--q0",
            q1,
            "--sweep",
            "2:0.6:6",
            "--status-channel",
            "ARM1_STATUS",
            "--command-channel",
            "ARM1_COMMAND",
        ],
    );
    assert!(standoff_tests::wait_for_channel(url, "ARM1_STATUS", 10.0), "the unit never reported");
    let bridge = Command::new(binary("bridge"))
        .args([
            "run",
            "--lcm-url",
            url,
            "--follow",
            "arm1=ARM1_STATUS",
            "--threshold",
            "2.0",
            "--duration",
            "28",
            "--stats-json",
            stats.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let _b = Proc(bridge);
    // arm1's joint 2 as its unit reports it, and the bridge's distance to
    // arm1 with the joint 2 of the latest arm1 status seen before the report.
    let joint2 = |m: &Monitor| -> Vec<(f64, f64)> {
        m.on("ARM1_STATUS")
            .iter()
            .filter_map(|s| {
                let st: ServoStatus = standoff_lcm::decode(&s.data).ok()?;
                Some((s.t, *st.position.get(1)?))
            })
            .collect()
    };
    let deadline = Instant::now() + Duration::from_secs(25);
    let (mut first_report, mut swept) = (None, false);
    while Instant::now() < deadline && !swept {
        std::thread::sleep(Duration::from_millis(200));
        first_report = first_report.or_else(|| monitor.on("STANDOFF_DETECTION").first().map(|s| s.t));
        if let Some(t0) = first_report {
            let q: Vec<f64> = joint2(&monitor).into_iter().filter(|(t, _)| *t > t0).map(|(_, q)| q).collect();
            swept = q.iter().any(|&q| q > 0.5) && q.iter().any(|&q| q < -0.5);
        }
    }
    let q2 = joint2(&monitor);
    let pairs: Vec<(f64, f64)> = monitor
        .on("STANDOFF_DETECTION")
        .iter()
        .filter_map(|s| {
            let d: standoff_lcm::types::DetectionReport = standoff_lcm::decode(&s.data).ok()?;
            let p = d.within.iter().find(|p| p.object == "arm1/links")?;
            let q = q2.iter().rev().find(|(t, _)| *t <= s.t)?.1;
            Some((q, p.distance))
        })
        .collect();
    assert!(
        swept,
        "arm1's sweep not seen end to end while the bridge reported: {} reports, {} arm1 statuses",
        pairs.len(),
        q2.len()
    );
    assert!(pairs.len() > 20, "arm1 seen {} times", pairs.len());
    let (lo, hi) = pairs.iter().fold((f64::MAX, f64::MIN), |(a, b), (_, d)| (a.min(*d), b.max(*d)));
    assert!(hi - lo > 0.1, "arm1's distance barely changed over its sweep: {lo:.3}..{hi:.3} m");
    // The distance is a function of arm1's joint: reports at the same joint
    // angle (within 0.05 rad) agree, whenever in the sweep they came.
    let mut worst: f64 = 0.0;
    for (i, a) in pairs.iter().enumerate() {
        for b in &pairs[i + 1..] {
            if (a.0 - b.0).abs() < 0.05 {
                worst = worst.max((a.1 - b.1).abs());
            }
        }
    }
    println!(
        "arm1 distance {lo:.3}..{hi:.3} m over {} reports; same joint, worst spread {worst:.4} m",
        pairs.len()
    );
    assert!(
        worst < 0.04,
        "reports at the same arm1 joint 2 differ by {worst:.3} m (the bridge does not follow arm1)"
    );
}
