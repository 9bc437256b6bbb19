//! A recording sent as MVN's Network Streamer sends a suit (`human-tracker stream`), pure: the
//! datagrams of each sample at the stream's rate, with faults injected on request (loss,
//! reordering, duplicates, truncation, split samples, garbage beside the stream), each counted,
//! so that a test knows exactly what a receiver should have seen. The node sends and paces.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};

use super::decode::{SegmentAngular, SegmentLinear, SegmentPose};
use super::encode::{self, Stamp};
use super::{MessageType, HEADER_LEN};
use crate::recording::SuitRecording;

/// The message types a stream carries by default: the scale and the name (once a second), the
/// linear and angular segment kinematics and the quaternion pose (every sample, in this
/// order: a receiver has the sample's speeds when its pose completes it; the live source takes
/// the sample before's when a sender sends the pose first).
pub const DEFAULT_TYPES: [MessageType; 5] = [
    MessageType::Scale,
    MessageType::MetaData,
    MessageType::LinearKinematics,
    MessageType::AngularKinematics,
    MessageType::QuaternionPose,
];

/// The message types the sender can write.
pub const WRITABLE: [MessageType; 8] = [
    MessageType::QuaternionPose,
    MessageType::Scale,
    MessageType::MetaData,
    MessageType::TimeCode,
    MessageType::LinearKinematics,
    MessageType::AngularKinematics,
    MessageType::TrackerKinematics,
    MessageType::CenterOfMass,
];

/// Faults injected on the stream (probabilities per datagram; `split` fragments per sample,
/// 1 for whole ones; `garbage_hz` random datagrams a second beside the stream).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    pub loss: f64,
    pub reorder: f64,
    pub duplicate: f64,
    pub truncate: f64,
    pub split: usize,
    pub garbage_hz: f64,
    /// Only the pose datagrams suffer loss, reordering, duplicates and truncation (so that
    /// exact counts of body samples can be asserted); else every type does.
    pub pose_only: bool,
}

/// What the faults did, counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Injected {
    pub datagrams: u64,
    pub lost: u64,
    /// Pose datagrams lost (a split pose counts once per fragment lost).
    pub poses_lost: u64,
    pub reordered: u64,
    pub duplicated: u64,
    pub truncated: u64,
    /// Samples sent split into fragments.
    pub split: u64,
    pub garbage: u64,
    /// Pose samples every fragment of which was sent whole (not lost, not truncated).
    pub whole_poses: u64,
}

/// How a stream is sent.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamConfig {
    /// Samples a second (default: the recording's rate).
    pub rate_hz: Option<f64>,
    pub character: u8,
    pub name: String,
    pub types: Vec<MessageType>,
    pub faults: Faults,
    pub seed: u64,
    /// The first sample's counter (a stream near the counter's wrap starts close to 2^32).
    pub first_sample: u32,
    /// The time code of the first sample (ms).
    pub first_time_ms: u32,
}

impl StreamConfig {
    pub fn new(name: &str) -> Self {
        StreamConfig {
            rate_hz: None,
            character: 0,
            name: name.to_string(),
            types: DEFAULT_TYPES.to_vec(),
            faults: Faults {
                split: 1,
                ..Faults::default()
            },
            seed: 1,
            first_sample: 0,
            first_time_ms: 0,
        }
    }
}

/// A recording being streamed.
pub struct Streamer {
    rec: SuitRecording,
    cfg: StreamConfig,
    rate: f64,
    k: u64,
    rng: rand::rngs::StdRng,
    /// A datagram held back to be sent after the next (reordering).
    held: Option<Vec<u8>>,
    prev: Option<[SegmentPose; 23]>,
    buf: Vec<u8>,
    pub injected: Injected,
}

impl Streamer {
    /// `None` for a recording without frames or a rate that is not positive.
    pub fn new(rec: SuitRecording, cfg: StreamConfig) -> Option<Self> {
        let rate = cfg.rate_hz.unwrap_or(rec.rate_hz);
        if rec.frames.is_empty() || !(rate.is_finite() && rate > 0.0) {
            return None;
        }
        Some(Streamer {
            rng: rand::rngs::StdRng::seed_from_u64(cfg.seed),
            rec,
            rate,
            cfg,
            k: 0,
            held: None,
            prev: None,
            buf: Vec::with_capacity(2048),
            injected: Injected::default(),
        })
    }

    pub fn rate_hz(&self) -> f64 {
        self.rate
    }

    /// Samples sent so far.
    pub fn samples(&self) -> u64 {
        self.k
    }

    /// The frame of the recording at `t` s from its start (the last not after it), looping.
    fn frame_at(&self, t: f64) -> usize {
        let f = &self.rec.frames;
        let t0 = f[0].time_s;
        let period = self.rec.duration_s() + 1.0 / self.rec.rate_hz.max(1e-3);
        let t = t0 + t.rem_euclid(period.max(1e-9));
        f.partition_point(|x| x.time_s <= t + 1e-9)
            .saturating_sub(1)
    }

    /// The body's 23 segments at the recording's frame `i`.
    pub fn segments_of_frame(&self, i: usize) -> [SegmentPose; 23] {
        encode::body_segments(&self.rec.body, &self.rec.frames[i])
    }

    /// The next sample's datagrams, in the order to send them, into `out` (cleared), and the
    /// sample's time from the stream's start (s).
    pub fn next_sample(&mut self, out: &mut Vec<Vec<u8>>) -> f64 {
        out.clear();
        let t = self.k as f64 / self.rate;
        let sample = self.cfg.first_sample.wrapping_add(self.k as u32);
        let time_ms = self
            .cfg
            .first_time_ms
            .wrapping_add((t * 1000.0).round() as u32);
        let stamp = Stamp::body(sample, time_ms, self.cfg.character);
        let frame = self.frame_at(t);
        let pose = self.segments_of_frame(frame);
        let once_a_second = self.k.is_multiple_of(self.rate.round().max(1.0) as u64);
        let mut messages: Vec<(MessageType, Vec<u8>)> = Vec::new();
        for kind in self.cfg.types.clone() {
            let buf = &mut self.buf;
            match kind {
                MessageType::Scale if once_a_second => {
                    encode::scale(buf, &stamp, &encode::t_pose_origins(&self.rec.body));
                }
                MessageType::MetaData if once_a_second => {
                    encode::meta_data(buf, &stamp, &self.cfg.name);
                }
                MessageType::QuaternionPose => encode::quaternion_pose(buf, &stamp, &pose),
                MessageType::TimeCode => encode::time_code(buf, &stamp),
                MessageType::LinearKinematics => {
                    let lin = linear(&pose, self.prev.as_ref(), self.rate);
                    encode::linear_kinematics(buf, &stamp, &lin);
                }
                MessageType::AngularKinematics => {
                    let ang = angular(&pose, self.prev.as_ref(), self.rate);
                    encode::angular_kinematics(buf, &stamp, &ang);
                }
                MessageType::TrackerKinematics => {
                    let trackers: Vec<_> = encode::ids17()
                        .iter()
                        .map(|id| (*id, pose[(*id - 1) as usize].quaternion, [0.0; 12]))
                        .collect();
                    encode::tracker_kinematics(buf, &stamp, &trackers);
                }
                MessageType::CenterOfMass => {
                    let mut c = Vector3::zeros();
                    for s in &pose {
                        c += Vector3::from(s.position.map(f64::from));
                    }
                    let c = c / 23.0;
                    encode::center_of_mass(
                        buf,
                        &stamp,
                        [c.x as f32, c.y as f32, c.z as f32],
                        [0.0; 3],
                        [0.0; 3],
                    );
                }
                _ => continue,
            }
            messages.push((kind, self.buf.clone()));
        }
        self.prev = Some(pose);
        for (kind, m) in messages {
            let pieces = if kind == MessageType::QuaternionPose && self.cfg.faults.split > 1 {
                self.injected.split += 1;
                split(&m, self.cfg.faults.split)
            } else {
                vec![m]
            };
            let mut whole = true;
            for d in pieces {
                whole &= self.send(kind, d, out);
            }
            if whole && kind == MessageType::QuaternionPose {
                self.injected.whole_poses += 1;
            }
        }
        // garbage beside the stream: its rate's share of this sample, exactly over the stream
        let g = self.cfg.faults.garbage_hz / self.rate;
        let n = ((self.k + 1) as f64 * g).floor() as u64 - (self.k as f64 * g).floor() as u64;
        for _ in 0..n {
            let len = self.rng.gen_range(1..1500);
            let mut d: Vec<u8> = (0..len).map(|_| self.rng.gen()).collect();
            if self.rng.gen::<f64>() < 0.5 && d.len() >= 6 {
                // some look like MVN's, to reach past the magic
                d[..4].copy_from_slice(b"MXTP");
                d[4] = b'0';
                d[5] = b'2';
            }
            self.injected.garbage += 1;
            self.injected.datagrams += 1;
            out.push(d);
        }
        self.k += 1;
        t
    }

    /// One datagram through the faults into `out`; whether it went whole.
    fn send(&mut self, kind: MessageType, mut d: Vec<u8>, out: &mut Vec<Vec<u8>>) -> bool {
        let f = self.cfg.faults;
        let hit = !f.pose_only || kind == MessageType::QuaternionPose;
        if hit && self.rng.gen::<f64>() < f.loss {
            self.injected.lost += 1;
            if kind == MessageType::QuaternionPose {
                self.injected.poses_lost += 1;
            }
            return false;
        }
        let mut whole = true;
        if hit && self.rng.gen::<f64>() < f.truncate && d.len() > 1 {
            let len = self.rng.gen_range(1..d.len());
            d.truncate(len);
            self.injected.truncated += 1;
            whole = false;
        }
        let duplicate = hit && self.rng.gen::<f64>() < f.duplicate;
        if hit && self.held.is_none() && self.rng.gen::<f64>() < f.reorder {
            self.injected.reordered += 1;
            self.held = Some(d);
            return whole;
        }
        if duplicate {
            self.injected.duplicated += 1;
            self.injected.datagrams += 1;
            out.push(d.clone());
        }
        self.injected.datagrams += 1;
        out.push(d);
        if let Some(h) = self.held.take() {
            self.injected.datagrams += 1;
            out.push(h);
        }
        whole
    }

    /// The faults from the next sample on (a test's last samples sent clean).
    pub fn set_faults(&mut self, faults: Faults) {
        self.cfg.faults = faults;
    }

    /// The recording's frame sample `k` carries.
    pub fn frame_of_sample(&self, k: u64) -> usize {
        self.frame_at(k as f64 / self.rate)
    }

    /// The recording streamed.
    pub fn recording(&self) -> &SuitRecording {
        &self.rec
    }

    /// A datagram held back for reordering, sent at the stream's end, into `out` (cleared).
    pub fn flush(&mut self, out: &mut Vec<Vec<u8>>) {
        out.clear();
        if let Some(h) = self.held.take() {
            self.injected.datagrams += 1;
            out.push(h);
        }
    }
}

/// A whole pose message split into `n` fragments by its items, each with its own header (the
/// same sample, datagram counters 0, 1, ..., the last with 0x80).
pub fn split(message: &[u8], n: usize) -> Vec<Vec<u8>> {
    let items = usize::from(message[11]);
    let payload = &message[HEADER_LEN..];
    if items == 0 || n < 2 {
        return vec![message.to_vec()];
    }
    let item_len = payload.len() / items;
    let n = n.min(items).min(127);
    let per = items.div_ceil(n);
    let chunks: Vec<&[u8]> = payload.chunks(per * item_len).collect();
    let last = chunks.len() - 1;
    chunks
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let mut d = message[..HEADER_LEN].to_vec();
            d[10] = i as u8 | if i == last { 0x80 } else { 0 };
            d[11] = (c.len() / item_len) as u8;
            d[22..24].copy_from_slice(&(c.len() as u16).to_be_bytes());
            d.extend_from_slice(c);
            d
        })
        .collect()
}

fn v3(p: &[f32; 3]) -> Vector3<f64> {
    Vector3::from(p.map(f64::from))
}

fn f3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// The segments' velocities from this sample's poses and the last one's (zero for the first).
fn linear(
    pose: &[SegmentPose; 23],
    prev: Option<&[SegmentPose; 23]>,
    rate: f64,
) -> [SegmentLinear; 23] {
    std::array::from_fn(|i| {
        let p = v3(&pose[i].position);
        let v = prev.map_or(Vector3::zeros(), |q| (p - v3(&q[i].position)) * rate);
        SegmentLinear {
            id: pose[i].id,
            position: pose[i].position,
            velocity: f3(&v),
            acceleration: [0.0; 3],
        }
    })
}

/// The segments' angular velocities (rad/s) from this sample's orientations and the last's.
fn angular(
    pose: &[SegmentPose; 23],
    prev: Option<&[SegmentPose; 23]>,
    rate: f64,
) -> [SegmentAngular; 23] {
    std::array::from_fn(|i| {
        let w = prev.map_or(Vector3::zeros(), |q| {
            let (a, b) = (pose[i].orientation(), q[i].orientation());
            let d: UnitQuaternion<f64> = a * b.inverse();
            d.scaled_axis() * rate
        });
        SegmentAngular {
            id: pose[i].id,
            quaternion: pose[i].quaternion,
            angular_velocity: f3(&w),
            angular_acceleration: [0.0; 3],
        }
    })
}
