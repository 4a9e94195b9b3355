//! Forward kinematics, the points S, E, W, T, the three segment capsules
//! and the 6×7 pose Jacobian (docs/method.md §1).
//!
//! Product of exponentials in the space form:
//! `Gᵢ(q) = e^[ξ₁]q₁ ⋯ e^[ξᵢ]qᵢ`, with `e^[ξ]θ = (R(ω, θ), (I − R)·c)` for a
//! revolute joint of unit axis ω through c. A point fixed in link i, at
//! `p₀` when q = 0, is at `base · Gᵢ · p₀`; the tool frame is
//! `base · G₇ · M`.
//!
//! The pose Jacobian's column i is the world twist of joint i applied at T:
//! `J_v,i = ω̂ᵢ × (T − ĉᵢ)`, `J_ω,i = ω̂ᵢ`, with ω̂ᵢ, ĉᵢ the joint's current
//! world axis and axis point. Rows 0–2: linear velocity of T (m/s per
//! rad/s); rows 3–5: angular velocity of the tool (world frame).

use crate::model::{ArmModel, LinkPoint};
use crate::{JointVector, N_JOINTS, PoseJacobian, Vec3};
use nalgebra::{Isometry3, Matrix3, SMatrix, Translation3, Unit, UnitQuaternion};

/// A capsule: the segment a–b swept by a sphere of `radius` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// One end of the axis (world, m).
    pub a: Vec3,
    /// The other end.
    pub b: Vec3,
    /// The radius (m).
    pub radius: f64,
}

impl Capsule {
    /// Whether `p` lies within the capsule grown by `margin` (m).
    pub fn holds(&self, p: &Vec3, margin: f64) -> bool {
        let seg = crate::geometry::LineSegment::new(self.a, self.b);
        crate::geometry::segment::point_segment(&seg, p).distance < self.radius + margin
    }
}

/// The three arm segments of the paper's Figure 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Segment {
    /// S–E.
    UpperArm,
    /// E–W.
    Forearm,
    /// W–T.
    Tool,
}

impl Segment {
    /// The three segments, proximal first.
    pub const ALL: [Segment; 3] = [Segment::UpperArm, Segment::Forearm, Segment::Tool];

    /// The segment's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Segment::UpperArm => "upper_arm",
            Segment::Forearm => "forearm",
            Segment::Tool => "tool",
        }
    }
}

/// Everything forward kinematics knows about one configuration. Plain
/// `Copy` data: computing it allocates nothing.
#[derive(Debug, Clone, Copy)]
pub struct ArmPose {
    /// The joints (rad).
    pub q: JointVector,
    /// `link[i]` = base · Gᵢ: the world displacement of link i from its
    /// q = 0 place (`link[0]` is the base pose). Maps a link-i point's
    /// q = 0 base-frame position to its world position.
    pub link: [Isometry3<f64>; N_JOINTS + 1],
    /// Joint axes ω̂ᵢ, world frame, unit.
    pub axes: [Vec3; N_JOINTS],
    /// A point ĉᵢ on each joint axis, world frame.
    pub axis_points: [Vec3; N_JOINTS],
    /// The shoulder S; this and the next three are world points (m).
    pub s: Vec3,
    /// The elbow E.
    pub e: Vec3,
    /// The wrist W.
    pub w: Vec3,
    /// The tool tip T.
    pub t: Vec3,
    /// The tool frame (world); its rotation is the tool orientation R.
    pub tool: Isometry3<f64>,
}

/// Forward kinematics of `model` mounted at `base`, configuration `q`.
pub fn forward(model: &ArmModel, base: &Isometry3<f64>, q: &JointVector) -> ArmPose {
    let mut link = [*base; N_JOINTS + 1];
    let mut axes = [Vec3::zeros(); N_JOINTS];
    let mut axis_points = [Vec3::zeros(); N_JOINTS];
    let mut g = *base;
    for i in 0..N_JOINTS {
        let w = model.axes[i];
        let c = model.axis_points[i];
        axes[i] = g.rotation * w;
        axis_points[i] = (g * nalgebra::Point3::from(c)).coords;
        let r = UnitQuaternion::from_axis_angle(&Unit::new_unchecked(w), q[i]);
        let t = c - r * c;
        g *= Isometry3::from_parts(Translation3::from(t), r);
        link[i + 1] = g;
    }
    let at = |p: &LinkPoint| (link[p.link] * nalgebra::Point3::from(p.home)).coords;
    let tool = g * model.tool_home;
    ArmPose {
        q: *q,
        link,
        axes,
        axis_points,
        s: at(&model.shoulder),
        e: at(&model.elbow),
        w: at(&model.wrist),
        t: tool.translation.vector,
        tool,
    }
}

impl ArmPose {
    /// The tool orientation R (world).
    pub fn rotation(&self) -> Matrix3<f64> {
        self.tool.rotation.to_rotation_matrix().into_inner()
    }

    /// The capsule of one segment.
    pub fn capsule(&self, seg: Segment, model: &ArmModel) -> Capsule {
        match seg {
            Segment::UpperArm => Capsule { a: self.s, b: self.e, radius: model.radii.upper_arm },
            Segment::Forearm => Capsule { a: self.e, b: self.w, radius: model.radii.forearm },
            Segment::Tool => Capsule { a: self.w, b: self.t, radius: model.radii.tool },
        }
    }

    /// All three capsules: upper arm, forearm, tool link.
    pub fn capsules(&self, model: &ArmModel) -> [Capsule; 3] {
        Segment::ALL.map(|s| self.capsule(s, model))
    }

    /// The 6×7 pose Jacobian at T (world frame), see the module docs.
    pub fn pose_jacobian(&self) -> PoseJacobian {
        let mut j = PoseJacobian::zeros();
        for i in 0..N_JOINTS {
            let w = self.axes[i];
            let v = w.cross(&(self.t - self.axis_points[i]));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        j
    }

    /// The 3×7 Jacobian of a world point `p` rigidly fixed in link `link`:
    /// column i < link is ω̂ᵢ × (p − ĉᵢ), the others are zero.
    pub fn point_jacobian(&self, p: &Vec3, link: usize) -> SMatrix<f64, 3, N_JOINTS> {
        let mut j = SMatrix::<f64, 3, N_JOINTS>::zeros();
        for i in 0..link.min(N_JOINTS) {
            let v = self.axes[i].cross(&(p - self.axis_points[i]));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
        }
        j
    }
}
