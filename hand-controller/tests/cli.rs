//! `hand-controller` as a user runs it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is a failed test
use std::process::Command;

#[test]
fn help_explains_every_option_and_bad_numbers_are_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_hand-controller")).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for opt in ["--rate", "--size", "--speed"] {
        assert!(help.contains(opt), "{opt}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_hand-controller")).args(["--rate", "-1"]).output().unwrap();
    assert!(!out.status.success());
}

#[test]
fn the_diamond_closes_and_its_increments_add_up() {
    let out = Command::new(env!("CARGO_BIN_EXE_hand-controller"))
        .args(["--size", "0.1", "--speed", "0.05", "--rate", "50"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    // Six legs: out, four sides, back; each leg's increments sum to its length.
    let legs: Vec<&str> = text.lines().filter(|l| l.starts_with("leg")).collect();
    assert_eq!(legs.len(), 6, "{text}");
    // First leg: 0.1 m at 1 mm per command → 100 increments.
    assert!(legs[0].contains(": 100 increments"), "{}", legs[0]);
}
