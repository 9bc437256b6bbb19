//! The BVH reader on the shipped capture and on a file made by hand with a different rotation
//! order per joint and 6-channel joints (positions in place of the offset), checked against
//! forward kinematics written out independently; and every kind of bad input named.

use human_tracker::{Bvh, BvhError};
use nalgebra::{Matrix3, Vector3};

/// A rotation about one axis by `deg` degrees, written out (not through nalgebra's builders).
fn axis_rotation(axis: char, deg: f64) -> Matrix3<f64> {
    let (s, c) = deg.to_radians().sin_cos();
    match axis {
        'X' => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
        'Y' => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
        _ => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
    }
}

const HAND_MADE: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 1.0 2.0 3.0
  CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
  JOINT Spine
  {
    OFFSET 0.0 10.0 0.5
    CHANNELS 3 Xrotation Zrotation Yrotation
    JOINT Arm
    {
      OFFSET 5.0 0.0 0.0
      CHANNELS 6 Zrotation Xposition Yrotation Yposition Zposition Xrotation
      End Site
      {
        OFFSET 0.0 -7.0 0.0
      }
    }
  }
  JOINT Leg
  {
    OFFSET -2.0 -1.0 0.0
    CHANNELS 3 Yrotation Xrotation Zrotation
  }
}
MOTION
Frames: 2
Frame Time: 0.01
0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0
10.5 20.25 -3.0 30 -45 60 15 -20 25 35 4.0 -50 6.0 -1.5 70 -10 80 5
";

#[test]
fn per_joint_rotation_orders_and_position_channels_follow_the_format() {
    let bvh = Bvh::from_str(HAND_MADE, "hand-made").unwrap();
    assert_eq!(bvh.joints.len(), 4);
    assert_eq!(bvh.frames(), 2);
    assert_eq!(bvh.channels(), 18);
    assert_eq!(bvh.frame_time, 0.01);
    let poses = bvh.poses(1);
    // the same chain by hand: position channels replace the offset, rotations compose in the
    // order listed
    let rot = |spec: &[(char, f64)]| {
        spec.iter()
            .fold(Matrix3::identity(), |r, (a, d)| r * axis_rotation(*a, *d))
    };
    let hips_r = rot(&[('Y', 30.0), ('X', -45.0), ('Z', 60.0)]);
    let hips_p = Vector3::new(10.5, 20.25, -3.0);
    let spine_r = hips_r * rot(&[('X', 15.0), ('Z', -20.0), ('Y', 25.0)]);
    let spine_p = hips_p + hips_r * Vector3::new(0.0, 10.0, 0.5);
    // Arm: Zrotation 35, Xposition 4, Yrotation -50, Yposition 6, Zposition -1.5, Xrotation 70
    let arm_r = spine_r * rot(&[('Z', 35.0), ('Y', -50.0), ('X', 70.0)]);
    let arm_p = spine_p + spine_r * Vector3::new(4.0, 6.0, -1.5);
    let leg_r = hips_r * rot(&[('Y', -10.0), ('X', 80.0), ('Z', 5.0)]);
    let leg_p = hips_p + hips_r * Vector3::new(-2.0, -1.0, 0.0);
    for (j, (p, r)) in [
        (hips_p, hips_r),
        (spine_p, spine_r),
        (arm_p, arm_r),
        (leg_p, leg_r),
    ]
    .iter()
    .enumerate()
    {
        let got = &poses[j];
        assert!(
            (got.translation.vector - p).norm() < 1e-12,
            "{}: {} vs {p}",
            bvh.joints[j].name,
            got.translation.vector
        );
        let m = got.rotation.to_rotation_matrix().into_inner();
        assert!((m - r).amax() < 1e-12, "{}", bvh.joints[j].name);
    }
    // the End Site closes the arm's chain
    assert_eq!(bvh.joints[2].end_site, Some([0.0, -7.0, 0.0]));
    // frame 0: every channel zero; the root's offset is replaced by its position channels
    let rest = bvh.poses(0);
    assert!(rest[0].translation.vector.norm() < 1e-15);
    assert!((rest[1].translation.vector - Vector3::new(0.0, 10.0, 0.5)).norm() < 1e-15);
}

fn shipped() -> Bvh {
    Bvh::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/humans/test_mocapbank.bvh"
    ))
    .unwrap()
}

#[test]
fn the_shipped_capture_reads_whole() {
    let bvh = shipped();
    assert_eq!(bvh.frames(), 455);
    assert_eq!(bvh.joints.len(), 19);
    assert!((1.0 / bvh.frame_time - 30.0).abs() < 1e-3);
    for name in [
        "Hips",
        "Chest",
        "LeftShoulder",
        "RightKnee",
        "Head",
        "LeftAnkle",
    ] {
        assert!(bvh.joint(name).is_some(), "{name}");
    }
    // a person in centimetres: the rest skeleton is between 1 and 2.2 m tall
    let points = bvh.rest_points();
    let (lo, hi) = points.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p.y), hi.max(p.y))
    });
    assert!((100.0..220.0).contains(&(hi - lo)), "{} cm", hi - lo);
    // forward kinematics keeps every bone's length in every frame
    let mut poses = vec![nalgebra::Isometry3::identity(); bvh.joints.len()];
    for f in [0, 200, 454] {
        bvh.poses_into(f, &mut poses);
        for (j, joint) in bvh.joints.iter().enumerate() {
            if let Some(p) = joint.parent {
                let bone = (poses[j].translation.vector - poses[p].translation.vector).norm();
                let rest = Vector3::from(joint.offset).norm();
                assert!((bone - rest).abs() < 1e-9, "{} in frame {f}", joint.name);
            }
        }
    }
}

fn error_of(text: &str) -> BvhError {
    Bvh::from_str(text, "bad.bvh").unwrap_err()
}

#[test]
fn bad_files_are_named_with_line_frame_and_channel() {
    // a broken hierarchy: a missing brace
    let broken = HAND_MADE.replacen("  JOINT Leg\n  {", "  JOINT Leg\n", 1);
    let e = error_of(&broken);
    assert!(matches!(e, BvhError::Syntax { .. }), "{e}");
    assert!(e.to_string().contains("bad.bvh:"), "{e}");
    // a frame with a value too few
    let short = HAND_MADE.replace("80 5\n", "80\n");
    match error_of(&short) {
        BvhError::FrameLength {
            frame,
            line,
            expected,
            got,
            ..
        } => assert_eq!((frame, line, expected, got), (1, 30, 18, 17)),
        e => panic!("{e}"),
    }
    // a value that is not a number: the joint and channel are named
    let nan = HAND_MADE.replace("35 4.0 -50", "35 nan -50");
    let e = error_of(&nan);
    match &e {
        BvhError::BadValue { joint, channel, .. } => {
            assert_eq!((joint.as_str(), *channel), ("Arm", "Xposition"))
        }
        e => panic!("{e}"),
    }
    // four channels, an unknown channel, a wrong frame count
    let four = HAND_MADE.replace(
        "CHANNELS 3 Xrotation Zrotation Yrotation",
        "CHANNELS 4 Xrotation Zrotation Yrotation Xrotation",
    );
    assert!(matches!(
        error_of(&four),
        BvhError::ChannelCount { count: 4, .. }
    ));
    let unknown = HAND_MADE.replace(
        "Yrotation Xrotation Zrotation\n  }",
        "Yrotation Wrotation Zrotation\n  }",
    );
    assert!(matches!(
        error_of(&unknown),
        BvhError::UnknownChannel { .. }
    ));
    let count = HAND_MADE.replace("Frames: 2", "Frames: 3");
    assert!(matches!(
        error_of(&count),
        BvhError::FrameCount {
            declared: 3,
            found: 2,
            ..
        }
    ));
    // empty and truncated files
    assert!(matches!(error_of(""), BvhError::Syntax { .. }));
    let cut = &HAND_MADE[..HAND_MADE.find("MOTION").unwrap()];
    assert!(matches!(error_of(cut), BvhError::Syntax { .. }));
    assert!(matches!(
        Bvh::from_file("/nonexistent/x.bvh"),
        Err(BvhError::Io { .. })
    ));
}
