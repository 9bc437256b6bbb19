//! Forward kinematics and Jacobians from Franka's modified (Craig) DH table.

use nalgebra::{Matrix3, Rotation3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::{EndEffector, JointLimits, Matrix3x7, Matrix6x7, Pose, Vector7};

/// One row of the modified-DH table: `T(i-1 -> i) = RotX(alpha) TransX(a) RotZ(theta_i) TransZ(d)`
/// (thesis (2.2)-(2.4); the table and its conventions are in `docs/conventions.md`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DH {
    /// Link length a_{i-1} along the previous x axis (m).
    pub a: f64,
    /// Link offset d_i along the new z axis (m).
    pub d: f64,
    /// Link twist alpha_{i-1} about the previous x axis (rad).
    pub alpha: f64,
}

use std::f64::consts::FRAC_PI_2;

/// The Panda's seven joints, Franka's documented modified-DH parameters.
pub const PANDA_DH: [DH; 7] = [
    DH {
        a: 0.0,
        d: 0.333,
        alpha: 0.0,
    },
    DH {
        a: 0.0,
        d: 0.0,
        alpha: -FRAC_PI_2,
    },
    DH {
        a: 0.0,
        d: 0.316,
        alpha: FRAC_PI_2,
    },
    DH {
        a: 0.0825,
        d: 0.0,
        alpha: FRAC_PI_2,
    },
    DH {
        a: -0.0825,
        d: 0.384,
        alpha: -FRAC_PI_2,
    },
    DH {
        a: 0.0,
        d: 0.0,
        alpha: FRAC_PI_2,
    },
    DH {
        a: 0.088,
        d: 0.0,
        alpha: FRAC_PI_2,
    },
];

/// Distance from frame 7 to the flange along z_7 (m).
pub const FLANGE_D: f64 = 0.107;

/// A frame of the arm: the base (link 0), the seven joint frames (link i moves with joint i,
/// its z axis is joint i's axis) and the flange.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Link {
    Link0,
    Link1,
    Link2,
    Link3,
    Link4,
    Link5,
    Link6,
    Link7,
    Flange,
}

impl Link {
    /// All frames, base first.
    pub const ALL: [Link; 9] = [
        Link::Link0,
        Link::Link1,
        Link::Link2,
        Link::Link3,
        Link::Link4,
        Link::Link5,
        Link::Link6,
        Link::Link7,
        Link::Flange,
    ];

    /// Position in [`Link::ALL`]; also the number of joints that move this frame.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The frame at `index` in [`Link::ALL`], if any.
    pub fn from_index(index: usize) -> Option<Link> {
        Link::ALL.get(index).copied()
    }

    /// Number of joints (from joint 1) whose motion moves this frame.
    pub const fn moving_joints(self) -> usize {
        match self {
            Link::Flange => 7,
            other => other as usize,
        }
    }

    /// Name as used in the CLI and in URDF-free outputs: `link0`..`link7`, `flange`.
    pub const fn name(self) -> &'static str {
        match self {
            Link::Link0 => "link0",
            Link::Link1 => "link1",
            Link::Link2 => "link2",
            Link::Link3 => "link3",
            Link::Link4 => "link4",
            Link::Link5 => "link5",
            Link::Link6 => "link6",
            Link::Link7 => "link7",
            Link::Flange => "flange",
        }
    }
}

/// The arm: kinematic table, joint bounds and what is mounted on the flange.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Panda {
    /// Modified-DH rows, joint 1 first.
    pub dh: [DH; 7],
    /// Flange offset along z_7 (m).
    pub flange_d: f64,
    /// Joint bounds; default thesis Table 3.1.
    pub limits: JointLimits,
    /// Tool on the flange (TCP and payload); default none.
    pub end_effector: EndEffector,
}

impl Default for Panda {
    fn default() -> Self {
        Panda {
            dh: PANDA_DH,
            flange_d: FLANGE_D,
            limits: JointLimits::panda(),
            end_effector: EndEffector::none(),
        }
    }
}

/// Poses of every frame for one joint configuration, in the base frame.
///
/// Computed once per cycle and shared by the Jacobians and the costs, so that nothing
/// downstream repeats the trigonometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Base, link 1..7 and flange poses, indexed by [`Link::index`].
    pub frames: [Pose; 9],
    /// Tool centre point (flange composed with the end effector's TCP).
    pub tcp: Pose,
}

impl Kinematics {
    /// Pose of a frame in the base frame.
    #[inline]
    pub fn frame(&self, link: Link) -> &Pose {
        &self.frames[link.index()]
    }

    /// Origin of a frame in the base frame (m).
    #[inline]
    pub fn origin(&self, link: Link) -> Vector3<f64> {
        self.frames[link.index()].translation.vector
    }

    /// Axis of joint `joint` (1-based) in the base frame: z of frame `joint`.
    #[inline]
    pub fn joint_axis(&self, joint: usize) -> Vector3<f64> {
        self.frames[joint].rotation.matrix().column(2).into_owned()
    }

    /// Origin of joint `joint` (1-based) in the base frame: that of frame `joint`.
    #[inline]
    pub fn joint_origin(&self, joint: usize) -> Vector3<f64> {
        self.frames[joint].translation.vector
    }

    /// Positional Jacobian of a point fixed to `link`, given in that link's frame (thesis
    /// (2.6)-(2.7)): column j is `z_j x (p - o_j)` for the joints that move the link, zero after.
    /// The distance gradients of the null-space costs are built on it.
    pub fn point_jacobian(&self, link: Link, point_in_link: &Vector3<f64>) -> Matrix3x7 {
        let p = self.frames[link.index()] * nalgebra::Point3::from(*point_in_link);
        self.point_jacobian_world(link, &p.coords)
    }

    /// Positional Jacobian of a point given in the base frame that moves with `link`.
    pub fn point_jacobian_world(&self, link: Link, p: &Vector3<f64>) -> Matrix3x7 {
        let mut jac = Matrix3x7::zeros();
        for j in 1..=link.moving_joints() {
            let z = self.joint_axis(j);
            let o = self.frames[j].translation.vector;
            jac.set_column(j - 1, &z.cross(&(p - o)));
        }
        jac
    }

    /// Geometric Jacobian of the TCP, base-aligned, linear rows first (thesis (2.5)-(2.7)):
    /// `J_i = [z_i x (p_tcp - o_i); z_i]` (the thesis's z_{i-1} of standard DH is z_i in the
    /// modified convention, where frame i turns with joint i).
    pub fn jacobian(&self) -> Matrix6x7 {
        let p = self.tcp.translation.vector;
        let mut jac = Matrix6x7::zeros();
        for j in 1..=7 {
            let z = self.joint_axis(j);
            let o = self.frames[j].translation.vector;
            let lin = z.cross(&(p - o));
            jac.fixed_view_mut::<3, 1>(0, j - 1).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, j - 1).copy_from(&z);
        }
        jac
    }
}

impl Panda {
    /// The Panda with a tool mounted on the flange.
    pub fn with_end_effector(end_effector: EndEffector) -> Self {
        Panda {
            end_effector,
            ..Panda::default()
        }
    }

    /// Forward kinematics of every frame (thesis (2.1)): the product of the modified-DH
    /// transforms, computed with one sine and cosine per joint and no allocation.
    pub fn forward_kinematics(&self, q: &Vector7) -> Kinematics {
        let mut frames = [Pose::identity(); 9];
        let mut rot = Matrix3::<f64>::identity();
        let mut pos = Vector3::<f64>::zeros();
        for (i, dh) in self.dh.iter().enumerate() {
            let (st, ct) = q[i].sin_cos();
            let (sa, ca) = dh.alpha.sin_cos();
            // RotX(alpha) TransX(a) RotZ(theta) TransZ(d), written out.
            let local_r = Matrix3::new(ct, -st, 0.0, st * ca, ct * ca, -sa, st * sa, ct * sa, ca);
            let local_p = Vector3::new(dh.a, -sa * dh.d, ca * dh.d);
            pos += rot * local_p;
            rot *= local_r;
            frames[i + 1] = pose_from(rot, pos);
        }
        pos += rot.column(2) * self.flange_d;
        frames[8] = pose_from(rot, pos);
        let tcp = frames[8] * self.end_effector.tcp;
        Kinematics { frames, tcp }
    }

    /// Geometric Jacobian of the TCP at `q` (see [`Kinematics::jacobian`]).
    pub fn jacobian(&self, q: &Vector7) -> Matrix6x7 {
        self.forward_kinematics(q).jacobian()
    }
}

#[inline]
fn pose_from(rot: Matrix3<f64>, pos: Vector3<f64>) -> Pose {
    Pose::from_parts(
        Translation3::from(pos),
        Rotation3::from_matrix_unchecked(rot),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Q_READY, Q_START};

    #[test]
    fn ready_pose_flange_matches_franka() {
        let kin = Panda::default().forward_kinematics(&Vector7::from(Q_READY));
        let f = kin.frame(Link::Flange);
        let p = f.translation.vector;
        assert!(
            (p - Vector3::new(0.306891, 0.0, 0.590282)).norm() < 1e-6,
            "{p}"
        );
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let expected = Matrix3::new(s, -s, 0.0, -s, -s, 0.0, 0.0, 0.0, -1.0);
        assert!((f.rotation.matrix() - expected).norm() < 1e-6);
    }

    #[test]
    fn start_pose_facts_from_reference() {
        let panda = Panda::default();
        let q = Vector7::from(Q_START);
        let kin = panda.forward_kinematics(&q);
        let elbow = kin.origin(Link::Link4);
        assert!(
            (elbow - Vector3::new(-0.1651, 0.0, 0.6148)).norm() < 5e-4,
            "{elbow}"
        );
        let flange = kin.origin(Link::Flange);
        assert!(
            (flange - Vector3::new(0.344, 0.0, 0.638)).norm() < 2e-3,
            "{flange}"
        );
        // d x4 / dq = [0, 0.2818, 0, ...]
        let jx = kin.point_jacobian(Link::Link4, &Vector3::zeros());
        let expected = [0.0, 0.2818, 0.0, 0.0, 0.0, 0.0, 0.0];
        for (j, e) in expected.iter().enumerate() {
            assert!(
                (jx[(0, j)] - e).abs() < 5e-4,
                "joint {}: {}",
                j + 1,
                jx[(0, j)]
            );
        }
    }
}
