//! The scenario file format (TOML). A scenario is a scene, a start pose, a
//! reference motion (constant-rate segments in the 7 task coordinates, as a
//! hand controller would send), gains, and the expectations it is held to.
//! The built-in ones are in `scenarios/`; every key, its unit, range and
//! default are in docs/scenario-format.md, with a worked example.
//!
//! ```toml
//! name = "my-case"
//! title = "Tool along +y past a box"
//! figure = "the tool detours, 10 cm kept"     # what the paper (or you) expect
//! scene = "rrc-lab"                            # shipped name, or a path relative to this file
//! arm = "arm0"
//! nullify_teleop = false                       # planned reference (true: teleoperation, Exp. 6)
//! settle = 2.0                                 # seconds after the last segment
//!
//! [start]                                      # tool pose the run starts from
//! position = [1.15, 0.0, 1.30]                 # m, world
//! rpy_deg = [0.0, 0.0, 0.0]
//! # phi_deg = 30.0                             # default: the home pose's arm angle
//!
//! [gains]
//! kp = 0.2
//! ki = 0.2
//!
//! [avoidance]                                  # all optional
//! stand_off = 0.10                             # m, every object (default: the scene's)
//! # d_k, threshold, tool_zone (m), and
//! # zone_rule = "portions" | "paper"            # which obstacles each zone sees
//!
//! [[segment]]                                  # rates: vx vy vz (m/s), wx wy wz (rad/s), φ̇ (rad/s)
//! rate = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0]
//! duration = 4.0
//!
//! [[expect]]
//! metric = "min_clearance"                     # see Metric
//! object = "box"
//! avoidance = true
//! min = 0.095
//!
//! [[plot]]
//! kind = "path"                                # path | coordinates | parts | arm_angle
//! plane = "xy"
//! ```

use serde::Deserialize;

/// Which simulation runs the scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// The full loop: detection, avoidance, configuration control and the
    /// simulated arm unit, in process.
    #[default]
    Arm,
    /// The paper's Simulation 1 (one coordinate at a bounding-box wall).
    Sim1,
    /// The paper's Simulation 2 (the arm angle against a bar).
    Sim2,
    /// The orientation simulation of the paper's Fig. 15c (the tool's
    /// pitch against a bar beside the wrist).
    Sim3,
}

/// Where the arm starts: a tool pose (with an arm angle) or the joints.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Start {
    /// Tool-tip position (m, world).
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    /// Tool orientation, roll/pitch/yaw about world x, y, z (degrees).
    #[serde(default)]
    pub rpy_deg: Option<[f64; 3]>,
    /// Arm angle (degrees); default: the home pose's.
    pub phi_deg: Option<f64>,
    /// Or the joints (degrees) instead of a pose.
    pub q_deg: Option<[f64; 7]>,
}

/// The avoidance gains; by default `bridge run`'s (k_p = 0.2 as the
/// paper's, k_i = 30 s⁻¹: `controller::avoidance::DEFAULT_KI` says why).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsSpec {
    /// k_p.
    #[serde(default = "default_kp")]
    pub kp: f64,
    /// k_i (s⁻¹).
    #[serde(default = "default_ki")]
    pub ki: f64,
    /// Why the gains differ from the paper's, when they do.
    pub why: Option<String>,
}

fn default_kp() -> f64 {
    controller::avoidance::DEFAULT_KP
}

fn default_ki() -> f64 {
    controller::avoidance::DEFAULT_KI
}

impl Default for GainsSpec {
    fn default() -> Self {
        GainsSpec { kp: default_kp(), ki: default_ki(), why: None }
    }
}

/// Avoidance settings that override the scene's or the defaults.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AvoidanceSpec {
    /// d_r (m) for every object (default: each object's, from the scene).
    pub stand_off: Option<f64>,
    /// d_k (m): the intrusion at which the nonlinear gain reaches 1.
    pub d_k: Option<f64>,
    /// Detection threshold (m) (default: the scene's).
    pub threshold: Option<f64>,
    /// D (m): the tool-tip zone's length (default: the scene's).
    pub tool_zone: Option<f64>,
    /// `"portions"` (default) or `"paper"`: which obstacles each zone sees
    /// (`controller::detection::ZoneRule`; default: the scene's).
    pub zone_rule: Option<String>,
    /// The hard clearance guard in the run with avoidance (default on; off
    /// shows the paper's loop alone). The run without avoidance never has it.
    pub guard: Option<bool>,
}

/// One leg of the operator's motion: a constant rate for a time.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// vx, vy, vz (m/s), wx, wy, wz (rad/s, world), φ̇ (rad/s).
    pub rate: [f64; 7],
    /// How long (s).
    pub duration: f64,
}

/// What an expectation measures (on the run with or without avoidance).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// Least distance between the arm and `object` (m).
    MinClearance,
    /// Largest intrusion d_r − d into the safety zone (m): of `object`, or of any.
    MaxIntrusion,
    /// Largest intrusion between `after` and `until` seconds (m): a settled value.
    SettledIntrusion,
    /// Largest |achieved − reference| of `coordinate` (m or rad).
    TrackingError,
    /// Largest tool-position error across the perturbation: |achieved −
    /// reference| with its component along the current perturbation
    /// (commanded − reference) removed (m). The directions avoidance leaves
    /// alone must still be tracked.
    FreeTrackingError,
    /// Largest |commanded − reference| of `coordinate` (m or rad).
    MaxPerturbation,
    /// Largest achieved value of `coordinate` (m or rad).
    MaxAchieved,
    /// |achieved − reference| of `coordinate` at the end (m or rad).
    FinalError,
    /// Largest step of the perturbation in one cycle (m), any coordinate of position.
    MaxPerturbationStep,
}

/// What a check is about, and so what it must do when avoidance does nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// A figure that avoidance produces (a clearance kept, a perturbation
    /// made): run with avoidance disabled, or with gains near zero, it must
    /// fail (`bridge/tests/ablation.rs` holds every shipped one to that).
    #[default]
    Avoidance,
    /// Something avoidance must leave intact (the tool's path, a final
    /// error, a bound on the perturbation's steps): without avoidance it
    /// holds trivially, so it proves nothing about avoidance on its own.
    Tracking,
}

/// An expectation: a metric held to a range, and the figure it comes from.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    /// What is measured.
    pub metric: Metric,
    /// The object it is measured against (for the clearance and intrusion metrics).
    pub object: Option<String>,
    /// 0–6: x, y, z, roll, pitch, yaw, arm angle.
    pub coordinate: Option<usize>,
    /// Which run: with avoidance (default) or without.
    #[serde(default = "yes")]
    pub avoidance: bool,
    /// The least value that passes.
    pub min: Option<f64>,
    /// The greatest value that passes.
    pub max: Option<f64>,
    /// For `settled_intrusion`: from this time (s) …
    pub after: Option<f64>,
    /// … until this one (s; default: the end).
    pub until: Option<f64>,
    /// The paper's figure this holds the metric to.
    pub figure: String,
    /// What the check is about (default: avoidance).
    #[serde(default)]
    pub role: Role,
}

fn yes() -> bool {
    true
}

/// A plot to draw.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// Which plot.
    pub kind: PlotKind,
    /// For `path`: two of x, y, z, e.g. "yz" (horizontal, vertical).
    pub plane: Option<String>,
    /// For `coordinates`: which (0–6).
    pub coordinates: Option<Vec<usize>>,
}

/// The kinds of plot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlotKind {
    /// The tool path in a plane, with and without avoidance.
    Path,
    /// Reference, commanded and achieved coordinates against time.
    Coordinates,
    /// Spring and damper parts of the perturbation, and the intrusion.
    Parts,
    /// The arm angle: reference and achieved, with and without avoidance.
    ArmAngle,
    /// Each object's least distance to the arm against time, with and
    /// without avoidance, with its stand-off d_r and the guard's floor
    /// (drawn for every scenario; listing it changes nothing).
    Clearance,
}

/// A scenario file (`scenarios/*.toml`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Its name (`bridge scenario NAME`).
    pub name: String,
    /// Its title, for reports and plots.
    pub title: String,
    /// The paper's figure for the whole scenario (docs/method.md §9).
    pub figure: String,
    /// Which simulation runs it.
    #[serde(default)]
    pub kind: Kind,
    /// The scene (a built-in name or a path); the full loop needs one.
    pub scene: Option<String>,
    /// The active arm's name in the scene (default: the first).
    pub arm: Option<String>,
    /// Cycle rate (Hz; default 400).
    #[serde(default = "rate")]
    pub rate_hz: f64,
    /// Time after the motion to let the loop settle (s).
    #[serde(default)]
    pub settle: f64,
    /// Teleoperation (Exp. 6): remove the part of the motion into an intruded tool-tip zone; off, the motion is a planned reference (Exp. 1–5).
    #[serde(default)]
    pub nullify_teleop: bool,
    /// Where the arm starts.
    pub start: Option<Start>,
    /// The avoidance gains.
    #[serde(default)]
    pub gains: GainsSpec,
    /// Avoidance overrides.
    #[serde(default)]
    pub avoidance: AvoidanceSpec,
    /// The operator's motion, leg by leg.
    #[serde(default, rename = "segment")]
    pub segments: Vec<Segment>,
    /// What the runs must show.
    #[serde(default, rename = "expect")]
    pub expects: Vec<Expect>,
    /// What to draw.
    #[serde(default, rename = "plot")]
    pub plots: Vec<PlotSpec>,
    /// More obstacles on top of the scene, in the scene format's
    /// `[[object]]` tables (checked when the scene loads).
    #[serde(default, rename = "object")]
    pub objects: Vec<toml::Table>,
    /// More arms on top of the scene, as obstacles (the scene format's
    /// `[[arm]]` tables: name, model, base_xyz, base_rpy, q).
    #[serde(default, rename = "obstacle_arm")]
    pub obstacle_arms: Vec<toml::Table>,
    /// The file's text and name, for the scene loader to check and locate
    /// the `[[object]]` and `[[obstacle_arm]]` tables in it.
    #[serde(skip)]
    pub source: String,
    /// See [`ScenarioFile::source`].
    #[serde(skip)]
    pub file: String,
}

fn rate() -> f64 {
    400.0
}

/// A scenario file that cannot be run, naming the file and the field.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct SpecError {
    /// The file (or the built-in scenario's name).
    pub file: String,
    /// What is wrong, naming the field.
    pub message: String,
}

/// The most cycles one run of a scenario may take (600 s at 400 Hz): each
/// keeps a trace sample (≈ 0.3 kB, and 8 bytes per object).
pub const MAX_CYCLES: usize = 240_000;

/// The most segments a scenario may have.
pub const MAX_SEGMENTS: usize = 1000;

/// The most traced distances (cycles × objects) one run may keep (≈ 190 MB).
pub const MAX_TRACED: usize = 24_000_000;

fn finite(x: f64) -> bool {
    x.is_finite()
}

impl ScenarioFile {
    /// Parse and check a scenario; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, SpecError> {
        let err = |message: String| SpecError { file: file.to_owned(), message };
        let mut s: ScenarioFile =
            toml::from_str(text).map_err(|e| err(e.to_string().trim_end().to_owned()))?;
        s.source = text.to_owned();
        s.file = file.to_owned();
        s.check_header()
            .and_then(|()| s.check_start())
            .and_then(|()| s.check_gains())
            .and_then(|()| s.check_segments())
            .and_then(|()| s.check_expects())
            .and_then(|()| s.check_plots())
            .map_err(err)?;
        Ok(s)
    }

    /// Name, rate, settle time, and what an arm scenario needs.
    fn check_header(&self) -> Result<(), String> {
        if self.name.trim().is_empty() || self.name.contains(['/', '\\']) {
            return Err(format!("name: `{}` must be a non-empty file-name-safe word", self.name));
        }
        if !(self.rate_hz.is_finite() && (10.0..=10_000.0).contains(&self.rate_hz)) {
            return Err(format!("rate_hz: {} must be in [10, 10000]", self.rate_hz));
        }
        if !(self.settle.is_finite() && (0.0..=600.0).contains(&self.settle)) {
            return Err(format!("settle: {} must be in [0, 600] s", self.settle));
        }
        if self.kind == Kind::Arm {
            if self.scene.is_none() {
                return Err("scene: required for an arm scenario".into());
            }
            if self.start.is_none() {
                return Err("start: required for an arm scenario ([start] position, rpy_deg)".into());
            }
            if self.segments.is_empty() {
                return Err("segment: an arm scenario needs at least one [[segment]]".into());
            }
        }
        Ok(())
    }

    /// The start: a pose or joints, finite.
    fn check_start(&self) -> Result<(), String> {
        if let Some(st) = &self.start {
            let pose = st.position.is_some() && st.rpy_deg.is_some();
            if pose == st.q_deg.is_some() || (!pose && (st.position.is_some() || st.rpy_deg.is_some())) {
                return Err(
                    "start: give either position and rpy_deg (and optionally phi_deg), or q_deg".into()
                );
            }
            let all = st
                .position
                .iter()
                .flatten()
                .chain(st.rpy_deg.iter().flatten())
                .chain(st.q_deg.iter().flatten());
            if !(all.copied().all(finite) && st.phi_deg.is_none_or(finite)) {
                return Err("start: position, rpy_deg, phi_deg and q_deg must be finite".into());
            }
        }
        Ok(())
    }

    /// The loop gains and the avoidance settings.
    fn check_gains(&self) -> Result<(), String> {
        for (name, g) in [("gains.kp", self.gains.kp), ("gains.ki", self.gains.ki)] {
            if !(g.is_finite() && g >= 0.0) {
                return Err(format!("{name}: {g} must be finite and ≥ 0"));
            }
        }
        // The loop must be Popov-stable with the inner loop we state, as
        // `bridge run` requires (eqs. 19–21; docs/avoidance.md).
        let (kp, ki) = (self.gains.kp, self.gains.ki);
        use controller::avoidance::stability::{INNER_A, INNER_B, Loop};
        match Loop::new(INNER_A, INNER_B, kp, ki) {
            Ok(l) => {
                let popov = l.popov();
                if !popov.gain_range_stable {
                    return Err(format!(
                        "gains: kp = {kp}, ki = {ki} s⁻¹ give k_max = {:.3} ≤ 1, outside the Popov-stable range for the inner loop a = {INNER_A}, b = {INNER_B} (`bridge stability --a {INNER_A} --b {INNER_B} --kp {kp} --ki {ki}`)",
                        popov.k_max.unwrap_or(f64::INFINITY)
                    ));
                }
            }
            Err(e) => return Err(format!("gains: {e}")),
        }
        let a = &self.avoidance;
        // Lengths in metres, each with the largest value that can mean
        // anything for an arm's workspace (a value in cm is caught here).
        for (name, v, most) in [
            ("avoidance.stand_off", a.stand_off, 1.0),
            ("avoidance.d_k", a.d_k, 0.1),
            ("avoidance.threshold", a.threshold, 3.0),
            ("avoidance.tool_zone", a.tool_zone, 1.0),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(format!("{name}: {v} must be finite and > 0 (m)"));
                }
                if v > most {
                    return Err(format!("{name}: {v} m is beyond {most} m (scenario lengths are in metres)"));
                }
            }
        }
        if let (Some(d), Some(t)) = (a.stand_off, a.threshold)
            && d > t
        {
            return Err(format!(
                "avoidance.stand_off: {d} m is beyond avoidance.threshold {t} m: no obstacle would be seen before its stand-off"
            ));
        }
        if let Some(r) = &a.zone_rule
            && !matches!(r.as_str(), "portions" | "paper")
        {
            return Err(format!("avoidance.zone_rule: `{r}` is not one of portions, paper"));
        }
        Ok(())
    }

    /// Each segment's duration and rates, within the bridge's limits; the
    /// whole run within [`MAX_CYCLES`] (its traces are kept in memory).
    fn check_segments(&self) -> Result<(), String> {
        if self.segments.len() > MAX_SEGMENTS {
            return Err(format!("segment: {} segments, at most {MAX_SEGMENTS}", self.segments.len()));
        }
        let total = self.motion_time() + self.settle;
        let cycles = total * self.rate_hz;
        if !(cycles <= MAX_CYCLES as f64) {
            return Err(format!(
                "the segments and settle last {total:.1} s, {cycles:.0} cycles at {} Hz: at most {MAX_CYCLES} cycles (600 s at 400 Hz), as every cycle's trace is kept in memory",
                self.rate_hz
            ));
        }
        for (i, seg) in self.segments.iter().enumerate() {
            if !(seg.duration.is_finite() && seg.duration > 0.0 && seg.duration <= 600.0) {
                return Err(format!("segment {}: duration {} must be in (0, 600] s", i + 1, seg.duration));
            }
            if !seg.rate.iter().all(|x| finite(*x)) {
                return Err(format!("segment {}: rate must be finite", i + 1));
            }
            let (v, w) = (
                (seg.rate[0].powi(2) + seg.rate[1].powi(2) + seg.rate[2].powi(2)).sqrt(),
                (seg.rate[3].powi(2) + seg.rate[4].powi(2) + seg.rate[5].powi(2)).sqrt(),
            );
            if v > 0.25 || w > 1.0 || seg.rate[6].abs() > 1.0 {
                return Err(format!(
                    "segment {}: rate beyond the bridge's limits (0.25 m/s, 1 rad/s)",
                    i + 1
                ));
            }
        }
        Ok(())
    }

    /// Each check: a bound, and what its metric needs.
    fn check_expects(&self) -> Result<(), String> {
        if self.expects.is_empty() {
            return Err(
                "expect: none given: a scenario without a check would always pass; add an [[expect]]".into(),
            );
        }
        for (i, e) in self.expects.iter().enumerate() {
            let at = |m: &str| format!("expect {}: {m}", i + 1);
            if e.min.is_none() && e.max.is_none() {
                return Err(at("give min, max or both"));
            }
            if e.min.into_iter().chain(e.max).any(|x| !x.is_finite()) {
                return Err(at("min and max must be finite"));
            }
            if let (Some(lo), Some(hi)) = (e.min, e.max)
                && lo > hi
            {
                return Err(at(&format!("min {lo} > max {hi}: no value could pass")));
            }
            let needs_coord = matches!(
                e.metric,
                Metric::TrackingError | Metric::MaxPerturbation | Metric::MaxAchieved | Metric::FinalError
            );
            match e.coordinate {
                Some(c) if c > 6 => return Err(at(&format!("coordinate {c} must be 0–6"))),
                None if needs_coord => return Err(at("this metric needs `coordinate` (0–6)")),
                _ => {}
            }
            if e.metric == Metric::MinClearance && e.object.is_none() && self.kind == Kind::Arm {
                return Err(at("min_clearance needs `object`"));
            }
            if e.metric == Metric::SettledIntrusion && e.after.is_none() {
                return Err(at("settled_intrusion needs `after` (s)"));
            }
        }
        Ok(())
    }

    /// Each plot's plane and coordinates.
    fn check_plots(&self) -> Result<(), String> {
        for (i, p) in self.plots.iter().enumerate() {
            if p.kind == PlotKind::Path {
                let ok = p.plane.as_deref().is_some_and(|pl| {
                    pl.len() == 2
                        && pl.chars().all(|c| "xyz".contains(c))
                        && pl.as_bytes()[0] != pl.as_bytes()[1]
                });
                if !ok {
                    return Err(format!("plot {}: plane must be two of x, y, z, e.g. \"yz\"", i + 1));
                }
            }
            if let Some(cs) = &p.coordinates
                && cs.iter().any(|c| *c > 6)
            {
                return Err(format!("plot {}: coordinates must be 0–6", i + 1));
            }
        }
        Ok(())
    }

    /// What names the scenario in errors: its file, else its name.
    pub fn label(&self) -> String {
        if self.file.is_empty() { self.name.clone() } else { self.file.clone() }
    }

    /// The extra objects and arms as scene TOML.
    pub fn objects_toml(&self) -> String {
        let mut t = toml::Table::new();
        for (key, list) in [("object", &self.objects), ("arm", &self.obstacle_arms)] {
            if !list.is_empty() {
                t.insert(
                    key.into(),
                    toml::Value::Array(list.iter().cloned().map(toml::Value::Table).collect()),
                );
            }
        }
        toml::to_string(&t).unwrap_or_default()
    }

    /// Total reference time (s).
    pub fn motion_time(&self) -> f64 {
        self.segments.iter().map(|s| s.duration).sum()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // ok: unit test
    use super::*;

    const GOOD: &str = r#"
name = "t"
title = "t"
figure = "f"
scene = "rrc-lab"
[start]
position = [1.0, 0.0, 1.0]
rpy_deg = [0.0, 0.0, 0.0]
[[segment]]
rate = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0]
duration = 2.0
[[expect]]
metric = "min_clearance"
object = "window"
min = 0.09
figure = "10 cm kept"
"#;

    #[test]
    fn a_good_file_parses_with_bridge_runs_gains_by_default() {
        let s = ScenarioFile::parse(GOOD, "t.toml").unwrap(); // ok: unit test
        // docs/scenario-format.md: k_p 0.2, k_i 30 s⁻¹, as `bridge run --help` says.
        assert_eq!((s.gains.kp, s.gains.ki), (0.2, 30.0));
        assert_eq!(s.motion_time(), 2.0);
        assert!(!s.nullify_teleop);
    }

    #[test]
    fn bad_files_name_the_file_and_the_field() {
        let cases = [
            (GOOD.replace("title = \"t\"\n", ""), "title"),
            (GOOD.replace("duration = 2.0", "duration = -1.0"), "segment 1: duration"),
            (GOOD.replace("min = 0.09", ""), "expect 1: give min"),
            (GOOD.replace("metric = \"min_clearance\"", "metric = \"closeness\""), "closeness"),
            (GOOD.replace("rate = [0.0, 0.05,", "rate = [0.0, 5.0,"), "segment 1: rate beyond"),
            (GOOD.replace("[start]", "[start]\nspeed = 3"), "speed"),
            (GOOD.replace("position = [1.0, 0.0, 1.0]", "position = [1.0, 0.0]"), "position"),
            (
                GOOD.replace("position = [1.0, 0.0, 1.0]", "q_deg = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"),
                "start: give either",
            ),
            (GOOD.replace("scene = \"rrc-lab\"\n", ""), "scene: required"),
            (GOOD.replace("name = \"t\"", "name = \"../x\""), "name:"),
            (format!("{GOOD}\n[gains]\nkp = -1.0\n"), "gains.kp"),
            (format!("{GOOD}\n[gains]\nkp = 0.2\nki = 500.0\n"), "outside the Popov-stable range"),
            (GOOD.replace("min = 0.09", "min = 0.09\nmax = 0.05"), "expect 1: min 0.09 > max 0.05"),
            (GOOD[..GOOD.find("[[expect]]").unwrap()].to_string(), "expect: none given"), // ok: GOOD, this test's constant, holds an [[expect]]
            (format!("{GOOD}\n[avoidance]\nthreshold = 40.0\n"), "avoidance.threshold: 40 m is beyond 3 m"),
            (
                format!("{GOOD}\n[avoidance]\nstand_off = 0.3\nthreshold = 0.2\n"),
                "beyond avoidance.threshold",
            ),
            (format!("{GOOD}\n[[plot]]\nkind = \"path\"\nplane = \"xx\"\n"), "plot 1: plane"),
        ];
        for (text, needle) in cases {
            let e = ScenarioFile::parse(&text, "mine.toml").unwrap_err().to_string();
            assert!(e.starts_with("mine.toml: "), "{e}");
            assert!(e.contains(needle), "wanted `{needle}` in: {e}");
        }
    }
}
