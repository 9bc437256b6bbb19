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

    /// The thesis's drill handle with its Schunk Axia80 sensor (section 2.3.2): 1.845 kg as
    /// identified from 200 static poses (1.839 kg on a balance), centre of mass
    /// (0.0298, -0.0304, 0.0519) m in the flange frame. The TCP stays at the flange, where the
    /// sensor measures.
    pub fn thesis_drill() -> Self {
        EndEffector {
            name: "thesis-drill".into(),
            tcp: Pose::identity(),
            payload: Payload {
                mass: 1.845,
                com: Vector3::new(0.0298, -0.0304, 0.0519),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_wrench_points_down_with_the_right_moment() {
        let p = EndEffector::thesis_drill().payload;
        let w = p.gravity_wrench(&Matrix3::identity());
        assert!((w[2] + 1.845 * GRAVITY).abs() < 1e-12);
        // torque = c x f with f = (0, 0, -mg): (c_y * -mg, -c_x * -mg, 0)
        assert!((w[3] - (-0.0304 * -1.845 * GRAVITY)).abs() < 1e-12);
        assert!((w[4] - (0.0298 * 1.845 * GRAVITY)).abs() < 1e-12);
    }
}
