//! Orientation from raw IMU samples: Mahony's explicit complementary filter on SO(3) (Mahony,
//! Hamel and Pflimlin, "Nonlinear complementary filters on the special orthogonal group", IEEE
//! TAC 53(5), 2008, eq. (32)-(33)): the gyroscope integrates the orientation, and the measured
//! directions of gravity (and of the magnetic field's horizontal part, where present) pull it
//! back with gain `kp`, a bias estimate with gain `ki`.
//!
//! The accelerometer's pull fades while the sensor accelerates (its magnitude away from g): full
//! within 10 % of g, none beyond 20 %, linear between, the gating of Valenti, Dryanovski and
//! Xiao, "Keeping a Good Attitude", Sensors 15(8), 2015, section 5.1. The filter is a pure
//! per-sample step; [`fuse_recording`] runs it over a suit recording's raw channels.

use crate::body::PerSegment;
use nalgebra::{UnitQuaternion, Vector3};

use crate::imu::{ImuSample, GRAVITY};
use crate::recording::{SuitFrame, SuitRecording};

/// The filter's gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MahonyParams {
    /// Proportional gain (rad/s per unit direction error). 0.5 follows the gyroscope closely,
    /// as fast limb motion needs (validated on real foot IMU data: see the crate's README).
    pub kp: f64,
    /// Integral gain for the gyroscope bias (rad/s^2 per unit error); 0 estimates none.
    pub ki: f64,
    /// Use the magnetometer for the heading (when the samples have one).
    pub use_mag: bool,
}

impl Default for MahonyParams {
    fn default() -> Self {
        MahonyParams {
            kp: 0.5,
            ki: 0.0,
            use_mag: true,
        }
    }
}

/// One sensor's filter state: the orientation (sensor to world, world z up) and gyro bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mahony {
    pub q: UnitQuaternion<f64>,
    pub bias: Vector3<f64>,
    pub params: MahonyParams,
}

/// How much the accelerometer is trusted at a specific force of magnitude `norm` (m/s^2).
pub fn accel_weight(norm: f64) -> f64 {
    let e = (norm - GRAVITY).abs() / GRAVITY;
    ((0.2 - e) / 0.1).clamp(0.0, 1.0)
}

impl Mahony {
    /// A filter starting from the orientation one sample gives: the tilt from the measured
    /// gravity, the heading from the magnetometer's horizontal part (or zero without it).
    pub fn from_sample(s: &ImuSample, params: MahonyParams) -> Self {
        Mahony {
            q: initial_orientation(s, params.use_mag),
            bias: Vector3::zeros(),
            params,
        }
    }

    /// One step of `dt` seconds with sample `s` (the gyroscope in rad/s). Non-finite samples
    /// are skipped (the orientation is held).
    pub fn update(&mut self, s: &ImuSample, dt: f64) {
        if !(s.gyro.iter().all(|v| v.is_finite()) && dt.is_finite() && dt > 0.0) {
            return;
        }
        let mut err = Vector3::zeros();
        let an = s.acc.norm();
        let w = if s.acc.iter().all(|v| v.is_finite()) {
            accel_weight(an)
        } else {
            0.0
        };
        if w > 0.0 {
            // measured up against the estimated up, both in sensor axes
            let up_est = self.q.inverse() * Vector3::z();
            err += (s.acc / an).cross(&up_est) * w;
        }
        let mn = s.mag.norm();
        if self.params.use_mag && mn > 1e-9 && s.mag.iter().all(|v| v.is_finite()) {
            // the field's reference: its horizontal part along world x, its vertical kept
            let m = s.mag / mn;
            let h = self.q * m;
            let b = Vector3::new(h.x.hypot(h.y), 0.0, h.z);
            let m_est = self.q.inverse() * b;
            // only the heading: the error's part about the measured up
            let e = m.cross(&m_est);
            err += if an > 1e-9 {
                let up = s.acc / an;
                up * up.dot(&e)
            } else {
                e
            };
        }
        self.bias -= self.params.ki * err * dt;
        let omega = s.gyro - self.bias + self.params.kp * err;
        self.q *= UnitQuaternion::from_scaled_axis(omega * dt);
        self.q.renormalize();
    }
}

/// The orientation (sensor to world) that makes the accelerometer read up and, with `use_mag`,
/// the field's horizontal part point along world x.
pub fn initial_orientation(s: &ImuSample, use_mag: bool) -> UnitQuaternion<f64> {
    let an = s.acc.norm();
    if !(an > 1e-9 && an.is_finite()) {
        return UnitQuaternion::identity();
    }
    let up = s.acc / an;
    let tilt = UnitQuaternion::rotation_between(&up, &Vector3::z()).unwrap_or_else(|| {
        // upside down: half a turn about x
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    if !use_mag || s.mag.norm() < 1e-9 || !s.mag.iter().all(|v| v.is_finite()) {
        return tilt;
    }
    let h = tilt * s.mag;
    let heading = h.y.atan2(h.x);
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -heading) * tilt
}

/// Why a recording could not be fused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FusionError {
    #[error(
        "{source_name}: no raw IMU channels to fuse (record them, or import with raw channels)"
    )]
    NoRaw { source_name: String },
    #[error("{source_name}: {raw} raw samples for {frames} frames")]
    Length {
        source_name: String,
        raw: usize,
        frames: usize,
    },
}

/// The recording with every segment's orientation from its sensor's raw channels through the
/// filter (sensor axes = segment axes, as the recording's calibration defines them), positions
/// following the body model's chain from the recorded root.
pub fn fuse_recording(
    rec: &SuitRecording,
    params: &MahonyParams,
) -> Result<SuitRecording, FusionError> {
    let raw = rec.raw.as_ref().ok_or_else(|| FusionError::NoRaw {
        source_name: rec.source.clone(),
    })?;
    if raw.len() != rec.frames.len() {
        return Err(FusionError::Length {
            source_name: rec.source.clone(),
            raw: raw.len(),
            frames: rec.frames.len(),
        });
    }
    let mut out = rec.clone();
    let Some(first) = raw.first() else {
        return Ok(out);
    };
    let mut filters: PerSegment<Mahony> =
        std::array::from_fn(|i| Mahony::from_sample(&first[i], *params));
    for (k, samples) in raw.iter().enumerate() {
        if k > 0 {
            let dt = rec.frames[k].time_s - rec.frames[k - 1].time_s;
            for (f, s) in filters.iter_mut().zip(samples) {
                f.update(s, dt);
            }
        }
        let orientations = std::array::from_fn(|i| filters[i].q);
        let root = rec.frames[k].positions[0];
        out.frames[k] =
            SuitFrame::from_orientations(&rec.body, rec.frames[k].time_s, root, orientations);
    }
    out.source = format!(
        "{} (fused, Mahony kp {} ki {})",
        rec.source, params.kp, params.ki
    );
    Ok(out)
}
