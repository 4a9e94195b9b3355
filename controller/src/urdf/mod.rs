//! Arm models from URDF files: the joint chain, limits and speed limits as
//! the file gives them, the three capsules' radii from its collision
//! geometry, S, E and W found on the joint axes, converted once to the
//! internal form ([`ArmModel`], product of exponentials at q = 0).
//!
//! ## The chain
//! The arm is the one path from the URDF's root link that crosses exactly
//! seven movable joints (`revolute`, or `continuous`, taken as ±π); the
//! tool frame is the link after the seventh joint, carried on along fixed
//! joints while each link has exactly one child and its joint is fixed (a
//! flange). Joints off that path (fingers, sensors) are held at zero. A
//! prismatic, planar, floating or spherical joint on the path, no path of
//! seven, or several, is refused with what was found. Every joint frame of
//! the path at q = 0, `F = F_parent · origin` (URDF's `rpy` is
//! Rz(y)·Ry(p)·Rx(r)), gives the twist of its joint: axis ωᵢ = R_F · axis,
//! point cᵢ = p_F; the tool frame at q = 0 is M.
//!
//! ## S, E, W and the radii
//! S, E, W by the rule of `arms/*.toml` (`crate::model`): S the point on
//! axis 1 nearest axis 2, E on axis 4 nearest axis 3, W on axis 7 nearest
//! axis 6; parallel axes there, or S, E, W closer than 1 cm, are refused
//! (not an arm the paper's segmentation fits). The upper arm's capsule
//! covers the collision geometry of the links after joints 2 and 3, the
//! forearm's of those after joints 4 and 5, the tool link's of those after
//! joints 6 and 7 and everything carried by the last (a hand): each radius
//! is the largest distance from the segment of any mesh vertex, box corner
//! or sphere, cylinder and capsule (their end spheres), over the home
//! configuration and [`RADIUS_SAMPLES`] configurations spread over the
//! joint ranges. The radii are ours, not published.
//!
//! ## Beside the URDF
//! `robot.standoff.toml` next to `robot.urdf`, when present, may give any
//! of `name`, `description`, `tip` (the tool link), `home` (rad),
//! `arm_angle_reference`, `max_velocity` (rad/s, seven), `[segments]`
//! `upper_arm_radius`, `forearm_radius`, `tool_radius` (m; for arms without
//! collision geometry) and `[points]` as in a model file.

pub mod mesh;
mod tree;

use crate::model::{ArmModel, LinkPoint, ModelError, SegmentRadii, nearest_point_on_line};
use crate::{JointVector, N_JOINTS, Vec3, kinematics, so3};
use nalgebra::Isometry3;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use tree::Tree;

/// Configurations (besides home) the radii are taken over.
pub const RADIUS_SAMPLES: usize = 256;

/// S, E, W closer together than this (m) are refused.
pub const MIN_SEGMENT: f64 = 0.01;

/// What may be given beside the URDF (`robot.standoff.toml`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Beside {
    name: Option<String>,
    description: Option<String>,
    tip: Option<String>,
    home: Option<Vec<f64>>,
    arm_angle_reference: Option<[f64; 3]>,
    max_velocity: Option<Vec<f64>>,
    segments: Option<BesideSegments>,
    points: Option<BesidePoints>,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
struct BesideSegments {
    upper_arm_radius: f64,
    forearm_radius: f64,
    tool_radius: f64,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct BesidePoints {
    S: PointDef,
    E: PointDef,
    W: PointDef,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
struct PointDef {
    axis: usize,
    nearest_to: usize,
}

const DEFAULT_POINTS: BesidePoints = BesidePoints {
    S: PointDef { axis: 1, nearest_to: 2 },
    E: PointDef { axis: 4, nearest_to: 3 },
    W: PointDef { axis: 7, nearest_to: 6 },
};

/// The file given beside `urdf`: same folder, `NAME.standoff.toml`.
pub fn beside_path(urdf: &Path) -> PathBuf {
    let stem = urdf.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    urdf.with_file_name(format!("{stem}.standoff.toml"))
}

/// Load the arm of a URDF file (and what is beside it).
pub fn from_file(path: &Path) -> Result<ArmModel, ModelError> {
    let file = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|source| ModelError::Io { file: file.clone(), source })?;
    let side = beside_path(path);
    let beside = read_beside(&side)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    from_str_with(&text, &file, dir, &beside, &side.display().to_string())
}

/// The arm's links of a URDF file (the child of each of its seven joints,
/// then the tool link) and their frames at q = 0 in the root link's frame.
/// At q, link k's frame is `forward(..).link[k + 1] · frame` (the tool
/// link's: `link[7] · frame`), as for any point of link k.
pub fn chain_links(path: &Path) -> Result<Vec<(String, Isometry3<f64>)>, ModelError> {
    let file = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|source| ModelError::Io { file: file.clone(), source })?;
    let robot = urdf_rs::read_from_string(&text)
        .map_err(|e| ModelError::Parse { file: file.clone(), message: e.to_string() })?;
    let invalid = |reason: String| ModelError::Invalid { file: file.clone(), field: "chain".into(), reason };
    let tree = Tree::new(robot).map_err(invalid)?;
    let beside = read_beside(&beside_path(path))?;
    let chain = tree.chain(beside.tip.as_deref()).map_err(invalid)?;
    let frames = tree.link_frames(&chain, &JointVector::zeros());
    let mut names: Vec<String> =
        chain.movable.iter().map(|&j| tree.robot.joints[j].child.link.clone()).collect();
    names.push(chain.tip.clone());
    Ok(names.into_iter().map(|n| (n.clone(), frames[&n])).collect())
}

/// What is given beside a URDF (`side`): nothing when there is no such
/// file, an error naming it when it does not read or parse.
fn read_beside(side: &Path) -> Result<Beside, ModelError> {
    let file = || side.display().to_string();
    match std::fs::read_to_string(side) {
        Ok(t) => toml::from_str::<Beside>(&t)
            .map_err(|e| ModelError::Parse { file: file(), message: e.to_string().trim_end().to_owned() }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Beside::default()),
        Err(source) => Err(ModelError::Io { file: file(), source }),
    }
}

/// The arm of URDF text; meshes are looked for from `dir`.
pub fn from_str(text: &str, file: &str, dir: &Path) -> Result<ArmModel, ModelError> {
    from_str_with(text, file, dir, &Beside::default(), "NAME.standoff.toml")
}

fn from_str_with(
    text: &str,
    file: &str,
    dir: &Path,
    beside: &Beside,
    side: &str,
) -> Result<ArmModel, ModelError> {
    let err = |field: &str, reason: String| ModelError::Invalid {
        file: file.to_owned(),
        field: field.to_owned(),
        reason,
    };
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| ModelError::Parse { file: file.to_owned(), message: e.to_string() })?;
    let tree = Tree::new(robot).map_err(|r| err("robot", r))?;
    let chain = tree.chain(beside.tip.as_deref()).map_err(|r| err("chain", r))?;
    let mut m = tree.model_at_zero(&chain).map_err(|r| err("chain", r))?;
    m.name = beside.name.clone().unwrap_or_else(|| tree.robot.name.clone());
    m.description = beside
        .description
        .clone()
        .unwrap_or_else(|| format!("{} from URDF, tool frame `{}`", tree.robot.name, chain.tip));
    limits(&tree, &chain, beside, &mut m).map_err(|(f, r)| err(f, r))?;
    points(beside.points.unwrap_or(DEFAULT_POINTS), &mut m).map_err(|(f, r)| err(f, r))?;
    m.home_q = home(beside, &m).map_err(|(f, r)| err(f, format!("{r} (give `{f}` in {side})")))?;
    m.arm_angle_reference = reference(beside, &m).map_err(|(f, r)| err(f, r))?;
    let (radii, how) = match beside.segments {
        Some(s) => (given_radii(s).map_err(|(f, r)| err(f, r))?, format!("radii given in {side}")),
        None => {
            let (r, n) = tree
                .covering_radii(&chain, &m, dir)
                .map_err(|r| err("collision", format!("{r}; or give [segments] radii in {side}")))?;
            (r, format!("radii cover {n} collision points over {} configurations", RADIUS_SAMPLES + 1))
        }
    };
    m.radii = radii;
    m.source = format!(
        "URDF {file}: the chain {} → {}, joint limits and speed limits as written there; {how}; \
         S, E, W on the joint axes (standoff's rule)",
        tree.root, chain.tip
    );
    Ok(m)
}

/// Joint and speed limits from the URDF (speed limits from beside it, if given).
fn limits(
    tree: &Tree,
    chain: &tree::Chain,
    beside: &Beside,
    m: &mut ArmModel,
) -> Result<(), (&'static str, String)> {
    if let Some(v) = &beside.max_velocity
        && v.len() != N_JOINTS
    {
        return Err(("max_velocity", format!("expected {N_JOINTS} values, found {}", v.len())));
    }
    for (i, &j) in chain.movable.iter().enumerate() {
        let joint = &tree.robot.joints[j];
        let (lo, hi) = match joint.joint_type {
            urdf_rs::JointType::Continuous => (-std::f64::consts::PI, std::f64::consts::PI),
            _ => (joint.limit.lower, joint.limit.upper),
        };
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err((
                "limit",
                format!("joint `{}`: lower {lo} and upper {hi} are not a range", joint.name),
            ));
        }
        let v = beside.max_velocity.as_ref().map_or(joint.limit.velocity, |v| v[i]);
        if !(v.is_finite() && v > 0.0) {
            return Err((
                "limit",
                format!(
                    "joint `{}`: speed limit {v} rad/s must be > 0 (give `max_velocity` beside the URDF)",
                    joint.name
                ),
            ));
        }
        (m.q_min[i], m.q_max[i], m.v_max[i]) = (lo, hi, v);
    }
    Ok(())
}

/// S, E, W on the axes at q = 0; refused where the arm has no such points.
fn points(def: BesidePoints, m: &mut ArmModel) -> Result<(), (&'static str, String)> {
    let find = |d: PointDef, what: &str| -> Result<LinkPoint, (&'static str, String)> {
        let ok = |k: usize| (1..=N_JOINTS).contains(&k);
        if !ok(d.axis) || !ok(d.nearest_to) || d.axis.abs_diff(d.nearest_to) != 1 {
            return Err((
                "points",
                format!("{what}: axis and nearest_to must be consecutive joints in 1..=7"),
            ));
        }
        let (k, j) = (d.axis - 1, d.nearest_to - 1);
        let home = nearest_point_on_line(&m.axis_points[k], &m.axes[k], &m.axis_points[j], &m.axes[j])
            .ok_or_else(|| {
                (
                    "points",
                    format!(
                        "{what}: joint axes {} and {} are parallel, so the arm has no {what} point there \
                         (not a 7-DOF arm whose S, E, W the method can place)",
                        d.axis, d.nearest_to
                    ),
                )
            })?;
        Ok(LinkPoint { link: k, home })
    };
    m.shoulder = find(def.S, "S")?;
    m.elbow = find(def.E, "E")?;
    m.wrist = find(def.W, "W")?;
    let (s, e, w) = (m.shoulder.home, m.elbow.home, m.wrist.home);
    for (a, b, what) in [(s, e, "S and E"), (e, w, "E and W")] {
        if (a - b).norm() < MIN_SEGMENT {
            return Err((
                "points",
                format!(
                    "{what} are {:.1} mm apart: no upper arm or forearm to segment",
                    (a - b).norm() * 1e3
                ),
            ));
        }
    }
    Ok(())
}

/// The angle (rad) by which the elbow is bent at `q`: 0 when S, E, W are
/// in a line.
fn bend(m: &ArmModel, q: &JointVector) -> f64 {
    let p = kinematics::forward(m, &Isometry3::identity(), q);
    let (a, b) = (p.e - p.s, p.w - p.e);
    a.cross(&b).norm().atan2(a.dot(&b))
}

/// The elbow must be bent at least this much at home (rad, 15°).
const MIN_HOME_BEND: f64 = 0.26;

/// Home: given beside the URDF, else the middle of every joint's range with
/// the elbow joint moved to a quarter or three quarters of its range if
/// that bends the elbow more (the middle of a symmetric range is often the
/// straight, singular arm).
fn home(beside: &Beside, m: &ArmModel) -> Result<JointVector, (&'static str, String)> {
    if let Some(h) = &beside.home {
        if h.len() != N_JOINTS {
            return Err(("home", format!("expected {N_JOINTS} values, found {}", h.len())));
        }
        let q = JointVector::from_iterator(h.iter().copied());
        m.check_joints(&q).map_err(|e| ("home", e.to_string()))?;
        return Ok(q);
    }
    let mid = (m.q_min + m.q_max) / 2.0;
    let elbow = m.elbow.link;
    let candidates = [0.5, 0.25, 0.75].map(|f| {
        let mut q = mid;
        q[elbow] = m.q_min[elbow] + f * (m.q_max[elbow] - m.q_min[elbow]);
        q
    });
    let best = candidates.iter().copied().max_by(|a, b| bend(m, a).total_cmp(&bend(m, b))).unwrap_or(mid);
    if bend(m, &best) < MIN_HOME_BEND {
        return Err((
            "home",
            format!("no configuration tried bends the elbow {:.0}° or more", MIN_HOME_BEND.to_degrees()),
        ));
    }
    Ok(best)
}

/// v̂ of the arm angle: given, else the base z axis, or x where z lies
/// along S–W at home.
fn reference(beside: &Beside, m: &ArmModel) -> Result<Vec3, (&'static str, String)> {
    if let Some(v) = beside.arm_angle_reference {
        let v = Vec3::new(v[0], v[1], v[2]);
        return so3::unit(&v)
            .map(|u| u.into_inner())
            .ok_or(("arm_angle_reference", "must be a finite non-zero vector".to_owned()));
    }
    let p = kinematics::forward(m, &Isometry3::identity(), &m.home_q);
    let sw = (p.w - p.s).normalize();
    Ok(if Vec3::z().cross(&sw).norm() > 0.1 { Vec3::z() } else { Vec3::x() })
}

fn given_radii(s: BesideSegments) -> Result<SegmentRadii, (&'static str, String)> {
    for r in [s.upper_arm_radius, s.forearm_radius, s.tool_radius] {
        if !(r.is_finite() && r >= 0.0) {
            return Err(("segments", format!("radius {r} must be finite and ≥ 0 (m)")));
        }
    }
    Ok(SegmentRadii { upper_arm: s.upper_arm_radius, forearm: s.forearm_radius, tool: s.tool_radius })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An S-R-S arm (the iiwa's lengths) as URDF: joint `i` of `kinds`
    /// leads from link i−1 to link i; cylinders on links 2–7 unless
    /// `collision` is false; `extra` is put before `</robot>`.
    fn arm(kinds: &[&str], velocity: &str, collision: bool, extra: &str) -> String {
        let offsets = ["0 0 0", "0 0 0.36", "0 0 0", "0 0 0.42", "0 0 0", "0 0 0.40", "0 0 0", "0 0 0.126"];
        let axes = ["0 0 1", "0 1 0", "0 0 1", "0 -1 0", "0 0 1", "0 1 0", "0 0 1"];
        let mut s = String::from("<robot name=\"toy\"><link name=\"l0\"/>");
        for (i, kind) in kinds.iter().enumerate() {
            let c = if collision && i >= 1 {
                "<collision><origin xyz=\"0 0 0.1\"/><geometry><cylinder radius=\"0.05\" length=\"0.2\"/></geometry></collision>"
            } else {
                ""
            };
            s += &format!(
                "<link name=\"l{n}\">{c}</link><joint name=\"j{n}\" type=\"{kind}\"><parent link=\"l{i}\"/><child link=\"l{n}\"/>\
                 <origin xyz=\"{o}\"/><axis xyz=\"{a}\"/><limit lower=\"-2\" upper=\"2\" velocity=\"{velocity}\" effort=\"1\"/></joint>",
                n = i + 1,
                o = offsets[i],
                a = axes[i % 7],
            );
        }
        s += &format!(
            "<link name=\"flange\"/><joint name=\"jf\" type=\"fixed\"><parent link=\"l{}\"/><child link=\"flange\"/><origin xyz=\"{}\"/></joint>{extra}</robot>",
            kinds.len(),
            offsets[7]
        );
        s
    }

    fn load(text: &str) -> Result<ArmModel, String> {
        from_str(text, "toy.urdf", Path::new(".")).map_err(|e| e.to_string())
    }

    #[test]
    fn a_seven_joint_arm_gives_its_chain_points_limits_and_covering_radii() {
        let m = load(&arm(&["revolute"; 7], "1.5", true, "")).unwrap_or_else(|e| panic!("{e}"));
        // S, E, W on the axes: 0.36, 0.78, 1.18 m up; the flange 0.126 above W.
        for (p, z) in [(m.shoulder.home, 0.36), (m.elbow.home, 0.78), (m.wrist.home, 1.18)] {
            assert!((p - Vec3::new(0.0, 0.0, z)).norm() < 1e-12, "{p}");
        }
        assert!((m.tool_home.translation.vector.z - 1.306).abs() < 1e-12);
        assert_eq!((m.q_min[0], m.q_max[6], m.v_max[3]), (-2.0, 2.0, 1.5));
        // Cylinders 5 cm in radius, 20 cm long, starting at each joint:
        // the radii cover them (≥ 5 cm) without swallowing the arm.
        for r in [m.radii.upper_arm, m.radii.forearm, m.radii.tool] {
            assert!((0.05..0.25).contains(&r), "{r}");
        }
        // The home pose bends the elbow (the middle of ±2 is the straight arm).
        assert!(bend(&m, &m.home_q) > MIN_HOME_BEND);
    }

    #[test]
    fn arms_the_method_cannot_serve_are_refused_with_what_was_found() {
        let cases = [
            (arm(&["revolute"; 6], "1", true, ""), "(the most is 6): not a 7-DOF arm"),
            (
                arm(
                    &[
                        "revolute",
                        "revolute",
                        "prismatic",
                        "revolute",
                        "revolute",
                        "revolute",
                        "revolute",
                        "revolute",
                    ],
                    "1",
                    true,
                    "",
                ),
                "crosses a prismatic joint `j3`: the method serves arms of revolute joints",
            ),
            (arm(&["revolute"; 7], "0", true, ""), "speed limit 0 rad/s must be > 0"),
            (arm(&["revolute"; 7], "1", false, ""), "have no collision geometry; or give [segments] radii"),
            ("<robot name=\"x\"><link name=\"a\"/><joint".to_owned(), "toy.urdf"),
            (
                arm(&["revolute"; 7], "1", true, "<link name=\"stray\"/>"),
                "expected one root link, found 2: l0, stray",
            ),
        ];
        for (text, want) in cases {
            match load(&text) {
                Ok(_) => panic!("accepted; wanted `{want}`"),
                Err(e) => assert!(e.contains(want), "`{e}` does not say `{want}`"),
            }
        }
        // A chain with parallel joint 1 and 2 axes has no shoulder point.
        let parallel = arm(&["revolute"; 7], "1", true, "").replacen(
            "<axis xyz=\"0 1 0\"/>",
            "<axis xyz=\"0 0 1\"/>",
            1,
        );
        assert!(load(&parallel).is_err_and(|e| e.contains("axes 1 and 2 are parallel")));
    }

    #[test]
    fn what_is_given_beside_the_urdf_is_used() {
        let dir = std::env::temp_dir().join(format!("standoff-urdf-beside-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_default();
        let path = dir.join("toy.urdf");
        std::fs::write(&path, arm(&["revolute"; 7], "1", false, "")).unwrap_or_default();
        std::fs::write(
            dir.join("toy.standoff.toml"),
            "name = \"mine\"\ntip = \"l7\"\nhome = [0, 0.3, 0, -1.2, 0, 0.9, 0]\nmax_velocity = [1, 1, 1, 1, 2, 2, 2]\n\
             [segments]\nupper_arm_radius = 0.08\nforearm_radius = 0.07\ntool_radius = 0.06\n",
        )
        .unwrap_or_default();
        let m = from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(m.name, "mine");
        assert!((m.tool_home.translation.vector.z - 1.18).abs() < 1e-12, "the tip is l7, not the flange");
        assert_eq!((m.radii.upper_arm, m.v_max[6], m.home_q[3]), (0.08, 2.0, -1.2));
        std::fs::write(dir.join("toy.standoff.toml"), "colour = 3\n").unwrap_or_default();
        assert!(from_file(&path).is_err_and(|e| e.to_string().contains("toy.standoff.toml")));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
