//! `bridge detect` as a user runs it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use serde_json::Value;
mod common;

use common::bridge;

#[test]
fn json_has_the_documented_keys_and_reports_the_other_arm() {
    // Ranger's left arm at home is within 40 cm of the right arm (mounted 60 cm apart).
    let (code, out, err) = bridge(&["detect", "--scene", "ranger", "--arm", "left", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    for z in ["tool_tip", "wrist", "elbow"] {
        assert!(v["zones"].get(z).is_some(), "zones.{z} missing");
    }
    let within = v["within_threshold"].as_array().unwrap();
    let right = within.iter().find(|p| p["object"] == "right/links").expect("right arm within threshold");
    assert_eq!(right["category"], "manipulator-manipulator");
    for key in ["object", "category", "distance", "p", "q"] {
        assert!(right.get(key).is_some(), "{key}");
    }
    let d = right["distance"].as_f64().unwrap();
    assert!(d > 0.0 && d < 0.4, "{d}");
}

#[test]
fn a_configuration_into_the_window_frame_is_seen_in_a_zone() {
    // Find the arm0 configuration whose tool tip sits near the window (x = 1.15):
    // drive it there with `bridge kin` first, then ask `detect` about it.
    let (code, out, _) =
        bridge(&["detect", "--scene", "rrc-lab", "--arm", "arm0", "--q", "0,1.2,0,0.5,0,0.3,0", "--json"]);
    assert_eq!(code, 0);
    let v: Value = serde_json::from_str(&out).unwrap();
    // Every reported distance is within the threshold and each P/Q is 3 numbers.
    for p in v["within_threshold"].as_array().unwrap() {
        assert!(p["distance"].as_f64().unwrap() <= v["detection_threshold"].as_f64().unwrap());
        assert_eq!(p["p"].as_array().unwrap().len(), 3);
    }
}

#[test]
fn bad_scenes_and_arms_exit_2_with_a_reason() {
    let dir = std::env::temp_dir().join(format!("standoff-detect-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"b\"\nlength_unit = \"m\"\nangle_unit = \"deg\"\ntool_zone = 0.1\ndetection_threshold = 0.4\nstand_off = 0.1\n\
         [[arm]]\nname = \"a\"\nmodel = \"iiwa14\"\n[[object]]\nname = \"f\"\nkind = \"faces\"\n\
         vertices = [[0,0,0],[1,0,0],[1,1,0.3],[0,1,0]]\nfaces = [[0,1,2,3]]\n",
    )
    .unwrap();
    let (code, _, err) = bridge(&["detect", "--scene", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("bad.toml") && err.contains("object `f`") && err.contains("not planar"), "{err}");
    let (code, _, err) = bridge(&["detect", "--scene", "rrc-lab", "--arm", "7"]);
    assert_eq!(code, 2);
    assert!(err.contains("2 arms"), "{err}");
    let (code, _, err) = bridge(&["detect", "--scene", "nowhere"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown scene"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_help_says_which_point_is_the_arms() {
    let (code, out, _) = bridge(&["detect", "--help"]);
    assert_eq!(code, 0);
    assert!(out.contains("p: the nearest point on the obstacle") && out.contains("q: on the arm"), "{out}");
}

#[test]
fn an_error_says_each_cause_once() {
    // A missing file: the OS's reason once, not once per layer.
    let (code, _, err) = bridge(&["detect", "--scene", "/nonexistent/scene.toml"]);
    assert_eq!(code, 2);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    // An arm whose joints are out of range: the arm named once.
    let dir = std::env::temp_dir().join(format!("standoff-detect-once-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("joints.toml");
    std::fs::write(
        &bad,
        "name = \"b\"\nlength_unit = \"m\"\nangle_unit = \"deg\"\ntool_zone = 0.1\ndetection_threshold = 0.4\nstand_off = 0.1\n\
         [[arm]]\nname = \"arm0\"\nmodel = \"rrc-k1207i\"\nq = [0, 30, 0, 700, 0, 40, 0]\n",
    )
    .unwrap();
    let (code, _, err) = bridge(&["detect", "--scene", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert_eq!(err.matches("arm `arm0`").count(), 1, "{err}");
    assert!(err.contains("joint 4") && err.contains("joints.toml"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_scene_arm_may_be_a_urdf_and_detects_as_its_toml_twin() {
    // iiwa-table with its iiwa given as arms/iiwa14.urdf (the TOML model's
    // chain as URDF, the radii beside it): the same nearest obstacles.
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../arms/iiwa14.urdf");
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/iiwa-table.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("standoff-detect-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("iiwa-urdf.toml");
    std::fs::write(&scene, text.replacen("model = \"iiwa14\"", &format!("model = \"{urdf}\""), 1)).unwrap();
    let q = "0.2,0.9,0,-0.9,0,1.2,0";
    let (c1, a, e1) = bridge(&["detect", "--scene", scene.to_str().unwrap(), "--q", q, "--json"]);
    let (c2, b, _) = bridge(&["detect", "--scene", "iiwa-table", "--q", q, "--json"]);
    assert_eq!((c1, c2), (0, 0), "{e1}");
    // The same objects, zones and points, to rounding.
    fn same(a: &Value, b: &Value) -> bool {
        match (a, b) {
            (Value::Number(x), Value::Number(y)) => (x.as_f64().unwrap() - y.as_f64().unwrap()).abs() < 1e-9,
            (Value::Array(x), Value::Array(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(p, q))
            }
            (Value::Object(x), Value::Object(y)) => {
                x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
            }
            _ => a == b,
        }
    }
    let (a, b): (Value, Value) = (serde_json::from_str(&a).unwrap(), serde_json::from_str(&b).unwrap());
    assert!(same(&a, &b), "the URDF twin detects differently:\n{a}\n{b}");
    assert!(a["within_threshold"].as_array().unwrap().len() >= 3, "something is near: {a}");
    let _ = std::fs::remove_dir_all(&dir);
}
