//! Xsens MVNX, the XML export of MVN (layout of MVNX version 4, as the MVN user manual's MVNX
//! section describes it): `<mvnx><subject frameRate segmentCount>` holding `<segments>` (23,
//! by label), `<sensors>` (the 17 instrumented segments), `<joints>` and `<frames>`. Frames of
//! type `identity`, `tpose` and `tpose-isb` hold calibration poses; each `normal` frame has
//! space-separated lists, per segment `orientation` (w x y z, segment to global) and `position`
//! (m), `velocity`, `acceleration`, `angularVelocity` (global frame, rad/s) and
//! `angularAcceleration`, `footContacts`, and per sensor `sensorFreeAcceleration` (global
//! frame, gravity removed, m/s^2), `sensorMagneticField` (sensor axes, a.u.) and
//! `sensorOrientation`. The global frame is MVN's: x forward at the reset, y left, z up, which
//! is the suit frame of [`crate::recording`].
//!
//! Reading takes the 17 instrumented segments by label (the other six are ignored), the body's
//! geometry from the identity frame (or the first frame, turned back into each parent's axes),
//! and the raw channels where the file has them, turned into segment axes: specific force
//! R^T (a_free + g up), the segment's angular rate R^T w, the field R^T R_sensor m.

use crate::body::PerSegment;
use nalgebra::{UnitQuaternion, Vector3};

use crate::body::{BodyError, BodyModel, Segment};

mod read;
mod write;
pub use read::{read_file, read_str};
pub use write::{write_file, write_string};

/// The 23 segments of MVN, in its order.
pub const MVN_SEGMENTS: [&str; 23] = [
    "Pelvis",
    "L5",
    "L3",
    "T12",
    "T8",
    "Neck",
    "Head",
    "RightShoulder",
    "RightUpperArm",
    "RightForeArm",
    "RightHand",
    "LeftShoulder",
    "LeftUpperArm",
    "LeftForeArm",
    "LeftHand",
    "RightUpperLeg",
    "RightLowerLeg",
    "RightFoot",
    "RightToe",
    "LeftUpperLeg",
    "LeftLowerLeg",
    "LeftFoot",
    "LeftToe",
];

/// Why an MVNX file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum MvnxError {
    #[error("{path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not well-formed XML at byte {position}")]
    Xml {
        path: String,
        position: u64,
        #[source]
        source: XmlCause,
    },
    #[error("{path}: no {what} (is it an MVNX export?)")]
    Missing { path: String, what: String },
    #[error("{path}: the segments {missing:?} are not in the file, which has {found:?}")]
    Segments {
        path: String,
        missing: Vec<&'static str>,
        found: Vec<String>,
    },
    #[error("{path}: frame {frame}, `{field}`: {message}")]
    Frame {
        path: String,
        frame: String,
        field: String,
        message: String,
    },
    #[error("{path}")]
    Body {
        path: String,
        #[source]
        source: BodyError,
    },
}

/// What made a file's XML unreadable. quick-xml's own errors already show their inner error in
/// their message, so they end the chain of causes here instead of repeating it.
#[derive(Debug, Clone, thiserror::Error)]
pub enum XmlCause {
    /// The XML itself, or an escape in a text or an attribute.
    #[error("{0}")]
    Parse(quick_xml::Error),
    /// An element's attributes.
    #[error("{0}")]
    Attribute(quick_xml::events::attributes::AttrError),
    /// The file ends with the elements `open` (joined by `><`) still open.
    #[error("the file ends inside <{open}> (truncated?)")]
    Truncated { open: String },
}

/// The body from one pose: each origin in its parent's axes, each chain capsule to its distal
/// segment's origin, the pelvis across the hips; hands, feet and head keep the height table's
/// shapes. The height follows from the legs (thigh + shank = 0.491 H, Drillis and Contini's
/// fractions as in [`crate::body`]).
pub fn calibration_body(
    q: &PerSegment<UnitQuaternion<f64>>,
    p: &PerSegment<Vector3<f64>>,
) -> Result<BodyModel, BodyError> {
    use Segment::*;
    let leg = |u: Segment, l: Segment, f: Segment| {
        (p[l.index()] - p[u.index()]).norm() + (p[f.index()] - p[l.index()]).norm()
    };
    let legs = 0.5
        * (leg(RightUpperLeg, RightLowerLeg, RightFoot)
            + leg(LeftUpperLeg, LeftLowerLeg, LeftFoot));
    let height = legs / (0.245 + 0.246);
    let table = BodyModel::from_height(height)?;
    let mut segments = table.segments;
    for s in Segment::EVERY {
        let i = s.index();
        let local = |v: Vector3<f64>| q[i].inverse() * v;
        let g = &mut segments[i];
        g.origin_in_parent = match s.parent() {
            Some(par) => q[par.index()].inverse() * (p[i] - p[par.index()]),
            None => p[i],
        };
        if s == Pelvis {
            g.a = local(p[RightUpperLeg.index()] - p[i]);
            g.b = local(p[LeftUpperLeg.index()] - p[i]);
        } else if let Some(d) = s.distal() {
            g.a = Vector3::zeros();
            g.b = local(p[d.index()] - p[i]);
        }
    }
    BodyModel::from_segments(height, segments)
}
