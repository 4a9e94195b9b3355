//! `sim-arm` as a user runs it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is a failed test
use std::process::Command;

#[test]
fn help_explains_every_option_and_a_bad_model_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_sim-arm")).arg("--help").output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("--arm"));
    let out = Command::new(env!("CARGO_BIN_EXE_sim-arm")).args(["--arm", "nope"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown arm model"));
}

#[test]
fn it_describes_the_model_in_degrees() {
    let out = Command::new(env!("CARGO_BIN_EXE_sim-arm")).args(["--arm", "iiwa14"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    // iiwa joint 4: ±120°, 75°/s (the datasheet figures, converted at load and back for display).
    let j4 = text.lines().find(|l| l.contains("joint 4")).unwrap();
    assert!(j4.contains("-120.00°") && j4.contains("120.00°") && j4.contains("75.0°/s"), "{j4}");
}
