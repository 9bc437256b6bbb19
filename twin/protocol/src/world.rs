//! The world's messages: obstacles and tracked bodies, base frame.

use arrayvec::ArrayVec;
use serde::{Deserialize, Serialize};

use crate::cdr::{Reader, Writer};
use crate::error::DecodeError;
use crate::messages::{check_finite, read_header, write_header, BASE_FRAME};
use crate::{Message, Stamp};

/// A plane `normal . x = offset` in the base frame; the free side is `normal . x > offset`.
/// The one form of a plane: the scenario's obstacle, the wire message, the cost and the report
/// all use it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// Unit normal, pointing to the free side.
    pub normal: [f64; 3],
    /// m.
    pub offset: f64,
}

impl Plane {
    /// Signed distance of point `p` (m): positive on the free side.
    #[inline]
    pub fn distance(&self, p: &[f64; 3]) -> f64 {
        self.normal[0] * p[0] + self.normal[1] * p[1] + self.normal[2] * p[2] - self.offset
    }
}

/// Planes a world holds at most: fixed so that a cycle allocates nothing.
pub const MAX_PLANES: usize = 8;

/// The planes of one cycle, without allocation.
pub type Planes = ArrayVec<Plane, MAX_PLANES>;

/// The obstacles of the simulated world at one cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obstacles {
    /// The robot state cycle these belong to.
    pub seq: u64,
    pub stamp: Stamp,
    pub time_s: f64,
    pub planes: Planes,
}

impl Message for Obstacles {
    const TYPE: &'static str = "twin.Obstacles";
    const VERSION: u16 = 1;
    const ROS2_PREFIX: Option<&'static str> = None;

    fn write(&self, w: &mut Writer<'_>) {
        write_header(w, &self.stamp, BASE_FRAME);
        w.u64(self.seq);
        w.f64(self.time_s);
        w.u32(self.planes.len() as u32);
        for p in &self.planes {
            w.f64s(&p.normal);
            w.f64(p.offset);
        }
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let stamp = read_header(r)?;
        let seq = r.u64()?;
        let time_s = r.f64()?;
        let n = r.seq_len(32)?;
        if n > MAX_PLANES {
            return Err(DecodeError::TooMany {
                field: "planes",
                len: n,
                max: MAX_PLANES,
            });
        }
        let mut planes = Planes::new();
        for _ in 0..n {
            let p = Plane {
                normal: r.f64s()?,
                offset: r.f64()?,
            };
            check_finite(Self::TYPE, "planes.normal", &p.normal)?;
            check_finite(Self::TYPE, "planes.offset", &[p.offset])?;
            planes.push(p);
        }
        Ok(Obstacles {
            seq,
            stamp,
            time_s,
            planes,
        })
    }
}

/// The body segments a tracked person's capsules name, in the suit's order (Xsens MVN's names
/// of the 17 instrumented segments); [`Capsule::segment`] indexes this list.
pub const SEGMENT_NAMES: [&str; 17] = [
    "Pelvis",
    "T8",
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
    "LeftUpperLeg",
    "LeftLowerLeg",
    "LeftFoot",
];

/// Capsules one body message may carry (17 segments, room for split torsos and props).
pub const MAX_BODY_CAPSULES: usize = 64;

/// Longest person id (a key-expression chunk).
pub const MAX_PERSON_ID: usize = 64;

/// One capsule of the tracked human body: the segment `a`-`b` (base frame, m) swept by a
/// sphere of `radius`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Capsule {
    /// Body segment: an index into [`SEGMENT_NAMES`].
    pub segment: u8,
    pub a: [f64; 3],
    pub b: [f64; 3],
    pub radius: f64,
}

impl Capsule {
    /// The segment's name (`"RightForeArm"`, ...).
    pub fn segment_name(&self) -> &'static str {
        SEGMENT_NAMES
            .get(self.segment as usize)
            .copied()
            .unwrap_or("?")
    }
}

/// One tracked person's body as capsules in the base frame, for the distance cost (published
/// by the human tracker on `human/capsules/<person>`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyCapsules {
    /// Frames this person's tracker has published before this one.
    pub seq: u64,
    /// Wall clock when the frame was measured (for ages across machines).
    pub stamp: Stamp,
    /// Who: the tracker's person id (a key-expression chunk).
    pub person: String,
    /// When the frame was measured, on the twin's clock (the robot state's `time_s`) when the
    /// tracker follows the twin, else seconds since the tracker started.
    pub time_s: f64,
    /// Position in the source recording (s).
    pub recording_time_s: f64,
    /// When this person's next frame is due on the clock of `time_s` (s; infinite when no
    /// frame follows): in lockstep a controller at a time `t` with
    /// [`BodyCapsules::superseded_at`] `(t)` knows a newer frame belongs to its cycle and
    /// waits for it, so every layout sees the same frame at the same cycle.
    pub next_time_s: f64,
    /// Empty when the tracker says the person has left the cell (they are then no longer
    /// avoided); a tracker that merely stops leaves its last body in place.
    pub capsules: Vec<Capsule>,
}

/// Slack of the frame-due comparison (s): a frame due at `r` is taken from `r - DUE_SLACK_S` on,
/// so that a clock that lands on the frame's time within rounding takes it.
pub const DUE_SLACK_S: f64 = 1e-9;

impl BodyCapsules {
    /// Whether a newer frame of this person is due at time `t` (the clock of `time_s`): the one
    /// comparison the tracker's replay and every controller make, so they agree to the bit.
    #[inline]
    pub fn superseded_at(&self, t: f64) -> bool {
        due_at(t, self.next_time_s)
    }

    /// Whether the tracker said the person has left (no capsules).
    pub fn left(&self) -> bool {
        self.capsules.is_empty()
    }
}

/// Whether a frame due at `due_time` is due at time `t`: `t + DUE_SLACK_S >= due_time`.
#[inline]
pub fn due_at(t: f64, due_time: f64) -> bool {
    t + DUE_SLACK_S >= due_time
}

impl Message for BodyCapsules {
    const TYPE: &'static str = "twin.BodyCapsules";
    const VERSION: u16 = 3;
    const ROS2_PREFIX: Option<&'static str> = None;

    fn write(&self, w: &mut Writer<'_>) {
        write_header(w, &self.stamp, BASE_FRAME);
        w.u64(self.seq);
        w.str(&self.person);
        w.f64(self.time_s);
        w.f64(self.recording_time_s);
        w.f64(self.next_time_s);
        w.u32(self.capsules.len() as u32);
        for c in &self.capsules {
            w.u8(c.segment);
            w.f64s(&c.a);
            w.f64s(&c.b);
            w.f64(c.radius);
        }
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let stamp = read_header(r)?;
        let seq = r.u64()?;
        let person = r.str()?.to_string();
        if person.is_empty() || person.len() > MAX_PERSON_ID {
            return Err(DecodeError::TooMany {
                field: "person",
                len: person.len(),
                max: MAX_PERSON_ID,
            });
        }
        let time_s = r.f64()?;
        let recording_time_s = r.f64()?;
        check_finite(Self::TYPE, "time_s", &[time_s, recording_time_s])?;
        let next_time_s = r.f64()?;
        if next_time_s.is_nan() || next_time_s < time_s {
            return Err(DecodeError::OutOfRange {
                message: Self::TYPE,
                field: "next_time_s",
                value: next_time_s,
                expected: "a number not before time_s, or inf",
            });
        }
        let n = r.seq_len(56)?;
        if n > MAX_BODY_CAPSULES {
            return Err(DecodeError::TooMany {
                field: "capsules",
                len: n,
                max: MAX_BODY_CAPSULES,
            });
        }
        let mut capsules = Vec::with_capacity(n);
        for _ in 0..n {
            let c = Capsule {
                segment: r.u8()?,
                a: r.f64s()?,
                b: r.f64s()?,
                radius: r.f64()?,
            };
            if c.segment as usize >= SEGMENT_NAMES.len() {
                return Err(DecodeError::InvalidEnum {
                    field: "capsules.segment",
                    value: c.segment,
                });
            }
            check_finite(Self::TYPE, "capsules.a", &c.a)?;
            check_finite(Self::TYPE, "capsules.b", &c.b)?;
            if !(c.radius.is_finite() && c.radius >= 0.0) {
                return Err(DecodeError::NonFinite {
                    message: Self::TYPE,
                    field: "capsules.radius",
                });
            }
            capsules.push(c);
        }
        Ok(BodyCapsules {
            seq,
            stamp,
            person,
            time_s,
            recording_time_s,
            next_time_s,
            capsules,
        })
    }
}

/// What the simulated operator does to the handle in one cycle (`operator/wrench`): their
/// hands' force and torque (base frame, the torque about the grip) answering robot state
/// `seq`, their hand target and the grip it pulls on. The twin's sensor reads it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatorWrench {
    /// The robot state this answers.
    pub seq: u64,
    pub stamp: Stamp,
    /// That state's time (s).
    pub time_s: f64,
    pub force: [f64; 3],
    pub torque: [f64; 3],
    /// The hand target and the grip point (base frame, m).
    pub target: [f64; 3],
    pub grip: [f64; 3],
}

impl Message for OperatorWrench {
    const TYPE: &'static str = "twin.OperatorWrench";
    const VERSION: u16 = 1;
    const ROS2_PREFIX: Option<&'static str> = None;

    fn write(&self, w: &mut Writer<'_>) {
        write_header(w, &self.stamp, BASE_FRAME);
        w.u64(self.seq);
        w.f64(self.time_s);
        w.f64s(&self.force);
        w.f64s(&self.torque);
        w.f64s(&self.target);
        w.f64s(&self.grip);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let m = OperatorWrench {
            stamp: read_header(r)?,
            seq: r.u64()?,
            time_s: r.f64()?,
            force: r.f64s()?,
            torque: r.f64s()?,
            target: r.f64s()?,
            grip: r.f64s()?,
        };
        check_finite(Self::TYPE, "time_s", &[m.time_s])?;
        check_finite(Self::TYPE, "force", &m.force)?;
        check_finite(Self::TYPE, "torque", &m.torque)?;
        check_finite(Self::TYPE, "target", &m.target)?;
        check_finite(Self::TYPE, "grip", &m.grip)?;
        Ok(m)
    }
}
