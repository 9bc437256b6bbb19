//! The body of a person in a 17-IMU suit: the instrumented segments of Xsens MVN (and of the
//! Shadow suit the thesis's lab uses) as a kinematic tree, each segment one capsule.
//!
//! A suit reports each segment's orientation and the root's position; with the segment lengths
//! they give every segment's pose. Lengths come from the person's height H by the segment
//! fractions of Drillis and Contini (1966), as tabulated in Winter, *Biomechanics and Motor
//! Control of Human Movement* (4th ed., 2009), Figure 4.1 / section 4.1: upper arm 0.186 H,
//! forearm 0.146 H, hand 0.108 H, thigh 0.245 H, shank 0.246 H, foot length 0.152 H, shoulder
//! width 0.259 H, hip width 0.191 H, shoulder height 0.818 H, hip height 0.530 H, knee height
//! 0.285 H, ankle height 0.039 H. Radii are not in that table: they are circumferences of the
//! US Army anthropometric survey ANSUR II (Gordon et al. 2014) divided by 2 pi, pooled over men
//! and women and rounded to 5 mm, for a 1.75 m person and scaled with height.
//!
//! The rest pose is the N-pose of a suit calibration: standing, arms down, every segment frame
//! aligned with the suit frame (x forward, y left, z up, origin on the floor between the feet).
//! Computing the capsules of a frame allocates nothing.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use twin_types::{PerSegment, Segment};

/// Why a body model could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BodyError {
    #[error("body height must be in [0.5, 2.5] m, got {0}")]
    Height(f64),
    #[error("segment {segment:?}: {message}")]
    Segment { segment: Segment, message: String },
}

/// One segment's geometry in its own frame (which, in the rest pose, is the suit frame
/// translated to the segment's origin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentGeometry {
    pub segment: Segment,
    /// The segment's origin (its proximal joint) in the parent segment's frame (m).
    pub origin_in_parent: Vector3<f64>,
    /// The capsule's axis, both ends in the segment's frame (m).
    pub a: Vector3<f64>,
    pub b: Vector3<f64>,
    /// The capsule's radius (m).
    pub radius: f64,
}

/// A segment's capsule posed in the world (robot base) frame, in the body model's nalgebra
/// types; [`twin_types::BodyCapsule`] is the same capsule as every other node reads it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentCapsule {
    pub segment: Segment,
    pub a: Point3<f64>,
    pub b: Point3<f64>,
    pub radius: f64,
}

impl From<&SegmentCapsule> for twin_types::BodyCapsule {
    fn from(c: &SegmentCapsule) -> Self {
        twin_types::BodyCapsule {
            segment: c.segment,
            a: c.a.coords.into(),
            b: c.b.coords.into(),
            radius: c.radius,
        }
    }
}

impl Default for SegmentCapsule {
    fn default() -> Self {
        SegmentCapsule {
            segment: Segment::Pelvis,
            a: Point3::origin(),
            b: Point3::origin(),
            radius: 0.0,
        }
    }
}

/// The body of one person: the 17 segments' geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyModel {
    /// Body height (m).
    pub height: f64,
    pub segments: PerSegment<SegmentGeometry>,
}

/// Radii (m) for a 1.75 m person, from ANSUR II circumferences / 2 pi (see the module doc),
/// approximately: chest about 1000 mm, head 565 mm, biceps 330 mm, forearm 275 mm, thigh
/// 610 mm, calf 375 mm; hand and foot from their breadths (about 85 mm and 100 mm) halved.
const RADII_175: PerSegment<(Segment, f64)> = {
    use Segment::*;
    [
        (Pelvis, 0.16),
        (T8, 0.16),
        (Head, 0.09),
        (RightShoulder, 0.055),
        (RightUpperArm, 0.055),
        (RightForeArm, 0.045),
        (RightHand, 0.045),
        (LeftShoulder, 0.055),
        (LeftUpperArm, 0.055),
        (LeftForeArm, 0.045),
        (LeftHand, 0.045),
        (RightUpperLeg, 0.095),
        (RightLowerLeg, 0.06),
        (RightFoot, 0.05),
        (LeftUpperLeg, 0.095),
        (LeftLowerLeg, 0.06),
        (LeftFoot, 0.05),
    ]
};

// the table is looked up by index: its rows must be in `Segment::EVERY`'s order (checked when
// the crate compiles)
const _: () = {
    let mut i = 0;
    while i < Segment::COUNT {
        assert!(
            RADII_175[i].0 as usize == i,
            "RADII_175 is out of Segment order"
        );
        i += 1;
    }
};

impl BodyModel {
    /// The body of a person `height` m tall, by Drillis and Contini's fractions and ANSUR II
    /// radii (see the module doc).
    pub fn from_height(height: f64) -> Result<Self, BodyError> {
        if !(height.is_finite() && (0.5..=2.5).contains(&height)) {
            return Err(BodyError::Height(height));
        }
        let h = height;
        let scale = h / 1.75;
        let v = Vector3::new;
        // joint heights and widths (m)
        let (hip_z, knee_z, ankle_z, shoulder_z) = (0.530 * h, 0.285 * h, 0.039 * h, 0.818 * h);
        let (half_hip, half_shoulder) = (0.191 * h / 2.0, 0.259 * h / 2.0);
        let (upper_arm, forearm, hand) = (0.186 * h, 0.146 * h, 0.108 * h);
        let foot = 0.152 * h;
        let radius = |s: Segment| RADII_175[s.index()].1 * scale;
        let head_r = radius(Segment::Head);
        use Segment::*;
        let geometry = |s: Segment| -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
            // (origin in parent, capsule a, capsule b), segment frame = suit frame at rest
            let side = |right: bool| if right { -1.0 } else { 1.0 };
            match s {
                // the pelvis: between the hip joints, origin at their midpoint
                Pelvis => (
                    v(0.0, 0.0, hip_z),
                    v(0.0, -half_hip, 0.0),
                    v(0.0, half_hip, 0.0),
                ),
                // the thorax: from the pelvis up to the base of the neck
                T8 => (
                    v(0.0, 0.0, 0.0),
                    v(0.0, 0.0, 0.0),
                    v(0.0, 0.0, shoulder_z - hip_z),
                ),
                // the head: from the base of the neck to the crown, less the radius
                Head => (
                    v(0.0, 0.0, shoulder_z - hip_z),
                    v(0.0, 0.0, head_r),
                    v(0.0, 0.0, h - shoulder_z - head_r),
                ),
                RightShoulder | LeftShoulder => {
                    let y = side(s == RightShoulder) * half_shoulder;
                    (
                        v(0.0, 0.0, shoulder_z - hip_z),
                        v(0.0, 0.0, 0.0),
                        v(0.0, y, 0.0),
                    )
                }
                RightUpperArm | LeftUpperArm => {
                    let y = side(s == RightUpperArm) * half_shoulder;
                    (v(0.0, y, 0.0), v(0.0, 0.0, 0.0), v(0.0, 0.0, -upper_arm))
                }
                RightForeArm | LeftForeArm => (
                    v(0.0, 0.0, -upper_arm),
                    v(0.0, 0.0, 0.0),
                    v(0.0, 0.0, -forearm),
                ),
                RightHand | LeftHand => {
                    (v(0.0, 0.0, -forearm), v(0.0, 0.0, 0.0), v(0.0, 0.0, -hand))
                }
                RightUpperLeg | LeftUpperLeg => {
                    let y = side(s == RightUpperLeg) * half_hip;
                    (
                        v(0.0, y, 0.0),
                        v(0.0, 0.0, 0.0),
                        v(0.0, 0.0, knee_z - hip_z),
                    )
                }
                RightLowerLeg | LeftLowerLeg => (
                    v(0.0, 0.0, knee_z - hip_z),
                    v(0.0, 0.0, 0.0),
                    v(0.0, 0.0, ankle_z - knee_z),
                ),
                // the foot: from the heel, a quarter of its length behind the ankle, to the toes
                RightFoot | LeftFoot => (
                    v(0.0, 0.0, ankle_z - knee_z),
                    v(-0.25 * foot, 0.0, -0.5 * ankle_z),
                    v(0.75 * foot, 0.0, -0.5 * ankle_z),
                ),
            }
        };
        let segments = Segment::EVERY.map(|s| {
            let (origin_in_parent, a, b) = geometry(s);
            SegmentGeometry {
                segment: s,
                origin_in_parent,
                a,
                b,
                radius: radius(s),
            }
        });
        Ok(BodyModel {
            height: h,
            segments,
        })
    }

    /// The geometry of `segment`.
    pub fn segment(&self, segment: Segment) -> &SegmentGeometry {
        &self.segments[segment.index()]
    }

    /// The capsules of one frame in the world: `placement` puts the suit frame in the world
    /// (for the robot: the base frame), `root` is the pelvis origin in the suit frame and
    /// `orientations` each segment's orientation in the suit frame (what a calibrated suit
    /// reports; identity is the N-pose). Allocation-free.
    pub fn capsules_into(
        &self,
        placement: &Isometry3<f64>,
        root: &Vector3<f64>,
        orientations: &PerSegment<UnitQuaternion<f64>>,
        out: &mut PerSegment<SegmentCapsule>,
    ) {
        let frame = crate::recording::SuitFrame::from_orientations(self, 0.0, *root, *orientations);
        crate::recording::capsules_of(self, &frame, placement, out);
    }

    /// A body of explicit geometry (from a recording's own skeleton), checked: finite, radii
    /// positive, a capsule's ends apart or together but never NaN.
    pub fn from_segments(
        height: f64,
        segments: PerSegment<SegmentGeometry>,
    ) -> Result<Self, BodyError> {
        if !(height.is_finite() && (0.5..=2.5).contains(&height)) {
            return Err(BodyError::Height(height));
        }
        for (i, g) in segments.iter().enumerate() {
            let finite = [g.origin_in_parent, g.a, g.b]
                .iter()
                .all(|v| v.iter().all(|x| x.is_finite()));
            let message = if g.segment != Segment::EVERY[i] {
                Some(format!(
                    "stands at index {i}, which is {:?}'s",
                    Segment::EVERY[i]
                ))
            } else if !finite {
                Some("geometry is not finite".to_string())
            } else if !(g.radius.is_finite() && g.radius > 0.0) {
                Some(format!("radius must be positive, got {}", g.radius))
            } else {
                None
            };
            if let Some(message) = message {
                return Err(BodyError::Segment {
                    segment: g.segment,
                    message,
                });
            }
        }
        Ok(BodyModel { height, segments })
    }

    /// The pelvis origin of the N-pose in the suit frame (standing on the floor).
    pub fn rest_root(&self) -> Vector3<f64> {
        self.segments[0].origin_in_parent
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rest(body: &BodyModel) -> PerSegment<SegmentCapsule> {
        let mut out = [SegmentCapsule::default(); Segment::COUNT];
        body.capsules_into(
            &Isometry3::identity(),
            &body.rest_root(),
            &[UnitQuaternion::identity(); Segment::COUNT],
            &mut out,
        );
        out
    }

    fn length(c: &SegmentCapsule) -> f64 {
        (c.b - c.a).norm()
    }

    #[test]
    fn the_rest_pose_has_the_tabulated_lengths_and_stands_on_the_floor() {
        let h = 1.8;
        let body = BodyModel::from_height(h).unwrap();
        let caps = rest(&body);
        let at = |s: Segment| &caps[s.index()];
        for (s, fraction) in [
            (Segment::RightUpperArm, 0.186),
            (Segment::LeftForeArm, 0.146),
            (Segment::RightHand, 0.108),
            (Segment::LeftUpperLeg, 0.245),
            (Segment::RightLowerLeg, 0.246),
            (Segment::LeftFoot, 0.152),
            (Segment::Pelvis, 0.191),
        ] {
            assert!((length(at(s)) - fraction * h).abs() < 1e-12, "{s:?}");
        }
        // the crown at the body's height, the soles on the floor
        let head = at(Segment::Head);
        assert!((head.b.z + head.radius - h).abs() < 1e-12);
        let foot = at(Segment::RightFoot);
        assert!((foot.a.z - 0.5 * 0.039 * h).abs() < 1e-12);
        // the hands hang at the shoulders' sides, below the hips
        let hand = at(Segment::LeftHand);
        assert!((hand.b.y - 0.259 * h / 2.0).abs() < 1e-12);
        assert!((hand.b.z - (0.818 - 0.186 - 0.146 - 0.108) * h).abs() < 1e-12);
        // the right side is -y
        assert!(at(Segment::RightUpperLeg).a.y < 0.0 && at(Segment::LeftUpperLeg).a.y > 0.0);
    }

    #[test]
    fn a_segment_turns_its_children_with_it() {
        let body = BodyModel::from_height(1.75).unwrap();
        let mut q = [UnitQuaternion::identity(); Segment::COUNT];
        // the left upper arm raised forward by 90 degrees (about -y: z turns to +x)
        q[Segment::LeftUpperArm.index()] =
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2);
        q[Segment::LeftForeArm.index()] = q[Segment::LeftUpperArm.index()];
        q[Segment::LeftHand.index()] = q[Segment::LeftUpperArm.index()];
        let mut out = [SegmentCapsule::default(); Segment::COUNT];
        body.capsules_into(&Isometry3::identity(), &body.rest_root(), &q, &mut out);
        let shoulder_z = 0.818 * 1.75;
        let tip = out[Segment::LeftHand.index()].b;
        assert!((tip.z - shoulder_z).abs() < 1e-12, "arm horizontal: {tip}");
        assert!((tip.x - (0.186 + 0.146 + 0.108) * 1.75).abs() < 1e-12);
        // a placement moves the whole body
        let placed = Isometry3::translation(1.0, 0.0, -0.75);
        body.capsules_into(&placed, &body.rest_root(), &q, &mut out);
        assert!((out[Segment::LeftHand.index()].b.z - (shoulder_z - 0.75)).abs() < 1e-12);
    }

    #[test]
    fn heights_outside_people_are_refused() {
        for h in [0.0, -1.0, 3.0, f64::NAN] {
            assert!(matches!(
                BodyModel::from_height(h),
                Err(BodyError::Height(_))
            ));
        }
        for s in Segment::EVERY {
            assert!(s.parent().is_none_or(|p| p.index() < s.index()), "{s:?}");
        }
    }
}
