//! Arms from third-party URDF files: the KUKA iiwa and the Franka Panda as
//! PyPI `pybullet` ships them (`pybullet_data`, installed by `tools/test`
//! in target/lcm-venv), loaded by `controller::urdf` and checked against an
//! independent forward kinematics, Drake's `MultibodyPlant` (PyPI drake,
//! `tests/drake/urdf_fk.py`), on 1 000 random configurations within the
//! limits: every link frame of the chain within 1e-9 m and 1e-9 in
//! rotation. Then against our own TOML models of the same arms where they
//! overlap, and the radii against the collision meshes they cover.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use controller::geometry::LineSegment;
use controller::geometry::segment::point_segment;
use controller::kinematics::forward;
use controller::model::ArmModel;
use controller::{JointVector, N_JOINTS, urdf};
use nalgebra::{Isometry3, Matrix4};
use rand::{Rng, SeedableRng};
use standoff_tests::{drake_python, tmp, workspace};
use std::path::{Path, PathBuf};
use std::process::Command;

/// pybullet's data folder (its URDFs and meshes).
fn pybullet_data() -> PathBuf {
    let python = workspace().join("target/lcm-venv/bin/python");
    let out = Command::new(&python)
        .args(["-c", "import pybullet_data; print(pybullet_data.getDataPath())"])
        .output()
        .unwrap_or_else(|e| panic!("{}: {e} (tools/test installs pybullet there)", python.display()));
    assert!(
        out.status.success(),
        "PyPI pybullet is missing in target/lcm-venv (tools/test installs it): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    PathBuf::from(String::from_utf8_lossy(&out.stdout).trim())
}

fn random_q(m: &ArmModel, n: usize, seed: u64) -> Vec<JointVector> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut qs = vec![JointVector::zeros()];
    qs.extend((1..n).map(|_| JointVector::from_fn(|i, _| rng.random_range(m.q_min[i]..=m.q_max[i]))));
    qs
}

/// Drake's pose of each named link (base frame) at each configuration.
fn drake_poses(
    python: &Path,
    file: &Path,
    base: &str,
    links: &[String],
    qs: &[JointVector],
) -> Vec<Vec<Matrix4<f64>>> {
    let dir = tmp("urdf-fk");
    let stem = file.file_stem().unwrap().to_string_lossy().into_owned();
    let (inp, out) = (dir.join(format!("{stem}-in.json")), dir.join(format!("{stem}-out.json")));
    let job = serde_json::json!({
        "links": links,
        "arm_links": &links[..N_JOINTS],
        "q": qs.iter().map(|q| q.iter().copied().collect::<Vec<f64>>()).collect::<Vec<_>>(),
    });
    std::fs::write(&inp, job.to_string()).unwrap();
    let script = workspace().join("tests/drake/urdf_fk.py");
    let st = Command::new(python).arg(&script).arg(file).arg(base).arg(&inp).arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let poses: Vec<Vec<Vec<f64>>> = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    poses.into_iter().map(|c| c.into_iter().map(|m| Matrix4::from_row_slice(&m)).collect()).collect()
}

/// The largest differences (translation m, rotation) of our link frames
/// from Drake's over `qs`.
fn worst_against_drake(
    python: &Path,
    file: &Path,
    base: &str,
    m: &ArmModel,
    qs: &[JointVector],
) -> (f64, f64) {
    let links = urdf::chain_links(file).unwrap();
    let names: Vec<String> = links.iter().map(|(n, _)| n.clone()).collect();
    let theirs = drake_poses(python, file, base, &names, qs);
    let (mut dt, mut dr) = (0.0f64, 0.0f64);
    for (q, theirs) in qs.iter().zip(&theirs) {
        let p = forward(m, &Isometry3::identity(), q);
        for (k, ((_, at_zero), x)) in links.iter().zip(theirs).enumerate() {
            let ours: Isometry3<f64> = p.link[(k + 1).min(N_JOINTS)] * at_zero;
            let h = ours.to_homogeneous();
            dt = dt.max((h.fixed_view::<3, 1>(0, 3) - x.fixed_view::<3, 1>(0, 3)).norm());
            dr = dr.max((h.fixed_view::<3, 3>(0, 0) - x.fixed_view::<3, 3>(0, 0)).norm());
        }
    }
    (dt, dr)
}

#[test]
fn pybullets_iiwa_and_panda_match_drakes_kinematics_on_1000_configurations() {
    let Some(python) = drake_python() else { return };
    let data = pybullet_data();
    for (file, base) in
        [("kuka_iiwa/model.urdf", "lbr_iiwa_link_0"), ("franka_panda/panda.urdf", "panda_link0")]
    {
        let path = data.join(file);
        let m = ArmModel::from_file(&path).unwrap();
        let qs = random_q(&m, 1000, 7);
        let (dt, dr) = worst_against_drake(&python, &path, base, &m, &qs);
        eprintln!("{file}: worst link-frame difference from Drake {dt:.2e} m, {dr:.2e} (rotation)");
        assert!(dt < 1e-9 && dr < 1e-9, "{file}: {dt:e} m, {dr:e}");
        // Planted defect: one joint axis turned by 1 mrad, the oracle sees it.
        let mut bent = m.clone();
        bent.axes[3] =
            nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), 1e-3) * bent.axes[3];
        let (dt, _) = worst_against_drake(&python, &path, base, &bent, &qs[..50]);
        assert!(dt > 1e-5, "{file}: a bent axis went unseen ({dt:e} m)");
    }
}

#[test]
fn the_urdf_arms_agree_with_our_toml_models_where_they_overlap() {
    let data = pybullet_data();
    for (file, toml, tip) in
        [("kuka_iiwa/model.urdf", "iiwa14", None), ("franka_panda/panda.urdf", "panda", Some("panda_link8"))]
    {
        let path = data.join(file);
        let u = match tip {
            // The TOML Panda ends at the flange (link 8); pybullet's URDF
            // carries on to the hand, so name the flange beside it.
            Some(t) => {
                let dir = tmp("urdf-tip");
                let copy = dir.join("panda.urdf");
                std::fs::write(&copy, std::fs::read_to_string(&path).unwrap()).unwrap();
                // Meshes resolve from the copy's folder: none there, so
                // give the radii too (their derivation is tested below).
                std::fs::write(
                    dir.join("panda.standoff.toml"),
                    format!("tip = \"{t}\"\n[segments]\nupper_arm_radius = 0.07\nforearm_radius = 0.065\ntool_radius = 0.06\n"),
                )
                .unwrap();
                ArmModel::from_file(&copy).unwrap()
            }
            None => ArmModel::from_file(&path).unwrap(),
        };
        let t = ArmModel::load(toml).unwrap();
        // S, E, W at q = 0, and each joint axis parallel (a URDF may turn
        // a joint the other way than DH does).
        for (a, b, what) in [(u.shoulder, t.shoulder, "S"), (u.elbow, t.elbow, "E"), (u.wrist, t.wrist, "W")]
        {
            assert!((a.home - b.home).norm() < 1e-9, "{file} {what}: {} vs {}", a.home, b.home);
            assert_eq!(a.link, b.link, "{file} {what}");
        }
        for i in 0..N_JOINTS {
            assert!((u.axes[i].dot(&t.axes[i]).abs() - 1.0).abs() < 1e-9, "{file}: axis {}", i + 1);
            // pybullet's Panda has older limits than Franka's datasheet
            // (joint 4 up to 0 rad, not −4°); the iiwa's are KUKA's.
            if toml == "iiwa14" {
                let d = (u.q_min[i] - t.q_min[i]).abs().max((u.q_max[i] - t.q_max[i]).abs());
                assert!(d < 1e-3, "{file}: limits of joint {}", i + 1);
            }
        }
        if tip.is_some() {
            assert!(
                (u.tool_home.translation.vector - t.tool_home.translation.vector).norm() < 1e-9,
                "{file}: flange"
            );
        }
    }
}

#[test]
fn the_radii_derived_from_the_collision_meshes_cover_them_away_from_the_samples() {
    let data = pybullet_data();
    for file in ["kuka_iiwa/model.urdf", "franka_panda/panda.urdf"] {
        let path = data.join(file);
        let m = ArmModel::from_file(&path).unwrap();
        let r = [m.radii.upper_arm, m.radii.forearm, m.radii.tool];
        eprintln!(
            "{file}: radii {:.1} / {:.1} / {:.1} cm; {}",
            r[0] * 100.0,
            r[1] * 100.0,
            r[2] * 100.0,
            m.source
        );
        // Radii an arm can have (a few cm to a little over a decimetre).
        assert!(r.iter().all(|&x| (0.03..0.2).contains(&x)), "{file}: {r:?}");
        // The elbow and wrist housings: a vertex of each link, at fresh
        // configurations the radii were not taken over, lies inside its
        // capsule (or within 1 cm of it: the radii are taken over 257
        // configurations, not proven for all).
        let verts = mesh_vertices(&path);
        let worst = worst_outside(&m, &verts, r);
        eprintln!(
            "{file}: the farthest vertex outside its capsule at 200 fresh configurations: {:+.3} mm",
            worst * 1e3
        );
        assert!(worst < 0.01, "{file}: {worst} m");
        // Planted defect: radii 30 % short leave vertices well outside.
        let short = worst_outside(&m, &verts, r.map(|x| 0.7 * x));
        assert!(short > 0.02, "{file}: {short} m");
    }
}

/// How far (m) the farthest vertex lies outside its segment's capsule of
/// radius `r` over 200 random configurations (≤ 0: none outside).
fn worst_outside(m: &ArmModel, verts: &[Vec<nalgebra::Vector3<f64>>], r: [f64; 3]) -> f64 {
    let mut worst = f64::NEG_INFINITY;
    for q in random_q(m, 200, 99) {
        let p = forward(m, &Isometry3::identity(), &q);
        let ends = [(p.s, p.e), (p.e, p.w), (p.w, p.t)];
        for (k, list) in verts.iter().enumerate() {
            let seg_of = [0, 0, 1, 1, 2, 2][k];
            let seg = LineSegment { a: ends[seg_of].0, b: ends[seg_of].1 };
            for v in list {
                let w = (p.link[k + 2] * nalgebra::Point3::from(*v)).coords;
                worst = worst.max(point_segment(&seg, &w).distance - r[seg_of]);
            }
        }
    }
    worst
}

/// The collision-mesh vertices of links 2..7 (index 0 = link 2; the hand is
/// left out), in the
/// base frame at q = 0, by reading the URDF with a plain XML scan (not
/// controller::urdf): each link's collision mesh, placed by the link's
/// frame at q = 0.
fn mesh_vertices(path: &Path) -> Vec<Vec<nalgebra::Vector3<f64>>> {
    let text = std::fs::read_to_string(path).unwrap();
    let links = urdf::chain_links(path).unwrap();
    let dir = path.parent().unwrap();
    links[1..N_JOINTS]
        .iter()
        .map(|(name, frame)| {
            let start = text.find(&format!("<link name=\"{name}\"")).unwrap();
            let body = &text[start..start + text[start..].find("</link>").unwrap()];
            let coll = &body[body.find("<collision>").unwrap()..];
            let f = coll.split("filename=\"").nth(1).unwrap().split('"').next().unwrap();
            let mesh = urdf::mesh::resolve(f, dir);
            urdf::mesh::vertices(&mesh, nalgebra::Vector3::repeat(1.0))
                .unwrap()
                .into_iter()
                .map(|v| (frame * nalgebra::Point3::from(v)).coords)
                .collect()
        })
        .collect()
}
