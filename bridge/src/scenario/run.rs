//! Running a scenario deterministically: simulated time (an injected clock:
//! cycle k is at t = k/rate), the bridge's own [`Cycle`] against the
//! reference arm unit model ([`sim_arm::unit::ArmUnit`]), teleop rates from
//! the scenario's segments — no sockets, no wall clock, so a run is the
//! same on every machine. `sim1` and `sim2` run the paper's single-
//! coordinate simulations (`controller::avoidance::sim`).

use super::spec::{Kind, ScenarioFile};
use crate::cycle::{Cycle, CycleConfig};
use controller::avoidance::sim::{Sim1, Sim2, Sim3, Trace};
use controller::avoidance::{AvoidanceParams, Gains};
use controller::config_control::{self, Params, TaskTarget};
use controller::detection::ZoneRule;
use controller::guard::GuardParams;
use controller::scene::Scene;
use controller::{JointVector, Vec3, so3};
use sim_arm::unit::{ArmUnit, UnitParams};
use standoff_lcm::types::{ServoStatus, TeleopCommand};

/// One cycle's record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Time since the run's start (s).
    pub t: f64,
    /// Task coordinates x, y, z (m), roll, pitch, yaw (rad), φ (rad).
    pub reference: [f64; 7],
    /// The commanded coordinates (reference + perturbation).
    pub commanded: [f64; 7],
    /// The achieved coordinates (of the unit's measured joints).
    pub achieved: [f64; 7],
    /// Per zone (tool tip, wrist, elbow): the intrusion d_r − d (m, NaN when no
    /// obstacle is near).
    pub intrusion: [f64; 3],
    /// The spring parts per zone (m).
    pub spring: [f64; 3],
    /// The damper parts per zone (m).
    pub damper: [f64; 3],
    /// Whether any perturbation was non-zero.
    pub applying: bool,
}

/// One run (avoidance on or off).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Run {
    /// Avoidance on (true) or off.
    pub avoidance: bool,
    /// One sample per cycle.
    pub samples: Vec<Sample>,
    /// Object names (the scene's, or the simulation's one obstacle).
    pub objects: Vec<String>,
    /// Stand-off d_r of each object (m).
    pub stand_off: Vec<f64>,
    /// Per sample, per object: the least distance to the arm (m; +∞ when
    /// beyond the detection threshold).
    pub distance: Vec<Vec<f64>>,
    /// Commands the arm unit refused (a jump or a limit): should be 0.
    pub refusals: u64,
    /// Cycles in which the hard guard cut the step (should be 0 with
    /// avoidance on: the PI loop keeps the stand-off, the floor lies inside it).
    pub guard_cycles: u64,
    /// Values of a coordinate worth drawing across its plot (an obstacle, a
    /// safety boundary): the simulations' geometry.
    pub marks: Vec<Mark>,
}

/// A value of one task coordinate drawn as a line across its plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    /// The coordinate (0..7).
    pub coordinate: usize,
    /// Its value (m or rad).
    pub value: f64,
    /// What it is ("wall", "safety boundary").
    pub label: String,
    /// The obstacle itself (true) or the stand-off's boundary.
    pub obstacle: bool,
}

/// Why a scenario could not run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scene could not be loaded.
    #[error("scene: {0}")]
    Scene(String),
    /// The scenario names an arm the scene lacks (the message names the
    /// arms there are).
    #[error("{0}")]
    Arm(String),
    /// The start pose cannot be reached.
    #[error("start pose: {0}")]
    Start(String),
    /// The avoidance parameters were refused.
    #[error("avoidance parameters: {0}")]
    Avoidance(String),
    /// The bridge's cycle refused a status.
    #[error("the bridge refused a status: {0}")]
    Cycle(String),
    /// The run's traces would not fit the memory they may take.
    #[error(
        "{cycles} cycles × {objects} objects of traced distances is more than the {} a run may keep: shorten it or thin the scene",
        super::spec::MAX_TRACED
    )]
    Traces {
        /// Cycles of the run.
        cycles: usize,
        /// Objects in its scene.
        objects: usize,
    },
}

/// Seven task coordinates of a target (roll/pitch/yaw about world x, y, z).
pub fn task7(t: &TaskTarget) -> [f64; 7] {
    let rpy = so3::to_rpy(&t.rotation);
    [t.position.x, t.position.y, t.position.z, rpy[0], rpy[1], rpy[2], t.phi]
}

/// Resolve the scene path of a scenario: shipped names as they are,
/// relative paths against the scenario file's folder.
pub fn scene_path(spec: &ScenarioFile, base: Option<&std::path::Path>) -> Option<String> {
    let s = spec.scene.as_ref()?;
    if s.ends_with(".toml")
        && let Some(dir) = base
        && std::path::Path::new(s).is_relative()
    {
        return Some(dir.join(s).display().to_string());
    }
    Some(s.clone())
}

/// The cycle, the arm unit and the start joints for a scenario.
pub fn setup(
    spec: &ScenarioFile,
    base: Option<&std::path::Path>,
    avoidance: bool,
) -> Result<(Cycle, ArmUnit, JointVector), RunError> {
    let scene_name = scene_path(spec, base).ok_or_else(|| RunError::Scene("no scene".into()))?;
    let scene = Scene::load_adding(&scene_name, &spec.source, &spec.file)
        .map_err(|e| RunError::Scene(e.to_string()))?;
    let mut db = scene.database;
    let arm = match &spec.arm {
        Some(name) => db.arm_index(name).map_err(|e| RunError::Arm(e.to_string()))?,
        None => 0,
    };
    if arm >= db.arms.len() {
        return Err(RunError::Arm("the scene has no arm".into()));
    }
    let a = &spec.avoidance;
    if let Some(d) = a.tool_zone {
        db.tool_zone = d;
    }
    match a.zone_rule.as_deref() {
        Some("paper") => db.set_zone_rule(ZoneRule::NearestPoint),
        Some(_) => db.set_zone_rule(ZoneRule::Portions),
        None => {}
    }
    if let Some(t) = a.threshold {
        db.threshold = t;
        db.build_lists();
    }
    let mut params = AvoidanceParams {
        gains: Gains::uniform(spec.gains.kp, spec.gains.ki),
        enabled: avoidance,
        stand_off: a.stand_off,
        ..AvoidanceParams::default()
    };
    if let Some(d) = a.d_k {
        params.loops.d_k = d;
    }
    let q0 = start_pose(spec, &db.arms[arm])?;
    let inst = &db.arms[arm];
    let model = inst.model.clone();
    db.set_joints(arm, &q0).map_err(|e| RunError::Start(e.to_string()))?;
    // Without avoidance the guard is off too: the run shows what the
    // paper's arm would do without the method, not the guard stopping it.
    let guard = GuardParams { enabled: avoidance && a.guard.unwrap_or(true), ..GuardParams::default() };
    let config = CycleConfig {
        arm,
        avoidance: params,
        nullify_teleop: spec.nullify_teleop,
        guard,
        ..CycleConfig::default()
    };
    let cycle = Cycle::new(db, config).map_err(|e| RunError::Avoidance(e.to_string()))?;
    let unit = ArmUnit::new(model, q0, UnitParams::default());
    Ok((cycle, unit, q0))
}

/// The scenario's start: its joints, or its pose solved by configuration
/// control from the home pose (refused if out of reach).
fn start_pose(
    spec: &ScenarioFile,
    inst: &controller::detection::ArmInstance,
) -> Result<JointVector, RunError> {
    let st = spec.start.as_ref().ok_or_else(|| RunError::Start("missing".into()))?;
    let v = inst.base.rotation * inst.model.arm_angle_reference;
    let home = controller::kinematics::forward(&inst.model, &inst.base, &inst.model.home_q);
    Ok(match (st.q_deg, st.position, st.rpy_deg) {
        (Some(q), _, _) => {
            let q = JointVector::from_iterator(q.iter().map(|d| d.to_radians()));
            // Said in the file's unit, degrees.
            if let Err(e) = inst.model.check_joints(&q) {
                return Err(RunError::Start(format!(
                    "q_deg: joint {} at {:.2}° is outside its limits [{:.2}°, {:.2}°]",
                    e.joint,
                    e.value.to_degrees(),
                    e.min.to_degrees(),
                    e.max.to_degrees()
                )));
            }
            q
        }
        (None, Some(position), Some(rpy)) => {
            let r = rpy.map(f64::to_radians);
            let target = TaskTarget {
                position: Vec3::from(position),
                rotation: so3::from_rpy(r[0], r[1], r[2]),
                phi: st.phi_deg.map_or(home.arm_angle(&v).phi, f64::to_radians),
            };
            let solved = config_control::solve(
                &inst.model,
                &inst.base,
                &inst.model.home_q,
                &target,
                &Params { max_iterations: 5000, reference: v, ..Params::for_model(&inst.model) },
            );
            if solved.residual.max() > 1e-6 {
                return Err(RunError::Start(format!(
                    "the arm cannot reach it (residual {:.2e}: position, rpy_deg or phi_deg out of reach)",
                    solved.residual.max()
                )));
            }
            solved.q
        }
        _ => return Err(RunError::Start("give position and rpy_deg, or q_deg".into())),
    })
}

/// Run an arm scenario with avoidance on or off.
fn run_arm(
    spec: &ScenarioFile,
    base: Option<&std::path::Path>,
    avoidance: bool,
    view: Option<&standoff_view::Tap>,
) -> Result<Run, RunError> {
    let (mut cycle, mut unit, _) = setup(spec, base, avoidance)?;
    let dt = 1.0 / spec.rate_hz;
    let objects: Vec<String> = cycle.db.objects.iter().map(|o| o.name.clone()).collect();
    let stand_off: Vec<f64> =
        cycle.db.objects.iter().map(|o| spec.avoidance.stand_off.unwrap_or(o.stand_off)).collect();
    // Only a capacity hint: `as` saturates, and the spec bounds both times.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let steps = ((spec.motion_time() + spec.settle) / dt).round() as usize;
    if steps.saturating_mul(objects.len().max(1)) > super::spec::MAX_TRACED {
        return Err(RunError::Traces { cycles: steps, objects: objects.len() });
    }
    let mut run = Run { avoidance, objects, stand_off, ..Run::default() };
    run.samples.reserve(steps);
    let mut status = ServoStatus::default();
    let mut session = crate::protocol::standoff::Session::default();
    let mut seg = 0;
    let mut seg_end = spec.segments[0].duration;
    let arm = cycle.config.arm;
    let v = {
        let a = &cycle.db.arms[arm];
        a.base.rotation * a.model.arm_angle_reference
    };
    for k in 0..steps {
        let t = k as f64 * dt;
        while seg < spec.segments.len() && t >= seg_end - 1e-12 {
            seg += 1;
            seg_end += spec.segments.get(seg).map_or(0.0, |s| s.duration);
        }
        let tc = match spec.segments.get(seg) {
            Some(s) => TeleopCommand {
                enable: true,
                mode: TeleopCommand::MODE_RATE,
                tool: [s.rate[0], s.rate[1], s.rate[2], s.rate[3], s.rate[4], s.rate[5]],
                arm_angle: s.rate[6],
                ..Default::default()
            },
            None => TeleopCommand::default(),
        };
        cycle.on_teleop(&tc, t).map_err(|e| RunError::Cycle(e.to_string()))?;
        // The unit's clock in µs: t is the run's time (s, hours at most).
        #[allow(clippy::cast_possible_truncation)]
        let utime = (t * 1e6) as i64;
        unit.status(utime, k as i64, &mut status);
        let cmd = session.answer(&mut cycle, &status, t).map_err(|e| RunError::Cycle(e.to_string()))?;
        if unit.command(cmd, dt).is_err() {
            run.refusals += 1;
        }
        unit.step(dt);
        // The fence: the guard cut the step, or the last check held the arm.
        run.guard_cycles += u64::from(cycle.outcome.guard.acted || cycle.outcome.unsent.is_some());
        if let Some(tap) = view {
            tap.send(&crate::view::frame(&cycle, t, f64::NAN));
        }
        let a = &cycle.db.arms[arm];
        let achieved = TaskTarget::of(&a.pose, &v);
        let st = cycle.avoidance().status();
        let mut d = vec![f64::INFINITY; run.objects.len()];
        for p in &cycle.detection().within {
            if let Some(x) = d.get_mut(p.object) {
                *x = x.min(p.distance);
            }
        }
        // Intrusion per zone from detection (so the run without avoidance has it too).
        let z = &cycle.detection().zones;
        let intrusion = [z.tool_tip, z.wrist, z.elbow]
            .map(|p| p.map_or(f64::NAN, |p| spec.avoidance.stand_off.unwrap_or(p.stand_off) - p.distance));
        run.distance.push(d);
        run.samples.push(Sample {
            t,
            reference: cycle.outcome.reference.as_ref().map_or([f64::NAN; 7], task7),
            commanded: cycle.outcome.commanded.as_ref().map_or([f64::NAN; 7], task7),
            achieved: task7(&achieved),
            intrusion,
            spring: st.zones.map(|z| z.spring),
            damper: st.zones.map(|z| z.damper),
            applying: st.applying,
        });
    }
    Ok(run)
}

/// A single-coordinate trace as a run: coordinate `coord`, zone `zone`.
fn from_trace(
    trace: &Trace,
    avoidance: bool,
    coord: usize,
    zone: usize,
    object: &str,
    stand_off: f64,
) -> Run {
    let mut run =
        Run { avoidance, objects: vec![object.to_owned()], stand_off: vec![stand_off], ..Run::default() };
    for i in 0..trace.t.len() {
        let mut s = Sample { t: trace.t[i], ..Sample::default() };
        s.reference[coord] = trace.reference[i];
        s.commanded[coord] = trace.commanded[i];
        s.achieved[coord] = trace.achieved[i];
        s.intrusion = [f64::NAN; 3];
        s.intrusion[zone] = trace.intrusion[i];
        s.spring[zone] = trace.spring[i];
        s.damper[zone] = trace.damper[i];
        s.applying = trace.commanded[i] != trace.reference[i];
        run.distance.push(vec![stand_off - trace.intrusion[i]]);
        run.samples.push(s);
    }
    run
}

/// A simulation's two runs (without, with avoidance) as runs of coordinate
/// and zone `(coord, zone)` against one object `(name, d_r)`, with its marks.
fn both(
    go: impl Fn(bool) -> Result<Trace, controller::avoidance::AvoidanceError>,
    (coord, zone): (usize, usize),
    (object, d_r): (&str, f64),
    marks: Vec<Mark>,
) -> Result<(Run, Run), RunError> {
    let go = |on| go(on).map_err(|e| RunError::Avoidance(e.to_string()));
    let mut off = from_trace(&go(false)?, false, coord, zone, object, d_r);
    let mut on = from_trace(&go(true)?, true, coord, zone, object, d_r);
    (off.marks, on.marks) = (marks.clone(), marks);
    Ok((off, on))
}

/// Both runs of a scenario: (without avoidance, with avoidance).
pub fn run(spec: &ScenarioFile, base: Option<&std::path::Path>) -> Result<(Run, Run), RunError> {
    run_viewed(spec, base, None)
}

/// [`run`], each cycle of an arm scenario also handed to a view: the run
/// without avoidance as run 0 of `view`'s session, the run with it as run 1
/// (the taps wait for the view, so the recording holds every cycle).
pub fn run_viewed(
    spec: &ScenarioFile,
    base: Option<&std::path::Path>,
    view: Option<(&standoff_view::Tap, &standoff_view::Tap)>,
) -> Result<(Run, Run), RunError> {
    match spec.kind {
        Kind::Arm => Ok((
            run_arm(spec, base, false, view.map(|v| v.0))?,
            run_arm(spec, base, true, view.map(|v| v.1))?,
        )),
        Kind::Sim1 => {
            let mut sim = Sim1::default();
            sim.params.gains = Gains::uniform(spec.gains.kp, spec.gains.ki);
            let marks = vec![
                Mark { coordinate: 0, value: sim.wall_x, label: "wall".into(), obstacle: true },
                Mark {
                    coordinate: 0,
                    value: sim.boundary_x,
                    label: "safety boundary (d_r + link radius)".into(),
                    obstacle: false,
                },
            ];
            both(|on| sim.run(on), (0, 0), ("wall", sim.stand_off()), marks)
        }
        Kind::Sim2 => {
            let mut sim = Sim2::default();
            sim.params.gains = Gains::uniform(spec.gains.kp, spec.gains.ki);
            let limit = Mark {
                coordinate: 6,
                value: sim.phi_limit,
                label: "safety boundary φ".into(),
                obstacle: false,
            };
            both(|on| sim.run(on), (6, 2), ("bar", sim.stand_off), vec![limit])
        }
        Kind::Sim3 => {
            let mut sim = Sim3::default();
            sim.params.gains = Gains::uniform(spec.gains.kp, spec.gains.ki);
            let limit = Mark {
                coordinate: 4,
                value: sim.limit(),
                label: "safety boundary pitch".into(),
                obstacle: false,
            };
            both(|on| sim.run(on), (4, 1), ("bar", sim.stand_off), vec![limit])
        }
    }
}
