//! Shared by the CLI tests: run the real `bridge` binary.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

/// Exit code, stdout, stderr of `bridge ARGS`.
pub fn bridge(args: &[&str]) -> (i32, String, String) {
    bridge_with(args, &[])
}

/// [`bridge`] with environment variables set (`RUST_LOG`, …).
#[allow(dead_code)] // not every test binary uses it
pub fn bridge_with(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bridge"));
    cmd.args(args).env_remove("RUST_LOG");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("run bridge");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}
