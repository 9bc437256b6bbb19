//! A live source of people: datagrams in, people frames out ([`LiveSource`]), and MVN's stream
//! as one ([`MvnSource`]): one tracked person per character, its body sized from the suit's
//! own calibration (the scale message) or a height, placed in the robot's frame, every datagram
//! counted by what became of it. Pure: the node hands it what its socket received.

use crate::body::PerSegment;
use nalgebra::Isometry3;

use super::decode::{meta_value, Datagram, Header, Payload};
use super::reassemble::{Assembled, Reassembler};
use super::{segment_of, MessageType, Refusal};
use crate::body::{BodyModel, Segment, SegmentCapsule};
use crate::recording::{capsules_of, SuitFrame};

/// A live system's frames (Xsens MVN here; OptiTrack NatNet, Rokoko's stream or a BVH
/// broadcast would be others): each datagram as it arrived, the frames it completes.
pub trait LiveSource {
    /// One datagram received at `received_s` (the receiver's clock, s); the people frames it
    /// completes are pushed onto `out`.
    fn datagram(&mut self, bytes: &[u8], received_s: f64, out: &mut Vec<LiveFrame>);
    /// What became of every datagram so far.
    fn counters(&self) -> &LiveCounters;
}

/// One person's frame as the live system measured it, in the robot's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveFrame {
    /// The person: MVN's character id.
    pub character: u8,
    /// The sender's sample counter and clock (ms).
    pub sample: u32,
    pub time_ms: u32,
    /// When the datagram that completed it arrived (the receiver's clock, s).
    pub received_s: f64,
    pub capsules: PerSegment<SegmentCapsule>,
    /// The fastest capsule end point's speed from the suit's own linear and angular segment
    /// kinematics of the same sample (or the one before), `v + w x r` of each end (m/s); `None`
    /// without both (a speed from origins alone would miss a limb's turning).
    pub measured_speed_m_s: Option<f64>,
}

/// What a source did with its datagrams.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LiveCounters {
    pub datagrams: u64,
    /// Body samples turned into frames.
    pub samples_applied: u64,
    /// Holes in a character's sample counter (which a sender may also skip on purpose).
    pub samples_lost: u64,
    /// A sample older than the newest applied (never published after it) or one already seen.
    pub out_of_order: u64,
    pub duplicates: u64,
    /// A character's counter that went far back: a restarted sender, followed from there.
    pub restarts: u64,
    /// Datagrams refused, by [`Refusal`] (in [`Refusal::ALL`]'s order).
    pub refused: [u64; 9],
    /// Split samples dropped whole (a fragment missing or out of place).
    pub incomplete: u64,
    /// Datagrams of characters not followed (`--characters`).
    pub foreign_characters: u64,
    /// Datagrams of characters beyond the people capacity.
    pub over_capacity: u64,
    /// Pose datagrams of fewer segments than a body: props and tracked objects.
    pub props_ignored: u64,
    /// Scale messages whose segments do not make a body (named in [`MvnSource::scale_error`]).
    pub scales_refused: u64,
    /// Datagrams by message type code (0-99).
    pub by_type: Vec<u64>,
}

impl LiveCounters {
    fn refuse(&mut self, r: Refusal) {
        let i = Refusal::ALL
            .iter()
            .position(|x| *x == r)
            .expect("every reason");
        self.refused[i] += 1;
    }

    /// Datagrams refused, every reason.
    pub fn refused_total(&self) -> u64 {
        self.refused.iter().sum()
    }

    /// Datagrams of type `kind`.
    pub fn of_type(&self, kind: MessageType) -> u64 {
        self.by_type
            .get(usize::from(kind.code()))
            .copied()
            .unwrap_or(0)
    }
}

/// How far back a character's sample counter may go before it is a restart, not reordering.
pub const REORDER_WINDOW: u32 = 64;

/// What the MVN source follows.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceConfig {
    /// The characters followed (`None`: every one, up to `capacity`).
    pub characters: Option<Vec<u8>>,
    /// The most people followed at once.
    pub capacity: usize,
    /// The suit frame in the robot's base frame.
    pub placement: Isometry3<f64>,
    /// Each person's first body's floor point under the pelvis goes to the placement's origin,
    /// as the replay node places a recording's start (`--at`); off, the suit frame's own
    /// origin does (a calibrated placement, `--placement`).
    pub anchor_start: bool,
    /// The body's height until the suit's scale message sizes it (m).
    pub height_m: f64,
}

/// One character of the stream.
#[derive(Debug, Clone)]
struct Character {
    id: u8,
    newest: Option<u32>,
    body: BodyModel,
    sized_by_scale: bool,
    name: Option<String>,
    /// The newest linear and angular kinematics of the 17 segments (their sample; the origins'
    /// velocities, the angular velocities, rad/s), suit frame.
    linear: Option<(u32, PerSegment<nalgebra::Vector3<f64>>)>,
    angular: Option<(u32, PerSegment<nalgebra::Vector3<f64>>)>,
    /// Pose types seen (Euler, Unity: a user who enabled the wrong one).
    saw_quaternion: bool,
    saw_other_pose: Option<MessageType>,
    last_received_s: f64,
    /// The newest applied sample's time code (ms).
    newest_time_ms: u32,
    /// The character's placement (the start anchored, once its first body came).
    placement: Option<Isometry3<f64>>,
}

/// MVN's network stream as a [`LiveSource`].
#[derive(Debug)]
pub struct MvnSource {
    cfg: SourceConfig,
    default_body: BodyModel,
    characters: Vec<Character>,
    reassembler: Reassembler,
    counters: LiveCounters,
    scale_error: Option<String>,
    /// The characters whose bodies the stream carried, followed or not.
    bodies_in_stream: [bool; 256],
}

impl MvnSource {
    /// A source for `cfg`; `Err` for a height no body has.
    pub fn new(cfg: SourceConfig) -> Result<Self, crate::body::BodyError> {
        let default_body = BodyModel::from_height(cfg.height_m)?;
        Ok(MvnSource {
            cfg,
            default_body,
            characters: Vec::new(),
            reassembler: Reassembler::new(),
            counters: LiveCounters {
                by_type: vec![0; 100],
                ..LiveCounters::default()
            },
            scale_error: None,
            bodies_in_stream: [false; 256],
        })
    }

    /// The characters followed whose bodies came, in the order they first came.
    pub fn seen(&self) -> Vec<u8> {
        self.characters
            .iter()
            .filter(|c| c.saw_quaternion)
            .map(|c| c.id)
            .collect()
    }

    /// Every character whose body the stream carried, followed or not (what a user asking
    /// for a character that never appears is told).
    pub fn bodies_in_stream(&self) -> Vec<u8> {
        (0..=255u8)
            .filter(|c| self.bodies_in_stream[usize::from(*c)])
            .collect()
    }

    /// Character `id`'s name, from the stream's meta data.
    pub fn name(&self, id: u8) -> Option<&str> {
        self.characters.iter().find(|c| c.id == id)?.name.as_deref()
    }

    /// Whether character `id`'s body is sized by the suit's own scale message.
    pub fn sized_by_scale(&self, id: u8) -> bool {
        self.characters
            .iter()
            .any(|c| c.id == id && c.sized_by_scale)
    }

    /// Why the last refused scale message made no body.
    pub fn scale_error(&self) -> Option<&str> {
        self.scale_error.as_deref()
    }

    /// The characters silent since before `now_s - stale_s` (the receiver's clock).
    pub fn stale(&self, now_s: f64, stale_s: f64) -> Vec<u8> {
        self.characters
            .iter()
            .filter(|c| c.saw_quaternion && now_s - c.last_received_s > stale_s)
            .map(|c| c.id)
            .collect()
    }

    /// What a user whose stream carries no quaternion pose should change in MVN, if anything.
    pub fn hint(&self) -> Option<String> {
        let c = self
            .characters
            .iter()
            .find(|c| !c.saw_quaternion && c.saw_other_pose.is_some())?;
        let kind = c.saw_other_pose.expect("checked");
        Some(format!(
            "character {} streams MVN's \"{}\" (type {:02}) but no \"{}\" (type 02), which the \
             tracker builds the body from: enable \"Position + Orientation (Quaternion)\" in \
             MVN's Network Streamer (Z-up)",
            c.id,
            kind.label(),
            kind.code(),
            MessageType::QuaternionPose.label()
        ))
    }

    fn followed(&self, id: u8) -> bool {
        self.cfg
            .characters
            .as_ref()
            .is_none_or(|list| list.contains(&id))
    }

    /// The character's state, created while there is room; `None` beyond the capacity.
    fn character(&mut self, id: u8) -> Option<&mut Character> {
        let i = self.character_index(id)?;
        Some(&mut self.characters[i])
    }

    /// [`MvnSource::character`]'s index.
    fn character_index(&mut self, id: u8) -> Option<usize> {
        if let Some(i) = self.characters.iter().position(|c| c.id == id) {
            return Some(i);
        }
        if self.characters.len() >= self.cfg.capacity {
            return None;
        }
        self.characters.push(Character {
            id,
            newest: None,
            body: self.default_body.clone(),
            sized_by_scale: false,
            name: None,
            linear: None,
            angular: None,
            saw_quaternion: false,
            saw_other_pose: None,
            last_received_s: f64::NEG_INFINITY,
            newest_time_ms: 0,
            placement: None,
        });
        Some(self.characters.len() - 1)
    }

    /// One whole message (a single datagram, or a split sample joined).
    fn message(&mut self, bytes: &[u8], received_s: f64, out: &mut Vec<LiveFrame>) {
        let d = match Datagram::decode(bytes) {
            Ok(d) => d,
            Err(r) => return self.counters.refuse(r),
        };
        let h = d.header;
        if let Payload::QuaternionPose(items) = &d.payload {
            if items.len() >= 23 {
                self.bodies_in_stream[usize::from(h.character)] = true;
            }
        }
        if !self.followed(h.character) {
            self.counters.foreign_characters += 1;
            return;
        }
        match d.payload {
            Payload::QuaternionPose(items) => {
                // a body has its 23 segments first, ids 1-23 (then props, then fingers); a
                // tracked object comes as a datagram of its own with one segment
                let body = items.len() >= 23
                    && (0..23).all(|i| items.get(i).map(|s| s.id) == Some(i as i32 + 1));
                if !body {
                    self.counters.props_ignored += 1;
                    return;
                }
                let placement = self.cfg.placement;
                let Some(i) = self.character_index(h.character) else {
                    self.counters.over_capacity += 1;
                    return;
                };
                let c = &mut self.characters[i];
                c.saw_quaternion = true;
                c.last_received_s = received_s;
                let order = order(c.newest.map(|n| (n, c.newest_time_ms)), h.sample, h.time_ms);
                match order {
                    Order::Newer { lost } => {
                        self.counters.samples_lost += u64::from(lost);
                    }
                    Order::Restart => self.counters.restarts += 1,
                    Order::Duplicate => {
                        self.counters.duplicates += 1;
                        return;
                    }
                    Order::Older => {
                        self.counters.out_of_order += 1;
                        return;
                    }
                }
                c.newest = Some(h.sample);
                c.newest_time_ms = h.time_ms;
                let mut frame = SuitFrame {
                    time_s: f64::from(h.time_ms) * 1e-3,
                    orientations: [nalgebra::UnitQuaternion::identity(); Segment::COUNT],
                    positions: [nalgebra::Vector3::zeros(); Segment::COUNT],
                };
                for s in items.iter().take(23) {
                    if let Some(seg) = segment_of(s.id) {
                        frame.positions[seg.index()] = s.position_m();
                        frame.orientations[seg.index()] = s.orientation();
                    }
                }
                let anchor = self.cfg.anchor_start;
                let placement = *c.placement.get_or_insert_with(|| {
                    if anchor {
                        // the replay's own placement of a recording's start
                        let root = frame.positions[0];
                        placement * nalgebra::Translation3::new(-root.x, -root.y, 0.0)
                    } else {
                        placement
                    }
                });
                let mut capsules = [SegmentCapsule::default(); Segment::COUNT];
                capsules_of(&c.body, &frame, &placement, &mut capsules);
                // the same sample's kinematics, or the one before's (MVN may send the pose of a
                // sample before its kinematics)
                let recent = |k: &Option<(u32, PerSegment<nalgebra::Vector3<f64>>)>| {
                    k.filter(|(s, _)| h.sample.wrapping_sub(*s) <= 1)
                        .map(|(_, v)| v)
                };
                let measured_speed_m_s = match (recent(&c.linear), recent(&c.angular)) {
                    (Some(v), Some(w)) => Some(fastest_end(&c.body, &frame, &v, &w)),
                    _ => None,
                };
                out.push(LiveFrame {
                    character: h.character,
                    sample: h.sample,
                    time_ms: h.time_ms,
                    received_s,
                    capsules,
                    measured_speed_m_s,
                });
                self.counters.samples_applied += 1;
            }
            Payload::LinearKinematics(items) => {
                if let Some(c) = self.character(h.character) {
                    let mut v = [nalgebra::Vector3::zeros(); Segment::COUNT];
                    for s in items.iter() {
                        if let Some(seg) = segment_of(s.id) {
                            v[seg.index()] = nalgebra::Vector3::from(s.velocity.map(f64::from));
                        }
                    }
                    c.linear = Some((h.sample, v));
                }
            }
            Payload::AngularKinematics(items) => {
                if let Some(c) = self.character(h.character) {
                    let mut w = [nalgebra::Vector3::zeros(); Segment::COUNT];
                    for s in items.iter() {
                        if let Some(seg) = segment_of(s.id) {
                            w[seg.index()] =
                                nalgebra::Vector3::from(s.angular_velocity.map(f64::from));
                        }
                    }
                    c.angular = Some((h.sample, w));
                }
            }
            Payload::Scale(segments) if !segments.is_empty() => self.scale(h, segments),
            Payload::MetaData(text) => {
                if let (Some(name), Some(c)) =
                    (meta_value(text, "name"), self.character(h.character))
                {
                    c.name = Some(name.to_string());
                }
            }
            Payload::Unused { .. }
                if matches!(h.kind, MessageType::EulerPose | MessageType::UnityPose) =>
            {
                if let Some(c) = self.character(h.character) {
                    c.saw_other_pose = Some(h.kind);
                }
            }
            _ => {}
        }
    }

    /// A scale message: the segments' T-pose origins size the character's body.
    fn scale(&mut self, h: Header, segments: super::decode::ScaleSegments<'_>) {
        let mut origins = [None; Segment::COUNT];
        for s in segments.iter() {
            if let Some(seg) = Segment::EVERY.into_iter().find(|g| g.mvn_name() == s.name) {
                origins[seg.index()] = Some(nalgebra::Vector3::from(s.origin.map(f64::from)));
            }
        }
        let body = match origins.iter().position(Option::is_none) {
            Some(i) => Err(format!(
                "character {}'s scale message has no segment {}",
                h.character,
                Segment::EVERY[i].mvn_name()
            )),
            None => {
                let p = origins.map(|o| o.expect("every one checked"));
                let q = [nalgebra::UnitQuaternion::identity(); Segment::COUNT];
                crate::mvnx::calibration_body(&q, &p).map_err(|e| {
                    format!(
                        "character {}'s scale message does not fit the body model: {e}",
                        h.character
                    )
                })
            }
        };
        match body {
            Ok(body) => {
                if let Some(c) = self.character(h.character) {
                    c.body = body;
                    c.sized_by_scale = true;
                }
            }
            Err(why) => {
                self.counters.scales_refused += 1;
                self.scale_error = Some(why);
            }
        }
    }
}

impl LiveSource for MvnSource {
    fn datagram(&mut self, bytes: &[u8], received_s: f64, out: &mut Vec<LiveFrame>) {
        self.counters.datagrams += 1;
        let h = match Header::decode(bytes) {
            Ok((h, _)) => h,
            Err(r) => return self.counters.refuse(r),
        };
        let code = usize::from(h.kind.code());
        self.counters.by_type[code] += 1;
        if h.fragment == 0 && h.last {
            // a whole sample, as MVN sends them: read where it lies
            return self.message(bytes, received_s, out);
        }
        let joined = match self.reassembler.push(&h, bytes) {
            Ok(Assembled::Whole(_)) => self.reassembler.take_joined(),
            Ok(Assembled::Waiting) => return,
            Err(r) => {
                self.counters.incomplete = self.reassembler.incomplete;
                return self.counters.refuse(r);
            }
        };
        self.counters.incomplete = self.reassembler.incomplete;
        self.message(&joined, received_s, out);
        self.reassembler.give_back(joined);
    }

    fn counters(&self) -> &LiveCounters {
        &self.counters
    }
}

/// The fastest capsule end point of `body` at `frame` whose segments move with the origins'
/// velocities `v` and the angular velocities `w` (suit frame): `v + w x (R r)` of each end.
fn fastest_end(
    body: &BodyModel,
    frame: &SuitFrame,
    v: &PerSegment<nalgebra::Vector3<f64>>,
    w: &PerSegment<nalgebra::Vector3<f64>>,
) -> f64 {
    let mut fastest = 0.0f64;
    for s in Segment::EVERY {
        let i = s.index();
        let g = &body.segments[i];
        for end in [g.a, g.b] {
            let r = frame.orientations[i] * end;
            fastest = fastest.max((v[i] + w[i].cross(&r)).norm());
        }
    }
    fastest
}

/// Where a sample stands against the newest applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    Newer { lost: u32 },
    Duplicate,
    Older,
    Restart,
}

/// `sample` at `time_ms` against the character's newest sample and its time (the counter wraps
/// at 2^32): further back than reordering goes, or back in time by more than a second, is a
/// restarted sender.
fn order(newest: Option<(u32, u32)>, sample: u32, time_ms: u32) -> Order {
    let Some((n, newest_ms)) = newest else {
        return Order::Newer { lost: 0 };
    };
    let ahead = sample.wrapping_sub(n);
    if ahead == 0 {
        Order::Duplicate
    } else if ahead < u32::MAX / 2 {
        Order::Newer { lost: ahead - 1 }
    } else if n.wrapping_sub(sample) <= REORDER_WINDOW && time_ms.saturating_add(1000) >= newest_ms
    {
        Order::Older
    } else {
        Order::Restart
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_ordered_across_the_wrap_and_a_restart_is_told_from_reordering() {
        let at = |n: u32| Some((n, n * 4));
        assert_eq!(order(None, 7, 28), Order::Newer { lost: 0 });
        assert_eq!(order(at(7), 8, 32), Order::Newer { lost: 0 });
        assert_eq!(order(at(7), 10, 40), Order::Newer { lost: 2 });
        assert_eq!(order(at(7), 7, 28), Order::Duplicate);
        assert_eq!(order(at(7), 5, 20), Order::Older);
        assert_eq!(
            order(Some((u32::MAX - 1, 9)), 1, 21),
            Order::Newer { lost: 2 }
        );
        assert_eq!(order(Some((1, 9)), u32::MAX, 5), Order::Older);
        assert_eq!(order(at(5000), 0, 0), Order::Restart);
        // a restart soon after the start: its clock went back too
        assert_eq!(order(at(30), 0, 0), Order::Older);
        assert_eq!(order(Some((30, 5000)), 0, 0), Order::Restart);
    }
}
