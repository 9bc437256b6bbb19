//! The people the controller node sees: each tracked person's newest body capsules from
//! `human/capsules/*`, kept by a subscriber callback (the node's inbox for the human tracker).
//! A person seen for the first time is picked up at once; a person whose tracker stops is
//! kept at the last place seen, with its age growing.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use twin_bus::zenoh::pubsub::Subscriber;
use twin_bus::{on_key, BusError};
use twin_protocol::{BodyCapsules, DecodeError, Prefix, RobotState, Stepping};

/// People tracked at most; bodies of more people are counted in [`People::dropped`].
pub const MAX_PEOPLE: usize = 16;

/// One person's newest body and when it arrived.
#[derive(Debug, Clone)]
pub struct Seen {
    pub body: BodyCapsules,
    pub arrived: Instant,
    /// Messages received from this person.
    pub frames: u64,
    /// The fastest capsule end point's speed between this person's last two frames (m/s).
    pub speed_m_s: f64,
}

impl Seen {
    /// How old the body is at `state` (s): on the twin's clock in lockstep (the tracker stamps
    /// the twin time it answered), by the wall-clock stamp in real time.
    pub fn age_s(&self, state: &RobotState) -> f64 {
        match state.stepping {
            Stepping::Lockstep => (state.time_s - self.body.time_s).max(0.0),
            Stepping::RealTime => self.body.stamp.age().as_secs_f64(),
        }
    }
}

#[derive(Default)]
struct Slots {
    people: Vec<Seen>,
    frames: u64,
    dropped: u64,
    invalid: u64,
    last_error: Option<DecodeError>,
}

/// The inbox of tracked people.
pub struct People {
    slots: Arc<Mutex<Slots>>,
    frames: Arc<AtomicU64>,
    _subscriber: Subscriber<()>,
}

impl People {
    /// Subscribes to every person under `prefix`.
    pub fn new(session: &twin_bus::zenoh::Session, prefix: &Prefix) -> Result<Self, BusError> {
        let slots = Arc::new(Mutex::new(Slots {
            people: Vec::with_capacity(MAX_PEOPLE),
            ..Slots::default()
        }));
        let frames = Arc::new(AtomicU64::new(0));
        let (s2, f2) = (slots.clone(), frames.clone());
        let subscriber =
            on_key::<BodyCapsules>(session, prefix.people_key_expr(), move |m, now| {
                let Ok(mut g) = s2.lock() else { return };
                match m {
                    Ok(body) => {
                        g.frames += 1;
                        f2.store(g.frames, Ordering::Relaxed);
                        if let Some(p) = g.people.iter_mut().find(|p| p.body.person == body.person)
                        {
                            let dt = body.recording_time_s - p.body.recording_time_s;
                            if let Some(v) =
                                crate::ssm::body_speed(&p.body.capsules, &body.capsules, dt)
                            {
                                p.speed_m_s = v;
                            }
                            p.body = body;
                            p.arrived = now;
                            p.frames += 1;
                        } else if g.people.len() < MAX_PEOPLE {
                            g.people.push(Seen {
                                body,
                                arrived: now,
                                frames: 1,
                                speed_m_s: 0.0,
                            });
                        } else {
                            g.dropped += 1;
                        }
                    }
                    Err(e) => {
                        g.invalid += 1;
                        g.last_error = Some(e);
                    }
                }
            })?;
        Ok(People {
            slots,
            frames,
            _subscriber: subscriber,
        })
    }

    /// Body messages received so far (all people).
    pub fn frames(&self) -> u64 {
        self.frames.load(Ordering::Relaxed)
    }

    /// `f` of the people seen so far, without copying them.
    pub fn with<R>(&self, f: impl FnOnce(&[Seen]) -> R) -> R {
        match self.slots.lock() {
            Ok(g) => f(&g.people),
            Err(_) => f(&[]),
        }
    }

    /// People tracked, and the oldest one's age at `state` (s; 0 with nobody).
    pub fn summary(&self, state: &RobotState) -> (usize, f64) {
        self.with(|people| {
            let age = people.iter().map(|p| p.age_s(state)).fold(0.0, f64::max);
            (people.len(), age)
        })
    }

    /// Bodies that did not decode, and the last such error.
    pub fn invalid(&self) -> (u64, Option<DecodeError>) {
        match self.slots.lock() {
            Ok(g) => (g.invalid, g.last_error.clone()),
            Err(_) => (0, None),
        }
    }

    /// Bodies of people beyond [`MAX_PEOPLE`], ignored.
    pub fn dropped(&self) -> u64 {
        self.slots.lock().map_or(0, |g| g.dropped)
    }
}
