//! The fusion filter: on real foot-mounted IMUs against optical motion capture (the shipped
//! gaitmap example walk), and on a suit recording imported from BVH with sensor noise and bias.

use human_tracker::fusion::{fuse_recording, initial_orientation, Mahony, MahonyParams};
use human_tracker::imu::{ImuSample, SensorNoise};
use human_tracker::validate::{foot_pitch, Foot};
use human_tracker::{import_bvh, Bvh, ImportOptions};
use nalgebra::{UnitQuaternion, Vector3};

fn data(path: &str) -> String {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/");
    std::fs::read_to_string(format!("{root}{path}")).unwrap()
}

#[test]
fn the_foot_pitch_follows_motion_capture_within_5_degrees_rms() {
    let (imu, mocap, events) = (
        data("imu/imu_sample.csv"),
        data("imu/mocap_sample.csv"),
        data("imu/stride_events_sample.csv"),
    );
    for foot in [Foot::Left, Foot::Right] {
        let r = foot_pitch(
            &imu,
            &mocap,
            &events,
            foot,
            204.8,
            100.0,
            &MahonyParams::default(),
        )
        .unwrap();
        println!(
            "{foot:?} foot: pitch RMS {:.2} deg, max {:.1} deg over {} samples (pitch {:.0}..{:.0} deg)",
            r.rms_deg, r.max_deg, r.samples, r.range_deg.0, r.range_deg.1
        );
        // a real walk: the pitch swings over tens of degrees
        assert!(r.range_deg.1 - r.range_deg.0 > 60.0);
        assert!(r.samples > 3000);
        assert!(r.rms_deg < 5.0, "{foot:?}: {r:?}");
        // for the record: integrating the gyroscope alone (no correction) over this 39 s walk;
        // it drifts without bound over longer ones
        let gyro_only = MahonyParams {
            kp: 0.0,
            ..MahonyParams::default()
        };
        let g = foot_pitch(&imu, &mocap, &events, foot, 204.8, 100.0, &gyro_only).unwrap();
        println!("{foot:?} foot, gyroscope alone: RMS {:.2} deg", g.rms_deg);
    }
}

#[test]
fn a_tilted_still_sensor_converges_to_gravity_and_north() {
    let truth = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
    let field = Vector3::new(60f64.to_radians().cos(), 0.0, -60f64.to_radians().sin());
    let s = ImuSample {
        acc: truth.inverse() * Vector3::new(0.0, 0.0, 9.81),
        gyro: Vector3::zeros(),
        mag: truth.inverse() * field,
    };
    // exact from one sample
    assert!(initial_orientation(&s, true).angle_to(&truth) < 1e-9);
    // and from a wrong start, by the filter's pull
    let mut f = Mahony::from_sample(&s, MahonyParams::default());
    f.q = UnitQuaternion::from_euler_angles(-0.4, 0.5, -2.0);
    for _ in 0..20_000 {
        f.update(&s, 0.01);
    }
    assert!(f.q.angle_to(&truth) < 1e-3, "{}", f.q.angle_to(&truth));
    // without the magnetometer only the tilt is known
    let mut f = Mahony::from_sample(
        &s,
        MahonyParams {
            use_mag: false,
            ..MahonyParams::default()
        },
    );
    f.q = UnitQuaternion::identity();
    for _ in 0..20_000 {
        f.update(&s, 0.01);
    }
    let up = f.q * (s.acc / 9.81);
    assert!((up - Vector3::z()).norm() < 1e-3);
}

#[test]
fn fused_suit_orientations_track_the_true_ones_on_a_noisy_import() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/humans/");
    let bvh = Bvh::from_file(format!("{root}test_mocapbank.bvh")).unwrap();
    let opts = ImportOptions {
        noise: SensorNoise::mems(7),
        ..ImportOptions::default()
    };
    let (rec, _) = import_bvh(&bvh, "test_mocapbank.bvh", &opts).unwrap();
    let fused = fuse_recording(&rec, &MahonyParams::default()).unwrap();
    let (mut sum, mut n, mut worst) = (0.0, 0usize, 0.0f64);
    for (a, b) in rec.frames.iter().zip(&fused.frames) {
        for i in 0..17 {
            let e = a.orientations[i].angle_to(&b.orientations[i]).to_degrees();
            sum += e * e;
            n += 1;
            worst = worst.max(e);
        }
    }
    let rms = (sum / n as f64).sqrt();
    println!("fused vs true over 17 segments x 455 frames: RMS {rms:.2} deg, max {worst:.1} deg");
    assert!(rms < 3.0, "RMS {rms}");
    assert!(worst < 15.0, "max {worst}");
    // a recording without raw channels cannot be fused
    let mut bare = rec.clone();
    bare.raw = None;
    let e = fuse_recording(&bare, &MahonyParams::default()).unwrap_err();
    assert!(e.to_string().contains("no raw IMU channels"), "{e}");
}
