//! The paper's figures (docs/method.md §9), as numbers, from the shipped
//! scenarios. Each test measures the runs itself (from the recorded
//! samples), independent of the expectations written in the scenario
//! files; the last tests hold the files' own verdicts and the command line.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::scenario::run::{Run, Sample};
use bridge::scenario::{self, metrics::Summary};
use std::process::Command;

fn eval(name: &str) -> (Summary, Run, Run) {
    scenario::evaluate(&scenario::builtin(name).unwrap()).unwrap()
}

/// The largest intrusion d_r − d over all objects (m), from `t0` to `t1`.
fn intrusion(run: &Run, t0: f64, t1: f64) -> f64 {
    let mut m = f64::NEG_INFINITY;
    for (s, d) in run.samples.iter().zip(&run.distance) {
        if (t0..=t1).contains(&s.t) {
            for (j, x) in d.iter().enumerate() {
                if x.is_finite() {
                    m = m.max(run.stand_off[j] - x);
                }
            }
        }
    }
    m
}

fn clearance(run: &Run, object: &str) -> f64 {
    let j = run.objects.iter().position(|o| o == object).unwrap();
    run.distance.iter().map(|d| d[j]).fold(f64::INFINITY, f64::min)
}

fn max_by(run: &Run, f: impl Fn(&Sample) -> f64) -> f64 {
    run.samples.iter().map(f).filter(|x| x.is_finite()).fold(f64::NEG_INFINITY, f64::max)
}

fn at(run: &Run, t: f64) -> &Sample {
    run.samples.iter().min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs())).unwrap()
}

#[test]
fn sim1_intrusion_peaks_below_2_mm_settles_below_1_mm_and_is_3_15_cm_without_avoidance() {
    let (_, off, on) = eval("sim1");
    let end = on.samples.last().unwrap().t;
    let off_peak = intrusion(&off, 0.0, end);
    assert!((off_peak - 0.0315).abs() < 5e-4, "avoidance off: {off_peak} m (paper 3.15 cm)");
    let peak = intrusion(&on, 0.0, end);
    assert!(peak < 0.002, "peak {peak} m (paper < 0.2 cm)");
    // The reference holds at the wall from 13.5 s to 17.5 s (docs/avoidance.md).
    let settled = intrusion(&on, 17.0, 17.5);
    assert!(settled < 0.001, "settled {settled} m (paper < 0.1 cm)");
    // Spring part grows, damper part decays, from the peak to the end of the hold.
    let t_peak = on
        .samples
        .iter()
        .zip(&on.distance)
        .max_by(|a, b| (on.stand_off[0] - a.1[0]).total_cmp(&(on.stand_off[0] - b.1[0])))
        .unwrap()
        .0
        .t;
    let (a, b) = (at(&on, t_peak), at(&on, 17.4));
    assert!(b.spring[0] > a.spring[0], "spring part {} → {}", a.spring[0], b.spring[0]);
    assert!(b.damper[0].abs() < a.damper[0].abs(), "damper part {} → {}", a.damper[0], b.damper[0]);
    // The move limit: the perturbation changes by at most 0.04 cm per iteration.
    let step = on
        .samples
        .windows(2)
        .map(|w| ((w[1].commanded[0] - w[1].reference[0]) - (w[0].commanded[0] - w[0].reference[0])).abs())
        .fold(0.0, f64::max);
    assert!(step <= 0.0004 + 1e-12, "perturbation step {step} m");
}

#[test]
fn sim2_arm_angle_stops_at_101_6_degrees_and_returns_to_the_reference() {
    let (_, off, on) = eval("sim2");
    let end = on.samples.last().unwrap().t;
    let e = intrusion(&on, 0.0, end);
    assert!(e < 0.0028, "max intrusion {e} m (paper ≈ 0.28 cm)");
    assert!(intrusion(&off, 0.0, end) > 0.02, "without avoidance the bar is entered deeply");
    let phi_max = max_by(&on, |s| s.achieved[6]).to_degrees();
    assert!((101.6..102.1).contains(&phi_max), "φ max {phi_max}° (paper: limited to 101.6°)");
    let (a, b) = (on.samples.last().unwrap(), off.samples.last().unwrap());
    assert!((a.achieved[6] - b.achieved[6]).abs() < 1e-4, "φ does not rejoin the reference");
}

#[test]
fn exp1_the_diamond_becomes_an_octagon_and_the_window_keeps_its_10_cm() {
    let (_, off, on) = eval("exp1");
    let (c_off, c_on) = (clearance(&off, "window"), clearance(&on, "window"));
    assert!((0.005..0.025).contains(&c_off), "without avoidance {c_off} m (paper: 1–2 cm)");
    assert!(c_on > 0.085, "with avoidance {c_on} m (d_r 10 cm)");
    // Octagon: all four peaks are cut, while the flanks between them are flown.
    let reach = |run: &Run, f: fn(&Sample) -> f64| max_by(run, f);
    let peaks_on = [
        reach(&on, |s| s.achieved[1]),
        reach(&on, |s| -s.achieved[1]),
        reach(&on, |s| s.achieved[2] - 1.30),
        reach(&on, |s| -(s.achieved[2] - 1.30)),
    ];
    for (i, p) in peaks_on.iter().enumerate() {
        assert!(*p < 0.16, "peak {i} reached {p} m from the centre (diamond 0.19)");
        assert!(*p > 0.08, "peak {i} barely left the centre: {p} m");
    }
    assert!(reach(&off, |s| s.achieved[1]) > 0.185, "the free run flies the full diamond");
    // Mid-flank (t = 6.5 s, between the right and top peaks, clear of both
    // cuts) the path is the reference's again.
    let s = at(&on, 6.5);
    let d = ((s.achieved[1] - s.reference[1]).powi(2) + (s.achieved[2] - s.reference[2]).powi(2)).sqrt();
    assert!(d < 0.01, "on the flank the tool is {d} m off the reference");
}

/// Total variation (rad) of the commanded yaw perturbation after `t0`: its
/// net change if it moves smoothly, many times that if it cycles.
/// The commanded yaw's total variation over [t0, t1] (rad).
fn yaw_variation(run: &Run, t0: f64, t1: f64) -> f64 {
    let p: Vec<f64> = run
        .samples
        .iter()
        .filter(|s| (t0..=t1).contains(&s.t))
        .map(|s| s.commanded[5] - s.reference[5])
        .collect();
    p.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

#[test]
fn exp2_the_wrist_rotates_away_from_the_edge() {
    let (_, off, on) = eval("exp2");
    // The wrist zone (1) met the edge, and its perturbation turned the tool.
    assert!(max_by(&on, |s| s.intrusion[1]) > 0.0, "the wrist zone never saw the edge");
    let turn = max_by(&on, |s| (s.commanded[5] - s.reference[5]).abs()).to_degrees();
    assert!(turn > 10.0, "the tool turned {turn}° about its tip");
    // Without avoidance the arm follows the path (so the 2 cm below is the
    // path's, not a tracking error's) and comes within 2 cm of the edge.
    let track = max_by(&off, |s| (s.achieved[1] - s.reference[1]).abs());
    assert!(track < 0.003, "avoidance off: y tracked within {track} m");
    let (c_off, c_on) = (clearance(&off, "box_edge"), clearance(&on, "box_edge"));
    assert!(c_off < 0.02, "without avoidance {c_off} m");
    // Clearance kept (d_r = 5 cm), to within the PI loop's settling.
    assert!(c_on > 0.045, "with avoidance {c_on} m");
    // Held smoothly along the edge (3–6 s, the trapezoid's top): the
    // tool's turn drifts by its net change only, it does not cycle.
    let tv = yaw_variation(&on, 3.2, 6.0).to_degrees();
    println!(
        "exp2: turn {turn:.1}°, clearance {c_off:.4} → {c_on:.4} m, yaw variation along the edge {tv:.2}°"
    );
    assert!(tv < 4.0, "the commanded yaw moved {tv}° in all along the edge");
    // Out past the edge, the tool turns back to the commanded orientation.
    let last = on.samples.last().unwrap();
    assert!((last.achieved[5] - last.reference[5]).abs() < 0.01, "yaw left at {}", last.achieved[5]);
}

#[test]
fn exp2_under_the_papers_zone_rule_the_edge_is_handed_between_zones_and_the_turn_cycles() {
    // Why the default zone rule departs from docs/method.md §2 (docs/avoidance.md).
    let mut spec = scenario::builtin("exp2").unwrap();
    spec.spec.avoidance.zone_rule = Some("paper".into());
    let (_, _, paper) = scenario::evaluate(&spec).unwrap();
    let tv = yaw_variation(&paper, 3.2, 6.0).to_degrees();
    let c = clearance(&paper, "box_edge");
    let (_, _, ours) = eval("exp2");
    println!("exp2, paper's zone rule: clearance {c:.4} m, yaw variation along the edge {tv:.1}°");
    assert!(
        tv > 10.0 * yaw_variation(&ours, 3.2, 6.0).to_degrees(),
        "paper's rule: the yaw moved {tv}° in all"
    );
    // It keeps less than ours, and only with the fence's help: the wrist's
    // cycling lags the arm far behind its command, the last check cannot
    // clear the path from where the arm is, and holds it (guard cycles).
    assert!(c < clearance(&ours, "box_edge"), "paper's rule kept {c} m");
    assert!(paper.guard_cycles > 0 && ours.guard_cycles == 0, "{} {}", paper.guard_cycles, ours.guard_cycles);
}

#[test]
fn exp3_the_elbow_almost_touches_without_avoidance_and_rotates_away_to_keep_20_cm() {
    let (_, off, on) = eval("exp3");
    let (c_off, c_on) = (clearance(&off, "arm2/links"), clearance(&on, "arm2/links"));
    // The paper: "the elbow almost touches the second arm".
    assert!((0.0..0.02).contains(&c_off), "without avoidance {c_off} m");
    assert!(c_on > 0.19, "with avoidance {c_on} m (paper: 20 cm kept)");
    assert!(max_by(&on, |s| s.intrusion[2]) > 0.0, "the elbow zone never saw the other arm");
    // The elbow alone does it: the tool's position and orientation are not perturbed.
    let tool = max_by(&on, |s| (0..6).map(|i| (s.commanded[i] - s.reference[i]).abs()).fold(0.0, f64::max));
    assert!(tool < 1e-9, "the tool was perturbed by {tool}");
    let dphi = max_by(&on, |s| (s.commanded[6] - s.reference[6]).abs());
    assert!(dphi > 0.3, "φ perturbed by {dphi} rad only");
    // φ was commanded constant at 0.493 rad, and the motion reversed: the
    // tool goes out along −y and comes back to where it started.
    assert!(on.samples.iter().all(|s| (s.reference[6] - 0.493).abs() < 1e-3), "φ reference moved");
    let y: Vec<f64> = on.samples.iter().map(|s| s.reference[1]).collect();
    let (first, last) = (y[0], y[y.len() - 1]);
    let lowest = y.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        first - lowest > 0.4 && (last - first).abs() < 1e-3,
        "y from {first} down to {lowest} and back to {last}"
    );
    // …and the elbow swings back: φ ends at its command.
    let end = on.samples[on.samples.len() - 1];
    assert!((end.achieved[6] - 0.493).abs() < 0.01, "φ ends at {}", end.achieved[6]);
}

#[test]
fn exp4_the_tool_detours_smoothly_around_the_pedestal_in_the_horizontal_plane() {
    let (_, off, on) = eval("exp4");
    let (c_off, c_on) = (clearance(&off, "pedestal1"), clearance(&on, "pedestal1"));
    assert!((0.01..0.03).contains(&c_off), "without avoidance {c_off} m (paper ≈ 2 cm)");
    assert!(c_on > 0.095, "with avoidance {c_on} m (d_r 10 cm)");
    // Around, not over: backed off the pedestal's side (−x), at its height.
    let back = max_by(&on, |s| s.reference[0] - s.achieved[0]);
    assert!(back > 0.05, "the detour backed the tool off by {back} m");
    let lift = max_by(&on, |s| (s.achieved[2] - s.reference[2]).abs());
    assert!(lift < 0.005, "the detour left the horizontal plane by {lift} m");
    // Smooth: the achieved path's x changes by < 1 mm per cycle.
    let jerk = on.samples.windows(2).map(|w| (w[1].achieved[0] - w[0].achieved[0]).abs()).fold(0.0, f64::max);
    assert!(jerk < 0.001, "x step {jerk} m per cycle");
}

#[test]
fn exp5_the_tool_detours_around_its_own_upper_arm() {
    let (_, off, on) = eval("exp5");
    let (c_off, c_on) = (clearance(&off, "arm0/links"), clearance(&on, "arm0/links"));
    assert!(c_off < 0.03, "without avoidance {c_off} m");
    assert!(c_on > 0.095, "with avoidance {c_on} m (d_r 10 cm)");
}

#[test]
fn exp6_teleoperation_into_a_side_is_countered_by_the_virtual_force_loop() {
    let (_, off, on) = eval("exp6");
    let (c_off, c_on) = (clearance(&off, "window"), clearance(&on, "window"));
    assert!(c_off < 0.0, "without avoidance the command goes into the bar: {c_off} m");
    assert!(c_on > 0.085, "with avoidance {c_on} m (d_r 10 cm)");
    // At the end of the push (7.5 s) the operator's reference lies far past
    // where the tool stopped, and the perturbation is the counter-command
    // that cancels it: commanded ≈ achieved, to within the servo's lag.
    let s = at(&on, 7.5);
    let past = s.achieved[1] - s.reference[1];
    let counter = s.commanded[1] - s.reference[1];
    assert!(past > 0.10, "the reference is {past} m past the tool");
    assert!((counter - past).abs() < 0.01, "counter-command {counter} m against {past} m");
    // Meanwhile the free direction (up the side) follows the operator.
    assert!((s.achieved[2] - s.reference[2]).abs() < 0.01, "z {} vs {}", s.achieved[2], s.reference[2]);
}

#[test]
fn exp6_with_the_teleop_projection_the_command_itself_stops_even_with_gains_near_zero() {
    // Ours, beyond the paper: `nullify_teleop` removes the push from the
    // command, so the reference stops at the stand-off and the loop has
    // nothing to counter. Shown apart from Exp. 6, since it would stand in
    // for the paper's loop (bridge/tests/ablation.rs).
    let mut s = scenario::builtin("exp6").unwrap();
    s.spec.nullify_teleop = true;
    let (_, _, on) = scenario::evaluate(&s).unwrap();
    let p = max_by(&on, |s| (s.commanded[1] - s.reference[1]).abs());
    assert!(
        clearance(&on, "window") > 0.099 && p < 0.005,
        "clearance {}, perturbation {p}",
        clearance(&on, "window")
    );
    s.spec.gains.kp = 1e-6;
    s.spec.gains.ki = 1e-6;
    s.spec.avoidance.guard = Some(false);
    let (_, _, weak) = scenario::evaluate(&s).unwrap();
    assert!(clearance(&weak, "window") > 0.099, "{}", clearance(&weak, "window"));
}

#[test]
fn every_shipped_scenario_passes_its_own_expectations_and_repeats_exactly() {
    for (name, _) in scenario::BUILTIN {
        let (a, _, _) = eval(name);
        let failed: Vec<_> = a.checks.iter().filter(|c| !c.pass).collect();
        assert!(a.pass, "{name}: {failed:?}");
        assert_eq!(a.unit_refusals, [0, 0], "{name}: the arm unit refused commands");
        let (b, _, _) = eval(name);
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap(),
            "{name} is not deterministic"
        );
    }
}

fn bridge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bridge"))
}

fn tmp(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("standoff-scenario-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn the_command_lists_runs_writes_json_and_font_free_plots() {
    let out = bridge().args(["scenario", "--list"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    for (name, _) in scenario::BUILTIN {
        assert!(text.lines().any(|l| l.starts_with(name)), "{name} not listed:\n{text}");
    }
    let dir = tmp("cli");
    let out = bridge().args(["scenario", "exp4", "--json", "--out"]).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["pass"], true);
    let o = v["objects"].as_array().unwrap().iter().find(|o| o["object"] == "pedestal1").unwrap();
    assert!(o["min_clearance_on_m"].as_f64().unwrap() > 0.095);
    assert!(o["min_clearance_off_m"].as_f64().unwrap() < 0.03);
    assert!(dir.join("exp4.json").exists());
    // The obstacle (solid, #1e1e1e) and the stand-off (dashed, #e67e22)
    // are drawn in the path plot; the safety boundary e = 0 in the parts.
    let svg = std::fs::read_to_string(dir.join("exp4-path-yx.svg")).unwrap();
    assert!(svg.matches("stroke=\"#1e1e1e\"").count() >= 2, "no obstacle drawn");
    assert!(svg.matches("stroke=\"#e67e22\"").count() >= 10, "no stand-off drawn");
    let svg = std::fs::read_to_string(dir.join("exp4-parts.svg")).unwrap();
    assert!(svg.matches("stroke=\"#e67e22\"").count() >= 10, "no safety boundary drawn");
    for stem in ["exp4-path-yx", "exp4-parts"] {
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.contains("<path") && !svg.contains("<text"), "{stem}.svg keeps text that needs a font");
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png");
        assert!(png.len() > 10_000, "{stem}.png is nearly empty");
    }
}

/// Issue 28: Exp. 6's push into the window's side held 4.6 s (the paper's
/// figure), 6, 8, 15 and 30 s: the soft loop alone keeps the stand-off
/// within 5 mm, the guard never acts, and the slide up the side and the
/// retreat are followed. With the integral capped at G_max·d_k (the loop
/// before) the 8 s push ended at the guard's floor, 5.20 cm, the arm held
/// there for the rest of the run (5 812 guard cycles).
#[test]
fn exp6_a_push_of_any_duration_is_countered_by_the_loop_alone() {
    for push in [4.6, 6.0, 8.0, 15.0, 30.0] {
        let mut spec = scenario::builtin("exp6").unwrap();
        spec.spec.segments[0].duration = push;
        let (summary, _, on) = scenario::evaluate(&spec).unwrap();
        let c = clearance(&on, "window");
        println!("exp6 pushed {push} s: clearance {c:.4} m, guard cycles {}", on.guard_cycles);
        assert!(c >= 0.095, "pushed {push} s: {c} m of the 10 cm stand-off");
        assert_eq!(on.guard_cycles, 0, "pushed {push} s: the guard acted");
        assert!(summary.pass, "pushed {push} s: {summary:?}");
    }
}

#[test]
fn json_for_all_is_one_array_document() {
    let dir = tmp("all-json");
    let out = bridge().args(["scenario", "all", "--json", "--no-plots", "--out"]).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // One document that a JSON parser takes whole (eight objects back to
    // back would not parse as one).
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = v.as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    let shipped: Vec<&str> = scenario::BUILTIN.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, shipped);
    assert!(v.as_array().unwrap().iter().all(|s| s["pass"] == true));
}

#[test]
fn the_readme_example_runs_from_its_file_and_bad_files_name_the_field() {
    let example =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/examples/over-a-crate.toml");
    let readme =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
            .unwrap();
    let text = std::fs::read_to_string(&example).unwrap();
    assert!(readme.contains(text.trim()), "the README's worked example differs from {}", example.display());
    let dir = tmp("file");
    let out = bridge().args(["scenario", "--file"]).arg(&example).arg("--out").arg(&dir).output().unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.join("over-a-crate-path-yz.png").exists());
    // Broken files: the error names the file and the field; exit code 2.
    let cases = [
        (text.replace("duration = 12.0", "duration = -3.0"), "segment 1: duration"),
        (text.replace("kind = \"box\"", "kind = \"blob\""), "blob"),
        (text.replace("stand_off = 0.08 ", "stand_off = -1.0 "), "avoidance.stand_off"),
        (text.replace("object = \"crate\"\nmin", "object = \"crates\"\nmin"), "crates"),
        (text.replace("position = [1.0, -0.35, 0.9]", "position = [9.0, -0.35, 0.9]"), "start"),
        (text.replace("[[segment]]", "[[segmnet]]"), "segmnet"),
        (
            text.replace(
                "position = [1.0, -0.35, 0.9]  # m, world\nrpy_deg = [0.0, 60.0, -20.0]",
                "q_deg = [0.0, 200.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
            ),
            "q_deg: joint 2 at 200.00° is outside its limits",
        ),
        (text.replace("min = ", "max = -1.0\nmin = "), "> max -1"),
        (
            text.replace("stand_off = 0.08 ", "zone_rule = \"nearest\"\nstand_off = 0.08 "),
            "avoidance.zone_rule",
        ),
        // An unknown arm: the ones there are.
        (text.replace("arm = \"arm0\"", "arm = \"arm9\""), "unknown arm `arm9`: the scene's arms are arm0"),
        // Inside the scenario's [[object]]: its own line in this file.
        (text.replace("half_extents = ", "half_extent = "), "TOML parse error at line 26, column 1"),
        (
            text.replace("half_extents = [0.25, 0.15, 0.45]", "half_extents = [0.25, 0.0, 0.45]"),
            "object `crate` (",
        ),
    ];
    for (i, (bad, needle)) in cases.iter().enumerate() {
        let p = dir.join(format!("bad{i}.toml"));
        std::fs::write(&p, bad).unwrap();
        let out = bridge().args(["scenario", "--file"]).arg(&p).arg("--out").arg(&dir).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {i}: {err}");
        assert!(err.contains(needle), "case {i}: wanted `{needle}` in: {err}");
        // The file named is the user's, also for what its objects say.
        assert!(err.contains(&format!("bad{i}.toml")), "case {i}: the file is not named in: {err}");
    }
    let out = bridge().args(["scenario", "exp9"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scenario `exp9`"));
}

/// Every number in `a` equals the one at the same place in `b` to `tol`
/// (relative to 1 m); strings and booleans exactly. The path says where not.
fn same_json(a: &serde_json::Value, b: &serde_json::Value, tol: f64, path: &str) -> Result<(), String> {
    use serde_json::Value::*;
    match (a, b) {
        (Number(x), Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            if (x - y).abs() <= tol * (1.0 + x.abs().max(y.abs())) {
                Ok(())
            } else {
                Err(format!("{path}: {x} vs {y}"))
            }
        }
        (Array(x), Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .try_for_each(|(i, (p, q))| same_json(p, q, tol, &format!("{path}[{i}]"))),
        (Object(x), Object(y)) if x.len() == y.len() => x.iter().try_for_each(|(k, v)| match y.get(k) {
            Some(w) => same_json(v, w, tol, &format!("{path}.{k}")),
            None => Err(format!("{path}.{k}: missing")),
        }),
        _ if a == b => Ok(()),
        _ => Err(format!("{path}: {a} vs {b}")),
    }
}

#[test]
fn the_readme_table_shows_what_the_scenarios_give_now() {
    // The paper-against-ours table in the README is `bridge scenario all
    // --table` of a fresh run: a change that moves a figure fails here
    // until the README is regenerated.
    let summaries: Vec<_> = scenario::BUILTIN.iter().map(|(n, _)| eval(n).0).collect();
    let table = scenario::metrics::table(&summaries);
    let readme =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
            .unwrap();
    assert!(
        readme.contains(&table),
        "the README's scenario table is stale: paste `bridge scenario all --table` into it:\n{table}"
    );
}

#[test]
fn the_gallery_in_docs_shows_what_the_scenarios_give_now() {
    // The README shows docs/gallery; its JSON must be today's numbers
    // (regenerate with `bridge scenario all --out docs/gallery`).
    let gallery = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/gallery");
    for (name, _) in scenario::BUILTIN {
        let (summary, _, _) = eval(name);
        let now = serde_json::to_value(&summary).unwrap();
        let text = std::fs::read_to_string(gallery.join(format!("{name}.json"))).unwrap();
        let shown: serde_json::Value = serde_json::from_str(&text).unwrap();
        if let Err(e) = same_json(&now, &shown, 1e-9, name) {
            panic!("docs/gallery/{name}.json is stale ({e}): run `bridge scenario all --out docs/gallery`");
        }
    }
}

/// The tables of a format doc: per `## ` heading, the keys of its rows
/// (`| \`key\` | …`), and the doc's first ```toml block.
fn doc_tables(path: &str) -> (Vec<(String, Vec<String>)>, String) {
    let text = std::fs::read_to_string(format!("{}/../docs/{path}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let mut tables: Vec<(String, Vec<String>)> = Vec::new();
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            tables.push((h.trim().to_owned(), Vec::new()));
        } else if let Some(rest) = line.strip_prefix("| `")
            && let Some((key, _)) = rest.split_once('`')
            && let Some((_, keys)) = tables.last_mut()
        {
            keys.push(key.to_owned());
        }
    }
    let example = text.split("```toml\n").nth(1).and_then(|b| b.split("```").next()).unwrap().to_owned();
    (tables.into_iter().filter(|(_, k)| !k.is_empty()).collect(), example)
}

/// The keys a parser takes in a table: what it lists when given one it
/// does not know (serde's "unknown field `…`, expected one of …").
fn keys_taken(error: &str) -> Vec<String> {
    let list = error.split("expected one of ").nth(1).or_else(|| error.split("expected ").nth(1));
    let list = list.unwrap_or_else(|| panic!("no list of keys in: {error}"));
    let mut keys: Vec<String> = list.split('`').skip(1).step_by(2).map(str::to_owned).collect::<Vec<_>>();
    keys.sort();
    keys
}

/// `text` with `zz_not_a_key = 1` put in the table `header` (the first
/// line that is exactly it; "" for the top level).
fn with_unknown_key(text: &str, header: &str) -> String {
    if header.is_empty() {
        return format!("zz_not_a_key = 1\n{text}");
    }
    let at = text.find(&format!("\n{header}\n")).unwrap_or_else(|| panic!("no {header} in the example")) + 1;
    let end = at + header.len() + 1;
    format!("{}zz_not_a_key = 1\n{}", &text[..end], &text[end..])
}

/// A doc heading's table header in the file (`## \`[[arm]]\`` → `[[arm]]`;
/// `## Top level` → "").
fn header_of(heading: &str) -> String {
    heading.trim_matches('`').replace("Top level", "")
}

#[test]
fn the_scene_format_doc_lists_every_key_the_parser_takes() {
    let (tables, example) = doc_tables("scene-format.md");
    // The example is a scene that loads.
    let scene = controller::scene::Scene::from_toml_str(&example, "docs example", None)
        .unwrap_or_else(|e| panic!("the doc's example does not load: {e}"));
    for name in ["window", "crate"] {
        assert!(scene.database.objects.iter().any(|o| o.name == name), "the example's {name} is missing");
    }
    let names: Vec<&str> = tables.iter().map(|(h, _)| h.as_str()).collect();
    assert_eq!(
        names,
        [
            "Top level",
            "`[bounding_box]`",
            "`[[arm]]`",
            "`[[object]]`",
            "`[[obstacle_list]]`",
            "`[[sensor]]`",
            "`[[camera]]`"
        ]
    );
    same_keys("docs/scene-format.md", &tables, &example, |t| {
        controller::scene::Scene::from_toml_str(t, "doc", None).map(|_| ()).map_err(|e| e.to_string())
    });
}

/// Each doc table's keys are the ones `parse` takes in that table of
/// `example` (asked of it with a key it does not know).
fn same_keys(
    doc: &str,
    tables: &[(String, Vec<String>)],
    example: &str,
    parse: impl Fn(&str) -> Result<(), String>,
) {
    for (heading, documented) in tables {
        let text = with_unknown_key(example, &header_of(heading));
        let Err(e) = parse(&text) else { panic!("{heading}: an unknown key was taken") };
        let mut documented = documented.clone();
        documented.sort();
        assert_eq!(keys_taken(&e), documented, "{heading}: {doc} against the parser");
    }
}

#[test]
fn the_scenario_format_doc_lists_every_key_the_parser_takes() {
    let (tables, example) = doc_tables("scenario-format.md");
    // The example parses, runs, and passes its checks.
    let spec = bridge::scenario::spec::ScenarioFile::parse(&example, "docs example")
        .unwrap_or_else(|e| panic!("the doc's example does not parse: {e}"));
    let (summary, ..) = scenario::evaluate(&scenario::Loaded { spec, base: None }).unwrap();
    assert!(summary.pass, "the doc's example fails its checks: {:?}", summary.checks);
    let names: Vec<&str> = tables.iter().map(|(h, _)| h.as_str()).collect();
    assert_eq!(
        names,
        [
            "Top level",
            "`[start]`",
            "`[gains]`",
            "`[avoidance]`",
            "`[[segment]]`",
            "`[[expect]]`",
            "`[[plot]]`"
        ]
    );
    same_keys("docs/scenario-format.md", &tables, &example, |t| {
        bridge::scenario::spec::ScenarioFile::parse(t, "doc").map(|_| ()).map_err(|e| e.to_string())
    });
}
