//! Sensed obstacles end to end in process (docs/sensing.md): the bridge's
//! cycle knows the arm and its proximity sensors, not the obstacle; the
//! simulated world (sim-arm's `--world`, parry3d ray casts) holds it and
//! publishes what the sensors read; the simulated unit moves the arm.
//! Clearance is judged by parry3d from the world's geometry and the
//! unit's own joints, not from anything the bridge reports.
//!
//! Deterministic: simulated time, readings at each sensor's rate, noise
//! from a fixed seed.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig};
use controller::Vec3;
use controller::kinematics::forward;
use controller::scene::Scene;
use controller::sensing::SensingParams;
use parry3d_f64::na;
use parry3d_f64::shape::{Capsule, Cuboid};
use sim_arm::unit::{ArmUnit, UnitParams};
use sim_arm::world::{Fault, Feed, World};
use standoff_lcm::codec::LcmType;
use standoff_lcm::types::{Range, ServoStatus, TeleopCommand};

const DT: f64 = 0.0025;

/// An RRC arm upright at the origin in its home pose with a ranger on its
/// tool tip looking down; `extra` is appended (the world's obstacles).
fn scene_text(extra: &str) -> String {
    format!(
        r#"
name = "sensed"
length_unit = "m"
angle_unit = "deg"
tool_zone = 0.1
detection_threshold = 0.4
stand_off = 0.1

[[arm]]
name = "arm"
model = "rrc-k1207i"
base_rpy = [0.0, -90.0, 0.0]

[[sensor]]
name = "tip"
arm = "arm"
segment = "tool"
at = 1.0
toward = [0.0, 0.0, -1.0]
half_angle = 12.5
range = [0.02, 0.6]
rate = 100
noise = 0.002
{extra}
"#
    )
}

/// The world's box: its top 30 cm below the tool tip at home, 40 × 40 cm
/// across, 20 cm thick (`tests/src/lib.rs`'s floor, unknown to the bridge).
fn box_table(t: &Vec3) -> (String, Vec3, Vec3) {
    let c = Vec3::new(t.x, t.y, t.z - 0.30 - 0.1);
    let h = Vec3::new(0.2, 0.2, 0.1);
    let text = format!(
        "[[object]]\nname = \"unmodelled\"\nkind = \"box\"\ncenter = [{}, {}, {}]\nhalf_extents = [{}, {}, {}]\n",
        c.x, c.y, c.z, h.x, h.y, h.z
    );
    (text, c, h)
}

/// What a run saw.
#[derive(Debug)]
struct Run {
    /// The least distance from any of the arm's capsules (at the unit's
    /// own joints) to the world's obstacle, by parry (m).
    least: f64,
    /// The distance at the end (m).
    last: f64,
    guard_cycles: u64,
    refused: u64,
    counters: controller::sensing::SensingCounters,
}

/// One run: the bridge's scene `bridge`, the world's `world` (with the
/// obstacle the bridge lacks: `obstacle`, for the oracle), `teleop` sent
/// at 50 Hz for `secs`, the world's sensors publishing through their wire
/// encoding into the cycle.
struct Case<'a> {
    bridge: String,
    world: String,
    obstacle: (&'a dyn parry3d_f64::shape::Shape, na::Isometry3<f64>),
    teleop: TeleopCommand,
    secs: f64,
    /// The obstacle's motion (`--world-motion`'s OBJECT:VX:VY:VZ:FROM:TO),
    /// and the same as (velocity, from, to) for the oracle.
    motion: Option<(&'a str, Vec3, f64, f64)>,
}

fn run(case: &Case<'_>, sensing: bool, faults: &[(&str, &str, f64, f64)], dropout: f64) -> Run {
    let bridge_scene = Scene::from_toml_str(&case.bridge, "bridge.toml", None).unwrap();
    let world_scene = Scene::from_toml_str(&case.world, "world.toml", None).unwrap();
    let mut world = World::of(&world_scene, None).unwrap();
    if let Some((spec, ..)) = case.motion {
        world.add_motion(spec).unwrap();
    }
    let faults: Vec<Fault> = faults
        .iter()
        .map(|(kind, sensor, from, to)| world.parse_fault(&format!("{kind}:{sensor}:{from}:{to}")).unwrap())
        .collect();
    let mut feed = Feed::new(world, faults, dropout, true, 7);
    let db = bridge_scene.database;
    let model = db.arms[0].model.clone();
    let base = db.arms[0].base;
    let q0 = db.arms[0].pose.q;
    let config = CycleConfig {
        sensing: SensingParams { enabled: sensing, ..SensingParams::default() },
        ..CycleConfig::default()
    };
    let mut cycle = Cycle::new(db, config).unwrap();
    let mut unit = ArmUnit::new(model.clone(), q0, UnitParams::default());
    let mut status = ServoStatus::default();
    let (shape, at) = case.obstacle;
    let mut least = f64::INFINITY;
    let mut last = f64::INFINITY;
    let mut guard_cycles = 0;
    let mut refused = 0;
    let mut inbox: Vec<Vec<u8>> = Vec::new();
    let mut msg = Range::default();
    for k in 0..(case.secs / DT) as usize {
        let t = k as f64 * DT;
        if k % 8 == 0 {
            cycle.on_teleop(&case.teleop, t).unwrap();
        }
        // The readings of the last period arrive before the status.
        for bytes in inbox.drain(..) {
            msg.decode_into(&bytes).unwrap();
            let _ = cycle.on_range(&msg, t);
        }
        unit.status(k as i64, k as i64, &mut status);
        let cmd = standoff_tests::answer(&mut cycle, &status, t).unwrap();
        guard_cycles += u64::from(cycle.outcome.guard.acted);
        if unit.command(&cmd, DT).is_err() {
            refused += 1;
        }
        unit.step(DT);
        feed.tick(t + DT, &unit.q, |b| inbox.push(b.to_vec()));
        // Clearance from the unit's joints and the world's obstacle, by parry.
        let pose = forward(&model, &base, &unit.q);
        // Where the oracle's own arithmetic puts the obstacle.
        let at = match case.motion {
            Some((_, v, from, to)) => {
                let m = v * ((t + DT).min(to) - from).max(0.0);
                na::Translation3::new(m.x, m.y, m.z) * at
            }
            None => at,
        };
        let d = pose
            .capsules(&model)
            .iter()
            .map(|c| {
                let cap = Capsule::new(
                    na::Point3::new(c.a.x, c.a.y, c.a.z),
                    na::Point3::new(c.b.x, c.b.y, c.b.z),
                    c.radius,
                );
                parry3d_f64::query::distance(&na::Isometry3::identity(), &cap, &at, shape).unwrap()
            })
            .fold(f64::INFINITY, f64::min);
        least = least.min(d);
        last = d;
        if std::env::var("SENSING_TRACE").is_ok() && (k % 40 == 0 || cycle.outcome.guard.acted) {
            let r = cycle.detection();
            let near: Vec<String> = r
                .within
                .iter()
                .map(|p| format!("{}:{:.3}", cycle.db.objects[p.object].name, p.distance))
                .collect();
            eprintln!("t {t:.2} true {d:.3} seen {near:?} guard {}", cycle.outcome.guard.acted);
        }
    }
    Run { least, last, guard_cycles, refused, counters: cycle.sensing.counters }
}

/// Teleop at 5 cm/s straight down onto a box the bridge does not know.
fn drive(sensing: bool, secs: f64, faults: &[(&str, f64, f64)], dropout: f64) -> Run {
    let bridge = scene_text("");
    let t0 = Scene::from_toml_str(&bridge, "bridge.toml", None).unwrap().database.arms[0].pose.t;
    let (table, c, h) = box_table(&t0);
    let cuboid = Cuboid::new(na::Vector3::new(h.x, h.y, h.z));
    let case = Case {
        world: scene_text(&table),
        bridge,
        obstacle: (&cuboid, na::Isometry3::translation(c.x, c.y, c.z)),
        teleop: TeleopCommand {
            enable: true,
            mode: TeleopCommand::MODE_RATE,
            tool: [0.0, 0.0, -0.05, 0.0, 0.0, 0.0],
            ..Default::default()
        },
        secs,
        motion: None,
    };
    let faults: Vec<(&str, &str, f64, f64)> = faults.iter().map(|&(k, a, b)| (k, "tip", a, b)).collect();
    run(&case, sensing, &faults, dropout)
}

#[test]
fn an_unmodelled_box_in_the_tools_path_is_kept_off_by_its_sensor_alone() {
    // 45 cm of commanded travel onto a box 30 cm down that the bridge's
    // scene does not hold.
    let on = drive(true, 9.0, &[], 0.0);
    let off = drive(false, 9.0, &[], 0.0);
    eprintln!("sensing on: {on:?}\nsensing off: {off:?}");
    assert!(off.least < 0.01, "without sensing the tool reaches the box: {:.4} m", off.least);
    assert!(on.least >= 0.10 - 0.01, "with sensing the stand-off holds: {:.4} m", on.least);
    assert_eq!(on.guard_cycles, 0, "avoidance kept it, not the guard");
    assert_eq!(on.refused, 0);
    assert!(on.counters.accepted > 800, "{:?}", on.counters);
    assert_eq!(on.counters.refused(), 0);
}

#[test]
fn sensor_faults_are_refused_and_counted_and_the_stand_off_holds() {
    // Each fault for one second while the tool is still approaching (it
    // meets the stand-off at about t = 3.5 s), and a second of spurious
    // short ranges throughout. Then the arm must still come to the
    // stand-off (not be left held far off).
    for (kind, from, to) in
        [("short", 0.5, 8.0), ("silent", 2.5, 4.5), ("nan", 2.5, 3.5), ("stuck", 2.5, 3.5)]
    {
        let r = drive(true, 9.0, &[(kind, from, to)], 0.0);
        eprintln!("{kind}: {r:?}");
        assert!(r.least >= 0.10 - 0.01, "{kind}: least {:.4} m", r.least);
        assert!(r.last < 0.16, "{kind}: the arm was left {:.4} m off", r.last);
        assert_eq!(r.guard_cycles, 0, "{kind}");
        assert_eq!(r.refused, 0, "{kind}");
        let c = r.counters;
        let seen = match kind {
            "silent" => c.silent_cycles > 300,
            "nan" => c.non_finite > 90 && c.silent_cycles > 300,
            "stuck" => c.stuck > 30 && c.silent_cycles > 100,
            _ => c.unconfirmed > 100,
        };
        assert!(seen, "{kind}: the fault is not in the counters: {c:?}");
    }
}

#[test]
fn a_lossy_sensor_link_keeps_the_stand_off() {
    // A third of the readings lost at random.
    let r = drive(true, 9.0, &[], 0.33);
    eprintln!("33 % dropout: {r:?}");
    assert!(r.least >= 0.10 - 0.01, "least {:.4} m", r.least);
    assert_eq!(r.guard_cycles, 0);
    assert!(r.counters.accepted < 700 && r.counters.accepted > 450, "{:?}", r.counters);
}

#[test]
fn a_post_beside_the_elbow_is_kept_off_by_the_elbow_zone_on_its_sensors_alone() {
    // The operator swings the elbow (arm angle at 0.2 rad/s for 6 s, the
    // tool held) toward a post the bridge does not know. Two rangers ride
    // by the elbow looking the way it swings.
    let plain = Scene::from_toml_str(&scene_text(""), "plain.toml", None).unwrap();
    let a = &plain.database.arms[0];
    let (s, e, w) = (a.pose.s, a.pose.e, a.pose.w);
    let axis = (w - s).normalize();
    // Which way +φ moves the elbow: the unit's elbow after a short swing
    // with nothing near.
    let probe = |q: &controller::JointVector| forward(&a.model, &a.base, q).e;
    let swing =
        TeleopCommand { enable: true, mode: TeleopCommand::MODE_RATE, arm_angle: 0.2, ..Default::default() };
    let e1 = {
        let mut cycle = Cycle::new(plain.database.clone(), CycleConfig::default()).unwrap();
        let mut unit = ArmUnit::new(a.model.clone(), a.pose.q, UnitParams::default());
        let mut status = ServoStatus::default();
        for k in 0..200 {
            let t = k as f64 * DT;
            if k % 8 == 0 {
                cycle.on_teleop(&swing, t).unwrap();
            }
            unit.status(k, k, &mut status);
            let cmd = standoff_tests::answer(&mut cycle, &status, t).unwrap();
            unit.command(&cmd, DT).unwrap();
            unit.step(DT);
        }
        probe(&unit.q)
    };
    let tangent = (e1 - e).normalize();
    assert!(tangent.dot(&axis).abs() < 0.1, "the elbow swings about S–W");
    // The post: a vertical bar where the elbow is after 1.6 rad of swing.
    let rot = nalgebra::Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(axis),
        1.6 * (axis.cross(&(e - s)).dot(&tangent)).signum(),
    );
    let e_swung = s + rot * (e - s);
    let radial = (e_swung - s - axis * axis.dot(&(e_swung - s))).normalize();
    let centre = e_swung + radial * 0.08;
    let post = format!(
        "[[object]]\nname = \"post\"\nkind = \"edges\"\nvertices = [[{x}, {y}, {z0}], [{x}, {y}, {z1}]]\nedges = [[0, 1]]\nradius = 0.04\n",
        x = centre.x,
        y = centre.y,
        z0 = centre.z - 0.15,
        z1 = centre.z + 0.15
    );
    // Three rangers round the elbow, looking the way it swings (a sensor
    // sees only its cone: the part of the arm nearest the post must be
    // in some sensor's view; docs/sensing.md § Coverage).
    let mut sensors = String::new();
    for (name, segment, at) in
        [("elbow", "upper_arm", 1.0), ("upper", "upper_arm", 0.7), ("fore", "forearm", 0.25)]
    {
        sensors += &format!(
            "[[sensor]]\nname = \"{name}\"\narm = \"arm\"\nsegment = \"{segment}\"\nat = {at}\ntoward = [{x}, {y}, {z}]\nhalf_angle = 20.0\nrange = [0.02, 0.6]\nnoise = 0.002\n",
            x = tangent.x,
            y = tangent.y,
            z = tangent.z
        );
    }
    let bar = Capsule::new(
        na::Point3::new(centre.x, centre.y, centre.z - 0.15),
        na::Point3::new(centre.x, centre.y, centre.z + 0.15),
        0.04,
    );
    // Well clear at the start.
    let start = a.pose.capsules(&a.model).into_iter().map(|c| {
        let cap = Capsule::new(
            na::Point3::new(c.a.x, c.a.y, c.a.z),
            na::Point3::new(c.b.x, c.b.y, c.b.z),
            c.radius,
        );
        parry3d_f64::query::distance(&na::Isometry3::identity(), &cap, &na::Isometry3::identity(), &bar)
            .unwrap()
    });
    let start = start.fold(f64::INFINITY, f64::min);
    assert!(start > 0.2, "the post starts {start:.3} m off");
    let case = Case {
        bridge: scene_text(&sensors),
        world: scene_text(&format!("{sensors}{post}")),
        obstacle: (&bar, na::Isometry3::identity()),
        teleop: swing,
        secs: 11.0,
        motion: None,
    };
    let modelled = Case { bridge: scene_text(&format!("{sensors}{post}")), ..case };
    let m = run(&modelled, false, &[], 0.0);
    eprintln!("elbow, post modelled: {m:?}");
    // The operator's arm-angle rate into an intruded elbow zone is braked
    // (without that brake: 5.1 cm, held by the guard).
    assert!(m.least >= 0.10 - 0.01 && m.guard_cycles == 0, "modelled post: {m:?}");
    let case = Case { bridge: scene_text(&sensors), ..modelled };
    let on = run(&case, true, &[], 0.0);
    let off = run(&case, false, &[], 0.0);
    eprintln!("elbow, sensing on: {on:?}\nelbow, sensing off: {off:?}");
    assert!(off.least < 0.01, "without sensing the elbow reaches the post: {:.4} m", off.least);
    assert!(on.least >= 0.10 - 0.01, "with sensing the stand-off holds: {:.4} m", on.least);
    assert_eq!(on.guard_cycles, 0);
    assert_eq!(on.refused, 0);
}

#[test]
fn a_box_rising_at_a_quarter_metre_a_second_is_retreated_from() {
    // The arm is held (no teleop); a box the bridge does not know starts
    // 45 cm under the tool tip and rises at 0.25 m/s for 1.3 s, to stop
    // 6 cm under where the tool's capsule was: the tool must back off it.
    let bridge = scene_text("");
    let t0 = Scene::from_toml_str(&bridge, "bridge.toml", None).unwrap().database.arms[0].pose.t;
    let c = Vec3::new(t0.x, t0.y, t0.z - 0.45 - 0.1);
    let table = format!(
        "[[object]]\nname = \"rising\"\nkind = \"box\"\ncenter = [{}, {}, {}]\nhalf_extents = [0.2, 0.2, 0.1]\n",
        c.x, c.y, c.z
    );
    let cuboid = Cuboid::new(na::Vector3::new(0.2, 0.2, 0.1));
    let r_tool = controller::model::ArmModel::load("rrc-k1207i").unwrap().radii.tool;
    let (from, to) = (1.0, 1.0 + (0.45 - r_tool - 0.06) / 0.25);
    let spec = format!("rising:0:0:0.25:{from}:{to}");
    let case = Case {
        world: scene_text(&table),
        bridge,
        obstacle: (&cuboid, na::Isometry3::translation(c.x, c.y, c.z)),
        teleop: TeleopCommand::default(),
        secs: 6.0,
        motion: Some((&spec, Vec3::new(0.0, 0.0, 0.25), from, to)),
    };
    let on = run(&case, true, &[], 0.0);
    let off = run(&case, false, &[], 0.0);
    eprintln!("rising box, sensing on: {on:?}\nsensing off: {off:?}");
    assert!(
        (off.last - 0.06).abs() < 0.005,
        "without sensing the held tool stays 6 cm over it: {:.4}",
        off.last
    );
    assert!(on.least >= 0.10 - 0.02, "with sensing the tool backs off: least {:.4} m", on.least);
    assert!(on.last >= 0.10 - 0.005, "and ends outside the stand-off: {:.4} m", on.last);
    assert_eq!(on.refused, 0);
}
