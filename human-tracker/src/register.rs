//! Registering a capture to the room: its floor at the suit frame's z = 0 and its start over
//! the suit frame's origin. Exporters put the origin anywhere (the floor, the hips, a tracking
//! volume's corner) and BVH position channels either replace the root's offset or add to it,
//! so the floor is found from the recording itself: the feet's lowest points over the frames
//! where they stand still on something, a median so that a jump, a stumble or a glitch does
//! not move it. Pure: a recording in, the shifts out.

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::body::{Segment, SegmentCapsule};
use crate::recording::{capsules_of, SuitRecording};

/// Where the floor is.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Floor {
    /// Found from the feet (the default).
    #[default]
    Auto,
    /// As the capture has it (its z = 0 is the floor).
    Keep,
    /// At this height of the capture's frame (m, after units and up axis).
    At(f64),
}

impl Floor {
    /// `auto`, `keep` or a height in metres (the command line's form).
    pub fn parse(text: &str) -> Result<Self, String> {
        match text.trim() {
            "auto" => Ok(Floor::Auto),
            "keep" => Ok(Floor::Keep),
            t => match t.parse::<f64>() {
                Ok(z) if z.is_finite() => Ok(Floor::At(z)),
                _ => Err(format!(
                    "`{text}`: expected auto, keep or the floor's height in m"
                )),
            },
        }
    }
}

/// Where the person starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Origin {
    /// The first frame's pelvis over the placement's point (the default).
    #[default]
    Start,
    /// The capture's own origin at the placement's point.
    Keep,
}

/// How a recording's suit frame was registered, as its file says (`suit` metadata).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Registration {
    /// Height added to every position so that the feet stand on z = 0 (m; 0 when kept, or for
    /// a recording written before registration existed).
    pub floor_offset_m: f64,
    /// The first frame's pelvis in the capture's x-y (m): how far from its origin it starts.
    pub origin_offset_m: [f64; 2],
    /// A replay puts the capture's own origin, not its start, at the placement.
    pub keep_origin: bool,
}

/// Feet moving slower than this (m/s) count as standing on something.
pub const CONTACT_SPEED_M_S: f64 = 0.3;

/// The floor's height under the recording's feet (m, suit frame): the median over frames of
/// the lower foot capsule's lowest surface point while that foot stands still (or over every
/// frame when it never does); `None` without frames.
pub fn floor_height(rec: &SuitRecording) -> Option<f64> {
    let identity = Isometry3::identity();
    let mut caps = [SegmentCapsule::default(); Segment::COUNT];
    let lowest = |c: &SegmentCapsule| {
        (
            c.a.z.min(c.b.z) - c.radius,
            if c.a.z < c.b.z { c.a } else { c.b },
        )
    };
    let mut contact = Vec::with_capacity(rec.frames.len());
    let mut all = Vec::with_capacity(rec.frames.len());
    let mut prev: Option<[nalgebra::Point3<f64>; 2]> = None;
    let dt = 1.0 / rec.rate_hz.max(1e-3);
    for frame in &rec.frames {
        capsules_of(&rec.body, frame, &identity, &mut caps);
        let feet = [
            lowest(&caps[Segment::LeftFoot.index()]),
            lowest(&caps[Segment::RightFoot.index()]),
        ];
        let k = if feet[0].0 <= feet[1].0 { 0 } else { 1 };
        let z = feet[k].0;
        if !z.is_finite() {
            continue;
        }
        all.push(z);
        if let Some(p) = prev {
            if (feet[k].1 - p[k]).norm() / dt < CONTACT_SPEED_M_S {
                contact.push(z);
            }
        }
        prev = Some([feet[0].1, feet[1].1]);
    }
    // too few still frames to trust (a capture of running): every frame's lower foot
    let pool = if contact.len() * 10 >= all.len() && !contact.is_empty() {
        contact
    } else {
        all
    };
    median(pool)
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Registers `rec` as asked: every position lifted so the floor is at z = 0, and the start
/// noted (a replay places it); returns what was done (also stored in `rec.registration`).
pub fn register(rec: &mut SuitRecording, floor: Floor, origin: Origin) -> Registration {
    let shift = match floor {
        Floor::Keep => 0.0,
        Floor::At(z) => -z,
        Floor::Auto => floor_height(rec).map_or(0.0, |z| -z),
    };
    if shift != 0.0 {
        for f in &mut rec.frames {
            for p in &mut f.positions {
                p.z += shift;
            }
        }
    }
    let root = rec.frames.first().map_or([0.0; 2], |f| {
        let p = f.positions[Segment::Pelvis.index()];
        [p.x, p.y]
    });
    rec.registration = Registration {
        floor_offset_m: shift,
        origin_offset_m: root,
        keep_origin: origin == Origin::Keep,
    };
    rec.registration
}
