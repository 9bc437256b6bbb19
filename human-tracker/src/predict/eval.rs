//! How well each predictor does on captures: every frame taken as "now", each body point
//! predicted at horizons 0.1 s apart and compared with where the capture has it then. Pure:
//! recordings in, a table out (`human-tracker predict-eval` prints it).

use nalgebra::{Isometry3, Point3};
use serde::Serialize;
use twin_types::{BodyCapsule, PerSegment, Segment};
use twin_world::Histogram;

use super::{ErrorModel, Motion, Predictor, POINTS};
use crate::body::SegmentCapsule;
use crate::recording::{capsules_of, SuitRecording};

/// The horizons measured (s): 0.1 to 1.0.
pub const HORIZONS: [f64; 10] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0];

/// One predictor at one horizon over every capture.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Row {
    pub predictor: String,
    pub horizon_s: f64,
    /// Point errors (m): mean and 95th percentile (within 0.4 %) over every point of every
    /// frame, and over the hands' points alone.
    pub mean_m: f64,
    pub p95_m: f64,
    pub hands_mean_m: f64,
    pub hands_p95_m: f64,
    /// `mean_m` over constant position's at the same horizon (below 1: better).
    pub mean_vs_constant_position: f64,
    /// How often the true point lies inside its predicted capsule grown by the predictor's
    /// error model at this horizon (the shipped one); `None` for a predictor without one.
    pub coverage: Option<f64>,
    /// Point predictions compared.
    pub samples: usize,
}

/// The table, and what it was measured on.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Evaluation {
    pub captures: Vec<String>,
    pub frames: usize,
    pub rows: Vec<Row>,
}

impl Evaluation {
    /// The row of `predictor` at `horizon_s` (the nearest measured).
    pub fn row(&self, predictor: &Predictor, horizon_s: f64) -> Option<&Row> {
        let name = predictor.name();
        self.rows
            .iter()
            .filter(|r| r.predictor == name)
            .min_by(|a, b| {
                (a.horizon_s - horizon_s)
                    .abs()
                    .total_cmp(&(b.horizon_s - horizon_s).abs())
            })
    }

    /// The error model this table measured for `predictor`: its p95 at every horizon.
    pub fn error_model(&self, predictor: &Predictor) -> ErrorModel {
        let mut p95_m = [0.0; 10];
        for (k, h) in HORIZONS.iter().enumerate() {
            p95_m[k] = self.row(predictor, *h).map_or(0.0, |r| r.p95_m);
        }
        ErrorModel { p95_m }
    }

    /// The table as Markdown: one row per predictor and horizon.
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| predictor | horizon s | mean mm | p95 mm | hands mean mm | hands p95 mm | mean / constant position | coverage |\n|---|---|---|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            s.push_str(&format!(
                "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.3} | {} |\n",
                r.predictor,
                r.horizon_s,
                r.mean_m * 1e3,
                r.p95_m * 1e3,
                r.hands_mean_m * 1e3,
                r.hands_p95_m * 1e3,
                r.mean_vs_constant_position,
                r.coverage
                    .map_or("-".to_string(), |c| format!("{:.1} %", c * 100.0)),
            ));
        }
        s
    }
}

/// A capture's frames as capsules (the recording's own frame) and their times.
struct Frames {
    times: Vec<f64>,
    bodies: Vec<Vec<BodyCapsule>>,
}

fn frames_of(rec: &SuitRecording) -> Frames {
    let mut caps: PerSegment<SegmentCapsule> = [SegmentCapsule::default(); Segment::COUNT];
    let id = Isometry3::identity();
    let mut out = Frames {
        times: Vec::with_capacity(rec.frames.len()),
        bodies: Vec::with_capacity(rec.frames.len()),
    };
    for f in &rec.frames {
        capsules_of(&rec.body, f, &id, &mut caps);
        out.times.push(f.time_s);
        out.bodies
            .push(caps.iter().map(BodyCapsule::from).collect());
    }
    out
}

/// Where each point is at time `t` (linear between the frames around it); `false` past the
/// capture's end.
fn truth_at(
    frames: &Frames,
    t: f64,
    out: &mut [[f64; 3]; POINTS],
    present: &mut [bool; POINTS],
) -> bool {
    let j = frames.times.partition_point(|x| *x <= t);
    if j == 0 || j >= frames.times.len() {
        // at the last frame exactly, it is the truth; past it, none
        if j == frames.times.len() && frames.times.last() == Some(&t) {
            return fill(
                &frames.bodies[j - 1],
                &frames.bodies[j - 1],
                0.0,
                out,
                present,
            );
        }
        return false;
    }
    let (t0, t1) = (frames.times[j - 1], frames.times[j]);
    let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    fill(&frames.bodies[j - 1], &frames.bodies[j], f, out, present)
}

fn fill(
    a: &[BodyCapsule],
    b: &[BodyCapsule],
    f: f64,
    out: &mut [[f64; 3]; POINTS],
    present: &mut [bool; POINTS],
) -> bool {
    *present = [false; POINTS];
    let lerp = |x: [f64; 3], y: [f64; 3]| {
        [
            x[0] + (y[0] - x[0]) * f,
            x[1] + (y[1] - x[1]) * f,
            x[2] + (y[2] - x[2]) * f,
        ]
    };
    for ca in a {
        if let Some(cb) = b.iter().find(|c| c.segment == ca.segment) {
            let i = 2 * ca.segment.index();
            out[i] = lerp(ca.a, cb.a);
            out[i + 1] = lerp(ca.b, cb.b);
            present[i] = true;
            present[i + 1] = true;
        }
    }
    true
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The distance of `p` from the segment `a`-`b`.
fn to_segment(p: &[f64; 3], a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (p, a, b) = (Point3::from(*p), Point3::from(*a), Point3::from(*b));
    let ab = b - a;
    let l2 = ab.norm_squared();
    let s = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * s)).norm()
}

/// One figure's errors, at a flat footprint however long the captures: their sum for the
/// mean and a log-linear histogram (in mm, within 0.4 %) for the percentile.
struct Errors {
    sum: f64,
    hist: Histogram,
}

impl Errors {
    fn new() -> Self {
        Errors {
            sum: 0.0,
            hist: Histogram::new(),
        }
    }

    fn add(&mut self, e_m: f64) {
        self.sum += e_m;
        self.hist.record(e_m * 1e3);
    }

    fn len(&self) -> usize {
        self.hist.len() as usize
    }

    fn mean_m(&self) -> f64 {
        if self.hist.is_empty() {
            return f64::NAN;
        }
        self.sum / self.hist.len() as f64
    }

    fn p95_m(&self) -> f64 {
        if self.hist.is_empty() {
            return f64::NAN;
        }
        self.hist.quantile(0.95) * 1e-3
    }
}

/// Measures `predictors` on the captures (each from its own first frame; velocities over
/// `window_s`). `models` give the error model a predictor's coverage is measured with (by its
/// name); a predictor without one has no coverage. Memory does not grow with the captures'
/// length beyond their frames.
pub fn evaluate(
    captures: &[(String, SuitRecording)],
    predictors: &[Predictor],
    window_s: f64,
    models: &[(Predictor, ErrorModel)],
) -> Evaluation {
    let frames: Vec<Frames> = captures.iter().map(|(_, r)| frames_of(r)).collect();
    let n_h = HORIZONS.len();
    let errors = || (0..n_h).map(|_| Errors::new()).collect::<Vec<_>>();
    let mut all: Vec<Vec<Errors>> = predictors.iter().map(|_| errors()).collect();
    let mut hands: Vec<Vec<Errors>> = predictors.iter().map(|_| errors()).collect();
    // the radius each predictor's capsules are grown by at each horizon, and how many true
    // points they held
    let radii: Vec<Option<[f64; 10]>> = predictors
        .iter()
        .map(|p| {
            models
                .iter()
                .find(|(q, _)| q.name() == p.name())
                .map(|(_, m)| std::array::from_fn(|k| m.radius_m(HORIZONS[k])))
        })
        .collect();
    let mut inside = vec![vec![0usize; n_h]; predictors.len()];
    let is_hand = |i: usize| {
        let s = Segment::EVERY[i / 2];
        s == Segment::LeftHand || s == Segment::RightHand
    };
    let mut truth = [[0.0; 3]; POINTS];
    let mut present = [false; POINTS];
    let mut radius = [0.0; Segment::COUNT];
    for fr in &frames {
        let mut motion = Motion::new(window_s);
        for (k, body) in fr.bodies.iter().enumerate() {
            let t = fr.times[k];
            motion.push(t, body);
            for c in body {
                radius[c.segment.index()] = c.radius;
            }
            for (hk, h) in HORIZONS.iter().enumerate() {
                if !truth_at(fr, t + h, &mut truth, &mut present) {
                    break;
                }
                for (pk, p) in predictors.iter().enumerate() {
                    let mut predicted = [[f64::NAN; 3]; POINTS];
                    motion.predict(*p, *h, &mut predicted);
                    for i in 0..POINTS {
                        if !present[i] || predicted[i][0].is_nan() {
                            continue;
                        }
                        let e = dist(&predicted[i], &truth[i]);
                        all[pk][hk].add(e);
                        if is_hand(i) {
                            hands[pk][hk].add(e);
                        }
                        if let Some(r) = &radii[pk] {
                            let (a, b) = (i & !1, i | 1);
                            let d = to_segment(&truth[i], &predicted[a], &predicted[b]);
                            if d <= radius[i / 2] + r[hk] {
                                inside[pk][hk] += 1;
                            }
                        }
                    }
                }
            }
        }
    }
    let cp = predictors
        .iter()
        .position(|p| *p == Predictor::ConstantPosition);
    let mut rows = Vec::new();
    for (pk, p) in predictors.iter().enumerate() {
        for (hk, h) in HORIZONS.iter().enumerate() {
            let samples = all[pk][hk].len();
            let m = all[pk][hk].mean_m();
            rows.push(Row {
                predictor: p.name(),
                horizon_s: *h,
                mean_m: m,
                p95_m: all[pk][hk].p95_m(),
                hands_mean_m: hands[pk][hk].mean_m(),
                hands_p95_m: hands[pk][hk].p95_m(),
                mean_vs_constant_position: cp.map_or(f64::NAN, |c| m / all[c][hk].mean_m()),
                coverage: radii[pk]
                    .filter(|_| samples > 0)
                    .map(|_| inside[pk][hk] as f64 / samples as f64),
                samples,
            });
        }
    }
    Evaluation {
        captures: captures.iter().map(|(n, _)| n.clone()).collect(),
        frames: frames.iter().map(|f| f.times.len()).sum(),
        rows,
    }
}
