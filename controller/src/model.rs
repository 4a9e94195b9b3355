//! Arm models as data.
//!
//! A model file (TOML, see `arms/*.toml`) describes a 7-joint serial chain in
//! one of three conventions — product of exponentials (`poe`), standard
//! Denavit–Hartenberg (`dh`) or modified/Craig DH (`mdh`) — in metres,
//! millimetres or inches and degrees or radians. At load it is converted
//! once to the one internal form, [`ArmModel`]: the product of exponentials
//! in the arm's base frame, SI units, with
//!
//! `T(q) = e^[ξ₁]q₁ · e^[ξ₂]q₂ ⋯ e^[ξ₇]q₇ · M`,
//!
//! each revolute twist ξᵢ given by a unit axis ωᵢ and a point cᵢ on it at
//! q = 0, and M the tool frame at q = 0.
//!
//! ## The points S, E, W, T
//! Arms with lateral offsets (the RRC K-1207i, the Panda) have no point where
//! consecutive axes meet. standoff defines each of S, E, W as **the point on
//! joint axis `axis` nearest to joint axis `nearest_to`** (1-based joint
//! numbers, consecutive joints), computed at q = 0. A point on axis k is
//! invariant under joint k's rotation, so it rides on the body *before*
//! joint k (link k−1; link 0 is the base). Where the axes intersect (the
//! iiwa's spherical shoulder, elbow and wrist) this is the intersection.
//! T is the origin of the tool frame.

use crate::so3;
use crate::{JointVector, N_JOINTS, Vec3};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion};
use serde::Deserialize;
use std::path::Path;

/// Why a model could not be loaded. Every message names the file and, where
/// one is at fault, the field.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file's path.
        file: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML or does not match the model's schema.
    #[error("{file}: {message}")]
    Parse {
        /// The file's path.
        file: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A field has a value the model cannot use.
    #[error("{file}: field `{field}`: {reason}")]
    Invalid {
        /// The file's path.
        file: String,
        /// The field's name.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A name that is neither a built-in model nor a file.
    #[error(
        "unknown arm model `{0}`: use one of {names} or a path to a model file (TOML or URDF)",
        names = BUILTIN_NAMES.join(", ")
    )]
    Unknown(String),
}

/// The models shipped in `arms/`, by name.
pub const BUILTIN_NAMES: [&str; 3] = ["rrc-k1207i", "iiwa14", "panda"];

const BUILTIN: [(&str, &str); 3] = [
    ("rrc-k1207i", include_str!("../../arms/rrc-k1207i.toml")),
    ("iiwa14", include_str!("../../arms/iiwa14.toml")),
    ("panda", include_str!("../../arms/panda.toml")),
];

/// Radii (m) of the three capsules the paper segments the arm into.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentRadii {
    /// Upper arm S–E.
    pub upper_arm: f64,
    /// Forearm E–W.
    pub forearm: f64,
    /// Tool link W–T.
    pub tool: f64,
}

/// A point that rides on one link: its position at q = 0 (base frame) and
/// the number of joints (0..=7) whose motion carries it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkPoint {
    /// Joints 1..=`link` move this point; it is fixed in link `link`.
    pub link: usize,
    /// Position at q = 0, base frame (m).
    pub home: Vec3,
}

/// An arm model in the internal form: product of exponentials, base frame, SI.
#[derive(Debug, Clone)]
pub struct ArmModel {
    /// The model's name (a built-in one's is its key in [`BUILTIN_NAMES`]).
    pub name: String,
    /// One line on what arm this is.
    pub description: String,
    /// Where the numbers come from, as written in the file.
    pub source: String,
    /// Unit joint axes ωᵢ at q = 0 (base frame).
    pub axes: [Vec3; N_JOINTS],
    /// A point cᵢ on each joint axis at q = 0 (base frame, m).
    pub axis_points: [Vec3; N_JOINTS],
    /// Tool frame M at q = 0 (base frame).
    pub tool_home: Isometry3<f64>,
    /// Lower joint limits (rad).
    pub q_min: JointVector,
    /// Upper joint limits (rad).
    pub q_max: JointVector,
    /// Joint speed limits (rad/s), > 0.
    pub v_max: JointVector,
    /// Joint acceleration and jerk limits (rad/s², rad/s³), where the
    /// model file gives them for every joint (`max_acceleration`,
    /// `max_jerk`): what libfranka holds a Panda's command stream to.
    /// Carried and reported; the cycle does not yet shape its commands
    /// within them (bridge::protocol::drake_panda § Not yet).
    pub motion_limits: Option<MotionLimits>,
    /// The three capsules' radii.
    pub radii: SegmentRadii,
    /// Whether the radii and limits are published figures (false: our estimates).
    pub radii_published: bool,
    /// The shoulder point S.
    pub shoulder: LinkPoint,
    /// The elbow point E.
    pub elbow: LinkPoint,
    /// The wrist point W.
    pub wrist: LinkPoint,
    /// A comfortable, non-singular start configuration (rad).
    pub home_q: JointVector,
    /// Default arm-angle reference vector v̂ (unit, base frame).
    pub arm_angle_reference: Vec3,
}

/// Per-joint acceleration and jerk limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLimits {
    /// Acceleration (rad/s²), > 0.
    pub a_max: JointVector,
    /// Jerk (rad/s³), > 0.
    pub j_max: JointVector,
}

// ---------------------------------------------------------------- raw file

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    name: String,
    #[serde(default)]
    description: String,
    source: String,
    length_unit: LengthUnit,
    angle_unit: AngleUnit,
    convention: Convention,
    joint: Vec<RawJoint>,
    #[serde(default)]
    tool: RawTool,
    points: RawPoints,
    segments: RawSegments,
    home: Vec<f64>,
    arm_angle_reference: [f64; 3],
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum LengthUnit {
    M,
    Mm,
    In,
}

impl LengthUnit {
    fn to_m(self) -> f64 {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Mm => 1e-3,
            LengthUnit::In => 0.0254,
        }
    }
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum AngleUnit {
    Deg,
    Rad,
}

impl AngleUnit {
    fn to_rad(self) -> f64 {
        match self {
            AngleUnit::Deg => std::f64::consts::PI / 180.0,
            AngleUnit::Rad => 1.0,
        }
    }
}

#[derive(Debug, Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
enum Convention {
    Poe,
    Dh,
    Mdh,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJoint {
    // poe
    axis: Option<[f64; 3]>,
    offset: Option<[f64; 3]>,
    // dh / mdh
    a: Option<f64>,
    d: Option<f64>,
    alpha: Option<f64>,
    #[serde(default)]
    theta: f64,
    // limits
    min: f64,
    max: f64,
    max_velocity: f64,
    /// Angle units per s² (optional; every joint or none).
    max_acceleration: Option<f64>,
    /// Angle units per s³ (optional; every joint or none).
    max_jerk: Option<f64>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawTool {
    #[serde(default)]
    offset: [f64; 3],
    #[serde(default)]
    rpy: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct RawPoints {
    S: RawPointDef,
    E: RawPointDef,
    W: RawPointDef,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
struct RawPointDef {
    axis: usize,
    nearest_to: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSegments {
    upper_arm_radius: f64,
    forearm_radius: f64,
    tool_radius: f64,
    published: bool,
}

// ---------------------------------------------------------------- loading

impl ArmModel {
    /// A shipped model by name (`rrc-k1207i`, `iiwa14`, `panda`), or a model
    /// file by path.
    pub fn load(name_or_path: &str) -> Result<Self, ModelError> {
        if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Self::from_toml_str(text, &format!("arms/{name}.toml"));
        }
        let path = Path::new(name_or_path);
        if path.extension().is_some_and(|e| e == "toml" || e.eq_ignore_ascii_case("urdf")) || path.exists() {
            return Self::from_file(path);
        }
        Err(ModelError::Unknown(name_or_path.to_owned()))
    }

    /// Load a model file: TOML, or URDF (`.urdf`, [`crate::urdf`]).
    pub fn from_file(path: &Path) -> Result<Self, ModelError> {
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("urdf")) {
            return crate::urdf::from_file(path);
        }
        let file = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|source| ModelError::Io { file: file.clone(), source })?;
        Self::from_toml_str(&text, &file)
    }

    /// Parse and validate model text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ModelError> {
        let raw: RawModel = toml::from_str(text).map_err(|e| ModelError::Parse {
            file: file.to_owned(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        Builder { file, raw: &raw }.build()
    }
}

struct Builder<'a> {
    file: &'a str,
    raw: &'a RawModel,
}

impl Builder<'_> {
    fn err(&self, field: impl Into<String>, reason: impl Into<String>) -> ModelError {
        ModelError::Invalid { file: self.file.to_owned(), field: field.into(), reason: reason.into() }
    }

    fn finite(&self, field: &str, x: f64) -> Result<f64, ModelError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(field, format!("must be a finite number, found {x}")))
        }
    }

    fn vec3(&self, field: &str, v: [f64; 3]) -> Result<Vec3, ModelError> {
        for (i, x) in v.iter().enumerate() {
            self.finite(&format!("{field}[{i}]"), *x)?;
        }
        Ok(Vec3::new(v[0], v[1], v[2]))
    }

    fn joint_field(&self, i: usize, name: &str, v: Option<f64>) -> Result<f64, ModelError> {
        let field = format!("joint[{}].{name}", i + 1);
        match v {
            Some(x) => self.finite(&field, x),
            None => Err(self.err(
                field,
                format!("missing (required by convention `{:?}`)", self.raw.convention).to_lowercase(),
            )),
        }
    }

    fn build(&self) -> Result<ArmModel, ModelError> {
        let raw = self.raw;
        if raw.joint.len() != N_JOINTS {
            return Err(self.err("joint", format!("expected {N_JOINTS} joints, found {}", raw.joint.len())));
        }
        if raw.home.len() != N_JOINTS {
            return Err(self.err("home", format!("expected {N_JOINTS} values, found {}", raw.home.len())));
        }
        let (axes, points, tool_home) = self.chain()?;
        let (q_min, q_max, v_max) = self.limits()?;
        let motion_limits = self.motion_limits()?;
        let home_q = self.home(&q_min, &q_max)?;
        let seg = &raw.segments;
        let radii = self.radii()?;
        let point = |field: &str, def: RawPointDef| self.link_point(field, def, &axes, &points);
        let shoulder = point("S", raw.points.S)?;
        let elbow = point("E", raw.points.E)?;
        let wrist = point("W", raw.points.W)?;
        let v = self.vec3("arm_angle_reference", raw.arm_angle_reference)?;
        let Some(v) = so3::unit(&v) else {
            return Err(self.err("arm_angle_reference", "must be a non-zero vector"));
        };

        Ok(ArmModel {
            name: raw.name.clone(),
            description: raw.description.clone(),
            source: raw.source.clone(),
            axes,
            axis_points: points,
            tool_home,
            q_min,
            q_max,
            v_max,
            motion_limits,
            radii,
            radii_published: seg.published,
            shoulder,
            elbow,
            wrist,
            home_q,
            arm_angle_reference: v.into_inner(),
        })
    }

    /// Zero-configuration joint axes and points, and the tool frame at
    /// home, in the base frame (m), by the model's convention.
    fn chain(&self) -> Result<Chain, ModelError> {
        let raw = self.raw;
        let (lu, au) = (raw.length_unit.to_m(), raw.angle_unit.to_rad());
        let tool_offset = self.vec3("tool.offset", raw.tool.offset)? * lu;
        let tool_rpy = self.vec3("tool.rpy", raw.tool.rpy)? * au;
        let tool_rot = so3::from_rpy(tool_rpy.x, tool_rpy.y, tool_rpy.z);
        match raw.convention {
            Convention::Poe => self.poe_chain(&tool_rot, tool_offset),
            Convention::Dh | Convention::Mdh => self.dh_chain(&tool_rot, tool_offset),
        }
    }

    /// Product of exponentials: each joint's unit axis and its offset from the last.
    fn poe_chain(&self, tool_rot: &Matrix3<f64>, tool_offset: Vec3) -> Result<Chain, ModelError> {
        let raw = self.raw;
        let lu = raw.length_unit.to_m();
        let mut axes = [Vec3::zeros(); N_JOINTS];
        let mut points = [Vec3::zeros(); N_JOINTS];
        let mut at = Vec3::zeros();
        for (i, j) in raw.joint.iter().enumerate() {
            let name = format!("joint[{}]", i + 1);
            let Some(axis) = j.axis else {
                return Err(self.err(format!("{name}.axis"), "missing (required by convention `poe`)"));
            };
            let axis = self.vec3(&format!("{name}.axis"), axis)?;
            let n = axis.norm();
            if (n - 1.0).abs() > 1e-9 {
                return Err(self.err(format!("{name}.axis"), format!("must be a unit vector, has norm {n}")));
            }
            let off = self.vec3(
                &format!("{name}.offset"),
                j.offset.ok_or_else(|| {
                    self.err(format!("{name}.offset"), "missing (required by convention `poe`)")
                })?,
            )?;
            at += off * lu;
            axes[i] = axis;
            points[i] = at;
        }
        Ok((axes, points, isometry(tool_rot, &(at + tool_offset))))
    }

    /// Standard or modified DH: the transforms chained at q = 0 give each joint's axis.
    fn dh_chain(&self, tool_rot: &Matrix3<f64>, tool_offset: Vec3) -> Result<Chain, ModelError> {
        let raw = self.raw;
        let (lu, au) = (raw.length_unit.to_m(), raw.angle_unit.to_rad());
        let mut axes = [Vec3::zeros(); N_JOINTS];
        let mut points = [Vec3::zeros(); N_JOINTS];
        // Chain the DH transforms at q = 0 to find each joint's axis.
        let mut frame = Isometry3::identity();
        for (i, j) in raw.joint.iter().enumerate() {
            if j.axis.is_some() || j.offset.is_some() {
                return Err(self.err(
                    format!("joint[{}]", i + 1),
                    "`axis`/`offset` belong to convention `poe`; DH joints take a, d, alpha, theta",
                ));
            }
            let a = self.joint_field(i, "a", j.a)? * lu;
            let d = self.joint_field(i, "d", j.d)? * lu;
            let alpha = self.joint_field(i, "alpha", j.alpha)? * au;
            let theta = self.finite(&format!("joint[{}].theta", i + 1), j.theta)? * au;
            let rz = |t: f64| rot(&so3::rodrigues(&Vec3::z(), t));
            let rx = |t: f64| rot(&so3::rodrigues(&Vec3::x(), t));
            let tz = |t: f64| trans(&Vec3::new(0.0, 0.0, t));
            let tx = |t: f64| trans(&Vec3::new(t, 0.0, 0.0));
            if raw.convention == Convention::Dh {
                // Standard DH: joint i turns about z_{i−1};
                // T_i = Rz(θ)·Tz(d)·Tx(a)·Rx(α).
                axes[i] = frame.rotation * Vec3::z();
                points[i] = frame.translation.vector;
                frame = frame * rz(theta) * tz(d) * tx(a) * rx(alpha);
            } else {
                // Modified DH (Craig): T_i = Rx(α_{i−1})·Tx(a_{i−1})·Rz(θ)·Tz(d);
                // joint i turns about z_i.
                frame = frame * rx(alpha) * tx(a);
                axes[i] = frame.rotation * Vec3::z();
                points[i] = frame.translation.vector;
                frame = frame * rz(theta) * tz(d);
            }
        }
        Ok((axes, points, frame * isometry(tool_rot, &tool_offset)))
    }

    /// Joint limits and speed limits (rad, rad/s).
    fn limits(&self) -> Result<(JointVector, JointVector, JointVector), ModelError> {
        let raw = self.raw;
        let au = raw.angle_unit.to_rad();
        let mut q_min = JointVector::zeros();
        let mut q_max = JointVector::zeros();
        let mut v_max = JointVector::zeros();
        for (i, j) in raw.joint.iter().enumerate() {
            let name = format!("joint[{}]", i + 1);
            q_min[i] = self.finite(&format!("{name}.min"), j.min)? * au;
            q_max[i] = self.finite(&format!("{name}.max"), j.max)? * au;
            v_max[i] = self.finite(&format!("{name}.max_velocity"), j.max_velocity)? * au;
            if q_min[i] > q_max[i] {
                return Err(self
                    .err(format!("{name}.min"), format!("min ({}) is greater than max ({})", j.min, j.max)));
            }
            if v_max[i] <= 0.0 {
                return Err(self.err(format!("{name}.max_velocity"), "must be > 0"));
            }
        }
        Ok((q_min, q_max, v_max))
    }

    /// The acceleration and jerk limits, when every joint gives both.
    fn motion_limits(&self) -> Result<Option<MotionLimits>, ModelError> {
        let raw = self.raw;
        let au = raw.angle_unit.to_rad();
        let given = raw.joint.iter().filter(|j| j.max_acceleration.is_some() || j.max_jerk.is_some()).count();
        if given == 0 {
            return Ok(None);
        }
        let mut a_max = JointVector::zeros();
        let mut j_max = JointVector::zeros();
        for (i, j) in raw.joint.iter().enumerate() {
            let name = format!("joint[{}]", i + 1);
            for (field, v, out) in [
                ("max_acceleration", j.max_acceleration, &mut a_max[i]),
                ("max_jerk", j.max_jerk, &mut j_max[i]),
            ] {
                let Some(v) = v else {
                    return Err(self.err(
                        format!("{name}.{field}"),
                        "missing: give max_acceleration and max_jerk for every joint or for none",
                    ));
                };
                let v = self.finite(&format!("{name}.{field}"), v)? * au;
                if v <= 0.0 {
                    return Err(self.err(format!("{name}.{field}"), "must be > 0"));
                }
                *out = v;
            }
        }
        Ok(Some(MotionLimits { a_max, j_max }))
    }

    /// The home configuration, inside the limits.
    fn home(&self, q_min: &JointVector, q_max: &JointVector) -> Result<JointVector, ModelError> {
        let raw = self.raw;
        let au = raw.angle_unit.to_rad();
        let mut home_q = JointVector::zeros();
        for (i, h) in raw.home.iter().enumerate() {
            home_q[i] = self.finite(&format!("home[{i}]"), *h)? * au;
            if home_q[i] < q_min[i] || home_q[i] > q_max[i] {
                return Err(
                    self.err(format!("home[{i}]"), format!("{} lies outside joint {}'s limits", h, i + 1))
                );
            }
        }
        Ok(home_q)
    }

    /// The segments' capsule radii (m).
    fn radii(&self) -> Result<SegmentRadii, ModelError> {
        let seg = &self.raw.segments;
        let lu = self.raw.length_unit.to_m();
        let radius = |field: &str, r: f64| -> Result<f64, ModelError> {
            let r = self.finite(&format!("segments.{field}"), r)?;
            if r < 0.0 {
                return Err(self.err(format!("segments.{field}"), "must be ≥ 0"));
            }
            Ok(r * lu)
        };
        Ok(SegmentRadii {
            upper_arm: radius("upper_arm_radius", seg.upper_arm_radius)?,
            forearm: radius("forearm_radius", seg.forearm_radius)?,
            tool: radius("tool_radius", seg.tool_radius)?,
        })
    }

    /// S, E or W: the point of axis `def.axis` nearest the next (or last)
    /// axis at q = 0, carried by that joint's link.
    fn link_point(
        &self,
        field: &str,
        def: RawPointDef,
        axes: &[Vec3; N_JOINTS],
        points: &[Vec3; N_JOINTS],
    ) -> Result<LinkPoint, ModelError> {
        let field = format!("points.{field}");
        let ok = |k: usize| (1..=N_JOINTS).contains(&k);
        if !ok(def.axis) || !ok(def.nearest_to) || def.axis.abs_diff(def.nearest_to) != 1 {
            return Err(self.err(
                field,
                format!(
                    "axis {} and nearest_to {} must be consecutive joint numbers in 1..=7",
                    def.axis, def.nearest_to
                ),
            ));
        }
        let (k, j) = (def.axis - 1, def.nearest_to - 1);
        let home = nearest_point_on_line(&points[k], &axes[k], &points[j], &axes[j])
            .ok_or_else(|| self.err(&field, "the two axes are parallel at q = 0"))?;
        Ok(LinkPoint { link: k, home })
    }
}

/// A chain at q = 0: each joint's axis and a point on it, and the tool
/// frame (base frame, m).
type Chain = ([Vec3; N_JOINTS], [Vec3; N_JOINTS], Isometry3<f64>);

fn isometry(r: &Matrix3<f64>, t: &Vec3) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*t),
        // r is built from exact elementary rotations: already orthonormal.
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r)),
    )
}

fn rot(r: &Matrix3<f64>) -> Isometry3<f64> {
    isometry(r, &Vec3::zeros())
}

fn trans(t: &Vec3) -> Isometry3<f64> {
    Isometry3::translation(t.x, t.y, t.z)
}

/// The point on line (p, a) nearest to line (q, b); `None` when parallel.
/// With w = p − q: s = (b·w·(a·b) − a·w·(b·b)) / (a·a·b·b − (a·b)²).
pub fn nearest_point_on_line(p: &Vec3, a: &Vec3, q: &Vec3, b: &Vec3) -> Option<Vec3> {
    let w = p - q;
    let (aa, bb, ab) = (a.dot(a), b.dot(b), a.dot(b));
    let den = aa * bb - ab * ab;
    if den <= 1e-12 * aa * bb {
        return None;
    }
    let s = (ab * b.dot(&w) - bb * a.dot(&w)) / den;
    Some(p + a * s)
}

impl ArmModel {
    /// Whether `q` is finite and within the joint position limits.
    pub fn check_joints(&self, q: &JointVector) -> Result<(), JointLimitError> {
        for i in 0..N_JOINTS {
            if !q[i].is_finite() {
                return Err(JointLimitError {
                    joint: i + 1,
                    value: q[i],
                    min: self.q_min[i],
                    max: self.q_max[i],
                });
            }
            if q[i] < self.q_min[i] - 1e-12 || q[i] > self.q_max[i] + 1e-12 {
                return Err(JointLimitError {
                    joint: i + 1,
                    value: q[i],
                    min: self.q_min[i],
                    max: self.q_max[i],
                });
            }
        }
        Ok(())
    }
}

/// A joint value that is non-finite or outside its limits.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("joint {joint} = {value} rad is outside [{min}, {max}] rad")]
pub struct JointLimitError {
    /// The joint's number (1-based, as in messages).
    pub joint: usize,
    /// The value given (rad).
    pub value: f64,
    /// Its lower limit (rad).
    pub min: f64,
    /// Its upper limit (rad).
    pub max: f64,
}
