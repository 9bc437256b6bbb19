//! MXTP datagrams written as MVN writes them (the layouts of [`super::decode`], big-endian),
//! into a reused buffer: what `human-tracker stream` sends, so that any MVN client reads it.

use crate::body::PerSegment;
use nalgebra::{UnitQuaternion, Vector3};

use super::decode::{SegmentAngular, SegmentLinear, SegmentPose};
use super::{mvn_id, MessageType, BODY_SEGMENTS, HEADER_LEN};
use crate::body::{BodyModel, Segment};
use crate::recording::SuitFrame;

/// What a header says beside its type, payload size and items (which the writers fill).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stamp {
    pub sample: u32,
    pub time_ms: u32,
    pub character: u8,
    /// The header's segment counts (23, 0, 0 for a body; a sender before MVN 2019 leaves
    /// them 0).
    pub body_segments: u8,
    pub props: u8,
    pub fingers: u8,
}

impl Stamp {
    /// A body's sample of character `character`.
    pub fn body(sample: u32, time_ms: u32, character: u8) -> Self {
        Stamp {
            sample,
            time_ms,
            character,
            body_segments: 23,
            props: 0,
            fingers: 0,
        }
    }
}

/// Starts a message of `kind` in `buf` (cleared): the header with room for the payload size.
fn begin(buf: &mut Vec<u8>, kind: MessageType, s: &Stamp, items: u8) {
    buf.clear();
    buf.extend_from_slice(b"MXTP");
    let code = kind.code();
    buf.extend_from_slice(&[b'0' + code / 10, b'0' + code % 10]);
    buf.extend_from_slice(&s.sample.to_be_bytes());
    buf.push(0x80);
    buf.push(items);
    buf.extend_from_slice(&s.time_ms.to_be_bytes());
    buf.extend_from_slice(&[s.character, s.body_segments, s.props, s.fingers, 0, 0]);
    buf.extend_from_slice(&[0, 0]);
    debug_assert_eq!(buf.len(), HEADER_LEN);
}

/// Writes the payload's size into the header (a payload over 65535 bytes is no datagram).
fn end(buf: &mut [u8]) {
    let size = u16::try_from(buf.len() - HEADER_LEN).expect("a payload within a datagram");
    buf[22..24].copy_from_slice(&size.to_be_bytes());
}

fn f32s(buf: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        buf.extend_from_slice(&x.to_be_bytes());
    }
}

fn string(buf: &mut Vec<u8>, s: &str) {
    buf.extend_from_slice(&(s.len() as i32).to_be_bytes());
    buf.extend_from_slice(s.as_bytes());
}

/// Type 02.
pub fn quaternion_pose(buf: &mut Vec<u8>, s: &Stamp, segments: &[SegmentPose]) {
    begin(buf, MessageType::QuaternionPose, s, items(segments.len()));
    for g in segments {
        buf.extend_from_slice(&g.id.to_be_bytes());
        f32s(buf, &g.position);
        f32s(buf, &g.quaternion);
    }
    end(buf);
}

/// Type 21.
pub fn linear_kinematics(buf: &mut Vec<u8>, s: &Stamp, segments: &[SegmentLinear]) {
    begin(buf, MessageType::LinearKinematics, s, items(segments.len()));
    for g in segments {
        buf.extend_from_slice(&g.id.to_be_bytes());
        f32s(buf, &g.position);
        f32s(buf, &g.velocity);
        f32s(buf, &g.acceleration);
    }
    end(buf);
}

/// Type 22.
pub fn angular_kinematics(buf: &mut Vec<u8>, s: &Stamp, segments: &[SegmentAngular]) {
    begin(
        buf,
        MessageType::AngularKinematics,
        s,
        items(segments.len()),
    );
    for g in segments {
        buf.extend_from_slice(&g.id.to_be_bytes());
        f32s(buf, &g.quaternion);
        f32s(buf, &g.angular_velocity);
        f32s(buf, &g.angular_acceleration);
    }
    end(buf);
}

/// Type 23 with MVN's 68-byte items: per tracker its segment's id, the sensor's orientation,
/// free acceleration, local acceleration, angular velocity and magnetic field.
pub fn tracker_kinematics(buf: &mut Vec<u8>, s: &Stamp, trackers: &[(i32, [f32; 4], [f32; 12])]) {
    begin(
        buf,
        MessageType::TrackerKinematics,
        s,
        items(trackers.len()),
    );
    for (id, q, rest) in trackers {
        buf.extend_from_slice(&id.to_be_bytes());
        f32s(buf, q);
        f32s(buf, rest);
    }
    end(buf);
}

/// Type 24, with velocity and acceleration (36 bytes, as MVN sends it).
pub fn center_of_mass(buf: &mut Vec<u8>, s: &Stamp, p: [f32; 3], v: [f32; 3], a: [f32; 3]) {
    begin(buf, MessageType::CenterOfMass, s, 1);
    f32s(buf, &p);
    f32s(buf, &v);
    f32s(buf, &a);
    end(buf);
}

/// Type 25: `HH:MM:SS.mmm` of `time_ms`, its length before it.
pub fn time_code(buf: &mut Vec<u8>, s: &Stamp) {
    begin(buf, MessageType::TimeCode, s, 1);
    let t = s.time_ms;
    let code = format!(
        "{:02}:{:02}:{:02}.{:03}",
        t / 3_600_000 % 100,
        t / 60_000 % 60,
        t / 1000 % 60,
        t % 1000
    );
    string(buf, &code);
    end(buf);
}

/// Type 12: the character's name as a `name:` line.
pub fn meta_data(buf: &mut Vec<u8>, s: &Stamp, name: &str) {
    begin(buf, MessageType::MetaData, s, 1);
    string(buf, &format!("name:{name}\n"));
    end(buf);
}

/// Type 13: the segments' T-pose origins (the points, none here, after them).
pub fn scale(buf: &mut Vec<u8>, s: &Stamp, segments: &[(&str, [f32; 3])]) {
    begin(buf, MessageType::Scale, s, items(segments.len()));
    buf.extend_from_slice(&(segments.len() as i32).to_be_bytes());
    for (name, origin) in segments {
        string(buf, name);
        f32s(buf, origin);
    }
    buf.extend_from_slice(&0i32.to_be_bytes());
    end(buf);
}

fn items(n: usize) -> u8 {
    u8::try_from(n).unwrap_or(u8::MAX)
}

fn f32v(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn f32q(q: &UnitQuaternion<f64>) -> [f32; 4] {
    [q.w as f32, q.i as f32, q.j as f32, q.k as f32]
}

/// The poses of MVN's 23 body segments from a frame of the tracker's 17: the 17 as they are;
/// the segments the suit's 17 lack (L5, L3 and T12 between the pelvis and T8, the neck between
/// T8 and the head, the toes at the end of each foot's capsule) interpolated between their
/// neighbours, so that an MVN client sees a whole body.
pub fn body_segments(body: &BodyModel, frame: &SuitFrame) -> [SegmentPose; 23] {
    let at = |s: Segment| (frame.positions[s.index()], frame.orientations[s.index()]);
    let between = |a: Segment, b: Segment, f: f64| {
        let ((pa, qa), (pb, qb)) = (at(a), at(b));
        (pa + (pb - pa) * f, qa.slerp(&qb, f))
    };
    let toe = |foot: Segment| {
        let (p, q) = at(foot);
        (p + q * body.segments[foot.index()].b, q)
    };
    std::array::from_fn(|i| {
        let (p, q) = match BODY_SEGMENTS[i] {
            "L5" => between(Segment::Pelvis, Segment::T8, 0.25),
            "L3" => between(Segment::Pelvis, Segment::T8, 0.5),
            "T12" => between(Segment::Pelvis, Segment::T8, 0.75),
            "Neck" => between(Segment::T8, Segment::Head, 0.5),
            "RightToe" => toe(Segment::RightFoot),
            "LeftToe" => toe(Segment::LeftFoot),
            name => at(Segment::EVERY
                .into_iter()
                .find(|s| s.mvn_name() == name)
                .expect("every other body segment is one of the 17")),
        };
        SegmentPose {
            id: i as i32 + 1,
            position: f32v(&p),
            quaternion: f32q(&q),
        }
    })
}

/// The T-pose origins of the 17 of `body` (every orientation identity: MVN's null pose), by
/// MVN name, for a scale message.
pub fn t_pose_origins(body: &BodyModel) -> PerSegment<(&'static str, [f32; 3])> {
    let mut p = [Vector3::zeros(); Segment::COUNT];
    for s in Segment::EVERY {
        let g = &body.segments[s.index()];
        p[s.index()] = match s.parent() {
            None => g.origin_in_parent,
            Some(parent) => p[parent.index()] + g.origin_in_parent,
        };
    }
    std::array::from_fn(|i| (Segment::EVERY[i].mvn_name(), f32v(&p[i])))
}

/// The ids the tracker's 17 have in MVN, in the tracker's order.
pub fn ids17() -> PerSegment<i32> {
    std::array::from_fn(|i| i32::from(mvn_id(Segment::EVERY[i])))
}
