//! Depth-camera clouds off the servo thread (docs/sensing.md § Point
//! clouds).
//!
//! A cloud is large (10⁵ points are 1.2 MB on the wire, twenty LCM
//! fragments), so it does not come in on the servo loop's socket: it comes
//! on a URL of its own (`--cloud-url`), to a thread of its own, which
//! decodes it, checks it, moves its points into the world, drops the arm's
//! own points (inside its capsules grown by [`SELF_MARGIN`], at the joints
//! the servo thread last measured), and builds the cloud's hierarchy into
//! a buffer it owns. The built cloud goes to the servo thread through a
//! bounded lock-free channel; the servo thread swaps it into the database
//! (a pointer swap) and sends the frame it replaced back, so no buffer is
//! allocated or freed on the servo thread.

use controller::geometry::cloud::PointCloud;
use controller::kinematics::forward;
use controller::sensing::POSE_TOLERANCE;
use controller::{JointVector, N_JOINTS};
use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use standoff_lcm::codec::LcmType;
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::PointCloud as CloudMessage;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// A point within the arm's capsules grown by this (m) is the arm's own.
pub const SELF_MARGIN: f64 = 0.03;

/// The most points a cloud may hold (larger ones are refused).
pub const MAX_POINTS: usize = 1_000_000;

/// The channel clouds come on (at `--cloud-url`).
pub const CLOUD_CHANNEL: &str = "STANDOFF_CLOUD";

/// The servo thread's last measured joints, for the builder (a seqlock:
/// the writer never waits, the reader retries a torn read).
#[derive(Debug, Default)]
pub struct JointsCell {
    seq: AtomicU64,
    q: [AtomicU64; N_JOINTS],
}

impl JointsCell {
    /// Store `q` (the servo thread; allocation- and lock-free).
    pub fn publish(&self, q: &JointVector) {
        let s = self.seq.load(Ordering::Relaxed);
        self.seq.store(s.wrapping_add(1), Ordering::Release);
        std::sync::atomic::fence(Ordering::Release);
        for (a, x) in self.q.iter().zip(q.iter()) {
            a.store(x.to_bits(), Ordering::Relaxed);
        }
        self.seq.store(s.wrapping_add(2), Ordering::Release);
    }

    /// The last joints stored, if any was.
    pub fn read(&self) -> Option<JointVector> {
        for _ in 0..64 {
            let s0 = self.seq.load(Ordering::Acquire);
            if s0 == 0 {
                return None;
            }
            if s0 % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let q = JointVector::from_fn(|i, _| f64::from_bits(self.q[i].load(Ordering::Relaxed)));
            std::sync::atomic::fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) == s0 {
                return Some(q);
            }
        }
        None
    }
}

/// What the cloud thread counted (read at the end of a run).
#[derive(Debug, Default)]
pub struct CloudCounters {
    /// Clouds built and handed to the servo thread.
    pub built: AtomicU64,
    /// Clouds refused: did not decode, unknown camera, wrong frame, a pose
    /// off the camera's mount or not finite, too many points.
    pub refused: AtomicU64,
    /// Points dropped as the arm's own.
    pub self_points: AtomicU64,
    /// The longest build (µs).
    pub max_build_us: AtomicU64,
    /// Clouds the servo thread had no room for (it was behind).
    pub dropped: AtomicU64,
}

/// The servo thread's end of the cloud thread.
#[derive(Debug, Clone)]
pub struct CloudLink {
    built: Receiver<(usize, PointCloud, i64)>,
    back: Sender<PointCloud>,
    /// Where the servo thread leaves its measured joints.
    pub joints: Arc<JointsCell>,
    /// The thread's counts.
    pub counters: Arc<CloudCounters>,
}

impl CloudLink {
    /// Swap every cloud built since the last call into `db` (arrived at
    /// `t`), each replaced frame sent back. Allocation-free.
    pub fn take(&self, db: &mut controller::detection::Database, t: f64) {
        while let Ok((slot, mut cloud, stamp)) = self.built.try_recv() {
            db.swap_cloud(slot, &mut cloud, t, stamp);
            // The back channel holds every buffer in circulation: never full.
            if let Err(TrySendError::Full(c) | TrySendError::Disconnected(c)) = self.back.try_send(cloud) {
                // Unreachable in use; kept rather than freed here.
                std::mem::forget(c);
            }
        }
    }
}

/// The cameras the thread serves, as the database declares them, and the
/// arm whose points it drops.
#[derive(Debug, Clone)]
pub struct Cameras {
    /// Per slot: the camera.
    pub cameras: Vec<controller::sensing::Camera>,
    /// The active arm's model and base.
    pub model: controller::model::ArmModel,
    /// See `model`.
    pub base: Isometry3<f64>,
}

/// Why a cloud was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CloudRefused {
    /// Not a `standoff_point_cloud_t`.
    #[error("does not decode: {0}")]
    Decode(String),
    /// No camera of that name is declared.
    #[error("no camera `{0}` in the scene")]
    UnknownCamera(String),
    /// A frame other than "world".
    #[error("frame `{0}`: clouds are posed in the world frame")]
    Frame(String),
    /// A pose that is not finite or not a rotation.
    #[error("the camera pose is not finite or its quaternion not unit")]
    Pose,
    /// A pose off the declared mount.
    #[error("the camera pose is {0:.3} m / {1:.1}° off its mount")]
    OffMount(f64, f64),
    /// Too many points.
    #[error("{0} points: at most {MAX_POINTS}")]
    TooLarge(usize),
}

/// Check a decoded cloud and give its camera slot and pose.
fn check(m: &CloudMessage, cams: &Cameras) -> Result<(usize, Isometry3<f64>), CloudRefused> {
    let slot = cams
        .cameras
        .iter()
        .position(|c| c.name == m.camera)
        .ok_or_else(|| CloudRefused::UnknownCamera(m.camera.clone()))?;
    if m.frame != "world" {
        return Err(CloudRefused::Frame(m.frame.clone()));
    }
    if m.x.len() > MAX_POINTS {
        return Err(CloudRefused::TooLarge(m.x.len()));
    }
    let [w, x, y, z] = m.orientation;
    let q = Quaternion::new(w, x, y, z);
    let finite = m.position.iter().chain(m.orientation.iter()).all(|v| v.is_finite());
    if !finite || (q.norm() - 1.0).abs() > 1e-3 {
        return Err(CloudRefused::Pose);
    }
    let pose = Isometry3::from_parts(
        Translation3::new(m.position[0], m.position[1], m.position[2]),
        UnitQuaternion::from_quaternion(q),
    );
    if let Some(mount) = cams.cameras[slot].pose {
        let off = mount.inverse() * pose;
        let (d, a) = (off.translation.vector.norm(), off.rotation.angle());
        if d > POSE_TOLERANCE.0 || a > POSE_TOLERANCE.1 {
            return Err(CloudRefused::OffMount(d, a.to_degrees()));
        }
    }
    Ok((slot, pose))
}

/// The points of `m` in the world (the camera at `pose`), less those within
/// the arm's capsules `caps` grown by [`SELF_MARGIN`] (counted in `own`).
fn world_points<'a>(
    m: &'a CloudMessage,
    pose: &'a Isometry3<f64>,
    caps: Option<&'a [controller::kinematics::Capsule; 3]>,
    own: &'a mut u64,
) -> impl Iterator<Item = controller::Vec3> + 'a {
    m.x.iter().zip(&m.y).zip(&m.z).filter_map(move |((x, y), z)| {
        let p = (pose * nalgebra::Point3::new(f64::from(*x), f64::from(*y), f64::from(*z))).coords;
        let mine = caps.is_some_and(|caps| caps.iter().any(|k| k.holds(&p, SELF_MARGIN)));
        *own += u64::from(mine);
        (!mine).then_some(p)
    })
}

/// Start the cloud thread on `url` for `cameras`; it stops when `stop` is set.
pub fn spawn(
    url: &LcmUrl,
    cameras: Cameras,
    stop: Arc<AtomicBool>,
) -> anyhow::Result<(CloudLink, std::thread::JoinHandle<()>)> {
    let mut socket = LcmSocket::open(url)?;
    let (tx, built) = bounded(4);
    let (back, spare) = bounded(8);
    let joints = Arc::new(JointsCell::default());
    let counters = Arc::new(CloudCounters::default());
    let link = CloudLink { built, back, joints: Arc::clone(&joints), counters: Arc::clone(&counters) };
    let handle = std::thread::Builder::new().name("clouds".into()).spawn(move || {
        let mut msg = CloudMessage::default();
        let c = &counters;
        while !stop.load(Ordering::Relaxed) {
            let Some(m) = socket.recv(Duration::from_millis(50)) else { continue };
            if m.channel != CLOUD_CHANNEL {
                continue;
            }
            let verdict = msg.decode_into(m.data).map_err(|e| CloudRefused::Decode(e.to_string()));
            let (slot, pose) = match verdict.and_then(|()| check(&msg, &cameras)) {
                Ok(v) => v,
                Err(e) => {
                    // Said the first time and every hundredth after (a bad
                    // camera at 30 Hz would flood the log).
                    let n = c.refused.fetch_add(1, Ordering::Relaxed);
                    if n % 100 == 0 {
                        tracing::warn!("point cloud refused ({} so far): {e}", n + 1);
                    }
                    continue;
                }
            };
            // Until the servo thread has measured the arm, its own points
            // cannot be told apart: no frame (the camera counts as silent).
            let Some(q) = joints.read() else { continue };
            let started = std::time::Instant::now();
            let mut cloud: PointCloud = spare.try_recv().unwrap_or_default();
            let caps = Some(forward(&cameras.model, &cameras.base, &q).capsules(&cameras.model));
            let mut own = 0u64;
            let points = world_points(&msg, &pose, caps.as_ref(), &mut own);
            cloud.rebuild(points);
            c.self_points.fetch_add(own, Ordering::Relaxed);
            let us = u64::try_from(started.elapsed().as_micros()).unwrap_or(u64::MAX);
            c.max_build_us.fetch_max(us, Ordering::Relaxed);
            match tx.try_send((slot, cloud, msg.utime)) {
                Ok(()) => {
                    c.built.fetch_add(1, Ordering::Relaxed);
                }
                Err(TrySendError::Full((_, cloud, _)) | TrySendError::Disconnected((_, cloud, _))) => {
                    c.dropped.fetch_add(1, Ordering::Relaxed);
                    drop(cloud);
                }
            }
        }
    })?;
    Ok((link, handle))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn cameras(mount: Option<Isometry3<f64>>) -> Cameras {
        let model = controller::model::ArmModel::load("rrc-k1207i").unwrap(); // ok: test, a shipped model
        Cameras {
            cameras: vec![controller::sensing::Camera {
                name: "cell".into(),
                point_radius: 0.01,
                max_age: 0.2,
                pose: mount,
            }],
            model,
            base: Isometry3::identity(),
        }
    }

    fn message() -> CloudMessage {
        CloudMessage {
            camera: "cell".into(),
            frame: "world".into(),
            position: [1.0, 0.0, 0.5],
            orientation: [1.0, 0.0, 0.0, 0.0],
            x: vec![0.0, 0.1],
            y: vec![0.0, 0.0],
            z: vec![0.0, 0.2],
            ..Default::default()
        }
    }

    #[test]
    fn a_cloud_is_checked_before_it_is_built() {
        let c = cameras(Some(Isometry3::translation(1.0, 0.0, 0.5)));
        assert_eq!(check(&message(), &c).unwrap().0, 0); // ok: test, the message is valid
        let bad = |f: &dyn Fn(&mut CloudMessage)| {
            let mut m = message();
            f(&mut m);
            check(&m, &c).unwrap_err()
        };
        assert!(matches!(bad(&|m| m.camera = "other".into()), CloudRefused::UnknownCamera(_)));
        assert!(matches!(bad(&|m| m.frame = "camera_link".into()), CloudRefused::Frame(_)));
        assert!(matches!(bad(&|m| m.orientation = [0.9, 0.0, 0.0, 0.0]), CloudRefused::Pose));
        assert!(matches!(bad(&|m| m.position[2] = f64::NAN), CloudRefused::Pose));
        assert!(matches!(bad(&|m| m.position[0] = 1.05), CloudRefused::OffMount(..)));
        // 3° about z: off the 2° mount tolerance.
        let (s, co) = (1.5f64.to_radians().sin(), 1.5f64.to_radians().cos());
        assert!(matches!(bad(&|m| m.orientation = [co, 0.0, 0.0, s]), CloudRefused::OffMount(..)));
        // Without a declared mount any finite pose is taken.
        let free = cameras(None);
        let mut m = message();
        m.position = [5.0, 5.0, 5.0];
        assert!(check(&m, &free).is_ok());
    }

    #[test]
    #[allow(clippy::cast_possible_truncation)] // points of a few metres into the wire's f32
    fn the_arms_own_points_are_left_out() {
        let c = cameras(None);
        let pose = forward(&c.model, &c.base, &c.model.home_q);
        let caps = pose.capsules(&c.model);
        // One point on the tool's axis, one 2 cm off its surface, one 10 cm off.
        let axis = (caps[2].b - caps[2].a).normalize();
        let across = axis.cross(&controller::Vec3::z()).normalize();
        let mid = (caps[2].a + caps[2].b) / 2.0;
        let pts = [mid, mid + across * (caps[2].radius + 0.02), mid + across * (caps[2].radius + 0.10)];
        let m = CloudMessage {
            x: pts.iter().map(|p| p.x as f32).collect(),
            y: pts.iter().map(|p| p.y as f32).collect(),
            z: pts.iter().map(|p| p.z as f32).collect(),
            ..message()
        };
        let mut own = 0;
        let kept: Vec<_> = world_points(&m, &Isometry3::identity(), Some(&caps), &mut own).collect();
        assert_eq!(own, 2, "the point on the arm and the one within the 3 cm margin");
        assert_eq!(kept.len(), 1);
        assert!((kept[0] - pts[2]).norm() < 1e-6);
        // Without the arm's joints nothing is filtered.
        let mut own = 0;
        assert_eq!(world_points(&m, &Isometry3::identity(), None, &mut own).count(), 3);
    }
}
