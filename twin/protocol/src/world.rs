//! The world's messages: obstacles and tracked bodies, base frame.

use serde::{Deserialize, Serialize};

use crate::cdr::{Reader, Writer};
use crate::error::DecodeError;
use crate::messages::{check_finite, read_header, write_header, BASE_FRAME};
use crate::{Message, Stamp};
use twin_types::{
    BodyCapsule, BodyCapsules, Coded, Plane, Planes, Segment, MAX_CAPSULES_PER_BODY, MAX_PERSON_ID,
    MAX_PLANES,
};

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

/// Version 4 added `measured_speed_m_s` after `next_time_s`; version 3 (recordings made before)
/// is still read, as measuring none.
impl Message for BodyCapsules {
    const TYPE: &'static str = "twin.BodyCapsules";
    const VERSION: u16 = 4;
    const OLDEST: u16 = 3;
    const ROS2_PREFIX: Option<&'static str> = None;

    fn write(&self, w: &mut Writer<'_>) {
        write_header(w, &self.stamp, BASE_FRAME);
        w.u64(self.seq);
        w.str(&self.person);
        w.f64(self.time_s);
        w.f64(self.recording_time_s);
        w.f64(self.next_time_s);
        // NaN on the wire: none measured
        w.f64(self.measured_speed_m_s.unwrap_or(f64::NAN));
        w.u32(self.capsules.len() as u32);
        for c in &self.capsules {
            w.u8(c.segment.code());
            w.f64s(&c.a);
            w.f64s(&c.b);
            w.f64(c.radius);
        }
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Self::read_version(r, Self::VERSION)
    }

    fn read_version(r: &mut Reader<'_>, version: u16) -> Result<Self, DecodeError> {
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
        let measured_speed_m_s = match version {
            3 => None,
            _ => match r.f64()? {
                v if v.is_nan() => None,
                v if v.is_finite() && v >= 0.0 => Some(v),
                v => {
                    return Err(DecodeError::OutOfRange {
                        message: Self::TYPE,
                        field: "measured_speed_m_s",
                        value: v,
                        expected: "a speed in m/s, 0 or more, or NaN (none measured)",
                    })
                }
            },
        };
        let n = r.seq_len(56)?;
        if n > MAX_CAPSULES_PER_BODY {
            return Err(DecodeError::TooMany {
                field: "capsules",
                len: n,
                max: MAX_CAPSULES_PER_BODY,
            });
        }
        let mut capsules = Vec::with_capacity(n);
        for _ in 0..n {
            let code = r.u8()?;
            let c = BodyCapsule {
                segment: Segment::from_code(code).ok_or(DecodeError::InvalidEnum {
                    field: "capsules.segment",
                    value: code,
                })?,
                a: r.f64s()?,
                b: r.f64s()?,
                radius: r.f64()?,
            };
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
            measured_speed_m_s,
            capsules,
        })
    }
}

message! {
    /// What the simulated operator does to the handle in one cycle (`operator/wrench`): their
    /// hands' force and torque (base frame, the torque about the grip) answering robot state
    /// `seq`, their hand target and the grip it pulls on. The twin's sensor reads it.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct OperatorWrench: "twin.OperatorWrench" / 1, frame BASE_FRAME;
    ros2 OPERATOR_WRENCH = "twin_msgs/msg/OperatorWrench",
        ": the simulated operator's hands on the handle, panda_link0";
    {
        /// The robot state this answers.
        seq: u64 => "# the robot state answered\n",
        /// That state's time (s).
        time_s: f64 [finite],
        force: f64s<3> [finite] => "# N, and N m about the grip\n",
        torque: f64s<3> [finite],
        /// The hand target and the grip point (base frame, m).
        target: f64s<3> [finite],
        grip: f64s<3> [finite],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recording made before the measured speed (`twin.BodyCapsules/3`) still reads, as
    /// measuring none; the current version carries the speed, and none as NaN.
    #[test]
    fn a_version_3_body_still_reads_and_version_4_carries_the_speed() {
        let body = BodyCapsules {
            seq: 4,
            stamp: Stamp::default(),
            person: "alice".into(),
            time_s: 1.0,
            recording_time_s: 2.0,
            next_time_s: f64::INFINITY,
            measured_speed_m_s: Some(0.5),
            capsules: vec![BodyCapsule {
                segment: Segment::Head,
                a: [0.1, 0.2, 0.3],
                b: [0.4, 0.5, 0.6],
                radius: 0.1,
            }],
        };
        let mut v4 = Vec::new();
        crate::encode(&body, &mut v4);
        let back: BodyCapsules =
            crate::decode(Some("application/cdr;twin.BodyCapsules/4"), &v4).unwrap();
        assert_eq!(back, body);
        // the old layout: no speed after next_time_s
        let mut v3 = Vec::new();
        let mut w = Writer::new(&mut v3);
        write_header(&mut w, &body.stamp, BASE_FRAME);
        w.u64(body.seq);
        w.str(&body.person);
        w.f64(body.time_s);
        w.f64(body.recording_time_s);
        w.f64(body.next_time_s);
        w.u32(1);
        let c = &body.capsules[0];
        w.u8(c.segment.code());
        w.f64s(&c.a);
        w.f64s(&c.b);
        w.f64(c.radius);
        let old: BodyCapsules =
            crate::decode(Some("application/cdr;twin.BodyCapsules/3"), &v3).unwrap();
        assert_eq!(
            old,
            BodyCapsules {
                measured_speed_m_s: None,
                ..body.clone()
            }
        );
        let none = BodyCapsules {
            measured_speed_m_s: None,
            ..body
        };
        let mut b = Vec::new();
        crate::encode(&none, &mut b);
        assert_eq!(crate::decode::<BodyCapsules>(None, &b).unwrap(), none);
        assert!(crate::decode::<BodyCapsules>(Some("twin.BodyCapsules/2"), &b).is_err());
    }
}
