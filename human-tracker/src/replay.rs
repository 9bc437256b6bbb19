//! Replaying a suit recording: which frame is due at a time, and that frame's capsules in the
//! robot's base frame as the wire message. Pure: the node drives it from a clock.

use crate::body::{PerSegment, Segment};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use twin_protocol::{due_at, BodyCapsules, Stamp};

use crate::body::SegmentCapsule;
use crate::recording::{capsules_of, SuitRecording};

/// Where the person stands in the robot's base frame: the floor point under the pelvis at the
/// recording's first frame goes to `at` (the capture's own origin for a recording imported
/// with `--origin keep`), the suit frame's x axis turned by `yaw_deg` about the base's z.
/// (Captures put their origin anywhere in the room; placing the person's start makes `at`
/// mean the same for every recording.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// The suit frame's origin in the base frame (m); a robot on a 0.75 m table has the floor at
    /// z = -0.75.
    pub at: [f64; 3],
    /// The suit frame's heading: its x axis turned this far from the base's x about z (deg).
    pub yaw_deg: f64,
}

impl Default for Placement {
    /// A person 1 m in front of a robot on a 0.75 m table, facing it.
    fn default() -> Self {
        Placement {
            at: [1.0, 0.0, -0.75],
            yaw_deg: 180.0,
        }
    }
}

impl Placement {
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.at)),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw_deg.to_radians()),
        )
    }

    /// Parses `X,Y,Z` or `X,Y,Z,YAW_DEG` (the command lines' form).
    pub fn parse(text: &str) -> Result<Self, String> {
        let v: Result<Vec<f64>, _> = text.split(',').map(|s| s.trim().parse::<f64>()).collect();
        let v = v.map_err(|e| format!("`{text}`: {e} (expected X,Y,Z or X,Y,Z,YAW_DEG)"))?;
        if !(v.len() == 3 || v.len() == 4) || v.iter().any(|x| !x.is_finite()) {
            return Err(format!(
                "`{text}`: expected 3 or 4 finite numbers, X,Y,Z (m) and optionally YAW_DEG"
            ));
        }
        Ok(Placement {
            at: [v[0], v[1], v[2]],
            yaw_deg: v.get(3).copied().unwrap_or(180.0),
        })
    }
}

/// A recording being replayed: the frame due at a time and its capsules.
pub struct Replay {
    rec: SuitRecording,
    placement: Isometry3<f64>,
    looped: bool,
    /// Replay period when looping (s): the recording's span plus one frame.
    period: f64,
    caps: PerSegment<SegmentCapsule>,
}

/// The frame due at a time: its index and its time in the recording (s from the first frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Due {
    pub frame: usize,
    pub recording_time_s: f64,
    /// Times the recording has wrapped around (with looping).
    pub lap: u64,
    /// When the next frame is due on the replay's clock (s; infinite when none follows): a
    /// clock `t` has moved on to it exactly when `twin_protocol::due_at(t, next_time_s)`.
    pub next_time_s: f64,
}

impl Replay {
    /// `None` for a recording without frames.
    pub fn new(rec: SuitRecording, placement: &Placement, looped: bool) -> Option<Self> {
        let root = rec.frames.first()?.positions[0];
        // the start over the placement's point, unless the recording keeps its own origin
        let start = if rec.registration.keep_origin {
            Translation3::identity()
        } else {
            Translation3::new(-root.x, -root.y, 0.0)
        };
        let period = rec.duration_s() + 1.0 / rec.rate_hz.max(1e-3);
        let caps = [SegmentCapsule::default(); Segment::COUNT];
        Some(Replay {
            placement: placement.isometry() * start,
            looped,
            period,
            caps,
            rec,
        })
    }

    pub fn recording(&self) -> &SuitRecording {
        &self.rec
    }

    /// The frame due `t` seconds after the replay started: the last frame whose time is not
    /// after `t`; `None` past the end without looping. Frame `i` of lap `l` is due from
    /// `l * period + (time_i - time_0)` on, compared by [`twin_protocol::due_at`], the test a
    /// controller makes with the message's `next_time_s`: the two agree to the bit on which
    /// frame belongs to a time.
    pub fn due(&self, t: f64) -> Option<Due> {
        let t = t.max(0.0);
        let n = self.rec.frames.len();
        let mut lap = if self.looped {
            (t / self.period).floor().max(0.0) as u64
        } else if t > self.rec.duration_s() + 0.5 / self.rec.rate_hz.max(1e-3) {
            return None;
        } else {
            0
        };
        let mut frame = match self.last_due_in_lap(t, lap) {
            Some(k) => k,
            // the lap's first frame not due yet by rounding: the previous lap's last one
            None if lap > 0 => {
                lap -= 1;
                n - 1
            }
            None => 0,
        };
        // and forward: a frame whose due time `t` has reached by the same test is due
        loop {
            let (nl, nf) = self.after(lap, frame);
            match nl {
                Some(nl) if due_at(t, self.due_time(nl, nf)) => {
                    lap = nl;
                    frame = nf;
                }
                _ => break,
            }
        }
        let (nl, nf) = self.after(lap, frame);
        Some(Due {
            frame,
            recording_time_s: self.rel(frame),
            lap,
            next_time_s: nl.map_or(f64::INFINITY, |l| self.due_time(l, nf)),
        })
    }

    /// Seconds of frame `i` from the recording's first frame.
    fn rel(&self, i: usize) -> f64 {
        self.rec.frames[i].time_s - self.rec.frames[0].time_s
    }

    /// When frame `i` of lap `lap` is due (s on the replay's clock).
    fn due_time(&self, lap: u64, i: usize) -> f64 {
        lap as f64 * self.period + self.rel(i)
    }

    /// The last frame of `lap` due at `t`, if any.
    fn last_due_in_lap(&self, t: f64, lap: u64) -> Option<usize> {
        let k = self.rec.frames.partition_point(|f| {
            due_at(
                t,
                lap as f64 * self.period + (f.time_s - self.rec.frames[0].time_s),
            )
        });
        k.checked_sub(1)
    }

    /// The frame after `i` of `lap`: `(Some(lap), i + 1)`, the next lap's first frame when
    /// looping, or `(None, _)` at the end of a recording that does not loop.
    fn after(&self, lap: u64, i: usize) -> (Option<u64>, usize) {
        if i + 1 < self.rec.frames.len() {
            (Some(lap), i + 1)
        } else if self.looped {
            (Some(lap + 1), 0)
        } else {
            (None, 0)
        }
    }

    /// Fills `out` with frame `due`'s capsules in the base frame (reusing its capsule buffer).
    pub fn body_into(&mut self, due: &Due, out: &mut BodyCapsules) {
        capsules_of(
            &self.rec.body,
            &self.rec.frames[due.frame],
            &self.placement,
            &mut self.caps,
        );
        out.recording_time_s = due.recording_time_s;
        out.next_time_s = due.next_time_s;
        out.capsules.clear();
        out.capsules
            .extend(self.caps.iter().map(twin_types::BodyCapsule::from));
    }

    /// An empty body message for `person`, with room for every capsule.
    pub fn message(person: &str) -> BodyCapsules {
        BodyCapsules {
            seq: 0,
            stamp: Stamp::default(),
            person: person.into(),
            time_s: 0.0,
            recording_time_s: 0.0,
            next_time_s: f64::INFINITY,
            measured_speed_m_s: None,
            capsules: Vec::with_capacity(Segment::COUNT),
        }
    }
}
