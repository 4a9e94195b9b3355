//! Scene files (TOML): arms, objects, bounding box, D, detection threshold
//! and stand-off distances, loaded into a detection [`Database`].
//!
//! ```toml
//! name = "example"
//! length_unit = "m"          # m | cm | mm | in
//! angle_unit = "deg"         # deg | rad (base rpy, arm q, box rpy)
//! tool_zone = 0.10           # D
//! detection_threshold = 0.40
//! stand_off = 0.10           # default d_r
//! face_distance = "exact"    # exact | paper
//! zone_rule = "portions"     # portions | paper (which obstacles each zone sees)
//!
//! [bounding_box]
//! min = [-1, -1, 0]
//! max = [1, 1, 2]
//!
//! [[arm]]
//! name = "left"
//! model = "rrc-k1207i"       # or a model file path, relative to the scene file
//! base_xyz = [0, 0, 0.5]
//! base_rpy = [0, -90, 0]
//! q = [0, 30, 0, 70, 0, 40, 0]
//! unit = "standoff"          # optional: its unit's protocol (standoff | drake-iiwa)
//!
//! [[object]]
//! name = "window"
//! kind = "edges"             # edges | faces | polyhedron | mesh | sphere | box
//! vertices = [[0.8, -0.3, 0.7], [0.8, 0.3, 0.7], [0.8, 0.3, 1.3], [0.8, -0.3, 1.3]]
//! edges = [[0, 1], [1, 2], [2, 3], [3, 0]]
//! radius = 0.02
//! stand_off = 0.10
//!
//! [[sensor]]                 # optional: a proximity sensor on an arm (docs/sensing.md)
//! name = "tip"
//! arm = "left"
//! segment = "tool"           # upper_arm | forearm | tool
//! at = 1.0                   # along it: 0 proximal end, 1 distal end
//! toward = [0, 0, -1]        # where it looks, with the arm at its scene pose
//! half_angle = 12.5          # the cone's (angle_unit)
//! range = [0.02, 0.40]       # least and greatest range (length_unit)
//! rate = 100                 # Hz
//! noise = 0.002              # range noise, 1σ (length_unit)
//!
//! [[obstacle_list]]          # optional: replace a segment's automatic list
//! arm = "left"
//! segment = "tool"           # upper_arm | forearm | tool
//! objects = ["window"]
//! ```
//!
//! Faces are convex and planar, vertices counter-clockwise seen from
//! outside; a polyhedron's faces must all wind that way. Errors name the
//! file, the object (with its line) and the reason. Every key, its unit,
//! range and default: docs/scene-format.md.

use crate::detection::{Category, Database, DatabaseError, FaceMethod, FeatureShape, ZoneRule};
use crate::geometry::LineSegment;
use crate::geometry::bounding_box::HollowBox;
use crate::geometry::mesh::TriangleMesh;
use crate::geometry::obb::Obb;
use crate::geometry::polygon::ConvexPolygon;
use crate::geometry::polyhedron::ConvexPolyhedron;
use crate::geometry::sphere::Sphere;
use crate::kinematics::Segment;
use crate::model::ArmModel;
use crate::{JointVector, Vec3, so3};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The scenes shipped in `scenes/`, by name.
pub const BUILTIN_NAMES: [&str; 5] = ["rrc-lab", "rrc-cell", "ranger", "iiwa-table", "panda-shelf"];

const BUILTIN: [(&str, &str); 5] = [
    ("rrc-lab", include_str!("../../scenes/rrc-lab.toml")),
    ("rrc-cell", include_str!("../../scenes/rrc-cell.toml")),
    ("ranger", include_str!("../../scenes/ranger.toml")),
    ("iiwa-table", include_str!("../../scenes/iiwa-table.toml")),
    ("panda-shelf", include_str!("../../scenes/panda-shelf.toml")),
];

/// The text of a shipped scene, by name.
pub fn builtin_text(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The most `[[object]]` tables a scene may hold.
pub const MAX_OBJECTS: usize = 1000;

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// Not valid TOML, or not a scene's schema.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A value the scene cannot use.
    #[error("{file}: {what}: {reason}")]
    Invalid {
        /// The file.
        file: String,
        /// The table or object at fault.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A name that is neither a built-in scene nor a file.
    #[error("unknown scene `{0}`: use one of {names} or a path to a scene file", names = BUILTIN_NAMES.join(", "))]
    Unknown(String),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    name: String,
    #[serde(default)]
    description: String,
    length_unit: String,
    angle_unit: String,
    tool_zone: f64,
    detection_threshold: f64,
    stand_off: f64,
    #[serde(default)]
    face_distance: Option<String>,
    #[serde(default)]
    zone_rule: Option<String>,
    #[serde(default)]
    bounding_box: Option<RawBox>,
    #[serde(default)]
    arm: Vec<toml::Spanned<RawArm>>,
    #[serde(default)]
    object: Vec<toml::Spanned<RawObject>>,
    #[serde(default)]
    obstacle_list: Vec<toml::Spanned<RawList>>,
    #[serde(default)]
    sensor: Vec<toml::Spanned<RawSensor>>,
    #[serde(default)]
    camera: Vec<toml::Spanned<RawCamera>>,
}

/// A `[[camera]]`: a depth camera of the cell (`crate::sensing::Camera`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    name: String,
    point_radius: Option<f64>,
    #[serde(default = "default_cloud_age")]
    max_age: f64,
    pose_xyz: Option<[f64; 3]>,
    pose_rpy: Option<[f64; 3]>,
    stand_off: Option<f64>,
}

fn default_cloud_age() -> f64 {
    0.2
}

/// A `[[sensor]]`: a proximity sensor on an arm (`crate::sensing`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensor {
    name: String,
    arm: String,
    segment: String,
    at: f64,
    toward: [f64; 3],
    link: Option<usize>,
    half_angle: f64,
    range: [f64; 2],
    #[serde(default = "default_sensor_rate")]
    rate: f64,
    #[serde(default)]
    noise: f64,
    stand_off: Option<f64>,
}

fn default_sensor_rate() -> f64 {
    100.0
}

/// What a scenario file adds to its scene: its `[[object]]` and
/// `[[obstacle_arm]]` tables, in the scene format (the scenario's other
/// keys are the scenario parser's, and ignored here).
#[derive(Debug, Default, Deserialize)]
struct RawAdditions {
    #[serde(default)]
    object: Vec<toml::Spanned<RawObject>>,
    #[serde(default)]
    obstacle_arm: Vec<toml::Spanned<RawArm>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBox {
    min: [f64; 3],
    max: [f64; 3],
    stand_off: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArm {
    name: String,
    model: String,
    #[serde(default)]
    base_xyz: [f64; 3],
    #[serde(default)]
    base_rpy: [f64; 3],
    q: Option<Vec<f64>>,
    /// The protocol of the arm's unit (`bridge run --unit`), if not the default.
    unit: Option<String>,
    stand_off: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObject {
    name: String,
    kind: String,
    #[serde(default)]
    vertices: Vec<[f64; 3]>,
    #[serde(default)]
    edges: Vec<[usize; 2]>,
    #[serde(default)]
    faces: Vec<Vec<usize>>,
    #[serde(default)]
    triangles: Vec<[usize; 3]>,
    center: Option<[f64; 3]>,
    radius: Option<f64>,
    half_extents: Option<[f64; 3]>,
    #[serde(default)]
    rpy: [f64; 3],
    stand_off: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawList {
    arm: String,
    segment: String,
    objects: Vec<String>,
}

/// A loaded scene: its database and descriptive fields.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The scene's name.
    pub name: String,
    /// One line on what the scene shows.
    pub description: String,
    /// Its obstacles and arms.
    pub database: Database,
    /// Per arm (in the database's order): the protocol its unit speaks, when
    /// the scene says (`unit = "drake-iiwa"` in its `[[arm]]`); data for
    /// the bridge, which knows the protocols.
    pub units: Vec<Option<String>>,
}

impl Scene {
    /// A shipped scene by name (`rrc-lab`, `ranger`) or a scene file by path.
    pub fn load(name_or_path: &str) -> Result<Self, SceneError> {
        Self::load_adding(name_or_path, "", "")
    }

    /// [`Scene::load`], with what the scenario file `scenario` (its text,
    /// and its name for errors) adds: its `[[object]]` tables as more
    /// objects and its `[[obstacle_arm]]` tables as more arms, in the
    /// scene format. An error in one of them names the scenario file and
    /// the line there.
    pub fn load_adding(name_or_path: &str, scenario: &str, scenario_file: &str) -> Result<Self, SceneError> {
        let extra = (!scenario.is_empty()).then_some((scenario, scenario_file));
        if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Self::parse(text, &format!("scenes/{name}.toml"), None, extra);
        }
        let path = Path::new(name_or_path);
        if path.extension().is_some_and(|e| e == "toml") || path.exists() {
            let file = path.display().to_string();
            let text = crate::files::read_capped(path, crate::files::MAX_TEXT_FILE)
                .map_err(|source| SceneError::Io { file: file.clone(), source })?;
            return Self::parse(&text, &file, path.parent().map(Path::to_path_buf), extra);
        }
        Err(SceneError::Unknown(name_or_path.to_owned()))
    }

    /// Parse and validate scene text; `file` names it in errors, `dir` is
    /// where relative model paths are looked up.
    pub fn from_toml_str(text: &str, file: &str, dir: Option<PathBuf>) -> Result<Self, SceneError> {
        Self::parse(text, file, dir, None)
    }

    /// The scene `text` of `file`, and what a scenario (its text and file)
    /// adds to it.
    fn parse(
        text: &str,
        file: &str,
        dir: Option<PathBuf>,
        extra: Option<(&str, &str)>,
    ) -> Result<Self, SceneError> {
        let raw: RawScene = toml::from_str(text).map_err(|e| SceneError::Parse {
            file: file.to_owned(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        let added: RawAdditions = match extra {
            Some((t, f)) => toml::from_str(t).map_err(|e| SceneError::Parse {
                file: f.to_owned(),
                message: e.to_string().trim_end().to_owned(),
            })?,
            None => RawAdditions::default(),
        };
        Loader { file, dir, text, extra }.build(raw, added)
    }
}

/// A segment by its name in scene files.
fn segment_named(name: &str) -> Result<Segment, String> {
    Segment::ALL
        .into_iter()
        .find(|s| s.name() == name)
        .ok_or_else(|| format!("segment `{name}` is not one of upper_arm, forearm, tool"))
}

struct Loader<'a> {
    file: &'a str,
    text: &'a str,
    dir: Option<PathBuf>,
    /// A scenario's text and file, whose additions are located there.
    extra: Option<(&'a str, &'a str)>,
}

/// `line L, column C` of where `span` starts in `text`.
fn line_column(text: &str, span: &std::ops::Range<usize>) -> String {
    let start = span.start.min(text.len());
    let before = text.get(..start).unwrap_or("");
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {column}")
}

impl Loader<'_> {
    /// Where a table of the scene file starts: `line L, column C`.
    fn at(&self, span: &std::ops::Range<usize>) -> String {
        line_column(self.text, span)
    }

    /// Where a table the scenario added starts: `FILE, line L, column C`.
    fn at_added(&self, span: &std::ops::Range<usize>) -> String {
        let (text, file) = self.extra.unwrap_or(("", ""));
        format!("{file}, {}", line_column(text, span))
    }

    fn err(&self, what: impl Into<String>, reason: impl ToString) -> SceneError {
        SceneError::Invalid { file: self.file.to_owned(), what: what.into(), reason: reason.to_string() }
    }

    fn db_err(&self, e: DatabaseError) -> SceneError {
        self.err("scene", e)
    }

    fn finite(&self, what: &str, xs: &[f64]) -> Result<(), SceneError> {
        match xs.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(self.err(what, format!("value {} ({}) is not a finite number", i, xs[i]))),
            None => Ok(()),
        }
    }

    fn build(&self, raw: RawScene, added: RawAdditions) -> Result<Scene, SceneError> {
        let lu = match raw.length_unit.as_str() {
            "m" => 1.0,
            "cm" => 0.01,
            "mm" => 0.001,
            "in" => 0.0254,
            other => return Err(self.err("length_unit", format!("`{other}` is not one of m, cm, mm, in"))),
        };
        let au = match raw.angle_unit.as_str() {
            "deg" => std::f64::consts::PI / 180.0,
            "rad" => 1.0,
            other => return Err(self.err("angle_unit", format!("`{other}` is not one of deg, rad"))),
        };
        self.finite("tool_zone", &[raw.tool_zone])?;
        self.finite("detection_threshold", &[raw.detection_threshold])?;
        self.finite("stand_off", &[raw.stand_off])?;
        // Each in the file's length unit, and the most that can mean
        // anything for an arm's workspace (a file in cm that says m, or the
        // reverse, is caught here).
        for (what, v, most) in [
            ("tool_zone", raw.tool_zone, 1.0),
            ("detection_threshold", raw.detection_threshold, 3.0),
            ("stand_off", raw.stand_off, 1.0),
        ] {
            if !(v > 0.0) {
                return Err(self.err(what, format!("{v} {} must be > 0", raw.length_unit)));
            }
            if v * lu > most {
                return Err(self.err(
                    what,
                    format!(
                        "{v} {} = {:.3} m is beyond {most} m (length_unit = \"{}\")",
                        raw.length_unit,
                        v * lu,
                        raw.length_unit
                    ),
                ));
            }
        }
        let mut db = Database::new(raw.tool_zone * lu, raw.detection_threshold * lu, raw.stand_off * lu)
            .map_err(|e| self.db_err(e))?;
        db.face_method = match raw.face_distance.as_deref() {
            None | Some("exact") => FaceMethod::Exact,
            Some("paper") => FaceMethod::PaperEndpoint,
            Some(other) => {
                return Err(self.err("face_distance", format!("`{other}` is not one of exact, paper")));
            }
        };
        db.set_zone_rule(match raw.zone_rule.as_deref() {
            None | Some("portions") => ZoneRule::Portions,
            Some("paper") => ZoneRule::NearestPoint,
            Some(other) => {
                return Err(self.err("zone_rule", format!("`{other}` is not one of portions, paper")));
            }
        });
        let v3 = |x: [f64; 3]| Vec3::new(x[0], x[1], x[2]);
        // The scene's arms and objects, then the scenario's, each with
        // where it is written.
        let arms = raw.arm.iter().map(|a| (a, self.at(&a.span())));
        let arms = arms.chain(added.obstacle_arm.iter().map(|a| (a, self.at_added(&a.span()))));
        for (a, at) in arms {
            self.add_arm(&mut db, a.get_ref(), &at, lu, au)?;
        }
        let n_objects = raw.object.len() + added.object.len();
        if n_objects > MAX_OBJECTS {
            return Err(self.err(
                "object",
                format!(
                    "{n_objects} objects: at most {MAX_OBJECTS} (the obstacle lists and every cycle's detection grow with them)",
                ),
            ));
        }
        let objects = raw.object.iter().map(|o| (o, self.at(&o.span())));
        let objects = objects.chain(added.object.iter().map(|o| (o, self.at_added(&o.span()))));
        for (spanned, at) in objects {
            let o = spanned.get_ref();
            let what = format!("object `{}` ({at})", o.name);
            let shapes = self.shapes(o, lu, au).map_err(|reason| self.err(&what, reason))?;
            db.add_object(&o.name, Category::ArmVehicle, o.stand_off.map(|d| d * lu), shapes)
                .map_err(|e| self.err(&what, e))?;
        }
        if let Some(b) = &raw.bounding_box {
            self.finite("bounding_box: min", &b.min)?;
            self.finite("bounding_box: max", &b.max)?;
            db.set_bounding_box(
                HollowBox { min: v3(b.min) * lu, max: v3(b.max) * lu },
                b.stand_off.map(|d| d * lu),
            )
            .map_err(|e| self.err("bounding_box", e))?;
        }
        for spanned in &raw.sensor {
            self.add_sensor(&mut db, spanned.get_ref(), &self.at(&spanned.span()), lu, au)?;
        }
        for spanned in &raw.camera {
            let c = spanned.get_ref();
            let what = format!("camera `{}` ({})", c.name, self.at(&spanned.span()));
            let pose = match (c.pose_xyz, c.pose_rpy) {
                (None, None) => None,
                (xyz, rpy) => {
                    let (xyz, rpy) = (xyz.unwrap_or_default(), rpy.unwrap_or_default());
                    self.finite(&format!("{what}: pose_xyz"), &xyz)?;
                    self.finite(&format!("{what}: pose_rpy"), &rpy)?;
                    let r = Vec3::new(rpy[0], rpy[1], rpy[2]) * au;
                    Some(Isometry3::from_parts(
                        Translation3::from(Vec3::new(xyz[0], xyz[1], xyz[2]) * lu),
                        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                            so3::from_rpy(r.x, r.y, r.z),
                        )),
                    ))
                }
            };
            // Default: 1 cm, whatever the file's unit.
            let point_radius = c.point_radius.map_or(0.01, |r| r * lu);
            let camera =
                crate::sensing::Camera { name: c.name.clone(), point_radius, max_age: c.max_age, pose };
            db.add_camera(camera, c.stand_off.map(|d| d * lu)).map_err(|e| self.err(&what, e))?;
        }
        db.build_lists();
        for spanned in &raw.obstacle_list {
            let l = spanned.get_ref();
            let what = format!("obstacle_list for arm `{}` ({})", l.arm, self.at(&spanned.span()));
            let seg = segment_named(&l.segment).map_err(|e| self.err(&what, e))?;
            db.override_list(&l.arm, seg, &l.objects).map_err(|e| self.err(&what, e))?;
        }
        let units = raw.arm.iter().chain(&added.obstacle_arm).map(|a| a.get_ref().unit.clone()).collect();
        Ok(Scene { name: raw.name, description: raw.description, database: db, units })
    }

    /// One `[[sensor]]`, placed with its arm at the scene's pose.
    fn add_sensor(
        &self,
        db: &mut Database,
        r: &RawSensor,
        at: &str,
        lu: f64,
        au: f64,
    ) -> Result<(), SceneError> {
        let what = format!("sensor `{}` ({at})", r.name);
        let arm = db.arm_index(&r.arm).map_err(|e| self.err(&what, e))?;
        let segment = segment_named(&r.segment).map_err(|e| self.err(&what, e))?;
        self.finite(&format!("{what}: toward"), &r.toward)?;
        let mount = crate::sensing::Mount {
            segment,
            at: r.at,
            toward: Vec3::new(r.toward[0], r.toward[1], r.toward[2]),
            link: r.link,
        };
        db.add_sensor(
            &r.name,
            arm,
            &mount,
            r.half_angle * au,
            (r.range[0] * lu, r.range[1] * lu),
            r.rate,
            r.noise * lu,
            r.stand_off.map(|d| d * lu),
        )
        .map_err(|e| self.err(&what, e))?;
        Ok(())
    }

    /// One `[[arm]]`: its model, base pose and joints (home by default).
    fn add_arm(&self, db: &mut Database, a: &RawArm, at: &str, lu: f64, au: f64) -> Result<(), SceneError> {
        let v3 = |x: [f64; 3]| Vec3::new(x[0], x[1], x[2]);
        let what = format!("arm `{}` ({at})", a.name);
        let model = self.model(&a.model).map_err(|e| self.err(&what, e))?;
        self.finite(&format!("{what}: base_xyz"), &a.base_xyz)?;
        self.finite(&format!("{what}: base_rpy"), &a.base_rpy)?;
        let r = v3(a.base_rpy) * au;
        let base = Isometry3::from_parts(
            Translation3::from(v3(a.base_xyz) * lu),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(so3::from_rpy(
                r.x, r.y, r.z,
            ))),
        );
        let q = match &a.q {
            None => model.home_q,
            Some(q) if q.len() == 7 => {
                self.finite(&format!("{what}: q"), q)?;
                JointVector::from_iterator(q.iter().map(|x| x * au))
            }
            Some(q) => {
                return Err(self.err(&what, format!("q: expected 7 joint angles, found {}", q.len())));
            }
        };
        db.add_arm(&a.name, model, base, q, a.stand_off.map(|d| d * lu)).map_err(|e| match e {
            // It names the arm itself: say it once, as `what`.
            DatabaseError::Joints { source, .. } => self.err(&what, source),
            e => self.err(&what, e),
        })?;
        Ok(())
    }

    fn model(&self, name: &str) -> Result<ArmModel, crate::model::ModelError> {
        if crate::model::BUILTIN_NAMES.contains(&name) {
            return ArmModel::load(name);
        }
        let p = Path::new(name);
        let p = match (&self.dir, p.is_relative()) {
            (Some(d), true) => d.join(p),
            _ => p.to_path_buf(),
        };
        // A bare name that is no file: the user meant a built-in model.
        let bare = !name.contains(['/', '.']);
        if bare && !p.exists() {
            return Err(crate::model::ModelError::Unknown(name.to_owned()));
        }
        ArmModel::from_file(&p)
    }

    fn shapes(&self, o: &RawObject, lu: f64, au: f64) -> Result<Vec<FeatureShape>, String> {
        unused_keys(o)?;
        let verts: Vec<Vec3> = o.vertices.iter().map(|v| Vec3::new(v[0], v[1], v[2]) * lu).collect();
        if let Some(i) = verts.iter().position(|v| !v.iter().all(|x| x.is_finite())) {
            return Err(format!("vertex {i} is not finite"));
        }
        match o.kind.as_str() {
            "edges" => edges(o, &verts, lu),
            "faces" => faces(o, &verts),
            "polyhedron" => Ok(vec![FeatureShape::Polyhedron(
                ConvexPolyhedron::new(&verts, &o.faces).map_err(|e| e.to_string())?,
            )]),
            "mesh" => Ok(vec![FeatureShape::Mesh(
                TriangleMesh::new(&verts, &o.triangles).map_err(|e| e.to_string())?,
            )]),
            "sphere" => Ok(vec![FeatureShape::Sphere(Sphere {
                center: point(o, "center", o.center, lu)?,
                radius: length(o, "radius", o.radius, lu)?,
            })]),
            "box" => {
                let half = point(o, "half_extents", o.half_extents, lu)?;
                if half.iter().any(|h| *h <= 0.0) {
                    return Err("half_extents must all be > 0".into());
                }
                if !o.rpy.iter().all(|x| x.is_finite()) {
                    return Err("rpy is not finite".into());
                }
                let r = Vec3::new(o.rpy[0], o.rpy[1], o.rpy[2]) * au;
                Ok(vec![FeatureShape::Box(Obb {
                    center: point(o, "center", o.center, lu)?,
                    rotation: so3::from_rpy(r.x, r.y, r.z),
                    half,
                })])
            }
            other => Err(format!("kind `{other}` is not one of edges, faces, polyhedron, mesh, sphere, box")),
        }
    }
}

/// A key the object's kind does not use is refused: it would be ignored,
/// and the object would not be what its file says.
fn unused_keys(o: &RawObject) -> Result<(), String> {
    let given = [
        ("vertices", !o.vertices.is_empty()),
        ("edges", !o.edges.is_empty()),
        ("faces", !o.faces.is_empty()),
        ("triangles", !o.triangles.is_empty()),
        ("center", o.center.is_some()),
        ("radius", o.radius.is_some()),
        ("half_extents", o.half_extents.is_some()),
        ("rpy", o.rpy != [0.0; 3]),
    ];
    let uses: &[&str] = match o.kind.as_str() {
        "edges" => &["vertices", "edges", "radius"],
        "faces" | "polyhedron" => &["vertices", "faces"],
        "mesh" => &["vertices", "triangles"],
        "sphere" => &["center", "radius"],
        "box" => &["center", "half_extents", "rpy"],
        // An unknown kind is said as such by the caller.
        _ => return Ok(()),
    };
    match given.iter().find(|(k, set)| *set && !uses.contains(k)) {
        Some((k, _)) => Err(format!("kind `{}` does not use `{k}` (it uses {})", o.kind, uses.join(", "))),
        None => Ok(()),
    }
}

/// Vertex `i` of an object.
fn vertex(verts: &[Vec3], i: usize) -> Result<Vec3, String> {
    verts
        .get(i)
        .copied()
        .ok_or_else(|| format!("vertex index {i} is out of range (there are {} vertices)", verts.len()))
}

/// A length field (`radius`): finite and ≥ 0, in metres.
fn length(o: &RawObject, what: &str, x: Option<f64>, lu: f64) -> Result<f64, String> {
    match x {
        Some(x) if x.is_finite() && x >= 0.0 => Ok(x * lu),
        Some(x) => Err(format!("{what} must be a finite number ≥ 0, found {x}")),
        None => Err(format!("kind `{}` needs `{what}`", o.kind)),
    }
}

/// A point field (`center`), finite, in metres.
fn point(o: &RawObject, what: &str, x: Option<[f64; 3]>, lu: f64) -> Result<Vec3, String> {
    let x = x.ok_or_else(|| format!("kind `{}` needs `{what}`", o.kind))?;
    if x.iter().all(|v| v.is_finite()) {
        Ok(Vec3::new(x[0], x[1], x[2]) * lu)
    } else {
        Err(format!("{what} is not finite"))
    }
}

/// `kind = "edges"`: bars between vertices, each of non-zero length.
fn edges(o: &RawObject, verts: &[Vec3], lu: f64) -> Result<Vec<FeatureShape>, String> {
    if o.edges.is_empty() {
        return Err("kind `edges` needs `edges`".into());
    }
    let radius = match o.radius {
        None => 0.0,
        r => length(o, "radius", r, lu)?,
    };
    o.edges
        .iter()
        .enumerate()
        .map(|(k, [i, j])| {
            let (a, b) = (vertex(verts, *i)?, vertex(verts, *j)?);
            if i == j || (a - b).norm() < 1e-9 {
                return Err(format!("edge {k} ({i}–{j}) is degenerate (zero length)"));
            }
            Ok(FeatureShape::Edge { segment: LineSegment::new(a, b), radius })
        })
        .collect()
}

/// `kind = "faces"`: convex polygons, wound counter-clockwise seen from
/// outside (their normals point away from the object's vertex centroid).
fn faces(o: &RawObject, verts: &[Vec3]) -> Result<Vec<FeatureShape>, String> {
    if o.faces.is_empty() {
        return Err("kind `faces` needs `faces`".into());
    }
    let centroid = verts.iter().sum::<Vec3>() / verts.len().max(1) as f64;
    o.faces
        .iter()
        .enumerate()
        .map(|(k, idx)| {
            let vs = idx.iter().map(|&i| vertex(verts, i)).collect::<Result<Vec<_>, _>>()?;
            let poly = ConvexPolygon::new(vs).map_err(|e| format!("face {k}: {e}"))?;
            if o.faces.len() > 1 && poly.plane_distance(&centroid) > 1e-9 {
                return Err(format!(
                    "face {k} is wound clockwise seen from outside (its normal points inward)"
                ));
            }
            Ok(FeatureShape::Face(poly))
        })
        .collect()
}
