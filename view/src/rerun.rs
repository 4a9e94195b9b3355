//! The 3-D view in Rerun (feature `rerun`): streamed to a viewer or saved
//! as an `.rrd` recording, fed from the loop's frames on a thread of its
//! own ([`drain`]).
//!
//! Entities (`{run}` is the run's name, e.g. `avoidance_on`):
//! - `scene/obstacles/{object}/{k}`: the static obstacles in their real
//!   shapes ([`crate::shapes`]), logged once;
//! - `{run}/arms/{arm}/links`: the three capsules S–E, E–W, W–T (the points
//!   of docs/method.md §1) from the frame's joints; `{run}/arms/{arm}/joints`:
//!   each joint's axis ω̂ᵢ at its point ĉᵢ, 10 cm long;
//!   `{run}/arms/{arm}/frames`: each link's frame at its joint (x, y, z
//!   red, green, blue, 5 cm; the base frame's axes turned with the link);
//!   `{run}/arms/{arm}/points`: S, E, W, T;
//! - `{run}/zones/{tool_tip|wrist|elbow}`: a line from the zone's nearest
//!   arm point (on the capsule's surface) to the obstacle point P, coloured
//!   by [`ZoneState`] (green clear, amber within the threshold, red inside
//!   d_r), labelled with the distance;
//! - `{run}/tool/reference`, `{run}/tool/achieved`: the tool point each
//!   cycle, and at the end the whole paths (`…_path`);
//! - `{run}/plots/distance_cm/{zone}`, `{run}/plots/perturbation/{coord}`
//!   (cm for x, y, z; degrees for roll, pitch, yaw and φ),
//!   `{run}/plots/compute_us`, `{run}/plots/guard_acted`, and
//!   `{run}/plots/joints_deg/{arm}` (the seven measured joints).
//!
//! Geometry is in metres (the world frame); plots are in the display units.
//! The timeline is `t`, the loop's time in seconds.

use crate::frame::{Frame, MAX_ARMS, ZoneLine};
use crate::nearest::Nearest;
use crate::shapes::{self, Shape};
use crate::state::ZoneState;
use controller::detection::{Database, Zone};
use controller::kinematics::forward;
use controller::model::ArmModel;
use controller::{JointVector, Vec3};
use nalgebra::Isometry3;
use re_sdk::{RecordingStream, RecordingStreamBuilder};
use re_sdk_types::archetypes::{
    Arrows3D, Boxes3D, Capsules3D, Ellipsoids3D, LineStrips3D, Mesh3D, Points3D, Scalars,
};
use re_sdk_types::components::{Color, FillMode};
use re_sdk_types::datatypes::Quaternion;
use std::path::PathBuf;
use std::sync::mpsc::Receiver;

/// Where the view goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// A Rerun viewer: the one listening on Rerun's default port, else one
    /// started from `rerun` on the PATH.
    Viewer,
    /// An `.rrd` recording.
    File(PathBuf),
}

/// Why the view failed.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// Rerun refused to open the stream.
    #[error("cannot open the Rerun stream ({target}): {source}")]
    Open {
        /// What was opened.
        target: String,
        /// Rerun's reason.
        source: re_sdk::RecordingStreamError,
    },
    /// Rerun refused a row.
    #[error("cannot log `{entity}` to Rerun: {source}")]
    Log {
        /// The entity.
        entity: String,
        /// Rerun's reason.
        source: re_sdk::RecordingStreamError,
    },
    /// The stream did not flush.
    #[error("cannot flush the Rerun stream: {0}")]
    Flush(String),
}

fn f32s(p: [f64; 3]) -> [f32; 3] {
    // Display precision: f32 is what Rerun stores positions in.
    #[allow(clippy::cast_possible_truncation)]
    p.map(|x| x as f32)
}

fn v32(p: &Vec3) -> [f32; 3] {
    f32s([p.x, p.y, p.z])
}

fn color(c: [u8; 4]) -> Color {
    Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3])
}

/// One run's accumulated paths.
#[derive(Debug, Default)]
struct Paths {
    reference: Vec<[f32; 3]>,
    achieved: Vec<[f32; 3]>,
}

/// The view: a Rerun stream, the scene's arms, and the wide nearest query.
#[derive(Debug)]
pub struct RerunView {
    rec: RecordingStream,
    arms: Vec<(String, ArmModel, Isometry3<f64>)>,
    objects: Vec<String>,
    nearest: Nearest,
    runs: Vec<String>,
    paths: Vec<Paths>,
    frames: u64,
}

const COORDS: [&str; 7] = ["x_cm", "y_cm", "z_cm", "roll_deg", "pitch_deg", "yaw_deg", "phi_deg"];

impl RerunView {
    /// Open the stream to `target` for application `app`, log the scene of
    /// `db` (static), and name the runs frames will come in for (by index).
    pub fn new(app: &'static str, target: &Target, db: &Database, runs: &[&str]) -> Result<Self, ViewError> {
        let builder = RecordingStreamBuilder::new(app);
        let (rec, what) = match target {
            Target::Viewer => {
                (builder.spawn(), "a viewer (`rerun` on the PATH, or one already listening)".to_owned())
            }
            Target::File(p) => (builder.save(p.clone()), p.display().to_string()),
        };
        let rec = rec.map_err(|source| ViewError::Open { target: what, source })?;
        // The timeline is the loop's own `t`; wall-clock stamps would make
        // two recordings of one run differ.
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        layout(runs)
            .send(&rec, re_sdk::blueprint::BlueprintActivation { make_active: true, make_default: true })
            .map_err(|source| ViewError::Log { entity: "the blueprint".into(), source })?;
        let view = RerunView {
            rec,
            arms: db.arms.iter().map(|a| (a.name.clone(), a.model.clone(), a.base)).collect(),
            objects: db.objects.iter().map(|o| o.name.clone()).collect(),
            nearest: Nearest::new(db),
            runs: runs.iter().map(|r| (*r).to_owned()).collect(),
            paths: runs.iter().map(|_| Paths::default()).collect(),
            frames: 0,
        };
        view.scene(db)?;
        Ok(view)
    }

    fn log<A: re_sdk::AsComponents + ?Sized>(&self, entity: &str, a: &A) -> Result<(), ViewError> {
        self.rec.log(entity, a).map_err(|source| ViewError::Log { entity: entity.to_owned(), source })
    }

    fn log_static<A: re_sdk::AsComponents + ?Sized>(&self, entity: &str, a: &A) -> Result<(), ViewError> {
        self.rec.log_static(entity, a).map_err(|source| ViewError::Log { entity: entity.to_owned(), source })
    }

    /// The static obstacles.
    fn scene(&self, db: &Database) -> Result<(), ViewError> {
        let grey = color([150, 150, 160, 200]);
        for o in shapes::obstacles(db) {
            for (k, s) in o.shapes.iter().enumerate() {
                let e = format!("scene/obstacles/{}/{k}", o.name);
                match s {
                    Shape::Box { center, half, rotation } => {
                        #[allow(clippy::cast_possible_truncation)]
                        let q = rotation.map(|x| x as f32);
                        self.log_static(
                            &e,
                            &Boxes3D::from_centers_and_half_sizes([f32s(*center)], [f32s(*half)])
                                .with_quaternions([Quaternion::from_xyzw(q)])
                                .with_fill_mode(FillMode::Solid)
                                .with_colors([grey])
                                .with_labels([o.name.as_str()]),
                        )?;
                    }
                    Shape::Triangles { vertices, triangles } => self.log_static(
                        &e,
                        &Mesh3D::new(vertices.iter().map(|v| f32s(*v)))
                            .with_triangle_indices(triangles.iter().copied())
                            .with_albedo_factor(re_sdk_types::datatypes::Rgba32::from_unmultiplied_rgba(
                                150, 150, 160, 200,
                            )),
                    )?,
                    Shape::Capsule { a, b, radius } => {
                        #[allow(clippy::cast_possible_truncation)]
                        let r = *radius as f32;
                        self.log_static(
                            &e,
                            &Capsules3D::from_endpoints_and_radii([f32s(*a)], [f32s(*b)], [r])
                                .with_colors([grey])
                                .with_labels([o.name.as_str()]),
                        )?;
                    }
                    Shape::Line { a, b } => self.log_static(
                        &e,
                        &LineStrips3D::new([[f32s(*a), f32s(*b)]]).with_colors([grey]).with_radii([0.004]),
                    )?,
                    Shape::Sphere { center, radius } => {
                        #[allow(clippy::cast_possible_truncation)]
                        let r = *radius as f32;
                        self.log_static(
                            &e,
                            &Ellipsoids3D::from_centers_and_radii([f32s(*center)], [r])
                                .with_fill_mode(FillMode::Solid)
                                .with_colors([grey]),
                        )?;
                    }
                    Shape::Bounds { min, max } => self.log_static(
                        &e,
                        &LineStrips3D::new(shapes::box_edges(*min, *max).map(|[a, b]| [f32s(a), f32s(b)]))
                            .with_colors([color([90, 90, 200, 255])])
                            .with_radii([0.003]),
                    )?,
                }
            }
        }
        Ok(())
    }

    /// Log one frame of run `run` (an index into the names given to [`Self::new`]).
    pub fn frame(&mut self, run: usize, f: &Frame) -> Result<(), ViewError> {
        let Some(name) = self.runs.get(run).cloned() else { return Ok(()) };
        let mut f = *f;
        self.frames += 1;
        self.rec.set_duration_secs("t", f.t);
        let off = name.contains("off");
        for (i, q) in f.arms.iter().enumerate().take(f.arm_count.min(MAX_ARMS).min(self.arms.len())) {
            let (arm, model, base) = &self.arms[i];
            let pose = forward(model, base, &JointVector::from(*q));
            if i == f.active && f.achieved.iter().any(|x| x.is_nan()) {
                let v = base.rotation * model.arm_angle_reference;
                let rpy = controller::so3::to_rpy(&pose.rotation());
                let (t, phi) = (pose.t, pose.arm_angle(&v).phi);
                f.achieved = [t.x, t.y, t.z, rpy[0], rpy[1], rpy[2], phi];
            }
            let caps = pose.capsules(model);
            let c = match (i == f.active, off) {
                (true, false) => [70, 110, 210, 255],
                (true, true) => [190, 190, 200, 160],
                (false, _) => [120, 120, 120, 255],
            };
            #[allow(clippy::cast_possible_truncation)]
            self.log(
                &format!("{name}/arms/{arm}/links"),
                &Capsules3D::from_endpoints_and_radii(
                    caps.iter().map(|c| v32(&c.a)),
                    caps.iter().map(|c| v32(&c.b)),
                    caps.iter().map(|c| c.radius as f32),
                )
                .with_colors([color(c)]),
            )?;
            self.log(
                &format!("{name}/arms/{arm}/joints"),
                &Arrows3D::from_vectors(pose.axes.iter().map(|a| v32(&(a * 0.1))))
                    .with_origins(pose.axis_points.iter().map(v32))
                    .with_colors([color([230, 120, 30, 255])]),
            )?;
            // Link i's frame: the base frame's axes turned with the link
            // (pose.link[i + 1] maps its q = 0 place to where it is).
            let mut origins = Vec::with_capacity(21);
            let mut vectors = Vec::with_capacity(21);
            let mut colors = Vec::with_capacity(21);
            for (i, at) in pose.axis_points.iter().enumerate() {
                let r = pose.link[i + 1].rotation;
                for (k, c) in [[220, 40, 40, 255], [40, 180, 60, 255], [50, 90, 230, 255]].iter().enumerate()
                {
                    origins.push(v32(at));
                    vectors.push(v32(&(r * Vec3::ith(k, 0.05))));
                    colors.push(color(*c));
                }
            }
            self.log(
                &format!("{name}/arms/{arm}/frames"),
                &Arrows3D::from_vectors(vectors).with_origins(origins).with_colors(colors),
            )?;
            self.log(&format!("{name}/plots/joints_deg/{arm}"), &Scalars::new(q.map(f64::to_degrees)))?;
            self.log(
                &format!("{name}/arms/{arm}/points"),
                &Points3D::new([v32(&pose.s), v32(&pose.e), v32(&pose.w), v32(&pose.t)])
                    .with_labels(["S", "E", "W", "T"])
                    .with_radii([0.012]),
            )?;
        }
        let lines = self.nearest.zones(&f);
        for (k, z) in Zone::ALL.iter().enumerate() {
            let e = format!("{name}/zones/{}", z.name());
            match lines[k] {
                Some(l) => self.zone_line(&e, &l, f.threshold, f.zones[k].is_some())?,
                None => self
                    .rec
                    .log(e.as_str(), &re_sdk_types::archetypes::Clear::flat())
                    .map_err(|source| ViewError::Log { entity: e.clone(), source })?,
            }
            let d = f.zones[k].map_or(f64::NAN, |l| l.distance * 100.0);
            if d.is_finite() {
                self.log(&format!("{name}/plots/distance_cm/{}", z.name()), &Scalars::single(d))?;
            }
        }
        let p = f.perturbation();
        for (i, c) in COORDS.iter().enumerate() {
            let v = if i < 3 { p[i] * 100.0 } else { p[i].to_degrees() };
            if v.is_finite() {
                self.log(&format!("{name}/plots/perturbation/{c}"), &Scalars::single(v))?;
            }
        }
        if f.compute_us.is_finite() {
            self.log(&format!("{name}/plots/compute_us"), &Scalars::single(f.compute_us))?;
        }
        self.log(&format!("{name}/plots/guard_acted"), &Scalars::single(f64::from(u8::from(f.guard_acted))))?;
        let paths = &mut self.paths[run];
        let reference = [f.reference[0], f.reference[1], f.reference[2]];
        let achieved = [f.achieved[0], f.achieved[1], f.achieved[2]];
        if reference.iter().all(|x| x.is_finite()) {
            paths.reference.push(f32s(reference));
            self.log(
                &format!("{name}/tool/reference"),
                &Points3D::new([f32s(reference)]).with_colors([color([40, 170, 70, 255])]).with_radii([0.01]),
            )?;
        }
        if achieved.iter().all(|x| x.is_finite()) {
            self.paths[run].achieved.push(f32s(achieved));
            self.log(
                &format!("{name}/tool/achieved"),
                &Points3D::new([f32s(achieved)]).with_colors([color([70, 110, 210, 255])]).with_radii([0.01]),
            )?;
        }
        Ok(())
    }

    fn zone_line(&self, e: &str, l: &ZoneLine, threshold: f64, seen_by_loop: bool) -> Result<(), ViewError> {
        let state =
            if seen_by_loop { ZoneState::of(l.distance, l.stand_off, threshold) } else { ZoneState::Clear };
        let object = self.objects.get(l.object).map_or("?", String::as_str);
        self.log(
            e,
            &LineStrips3D::new([[f32s(l.surface_point()), f32s(l.obstacle_point)]])
                .with_colors([color(state.rgba())])
                .with_radii([0.005])
                .with_labels([format!("{object} {:.1} cm ({})", l.distance * 100.0, state.name())]),
        )
    }

    /// Frames logged so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Log each run's whole tool paths and flush the stream.
    pub fn finish(self) -> Result<u64, ViewError> {
        for (name, p) in self.runs.iter().zip(&self.paths) {
            if p.reference.len() > 1 {
                self.log_static(
                    &format!("{name}/tool/reference_path"),
                    &LineStrips3D::new([p.reference.clone()]).with_colors([color([40, 170, 70, 255])]),
                )?;
            }
            if p.achieved.len() > 1 {
                self.log_static(
                    &format!("{name}/tool/achieved_path"),
                    &LineStrips3D::new([p.achieved.clone()]).with_colors([color([70, 110, 210, 255])]),
                )?;
            }
        }
        self.rec.flush_blocking().map_err(|e| ViewError::Flush(e.to_string()))?;
        Ok(self.frames)
    }
}

/// The viewer's layout: the 3-D scene on the left, the time series on the
/// right (zone distances, perturbations, joints, the loop's timing).
fn layout(runs: &[&str]) -> re_sdk::blueprint::Blueprint {
    use re_sdk::blueprint::{
        Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial3DView, TimeSeriesView,
        Vertical,
    };
    use re_sdk_types::blueprint::components::PanelState;
    let each = |parts: &[&str]| -> Vec<String> {
        runs.iter().flat_map(|r| parts.iter().map(move |p| format!("/{r}/{p}/**"))).collect()
    };
    let mut space = vec!["/scene/**".to_owned()];
    space.extend(each(&["arms", "zones", "tool"]));
    let series = |name: &str, parts: &[&str]| -> ContainerLike {
        TimeSeriesView::new(name).with_contents(each(parts)).into()
    };
    let plots = Vertical::new([
        series("zone clearance d_m (cm)", &["plots/distance_cm"]),
        series("perturbation: commanded − reference (cm, °)", &["plots/perturbation"]),
        series("joints (°)", &["plots/joints_deg"]),
        series("loop compute (µs), guard", &["plots/compute_us", "plots/guard_acted"]),
    ]);
    let root = Horizontal::new([
        Spatial3DView::new("arm, obstacles, zone lines").with_origin("/").with_contents(space).into(),
        plots.into(),
    ])
    .with_column_shares([0.6, 0.4]);
    Blueprint::new(root)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
}

/// How long the view's thread sleeps when the queue is empty.
const POLL: std::time::Duration = std::time::Duration::from_millis(5);

/// Log every frame that comes in on `rx` until all its senders are gone,
/// then finish: the body of the view's thread. A failing row is logged once
/// (tracing) and the view goes on.
///
/// The thread polls (sleeping [`POLL`] when the queue is empty) instead of
/// blocking in `recv`: a receiver blocked on the channel is woken by every
/// send, a lock and a futex call on the servo thread each cycle; a polling
/// one costs the sender nothing but the copy.
pub fn drain(mut view: RerunView, rx: &Receiver<(u8, Frame)>) -> Result<u64, ViewError> {
    use std::sync::mpsc::TryRecvError;
    let mut warned = false;
    loop {
        let (run, f) = match rx.try_recv() {
            Ok(x) => x,
            Err(TryRecvError::Empty) => {
                std::thread::sleep(POLL);
                continue;
            }
            Err(TryRecvError::Disconnected) => break,
        };
        if let Err(e) = view.frame(usize::from(run), &f)
            && !warned
        {
            warned = true;
            tracing::warn!("the Rerun view: {e}");
        }
    }
    view.finish()
}
