//! What the world holds at each instant of a scenario: its obstacles, the wrench on the wrist
//! sensor and the twist the end effector is asked for. One [`WorldFrame`] per cycle, computed
//! without allocation; the twin publishes it, the controller's costs read it, the report
//! measures against it. People (the human tracker) and the operator (hand guiding) join here.

use twin_model::Vector6;
use twin_protocol::{Plane, Planes};

use crate::scenario::{EeCommand, Obstacle, Scenario};

/// The world at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldFrame {
    /// Scenario time (s).
    pub time_s: f64,
    /// Obstacle planes, base frame.
    pub planes: Planes,
    /// The wrist sensor's reading (force N, torque N m; sensor frame), when the scenario
    /// applies one.
    pub wrench: Option<Vector6>,
}

impl WorldFrame {
    /// An empty world at `time_s`.
    pub fn empty(time_s: f64) -> Self {
        WorldFrame {
            time_s,
            planes: Planes::new(),
            wrench: None,
        }
    }
}

impl Obstacle {
    /// The plane at time `t`, if the obstacle is one.
    pub fn plane_at(&self, t: f64) -> Option<Plane> {
        match self {
            Obstacle::None => None,
            Obstacle::Plane {
                normal,
                start_offset,
                speed,
                stop_offset,
            } => {
                let n =
                    (normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]).sqrt();
                let travelled = start_offset + speed * t;
                let offset = if *speed >= 0.0 {
                    travelled.min(*stop_offset)
                } else {
                    travelled.max(*stop_offset)
                };
                Some(Plane {
                    normal: [normal[0] / n, normal[1] / n, normal[2] / n],
                    offset,
                })
            }
        }
    }
}

impl Scenario {
    /// The world at scenario time `t`.
    pub fn world_at(&self, t: f64) -> WorldFrame {
        let mut frame = WorldFrame::empty(t);
        if let Some(p) = self.obstacle.plane_at(t) {
            frame.planes.push(p);
        }
        frame.wrench = self.wrench_at(t);
        frame
    }

    /// The wrench the world applies to the sensor at `t` (sensor frame = flange), if the
    /// scenario asks for admittance control.
    pub fn wrench_at(&self, t: f64) -> Option<Vector6> {
        match &self.ee_command {
            EeCommand::Admittance {
                wrench,
                from_s,
                to_s,
                ..
            } => Some(if t >= *from_s && t < *to_s {
                Vector6::from(*wrench)
            } else {
                Vector6::zeros()
            }),
            _ => None,
        }
    }

    /// The commanded twist at `t` (base frame), for the `twist` end-effector command; zero
    /// otherwise (hold, or admittance, whose twist comes from the wrench).
    pub fn twist_at(&self, t: f64) -> Vector6 {
        match &self.ee_command {
            EeCommand::Twist {
                twist,
                from_s,
                to_s,
            } if t >= *from_s && t < *to_s => Vector6::from(*twist),
            EeCommand::Circle {
                radius,
                speed,
                normal,
                ramp_s,
                from_s,
                to_s,
            } if t >= *from_s && t < *to_s => {
                let (u, v) = circle_axes(normal);
                let tau = t - from_s;
                // the speed ramps up as (1 - cos(pi tau / T)) / 2; theta integrates it
                let (ramp, arc) = if tau < *ramp_s {
                    let x = std::f64::consts::PI * tau / ramp_s;
                    (
                        0.5 * (1.0 - x.cos()),
                        0.5 * tau - ramp_s / (2.0 * std::f64::consts::PI) * x.sin(),
                    )
                } else {
                    (1.0, tau - 0.5 * ramp_s)
                };
                let theta = speed * arc / radius;
                let vel = (v * theta.cos() - u * theta.sin()) * (speed * ramp);
                Vector6::new(vel[0], vel[1], vel[2], 0.0, 0.0, 0.0)
            }
            _ => Vector6::zeros(),
        }
    }
}

/// The circle's in-plane axes for a plane normal `n`: `u` from the centre to the start point
/// (base z projected into the plane, or x when the normal is z), and `v = n x u`, the start
/// direction.
pub fn circle_axes(n: &[f64; 3]) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
    let n = nalgebra::Vector3::from(*n).normalize();
    let z = nalgebra::Vector3::z();
    let u = z - n * n.dot(&z);
    let u = if u.norm() > 1e-6 {
        u.normalize()
    } else {
        nalgebra::Vector3::x()
    };
    (u, n.cross(&u))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::DEFAULT_SCENARIO;

    #[test]
    fn the_thesis_plane_approaches_for_one_second_then_stops() {
        let s = Scenario::from_toml_str(DEFAULT_SCENARIO, "default").unwrap();
        let at = |t: f64| s.world_at(t).planes[0];
        assert_eq!(at(0.0).offset, -0.5);
        assert!((at(0.5).offset + 0.3).abs() < 1e-12);
        assert_eq!(at(1.0).offset, -0.1);
        assert_eq!(at(2.5).offset, -0.1);
        assert_eq!(at(2.5).normal, [1.0, 0.0, 0.0]);
        assert_eq!(s.world_at(0.0).wrench, None);
    }

    #[test]
    fn the_circle_twist_integrates_to_the_circle_and_back_to_its_start() {
        let text = include_str!("../../../data/scenarios/human-path-nsbm.toml");
        let s = Scenario::from_toml_str(text, "human-path-nsbm").unwrap();
        let (radius, speed, ramp) = (0.1, 0.1, 0.5);
        let (u, v) = circle_axes(&[1.0, 0.0, 0.0]);
        assert!((u - nalgebra::Vector3::z()).norm() < 1e-12, "{u}");
        assert!((v + nalgebra::Vector3::y()).norm() < 1e-12, "{v}");
        // integrate at 1 kHz: the point stays on the circle about start - r u
        let dt = 1e-4;
        let centre = -u * radius;
        let mut p = nalgebra::Vector3::zeros();
        let mut t = 0.0;
        // the ramp loses half its duration of arc
        let lap = 0.5 * ramp + 2.0 * std::f64::consts::PI * radius / speed;
        while t < lap {
            let w = s.twist_at(t);
            assert_eq!((w[3], w[4], w[5]), (0.0, 0.0, 0.0));
            assert!(w[0].abs() < 1e-15, "in the y-z plane");
            p += nalgebra::Vector3::new(w[0], w[1], w[2]) * dt;
            assert!(
                ((p - centre).norm() - radius).abs() < 1e-4,
                "off the circle at {t}"
            );
            t += dt;
        }
        // ramped up smoothly, at full speed afterwards, back at the start after one lap
        assert!(s.twist_at(0.0).norm() < 1e-12);
        assert!((s.twist_at(0.25).norm() - 0.05).abs() < 1e-9);
        assert!((s.twist_at(3.0).norm() - speed).abs() < 1e-12);
        assert!(p.norm() < 1e-3, "{p}");
    }
}
