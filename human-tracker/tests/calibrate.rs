//! The suit's frame registered to the robot's base (`twin calibrate-suit`'s core): the
//! simulated operator holds the handle at six poses of the arm while a suit streams their body
//! from a frame of its own, placed at a secret transform; the poses are taken where both hold
//! still, and the fit of the hands' point against the grip from the robot's kinematics
//! recovers the transform.

use human_tracker::mvn::{encode, LiveSource, MvnSource, SourceConfig};
use human_tracker::operator::OperatorBody;
use human_tracker::placement::{hand_point, Calibration, CalibrationConfig, Hands};
use human_tracker::recording::SuitFrame;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use twin_model::{Link, Panda, Vector7, Q_START};

fn operator() -> OperatorBody {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let sc = twin_world::Scenario::from_file(format!("{root}/data/scenarios/guide-circle-yz.toml"))
        .unwrap();
    OperatorBody::new(sc.operator.as_ref().unwrap()).unwrap()
}

/// Where the suit's frame lies in the base frame: what the calibration must find.
fn secret() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(2.31, -0.87, -0.81),
        UnitQuaternion::from_euler_angles(0.015, -0.02, 2.7),
    )
}

/// The grip (the handle 0.15 m beyond the flange) at six poses of the arm.
fn grips() -> Vec<Vector3<f64>> {
    let panda = Panda::default();
    let deltas = [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.45, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-0.45, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.25, 0.0, 0.35, 0.0, 0.0, 0.0],
        [0.2, -0.25, 0.0, -0.35, 0.0, 0.25, 0.0],
        [-0.25, 0.1, 0.0, 0.15, 0.0, -0.35, 0.0],
    ];
    deltas
        .iter()
        .map(|d| {
            let q = Vector7::from(Q_START) + Vector7::from(*d);
            let flange = *panda.forward_kinematics(&q).frame(Link::Flange);
            (flange * Point3::new(0.0, 0.0, 0.15)).coords
        })
        .collect()
}

/// The operator's body at `grip` (base frame) in the suit's frame at the secret transform.
fn in_suit_frame(op: &OperatorBody, grip: &Vector3<f64>, t: f64) -> SuitFrame {
    let (placement, f) = op.frame(grip, t);
    let to_suit = secret().inverse() * placement;
    let mut out = f;
    for i in 0..17 {
        out.positions[i] = (to_suit * Point3::from(f.positions[i])).coords;
        out.orientations[i] = to_suit.rotation * f.orientations[i];
    }
    out
}

#[test]
fn the_fit_of_six_held_poses_recovers_the_suits_secret_frame() {
    let op = operator();
    let grips = grips();
    let mut source = MvnSource::new(SourceConfig {
        characters: None,
        capacity: 1,
        placement: Isometry3::identity(),
        anchor_start: false,
        height_m: 1.75,
    })
    .unwrap();
    let mut cal = Calibration::new(CalibrationConfig::default());
    let (mut buf, mut frames) = (Vec::new(), Vec::new());
    let body = op.body();
    // the suit's own scale first: the body sized as the suit sizes it
    encode::scale(
        &mut buf,
        &encode::Stamp::body(0, 0, 0),
        &encode::t_pose_origins(body),
    );
    source.datagram(&buf, 0.0, &mut frames);
    let (dwell, moving) = (1.5, 0.5);
    let mut sample = 0u32;
    let mut t = 0.0;
    for k in 0..grips.len() {
        let from = grips[k.saturating_sub(1)];
        let to = grips[k];
        let span = dwell + moving;
        for ms in 0..(span * 1000.0) as u32 {
            let s = f64::from(ms) * 1e-3;
            let a = (s / moving).min(1.0);
            let grip = from + (to - from) * a;
            cal.robot(t + s, Point3::from(grip));
            // the suit at 60 Hz
            if ms % 17 == 0 {
                let f = in_suit_frame(&op, &grip, t + s);
                let pose = encode::body_segments(body, &f);
                encode::quaternion_pose(
                    &mut buf,
                    &encode::Stamp::body(sample, (t + s) as u32 * 1000, 0),
                    &pose,
                );
                sample += 1;
                frames.clear();
                source.datagram(&buf, t + s, &mut frames);
                for f in &frames {
                    cal.suit(t + s, hand_point(&f.capsules, Hands::Both));
                }
            }
        }
        t += span;
    }
    let apart: Vec<f64> = (1..grips.len())
        .flat_map(|i| (0..i).map(move |j| (i, j)))
        .map(|(i, j)| (grips[i] - grips[j]).norm())
        .collect();
    assert_eq!(
        cal.poses().len(),
        6,
        "a pose at each dwell; grips apart {apart:?}"
    );
    let p = cal.fit().unwrap();
    let fitted = p.isometry();
    let dt = (fitted.translation.vector - secret().translation.vector).norm();
    let da = fitted.rotation.angle_to(&secret().rotation).to_degrees();
    println!(
        "recovered within {:.2} mm and {:.3} deg; residual {:.2} mm",
        dt * 1e3,
        da,
        p.residual_mm.unwrap()
    );
    // the stated tolerance: 1 mm and 0.05 deg (the hands as the receiver sizes them from the
    // suit's T-pose, the wire's single precision)
    assert!(dt < 1e-3, "{dt}");
    assert!(da < 0.05, "{da}");
    assert!(p.residual_mm.unwrap() < 1.0);
}

#[test]
fn poses_that_do_not_hold_still_or_lie_on_a_line_are_not_a_calibration() {
    let mut cal = Calibration::new(CalibrationConfig::default());
    // a hand that never holds still: no pose
    for ms in 0..5000 {
        let t = f64::from(ms) * 1e-3;
        cal.robot(t, Point3::new(0.5, 0.0, 0.4));
        cal.suit(t, Point3::new(0.1 * t, 0.0, 1.0));
    }
    assert!(cal.poses().is_empty());
    let e = cal.fit().unwrap_err();
    assert!(e.to_string().contains("at least 3"), "{e}");
}
