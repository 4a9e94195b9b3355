//! `sim-arm --world FILE`: a world the bridge need not know, and what the
//! arm's proximity sensors read of it (docs/sensing.md).
//!
//! The world is a scene file: its `[[object]]` tables and bounding box are
//! what is really there (the bridge's own scene may lack some of them),
//! its `[[sensor]]` tables the sensors on the simulated arm. Each sensor
//! reads at its rate: its cone sampled by 17 rays (the axis, and rings of
//! eight at α/2 and α), each cast against every object by **parry3d** (a
//! second implementation, not the bridge's distance code), the nearest hit
//! within its range, plus Gaussian noise of its σ. Dropouts and faults
//! (silent, NaN, stuck, spurious short ranges) are injected on request,
//! for tests.

use controller::Vec3;
use controller::detection::{Category, FeatureShape};
use controller::geometry::bounding_box::HollowBox;
use controller::kinematics::{ArmPose, forward};
use controller::model::ArmModel;
use controller::scene::Scene;
use controller::sensing::ProximitySensor;
use nalgebra::Isometry3;
use parry3d_f64::na;
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::{Ball, Capsule, ConvexPolyhedron, Cuboid, TriMesh};
use standoff_lcm::codec::LcmType;
use standoff_lcm::types::Range;

/// Why a world file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The file itself.
    #[error(transparent)]
    Scene(#[from] controller::scene::SceneError),
    /// No such arm in it.
    #[error("the world has no arm `{0}`")]
    Arm(String),
    /// An object parry cannot take.
    #[error("object `{0}`: {1}")]
    Object(String, String),
    /// A fault that names no sensor, or is malformed.
    #[error("--sensor-fault `{0}`: {1}")]
    Fault(String, String),
}

/// A shape parry casts rays against.
enum Solid {
    Ball(Ball),
    Cuboid(Cuboid),
    Capsule(Capsule),
    Convex(ConvexPolyhedron),
    Mesh(TriMesh),
}

impl Solid {
    fn cast(&self, at: &na::Isometry3<f64>, ray: &Ray, max: f64) -> Option<f64> {
        match self {
            Solid::Ball(s) => s.cast_ray(at, ray, max, true),
            Solid::Cuboid(s) => s.cast_ray(at, ray, max, true),
            Solid::Capsule(s) => s.cast_ray(at, ray, max, true),
            Solid::Convex(s) => s.cast_ray(at, ray, max, true),
            Solid::Mesh(s) => s.cast_ray(at, ray, max, true),
        }
    }
}

fn p(v: &Vec3) -> na::Point3<f64> {
    na::Point3::new(v.x, v.y, v.z)
}

/// An object of the world moving at a constant velocity between two times.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// The object (its name in the world file).
    pub object: String,
    /// Its velocity (m/s, world).
    pub velocity: Vec3,
    /// From (s of the unit's clock).
    pub from: f64,
    /// To (s); it stays where it got to after.
    pub to: f64,
}

impl Motion {
    /// How far it has moved by `t` (m).
    pub fn offset(&self, t: f64) -> Vec3 {
        self.velocity * (t.min(self.to) - self.from).max(0.0)
    }
}

/// The world: solids, the bounding box's walls, the sensors and the arm they ride on.
pub struct World {
    solids: Vec<(String, na::Isometry3<f64>, Solid)>,
    motions: Vec<Motion>,
    walls: Option<HollowBox>,
    /// The sensors on the simulated arm.
    pub sensors: Vec<ProximitySensor>,
    /// The arm's model and base (the world's arm).
    pub model: ArmModel,
    /// See `model`.
    pub base: Isometry3<f64>,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("solids", &self.solids.len())
            .field("sensors", &self.sensors.len())
            .finish()
    }
}

impl World {
    /// The world of a scene file (or shipped scene), the sensors of its arm
    /// `arm` (its first arm if `None`).
    pub fn load(file: &str, arm: Option<&str>) -> Result<World, WorldError> {
        World::of(&Scene::load(file)?, arm)
    }

    /// The world of a loaded scene.
    pub fn of(scene: &Scene, arm: Option<&str>) -> Result<World, WorldError> {
        let db = &scene.database;
        let a = match arm {
            Some(name) => db.arm_index(name).map_err(|_| WorldError::Arm(name.to_owned()))?,
            None => 0,
        };
        let inst = db.arms.get(a).ok_or_else(|| WorldError::Arm("(first)".into()))?;
        let mut solids = Vec::new();
        let mut walls = None;
        let id = na::Isometry3::identity();
        for o in &db.objects {
            if o.category != Category::ArmVehicle && o.category != Category::ArmBoundingBox {
                continue;
            }
            for f in &db.features[o.features.clone()] {
                let bad = |why: &str| WorldError::Object(o.name.clone(), why.to_owned());
                let solid = match &f.shape {
                    FeatureShape::Sphere(s) => (
                        na::Isometry3::translation(s.center.x, s.center.y, s.center.z),
                        Solid::Ball(Ball::new(s.radius)),
                    ),
                    FeatureShape::Box(b) => {
                        let r = na::Matrix3::from_iterator(b.rotation.iter().copied());
                        let rot = na::UnitQuaternion::from_matrix(&r);
                        let at = na::Isometry3::from_parts(
                            na::Translation3::new(b.center.x, b.center.y, b.center.z),
                            rot,
                        );
                        (at, Solid::Cuboid(Cuboid::new(na::Vector3::new(b.half.x, b.half.y, b.half.z))))
                    }
                    FeatureShape::Edge { segment, radius } => {
                        (id, Solid::Capsule(Capsule::new(p(&segment.a), p(&segment.b), radius.max(1e-4))))
                    }
                    FeatureShape::Polyhedron(poly) => {
                        let pts: Vec<_> = poly.vertices().iter().map(p).collect();
                        let c =
                            ConvexPolyhedron::from_convex_hull(&pts).ok_or_else(|| bad("no convex hull"))?;
                        (id, Solid::Convex(c))
                    }
                    FeatureShape::Face(poly) => {
                        (id, Solid::Mesh(fan(&[poly.vertices()]).map_err(|e| bad(&e))?))
                    }
                    FeatureShape::Mesh(m) => {
                        let tris: Vec<&[Vec3]> = m.triangles().iter().map(|t| t.vertices()).collect();
                        (id, Solid::Mesh(fan(&tris).map_err(|e| bad(&e))?))
                    }
                    FeatureShape::Wall { bounds, .. } => {
                        walls = Some(*bounds);
                        continue;
                    }
                    FeatureShape::ArmLink { .. }
                    | FeatureShape::Sensed { .. }
                    | FeatureShape::Cloud { .. } => continue,
                };
                solids.push((o.name.clone(), solid.0, solid.1));
            }
        }
        let sensors = db.sensors.iter().filter(|s| s.arm == a).cloned().collect();
        Ok(World { solids, motions: Vec::new(), walls, sensors, model: inst.model.clone(), base: inst.base })
    }

    /// `KIND`-less motion spec `OBJECT:VX:VY:VZ:FROM:TO` (m/s, s): the
    /// object moves at that velocity between the two times.
    pub fn add_motion(&mut self, text: &str) -> Result<(), WorldError> {
        let bad = |why: &str| WorldError::Fault(text.to_owned(), why.to_owned());
        let parts: Vec<&str> = text.split(':').collect();
        let [object, vx, vy, vz, from, to] = parts[..] else {
            return Err(bad("expected OBJECT:VX:VY:VZ:FROM:TO"));
        };
        if !self.solids.iter().any(|(n, _, _)| n == object) {
            return Err(bad("no such object in the world"));
        }
        let num = |x: &str| {
            x.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| bad("not a finite number"))
        };
        let (from, to) = (num(from)?, num(to)?);
        if from > to {
            return Err(bad("FROM ≤ TO"));
        }
        let velocity = Vec3::new(num(vx)?, num(vy)?, num(vz)?);
        self.motions.push(Motion { object: object.to_owned(), velocity, from, to });
        Ok(())
    }

    /// Where object `name` has moved by `t` (m).
    pub fn offset(&self, name: &str, t: f64) -> Vec3 {
        self.motions.iter().filter(|m| m.object == name).map(|m| m.offset(t)).sum()
    }

    /// The nearest hit along the ray from `o` in unit direction `u`, within `max` (m).
    pub fn cast(&self, o: &Vec3, u: &Vec3, max: f64) -> Option<f64> {
        self.cast_at(0.0, o, u, max)
    }

    /// [`World::cast`] with the objects where their motions put them at `t` (s).
    pub fn cast_at(&self, time: f64, o: &Vec3, u: &Vec3, max: f64) -> Option<f64> {
        let ray = Ray::new(p(o), na::Vector3::new(u.x, u.y, u.z));
        let mut best: Option<f64> = None;
        for (name, at, s) in &self.solids {
            let moved;
            let at = if self.motions.is_empty() {
                at
            } else {
                let d = self.offset(name, time);
                moved = na::Translation3::new(d.x, d.y, d.z) * at;
                &moved
            };
            if let Some(t) = s.cast(at, &ray, max) {
                best = Some(best.map_or(t, |b| b.min(t)));
            }
        }
        if let Some(b) = &self.walls {
            // From inside the box: the wall each axis heads for.
            for k in 0..3 {
                let t = if u[k] > 1e-12 {
                    (b.max[k] - o[k]) / u[k]
                } else if u[k] < -1e-12 {
                    (b.min[k] - o[k]) / u[k]
                } else {
                    continue;
                };
                if (0.0..=max).contains(&t) {
                    best = Some(best.map_or(t, |x| x.min(t)));
                }
            }
        }
        best
    }

    /// What sensor `s` reads with the arm at `pose`, noise-free: the
    /// nearest hit of its cone's rays within its range.
    pub fn sense(&self, s: &ProximitySensor, pose: &ArmPose) -> Option<f64> {
        self.sense_at(0.0, s, pose)
    }

    /// [`World::sense`] with the objects where their motions put them at `time` (s).
    pub fn sense_at(&self, time: f64, s: &ProximitySensor, pose: &ArmPose) -> Option<f64> {
        let (o, u) = s.ray(pose);
        let (e1, e2) = basis(&u);
        let mut best = self.cast_at(time, &o, &u, s.max_range);
        for ring in [0.5, 1.0] {
            let a = s.half_angle * ring;
            for k in 0..8 {
                let th = f64::from(k) * std::f64::consts::FRAC_PI_4;
                let d = u * a.cos() + (e1 * th.cos() + e2 * th.sin()) * a.sin();
                if let Some(t) = self.cast_at(time, &o, &d, s.max_range) {
                    best = Some(best.map_or(t, |b| b.min(t)));
                }
            }
        }
        best
    }

    /// Forward kinematics of the world's arm.
    pub fn pose(&self, q: &controller::JointVector) -> ArmPose {
        forward(&self.model, &self.base, q)
    }
}

/// Two unit vectors across `u` (and across each other).
fn basis(u: &Vec3) -> (Vec3, Vec3) {
    let helper = if u.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    let e1 = u.cross(&helper).normalize();
    (e1, u.cross(&e1))
}

/// Convex polygons as one parry triangle mesh (each fanned from its first vertex).
fn fan(polys: &[&[Vec3]]) -> Result<TriMesh, String> {
    let mut v = Vec::new();
    let mut t = Vec::new();
    for poly in polys {
        let first = u32::try_from(v.len()).map_err(|e| e.to_string())?;
        v.extend(poly.iter().map(p));
        for i in 1..poly.len().saturating_sub(1) {
            let i = u32::try_from(i).map_err(|e| e.to_string())?;
            t.push([first, first + i, first + i + 1]);
        }
    }
    TriMesh::new(v, t).map_err(|e| e.to_string())
}

/// A fault injected into one sensor's readings, for tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// Nothing is published.
    Silent,
    /// The range is NaN.
    Nan,
    /// The range repeats the last one before the fault, to the bit.
    Stuck,
    /// Every fifth reading is a spurious short range (1.5× the least range).
    Short,
}

/// A fault from `from` to `to` (s of the unit's time) on one sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// The sensor (index into the world's sensors).
    pub sensor: usize,
    /// What goes wrong.
    pub kind: FaultKind,
    /// From (s).
    pub from: f64,
    /// To (s).
    pub to: f64,
}

impl World {
    /// `KIND:SENSOR:FROM:TO` (KIND one of silent, nan, stuck, short; times in s).
    pub fn parse_fault(&self, text: &str) -> Result<Fault, WorldError> {
        let bad = |why: &str| WorldError::Fault(text.to_owned(), why.to_owned());
        let parts: Vec<&str> = text.split(':').collect();
        let [kind, sensor, from, to] = parts[..] else { return Err(bad("expected KIND:SENSOR:FROM:TO")) };
        let kind = match kind {
            "silent" => FaultKind::Silent,
            "nan" => FaultKind::Nan,
            "stuck" => FaultKind::Stuck,
            "short" => FaultKind::Short,
            _ => return Err(bad("KIND is one of silent, nan, stuck, short")),
        };
        let sensor =
            self.sensors.iter().position(|s| s.name == sensor).ok_or_else(|| bad("no such sensor"))?;
        let from: f64 = from.parse().map_err(|_| bad("FROM is not a number"))?;
        let to: f64 = to.parse().map_err(|_| bad("TO is not a number"))?;
        if !(from.is_finite() && to.is_finite() && from <= to) {
            return Err(bad("FROM ≤ TO, both finite"));
        }
        Ok(Fault { sensor, kind, from, to })
    }
}

/// The sensors' readings on the wire: each sensor at its rate, noise,
/// dropouts and faults applied.
#[derive(Debug)]
pub struct Feed {
    world: World,
    next: Vec<f64>,
    last: Vec<Option<f64>>,
    count: Vec<u64>,
    faults: Vec<Fault>,
    dropout: f64,
    noise: bool,
    rng: u64,
    msg: Range,
    bytes: Vec<u8>,
    /// Readings published.
    pub published: u64,
    /// Readings dropped (dropout or a silent fault).
    pub dropped: u64,
}

impl Feed {
    /// A feed of `world`'s sensors; `dropout` the chance a reading is not
    /// sent; `noise` whether each sensor's σ is added; `seed` for both.
    pub fn new(world: World, faults: Vec<Fault>, dropout: f64, noise: bool, seed: u64) -> Self {
        let n = world.sensors.len();
        Feed {
            world,
            next: vec![0.0; n],
            last: vec![None; n],
            count: vec![0; n],
            faults,
            dropout,
            noise,
            rng: seed | 1,
            msg: Range::default(),
            bytes: Vec::with_capacity(128),
            published: 0,
            dropped: 0,
        }
    }

    /// The world it reads.
    pub fn world(&self) -> &World {
        &self.world
    }

    fn uniform(&mut self) -> f64 {
        // xorshift64*
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        let x = self.rng.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }

    fn gauss(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// The readings due at unit time `t` (s) with the arm at `q`, each
    /// handed to `send` encoded.
    pub fn tick(&mut self, t: f64, q: &controller::JointVector, mut send: impl FnMut(&[u8])) {
        let pose = self.world.pose(q);
        for i in 0..self.world.sensors.len() {
            if t + 1e-9 < self.next[i] {
                continue;
            }
            let s = &self.world.sensors[i];
            self.next[i] = t + 1.0 / s.rate;
            self.count[i] += 1;
            let clean = self.world.sense_at(t, s, &pose);
            let (sigma, min_range, max_range) = (s.noise, s.min_range, s.max_range);
            let fault =
                self.faults.iter().find(|f| f.sensor == i && (f.from..=f.to).contains(&t)).map(|f| f.kind);
            let noisy = clean.map(|r| if self.noise { r + sigma * self.gauss() } else { r });
            let noisy = noisy.map(|r| r.clamp(min_range, max_range));
            let range = match fault {
                Some(FaultKind::Silent) => {
                    self.dropped += 1;
                    continue;
                }
                Some(FaultKind::Nan) => Some(f64::NAN),
                Some(FaultKind::Stuck) => self.last[i].or(noisy),
                Some(FaultKind::Short) if self.count[i].is_multiple_of(5) => Some(min_range * 1.5),
                _ => {
                    self.last[i] = noisy;
                    noisy
                }
            };
            if self.dropout > 0.0 && self.uniform() < self.dropout {
                self.dropped += 1;
                continue;
            }
            let s = &self.world.sensors[i];
            // Whole µs of unit time (t is at most days: far inside i64).
            #[allow(clippy::cast_possible_truncation)]
            let utime = (t * 1e6).round() as i64;
            self.msg.utime = utime;
            self.msg.sensor.clear();
            self.msg.sensor.push_str(&s.name);
            (self.msg.range, self.msg.status) = match range {
                Some(r) => (r, Range::STATUS_HIT),
                None => (0.0, Range::STATUS_NO_RETURN),
            };
            self.bytes.clear();
            self.msg.encode(&mut self.bytes);
            send(&self.bytes);
            self.published += 1;
        }
    }
}
