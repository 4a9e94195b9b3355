//! The same scenario through the real loop: `sim-arm`, `bridge run` and
//! `hand-controller` as processes over UDP multicast, on the wall clock.
//! The bridge publishes its reports every cycle; they are recorded here and
//! turned into the same [`Run`]s as the in-process runs, so the same
//! metrics and verdicts apply. The numbers differ a little (the processes
//! start and stop on the wall clock, the reports are decoded from the
//! wire); the verdicts must not.

use super::Loaded;
use super::run::{Run, Sample, setup};
use super::spec::{Kind, ScenarioFile};
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::{AvoidanceReport, DetectionReport};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Why a real-time run failed.
#[derive(Debug, thiserror::Error)]
pub enum RealtimeError {
    /// A simulation without an arm (the name).
    #[error("{0} is a single-coordinate simulation with no arm: it has no wire loop to run through")]
    NoArm(String),
    /// The processes could not be set up.
    #[error("{0}")]
    Setup(String),
    /// Starting or talking to a process failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// No report arrived on the channel named.
    #[error("no reports arrived from the bridge on {0}")]
    Silent(String),
}

struct Kid(Child);

impl Drop for Kid {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> RealtimeError {
    let what = what.into();
    move |source| RealtimeError::Io { what, source }
}

fn spawn(bin: &Path, args: &[String]) -> Result<Kid, RealtimeError> {
    Command::new(bin)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map(Kid)
        .map_err(io(format!("starting {}", bin.display())))
}

/// The scene as one file: the scene's text plus the scenario's additions.
fn scene_file(l: &Loaded, dir: &Path) -> Result<PathBuf, RealtimeError> {
    let name = super::run::scene_path(&l.spec, l.base.as_deref())
        .ok_or_else(|| RealtimeError::Setup("no scene".into()))?;
    let text = match controller::scene::builtin_text(&name) {
        Some(t) => t.to_owned(),
        None => std::fs::read_to_string(&name).map_err(io(format!("reading {name}")))?,
    };
    let p = dir.join("scene.toml");
    std::fs::write(&p, format!("{text}\n{}", l.spec.objects_toml())).map_err(io("writing the scene"))?;
    Ok(p)
}

fn script_file(l: &Loaded, dir: &Path) -> Result<PathBuf, RealtimeError> {
    let mut text = String::new();
    for s in &l.spec.segments {
        let r: Vec<String> = s.rate.iter().map(|x| format!("{x:e}")).collect();
        text.push_str(&format!("[[segment]]\nrate = [{}]\nduration = {}\n\n", r.join(", "), s.duration));
    }
    if l.spec.settle > 0.0 {
        text.push_str(&format!(
            "[[segment]]\nrate = [0, 0, 0, 0, 0, 0, 0]\nduration = {}\nenable = false\n",
            l.spec.settle
        ));
    }
    let p = dir.join("script.toml");
    std::fs::write(&p, text).map_err(io("writing the teleop script"))?;
    Ok(p)
}

/// One run over the wire, with avoidance on or off.
fn one(l: &Loaded, avoidance: bool, url: &str, bins: &Path, dir: &Path) -> Result<Run, RealtimeError> {
    let spec = &l.spec;
    let (cycle, _, q0) =
        setup(spec, l.base.as_deref(), avoidance).map_err(|e| RealtimeError::Setup(e.to_string()))?;
    let arm = &cycle.db.arms[cycle.config.arm];
    let objects: Vec<String> = cycle.db.objects.iter().map(|o| o.name.clone()).collect();
    let stand_off: Vec<f64> =
        cycle.db.objects.iter().map(|o| spec.avoidance.stand_off.unwrap_or(o.stand_off)).collect();
    let scene = scene_file(l, dir)?;
    let script = script_file(l, dir)?;
    let total = spec.motion_time() + spec.settle;
    let q0s: Vec<String> = q0.iter().map(|x| format!("{x:e}")).collect();
    let s = |x: &str| x.to_owned();
    let mut socket = LcmSocket::open(&LcmUrl::parse(url).map_err(|e| RealtimeError::Setup(e.to_string()))?)
        .map_err(|e| RealtimeError::Setup(e.to_string()))?;
    let _arm = spawn(
        &bins.join("sim-arm"),
        &[
            s("--arm"),
            arm.model.name.clone(),
            s("--q0"),
            q0s.join(","),
            s("--lcm-url"),
            s(url),
            s("--duration"),
            format!("{}", total + 4.0),
        ],
    )?;
    // The bridge starts once the unit streams.
    wait_for(&mut socket, "STANDOFF_STATUS");
    let mut args = bridge_args(spec, url, &scene, &arm.name, avoidance, total);
    let stats = dir.join(if avoidance { "bridge-on.json" } else { "bridge-off.json" });
    args.extend([s("--stats-json"), stats.display().to_string()]);
    let exe = std::env::current_exe().map_err(io("finding the bridge binary"))?;
    let mut bridge = spawn(&exe, &args)?;
    // The script starts once the bridge answers the unit (its first report);
    // the reports are recorded while the hand controller plays it.
    wait_for(&mut socket, "STANDOFF_TIMING");
    let mut hc = spawn(
        &bins.join("hand-controller"),
        &[s("--lcm-url"), s(url), s("--script"), script.display().to_string(), s("--rate"), s("100")],
    )?;
    let mut run = Run { avoidance, objects, stand_off, ..Run::default() };
    record(&mut socket, &mut run, spec, total);
    let _ = hc.0.wait();
    let _ = bridge.0.wait();
    if let Ok(text) = std::fs::read_to_string(&stats)
        && let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
    {
        eprintln!(
            "  avoidance {}: the bridge ran {} cycles, {} missed, {} re-syncs; response p99 {} µs",
            if avoidance { "on" } else { "off" },
            v["cycles"],
            v["missed"],
            v["reseeds"],
            v["response_us"]["p99"]
        );
    }
    if run.samples.is_empty() {
        return Err(RealtimeError::Silent(url.to_owned()));
    }
    Ok(run)
}

/// `bridge run`'s arguments for `spec` (avoidance and the guard both off
/// for the run without avoidance, as in process).
fn bridge_args(
    spec: &ScenarioFile,
    url: &str,
    scene: &Path,
    arm: &str,
    avoidance: bool,
    total: f64,
) -> Vec<String> {
    let s = |x: &str| x.to_owned();
    let a = &spec.avoidance;
    let mut args = vec![
        s("run"),
        s("--lcm-url"),
        s(url),
        s("--scene"),
        scene.display().to_string(),
        s("--arm"),
        arm.to_owned(),
        s("--kp"),
        spec.gains.kp.to_string(),
        s("--ki"),
        spec.gains.ki.to_string(),
        s("--report-every"),
        s("1"),
        s("--duration"),
        format!("{}", total + 2.5),
        s("--d-k"),
        a.d_k.unwrap_or(controller::avoidance::AvoidanceParams::default().loops.d_k).to_string(),
    ];
    for (flag, v) in
        [("--stand-off", a.stand_off), ("--threshold", a.threshold), ("--tool-zone", a.tool_zone)]
    {
        if let Some(v) = v {
            args.extend([s(flag), v.to_string()]);
        }
    }
    if !avoidance {
        // As in process: the run without avoidance is without the guard too.
        args.push(s("--no-avoidance"));
    }
    if !avoidance || a.guard == Some(false) {
        args.push(s("--no-guard"));
    }
    if let Some(r) = &a.zone_rule {
        args.extend([s("--zone-rule"), r.clone()]);
    }
    if !spec.nullify_teleop {
        args.push(s("--no-nullify"));
    }
    args
}

/// The bridge's reports, paired by cycle (detection with avoidance), into
/// `run`'s samples until the run's time (plus a second) is over.
fn record(socket: &mut LcmSocket, run: &mut Run, spec: &ScenarioFile, total: f64) {
    let start = Instant::now();
    let mut det: HashMap<i64, DetectionReport> = HashMap::new();
    let mut t0: Option<i64> = None;
    while start.elapsed().as_secs_f64() < total + 1.0 {
        let Some(m) = socket.recv(Duration::from_millis(50)) else { continue };
        if m.channel == "STANDOFF_DETECTION" {
            if let Ok(d) = standoff_lcm::decode::<DetectionReport>(m.data) {
                det.insert(d.cycle, d);
            }
        } else if m.channel == "STANDOFF_AVOIDANCE"
            && let Ok(r) = standoff_lcm::decode::<AvoidanceReport>(m.data)
            && let Some(d) = det.remove(&r.cycle)
        {
            let t = (r.utime - *t0.get_or_insert(r.utime)) as f64 * 1e-6;
            let mut dist = vec![f64::INFINITY; run.objects.len()];
            for p in &d.within {
                if let Some(j) = run.objects.iter().position(|o| *o == p.object) {
                    dist[j] = dist[j].min(p.distance);
                }
            }
            let intrusion = std::array::from_fn(|z| {
                d.zone(z).map_or(f64::NAN, |p| spec.avoidance.stand_off.unwrap_or(p.stand_off) - p.distance)
            });
            run.distance.push(dist);
            run.samples.push(Sample {
                t,
                reference: r.reference,
                commanded: r.commanded,
                achieved: r.achieved,
                intrusion,
                spring: r.spring,
                damper: r.damper,
                applying: r.applying,
            });
        }
    }
}

/// Wait (at most 10 s) for a message on `channel`: a process is up.
/// The run goes on either way; a process that never came up shows as a
/// run without samples.
fn wait_for(socket: &mut LcmSocket, channel: &str) {
    let up = Instant::now();
    while up.elapsed() < Duration::from_secs(10) {
        if socket.recv(Duration::from_millis(50)).is_some_and(|m| m.channel == channel) {
            return;
        }
    }
}

/// Both runs of an arm scenario over the wire: (without, with avoidance).
/// `bins` is the folder holding `sim-arm` and `hand-controller`.
pub fn run(l: &Loaded, url: &str, bins: &Path) -> Result<(Run, Run), RealtimeError> {
    if l.spec.kind != Kind::Arm {
        return Err(RealtimeError::NoArm(l.spec.name.clone()));
    }
    let dir = std::env::temp_dir().join(format!("standoff-realtime-{}-{}", l.spec.name, std::process::id()));
    std::fs::create_dir_all(&dir).map_err(io("creating a scratch folder"))?;
    let off = one(l, false, url, bins, &dir)?;
    let on = one(l, true, url, bins, &dir)?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok((off, on))
}
