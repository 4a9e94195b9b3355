//! The URDF's link tree: the arm's chain through it, the frames of its
//! links at a configuration, and the radii that cover its collision
//! geometry.

use super::{RADIUS_SAMPLES, mesh};
use crate::geometry::LineSegment;
use crate::geometry::segment::point_segment;
use crate::model::{ArmModel, LinkPoint, SegmentRadii};
use crate::{JointVector, N_JOINTS, Vec3, kinematics, so3};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion};
use std::collections::HashMap;
use std::path::Path;
use urdf_rs::{Geometry, JointType, Robot};

/// The robot and its tree, indexed.
pub(super) struct Tree {
    pub(super) robot: Robot,
    /// The link no joint leads to.
    pub(super) root: String,
    /// Child link → the joint that leads to it.
    parent_joint: HashMap<String, usize>,
    /// Parent link → the joints leaving it.
    children: HashMap<String, Vec<usize>>,
}

/// The arm's chain: every joint from the root to the tool link, and which
/// seven of them move.
#[derive(Debug, Clone)]
pub(super) struct Chain {
    /// The seven movable ones, in order.
    pub(super) movable: [usize; N_JOINTS],
    /// The tool link.
    pub(super) tip: String,
}

fn movable(t: &JointType) -> bool {
    matches!(t, JointType::Revolute | JointType::Continuous)
}

/// A URDF `<origin>` as a transform (`rpy` fixed-axis: Rz(y)·Ry(p)·Rx(r)).
fn origin(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    let rot = nalgebra::Rotation3::from_matrix_unchecked(so3::from_rpy(r, pi, ya));
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_rotation_matrix(&rot))
}

impl Tree {
    pub(super) fn new(robot: Robot) -> Result<Self, String> {
        let mut parent_joint = HashMap::new();
        let mut children: HashMap<String, Vec<usize>> = HashMap::new();
        for (i, j) in robot.joints.iter().enumerate() {
            if parent_joint.insert(j.child.link.clone(), i).is_some() {
                return Err(format!("link `{}` is the child of two joints", j.child.link));
            }
            children.entry(j.parent.link.clone()).or_default().push(i);
        }
        let roots: Vec<&str> =
            robot.links.iter().map(|l| l.name.as_str()).filter(|n| !parent_joint.contains_key(*n)).collect();
        let [root] = roots[..] else {
            return Err(format!("expected one root link, found {}: {}", roots.len(), roots.join(", ")));
        };
        let root = root.to_owned();
        Ok(Tree { robot, root, parent_joint, children })
    }

    /// The joints from the root to `link`, in order.
    fn path_to(&self, link: &str) -> Vec<usize> {
        let mut path = Vec::new();
        let mut at = link;
        while let Some(&j) = self.parent_joint.get(at) {
            path.push(j);
            at = &self.robot.joints[j].parent.link;
            if path.len() > self.robot.joints.len() {
                break; // a cycle: Tree::new refuses two parents, so not reached
            }
        }
        path.reverse();
        path
    }

    /// The chain to `tip`, or to the one link after seven movable joints.
    pub(super) fn chain(&self, tip: Option<&str>) -> Result<Chain, String> {
        let link = match tip {
            Some(t) => {
                if !self.robot.links.iter().any(|l| l.name == t) {
                    return Err(format!("tip link `{t}` is not in the URDF"));
                }
                t.to_owned()
            }
            None => self.default_tip()?,
        };
        let path = self.path_to(&link);
        let mut moving = Vec::new();
        for &j in &path {
            let joint = &self.robot.joints[j];
            match &joint.joint_type {
                t if movable(t) => moving.push(j),
                JointType::Fixed => {}
                t => {
                    return Err(format!(
                        "joint `{}` on the arm's chain is {t:?}: the method serves arms of revolute joints",
                        joint.name
                    ));
                }
            }
        }
        let movable: [usize; N_JOINTS] = moving.clone().try_into().map_err(|_| {
            format!(
                "the chain {} → {link} has {} movable joints, not {N_JOINTS}: not a 7-DOF arm",
                self.root,
                moving.len()
            )
        })?;
        Ok(Chain { movable, tip: link })
    }

    /// The link after the seventh movable joint, carried on along a fixed,
    /// unbranched chain (a flange); refused when not exactly one exists.
    fn default_tip(&self) -> Result<String, String> {
        let mut found = Vec::new();
        let mut most = 0;
        let mut blocked = None;
        for j in &self.robot.joints {
            let path = self.path_to(&j.child.link);
            let n = path.iter().filter(|&&k| movable(&self.robot.joints[k].joint_type)).count();
            let other = path
                .iter()
                .map(|&k| &self.robot.joints[k])
                .find(|k| !movable(&k.joint_type) && k.joint_type != JointType::Fixed);
            match other {
                None => most = most.max(n),
                Some(k) if n >= N_JOINTS => {
                    blocked =
                        Some(format!("{} joint `{}`", format!("{:?}", k.joint_type).to_lowercase(), k.name))
                }
                Some(_) => {}
            }
            if other.is_none() && n == N_JOINTS && movable(&j.joint_type) {
                found.push(j.child.link.clone());
            }
        }
        if found.is_empty()
            && let Some(b) = blocked
        {
            return Err(format!(
                "the chain of {N_JOINTS} revolute joints crosses a {b}: the method serves arms of revolute joints"
            ));
        }
        let [tip] = &found[..] else {
            return Err(if found.is_empty() {
                format!(
                    "no chain from the root `{}` crosses {N_JOINTS} revolute joints (the most is {most}): not a 7-DOF arm",
                    self.root
                )
            } else {
                format!(
                    "{} chains of {N_JOINTS} revolute joints end at {}: say which with `tip`",
                    found.len(),
                    found.join(", ")
                )
            });
        };
        let mut tip = tip.clone();
        while let Some(next) = self.children.get(&tip).and_then(|c| match c[..] {
            [j] if self.robot.joints[j].joint_type == JointType::Fixed => Some(j),
            _ => None,
        }) {
            tip = self.robot.joints[next].child.link.clone();
        }
        Ok(tip)
    }

    /// Every link's frame (base = root frame) with the chain's joints at
    /// `q` and every other joint at zero.
    pub(super) fn link_frames(&self, chain: &Chain, q: &JointVector) -> HashMap<String, Isometry3<f64>> {
        let mut frames = HashMap::from([(self.root.clone(), Isometry3::identity())]);
        let mut todo = vec![self.root.clone()];
        while let Some(link) = todo.pop() {
            let parent = frames[&link];
            for &j in self.children.get(&link).map_or(&[][..], |v| &v[..]) {
                let joint = &self.robot.joints[j];
                let mut f = parent * origin(&joint.origin);
                if let Some(k) = chain.movable.iter().position(|&m| m == j) {
                    let a = Vec3::from(joint.axis.xyz.0);
                    if let Some(axis) = Unit::try_new(a, 1e-12) {
                        f *= UnitQuaternion::from_axis_angle(&axis, q[k]);
                    }
                }
                frames.insert(joint.child.link.clone(), f);
                todo.push(joint.child.link.clone());
            }
        }
        frames
    }

    /// The model's chain at q = 0: joint axes and points, tool frame;
    /// points and radii are filled in by the caller.
    pub(super) fn model_at_zero(&self, chain: &Chain) -> Result<ArmModel, String> {
        let frames = self.link_frames(chain, &JointVector::zeros());
        let mut axes = [Vec3::zeros(); N_JOINTS];
        let mut axis_points = [Vec3::zeros(); N_JOINTS];
        for (i, &j) in chain.movable.iter().enumerate() {
            let joint = &self.robot.joints[j];
            let f = frames[&joint.parent.link] * origin(&joint.origin);
            let a = Vec3::from(joint.axis.xyz.0);
            let Some(axis) = Unit::try_new(a, 1e-9).filter(|_| a.iter().all(|x| x.is_finite())) else {
                return Err(format!("joint `{}` has no axis (xyz = {a:?})", joint.name));
            };
            axes[i] = f.rotation * axis.into_inner();
            axis_points[i] = f.translation.vector;
        }
        let zero = LinkPoint { link: 0, home: Vec3::zeros() };
        Ok(ArmModel {
            name: String::new(),
            description: String::new(),
            source: String::new(),
            axes,
            axis_points,
            tool_home: frames[&chain.tip],
            q_min: JointVector::zeros(),
            q_max: JointVector::zeros(),
            v_max: JointVector::zeros(),
            motion_limits: None,
            radii: SegmentRadii { upper_arm: 0.0, forearm: 0.0, tool: 0.0 },
            radii_published: false,
            shoulder: zero,
            elbow: zero,
            wrist: zero,
            home_q: JointVector::zeros(),
            arm_angle_reference: Vec3::z(),
        })
    }

    /// Each segment's links: those after its two joints, and what hangs
    /// from them off the chain (the last one's: the hand).
    fn segment_links(&self, chain: &Chain) -> [Vec<String>; 3] {
        let body = |k: usize| -> Vec<String> {
            // The child of movable joint k and every link reached from it
            // without crossing the next movable joint of the chain.
            let next = chain.movable.get(k + 1).copied();
            let mut out = vec![self.robot.joints[chain.movable[k]].child.link.clone()];
            let mut i = 0;
            while i < out.len() {
                for &j in self.children.get(&out[i]).map_or(&[][..], |v| &v[..]) {
                    if Some(j) != next {
                        out.push(self.robot.joints[j].child.link.clone());
                    }
                }
                i += 1;
            }
            out
        };
        [[body(1), body(2)].concat(), [body(3), body(4)].concat(), [body(5), body(6)].concat()]
    }

    /// The radii that cover each segment's collision geometry, and how many
    /// collision points they cover.
    pub(super) fn covering_radii(
        &self,
        chain: &Chain,
        m: &ArmModel,
        dir: &Path,
    ) -> Result<(SegmentRadii, usize), String> {
        // Per segment: (link, point in the link frame, padding).
        let mut items: [Vec<(String, Vec3, f64)>; 3] = Default::default();
        for (s, links) in self.segment_links(chain).iter().enumerate() {
            for name in links {
                let Some(link) = self.robot.links.iter().find(|l| &l.name == name) else { continue };
                for c in &link.collision {
                    let o = origin(&c.origin);
                    for (p, pad) in geometry_points(&c.geometry, dir)? {
                        items[s].push((name.clone(), (o * nalgebra::Point3::from(p)).coords, pad));
                    }
                }
            }
            if items[s].is_empty() {
                let what = ["upper arm", "forearm", "tool link"][s];
                return Err(format!("the {what}'s links ({}) have no collision geometry", links.join(", ")));
            }
        }
        let mut r = [0.0f64; 3];
        for q in sample_configurations(m) {
            let frames = self.link_frames(chain, &q);
            let p = kinematics::forward(m, &Isometry3::identity(), &q);
            let ends = [(p.s, p.e), (p.e, p.w), (p.w, p.t)];
            for (s, list) in items.iter().enumerate() {
                for (link, x, pad) in list {
                    let w = (frames[link] * nalgebra::Point3::from(*x)).coords;
                    let seg = LineSegment { a: ends[s].0, b: ends[s].1 };
                    r[s] = r[s].max(point_segment(&seg, &w).distance + pad);
                }
            }
        }
        let n = items.iter().map(Vec::len).sum();
        Ok((SegmentRadii { upper_arm: r[0], forearm: r[1], tool: r[2] }, n))
    }
}

/// The points (link frame of the collision element) whose covering, each
/// padded by a radius, covers the geometry.
fn geometry_points(g: &Geometry, dir: &Path) -> Result<Vec<(Vec3, f64)>, String> {
    Ok(match g {
        Geometry::Box { size } => {
            let h = Vec3::from(size.0) / 2.0;
            (0..8)
                .map(|i| {
                    let s = |b: usize| if i & b == 0 { -1.0 } else { 1.0 };
                    (Vec3::new(s(1) * h.x, s(2) * h.y, s(4) * h.z), 0.0)
                })
                .collect()
        }
        Geometry::Sphere { radius } => vec![(Vec3::zeros(), *radius)],
        Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
            let h = Vec3::new(0.0, 0.0, length / 2.0);
            vec![(h, *radius), (-h, *radius)]
        }
        Geometry::Mesh { filename, scale } => {
            let path = mesh::resolve(filename, dir);
            let scale = scale.as_ref().map_or(Vec3::repeat(1.0), |s| Vec3::from(s.0));
            mesh::vertices(&path, scale).map_err(|e| e.to_string())?.into_iter().map(|v| (v, 0.0)).collect()
        }
    })
}

/// Home and [`RADIUS_SAMPLES`] configurations spread over the joint
/// ranges (a fixed low-discrepancy sequence: the same radii every load).
fn sample_configurations(m: &ArmModel) -> Vec<JointVector> {
    // Additive recurrence with the 8-dimensional generalised golden ratio.
    let g = {
        let mut x: f64 = 1.5;
        for _ in 0..64 {
            x = (1.0 + x).powf(1.0 / 9.0);
        }
        x
    };
    let alpha: [f64; N_JOINTS] = std::array::from_fn(|i| 1.0 / g.powi(i32::try_from(i + 1).unwrap_or(1)));
    let mut out = vec![m.home_q];
    for n in 1..=RADIUS_SAMPLES {
        let nf = n as f64;
        out.push(JointVector::from_fn(|i, _| {
            let u = (0.5 + alpha[i] * nf).fract();
            m.q_min[i] + u * (m.q_max[i] - m.q_min[i])
        }));
    }
    out
}
