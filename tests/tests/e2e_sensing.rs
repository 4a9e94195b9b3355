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

/// How the bridge senses the box.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sense {
    /// The tool-tip ranger, read by `sim-arm --world`.
    Ranger,
    /// A depth camera of the cell, rendered by PyBullet.
    Camera,
}

/// Where the camera looks from, and at (world, m), for the tool tip at `t`.
fn camera_at(t: &nalgebra::Vector3<f64>) -> ([f64; 3], [f64; 3]) {
    ([t.x + 0.9, t.y - 0.9, t.z + 0.3], [t.x, t.y, t.z - 0.3])
}

/// The bridge's scene (the upright RRC arm, its tip ranger or the cell's
/// camera) and the world's (the same, and a box 30 cm below the tool tip).
fn scenes(dir: &std::path::Path, sense: Sense) -> (String, String, Cuboid, na::Isometry3<f64>) {
    let (model, base) = floor_arm();
    let t = forward(&model, &base, &model.home_q).t;
    let head = "name = \"sensed\"\nlength_unit = \"m\"\nangle_unit = \"deg\"\ntool_zone = 0.1\n\
               detection_threshold = 0.4\nstand_off = 0.1\n\
               [[arm]]\nname = \"arm\"\nmodel = \"rrc-k1207i\"\nbase_rpy = [0.0, -90.0, 0.0]\n";
    let arm = match sense {
        Sense::Ranger => format!(
            "{head}[[sensor]]\nname = \"tip\"\narm = \"arm\"\nsegment = \"tool\"\nat = 1.0\n\
             toward = [0.0, 0.0, -1.0]\nhalf_angle = 12.5\nrange = [0.02, 0.6]\nrate = 100\nnoise = 0.002\n"
        ),
        Sense::Camera => format!("{head}[[camera]]\nname = \"cell\"\npoint_radius = 0.01\nmax_age = 0.3\n"),
    };
    let c = [t.x, t.y, t.z - 0.30 - 0.1];
    let world = format!(
        "{arm}[[object]]\nname = \"unmodelled\"\nkind = \"box\"\ncenter = [{}, {}, {}]\nhalf_extents = [0.2, 0.2, 0.1]\n",
        c[0], c[1], c[2]
    );
    let (b, w) = (dir.join("bridge.toml"), dir.join("world.toml"));
    std::fs::write(&b, &arm).unwrap();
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
fn run(port: u16, sensing: bool, sense: Sense) -> (f64, serde_json::Value) {
    let dir = tmp(&format!("sensing{port}"));
    let url = format!("udpm://239.255.76.67:{port}?ttl=0");
    let cloud_url = format!("udpm://239.255.76.67:{}?ttl=0", port + 100);
    let (bridge_scene, world_scene, cuboid, at) = scenes(&dir, sense);
    let monitor = Monitor::new(&url);
    let _arm = spawn("sim-arm", &["--lcm-url", &url, "--duration", "12", "--world", &world_scene]);
    let _camera = match sense {
        Sense::Ranger => {
            assert!(
                monitor.wait_for("STANDOFF_PROXIMITY", 10.0, |s| s.len() > 5),
                "the world's sensor never read"
            );
            None
        }
        Sense::Camera => {
            let (python, gen_dir) = standoff_tests::python_lcm("depth-camera");
            let (model, base) = floor_arm();
            let (eye, look) = camera_at(&forward(&model, &base, &model.home_q).t);
            let mut args: Vec<String> = vec![cloud_url.clone(), world_scene.clone(), "cell".into()];
            args.extend(eye.iter().chain(look.iter()).map(|x| format!("{x}")));
            args.extend(["20".into(), "12".into()]);
            let mut child = Command::new(python)
                .arg(standoff_tests::workspace().join("tests/py/depth_camera.py"))
                .args(&args)
                .env("PYTHONPATH", &gen_dir)
                .stdout(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            let mut line = String::new();
            let out = child.stdout.take().unwrap();
            let mut out = std::io::BufReader::new(out);
            std::io::BufRead::read_line(&mut out, &mut line).unwrap();
            assert_eq!(line.trim(), "ready", "the depth camera did not start");
            std::thread::spawn(move || for _ in std::io::BufRead::lines(out) {});
            Some(standoff_tests::Proc(child))
        }
    };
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
        "--cloud-url",
        &cloud_url,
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
    // The two runs at once, each on its own ports.
    let ((on, s_on), (off, s_off)) = std::thread::scope(|s| {
        let off = s.spawn(|| run(18712, false, Sense::Ranger));
        (run(18711, true, Sense::Ranger), off.join().unwrap())
    });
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

#[test]
fn a_box_only_the_world_knows_is_kept_off_by_a_pybullet_depth_camera() {
    // No sensor on the arm: a camera of the cell (PyBullet's renderer of
    // the world file, 160 x 120 at 20 Hz) sees the box; its clouds come
    // on their own URL to the bridge's cloud thread.
    let ((on, s_on), (off, s_off)) = std::thread::scope(|s| {
        let off = s.spawn(|| run(18714, false, Sense::Camera));
        (run(18713, true, Sense::Camera), off.join().unwrap())
    });
    eprintln!(
        "least clearance from the unit's statuses: {:.2} cm with the camera, {:.2} cm without\n\
         clouds built {} refused {} dropped {}, longest build {} µs; guard cycles {} / {}",
        on * 100.0,
        off * 100.0,
        s_on["clouds_built"],
        s_on["clouds_refused"],
        s_on["clouds_dropped"],
        s_on["cloud_max_build_us"],
        s_on["guard_cycles"],
        s_off["guard_cycles"]
    );
    assert!(off < 0.01, "without sensing the tool reaches the box: {off}");
    assert!(on >= 0.10 - 0.01, "with the camera the stand-off holds: {on}");
    assert_eq!(s_on["guard_cycles"], 0, "{s_on}");
    assert!(s_on["clouds_built"].as_u64().unwrap() > 100, "{s_on}");
    assert_eq!(s_on["clouds_refused"], 0, "{s_on}");
}
