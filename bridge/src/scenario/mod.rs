//! The paper's simulations and experiments as canned scenarios (and the
//! user's own, from a TOML file): run deterministically with avoidance off
//! and on, summarised as JSON against the paper's figures (docs/method.md §9), and
//! plotted in the manner of Figures 15–22.
//!
//! | module | what |
//! |---|---|
//! | [`spec`] | the scenario file format, validated field by field |
//! | [`run`] | the deterministic runs: injected clock, in-process arm unit |
//! | [`metrics`] | clearances, intrusions, tracking errors, perturbation peaks, verdicts |
//! | [`plot`] | the figures (plotters) |
//! | [`realtime`] | the same through sim-arm, bridge run and hand-controller over UDP |
//! | [`render`] | SVG text to outlines and PNG with an embedded font (usvg, resvg) |

pub mod metrics;
pub mod plot;
pub mod popov;
pub mod realtime;
pub mod render;
pub mod run;
pub mod spec;

use spec::ScenarioFile;
use std::path::{Path, PathBuf};

/// The shipped scenarios (`scenarios/*.toml`), in the paper's order.
pub const BUILTIN: [(&str, &str); 9] = [
    ("sim1", include_str!("../../../scenarios/sim1.toml")),
    ("sim2", include_str!("../../../scenarios/sim2.toml")),
    ("sim3", include_str!("../../../scenarios/sim3.toml")),
    ("exp1", include_str!("../../../scenarios/exp1.toml")),
    ("exp2", include_str!("../../../scenarios/exp2.toml")),
    ("exp3", include_str!("../../../scenarios/exp3.toml")),
    ("exp4", include_str!("../../../scenarios/exp4.toml")),
    ("exp5", include_str!("../../../scenarios/exp5.toml")),
    ("exp6", include_str!("../../../scenarios/exp6.toml")),
];

/// A scenario and the folder its relative paths are resolved against.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The scenario.
    pub spec: ScenarioFile,
    /// The folder of its file (built-in scenarios have none).
    pub base: Option<PathBuf>,
}

/// Why a scenario could not be loaded or written.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// No built-in scenario has this name.
    #[error("unknown scenario `{0}` (try --list, or --file FILE)")]
    Unknown(String),
    /// The scenario file is invalid.
    #[error("{0}")]
    Spec(#[from] spec::SpecError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A run failed.
    #[error("{name}: {message}")]
    Run {
        /// The scenario's file (its name when it has none).
        name: String,
        /// What went wrong.
        message: String,
    },
}

/// A shipped scenario by name.
pub fn builtin(name: &str) -> Result<Loaded, ScenarioError> {
    let (n, text) =
        BUILTIN.iter().find(|(n, _)| *n == name).ok_or_else(|| ScenarioError::Unknown(name.into()))?;
    Ok(Loaded { spec: ScenarioFile::parse(text, &format!("scenarios/{n}.toml"))?, base: None })
}

/// A user's scenario file.
pub fn from_file(path: &Path) -> Result<Loaded, ScenarioError> {
    let text = controller::files::read_capped(path, controller::files::MAX_TEXT_FILE)
        .map_err(|source| ScenarioError::Io { path: path.display().to_string(), source })?;
    let spec = ScenarioFile::parse(&text, &path.display().to_string())?;
    Ok(Loaded { spec, base: path.parent().map(Path::to_path_buf) })
}

/// Run a scenario both ways and summarise it.
pub fn evaluate(s: &Loaded) -> Result<(metrics::Summary, run::Run, run::Run), ScenarioError> {
    evaluate_viewed(s, None)
}

/// [`evaluate`], the runs also handed to a view (see [`run::run_viewed`]).
pub fn evaluate_viewed(
    s: &Loaded,
    view: Option<(&standoff_view::Tap, &standoff_view::Tap)>,
) -> Result<(metrics::Summary, run::Run, run::Run), ScenarioError> {
    let err = |message: String| ScenarioError::Run { name: s.spec.label(), message };
    let (off, on) = run::run_viewed(&s.spec, s.base.as_deref(), view).map_err(|e| err(e.to_string()))?;
    let summary = metrics::summarise(&s.spec, &off, &on).map_err(err)?;
    Ok((summary, off, on))
}

/// [`evaluate`] through the real loop over `url` (processes from `bins`).
pub fn evaluate_realtime(
    s: &Loaded,
    url: &str,
    bins: &Path,
) -> Result<(metrics::Summary, run::Run, run::Run), ScenarioError> {
    let err = |message: String| ScenarioError::Run { name: s.spec.label(), message };
    let (off, on) = realtime::run(s, url, bins).map_err(|e| err(e.to_string()))?;
    let summary = metrics::summarise(&s.spec, &off, &on).map_err(err)?;
    Ok((summary, off, on))
}

/// Write `NAME.json` and every plot (SVG and PNG) into `dir`; returns the files written.
pub fn write_outputs(
    s: &Loaded,
    summary: &metrics::Summary,
    off: &run::Run,
    on: &run::Run,
    dir: &Path,
) -> Result<Vec<PathBuf>, ScenarioError> {
    let io = |p: &Path, source| ScenarioError::Io { path: p.display().to_string(), source };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let mut files = Vec::new();
    let json = dir.join(format!("{}.json", s.spec.name));
    let text = serde_json::to_string_pretty(summary)
        .map_err(|e| ScenarioError::Run { name: s.spec.label(), message: e.to_string() })?;
    std::fs::write(&json, text + "\n").map_err(|e| io(&json, e))?;
    files.push(json);
    // The scene as the run with avoidance starts it, for the path plots' obstacles.
    let cycle = match s.spec.kind {
        spec::Kind::Arm => Some(
            run::setup(&s.spec, s.base.as_deref(), true)
                .map_err(|e| ScenarioError::Run { name: s.spec.label(), message: e.to_string() })?
                .0,
        ),
        _ => None,
    };
    let scene = cycle.as_ref().map(|c| plot::SceneView { db: &c.db, arm: c.config.arm });
    // Every scenario's clearance against time, listed or not.
    let clearance = spec::PlotSpec { kind: spec::PlotKind::Clearance, plane: None, coordinates: None };
    let listed = s.spec.plots.iter().any(|p| p.kind == spec::PlotKind::Clearance);
    for p in s.spec.plots.iter().chain((!listed).then_some(&clearance)) {
        let (stem, svg) = plot::draw(p, &s.spec.name, &s.spec.title, off, on, scene.as_ref())
            .map_err(|message| ScenarioError::Run { name: s.spec.label(), message })?;
        render::write(dir, &stem, &svg)
            .map_err(|e| ScenarioError::Run { name: s.spec.label(), message: e.to_string() })?;
        files.push(dir.join(format!("{stem}.svg")));
        files.push(dir.join(format!("{stem}.png")));
    }
    Ok(files)
}
