//! Broken model files are refused with an error naming the file and the field.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)] // test code: a panic is a failed test; exact zeros are asserted on purpose

use controller::model::{ArmModel, ModelError};

const GOOD: &str = include_str!("../../arms/iiwa14.toml");
const GOOD_POE: &str = include_str!("../../arms/rrc-k1207i.toml");

fn err(text: &str) -> String {
    match ArmModel::from_toml_str(text, "broken.toml") {
        Ok(_) => panic!("accepted a broken model"),
        Err(e) => e.to_string(),
    }
}

/// Replace the first occurrence of `from` (which must exist) with `to`.
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "fixture has no `{from}`");
    text.replacen(from, to, 1)
}

#[test]
fn the_shipped_models_load() {
    for n in controller::model::BUILTIN_NAMES {
        ArmModel::load(n).unwrap();
    }
}

#[test]
fn wrong_joint_count_names_the_field() {
    // Drop the last joint table.
    let cut = GOOD.rfind("[[joint]]").unwrap();
    let end = GOOD[cut..].find("\n\n").map_or(GOOD.len(), |i| cut + i);
    let text = format!("{}{}", &GOOD[..cut], &GOOD[end..]);
    let e = err(&text);
    assert!(
        e.contains("broken.toml") && e.contains("`joint`") && e.contains("expected 7 joints, found 6"),
        "{e}"
    );
}

#[test]
fn non_unit_axis_names_the_joint() {
    let e = err(&edit(GOOD_POE, "axis = [0.0, 0.0, 1.0]", "axis = [0.0, 0.0, 1.5]"));
    assert!(e.contains("broken.toml") && e.contains("joint[2].axis") && e.contains("unit"), "{e}");
}

#[test]
fn nan_names_the_field() {
    let e = err(&edit(GOOD, "d = 0.42", "d = nan"));
    assert!(e.contains("broken.toml") && e.contains("joint[3].d") && e.contains("finite"), "{e}");
    let e = err(&edit(GOOD, "tool_radius = 0.06", "tool_radius = inf"));
    assert!(e.contains("segments.tool_radius"), "{e}");
}

#[test]
fn missing_field_names_it() {
    let e = err(&edit(GOOD, "upper_arm_radius = 0.075\n", ""));
    assert!(e.contains("broken.toml") && e.contains("upper_arm_radius"), "{e}");
    let e = err(&edit(GOOD, "alpha = 90.0\n", ""));
    assert!(e.contains("joint[2].alpha") && e.contains("missing"), "{e}");
}

#[test]
fn min_above_max_names_the_joint() {
    let e = err(&edit(GOOD, "min = -120.0\nmax = 120.0", "min = 130.0\nmax = 120.0"));
    assert!(e.contains("broken.toml") && e.contains("joint[2].min") && e.contains("greater than max"), "{e}");
}

#[test]
fn unknown_fields_and_units_are_refused() {
    let e = err(&edit(GOOD, "length_unit = \"m\"", "length_unit = \"furlong\""));
    assert!(e.contains("length_unit") || e.contains("furlong"), "{e}");
    let e = err(&edit(GOOD, "d = 0.36", "d = 0.36\ndd = 1.0"));
    assert!(e.contains("dd"), "{e}");
}

#[test]
fn a_missing_file_and_an_unknown_name_say_so() {
    match ArmModel::load("/nonexistent/arm.toml") {
        Err(ModelError::Io { file, .. }) => assert!(file.contains("/nonexistent/arm.toml")),
        other => panic!("{other:?}"),
    }
    let e = ArmModel::load("ur5").unwrap_err().to_string();
    assert!(e.contains("ur5") && e.contains("iiwa14"), "{e}");
}

#[test]
fn inch_and_degree_files_are_converted_to_si() {
    let m = ArmModel::load("rrc-k1207i").unwrap();
    // Joint 2's axis point: p12 = 20x − 4y inches.
    assert!((m.axis_points[1] - controller::Vec3::new(0.508, -0.1016, 0.0)).norm() < 1e-12);
    // Tool tip at q = 0: 20 + 21.5 + 21.5 + 7 = 70 in along x.
    assert!((m.tool_home.translation.vector.x - 70.0 * 0.0254).abs() < 1e-12);
    assert!((m.q_max[1] - 120f64.to_radians()).abs() < 1e-12);
}

/// The Panda's acceleration and jerk limits are read (Franka's figures, in
/// rad/s² and rad/s³), a model without them has none, and a file that
/// gives them for some joints only, or a limit ≤ 0, is refused naming the
/// joint and the field.
#[test]
fn acceleration_and_jerk_limits_are_all_or_none_and_positive() {
    let panda = ArmModel::load("panda").unwrap();
    let l = panda.motion_limits.unwrap();
    assert_eq!(l.a_max[1], 7.5);
    assert_eq!(l.j_max[6], 10_000.0);
    assert!(ArmModel::load("iiwa14").unwrap().motion_limits.is_none());
    let text = include_str!("../../arms/panda.toml");
    let e = err(&edit(text, "max_jerk = 3750.0\n", ""));
    assert!(e.contains("joint[2].max_jerk") && e.contains("every joint or for none"), "{e}");
    let e = err(&edit(text, "max_acceleration = 12.5", "max_acceleration = -12.5"));
    assert!(e.contains("joint[4].max_acceleration") && e.contains("must be > 0"), "{e}");
    let e = err(&edit(GOOD, "max_velocity", "max_acceleration = 10.0\nmax_velocity"));
    assert!(e.contains("joint[1].max_jerk") && e.contains("missing"), "{e}");
}
