//! `hand-controller` as a user runs it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code
use std::process::Command;

#[test]
fn help_explains_every_option_and_bad_numbers_are_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_hand-controller")).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for opt in [
        "--profile",
        "--script",
        "--size",
        "--speed",
        "--axis",
        "--rate",
        "--lcm-url",
        "--channel",
        "--dry-run",
        "--keyboard",
        "--key-hold",
        "--gamepad",
        "--parameter-channel",
        "--report-prefix",
    ] {
        assert!(help.contains(opt), "{opt}");
    }
    for bad in [
        vec!["--rate", "-1"],
        vec!["--size", "0", "--dry-run"],
        vec!["--profile", "sweep", "--axis", "9", "--dry-run"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_hand-controller")).args(&bad).output().unwrap();
        assert!(!out.status.success(), "{bad:?}");
    }
}

#[test]
fn the_dry_run_prints_the_diamond() {
    let out = Command::new(env!("CARGO_BIN_EXE_hand-controller"))
        .args(["--size", "0.1", "--speed", "0.05", "--dry-run"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().filter(|l| l.starts_with("segment")).count(), 6, "{text}");
}

#[test]
fn the_keyboard_mode_needs_a_terminal_and_the_gamepad_a_build_with_it() {
    let out = Command::new(env!("CARGO_BIN_EXE_hand-controller"))
        .arg("--keyboard")
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("needs an interactive terminal"), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_hand-controller")).arg("--gamepad").output().unwrap();
    if cfg!(not(feature = "gamepad")) {
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stderr).contains("--features gamepad"));
    }
}
