//! The 3-D view (issue 16 item 1), read back with Rerun's own reader (PyPI
//! `rerun-sdk` 0.36.3, which tools/test installs in target/lcm-venv) and
//! held to independent answers: `bridge detect` at the recorded joints for
//! every zone line, and the zone states from the lines' own lengths.
//!
//! Built only with the bridge's `rerun` feature:
//! `cargo test --profile view -p standoff-tests --features rerun --test view`
//! (tools/test runs it).
#![cfg(feature = "rerun")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use serde_json::Value;
use standoff_tests::{binary, floor_scene, spawn, tmp, workspace};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The venv's python with `rerun-sdk`.
fn python() -> PathBuf {
    let py = workspace().join("target/lcm-venv/bin/python");
    let ok = Command::new(&py).args(["-c", "import rerun"]).output().is_ok_and(|o| o.status.success());
    assert!(ok, "{} has no rerun-sdk: tools/test installs it (pip install rerun-sdk==0.36.3)", py.display());
    py
}

/// A zone line as recorded: (t, [arm point, obstacle point], rgba).
type ZoneRow = (f64, [[f64; 3]; 2], [u8; 4]);

/// What the reader found in a recording.
struct Recording {
    entities: BTreeMap<String, u64>,
    /// Per zone entity: (t, [arm point, obstacle point], rgba).
    zones: HashMap<String, Vec<ZoneRow>>,
    /// Per joints entity: (t, joints in degrees).
    joints: HashMap<String, Vec<(f64, [f64; 7])>>,
    /// Per static obstacle entity: its columns.
    scene: HashMap<String, Vec<String>>,
}

fn read(rrd: &Path) -> Recording {
    let out = Command::new(python())
        .arg(workspace().join("tests/tests/view/read_rrd.py"))
        .arg(rrd)
        .output()
        .unwrap();
    assert!(out.status.success(), "read_rrd.py: {}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let p3 = |v: &Value| -> [f64; 3] { std::array::from_fn(|i| v[i].as_f64().unwrap()) };
    let entities =
        v["entities"].as_object().unwrap().iter().map(|(k, n)| (k.clone(), n.as_u64().unwrap())).collect();
    // Per entity of `v[key]`, its rows through `row`.
    fn per_entity<T>(v: &Value, key: &str, row: impl Fn(&Value) -> T) -> HashMap<String, Vec<T>> {
        let entities = v[key].as_object().unwrap().iter();
        entities.map(|(k, rows)| (k.clone(), rows.as_array().unwrap().iter().map(&row).collect())).collect()
    }
    let zones = per_entity(&v, "zones", |r| {
        let c: [u8; 4] = std::array::from_fn(|i| u8::try_from(r[2][i].as_u64().unwrap()).unwrap());
        (r[0].as_f64().unwrap(), [p3(&r[1][0]), p3(&r[1][1])], c)
    });
    let joints = per_entity(&v, "joints", |r| {
        (r[0].as_f64().unwrap(), std::array::from_fn(|i| r[1][i].as_f64().unwrap()))
    });
    let scene = v["scene"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, c)| {
            (k.clone(), c.as_array().unwrap().iter().map(|s| s.as_str().unwrap().to_owned()).collect())
        })
        .collect();
    Recording { entities, zones, joints, scene }
}

/// `bridge detect --json` on `scene` at joints `q` (rad).
fn detect(scene: &Path, q: &[f64; 7]) -> Value {
    let q = q.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(",");
    let out = Command::new(binary("bridge"))
        .args(["detect", "--scene", scene.to_str().unwrap(), "--json", "--q", &q])
        .output()
        .unwrap();
    assert!(out.status.success(), "bridge detect: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Detect's P and the arm's surface point (P moved the clearance toward Q).
fn detect_line(z: &Value) -> ([f64; 3], [f64; 3], f64) {
    let p: [f64; 3] = std::array::from_fn(|i| z["p"][i].as_f64().unwrap());
    let q: [f64; 3] = std::array::from_fn(|i| z["q"][i].as_f64().unwrap());
    let d = z["distance"].as_f64().unwrap();
    let n = dist(&p, &q);
    let surface = std::array::from_fn(|i| p[i] + (q[i] - p[i]) * d / n);
    (surface, p, d)
}

const ZONES: [&str; 3] = ["tool_tip", "wrist", "elbow"];
const GREEN: [u8; 4] = [40, 170, 70, 255];
const AMBER: [u8; 4] = [235, 170, 20, 255];
const RED: [u8; 4] = [215, 35, 35, 255];

/// Every zone line at `picks` of run `run` against `bridge detect` at the
/// recorded joints: the loop's lines (within the threshold) against detect
/// on `scene`, the clear ones against detect on `wide` (the same scene with
/// the threshold opened). Returns how many lines of each kind were checked.
fn lines_match_detect(rec: &Recording, run: &str, scene: &Path, wide: &Path, picks: usize) -> (usize, usize) {
    let joints = &rec.joints[&format!("/{run}/plots/joints_deg/arm0")];
    let (mut near, mut clear) = (0, 0);
    let step = (joints.len() / picks).max(1);
    for (t, q_deg) in joints.iter().step_by(step) {
        let q = q_deg.map(f64::to_radians);
        let (tight, open) = (detect(scene, &q), detect(wide, &q));
        for z in ZONES {
            let rows = &rec.zones[&format!("/{run}/zones/{z}")];
            let Some((_, line, colour)) = rows.iter().find(|r| (r.0 - t).abs() < 1e-9) else {
                panic!("{run} {z}: no line at t = {t}")
            };
            let (theirs, kind) = if tight["zones"][z].is_null() {
                clear += 1;
                assert_eq!(*colour, GREEN, "{run} {z} at t = {t}: detect reports it clear");
                (&open["zones"][z], "clear (wide detect)")
            } else {
                near += 1;
                assert_ne!(*colour, GREEN, "{run} {z} at t = {t}: detect reports it within the threshold");
                (&tight["zones"][z], "within the threshold")
            };
            let (surface, p, _) = detect_line(theirs);
            // Rerun stores positions as f32: 1e-7 of a metre or so.
            assert!(
                dist(&line[1], &p) < 2e-6 && dist(&line[0], &surface) < 2e-6,
                "{run} {z} at t = {t} ({kind}): the view draws {line:?}, detect says {surface:?} → {p:?}"
            );
        }
    }
    (near, clear)
}

#[test]
fn a_scenario_recording_holds_the_scene_the_arms_and_zone_lines_that_bridge_detect_confirms() {
    let dir = tmp("view-scenario");
    let src = workspace().join("tests/tests/view");
    let scene = dir.join("crate-scene.toml");
    let text = std::fs::read_to_string(src.join("crate-scene.toml")).unwrap();
    std::fs::write(&scene, &text).unwrap();
    let wide = dir.join("crate-scene-wide.toml");
    std::fs::write(&wide, text.replace("detection_threshold = 0.25", "detection_threshold = 3.0")).unwrap();
    let scenario = dir.join("over-the-crate.toml");
    std::fs::copy(src.join("over-the-crate.toml"), &scenario).unwrap();
    let rrd = dir.join("view.rrd");
    let out = Command::new(binary("bridge"))
        .args(["scenario", "--file", scenario.to_str().unwrap(), "--no-plots", "--out"])
        .arg(dir.join("out"))
        .arg("--rrd")
        .arg(&rrd)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "bridge scenario --rrd: {said}");
    // 11 s at 400 Hz, both runs, every cycle (offline runs wait for the view).
    assert!(said.contains("3-D view: 8800 frames"), "{said}");
    let rec = read(&rrd);

    // The scene: the crate as a box; the arm, its zones, paths and plots in both runs.
    let crate_box = rec.scene.get("/scene/obstacles/crate/0").expect("the crate");
    assert!(crate_box.iter().any(|c| c == "Boxes3D:half_sizes"), "{crate_box:?}");
    for run in ["avoidance_off", "avoidance_on"] {
        for e in [
            "arms/arm0/links",
            "arms/arm0/frames",
            "arms/arm0/joints",
            "arms/arm0/points",
            "plots/joints_deg/arm0",
            "tool/reference",
            "tool/achieved",
            "plots/guard_acted",
        ]
        .iter()
        .map(|e| (*e).to_owned())
        .chain(ZONES.iter().map(|z| format!("zones/{z}")))
        .chain(
            ["x_cm", "y_cm", "z_cm", "roll_deg", "pitch_deg", "yaw_deg", "phi_deg"]
                .iter()
                .map(|c| format!("plots/perturbation/{c}")),
        ) {
            let path = format!("/{run}/{e}");
            assert_eq!(rec.entities.get(&path), Some(&4400), "{path}: one row per cycle");
        }
        for e in ["tool/reference_path", "tool/achieved_path"] {
            assert_eq!(rec.entities.get(&format!("/{run}/{e}")), Some(&1), "{run}/{e}");
        }
    }

    // Every zone line, sampled through both runs, is where detect puts it.
    for run in ["avoidance_off", "avoidance_on"] {
        let (near, clear) = lines_match_detect(&rec, run, &scene, &wide, 16);
        assert!(near >= 10 && clear >= 5, "{run}: {near} lines within the threshold, {clear} clear checked");
    }

    // The colour follows the line's own length: red at or inside d_r = 8 cm,
    // amber to the threshold (25 cm), green beyond; all three shown.
    let (d_r, threshold) = (0.08, 0.25);
    for (e, rows) in &rec.zones {
        let mut seen = HashMap::new();
        for (t, line, colour) in rows {
            let d = dist(&line[0], &line[1]);
            if (d - d_r).abs() < 1e-4 || (d - threshold).abs() < 1e-4 {
                continue; // f32 rounding at a boundary
            }
            let want = if d < d_r {
                RED
            } else if d < threshold {
                AMBER
            } else {
                GREEN
            };
            assert_eq!(*colour, want, "{e} at t = {t}: a line of {:.2} cm", d * 100.0);
            *seen.entry(want).or_insert(0) += 1;
        }
        if e == "/avoidance_off/zones/tool_tip" {
            assert!(seen.len() == 3 && seen.values().all(|n| *n > 100), "{e}: {seen:?}");
        }
    }
}

#[test]
fn a_live_run_and_its_replay_draw_the_same_zone_lines() {
    let dir = tmp("view-live");
    let url = "udpm://239.255.76.67:17996?ttl=0";
    let scene = floor_scene(&dir);
    let (log, live, replayed) = (dir.join("run.lcmlog"), dir.join("live.rrd"), dir.join("replay.rrd"));
    let script = dir.join("down.toml");
    std::fs::write(&script, "[[segment]]\nrate = [0.02, 0.0, -0.05, 0.0, 0.0, 0.0, 0.0]\nduration = 6.0\n")
        .unwrap();
    let monitor = standoff_tests::Monitor::new(url);
    let _arm = spawn("sim-arm", &["--lcm-url", url, "--duration", "11"]);
    assert!(monitor.wait_for("STANDOFF_STATUS", 10.0, |s| !s.is_empty()), "the unit never reported");
    let scene_arg = scene.to_str().unwrap();
    let bridge = Command::new(binary("bridge"))
        .args(["run", "--quiet", "--lcm-url", url, "--scene", scene_arg, "--duration", "8", "--record"])
        .arg(&log)
        .arg("--rrd")
        .arg(&live)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(monitor.wait_for("STANDOFF_COMMAND", 10.0, |s| !s.is_empty()), "the bridge never commanded");
    let _hand = spawn("hand-controller", &["--lcm-url", url, "--script", script.to_str().unwrap()]);
    let out = bridge.wait_with_output().unwrap();
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "bridge run --rrd: {said}");
    // Frames the view could not keep up with are dropped (and said), not
    // waited for: how many is a matter of speed, not asserted here.
    assert!(said.contains("3-D view:"), "{said}");

    let out = Command::new(binary("bridge"))
        .arg("replay")
        .arg(&log)
        .args(["--scene", scene_arg, "--rrd"])
        .arg(&replayed)
        .output()
        .unwrap();
    assert!(out.status.success(), "bridge replay --rrd: {}", String::from_utf8_lossy(&out.stdout));
    let (a, b) = (read(&live), read(&replayed));
    // The live run timed its cycles; the replay has no such plot.
    assert!(a.entities.get("/live/plots/compute_us").is_some_and(|n| *n > 1000), "{:?}", a.entities);
    let mut compared = 0;
    let mut states = HashMap::new();
    for z in ZONES {
        let replay_rows: HashMap<u64, _> =
            b.zones[&format!("/replay/zones/{z}")].iter().map(|r| (r.0.to_bits(), (r.1, r.2))).collect();
        for (t, line, colour) in &a.zones[&format!("/live/zones/{z}")] {
            let Some((l, c)) = replay_rows.get(&t.to_bits()) else { continue };
            assert!(
                l == line && c == colour,
                "{z} at t = {t}: live {line:?} {colour:?}, replayed {l:?} {c:?}"
            );
            compared += 1;
            *states.entry(*colour).or_insert(0) += 1;
        }
    }
    // Most of the live run's cycles (about 3 × 3 000 lines) are compared:
    // the replay answers each status the live run answered.
    assert!(compared > 3 * 1500, "{compared} lines compared");
    assert!(
        states.contains_key(&AMBER) && states.contains_key(&RED),
        "the arm went into the stand-off: {states:?}"
    );
}
