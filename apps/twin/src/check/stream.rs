//! The command stream measured state by state: its margins to each bound, and what
//! libfranka's rate limiter would have changed.

use twin_model::{JointLimits, CYCLE_S};
use twin_protocol::{JointTorques, RobotMode, RobotState};
use twin_sim::torque::{DTAU_MAX, TAU_MAX};

use super::{Margins, RateLimiterEffect, TorqueMargins};

/// libfranka 0.9's `kMaxJointJerk`, `kMaxJointAcceleration` and velocity limits less its
/// margins (`kLimitEps` and three lost packets' worth of acceleration), rate_limiting.h.
const LIBFRANKA_JERK: [f64; 7] = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0];
const LIBFRANKA_ACCELERATION: [f64; 7] = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0];
const LIBFRANKA_VELOCITY: [f64; 7] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
const LIMIT_EPS: f64 = 1e-3;

/// libfranka's joint velocity `limitRate` for one joint: the jerk limited, then the
/// acceleration within what still lets the velocity stop at its bound.
pub fn limit_rate(
    max_velocity: f64,
    max_acceleration: f64,
    max_jerk: f64,
    commanded: f64,
    last_velocity: f64,
    last_acceleration: f64,
) -> f64 {
    let jerk = ((commanded - last_velocity) / CYCLE_S - last_acceleration) / CYCLE_S;
    let acceleration = last_acceleration + jerk.clamp(-max_jerk, max_jerk) * CYCLE_S;
    let safe_max =
        ((max_jerk / max_acceleration) * (max_velocity - last_velocity)).min(max_acceleration);
    let safe_min =
        ((max_jerk / max_acceleration) * (-max_velocity - last_velocity)).max(-max_acceleration);
    last_velocity + acceleration.max(safe_min).min(safe_max) * CYCLE_S
}

/// The stream's measures, accumulated state by state (pure, allocation-free).
#[derive(Debug, Clone)]
pub struct StreamCheck {
    limits: JointLimits,
    margins: Margins,
    limiter: RateLimiterEffect,
    last: Option<([f64; 7], [f64; 7])>,
    /// The torques published beside the coming state (they go out just before it).
    torques: Option<JointTorques>,
    /// The last torque command of the running torque motion.
    last_tau_d: Option<[f64; 7]>,
}

impl StreamCheck {
    pub fn new(limits: JointLimits) -> Self {
        StreamCheck {
            limits,
            margins: Margins {
                velocity: [0.0; 7],
                acceleration: [0.0; 7],
                jerk: [0.0; 7],
                position: [f64::INFINITY; 7],
                cycles: 0,
                torque: None,
            },
            limiter: RateLimiterEffect {
                changed_cycles: 0,
                max_change: [0.0; 7],
            },
            last: None,
            torques: None,
            last_tau_d: None,
        }
    }

    /// The torques of the state that comes next (the dynamic twin publishes them first).
    pub fn observe_torques(&mut self, t: &JointTorques) {
        self.torques = Some(*t);
    }

    /// A torque motion's state: its torques against their bounds; the rate of its first
    /// command counts from zero, as the robot's check does.
    fn observe_torque_motion(&mut self, t: &JointTorques) {
        let last = self.last_tau_d.unwrap_or([0.0; 7]);
        let m = self.margins.torque.get_or_insert(TorqueMargins {
            torque: [0.0; 7],
            rate: [0.0; 7],
            cycles: 0,
        });
        for i in 0..7 {
            m.torque[i] = m.torque[i].max(t.tau_j[i].abs() / TAU_MAX[i]);
            let rate = (t.tau_j_d[i] - last[i]).abs() / CYCLE_S;
            m.rate[i] = m.rate[i].max(rate / DTAU_MAX);
        }
        m.cycles += 1;
        self.last_tau_d = Some(t.tau_j_d);
    }

    /// One state; only the cycles a motion drives (mode `Move`) count.
    pub fn observe(&mut self, s: &RobotState) {
        let torques = self
            .torques
            .take()
            .filter(|t| t.seq == s.seq && t.controlled);
        if s.mode != RobotMode::Move {
            // a stop or idle: the next motion starts from rest
            self.last = None;
            self.last_tau_d = None;
            return;
        }
        match torques {
            Some(t) => self.observe_torque_motion(&t),
            None => self.last_tau_d = None,
        }
        let l = &self.limits;
        let (last_dq, last_ddq) = self.last.unwrap_or(([0.0; 7], [0.0; 7]));
        let m = &mut self.margins;
        let mut changed = false;
        for i in 0..7 {
            m.velocity[i] = m.velocity[i].max(s.dq[i].abs() / l.dq_max[i]);
            m.acceleration[i] = m.acceleration[i].max(s.ddq_c[i].abs() / l.ddq_max[i]);
            let jerk = (s.ddq_c[i] - last_ddq[i]) / CYCLE_S;
            m.jerk[i] = m.jerk[i].max(jerk.abs() / l.dddq_max[i]);
            let room = (s.q[i] - l.q_min[i]).min(l.q_max[i] - s.q[i]);
            m.position[i] = m.position[i].min(room);
            let acc = LIBFRANKA_ACCELERATION[i] - LIMIT_EPS;
            let vel = LIBFRANKA_VELOCITY[i] - LIMIT_EPS - 3.0 * CYCLE_S * LIBFRANKA_ACCELERATION[i];
            let limited = limit_rate(
                vel,
                acc,
                LIBFRANKA_JERK[i] - LIMIT_EPS,
                s.dq[i],
                last_dq[i],
                last_ddq[i],
            );
            let change = (limited - s.dq[i]).abs();
            self.limiter.max_change[i] = self.limiter.max_change[i].max(change);
            changed |= change > 1e-6;
        }
        m.cycles += 1;
        self.limiter.changed_cycles += changed as u64;
        self.last = Some((s.dq, s.ddq_c));
    }

    pub fn margins(&self) -> &Margins {
        &self.margins
    }

    pub fn rate_limiter(&self) -> &RateLimiterEffect {
        &self.limiter
    }
}
