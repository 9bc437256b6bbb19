//! The mass properties the dynamics take: a body's [`Inertial`], libfranka's flange [`Load`],
//! and the arm's [`LinkInertials`] read from a URDF (once, at construction).

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

use super::body::Body;
use super::PANDA_FCI_URDF;
use crate::{ModelError, Payload, Pose};

/// Mass properties of a rigid body: mass, centre of mass and rotational inertia about the centre
/// of mass, both in the axes of the frame the body is given in (a URDF `<inertial>`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Inertial {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass (m).
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass (kg m^2).
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// No body at all.
    pub fn zero() -> Self {
        Inertial {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// Checks that the numbers describe a physical body: finite, mass non-negative (positive if
    /// `positive_mass`), inertia symmetric, positive semi-definite and meeting the triangle
    /// inequality of principal moments (what Gaz et al.'s "feasible parameters" guarantee).
    /// `fields` names mass, centre and inertia in the error.
    fn check(
        &self,
        source_name: &str,
        link: &str,
        fields: [&'static str; 3],
        positive_mass: bool,
    ) -> Result<(), ModelError> {
        let err = |field: &'static str, message: String| ModelError::BadInertial {
            source_name: source_name.to_string(),
            link: link.to_string(),
            field,
            message,
        };
        let [mass, com, inertia] = fields;
        if !self.mass.is_finite() || self.mass < 0.0 || (positive_mass && self.mass == 0.0) {
            let want = if positive_mass {
                "positive"
            } else {
                "finite and non-negative"
            };
            return Err(err(mass, format!("{} is not {want}", self.mass)));
        }
        if self.com.iter().any(|v| !v.is_finite()) {
            return Err(err(com, format!("{:?} is not finite", self.com.as_slice())));
        }
        let i = &self.inertia;
        if i.iter().any(|v| !v.is_finite()) {
            return Err(err(inertia, "is not finite".into()));
        }
        let tol = 1e-12 + 1e-9 * i.trace().abs();
        if (i - i.transpose()).amax() > tol {
            return Err(err(inertia, "is not symmetric".into()));
        }
        let e = i.symmetric_eigen().eigenvalues;
        let (lo, hi) = (e.min(), e.max());
        if lo < -tol {
            return Err(err(
                inertia,
                format!("has a negative principal moment ({lo:e} kg m^2)"),
            ));
        }
        if 2.0 * hi > e.sum() + tol {
            return Err(err(
                inertia,
                format!(
                    "principal moments ({:e}, {:e}, {:e}) kg m^2 break the triangle inequality \
                     (the largest exceeds the sum of the other two): no body has them",
                    e[0], e[1], e[2]
                ),
            ));
        }
        Ok(())
    }
}

/// A load on the flange as libfranka models it (its `RobotState` fields `m_total`, `F_x_Ctotal`,
/// `I_total`: end effector and payload together), a body rigidly attached to link 7 at the
/// flange frame (`link8` of the URDF, 0.107 m along z_7, same axes as link 7), where libfranka
/// 0.21's pinocchio model adds it (`RobotModel::kLastLinkName = "link8"`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Load {
    /// Total mass (kg).
    pub m_total: f64,
    /// Centre of mass in the flange frame (m).
    pub f_x_ctotal: Vector3<f64>,
    /// Inertia about that centre of mass, in flange axes (kg m^2).
    pub i_total: Matrix3<f64>,
}

impl Load {
    /// Nothing on the flange.
    pub fn none() -> Self {
        Load {
            m_total: 0.0,
            f_x_ctotal: Vector3::zeros(),
            i_total: Matrix3::zeros(),
        }
    }

    /// From libfranka's `RobotState` arrays: `I_total` column-major, as libfranka stores it.
    pub fn from_franka(m_total: f64, f_x_ctotal: [f64; 3], i_total: [f64; 9]) -> Self {
        Load {
            m_total,
            f_x_ctotal: f_x_ctotal.into(),
            i_total: Matrix3::from_column_slice(&i_total),
        }
    }

    /// A point mass at `f_x_ctotal` (what a mass and a centre, as Franka Desk's end-effector
    /// settings often give, amount to).
    pub fn point_mass(m_total: f64, f_x_ctotal: Vector3<f64>) -> Self {
        Load {
            m_total,
            f_x_ctotal,
            i_total: Matrix3::zeros(),
        }
    }

    /// The payload of an [`crate::EndEffector`], as a point mass.
    pub fn from_payload(payload: &Payload) -> Self {
        Load::point_mass(payload.mass, payload.com)
    }

    /// The end effector and a payload as one load, as libfranka combines `m_ee` and
    /// `m_load` into `m_total`, `F_x_Ctotal` and `I_total` (masses add, the centre is their
    /// weighted mean, the inertias move there by parallel axes).
    pub fn combined(&self, other: &Load) -> Load {
        let (a, b) = (Body::of(&self.inertial()), Body::of(&other.inertial()));
        let i = a.add(&b).inertial();
        Load {
            m_total: i.mass,
            f_x_ctotal: i.com,
            i_total: i.inertia,
        }
    }

    /// The same body as an [`Inertial`] in the flange frame.
    pub fn inertial(&self) -> Inertial {
        Inertial {
            mass: self.m_total,
            com: self.f_x_ctotal,
            inertia: self.i_total,
        }
    }

    /// Finite, non-negative mass, a physical inertia (see [`Dynamics::set_load`](super::Dynamics::set_load)).
    pub fn check(&self) -> Result<(), ModelError> {
        self.inertial().check(
            "flange load",
            "link8",
            ["m_total", "F_x_Ctotal", "I_total"],
            false,
        )
    }
}

/// The arm's mass properties and joint frames as read from a URDF: links 1 to 7, each with the
/// bodies fixed below it merged in (the flange `link8`, massless in the shipped URDF), in link
/// frames. The base `link0` never moves and plays no part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkInertials {
    /// Link i+1's mass properties in its frame (the frame of joint i+1, modified DH).
    pub links: [Inertial; 7],
    /// Joint i+1's URDF origin: link i -> link i+1 at q = 0 (its axis is z of link i+1).
    pub joints: [Pose; 7],
    /// Link 7 -> flange (`link8`), where a [`Load`] is attached.
    pub flange: Pose,
}

/// Arm link names in a URDF: libfranka's (`link1`) or franka_description's (`panda_link1`).
fn arm_link_index(name: &str) -> Option<usize> {
    let n = name.strip_prefix("panda_").unwrap_or(name);
    let i = n.strip_prefix("link")?.parse::<usize>().ok()?;
    (i <= 8 && n.len() == 5).then_some(i)
}

fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    let rot = Rotation3::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]);
    Pose::from_parts(Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]), rot)
}

impl LinkInertials {
    /// The shipped Panda: Gaz et al.'s values from the embedded `panda_fci.urdf`.
    pub fn panda() -> Self {
        // parsed once per process (the twin, the controller and the model library each ask)
        static PARSED: std::sync::OnceLock<LinkInertials> = std::sync::OnceLock::new();
        PARSED
            .get_or_init(|| {
                Self::from_urdf_str(PANDA_FCI_URDF, "embedded panda_fci.urdf")
                    .expect("the embedded FCI URDF is checked by the test suite")
            })
            .clone()
    }

    /// Reads a URDF file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let (text, name) = crate::urdf::read_file(path.as_ref())?;
        Self::from_urdf_str(&text, &name)
    }

    /// Parses URDF text; `source_name` names it in errors.
    pub fn from_urdf_str(text: &str, source_name: &str) -> Result<Self, ModelError> {
        Self::from_robot(&crate::urdf::parse(text, source_name)?, source_name)
    }

    /// Takes links `link1`..`link7` (or `panda_link1`..), the revolute joints about z between
    /// them and every body fixed below them, and the flange `link8`. A body that hangs below a
    /// moving joint outside the arm (the Franka hand's fingers) is refused: the load on the flange
    /// is where a tool's mass goes, as in libfranka.
    pub fn from_robot(robot: &urdf_rs::Robot, source_name: &str) -> Result<Self, ModelError> {
        let urdf_err = |message: String| ModelError::UrdfStructure {
            source_name: source_name.to_string(),
            message,
        };
        let parent_of: HashMap<&str, &urdf_rs::Joint> = robot
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), j))
            .collect();
        let mut names: [Option<&str>; 9] = [None; 9];
        for link in &robot.links {
            if let Some(i) = arm_link_index(&link.name) {
                if names[i].replace(link.name.as_str()).is_some() {
                    return Err(urdf_err(format!("two links named as arm link {i}")));
                }
            }
        }
        let name = |i: usize| {
            names[i].ok_or_else(|| urdf_err(format!("no link `link{i}` (or `panda_link{i}`)")))
        };
        let mut out = LinkInertials {
            links: [Inertial::zero(); 7],
            joints: [Pose::identity(); 7],
            flange: Pose::identity(),
        };
        let mut bodies = [Body::ZERO; 7];
        for i in 1..=7 {
            let (parent, child) = (name(i - 1)?, name(i)?);
            let joint = parent_of
                .get(child)
                .ok_or_else(|| urdf_err(format!("link `{child}` has no parent joint")))?;
            if joint.parent.link != parent
                || !matches!(
                    joint.joint_type,
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
                )
            {
                return Err(urdf_err(format!(
                    "joint `{}` must be revolute from `{parent}` to `{child}`",
                    joint.name
                )));
            }
            if (Vector3::from(*joint.axis.xyz) - Vector3::z()).norm() > 1e-9 {
                return Err(urdf_err(format!(
                    "joint `{}` turns about {:?}: the arm's joints turn about their frame's z",
                    joint.name, *joint.axis.xyz
                )));
            }
            if joint
                .origin
                .xyz
                .iter()
                .chain(joint.origin.rpy.iter())
                .any(|v| !v.is_finite())
            {
                return Err(urdf_err(format!(
                    "joint `{}` origin is not finite",
                    joint.name
                )));
            }
            out.joints[i - 1] = urdf_pose(&joint.origin);
        }
        // every other link: merged into the arm link it is fixed to, or ignored on the base
        let mut flange = None;
        for link in &robot.links {
            let index = arm_link_index(&link.name);
            let inertial = read_inertial(link, source_name, matches!(index, Some(1..=7)))?;
            let mut offset = Pose::identity();
            let mut name = link.name.as_str();
            let attached = loop {
                match arm_link_index(name) {
                    Some(k @ 0..=7) if names[k] == Some(name) => break Some(k),
                    _ => {}
                }
                let Some(joint) = parent_of.get(name) else {
                    break None; // a root above the base
                };
                if !matches!(joint.joint_type, urdf_rs::JointType::Fixed) {
                    return Err(urdf_err(format!(
                        "link `{}` hangs below {:?} joint `{}` outside the arm: the dynamics \
                         has the arm's seven joints only (give a tool's mass as the flange load)",
                        link.name, joint.joint_type, joint.name
                    )));
                }
                offset = urdf_pose(&joint.origin) * offset;
                name = joint.parent.link.as_str();
            };
            if index == Some(8) {
                if attached != Some(7) {
                    return Err(urdf_err(format!(
                        "the flange `{}` is not fixed to link 7",
                        link.name
                    )));
                }
                flange = Some(offset);
            }
            if let Some(k @ 1..=7) = attached {
                bodies[k - 1] = bodies[k - 1].add(
                    &Body::of(&inertial)
                        .placed(offset.rotation.matrix(), &offset.translation.vector),
                );
            }
        }
        out.flange = flange.ok_or_else(|| urdf_err("no flange link `link8`".into()))?;
        for (k, b) in bodies.iter().enumerate() {
            out.links[k] = b.inertial();
        }
        Ok(out)
    }
}

/// A link's `<inertial>` as an [`Inertial`] in the link frame, checked.
fn read_inertial(
    link: &urdf_rs::Link,
    source_name: &str,
    positive_mass: bool,
) -> Result<Inertial, ModelError> {
    let u = &link.inertial;
    let o = &u.origin;
    if o.xyz.iter().chain(o.rpy.iter()).any(|v| !v.is_finite()) {
        return Err(ModelError::BadInertial {
            source_name: format!("URDF {source_name}"),
            link: link.name.clone(),
            field: "inertial origin",
            message: "is not finite".into(),
        });
    }
    let r = Rotation3::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]);
    let i = &u.inertia;
    let about_com = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    let inertial = Inertial {
        mass: u.mass.value,
        com: Vector3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
        inertia: r.matrix() * about_com * r.matrix().transpose(),
    };
    inertial.check(
        &format!("URDF {source_name}"),
        &link.name,
        ["mass", "inertial origin", "inertia"],
        positive_mass,
    )?;
    Ok(inertial)
}
