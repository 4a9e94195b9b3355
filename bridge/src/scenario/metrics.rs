//! What a scenario's runs measured, and the verdict against its figures.

use super::run::Run;
use super::spec::{Expect, Metric, Role, ScenarioFile};
use serde::Serialize;

/// Per object, with avoidance on and off.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectSummary {
    /// The object's name.
    pub object: String,
    /// Its stand-off d_r (m).
    pub stand_off_m: f64,
    /// Least distance to the arm (m); null when never within the threshold.
    pub min_clearance_on_m: Option<f64>,
    /// As `min_clearance_on_m`, avoidance off.
    pub min_clearance_off_m: Option<f64>,
    /// Largest intrusion d_r − d into the safety zone (m; 0 when never inside).
    pub max_intrusion_on_m: f64,
    /// As `max_intrusion_on_m`, avoidance off.
    pub max_intrusion_off_m: f64,
}

/// One expectation, measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// What is measured.
    pub metric: Metric,
    /// The object it is measured against, when it names one.
    pub object: Option<String>,
    /// The task coordinate (0..7: x, y, z, roll, pitch, yaw, φ), when it names one.
    pub coordinate: Option<usize>,
    /// Measured in the run with avoidance on (true) or off.
    pub avoidance: bool,
    /// The measured value (m, rad or s, as the metric).
    pub value: f64,
    /// The least value that passes.
    pub min: Option<f64>,
    /// The greatest value that passes.
    pub max: Option<f64>,
    /// Whether the value lies within [min, max].
    pub pass: bool,
    /// Whether it is about avoidance or about tracking (see [`Role`]).
    pub role: Role,
    /// The paper's figure it is held to.
    pub figure: String,
}

/// The JSON summary of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The scenario's name (`bridge scenario NAME`).
    pub name: String,
    /// Its title.
    pub title: String,
    /// The paper's figure it reproduces.
    pub figure: String,
    /// The gains k_p and k_i it ran with.
    pub gains: [f64; 2],
    /// Why those gains, when the scenario says.
    pub gains_why: Option<String>,
    /// Whether every check passed.
    pub pass: bool,
    /// Per object, clearances and intrusions.
    pub objects: Vec<ObjectSummary>,
    /// Largest |achieved − reference| per coordinate (m, rad), avoidance on / off.
    pub tracking_error_on: [f64; 7],
    /// As `tracking_error_on`, avoidance off.
    pub tracking_error_off: [f64; 7],
    /// Largest |commanded − reference| per coordinate (m, rad), avoidance on.
    pub perturbation_peak: [f64; 7],
    /// Largest spring and damper parts per zone (tool tip, wrist, elbow), m.
    pub spring_peak: [f64; 3],
    /// As `spring_peak`, the damper parts.
    pub damper_peak: [f64; 3],
    /// Commands the arm unit refused (on, off): should both be 0.
    pub unit_refusals: [u64; 2],
    /// Cycles in which the hard guard cut the step, avoidance on (must be 0:
    /// the paper's method keeps the stand-off by itself). Off, the guard is off.
    pub guard_cycles: u64,
    /// Every expectation, measured.
    pub checks: Vec<Check>,
}

fn angle_diff(i: usize, a: f64, b: f64) -> f64 {
    if i >= 3 { controller::arm_angle::wrap(a - b).abs() } else { (a - b).abs() }
}

fn peak(run: &Run, f: impl Fn(&super::run::Sample) -> [f64; 7]) -> [f64; 7] {
    let mut out = [0.0f64; 7];
    for s in &run.samples {
        let v = f(s);
        for i in 0..7 {
            if v[i].is_finite() {
                out[i] = out[i].max(v[i]);
            }
        }
    }
    out
}

fn tracking(run: &Run) -> [f64; 7] {
    peak(run, |s| std::array::from_fn(|i| angle_diff(i, s.achieved[i], s.reference[i])))
}

fn min_clearance(run: &Run, object: usize) -> Option<f64> {
    let m = run.distance.iter().filter_map(|d| d.get(object)).fold(f64::INFINITY, |m, x| m.min(*x));
    m.is_finite().then_some(m)
}

fn max_intrusion(run: &Run, object: Option<usize>, after: f64, until: f64) -> f64 {
    let mut m = 0.0f64;
    for (s, d) in run.samples.iter().zip(&run.distance) {
        if s.t < after || s.t > until {
            continue;
        }
        for (j, x) in d.iter().enumerate() {
            if object.is_none_or(|o| o == j) && x.is_finite() {
                m = m.max(run.stand_off[j] - x);
            }
        }
    }
    m
}

fn measure(e: &Expect, run: &Run) -> Result<f64, String> {
    let object = match &e.object {
        Some(name) => Some(
            run.objects
                .iter()
                .position(|o| o == name)
                .ok_or_else(|| format!("object `{name}` is not in the scene"))?,
        ),
        None => None,
    };
    let c = e.coordinate.unwrap_or(0);
    Ok(match e.metric {
        Metric::MinClearance => {
            let o = object.unwrap_or(0);
            min_clearance(run, o).unwrap_or(f64::INFINITY)
        }
        Metric::MaxIntrusion => max_intrusion(run, object, f64::NEG_INFINITY, f64::INFINITY),
        Metric::SettledIntrusion => {
            max_intrusion(run, object, e.after.unwrap_or(0.0), e.until.unwrap_or(f64::INFINITY))
        }
        Metric::TrackingError => tracking(run)[c],
        Metric::FreeTrackingError => run
            .samples
            .iter()
            .map(|s| {
                let v = |a: &[f64; 7]| controller::Vec3::new(a[0], a[1], a[2]);
                let e = v(&s.achieved) - v(&s.reference);
                let p = v(&s.commanded) - v(&s.reference);
                let n = p.norm();
                if n > 1e-4 { (e - p * (e.dot(&p) / (n * n))).norm() } else { e.norm() }
            })
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max),
        Metric::MaxPerturbation => {
            peak(run, |s| std::array::from_fn(|i| angle_diff(i, s.commanded[i], s.reference[i])))[c]
        }
        Metric::MaxAchieved => run.samples.iter().map(|s| s.achieved[c]).fold(f64::NEG_INFINITY, f64::max),
        Metric::FinalError => {
            run.samples.last().map_or(f64::NAN, |s| angle_diff(c, s.achieved[c], s.reference[c]))
        }
        Metric::MaxPerturbationStep => run
            .samples
            .windows(2)
            .map(|w| {
                let p = |s: &super::run::Sample| {
                    controller::Vec3::new(
                        s.commanded[0] - s.reference[0],
                        s.commanded[1] - s.reference[1],
                        s.commanded[2] - s.reference[2],
                    )
                };
                (p(&w[1]) - p(&w[0])).norm()
            })
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max),
    })
}

/// Summarise both runs and hold them to the scenario's expectations.
pub fn summarise(spec: &ScenarioFile, off: &Run, on: &Run) -> Result<Summary, String> {
    let objects = on
        .objects
        .iter()
        .enumerate()
        .filter(|(j, _)| min_clearance(on, *j).is_some() || min_clearance(off, *j).is_some())
        .map(|(j, name)| ObjectSummary {
            object: name.clone(),
            stand_off_m: on.stand_off[j],
            min_clearance_on_m: min_clearance(on, j),
            min_clearance_off_m: min_clearance(off, j),
            max_intrusion_on_m: max_intrusion(on, Some(j), f64::NEG_INFINITY, f64::INFINITY),
            max_intrusion_off_m: max_intrusion(off, Some(j), f64::NEG_INFINITY, f64::INFINITY),
        })
        .collect();
    let mut checks = Vec::new();
    for (i, e) in spec.expects.iter().enumerate() {
        let run = if e.avoidance { on } else { off };
        let value = measure(e, run).map_err(|m| format!("expect {}: {m}", i + 1))?;
        let pass = e.min.is_none_or(|m| value >= m) && e.max.is_none_or(|m| value <= m);
        checks.push(Check {
            metric: e.metric,
            object: e.object.clone(),
            coordinate: e.coordinate,
            avoidance: e.avoidance,
            value,
            min: e.min,
            max: e.max,
            pass,
            role: e.role,
            figure: e.figure.clone(),
        });
    }
    let parts = |f: fn(&super::run::Sample) -> [f64; 3]| {
        let mut m = [0.0f64; 3];
        for s in &on.samples {
            for (k, v) in f(s).iter().enumerate() {
                if v.is_finite() {
                    m[k] = m[k].max(v.abs());
                }
            }
        }
        m
    };
    let pass = checks.iter().all(|c| c.pass) && on.refusals == 0 && off.refusals == 0 && on.guard_cycles == 0;
    Ok(Summary {
        name: spec.name.clone(),
        title: spec.title.clone(),
        figure: spec.figure.clone(),
        gains: [spec.gains.kp, spec.gains.ki],
        gains_why: spec.gains.why.clone(),
        pass,
        objects,
        tracking_error_on: tracking(on),
        tracking_error_off: tracking(off),
        perturbation_peak: peak(on, |s| {
            std::array::from_fn(|i| angle_diff(i, s.commanded[i], s.reference[i]))
        }),
        spring_peak: parts(|s| s.spring),
        damper_peak: parts(|s| s.damper),
        unit_refusals: [on.refusals, off.refusals],
        guard_cycles: on.guard_cycles,
        checks,
    })
}

/// A check's value as a reader of the paper reads it: cm for lengths,
/// degrees for angles.
fn shown(c: &Check) -> String {
    let angle = match c.metric {
        Metric::TrackingError | Metric::MaxPerturbation | Metric::MaxAchieved | Metric::FinalError => {
            c.coordinate.unwrap_or(0) >= 3
        }
        _ => false,
    };
    let bound =
        |v: f64| if angle { format!("{:.2}°", v.to_degrees()) } else { format!("{:.2} cm", v * 100.0) };
    let limit = match (c.min, c.max) {
        (Some(a), Some(b)) => format!(" in [{}, {}]", bound(a), bound(b)),
        (Some(a), None) => format!(" ≥ {}", bound(a)),
        (None, Some(b)) => format!(" ≤ {}", bound(b)),
        (None, None) => String::new(),
    };
    let what =
        serde_json::to_value(c.metric).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default();
    format!(
        "{} {what}{}{} {}{limit}",
        if c.avoidance { "on:" } else { "off:" },
        c.object.as_ref().map(|o| format!(" {o}")).unwrap_or_default(),
        c.coordinate.map(|i| format!(" [{i}]")).unwrap_or_default(),
        bound(c.value),
    )
}

/// The paper-against-ours table (Markdown) of a set of summaries: each
/// scenario's figure, every check's value and bound, and its verdict. The
/// README shows it, and a test holds the README to a fresh run.
pub fn table(summaries: &[Summary]) -> String {
    let mut out = String::from(
        "| scenario | the paper's figure | ours: every check (value, bound) | pass |\n|---|---|---|---|\n",
    );
    for s in summaries {
        let checks: Vec<String> = s.checks.iter().map(shown).collect();
        out.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            s.name,
            s.figure,
            checks.join("; "),
            if s.pass { "✓" } else { "✗" }
        ));
    }
    out
}
