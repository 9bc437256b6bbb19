//! Motion prediction: each predictor exact on the motion it assumes, bad names refused with
//! what was wrong, and on the shipped captures the shipped error models measured again, the
//! default predictor's grown capsules holding the true point in at least 95 % of the samples
//! and its mean error at 0.5 s at most 0.85x constant position's.

use human_tracker::predict::{eval, Motion, Predictor, PredictorError, DEFAULT, POINTS, SHIPPED};
use human_tracker::{load_recording, ImportOptions};
use twin_types::{BodyCapsule, Segment};

/// A body whose every point is at `p(t)`, each capsule's ends 0.1 m apart along z.
fn body(p: [f64; 3]) -> Vec<BodyCapsule> {
    Segment::EVERY
        .iter()
        .enumerate()
        .map(|(k, s)| BodyCapsule {
            segment: *s,
            a: [p[0] + k as f64, p[1], p[2]],
            b: [p[0] + k as f64, p[1], p[2] + 0.1],
            radius: 0.05,
        })
        .collect()
}

/// The motion after frames of `path` at 30 Hz up to `t_end`.
fn motion(path: impl Fn(f64) -> [f64; 3], t_end: f64) -> Motion {
    let mut m = Motion::default();
    let n = (t_end * 30.0).round() as usize;
    for i in 0..=n {
        let t = i as f64 / 30.0;
        m.push(t, &body(path(t)));
    }
    m
}

fn error(m: &Motion, p: Predictor, h: f64, truth: [f64; 3]) -> f64 {
    let mut out = [[f64::NAN; 3]; POINTS];
    assert!(m.predict(p, h, &mut out));
    let want = body(truth);
    let mut worst: f64 = 0.0;
    for c in &want {
        let i = 2 * c.segment.index();
        for (got, want) in [(out[i], c.a), (out[i + 1], c.b)] {
            let d = ((got[0] - want[0]).powi(2)
                + (got[1] - want[1]).powi(2)
                + (got[2] - want[2]).powi(2))
            .sqrt();
            worst = worst.max(d);
        }
    }
    worst
}

#[test]
fn each_predictor_is_exact_on_the_motion_it_assumes() {
    // walking at 1.2 m/s along x
    let walk = |t: f64| [1.2 * t, 0.3, 0.0];
    let m = motion(walk, 2.0);
    assert!(error(&m, Predictor::ConstantVelocity, 0.5, walk(2.5)) < 1e-9);
    assert!(error(&m, Predictor::ConstantAcceleration, 0.5, walk(2.5)) < 1e-9);
    assert!((error(&m, Predictor::ConstantPosition, 0.5, walk(2.5)) - 0.6).abs() < 1e-9);
    // the damped velocity goes v tau (1 - e^(-h / tau)) of the way
    let tau = 0.5;
    let d = 1.2 * tau * (1.0 - (-0.5f64 / tau).exp());
    let damped = Predictor::DampedVelocity { tau_s: tau };
    assert!((error(&m, damped, 0.5, walk(2.0)) - d).abs() < 1e-9);
    // speeding up at 2 m/s^2: only constant acceleration has it
    let push = |t: f64| [0.4 * t + t * t, 0.0, 0.1];
    let m = motion(push, 1.0);
    let ca = error(&m, Predictor::ConstantAcceleration, 0.3, push(1.3));
    assert!(ca < 1e-9, "constant acceleration off by {ca} m");
    let cv = error(&m, Predictor::ConstantVelocity, 0.3, push(1.3));
    assert!(
        cv > 0.05,
        "constant velocity misses the acceleration: {cv} m"
    );
    // one frame: nothing to difference, the person stays
    let mut one = Motion::default();
    one.push(0.0, &body([1.0, 2.0, 3.0]));
    assert!(error(&one, Predictor::ConstantAcceleration, 0.5, [1.0, 2.0, 3.0]) < 1e-12);
    // nothing yet: no prediction
    assert!(!Motion::default().predict(DEFAULT, 0.5, &mut [[0.0; 3]; POINTS]));
}

#[test]
fn a_frame_back_in_time_restarts_the_history() {
    let mut m = motion(|t| [1.0 * t, 0.0, 0.0], 1.0);
    assert!(m.len() > 1);
    // a recording that looped: its first frame again
    m.push(0.0, &body([0.0, 0.0, 0.0]));
    assert_eq!(m.len(), 1);
    assert!(error(&m, Predictor::ConstantVelocity, 0.5, [0.0, 0.0, 0.0]) < 1e-12);
}

#[test]
fn predictor_names_parse_and_bad_ones_are_named() {
    for p in Predictor::ALL {
        assert_eq!(p.name().parse::<Predictor>().unwrap(), p);
    }
    assert_eq!(
        "damped-velocity:0.3".parse::<Predictor>().unwrap(),
        Predictor::DampedVelocity { tau_s: 0.3 }
    );
    let e = "kalman".parse::<Predictor>().unwrap_err();
    assert_eq!(e, PredictorError::Unknown("kalman".into()));
    assert!(e.to_string().contains("constant-velocity"), "{e}");
    for bad in [
        "damped-velocity:-1",
        "damped-velocity:x",
        "damped-velocity:inf",
    ] {
        assert!(
            matches!(
                bad.parse::<Predictor>(),
                Err(PredictorError::TimeConstant(_))
            ),
            "{bad}"
        );
    }
}

/// The shipped captures, as `predict-eval` reads them.
fn shipped() -> Vec<(String, human_tracker::SuitRecording)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/humans");
    ["test_mocapbank.bvh", "walk_bvhtools.bvh"]
        .iter()
        .map(|f| {
            let rec = load_recording(dir.join(f), &ImportOptions::default()).unwrap();
            (f.to_string(), rec)
        })
        .collect()
}

#[test]
fn on_the_shipped_captures_the_default_predictor_meets_its_targets() {
    let captures = shipped();
    let e = eval::evaluate(
        &captures,
        &Predictor::ALL,
        human_tracker::predict::WINDOW_S,
        &SHIPPED,
    );
    assert_eq!(e.frames, 455 + 7184);
    // the shipped error models are this table's p95, rounded up to the millimetre (the
    // histogram's value in mm, times 1e-3, may lie a rounding above it)
    for (p, model) in SHIPPED {
        let measured = e.error_model(&p);
        for k in 0..10 {
            let (shipped, now) = (model.p95_m[k], measured.p95_m[k]);
            assert!(
                shipped >= now - 1e-9 && shipped - now <= 1e-3 + 1e-9,
                "{p} at {:.1} s: shipped {shipped} m, measured {now} m",
                0.1 * (k + 1) as f64
            );
        }
    }
    // the default: its grown capsules hold the true point, and it beats standing still
    for h in eval::HORIZONS {
        let r = e.row(&DEFAULT, h).unwrap();
        let coverage = r.coverage.unwrap();
        assert!(coverage >= 0.95, "{DEFAULT} at {h} s covers {coverage}");
    }
    let r = e.row(&DEFAULT, 0.5).unwrap();
    assert!(
        r.mean_vs_constant_position <= 0.85,
        "{DEFAULT} at 0.5 s: {}x constant position",
        r.mean_vs_constant_position
    );
    // and the default is the best of the four at 0.5 s by mean and by p95
    for p in Predictor::ALL {
        let q = e.row(&p, 0.5).unwrap();
        assert!(
            r.mean_m <= q.mean_m && r.p95_m <= q.p95_m,
            "{p}: {q:?} against {r:?}"
        );
    }
}
