//! Xsens MVN's real-time network stream (MVN Analyze/Animate's "Network Streamer", the MXTP
//! datagrams of Xsens document MV0305P, *MVN real-time network streaming protocol
//! specification*, Rev N), pure: datagrams decoded and encoded, split samples reassembled, and
//! a stream's characters turned into the tracker's suit frames ([`source::MvnSource`]).
//!
//! Where what MVN sends differs from the specification's text, this follows what it sends (each
//! point with the open receiver it was checked against, in `docs/mvn-stream.md`):
//! - tracker kinematics (type 23) items are 68 bytes (orientation, free acceleration, local
//!   acceleration, gyroscope, magnetic field), not the text's 44: the item size is taken from
//!   the payload, 44 or 68;
//! - the time code (25) is a string with its 4-byte length before its 12 characters, 16 bytes;
//! - the centre of mass (24) carries position, velocity and acceleration, 36 bytes, not 12;
//! - Euler pose (01) positions are in centimetres, quaternion pose (02) positions in metres;
//! - senders before MVN 2019 leave the header's segment counts zero, before MVN 2018 its
//!   payload size too;
//! - a tracked object (a prop) arrives as a one-segment pose datagram of its own character:
//!   it is never taken for a body;
//! - MVN sends large samples whole (a 2040-byte glove pose); split samples (datagram counters
//!   0x00, 0x01, ..., 0x80 | n) are reassembled, or dropped whole when a fragment is missing.
//!
//! Integers and floats are big-endian; segment ids are 1-based, the 23 body segments first,
//! then the props (24-27), then 40 finger segments when gloves are worn.

pub mod decode;
pub mod encode;
pub mod framing;
pub mod reassemble;
pub mod source;
pub mod stream;

pub use decode::{Datagram, Header, Payload, SegmentPose};
pub use reassemble::Reassembler;
pub use source::{LiveCounters, LiveFrame, LiveSource, MvnSource, SourceConfig};

use crate::body::Segment;

/// MVN's default streaming port ("9=X, M=6, E=3").
pub const DEFAULT_PORT: u16 = 9763;
/// The header's length (bytes).
pub const HEADER_LEN: usize = 24;
/// The largest datagram accepted (a UDP payload's limit).
pub const MAX_DATAGRAM: usize = 65_535;
/// The segments of MVN's body model, in id order (id = index + 1).
pub const BODY_SEGMENTS: [&str; 23] = [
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

/// MVN's 1-based segment id of one of the tracker's 17 segments (they share MVN's names).
pub fn mvn_id(s: Segment) -> u8 {
    let name = s.mvn_name();
    let i = BODY_SEGMENTS
        .iter()
        .position(|n| *n == name)
        .expect("the 17 segments are MVN body segments");
    (i + 1) as u8
}

/// The tracker's segment of an MVN segment id, if it is one of the 17.
pub fn segment_of(id: i32) -> Option<Segment> {
    let name = BODY_SEGMENTS.get(usize::try_from(id).ok()?.checked_sub(1)?)?;
    Segment::EVERY.into_iter().find(|s| s.mvn_name() == *name)
}

/// A message's type: the header's two ASCII digits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MessageType {
    /// 01: pose as positions (cm) and Euler angles, Y-up (MotionBuilder, Maya).
    EulerPose,
    /// 02: pose as positions (m) and quaternions, Z-up: what the body is built from.
    QuaternionPose,
    /// 03: virtual marker positions.
    PointPositions,
    /// 04: Siemens Tecnomatix (deprecated "MotionGrid" in the text).
    Tecnomatix,
    /// 05: Unity3D pose (Y-up, left-handed, local rotations).
    UnityPose,
    /// 12: meta data (the character's name).
    MetaData,
    /// 13: scale information (the T-pose segment origins and points).
    Scale,
    /// 20: joint angles.
    JointAngles,
    /// 21: linear segment kinematics (position, velocity, acceleration).
    LinearKinematics,
    /// 22: angular segment kinematics (orientation, angular velocity and acceleration).
    AngularKinematics,
    /// 23: motion tracker kinematics (the sensors' own readings).
    TrackerKinematics,
    /// 24: centre of mass.
    CenterOfMass,
    /// 25: time code.
    TimeCode,
    /// Any other two digits (kept, counted, skipped).
    Other(u8),
}

impl MessageType {
    /// The type of the header's two digits `"NN"`.
    pub fn of_code(code: u8) -> Self {
        use MessageType::*;
        match code {
            1 => EulerPose,
            2 => QuaternionPose,
            3 => PointPositions,
            4 => Tecnomatix,
            5 => UnityPose,
            12 => MetaData,
            13 => Scale,
            20 => JointAngles,
            21 => LinearKinematics,
            22 => AngularKinematics,
            23 => TrackerKinematics,
            24 => CenterOfMass,
            25 => TimeCode,
            n => Other(n),
        }
    }

    /// The two digits' number.
    pub fn code(self) -> u8 {
        use MessageType::*;
        match self {
            EulerPose => 1,
            QuaternionPose => 2,
            PointPositions => 3,
            Tecnomatix => 4,
            UnityPose => 5,
            MetaData => 12,
            Scale => 13,
            JointAngles => 20,
            LinearKinematics => 21,
            AngularKinematics => 22,
            TrackerKinematics => 23,
            CenterOfMass => 24,
            TimeCode => 25,
            Other(n) => n,
        }
    }

    /// The name MVN's Network Streamer gives the data (what a user enables there).
    pub fn label(self) -> &'static str {
        use MessageType::*;
        match self {
            EulerPose => "Position + Orientation (Euler)",
            QuaternionPose => "Position + Orientation (Quaternion)",
            PointPositions => "Position (Selected Points/Markers)",
            Tecnomatix => "Siemens Tecnomatix",
            UnityPose => "Unity3D",
            MetaData => "Meta data",
            Scale => "Scaling information",
            JointAngles => "Joint Angles",
            LinearKinematics => "Linear Segment Kinematics",
            AngularKinematics => "Angular Segment Kinematics",
            TrackerKinematics => "Motion Tracker Kinematics",
            CenterOfMass => "Center of Mass",
            TimeCode => "Time Code",
            Other(_) => "an unknown type",
        }
    }
}

/// Why a datagram was refused (counted per reason; never a panic, never half applied).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, thiserror::Error)]
pub enum Refusal {
    #[error("shorter than the 24-byte header")]
    Short,
    #[error("longer than the largest datagram (64 KiB)")]
    Oversized,
    #[error("no MXTP magic")]
    Magic,
    #[error("the message type is not two digits")]
    Type,
    #[error("the payload size does not match the bytes that follow the header")]
    PayloadSize,
    #[error("the payload is not a whole number of the type's items")]
    ItemSize,
    #[error("a string or a list runs past the payload")]
    Truncated,
    #[error("a value is not finite, or a quaternion is zero")]
    Values,
    #[error("a split sample's fragment is missing or out of place")]
    Fragment,
}

impl Refusal {
    /// Every reason, in the order counters list them.
    pub const ALL: [Refusal; 9] = [
        Refusal::Short,
        Refusal::Oversized,
        Refusal::Magic,
        Refusal::Type,
        Refusal::PayloadSize,
        Refusal::ItemSize,
        Refusal::Truncated,
        Refusal::Values,
        Refusal::Fragment,
    ];

    /// A snake-case name for counters and reports.
    pub fn name(self) -> &'static str {
        match self {
            Refusal::Short => "short",
            Refusal::Oversized => "oversized",
            Refusal::Magic => "magic",
            Refusal::Type => "type",
            Refusal::PayloadSize => "payload_size",
            Refusal::ItemSize => "item_size",
            Refusal::Truncated => "truncated",
            Refusal::Values => "values",
            Refusal::Fragment => "fragment",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_17_segments_have_their_mvn_ids() {
        assert_eq!(mvn_id(Segment::Pelvis), 1);
        assert_eq!(mvn_id(Segment::T8), 5);
        assert_eq!(mvn_id(Segment::Head), 7);
        assert_eq!(mvn_id(Segment::LeftFoot), 22);
        for s in Segment::EVERY {
            assert_eq!(segment_of(i32::from(mvn_id(s))), Some(s));
        }
        assert_eq!(segment_of(2), None, "L5 is none of the 17");
        assert_eq!(segment_of(0), None);
        assert_eq!(segment_of(24), None);
        assert_eq!(segment_of(-1), None);
    }

    #[test]
    fn types_round_trip_their_codes() {
        for code in 0..100 {
            assert_eq!(MessageType::of_code(code).code(), code);
        }
    }
}
