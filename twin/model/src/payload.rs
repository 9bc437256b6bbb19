//! What is mounted on the flange: the tool centre point and the payload that loads the wrist
//! force/torque sensor.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::{Pose, Vector6};

/// Standard gravity (m/s^2).
pub const GRAVITY: f64 = 9.80665;

/// A rigid payload: mass and centre of mass in the flange frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Payload {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the flange frame (m).
    pub com: Vector3<f64>,
}

impl Payload {
    /// The thesis's drill (section 2.3.2): 1.839 kg (its balance), centre of mass
    /// (0.0298, -0.0304, 0.0519) m in the flange frame.
    pub const THESIS_DRILL: Payload = Payload {
        mass: 1.839,
        com: Vector3::new(0.0298, -0.0304, 0.0519),
    };

    /// No payload.
    pub fn none() -> Self {
        Payload {
            mass: 0.0,
            com: Vector3::zeros(),
        }
    }

    /// The wrench that gravity exerts through the payload on a sensor at the flange, in the
    /// flange frame (force first, torque about the flange origin), for a flange rotation
    /// `base_r_flange`. Subtracting it is the gravity compensation of thesis section 2.3.2.
    pub fn gravity_wrench(&self, base_r_flange: &Matrix3<f64>) -> Vector6 {
        let g_flange = base_r_flange.transpose() * Vector3::new(0.0, 0.0, -GRAVITY * self.mass);
        let torque = self.com.cross(&g_flange);
        Vector6::new(
            g_flange.x, g_flange.y, g_flange.z, torque.x, torque.y, torque.z,
        )
    }
}

/// A tool on the flange: its TCP (flange -> TCP) and its payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EndEffector {
    /// Name for reports.
    pub name: String,
    /// Flange -> tool centre point.
    pub tcp: Pose,
    /// Mass properties.
    pub payload: Payload,
}

impl EndEffector {
    /// Bare flange.
    pub fn none() -> Self {
        EndEffector {
            name: "none".into(),
            tcp: Pose::identity(),
            payload: Payload::none(),
        }
    }

    /// The thesis's drill end effector (section 2.3.2): 1.839 kg on a balance (1.845 kg as the
    /// thesis identified it from 200 static poses), centre of mass (0.0298, -0.0304, 0.0519) m
    /// in the flange frame. The TCP stays at the flange.
    pub fn thesis_drill() -> Self {
        EndEffector {
            name: "thesis-drill".into(),
            tcp: Pose::identity(),
            payload: Payload::THESIS_DRILL,
        }
    }
}

/// What a static reading of a wrist force/torque sensor is made of, as identification models
/// it: the weight of the mass beyond the sensor and a constant bias (sensor frame; force N,
/// torque N m about the sensor's origin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorLoad {
    /// The mass beyond the sensor, its centre in the sensor frame.
    pub payload: Payload,
    pub force_bias: Vector3<f64>,
    pub torque_bias: Vector3<f64>,
}

impl SensorLoad {
    /// Nothing beyond the sensor, no bias.
    pub fn none() -> Self {
        SensorLoad {
            payload: Payload::none(),
            force_bias: Vector3::zeros(),
            torque_bias: Vector3::zeros(),
        }
    }

    /// The static reading at a sensor rotation `base_r_sensor` (what compensation subtracts).
    pub fn reading(&self, base_r_sensor: &Matrix3<f64>) -> Vector6 {
        let mut w = self.payload.gravity_wrench(base_r_sensor);
        for i in 0..3 {
            w[i] += self.force_bias[i];
            w[i + 3] += self.torque_bias[i];
        }
        w
    }
}

/// One static reading for identification: the sensor's rotation in the base frame and what it
/// read (sensor frame, averaged while the arm stood still).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticReading {
    pub base_r_sensor: Matrix3<f64>,
    pub wrench: Vector6,
}

/// A load identified from static readings, with how well the poses determined it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Identified {
    pub load: SensorLoad,
    /// The condition number of the regressor with its columns scaled to unit length (1 is
    /// ideal; the parameters are told apart as well as the poses allow).
    pub condition_number: f64,
    /// RMS of the force and torque residuals over the readings (N, N m).
    pub rms_force_n: f64,
    pub rms_torque_nm: f64,
}

/// Why a load could not be identified.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    #[error("{0} static readings: at least 3 are needed (10 parameters, 6 equations each)")]
    TooFew(usize),
    #[error("reading {0} is not finite")]
    NotFinite(usize),
    #[error("the poses do not excite every parameter (condition number {condition:.0} > {limit:.0}): {hint}")]
    IllConditioned {
        condition: f64,
        limit: f64,
        hint: String,
    },
}

/// Past this condition number (columns scaled to unit length) the pose set is refused.
pub const MAX_CONDITION: f64 = 100.0;

/// The parameters identification solves for, in the regressor's column order.
pub const LOAD_PARAMETERS: [&str; 10] = [
    "mass",
    "mass x centre x",
    "mass x centre y",
    "mass x centre z",
    "force bias x",
    "force bias y",
    "force bias z",
    "torque bias x",
    "torque bias y",
    "torque bias z",
];

/// Identifies the mass beyond a sensor, its centre and the sensor's biases from static
/// readings by linear least squares: the weight `m g_s` (g_s gravity in the sensor frame) and
/// its moment `(m c) x g_s` are linear in `(m, m c)`, so with the biases the reading is
/// `A(g_s) theta` for the ten parameters theta (thesis section 2.3.2 identifies the drill from
/// the joint torques the same way, linear in the parameters). Refuses a pose set that does
/// not excite every parameter, naming what it leaves undetermined.
pub fn identify(readings: &[StaticReading]) -> Result<Identified, IdentifyError> {
    if readings.len() < 3 {
        return Err(IdentifyError::TooFew(readings.len()));
    }
    let n = readings.len();
    let mut a = nalgebra::DMatrix::<f64>::zeros(6 * n, 10);
    let mut b = nalgebra::DVector::<f64>::zeros(6 * n);
    for (k, r) in readings.iter().enumerate() {
        if r.wrench
            .iter()
            .chain(r.base_r_sensor.iter())
            .any(|v| !v.is_finite())
        {
            return Err(IdentifyError::NotFinite(k));
        }
        let g = r.base_r_sensor.transpose() * Vector3::new(0.0, 0.0, -GRAVITY);
        let row = 6 * k;
        for i in 0..3 {
            a[(row + i, 0)] = g[i];
            a[(row + i, 4 + i)] = 1.0;
            a[(row + 3 + i, 7 + i)] = 1.0;
            b[row + i] = r.wrench[i];
            b[row + 3 + i] = r.wrench[i + 3];
        }
        // (m c) x g = -[g]x (m c)
        let gx = -g.cross_matrix();
        for i in 0..3 {
            for j in 0..3 {
                a[(row + 3 + i, 1 + j)] = gx[(i, j)];
            }
        }
    }
    // the conditioning of the problem itself, whatever the parameters' units
    let norms: Vec<f64> = (0..10).map(|j| a.column(j).norm().max(1e-300)).collect();
    let mut scaled = a.clone();
    for (j, s) in norms.iter().enumerate() {
        scaled.column_mut(j).unscale_mut(*s);
    }
    let svd = scaled.svd(false, true);
    let (smax, smin) = (svd.singular_values.max(), svd.singular_values.min());
    let condition = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    if condition.is_nan() || condition > MAX_CONDITION {
        return Err(IdentifyError::IllConditioned {
            condition,
            limit: MAX_CONDITION,
            hint: unexcited(readings, &svd),
        });
    }
    let theta =
        a.clone()
            .svd(true, true)
            .solve(&b, 1e-12)
            .map_err(|_| IdentifyError::IllConditioned {
                condition,
                limit: MAX_CONDITION,
                hint: "the least-squares solve failed".into(),
            })?;
    let residual = &a * &theta - &b;
    let (mut ef, mut et) = (0.0, 0.0);
    for k in 0..n {
        for i in 0..3 {
            ef += residual[6 * k + i].powi(2);
            et += residual[6 * k + 3 + i].powi(2);
        }
    }
    let m = theta[0];
    let mc = Vector3::new(theta[1], theta[2], theta[3]);
    Ok(Identified {
        load: SensorLoad {
            payload: Payload {
                mass: m,
                com: if m.abs() > 1e-9 {
                    mc / m
                } else {
                    Vector3::zeros()
                },
            },
            force_bias: Vector3::new(theta[4], theta[5], theta[6]),
            torque_bias: Vector3::new(theta[7], theta[8], theta[9]),
        },
        condition_number: condition,
        rms_force_n: (ef / (3 * n) as f64).sqrt(),
        rms_torque_nm: (et / (3 * n) as f64).sqrt(),
    })
}

/// What an ill-conditioned pose set leaves undetermined: the parameters of the weakest
/// combination, and the sensor axis gravity never turns onto.
fn unexcited(
    readings: &[StaticReading],
    svd: &nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>,
) -> String {
    let mut text = String::new();
    if let Some(vt) = &svd.v_t {
        // every direction of the parameters the poses leave (nearly) undetermined
        let smax = svd.singular_values.max();
        let mut weak = [false; 10];
        for (k, sv) in svd.singular_values.iter().enumerate() {
            if *sv * MAX_CONDITION < smax {
                for (j, w) in weak.iter_mut().enumerate() {
                    *w |= vt[(k, j)].abs() > 0.3;
                }
            }
        }
        let names: Vec<&str> = (0..10)
            .filter(|&j| weak[j])
            .map(|j| LOAD_PARAMETERS[j])
            .collect();
        text.push_str(&format!("they leave undetermined {}", names.join(", ")));
    }
    // the spread of gravity's direction in the sensor frame
    let mut scatter = Matrix3::zeros();
    for r in readings {
        let g = (r.base_r_sensor.transpose() * Vector3::new(0.0, 0.0, -1.0)).normalize();
        scatter += g * g.transpose();
    }
    scatter /= readings.len() as f64;
    let eig = scatter.symmetric_eigen();
    let small: Vec<usize> = (0..3).filter(|&k| eig.eigenvalues[k] < 0.05).collect();
    let axis = |k: usize| {
        let d = eig.eigenvectors.column(k);
        format!("({:.2}, {:.2}, {:.2})", d[0], d[1], d[2])
    };
    match small.len() {
        0 => {}
        1 => text.push_str(&format!(
            "; gravity never turns onto the sensor's {} direction: tilt the wrist so that it does",
            axis(small[0])
        )),
        _ => text.push_str(&format!(
            "; gravity stays along the sensor's {} axis: tilt the wrist in two directions",
            axis(eig.eigenvalues.imax())
        )),
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_wrench_points_down_with_the_right_moment() {
        let p = EndEffector::thesis_drill().payload;
        let w = p.gravity_wrench(&Matrix3::identity());
        assert!((w[2] + 1.839 * GRAVITY).abs() < 1e-12);
        // torque = c x f with f = (0, 0, -mg): (c_y * -mg, -c_x * -mg, 0)
        assert!((w[3] - (-0.0304 * -1.839 * GRAVITY)).abs() < 1e-12);
        assert!((w[4] - (0.0298 * 1.839 * GRAVITY)).abs() < 1e-12);
    }

    fn load() -> SensorLoad {
        SensorLoad {
            payload: Payload::THESIS_DRILL,
            force_bias: Vector3::new(0.4, -0.2, 1.1),
            torque_bias: Vector3::new(0.01, 0.03, -0.02),
        }
    }

    fn rot(ax: f64, ay: f64, az: f64) -> Matrix3<f64> {
        *nalgebra::Rotation3::from_euler_angles(ax, ay, az).matrix()
    }

    #[test]
    fn a_load_is_identified_exactly_from_noiseless_spread_poses() {
        let truth = load();
        let readings: Vec<StaticReading> = (0..12)
            .map(|k| {
                let k = k as f64;
                let r = rot(0.7 * k, 1.3 * k.sin(), 0.4 * k);
                StaticReading {
                    base_r_sensor: r,
                    wrench: truth.reading(&r),
                }
            })
            .collect();
        let id = identify(&readings).unwrap();
        assert!((id.load.payload.mass - 1.839).abs() < 1e-9, "{id:?}");
        assert!((id.load.payload.com - truth.payload.com).norm() < 1e-9);
        assert!((id.load.force_bias - truth.force_bias).norm() < 1e-9);
        assert!((id.load.torque_bias - truth.torque_bias).norm() < 1e-9);
        assert!(id.condition_number < MAX_CONDITION && id.rms_force_n < 1e-9);
    }

    #[test]
    fn poses_that_only_spin_about_gravity_are_refused_by_name() {
        // the sensor's z always along gravity: the mass and the z force bias look alike
        let truth = load();
        let readings: Vec<StaticReading> = (0..10)
            .map(|k| {
                let r = rot(0.0, 0.0, 0.6 * k as f64);
                StaticReading {
                    base_r_sensor: r,
                    wrench: truth.reading(&r),
                }
            })
            .collect();
        let e = identify(&readings).unwrap_err().to_string();
        assert!(e.contains("mass,") && e.contains("force bias z"), "{e}");
        assert!(
            e.contains("gravity stays along the sensor's (0.00, 0.00, 1.00) axis"),
            "{e}"
        );
        assert!(matches!(
            identify(&readings[..2]),
            Err(IdentifyError::TooFew(2))
        ));
    }
}
