//! `bridge kin` as a user runs it: the real binary, its JSON and exit codes.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is a failed test

use serde_json::Value;
mod common;

use common::bridge;

fn json(args: &[&str]) -> (i32, Value) {
    let (code, out, err) = bridge(args);
    let v = serde_json::from_str(&out).unwrap_or_else(|e| panic!("not JSON ({e}): {out}\n{err}"));
    (code, v)
}

fn vec3(v: &Value) -> [f64; 3] {
    let a: Vec<f64> = serde_json::from_value(v.clone()).unwrap();
    [a[0], a[1], a[2]]
}

#[test]
fn forward_kinematics_json_has_the_documented_keys_and_geometry() {
    let (code, v) = json(&["kin", "--arm", "iiwa14", "--q", "0,0.3,0,-1.2,0,0.9,0", "--json"]);
    assert_eq!(code, 0);
    for key in ["S", "E", "W", "T", "R", "rpy", "phi", "q", "residual", "singular"] {
        assert!(v.get(key).is_some(), "missing key {key}: {v}");
    }
    // Independent check by hand: the iiwa's S is d1 = 0.36 m up, and with
    // q2 = 0.3 and q1 = q3 = 0 the elbow lies d3 = 0.42 m from S, tilted 0.3 rad toward +x.
    let s = vec3(&v["S"]);
    let e = vec3(&v["E"]);
    assert!((s[2] - 0.36).abs() < 1e-12);
    assert!((e[0] - 0.42 * 0.3f64.sin()).abs() < 1e-12);
    assert!((e[2] - (0.36 + 0.42 * 0.3f64.cos())).abs() < 1e-12);
    // The whole arm lies in the x-z plane, so the elbow is in the reference plane: φ = 0 (or π).
    let phi = v["phi"].as_f64().unwrap();
    assert!(phi.abs() < 1e-9 || (phi.abs() - std::f64::consts::PI).abs() < 1e-9, "{phi}");
    assert!(v["residual"].is_null());
}

#[test]
fn configuration_control_round_trips_through_the_cli() {
    let (_, fk) = json(&["kin", "--arm", "panda", "--q", "0.2,-0.5,0.1,-2.0,0.3,1.8,0.5", "--json"]);
    let t = vec3(&fk["T"]);
    let rpy = vec3(&fk["rpy"]);
    let phi = fk["phi"].as_f64().unwrap();
    let pose = format!("{},{},{},{},{},{}", t[0], t[1], t[2], rpy[0], rpy[1], rpy[2]);
    let phi_s = phi.to_string();
    let (code, ik) = json(&["kin", "--arm", "panda", "--pose", &pose, "--phi", &phi_s, "--json"]);
    assert_eq!(code, 0, "{ik}");
    assert!(ik["residual"].as_f64().unwrap() < 1e-6);
    let t2 = vec3(&ik["T"]);
    for i in 0..3 {
        assert!((t[i] - t2[i]).abs() < 1e-6);
    }
    assert!((ik["phi"].as_f64().unwrap() - phi).abs() < 1e-6);
}

#[test]
fn an_unreachable_target_says_so_with_a_nonzero_exit_and_the_best_q() {
    // 5 m away: beyond any shipped arm's reach.
    let (code, out, err) =
        bridge(&["kin", "--arm", "iiwa14", "--pose", "5,0,0.5,0,0,0", "--phi", "0", "--json"]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains("unreachable"), "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["reached"], Value::Bool(false));
    assert_eq!(v["q"].as_array().unwrap().len(), 7);
}

#[test]
fn singular_configurations_are_flagged() {
    // iiwa straight up: S–W ∥ v, elbow straight, axes 1 ∥ 3 and 5 ∥ 7.
    let (code, v) = json(&["kin", "--arm", "iiwa14", "--q", "0,0,0,0,0,0,0", "--json"]);
    assert_eq!(code, 0);
    let flags: Vec<String> = serde_json::from_value(v["singular"].clone()).unwrap();
    for f in ["arm_angle_reference", "elbow_straight", "shoulder", "wrist"] {
        assert!(flags.iter().any(|x| x == f), "{f} not in {flags:?}");
    }
    assert!(v["phi"].is_null());
}

#[test]
fn bad_input_gets_a_clear_message_and_exit_code_2() {
    for (args, needle) in [
        (vec!["kin", "--arm", "iiwa14", "--q", "0,0,0"], "expected 7"),
        (vec!["kin", "--arm", "iiwa14", "--q", "0,0,0,0,0,0,nan"], "not finite"),
        (vec!["kin", "--arm", "iiwa14", "--q", "0,3,0,0,0,0,0"], "joint 2"),
        (vec!["kin", "--arm", "ur5", "--q", "0,0,0,0,0,0,0"], "unknown arm model"),
        (vec!["kin", "--arm", "/no/such/arm.toml", "--q", "0,0,0,0,0,0,0"], "cannot read"),
        (vec!["kin", "--arm", "iiwa14", "--pose", "0,0,1,0,0,0"], "--phi"),
    ] {
        let (code, out, err) = bridge(&args);
        assert_eq!(code, 2, "{args:?}: {out}{err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn bridge_run_refuses_unsafe_or_impossible_settings_before_it_starts() {
    let long = "X".repeat(60);
    for (args, needle) in [
        (vec!["run", "--duration", "1e300"], "--duration"),
        (vec!["run", "--duration", "1e19"], "--duration"),
        (vec!["run", "--stand-off", "0"], "--stand-off"),
        (vec!["run", "--stand-off", "0.015"], "floor"),
        (vec!["run", "--min-floor", "0.005"], "minimum floor"),
        (vec!["run", "--floor-fraction", "1.5"], "floor fraction"),
        (vec!["run", "--report-prefix", long.as_str()], "63 bytes"),
        (vec!["run", "--allow-from", "10.0.0.0/40"], "--allow-from"),
        (vec!["demo", "--duration", "1e300"], "--duration"),
        (vec!["run", "--ki", "80"], "Popov"),
        (vec!["run", "--max-tool-speed", "NaN"], "tool speed limit"),
        (vec!["run", "--max-tool-turn-rate", "0"], "turn-rate limit"),
        (vec!["run", "--max-arm-angle-rate", "1e300"], "arm-angle rate limit"),
        (vec!["run", "--leash=-0.1"], "leash"),
        (vec!["run", "--unit", "franka"], "known are standoff, drake-iiwa"),
    ] {
        let (code, out, err) = bridge(&args);
        assert_eq!(code, 2, "{args:?}: {out}{err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn kin_help_explains_every_option() {
    let (code, out, _) = bridge(&["kin", "--help"]);
    assert_eq!(code, 0);
    for opt in ["--arm", "--q", "--pose", "--phi", "--start", "--v", "--iterations", "--json"] {
        assert!(out.contains(opt), "{opt} missing from help");
    }
}

#[test]
fn a_urdf_arm_is_taken_where_a_model_is_and_matches_its_toml() {
    // arms/iiwa14.urdf is the DH chain of arms/iiwa14.toml written as URDF
    // (its radii and home beside it, arms/iiwa14.standoff.toml).
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../arms/iiwa14.urdf");
    for q in ["0.1,0.2,0.3,-0.4,0.5,0.6,0.7", "-2.5,1.9,-0.3,2.0,2.8,-1.5,3.0"] {
        let (c1, a) = json(&["kin", "--arm", urdf, "--q", q, "--json"]);
        let (c2, b) = json(&["kin", "--arm", "iiwa14", "--q", q, "--json"]);
        assert_eq!((c1, c2), (0, 0));
        for key in ["S", "E", "W", "T"] {
            let (x, y) = (vec3(&a[key]), vec3(&b[key]));
            let d = (0..3).map(|i| (x[i] - y[i]).powi(2)).sum::<f64>().sqrt();
            assert!(d < 1e-9, "{key} at {q}: {x:?} vs {y:?}");
        }
    }
    // Configuration control runs on it too: back to a pose it showed.
    let (_, a) = json(&["kin", "--arm", urdf, "--q", "0.1,0.2,0.3,-0.4,0.5,0.6,0.7", "--json"]);
    let (t, r) = (vec3(&a["T"]), vec3(&a["rpy"]));
    let pose = format!("{},{},{},{},{},{}", t[0], t[1], t[2], r[0], r[1], r[2]);
    let phi = a["phi"].as_f64().unwrap().to_string();
    let (code, v) = json(&["kin", "--arm", urdf, "--pose", &pose, "--phi", &phi, "--json"]);
    assert_eq!(code, 0, "{v}");
    assert!(v["residual"].as_f64().unwrap() < 1e-6, "{v}");
    // A URDF that is not an arm says why and where.
    let dir = std::env::temp_dir().join(format!("standoff-kin-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("two.urdf");
    std::fs::write(
        &bad,
        r#"<robot name="two"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>"#,
    )
    .unwrap();
    let (code, _, err) = bridge(&["kin", "--arm", bad.to_str().unwrap(), "--q", "0,0,0,0,0,0,0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("two.urdf") && err.contains("(the most is 1): not a 7-DOF arm"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn model_prints_what_was_loaded_from_a_toml_or_a_urdf() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../arms/iiwa14.urdf");
    let (c1, u) = json(&["kin", "--arm", urdf, "--model", "--json"]);
    let (c2, t) = json(&["kin", "--arm", "iiwa14", "--model", "--json"]);
    assert_eq!((c1, c2), (0, 0));
    // The radii and home given beside the URDF, its limits equal the TOML's.
    assert_eq!(u["radii"]["forearm"], 0.07);
    assert_eq!(u["name"], "iiwa14-urdf");
    for k in ["q_min", "q_max", "v_max", "home"] {
        let (a, b): (Vec<f64>, Vec<f64>) =
            (serde_json::from_value(u[k].clone()).unwrap(), serde_json::from_value(t[k].clone()).unwrap());
        assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9), "{k}: {a:?} vs {b:?}");
    }
    assert!(u["source"].as_str().unwrap().contains("radii given in"), "{u}");
    // Text: degrees and centimetres.
    let (code, out, _) = bridge(&["kin", "--arm", "iiwa14", "--model"]);
    assert_eq!(code, 0);
    assert!(out.contains("radii: upper arm 7.5 cm, forearm 7.0 cm, tool link 6.0 cm"), "{out}");
    assert!(out.contains("    4   -120.0     120.0          75.0      -70.0"), "{out}");
}

/// `--deg` reads every angle in degrees: the same pose as in radians; a
/// pose whose angles exceed a turn without it is refused with the hint.
#[test]
fn deg_reads_angles_in_degrees_and_degrees_without_it_are_refused() {
    let (_, rad) = json(&["kin", "--arm", "iiwa14", "--q", "0,0.3,0,-1.2,0,0.9,0", "--json"]);
    let deg: Vec<String> =
        [0.0f64, 0.3, 0.0, -1.2, 0.0, 0.9, 0.0].iter().map(|x| x.to_degrees().to_string()).collect();
    let (code, d) = json(&["kin", "--arm", "iiwa14", "--deg", "--q", &deg.join(","), "--json"]);
    assert_eq!(code, 0);
    for key in ["E", "W", "T"] {
        let (a, b) = (vec3(&rad[key]), vec3(&d[key]));
        assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-12), "{key}: {a:?} vs {b:?}");
    }
    // A reachable pose by --deg, the same solved in radians.
    let t = vec3(&rad["T"]);
    let rpy: Vec<f64> = serde_json::from_value(rad["rpy"].clone()).unwrap();
    let phi = rad["phi"].as_f64().unwrap();
    // The pose with its angles scaled by `k` (1: radians; 180/π: degrees).
    let pose = |k: f64| {
        let angles: Vec<String> = rpy.iter().map(|a| (a * k).to_string()).collect();
        format!("{},{},{},{}", t[0], t[1], t[2], angles.join(","))
    };
    let (pose_rad, pose_deg) = (pose(1.0), pose(180.0 / std::f64::consts::PI));
    let (c1, a) = json(&["kin", "--arm", "iiwa14", "--pose", &pose_rad, "--phi", &phi.to_string(), "--json"]);
    let (c2, b) = json(&[
        "kin",
        "--arm",
        "iiwa14",
        "--deg",
        "--pose",
        &pose_deg,
        "--phi",
        &phi.to_degrees().to_string(),
        "--json",
    ]);
    assert_eq!((c1, c2), (0, 0));
    let (qa, qb): (Vec<f64>, Vec<f64>) =
        (serde_json::from_value(a["q"].clone()).unwrap(), serde_json::from_value(b["q"].clone()).unwrap());
    assert!(qa.iter().zip(&qb).all(|(x, y)| (x - y).abs() < 1e-6), "{qa:?} vs {qb:?}");
    let (code, _, err) = bridge(&["kin", "--arm", "iiwa14", "--pose", "0.5,0,0.5,180,0,0", "--phi", "0"]);
    assert_ne!(code, 0);
    assert!(err.contains("add --deg"), "{err}");
}

/// A negative number on any subcommand's command line is a value, judged
/// by its range, not read as an unknown flag.
#[test]
fn negative_numbers_are_values_refused_by_their_range() {
    let (code, _, err) = bridge(&["demo", "--size", "-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--size must be in"), "{err}");
    let (code, _, err) = bridge(&["stability", "--a", "40", "--b", "400", "--kp", "-1", "--ki", "30"]);
    assert_ne!(code, 0);
    assert!(err.contains("kp = -1: must be a finite number ≥ 0"), "{err}");
}
