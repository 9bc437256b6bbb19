//! Where a person will be: each body point's position predicted over a horizon from their last
//! frames, and how far off that prediction is measured to be. Pure, and allocation-free per
//! frame (a fixed ring of recent frames per person).
//!
//! The points are the two end points of each of the 17 capsules. Four predictors, each the
//! start of the thesis's first future work (section 4.2: the null space optimised over where
//! people are going, not only where they are):
//! - constant position: the person stays where last seen (what a one-step method assumes);
//! - constant velocity: every point goes on at its velocity;
//! - damped velocity: the velocity decays with a time constant (people stop, turn, reach and
//!   come back: a point's motion is seldom kept up for long);
//! - constant acceleration: the velocity's change goes on as well.
//!
//! Velocities are differences over [`Motion::window_s`] rather than between consecutive frames,
//! so a 240 Hz suit's jitter is not amplified; accelerations over two such windows. The
//! uncertainty a prediction carries is the predictor's measured error ([`ErrorModel`]), not a
//! guess: `human-tracker predict-eval` measures it on captures and the shipped tables come
//! from the shipped captures.

use std::fmt;
use std::str::FromStr;

use twin_types::{BodyCapsule, Segment};

/// Body points a person is predicted by: each capsule's two end points.
pub const POINTS: usize = 2 * Segment::COUNT;

/// Frames kept per person: enough for two differencing windows at 240 Hz and 0.03 s.
pub const HISTORY: usize = 16;

/// The default differencing window (s): 0.1 s, three frames of a 30 fps capture, long enough
/// that a suit's per-frame jitter does not dominate the velocity, short enough to follow a
/// turn.
pub const WINDOW_S: f64 = 0.1;

/// The damped-velocity predictor's default time constant (s): between 0.2 s (p95 586 mm at
/// 0.5 s, mean 0.73x constant position's) and 1.2 s (653 mm, 0.60x), the mean and the tail
/// balanced on the shipped captures.
pub const DAMPING_TAU_S: f64 = 0.5;

/// The predictor a controller uses unless told otherwise (see [`SHIPPED`] for why).
pub const DEFAULT: Predictor = Predictor::DampedVelocity {
    tau_s: DAMPING_TAU_S,
};

/// How a person's motion is extrapolated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Predictor {
    ConstantPosition,
    ConstantVelocity,
    /// The velocity decays as `exp(-t / tau_s)`: a point moves `v tau (1 - exp(-h / tau))`.
    DampedVelocity {
        tau_s: f64,
    },
    ConstantAcceleration,
}

impl Predictor {
    /// Every predictor (the damped one at its default time constant), baseline first.
    pub const ALL: [Predictor; 4] = [
        Predictor::ConstantPosition,
        Predictor::ConstantVelocity,
        Predictor::DampedVelocity {
            tau_s: DAMPING_TAU_S,
        },
        Predictor::ConstantAcceleration,
    ];

    /// The names [`Predictor::from_str`] takes.
    pub const NAMES: [&'static str; 4] = [
        "constant-position",
        "constant-velocity",
        "damped-velocity",
        "constant-acceleration",
    ];

    /// The predictor's name (`damped-velocity:TAU` off its default time constant).
    pub fn name(&self) -> String {
        match self {
            Predictor::DampedVelocity { tau_s } if *tau_s != DAMPING_TAU_S => {
                format!("damped-velocity:{tau_s}")
            }
            p => Self::NAMES[p.index()].to_string(),
        }
    }

    fn index(&self) -> usize {
        match self {
            Predictor::ConstantPosition => 0,
            Predictor::ConstantVelocity => 1,
            Predictor::DampedVelocity { .. } => 2,
            Predictor::ConstantAcceleration => 3,
        }
    }

    /// The displacement after `h` seconds of a point at velocity `v` and acceleration `a`.
    fn displacement(&self, v: [f64; 3], a: [f64; 3], h: f64) -> [f64; 3] {
        let (kv, ka) = match *self {
            Predictor::ConstantPosition => (0.0, 0.0),
            Predictor::ConstantVelocity => (h, 0.0),
            Predictor::DampedVelocity { tau_s } => (tau_s * (1.0 - (-h / tau_s).exp()), 0.0),
            Predictor::ConstantAcceleration => (h, 0.5 * h * h),
        };
        [
            kv * v[0] + ka * a[0],
            kv * v[1] + ka * a[1],
            kv * v[2] + ka * a[2],
        ]
    }
}

impl fmt::Display for Predictor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

/// A predictor name that names none.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PredictorError {
    #[error("`{0}` is not a predictor: one of constant-position, constant-velocity, damped-velocity[:TAU_S], constant-acceleration")]
    Unknown(String),
    #[error("`{0}`: the damped velocity's time constant must be a positive number of seconds")]
    TimeConstant(String),
}

impl FromStr for Predictor {
    type Err = PredictorError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (name, arg) = match s.split_once(':') {
            Some((n, a)) => (n, Some(a)),
            None => (s, None),
        };
        match (name, arg) {
            ("constant-position", None) => Ok(Predictor::ConstantPosition),
            ("constant-velocity", None) => Ok(Predictor::ConstantVelocity),
            ("constant-acceleration", None) => Ok(Predictor::ConstantAcceleration),
            ("damped-velocity", None) => Ok(Predictor::DampedVelocity {
                tau_s: DAMPING_TAU_S,
            }),
            ("damped-velocity", Some(a)) => match a.parse::<f64>() {
                Ok(tau_s) if tau_s.is_finite() && tau_s > 0.0 => {
                    Ok(Predictor::DampedVelocity { tau_s })
                }
                _ => Err(PredictorError::TimeConstant(s.to_string())),
            },
            _ => Err(PredictorError::Unknown(s.to_string())),
        }
    }
}

/// One person's recent frames: the body points and their times, newest last.
#[derive(Debug, Clone)]
pub struct Motion {
    times: [f64; HISTORY],
    points: [[[f64; 3]; POINTS]; HISTORY],
    /// Which points a frame had (a body may lack segments).
    present: [[bool; POINTS]; HISTORY],
    len: usize,
    head: usize,
    /// The differencing window (s).
    pub window_s: f64,
}

impl Default for Motion {
    fn default() -> Self {
        Self::new(WINDOW_S)
    }
}

impl Motion {
    /// No frames yet; velocities differenced over `window_s`.
    pub fn new(window_s: f64) -> Self {
        Motion {
            times: [0.0; HISTORY],
            points: [[[0.0; 3]; POINTS]; HISTORY],
            present: [[false; POINTS]; HISTORY],
            len: 0,
            head: 0,
            window_s,
        }
    }

    /// Forgets every frame (a person who left, a recording that looped).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Takes a frame at `time_s`: each capsule's end points at its segment's place. A frame not
    /// after the newest (a repeat, or time running back) restarts the history with it.
    pub fn push(&mut self, time_s: f64, capsules: &[BodyCapsule]) {
        let after = self.len == 0
            || time_s.partial_cmp(&self.times[self.newest()]) == Some(std::cmp::Ordering::Greater);
        if !after {
            self.clear();
        }
        let at = (self.head + self.len) % HISTORY;
        self.times[at] = time_s;
        self.present[at] = [false; POINTS];
        for c in capsules {
            let i = 2 * c.segment.index();
            self.points[at][i] = c.a;
            self.points[at][i + 1] = c.b;
            self.present[at][i] = true;
            self.present[at][i + 1] = true;
        }
        if self.len < HISTORY {
            self.len += 1;
        } else {
            self.head = (self.head + 1) % HISTORY;
        }
    }

    /// Frames held.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The newest frame's time (s), if any.
    pub fn time_s(&self) -> Option<f64> {
        (self.len > 0).then(|| self.times[self.newest()])
    }

    fn newest(&self) -> usize {
        (self.head + self.len - 1) % HISTORY
    }

    /// The slot `back` frames before the newest.
    fn slot(&self, back: usize) -> usize {
        (self.head + self.len - 1 - back) % HISTORY
    }

    /// How many frames back the frame nearest `window_s` before `from` lies (at least one).
    fn frames_back(&self, from: usize) -> Option<usize> {
        let t0 = self.times[self.slot(from)];
        let mut best: Option<(usize, f64)> = None;
        for back in 1..self.len - from {
            let age = t0 - self.times[self.slot(from + back)];
            match best {
                Some((_, a)) if (age - self.window_s).abs() >= (a - self.window_s).abs() => break,
                _ => best = Some((back, age)),
            }
        }
        best.map(|(b, _)| b)
    }

    /// Every point's predicted position `horizon_s` after the newest frame, into `out`; the
    /// points the newest frame lacks are left as they are. Fewer frames than a predictor needs
    /// fall back to the next simpler one (constant position with one frame). `false` with no
    /// frames.
    #[allow(clippy::needless_range_loop)] // a point's index runs through every frame's arrays
    pub fn predict(
        &self,
        predictor: Predictor,
        horizon_s: f64,
        out: &mut [[f64; 3]; POINTS],
    ) -> bool {
        if self.len == 0 {
            return false;
        }
        let s0 = self.newest();
        let k1 = self.frames_back(0);
        let k2 = k1.and_then(|k| self.frames_back(k).map(|k2| (k, k + k2)));
        for i in 0..POINTS {
            if !self.present[s0][i] {
                continue;
            }
            let p0 = self.points[s0][i];
            let vel = |from: usize, to: usize| -> Option<[f64; 3]> {
                let (a, b) = (self.slot(from), self.slot(to));
                if !(self.present[a][i] && self.present[b][i]) {
                    return None;
                }
                let dt = self.times[a] - self.times[b];
                let (pa, pb) = (self.points[a][i], self.points[b][i]);
                Some([
                    (pa[0] - pb[0]) / dt,
                    (pa[1] - pb[1]) / dt,
                    (pa[2] - pb[2]) / dt,
                ])
            };
            let v = k1.and_then(|k| vel(0, k)).unwrap_or([0.0; 3]);
            // the acceleration from the two windows' velocities (each of its window's middle)
            let a = match k2 {
                Some((k, kk)) => match (vel(0, k), vel(k, kk)) {
                    (Some(va), Some(vb)) => {
                        let dt = 0.5 * (self.times[self.slot(0)] - self.times[self.slot(kk)]);
                        [
                            (va[0] - vb[0]) / dt,
                            (va[1] - vb[1]) / dt,
                            (va[2] - vb[2]) / dt,
                        ]
                    }
                    _ => [0.0; 3],
                },
                None => [0.0; 3],
            };
            // with an acceleration, the velocity carried from the window's middle to now
            let v = match (predictor, k1) {
                (Predictor::ConstantAcceleration, Some(k)) => {
                    let half = 0.5 * (self.times[self.slot(0)] - self.times[self.slot(k)]);
                    [v[0] + a[0] * half, v[1] + a[1] * half, v[2] + a[2] * half]
                }
                _ => v,
            };
            let d = predictor.displacement(v, a, horizon_s);
            out[i] = [p0[0] + d[0], p0[1] + d[1], p0[2] + d[2]];
        }
        true
    }
}

/// A predictor's measured error: the 95th percentile of a point's distance from where it was
/// predicted, at horizons 0.1 s apart; the radius a predicted capsule is grown by so that it
/// holds the true point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorModel {
    /// The error (m) at 0.1, 0.2, ... 1.0 s.
    pub p95_m: [f64; 10],
}

impl ErrorModel {
    /// The radius (m) at `horizon_s`: the measured error interpolated linearly (0 at 0 s), and
    /// past 1 s extended along its last slope.
    pub fn radius_m(&self, horizon_s: f64) -> f64 {
        let h = horizon_s.max(0.0);
        let x = h / 0.1;
        let k = x.floor() as usize;
        let at = |i: usize| if i == 0 { 0.0 } else { self.p95_m[i - 1] };
        if k >= 10 {
            let slope = self.p95_m[9] - self.p95_m[8];
            return self.p95_m[9] + slope * (x - 10.0);
        }
        let f = x - k as f64;
        at(k) + (at(k + 1) - at(k)) * f
    }
}

pub mod eval;

/// The shipped predictors' error models: each one's p95 point error at 0.1 to 1.0 s, measured
/// by `human-tracker predict-eval data/humans/test_mocapbank.bvh data/humans/walk_bvhtools.bvh`
/// (a person standing, stepping and crouching, and 239 s of walking, turning and stopping;
/// velocities over [`WINDOW_S`]), rounded up to the millimetre. A test measures them again on
/// the same captures.
///
/// The default predictor follows from that table: damped velocity (tau 0.5 s) has the
/// smallest mean error and the smallest p95 of the four at 0.5 s (0.62x constant position's
/// mean; constant acceleration is worse than standing still past 0.4 s).
pub const SHIPPED: [(Predictor, ErrorModel); 4] = [
    (
        Predictor::ConstantPosition,
        ErrorModel {
            p95_m: [
                0.169, 0.327, 0.475, 0.618, 0.754, 0.878, 0.998, 1.108, 1.204, 1.292,
            ],
        },
    ),
    (
        Predictor::ConstantVelocity,
        ErrorModel {
            p95_m: [
                0.087, 0.224, 0.379, 0.546, 0.722, 0.890, 1.044, 1.188, 1.300, 1.380,
            ],
        },
    ),
    (
        Predictor::DampedVelocity {
            tau_s: DAMPING_TAU_S,
        },
        ErrorModel {
            p95_m: [
                0.085, 0.211, 0.345, 0.475, 0.602, 0.722, 0.834, 0.938, 1.028, 1.100,
            ],
        },
    ),
    (
        Predictor::ConstantAcceleration,
        ErrorModel {
            p95_m: [
                0.096, 0.303, 0.614, 1.014, 1.484, 2.056, 2.728, 3.496, 4.368, 5.328,
            ],
        },
    ),
];
