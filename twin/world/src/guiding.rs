//! The hand-guiding figures of a run (the thesis's Figures 2.65-2.67): over the operator's
//! guiding, the mean force their hands put on the handle, the end effector's mean speed, its
//! mean distance from the path's plane, its mean roll, pitch and yaw away from the start
//! orientation, the time a lap took, and how far the handle stayed from the hand target.

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use twin_model::Kinematics;
use twin_protocol::OperatorWrench;

use crate::operator::{rpy_error_deg, OperatorSpec};

/// The guiding figures (report `guiding`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GuidingFigures {
    /// Mean norm of the hands' force on the handle (N).
    pub mean_force_n: f64,
    /// Mean speed of the end effector (TCP, m/s).
    pub mean_speed_m_s: f64,
    /// Mean distance of the TCP from the path's plane through its start (m).
    pub mean_plane_distance_m: f64,
    /// Mean absolute roll, pitch and yaw of the TCP against its start orientation (deg).
    pub mean_roll_error_deg: f64,
    pub mean_pitch_error_deg: f64,
    pub mean_yaw_error_deg: f64,
    /// The guiding's time per lap (s): from the operator's start until the handle has come
    /// within 5 mm of the target's end point, over the laps.
    pub lap_time_s: f64,
    /// How far the grip stayed from the hand target (m): mean and largest.
    pub mean_tracking_error_m: f64,
    pub max_tracking_error_m: f64,
    /// Cycles measured.
    pub cycles: usize,
}

/// Within this of the target's end point, the handle has arrived (m).
pub const ARRIVED_M: f64 = 5e-3;

/// Accumulates the figures, cycle by cycle.
#[derive(Debug, Clone)]
pub struct GuidingTrack {
    spec: OperatorSpec,
    start_pos: Vector3<f64>,
    start_rot: Rotation3<f64>,
    sums: [f64; 7],
    max_tracking: f64,
    n: usize,
    arrived_at: Option<f64>,
}

impl GuidingTrack {
    /// For the operator of `spec`, the TCP starting at `kin0`.
    pub fn new(spec: &OperatorSpec, kin0: &Kinematics) -> Self {
        GuidingTrack {
            spec: spec.clone(),
            start_pos: kin0.tcp.translation.vector,
            start_rot: kin0.tcp.rotation,
            sums: [0.0; 7],
            max_tracking: 0.0,
            n: 0,
            arrived_at: None,
        }
    }

    /// One cycle at time `t`: the TCP before and after it (`kin`, `kin_next`, `dt` apart) and
    /// the operator's message, if one came.
    pub fn add(
        &mut self,
        t: f64,
        kin: &Kinematics,
        kin_next: &Kinematics,
        dt: f64,
        op: Option<&OperatorWrench>,
    ) {
        let s = &self.spec;
        let end = s.start_s + s.guiding_s();
        if t < s.start_s {
            return;
        }
        let tcp = &kin.tcp;
        if t <= end {
            let speed = (kin_next.tcp.translation.vector - tcp.translation.vector).norm() / dt;
            let plane = (tcp.translation.vector - self.start_pos)
                .dot(&s.path.normal())
                .abs();
            let rpy = rpy_error_deg(&self.start_rot, &tcp.rotation);
            let (force, tracking) = op.map_or((0.0, 0.0), |o| {
                let f = Vector3::from(o.force).norm();
                let e = (Vector3::from(o.target) - Vector3::from(o.grip)).norm();
                (f, e)
            });
            for (sum, v) in self.sums.iter_mut().zip([
                force,
                speed,
                plane,
                rpy[0].abs(),
                rpy[1].abs(),
                rpy[2].abs(),
                tracking,
            ]) {
                *sum += v;
            }
            self.max_tracking = self.max_tracking.max(tracking);
            self.n += 1;
        } else if self.arrived_at.is_none() {
            if let Some(o) = op {
                if (Vector3::from(o.target) - Vector3::from(o.grip)).norm() < ARRIVED_M {
                    self.arrived_at = Some(t);
                }
            }
        }
    }

    /// The figures, or `None` before the guiding started.
    pub fn finish(&self) -> Option<GuidingFigures> {
        if self.n == 0 {
            return None;
        }
        let n = self.n as f64;
        let m = |i: usize| self.sums[i] / n;
        let end = self
            .arrived_at
            .unwrap_or(self.spec.start_s + self.spec.guiding_s());
        Some(GuidingFigures {
            mean_force_n: m(0),
            mean_speed_m_s: m(1),
            mean_plane_distance_m: m(2),
            mean_roll_error_deg: m(3),
            mean_pitch_error_deg: m(4),
            mean_yaw_error_deg: m(5),
            lap_time_s: (end - self.spec.start_s) / self.spec.laps.max(1e-9),
            mean_tracking_error_m: m(6),
            max_tracking_error_m: self.max_tracking,
            cycles: self.n,
        })
    }
}
