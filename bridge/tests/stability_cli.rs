//! `bridge stability` as a user runs it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use serde_json::Value;
mod common;

use common::bridge;

#[test]
fn the_worked_example_gives_k_max_5_and_never_crosses_for_kp_2() {
    let (code, out, _) = bridge(&["stability", "--a", "10", "--b", "25", "--kp", "0", "--ki", "2", "--json"]);
    assert_eq!(code, 0);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["crosses"], true);
    assert!((v["k_max"].as_f64().unwrap() - 5.0).abs() < 1e-12);
    assert!((v["re_w_at_crossing"].as_f64().unwrap() + 0.2).abs() < 1e-12);
    assert!((v["omega_o"].as_f64().unwrap() - 5.0).abs() < 1e-12);
    assert_eq!(v["gain_range_stable"], true);
    let (_, out, _) = bridge(&["stability", "--a", "10", "--b", "25", "--kp", "2", "--ki", "2", "--json"]);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["crosses"], false);
    assert!(v["k_max"].is_null());
    assert_eq!(v["gain_range_stable"], true);
}

#[test]
fn an_unsafe_gain_range_is_said_plainly_and_the_plot_is_written() {
    let dir = std::env::temp_dir().join(format!("standoff-stab-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plot = dir.join("popov.svg");
    let (code, out, _) = bridge(&[
        "stability",
        "--a",
        "10",
        "--b",
        "25",
        "--kp",
        "0",
        "--ki",
        "15",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    assert!(out.contains("NOT guaranteed stable"), "{out}");
    // Both files, whatever extension was given: an outlined SVG (text as
    // paths, the Popov line's colour) and a PNG of the plot's size.
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("<path"), "{}", &svg[..svg.len().min(200)]);
    assert!(svg.to_lowercase().contains("#c0392b"), "the Popov line is drawn");
    let png = std::fs::read(plot.with_extension("png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let (w, h) = (
        u32::from_be_bytes(png[16..20].try_into().unwrap()),
        u32::from_be_bytes(png[20..24].try_into().unwrap()),
    );
    assert_eq!((w, h), (800, 560));
    assert!(out.contains("popov.png"), "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn settling_time_sets_a_and_bad_numbers_exit_2() {
    // t_s = 1 s → a = 10: the worked example again.
    let (code, out, _) =
        bridge(&["stability", "--settling-time", "1", "--b", "25", "--kp", "0", "--ki", "2", "--json"]);
    assert_eq!(code, 0);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert!((v["k_max"].as_f64().unwrap() - 5.0).abs() < 1e-12);
    for bad in [
        vec!["stability", "--a", "-10", "--b", "25", "--kp", "0", "--ki", "2"],
        vec!["stability", "--a", "0", "--b", "25", "--kp", "0", "--ki", "2"],
        vec!["stability", "--a", "10", "--b", "NaN", "--kp", "0", "--ki", "2"],
        vec!["stability", "--a", "10", "--b", "25", "--kp", "-1", "--ki", "2"],
        vec!["stability", "--a", "10", "--b", "25", "--kp", "0", "--ki", "inf"],
        vec!["stability", "--settling-time", "0", "--b", "25", "--kp", "0", "--ki", "2"],
    ] {
        let (code, _, err) = bridge(&bad);
        assert_eq!(code, 2, "{bad:?}");
        assert!(err.contains("must be a finite number"), "{bad:?}: {err}");
    }
}

#[test]
fn the_scenarios_gain_choice_is_what_the_cli_says() {
    // The scenarios' gains.why: with a = 40, b = 400, k_p = 0.2, k_i = 30
    // gives k_max = 1.82, and k_max > 1 holds for every k_i below a·(1 + k_p) = 48.
    let k_max = |ki: &str| {
        let (code, out, _) =
            bridge(&["stability", "--a", "40", "--b", "400", "--kp", "0.2", "--ki", ki, "--json"]);
        assert_eq!(code, 0);
        serde_json::from_str::<Value>(&out).unwrap()["k_max"].as_f64().unwrap()
    };
    assert!((k_max("30") - 40.0 / 22.0).abs() < 1e-9, "{}", k_max("30"));
    assert!(k_max("47") > 1.0 && k_max("47.9") > 1.0);
    assert!(k_max("48.1") < 1.0);
}
