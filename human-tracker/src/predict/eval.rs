//! How well each predictor does on captures: every frame taken as "now", each body point
//! predicted at horizons 0.1 s apart and compared with where the capture has it then. Pure:
//! recordings in, a table out (`human-tracker predict-eval` prints it).

use nalgebra::{Isometry3, Point3};
use serde::Serialize;
use twin_types::{BodyCapsule, PerSegment, Segment};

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
    /// Point errors (m): mean and 95th percentile over every point of every frame, and over
    /// the hands' points alone.
    pub mean_m: f64,
    pub p95_m: f64,
    pub hands_mean_m: f64,
    pub hands_p95_m: f64,
    /// `mean_m` over constant position's at the same horizon (below 1: better).
    pub mean_vs_constant_position: f64,
    /// How often the true point lies inside its predicted capsule grown by the predictor's
    /// error model at this horizon (the shipped one where there is one, else this table's own
    /// p95); `None` without a model.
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

fn mean(v: &[f32]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.iter().map(|x| *x as f64).sum::<f64>() / v.len() as f64
}

fn p95(v: &mut [f32]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = ((v.len() - 1) as f64 * 0.95).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    *x as f64
}

/// Measures `predictors` on the captures (each from its own first frame; velocities over
/// `window_s`). `models` give the error model a predictor's coverage is measured with (by its
/// name); a predictor without one is measured against this table's own p95.
pub fn evaluate(
    captures: &[(String, SuitRecording)],
    predictors: &[Predictor],
    window_s: f64,
    models: &[(Predictor, ErrorModel)],
) -> Evaluation {
    let frames: Vec<Frames> = captures.iter().map(|(_, r)| frames_of(r)).collect();
    let n_h = HORIZONS.len();
    // errors per predictor and horizon, all points and hands; and for coverage, each sample's
    // distance from the predicted capsule's axis less the capsule's radius
    let mut all = vec![vec![Vec::<f32>::new(); n_h]; predictors.len()];
    let mut hands = vec![vec![Vec::<f32>::new(); n_h]; predictors.len()];
    let mut outside = vec![vec![Vec::<f32>::new(); n_h]; predictors.len()];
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
                        let e = dist(&predicted[i], &truth[i]) as f32;
                        all[pk][hk].push(e);
                        if is_hand(i) {
                            hands[pk][hk].push(e);
                        }
                        let (a, b) = (i & !1, i | 1);
                        let d = to_segment(&truth[i], &predicted[a], &predicted[b]) - radius[i / 2];
                        outside[pk][hk].push(d as f32);
                    }
                }
            }
        }
    }
    let mut rows = Vec::new();
    let cp_means: Vec<f64> = (0..n_h)
        .map(|hk| {
            predictors
                .iter()
                .position(|p| *p == Predictor::ConstantPosition)
                .map_or(f64::NAN, |pk| mean(&all[pk][hk]))
        })
        .collect();
    for (pk, p) in predictors.iter().enumerate() {
        let mut own = [0.0; 10];
        for hk in 0..n_h {
            own[hk] = p95(&mut all[pk][hk].clone());
        }
        let model = models
            .iter()
            .find(|(q, _)| q.name() == p.name())
            .map(|(_, m)| *m)
            .unwrap_or(ErrorModel { p95_m: own });
        for (hk, h) in HORIZONS.iter().enumerate() {
            let samples = all[pk][hk].len();
            let m = mean(&all[pk][hk]);
            let r = model.radius_m(*h) as f32;
            let inside = outside[pk][hk].iter().filter(|d| **d <= r).count();
            rows.push(Row {
                predictor: p.name(),
                horizon_s: *h,
                mean_m: m,
                p95_m: own[hk],
                hands_mean_m: mean(&hands[pk][hk]),
                hands_p95_m: p95(&mut hands[pk][hk]),
                mean_vs_constant_position: m / cp_means[hk],
                coverage: (samples > 0).then(|| inside as f64 / samples as f64),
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
