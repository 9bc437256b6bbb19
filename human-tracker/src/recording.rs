//! A suit recording in memory: per frame the time, each of the 17 segments' orientation and
//! position in the suit frame (x forward, y left, z up, metres; positions as Xsens MVNX exports
//! them, or from the body model's chain when a source has orientations only), the body's
//! geometry, and which segments were derived rather than measured.

use crate::body::PerSegment;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::body::{BodyModel, Segment, SegmentCapsule};
use crate::imu::ImuSample;

/// One frame of the suit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SuitFrame {
    /// Seconds from the recording's start.
    pub time_s: f64,
    /// Each segment's orientation in the suit frame (identity: the calibration pose).
    pub orientations: PerSegment<UnitQuaternion<f64>>,
    /// Each segment's origin in the suit frame (m); `positions[0]` is the root (pelvis).
    pub positions: PerSegment<Vector3<f64>>,
}

impl SuitFrame {
    /// A frame from orientations and the root position alone, the other segments' origins
    /// following the body model's chain (what a suit without positions gives).
    pub fn from_orientations(
        body: &BodyModel,
        time_s: f64,
        root: Vector3<f64>,
        orientations: PerSegment<UnitQuaternion<f64>>,
    ) -> Self {
        let mut positions = [Vector3::zeros(); Segment::COUNT];
        for (i, g) in body.segments.iter().enumerate() {
            positions[i] = match g.segment.parent() {
                None => root,
                Some(p) => positions[p.index()] + orientations[p.index()] * g.origin_in_parent,
            };
        }
        SuitFrame {
            time_s,
            orientations,
            positions,
        }
    }
}

/// A recording of one person in a suit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SuitRecording {
    /// Frames per second.
    pub rate_hz: f64,
    /// The person's segment geometry (from the source's skeleton, or from height).
    pub body: BodyModel,
    pub frames: Vec<SuitFrame>,
    /// Segments the source lacked, which follow their parent segment.
    pub derived: Vec<Segment>,
    /// The 17 sensors' raw readings per frame, where the recording has them.
    pub raw: Option<Vec<PerSegment<ImuSample>>>,
    /// Where the recording came from (file and format).
    pub source: String,
    /// How its suit frame was registered to the floor and the start.
    #[serde(default)]
    pub registration: crate::register::Registration,
}

impl SuitRecording {
    /// Duration (s) from the first frame to the last.
    pub fn duration_s(&self) -> f64 {
        match (self.frames.first(), self.frames.last()) {
            (Some(a), Some(b)) => b.time_s - a.time_s,
            _ => 0.0,
        }
    }

    /// The capsules of frame `frame` in the world, the suit frame placed by `placement` (for
    /// the robot: its base frame). Allocation-free.
    pub fn capsules_into(
        &self,
        frame: usize,
        placement: &Isometry3<f64>,
        out: &mut PerSegment<SegmentCapsule>,
    ) {
        capsules_of(&self.body, &self.frames[frame], placement, out);
    }
}

/// The capsules of one frame (see [`SuitRecording::capsules_into`]).
pub fn capsules_of(
    body: &BodyModel,
    frame: &SuitFrame,
    placement: &Isometry3<f64>,
    out: &mut PerSegment<SegmentCapsule>,
) {
    for s in Segment::EVERY {
        let i = s.index();
        let g = &body.segments[i];
        let (p, r) = (&frame.positions[i], &frame.orientations[i]);
        out[i] = SegmentCapsule {
            segment: s,
            a: placement * Point3::from(p + r * g.a),
            b: placement * Point3::from(p + r * g.b),
            radius: g.radius,
        };
    }
}
