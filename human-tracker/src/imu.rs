//! The raw channels a suit's IMUs would have measured, from the segments' motion: what makes a
//! recording imported from motion capture a faithful suit recording.
//!
//! A sensor rides at the middle of its segment's capsule axis. With the segment's rotation R(t)
//! and the sensor's position p(t) in the suit frame (z up):
//! - accelerometer = R^T (p'' - g), the specific force, g = (0, 0, -9.81) m/s^2, so a still
//!   sensor reads +9.81 along the world's up in its own axes;
//! - gyroscope = the body angular rate w, `[w]x = R^T R'`;
//! - magnetometer = R^T m, m the local field (unit strength, inclination 60 degrees down towards
//!   the suit's +x, as in central Europe);
//!
//! each plus a constant bias and white noise of a stated density, drawn from a seeded
//! generator so the same options give the same recording. Derivatives are central differences
//! (one-sided at the ends).

use crate::body::{PerSegment, Segment};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use twin_model::rotation_log;

use crate::body::BodyModel;
use crate::recording::SuitFrame;

/// Standard gravity (m/s^2).
pub const GRAVITY: f64 = 9.81;

/// One sensor's reading.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ImuSample {
    /// Specific force, sensor axes (m/s^2).
    pub acc: Vector3<f64>,
    /// Angular rate, sensor axes (rad/s).
    pub gyro: Vector3<f64>,
    /// Magnetic field, sensor axes (unit strength).
    pub mag: Vector3<f64>,
}

/// Sensor imperfections: white noise (standard deviation per sample) and a constant bias drawn
/// once per sensor, all from `seed`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorNoise {
    /// Accelerometer noise (m/s^2 per sample) and bias standard deviation (m/s^2).
    pub acc_noise: f64,
    pub acc_bias: f64,
    /// Gyroscope noise (rad/s per sample) and bias standard deviation (rad/s).
    pub gyro_noise: f64,
    pub gyro_bias: f64,
    /// Magnetometer noise (field units per sample).
    pub mag_noise: f64,
    pub seed: u64,
}

impl SensorNoise {
    /// No noise, no bias.
    pub fn none() -> Self {
        Self::NONE
    }

    /// Ideal sensors, as a constant.
    pub const NONE: SensorNoise = SensorNoise {
        acc_noise: 0.0,
        acc_bias: 0.0,
        gyro_noise: 0.0,
        gyro_bias: 0.0,
        mag_noise: 0.0,
        seed: 0,
    };

    /// Plausible consumer-grade MEMS figures per sample at suit rates (not a datasheet's: set
    /// your sensor's): accelerometer 0.02 m/s^2 noise, 0.05 m/s^2 bias; gyroscope
    /// 0.005 rad/s noise, 0.002 rad/s bias; magnetometer 0.01.
    pub fn mems(seed: u64) -> Self {
        SensorNoise {
            acc_noise: 0.02,
            acc_bias: 0.05,
            gyro_noise: 0.005,
            gyro_bias: 0.002,
            mag_noise: 0.01,
            seed,
        }
    }
}

/// The local magnetic field: unit strength, `inclination` (rad) below the horizontal towards
/// the suit's +x.
pub fn field(inclination: f64) -> Vector3<f64> {
    Vector3::new(inclination.cos(), 0.0, -inclination.sin())
}

/// The 17 sensors' readings at every frame.
pub fn synthesize(
    body: &BodyModel,
    frames: &[SuitFrame],
    magnetic: &Vector3<f64>,
    noise: &SensorNoise,
) -> Vec<PerSegment<ImuSample>> {
    let n = frames.len();
    let mut out = vec![[ImuSample::default(); Segment::COUNT]; n];
    if n == 0 {
        return out;
    }
    let sensor = |f: &SuitFrame, i: usize| {
        let g = &body.segments[i];
        f.positions[i] + f.orientations[i] * ((g.a + g.b) * 0.5)
    };
    let mut rng = rand::rngs::StdRng::seed_from_u64(noise.seed);
    let normal = |sd: f64| Normal::new(0.0, sd.max(0.0)).ok();
    let draw = |rng: &mut rand::rngs::StdRng, sd: f64| -> Vector3<f64> {
        match normal(sd) {
            Some(d) if sd > 0.0 => Vector3::new(d.sample(rng), d.sample(rng), d.sample(rng)),
            _ => Vector3::zeros(),
        }
    };
    let biases: Vec<(Vector3<f64>, Vector3<f64>)> = (0..Segment::COUNT)
        .map(|_| {
            (
                draw(&mut rng, noise.acc_bias),
                draw(&mut rng, noise.gyro_bias),
            )
        })
        .collect();
    let gravity = Vector3::new(0.0, 0.0, -GRAVITY);
    for k in 0..n {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        for i in 0..Segment::COUNT {
            let r: &UnitQuaternion<f64> = &frames[k].orientations[i];
            let accel = second_derivative(frames, k, |f| sensor(f, i));
            let dt = frames[b].time_s - frames[a].time_s;
            let gyro = if dt > 0.0 {
                let turn = frames[a].orientations[i].inverse() * frames[b].orientations[i];
                rotation_log(&Rotation3::from(turn)) / dt
            } else {
                Vector3::zeros()
            };
            out[k][i] = ImuSample {
                acc: r.inverse() * (accel - gravity)
                    + biases[i].0
                    + draw(&mut rng, noise.acc_noise),
                gyro: gyro + biases[i].1 + draw(&mut rng, noise.gyro_noise),
                mag: r.inverse() * magnetic + draw(&mut rng, noise.mag_noise),
            };
        }
    }
    out
}

/// The second derivative of `x` at frame `k`: central differences on the (possibly uneven)
/// frame times, the neighbouring interior value at the ends.
fn second_derivative(
    frames: &[SuitFrame],
    k: usize,
    x: impl Fn(&SuitFrame) -> Vector3<f64>,
) -> Vector3<f64> {
    let n = frames.len();
    if n < 3 {
        return Vector3::zeros();
    }
    let k = k.clamp(1, n - 2);
    let (t0, t1, t2) = (frames[k - 1].time_s, frames[k].time_s, frames[k + 1].time_s);
    let (x0, x1, x2) = (x(&frames[k - 1]), x(&frames[k]), x(&frames[k + 1]));
    let (h0, h1) = (t1 - t0, t2 - t1);
    if h0 <= 0.0 || h1 <= 0.0 {
        return Vector3::zeros();
    }
    ((x2 - x1) / h1 - (x1 - x0) / h0) * (2.0 / (h0 + h1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::Segment;

    fn frames(
        n: usize,
        dt: f64,
        pose: impl Fn(f64) -> (Vector3<f64>, UnitQuaternion<f64>),
    ) -> Vec<SuitFrame> {
        let body = BodyModel::from_height(1.75).unwrap();
        (0..n)
            .map(|k| {
                let t = k as f64 * dt;
                let (root, r) = pose(t);
                SuitFrame::from_orientations(&body, t, root, [r; Segment::COUNT])
            })
            .collect()
    }

    #[test]
    fn a_still_sensor_reads_gravity_up_and_the_field() {
        let body = BodyModel::from_height(1.75).unwrap();
        // a person lying on the back: every segment turned 90 degrees about y (z to -x)
        let r = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2);
        let f = frames(5, 0.01, |_| (Vector3::new(0.0, 0.0, 0.2), r));
        let m = field(60f64.to_radians());
        let imu = synthesize(&body, &f, &m, &SensorNoise::none());
        for frame in &imu {
            for s in frame {
                // world up (+z) is the sensor's r^-1 z
                assert!((s.acc - r.inverse() * Vector3::new(0.0, 0.0, GRAVITY)).norm() < 1e-9);
                assert!(s.gyro.norm() < 1e-12);
                assert!((s.mag - r.inverse() * m).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn a_moving_sensor_reads_its_acceleration_and_rate() {
        let body = BodyModel::from_height(1.75).unwrap();
        let (amp, w, rate) = (0.1, std::f64::consts::TAU, 0.7);
        let dt = 1e-3;
        let f = frames(400, dt, |t| {
            (
                Vector3::new(amp * (w * t).sin(), 0.0, 0.9),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rate * t),
            )
        });
        let imu = synthesize(&body, &f, &field(1.0), &SensorNoise::none());
        let pelvis = Segment::Pelvis.index();
        // the pelvis sensor sits on the turning axis: its acceleration is the root's
        for k in [10, 200, 390] {
            let t = k as f64 * dt;
            let accel = Vector3::new(-amp * w * w * (w * t).sin(), 0.0, 0.0);
            let r = f[k].orientations[pelvis];
            let want = r.inverse() * (accel - Vector3::new(0.0, 0.0, -GRAVITY));
            // central differences: error A w^4 dt^2 / 12, about 1.3e-5 m/s^2
            assert!(
                (imu[k][pelvis].acc - want).norm() < 1e-4,
                "{}",
                imu[k][pelvis].acc
            );
            assert!((imu[k][pelvis].gyro - Vector3::new(0.0, 0.0, rate)).norm() < 1e-9);
        }
    }

    #[test]
    fn noise_is_seeded() {
        let body = BodyModel::from_height(1.75).unwrap();
        let f = frames(10, 0.01, |_| (Vector3::zeros(), UnitQuaternion::identity()));
        let a = synthesize(&body, &f, &field(1.0), &SensorNoise::mems(7));
        let b = synthesize(&body, &f, &field(1.0), &SensorNoise::mems(7));
        let c = synthesize(&body, &f, &field(1.0), &SensorNoise::mems(8));
        assert_eq!(a, b);
        assert_ne!(a, c);
        let still = synthesize(&body, &f, &field(1.0), &SensorNoise::none());
        let spread = (a[5][3].acc - still[5][3].acc).norm();
        assert!(spread > 0.0 && spread < 0.5, "{spread}");
    }
}
