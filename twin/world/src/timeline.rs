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
            _ => Vector6::zeros(),
        }
    }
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
}
