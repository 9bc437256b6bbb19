//! The human-tracker node: a thin zenoh shell around [`Replay`]. It publishes one person's body
//! as capsules in the robot's base frame on `human/capsules/<person>`, a message per recorded
//! frame, either by the wall clock (real time at the recording's rate) or following the twin's
//! clock (each robot state's `time_s`, so a lockstep run sees the person move in twin time).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use thiserror::Error;
use twin_bus::zenoh::Session;
use twin_bus::{on_message, BusError, Pub};
use twin_protocol::{due_at, topics, BodyCapsules, Prefix, PrefixError, RobotState, Stamp};

use crate::recording::SuitRecording;
use crate::replay::{Due, Placement, Replay};

/// Which clock decides the frame that is due.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Clock {
    /// The wall clock from the node's start: real time at the recording's rate.
    Wall,
    /// The twin's clock, from the robot states (`--lockstep` runs; real-time runs too).
    Twin,
}

/// Why the node could not run.
#[derive(Debug, Error)]
pub enum NodeError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Person(#[from] PrefixError),
    #[error("the recording has no frames")]
    Empty,
    /// A thread of the node panicked while it held the replay's state.
    #[error("the human tracker's replay state was poisoned by a panicking thread")]
    Poisoned,
}

/// What the node needs besides its session and recording.
#[derive(Debug, Clone)]
pub struct ReplayConfig {
    pub prefix: Prefix,
    pub person: String,
    pub placement: Placement,
    pub clock: Clock,
    /// Start again at the end instead of stopping.
    pub looped: bool,
    /// Stop after publishing this many frames.
    pub max_frames: Option<u64>,
    /// The person walks out of the cell at this time on the driving clock (s): the node then
    /// says so (a body with no capsules) and stops; `None` stays for the whole run.
    pub leave_at_s: Option<f64>,
    /// A stall: nothing published for driving-clock times in `[from, to)` (s), then the frame
    /// due by then.
    pub pause: Option<(f64, f64)>,
}

/// What the node did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReplayStats {
    /// Body messages published.
    pub frames: u64,
    /// Times the recording wrapped around.
    pub laps: u64,
    /// The recording's end was reached (without looping).
    pub ended: bool,
    /// The node said the person left.
    pub left: bool,
    /// Seconds from the first message to the last.
    pub span_s: f64,
}

impl std::fmt::Display for ReplayStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let rate = if self.span_s > 0.0 {
            (self.frames.saturating_sub(1)) as f64 / self.span_s
        } else {
            0.0
        };
        write!(
            f,
            "human-tracker: {} frames in {:.2} s ({rate:.1} Hz), {} laps{}{}",
            self.frames,
            self.span_s,
            self.laps,
            if self.ended { ", recording ended" } else { "" },
            if self.left { ", the person left" } else { "" }
        )
    }
}

/// The publishing side: the replay, the message buffer and the counters.
struct Shell {
    replay: Replay,
    publisher: Pub<BodyCapsules>,
    msg: BodyCapsules,
    last: Option<(usize, u64)>,
    stats: ReplayStats,
    first_at: Option<f64>,
    max_frames: Option<u64>,
    leave_at: f64,
    pause: Option<(f64, f64)>,
    done: bool,
}

impl Shell {
    /// Publishes the frame due at `t` (s on the driving clock) unless it was the last one sent,
    /// stamped `stamp` (the wall clock, or the twin's time in lockstep).
    fn at(&mut self, t: f64, stamp: Stamp) -> Result<(), BusError> {
        if self.done {
            return Ok(());
        }
        if due_at(t, self.leave_at) {
            return self.leave(t, stamp);
        }
        if self.pause.is_some_and(|(from, to)| t >= from && t < to) {
            return Ok(());
        }
        let Some(due) = self.replay.due(t) else {
            self.stats.ended = true;
            self.done = true;
            return Ok(());
        };
        if self.last == Some((due.frame, due.lap)) {
            return Ok(());
        }
        self.publish(&due, t, stamp)
    }

    /// Publishes the last frame again (unchanged) when `repeat` and one was published.
    fn repeat_if(&mut self, repeat: bool) -> Result<(), BusError> {
        if repeat && self.last.is_some() && !self.stats.left {
            self.publisher.put(&self.msg)?;
        }
        Ok(())
    }

    /// Says the person has left (a body without capsules), and publishes no more.
    fn leave(&mut self, t: f64, stamp: Stamp) -> Result<(), BusError> {
        self.msg.capsules.clear();
        self.msg.seq = self.stats.frames;
        self.msg.stamp = stamp;
        self.msg.time_s = t;
        self.msg.next_time_s = f64::INFINITY;
        self.publisher.put(&self.msg)?;
        self.stats.left = true;
        self.done = true;
        Ok(())
    }

    fn publish(&mut self, due: &Due, t: f64, stamp: Stamp) -> Result<(), BusError> {
        self.replay.body_into(due, &mut self.msg);
        self.msg.seq = self.stats.frames;
        self.msg.stamp = stamp;
        self.msg.time_s = t;
        // the departure is the next message due when it comes first
        self.msg.next_time_s = due.next_time_s.min(self.leave_at);
        self.publisher.put(&self.msg)?;
        self.last = Some((due.frame, due.lap));
        self.stats.frames += 1;
        self.stats.laps = due.lap;
        let first = *self.first_at.get_or_insert(t);
        self.stats.span_s = t - first;
        if self.max_frames.is_some_and(|m| self.stats.frames >= m) {
            self.done = true;
        }
        Ok(())
    }

    /// Seconds from `t` until the next frame is due (for the wall clock's sleep).
    fn next_in(&self, t: f64) -> f64 {
        // short sleeps bound the lateness; the stop flag is seen within 5 ms
        self.until_next(t).clamp(1e-4, 5e-3)
    }

    fn until_next(&self, t: f64) -> f64 {
        if self.last.is_none() {
            return 0.0;
        }
        let due_in = self.msg.next_time_s - t;
        if due_in.is_finite() {
            due_in.max(0.0)
        } else {
            1e-3
        }
    }
}

/// Runs the node until the recording ends (without looping), `max_frames` are published, or
/// `stop` is set.
pub fn run(
    session: &Session,
    rec: SuitRecording,
    cfg: &ReplayConfig,
    stop: &AtomicBool,
) -> Result<ReplayStats, NodeError> {
    let key = cfg.prefix.person_key(&cfg.person)?;
    let replay = Replay::new(rec, &cfg.placement, cfg.looped).ok_or(NodeError::Empty)?;
    let shell = Arc::new(Mutex::new(Shell {
        replay,
        publisher: Pub::at(session, key)?,
        msg: Replay::message(&cfg.person),
        last: None,
        stats: ReplayStats::default(),
        first_at: None,
        max_frames: cfg.max_frames,
        leave_at: cfg.leave_at_s.unwrap_or(f64::INFINITY),
        pause: cfg.pause,
        done: false,
    }));
    let poisoned = |_| NodeError::Poisoned;
    match cfg.clock {
        Clock::Wall => {
            let start = Instant::now();
            loop {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let wait = {
                    let mut g = shell.lock().map_err(poisoned)?;
                    let t = start.elapsed().as_secs_f64();
                    g.at(t, Stamp::now())?;
                    if g.done {
                        break;
                    }
                    g.next_in(start.elapsed().as_secs_f64())
                };
                std::thread::sleep(Duration::from_secs_f64(wait));
            }
        }
        Clock::Twin => {
            let failure: Arc<Mutex<Option<BusError>>> = Arc::new(Mutex::new(None));
            let (sh, f2) = (shell.clone(), failure.clone());
            let _states = on_message(session, &cfg.prefix, &topics::ROBOT_STATE, move |m, _| {
                let Ok(state): Result<RobotState, _> = m else {
                    return;
                };
                let mut g = twin_bus::lock(&sh);
                // an idle twin's clock stands: its frame is repeated for a controller that
                // joined after it went out (the same message: nothing new to its inbox)
                let idle = state.mode == twin_protocol::RobotMode::Idle;
                let frames = g.stats.frames;
                let stamp = twin_bus::stamp_for(state.stepping, state.time_s);
                let r = g.at(state.time_s, stamp).and_then(|()| {
                    let repeat = idle && g.stats.frames == frames;
                    g.repeat_if(repeat)
                });
                if let Err(e) = r {
                    if let Ok(mut f) = f2.lock() {
                        *f = Some(e);
                    }
                }
            })?;
            while !stop.load(Ordering::Relaxed) {
                std::thread::park_timeout(Duration::from_millis(5));
                if let Some(e) = failure.lock().ok().and_then(|mut f| f.take()) {
                    return Err(e.into());
                }
                if shell.lock().map_err(poisoned)?.done {
                    break;
                }
            }
        }
    }
    let g = shell.lock().map_err(poisoned)?;
    Ok(g.stats)
}
