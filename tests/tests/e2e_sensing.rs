//! Sensed obstacles across processes (docs/sensing.md): `sim-arm --world`
//! holds a box the bridge's scene lacks and publishes its tool-tip
//! ranger's readings on STANDOFF_PROXIMITY over real multicast; the
//! bridge avoids what they prove. Clearance is judged from the unit's own
//! statuses (decoded off the wire by a monitor) and the world file's box,
//! by parry3d: not from anything the bridge reports.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use controller::kinematics::forward;
use controller::scene::Scene;
use parry3d_f64::na;
use parry3d_f64::shape::{Capsule, Cuboid};
use standoff_lcm::types::ServoStatus;
use standoff_tests::{Monitor, binary, floor_arm, spawn, tmp};
use std::process::Command;

/// The bridge's scene (the upright RRC arm, its tip ranger) and the
/// world's (the same, and a box 30 cm below the tool tip).
fn scenes(dir: &std::path::Path) -> (String, String, Cuboid, na::Isometry3<f64>) {
    let (model, base) = floor_arm();
    let t = forward(&model, &base, &model.home_q).t;
    let arm = "name = \"sensed\"\nlength_unit = \"m\"\nangle_unit = \"deg\"\ntool_zone = 0.1\n\
               detection_threshold = 0.4\nstand_off = 0.1\n\
               [[arm]]\nname = \"arm\"\nmodel = \"rrc-k1207i\"\nbase_rpy = [0.0, -90.0, 0.0]\n\
               [[sensor]]\nname = \"tip\"\narm = \"arm\"\nsegment = \"tool\"\nat = 1.0\n\
               toward = [0.0, 0.0, -1.0]\nhalf_angle = 12.5\nrange = [0.02, 0.6]\nrate = 100\nnoise = 0.002\n";
    let c = [t.x, t.y, t.z - 0.30 - 0.1];
    let world = format!(
        "{arm}[[object]]\nname = \"unmodelled\"\nkind = \"box\"\ncenter = [{}, {}, {}]\nhalf_extents = [0.2, 0.2, 0.1]\n",
        c[0], c[1], c[2]
    );
    let (b, w) = (dir.join("bridge.toml"), dir.join("world.toml"));
    std::fs::write(&b, arm).unwrap();
    std::fs::write(&w, world).unwrap();
    (
        b.display().to_string(),
        w.display().to_string(),
        Cuboid::new(na::Vector3::new(0.2, 0.2, 0.1)),
        na::Isometry3::translation(c[0], c[1], c[2]),
    )
}

/// One run: the least clearance of the tool over the unit's statuses,
/// and the bridge's stats.
fn run(port: u16, sensing: bool) -> (f64, serde_json::Value) {
    let dir = tmp(&format!("sensing{port}"));
    let url = format!("udpm://239.255.76.67:{port}?ttl=0");
    let (bridge_scene, world_scene, cuboid, at) = scenes(&dir);
    let monitor = Monitor::new(&url);
    let _arm = spawn("sim-arm", &["--lcm-url", &url, "--duration", "12", "--world", &world_scene]);
    assert!(monitor.wait_for("STANDOFF_PROXIMITY", 10.0, |s| s.len() > 5), "the world's sensor never read");
    let stats = dir.join("stats.json");
    let mut args = vec![
        "run",
        "--lcm-url",
        &url,
        "--scene",
        &bridge_scene,
        "--duration",
        "9.5",
        "--stats-json",
        stats.to_str().unwrap(),
    ];
    if !sensing {
        args.push("--no-sensing");
    }
    let mut bridge = spawn("bridge", &args);
    assert!(monitor.wait_for("STANDOFF_COMMAND", 10.0, |s| !s.is_empty()), "the bridge never commanded");
    let script = dir.join("down.toml");
    std::fs::write(&script, "[[segment]]\nrate = [0.0, 0.0, -0.05, 0.0, 0.0, 0.0, 0.0]\nduration = 8.0\n")
        .unwrap();
    let hc = Command::new(binary("hand-controller"))
        .args(["--lcm-url", &url, "--script", script.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(hc.status.success());
    assert!(bridge.0.wait().unwrap().success());
    let stats: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    // The unit's own statuses, against the world's box.
    let (model, base) = floor_arm();
    let world = Scene::load(&world_scene).unwrap();
    assert_eq!(world.database.arms[0].base, base);
    let mut least = f64::INFINITY;
    let mut n = 0;
    for m in monitor.on("STANDOFF_STATUS") {
        let Ok(s) = standoff_lcm::decode::<ServoStatus>(&m.data) else { continue };
        let q = controller::JointVector::from_iterator(s.position.iter().copied());
        let p = forward(&model, &base, &q);
        let tool = Capsule::new(
            na::Point3::new(p.w.x, p.w.y, p.w.z),
            na::Point3::new(p.t.x, p.t.y, p.t.z),
            model.radii.tool,
        );
        least =
            least.min(parry3d_f64::query::distance(&na::Isometry3::identity(), &tool, &at, &cuboid).unwrap());
        n += 1;
    }
    assert!(n > 3000, "{n} statuses seen");
    (least, stats)
}

#[test]
fn a_box_only_the_world_knows_is_kept_off_by_the_tip_sensor_over_the_wire() {
    let (on, s_on) = run(18711, true);
    let (off, s_off) = run(18712, false);
    eprintln!(
        "least clearance from the unit's statuses: {:.2} cm sensing, {:.2} cm without\nsensing: {}\nguard cycles {} / {}",
        on * 100.0,
        off * 100.0,
        s_on["sensing"],
        s_on["guard_cycles"],
        s_off["guard_cycles"]
    );
    assert!(off < 0.01, "without sensing the tool reaches the box: {off}");
    assert!(on >= 0.10 - 0.01, "with sensing the stand-off holds: {on}");
    assert_eq!(s_on["guard_cycles"], 0, "{s_on}");
    assert!(s_on["range_messages"].as_u64().unwrap() > 700, "{s_on}");
    assert!(s_on["sensing"]["accepted"].as_u64().unwrap() > 700, "{s_on}");
    assert_eq!(s_on["bad_range_messages"], 0);
}
