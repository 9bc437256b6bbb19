//! One MXTP datagram read: its header checked against its length, and its payload's items
//! checked whole (sizes, strings within the payload, finite values) before anything is read
//! from them. Zero-copy: the payload's items are read from the datagram's bytes as iterated.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::{MessageType, Refusal, HEADER_LEN, MAX_DATAGRAM};

/// The 24-byte header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    pub kind: MessageType,
    /// +1 per sample sent (the sender may skip some).
    pub sample: u32,
    /// The datagram's place in a split sample (0 for a whole one).
    pub fragment: u8,
    /// The last (or only) datagram of its sample (bit 0x80 of the datagram counter).
    pub last: bool,
    /// Items in this datagram (segments, points, joints or trackers).
    pub items: u8,
    /// MVN's clock (ms).
    pub time_ms: u32,
    pub character: u8,
    /// Zero from senders before MVN 2019.
    pub body_segments: u8,
    pub props: u8,
    pub fingers: u8,
    /// Bytes after the header; zero from senders before MVN 2018.
    pub payload_size: u16,
}

impl Header {
    /// The header of `bytes`, and the payload that follows it.
    pub fn decode(bytes: &[u8]) -> Result<(Header, &[u8]), Refusal> {
        if bytes.len() > MAX_DATAGRAM {
            return Err(Refusal::Oversized);
        }
        if bytes.len() < HEADER_LEN {
            return Err(Refusal::Short);
        }
        if &bytes[..4] != b"MXTP" {
            return Err(Refusal::Magic);
        }
        let (d1, d2) = (bytes[4], bytes[5]);
        if !(d1.is_ascii_digit() && d2.is_ascii_digit()) {
            return Err(Refusal::Type);
        }
        let u32_at =
            |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        let counter = bytes[10];
        let header = Header {
            kind: MessageType::of_code((d1 - b'0') * 10 + (d2 - b'0')),
            sample: u32_at(6),
            fragment: counter & 0x7f,
            last: counter & 0x80 != 0,
            items: bytes[11],
            time_ms: u32_at(12),
            character: bytes[16],
            body_segments: bytes[17],
            props: bytes[18],
            fingers: bytes[19],
            payload_size: u16::from_be_bytes([bytes[22], bytes[23]]),
        };
        let payload = &bytes[HEADER_LEN..];
        // a payload size of zero is an old sender's: the datagram's length says it
        if header.payload_size != 0 && usize::from(header.payload_size) != payload.len() {
            return Err(Refusal::PayloadSize);
        }
        Ok((header, payload))
    }

    /// The datagram counter byte.
    pub fn counter(&self) -> u8 {
        self.fragment | if self.last { 0x80 } else { 0 }
    }
}

/// A decoded datagram: its header and its payload, checked.
#[derive(Debug, Clone, Copy)]
pub struct Datagram<'a> {
    pub header: Header,
    pub payload: Payload<'a>,
}

impl<'a> Datagram<'a> {
    /// Reads a whole datagram (a single one, or a split sample's payloads joined, `items` the
    /// sum of theirs).
    pub fn decode(bytes: &'a [u8]) -> Result<Self, Refusal> {
        let (header, payload) = Header::decode(bytes)?;
        Ok(Datagram {
            header,
            payload: Payload::decode(header.kind, header.items, payload)?,
        })
    }
}

/// One segment of a quaternion pose (type 02): position (m) and orientation, Z-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentPose {
    pub id: i32,
    pub position: [f32; 3],
    /// w, i, j, k.
    pub quaternion: [f32; 4],
}

impl SegmentPose {
    pub const LEN: usize = 32;

    pub fn position_m(&self) -> Vector3<f64> {
        Vector3::from(self.position.map(f64::from))
    }

    pub fn orientation(&self) -> UnitQuaternion<f64> {
        let [w, i, j, k] = self.quaternion.map(f64::from);
        UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k))
    }
}

/// One segment's linear kinematics (type 21): position (m), velocity (m/s), acceleration
/// (m/s^2), global, Z-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentLinear {
    pub id: i32,
    pub position: [f32; 3],
    pub velocity: [f32; 3],
    pub acceleration: [f32; 3],
}

impl SegmentLinear {
    pub const LEN: usize = 40;
}

/// One segment's angular kinematics (type 22): orientation, angular velocity and acceleration
/// (rad/s, rad/s^2: what Xsens's own receivers take), global, Z-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentAngular {
    pub id: i32,
    pub quaternion: [f32; 4],
    pub angular_velocity: [f32; 3],
    pub angular_acceleration: [f32; 3],
}

impl SegmentAngular {
    pub const LEN: usize = 44;
}

/// One segment's T-pose origin of a scale message (type 13), global, Z-up (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleSegment<'a> {
    pub name: &'a str,
    pub origin: [f32; 3],
}

/// The payload of a datagram, by type; its items are read as iterated.
#[derive(Debug, Clone, Copy)]
pub enum Payload<'a> {
    /// 02: the items, 32 bytes each.
    QuaternionPose(Items<'a, SegmentPose>),
    /// 21, 40 bytes each.
    LinearKinematics(Items<'a, SegmentLinear>),
    /// 22, 44 bytes each.
    AngularKinematics(Items<'a, SegmentAngular>),
    /// 23: kept for diagnostics: the trackers and their item's size (44 in the text, 68 as
    /// MVN sends them).
    TrackerKinematics { trackers: usize, item_len: usize },
    /// 24: the centre of mass (m), and its velocity and acceleration where sent (36 bytes).
    CenterOfMass {
        position: [f32; 3],
        motion: Option<([f32; 3], [f32; 3])>,
    },
    /// 25: `HH:MM:SS.mmm`.
    TimeCode(&'a str),
    /// 12: the `tag:value` lines.
    MetaData(&'a str),
    /// 13: the T-pose segment origins (empty in the messages that carry the points).
    Scale(ScaleSegments<'a>),
    /// 01, 05, 03, 20, 04 and unknown types: recognised, not used (their item count).
    Unused { items: usize },
}

/// Fixed-size items of a payload, read as iterated.
#[derive(Debug, Clone, Copy)]
pub struct Items<'a, T> {
    bytes: &'a [u8],
    _t: std::marker::PhantomData<T>,
}

/// An item type of a fixed size.
pub trait Item: Sized {
    const LEN: usize;
    fn read(b: &[u8]) -> Self;
    /// Every value finite (and a quaternion not zero).
    fn valid(&self) -> bool;
}

impl<'a, T: Item + 'a> Items<'a, T> {
    fn new(bytes: &'a [u8], items: u8) -> Result<Self, Refusal> {
        if !bytes.len().is_multiple_of(T::LEN)
            || (items != 0 && usize::from(items) * T::LEN != bytes.len())
        {
            return Err(Refusal::ItemSize);
        }
        let it = Items {
            bytes,
            _t: std::marker::PhantomData,
        };
        if !it.iter().all(|x: T| x.valid()) {
            return Err(Refusal::Values);
        }
        Ok(it)
    }

    pub fn len(&self) -> usize {
        self.bytes.len() / T::LEN
    }

    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = T> + 'a {
        self.bytes.chunks_exact(T::LEN).map(T::read)
    }

    pub fn get(&self, i: usize) -> Option<T> {
        self.bytes.get(i * T::LEN..(i + 1) * T::LEN).map(T::read)
    }
}

fn f32_at(b: &[u8], i: usize) -> f32 {
    f32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

fn i32_at(b: &[u8], i: usize) -> i32 {
    i32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

fn f32s<const N: usize>(b: &[u8], at: usize) -> [f32; N] {
    std::array::from_fn(|k| f32_at(b, at + 4 * k))
}

fn finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn quaternion_ok(q: &[f32; 4]) -> bool {
    finite(q) && q.iter().map(|x| x * x).sum::<f32>() > 1e-12
}

impl Item for SegmentPose {
    const LEN: usize = 32;
    fn read(b: &[u8]) -> Self {
        SegmentPose {
            id: i32_at(b, 0),
            position: f32s(b, 4),
            quaternion: f32s(b, 16),
        }
    }
    fn valid(&self) -> bool {
        finite(&self.position) && quaternion_ok(&self.quaternion)
    }
}

impl Item for SegmentLinear {
    const LEN: usize = 40;
    fn read(b: &[u8]) -> Self {
        SegmentLinear {
            id: i32_at(b, 0),
            position: f32s(b, 4),
            velocity: f32s(b, 16),
            acceleration: f32s(b, 28),
        }
    }
    fn valid(&self) -> bool {
        finite(&self.position) && finite(&self.velocity) && finite(&self.acceleration)
    }
}

impl Item for SegmentAngular {
    const LEN: usize = 44;
    fn read(b: &[u8]) -> Self {
        SegmentAngular {
            id: i32_at(b, 0),
            quaternion: f32s(b, 4),
            angular_velocity: f32s(b, 20),
            angular_acceleration: f32s(b, 32),
        }
    }
    fn valid(&self) -> bool {
        quaternion_ok(&self.quaternion)
            && finite(&self.angular_velocity)
            && finite(&self.angular_acceleration)
    }
}

/// A length-prefixed (i32, big-endian) UTF-8 string at `at`; the string and where it ends.
fn string_at(b: &[u8], at: usize) -> Result<(&str, usize), Refusal> {
    let len = b.get(at..at + 4).ok_or(Refusal::Truncated)?;
    let len = i32::from_be_bytes([len[0], len[1], len[2], len[3]]);
    let len = usize::try_from(len).map_err(|_| Refusal::Truncated)?;
    let end = (at + 4).checked_add(len).ok_or(Refusal::Truncated)?;
    let text = b.get(at + 4..end).ok_or(Refusal::Truncated)?;
    let text = std::str::from_utf8(text).map_err(|_| Refusal::Values)?;
    Ok((text, end))
}

/// The T-pose origins of a scale message.
#[derive(Debug, Clone, Copy)]
pub struct ScaleSegments<'a> {
    bytes: &'a [u8],
    count: usize,
}

impl<'a> ScaleSegments<'a> {
    /// Checks every segment and point entry lies within the payload.
    fn new(bytes: &'a [u8]) -> Result<Self, Refusal> {
        let count = usize::try_from(i32_at(bytes.get(..4).ok_or(Refusal::Truncated)?, 0))
            .map_err(|_| Refusal::Truncated)?;
        let s = ScaleSegments { bytes, count };
        let mut at = 4;
        for _ in 0..count {
            let (_, end) = string_at(bytes, at)?;
            let origin = bytes.get(end..end + 12).ok_or(Refusal::Truncated)?;
            if !finite(&f32s::<3>(origin, 0)) {
                return Err(Refusal::Values);
            }
            at = end + 12;
        }
        // the points after the segments (their count, then each: segment, point, name, flags,
        // position); a message with the segments alone may end before the count
        if at < bytes.len() {
            let points = bytes.get(at..at + 4).ok_or(Refusal::Truncated)?;
            let points = usize::try_from(i32_at(points, 0)).map_err(|_| Refusal::Truncated)?;
            at += 4;
            for _ in 0..points {
                let (_, end) = string_at(bytes, at + 4)?;
                bytes.get(end..end + 16).ok_or(Refusal::Truncated)?;
                at = end + 16;
            }
        }
        if at != bytes.len() {
            return Err(Refusal::ItemSize);
        }
        Ok(s)
    }

    pub fn len(&self) -> usize {
        self.count
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The segments (every entry checked when the payload was decoded).
    pub fn iter(&self) -> impl Iterator<Item = ScaleSegment<'a>> + 'a {
        let (bytes, count) = (self.bytes, self.count);
        let mut at = 4;
        (0..count).map(move |_| {
            let (name, end) = string_at(bytes, at).expect("checked");
            at = end + 12;
            ScaleSegment {
                name,
                origin: f32s(bytes, end),
            }
        })
    }
}

impl<'a> Payload<'a> {
    /// The payload of a message of `kind` with `items` items (zero: unknown, an old sender).
    pub fn decode(kind: MessageType, items: u8, bytes: &'a [u8]) -> Result<Self, Refusal> {
        use MessageType::*;
        Ok(match kind {
            QuaternionPose => Payload::QuaternionPose(Items::new(bytes, items)?),
            LinearKinematics => Payload::LinearKinematics(Items::new(bytes, items)?),
            AngularKinematics => Payload::AngularKinematics(Items::new(bytes, items)?),
            TrackerKinematics => {
                // 68 bytes as MVN sends them, 44 in the text: the payload decides
                let item_len = match (items, bytes.len()) {
                    (0, n) if n.is_multiple_of(68) => 68,
                    (0, n) if n.is_multiple_of(44) => 44,
                    (k, n) if usize::from(k) * 68 == n => 68,
                    (k, n) if usize::from(k) * 44 == n => 44,
                    _ => return Err(Refusal::ItemSize),
                };
                Payload::TrackerKinematics {
                    trackers: bytes.len() / item_len,
                    item_len,
                }
            }
            CenterOfMass => match bytes.len() {
                12 | 36 => {
                    let v: [f32; 9] = std::array::from_fn(|k| {
                        if 4 * k < bytes.len() {
                            f32_at(bytes, 4 * k)
                        } else {
                            0.0
                        }
                    });
                    if !finite(&v) {
                        return Err(Refusal::Values);
                    }
                    Payload::CenterOfMass {
                        position: [v[0], v[1], v[2]],
                        motion: (bytes.len() == 36)
                            .then_some(([v[3], v[4], v[5]], [v[6], v[7], v[8]])),
                    }
                }
                _ => return Err(Refusal::ItemSize),
            },
            TimeCode => {
                // a length-prefixed string as MVN sends it; the text's bare 12 characters too
                let text = match string_at(bytes, 0) {
                    Ok((t, end)) if end == bytes.len() => t,
                    _ if bytes.len() == 12 => {
                        std::str::from_utf8(bytes).map_err(|_| Refusal::Values)?
                    }
                    _ => return Err(Refusal::Truncated),
                };
                Payload::TimeCode(text)
            }
            MetaData => {
                let (text, end) = string_at(bytes, 0)?;
                if end != bytes.len() {
                    return Err(Refusal::ItemSize);
                }
                Payload::MetaData(text)
            }
            Scale => Payload::Scale(ScaleSegments::new(bytes)?),
            EulerPose | UnityPose | PointPositions | JointAngles | Tecnomatix | Other(_) => {
                let len = match kind {
                    EulerPose => 28,
                    UnityPose => 32,
                    PointPositions => 16,
                    JointAngles => 20,
                    _ => 0,
                };
                Payload::Unused {
                    items: bytes.len().checked_div(len).unwrap_or(usize::from(items)),
                }
            }
        })
    }
}

/// The value of the `tag:` line of a meta-data text, if it has one.
pub fn meta_value<'a>(text: &'a str, tag: &str) -> Option<&'a str> {
    text.lines().find_map(|l| {
        let (t, v) = l.split_once(':')?;
        (t.trim() == tag).then(|| v.trim())
    })
}
