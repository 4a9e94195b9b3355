//! `bridge run` as a user starts it before the arm unit is up.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

mod common;

use common::{bridge, bridge_with};

#[test]
fn with_no_unit_it_says_where_it_listens_and_what_to_start_and_exits_1() {
    // A group and port nothing else in the suite uses: nothing answers.
    let url = "udpm://239.255.76.67:17990?ttl=0";
    let (code, _, err) = bridge(&["run", "--scene", "rrc-lab", "--lcm-url", url, "--duration", "2.6"]);
    assert!(
        err.contains(&format!("no status on STANDOFF_STATUS at {url} after 2 s")),
        "the silence is not explained: {err}"
    );
    assert!(err.contains(&format!("sim-arm --lcm-url '{url}'")), "what to start: {err}");
    assert_eq!(err.matches("no status on").count(), 1, "said once: {err}");
    assert!(err.contains("no arm unit was served"), "{err}");
    assert_eq!(code, 1, "{err}");
    // A status line every second, with the time left.
    assert!(err.contains("bridge: 1/3 s, 2 s left  cycles 0  missed 0  least clearance —  guard 0"), "{err}");
    assert!(err.contains("bridge: 2/3 s"), "{err}");
}

#[test]
fn quiet_has_no_status_line() {
    let url = "udpm://239.255.76.67:17992?ttl=0";
    let (_, _, err) =
        bridge(&["run", "--scene", "rrc-lab", "--lcm-url", url, "--duration", "1.5", "--quiet"]);
    assert!(!err.contains("cycles 0"), "{err}");
    assert!(err.contains("no arm unit was served"), "the end is still said: {err}");
}

#[test]
fn a_drake_unit_that_never_speaks_is_named_as_such() {
    let url = "udpm://239.255.76.67:17991?ttl=0";
    let (code, _, err) = bridge(&[
        "run",
        "--scene",
        "iiwa-table",
        "--unit",
        "drake-iiwa",
        "--lcm-url",
        url,
        "--duration",
        "2.4",
    ]);
    assert!(err.contains("no status on IIWA_STATUS") && err.contains("the iiwa driver"), "{err}");
    assert_eq!(code, 1, "{err}");
}

#[test]
fn rust_log_sets_what_is_logged_and_a_bad_value_is_said() {
    let url = "udpm://239.255.76.67:17993?ttl=0";
    let args = ["run", "--scene", "rrc-lab", "--lcm-url", url, "--duration", "2.2", "--quiet"];
    // By default (info): the start-up, which says where it serves.
    let (_, _, err) = bridge(&args);
    assert!(err.contains("INFO") && err.contains(&format!("serving arm arm0 of rrc-lab at {url}")), "{err}");
    // warn: the start-up is gone, the silence warning stays.
    let (_, _, err) = bridge_with(&args, &[("RUST_LOG", "warn")]);
    assert!(!err.contains("serving arm"), "{err}");
    assert!(err.contains("WARN") && err.contains("no status on STANDOFF_STATUS"), "{err}");
    // off: no log at all, but the run's own output (its end) is still said.
    let (code, _, err) = bridge_with(&args, &[("RUST_LOG", "off")]);
    assert!(!err.contains("no status on") && err.contains("no arm unit was served"), "{err}");
    assert_eq!(code, 1);
    // Not a filter: said, and the default used.
    let (_, _, err) = bridge_with(&args, &[("RUST_LOG", "bridge=loud")]);
    assert!(err.contains("RUST_LOG=\"bridge=loud\" is not a filter"), "{err}");
    assert!(err.contains("serving arm"), "the default is used: {err}");
}

#[test]
fn a_cpu_the_process_may_not_use_is_refused_before_the_loop_starts() {
    let url = "udpm://239.255.76.67:17994?ttl=0";
    let (code, _, err) = bridge(&[
        "run",
        "--scene",
        "rrc-lab",
        "--lcm-url",
        url,
        "--duration",
        "1",
        "--cpu",
        "1000",
        "--busy-poll",
    ]);
    assert!(err.contains("--cpu 1000: this process may run on CPUs [0"), "{err}");
    assert_ne!(code, 0, "{err}");
    // A bad tolerance is refused too.
    let (code, _, err) =
        bridge(&["run", "--scene", "rrc-lab", "--lcm-url", url, "--duration", "1", "--tolerance", "0"]);
    assert!(
        err.contains("the configuration-control tolerance must be finite and in (0, 1e-3] m, got 0"),
        "{err}"
    );
    assert_ne!(code, 0, "{err}");
}

/// The 3-D view is a cargo feature: a bridge built without it refuses
/// `--rrd` and `--rerun` on every command that takes them, saying how to
/// build it, before it runs anything.
#[cfg(not(feature = "rerun"))]
#[test]
fn without_the_view_feature_the_view_options_are_refused_with_the_build_command() {
    let dir = std::env::temp_dir().join(format!("standoff-noview-{}", std::process::id()));
    let rrd = dir.join("x.rrd");
    let rrd = rrd.to_str().unwrap();
    for args in [
        vec!["scenario", "exp4", "--no-plots", "--out", dir.to_str().unwrap(), "--rrd", rrd],
        vec!["run", "--scene", "rrc-lab", "--duration", "0.5", "--rerun"],
        vec!["demo", "--duration", "2", "--rrd", rrd],
    ] {
        let (code, _, err) = bridge(&args);
        assert_ne!(code, 0, "{args:?}: {err}");
        assert!(err.contains("cargo build --release -p bridge --features rerun"), "{args:?}: {err}");
        assert!(!std::path::Path::new(rrd).exists(), "{args:?} wrote a recording");
    }
    // The two options together are refused by the parser.
    let (code, _, err) = bridge(&["scenario", "exp4", "--rerun", "--rrd", rrd]);
    assert_eq!(code, 2, "{err}");
}
