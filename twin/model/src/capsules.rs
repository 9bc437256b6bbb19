//! Link collision capsules, read from a URDF whose collision shapes are a cylinder capped by
//! two spheres (franka_ros's `panda_collision.urdf`, shipped in `data/panda/`).
//!
//! Loading goes `from_file` -> `from_urdf_str` -> `from_robot`, so tests feed text and users
//! feed paths; [`LinkCapsules::panda`] parses the embedded copy.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Point3, Rotation3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::{Kinematics, Link, ModelError, Pose};

/// The shipped `data/panda/panda_collision.urdf`, embedded so nothing is read at run time.
pub const PANDA_COLLISION_URDF: &str = include_str!("../../../data/panda/panda_collision.urdf");

/// A capsule: the set of points within `radius` of the segment `a`-`b`, fixed to `link`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Capsule {
    /// Frame the segment is expressed in (the nearest moving ancestor of the URDF link).
    pub link: Link,
    /// URDF link the collision elements belong to.
    pub urdf_link: String,
    /// Segment end points in the frame of `link` (m).
    pub a: Vector3<f64>,
    pub b: Vector3<f64>,
    /// Radius (m).
    pub radius: f64,
}

impl Capsule {
    /// End points in the base frame for the given kinematics.
    pub fn world_segment(&self, kin: &Kinematics) -> (Vector3<f64>, Vector3<f64>) {
        let f = kin.frame(self.link);
        (
            (f * Point3::from(self.a)).coords,
            (f * Point3::from(self.b)).coords,
        )
    }
}

/// All collision capsules of the arm (and optionally of the hand).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkCapsules {
    pub capsules: Vec<Capsule>,
}

const URDF_LINKS: [(&str, Link); 8] = [
    ("panda_link0", Link::Link0),
    ("panda_link1", Link::Link1),
    ("panda_link2", Link::Link2),
    ("panda_link3", Link::Link3),
    ("panda_link4", Link::Link4),
    ("panda_link5", Link::Link5),
    ("panda_link6", Link::Link6),
    ("panda_link7", Link::Link7),
];

impl LinkCapsules {
    /// The arm's capsules, links 0 to 7 (radii 0.09 m on the arm down to 0.055 m near the
    /// wrist), without the Franka hand: the thesis mounts a drill handle instead.
    pub fn panda() -> Self {
        let all = Self::panda_with_hand();
        LinkCapsules {
            capsules: all
                .capsules
                .into_iter()
                .filter(|c| URDF_LINKS.iter().any(|(n, _)| *n == c.urdf_link))
                .collect(),
        }
    }

    /// The arm's capsules plus the Franka hand and fingers (fingers closed).
    pub fn panda_with_hand() -> Self {
        // parsed once per process: every cost, scene and proximity query starts from it
        static PARSED: std::sync::OnceLock<LinkCapsules> = std::sync::OnceLock::new();
        PARSED
            .get_or_init(|| {
                Self::from_urdf_str(PANDA_COLLISION_URDF, "embedded panda_collision.urdf")
                    .expect("the embedded collision URDF is checked by the test suite")
            })
            .clone()
    }

    /// Reads a collision URDF from a file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let (text, name) = crate::urdf::read_file(path.as_ref())?;
        Self::from_urdf_str(&text, &name)
    }

    /// Parses URDF text; `source_name` names it in errors.
    pub fn from_urdf_str(text: &str, source_name: &str) -> Result<Self, ModelError> {
        Self::from_robot(&crate::urdf::parse(text, source_name)?, source_name)
    }

    /// Builds the capsules from a parsed URDF. Links below link 7 (flange, hand, fingers) are
    /// expressed in link 7's frame through their fixed joints, prismatic joints at zero.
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
        let mut capsules = Vec::new();
        for link in &robot.links {
            if link.collision.is_empty() {
                continue;
            }
            // Walk up to the nearest arm link, composing non-moving joint origins.
            let mut offset = Pose::identity();
            let mut name = link.name.as_str();
            let frame = loop {
                if let Some((_, l)) = URDF_LINKS.iter().find(|(n, _)| *n == name) {
                    break *l;
                }
                let joint = parent_of
                    .get(name)
                    .ok_or_else(|| urdf_err(format!("link `{name}` is not attached to the arm")))?;
                if matches!(
                    joint.joint_type,
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
                ) {
                    return Err(urdf_err(format!(
                        "link `{}` hangs below revolute joint `{}` outside the arm",
                        link.name, joint.name
                    )));
                }
                offset = urdf_pose(&joint.origin) * offset;
                name = joint.parent.link.as_str();
            };
            capsules.extend(link_capsules(link, frame, &offset, source_name)?);
        }
        Ok(LinkCapsules { capsules })
    }

    /// Capsules attached to one frame.
    pub fn on(&self, link: Link) -> impl Iterator<Item = &Capsule> {
        self.capsules.iter().filter(move |c| c.link == link)
    }
}

fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    let rot = Rotation3::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]);
    Pose::from_parts(Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]), rot)
}

/// Pairs every cylinder of a link with the two spheres of its radius centred on its ends.
fn link_capsules(
    link: &urdf_rs::Link,
    frame: Link,
    offset: &Pose,
    source_name: &str,
) -> Result<Vec<Capsule>, ModelError> {
    const TOL: f64 = 2e-3;
    let err = |index: usize, message: String| ModelError::NotACapsule {
        source_name: source_name.to_string(),
        link: link.name.clone(),
        index,
        message,
    };
    let mut spheres: Vec<(usize, Vector3<f64>, f64, bool)> = Vec::new();
    for (i, c) in link.collision.iter().enumerate() {
        if let urdf_rs::Geometry::Sphere { radius } = c.geometry {
            let centre = urdf_pose(&c.origin).translation.vector;
            spheres.push((i, centre, radius, false));
        }
    }
    let mut out = Vec::new();
    for (i, c) in link.collision.iter().enumerate() {
        match c.geometry {
            urdf_rs::Geometry::Cylinder { radius, length } => {
                let pose = urdf_pose(&c.origin);
                let axis = pose.rotation * Vector3::z() * (length / 2.0);
                let centre = pose.translation.vector;
                let mut ends = [None, None];
                for (k, end) in [centre - axis, centre + axis].iter().enumerate() {
                    let found = spheres.iter_mut().find(|(_, s, r, used)| {
                        !*used && (s - end).norm() < TOL && (*r - radius).abs() < 1e-9
                    });
                    match found {
                        Some(s) => {
                            s.3 = true;
                            ends[k] = Some(s.1);
                        }
                        None => {
                            return Err(err(
                                i,
                                format!("no sphere of radius {radius} at cylinder end {end:?}"),
                            ))
                        }
                    }
                }
                let (a, b) = (ends[0].unwrap_or(centre), ends[1].unwrap_or(centre));
                out.push(Capsule {
                    link: frame,
                    urdf_link: link.name.clone(),
                    a: (offset * Point3::from(a)).coords,
                    b: (offset * Point3::from(b)).coords,
                    radius,
                });
            }
            urdf_rs::Geometry::Sphere { .. } => {}
            _ => return Err(err(i, "only cylinders and spheres make capsules".into())),
        }
    }
    if let Some((i, ..)) = spheres.iter().find(|s| !s.3) {
        return Err(err(*i, "sphere caps no cylinder".into()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_urdf_gives_arm_capsules_with_documented_radii() {
        let caps = LinkCapsules::panda();
        // links 0..7, link 5 and link 7 carry two capsules each
        assert_eq!(caps.capsules.len(), 10);
        for link in [
            Link::Link0,
            Link::Link1,
            Link::Link2,
            Link::Link3,
            Link::Link4,
        ] {
            assert!(
                caps.on(link).all(|c| (c.radius - 0.09).abs() < 1e-12),
                "{link:?}"
            );
        }
        assert!(caps
            .on(Link::Link5)
            .any(|c| (c.radius - 0.055).abs() < 1e-12));
        let with_hand = LinkCapsules::panda_with_hand();
        assert_eq!(with_hand.capsules.len(), 13);
        assert!(with_hand.capsules.iter().all(|c| c.link != Link::Flange));
    }

    #[test]
    fn a_lone_sphere_is_named_in_the_error() {
        let text = r#"<robot name="r"><link name="panda_link0"><collision><origin xyz="0 0 0"/>
            <geometry><sphere radius="0.1"/></geometry></collision></link></robot>"#;
        match LinkCapsules::from_urdf_str(text, "test.urdf") {
            Err(ModelError::NotACapsule { link, index, .. }) => {
                assert_eq!((link.as_str(), index), ("panda_link0", 0))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn garbage_is_a_urdf_error() {
        let e = LinkCapsules::from_urdf_str("<robot", "x.urdf").unwrap_err();
        assert!(matches!(e, ModelError::Urdf { .. }), "{e:?}");
        // the parser's reason is the cause, not part of the message
        assert_eq!(e.to_string(), "URDF x.urdf");
        assert!(std::error::Error::source(&e).is_some());
    }

    #[test]
    fn a_missing_file_keeps_its_io_error_as_the_cause() {
        let e = LinkCapsules::from_file("/nonexistent/c.urdf").unwrap_err();
        assert_eq!(e.to_string(), "cannot read /nonexistent/c.urdf");
        let cause = std::error::Error::source(&e).expect("the io error");
        let io = cause
            .downcast_ref::<crate::SharedError<std::io::Error>>()
            .expect("an io::Error");
        assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
        // the shared cause keeps the error Clone and PartialEq
        assert_eq!(e.clone(), e);
    }

    #[test]
    fn a_link_off_the_arm_is_named() {
        let text = r#"<robot name="r"><link name="panda_link0"/><link name="stray"><collision>
            <origin xyz="0 0 0"/><geometry><sphere radius="0.1"/></geometry></collision></link>
            </robot>"#;
        match LinkCapsules::from_urdf_str(text, "t.urdf") {
            Err(e @ ModelError::UrdfStructure { .. }) => assert_eq!(
                e.to_string(),
                "URDF t.urdf: link `stray` is not attached to the arm"
            ),
            other => panic!("{other:?}"),
        }
    }
}
