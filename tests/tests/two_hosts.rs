//! The arm unit and the bridge on two "hosts": two network namespaces
//! joined by a veth pair, made and removed by the test itself (it needs
//! root, as CI has). Multicast with `ttl=1` crosses between them as between
//! two machines on a lab LAN; `ttl=0` does not. An operator on the unit's
//! host is refused by the bridge's default allow-list (this host only) and
//! accepted with `--allow-from` its subnet.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use standoff_tests::{binary, tmp};
use std::process::{Command, Stdio};

/// Two namespaces and a veth pair between them; removed when dropped.
struct Hosts {
    a: String,
    b: String,
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

impl Hosts {
    fn new() -> Option<Hosts> {
        let id = std::process::id() % 100_000;
        let (a, b) = (format!("so{id}a"), format!("so{id}b"));
        let (va, vb) = (format!("so{id}va"), format!("so{id}vb"));
        if !ip(&["netns", "add", &a]) {
            return None;
        }
        let h = Hosts { a: a.clone(), b: b.clone() };
        let net = 200 + (id % 50);
        let ok = ip(&["netns", "add", &b])
            && ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])
            && ip(&["link", "set", &va, "netns", &a])
            && ip(&["link", "set", &vb, "netns", &b])
            && ip(&["-n", &a, "addr", "add", &format!("10.213.{net}.1/24"), "dev", &va])
            && ip(&["-n", &b, "addr", "add", &format!("10.213.{net}.2/24"), "dev", &vb])
            && [(&a, &va), (&b, &vb)].iter().all(|(n, v)| {
                ip(&["-n", n, "link", "set", "lo", "up"])
                    && ip(&["-n", n, "link", "set", v, "up"])
                    && ip(&["-n", n, "route", "add", "224.0.0.0/4", "dev", v])
            });
        assert!(ok, "could not set up the veth pair between {a} and {b}");
        Some(h)
    }

    fn subnet(&self) -> String {
        let id = std::process::id() % 100_000;
        format!("10.213.{}.0/24", 200 + (id % 50))
    }

    fn run(&self, host: &str, name: &str, args: &[&str]) -> std::process::Child {
        Command::new("ip")
            .args(["netns", "exec", host])
            .arg(binary(name))
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Deleting a namespace removes its end of the pair, and so the pair.
        ip(&["netns", "del", &self.a]);
        ip(&["netns", "del", &self.b]);
    }
}

/// The unit and an operator on host a, the bridge on host b, for 3 s.
fn run(hosts: &Hosts, ttl: u32, allow: Option<&str>) -> (serde_json::Value, serde_json::Value) {
    let dir = tmp(&format!("hosts-{ttl}-{}", allow.is_some()));
    let url = format!("udpm://239.255.76.67:18300?ttl={ttl}");
    let (arm_stats, bridge_stats) = (dir.join("arm.json"), dir.join("bridge.json"));
    let script = dir.join("sway.toml");
    std::fs::write(&script, "[[segment]]\nrate = [0.0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0]\nduration = 2.0\n")
        .unwrap();
    let mut arm = hosts.run(
        &hosts.a,
        "sim-arm",
        &["--lcm-url", &url, "--duration", "4.5", "--stats-json", arm_stats.to_str().unwrap()],
    );
    let mut args = vec![
        "run",
        "--lcm-url",
        &url,
        "--scene",
        "rrc-lab",
        "--arm",
        "arm0",
        "--duration",
        "3.5",
        "--stats-json",
    ];
    args.push(bridge_stats.to_str().unwrap());
    if let Some(a) = allow {
        args.extend(["--allow-from", a]);
    }
    let mut br = hosts.run(&hosts.b, "bridge", &args);
    // The operator, from the unit's host, once the bridge is up (its stats
    // file does not exist before it exits; give it the start-up second).
    std::thread::sleep(std::time::Duration::from_millis(800));
    let mut hc =
        hosts.run(&hosts.a, "hand-controller", &["--lcm-url", &url, "--script", script.to_str().unwrap()]);
    assert!(hc.wait().unwrap().success());
    // The bridge exits 0 when it served a unit, 1 when it heard none (ttl=0).
    let bridge_code = br.wait().unwrap().code();
    assert!(arm.wait().unwrap().success());
    let j = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (arm, bridge) = (j(&arm_stats), j(&bridge_stats));
    let served = bridge["cycles"].as_u64().is_some_and(|c| c > 0);
    assert_eq!(bridge_code, Some(if served { 0 } else { 1 }), "{bridge}");
    (arm, bridge)
}

#[test]
fn a_unit_and_a_bridge_on_two_hosts_servo_over_ttl_1_and_the_allow_list_keeps_remote_operators_out() {
    let Some(hosts) = Hosts::new() else {
        eprintln!("SKIPPED: creating network namespaces needs root (CI runs as root)");
        return;
    };
    let n = |v: &serde_json::Value, k: &str| v[k].as_u64().unwrap_or_else(|| panic!("{k} missing in {v}"));
    // ttl=1: the loop closes across the veth pair; the remote operator is refused.
    let (arm, br) = run(&hosts, 1, None);
    eprintln!("ttl=1, default allow-list: bridge {br}\nsim-arm {arm}");
    assert!(n(&br, "cycles") > 600, "{br}");
    assert!(n(&arm, "commands_accepted") > 600, "{arm}");
    assert_eq!(n(&arm, "commands_refused"), 0, "{arm}");
    assert!(n(&br, "not_allowed") > 20, "the operator on the other host was not refused: {br}");
    assert_eq!(n(&br, "teleop_messages"), 0, "{br}");
    // Allowed by subnet, the same operator is taken.
    let subnet = hosts.subnet();
    let (_, br) = run(&hosts, 1, Some(&subnet));
    assert!(n(&br, "teleop_messages") > 20, "{br}");
    assert_eq!(n(&br, "not_allowed"), 0, "{br}");
    // ttl=0: nothing crosses, the bridge never hears the unit.
    let (_, br) = run(&hosts, 0, None);
    assert_eq!(n(&br, "cycles"), 0, "ttl=0 crossed hosts: {br}");
}
